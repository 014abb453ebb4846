//! Per-joint limits the robot side enforces. The values come from the robot description (URDF)
//! and the per-robot configuration, never from code.

use crate::NUM_JOINTS;

/// Limits of every joint, in message joint order.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimits {
    /// Lowest allowed position, rad.
    pub q_min: [f64; NUM_JOINTS],
    /// Highest allowed position, rad.
    pub q_max: [f64; NUM_JOINTS],
    /// Largest velocity magnitude, rad/s.
    pub qd_max: [f64; NUM_JOINTS],
    /// Largest torque magnitude, N·m.
    pub tau_max: [f64; NUM_JOINTS],
    /// Largest position gain a command may carry, N·m/rad.
    pub kp_max: [f64; NUM_JOINTS],
    /// Largest velocity gain a command may carry, N·m·s/rad.
    pub kd_max: [f64; NUM_JOINTS],
}

/// The robot description lacks joints of the LCM joint order.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the robot description has no joint for message joints {names:?}")]
pub struct MissingJoints {
    pub names: Vec<&'static str>,
}

/// Largest gains a command may carry, by joint group: leg motors (the MIT-protocol range of
/// the Go1/CubeMars class is 0..500 N·m/rad and 0..5 N·m·s/rad at the motor; the runtime allows
/// up to 20 for the damping of a stiff stance) and arm servos (XC330, whose effort is 0.9 N·m).
const KP_MAX_LEG: f64 = 500.0;
const KD_MAX_LEG: f64 = 20.0;
const KP_MAX_ARM: f64 = 50.0;
const KD_MAX_ARM: f64 = 2.0;

impl JointLimits {
    /// The limits of the robot description (URDF position, velocity and effort limits), with
    /// the gain limits of the joint group (legs: message joints 0..11, arms 12..17). Every one
    /// of the 18 message joints must be in the description.
    pub fn from_description(
        desc: &locoman_description::Description,
    ) -> Result<JointLimits, MissingJoints> {
        let mut l = JointLimits::symmetric(0.0, 0.0, 0.0, 0.0, 0.0);
        let mut seen = [false; NUM_JOINTS];
        for j in desc.bodies.iter().filter_map(|b| b.joint.as_ref()) {
            let i = j.message_index;
            if i >= NUM_JOINTS {
                continue;
            }
            seen[i] = true;
            l.q_min[i] = j.limits.lower;
            l.q_max[i] = j.limits.upper;
            l.qd_max[i] = j.limits.velocity;
            l.tau_max[i] = j.limits.effort;
            let leg = i < 12;
            l.kp_max[i] = if leg { KP_MAX_LEG } else { KP_MAX_ARM };
            l.kd_max[i] = if leg { KD_MAX_LEG } else { KD_MAX_ARM };
        }
        let missing: Vec<&'static str> = (0..NUM_JOINTS)
            .filter(|&i| !seen[i])
            .map(|i| locoman_types::joints::NAMES[i])
            .collect();
        if missing.is_empty() {
            Ok(l)
        } else {
            Err(MissingJoints { names: missing })
        }
    }

    /// The same limits on every joint: positions in ±`q`, and the given maxima (for tests and
    /// simple fixtures).
    pub fn symmetric(q: f64, qd_max: f64, tau_max: f64, kp_max: f64, kd_max: f64) -> JointLimits {
        JointLimits {
            q_min: [-q; NUM_JOINTS],
            q_max: [q; NUM_JOINTS],
            qd_max: [qd_max; NUM_JOINTS],
            tau_max: [tau_max; NUM_JOINTS],
            kp_max: [kp_max; NUM_JOINTS],
            kd_max: [kd_max; NUM_JOINTS],
        }
    }

    /// Checks that the limits themselves make sense: finite, ordered, non-negative maxima.
    /// Returns the first offending joint index and what is wrong with it.
    pub fn validate(&self) -> Result<(), (usize, &'static str)> {
        for i in 0..NUM_JOINTS {
            let all = [
                self.q_min[i],
                self.q_max[i],
                self.qd_max[i],
                self.tau_max[i],
                self.kp_max[i],
                self.kd_max[i],
            ];
            if all.iter().any(|v| !v.is_finite()) {
                return Err((i, "a limit is not finite"));
            }
            if self.q_min[i] >= self.q_max[i] {
                return Err((i, "q_min is not below q_max"));
            }
            if all[2..].iter().any(|v| *v < 0.0) {
                return Err((i, "a maximum is negative"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_come_from_the_urdf_for_every_message_joint() {
        let l =
            JointLimits::from_description(&locoman_description::Description::locoman()).unwrap();
        assert_eq!(l.validate(), Ok(()));
        // FR calf and the right arm's j1 (DESIGN §5, appendix A).
        assert_eq!(
            (l.q_min[2], l.q_max[2], l.tau_max[2]),
            (-2.818, -0.888, 35.55)
        );
        assert!((l.q_max[12] - l.q_min[12] - 280f64.to_radians()).abs() < 1e-3);
    }

    #[test]
    fn a_description_without_the_arms_is_refused_by_name() {
        let urdf = locoman_description::LOCOMAN_URDF;
        let mut desc = locoman_description::Description::from_urdf_str(urdf).unwrap();
        desc.bodies
            .retain(|b| b.joint.as_ref().is_none_or(|j| j.message_index < 12));
        let e = JointLimits::from_description(&desc).unwrap_err();
        assert_eq!(e.names.len(), 6);
        assert!(e.to_string().contains("FR_arm_j1"), "{e}");
    }
}
