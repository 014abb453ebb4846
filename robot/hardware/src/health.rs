//! Device health: turning a driver's counters and latched faults into the
//! [`DeviceReport`] of its `robot_state_t` slot, every servo tick and without allocating, and
//! turning a report into words for the process and the controller to print.
//!
//! Status rules, the same for every device:
//! - **FAULT** once the device (or this crate on its behalf) latches a fault: the driver's
//!   own latch (Go1: `max_consecutive_lost` lost exchanges; CAN: a motor silent for
//!   `silent_cycles_to_fault` cycles) or ours (a motor over `max_motor_temperature`, a servo
//!   missing `missed_cycles_to_fault` cycles or with a repeated hardware error, a bad IMU
//!   quaternion). It stays until the process restarts.
//! - **DEGRADED** while an error counter (lost, late, CRC, malformed, unit errors) or the
//!   clamp counter grew within the last [`DEGRADED_HOLD_CYCLES`] updates, or a condition
//!   below the fault threshold holds (battery under its minimum, power protection scaling);
//!   `fault` then names the latest error.
//! - **OK** otherwise.

use std::fmt;

use locoman_robot::backend::{DeviceReport, NUM_DEVICE_COUNTERS};
use locoman_types::devices;
use locoman_types::locoman::robot_state_t as rs;

/// How long an error keeps a device DEGRADED, in updates (servo ticks for the legs and the
/// IMU, arm cycles for the arms): 200 ticks = 100 ms at 2 kHz, so that the 400 Hz states
/// and anyone watching them see it.
pub const DEGRADED_HOLD_CYCLES: u64 = 200;

/// Counter index → the fault reason it stands for, for the error counters.
const COUNTER_REASONS: [(usize, i8); 4] = [
    (rs::DEVICE_COUNT_LOST as usize, rs::DEVICE_FAULT_LOST),
    (rs::DEVICE_COUNT_LATE as usize, rs::DEVICE_FAULT_LATE),
    (rs::DEVICE_COUNT_CRC as usize, rs::DEVICE_FAULT_CRC),
    (
        rs::DEVICE_COUNT_MALFORMED as usize,
        rs::DEVICE_FAULT_MALFORMED,
    ),
];

/// A fault reason with the unit behind it (joint index, `UNIT_GRIPPER_*`, or −1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Finding {
    pub fault: i8,
    pub unit: i16,
}

impl Finding {
    pub const fn device(fault: i8) -> Finding {
        Finding { fault, unit: -1 }
    }
    pub const fn unit(fault: i8, unit: i16) -> Finding {
        Finding { fault, unit }
    }
}

/// The status logic of one device slot.
#[derive(Debug, Clone)]
pub struct Health {
    kind: i8,
    updates: u64,
    last_counters: [i64; NUM_DEVICE_COUNTERS],
    last_error_at: Option<u64>,
    latest: Finding,
    latched: Option<Finding>,
}

impl Health {
    pub fn new(kind: i8) -> Health {
        Health {
            kind,
            updates: 0,
            last_counters: [0; NUM_DEVICE_COUNTERS],
            last_error_at: None,
            latest: Finding::device(rs::DEVICE_FAULT_NONE),
            latched: None,
        }
    }

    /// Latches a fault (the first one stays).
    pub fn latch(&mut self, finding: Finding) {
        self.latched.get_or_insert(finding);
    }

    pub fn latched(&self) -> Option<Finding> {
        self.latched
    }

    /// Notes an error of this update that no counter carries (it keeps the device DEGRADED
    /// for the hold time).
    pub fn note(&mut self, finding: Finding) {
        self.latest = finding;
        self.last_error_at = Some(self.updates);
    }

    /// One update with the driver's counters now and a condition that holds now (`degraded`);
    /// returns the slot's report.
    pub fn update(
        &mut self,
        counters: [i64; NUM_DEVICE_COUNTERS],
        degraded: Option<Finding>,
    ) -> DeviceReport {
        self.updates += 1;
        for (i, reason) in COUNTER_REASONS {
            if counters[i] > self.last_counters[i] {
                self.note(Finding::device(reason));
            }
        }
        let unit_errors = rs::DEVICE_COUNT_UNIT_ERRORS as usize;
        let clamped = rs::DEVICE_COUNT_CLAMPED as usize;
        if counters[unit_errors] > self.last_counters[unit_errors]
            || counters[clamped] > self.last_counters[clamped]
        {
            self.last_error_at = Some(self.updates);
        }
        self.last_counters = counters;
        let recent = self
            .last_error_at
            .is_some_and(|at| self.updates - at < DEGRADED_HOLD_CYCLES);
        let (status, finding) = match (self.latched, degraded) {
            (Some(f), _) => (rs::DEVICE_STATUS_FAULT, f),
            (None, Some(f)) => (rs::DEVICE_STATUS_DEGRADED, f),
            (None, None) if recent => (rs::DEVICE_STATUS_DEGRADED, self.latest),
            (None, None) => (rs::DEVICE_STATUS_OK, Finding::device(rs::DEVICE_FAULT_NONE)),
        };
        DeviceReport {
            kind: self.kind,
            status,
            fault: finding.fault,
            unit: finding.unit,
            counters,
        }
    }
}

/// A device report in words, with the detail a person needs to act on it:
/// `"legs (Go1 UDP): FAULT, lost — 10 consecutive LowState replies missing"`,
/// `"arms (Dynamixel): FAULT, servo 6 (left j2) stopped answering"`.
///
/// Built by [`describe`]; formatting happens only when it is displayed, outside the loop.
#[derive(Debug, Clone, Copy)]
pub struct Described {
    slot: usize,
    report: DeviceReport,
    /// Servo IDs in arm-bus order (right j1 j2 j3 gripper, left …), to name a servo by ID.
    servo_ids: Option<[u8; 8]>,
    /// The Go1 link's lost-frame threshold, for the LOST wording.
    lost_threshold: Option<u32>,
}

/// Words for the report of device slot `slot` (`robot_state_t::DEVICE_*`).
pub fn describe(slot: usize, report: &DeviceReport) -> Described {
    Described {
        slot,
        report: *report,
        servo_ids: None,
        lost_threshold: None,
    }
}

impl Described {
    /// Names Dynamixel units by their servo ID.
    pub fn with_servo_ids(mut self, ids: [u8; 8]) -> Described {
        self.servo_ids = Some(ids);
        self
    }

    /// States how many consecutive Go1 replies make a LOST fault.
    pub fn with_lost_threshold(mut self, n: u32) -> Described {
        self.lost_threshold = Some(n);
        self
    }
}

/// The arm-bus index (right j1 j2 j3 gripper, left j1 j2 j3 gripper) of a unit.
pub fn servo_index(unit: i16) -> Option<usize> {
    match unit {
        12..=14 => Some(unit as usize - 12),
        rs::UNIT_GRIPPER_RIGHT => Some(3),
        15..=17 => Some(unit as usize - 11),
        rs::UNIT_GRIPPER_LEFT => Some(7),
        _ => None,
    }
}

/// The unit (joint index or `UNIT_GRIPPER_*`) of arm-bus index `i`.
pub const fn servo_unit(i: usize) -> i16 {
    match i {
        0..=2 => 12 + i as i16,
        3 => rs::UNIT_GRIPPER_RIGHT,
        4..=6 => 11 + i as i16,
        _ => rs::UNIT_GRIPPER_LEFT,
    }
}

/// The arm-bus index `i` in words ("left j2").
pub fn servo_words(i: usize) -> &'static str {
    [
        "right j1",
        "right j2",
        "right j3",
        "right gripper",
        "left j1",
        "left j2",
        "left j3",
        "left gripper",
    ][i.min(7)]
}

impl fmt::Display for Described {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.report;
        write!(
            f,
            "{} ({}): {}",
            devices::slot_name(self.slot),
            devices::kind_name(r.kind),
            devices::status_name(r.status)
        )?;
        if r.fault == rs::DEVICE_FAULT_NONE {
            return Ok(());
        }
        f.write_str(", ")?;
        // The unit, as a servo (by ID when known) or a joint.
        let unit = match (r.kind, servo_index(r.unit)) {
            (rs::DEVICE_KIND_DYNAMIXEL, Some(i)) => Some(match self.servo_ids {
                Some(ids) => format!("servo {} ({})", ids[i], servo_words(i)),
                None => format!("servo {}", servo_words(i)),
            }),
            _ => devices::unit_name(r.unit).map(|n| format!("motor {n}")),
        };
        let lost = r.counters[rs::DEVICE_COUNT_LOST as usize];
        match (r.fault, unit) {
            (rs::DEVICE_FAULT_UNIT_SILENT, Some(u)) => write!(f, "{u} stopped answering"),
            (rs::DEVICE_FAULT_LOST, _) if r.kind == rs::DEVICE_KIND_GO1_UDP => {
                match self.lost_threshold {
                    Some(n) if r.status == rs::DEVICE_STATUS_FAULT => write!(
                        f,
                        "lost — {n} consecutive LowState replies missing ({lost} in all)"
                    ),
                    _ => write!(f, "lost — {lost} LowState replies missing so far"),
                }
            }
            (fault, Some(u)) => write!(f, "{u}: {}", devices::fault_reason(fault)),
            (fault, None) => f.write_str(devices::fault_reason(fault)),
        }
    }
}
