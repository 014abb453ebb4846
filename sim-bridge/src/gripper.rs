//! The grippers as MuJoCo mechanisms: a fixed jaw on each arm's link 3 and one finger on its
//! own hinge, both with collision geoms, so that holding an object is contact and friction,
//! not a weld. The LocoMan gripper is a single-servo gripper: its opening (`gripper_q` of the
//! messages) is the finger's angle.
//!
//! Geometry, in the link-3 frame (origin at joint 3, z along the arm; the gripper frame of the
//! description, `FR_gripper` / `FL_gripper`, is at z = 0.04, the grasp centre):
//!
//! - the palm: the URDF's link-3 box (26 × 20 × 45 mm, the wrist and gripper servos with the
//!   fingers lumped in) shortened to the servos, z 0..0.02, and widened to 40 mm across (y)
//!   so that it carries both jaws;
//! - the fixed jaw: a 20 × 5 × 40 mm plate (x, y, z), inner face at y = −[`JAW_GAP`]/2,
//!   z 0.02..0.06;
//! - the finger: a plate of the same size on a hinge about −x at
//!   (0, [`JAW_GAP`]/2, [`HINGE_Z`]); a positive angle swings its tip away from the jaw. At
//!   the opening [`PARALLEL_OPENING`] it is parallel to the jaw with its inner face
//!   [`JAW_GAP`] from the jaw's, spanning the same z 0.02..0.06: a 3 cm cube centred on the
//!   gripper frame is held face to face. Below that opening the finger converges on the jaw
//!   (at 0.02 rad, the realistic range's closed end, the tips are 14 mm apart); above it, it
//!   opens (at 0.7 rad the gap is 35 mm at the cube's near edge and 47 mm at the tips).
//!
//! The hinge's range is [`crate::SimConfig::gripper_range`]. Jaw and finger have stiff,
//! high-friction contacts with torsional friction (condim 4, priority over the other geom),
//! as rubber-padded printed fingers do.
//!
//! Masses: the finger ([`FINGER_MASS`]) is taken out of link 3 (the URDF's 61 g: two servos
//! and "fingers and their bracket, 15 g"), so the robot's total mass stays the URDF's, and at
//! a finger angle of 0 link 3 and the finger together have exactly the URDF link's centre of
//! mass and inertia ([`split_link3`]). The finger's inertia about its hinge is part of
//! [`crate::ServoConfig::gripper_inertia`] (the rest is the hinge's armature, the servo's
//! rotor). The controller's model keeps the URDF's rigid link 3.
//!
//! Drive: each finger has a torque motor (`ctrl[18]` right, `ctrl[19]` left, after the 18
//! joint motors), set by the backend every physics step: in the realistic profile the
//! Dynamixel model's torque ([`crate::actuators::Servo`]), in the ideal profile
//! [`IdealGripper`], a stiff position loop following a reference that moves toward the target
//! at [`crate::SimConfig::gripper_speed`]. Both squeeze with at most the servo's torque limit.

use std::fmt::Write as _;

use locoman_description::{Description, Inertia, Shape};
use locoman_types::joints::Arm;
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use crate::SimConfig;

/// Distance between the jaw's and the finger's inner faces when they are parallel, m: the
/// side of the scene's cube.
pub const JAW_GAP: f64 = 0.03;
/// Finger and jaw plates, m: width (x), thickness (y), length (z). An estimate of printed
/// fingers: 4 cm long, the width of the servo.
pub const FINGER_SIZE: [f64; 3] = [0.02, 0.005, 0.04];
/// Where the plates start along the arm, m beyond joint 3 (the palm's end).
pub const FINGER_START: f64 = 0.02;
/// Height of the finger's hinge along the arm, m beyond joint 3: inside the palm, 1 cm before
/// the finger's root, so that opening also widens the gap at the root.
pub const HINGE_Z: f64 = 0.01;
/// Opening at which the finger is parallel to the jaw, rad.
pub const PARALLEL_OPENING: f64 = 0.35;
/// Mass of the finger, kg: a 20 × 5 × 40 mm printed plate (4 cm³ of PLA at ≈ 1.24 g/cm³) with
/// its servo horn and screws, an estimate.
pub const FINGER_MASS: f64 = 0.005;
/// Length of the palm along the arm, m (its box spans joint 3 to [`FINGER_START`]).
pub const PALM_LENGTH: f64 = FINGER_START;
/// Width of the palm across the jaws (y), m.
pub const PALM_WIDTH: f64 = 0.04;
/// Bandwidth of the ideal gripper's position loop, rad/s (critically damped, with velocity and
/// acceleration feed-forward): it follows its reference within a fraction of a milliradian,
/// and its gains stay well inside the explicit stability bound (ω²·dt² = 0.01).
pub const IDEAL_BANDWIDTH: f64 = 200.0;
/// Share of the finger motor's torque limit the ideal gripper's reference may use to
/// accelerate the finger; the rest is left to the position loop.
pub const IDEAL_ACCELERATION_SHARE: f64 = 0.5;

/// Where an ideal gripper's reference is: opening, rad, and its rate, rad/s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reference {
    pub q: f64,
    pub v: f64,
}

impl Reference {
    /// At rest at `q`.
    pub fn at(q: f64) -> Reference {
        Reference { q, v: 0.0 }
    }
}

/// The ideal profile's gripper: a servo that moves toward its target at the gripper speed,
/// with the acceleration its torque allows (so it stops on the target instead of overshooting
/// it), tracked by a stiff position loop. A finger held back by an object is squeezed with the
/// torque limit: the reference then stays that torque's worth ahead of the finger (no wind-up,
/// so the finger opens again at once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealGripper {
    /// Position and velocity gains, N·m/rad and N·m·s/rad.
    pub kp: f64,
    pub kd: f64,
    /// Inertia about the hinge, kg·m².
    pub inertia: f64,
    /// Rate and acceleration limits of the reference, rad/s and rad/s².
    pub speed: f64,
    pub acceleration: f64,
    /// Torque limit, N·m.
    pub torque_limit: f64,
}

impl IdealGripper {
    /// The ideal gripper of `config`.
    pub fn new(config: &SimConfig) -> IdealGripper {
        let j = config.actuators.servo.gripper_inertia;
        let w = IDEAL_BANDWIDTH;
        let limit = torque_limit(config);
        IdealGripper {
            kp: j * w * w,
            kd: 2.0 * j * w,
            inertia: j,
            speed: config.gripper_speed,
            acceleration: IDEAL_ACCELERATION_SHARE * limit / j,
            torque_limit: limit,
        }
    }

    /// Advances `r` by `dt` toward `target` and returns the motor torque for a finger at `q`
    /// moving at `qd`.
    pub fn torque(&self, r: &mut Reference, target: f64, q: f64, qd: f64, dt: f64) -> f64 {
        // A reference at rest on the far side of the finger from the target (left there by a
        // squeeze the other way) starts again from the finger.
        let toward = target - q;
        if toward * (r.q - q) < 0.0 && toward * r.v <= 0.0 {
            *r = Reference::at(q);
        }
        let a = self.acceleration;
        let d = target - r.q;
        // The fastest rate from which braking at `a` still stops on the target.
        let v_want = d.signum() * (2.0 * a * d.abs()).sqrt().min(self.speed);
        let v = r.v + (v_want - r.v).clamp(-a * dt, a * dt);
        let accel = (v - r.v) / dt;
        r.q += v * dt;
        r.v = v;
        if (target - r.q) * d <= 0.0 {
            *r = Reference::at(target);
        }
        // Held back: no more than the torque limit's worth of error.
        let lead = self.torque_limit / self.kp;
        if (r.q - q).abs() > lead {
            *r = Reference::at(q + lead.copysign(r.q - q));
        }
        let tau = self.inertia * accel + self.kp * (r.q - q) + self.kd * (r.v - qd);
        tau.clamp(-self.torque_limit, self.torque_limit)
    }
}

/// Contact parameters of the jaw and the finger: condim 4 (sliding and torsional friction),
/// rubber-like friction 1.0 sliding and 5 mm torsional, stiff contacts (solref 4 ms, solimp as
/// MuJoCo's grasping models use) so that a squeezed cube sinks by a fraction of a millimetre,
/// and priority over the other geom so these apply whatever it is.
const PAD_CONTACT: &str = "condim=\"4\" friction=\"1 0.005 0.0001\" priority=\"1\" \
                           solref=\"0.004 1\" solimp=\"0.95 0.99 0.001\"";

/// Name of the finger hinge of `arm` (e.g. `FR_finger_joint`).
pub fn finger_joint(arm: Arm) -> String {
    format!("{}_finger_joint", arm.name())
}

/// Name of the finger body (and of its motor) of `arm` (e.g. `FR_finger`).
pub fn finger_body(arm: Arm) -> String {
    format!("{}_finger", arm.name())
}

/// Name of arm `arm`'s link 3, the body that carries the gripper.
pub fn link3(arm: Arm) -> String {
    format!("{}_arm_link3", arm.name())
}

/// Pose of the finger plate in the finger body's frame (at the hinge, link-3 axes at angle 0).
fn plate_in_finger() -> Isometry3<f64> {
    // Tilted by the parallel opening toward the jaw, so that at that opening the hinge's
    // rotation (about −x) brings it parallel; its inner face passes through the hinge line.
    let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PARALLEL_OPENING);
    let [_, t, l] = FINGER_SIZE;
    let along = FINGER_START - HINGE_Z + l / 2.0;
    let centre = tilt * Vector3::new(0.0, t / 2.0, along);
    Isometry3::from_parts(Translation3::from(centre), tilt)
}

/// The finger's mass properties in its body frame.
fn finger_inertia_in_body() -> Inertia {
    let [x, y, z] = FINGER_SIZE;
    let m = FINGER_MASS;
    let local = Matrix3::from_diagonal(&Vector3::new(
        m * (y * y + z * z) / 12.0,
        m * (x * x + z * z) / 12.0,
        m * (x * x + y * y) / 12.0,
    ));
    let plate = plate_in_finger();
    let r = plate.rotation.to_rotation_matrix();
    Inertia {
        mass: m,
        com: plate.translation.vector,
        inertia: r.matrix() * local * r.matrix().transpose(),
    }
}

/// Position of the finger's hinge in the link-3 frame.
fn hinge() -> Vector3<f64> {
    Vector3::new(0.0, JAW_GAP / 2.0, HINGE_Z)
}

/// The finger's inertia about its hinge axis, kg·m²: what the finger body adds to the servo's
/// rotor.
pub fn finger_hinge_inertia() -> f64 {
    let f = finger_inertia_in_body();
    let d = Vector3::new(0.0, f.com.y, f.com.z);
    f.inertia[(0, 0)] + f.mass * d.norm_squared()
}

/// Link 3 of each arm with the finger (at angle 0, in the link-3 frame) taken out, and its
/// URDF collision box replaced by the palm: the description the simulation is built from.
pub fn split_link3(desc: &mut Description) -> Result<(), String> {
    let mut finger = finger_inertia_in_body();
    finger.com += hinge();
    for arm in Arm::ALL {
        let name = link3(arm);
        let b = desc
            .body(&name)
            .map_err(|e| format!("the grippers need link 3: {e}"))?;
        let body = &mut desc.bodies[b];
        body.inertia = body.inertia.without(&finger).ok_or_else(|| {
            format!("`{name}` is too light to give a {FINGER_MASS} kg finger away")
        })?;
        let palm = Shape::Box {
            size: Vector3::new(0.026, PALM_WIDTH, PALM_LENGTH),
        };
        let mut found = false;
        for c in desc.collisions.iter_mut().filter(|c| c.body == b) {
            c.shape = palm.clone();
            c.placement = Isometry3::translation(0.0, 0.0, PALM_LENGTH / 2.0);
            found = true;
        }
        if !found {
            return Err(format!("`{name}` has no collision box to make the palm of"));
        }
    }
    Ok(())
}

/// MJCF text of `arm`'s gripper, to go inside its link-3 body: the fixed jaw and the finger's
/// body with its hinge (range, armature and damping from `config`), inertia and geom.
pub fn mjcf(arm: Arm, config: &SimConfig) -> String {
    let p = arm.name();
    let [w, t, l] = FINGER_SIZE;
    let [lo, hi] = config.gripper_range;
    let servo = &config.actuators.servo;
    let armature = (servo.gripper_inertia - finger_hinge_inertia()).max(0.0);
    let f = finger_inertia_in_body();
    let i = &f.inertia;
    let plate = plate_in_finger();
    let q = plate.rotation.quaternion();
    let c = plate.translation.vector;
    let h = hinge();
    let mut xml = String::new();
    let _ = writeln!(
        xml,
        "<geom name=\"{p}_jaw_collision\" type=\"box\" size=\"{} {} {}\" pos=\"0 {} {}\" \
         contype=\"1\" conaffinity=\"0\" {PAD_CONTACT}/>",
        w / 2.0,
        t / 2.0,
        l / 2.0,
        -(JAW_GAP + t) / 2.0,
        FINGER_START + l / 2.0,
    );
    let _ = writeln!(
        xml,
        "<body name=\"{p}_finger\" pos=\"{} {} {}\">",
        h.x, h.y, h.z
    );
    let _ = writeln!(
        xml,
        "  <joint name=\"{p}_finger_joint\" type=\"hinge\" axis=\"-1 0 0\" range=\"{lo} {hi}\" \
         limited=\"true\" armature=\"{armature:e}\" damping=\"{}\" solreflimit=\"0.002 1\"/>",
        servo.gripper_damping
    );
    let _ = writeln!(
        xml,
        "  <inertial pos=\"{} {} {}\" mass=\"{}\" fullinertia=\"{:e} {:e} {:e} {:e} {:e} {:e}\"/>",
        f.com.x,
        f.com.y,
        f.com.z,
        f.mass,
        i[(0, 0)],
        i[(1, 1)],
        i[(2, 2)],
        i[(0, 1)],
        i[(0, 2)],
        i[(1, 2)]
    );
    let _ = writeln!(
        xml,
        "  <geom name=\"{p}_finger_collision\" type=\"box\" size=\"{} {} {}\" pos=\"{} {} {}\" \
         quat=\"{} {} {} {}\" contype=\"1\" conaffinity=\"0\" {PAD_CONTACT}/>",
        w / 2.0,
        t / 2.0,
        l / 2.0,
        c.x,
        c.y,
        c.z,
        q.w,
        q.i,
        q.j,
        q.k
    );
    let _ = writeln!(xml, "</body>");
    xml
}

/// The finger motors, right then left, after the joints' motors: torque sources limited to
/// the servo's torque limit.
pub fn actuators(config: &SimConfig) -> String {
    let limit = torque_limit(config);
    let mut xml = String::new();
    for arm in Arm::ALL {
        let _ = writeln!(
            xml,
            "    <motor name=\"{}\" joint=\"{}\" ctrlrange=\"{} {limit}\"/>",
            finger_body(arm),
            finger_joint(arm),
            -limit
        );
    }
    xml
}

/// The most torque a finger motor gives, N·m: the gripper servo's current limit or its stall
/// torque, whichever is lower (about 1 N·m; the grip force on a cube held at the finger's
/// middle is then about 1 / 0.03 ≈ 33 N).
pub fn torque_limit(config: &SimConfig) -> f64 {
    let s = crate::actuators::Servo::gripper(&config.actuators.servo);
    s.torque_limit.min(s.stall_torque)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A finger of the gripper's inertia, integrated semi-implicitly, optionally held at
    /// `stop` (an object it cannot pass).
    fn run(
        g: &IdealGripper,
        r: &mut Reference,
        (q, qd): &mut (f64, f64),
        target: f64,
        ticks: usize,
        stop: Option<f64>,
    ) -> (f64, f64) {
        let dt = 0.0005;
        let (mut peak, mut tau) = (*q, 0.0);
        for _ in 0..ticks {
            tau = g.torque(r, target, *q, *qd, dt);
            *qd += tau / g.inertia * dt;
            *q += *qd * dt;
            if let Some(s) = stop {
                if *q < s {
                    (*q, *qd) = (s, 0.0);
                }
            }
            peak = peak.max(*q);
        }
        (peak, tau)
    }

    #[test]
    fn the_ideal_gripper_reaches_its_target_at_its_speed_and_squeezes_without_winding_up() {
        let config = SimConfig::ideal();
        let g = IdealGripper::new(&config);
        assert!(
            (g.acceleration - 0.5 * 1.0 / 0.00151).abs() < 1.0,
            "{}",
            g.acceleration
        );
        let mut r = Reference::at(0.0);
        let mut finger = (0.0, 0.0);
        // Free: 10 rad/s once accelerated, on the target without overshoot.
        run(&g, &mut r, &mut finger, 1.0, 100, None);
        let before = finger.0;
        run(&g, &mut r, &mut finger, 1.0, 20, None);
        assert!(
            ((finger.0 - before) / 0.01 - 10.0).abs() < 0.1,
            "{finger:?}"
        );
        // (The position loop's lag when the braking ends: measured 2.0 mrad.)
        let (peak, _) = run(&g, &mut r, &mut finger, 1.0, 400, None);
        assert!(
            peak < 1.0 + 3e-3 && (finger.0 - 1.0).abs() < 1e-6,
            "{peak} {finger:?}"
        );
        // Closing on an object at 0.35: held there, squeezed with the torque limit, the
        // reference just that torque's worth ahead.
        let (_, tau) = run(&g, &mut r, &mut finger, 0.0, 400, Some(0.35));
        assert!((tau + g.torque_limit).abs() < 1e-9, "{tau}");
        assert!((r.q - (0.35 - g.torque_limit / g.kp)).abs() < 1e-9, "{r:?}");
        // Told to open, it pulls away at once.
        let tau = g.torque(&mut r, 1.0, 0.35, 0.0, 0.0005);
        assert!(tau > 0.0, "{tau}");
    }
}
