//! The operator's command state: what the keys and the gamepad have asked for so far, and the
//! `user_command_t` the teleop sends next. Pure, so every key and every clip is unit-tested
//! here; the terminal, the device and LCM are the binary's.
//!
//! Every key is one row of [`KEYS`]; the screen's help, `--help` and the README's key table are
//! made from it ([`key_help`], [`key_table_markdown`]), and a test checks the README against it.
//!
//! ```
//! use locoman_operator::teleop::{Effect, Key, TeleopState, DEFAULT_MAX_VELOCITY};
//! use locoman_types::locoman::user_command_t;
//! use locoman_types::modes::ModeId;
//!
//! let mut state = TeleopState::new(DEFAULT_MAX_VELOCITY);
//! assert_eq!(state.apply(Key::Char('2')), Effect::Mode(ModeId::Locomotion));
//! state.apply(Key::Char('w'));
//! let msg = state.next_message(1_000);
//! assert_eq!((msg.seq, msg.mode_request), (1, user_command_t::MODE_LOCOMOTION));
//! assert_eq!(msg.velocity, [0.05, 0.0, 0.0]);
//! // The mode request goes out once; the velocity stays.
//! assert_eq!(state.next_message(2_000).mode_request, user_command_t::MODE_NONE);
//!
//! // Tab: the left side; `[` moves its end effector 1 cm forward, in one message only.
//! state.apply(Key::Tab);
//! state.apply(Key::Char('['));
//! let msg = state.next_message(3_000);
//! assert_eq!((msg.side, msg.ee_delta[1][0]), (user_command_t::SIDE_LEFT, 0.01));
//! assert_eq!(state.next_message(4_000).ee_delta, [[0.0; 6]; 2]);
//! ```

use std::fmt::Write as _;

use locoman_types::joints::Side;
use locoman_types::locoman::user_command_t;
use locoman_types::modes::ModeId;

use crate::gamepad::PadAction;

/// Operator velocity limits of DESIGN §6 (real robot): vx, vy m/s, yaw rate rad/s.
pub const DEFAULT_MAX_VELOCITY: [f64; 3] = [0.2, 0.2, 0.3];
/// Operator torso offset limits of DESIGN §6: x, y, z m, roll, pitch, yaw rad (the
/// controller's default `[operator] max_torso_offset`).
pub const MAX_TORSO_OFFSET: [f64; 6] = [0.06, 0.06, 0.2, 0.3, 0.3, 0.4];
/// Steps of the velocity keys: vx, vy m/s, yaw rate rad/s.
pub const VELOCITY_STEP: [f64; 3] = [0.05, 0.05, 0.1];
/// Steps of the offset keys: x, y, z m, roll, pitch, yaw rad.
pub const OFFSET_STEP: [f64; 6] = [0.01, 0.01, 0.01, 0.05, 0.05, 0.05];

/// The rate the keyboard and gamepad modes send at, Hz; the sticks' end-effector increments
/// are per message.
pub const SEND_RATE_HZ: u32 = 20;

/// 5°, the angle step of the end-effector keys, rad.
const FIVE_DEGREES: f64 = std::f64::consts::PI / 36.0;
/// Steps of the end-effector keys: x, y, z m (1 cm), roll, pitch, yaw rad (5°).
pub const EE_STEP: [f64; 6] = [0.01, 0.01, 0.01, FIVE_DEGREES, FIVE_DEGREES, FIVE_DEGREES];
/// The gamepad sticks' end-effector increment per message ([`SEND_RATE_HZ`]) at full
/// deflection: half a key step, 0.1 m/s and 0.87 rad/s, near the controller's reference speeds
/// toward a target (0.15 m/s, 0.8 rad/s), so the target does not run far ahead of the arm.
pub const STICK_EE_STEP: [f64; 6] = [
    0.5 * EE_STEP[0],
    0.5 * EE_STEP[1],
    0.5 * EE_STEP[2],
    0.5 * EE_STEP[3],
    0.5 * EE_STEP[4],
    0.5 * EE_STEP[5],
];
/// The most one message carries per side: the norms of the position (m) and angle (rad)
/// increments. The controller refuses more than 0.15 m or 0.6 rad (`manipulation.max_ee_step`);
/// these are a third and 40 % of that, reached only by presses faster than a key's autorepeat
/// (two 5° presses in one message are 0.17 rad). The cut keeps the direction.
pub const MAX_EE_MESSAGE: [f64; 2] = [0.05, 0.25];
// Well under half of the controller's default refusal, so a message is never near it.
const _: () = assert!(MAX_EE_MESSAGE[0] <= 0.5 * 0.15 && MAX_EE_MESSAGE[1] <= 0.5 * 0.6);
/// Step of the gripper keys: 0 closed .. 1 open.
pub const GRIPPER_STEP: f64 = 0.25;

/// One key press.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// A printable key; letters count case-insensitively (caps lock must not change what a
    /// key does), other characters as they are (`[` and `{` are two keys).
    Char(char),
    Tab,
    Esc,
    CtrlC,
}

impl Key {
    /// How the help names the key: the character, `space`, `Tab`, `Esc`, `Ctrl-C`.
    pub fn label(self) -> String {
        match self {
            Key::Char(' ') => "space".to_owned(),
            Key::Char(c) => c.to_string(),
            Key::Tab => "Tab".to_owned(),
            Key::Esc => "Esc".to_owned(),
            Key::CtrlC => "Ctrl-C".to_owned(),
        }
    }
}

/// What a key (or a gamepad button) asks for. `sign` is +1 or −1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Request a mode, in the next message only.
    Mode(ModeId),
    /// One [`VELOCITY_STEP`] on axis 0 (vx), 1 (vy) or 2 (yaw rate).
    Velocity {
        axis: usize,
        sign: f64,
    },
    ZeroVelocity,
    /// One [`OFFSET_STEP`] of the torso offset on axis 0..5 (x, y, z, roll, pitch, yaw).
    Torso {
        axis: usize,
        sign: f64,
    },
    ZeroTorso,
    /// One [`EE_STEP`] of the current side's end effector on axis 0..5 (x, y, z, roll,
    /// pitch, yaw), in the next message only.
    EndEffector {
        axis: usize,
        sign: f64,
    },
    /// Open (+1) or close (−1) the current side's gripper by [`GRIPPER_STEP`].
    Gripper {
        sign: f64,
    },
    /// Right ↔ left: the side a single-arm mode is asked for, and the side the end-effector
    /// and gripper keys act on.
    ToggleSide,
    /// Zero velocity, send one more message and stop.
    Quit,
}

/// Every key of the teleop and what it does: the one table the state, the help and the
/// README's key table come from. Letters are lowercase (a capital is the same key).
pub const KEYS: [(Key, Action); 45] = {
    use Action as A;
    use Key::Char as C;
    const fn v(axis: usize, sign: f64) -> Action {
        Action::Velocity { axis, sign }
    }
    const fn t(axis: usize, sign: f64) -> Action {
        Action::Torso { axis, sign }
    }
    const fn ee(axis: usize, sign: f64) -> Action {
        Action::EndEffector { axis, sign }
    }
    [
        (C('0'), A::Mode(ModeId::Passive)),
        (C('1'), A::Mode(ModeId::Stance)),
        (C('2'), A::Mode(ModeId::Locomotion)),
        (C('3'), A::Mode(ModeId::SingleFootManipulation)),
        (C('4'), A::Mode(ModeId::SingleGripperManipulation)),
        (C('5'), A::Mode(ModeId::BimanualManipulation)),
        (C('6'), A::Mode(ModeId::LocoManipulation)),
        (C('w'), v(0, 1.0)),
        (C('s'), v(0, -1.0)),
        (C('a'), v(1, 1.0)),
        (C('d'), v(1, -1.0)),
        (C('q'), v(2, 1.0)),
        (C('e'), v(2, -1.0)),
        (C(' '), A::ZeroVelocity),
        (C('i'), t(0, 1.0)),
        (C('k'), t(0, -1.0)),
        (C('j'), t(1, 1.0)),
        (C('l'), t(1, -1.0)),
        (C('u'), t(2, 1.0)),
        (C('o'), t(2, -1.0)),
        (C('t'), t(3, 1.0)),
        (C('g'), t(3, -1.0)),
        (C('r'), t(4, 1.0)),
        (C('f'), t(4, -1.0)),
        (C('y'), t(5, 1.0)),
        (C('h'), t(5, -1.0)),
        (C('z'), A::ZeroTorso),
        // Pairs of neighbouring keys; with shift (the same keys on a US layout) the move
        // along an axis becomes the turn about it.
        (C('['), ee(0, 1.0)),
        (C(']'), ee(0, -1.0)),
        (C(','), ee(1, 1.0)),
        (C('.'), ee(1, -1.0)),
        (C('='), ee(2, 1.0)),
        (C('-'), ee(2, -1.0)),
        (C('{'), ee(3, 1.0)),
        (C('}'), ee(3, -1.0)),
        (C('<'), ee(4, 1.0)),
        (C('>'), ee(4, -1.0)),
        (C('+'), ee(5, 1.0)),
        (C('_'), ee(5, -1.0)),
        (Key::Tab, A::ToggleSide),
        (C('v'), A::Gripper { sign: 1.0 }),
        (C('c'), A::Gripper { sign: -1.0 }),
        (C('x'), A::Quit),
        (Key::Esc, A::Quit),
        (Key::CtrlC, A::Quit),
    ]
};

/// What a key or a gamepad action did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Effect {
    /// Not a key of ours.
    Ignored,
    /// Velocity, offsets, side, gripper or an end-effector increment changed (possibly to the
    /// same clipped value).
    Changed,
    /// A mode was requested; it goes out in the next message only.
    Mode(ModeId),
    /// Quit: the velocity and the increments are already zero, send one more message and stop.
    Quit,
}

/// The end-effector increments of the last message that carried any, for the screen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EeSent {
    pub seq: i64,
    /// `user_command_t.ee_delta`: right, left; x, y, z m, roll, pitch, yaw rad.
    pub delta: [[f64; 6]; 2],
}

/// The keyboard's and gamepad's command state: what the next message will say.
#[derive(Debug, Clone)]
pub struct TeleopState {
    max_velocity: [f64; 3],
    max_offset: [f64; 6],
    velocity: [f64; 3],
    torso_offset: [f64; 6],
    pending_mode: Option<ModeId>,
    side: Side,
    /// End-effector increments of the keys and buttons since the last message, per side.
    ee_keys: [[f64; 6]; 2],
    /// The sticks' increment per message, for the side current when it is sent.
    ee_stick: [f64; 6],
    gripper: [f64; 2],
    last_ee: Option<EeSent>,
    seq: i64,
}

/// `value + delta` clipped to ±`limit`. Rounded to 1e-9 so that repeated steps land on the
/// decimal values shown (0.15, not 0.15000000000000002); the clip comes last, so the result
/// never exceeds the limit, which the controller enforces by refusing the whole message.
fn step_clipped(value: f64, delta: f64, limit: f64) -> f64 {
    (((value + delta) * 1e9).round() / 1e9).clamp(-limit, limit)
}

/// Scales `v` down to the norm `limit` if it is longer (keeping its direction).
fn clip_norm(v: &mut [f64], limit: f64) {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm > limit {
        v.iter_mut().for_each(|x| *x *= limit / norm);
    }
}

fn other_side(side: Side) -> Side {
    match side {
        Side::Right => Side::Left,
        Side::Left => Side::Right,
    }
}

/// Whether a mode walks: requesting any other one zeroes the velocity, so that a velocity
/// left over from walking cannot start the robot moving at the next `2`.
fn walks(mode: ModeId) -> bool {
    matches!(mode, ModeId::Locomotion | ModeId::LocoManipulation)
}

impl TeleopState {
    /// Everything zero (the grippers closed, the right side), velocities clipped to
    /// `max_velocity`, torso offsets to [`MAX_TORSO_OFFSET`].
    pub fn new(max_velocity: [f64; 3]) -> TeleopState {
        TeleopState {
            max_velocity,
            max_offset: MAX_TORSO_OFFSET,
            velocity: [0.0; 3],
            torso_offset: [0.0; 6],
            pending_mode: None,
            side: Side::Right,
            ee_keys: [[0.0; 6]; 2],
            ee_stick: [0.0; 6],
            gripper: [0.0; 2],
            last_ee: None,
            seq: 0,
        }
    }

    /// vx, vy m/s, yaw rate rad/s of the next message.
    pub fn velocity(&self) -> [f64; 3] {
        self.velocity
    }

    /// x, y, z m, roll, pitch, yaw rad of the next message.
    pub fn torso_offset(&self) -> [f64; 6] {
        self.torso_offset
    }

    /// The velocity limits (also the gamepad's full stick deflection).
    pub fn max_velocity(&self) -> [f64; 3] {
        self.max_velocity
    }

    /// The side every message carries, and the one the end-effector and gripper inputs act on.
    pub fn side(&self) -> Side {
        self.side
    }

    /// Gripper openings of the next message, right, left: 0 closed .. 1 open.
    pub fn gripper(&self) -> [f64; 2] {
        self.gripper
    }

    /// The sticks' end-effector increment per message (zero unless the gamepad's arm layer
    /// is held with a stick deflected).
    pub fn ee_stick(&self) -> [f64; 6] {
        self.ee_stick
    }

    /// The last message that carried an end-effector increment.
    pub fn last_ee(&self) -> Option<EeSent> {
        self.last_ee
    }

    fn nudge_velocity(&mut self, axis: usize, sign: f64) -> Effect {
        self.velocity[axis] = step_clipped(
            self.velocity[axis],
            sign * VELOCITY_STEP[axis],
            self.max_velocity[axis],
        );
        Effect::Changed
    }

    fn nudge_offset(&mut self, axis: usize, sign: f64) -> Effect {
        self.torso_offset[axis] = step_clipped(
            self.torso_offset[axis],
            sign * OFFSET_STEP[axis],
            self.max_offset[axis],
        );
        Effect::Changed
    }

    fn nudge_ee(&mut self, axis: usize, sign: f64) -> Effect {
        // Neither clipped nor rounded here: a press sends exactly one step, and the sum of a
        // message is cut to MAX_EE_MESSAGE when it is sent.
        self.ee_keys[self.side.index()][axis] += sign * EE_STEP[axis];
        Effect::Changed
    }

    fn nudge_gripper(&mut self, sign: f64) -> Effect {
        let g = &mut self.gripper[self.side.index()];
        *g = step_clipped(*g, sign * GRIPPER_STEP, 1.0).max(0.0);
        Effect::Changed
    }

    fn request(&mut self, mode: ModeId) -> Effect {
        if !walks(mode) {
            self.velocity = [0.0; 3];
        }
        self.pending_mode = Some(mode);
        Effect::Mode(mode)
    }

    /// Does what `action` asks.
    pub fn act(&mut self, action: Action) -> Effect {
        match action {
            Action::Mode(mode) => self.request(mode),
            Action::Velocity { axis, sign } => self.nudge_velocity(axis, sign),
            Action::ZeroVelocity => {
                self.velocity = [0.0; 3];
                Effect::Changed
            }
            Action::Torso { axis, sign } => self.nudge_offset(axis, sign),
            Action::ZeroTorso => {
                self.torso_offset = [0.0; 6];
                Effect::Changed
            }
            Action::EndEffector { axis, sign } => self.nudge_ee(axis, sign),
            Action::Gripper { sign } => self.nudge_gripper(sign),
            Action::ToggleSide => {
                self.side = other_side(self.side);
                Effect::Changed
            }
            Action::Quit => {
                self.stop();
                Effect::Quit
            }
        }
    }

    /// Applies one key ([`KEYS`]).
    pub fn apply(&mut self, key: Key) -> Effect {
        let key = match key {
            Key::Char(c) => Key::Char(c.to_ascii_lowercase()),
            k => k,
        };
        match action_of(key) {
            Some(action) => self.act(action),
            None => Effect::Ignored,
        }
    }

    /// Applies one gamepad action, through the same steps and clips as the keys.
    pub fn apply_pad(&mut self, action: PadAction) -> Effect {
        match action {
            PadAction::Velocity(v) => {
                for (axis, v) in v.into_iter().enumerate() {
                    self.velocity[axis] = step_clipped(0.0, v, self.max_velocity[axis]);
                }
                Effect::Changed
            }
            PadAction::EeStick(d) => {
                for (axis, d) in d.into_iter().enumerate() {
                    self.ee_stick[axis] = step_clipped(0.0, d, STICK_EE_STEP[axis]);
                }
                Effect::Changed
            }
            a => a.action().map_or(Effect::Ignored, |a| self.act(a)),
        }
    }

    /// Zero velocity and no end-effector motion, for quitting, a signal or a lost device. The
    /// offsets and the grippers stay: opening a gripper on the way out would drop what it
    /// holds.
    pub fn stop(&mut self) {
        self.velocity = [0.0; 3];
        self.ee_keys = [[0.0; 6]; 2];
        self.ee_stick = [0.0; 6];
    }

    /// The next message: seq +1, the pending mode request (then cleared) or MODE_NONE, the
    /// side, the current velocity, offsets and grippers, and the end-effector increments of
    /// the keys since the last message (then cleared) plus the sticks' per-message increment
    /// on the current side, each side cut to [`MAX_EE_MESSAGE`]. `utime` is the sender's
    /// clock, µs.
    pub fn next_message(&mut self, utime: i64) -> user_command_t {
        self.seq += 1;
        let mut ee_delta = std::mem::take(&mut self.ee_keys);
        for (d, s) in ee_delta[self.side.index()].iter_mut().zip(self.ee_stick) {
            *d += s;
        }
        for d in &mut ee_delta {
            clip_norm(&mut d[..3], MAX_EE_MESSAGE[0]);
            clip_norm(&mut d[3..], MAX_EE_MESSAGE[1]);
        }
        if ee_delta != [[0.0; 6]; 2] {
            self.last_ee = Some(EeSent {
                seq: self.seq,
                delta: ee_delta,
            });
        }
        user_command_t {
            utime,
            seq: self.seq,
            mode_request: self
                .pending_mode
                .take()
                .map_or(user_command_t::MODE_NONE, ModeId::request),
            side: self.side.code(),
            velocity: self.velocity,
            torso_offset: self.torso_offset,
            ee_delta,
            gripper_command: self.gripper,
        }
    }
}

/// The action of a key as [`KEYS`] lists it (letters lowercase).
fn action_of(key: Key) -> Option<Action> {
    KEYS.iter().find(|(k, _)| *k == key).map(|&(_, a)| a)
}

/// The printed name of a `mode_request`: its [`ModeId`] key, `none` for MODE_NONE, `unknown`
/// for a code that is no mode (the names a scenario file uses).
pub fn request_name(code: i8) -> &'static str {
    match ModeId::from_request(code) {
        Ok(Some(mode)) => mode.key(),
        Ok(None) => "none",
        Err(_) => "unknown",
    }
}

// ------------------------------------------------------------------------------------------
// Help

/// One entry of the help: the inputs (`w/s`, `LT + d-pad up/down`) and what they do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HelpEntry {
    pub keys: String,
    pub what: String,
}

/// A group of the key help: its title, its entries and a note on all of them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HelpGroup {
    pub title: &'static str,
    pub entries: Vec<HelpEntry>,
    pub note: String,
}

const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];
const VELOCITY_NAMES: [&str; 3] = ["vx", "vy", "yaw rate"];

impl Action {
    /// The title of the action's help group.
    fn group(self) -> &'static str {
        match self {
            Action::Mode(_) => "mode",
            Action::Velocity { .. } | Action::ZeroVelocity => "velocity",
            Action::Torso { .. } | Action::ZeroTorso => "torso offset",
            Action::EndEffector { .. } => "end effector",
            Action::Gripper { .. } | Action::ToggleSide => "arm",
            Action::Quit => "stop",
        }
    }

    /// What the action does, without its group's title: `vx ±0.05 m/s`,
    /// `single_foot_manipulation`; for a stepped action, the pair's.
    pub fn describe(self) -> String {
        let angle = |axis: usize| axis >= 3;
        match self {
            Action::Mode(mode) => mode.key().to_owned(),
            Action::Velocity { axis, .. } => format!(
                "{} ±{} {}",
                VELOCITY_NAMES[axis],
                VELOCITY_STEP[axis],
                if axis == 2 { "rad/s" } else { "m/s" }
            ),
            Action::ZeroVelocity | Action::ZeroTorso => "zero".to_owned(),
            Action::Torso { axis, .. } => format!(
                "{} ±{} {}",
                AXIS_NAMES[axis],
                OFFSET_STEP[axis],
                if angle(axis) { "rad" } else { "m" }
            ),
            Action::EndEffector { axis, .. } if angle(axis) => {
                format!("{} ±{:.0}°", AXIS_NAMES[axis], EE_STEP[axis].to_degrees())
            }
            Action::EndEffector { axis, .. } => {
                format!("{} ±{} m", AXIS_NAMES[axis], EE_STEP[axis])
            }
            Action::Gripper { .. } => format!("gripper open/close ±{GRIPPER_STEP}"),
            Action::ToggleSide => "side right/left".to_owned(),
            Action::Quit => "zero velocity and quit".to_owned(),
        }
    }

    /// The − partner of a stepped action with sign +1.
    pub fn minus(self) -> Option<Action> {
        match self {
            Action::Velocity { axis, sign } if sign > 0.0 => {
                Some(Action::Velocity { axis, sign: -sign })
            }
            Action::Torso { axis, sign } if sign > 0.0 => Some(Action::Torso { axis, sign: -sign }),
            Action::EndEffector { axis, sign } if sign > 0.0 => {
                Some(Action::EndEffector { axis, sign: -sign })
            }
            Action::Gripper { sign } if sign > 0.0 => Some(Action::Gripper { sign: -sign }),
            _ => None,
        }
    }

    /// Whether an action is the − side of a pair (named with its + side).
    pub fn is_minus(self) -> bool {
        match self {
            Action::Velocity { sign, .. }
            | Action::Torso { sign, .. }
            | Action::EndEffector { sign, .. }
            | Action::Gripper { sign } => sign < 0.0,
            _ => false,
        }
    }

    /// The keys that do it (a pair `w/s` for a stepped action), for "like …" in the gamepad's
    /// help; empty when no key does.
    pub fn keys(self) -> String {
        match self.minus() {
            Some(m) => format!("{}/{}", keys_label(self), keys_label(m)),
            None => keys_label(self),
        }
    }
}

/// `a`, `a or b`, `a, b or c`.
fn join_or(items: &[String]) -> String {
    join_last(items, "or")
}

/// `a`, `a and b`, `a, b and c`.
fn join_and(items: &[String]) -> String {
    join_last(items, "and")
}

fn join_last(items: &[String], word: &str) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} {word} {last}", init.join(", ")),
    }
}

/// The keys of `action` in [`KEYS`], as the help names them: `w`, `x, Esc or Ctrl-C`.
fn keys_label(action: Action) -> String {
    let labels: Vec<String> = KEYS
        .iter()
        .filter(|(_, a)| *a == action)
        .map(|(k, _)| k.label())
        .collect();
    join_or(&labels)
}

/// The key help in the order of [`KEYS`]: one group per kind of action, a pair of keys per
/// stepped axis.
pub fn key_help() -> Vec<HelpGroup> {
    let mut groups: Vec<HelpGroup> = Vec::new();
    let mut seen: Vec<Action> = Vec::new();
    for &(_, action) in &KEYS {
        if seen.contains(&action) || action.is_minus() {
            continue;
        }
        seen.push(action);
        let title = action.group();
        if groups.last().is_none_or(|g| g.title != title) {
            groups.push(HelpGroup {
                title,
                entries: Vec::new(),
                note: group_note(title),
            });
        }
        let group = groups.last_mut().expect("pushed above");
        group.entries.push(HelpEntry {
            keys: action.keys(),
            what: action.describe(),
        });
    }
    groups
}

fn group_note(title: &str) -> String {
    match title {
        "mode" => {
            let still: Vec<String> = KEYS
                .iter()
                .filter_map(|&(k, a)| match a {
                    Action::Mode(m) if !walks(m) => Some(k.label()),
                    _ => None,
                })
                .collect();
            format!(
                "(sent once; {} also zero the velocity; every switch passes through stance)",
                join_and(&still)
            )
        }
        "torso offset" => "(used in stance)".to_owned(),
        "end effector" => "(manipulation modes: the side's arm, each press sent once; shift \
                           turns about the axis the unshifted keys move along)"
            .to_owned(),
        "arm" => {
            let sided: Vec<String> = KEYS
                .iter()
                .filter_map(|&(k, a)| match a {
                    Action::Mode(m) if m.is_sided() => Some(k.label()),
                    _ => None,
                })
                .collect();
            format!(
                "(the side goes with every message: it picks the arm of {} when requested)",
                join_and(&sided)
            )
        }
        _ => String::new(),
    }
}

/// The key help as text, `indent` spaces in, a group per line (wrapped at `width`): what the
/// screen and `--help` show.
pub fn key_help_text(indent: usize, width: usize) -> String {
    let groups = key_help();
    let title_width = groups.iter().map(|g| g.title.len()).max().unwrap_or(0) + 2;
    let mut out = String::new();
    for g in &groups {
        let mut items: Vec<String> = g
            .entries
            .iter()
            .map(|e| format!("{} {}", e.keys, e.what))
            .collect();
        if !g.note.is_empty() {
            items.push(g.note.clone());
        }
        wrap_items(&mut out, indent, g.title, title_width, &items, 3, width);
    }
    out
}

/// Appends `title` (padded to `title_width`) and `items` (`gap` spaces apart) as lines of at
/// most `width` characters where the items allow, continuation lines under the first item. A
/// note (an item in parentheses) may break at its spaces.
pub(crate) fn wrap_items(
    out: &mut String,
    indent: usize,
    title: &str,
    title_width: usize,
    items: &[String],
    gap: usize,
    width: usize,
) {
    let lead = indent + title_width;
    let _ = write!(out, "{:indent$}{title:<title_width$}", "");
    let mut col = lead;
    let mut first = true;
    for item in items {
        for (i, word) in split_note(item).into_iter().enumerate() {
            let sep = if first {
                0
            } else if i == 0 {
                gap
            } else {
                1
            };
            if !first && col + sep + word.chars().count() > width {
                let _ = write!(out, "\n{:lead$}", "");
                col = lead;
            } else {
                let _ = write!(out, "{:sep$}", "");
                col += sep;
            }
            out.push_str(word);
            col += word.chars().count();
            first = false;
        }
    }
    out.push('\n');
}

/// An item as the pieces the wrap may break between: a note (in parentheses) at its spaces,
/// anything else whole.
fn split_note(item: &str) -> Vec<&str> {
    if item.starts_with('(') {
        item.split(' ').collect()
    } else {
        vec![item]
    }
}

/// The key table in Markdown (`| keys | does |`), as the README shows it.
pub fn key_table_markdown() -> String {
    let mut out = String::from("| keys | does |\n|---|---|\n");
    for g in key_help() {
        for e in &g.entries {
            let _ = writeln!(out, "| {} | {}: {} |", code_spans(&e.keys), g.title, e.what);
        }
    }
    out
}

/// `w/s` as `` `w` / `s` ``, `x, Esc or Ctrl-C` as `` `x`, `Esc` or `Ctrl-C` ``: each key in
/// a code span. `/` always separates a pair here (no key of ours is `/`).
pub(crate) fn code_spans(keys: &str) -> String {
    let span = |k: &str| format!("`{k}`");
    if let Some((a, b)) = keys.split_once('/') {
        return format!("{} / {}", span(a), span(b));
    }
    let (init, last) = match keys.rsplit_once(" or ") {
        Some((init, last)) => (init, Some(last)),
        None => (keys, None),
    };
    let mut out: Vec<String> = init.split(", ").map(span).collect();
    if let Some(last) = last {
        let l = out.pop().map(|p| format!("{p} or {}", span(last)));
        out.extend(l);
    }
    out.join(", ")
}
#[cfg(test)]
mod tests {
    use super::*;

    fn press(state: &mut TeleopState, keys: &str) {
        for c in keys.chars() {
            state.apply(Key::Char(c));
        }
    }

    #[test]
    fn velocity_steps_and_clips_to_the_operator_limits() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "www");
        assert_eq!(s.velocity[0], 0.15);
        press(&mut s, "wwwwww");
        assert_eq!(s.velocity[0], 0.2);
        press(&mut s, "dddddddd");
        assert_eq!(s.velocity[1], -0.2);
        press(&mut s, "qqqqq");
        assert_eq!(s.velocity[2], 0.3);
        press(&mut s, "e");
        assert_eq!(s.velocity[2], 0.2);
        press(&mut s, "s");
        assert_eq!(s.velocity[0], 0.15);
    }

    #[test]
    fn letters_count_whatever_their_case() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "WwI");
        assert_eq!((s.velocity[0], s.torso_offset[0]), (0.1, 0.01));
    }

    #[test]
    fn max_velocity_overrides_the_clip_and_steps_back_from_it() {
        let mut s = TeleopState::new([0.12, 0.2, 0.3]);
        press(&mut s, "wwww");
        assert_eq!(s.velocity[0], 0.12);
        press(&mut s, "s");
        assert_eq!(s.velocity[0], 0.07);
    }

    #[test]
    fn torso_offsets_step_and_clip_per_axis() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, &"i".repeat(10));
        press(&mut s, &"l".repeat(10));
        press(&mut s, &"u".repeat(30));
        press(&mut s, &"t".repeat(10));
        press(&mut s, &"f".repeat(10));
        press(&mut s, &"y".repeat(10));
        assert_eq!(s.torso_offset, [0.06, -0.06, 0.2, 0.3, -0.3, 0.4]);
        press(&mut s, "khog");
        assert_eq!(s.torso_offset, [0.05, -0.06, 0.19, 0.25, -0.3, 0.35]);
        press(&mut s, "jr");
        assert_eq!(s.torso_offset, [0.05, -0.05, 0.19, 0.25, -0.25, 0.35]);
    }

    #[test]
    fn every_value_stays_within_the_limits_the_controller_enforces() {
        // The controller refuses a whole message with any value beyond its limit, so the
        // clipped values must never overshoot by rounding.
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        for c in "wasdqeikjluotgrfyh".chars().cycle().take(5000) {
            s.apply(Key::Char(c));
            let within = |values: &[f64], limits: &[f64]| {
                values.iter().zip(limits).all(|(v, l)| v.abs() <= *l)
            };
            assert!(
                within(&s.velocity, &DEFAULT_MAX_VELOCITY),
                "{:?}",
                s.velocity
            );
            assert!(
                within(&s.torso_offset, &MAX_TORSO_OFFSET),
                "{:?}",
                s.torso_offset
            );
        }
    }

    #[test]
    fn mode_request_goes_out_in_one_message_only() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        assert_eq!(s.apply(Key::Char('2')), Effect::Mode(ModeId::Locomotion));
        let first = s.next_message(100);
        let second = s.next_message(200);
        assert_eq!(first.mode_request, user_command_t::MODE_LOCOMOTION);
        assert_eq!(second.mode_request, user_command_t::MODE_NONE);
        assert_eq!((first.seq, second.seq), (1, 2));
        assert_eq!((first.utime, second.utime), (100, 200));
        // The last of several presses between two messages wins.
        press(&mut s, "01");
        assert_eq!(
            s.next_message(300).mode_request,
            user_command_t::MODE_STANCE
        );
        assert_eq!(s.next_message(400).mode_request, user_command_t::MODE_NONE);
    }

    #[test]
    fn messages_carry_the_current_values() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "2wwaeiu");
        let m = s.next_message(7);
        assert_eq!(m.velocity, [0.1, 0.05, -0.1]);
        assert_eq!(m.torso_offset, [0.01, 0.0, 0.01, 0.0, 0.0, 0.0]);
        assert_eq!(
            (m.side, m.ee_delta, m.gripper_command),
            (0, [[0.0; 6]; 2], [0.0; 2])
        );
    }

    #[test]
    fn space_zeroes_velocity_and_z_zeroes_offsets() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "wdqiutry");
        press(&mut s, " ");
        assert_eq!(s.velocity, [0.0; 3]);
        assert_ne!(s.torso_offset, [0.0; 6]);
        press(&mut s, "wz");
        assert_eq!(s.torso_offset, [0.0; 6]);
        assert_eq!(s.velocity[0], 0.05);
    }

    #[test]
    fn passive_and_stance_zero_the_velocity_locomotion_keeps_it() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "ww2");
        assert_eq!(s.velocity[0], 0.1);
        press(&mut s, "i1");
        assert_eq!(s.velocity, [0.0; 3]);
        assert_eq!(s.torso_offset[0], 0.01);
        press(&mut s, "q0");
        assert_eq!(s.velocity, [0.0; 3]);
    }

    #[test]
    fn quit_keys_zero_the_velocity() {
        for key in [Key::Char('x'), Key::Esc, Key::CtrlC] {
            let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
            press(&mut s, "wwaq");
            assert_eq!(s.apply(key), Effect::Quit);
            assert_eq!(s.next_message(0).velocity, [0.0; 3]);
        }
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        assert_eq!(s.apply(Key::Char('?')), Effect::Ignored);
    }

    #[test]
    fn gamepad_actions_go_through_the_keyboard_steps_and_clips() {
        let mut s = TeleopState::new([0.1, 0.2, 0.3]);
        // A velocity beyond the limits (it cannot come from map, but must not get through).
        s.apply_pad(PadAction::Velocity([0.5, -0.05, -1.0]));
        assert_eq!(s.velocity, [0.1, -0.05, -0.3]);
        assert_eq!(
            s.apply_pad(PadAction::Mode(ModeId::Stance)),
            Effect::Mode(ModeId::Stance)
        );
        assert_eq!(s.velocity, [0.0; 3], "stance zeroes the velocity, like 1");
        s.apply_pad(PadAction::Velocity([0.1, 0.0, 0.0]));
        s.apply_pad(PadAction::Mode(ModeId::Locomotion));
        assert_eq!(s.velocity, [0.1, 0.0, 0.0], "locomotion keeps it, like 2");
        assert_eq!(
            s.next_message(0).mode_request,
            user_command_t::MODE_LOCOMOTION
        );
        for _ in 0..10 {
            s.apply_pad(PadAction::TorsoStep { axis: 0, sign: 1.0 });
        }
        s.apply_pad(PadAction::TorsoStep {
            axis: 2,
            sign: -1.0,
        });
        assert_eq!(s.torso_offset, [0.06, 0.0, -0.01, 0.0, 0.0, 0.0]);
        s.apply_pad(PadAction::ZeroTorso);
        assert_eq!(s.torso_offset, [0.0; 6]);
        assert_eq!(s.apply_pad(PadAction::Quit), Effect::Quit);
        assert_eq!(s.velocity, [0.0; 3]);
    }

    #[test]
    fn no_two_actions_share_a_key() {
        for (i, (key, action)) in KEYS.iter().enumerate() {
            if let Key::Char(c) = key {
                assert!(
                    !c.is_ascii_uppercase(),
                    "{c:?}: letters are listed lowercase, a capital is the same key"
                );
            }
            for (other, other_action) in &KEYS[i + 1..] {
                assert_ne!(key, other, "{action:?} and {other_action:?}");
            }
        }
        // The help writes a pair as `a/b`, so `/` must be no key.
        assert!(KEYS.iter().all(|(k, _)| *k != Key::Char('/')));
        // Every mode can be asked for from the keyboard, once.
        for mode in ModeId::ALL {
            let keys = KEYS
                .iter()
                .filter(|(_, a)| *a == Action::Mode(mode))
                .count();
            assert_eq!(keys, 1, "{mode:?}");
        }
    }

    #[test]
    fn every_stepped_key_has_its_opposite() {
        for (key, action) in KEYS {
            if let Some(m) = action.minus() {
                assert!(
                    KEYS.iter().any(|(_, a)| *a == m),
                    "{key:?} ({action:?}) has no key for {m:?}"
                );
            }
        }
    }

    #[test]
    fn manipulation_mode_keys_request_their_modes_once() {
        for (key, mode, keeps_velocity) in [
            ('3', ModeId::SingleFootManipulation, false),
            ('4', ModeId::SingleGripperManipulation, false),
            ('5', ModeId::BimanualManipulation, false),
            ('6', ModeId::LocoManipulation, true),
        ] {
            let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
            press(&mut s, "ww");
            assert_eq!(s.apply(Key::Char(key)), Effect::Mode(mode));
            let first = s.next_message(1);
            assert_eq!(first.mode_request, mode.request(), "{key}");
            assert_eq!(s.next_message(2).mode_request, user_command_t::MODE_NONE);
            let v = if keeps_velocity { 0.1 } else { 0.0 };
            assert_eq!(first.velocity, [v, 0.0, 0.0], "{key}: {mode:?}");
        }
    }

    #[test]
    fn side_toggles_and_goes_out_with_every_message() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        assert_eq!(s.next_message(1).side, user_command_t::SIDE_RIGHT);
        assert_eq!(s.apply(Key::Tab), Effect::Changed);
        assert_eq!(s.side(), Side::Left);
        // With a mode request and without: the side is in every message.
        press(&mut s, "4");
        for t in 2..5 {
            assert_eq!(s.next_message(t).side, user_command_t::SIDE_LEFT);
        }
        s.apply(Key::Tab);
        assert_eq!(s.next_message(5).side, user_command_t::SIDE_RIGHT);
    }

    #[test]
    fn each_end_effector_key_sends_one_step_once_on_the_side() {
        let ee_keys: Vec<(Key, usize, f64)> = KEYS
            .iter()
            .filter_map(|&(k, a)| match a {
                Action::EndEffector { axis, sign } => Some((k, axis, sign)),
                _ => None,
            })
            .collect();
        assert_eq!(ee_keys.len(), 12, "a pair per axis");
        for side in Side::ALL {
            for &(key, axis, sign) in &ee_keys {
                let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
                if side == Side::Left {
                    s.apply(Key::Tab);
                }
                assert_eq!(s.apply(key), Effect::Changed);
                let m = s.next_message(1);
                let mut expected = [[0.0; 6]; 2];
                expected[side.index()][axis] = sign * EE_STEP[axis];
                assert_eq!(m.ee_delta, expected, "{key:?} on {side:?}");
                assert_eq!(m.side, side.code());
                // Sent once: the next messages carry no increment.
                assert_eq!(s.next_message(2).ee_delta, [[0.0; 6]; 2], "{key:?}");
                assert_eq!(s.next_message(3).ee_delta, [[0.0; 6]; 2], "{key:?}");
            }
        }
        // 1 cm and 5°.
        assert_eq!(EE_STEP[0], 0.01);
        assert!((EE_STEP[5] - 0.0873).abs() < 1e-4, "{}", EE_STEP[5]);
    }

    #[test]
    fn presses_between_two_messages_add_up_on_the_side_they_were_made_for() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "[[=");
        s.apply(Key::Tab);
        press(&mut s, ",+");
        let m = s.next_message(1);
        assert_eq!(m.ee_delta[0], [0.02, 0.0, 0.01, 0.0, 0.0, 0.0]);
        assert_eq!(m.ee_delta[1], [0.0, 0.01, 0.0, 0.0, 0.0, EE_STEP[5]]);
        assert_eq!(m.side, user_command_t::SIDE_LEFT);
        // Opposite presses cancel; the message then carries nothing to move.
        press(&mut s, "[]{}");
        assert_eq!(s.next_message(2).ee_delta, [[0.0; 6]; 2]);
        assert_eq!(s.last_ee().map(|e| e.seq), Some(1));
    }

    #[test]
    fn one_message_stays_far_below_the_controllers_increment_refusal() {
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        // Many presses of one message: cut to MAX_EE_MESSAGE, the direction kept.
        press(&mut s, &"[,=".repeat(20));
        press(&mut s, &"{<+".repeat(20));
        let d = s.next_message(1).ee_delta[0];
        assert!((norm(&d[..3]) - MAX_EE_MESSAGE[0]).abs() < 1e-12, "{d:?}");
        assert!((norm(&d[3..]) - MAX_EE_MESSAGE[1]).abs() < 1e-12, "{d:?}");
        assert!((d[0] - d[1]).abs() < 1e-12 && (d[3] - d[5]).abs() < 1e-12);
        // A key's autorepeat (about 30 Hz: two presses per message) is not cut.
        press(&mut s, "{{");
        assert_eq!(s.next_message(2).ee_delta[0][3], 2.0 * EE_STEP[3]);
        // With the sticks at their full increment too.
        s.apply_pad(PadAction::EeStick(STICK_EE_STEP));
        press(&mut s, "[[");
        let d = s.next_message(3).ee_delta[0];
        assert_eq!(d[0], 0.02 + STICK_EE_STEP[0]);
        assert!(norm(&d[..3]) <= MAX_EE_MESSAGE[0] && norm(&d[3..]) <= MAX_EE_MESSAGE[1]);
    }

    #[test]
    fn gripper_steps_by_a_quarter_within_0_and_1_on_the_side() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "c");
        assert_eq!(s.gripper(), [0.0, 0.0], "closed stays closed");
        press(&mut s, "v");
        assert_eq!(s.gripper(), [0.25, 0.0]);
        press(&mut s, "VVVVV");
        assert_eq!(s.gripper(), [1.0, 0.0], "open stays open; caps count");
        press(&mut s, "c");
        s.apply(Key::Tab);
        press(&mut s, "vvc v");
        assert_eq!(s.gripper(), [0.75, 0.5]);
        // It stays in force, message after message.
        for t in 0..3 {
            assert_eq!(s.next_message(t).gripper_command, [0.75, 0.5]);
        }
        for c in "vcvvcvcccvvvvvvcc".chars().cycle().take(500) {
            s.apply(Key::Char(c));
            assert!(s.gripper().iter().all(|g| (0.0..=1.0).contains(g)));
        }
    }

    #[test]
    fn quit_and_stop_drop_the_increments_and_keep_the_grippers() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "vv[[");
        s.apply_pad(PadAction::EeStick([0.005, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(s.apply(Key::Char('x')), Effect::Quit);
        let m = s.next_message(1);
        assert_eq!(m.ee_delta, [[0.0; 6]; 2]);
        assert_eq!(m.gripper_command, [0.5, 0.0]);
        press(&mut s, "[");
        s.apply_pad(PadAction::EeStick([0.005, 0.0, 0.0, 0.0, 0.0, 0.0]));
        s.stop();
        assert_eq!(s.next_message(2).ee_delta, [[0.0; 6]; 2]);
    }

    #[test]
    fn stick_increments_go_out_in_every_message_on_the_current_side() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        let d = [0.004, -0.002, 0.001, 0.0, 0.0, 0.03];
        s.apply_pad(PadAction::EeStick(d));
        for t in 0..3 {
            let m = s.next_message(t);
            assert_eq!(m.ee_delta, [d, [0.0; 6]]);
        }
        s.apply_pad(PadAction::ToggleSide);
        assert_eq!(s.next_message(3).ee_delta, [[0.0; 6], d]);
        // Beyond STICK_EE_STEP (map never gives it) is clipped; zero stops it.
        s.apply_pad(PadAction::EeStick([1.0, -1.0, 0.0, 0.0, 0.0, 9.0]));
        assert_eq!(
            s.ee_stick(),
            [
                STICK_EE_STEP[0],
                -STICK_EE_STEP[1],
                0.0,
                0.0,
                0.0,
                STICK_EE_STEP[5]
            ]
        );
        s.apply_pad(PadAction::EeStick([0.0; 6]));
        assert_eq!(s.next_message(4).ee_delta, [[0.0; 6]; 2]);
    }

    #[test]
    fn gamepad_arm_actions_are_the_keys_ones() {
        let mut keys = TeleopState::new(DEFAULT_MAX_VELOCITY);
        let mut pad = TeleopState::new(DEFAULT_MAX_VELOCITY);
        keys.apply(Key::Tab);
        press(&mut keys, "v<>>");
        pad.apply_pad(PadAction::ToggleSide);
        pad.apply_pad(PadAction::Gripper { sign: 1.0 });
        for sign in [1.0, -1.0, -1.0] {
            pad.apply_pad(PadAction::EeStep { axis: 4, sign });
        }
        assert_eq!(
            pad.apply_pad(PadAction::Mode(ModeId::SingleGripperManipulation)),
            Effect::Mode(ModeId::SingleGripperManipulation)
        );
        keys.apply(Key::Char('4'));
        let (k, p) = (keys.next_message(1), pad.next_message(1));
        assert_eq!(k, p);
        assert_eq!(p.ee_delta[1][4], -EE_STEP[4]);
        assert_eq!(p.gripper_command, [0.0, 0.25]);
    }

    #[test]
    fn the_help_names_every_key() {
        let text = key_help_text(2, 100);
        for (key, action) in KEYS {
            let label = key.label();
            assert!(
                text.contains(&label),
                "{label:?} ({action:?}) not in\n{text}"
            );
        }
        for needle in [
            "w/s vx ±0.05 m/s",
            "[/] x ±0.01 m",
            "{/} roll ±5°",
            "+/_ yaw ±5°",
            "Tab side right/left",
            "v/c gripper open/close ±0.25",
            "x, Esc or Ctrl-C zero velocity and quit",
            "3 single_foot_manipulation",
        ] {
            assert!(text.contains(needle), "{needle:?} not in\n{text}");
        }
        assert!(
            text.lines().all(|l| l.chars().count() <= 100),
            "wider than 100:\n{text}"
        );
    }

    #[test]
    fn the_readme_lists_every_key_as_the_teleop_runs_them() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md");
        let readme = std::fs::read_to_string(path).unwrap();
        let table = key_table_markdown();
        assert!(
            readme.contains(&table),
            "README.md's key table differs from teleop::KEYS; the table should read:\n\n{table}"
        );
        assert_eq!(
            table.lines().count(),
            2 + 27,
            "a row per key or pair: {table}"
        );
    }

    #[test]
    fn request_names_are_the_scenario_keys() {
        assert_eq!(request_name(user_command_t::MODE_NONE), "none");
        assert_eq!(request_name(user_command_t::MODE_STANCE), "stance");
        assert_eq!(
            request_name(user_command_t::MODE_LOCO_MANIPULATION),
            "loco_manipulation"
        );
        assert_eq!(request_name(99), "unknown");
    }
}
