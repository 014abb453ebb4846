//! The operator's command state: what the keys and the gamepad have asked for so far, and the
//! `user_command_t` the teleop sends next. Pure, so every key and every clip is unit-tested
//! here; the terminal, the device and LCM are the binary's.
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
//! ```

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

/// One key press.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// A printable key; letters count case-insensitively (caps lock must not change what a
    /// key does).
    Char(char),
    Esc,
    CtrlC,
}

/// What a key or a gamepad action did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Effect {
    /// Not a key of ours.
    Ignored,
    /// Velocity or offsets changed (possibly to the same clipped value).
    Changed,
    /// A mode was requested; it goes out in the next message only.
    Mode(ModeId),
    /// Quit: the velocity is already zero, send one more message and stop.
    Quit,
}

/// The keyboard's and gamepad's command state: what the next message will say.
#[derive(Debug, Clone)]
pub struct TeleopState {
    max_velocity: [f64; 3],
    max_offset: [f64; 6],
    velocity: [f64; 3],
    torso_offset: [f64; 6],
    pending_mode: Option<ModeId>,
    seq: i64,
}

/// `value + delta` clipped to ±`limit`. Rounded to 1e-9 so that repeated steps land on the
/// decimal values shown (0.15, not 0.15000000000000002); the clip comes last, so the result
/// never exceeds the limit, which the controller enforces by refusing the whole message.
fn step_clipped(value: f64, delta: f64, limit: f64) -> f64 {
    (((value + delta) * 1e9).round() / 1e9).clamp(-limit, limit)
}

impl TeleopState {
    /// Everything zero, velocities clipped to `max_velocity`, torso offsets to
    /// [`MAX_TORSO_OFFSET`].
    pub fn new(max_velocity: [f64; 3]) -> TeleopState {
        TeleopState {
            max_velocity,
            max_offset: MAX_TORSO_OFFSET,
            velocity: [0.0; 3],
            torso_offset: [0.0; 6],
            pending_mode: None,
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

    fn request(&mut self, mode: ModeId) -> Effect {
        // Passive and stance stand still; a velocity left over from walking would otherwise
        // start the robot moving at the next `2`.
        if matches!(mode, ModeId::Passive | ModeId::Stance) {
            self.velocity = [0.0; 3];
        }
        self.pending_mode = Some(mode);
        Effect::Mode(mode)
    }

    /// Applies one key.
    pub fn apply(&mut self, key: Key) -> Effect {
        let c = match key {
            Key::Esc | Key::CtrlC => 'x',
            Key::Char(c) => c.to_ascii_lowercase(),
        };
        match c {
            '0' => self.request(ModeId::Passive),
            '1' => self.request(ModeId::Stance),
            '2' => self.request(ModeId::Locomotion),
            'w' => self.nudge_velocity(0, 1.0),
            's' => self.nudge_velocity(0, -1.0),
            'a' => self.nudge_velocity(1, 1.0),
            'd' => self.nudge_velocity(1, -1.0),
            'q' => self.nudge_velocity(2, 1.0),
            'e' => self.nudge_velocity(2, -1.0),
            ' ' => {
                self.velocity = [0.0; 3];
                Effect::Changed
            }
            'i' => self.nudge_offset(0, 1.0),
            'k' => self.nudge_offset(0, -1.0),
            'j' => self.nudge_offset(1, 1.0),
            'l' => self.nudge_offset(1, -1.0),
            'u' => self.nudge_offset(2, 1.0),
            'o' => self.nudge_offset(2, -1.0),
            't' => self.nudge_offset(3, 1.0),
            'g' => self.nudge_offset(3, -1.0),
            'r' => self.nudge_offset(4, 1.0),
            'f' => self.nudge_offset(4, -1.0),
            'y' => self.nudge_offset(5, 1.0),
            'h' => self.nudge_offset(5, -1.0),
            'z' => {
                self.torso_offset = [0.0; 6];
                Effect::Changed
            }
            'x' => {
                self.velocity = [0.0; 3];
                Effect::Quit
            }
            _ => Effect::Ignored,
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
            PadAction::Mode(mode) => self.request(mode),
            PadAction::TorsoStep { axis, sign } => self.nudge_offset(axis, sign),
            PadAction::ZeroTorso => self.apply(Key::Char('z')),
            PadAction::Quit => self.apply(Key::Char('x')),
        }
    }

    /// Zero velocity, for leaving on a signal or a lost device.
    pub fn stop(&mut self) {
        self.velocity = [0.0; 3];
    }

    /// The next message: seq +1, the pending mode request (then cleared) or MODE_NONE, the
    /// current velocity and offsets. `utime` is the sender's clock, µs.
    pub fn next_message(&mut self, utime: i64) -> user_command_t {
        self.seq += 1;
        user_command_t {
            utime,
            seq: self.seq,
            mode_request: self
                .pending_mode
                .take()
                .map_or(user_command_t::MODE_NONE, ModeId::request),
            side: user_command_t::SIDE_RIGHT,
            velocity: self.velocity,
            torso_offset: self.torso_offset,
            ..Default::default()
        }
    }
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
