//! The simulated robot behind the emulator's wire protocols: the leg motors' own PD law, the
//! XC330 servos' current-based position control, and the LowState a Go1 would send back.
//!
//! [`Plant`] is the Go1 responder's [`StateSource`]: each valid LowCmd it is handed advances
//! the MuJoCo backend by one servo period and answers with what the robot measures after it.

use std::f64::consts::TAU;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard};

use locoman_dynamixel::emulator::{Bus, ServoDrive};
use locoman_dynamixel::table::{MODE_CURRENT_BASED_POSITION, TICKS_PER_REV};
use locoman_dynamixel::ArmConfig;
use locoman_go1::layout::LEG_JOINTS;
use locoman_go1::{LowCmd, LowState, MotorState, StateSource, FOOT_FORCE_N_PER_COUNT, MODE_SERVO};
use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, BackendError, Sensors};
use locoman_types::channels;

use super::{EmulatorError, Shared};
use crate::actuators::Servo;
use crate::config::ServoConfig;
use crate::MujocoBackend;

/// Motor, IMU and servo temperature reported, °C: a constant (no thermal model), within the
/// 36–50 °C the capture of a running Go1 shows for its motors.
pub const TEMPERATURE_C: i8 = 35;
/// Battery state of charge reported, %.
pub const BATTERY_SOC: u8 = 90;

/// Servos on the arm bus, in [`ArmConfig`] order.
const SERVOS: usize = 8;

/// What each servo of the arm bus moves, in [`ArmConfig`] order (right j1 j2 j3 gripper, left
/// j1 j2 j3 gripper).
#[derive(Debug, Clone, Copy)]
enum Moves {
    /// An arm joint, by its message index (12..17).
    Joint(usize),
    /// A gripper finger, 0 right, 1 left.
    Finger(usize),
}

const SERVO_MOVES: [Moves; SERVOS] = [
    Moves::Joint(12),
    Moves::Joint(13),
    Moves::Joint(14),
    Moves::Finger(0),
    Moves::Joint(15),
    Moves::Joint(16),
    Moves::Joint(17),
    Moves::Finger(1),
];

/// The simulation, its motors and what it tells the outside, owned by the physics thread.
pub(crate) struct Plant {
    backend: MujocoBackend,
    arms: ArmConfig,
    /// The XC330's physical constants (torque constant, stall torque, no-load speed, the D
    /// term's time base); the gains and the current limit come from each servo's table.
    servo: ServoConfig,
    bus: Arc<Mutex<Bus>>,
    shared: Arc<Shared>,
    lcm: Option<lcm::Lcm>,
    truth_every: u64,
    /// Torque limit of each leg motor, N·m (the model's actuator range).
    effort: [f64; LEG_JOINTS],
    cmd: ActuatorCommand,
    /// What the robot's sensors report (the backend's sensor models).
    sensors: Sensors,
    /// What the motors' own encoders see: the exact joint state.
    exact: Sensors,
    /// Each servo's control table as of the last step.
    drives: [Option<ServoDrive>; SERVOS],
    /// Each servo's current over the last step, mA.
    current_ma: [f64; SERVOS],
    steps: u64,
    /// Set when the physics failed; the serving loop then ends.
    pub(crate) error: Option<EmulatorError>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Servo `i`'s angle in ticks (not rounded) for model angle `q`: `(scale·q + offset)·4096/2π`,
/// the inverse of [`ArmConfig::ticks_to_angle`] without the circle offset.
fn servo_ticks(arms: &ArmConfig, i: usize, q: f64) -> f64 {
    (arms.scale[i] * q + arms.offset[i]) * TICKS_PER_REV / TAU
}

/// Roll, pitch, yaw (Z-Y-X) of a quaternion (w, x, y, z).
fn rpy(q: &[f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = *q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

/// A foot's normal force as raw sensor counts.
fn foot_counts(newtons: f64) -> i16 {
    (newtons / FOOT_FORCE_N_PER_COUNT)
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

/// `gain · error`, or 0 with a zero gain (so that the SDK's "no position control" target,
/// `PosStopF` with Kp 0, gives no torque rather than NaN).
fn term(gain: f32, error: f64) -> f64 {
    if gain == 0.0 {
        0.0
    } else {
        f64::from(gain) * error
    }
}

impl Plant {
    pub(crate) fn new(
        backend: MujocoBackend,
        arms: ArmConfig,
        bus: Arc<Mutex<Bus>>,
        shared: Arc<Shared>,
        lcm: Option<lcm::Lcm>,
        truth_every: u64,
    ) -> Result<Plant, EmulatorError> {
        let model = backend.model();
        let mut effort = [f64::INFINITY; LEG_JOINTS];
        for (k, e) in effort.iter_mut().enumerate() {
            if model.actuator_ctrllimited()[k] {
                *e = model.actuator_ctrlrange()[k][1];
            }
        }
        let mut plant = Plant {
            servo: backend.config().actuators.servo,
            backend,
            arms,
            bus,
            shared,
            lcm,
            truth_every: truth_every.max(1),
            effort,
            cmd: ActuatorCommand {
                mode: ActuatorMode::Track,
                ..ActuatorCommand::default()
            },
            sensors: Sensors::default(),
            exact: Sensors::default(),
            drives: [None; SERVOS],
            current_ma: [0.0; SERVOS],
            steps: 0,
            error: None,
        };
        plant.backend.read(&mut plant.sensors)?;
        plant.backend.measure(&mut plant.exact);
        plant.sync_bus();
        plant.share();
        plant.publish_truth();
        Ok(plant)
    }

    /// One servo period with the motors driven by `cmd` and the servos' tables.
    fn advance(&mut self, cmd: &LowCmd) -> Result<(), BackendError> {
        // Each leg motor closes its own PD on its encoder, as the Go1's do, with the command's
        // (already quantised) values: τ = τff + Kp(q_des − q) + Kd(dq_des − dq) in servo mode,
        // nothing otherwise.
        for k in 0..LEG_JOINTS {
            let m = &cmd.motors[k];
            let tau = if m.mode == MODE_SERVO {
                f64::from(m.tau)
                    + term(m.kp, f64::from(m.q) - self.exact.q[k])
                    + term(m.kd, f64::from(m.dq) - self.exact.qd[k])
            } else {
                0.0
            };
            // A motor handed a nonsense target gives no torque rather than stopping the world.
            self.cmd.tau[k] = if tau.is_finite() {
                tau.clamp(-self.effort[k], self.effort[k])
            } else {
                0.0
            };
        }
        for (i, moves) in SERVO_MOVES.iter().enumerate() {
            let drive = self.drives[i];
            match *moves {
                Moves::Joint(k) => {
                    let (tau, current) = match drive {
                        Some(d) => self.servo_torque(&d, i, self.exact.q[k], self.exact.qd[k]),
                        None => (0.0, 0.0),
                    };
                    self.cmd.tau[k] = tau;
                    self.current_ma[i] = current;
                }
                Moves::Finger(g) => {
                    // The finger's servo is the backend's own model, following the goal;
                    // with torque off (or outside a position mode) it holds where it is.
                    self.cmd.gripper_q_des[g] = match drive {
                        Some(d) if d.torque_enabled && position_mode(d.operating_mode) => {
                            let goal = d
                                .goal_position
                                .clamp(i64::from(i32::MIN), i64::from(i32::MAX))
                                as i32;
                            self.arms.ticks_to_angle(i, goal)
                        }
                        _ => self.exact.gripper_q[g],
                    };
                }
            }
        }
        self.backend.write(&self.cmd)?;
        self.backend.step()?;
        self.steps += 1;
        self.backend.read(&mut self.sensors)?;
        self.backend.measure(&mut self.exact);
        self.sync_bus();
        self.share();
        if self.steps % self.truth_every == 0 {
            self.publish_truth();
        }
        Ok(())
    }

    /// The XC330 in a position mode: its position loop on the error in pulses with the gains
    /// of its table, the current limited by Goal Current (mode 5) or Current Limit (modes 3
    /// and 4), as [`crate::actuators::Servo`] models it. Joint torque (N·m, model sign) and
    /// the motor current (mA, servo sign); nothing with torque off or in another mode.
    fn servo_torque(&self, d: &ServoDrive, i: usize, q: f64, qd: f64) -> (f64, f64) {
        if !d.torque_enabled || !position_mode(d.operating_mode) {
            return (0.0, 0.0);
        }
        let limit_ma = if d.operating_mode == MODE_CURRENT_BASED_POSITION {
            d.goal_current_ma.unsigned_abs().min(d.current_limit_ma)
        } else {
            d.current_limit_ma
        };
        let servo = Servo::new(
            u32::from(d.position_p_gain),
            u32::from(d.position_d_gain),
            &ServoConfig {
                goal_current_ma: f64::from(limit_ma),
                ..self.servo
            },
        );
        let s = self.arms.scale[i];
        let to_rad = TAU / TICKS_PER_REV;
        let goal = d.goal_position as f64 * to_rad;
        let theta = servo_ticks(&self.arms, i, q) * to_rad;
        let tau_servo = servo.torque(goal, theta, s * qd);
        (s * tau_servo, tau_servo / self.servo.torque_constant * 1e3)
    }

    /// Writes where each servo's motor is into its table and reads what the tables ask for
    /// the next step, in one short hold of the bus lock.
    fn sync_bus(&mut self) {
        let to_ticks = TICKS_PER_REV / TAU;
        let data = self.backend.data();
        let index = self.backend.index();
        let mut bus = lock(&self.bus);
        for (i, moves) in SERVO_MOVES.iter().enumerate() {
            let (q, qd, current) = match *moves {
                Moves::Joint(k) => (self.exact.q[k], self.exact.qd[k], self.current_ma[i]),
                Moves::Finger(g) => {
                    let qd = data.qvel()[index.finger_dof_adr[g]];
                    let tau = data.actuator_force()[index.finger_actuators[g]];
                    let current = self.arms.scale[i] * tau / self.servo.torque_constant * 1e3;
                    (self.exact.gripper_q[g], qd, current)
                }
            };
            let id = self.arms.ids[i];
            let velocity = self.arms.scale[i] * qd * to_ticks;
            bus.set_present(id, servo_ticks(&self.arms, i, q), velocity, current);
            self.drives[i] = bus.drive(id);
        }
    }

    /// Publishes the step count, time and exact joints to the handle.
    fn share(&self) {
        let s = &self.shared;
        s.steps.store(self.steps, Ordering::Release);
        s.sim_time_us
            .store(self.backend.time_us(), Ordering::Release);
        let mut joints = lock(&s.joints);
        joints.q = self.exact.q;
        joints.qd = self.exact.qd;
        joints.gripper_q = self.exact.gripper_q;
    }

    /// Updates the shared ground truth in place and publishes it when LCM is open.
    fn publish_truth(&mut self) {
        let mut truth = lock(&self.shared.truth);
        if !self.backend.ground_truth(&mut truth) {
            return;
        }
        // No robot_state_t goes out with it: the robot side's own count of commands
        // (utime = commands × servo period) is what matches it.
        truth.state_seq = -1;
        if let Some(lcm) = &self.lcm {
            let counter = match lcm.publish_message(channels::SIM_TRUTH, &*truth) {
                Ok(()) => &self.shared.truth_published,
                Err(_) => &self.shared.truth_errors,
            };
            counter.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// The LowState a Go1 would send after this step.
    fn fill_state(&self, cmd: &LowCmd, st: &mut LowState) {
        let s = &self.sensors;
        st.imu.quaternion = s.imu_quat.map(|v| v as f32);
        st.imu.gyroscope = s.imu_gyro.map(|v| v as f32);
        st.imu.accelerometer = s.imu_acc.map(|v| v as f32);
        st.imu.rpy = rpy(&s.imu_quat).map(|v| v as f32);
        st.imu.temperature = TEMPERATURE_C;
        for (k, m) in st.motors.iter_mut().enumerate() {
            *m = if k < LEG_JOINTS {
                MotorState {
                    mode: cmd.motors[k].mode,
                    q: s.q[k] as f32,
                    dq: s.qd[k] as f32,
                    ddq_raw: 0,
                    tau_est: s.tau_est[k] as f32,
                    temperature: TEMPERATURE_C,
                }
            } else {
                MotorState::default()
            };
        }
        st.bms.soc = BATTERY_SOC;
        st.foot_force = s.foot_force.map(foot_counts);
        st.foot_force_est = [0; 4];
        st.tick = (self.backend.time_us() / 1000) as u32;
    }
}

/// Operating modes whose position loop the emulator runs: position (3), extended position
/// (4) and current-based position (5). Current, velocity and PWM modes are not emulated.
fn position_mode(mode: u8) -> bool {
    matches!(mode, 3..=5)
}

impl StateSource for Plant {
    fn state_for(&mut self, cmd: &LowCmd, state: &mut LowState) {
        *lock(&self.shared.last_command) = *cmd;
        if cmd.motors[..LEG_JOINTS]
            .iter()
            .any(|m| m.mode == MODE_SERVO && m.kp > 0.0)
        {
            self.shared
                .last_stiff_us
                .store(self.backend.time_us(), Ordering::Release);
        }
        if self.error.is_none() {
            if let Err(e) = self.advance(cmd) {
                self.error = Some(EmulatorError::Physics(e));
            }
        }
        self.fill_state(cmd, state);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_of_a_pure_yaw_and_a_pure_roll() {
        let h = 0.3f64;
        let yaw = rpy(&[(h / 2.0).cos(), 0.0, 0.0, (h / 2.0).sin()]);
        assert!((yaw[2] - h).abs() < 1e-12 && yaw[0].abs() < 1e-12 && yaw[1].abs() < 1e-12);
        let roll = rpy(&[(h / 2.0).cos(), (h / 2.0).sin(), 0.0, 0.0]);
        assert!((roll[0] - h).abs() < 1e-12, "{roll:?}");
    }

    #[test]
    fn servo_ticks_invert_the_arm_mapping() {
        let arms = ArmConfig::default();
        for i in 0..SERVOS {
            for q in [-0.4, 0.0, 0.7] {
                let t = servo_ticks(&arms, i, q).round() as i32;
                assert!(
                    (arms.ticks_to_angle(i, t) - q).abs() < 1e-3,
                    "servo {i} q {q}"
                );
                assert_eq!(t, arms.angle_to_ticks(i, q));
            }
        }
    }

    #[test]
    fn foot_counts_saturate() {
        assert_eq!(foot_counts(12.34), 123);
        assert_eq!(foot_counts(1e9), i16::MAX);
    }
}
