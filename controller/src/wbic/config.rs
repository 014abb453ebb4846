//! Configuration of the whole-body impulse controller (WBIC): the task-space gains of the
//! null-space hierarchy (eq. (2)), the joint-level PD gains sent with every command (eq. (9)),
//! the weights and limits of the contact-force QP (eq. (7)) and the pseudo-inverse cut-off of
//! the hierarchy. Gains differ per operation mode ([`ModeId::DRIVEN`]: every mode but passive has
//! a table); every default is a number of the LocoMan
//! paper's appendix (Tables V and VI) unless its doc comment says otherwise.
//!
//! The configuration is a TOML file (`controller/config/wbic.toml` ships the full default one).
//! Every table and key is optional and a mode table may set any subset of [`ModeGains`]' keys;
//! everything left out keeps the built-in default of that mode. Unknown keys are errors, and
//! the loaded values are validated, with errors that name the file, the key and the allowed
//! range.
//!
//! ```
//! use locoman_controller::wbic::WbicConfig;
//! use locoman_types::modes::ModeId;
//!
//! let text = "
//! [qp]
//! friction_coefficient = 0.5
//!
//! [modes.locomotion]
//! stance_leg_kp = [40, 40, 40]
//! ";
//! let cfg = WbicConfig::from_toml_str(text, "example.toml").unwrap();
//! assert_eq!(cfg.qp.friction_coefficient, 0.5);
//! assert_eq!(cfg.mode(ModeId::Locomotion).stance_leg_kp, [40.0; 3]);
//! // Everything else keeps its default, per mode.
//! assert_eq!(cfg.mode(ModeId::Locomotion).stance_leg_kd, [1.0; 3]);
//! assert_eq!(cfg.mode(ModeId::BimanualManipulation).stance_leg_kp, [100.0; 3]);
//!
//! let err = WbicConfig::from_toml_str("[modes.stance]\nswing_leg_kd = [1, 1, 99]", "w.toml");
//! assert_eq!(
//!     err.unwrap_err().to_string(),
//!     "w.toml: `modes.stance.swing_leg_kd[2]` = 99 is out of range (allowed: 0 ..= 20)"
//! );
//! ```

use std::fmt::Write as _;
use std::path::Path;

use locoman_types::modes::ModeId;
use serde::de::{Error as _, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::range::Range;

/// Position of a mode's gains table ([`ModeId::DRIVEN`] order); `None` for passive, which has
/// none.
fn table_index(mode: ModeId) -> Option<usize> {
    ModeId::DRIVEN.iter().position(|&m| m == mode)
}

/// The `[modes.<key>]` table names, [`ModeId::key`] of the driven modes.
const TABLE_KEYS: [&str; 6] = {
    let mut keys = [""; 6];
    let mut i = 0;
    while i < keys.len() {
        keys[i] = ModeId::DRIVEN[i].key();
        i += 1;
    }
    keys
};

/// Role of a leg in the current tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegRole {
    /// Foot on the ground, carrying load.
    Stance,
    /// Foot in the air (stepping, or used as a manipulator).
    Swing,
}

/// Declares the gains of a mode once: the field of [`ModeGains`] with its doc, its allowed
/// range, its one-line description in the TOML template and its default (an expression over
/// the [`TableDefaults`] `$d`). From that list come the struct, its field table (key, value,
/// range, description) and the partial `[modes.<key>]` table that overrides some of them.
macro_rules! mode_gains {
    (defaults($d:ident) { $( $(#[$doc:meta])* $field:ident: $range:expr, $what:literal, $default:expr; )* }) => {
        /// Gains of one operation mode. Arrays are `[x, y, z]` for task gains,
        /// `[hip, thigh, calf]` for legs and `[j1, j2, j3]` for arms. The defaults
        /// ([`ModeGains::defaults`]) are listed per field; "Table V/VI" are the appendix tables
        /// of the LocoMan paper.
        #[derive(Debug, Clone, Copy, PartialEq, Serialize)]
        pub struct ModeGains {
            $( $(#[$doc])* pub $field: [f64; 3], )*
        }

        /// Number of gains of a mode.
        const GAIN_COUNT: usize = [$(stringify!($field)),*].len();

        impl ModeGains {
            fn from_table($d: &TableDefaults) -> ModeGains {
                ModeGains { $( $field: $default, )* }
            }

            /// Every gain with its TOML key, allowed range and a one-line description, in file
            /// order. The key is the field's own name (`stringify!`), so it cannot drift from
            /// the field.
            fn fields(&self) -> [(&'static str, &[f64; 3], Allowed, &'static str); GAIN_COUNT] {
                [$((stringify!($field), &self.$field, $range, $what)),*]
            }

            /// Every gain `s` of the way from `from` to `to` (0: `from`, 1: `to`), entry by
            /// entry: the gains in force while a change ramps in.
            fn blend(from: &ModeGains, to: &ModeGains, s: f64) -> ModeGains {
                let mix = |a: &[f64; 3], b: &[f64; 3]| std::array::from_fn(|i| a[i] + s * (b[i] - a[i]));
                ModeGains { $( $field: mix(&from.$field, &to.$field), )* }
            }
        }

        /// One `[modes.<key>]` table: the keys it sets, applied over that mode's defaults.
        #[derive(Debug, Default, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct GainsPatch {
            $( $field: Option<[f64; 3]>, )*
        }

        impl GainsPatch {
            fn apply(self, g: &mut ModeGains) {
                $( if let Some(v) = self.$field {
                    g.$field = v;
                } )*
            }
        }
    };
}

/// The numbers in which the modes' default gains differ.
struct TableDefaults {
    /// Table V: the torso damping is the only task gain that differs between modes.
    torso_kd: f64,
    /// Table VI: joint PD of stance and swing legs.
    stance_kp: f64,
    stance_kd: f64,
    swing_kp: f64,
    swing_kd: f64,
}

mode_gains! {
    defaults(d) {
    /// Torso position task, Kp of the acceleration command of eq. (2), 1/s².
    /// Default `[100, 100, 100]` in every mode (Table V).
    torso_position_kp: TASK_GAIN, "1/s², torso position task, eq. (2)", [100.0; 3];
    /// Torso position task, Kd of eq. (2), 1/s. Default `[10, 10, 10]` in stance, locomotion
    /// and loco-manipulation (Table V "Locomotion" row; stance uses it too) and `[1, 1, 1]` in
    /// single-foot, single-gripper and bimanual manipulation (Table V "Manipulation" row).
    torso_position_kd: TASK_GAIN, "1/s, torso position task, eq. (2)", [d.torso_kd; 3];
    /// Torso orientation task, Kp of eq. (2), 1/s². Default `[100, 100, 100]` in every mode
    /// (Table V).
    torso_orientation_kp: TASK_GAIN, "1/s², torso orientation task, eq. (2)", [100.0; 3];
    /// Torso orientation task, Kd of eq. (2), 1/s. Default as [`Self::torso_position_kd`]:
    /// `[10, 10, 10]` in stance, locomotion and loco-manipulation, `[1, 1, 1]` in the three
    /// manipulation modes (Table V).
    torso_orientation_kd: TASK_GAIN, "1/s, torso orientation task, eq. (2)", [d.torso_kd; 3];
    /// Foot position task (swing feet and a manipulating foot), Kp of eq. (2), 1/s².
    /// Default `[100, 100, 100]` in every mode (Table V).
    foot_position_kp: TASK_GAIN, "1/s², foot position task, eq. (2)", [100.0; 3];
    /// Foot position task, Kd of eq. (2), 1/s. Default `[10, 10, 10]` in every mode (Table V).
    foot_position_kd: TASK_GAIN, "1/s, foot position task, eq. (2)", [10.0; 3];
    /// Gripper position task, Kp of eq. (2), 1/s². Default `[100, 100, 100]` in every mode
    /// (Table V).
    gripper_position_kp: TASK_GAIN, "1/s², gripper position task, eq. (2)", [100.0; 3];
    /// Gripper position task, Kd of eq. (2), 1/s. Default `[10, 10, 10]` in every mode
    /// (Table V).
    gripper_position_kd: TASK_GAIN, "1/s, gripper position task, eq. (2)", [10.0; 3];
    /// Gripper orientation task, Kp of eq. (2), 1/s². Default `[100, 100, 100]` in every mode
    /// (Table V).
    gripper_orientation_kp: TASK_GAIN, "1/s², gripper orientation task, eq. (2)", [100.0; 3];
    /// Gripper orientation task, Kd of eq. (2), 1/s. Default `[10, 10, 10]` in every mode
    /// (Table V).
    gripper_orientation_kd: TASK_GAIN, "1/s, gripper orientation task, eq. (2)", [10.0; 3];
    /// Joint posture task (holds a stowed arm at its joint angles), Kp, 1/s².
    /// Default `[100, 100, 100]` in every mode (not in the paper: the Table V task stiffness).
    posture_kp: TASK_GAIN, "1/s², joint posture task (stowed arm)", [100.0; 3];
    /// Joint posture task, Kd, 1/s. Default `[20, 20, 20]` in every mode (not in the paper:
    /// critically damped, 2·√kp).
    posture_kd: TASK_GAIN, "1/s, joint posture task (stowed arm)", [20.0; 3];
    /// Joint PD of stance legs, Kp of eq. (9), N·m/rad. Default (Table VI) 30 in stance,
    /// locomotion and loco-manipulation, 60 in single-foot and single-gripper manipulation
    /// ("single-arm manipulation"), 100 in bimanual manipulation.
    stance_leg_kp: LEG_KP, "N·m/rad, joint PD of stance legs [hip, thigh, calf], eq. (9)", [d.stance_kp; 3];
    /// Joint PD of stance legs, Kd of eq. (9), N·m·s/rad. Default (Table VI) 1 in stance,
    /// locomotion and loco-manipulation, 2 in single-foot and single-gripper manipulation,
    /// 2.5 in bimanual manipulation (Table VI leaves this entry blank; 2.5 is the value of the
    /// public LocoMan configuration).
    stance_leg_kd: LEG_KD, "N·m·s/rad, joint PD of stance legs, eq. (9)", [d.stance_kd; 3];
    /// Joint PD of swing legs, Kp of eq. (9), N·m/rad. Default (Table VI) 30 in stance,
    /// locomotion and bimanual manipulation, 20 in loco-manipulation, 60 in single-foot and
    /// single-gripper manipulation.
    swing_leg_kp: LEG_KP, "N·m/rad, joint PD of swing legs [hip, thigh, calf], eq. (9)", [d.swing_kp; 3];
    /// Joint PD of swing legs, Kd of eq. (9), N·m·s/rad. Default (Table VI) 1 in stance,
    /// locomotion and bimanual manipulation, 0.8 in loco-manipulation, 2 in single-foot and
    /// single-gripper manipulation.
    swing_leg_kd: LEG_KD, "N·m·s/rad, joint PD of swing legs, eq. (9)", [d.swing_kd; 3];
    /// Joint PD of the arm joints, Kp, N·m/rad. Default `[1, 1, 1]` in every mode. This is for
    /// the torque-driven arm joints of the simulation; on the real robot the Dynamixel driver
    /// runs the servo's own position loop.
    arm_kp: ARM_KP, "N·m/rad, joint PD of the arm joints [j1, j2, j3] (simulation)", [1.0; 3];
    /// Joint PD of the arm joints, Kd, N·m·s/rad. Default `[0.03, 0.03, 0.03]` in every mode
    /// (simulated arm joints, as [`Self::arm_kp`]).
    arm_kd: ARM_KD, "N·m·s/rad, joint PD of the arm joints (simulation)", [0.03; 3];
    }
}

impl ModeGains {
    /// The built-in gains of `mode` (Tables V and VI of the LocoMan paper; see the fields).
    /// Passive has no table and gets those of stance.
    pub fn defaults(mode: ModeId) -> ModeGains {
        use ModeId::*;
        let torso_kd = match mode {
            Passive | Stance | Locomotion | LocoManipulation => 10.0,
            SingleFootManipulation | SingleGripperManipulation | BimanualManipulation => 1.0,
        };
        let (stance_kp, stance_kd, swing_kp, swing_kd) = match mode {
            Passive | Stance | Locomotion => (30.0, 1.0, 30.0, 1.0),
            LocoManipulation => (30.0, 1.0, 20.0, 0.8),
            SingleFootManipulation | SingleGripperManipulation => (60.0, 2.0, 60.0, 2.0),
            BimanualManipulation => (100.0, 2.5, 30.0, 1.0),
        };
        let mut g = ModeGains::from_table(&TableDefaults {
            torso_kd,
            stance_kp,
            stance_kd,
            swing_kp,
            swing_kd,
        });
        if mode == LocoManipulation {
            // Not Table V's 100 / 10: the trotting calf keeps turning the gripper away
            // (4.7° → 4.1° worst in the same runs with 400 / 40, still critically damped).
            g.gripper_orientation_kp = [400.0; 3];
            g.gripper_orientation_kd = [40.0; 3];
        }
        g
    }

    /// `(kp, kd)` of a leg in this role.
    pub fn leg_gains(&self, role: LegRole) -> (&[f64; 3], &[f64; 3]) {
        match role {
            LegRole::Stance => (&self.stance_leg_kp, &self.stance_leg_kd),
            LegRole::Swing => (&self.swing_leg_kp, &self.swing_leg_kd),
        }
    }
}

/// Weights and limits of the contact-force QP of eq. (7).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct QpConfig {
    /// Q1 of eq. (7): weight of the contact forces, per N². Default 1e-5.
    pub force_weight: f64,
    /// Q2 of eq. (7): weight of the floating-base acceleration relaxation, linear x, y, z
    /// (world frame, (m/s²)⁻²) then angular x, y, z (base frame, (rad/s²)⁻²).
    /// Default `[2e4, 2e4, 5e3, 1e3, 1e3, 200]`: the public LocoMan implementation's
    /// `[20, 20, 5, 1, 1, 0.2]` times 1000, with its Q1 unchanged.
    ///
    /// Why scaled: the QP trades force for relaxation at the ratio Q1/Q2. For a robot of mass
    /// m standing on n feet the vertical optimum gives up the fraction ≈ Q1·m²/(n·Q2z) of the
    /// weight to a downward relaxation: 7.6e-5 with the public weights (the robot is held
    /// 9 mN short and the torso task's acceleration is not what the torques realize), 7.6e-8
    /// with these. Only the ratio matters; the pattern across the six axes, which decides what
    /// gives way when the friction cone cannot supply a demand, is the public one.
    pub relaxation_weight: [f64; 6],
    /// μ of the friction pyramid, dimensionless. Default 0.6.
    pub friction_coefficient: f64,
    /// Smallest normal force of a stance foot, N. Default 0.
    pub fz_min: f64,
    /// Largest normal force of a stance foot, N per foot. Default 150.
    pub fz_max: f64,
    /// Largest violation of a force constraint (friction pyramid or `fz` bound) the QP solver
    /// accepts, N. Default 1e-5: the solution is exact otherwise (the active-set method ends
    /// on the constraints it has made active), so this only decides when a row counts as
    /// violated.
    pub tolerance: f64,
    /// Most rows the QP solver may add to or drop from its active set in one solve. Default
    /// 50 (the tests' hardest QPs need about 22).
    pub max_iterations: u32,
}

impl Default for QpConfig {
    fn default() -> Self {
        QpConfig {
            force_weight: 1e-5,
            relaxation_weight: [2e4, 2e4, 5e3, 1e3, 1e3, 200.0],
            friction_coefficient: 0.6,
            fz_min: 0.0,
            fz_max: 150.0,
            tolerance: 1e-5,
            max_iterations: 50,
        }
    }
}

/// Numerics of the null-space task hierarchy.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct HierarchyConfig {
    /// Relative cut-off of the pseudo-inverses: singular values σ ≤ max(pinv_rcond·σ_max,
    /// pinv_atol) count as zero. Default 1e-3.
    pub pinv_rcond: f64,
    /// Absolute cut-off of the pseudo-inverses (see [`Self::pinv_rcond`]). Default 1e-9.
    pub pinv_atol: f64,
}

impl Default for HierarchyConfig {
    fn default() -> Self {
        HierarchyConfig {
            pinv_rcond: 1e-3,
            pinv_atol: 1e-9,
        }
    }
}

/// Everything the WBIC is configured with. `WbicConfig::default()` is the built-in
/// configuration, identical to the shipped `controller/config/wbic.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct WbicConfig {
    /// The contact-force QP.
    pub qp: QpConfig,
    /// The task hierarchy.
    pub hierarchy: HierarchyConfig,
    /// Gains of each driven mode, in [`ModeId::DRIVEN`] order.
    modes: [ModeGains; 6],
}

impl Default for WbicConfig {
    fn default() -> Self {
        WbicConfig {
            qp: QpConfig::default(),
            hierarchy: HierarchyConfig::default(),
            modes: ModeId::DRIVEN.map(ModeGains::defaults),
        }
    }
}

impl WbicConfig {
    /// Parses `text` (the TOML format of the module docs) over the defaults and validates the
    /// result. `source_name` (usually the file name) prefixes every error.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<WbicConfig, ConfigError> {
        let cfg: WbicConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            source_name: source_name.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        cfg.validate(source_name)?;
        Ok(cfg)
    }

    /// Reads, parses and validates the file at `path`; errors name the file.
    pub fn load(path: &Path) -> Result<WbicConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        WbicConfig::from_toml_str(&text, &path.display().to_string())
    }

    /// Checks every value against its allowed range (listed in `controller/config/wbic.toml`
    /// and in the comments of [`Self::to_toml_string`]); the first value outside gives
    /// [`ConfigError::OutOfRange`] naming `source_name`, the key and the range.
    pub fn validate(&self, source_name: &str) -> Result<(), ConfigError> {
        let out_of_range = |key: String, value: f64, range: &Allowed| ConfigError::OutOfRange {
            source_name: source_name.to_owned(),
            key,
            value,
            range: *range,
        };
        let check = |key: &str, value: f64, range: &Allowed| {
            if range.contains(value) {
                Ok(())
            } else {
                Err(out_of_range(key.to_owned(), value, range))
            }
        };
        let check_each = |key: &str, values: &[f64], range: &Allowed| match values
            .iter()
            .position(|&v| !range.contains(v))
        {
            None => Ok(()),
            Some(i) => Err(out_of_range(format!("{key}[{i}]"), values[i], range)),
        };

        let qp = &self.qp;
        check("qp.force_weight", qp.force_weight, &FORCE_WEIGHT)?;
        check_each(
            "qp.relaxation_weight",
            &qp.relaxation_weight,
            &RELAXATION_WEIGHT,
        )?;
        check(
            "qp.friction_coefficient",
            qp.friction_coefficient,
            &FRICTION,
        )?;
        // fz_max first: fz_min's range is relative to it.
        check("qp.fz_max", qp.fz_max, &FZ_MAX)?;
        let fz_min = Allowed {
            hi: qp.fz_max,
            ..FZ_MIN
        };
        check("qp.fz_min", qp.fz_min, &fz_min)?;
        check("qp.tolerance", qp.tolerance, &TOLERANCE)?;
        check(
            "qp.max_iterations",
            f64::from(qp.max_iterations),
            &MAX_ITERATIONS,
        )?;

        let h = &self.hierarchy;
        check("hierarchy.pinv_rcond", h.pinv_rcond, &PINV_RCOND)?;
        check("hierarchy.pinv_atol", h.pinv_atol, &PINV_ATOL)?;

        for (mode, gains) in ModeId::DRIVEN.iter().zip(&self.modes) {
            for (name, values, range, _) in gains.fields() {
                check_each(&format!("modes.{}.{name}", mode.key()), values, &range)?;
            }
        }
        Ok(())
    }

    /// Gains of `mode`; `None` for passive, which has no table.
    pub fn gains(&self, mode: ModeId) -> Option<&ModeGains> {
        table_index(mode).map(|i| &self.modes[i])
    }

    /// Gains of a mode the WBIC drives.
    ///
    /// # Panics
    /// For [`ModeId::Passive`], which has no gains (use [`Self::gains`] where that can come).
    pub fn mode(&self, mode: ModeId) -> &ModeGains {
        self.gains(mode).expect("passive has no gains table")
    }

    /// Gains of a mode the WBIC drives, to change (call [`Self::validate`] afterwards).
    ///
    /// # Panics
    /// For [`ModeId::Passive`], as [`Self::mode`].
    pub fn mode_mut(&mut self, mode: ModeId) -> &mut ModeGains {
        let i = table_index(mode).expect("passive has no gains table");
        &mut self.modes[i]
    }

    /// Sets every mode's gains `s` of the way (0 ..= 1) from those of `from` to those of `to`,
    /// entry by entry; the QP and hierarchy settings stay. Fixed-size copies only: a gain
    /// change ramps in through this, inside the control tick.
    pub fn blend_gains(&mut self, from: &WbicConfig, to: &WbicConfig, s: f64) {
        let s = s.clamp(0.0, 1.0);
        for (g, (a, b)) in self.modes.iter_mut().zip(from.modes.iter().zip(&to.modes)) {
            *g = ModeGains::blend(a, b, s);
        }
    }

    /// Takes every mode's gains from `other`; the QP and hierarchy settings stay.
    pub fn set_gains_from(&mut self, other: &WbicConfig) {
        self.modes = other.modes;
    }

    /// Every key with its value, as TOML that [`Self::from_toml_str`] reads back to an equal
    /// configuration (floats are written in their shortest exact form). A template for users:
    /// each key carries its unit and allowed range as a comment.
    pub fn to_toml_string(&self) -> String {
        let mut s = String::from(
            "# WBIC configuration (locoman-controller). Every table and key is optional;\n\
             # what is left out keeps its built-in default (per mode for [modes.*]).\n",
        );
        let qp = &self.qp;
        s.push_str("\n[qp]\n");
        push_key(
            &mut s,
            "force_weight",
            &fmt_f64(qp.force_weight),
            "Q1 of eq. (7), per N²",
            &FORCE_WEIGHT,
        );
        push_key(
            &mut s,
            "relaxation_weight",
            &fmt_array(&qp.relaxation_weight),
            "Q2 of eq. (7): linear x y z (world, (m/s²)⁻²), angular x y z (base, (rad/s²)⁻²)",
            &RELAXATION_WEIGHT,
        );
        push_key(
            &mut s,
            "friction_coefficient",
            &fmt_f64(qp.friction_coefficient),
            "μ of the friction pyramid",
            &FRICTION,
        );
        push_key(
            &mut s,
            "fz_min",
            &fmt_f64(qp.fz_min),
            "N, smallest normal force of a stance foot",
            &FZ_MIN,
        );
        push_key(
            &mut s,
            "fz_max",
            &fmt_f64(qp.fz_max),
            "N, largest normal force per stance foot",
            &FZ_MAX,
        );
        push_key(
            &mut s,
            "tolerance",
            &fmt_f64(qp.tolerance),
            "N, largest force-constraint violation the QP solver accepts",
            &TOLERANCE,
        );
        push_key(
            &mut s,
            "max_iterations",
            &qp.max_iterations.to_string(),
            "most active-set changes per QP solve",
            &MAX_ITERATIONS,
        );

        let h = &self.hierarchy;
        s.push_str("\n[hierarchy]\n");
        push_key(
            &mut s,
            "pinv_rcond",
            &fmt_f64(h.pinv_rcond),
            "pseudo-inverse: σ <= max(pinv_rcond·σ_max, pinv_atol) counts as zero",
            &PINV_RCOND,
        );
        push_key(
            &mut s,
            "pinv_atol",
            &fmt_f64(h.pinv_atol),
            "pseudo-inverse absolute cut-off",
            &PINV_ATOL,
        );

        for (key, gains) in TABLE_KEYS.iter().zip(&self.modes) {
            s.push_str("\n[modes.");
            s.push_str(key);
            s.push_str("]\n");
            for (name, values, range, what) in gains.fields() {
                push_key(&mut s, name, &fmt_array(values), what, &range);
            }
        }
        s
    }
}

/// Appends `key = value # comment; allowed <range>` to `s`.
fn push_key(s: &mut String, key: &str, value: &str, comment: &str, range: &Allowed) {
    // Writing into a String cannot fail.
    let _ = writeln!(s, "{key} = {value} # {comment}; allowed {}", range.text);
}

/// The allowed intervals below are [`Range`]s.
type Allowed = Range;

/// Task-space and posture gains (Table V, eq. (2)).
const TASK_GAIN: Allowed = Allowed::closed(0.0, 10000.0, "0 ..= 10000");
/// Leg joint gains: the largest the robot side accepts (`KP_MAX_LEG`, `KD_MAX_LEG` in
/// `robot/src/limits.rs`, which refuses a command above them).
const LEG_KP: Allowed = Allowed::closed(0.0, 500.0, "0 ..= 500");
const LEG_KD: Allowed = Allowed::closed(0.0, 20.0, "0 ..= 20");
/// Arm joint gains: `KP_MAX_ARM`, `KD_MAX_ARM` of `robot/src/limits.rs`.
const ARM_KP: Allowed = Allowed::closed(0.0, 50.0, "0 ..= 50");
const ARM_KD: Allowed = Allowed::closed(0.0, 2.0, "0 ..= 2");
const FORCE_WEIGHT: Allowed = Allowed {
    lo_open: true,
    ..Allowed::closed(0.0, 1000.0, "0 <..= 1000")
};
const RELAXATION_WEIGHT: Allowed = Allowed {
    lo_open: true,
    ..Allowed::closed(0.0, 1e9, "0 <..= 1e9")
};
const FRICTION: Allowed = Allowed {
    lo_open: true,
    ..Allowed::closed(0.0, 2.0, "0 <..= 2")
};
const FZ_MAX: Allowed = Allowed {
    lo_open: true,
    ..Allowed::closed(0.0, 2000.0, "0 <..= 2000")
};
/// `hi` is replaced by the configured `fz_max` when validating.
const FZ_MIN: Allowed = Allowed {
    hi_open: true,
    ..Allowed::closed(0.0, f64::INFINITY, "0 ..< qp.fz_max")
};
const TOLERANCE: Allowed = Allowed::closed(1e-12, 1e-3, "1e-12 ..= 1e-3");
const MAX_ITERATIONS: Allowed = Allowed::closed(1.0, 500.0, "1 ..= 500");
// The hierarchy inverts Gram matrices (J Jᵀ, J A⁻¹ Jᵀ), whose rounding shows up in singular
// values at about √ε·σ_max ≈ 1.5e-8·σ_max: a relative cut-off below 1e-6 would invert noise.
const PINV_RCOND: Allowed = Allowed {
    hi_open: true,
    ..Allowed::closed(1e-6, 1.0, "1e-6 ..< 1")
};
const PINV_ATOL: Allowed = Allowed {
    hi_open: true,
    ..Allowed::closed(0.0, 1.0, "0 ..< 1")
};

/// A float as TOML, exact: Rust's shortest round-trip form is valid TOML except for NaN.
fn fmt_f64(x: f64) -> String {
    if x.is_nan() {
        "nan".to_owned()
    } else {
        format!("{x:?}")
    }
}

fn fmt_array(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|&v| fmt_f64(v)).collect();
    format!("[{}]", items.join(", "))
}

/// Deserializing gives the defaults overlaid with what the text sets (each mode's table over
/// that mode's defaults); it does not validate: call [`WbicConfig::validate`] (as
/// [`WbicConfig::from_toml_str`] does). This lets the WBIC's tables sit inside a larger file.
impl<'de> Deserialize<'de> for WbicConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let file = FileConfig::deserialize(d)?;
        let mut cfg = WbicConfig {
            qp: file.qp,
            hierarchy: file.hierarchy,
            ..WbicConfig::default()
        };
        for (gains, patch) in cfg.modes.iter_mut().zip(file.modes.0) {
            if let Some(patch) = patch {
                patch.apply(gains);
            }
        }
        Ok(cfg)
    }
}

/// Serializing gives the file's layout (`qp`, `hierarchy`, and `modes.<key>` for every driven
/// mode with all its gains), which deserializes back to an equal configuration.
impl Serialize for WbicConfig {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        struct Modes<'a>(&'a [ModeGains; 6]);
        impl Serialize for Modes<'_> {
            fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
                let mut map = ser.serialize_map(Some(TABLE_KEYS.len()))?;
                for (key, gains) in TABLE_KEYS.iter().zip(self.0) {
                    map.serialize_entry(key, gains)?;
                }
                map.end()
            }
        }
        let mut map = ser.serialize_map(Some(3))?;
        map.serialize_entry("qp", &self.qp)?;
        map.serialize_entry("hierarchy", &self.hierarchy)?;
        map.serialize_entry("modes", &Modes(&self.modes))?;
        map.end()
    }
}

/// The file as written: what it leaves out is filled in by `WbicConfig::from_toml_str`.
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct FileConfig {
    qp: QpConfig,
    hierarchy: HierarchyConfig,
    modes: ModesPatch,
}

/// The `[modes.*]` tables, in [`ModeId::DRIVEN`] order; their names are [`TABLE_KEYS`]. A
/// `[modes.passive]` table is an error: passive has no gains.
#[derive(Debug, Default)]
struct ModesPatch([Option<GainsPatch>; 6]);

impl<'de> Deserialize<'de> for ModesPatch {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Tables;
        impl<'de> Visitor<'de> for Tables {
            type Value = ModesPatch;

            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a table of mode tables")
            }

            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<ModesPatch, A::Error> {
                let mut out = ModesPatch::default();
                while let Some(key) = map.next_key::<String>()? {
                    let Some(i) = ModeId::from_key(&key).and_then(table_index) else {
                        if key == ModeId::Passive.key() {
                            return Err(A::Error::custom(
                                "`modes.passive`: the passive mode has no gains (no torque; \
                                 the robot side damps)",
                            ));
                        }
                        return Err(A::Error::unknown_field(&key, &TABLE_KEYS));
                    };
                    if out.0[i].is_some() {
                        return Err(A::Error::duplicate_field(TABLE_KEYS[i]));
                    }
                    out.0[i] = Some(map.next_value()?);
                }
                Ok(out)
            }
        }
        d.deserialize_map(Tables)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ModeId::*;

    fn parse(text: &str) -> Result<WbicConfig, ConfigError> {
        WbicConfig::from_toml_str(text, "test.toml")
    }

    /// The message of a Parse error (panics on any other outcome).
    fn parse_error(text: &str) -> String {
        match parse(text) {
            Err(e @ ConfigError::Parse { .. }) => e.to_string(),
            other => panic!("expected a Parse error for {text:?}, got {other:?}"),
        }
    }

    /// Key, value and range of an OutOfRange error (panics on any other outcome).
    fn out_of_range(text: &str) -> (String, f64, &'static str) {
        match parse(text) {
            Err(ConfigError::OutOfRange {
                source_name,
                key,
                value,
                range,
            }) => {
                assert_eq!(source_name, "test.toml");
                (key, value, range.text())
            }
            other => panic!("expected OutOfRange for {text:?}, got {other:?}"),
        }
    }

    #[test]
    fn mode_keys_are_distinct_and_in_all_order() {
        for (i, m) in ModeId::DRIVEN.into_iter().enumerate() {
            assert_eq!(table_index(m), Some(i));
            assert_eq!(TABLE_KEYS[i], m.key());
            for n in &ModeId::DRIVEN[i + 1..] {
                assert_ne!(m.key(), n.key());
            }
        }
        assert_eq!(table_index(Passive), None);
        assert!(WbicConfig::default().gains(Passive).is_none());
        assert_eq!(
            BimanualManipulation.key(),
            "bimanual_manipulation",
            "table names are part of the file format"
        );
    }

    #[test]
    fn default_table_vi_rows_per_mode() {
        // (mode, stance kp, stance kd, swing kp, swing kd)
        let rows = [
            (Stance, 30.0, 1.0, 30.0, 1.0),
            (Locomotion, 30.0, 1.0, 30.0, 1.0),
            (SingleFootManipulation, 60.0, 2.0, 60.0, 2.0),
            (SingleGripperManipulation, 60.0, 2.0, 60.0, 2.0),
            (BimanualManipulation, 100.0, 2.5, 30.0, 1.0),
            (LocoManipulation, 30.0, 1.0, 20.0, 0.8),
        ];
        let cfg = WbicConfig::default();
        for (mode, skp, skd, wkp, wkd) in rows {
            let g = cfg.mode(mode);
            assert_eq!(g, &ModeGains::defaults(mode));
            assert_eq!(
                g.leg_gains(LegRole::Stance),
                (&[skp; 3], &[skd; 3]),
                "{mode:?}"
            );
            assert_eq!(
                g.leg_gains(LegRole::Swing),
                (&[wkp; 3], &[wkd; 3]),
                "{mode:?}"
            );
            assert_eq!((g.arm_kp, g.arm_kd), ([1.0; 3], [0.03; 3]), "{mode:?}");
        }
    }

    #[test]
    fn default_torso_damping_splits_locomotion_and_manipulation_rows() {
        for mode in ModeId::DRIVEN {
            let g = ModeGains::defaults(mode);
            let kd = match mode {
                Stance | Locomotion | LocoManipulation => 10.0,
                _ => 1.0,
            };
            assert_eq!(g.torso_position_kd, [kd; 3], "{mode:?}");
            assert_eq!(g.torso_orientation_kd, [kd; 3], "{mode:?}");
            assert_eq!(g.torso_position_kp, [100.0; 3], "{mode:?}");
            assert_eq!(g.torso_orientation_kp, [100.0; 3], "{mode:?}");
        }
    }

    #[test]
    fn default_end_effector_and_posture_gains_are_the_same_in_every_mode_but_loco_manipulations_gripper_orientation(
    ) {
        for mode in ModeId::DRIVEN {
            let g = ModeGains::defaults(mode);
            for (kp, kd) in [
                (g.foot_position_kp, g.foot_position_kd),
                (g.gripper_position_kp, g.gripper_position_kd),
            ] {
                assert_eq!((kp, kd), ([100.0; 3], [10.0; 3]), "{mode:?}");
            }
            let orientation = if mode == ModeId::LocoManipulation {
                ([400.0; 3], [40.0; 3])
            } else {
                ([100.0; 3], [10.0; 3])
            };
            assert_eq!(
                (g.gripper_orientation_kp, g.gripper_orientation_kd),
                orientation,
                "{mode:?}"
            );
            assert_eq!(g.posture_kp, [100.0; 3]);
            // Critically damped: kd = 2·√kp.
            assert_eq!(g.posture_kd, g.posture_kp.map(|kp| 2.0 * kp.sqrt()));
        }
    }

    #[test]
    fn default_qp_and_hierarchy() {
        let cfg = WbicConfig::default();
        assert_eq!(cfg.qp.force_weight, 1e-5);
        assert_eq!(cfg.qp.relaxation_weight, [2e4, 2e4, 5e3, 1e3, 1e3, 200.0]);
        assert_eq!(cfg.qp.friction_coefficient, 0.6);
        assert_eq!((cfg.qp.fz_min, cfg.qp.fz_max), (0.0, 150.0));
        assert_eq!((cfg.qp.tolerance, cfg.qp.max_iterations), (1e-5, 50));
        assert_eq!(
            (cfg.hierarchy.pinv_rcond, cfg.hierarchy.pinv_atol),
            (1e-3, 1e-9)
        );
        cfg.validate("default").unwrap();
    }

    #[test]
    fn empty_text_gives_the_defaults() {
        assert_eq!(parse("").unwrap(), WbicConfig::default());
        assert_eq!(
            parse("[qp]\n[hierarchy]\n[modes]\n[modes.stance]\n").unwrap(),
            WbicConfig::default()
        );
    }

    #[test]
    fn shipped_file_equals_the_defaults() {
        let text = include_str!("../../config/wbic.toml");
        assert_eq!(
            WbicConfig::from_toml_str(text, "wbic.toml").unwrap(),
            WbicConfig::default()
        );
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/wbic.toml");
        assert_eq!(WbicConfig::load(&path).unwrap(), WbicConfig::default());
    }

    #[test]
    fn partial_override_changes_only_that_key_of_that_mode() {
        let cfg = parse("[modes.locomotion]\nstance_leg_kp = [40, 41, 42]\n").unwrap();
        let mut want = WbicConfig::default();
        want.mode_mut(Locomotion).stance_leg_kp = [40.0, 41.0, 42.0];
        assert_eq!(cfg, want);
        // A partial mode table keeps that mode's own defaults, not another mode's.
        let cfg = parse("[modes.bimanual_manipulation]\narm_kd = [0.1, 0.1, 0.1]\n").unwrap();
        assert_eq!(cfg.mode(BimanualManipulation).stance_leg_kp, [100.0; 3]);
        assert_eq!(cfg.mode(BimanualManipulation).torso_position_kd, [1.0; 3]);
        assert_eq!(cfg.mode(BimanualManipulation).arm_kd, [0.1; 3]);
    }

    #[test]
    fn partial_qp_table_keeps_other_qp_defaults() {
        let cfg = parse("[qp]\nfz_max = 120\nmax_iterations = 80\n").unwrap();
        let want = QpConfig {
            fz_max: 120.0,
            max_iterations: 80,
            ..QpConfig::default()
        };
        assert_eq!(cfg.qp, want);
        assert_eq!(
            WbicConfig {
                qp: QpConfig::default(),
                ..cfg
            },
            WbicConfig::default()
        );
    }

    #[test]
    fn every_gain_key_sets_the_field_of_its_name() {
        let default = ModeGains::defaults(SingleGripperManipulation);
        let names: Vec<&str> = default.fields().iter().map(|f| f.0).collect();
        assert_eq!(names.len(), 18);
        for (i, name) in names.iter().enumerate() {
            let text = format!("[modes.single_gripper_manipulation]\n{name} = [0.5, 0.25, 0.125]");
            let cfg = parse(&text).unwrap();
            for mode in ModeId::DRIVEN {
                if mode != SingleGripperManipulation {
                    assert_eq!(cfg.mode(mode), &ModeGains::defaults(mode));
                }
            }
            let got = cfg.mode(SingleGripperManipulation).fields();
            for (j, (other, values, _, _)) in got.iter().enumerate() {
                let want = if j == i {
                    &[0.5, 0.25, 0.125]
                } else {
                    default.fields()[j].1
                };
                assert_eq!(*values, want, "setting `{name}` changed `{other}`");
            }
        }
    }

    #[test]
    fn unknown_key_is_a_parse_error_naming_it() {
        for text in [
            "[qp]\nforce_wieght = 1e-5",
            "[hierarchy]\nforce_wieght = 1e-5",
            "[modes.stance]\nforce_wieght = [1, 1, 1]",
            "force_wieght = 1",
        ] {
            let msg = parse_error(text);
            assert!(msg.starts_with("test.toml: "), "{msg}");
            assert!(msg.contains("force_wieght"), "{msg}");
            assert!(msg.contains("line "), "no position in: {msg}");
        }
    }

    #[test]
    fn unknown_mode_table_is_a_parse_error_naming_it() {
        let msg = parse_error("[modes.trotting]\nswing_leg_kp = [30, 30, 30]");
        assert!(msg.starts_with("test.toml: "), "{msg}");
        assert!(msg.contains("trotting"), "{msg}");
        assert!(
            msg.contains("loco_manipulation"),
            "should list the known modes: {msg}"
        );
    }

    #[test]
    fn a_passive_table_is_a_parse_error_saying_passive_has_no_gains() {
        let msg = parse_error("[modes.passive]\narm_kp = [1, 1, 1]");
        assert!(msg.starts_with("test.toml: "), "{msg}");
        assert!(
            msg.contains("`modes.passive`: the passive mode has no gains"),
            "{msg}"
        );
        let msg = parse_error("[modes.stance]\n[modes.passive]\n");
        assert!(msg.contains("passive mode has no gains"), "{msg}");
    }

    #[test]
    fn wrong_type_is_a_parse_error_naming_the_key() {
        for (text, key) in [
            (
                "[qp]\nfriction_coefficient = \"high\"",
                "friction_coefficient",
            ),
            ("[qp]\nmax_iterations = 2.5", "max_iterations"),
            ("[qp]\nmax_iterations = -1", "max_iterations"),
            ("[modes.locomotion]\nswing_leg_kd = 1.0", "swing_leg_kd"),
            ("[modes.locomotion]\nswing_leg_kd = [1, 1]", "swing_leg_kd"),
            ("[qp]\nrelaxation_weight = [1, 1, 1]", "relaxation_weight"),
            ("modes = 3", "modes"),
        ] {
            let msg = parse_error(text);
            assert!(msg.starts_with("test.toml: "), "{msg}");
            assert!(msg.contains(key), "{key} not in: {msg}");
        }
    }

    #[test]
    fn out_of_range_gain_names_mode_key_index_and_range() {
        let (key, value, range) =
            out_of_range("[modes.bimanual_manipulation]\nswing_leg_kd = [1, 1, 20.5]");
        assert_eq!(key, "modes.bimanual_manipulation.swing_leg_kd[2]");
        assert_eq!((value, range), (20.5, "0 ..= 20"));

        let (key, _, range) = out_of_range("[modes.stance]\ntorso_position_kp = [100, -1, 100]");
        assert_eq!(
            (key.as_str(), range),
            ("modes.stance.torso_position_kp[1]", "0 ..= 10000")
        );

        let (key, _, range) = out_of_range("[modes.locomotion]\nstance_leg_kp = [30, 501, 30]");
        assert_eq!(
            (key.as_str(), range),
            ("modes.locomotion.stance_leg_kp[1]", "0 ..= 500")
        );

        let (key, _, range) = out_of_range("[modes.loco_manipulation]\narm_kp = [51, 1, 1]");
        assert_eq!(
            (key.as_str(), range),
            ("modes.loco_manipulation.arm_kp[0]", "0 ..= 50")
        );

        let (key, _, range) = out_of_range("[modes.stance]\narm_kd = [1, 1, 2.01]");
        assert_eq!((key.as_str(), range), ("modes.stance.arm_kd[2]", "0 ..= 2"));

        let (key, _, range) = out_of_range("[modes.stance]\nposture_kd = [1, 10001, 1]");
        assert_eq!(
            (key.as_str(), range),
            ("modes.stance.posture_kd[1]", "0 ..= 10000")
        );
    }

    #[test]
    fn range_ends_are_inclusive_where_documented() {
        parse(
            "[qp]\nforce_weight = 1000\nrelaxation_weight = [1e9, 1e9, 1e9, 1e9, 1e9, 1e9]\n\
             friction_coefficient = 2\nfz_min = 0\nfz_max = 2000\ntolerance = 1e-12\n\
             max_iterations = 500\n[hierarchy]\npinv_atol = 0\n\
             [modes.stance]\nstance_leg_kp = [500, 0, 0]\nstance_leg_kd = [20, 0, 0]\n\
             arm_kp = [50, 0, 0]\narm_kd = [2, 0, 0]\ntorso_position_kp = [10000, 0, 0]",
        )
        .unwrap();
        parse("[qp]\ntolerance = 1e-3\nmax_iterations = 1").unwrap();
    }

    #[test]
    fn out_of_range_qp_and_hierarchy_values_name_their_key() {
        let cases = [
            ("[qp]\nforce_weight = 0", "qp.force_weight", "0 <..= 1000"),
            (
                "[qp]\nforce_weight = 1001",
                "qp.force_weight",
                "0 <..= 1000",
            ),
            (
                "[qp]\nrelaxation_weight = [1, 1, 1, 1, 0, 1]",
                "qp.relaxation_weight[4]",
                "0 <..= 1e9",
            ),
            (
                "[qp]\nfriction_coefficient = 0",
                "qp.friction_coefficient",
                "0 <..= 2",
            ),
            (
                "[qp]\nfriction_coefficient = 2.1",
                "qp.friction_coefficient",
                "0 <..= 2",
            ),
            ("[qp]\nfz_max = 0", "qp.fz_max", "0 <..= 2000"),
            ("[qp]\nfz_max = 2001", "qp.fz_max", "0 <..= 2000"),
            ("[qp]\nfz_min = -1", "qp.fz_min", "0 ..< qp.fz_max"),
            ("[qp]\nfz_min = 150", "qp.fz_min", "0 ..< qp.fz_max"),
            (
                "[qp]\nfz_max = 40\nfz_min = 50",
                "qp.fz_min",
                "0 ..< qp.fz_max",
            ),
            ("[qp]\ntolerance = 1e-13", "qp.tolerance", "1e-12 ..= 1e-3"),
            ("[qp]\ntolerance = 0.01", "qp.tolerance", "1e-12 ..= 1e-3"),
            ("[qp]\nmax_iterations = 0", "qp.max_iterations", "1 ..= 500"),
            (
                "[qp]\nmax_iterations = 501",
                "qp.max_iterations",
                "1 ..= 500",
            ),
            (
                "[hierarchy]\npinv_rcond = 0",
                "hierarchy.pinv_rcond",
                "1e-6 ..< 1",
            ),
            (
                "[hierarchy]\npinv_rcond = 1",
                "hierarchy.pinv_rcond",
                "1e-6 ..< 1",
            ),
            (
                "[hierarchy]\npinv_atol = -1e-9",
                "hierarchy.pinv_atol",
                "0 ..< 1",
            ),
            (
                "[hierarchy]\npinv_atol = 1",
                "hierarchy.pinv_atol",
                "0 ..< 1",
            ),
        ];
        for (text, want_key, want_range) in cases {
            let (key, _, range) = out_of_range(text);
            assert_eq!((key.as_str(), range), (want_key, want_range), "{text}");
        }
        // fz_min is checked against the configured fz_max, not the default one.
        parse("[qp]\nfz_max = 300\nfz_min = 200").unwrap();
    }

    #[test]
    fn nan_and_inf_are_rejected_everywhere() {
        for (text, want_key) in [
            ("[qp]\nforce_weight = nan", "qp.force_weight"),
            ("[qp]\nfz_max = inf", "qp.fz_max"),
            ("[qp]\nfz_min = -inf", "qp.fz_min"),
            ("[hierarchy]\npinv_atol = nan", "hierarchy.pinv_atol"),
            (
                "[modes.stance]\narm_kd = [0, nan, 0]",
                "modes.stance.arm_kd[1]",
            ),
            (
                "[modes.locomotion]\nfoot_position_kd = [inf, 1, 1]",
                "modes.locomotion.foot_position_kd[0]",
            ),
        ] {
            let (key, value, _) = out_of_range(text);
            assert_eq!(key, want_key, "{text}");
            assert!(!value.is_finite());
        }
        let mut cfg = WbicConfig::default();
        cfg.mode_mut(LocoManipulation).swing_leg_kp[0] = f64::NAN;
        let err = cfg.validate("mem").unwrap_err().to_string();
        assert!(
            err.starts_with("mem: `modes.loco_manipulation.swing_leg_kp[0]` = NaN"),
            "{err}"
        );
    }

    #[test]
    fn out_of_range_message_names_source_key_value_and_range() {
        let err = parse("[qp]\nfriction_coefficient = 3").unwrap_err();
        assert_eq!(
            err.to_string(),
            "test.toml: `qp.friction_coefficient` = 3 is out of range (allowed: 0 <..= 2)"
        );
    }

    #[test]
    fn to_toml_string_round_trips() {
        let default = WbicConfig::default();
        assert_eq!(parse(&default.to_toml_string()).unwrap(), default);

        // Distinct, awkward values everywhere, so a key written under the wrong name or a float
        // written inexactly shows up.
        let mut cfg = WbicConfig {
            qp: QpConfig {
                force_weight: 1.2345678901234567e-5,
                relaxation_weight: [1.0, 2.0, 3.5, 1e-300, 1e9, 0.1 + 0.2],
                friction_coefficient: 1.0 / 3.0,
                fz_min: 1e-9,
                fz_max: 1999.999,
                tolerance: 1e-12,
                max_iterations: 499,
            },
            hierarchy: HierarchyConfig {
                pinv_rcond: 0.999_999_999,
                pinv_atol: 5e-324,
            },
            ..WbicConfig::default()
        };
        for (m, mode) in ModeId::DRIVEN.into_iter().enumerate() {
            let g = cfg.mode_mut(mode);
            let mut k = 0.0;
            let mut next = || {
                k += 1.0;
                [0.001 * k + 0.1 * m as f64, 0.1 * k / 7.0, k.sqrt() / 100.0]
            };
            *g = ModeGains {
                torso_position_kp: next(),
                torso_position_kd: next(),
                torso_orientation_kp: next(),
                torso_orientation_kd: next(),
                foot_position_kp: next(),
                foot_position_kd: next(),
                gripper_position_kp: next(),
                gripper_position_kd: next(),
                gripper_orientation_kp: next(),
                gripper_orientation_kd: next(),
                posture_kp: next(),
                posture_kd: next(),
                stance_leg_kp: next(),
                stance_leg_kd: next(),
                swing_leg_kp: next(),
                swing_leg_kd: next(),
                arm_kp: next(),
                arm_kd: next(),
            };
        }
        cfg.validate("round trip").unwrap();
        let text = cfg.to_toml_string();
        assert_eq!(parse(&text).unwrap(), cfg, "{text}");
    }

    #[test]
    fn to_toml_string_writes_every_key() {
        let text = WbicConfig::default().to_toml_string();
        for key in ["force_weight", "relaxation_weight", "fz_min", "pinv_atol"] {
            assert_eq!(text.matches(&format!("\n{key} = ")).count(), 1, "{key}");
        }
        for (name, ..) in ModeGains::defaults(Stance).fields() {
            assert_eq!(text.matches(&format!("\n{name} = ")).count(), 6, "{name}");
        }
        for mode in ModeId::DRIVEN {
            assert!(text.contains(&format!("\n[modes.{}]\n", mode.key())));
        }
    }

    #[test]
    fn load_of_a_missing_file_is_an_io_error_with_the_path() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/no_such_wbic.toml");
        match WbicConfig::load(&path) {
            Err(
                ref e @ ConfigError::Io {
                    path: ref p,
                    ref source,
                },
            ) => {
                assert_eq!(p, &path);
                assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
                assert!(e.to_string().contains("no_such_wbic.toml"), "{e}");
            }
            other => panic!("expected Io, got {other:?}"),
        }
    }

    #[test]
    fn leg_gains_follow_the_role() {
        let mut g = ModeGains::defaults(Stance);
        g.stance_leg_kp = [1.0, 2.0, 3.0];
        g.swing_leg_kd = [4.0, 5.0, 6.0];
        assert_eq!(g.leg_gains(LegRole::Stance).0, &[1.0, 2.0, 3.0]);
        assert_eq!(g.leg_gains(LegRole::Swing).1, &[4.0, 5.0, 6.0]);
        assert_eq!(g.leg_gains(LegRole::Swing).0, &[30.0; 3]);
    }
}
