//! An in-memory backend for tests of the runtime: every joint is a rigid rotor
//! (`I q̈ = τ − b q̇`), integrated exactly per servo period; the base does not move.

use crate::backend::{ActuatorCommand, Backend, BackendError, DeviceReport, Sensors};
use crate::NUM_JOINTS;

/// A fake robot: 18 independent joints, perfect sensors.
#[derive(Debug, Clone)]
pub struct FakeBackend {
    period_us: i64,
    /// Joint inertia, kg·m², and viscous friction, N·m·s/rad.
    pub inertia: f64,
    pub friction: f64,
    pub sensors: Sensors,
    /// The last command written.
    pub last_command: ActuatorCommand,
    /// How many times `safe_stop` was called.
    pub safe_stops: u32,
    /// Make the next `step` fail, to test fault handling.
    pub fail_next_step: bool,
    /// From this backend time on, device slot `.1` reports `.2` (device-fault tests).
    pub device_report_at: Option<(i64, usize, DeviceReport)>,
}

impl FakeBackend {
    /// Joints at `q`, at rest, with a servo period of `period_us`.
    pub fn new(period_us: i64, q: [f64; NUM_JOINTS]) -> FakeBackend {
        FakeBackend {
            period_us,
            inertia: 0.02,
            friction: 0.1,
            sensors: Sensors {
                q,
                imu_acc: [0.0, 0.0, 9.81],
                ..Sensors::default()
            },
            last_command: ActuatorCommand::default(),
            safe_stops: 0,
            fail_next_step: false,
            device_report_at: None,
        }
    }
}

impl Backend for FakeBackend {
    fn servo_period_us(&self) -> i64 {
        self.period_us
    }

    fn read(&mut self, out: &mut Sensors) -> Result<(), BackendError> {
        *out = self.sensors;
        Ok(())
    }

    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), BackendError> {
        self.last_command = *cmd;
        Ok(())
    }

    fn step(&mut self) -> Result<(), BackendError> {
        if std::mem::take(&mut self.fail_next_step) {
            return Err(BackendError::Fault("injected by the test"));
        }
        let dt = self.period_us as f64 * 1e-6;
        for i in 0..NUM_JOINTS {
            let qdd =
                (self.last_command.tau[i] - self.friction * self.sensors.qd[i]) / self.inertia;
            self.sensors.q[i] += self.sensors.qd[i] * dt + 0.5 * qdd * dt * dt;
            self.sensors.qd[i] += qdd * dt;
            self.sensors.tau_est[i] = self.last_command.tau[i];
        }
        self.sensors.gripper_q = self.last_command.gripper_q_des;
        self.sensors.time_us += self.period_us;
        if let Some((at, slot, report)) = self.device_report_at {
            if self.sensors.time_us >= at {
                self.sensors.devices[slot] = report;
            }
        }
        Ok(())
    }

    fn safe_stop(&mut self) {
        self.last_command = ActuatorCommand::default();
        self.safe_stops += 1;
    }
}
