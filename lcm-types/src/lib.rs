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

pub mod devices;
pub mod modes;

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
    /// `param_request_t`, any client (locoman-param) → controller.
    pub const PARAM_REQUEST: &str = "LOCOMAN_PARAM_REQUEST";
    /// `param_response_t`, controller → any: every answer, and the record of every change.
    pub const PARAM_RESPONSE: &str = "LOCOMAN_PARAM_RESPONSE";

    /// Every channel with the LCM type it carries.
    pub const ALL: [(&str, &str); 10] = [
        (STATE, "locoman.robot_state_t"),
        (COMMAND, "locoman.joint_command_t"),
        (USER, "locoman.user_command_t"),
        (ESTIMATE, "locoman.estimator_state_t"),
        (STATUS, "locoman.controller_status_t"),
        (WBIC, "locoman.wbic_debug_t"),
        (ESTOP, "locoman.estop_t"),
        (SIM_TRUTH, "locoman.sim_truth_t"),
        (PARAM_REQUEST, "locoman.param_request_t"),
        (PARAM_RESPONSE, "locoman.param_response_t"),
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

    /// A leg, in message order.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
    pub enum Leg {
        FrontRight = 0,
        FrontLeft = 1,
        RearRight = 2,
        RearLeft = 3,
    }

    impl Leg {
        pub const ALL: [Leg; NUM_LEGS] = [
            Leg::FrontRight,
            Leg::FrontLeft,
            Leg::RearRight,
            Leg::RearLeft,
        ];

        /// Index 0..3 (FR, FL, RR, RL).
        pub const fn index(self) -> usize {
            self as usize
        }

        /// Short name, the prefix of its joints and frames: `"FR"`, `"FL"`, `"RR"`, `"RL"`.
        pub const fn name(self) -> &'static str {
            ["FR", "FL", "RR", "RL"][self.index()]
        }

        /// Name of the foot frame in the robot description.
        pub const fn foot_frame(self) -> &'static str {
            ["FR_foot", "FL_foot", "RR_foot", "RL_foot"][self.index()]
        }

        /// Index of the leg's hip joint in the 18-joint order.
        pub const fn first_joint(self) -> usize {
            leg_start(self.index())
        }
    }

    /// Which side of the robot: the side of a single-arm mode (`user_command_t.side`), the
    /// front leg and the arm on it.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
    pub enum Side {
        Right = 0,
        Left = 1,
    }

    impl Side {
        pub const ALL: [Side; 2] = [Side::Right, Side::Left];

        /// Index 0..1 (right, left).
        pub const fn index(self) -> usize {
            self as usize
        }

        /// `user_command_t.SIDE_*` of this side.
        pub const fn code(self) -> i8 {
            match self {
                Side::Right => crate::locoman::user_command_t::SIDE_RIGHT,
                Side::Left => crate::locoman::user_command_t::SIDE_LEFT,
            }
        }

        /// The side of a `user_command_t.side` code.
        pub fn from_code(code: i8) -> Option<Side> {
            Side::ALL.into_iter().find(|s| s.code() == code)
        }

        /// `"RIGHT"` or `"LEFT"`: the `SIDE_*` constant without its prefix.
        pub const fn name(self) -> &'static str {
            ["RIGHT", "LEFT"][self.index()]
        }

        /// The front leg on this side.
        pub const fn front_leg(self) -> Leg {
            match self {
                Side::Right => Leg::FrontRight,
                Side::Left => Leg::FrontLeft,
            }
        }

        /// The arm on this side's front calf.
        pub const fn arm(self) -> Arm {
            match self {
                Side::Right => Arm::Right,
                Side::Left => Arm::Left,
            }
        }
    }

    /// A loco-manipulator, mounted on a front calf.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
    pub enum Arm {
        /// On the front-right calf; joints 12..14.
        Right = 0,
        /// On the front-left calf; joints 15..17.
        Left = 1,
    }

    impl Arm {
        pub const ALL: [Arm; 2] = [Arm::Right, Arm::Left];

        /// Index 0..1 (right, left).
        pub const fn index(self) -> usize {
            self as usize
        }

        /// The arm on the other side.
        pub const fn other(self) -> Arm {
            match self {
                Arm::Right => Arm::Left,
                Arm::Left => Arm::Right,
            }
        }

        /// The side the arm is on.
        pub const fn side(self) -> Side {
            match self {
                Arm::Right => Side::Right,
                Arm::Left => Side::Left,
            }
        }

        /// Short name, the prefix of its joints and frames: `"FR"` or `"FL"` (the calf it is
        /// mounted on).
        pub const fn name(self) -> &'static str {
            self.side().front_leg().name()
        }

        /// Name of the gripper frame in the robot description.
        pub const fn gripper_frame(self) -> &'static str {
            ["FR_gripper", "FL_gripper"][self.index()]
        }

        /// Index of the arm's first joint in the 18-joint order.
        pub const fn first_joint(self) -> usize {
            arm_start(self.index())
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn legs_and_arms_name_their_joints() {
            for leg in Leg::ALL {
                assert_eq!(NAMES[leg.first_joint()], format!("{}_hip", leg.name()));
                assert!(leg.foot_frame().starts_with(leg.name()));
            }
            for arm in Arm::ALL {
                assert_eq!(NAMES[arm.first_joint()], format!("{}_arm_j1", arm.name()));
                assert_eq!(arm.side().arm(), arm);
                assert!(arm.gripper_frame().starts_with(arm.name()));
            }
            for side in Side::ALL {
                assert_eq!(Side::from_code(side.code()), Some(side));
                assert_eq!(side.arm().name(), side.front_leg().name());
            }
            assert_eq!(Side::from_code(7), None);
        }
    }
}
