//! The MuJoCo backend of the LocoMan robot-side runtime (the sim-bridge).
//!
//! [`MujocoBackend`] implements `locoman_robot::backend::Backend` with a MuJoCo simulation of
//! the robot, built from the same URDF as the controller's model ([`model::locoman_mjcf`]): the
//! runtime reads sensors, runs its PD law and safety, writes torques and steps the physics by
//! one servo period, exactly as it drives the hardware. What only a simulator knows (true base
//! pose and twist, contact forces, where the feet, the grippers and the scene's objects are)
//! comes out of [`Backend::ground_truth`] for `LOCOMAN_SIM_TRUTH`, never through the sensors.
//! The grippers are real mechanisms, a jaw and a finger with contacts ([`gripper`]), and the
//! world can hold a cube on a table to grasp ([`scene`], [`Scene`]).
//!
//! - [`SimConfig`]: two profiles. [`SimConfig::ideal`] is the exact simulation (perfect
//!   sensors, torque sources, no randomisation); [`SimConfig::realistic`]`(seed)` (the
//!   default, seed 1) adds the real robot's sensor models ([`sensors`]: noise, biases, drift,
//!   quantisation, sample rates, per-channel latency), actuator models ([`actuators`]: the
//!   Go1 torque–speed envelope, gearbox friction, motor strength, the arms and grippers as
//!   position-controlled Dynamixels) and a per-seed randomisation ([`randomize`]: trunk mass
//!   and CoM, floor friction and damping, latencies, biases) whose drawn values are a
//!   [`Realization`]. A TOML file picks a profile and overrides any value
//!   ([`SimConfig::from_toml_str`]). Every parameter and its source: docs/SIMULATION.md.
//! - [`MujocoBackend`]: the backend, plus `reset`, `set_state`, `push` /
//!   `apply_base_impulse` for robustness tests, `time_us`, and access to the MuJoCo model and
//!   data.
//! - [`snapshot()`]: a PNG of the current state, rendered offscreen (EGL); [`SnapshotAt`]: one
//!   taken at a given time of a run, without changing it.
//!
//! Nothing in `read`, `write`, `step` or `ground_truth` allocates (a test counts). A
//! simulation that blows up returns `BackendError::Diverged` from then on, until a reset.
//!
//! MuJoCo writes its warnings to `MUJOCO_LOG.TXT` in the working directory unless the program
//! routes them elsewhere first (`mujoco_rs::logging::install_logging_hook`, before any
//! simulation exists).
//!
//! ```
//! use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
//! use locoman_sim::{InitialPose, MujocoBackend, SimConfig};
//!
//! let config = SimConfig { initial_pose: InitialPose::Standing, ..SimConfig::ideal() };
//! let mut sim = MujocoBackend::new(config).unwrap();
//! assert_eq!(sim.servo_period_us(), 500);
//! let (mut s, mut cmd) = (Sensors::default(), ActuatorCommand::default());
//! sim.read(&mut s).unwrap();
//! let hold = s.q;
//! for _ in 0..10 {
//!     // What the runtime does each servo tick, with a joint PD holding the start pose.
//!     sim.read(&mut s).unwrap();
//!     for k in 0..18 {
//!         cmd.tau[k] = 30.0 * (hold[k] - s.q[k]) - 1.0 * s.qd[k];
//!     }
//!     sim.write(&cmd).unwrap();
//!     sim.step().unwrap();
//! }
//! assert_eq!(sim.time_us(), 5000);
//! ```
//!
//! The simulated world alone ([`mjcf::World`], re-exported with the robot's MJCF generation
//! from `locoman-description`, which owns the URDF):
//!
//! ```
//! use locoman_sim::mjcf::World;
//!
//! let xml = World::default().to_mjcf("<body pos='0 0 0.5'><freejoint/><geom size='0.05'/></body>");
//! let model = mujoco_rs::prelude::MjModel::from_xml_string(&xml).unwrap();
//! assert_eq!(model.ffi().nq, 7);
//! ```

pub mod actuators;
pub mod backend;
pub mod config;
pub mod emulator;
pub mod gripper;
pub mod model;
pub mod noise;
pub mod randomize;
pub mod replay;
pub mod scene;
pub mod sensors;
pub mod snapshot;
pub mod video;
pub mod viewer;

pub use backend::MujocoBackend;
pub use config::{
    ActuatorConfig, ArmDrive, ChannelTicks, GripperDrive, InitialPose, Profile, Push,
    RandomizeConfig, Scene, SensorConfig, ServoConfig, SimConfig,
};
pub use locoman_description::mjcf;
pub use randomize::Realization;
pub use snapshot::{snapshot, SnapshotAt};

#[doc(no_inline)]
pub use locoman_robot::backend::Backend;

/// Why the simulation could not be set up or rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A [`SimConfig`] field is out of range.
    #[error("sim config: `{field}` must be {allowed}")]
    Config {
        field: &'static str,
        allowed: &'static str,
    },
    /// A settings file could not be read as a [`SimConfig`] (its name, then why: the key
    /// and, for a parse error, the line).
    #[error("{origin}: {message}")]
    File { origin: String, message: String },
    /// The loaded libmujoco is not [`MUJOCO_VERSION`].
    #[error("{message}")]
    MujocoVersion { message: String },
    /// MuJoCo refused the generated MJCF.
    #[error("MuJoCo cannot compile the generated MJCF: {message}")]
    Mjcf { message: String },
    /// The compiled model is not laid out as the backend expects.
    #[error("unexpected MuJoCo model: {message}")]
    Model { message: String },
    /// Offscreen rendering failed (no usable EGL device, GL errors, file errors).
    #[error("snapshot: {message}")]
    Render { message: String },
}

/// The MuJoCo version the sim-bridge is built and tested against (the `mujoco` wheel pinned in
/// scripts/requirements.txt, matched by mujoco-rs 7.0.0).
pub const MUJOCO_VERSION: &str = "3.17.0";

/// Checks that the loaded libmujoco is [`MUJOCO_VERSION`].
pub fn check_mujoco_version() -> Result<(), String> {
    let found = mujoco_rs::mujoco_version();
    if found == MUJOCO_VERSION {
        Ok(())
    } else {
        Err(format!(
            "libmujoco {found} was loaded but {MUJOCO_VERSION} is required: run scripts/setup.sh"
        ))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn loaded_mujoco_is_the_pinned_version() {
        crate::check_mujoco_version().unwrap();
    }
}
