//! The controller's operation modes and the other states of its state machine, one file each:
//! what a mode does on entry, on each tick and on a request to leave, its phased transitions
//! ([`Phases`]), its task stack ([`TaskStack`]) and WBIC gains table (its [`ModeId`]), the
//! estimator it reads, its stance set, contact loads and grippers. The controller core
//! (`crate::tick`) calls the hooks of [`Mode`] and never asks which mode it is in.
//!
//! The shape is that of Cheetah-Software's `FSM_State` (enter, run, check a transition,
//! transition, exit) and of copper-rs's task lifecycle (start, one bounded step, stop), with
//! the modes as structs in one enum dispatched by `match`: nothing is boxed, nothing allocates.
//!
//! ```text
//!            stance request                 done               locomotion request
//!  PASSIVE ─────────────────► STAND_UP ──────────► STANCE ◄──────────────────────► LOCOMOTION
//!     ▲  ▲                        │   (the robot is armed)   stance request: the gait   │
//!     │  └── robot side not ARMED ┴── any state ──────────   finishes its swings first  │
//!     │                                                                                 │
//!     └──── passive request ─── DAMPING ◄── safety check failed (tilt, non-finite values,
//!                                  │        QP failing, WBIC error, righting failed)
//!                                  └──── stance request: stand up again
//! ```
//!
//! STAND_UP starts with a self-righting when the trunk is not upright (on its back or side)
//! and returns to it when the trunk falls over during the rise ([`righting`]).
//!
//! Every transition between operating modes passes through stance. The manipulation modes
//! are entered from STANCE and left back to it the same way:
//!
//! ```text
//!  STANCE ──► SINGLE_FOOT_MANIPULATION (right or left)    entry and exit: [`manipulation`]
//!         ──► SINGLE_GRIPPER_MANIPULATION (right or left)
//!         ──► LOCO_MANIPULATION (right or left)           trot holding a gripper's orientation
//!         ──► BIMANUAL_MANIPULATION                       kneel on the rear calves, sit up: [`Bimanual`]
//! ```
//!
//! A request that is not allowed now is refused with a reason on the status, never half
//! executed: a manipulation mode asked for too soon after stance was entered
//! (`manipulation.min_dwell`), from a mode other than stance, or while a transition runs.

mod bimanual;
mod damping;
mod loco_manipulation;
mod locomotion;
pub mod manipulation;
mod passive;
mod phases;
pub mod righting;
mod single_foot;
mod single_gripper;
mod stance;
mod stand_up;
mod task_stack;
pub mod three_legged;

pub use bimanual::{Bimanual, BimanualConfig};
pub use damping::{Damping, DampingReason};
pub use loco_manipulation::LocoManipulation;
pub use locomotion::Locomotion;
pub use manipulation::ManipulationConfig;
pub use passive::Passive;
pub use phases::{Phase, Phases};
pub use single_foot::SingleFoot;
pub use single_gripper::SingleGripper;
pub use stance::{HandOver, Stance};
pub use stand_up::{Rise, StandUp, StaticStance};
pub use task_stack::{Reference, TaskStack};

use locoman_types::joints::Side;
use locoman_types::locoman::{joint_command_t, robot_state_t};
use locoman_types::modes::{FsmId, ModeId};
use nalgebra::{UnitQuaternion, Vector3};

use crate::config::ControllerConfig;
use crate::estimation::{BaseEstimate, EstimatorKind};
use crate::kinematics::LegKinematics;
use crate::reach::Reach;
use crate::user::UserInput;
use three_legged::{Stage, ThreeLegged};

/// What a mode sees of one tick.
#[derive(Debug)]
pub struct TickContext<'a> {
    pub cfg: &'a ControllerConfig,
    /// The robot state being answered.
    pub state: &'a robot_state_t,
    /// Time since the previous state, s.
    pub dt: f64,
    /// Leg kinematics at this state (trunk frame).
    pub legs: &'a LegKinematics,
    /// The estimate of the mode's estimator, valid when `estimate_ready`.
    pub estimate: &'a BaseEstimate,
    pub estimate_ready: bool,
    /// The operator input in force.
    pub user: &'a UserInput,
    /// The stand pose and what the robot does in it.
    pub posture: &'a mut Posture,
    /// The end-effector reach check of the manipulation modes.
    pub reach: &'a mut Reach,
}

/// The stand pose, where the feet are in it, and the static torques that hold a pose.
#[derive(Debug)]
pub struct Posture {
    /// Joint angles of the stand pose: the legs at `fsm.stand_pose`, the arms stowed.
    pub stand_pose: [f64; 18],
    /// Foot centres in the stand pose, trunk frame.
    pub nominal_feet: [Vector3<f64>; 4],
    pub statics: StaticStance,
    /// The weight's measured offset from the model's centre of mass, measured while the robot
    /// stands still in stance; the trot's footholds follow it.
    pub load: crate::load_centre::LoadCentre,
}

/// How the tick's joint command is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// The mode wrote the whole command.
    Joints,
    /// The WBIC, with the gains of `gains`, the feet in `stance` (and the knee pads in `knees`) carrying forces, each foot's
    /// normal force limited to `load` times `qp.fz_max`, the tasks of the stack, and the
    /// grippers' openings, rad.
    Wbic {
        gains: ModeId,
        stance: [bool; 4],
        /// Rear knee pads on the ground (RR, RL), carrying forces like stance feet.
        knees: [bool; 2],
        load: [f64; 4],
        grippers: [f64; 2],
    },
    /// A check of the mode failed: damp.
    Trip(DampingReason),
}

/// What one tick of a mode did.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub drive: Drive,
    /// The mode to continue in from the next tick (after this tick's command; for a WBIC
    /// mode, [`Mode::finish`] may name another).
    pub next: Option<Mode>,
    /// A message for the status's `last_error`.
    pub note: Option<&'static str>,
}

impl Step {
    fn joints() -> Step {
        Step {
            drive: Drive::Joints,
            next: None,
            note: None,
        }
    }

    fn trip(reason: DampingReason) -> Step {
        Step {
            drive: Drive::Trip(reason),
            ..Step::joints()
        }
    }
}

/// What became of an operator's mode request.
// The next mode by value, as in [`Mode`]: boxing it would allocate at the transition.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// Nothing more to do: forget it.
    Done,
    /// Not yet: ask again next tick (the mode may be preparing for it).
    Wait,
    /// Switch to `Mode` now; `done` says whether that fulfils the request.
    Enter(Mode, bool),
    /// Not allowed now: forget it, and say why on the status.
    Refuse(&'static str),
}

/// What the core needs to know of a mode beyond its hooks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Traits {
    /// The state as published (`controller_status_t.fsm_state`).
    pub id: FsmId,
    /// The estimator whose estimate the mode reads and publishes.
    pub estimator: EstimatorKind,
    /// Whether the estimate in use stays valid on entering the mode; if not, the estimator
    /// stops until a mode restarts it ([`Mode::restarts_estimator`]).
    pub keeps_estimate: bool,
    /// Whether the controller commands torques (the robot side must be armed).
    pub commands_torque: bool,
    /// Whether the WBIC drives the mode (its estimate is checked first: finite, not tilted).
    pub wbic: bool,
    /// Whether entering the mode sends an ARM.
    pub arms_on_entry: bool,
}

/// What a mode does: Cheetah-Software's `FSM_State` hooks. Each mode struct implements them
/// in its own file, overriding what it does and keeping the defaults (no such behaviour) for
/// the rest; [`Mode`] dispatches to them by `match` (static calls, no trait objects).
trait ModeHooks {
    /// The mode's fixed facts.
    fn traits(&self) -> Traits;

    /// Whether the mode restarts its estimator's world frame this tick (before it runs).
    fn restarts_estimator(&self) -> bool {
        false
    }

    /// How much each foot is expected in contact, 0..1 (for the contact estimate).
    fn contact_plan(&self) -> [f64; 4] {
        [1.0; 4]
    }

    /// Whether the contact plan is the contact, foot forces not consulted: the feet are set
    /// down slowly and stand still, and a lightly loaded stance foot (the front one of three,
    /// with the torso shifted back) reads too little force to count as standing.
    fn contact_is_planned(&self) -> bool {
        false
    }

    /// Whether to send an ARM with this tick's command.
    fn wants_arm(&self, _state: &robot_state_t) -> bool {
        false
    }

    /// Whether the robot side may still report not armed (just after the ARM).
    fn in_arm_grace(&self, _cfg: &ControllerConfig) -> bool {
        false
    }

    /// How far the mode's phased transition is, 1 when it has none running.
    fn transition_progress(&self) -> f64 {
        1.0
    }

    /// The side of a single-arm mode.
    fn side(&self) -> Option<Side> {
        None
    }

    /// The trunk's planned pitch (nose up), rad: the tilt check measures from it.
    fn planned_pitch(&self) -> f64 {
        0.0
    }

    /// Whether the rear knee pads stand in the front feet's places (contact slots 0 and 1)
    /// for the estimators: a kneeling robot with its front feet lifted.
    fn knee_contacts(&self) -> bool {
        false
    }

    /// An operator asks for `req` (never [`ModeId::Passive`]: [`Mode::request`] handles it).
    fn request(&mut self, req: ModeId, ctx: &TickContext<'_>) -> Request;

    /// One bounded step: the joint command (into `cmd`) or the WBIC's tasks (into `tasks`).
    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        cmd: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step;

    /// After the WBIC has filled `cmd`: the mode's last word on it, and the mode to continue
    /// in.
    fn finish(&mut self, _ctx: &mut TickContext<'_>, _cmd: &mut joint_command_t) -> Option<Mode> {
        None
    }
}

/// [`Mode`] and its dispatch, from one list of the mode structs: a new mode is one more entry
/// here (and its file).
macro_rules! modes {
    ($($(#[$doc:meta])* $variant:ident,)*) => {
        /// The state machine's state: one mode struct per state.
        // Held by value: boxing the stand-up would allocate at every transition into it.
        #[allow(clippy::large_enum_variant)]
        #[derive(Debug, Clone, PartialEq)]
        pub enum Mode {
            $($(#[$doc])* $variant($variant),)*
        }

        /// Calls a [`ModeHooks`] method of whichever mode `$mode` holds.
        macro_rules! dispatch {
            ($mode:expr, $m:ident => $call:expr) => {
                match $mode {
                    $(Mode::$variant($m) => $call,)*
                }
            };
        }
    };
}

modes! {
    /// No torque: the robot side damps (or stays passive).
    Passive,
    StandUp,
    Stance,
    Locomotion,
    SingleFoot,
    SingleGripper,
    LocoManipulation,
    Bimanual,
    /// A safety check failed; commands are disabled until a new stance request.
    Damping,
}

impl Mode {
    /// Whether an operator may ask for `mode` (the others come in a later version).
    pub const fn available(mode: ModeId) -> bool {
        matches!(
            mode,
            ModeId::Passive
                | ModeId::Stance
                | ModeId::Locomotion
                | ModeId::SingleFootManipulation
                | ModeId::SingleGripperManipulation
                | ModeId::LocoManipulation
                | ModeId::BimanualManipulation
        )
    }

    pub fn traits(&self) -> Traits {
        dispatch!(self, m => m.traits())
    }

    /// The state's `controller_status_t.FSM_*` code.
    pub fn code(&self) -> i8 {
        self.traits().id.code()
    }

    /// Whether the mode restarts its estimator's world frame this tick (before it runs).
    pub fn restarts_estimator(&self) -> bool {
        dispatch!(self, m => m.restarts_estimator())
    }

    /// How much each foot is expected in contact, 0..1 (for the contact estimate).
    pub fn contact_plan(&self) -> [f64; 4] {
        dispatch!(self, m => m.contact_plan())
    }

    /// Whether the contact plan is taken as the contact (foot forces not consulted).
    pub fn contact_is_planned(&self) -> bool {
        dispatch!(self, m => m.contact_is_planned())
    }

    /// Whether to send an ARM with this tick's command (the robot side takes one only once it
    /// has accepted a command, so a mode that needs it armed repeats it).
    pub fn wants_arm(&self, state: &robot_state_t) -> bool {
        dispatch!(self, m => m.wants_arm(state))
    }

    /// Whether the robot side may still report not armed (just after the ARM).
    pub fn in_arm_grace(&self, cfg: &ControllerConfig) -> bool {
        dispatch!(self, m => m.in_arm_grace(cfg))
    }

    /// The trunk's planned pitch (nose up), rad: the tilt check measures from it.
    pub fn planned_pitch(&self) -> f64 {
        dispatch!(self, m => m.planned_pitch())
    }

    /// Whether the rear knee pads stand in the front feet's contact slots for the estimators.
    pub fn knee_contacts(&self) -> bool {
        dispatch!(self, m => m.knee_contacts())
    }

    /// The side of a single-arm mode (`controller_status_t.side`).
    pub fn side(&self) -> Option<Side> {
        dispatch!(self, m => m.side())
    }

    /// `controller_status_t.transition_progress`: how far the mode's phased transition is,
    /// 1 when it has none running.
    pub fn transition_progress(&self) -> f64 {
        dispatch!(self, m => m.transition_progress())
    }

    /// An operator asks for `req` (Cheetah's check-transition). Passive is granted from every
    /// mode at once.
    pub fn request(&mut self, req: ModeId, ctx: &TickContext<'_>) -> Request {
        if req == ModeId::Passive {
            return Request::Enter(Mode::Passive(Passive), true);
        }
        dispatch!(self, m => m.request(req, ctx))
    }

    /// One tick: the joint command (into `cmd`) or the WBIC's tasks (into `tasks`).
    pub fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        cmd: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step {
        dispatch!(self, m => m.run(ctx, cmd, tasks))
    }

    /// After the WBIC has filled `cmd`: the mode's last word on it, and the mode to continue
    /// in.
    pub fn finish(&mut self, ctx: &mut TickContext<'_>, cmd: &mut joint_command_t) -> Option<Mode> {
        dispatch!(self, m => m.finish(ctx, cmd))
    }
}

/// From PASSIVE or DAMPING every request but passive stands the robot up first; a locomotion
/// request stays pending until stance; a manipulation request is refused (stand up first).
fn stand_up_first(req: ModeId, ctx: &TickContext<'_>) -> Request {
    if !matches!(req, ModeId::Stance | ModeId::Locomotion) {
        return Request::Refuse("a manipulation mode is entered from stance: request stance first");
    }
    Request::Enter(
        Mode::StandUp(StandUp::enter(ctx.cfg, ctx.state)),
        req == ModeId::Stance,
    )
}

/// PASSIVE and DAMPING: no torque, no estimate.
const fn passive_traits(id: FsmId) -> Traits {
    Traits {
        id,
        estimator: EstimatorKind::Kalman,
        keeps_estimate: false,
        commands_torque: false,
        wbic: false,
        arms_on_entry: false,
    }
}

/// The trunk orientation the IMU reports (body to world).
fn imu_orientation(state: &robot_state_t) -> UnitQuaternion<f64> {
    let q = state.imu_quat;
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// A three-legged mode's answer to a request: stance starts the exit from HOLD; anything else
/// is refused with the reason (every switch passes through stance, and none during a
/// transition).
fn three_legged_request(
    legs: &mut ThreeLegged,
    req: ModeId,
    own: ModeId,
    ctx: &TickContext<'_>,
) -> Request {
    match req {
        ModeId::Stance if legs.leaving() => Request::Done,
        ModeId::Stance if legs.stage == Stage::Hold => {
            legs.leave(ctx);
            Request::Done
        }
        ModeId::Stance => Request::Refuse(
            "stance request during the entry transition refused: ask again when it is over",
        ),
        m if m == own && ctx.user.side == legs.side && !legs.leaving() => Request::Done,
        _ if legs.in_transition() => {
            Request::Refuse("mode request during a transition refused: ask again when it is over")
        }
        _ => Request::Refuse("every switch passes through stance: request stance first"),
    }
}
