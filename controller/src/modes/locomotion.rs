//! LOCOMOTION: trotting with the grippers stowed. The operator's velocity, shaped by
//! [`CommandShaper`], moves the desired torso; the gait ([`GaitScheduler`]) decides which feet
//! swing, each along a swing reference to its Raibert foothold, laid out around the hips and
//! moved under the weight's measured offset ([`crate::load_centre`]). A stance request lets
//! every leg step once more, around its place in the stand pose, then stance follows. A foot's
//! normal force ramps in after touch-down and out before lift-off with the gait's contact
//! expectation.

#![allow(non_snake_case)] // R as in the equations

use locoman_types::modes::{FsmId, ModeId};
use nalgebra::{Rotation3, Vector3};

use super::{Drive, Mode, ModeHooks, Request, Stance, Step, TaskStack, TickContext, Traits};
use crate::config::ControllerConfig;
use crate::estimation::EstimatorKind;
use crate::gait::{
    raibert_foothold, swing_reference, CommandShaper, Event, GaitScheduler, LegPhase,
};
use locoman_types::locoman::joint_command_t;

/// Trotting.
#[derive(Debug, Clone, PartialEq)]
pub struct Locomotion {
    /// Desired torso position (world) and heading.
    pub p_des: Vector3<f64>,
    pub yaw_des: f64,
    /// Where each foot left the ground (world), for its swing.
    pub lift_off: [Vector3<f64>; 4],
    /// A stance request arrived: the gait is finishing its swings.
    pub stopping: bool,
    /// Swing apex of each leg, m: `gait.swing_height`, or `manipulation.loco_swing_height`
    /// for `low_leg`; taken from the configuration at each lift-off, so that a change made
    /// while trotting applies from each leg's next swing on.
    pub swing_height: [f64; 4],
    /// The leg that swings `manipulation.loco_swing_height` high (loco-manipulation's front
    /// leg under the working arm).
    pub low_leg: Option<usize>,
    pub gait: GaitScheduler,
    pub shaper: CommandShaper,
}

impl Locomotion {
    pub const TRAITS: Traits = Traits {
        id: FsmId::Locomotion,
        estimator: EstimatorKind::Kalman,
        keeps_estimate: true,
        commands_torque: true,
        wbic: true,
        arms_on_entry: false,
    };

    /// Trotting from a torso held at `p_des` with heading `yaw_des`, the gait starting now and
    /// the velocity command from zero.
    pub fn enter(cfg: &ControllerConfig, p_des: Vector3<f64>, yaw_des: f64) -> Locomotion {
        let mut gait = GaitScheduler::new(&cfg.gait);
        gait.start();
        Locomotion {
            p_des,
            yaw_des,
            lift_off: [Vector3::zeros(); 4],
            stopping: false,
            swing_height: [cfg.gait.swing_height; 4],
            low_leg: None,
            gait,
            shaper: CommandShaper::new(&cfg.command),
        }
    }

    fn stop(&mut self) {
        if !self.stopping {
            self.stopping = true;
            self.gait.request_stop();
        }
    }
}

impl ModeHooks for Locomotion {
    fn traits(&self) -> Traits {
        Locomotion::TRAITS
    }

    fn contact_plan(&self) -> [f64; 4] {
        std::array::from_fn(|k| self.gait.contact_plan(k))
    }

    fn request(&mut self, req: ModeId, _: &TickContext<'_>) -> Request {
        match req {
            ModeId::Locomotion => Request::Done,
            ModeId::SingleFootManipulation
            | ModeId::SingleGripperManipulation
            | ModeId::BimanualManipulation
            | ModeId::LocoManipulation => {
                Request::Refuse("every switch passes through stance: request stance first")
            }
            // Stance follows in `finish` once the gait has stopped.
            _ => {
                self.stop();
                Request::Wait
            }
        }
    }

    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        _: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step {
        let step = self.gait_step(ctx, tasks, ModeId::Locomotion);
        tasks.stowed_arms();
        step
    }

    /// Stance once the gait has stopped after a stance request.
    fn finish(&mut self, ctx: &mut TickContext<'_>, _: &mut joint_command_t) -> Option<Mode> {
        (self.stopping && !self.gait.is_stepping()).then(|| Mode::Stance(Stance::enter(ctx, false)))
    }
}

impl Locomotion {
    /// Whether a stance request has stopped the gait (its swings are over).
    pub fn stopped(&self) -> bool {
        self.stopping && !self.gait.is_stepping()
    }

    /// Asks the gait to stop (every leg steps once more, around its place in the stand pose).
    pub fn request_stop(&mut self) {
        self.stop();
    }

    /// One tick of the trot: the torso's and the swing feet's tasks (the caller adds the
    /// arms'), driven with the gains of `gains`.
    pub fn gait_step(
        &mut self,
        ctx: &mut TickContext<'_>,
        tasks: &mut TaskStack,
        gains: ModeId,
    ) -> Step {
        let (cfg, dt, est, legs) = (ctx.cfg, ctx.dt, ctx.estimate, ctx.legs);
        let R = est.orientation;
        let yaw = est.orientation.euler_angles().2;
        let v = ctx.user.velocity;
        let target = if self.stopping {
            [0.0; 3]
        } else {
            [v[0], v[1], v[2]]
        };
        let cmd = match self.shaper.update(target, dt) {
            Ok(c) => c,
            Err(_) => self.shaper.output(),
        };
        self.gait.set_period(cfg.gait.period);
        self.gait.step(dt);
        let events = self.gait.events();
        let (sy, cy) = self.yaw_des.sin_cos();
        let v_world = Vector3::new(cy * cmd[0] - sy * cmd[1], sy * cmd[0] + cy * cmd[1], 0.0);
        self.p_des += v_world * dt;
        self.yaw_des += cmd[2] * dt;
        // Keep the desired position within reach of the estimate (no wind-up).
        for a in 0..2 {
            self.p_des[a] = self.p_des[a].clamp(est.position[a] - 0.03, est.position[a] + 0.03);
        }
        self.p_des.z = cfg.fsm.nominal_height + ctx.user.torso_offset[2];
        tasks.torso_position(self.p_des, v_world).torso_orientation(
            *Rotation3::from_euler_angles(0.0, 0.0, self.yaw_des).matrix(),
            Vector3::new(0.0, 0.0, cmd[2]),
        );
        let stance = self.gait.stance();
        // Safety: a stance foot far from where it stands in the stand pose means the legs are
        // losing the robot (a slip, a stumble): stop (every leg steps once more, around its
        // stand-pose place), back to stance.
        let max_offset = cfg.fsm.max_foot_offset;
        let feet_ok = (0..4).all(|k| {
            !stance[k]
                || (legs.foot_position[k] - ctx.posture.nominal_feet[k])
                    .xy()
                    .norm()
                    <= max_offset
        });
        let mut note = None;
        if !feet_ok && !self.stopping {
            self.stop();
            note = Some("stance foot beyond fsm.max_foot_offset from its stand position: stopping");
        }
        // Zero until stance has measured the weight (never with `gait.load_centre_time` 0).
        let shift = ctx.posture.load.foothold_shift();
        let mut swings = [None; 4];
        for (k, event) in events.iter().enumerate() {
            if matches!(event, Some(Event::LiftOff)) {
                self.lift_off[k] = est.position + R * legs.foot_position[k];
                self.swing_height[k] = if self.low_leg == Some(k) {
                    cfg.manipulation.loco_swing_height
                } else {
                    cfg.gait.swing_height
                };
            }
            if let LegPhase::Swing { progress } = self.gait.phase(k) {
                // Around the hip, moved under the measured weight (crate::load_centre); the
                // last step of a stop lands around the foot's place in the stand pose, so the
                // stance that follows stands on its usual support.
                let reference = if self.gait.is_stopping() {
                    ctx.posture.nominal_feet[k]
                } else {
                    legs.hips()[k]
                };
                let hip = est.position + R * (reference + shift);
                let end = raibert_foothold(
                    &cfg.gait,
                    hip,
                    yaw,
                    est.velocity,
                    v_world,
                    cmd[2],
                    self.gait.swing_time_left(k),
                    self.gait.stance_duration(),
                    0.0,
                );
                swings[k] = Some(swing_reference(
                    self.lift_off[k],
                    end,
                    self.swing_height[k],
                    progress,
                    self.gait.swing_duration(),
                ));
            }
        }
        tasks.swing_feet(&swings);
        // A foot's load ramps in after touch-down and out before lift-off with the gait's
        // contact expectation (0.5 at the event, 1 a contact ramp later), so forces and
        // torques move between feet over several ticks.
        let load =
            std::array::from_fn(|k| (2.0 * (self.gait.contact_plan(k) - 0.5)).clamp(0.05, 1.0));
        Step {
            drive: Drive::Wbic {
                gains,
                stance,
                knees: [false; 2],
                load,
                // Closed: the grippers are stowed.
                grippers: [0.0; 2],
            },
            next: None,
            note,
        }
    }
}
