//! Start-up checks: what must hold before any torque is enabled, run by the process before
//! arming and, alone, by `locoman-robot --dry-run`.
//!
//! 1. **Legs answer**: `passive_exchanges` passive exchanges (every gain and target zero)
//!    answered in time in a row, within three times as many.
//! 2. **Leg joints** (after the configured sign and offset) within their limits widened by
//!    `position_margin`, every motor temperature at most `max_motor_temperature`.
//! 3. **Battery** (Go1): state of charge at least `min_battery_percent`. Only the SOC byte of
//!    the BMS block is decoded; the pack voltage is not (the block's last 10 bytes have no
//!    known layout, see `locoman_go1::BmsState`), so no voltage is checked.
//! 4. **IMU** (Go1): a finite unit quaternion.
//! 5. **Arms** (when enabled), read-only ([`crate::arms::probe`]: no torque enable, no mode
//!    write): every configured ID answers a ping with the XC330-T288-T model number (1220),
//!    reports no hardware error, reads within its joint limits (grippers: their range) widened
//!    by the margin, and at most `max_servo_temperature`.
//!
//! Every refusal names the device and the reason; the report lists every device's readings
//! either way.

use std::fmt;

use locoman_dynamixel::arm::NUM_SERVOS;
use locoman_dynamixel::table::XC330_T288_MODEL;
use locoman_robot::backend::{Backend, Sensors};
use locoman_robot::limits::JointLimits;
use locoman_types::devices::kind_name;
use locoman_types::joints;
use locoman_types::locoman::robot_state_t as rs;

use crate::arms::{probe, ServoProbe};
use crate::backend::{Arms, HardwareBackend, QUATERNION_NORM_TOLERANCE};
use crate::config::LEG_JOINTS;
use crate::health::{servo_unit, servo_words};
use crate::legs::{LegCommand, Legs};

/// One reason not to arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    /// "legs (Go1 UDP)", "arms (Dynamixel)", "battery", "IMU (Go1 UDP)".
    pub device: String,
    /// `robot_state_t::DEVICE_FAULT_*` closest to the reason.
    pub fault: i8,
    pub reason: String,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.device, self.reason)
    }
}

/// What the checks saw and refused.
#[derive(Debug, Clone, Default)]
pub struct CheckReport {
    /// Readings of every device, one line each, for people.
    pub lines: Vec<String>,
    pub refusals: Vec<Refusal>,
    /// Leg exchanges answered, of those sent.
    pub legs_answered: (u32, u32),
    /// The arm probe (empty without arms).
    pub servos: Vec<ServoProbe>,
    /// The sensors after the passive exchanges.
    pub sensors: Sensors,
}

impl CheckReport {
    pub fn passed(&self) -> bool {
        self.refusals.is_empty()
    }

    fn refuse(&mut self, device: &str, fault: i8, reason: String) {
        self.refusals.push(Refusal {
            device: device.to_owned(),
            fault,
            reason,
        });
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for l in &self.lines {
            writeln!(f, "{l}")?;
        }
        if self.refusals.is_empty() {
            write!(f, "start-up checks passed")
        } else {
            write!(f, "start-up checks refused:")?;
            for r in &self.refusals {
                write!(f, "\n  {r}")?;
            }
            Ok(())
        }
    }
}

fn within(q: f64, lo: f64, hi: f64, margin: f64) -> bool {
    q.is_finite() && q >= lo - margin && q <= hi + margin
}

impl<L: Legs, A: locoman_dynamixel::Transport + Send + 'static> HardwareBackend<L, A> {
    /// Runs the checks of the module docs against `limits` (message joint order). Sends only
    /// passive leg commands and reads the servos; enables nothing.
    pub fn run_checks(&mut self, limits: &JointLimits) -> CheckReport {
        let mut report = CheckReport::default();
        let checks = self.config.checks.clone();
        let legs_name = format!("legs ({})", kind_name(self.legs.kind()));
        // `n` answered in a row, within 3n exchanges: one frame lost while the link comes up
        // is no reason to refuse, a link that keeps losing them is.
        let n = checks.passive_exchanges;
        let (mut sent, mut answered, mut in_a_row) = (0u32, 0u32, 0u32);
        while in_a_row < n && sent < 3 * n {
            sent += 1;
            if self.legs.send(LegCommand::Passive) {
                answered += 1;
                in_a_row += 1;
            } else {
                in_a_row = 0;
            }
        }
        report.legs_answered = (answered, sent);
        report.lines.push(format!(
            "{legs_name}, {}: {answered} of {sent} passive exchanges answered",
            self.legs.link()
        ));
        if in_a_row < n {
            report.refuse(
                &legs_name,
                rs::DEVICE_FAULT_LOST,
                format!(
                    "only {answered} of {sent} passive exchanges answered, never {n} in a row ({})",
                    self.legs.link()
                ),
            );
        }
        let mut s = Sensors::default();
        // Reading never fails on hardware; the report carries what it found.
        let _ = self.read(&mut s);
        if self.legs.reading().is_some() {
            for j in 0..LEG_JOINTS {
                let (lo, hi) = (limits.q_min[j], limits.q_max[j]);
                report.lines.push(format!(
                    "  {:<10} q = {:>7.3} rad (limits {lo:.3}..{hi:.3}), {} °C",
                    joints::NAMES[j],
                    s.q[j],
                    s.temperature[j]
                ));
                if !within(s.q[j], lo, hi, checks.position_margin) {
                    report.refuse(
                        &legs_name,
                        rs::DEVICE_FAULT_OUT_OF_LIMITS,
                        format!(
                            "{} reads {:.3} rad, outside its limits {lo:.3}..{hi:.3} by more than {} rad (check the sign and offset)",
                            joints::NAMES[j],
                            s.q[j],
                            checks.position_margin
                        ),
                    );
                }
                if s.temperature[j] > checks.max_motor_temperature {
                    report.refuse(
                        &legs_name,
                        rs::DEVICE_FAULT_OVERHEATING,
                        format!(
                            "{} motor at {} °C, above the {} °C limit",
                            joints::NAMES[j],
                            s.temperature[j],
                            checks.max_motor_temperature
                        ),
                    );
                }
            }
            if self.legs.kind() == rs::DEVICE_KIND_GO1_UDP {
                report
                    .lines
                    .push(format!("battery: {} % charge", s.battery_percent));
                if s.battery_percent < checks.min_battery_percent {
                    report.refuse(
                        "battery (Go1 BMS)",
                        rs::DEVICE_FAULT_BATTERY,
                        format!(
                            "{} % charge, below the {} % minimum",
                            s.battery_percent, checks.min_battery_percent
                        ),
                    );
                }
                let q = s.imu_quat;
                report.lines.push(format!(
                    "IMU: quaternion ({:.3}, {:.3}, {:.3}, {:.3}), acc ({:.2}, {:.2}, {:.2}) m/s²",
                    q[0], q[1], q[2], q[3], s.imu_acc[0], s.imu_acc[1], s.imu_acc[2]
                ));
                if s.devices[rs::DEVICE_IMU as usize].is_fault() {
                    report.refuse(
                        "IMU (Go1 UDP)",
                        rs::DEVICE_FAULT_MALFORMED,
                        format!(
                            "the quaternion is not a finite unit quaternion (norm within ±{QUATERNION_NORM_TOLERANCE})"
                        ),
                    );
                }
            } else {
                report
                    .lines
                    .push("battery: not reported by the MIT CAN motors".into());
            }
        }
        if let Arms::Idle(t) = &mut self.arms {
            let arms = &self.config.arms;
            let found = probe(t, &arms.bus);
            let name = "arms (Dynamixel)";
            report.lines.push(format!("{name} on {}:", arms.port));
            for (i, p) in found.iter().enumerate() {
                let who = format!("servo {} ({})", p.id, servo_words(i));
                report.lines.push(format!(
                    "  {who}: {}",
                    match (p.model, p.q, p.temperature) {
                        (None, ..) => "no answer".to_owned(),
                        (Some(m), q, t) => format!(
                            "model {m}, q = {}, {}, hardware error {}",
                            q.map_or("?".into(), |q| format!("{q:.3} rad")),
                            t.map_or("? °C".into(), |t| format!("{t} °C")),
                            p.hardware_error
                                .map_or("?".into(), |e| format!("{:#04x}", e.0))
                        ),
                    }
                ));
                let Some(model) = p.model else {
                    let crc = if p.crc_error {
                        " (its replies had bad checksums)"
                    } else {
                        ""
                    };
                    report.refuse(
                        name,
                        rs::DEVICE_FAULT_UNIT_SILENT,
                        format!("{who} did not answer the ping{crc}"),
                    );
                    continue;
                };
                if model != XC330_T288_MODEL {
                    report.refuse(
                        name,
                        rs::DEVICE_FAULT_WRONG_DEVICE,
                        format!(
                            "{who} is model {model}, expected {XC330_T288_MODEL} (XC330-T288-T)"
                        ),
                    );
                }
                match p.hardware_error {
                    Some(e) if e.is_set() => report.refuse(
                        name,
                        rs::DEVICE_FAULT_ELECTRICAL,
                        format!("{who} reports a hardware error: {e}"),
                    ),
                    Some(_) => {}
                    None => report.refuse(
                        name,
                        rs::DEVICE_FAULT_UNIT_SILENT,
                        format!("{who} did not answer the read of its hardware error status"),
                    ),
                }
                let (lo, hi) = if servo_unit(i) >= rs::UNIT_GRIPPER_RIGHT {
                    (arms.bus.gripper_range[0], arms.bus.gripper_range[1])
                } else {
                    let j = servo_unit(i) as usize;
                    (limits.q_min[j], limits.q_max[j])
                };
                match p.q {
                    Some(q) if within(q, lo, hi, checks.position_margin) => {}
                    Some(q) => report.refuse(
                        name,
                        rs::DEVICE_FAULT_OUT_OF_LIMITS,
                        format!(
                            "{who} reads {q:.3} rad, outside {lo:.3}..{hi:.3} by more than {} rad",
                            checks.position_margin
                        ),
                    ),
                    None => report.refuse(
                        name,
                        rs::DEVICE_FAULT_UNIT_SILENT,
                        format!("{who} did not answer the read of its position"),
                    ),
                }
                if let Some(t) = p.temperature.filter(|&t| t > checks.max_servo_temperature) {
                    report.refuse(
                        name,
                        rs::DEVICE_FAULT_OVERHEATING,
                        format!(
                            "{who} at {t} °C, above the {} °C limit",
                            checks.max_servo_temperature
                        ),
                    );
                }
            }
            report.servos = found.to_vec();
            debug_assert_eq!(found.len(), NUM_SERVOS);
        } else if !self.config.arms.enabled {
            report
                .lines
                .push("arms: disabled in the configuration".into());
        }
        report.sensors = s;
        report
    }
}
