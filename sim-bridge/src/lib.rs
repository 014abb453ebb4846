//! The MuJoCo backend of the LocoMan robot-side runtime (the sim-bridge).
//!
//! It will speak exactly the channels of the real robot, with the simulated robot built from
//! the same URDF as the controller's model. Today it provides the simulated world every model is
//! placed in ([`mjcf::World`], re-exported with the robot's MJCF generation from
//! `locoman-description`, which owns the URDF) and the check that the MuJoCo library found at
//! build time is the one this crate was written for ([`check_mujoco_version`]).
//!
//! ```
//! use locoman_sim::mjcf::World;
//!
//! let xml = World::default().to_mjcf("<body pos='0 0 0.5'><freejoint/><geom size='0.05'/></body>");
//! let model = mujoco_rs::prelude::MjModel::from_xml_string(&xml).unwrap();
//! assert_eq!(model.ffi().nq, 7);
//! ```

pub use locoman_description::mjcf;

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
