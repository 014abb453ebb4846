//! The controller's configuration file: one TOML file with a table per part.
//!
//! ```toml
//! [fsm]          # state machine, stand-up, safety checks        (FsmConfig)
//! [righting]     # self-righting before a stand-up                (modes::righting::RightingConfig)
//! [operator]     # limits on operator input                       (OperatorConfig)
//! [manipulation] # manipulation modes: transitions, targets        (modes::ManipulationConfig)
//! [bimanual]     # bimanual manipulation: the kneel and sitting   (modes::BimanualConfig)
//! [command]      # velocity command limits and ramps              (gait::CommandConfig)
//! [gait]         # trot timing, swing height, footholds           (gait::GaitConfig)
//! [estimation]   # Kalman filter, kinematic estimator, contact    (estimation::EstimatorConfig)
//! [wbic.qp] [wbic.hierarchy] [wbic.modes.<mode>]   # whole-body controller (wbic::WbicConfig)
//! ```
//!
//! Every table and key is optional (defaults below and in each part's docs); unknown keys are
//! errors; every value is range-checked on load, and errors name the file, the key and the
//! allowed range. `controller/config/sim.toml` is the configuration of the simulated runs.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::estimation::EstimatorConfig;
use crate::gait::{CommandConfig, GaitConfig};
use crate::modes::righting::RightingConfig;
use crate::modes::{BimanualConfig, ManipulationConfig};
use crate::range::check_fields;
pub use crate::range::Range;
use crate::wbic::WbicConfig;

/// A configuration that could not be read, parsed or validated.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not valid TOML, an unknown table or key, or a value of the wrong type. `message` is the
    /// TOML parser's text: line, column, the offending line and what was expected.
    #[error("{source_name}: {message}")]
    Parse {
        source_name: String,
        message: String,
    },
    /// A value outside its allowed range (NaN and ±inf are outside every range). `key` is the
    /// full TOML path with the array index, e.g. `modes.locomotion.stance_leg_kp[1]`. `range`
    /// reads `a ..= b` (both ends allowed), `a <..= b` (a excluded), `a ..< b` (b excluded),
    /// `a <..< b` (both excluded).
    #[error("{source_name}: `{key}` = {value} is out of range (allowed: {range})")]
    OutOfRange {
        source_name: String,
        key: String,
        value: f64,
        range: Range,
    },
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The whole file.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    pub fsm: FsmConfig,
    pub righting: RightingConfig,
    pub operator: OperatorConfig,
    pub manipulation: ManipulationConfig,
    pub bimanual: BimanualConfig,
    pub command: CommandConfig,
    pub gait: GaitConfig,
    pub estimation: EstimatorConfig,
    pub wbic: WbicConfig,
}

/// The state machine: stand-up, transitions and safety checks.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct FsmConfig {
    /// Duration of the joint-space stand-up from any pose to the stand pose, s. Default 1.5.
    pub stand_up_duration: f64,
    /// Time the stand pose is held under joint PD before the WBIC takes over, s. Default 0.5.
    pub stand_up_settle: f64,
    /// Leg PD gains of the stand-up (hip, thigh, calf), N·m/rad and N·m·s/rad.
    /// Default kp [100, 100, 100], kd [2, 2, 2].
    pub stand_up_kp: [f64; 3],
    pub stand_up_kd: [f64; 3],
    /// Leg joint angles of the stand pose (hip, thigh, calf), rad. Default (0, 0.9, −1.8), the
    /// Go1 stand pose (DESIGN §5).
    pub stand_pose: [f64; 3],
    /// Time over which a new controller (the WBIC after the stand-up) blends in from the
    /// previous command, s: the torque step at a switch is at most the difference of the two
    /// commands times dt/blend_time. Default 0.25. Inside the trot, each foot's load ramps in
    /// after touch-down and out before lift-off (`gait.contact_ramp`). The documented bound:
    /// 12 N·m on any joint between two commands, for the feed-forward torque and for the
    /// whole commanded torque (eq. 9 evaluated at the state answered). The trot scenario test
    /// checks it through stand-up, stance, trot and stance (measured 8.9 and 9.0 N·m; 16 N·m
    /// without the load ramp), the on-its-back test through righting, rise and stance
    /// (0.1 and 2.5 N·m).
    pub blend_time: f64,
    /// Time over which stance moves the torso to its target, s. Default 1.0.
    pub stance_move_time: f64,
    /// Trunk height in stance and locomotion, m. Default 0.28 (DESIGN §6).
    pub nominal_height: f64,
    /// Safety: the largest roll or pitch before the controller gives up and damps, rad.
    /// Default 0.7 (40°).
    pub max_tilt: f64,
    /// Safety: consecutive ticks whose QP gave no forces before damping. Default 40 (0.1 s).
    pub max_qp_failures: u32,
    /// Safety: a stance foot further than this from where it stands in the stand pose (trunk
    /// frame, horizontal) ends locomotion (back to stance), m. Default 0.3.
    pub max_foot_offset: f64,
    /// Ticks after an ARM during which the robot side may still report PASSIVE. Default 20.
    pub arm_grace_ticks: u32,
}

impl Default for FsmConfig {
    fn default() -> FsmConfig {
        FsmConfig {
            stand_up_duration: 1.5,
            stand_up_settle: 0.5,
            stand_up_kp: [100.0; 3],
            stand_up_kd: [2.0; 3],
            stand_pose: [0.0, 0.9, -1.8],
            blend_time: 0.25,
            stance_move_time: 1.0,
            nominal_height: 0.28,
            max_tilt: 0.7,
            max_qp_failures: 40,
            max_foot_offset: 0.3,
            arm_grace_ticks: 20,
        }
    }
}

/// Limits on what the operator may ask (DESIGN §6, real robot). Requests beyond them are
/// refused, not clipped, and the refusal is reported on LOCOMAN_STATUS.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct OperatorConfig {
    /// Largest |torso offset| from the nominal stance pose: x, y, z (m), roll, pitch, yaw (rad).
    /// Default [0.06, 0.06, 0.2, 0.3, 0.3, 0.4].
    pub max_torso_offset: [f64; 6],
    /// Largest |velocity request| accepted (vx, vy m/s, yaw rate rad/s); the command ramps and
    /// clips further to `[command]`. Default [1.0, 1.0, 1.5].
    pub max_velocity_request: [f64; 3],
    /// Dead-man time, s of robot time: with no valid LOCOMAN_USER message for this long, a
    /// non-zero velocity request is set to zero (the trot ramps down and keeps stepping in
    /// place; the torso offsets stay) and LOCOMAN_STATUS says why. `locoman-teleop` sends at
    /// 20 Hz, also while replaying a scenario. Not applied when `locoman-controller
    /// --scenario` drives the controller itself. Default 0.5; 0 turns it off.
    pub timeout: f64,
}

impl Default for OperatorConfig {
    fn default() -> OperatorConfig {
        OperatorConfig {
            max_torso_offset: [0.06, 0.06, 0.2, 0.3, 0.3, 0.4],
            max_velocity_request: [1.0, 1.0, 1.5],
            timeout: 0.5,
        }
    }
}

impl FsmConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check_fields!(s, "fsm", self, {
            stand_up_duration: 0.2 ..= 10,
            stand_up_settle: 0 ..= 5,
            stand_up_kp: 0 ..= 500,
            stand_up_kd: 0 ..= 20,
            stand_pose[0]: -0.8 ..= 0.8,
            stand_pose[1]: -0.6 ..= 4.4,
            stand_pose[2]: -2.8 ..= -0.9,
            blend_time: 0 ..= 2,
            stance_move_time: 0.05 ..= 10,
            nominal_height: 0.15 ..= 0.38,
            max_tilt: 0.1 ..= 1.5,
            max_qp_failures: 1 ..= 4000,
            max_foot_offset: 0.02 ..= 1,
            arm_grace_ticks: 1 ..= 400,
        })
    }
}

impl OperatorConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check_fields!(s, "operator", self, {
            max_torso_offset: 0 ..= 0.5,
            max_velocity_request: 0 ..= 5,
            timeout: 0 ..= 10,
        })
    }
}

impl ControllerConfig {
    /// Parses and validates a whole configuration text; `source_name` names it in errors.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<ControllerConfig, ConfigError> {
        let cfg: ControllerConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            source_name: source_name.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        cfg.validate(source_name)?;
        Ok(cfg)
    }

    /// Reads, parses and validates a file.
    pub fn load(path: &Path) -> Result<ControllerConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        ControllerConfig::from_toml_str(&text, &path.display().to_string())
    }

    /// Checks every part; WBIC keys are reported with their `wbic.` prefix.
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        self.fsm.validate(s)?;
        self.righting.validate(s)?;
        self.operator.validate(s)?;
        self.manipulation.validate(s)?;
        self.bimanual.validate(s)?;
        self.command.validate(s)?;
        self.gait.validate(s)?;
        self.estimation.validate(s)?;
        self.wbic.validate(s).map_err(|e| match e {
            ConfigError::OutOfRange {
                source_name,
                key,
                value,
                range,
            } => ConfigError::OutOfRange {
                source_name,
                key: format!("wbic.{key}"),
                value,
                range,
            },
            other => other,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_an_empty_file_gives_them() {
        let cfg = ControllerConfig::from_toml_str("", "empty").unwrap();
        assert_eq!(cfg, ControllerConfig::default());
    }

    #[test]
    fn the_shipped_simulation_config_loads() {
        let text = include_str!("../config/sim.toml");
        let cfg = ControllerConfig::from_toml_str(text, "sim.toml").unwrap();
        assert!(
            cfg.command.max_velocity[0] >= 0.3,
            "the default scenario trots at 0.3 m/s"
        );
    }

    #[test]
    fn errors_name_the_key_of_each_part() {
        for (text, key) in [
            ("[fsm]\nmax_tilt = 3.0", "fsm.max_tilt"),
            (
                "[operator]\nmax_torso_offset = [0, 0, 0, 0, 0, 9]",
                "operator.max_torso_offset[5]",
            ),
            (
                "[wbic.qp]\nfriction_coefficient = -1",
                "wbic.qp.friction_coefficient",
            ),
            (
                "[[righting.keyframes]]\nduration = 0.5\nright = [0, 0, -1]\nleft = [0, 5, -1]",
                "righting.keyframes[0].left[1]",
            ),
        ] {
            match ControllerConfig::from_toml_str(text, "t.toml") {
                Err(ConfigError::OutOfRange { key: k, .. }) => assert_eq!(k, key),
                other => panic!("{text}: {other:?}"),
            }
        }
        let err = ControllerConfig::from_toml_str("[fsm]\nmax_tlit = 0.5", "t.toml").unwrap_err();
        assert!(err.to_string().contains("max_tlit"), "{err}");
        let err = ControllerConfig::from_toml_str("[wbic.modes.trotting]", "t.toml").unwrap_err();
        assert!(err.to_string().contains("trotting"), "{err}");
    }

    #[test]
    fn every_fsm_and_operator_key_reports_its_own_range() {
        for (text, message) in [
            (
                "[fsm]\nstand_up_duration = 0.1",
                "`fsm.stand_up_duration` = 0.1 is out of range (allowed: 0.2 ..= 10)",
            ),
            (
                "[fsm]\nstand_up_settle = 6",
                "`fsm.stand_up_settle` = 6 is out of range (allowed: 0 ..= 5)",
            ),
            (
                "[fsm]\nstand_up_kp = [1, 501, 1]",
                "`fsm.stand_up_kp[1]` = 501 is out of range (allowed: 0 ..= 500)",
            ),
            (
                "[fsm]\nstand_up_kd = [1, 1, 21]",
                "`fsm.stand_up_kd[2]` = 21 is out of range (allowed: 0 ..= 20)",
            ),
            (
                "[fsm]\nstand_pose = [0.9, 0.9, -1.8]",
                "`fsm.stand_pose[0]` = 0.9 is out of range (allowed: -0.8 ..= 0.8)",
            ),
            (
                "[fsm]\nstand_pose = [0, 4.5, -1.8]",
                "`fsm.stand_pose[1]` = 4.5 is out of range (allowed: -0.6 ..= 4.4)",
            ),
            (
                "[fsm]\nstand_pose = [0, 0.9, -0.8]",
                "`fsm.stand_pose[2]` = -0.8 is out of range (allowed: -2.8 ..= -0.9)",
            ),
            (
                "[fsm]\nblend_time = -1",
                "`fsm.blend_time` = -1 is out of range (allowed: 0 ..= 2)",
            ),
            (
                "[fsm]\nstance_move_time = 0",
                "`fsm.stance_move_time` = 0 is out of range (allowed: 0.05 ..= 10)",
            ),
            (
                "[fsm]\nnominal_height = 0.4",
                "`fsm.nominal_height` = 0.4 is out of range (allowed: 0.15 ..= 0.38)",
            ),
            (
                "[fsm]\nmax_tilt = 3.0",
                "`fsm.max_tilt` = 3 is out of range (allowed: 0.1 ..= 1.5)",
            ),
            (
                "[fsm]\nmax_qp_failures = 0",
                "`fsm.max_qp_failures` = 0 is out of range (allowed: 1 ..= 4000)",
            ),
            (
                "[fsm]\nmax_foot_offset = 2",
                "`fsm.max_foot_offset` = 2 is out of range (allowed: 0.02 ..= 1)",
            ),
            (
                "[fsm]\narm_grace_ticks = 401",
                "`fsm.arm_grace_ticks` = 401 is out of range (allowed: 1 ..= 400)",
            ),
            (
                "[operator]\nmax_velocity_request = [1, 6, 1]",
                "`operator.max_velocity_request[1]` = 6 is out of range (allowed: 0 ..= 5)",
            ),
            (
                "[operator]\ntimeout = 11",
                "`operator.timeout` = 11 is out of range (allowed: 0 ..= 10)",
            ),
        ] {
            let err = ControllerConfig::from_toml_str(text, "t.toml").unwrap_err();
            assert_eq!(err.to_string(), format!("t.toml: {message}"), "{text}");
        }
    }
}
