//! Timed operator scripts: a TOML list of user commands, each sent when the robot's clock
//! reaches its time. Used by `locoman-controller --scenario` (in-process, so lockstep runs are
//! deterministic) and by `locoman-teleop --scenario` (published on LOCOMAN_USER).
//!
//! ```toml
//! # Stand up, trot forward, turn, stand still.
//! [[step]]
//! at = 0.0              # s after the first robot state
//! mode = "stance"       # a mode key (passive, stance, locomotion, ...) or none (default: keep)
//!
//! [[step]]
//! at = 4.0
//! mode = "locomotion"
//! velocity = [0.3, 0.0, 0.0]     # vx, vy m/s (yaw-aligned body frame), yaw rate rad/s
//!
//! [[step]]
//! at = 8.0
//! velocity = [0.0, 0.0, 0.3]
//! torso_offset = [0, 0, 0, 0, 0, 0]   # x, y, z m, roll, pitch, yaw rad (default zeros)
//! ```
//!
//! Two keys before the steps are for `scripts/run-sim.sh`, which runs a scenario in MuJoCo; the
//! controller and the teleop do not use them:
//!
//! ```toml
//! scene = "cube"        # the simulation scene it is written for (locoman-sim --scene)
//! snapshot_at = 24.0    # s: a moment worth a picture (locoman-sim --snapshot-at)
//! ```
//!
//! A step's `velocity`, `torso_offset`, `side` and `gripper` stay in force until a later step
//! changes them. An `ee_delta` is an increment, sent once with its step:
//!
//! ```toml
//! [[step]]
//! at = 6.0
//! mode = "single_gripper_manipulation"
//! side = "left"                  # right (default) or left, for the single-arm modes
//!
//! [[step]]
//! at = 12.0
//! ee_delta = { left = [0.05, 0, 0, 0, 0, 0] }   # x, y, z m, roll, pitch, yaw rad (world)
//! gripper = [0, 1]               # opening, 0 closed .. 1 open (right, left)
//! ```

use std::path::Path;

use locoman_types::locoman::user_command_t;
use locoman_types::modes::ModeId;
use serde::Deserialize;

/// Errors of loading a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{source_name}: {message}")]
    Parse {
        source_name: String,
        message: String,
    },
    #[error("{source_name}: step {index}: {message}")]
    Step {
        source_name: String,
        index: usize,
        message: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    title: Option<String>,
    #[serde(default)]
    scene: Option<String>,
    #[serde(default)]
    snapshot_at: Option<f64>,
    step: Vec<StepText>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StepText {
    at: f64,
    #[serde(default)]
    mode: Option<String>,
    #[serde(default)]
    velocity: Option<[f64; 3]>,
    #[serde(default)]
    torso_offset: Option<[f64; 6]>,
    #[serde(default)]
    side: Option<SideText>,
    #[serde(default)]
    ee_delta: Option<EeDeltaText>,
    #[serde(default)]
    gripper: Option<[f64; 2]>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum SideText {
    Right,
    Left,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct EeDeltaText {
    #[serde(default)]
    right: Option<[f64; 6]>,
    #[serde(default)]
    left: Option<[f64; 6]>,
}

/// One timed command.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Seconds after the first robot state.
    pub at: f64,
    /// The complete message to send (velocity and offsets carried over from earlier steps).
    pub command: user_command_t,
}

/// A loaded scenario and where its replay stands.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub title: String,
    /// The simulation scene the scenario is written for (`scene`: a lowercase name such as
    /// `flat` or `cube`, which `locoman-sim --scene` checks), if it says.
    pub scene: Option<String>,
    /// A time worth a picture, s (`snapshot_at`), if it says.
    pub snapshot_at: Option<f64>,
    pub steps: Vec<Step>,
    next: usize,
    start_utime: Option<i64>,
    seq: i64,
}

/// The `mode_request` of a step's `mode`: a [`ModeId`] key, or `none` (keep the mode).
fn mode_request(key: &str) -> Option<i8> {
    if key == "none" {
        return Some(user_command_t::MODE_NONE);
    }
    ModeId::from_key(key).map(ModeId::request)
}

/// The `mode` values a step may have, for the error that refuses another one.
fn mode_keys() -> String {
    let mut keys: Vec<&str> = ModeId::ALL.iter().map(|m| m.key()).collect();
    keys.push("none");
    keys.join(", ")
}

impl Scenario {
    /// Parses a scenario; `source_name` names it in errors.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Scenario, ScenarioError> {
        let file: File = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            source_name: source_name.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        let err = |index: usize, message: String| ScenarioError::Step {
            source_name: source_name.to_owned(),
            index,
            message,
        };
        let top = |message: String| ScenarioError::Parse {
            source_name: source_name.to_owned(),
            message,
        };
        if let Some(scene) = &file.scene {
            if scene.is_empty() || !scene.chars().all(|c| c.is_ascii_lowercase() || c == '_') {
                return Err(top(format!(
                    "`scene` = {scene:?} must be a scene's name (lowercase letters and _)"
                )));
            }
        }
        if let Some(t) = file.snapshot_at {
            if !t.is_finite() || t < 0.0 {
                return Err(top(format!("`snapshot_at` = {t} must be a time ≥ 0 s")));
            }
        }
        let mut steps = Vec::with_capacity(file.step.len());
        let mut velocity = [0.0; 3];
        let mut offset = [0.0; 6];
        let mut side = user_command_t::SIDE_RIGHT;
        let mut gripper = [0.0; 2];
        let mut last_at = f64::NEG_INFINITY;
        for (i, s) in file.step.iter().enumerate() {
            if !s.at.is_finite() || s.at < 0.0 {
                return Err(err(i, format!("`at` = {} must be a time ≥ 0 s", s.at)));
            }
            if s.at < last_at {
                return Err(err(
                    i,
                    format!("`at` = {} is before the previous step", s.at),
                ));
            }
            last_at = s.at;
            let mode = match &s.mode {
                None => user_command_t::MODE_NONE,
                Some(m) => mode_request(m)
                    .ok_or_else(|| err(i, format!("unknown mode {m:?} ({})", mode_keys())))?,
            };
            if let Some(v) = s.velocity {
                velocity = v;
            }
            if let Some(o) = s.torso_offset {
                offset = o;
            }
            match s.side {
                Some(SideText::Right) => side = user_command_t::SIDE_RIGHT,
                Some(SideText::Left) => side = user_command_t::SIDE_LEFT,
                None => {}
            }
            if let Some(g) = s.gripper {
                if g.iter().any(|x| !(0.0..=1.0).contains(x)) {
                    return Err(err(
                        i,
                        format!("`gripper` = {g:?}: each opening is 0 ..= 1"),
                    ));
                }
                gripper = g;
            }
            let mut ee_delta = [[0.0; 6]; 2];
            if let Some(d) = &s.ee_delta {
                ee_delta = [d.right.unwrap_or([0.0; 6]), d.left.unwrap_or([0.0; 6])];
                if ee_delta.iter().flatten().any(|x| !x.is_finite()) {
                    return Err(err(i, "`ee_delta` must be finite".to_owned()));
                }
            }
            steps.push(Step {
                at: s.at,
                command: user_command_t {
                    mode_request: mode,
                    side,
                    velocity,
                    torso_offset: offset,
                    ee_delta,
                    gripper_command: gripper,
                    ..Default::default()
                },
            });
        }
        Ok(Scenario {
            title: file.title.unwrap_or_else(|| source_name.to_owned()),
            scene: file.scene,
            snapshot_at: file.snapshot_at,
            steps,
            next: 0,
            start_utime: None,
            seq: 0,
        })
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Scenario::from_toml_str(&text, &path.display().to_string())
    }

    /// Time of the last step, s.
    pub fn duration(&self) -> f64 {
        self.steps.last().map_or(0.0, |s| s.at)
    }

    /// The next command due at robot time `utime` (µs), if any; call repeatedly until None.
    /// The first call fixes the scenario's time zero. The command carries `utime` and a seq.
    pub fn due(&mut self, utime: i64) -> Option<user_command_t> {
        let t0 = *self.start_utime.get_or_insert(utime);
        let step = self.steps.get(self.next)?;
        if (utime - t0) as f64 * 1e-6 + 1e-9 < step.at {
            return None;
        }
        self.next += 1;
        self.seq += 1;
        let mut cmd = step.command.clone();
        cmd.utime = utime;
        cmd.seq = self.seq;
        Some(cmd)
    }

    /// Whether every step has been sent.
    pub fn finished(&self) -> bool {
        self.next >= self.steps.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_fire_at_their_times_and_carry_values_over() {
        let text = "[[step]]\nat = 0\nmode = \"stance\"\n[[step]]\nat = 1.5\nmode = \"locomotion\"\nvelocity = [0.3, 0, 0]\n[[step]]\nat = 2\nmode = \"none\"\n";
        let mut s = Scenario::from_toml_str(text, "t").unwrap();
        let t0 = 5_000_000;
        let first = s.due(t0).unwrap();
        assert_eq!(first.mode_request, user_command_t::MODE_STANCE);
        assert!(s.due(t0).is_none());
        assert!(s.due(t0 + 1_497_500).is_none());
        let second = s.due(t0 + 1_500_000).unwrap();
        assert_eq!(second.velocity, [0.3, 0.0, 0.0]);
        let third = s.due(t0 + 2_000_000).unwrap();
        assert_eq!(
            (third.mode_request, third.velocity[0]),
            (user_command_t::MODE_NONE, 0.3)
        );
        assert_eq!((third.seq, s.finished()), (3, true));
    }

    #[test]
    fn increments_go_once_and_side_and_gripper_carry_over() {
        let text = "[[step]]\nat = 0\nmode = \"single_foot_manipulation\"\nside = \"left\"\n[[step]]\nat = 1\nee_delta = { left = [0.1, 0, 0, 0, 0, 0] }\ngripper = [0, 0.5]\n[[step]]\nat = 2\n";
        let mut s = Scenario::from_toml_str(text, "t").unwrap();
        let a = s.due(0).unwrap();
        assert_eq!(a.side, user_command_t::SIDE_LEFT);
        let b = s.due(1_000_000).unwrap();
        assert_eq!(b.ee_delta, [[0.0; 6], [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]]);
        let c = s.due(2_000_000).unwrap();
        assert_eq!(
            (c.side, c.ee_delta, c.gripper_command),
            (user_command_t::SIDE_LEFT, [[0.0; 6]; 2], [0.0, 0.5])
        );
    }

    #[test]
    fn bad_scenarios_are_refused_with_the_step_and_reason() {
        for (text, needle) in [
            ("[[step]]\nat = 0\nmode = \"trot\"", "unknown mode \"trot\""),
            (
                "[[step]]\nat = 2\n[[step]]\nat = 1",
                "before the previous step",
            ),
            ("[[step]]\nat = -1", "≥ 0"),
            ("[[step]]\nat = 0\nspeed = 1", "speed"),
            ("scene = \"Cube!\"\n[[step]]\nat = 0", "`scene` = \"Cube!\""),
            ("snapshot_at = -2\n[[step]]\nat = 0", "`snapshot_at` = -2"),
        ] {
            let e = Scenario::from_toml_str(text, "bad.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle) && e.contains("bad.toml"), "{e}");
        }
    }

    #[test]
    fn the_shipped_scenarios_parse() {
        for (name, text) in [
            (
                "default",
                include_str!("../../controller/scenarios/default.toml"),
            ),
            ("trot", include_str!("../../controller/scenarios/trot.toml")),
            ("turn", include_str!("../../controller/scenarios/turn.toml")),
            (
                "trot-in-place",
                include_str!("../../controller/scenarios/trot-in-place.toml"),
            ),
            (
                "single-foot",
                include_str!("../../controller/scenarios/single-foot.toml"),
            ),
            (
                "single-gripper",
                include_str!("../../controller/scenarios/single-gripper.toml"),
            ),
            (
                "loco-manipulation",
                include_str!("../../controller/scenarios/loco-manipulation.toml"),
            ),
            (
                "refusals",
                include_str!("../../controller/scenarios/refusals.toml"),
            ),
            (
                "manipulation",
                include_str!("../../controller/scenarios/manipulation.toml"),
            ),
        ] {
            let s = Scenario::from_toml_str(text, name).unwrap();
            assert!(s.duration() > 5.0, "{name}");
        }
    }

    #[test]
    fn the_manipulation_tour_names_its_scene_and_a_moment_inside_it() {
        let text = include_str!("../../controller/scenarios/manipulation.toml");
        let s = Scenario::from_toml_str(text, "manipulation").unwrap();
        assert_eq!(s.scene.as_deref(), Some("cube"));
        let t = s.snapshot_at.expect("snapshot_at");
        assert!(t > 0.0 && t < s.duration(), "{t}");
        let plain = include_str!("../../controller/scenarios/default.toml");
        let d = Scenario::from_toml_str(plain, "default").unwrap();
        assert_eq!((d.scene, d.snapshot_at), (None, None));
    }
}
