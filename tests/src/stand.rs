//! A scripted command stream for the sim-bridge tests (no controller): it arms the robot and
//! drives every joint from where it is to the Go1 stand pose under joint PD, with the static
//! stance torques of the robot model as feed-forward, then holds the pose.

#![allow(non_snake_case)]

use locoman_description::Description;
use locoman_model::{frame_jacobian, gravity_forces, Data, FrameId, Model};
use locoman_types::locoman::{joint_command_t, robot_state_t};
use nalgebra::{Matrix6xX, Vector3};

/// The Go1 stand pose of each leg (hip, thigh, calf), rad.
pub const STAND_LEG: [f64; 3] = [0.0, 0.9, -1.8];

/// Stand pose of all 18 joints: legs at [`STAND_LEG`], arms stowed at 0.
pub fn stand_pose() -> [f64; 18] {
    std::array::from_fn(|i| if i < 12 { STAND_LEG[i % 3] } else { 0.0 })
}

/// Makes the commands of a stand-up: smooth interpolation over `duration_s`, PD gains of a
/// stiff stance, feed-forward for the weight shared by four feet, faded in with the motion.
#[derive(Debug)]
pub struct StandUp {
    model: Model,
    data: Data,
    feet: [FrameId; 4],
    J: Matrix6xX<f64>,
    start: Option<(i64, [f64; 18])>,
    pub duration_s: f64,
    pub kp_leg: f64,
    pub kd_leg: f64,
    pub kp_arm: f64,
    pub kd_arm: f64,
    seq: i64,
}

impl Default for StandUp {
    fn default() -> Self {
        let model = Model::new(&Description::locoman());
        let feet = ["FR_foot", "FL_foot", "RR_foot", "RL_foot"].map(|n| model.frame(n).unwrap());
        StandUp {
            data: Data::new(&model),
            J: Matrix6xX::zeros(model.nv),
            model,
            feet,
            start: None,
            duration_s: 1.5,
            kp_leg: 100.0,
            kd_leg: 2.0,
            kp_arm: 1.0,
            kd_arm: 0.03,
            seq: 0,
        }
    }
}

impl StandUp {
    /// The command answering `state`.
    pub fn answer(&mut self, state: &robot_state_t) -> joint_command_t {
        let (t0, q0) = *self.start.get_or_insert((state.utime, state.q));
        let t = (state.utime - t0) as f64 * 1e-6;
        let s = (t / self.duration_s).clamp(0.0, 1.0);
        // Smoothstep: zero velocity at both ends.
        let a = s * s * (3.0 - 2.0 * s);
        let ad = 6.0 * s * (1.0 - s) / self.duration_s * f64::from(u8::from(s < 1.0));
        let target = stand_pose();
        let mut cmd = joint_command_t::default();
        for i in 0..18 {
            cmd.q_des[i] = q0[i] + a * (target[i] - q0[i]);
            cmd.qd_des[i] = ad * (target[i] - q0[i]);
            let leg = i < 12;
            cmd.kp[i] = if leg { self.kp_leg } else { self.kp_arm };
            cmd.kd[i] = if leg { self.kd_leg } else { self.kd_arm };
        }
        let ff = self.stance_torques(state);
        for (t, f) in cmd.tau_ff.iter_mut().zip(ff) {
            *t = a * f;
        }
        self.seq += 1;
        cmd.seq = self.seq;
        cmd.state_seq = state.seq;
        cmd.utime = state.utime;
        cmd.enable = true;
        cmd
    }

    /// Joint torques that hold the measured pose with the weight shared equally by the feet:
    /// `τ = g_j(q) − Σ_feet J_footᵀ f`, with `f` vertical and a quarter of the weight each.
    fn stance_torques(&mut self, state: &robot_state_t) -> [f64; 18] {
        let mut q = self.model.neutral();
        q[3..7].copy_from_slice(&state.imu_quat);
        q[7..].copy_from_slice(&state.q);
        gravity_forces(&self.model, &mut self.data, &q);
        let f = Vector3::new(0.0, 0.0, self.model.total_mass() * 9.81 / 4.0);
        let mut tau: [f64; 18] = std::array::from_fn(|j| self.data.gravity[6 + j]);
        for &foot in &self.feet {
            frame_jacobian(&self.model, &self.data, foot, &mut self.J);
            for (j, t) in tau.iter_mut().enumerate() {
                *t -= self.J.fixed_view::<3, 1>(0, 6 + j).dot(&f);
            }
        }
        tau
    }
}

/// Height of the trunk origin above the floor in the stand pose on flat ground with a level
/// trunk: the negative z of a foot centre in the trunk frame plus the foot radius.
pub fn stand_height() -> f64 {
    let model = Model::new(&Description::locoman());
    let mut data = Data::new(&model);
    let mut q = model.neutral();
    q[7..].copy_from_slice(&stand_pose());
    locoman_model::forward_kinematics(&model, &mut data, &q);
    let (_, p) = locoman_model::frame_pose(&model, &data, model.frame("FR_foot").unwrap());
    -p.z + FOOT_RADIUS
}

/// Radius of the foot spheres in the URDF, m.
pub const FOOT_RADIUS: f64 = 0.02;
