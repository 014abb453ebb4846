//! The devices' reports in `robot_state_t` (`device_*`, version 2) in words, for every program
//! that shows them: the robot-side process when it stops on a fault, the controller's log and
//! progress line, the operator's teleop screen.
//!
//! ```
//! use locoman_types::devices::Device;
//! use locoman_types::locoman::robot_state_t as rs;
//!
//! let mut state = rs::default();
//! let arms = rs::DEVICE_ARMS as usize;
//! state.device_kind[arms] = rs::DEVICE_KIND_DYNAMIXEL;
//! state.device_status[arms] = rs::DEVICE_STATUS_FAULT;
//! state.device_fault[arms] = rs::DEVICE_FAULT_UNIT_SILENT;
//! state.device_unit[arms] = 16;
//! assert_eq!(
//!     Device::of(&state, arms).to_string(),
//!     "arms (Dynamixel): FAULT, unit stopped answering (FL_arm_j2)"
//! );
//! ```

use std::fmt;

use crate::joints;
use crate::locoman::robot_state_t as rs;

/// Name of a device slot (`DEVICE_LEGS`, `DEVICE_ARMS`, `DEVICE_IMU`).
pub fn slot_name(slot: usize) -> &'static str {
    match slot {
        s if s == rs::DEVICE_LEGS as usize => "legs",
        s if s == rs::DEVICE_ARMS as usize => "arms",
        s if s == rs::DEVICE_IMU as usize => "IMU",
        _ => "unknown slot",
    }
}

/// Name of a `DEVICE_KIND_*`.
pub fn kind_name(kind: i8) -> &'static str {
    match kind {
        rs::DEVICE_KIND_NONE => "none",
        rs::DEVICE_KIND_SIM => "simulation",
        rs::DEVICE_KIND_GO1_UDP => "Go1 UDP",
        rs::DEVICE_KIND_MIT_CAN => "MIT CAN",
        rs::DEVICE_KIND_DYNAMIXEL => "Dynamixel",
        _ => "unknown kind",
    }
}

/// Name of a `DEVICE_STATUS_*`.
pub fn status_name(status: i8) -> &'static str {
    match status {
        rs::DEVICE_STATUS_OK => "ok",
        rs::DEVICE_STATUS_DEGRADED => "degraded",
        rs::DEVICE_STATUS_FAULT => "FAULT",
        _ => "unknown status",
    }
}

/// A `DEVICE_FAULT_*` in words.
pub fn fault_reason(fault: i8) -> &'static str {
    match fault {
        rs::DEVICE_FAULT_NONE => "no fault",
        rs::DEVICE_FAULT_LOST => "replies missing",
        rs::DEVICE_FAULT_LATE => "replies late",
        rs::DEVICE_FAULT_CRC => "checksum errors",
        rs::DEVICE_FAULT_MALFORMED => "malformed replies",
        rs::DEVICE_FAULT_UNIT_SILENT => "unit stopped answering",
        rs::DEVICE_FAULT_OVERLOAD => "overload",
        rs::DEVICE_FAULT_OVERHEATING => "overheating",
        rs::DEVICE_FAULT_VOLTAGE => "input voltage out of range",
        rs::DEVICE_FAULT_ENCODER => "encoder error",
        rs::DEVICE_FAULT_ELECTRICAL => "electrical shock",
        rs::DEVICE_FAULT_BATTERY => "battery low",
        rs::DEVICE_FAULT_OUT_OF_LIMITS => "joint outside its limits",
        rs::DEVICE_FAULT_WRONG_DEVICE => "unexpected device or model",
        rs::DEVICE_FAULT_POWER_PROTECT => "power protection cut torques",
        _ => "unknown fault",
    }
}

/// Name of a `device_unit`: a joint, a gripper, or `None` for the whole device.
pub fn unit_name(unit: i16) -> Option<&'static str> {
    match unit {
        u if (0..joints::NUM_JOINTS as i16).contains(&u) => Some(joints::NAMES[u as usize]),
        rs::UNIT_GRIPPER_RIGHT => Some("right gripper"),
        rs::UNIT_GRIPPER_LEFT => Some("left gripper"),
        _ => None,
    }
}

/// Names of the `DEVICE_COUNT_*` counters, in index order.
pub const COUNTER_NAMES: [&str; rs::NUM_DEVICE_COUNTERS as usize] = [
    "cycles",
    "lost",
    "late",
    "crc",
    "malformed",
    "unit errors",
    "recoveries",
    "clamped",
];

/// One slot's report, as `Display`: `"<slot> (<kind>): <status>[, <reason> (<unit>)]"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Device {
    pub slot: usize,
    pub kind: i8,
    pub status: i8,
    pub fault: i8,
    pub unit: i16,
    pub counters: [i64; rs::NUM_DEVICE_COUNTERS as usize],
}

impl Device {
    /// Slot `slot` of `state` (`slot` < `NUM_DEVICES`; others read as an empty slot).
    pub fn of(state: &rs, slot: usize) -> Device {
        let at = slot.min(rs::NUM_DEVICES as usize - 1);
        let valid = slot < rs::NUM_DEVICES as usize;
        Device {
            slot,
            kind: if valid {
                state.device_kind[at]
            } else {
                rs::DEVICE_KIND_NONE
            },
            status: if valid {
                state.device_status[at]
            } else {
                rs::DEVICE_STATUS_OK
            },
            fault: if valid {
                state.device_fault[at]
            } else {
                rs::DEVICE_FAULT_NONE
            },
            unit: if valid { state.device_unit[at] } else { -1 },
            counters: if valid {
                state.device_counters[at]
            } else {
                [0; 8]
            },
        }
    }

    /// Every slot of `state` that holds a device.
    pub fn all(state: &rs) -> impl Iterator<Item = Device> + '_ {
        (0..rs::NUM_DEVICES as usize)
            .map(move |slot| Device::of(state, slot))
            .filter(|d| d.kind != rs::DEVICE_KIND_NONE)
    }

    /// Whether the device reports anything but OK.
    pub fn is_unhealthy(&self) -> bool {
        self.status != rs::DEVICE_STATUS_OK
    }

    /// The non-zero error counters (all but cycles), as `"lost 3, crc 1"`.
    pub fn error_counts(&self) -> impl fmt::Display + '_ {
        ErrorCounts(self)
    }
}

impl fmt::Display for Device {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}): {}",
            slot_name(self.slot),
            kind_name(self.kind),
            status_name(self.status)
        )?;
        if self.fault != rs::DEVICE_FAULT_NONE {
            write!(f, ", {}", fault_reason(self.fault))?;
            if let Some(unit) = unit_name(self.unit) {
                write!(f, " ({unit})")?;
            }
        }
        Ok(())
    }
}

struct ErrorCounts<'a>(&'a Device);

impl fmt::Display for ErrorCounts<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for (i, &n) in self.0.counters.iter().enumerate().skip(1) {
            if n != 0 {
                write!(
                    f,
                    "{}{} {n}",
                    if first { "" } else { ", " },
                    COUNTER_NAMES[i]
                )?;
                first = false;
            }
        }
        if first {
            write!(f, "no errors")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_named_constant_has_words() {
        for k in 0..=4 {
            assert_ne!(kind_name(k), "unknown kind");
        }
        for s in 0..=2 {
            assert_ne!(status_name(s), "unknown status");
        }
        for r in 0..=14 {
            assert_ne!(fault_reason(r), "unknown fault");
        }
        assert_eq!(fault_reason(15), "unknown fault");
        assert_eq!(unit_name(-1), None);
        assert_eq!(unit_name(20), None);
        assert_eq!(unit_name(19), Some("left gripper"));
    }

    #[test]
    fn a_degraded_link_shows_its_error_counts() {
        let mut state = rs::default();
        let legs = rs::DEVICE_LEGS as usize;
        state.device_kind[legs] = rs::DEVICE_KIND_GO1_UDP;
        state.device_status[legs] = rs::DEVICE_STATUS_DEGRADED;
        state.device_fault[legs] = rs::DEVICE_FAULT_LOST;
        state.device_counters[legs] = [4000, 2, 0, 1, 0, 0, 0, 0];
        state.device_unit[legs] = -1;
        let d = Device::of(&state, legs);
        assert_eq!(d.to_string(), "legs (Go1 UDP): degraded, replies missing");
        assert_eq!(d.error_counts().to_string(), "lost 2, crc 1");
        assert_eq!(Device::all(&state).count(), 1);
        assert_eq!(Device::of(&state, 7).kind, rs::DEVICE_KIND_NONE);
    }
}
