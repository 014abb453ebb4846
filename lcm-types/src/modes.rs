//! The operation modes and the controller's state-machine states: one Rust type each, with the
//! code it has in the messages and one printed name, so the configuration, the controller, the
//! operator tools and the run report all say the same thing.
//!
//! The codes are the `.lcm` constants (`user_command_t.MODE_*`, `controller_status_t.FSM_*`) and
//! every name is the constant's own name without its prefix; a test reads the `.lcm` files and
//! checks both, so a constant added or renamed there cannot be missed here.
//!
//! ```
//! use locoman_types::modes::{FsmId, ModeId};
//! use locoman_types::locoman::{controller_status_t, user_command_t};
//!
//! let m = ModeId::from_request(user_command_t::MODE_BIMANUAL_MANIPULATION).unwrap();
//! assert_eq!(m, Some(ModeId::BimanualManipulation));
//! assert_eq!(m.unwrap().key(), "bimanual_manipulation"); // configuration tables, serde
//! assert_eq!(m.unwrap().fsm(), FsmId::BimanualManipulation);
//! assert_eq!(FsmId::from_code(controller_status_t::FSM_STAND_UP), Some(FsmId::StandUp));
//! assert_eq!(FsmId::StandUp.name(), "STAND_UP");
//! assert_eq!(FsmId::name_of(42), "UNKNOWN");
//! ```

use crate::locoman::{controller_status_t, user_command_t};

/// An operation mode the operator can ask for (`user_command_t.mode_request`, `MODE_*`).
/// Every mode but [`ModeId::Passive`] is driven by the WBIC and has its own gains
/// ([`ModeId::DRIVEN`]); stance is the hub every other mode is entered from and left to.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum ModeId {
    /// No torque: the robot side damps.
    Passive,
    /// Standing on four feet, grippers stowed.
    Stance,
    /// Trotting with the grippers stowed.
    Locomotion,
    /// Three feet on the ground, one front foot used as the end effector.
    SingleFootManipulation,
    /// Three feet on the ground, one gripper manipulating.
    SingleGripperManipulation,
    /// Standing on the rear legs, both grippers manipulating.
    BimanualManipulation,
    /// Trotting while one gripper holds its orientation.
    LocoManipulation,
}

impl ModeId {
    /// Every mode, in the order of the `MODE_*` constants.
    pub const ALL: [ModeId; 7] = [
        ModeId::Passive,
        ModeId::Stance,
        ModeId::Locomotion,
        ModeId::SingleFootManipulation,
        ModeId::SingleGripperManipulation,
        ModeId::BimanualManipulation,
        ModeId::LocoManipulation,
    ];

    /// The modes the WBIC drives (each has a `[modes.<key>]` gains table), in that order.
    pub const DRIVEN: [ModeId; 6] = [
        ModeId::Stance,
        ModeId::Locomotion,
        ModeId::SingleFootManipulation,
        ModeId::SingleGripperManipulation,
        ModeId::BimanualManipulation,
        ModeId::LocoManipulation,
    ];

    /// `user_command_t.MODE_*` of this mode.
    pub const fn request(self) -> i8 {
        match self {
            ModeId::Passive => user_command_t::MODE_PASSIVE,
            ModeId::Stance => user_command_t::MODE_STANCE,
            ModeId::Locomotion => user_command_t::MODE_LOCOMOTION,
            ModeId::SingleFootManipulation => user_command_t::MODE_SINGLE_FOOT_MANIPULATION,
            ModeId::SingleGripperManipulation => user_command_t::MODE_SINGLE_GRIPPER_MANIPULATION,
            ModeId::BimanualManipulation => user_command_t::MODE_BIMANUAL_MANIPULATION,
            ModeId::LocoManipulation => user_command_t::MODE_LOCO_MANIPULATION,
        }
    }

    /// The mode a `user_command_t.mode_request` asks for: `Ok(None)` for `MODE_NONE` (keep the
    /// current mode), `Err(code)` for a code that is no mode.
    pub fn from_request(code: i8) -> Result<Option<ModeId>, i8> {
        if code == user_command_t::MODE_NONE {
            return Ok(None);
        }
        ModeId::ALL
            .into_iter()
            .find(|m| m.request() == code)
            .map(Some)
            .ok_or(code)
    }

    /// The state-machine state of this mode.
    pub const fn fsm(self) -> FsmId {
        match self {
            ModeId::Passive => FsmId::Passive,
            ModeId::Stance => FsmId::Stance,
            ModeId::Locomotion => FsmId::Locomotion,
            ModeId::SingleFootManipulation => FsmId::SingleFootManipulation,
            ModeId::SingleGripperManipulation => FsmId::SingleGripperManipulation,
            ModeId::BimanualManipulation => FsmId::BimanualManipulation,
            ModeId::LocoManipulation => FsmId::LocoManipulation,
        }
    }

    /// The printed name: the `MODE_*` constant without its prefix, e.g. `"LOCOMOTION"`.
    pub const fn name(self) -> &'static str {
        self.fsm().name()
    }

    /// The configuration and command-line key (serde's snake_case name), e.g.
    /// `"single_foot_manipulation"`.
    pub const fn key(self) -> &'static str {
        match self {
            ModeId::Passive => "passive",
            ModeId::Stance => "stance",
            ModeId::Locomotion => "locomotion",
            ModeId::SingleFootManipulation => "single_foot_manipulation",
            ModeId::SingleGripperManipulation => "single_gripper_manipulation",
            ModeId::BimanualManipulation => "bimanual_manipulation",
            ModeId::LocoManipulation => "loco_manipulation",
        }
    }

    /// The mode of a configuration or command-line key.
    pub fn from_key(key: &str) -> Option<ModeId> {
        ModeId::ALL.into_iter().find(|m| m.key() == key)
    }

    /// Whether the mode uses one side (`user_command_t.side`): single-foot, single-gripper and
    /// loco-manipulation.
    pub const fn is_sided(self) -> bool {
        matches!(
            self,
            ModeId::SingleFootManipulation
                | ModeId::SingleGripperManipulation
                | ModeId::LocoManipulation
        )
    }
}

impl std::fmt::Display for ModeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A state of the controller's state machine (`controller_status_t.fsm_state`, `FSM_*`): the
/// operation modes plus the stand-up and damping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FsmId {
    Passive,
    /// Joint-space rise to the stand pose (after a self-righting when needed).
    StandUp,
    Stance,
    Locomotion,
    SingleFootManipulation,
    SingleGripperManipulation,
    BimanualManipulation,
    LocoManipulation,
    /// A safety check failed: no torque until a new stance request.
    Damping,
}

impl FsmId {
    /// Every state, in the order of the `FSM_*` constants.
    pub const ALL: [FsmId; 9] = [
        FsmId::Passive,
        FsmId::StandUp,
        FsmId::Stance,
        FsmId::Locomotion,
        FsmId::SingleFootManipulation,
        FsmId::SingleGripperManipulation,
        FsmId::BimanualManipulation,
        FsmId::LocoManipulation,
        FsmId::Damping,
    ];

    /// `controller_status_t.FSM_*` of this state.
    pub const fn code(self) -> i8 {
        use controller_status_t as s;
        match self {
            FsmId::Passive => s::FSM_PASSIVE,
            FsmId::StandUp => s::FSM_STAND_UP,
            FsmId::Stance => s::FSM_STANCE,
            FsmId::Locomotion => s::FSM_LOCOMOTION,
            FsmId::SingleFootManipulation => s::FSM_SINGLE_FOOT_MANIPULATION,
            FsmId::SingleGripperManipulation => s::FSM_SINGLE_GRIPPER_MANIPULATION,
            FsmId::BimanualManipulation => s::FSM_BIMANUAL_MANIPULATION,
            FsmId::LocoManipulation => s::FSM_LOCO_MANIPULATION,
            FsmId::Damping => s::FSM_DAMPING,
        }
    }

    /// The state of a `controller_status_t.FSM_*` code.
    pub fn from_code(code: i8) -> Option<FsmId> {
        FsmId::ALL.into_iter().find(|s| s.code() == code)
    }

    /// The printed name: the `FSM_*` constant without its prefix, e.g. `"STAND_UP"`.
    pub const fn name(self) -> &'static str {
        match self {
            FsmId::Passive => "PASSIVE",
            FsmId::StandUp => "STAND_UP",
            FsmId::Stance => "STANCE",
            FsmId::Locomotion => "LOCOMOTION",
            FsmId::SingleFootManipulation => "SINGLE_FOOT_MANIPULATION",
            FsmId::SingleGripperManipulation => "SINGLE_GRIPPER_MANIPULATION",
            FsmId::BimanualManipulation => "BIMANUAL_MANIPULATION",
            FsmId::LocoManipulation => "LOCO_MANIPULATION",
            FsmId::Damping => "DAMPING",
        }
    }

    /// The name of a code as it arrived off the bus: `"UNKNOWN"` for a code that is no state.
    pub fn name_of(code: i8) -> &'static str {
        FsmId::from_code(code).map_or("UNKNOWN", FsmId::name)
    }

    /// The operation mode of this state, if it is one (not the stand-up or damping).
    pub const fn mode(self) -> Option<ModeId> {
        match self {
            FsmId::Passive => Some(ModeId::Passive),
            FsmId::Stance => Some(ModeId::Stance),
            FsmId::Locomotion => Some(ModeId::Locomotion),
            FsmId::SingleFootManipulation => Some(ModeId::SingleFootManipulation),
            FsmId::SingleGripperManipulation => Some(ModeId::SingleGripperManipulation),
            FsmId::BimanualManipulation => Some(ModeId::BimanualManipulation),
            FsmId::LocoManipulation => Some(ModeId::LocoManipulation),
            FsmId::StandUp | FsmId::Damping => None,
        }
    }
}

impl std::fmt::Display for FsmId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// `prefix`-named integer constants of `type_name` as written in `lcm-types/lcm/`.
    fn lcm_constants(type_name: &str, prefix: &str) -> BTreeMap<String, i64> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("lcm");
        let path = dir.join(format!("{type_name}.lcm"));
        let text = std::fs::read_to_string(&path).unwrap();
        let structs = lcm_gen_rs::parse::parse_str(&path.display().to_string(), &text).unwrap();
        structs[0]
            .constants
            .iter()
            .filter_map(|c| {
                let name = c.name.strip_prefix(prefix)?;
                match c.value {
                    lcm_gen_rs::ast::ConstValue::Int(v) => Some((name.to_owned(), v)),
                    lcm_gen_rs::ast::ConstValue::Float(_) => None,
                }
            })
            .collect()
    }

    #[test]
    fn fsm_names_and_codes_are_the_lcm_constants() {
        let want = lcm_constants("controller_status_t", "FSM_");
        let got: BTreeMap<String, i64> = FsmId::ALL
            .iter()
            .map(|s| (s.name().to_owned(), i64::from(s.code())))
            .collect();
        assert_eq!(got, want);
        for s in FsmId::ALL {
            assert_eq!(FsmId::from_code(s.code()), Some(s));
        }
    }

    #[test]
    fn mode_names_and_codes_are_the_lcm_constants() {
        let mut want = lcm_constants("user_command_t", "MODE_");
        assert_eq!(
            want.remove("NONE"),
            Some(i64::from(user_command_t::MODE_NONE))
        );
        let got: BTreeMap<String, i64> = ModeId::ALL
            .iter()
            .map(|m| (m.name().to_owned(), i64::from(m.request())))
            .collect();
        assert_eq!(got, want);
        for m in ModeId::ALL {
            assert_eq!(ModeId::from_request(m.request()), Ok(Some(m)));
            assert_eq!(m.fsm().mode(), Some(m));
            assert_eq!(ModeId::from_key(m.key()), Some(m));
        }
        assert_eq!(ModeId::from_request(user_command_t::MODE_NONE), Ok(None));
        assert_eq!(ModeId::from_request(42), Err(42));
        assert_eq!(FsmId::name_of(-3), "UNKNOWN");
    }

    #[test]
    fn mode_keys_are_serdes_snake_case_names() {
        #[derive(serde::Deserialize)]
        struct Doc {
            mode: ModeId,
        }
        for m in ModeId::ALL {
            let doc: Doc = toml::from_str(&format!("mode = \"{}\"", m.key())).unwrap();
            assert_eq!(doc.mode, m);
        }
        let err = toml::from_str::<Doc>("mode = \"trotting\"")
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("loco_manipulation"), "{err}");
    }
}
