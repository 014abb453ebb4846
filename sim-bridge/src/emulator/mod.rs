//! A hardware emulator: LocoMan's real wire protocols in front of the MuJoCo physics, so that
//! the hardware robot side (`locoman_go1::Go1Driver` over UDP, `locoman_dynamixel::ArmBus`
//! over a serial port) runs unchanged against a simulated robot, and the controller behind it
//! cannot tell it from the simulation.
//!
//! # What it serves
//!
//! - **Go1 low-level UDP** on a loopback socket ([`EmulatorOptions::go1_bind`]), answered by
//!   `locoman_go1::ResponderCore` with its fault injection ([`HardwareEmulator::go1_faults`]).
//!   The motor slots are in the SDK's order FR, FL, RR, RL × hip, thigh, calf, which is also
//!   the message order of the first 12 joints, signs as they are.
//! - **Dynamixel Protocol 2.0** on a pseudo-terminal ([`HardwareEmulator::serial_path`]):
//!   a `locoman_dynamixel::Emulator` with the eight XC330-T288-T, IDs and angle mapping of
//!   [`EmulatorOptions::arms`] (default `ArmConfig::default()`: 1–3 right j1–j3, 4 right
//!   gripper, 5–7 left j1–j3, 8 left gripper). Its servos are externally driven
//!   (`Bus::set_externally_driven`): their positions are the MuJoCo joints'.
//! - **Ground truth** (`sim_truth_t`) every [`EmulatorOptions::truth_every`] physics steps,
//!   on `LOCOMAN_SIM_TRUTH` when an LCM URL is given, and always through
//!   [`HardwareEmulator::truth`].
//!
//! # Lockstep
//!
//! One thread owns the `MujocoBackend` (built inside it) and the UDP socket. **Every valid
//! LowCmd advances the physics by exactly one servo period** (`Backend::servo_period_us`,
//! 500 µs by default), also when fault injection then drops, corrupts or delays the reply,
//! and the reply is the LowState measured after that step. Nothing else advances time: sim
//! time = valid LowCmds × servo period, which the robot side can count too. The Dynamixel
//! bus keeps answering in between, from the state of the last step.
//!
//! # The motors
//!
//! - **Legs**: each motor runs the Go1 motor's own PD with the decoded (quantised) command,
//!   `τ = τff + Kp(q_des − q) + Kd(dq_des − dq)` in servo mode (0x0A), 0 otherwise, on the
//!   exact joint state (the motor's encoder), clamped to the model's effort limits; the
//!   backend then applies its realistic actuator model (strength, torque–speed envelope).
//!   The LowState reports what `Backend::read` returns (the legs' and IMU's sensor models):
//!   q, dq, τ_est, the IMU quaternion (w, x, y, z), gyroscope, accelerometer and roll/pitch/
//!   yaw from it, foot forces as raw counts (N / `locoman_go1::FOOT_FORCE_N_PER_COUNT`),
//!   temperatures [`plant::TEMPERATURE_C`], battery [`plant::BATTERY_SOC`] %, tick = ms of
//!   sim time; each motor's mode echoes the command's.
//! - **Arm joints**: the emulator plays the XC330's current-based position control (the
//!   backend's arm drive is switched to `torque` so that it applies that torque as it is),
//!   with the gains, goal position, goal current and torque enable the robot side wrote into
//!   each servo's table, read under the bus lock once per step:
//!   - KPP = Position P Gain (84) / 128 and KPD = Position D Gain (80) / 16 (ROBOTIS
//!     e-manual, "Position PID Gain", `_includes/en/dxl/control_table_position_pid_gain.md`
//!     of ROBOTIS-GIT/emanual; the conversion's constants "include the sampling time"). As in
//!     `crate::actuators::Servo`: current command (mA) = KPP · error in pulses − KPD ·
//!     the error's change in pulses per `ServoConfig::d_time_base_s` (1 ms, an estimate:
//!     ROBOTIS does not publish it), with 4096 pulses per turn; Position I is not emulated
//!     (the LocoMan set-up writes 0).
//!   - limited to ± Goal Current (102; mode 5, 900 mA in the LocoMan set-up) or the Current
//!     Limit (38; modes 3 and 4), then torque = current × 1.00 N·m / 0.88 A, the
//!     XC330-T288's stall torque over its stall current at 12 V (e-manual comparison table:
//!     1.00 N·m at 12.0 V, 0.88 A; 0.92 N·m at 11.1 V; 71 rev/min no-load), inside the
//!     servo's 12 V torque–speed envelope. (A stall torque of ≈ 0.6 N·m at 5 V is the
//!     XC330-M181's figure; the T288 runs at 9–12 V and LocoMan powers it at 12 V.) With the
//!     appendix gains joint 1 holds 5.9 N·m/rad and saturates at 1.0 N·m.
//!   - zero with torque off (e.g. after a hardware error in the Shutdown mask) or in the
//!     current, velocity or PWM modes, which are not emulated.
//!
//!   Present position, velocity and current are written back after every step from the exact
//!   joint state (the servo's own encoder; the bus adds its own delay).
//! - **Grippers** (IDs 4 and 8): the goal position is the backend's gripper target
//!   (`ActuatorCommand::gripper_q_des`, taken every step), moved by the backend's own servo
//!   model; present position and velocity are the finger hinge's, present current its
//!   motor's torque over the torque constant. With torque off the gripper holds where it is.
//!
//! # Arm angles on the bus
//!
//! A servo reports `ticks = (scale·q + offset)·4096/2π` of its joint's angle `q`
//! ([`EmulatorOptions::arms`]), wrapped into one turn when the robot side switches it to
//! current-based position mode (and counted on, multi-turn, from there), as the real servo's
//! absolute encoder does. `ArmBus` reads the one-turn value back as the angle within half a
//! turn of the joint's range centre, so with `ArmConfig::default()` (stowed j1 at servo zero)
//! every angle in the description's ranges comes back as it is.
//!
//! Per step nothing is allocated: the commands, states, truth and bus values are fixed-size
//! and updated in place.
//!
//! ```no_run
//! use locoman_sim::emulator::{EmulatorOptions, HardwareEmulator};
//!
//! let emu = HardwareEmulator::spawn(EmulatorOptions::default())?;
//! println!("Go1 at {}, arms on {}", emu.go1_addr(), emu.serial_path());
//! // ... run the hardware robot side against them ...
//! let stats = emu.stop();
//! println!("{} steps", stats.steps);
//! # Ok::<(), locoman_sim::emulator::EmulatorError>(())
//! ```

mod plant;

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use locoman_dynamixel::{ArmConfig, Emulator, EmulatorConfig};
use locoman_go1::layout::{RX_BUF_LEN, STATE_LEN};
use locoman_go1::responder::{Reply, ResponderStats};
use locoman_go1::{Faults, LowCmd, ResponderCore};
use locoman_robot::backend::BackendError;
use locoman_robot::NUM_JOINTS;
use locoman_types::locoman::sim_truth_t;

pub use plant::{BATTERY_SOC, TEMPERATURE_C};

use crate::config::ArmDrive;
use crate::{MujocoBackend, SimConfig, SimError};

/// How to start a [`HardwareEmulator`].
#[derive(Debug, Clone)]
pub struct EmulatorOptions {
    /// Where the Go1 UDP is served; loopback only. Default 127.0.0.1:8007 (the real Go1's
    /// port); tests use port 0.
    pub go1_bind: SocketAddr,
    /// The simulation, as `locoman-sim` builds it. Default `SimConfig::default()` (realistic
    /// profile, seed 1, lying). Its arm drive is replaced by the emulated servos and its
    /// servo bus rate by the physics rate (the bus delivers goals itself).
    pub sim: SimConfig,
    /// IDs and angle mapping of the arm servos, as the robot side configures its `ArmBus`.
    /// Default `ArmConfig::default()`.
    pub arms: ArmConfig,
    /// LCM URL for `LOCOMAN_SIM_TRUTH`; `None` publishes nothing. Default `None`.
    pub lcm_url: Option<String>,
    /// Physics steps between two ground truths (stored and published), ≥ 1. Default 5
    /// (one per 2.5 ms control period at 2 kHz).
    pub truth_every: u32,
}

impl Default for EmulatorOptions {
    fn default() -> Self {
        EmulatorOptions {
            go1_bind: SocketAddr::from(([127, 0, 0, 1], 8007)),
            sim: SimConfig::default(),
            arms: ArmConfig::default(),
            lcm_url: None,
            truth_every: 5,
        }
    }
}

/// Why the emulator could not start, or why its physics stopped.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// The Go1 address is not a loopback one.
    #[error("the emulator serves Go1 UDP on loopback only, not {addr}")]
    NotLoopback { addr: SocketAddr },
    /// `truth_every` is 0.
    #[error("truth_every must be ≥ 1")]
    TruthEvery,
    #[error("cannot serve Go1 UDP on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        #[source]
        source: io::Error,
    },
    /// The Go1 socket failed while serving.
    #[error("Go1 UDP socket: {0}")]
    Socket(#[source] io::Error),
    /// The arm servos' pseudo-terminal could not be created.
    #[error("cannot create the arm servos' pseudo-terminal: {message}")]
    Pty { message: String },
    #[error("cannot open LCM: {0}")]
    Lcm(#[from] lcm::Error),
    /// The simulation could not be built.
    #[error("cannot build the simulated robot: {0}")]
    Sim(#[from] SimError),
    /// The physics failed (diverged) while running: the emulator stopped there.
    #[error("physics: {0}")]
    Physics(#[from] BackendError),
    /// The physics thread could not start or panicked.
    #[error("physics thread: {message}")]
    Thread { message: String },
}

/// What the emulator did, from [`HardwareEmulator::stop`].
#[derive(Debug)]
pub struct EmulatorStats {
    /// Physics steps (= valid LowCmds handled).
    pub steps: u64,
    /// Simulation time at the end, µs.
    pub sim_time_us: i64,
    /// Valid LowCmds received.
    pub commands: u64,
    /// Datagrams that were not a valid LowCmd (length, head or CRC); no step for them.
    pub bad_commands: u64,
    /// LowStates sent (corrupted or delayed ones included).
    pub replies: u64,
    /// Replies dropped by fault injection.
    pub dropped_replies: u64,
    /// Ground truths published on LCM, and publications that failed.
    pub truth_published: u64,
    pub truth_errors: u64,
    /// Why the physics stopped early, if it did.
    pub error: Option<EmulatorError>,
}

/// The simulation's exact joint state after the latest step (for tests; the robot side sees
/// it only through the wire protocols).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTruth {
    /// Joint angles, rad, message order.
    pub q: [f64; NUM_JOINTS],
    /// Joint velocities, rad/s, message order.
    pub qd: [f64; NUM_JOINTS],
    /// Gripper openings, rad, right then left.
    pub gripper_q: [f64; 2],
}

/// What the physics thread shares with the handle.
pub(crate) struct Shared {
    stop: AtomicBool,
    steps: AtomicU64,
    sim_time_us: AtomicI64,
    truth_published: AtomicU64,
    truth_errors: AtomicU64,
    last_command: Mutex<LowCmd>,
    /// Simulation time of the last LowCmd with a position gain on any leg motor, µs (−1:
    /// none yet).
    pub(crate) last_stiff_us: AtomicI64,
    truth: Mutex<sim_truth_t>,
    joints: Mutex<JointTruth>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A running emulator: the physics thread serving Go1 UDP, and the Dynamixel bus on a pty.
/// Dropping it stops both.
#[derive(Debug)]
pub struct HardwareEmulator {
    go1_addr: SocketAddr,
    serial_path: String,
    faults: Arc<Faults>,
    responder: Arc<ResponderStats>,
    dynamixel: Emulator,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<(), EmulatorError>>>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("steps", &self.steps)
            .field("sim_time_us", &self.sim_time_us)
            .finish()
    }
}

impl HardwareEmulator {
    /// Binds the Go1 socket, opens LCM, starts the Dynamixel bus on a new pty, builds the
    /// simulation in its thread and returns once everything answers.
    pub fn spawn(options: EmulatorOptions) -> Result<HardwareEmulator, EmulatorError> {
        let EmulatorOptions {
            go1_bind,
            mut sim,
            arms,
            lcm_url,
            truth_every,
        } = options;
        if !go1_bind.ip().is_loopback() {
            return Err(EmulatorError::NotLoopback { addr: go1_bind });
        }
        if truth_every == 0 {
            return Err(EmulatorError::TruthEvery);
        }
        sim.actuators.arm_drive = ArmDrive::Torque;
        sim.actuators.servo.bus_rate_hz = 1.0 / sim.timestep;
        let bind_err = |source| EmulatorError::Bind {
            addr: go1_bind,
            source,
        };
        let socket = UdpSocket::bind(go1_bind).map_err(bind_err)?;
        // The wait that lets the thread see a stop request.
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .map_err(bind_err)?;
        let go1_addr = socket.local_addr().map_err(bind_err)?;
        let lcm = lcm_url
            .as_deref()
            .map(|u| lcm::Lcm::new(Some(u)))
            .transpose()?;
        let dynamixel = Emulator::spawn_pty(&arms.ids, EmulatorConfig::default()).map_err(|e| {
            EmulatorError::Pty {
                message: e.to_string(),
            }
        })?;
        let serial_path = dynamixel.slave_path().unwrap_or_default().to_owned();
        let bus = dynamixel.bus_handle();
        lock(&bus).set_externally_driven(true);
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            steps: AtomicU64::new(0),
            sim_time_us: AtomicI64::new(0),
            truth_published: AtomicU64::new(0),
            truth_errors: AtomicU64::new(0),
            last_command: Mutex::new(LowCmd::default()),
            last_stiff_us: AtomicI64::new(-1),
            truth: Mutex::new(sim_truth_t::default()),
            joints: Mutex::new(JointTruth {
                q: [0.0; NUM_JOINTS],
                qd: [0.0; NUM_JOINTS],
                gripper_q: [0.0; 2],
            }),
        });
        let faults = Arc::new(Faults::default());
        let responder = Arc::new(ResponderStats::default());
        let (ready_tx, ready_rx) = mpsc::sync_channel(1);
        let thread = {
            let (shared, faults, responder) = (shared.clone(), faults.clone(), responder.clone());
            std::thread::Builder::new()
                .name("emulator-physics".into())
                .spawn(move || {
                    let plant = MujocoBackend::new(sim)
                        .map_err(EmulatorError::from)
                        .and_then(|backend| {
                            plant::Plant::new(
                                backend,
                                arms,
                                bus,
                                Arc::clone(&shared),
                                lcm,
                                u64::from(truth_every),
                            )
                        });
                    let plant = match plant {
                        Ok(p) => {
                            let _ = ready_tx.send(None);
                            p
                        }
                        Err(e) => {
                            let _ = ready_tx.send(Some(e));
                            return Ok(());
                        }
                    };
                    let mut core = ResponderCore::new(plant);
                    core.faults = faults;
                    core.stats = responder;
                    serve(&socket, &mut core, &shared.stop)
                })
                .map_err(|e| EmulatorError::Thread {
                    message: e.to_string(),
                })?
        };
        let started = ready_rx.recv();
        let emulator = HardwareEmulator {
            go1_addr,
            serial_path,
            faults,
            responder,
            dynamixel,
            shared,
            thread: Some(thread),
        };
        match started {
            Ok(None) => Ok(emulator),
            Ok(Some(e)) => Err(e),
            Err(_) => match emulator.stop().error {
                Some(e) => Err(e),
                None => Err(EmulatorError::Thread {
                    message: "ended before the simulation was built".into(),
                }),
            },
        }
    }

    /// The Go1 UDP address to point the robot side at.
    pub fn go1_addr(&self) -> SocketAddr {
        self.go1_addr
    }

    /// The pty the arm bus is on (open it at 1 Mbps as the U2D2).
    pub fn serial_path(&self) -> &str {
        &self.serial_path
    }

    /// Fault injection into the next LowState replies (drop, wrong length, corrupt CRC,
    /// delay); the physics steps for each command all the same.
    pub fn go1_faults(&self) -> &Faults {
        &self.faults
    }

    /// The Dynamixel bus emulator (`set_silent`, `set_hardware_error`, `set_corrupt_crc`).
    pub fn dynamixel(&self) -> &Emulator {
        &self.dynamixel
    }

    /// Simulation time after the latest step, µs.
    pub fn sim_time_us(&self) -> i64 {
        self.shared.sim_time_us.load(Ordering::Acquire)
    }

    /// Physics steps so far (= valid LowCmds handled).
    pub fn steps(&self) -> u64 {
        self.shared.steps.load(Ordering::Acquire)
    }

    /// The latest valid LowCmd (decoded: τ, Kp, Kd as quantised on the wire); the default
    /// command before any.
    pub fn last_command(&self) -> LowCmd {
        *lock(&self.shared.last_command)
    }

    /// The latest ground truth (updated every `truth_every` steps, and at start-up).
    pub fn truth(&self) -> sim_truth_t {
        lock(&self.shared.truth).clone()
    }

    /// Simulation time, µs, of the last LowCmd that gave any leg motor a position gain
    /// (Kp > 0 in servo mode): after the robot side has made the legs safe (damping: Kp = 0,
    /// or passive) it stops growing. `None` before the first one.
    pub fn last_stiff_command_us(&self) -> Option<i64> {
        let t = self.shared.last_stiff_us.load(Ordering::Acquire);
        (t >= 0).then_some(t)
    }

    /// The simulation's exact joint state after the latest step.
    pub fn joints(&self) -> JointTruth {
        *lock(&self.shared.joints)
    }

    /// Whether the physics thread is still serving (false once the physics failed).
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops the physics thread and the bus; what they did, and why the physics stopped if
    /// it did so early.
    pub fn stop(mut self) -> EmulatorStats {
        let error = self.shutdown();
        let r = &self.responder;
        let s = &self.shared;
        EmulatorStats {
            steps: s.steps.load(Ordering::Acquire),
            sim_time_us: s.sim_time_us.load(Ordering::Acquire),
            commands: r.commands.load(Ordering::Relaxed),
            bad_commands: r.bad_commands.load(Ordering::Relaxed),
            replies: r.replies.load(Ordering::Relaxed),
            dropped_replies: r.dropped.load(Ordering::Relaxed),
            truth_published: s.truth_published.load(Ordering::Relaxed),
            truth_errors: s.truth_errors.load(Ordering::Relaxed),
            error,
        }
    }

    fn shutdown(&mut self) -> Option<EmulatorError> {
        self.shared.stop.store(true, Ordering::Release);
        match self.thread.take()?.join() {
            Ok(Ok(())) => None,
            Ok(Err(e)) => Some(e),
            Err(_) => Some(EmulatorError::Thread {
                message: "panicked".into(),
            }),
        }
    }
}

impl Drop for HardwareEmulator {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

/// A reply held back by a delay fault: it goes out at `due` while the physics goes on
/// answering newer commands, as a frame held up in a switch would.
struct Delayed {
    due: Instant,
    len: usize,
    to: SocketAddr,
    frame: [u8; STATE_LEN],
}

/// How long a receive waits at most, so that the loop sees a stop request.
const RECV_WAIT: Duration = Duration::from_millis(20);

/// Answers LowCmds until `stop`, or until the physics fails.
fn serve(
    socket: &UdpSocket,
    core: &mut ResponderCore<plant::Plant>,
    stop: &AtomicBool,
) -> Result<(), EmulatorError> {
    let mut rx = [0u8; RX_BUF_LEN];
    let mut delayed: Option<Delayed> = None;
    while !stop.load(Ordering::Acquire) {
        let wait = match &delayed {
            Some(d) => {
                let now = Instant::now();
                if now >= d.due {
                    let _ = socket.send_to(&d.frame[..d.len], d.to);
                    delayed = None;
                    continue;
                }
                (d.due - now).clamp(Duration::from_micros(1), RECV_WAIT)
            }
            None => RECV_WAIT,
        };
        socket
            .set_read_timeout(Some(wait))
            .map_err(EmulatorError::Socket)?;
        let (n, from) = match socket.recv_from(&mut rx) {
            Ok(x) => x,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                        | io::ErrorKind::ConnectionRefused
                ) =>
            {
                continue
            }
            Err(e) => return Err(EmulatorError::Socket(e)),
        };
        // Answer loopback peers only: never send anywhere else.
        if !from.ip().is_loopback() {
            continue;
        }
        let reply = core.handle(&rx[..n]);
        if let Some(e) = core.source_mut().error.take() {
            return Err(e);
        }
        let len = match reply {
            Reply::Now(len) => len,
            Reply::Delayed(len) => {
                let delay = core.faults.delay_us.load(Ordering::Relaxed);
                // One frame held back at a time; a newer delay replaces an older one's frame.
                let d = delayed.get_or_insert(Delayed {
                    due: Instant::now(),
                    len: 0,
                    to: from,
                    frame: [0; STATE_LEN],
                });
                d.due = Instant::now() + Duration::from_micros(delay);
                d.len = len;
                d.to = from;
                d.frame[..len].copy_from_slice(&core.reply()[..len]);
                continue;
            }
            Reply::Nothing => continue,
        };
        // A peer that went away is not the emulator's failure.
        let _ = socket.send_to(&core.reply()[..len], from);
    }
    Ok(())
}
