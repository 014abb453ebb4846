//! The LocoMan message set: Rust types generated at build time from `lcm-types/lcm/*.lcm` by
//! `lcm-gen-rs`, byte-compatible with the official lcm-gen output for the same files (so
//! lcm-spy, lcm-logger and Python scripts read them), plus the channel names and joint order.
//!
//! ```
//! use locoman_types::{locoman::joint_command_t, channels, Message};
//!
//! let mut cmd = joint_command_t::default();
//! cmd.seq = 1;
//! cmd.kd = [1.0; 18];
//! let mut buf = [0u8; 1024];
//! let n = cmd.encode(&mut buf).unwrap();
//! assert_eq!(n, cmd.encoded_size());
//! assert_eq!(joint_command_t::decode(&buf[..n]).unwrap(), cmd);
//! assert_eq!(channels::COMMAND, "LOCOMAN_COMMAND");
//! ```

pub use lcm_codec::{DecodeError, EncodeError, Message};

include!(concat!(env!("OUT_DIR"), "/mod.rs"));

/// LCM channel names, one per role (DESIGN.md §3). Each carries exactly one type.
pub mod channels {
    /// `robot_state_t`, robot side → controller, once per control period.
    pub const STATE: &str = "LOCOMAN_STATE";
    /// `joint_command_t`, controller → robot side, one per state.
    pub const COMMAND: &str = "LOCOMAN_COMMAND";
    /// `user_command_t`, teleop or scenario runner → controller.
    pub const USER: &str = "LOCOMAN_USER";
    /// `estimator_state_t`, controller → any.
    pub const ESTIMATE: &str = "LOCOMAN_ESTIMATE";
    /// `controller_status_t`, controller → any.
    pub const STATUS: &str = "LOCOMAN_STATUS";
    /// `wbic_debug_t`, controller → any.
    pub const WBIC: &str = "LOCOMAN_WBIC";
    /// `estop_t`, any → robot side.
    pub const ESTOP: &str = "LOCOMAN_ESTOP";
    /// `sim_truth_t`, sim-bridge → any (never read by the controller).
    pub const SIM_TRUTH: &str = "LOCOMAN_SIM_TRUTH";

    /// Every channel with the LCM type it carries.
    pub const ALL: [(&str, &str); 8] = [
        (STATE, "locoman.robot_state_t"),
        (COMMAND, "locoman.joint_command_t"),
        (USER, "locoman.user_command_t"),
        (ESTIMATE, "locoman.estimator_state_t"),
        (STATUS, "locoman.controller_status_t"),
        (WBIC, "locoman.wbic_debug_t"),
        (ESTOP, "locoman.estop_t"),
        (SIM_TRUTH, "locoman.sim_truth_t"),
    ];
}

/// The joint order of every 18-entry joint array in the messages.
pub mod joints {
    /// Number of joints: 12 leg joints and 6 manipulator joints.
    pub const NUM_JOINTS: usize = 18;
    /// Number of legs.
    pub const NUM_LEGS: usize = 4;

    /// Joint names in message order: legs FR, FL, RR, RL × (hip, thigh, calf), then the right
    /// arm (on the FR calf) j1..j3, then the left arm (on the FL calf) j1..j3.
    pub const NAMES: [&str; NUM_JOINTS] = [
        "FR_hip",
        "FR_thigh",
        "FR_calf",
        "FL_hip",
        "FL_thigh",
        "FL_calf",
        "RR_hip",
        "RR_thigh",
        "RR_calf",
        "RL_hip",
        "RL_thigh",
        "RL_calf",
        "FR_arm_j1",
        "FR_arm_j2",
        "FR_arm_j3",
        "FL_arm_j1",
        "FL_arm_j2",
        "FL_arm_j3",
    ];

    /// Index of the first joint (hip) of leg `leg` (0 FR, 1 FL, 2 RR, 3 RL).
    pub const fn leg_start(leg: usize) -> usize {
        3 * leg
    }

    /// Index of the first joint of the right (0) or left (1) arm.
    pub const fn arm_start(side: usize) -> usize {
        12 + 3 * side
    }
}
