//! The joint limits the hardware process checks and commands against: the robot description's,
//! exactly as the runtime and `locoman-sim` use them.

use locoman_robot::limits::{JointLimits, MissingJoints};

/// Limits of every message joint from the description (`robot/description/locoman.urdf`).
pub fn description_limits() -> Result<JointLimits, MissingJoints> {
    JointLimits::from_description(&locoman_description::Description::locoman())
}
