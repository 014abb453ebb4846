//! What the hardware tests share: configurations, a Go1 answered in memory by the driver's
//! own responder, a Dynamixel emulator on a pseudo-terminal, and the LocoMan joint limits.

#![allow(dead_code)] // each test binary uses its own part

use std::sync::{Arc, Mutex};

use locoman_dynamixel::{ArmConfig, Emulator, EmulatorConfig, SerialConfig, SerialTransport};
use locoman_go1::{Faults, LowCmd, LowState, MemoryTransport, ResponderCore};
use locoman_hardware::config::HardwareConfig;
use locoman_hardware::{Go1Legs, HardwareBackend};
use locoman_robot::limits::JointLimits;

pub const SERVO_IDS: [u8; 8] = [1, 2, 3, 4, 5, 6, 7, 8];

/// Standing joint angles (message order) well inside the limits.
pub fn stand_q() -> [f64; 12] {
    std::array::from_fn(|j| [0.05, 0.9, -1.8][j % 3])
}

/// Arm model angles (arm-bus order) inside the URDF limits, grippers inside their range.
pub const ARM_Q: [f64; 8] = [1.0, 0.3, -0.4, 0.3, 1.2, -0.2, 0.5, 0.25];

pub fn limits() -> JointLimits {
    locoman_hardware::limits::description_limits().unwrap()
}

/// A configuration for tests: memory or loopback addresses, lockstep clock; `arms` adds the
/// arm table with test deadlines (a pty emulator thread on a shared 2-core machine can be
/// descheduled for longer than a real bus's 3 ms).
pub fn config(extra: &str, arms: bool) -> HardwareConfig {
    let arms_table = if arms {
        "[arms]\nenabled = true\nport = \"unused\"\ncycle_period_us = 2500\n\
         [arms.bus]\nreply_timeout_us = 50000\n"
    } else {
        "[arms]\nenabled = false\n"
    };
    let text = format!(
        "[legs]\ninterface = \"go1_udp\"\n{extra}\n[legs.go1]\nrobot = \"127.0.0.1:8007\"\n\
         local = \"127.0.0.1:0\"\n{arms_table}[clock]\nkind = \"lockstep\"\n"
    );
    HardwareConfig::from_toml_str(&text, "test").unwrap()
}

/// What the memory Go1 answers with, and the commands it saw.
#[derive(Debug, Default)]
pub struct Go1World {
    pub state: LowState,
    pub commands: Vec<LowCmd>,
}

pub type Backend<A = SerialTransport> = HardwareBackend<Go1Legs<MemoryTransport>, A>;

/// A standing Go1 at 87 % charge, answered in memory.
pub fn world() -> Arc<Mutex<Go1World>> {
    let mut state = LowState::default();
    let q = stand_q();
    for (m, q) in state.motors.iter_mut().zip(q) {
        m.q = q as f32;
        m.temperature = 35;
    }
    state.bms.soc = 87;
    state.imu.accelerometer = [0.0, 0.0, 9.81];
    Arc::new(Mutex::new(Go1World {
        state,
        commands: Vec::new(),
    }))
}

/// Go1 legs over a memory transport answered by the driver's responder, which serves
/// `world`'s state and records every command.
pub fn go1_legs(
    config: &HardwareConfig,
    world: &Arc<Mutex<Go1World>>,
) -> (Go1Legs<MemoryTransport>, Arc<Faults>) {
    let w = Arc::clone(world);
    let core = ResponderCore::new(move |cmd: &LowCmd, state: &mut LowState| {
        let mut w = w.lock().unwrap();
        w.commands.push(*cmd);
        *state = w.state;
    });
    let faults = Arc::clone(&core.faults);
    let transport = MemoryTransport::with_peer(16, core.memory_peer());
    let go1 = config.legs.go1.as_ref().unwrap();
    (
        Go1Legs::new(transport, go1, config.legs.damping_kd).unwrap(),
        faults,
    )
}

/// A backend without arms over the memory Go1.
pub fn go1_backend(extra: &str) -> (Backend, Arc<Mutex<Go1World>>, Arc<Faults>) {
    let config = config(extra, false);
    let w = world();
    let (legs, faults) = go1_legs(&config, &w);
    (HardwareBackend::new(config, legs, None), w, faults)
}

/// Eight emulated XC330s on a pty, at [`ARM_Q`] under `arm_config`'s mapping.
pub fn servo_emulator(arm_config: &ArmConfig) -> Emulator {
    let emu = Emulator::spawn_pty(&SERVO_IDS, EmulatorConfig::default()).unwrap();
    for (i, &id) in SERVO_IDS.iter().enumerate() {
        emu.set_position(id, arm_config.angle_to_ticks(i, ARM_Q[i]).rem_euclid(4096));
    }
    emu
}

pub fn open_pty(emu: &Emulator) -> SerialTransport {
    SerialTransport::open(&SerialConfig::new(emu.slave_path().unwrap())).unwrap()
}

/// A backend with the memory Go1 and the arms on `emu`'s pty.
pub fn full_backend(extra: &str, emu: &Emulator) -> (Backend, Arc<Mutex<Go1World>>, Arc<Faults>) {
    let config = config(extra, true);
    let w = world();
    let (legs, faults) = go1_legs(&config, &w);
    let arms = open_pty(emu);
    (HardwareBackend::new(config, legs, Some(arms)), w, faults)
}
