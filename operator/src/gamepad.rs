//! Gamepad input for `locoman-teleop`, read straight from a Linux evdev device
//! (`/dev/input/eventN`) with `libc`: no udev, no gamepad crate.
//!
//! The device side is three read-only ioctls (key bits, axis ranges, name) and a non-blocking
//! `read`; the `evdev` crate would replace about sixty lines of them with a larger dependency
//! whose event stream only comes from real devices, while every layer here also reads a pipe
//! or a file of recorded events, which is how the teleop is tested without `/dev/input`.
//!
//! Three layers, each usable on its own:
//! - [`EventReader`] splits any byte stream ([`std::io::Read`]: a device, a pipe, a file of
//!   recorded events, a test buffer) into [`InputEvent`]s, keeping a partial event for the next
//!   read.
//! - [`Gamepad`] folds events into a [`PadState`] per `SYN_REPORT` frame: sticks normalised to
//!   −1..1 with a dead zone, triggers to 0..1, the d-pad, the buttons.
//! - [`map`] turns two consecutive frames into [`PadAction`]s for the teleop; it is pure, so the
//!   whole mapping is unit-tested here. [`open`] and [`find_gamepads`] are the device side.
//!
//! The mapping has two layers. Without LT the sticks set the velocity and the buttons request
//! stance, locomotion and passive and step the torso offsets; with LT held (the arm layer) the
//! sticks move the current side's end effector, the d-pad turns it, RB / LB open and close its
//! gripper and the face buttons request the manipulation modes. Every button acts on its press
//! edge, as one row of [`PRESSES`]; [`pad_help`] describes the whole mapping from it (for
//! `--help`, the screen and the README's gamepad table, which a test checks against it).
//!
//! Velocities are set only when the stick's value changes, so a stick resting in its dead zone
//! leaves the velocity to other inputs (the keyboard, a mode request that zeroes it). Pressing
//! LT with a stick deflected zeroes the velocity that stick asked for: from then on the stick
//! moves the arm, and nothing would be left to stop the walk.
//!
//! ```
//! use locoman_operator::gamepad::{self, EventReader, Gamepad, InputEvent, PadAction, PadState};
//!
//! // Left stick fully up, then a frame end: recorded bytes as a device would deliver them.
//! let mut bytes = Vec::new();
//! bytes.extend(InputEvent::new(gamepad::EV_ABS, gamepad::ABS_Y, -32768).to_bytes());
//! bytes.extend(InputEvent::new(gamepad::EV_SYN, gamepad::SYN_REPORT, 0).to_bytes());
//! let mut reader = EventReader::new(&bytes[..]);
//! let mut events = Vec::new();
//! reader.read_events(&mut events).unwrap();
//!
//! let mut pad = Gamepad::new(gamepad::default_ranges(), gamepad::DEFAULT_DEAD_ZONE);
//! let before = pad.state();
//! assert!(events.iter().any(|&e| pad.apply(e)));
//! let mut actions = Vec::new();
//! gamepad::map(&before, &pad.state(), [0.2, 0.2, 0.3], &mut actions);
//! assert_eq!(actions, [PadAction::Velocity([0.2, 0.0, 0.0])]);
//! ```

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, Read};
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use locoman_types::modes::ModeId;

use crate::teleop::{self, Action, SEND_RATE_HZ, STICK_EE_STEP};

pub const EV_SYN: u16 = 0x00;
pub const EV_KEY: u16 = 0x01;
pub const EV_ABS: u16 = 0x03;
pub const SYN_REPORT: u16 = 0;
/// The kernel's buffer overflowed: events up to the next `SYN_REPORT` are lost.
pub const SYN_DROPPED: u16 = 3;

/// Also `BTN_GAMEPAD` and `BTN_A`: the bit that says "this device is a gamepad".
pub const BTN_SOUTH: u16 = 0x130;
pub const BTN_EAST: u16 = 0x131;
pub const BTN_NORTH: u16 = 0x133;
pub const BTN_WEST: u16 = 0x134;
pub const BTN_TL: u16 = 0x136;
pub const BTN_TR: u16 = 0x137;
/// The triggers as buttons (PlayStation pads report these besides the analog axes).
pub const BTN_TL2: u16 = 0x138;
pub const BTN_TR2: u16 = 0x139;
pub const BTN_SELECT: u16 = 0x13a;
pub const BTN_START: u16 = 0x13b;

pub const ABS_X: u16 = 0x00;
pub const ABS_Y: u16 = 0x01;
/// The left and right triggers on Xbox pads (rest at the minimum); on a pad that also reports
/// BTN_TL2 / BTN_TR2 these axes are often the right stick, and are not read as triggers.
pub const ABS_Z: u16 = 0x02;
pub const ABS_RX: u16 = 0x03;
pub const ABS_RY: u16 = 0x04;
pub const ABS_RZ: u16 = 0x05;
pub const ABS_HAT0X: u16 = 0x10;
pub const ABS_HAT0Y: u16 = 0x11;

/// Size of `struct input_event` on 64-bit Linux: a 16-byte `timeval`, `u16` type, `u16` code,
/// `i32` value, native endian.
pub const EVENT_SIZE: usize = 24;
#[cfg(target_pointer_width = "64")]
const _: () = assert!(std::mem::size_of::<libc::input_event>() == EVENT_SIZE);

/// Stick dead zone, as a fraction of full deflection.
pub const DEFAULT_DEAD_ZONE: f64 = 0.1;
/// A trigger counts as pressed beyond this fraction of its travel.
pub const TRIGGER_PRESS: f64 = 0.5;

/// The axes [`Gamepad`] keeps, in this order: the sticks, the d-pad, the triggers.
pub const AXES: [u16; 8] = [
    ABS_X, ABS_Y, ABS_RX, ABS_RY, ABS_HAT0X, ABS_HAT0Y, ABS_Z, ABS_RZ,
];
/// Index of the first trigger (ABS_Z) in [`AXES`]; the triggers rest at their minimum, every
/// other axis in the middle of its range.
const FIRST_TRIGGER: usize = 6;
/// The buttons [`Gamepad`] keeps; bit `i` of [`PadState::buttons`] is `BUTTONS[i]`.
pub const BUTTONS: [u16; 10] = [
    BTN_SOUTH, BTN_EAST, BTN_NORTH, BTN_WEST, BTN_TL, BTN_TR, BTN_SELECT, BTN_START, BTN_TL2,
    BTN_TR2,
];

/// One `struct input_event` without its timestamp (nothing here needs it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputEvent {
    pub kind: u16,
    pub code: u16,
    pub value: i32,
}

impl InputEvent {
    pub fn new(kind: u16, code: u16, value: i32) -> InputEvent {
        InputEvent { kind, code, value }
    }

    /// Decodes one event; bytes 0..16 are the timestamp and are skipped.
    pub fn from_bytes(b: &[u8; EVENT_SIZE]) -> InputEvent {
        InputEvent {
            kind: u16::from_ne_bytes([b[16], b[17]]),
            code: u16::from_ne_bytes([b[18], b[19]]),
            value: i32::from_ne_bytes([b[20], b[21], b[22], b[23]]),
        }
    }

    /// The event as the kernel lays it out, with a zero timestamp (for recorded streams).
    pub fn to_bytes(self) -> [u8; EVENT_SIZE] {
        let mut b = [0u8; EVENT_SIZE];
        b[16..18].copy_from_slice(&self.kind.to_ne_bytes());
        b[18..20].copy_from_slice(&self.code.to_ne_bytes());
        b[20..24].copy_from_slice(&self.value.to_ne_bytes());
        b
    }
}

/// What one [`EventReader::read_events`] call found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadStatus {
    /// Bytes arrived; this many complete events were appended (possibly 0: a partial event).
    Events(usize),
    /// Nothing to read now (a non-blocking source).
    WouldBlock,
    /// The stream ended (the writer of a pipe closed it, the end of a file).
    Eof,
}

/// Splits a byte stream into [`InputEvent`]s. An event split across reads (a pipe, a short
/// read) is completed by the next read.
#[derive(Debug)]
pub struct EventReader<R> {
    inner: R,
    /// `buf[..len]` is the start of an event not yet complete.
    buf: [u8; EVENT_SIZE * 64],
    len: usize,
}

impl<R: Read> EventReader<R> {
    pub fn new(inner: R) -> EventReader<R> {
        EventReader {
            inner,
            buf: [0; EVENT_SIZE * 64],
            len: 0,
        }
    }

    pub fn get_ref(&self) -> &R {
        &self.inner
    }

    /// Bytes of an incomplete event held for the next read.
    pub fn pending_bytes(&self) -> usize {
        self.len
    }

    /// One `read` of the source: appends every event completed by it to `out`. Interrupted
    /// reads are retried; other errors are returned (`ENODEV` when a device is unplugged).
    pub fn read_events(&mut self, out: &mut Vec<InputEvent>) -> io::Result<ReadStatus> {
        let got = loop {
            match self.inner.read(&mut self.buf[self.len..]) {
                Ok(n) => break n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    return Ok(ReadStatus::WouldBlock)
                }
                Err(e) => return Err(e),
            }
        };
        if got == 0 {
            return Ok(ReadStatus::Eof);
        }
        let end = self.len + got;
        let whole = end - end % EVENT_SIZE;
        for chunk in self.buf[..whole].chunks_exact(EVENT_SIZE) {
            let bytes: &[u8; EVENT_SIZE] = chunk.try_into().expect("chunks_exact");
            out.push(InputEvent::from_bytes(bytes));
        }
        self.buf.copy_within(whole..end, 0);
        self.len = end - whole;
        Ok(ReadStatus::Events(whole / EVENT_SIZE))
    }
}

// ------------------------------------------------------------------------------------------
// State

/// An axis's raw range (`input_absinfo.minimum` / `maximum`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisRange {
    pub min: i32,
    pub max: i32,
}

impl AxisRange {
    /// What most gamepads report for a stick, and the default when the source cannot say.
    pub const STICK: AxisRange = AxisRange {
        min: -32768,
        max: 32767,
    };
    /// The d-pad as a hat: −1, 0, 1.
    pub const HAT: AxisRange = AxisRange { min: -1, max: 1 };
    /// A trigger, when the source cannot say (many USB pads; Xbox pads report 0..1023).
    pub const TRIGGER: AxisRange = AxisRange { min: 0, max: 255 };

    /// `raw` mapped linearly from min..max to −1..1 and clipped there; 0 for an empty range.
    pub fn normalise(self, raw: i32) -> f64 {
        let (min, max) = (f64::from(self.min), f64::from(self.max));
        if max <= min {
            return 0.0;
        }
        (2.0 * (f64::from(raw) - min) / (max - min) - 1.0).clamp(-1.0, 1.0)
    }

    /// `raw` mapped linearly from min..max to 0..1 and clipped there (a trigger's travel); 0
    /// for an empty range.
    pub fn fraction(self, raw: i32) -> f64 {
        let (min, max) = (f64::from(self.min), f64::from(self.max));
        if max <= min {
            return 0.0;
        }
        ((f64::from(raw) - min) / (max - min)).clamp(0.0, 1.0)
    }

    /// The value a centred axis reports (rounded down).
    pub fn centre(self) -> i32 {
        ((i64::from(self.min) + i64::from(self.max)).div_euclid(2)) as i32
    }
}

/// Ranges for [`AXES`] when the source does not report them: sticks −32768..32767, hat −1..1,
/// triggers 0..255.
pub fn default_ranges() -> [AxisRange; 8] {
    let (s, t) = (AxisRange::STICK, AxisRange::TRIGGER);
    [s, s, s, s, AxisRange::HAT, AxisRange::HAT, t, t]
}

/// The raw values of [`AXES`] at rest: sticks and d-pad centred, triggers released.
fn rest(ranges: &[AxisRange; 8]) -> [i32; 8] {
    std::array::from_fn(|i| {
        if i >= FIRST_TRIGGER {
            ranges[i].min
        } else {
            ranges[i].centre()
        }
    })
}

/// Inside ±`dead_zone` the value is 0; beyond it the rest is rescaled to reach ±1 again, so a
/// stick leaves the dead zone at 0 rather than jumping to `dead_zone`.
pub fn apply_dead_zone(x: f64, dead_zone: f64) -> f64 {
    let a = x.abs();
    if a <= dead_zone {
        0.0
    } else {
        x.signum() * ((a - dead_zone) / (1.0 - dead_zone)).min(1.0)
    }
}

/// Index of each stick in [`PadState::sticks`].
pub const LEFT_X: usize = 0;
pub const LEFT_Y: usize = 1;
pub const RIGHT_X: usize = 2;
pub const RIGHT_Y: usize = 3;

/// Index of each trigger in [`PadState::triggers`].
pub const LEFT_TRIGGER: usize = 0;
pub const RIGHT_TRIGGER: usize = 1;

/// One frame of the gamepad, as the mapping sees it. Axes keep evdev's signs: x positive to the
/// right, y positive down.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PadState {
    /// Left x, left y, right x, right y, −1..1 after the dead zone.
    pub sticks: [f64; 4],
    /// Left, right trigger: 0 released .. 1 fully pulled (1 while BTN_TL2 / BTN_TR2 is held).
    pub triggers: [f64; 2],
    /// D-pad x, y: −1, 0 or 1.
    pub hat: [i8; 2],
    /// Bit `i` set while `BUTTONS[i]` is held.
    pub buttons: u16,
}

/// Whether `button` is held in a bit set of [`BUTTONS`].
fn bit_held(buttons: u16, button: u16) -> bool {
    BUTTONS
        .iter()
        .position(|&b| b == button)
        .is_some_and(|i| buttons & (1 << i) != 0)
}

impl PadState {
    pub fn held(&self, button: u16) -> bool {
        bit_held(self.buttons, button)
    }

    /// Whether a trigger ([`LEFT_TRIGGER`], [`RIGHT_TRIGGER`]) is pulled past [`TRIGGER_PRESS`].
    pub fn trigger_held(&self, trigger: usize) -> bool {
        self.triggers[trigger] > TRIGGER_PRESS
    }

    /// Whether the arm layer is on: LT held.
    pub fn arm_layer(&self) -> bool {
        self.trigger_held(LEFT_TRIGGER)
    }

    /// The layer this frame's presses act in.
    pub fn layer(&self) -> Layer {
        if self.arm_layer() {
            Layer::Arm
        } else {
            Layer::Base
        }
    }
}

/// Folds an event stream into [`PadState`]s.
#[derive(Debug, Clone)]
pub struct Gamepad {
    ranges: [AxisRange; 8],
    raw: [i32; 8],
    buttons: u16,
    dead_zone: f64,
    /// Whether ABS_Z / ABS_RZ are the triggers.
    analog_triggers: bool,
    /// After `SYN_DROPPED`, until the next `SYN_REPORT`.
    dropping: bool,
}

impl Gamepad {
    /// Axes start at rest (sticks centred, triggers released), buttons released. `dead_zone`
    /// is clipped to 0..0.95. ABS_Z / ABS_RZ are read as the triggers.
    pub fn new(ranges: [AxisRange; 8], dead_zone: f64) -> Gamepad {
        Gamepad {
            ranges,
            raw: rest(&ranges),
            buttons: 0,
            dead_zone: if dead_zone.is_finite() {
                dead_zone.clamp(0.0, 0.95)
            } else {
                DEFAULT_DEAD_ZONE
            },
            analog_triggers: true,
            dropping: false,
        }
    }

    /// Whether ABS_Z / ABS_RZ are read as the triggers (else only BTN_TL2 / BTN_TR2 are).
    pub fn set_analog_triggers(&mut self, on: bool) {
        self.analog_triggers = on;
    }

    /// Sets an axis's raw value, as read from the device at start.
    pub fn set_raw(&mut self, code: u16, value: i32) {
        if let Some(i) = AXES.iter().position(|&a| a == code) {
            self.raw[i] = value;
        }
    }

    /// Applies one event; `true` when it ends a frame (`SYN_REPORT`), the moment to look at
    /// [`Gamepad::state`]. After `SYN_DROPPED` the events up to the next report are incomplete
    /// and ignored, and everything is reset to centred and released: a lost stick release
    /// must not leave the robot walking, and a lost button release must not swallow the next
    /// press.
    pub fn apply(&mut self, ev: InputEvent) -> bool {
        match (ev.kind, ev.code) {
            (EV_SYN, SYN_REPORT) => {
                self.dropping = false;
                return true;
            }
            (EV_SYN, SYN_DROPPED) => {
                self.dropping = true;
                self.raw = rest(&self.ranges);
                self.buttons = 0;
            }
            _ if self.dropping => {}
            (EV_KEY, code) => {
                if let Some(i) = BUTTONS.iter().position(|&b| b == code) {
                    // 1 press, 2 autorepeat, 0 release.
                    if ev.value != 0 {
                        self.buttons |= 1 << i;
                    } else {
                        self.buttons &= !(1 << i);
                    }
                }
            }
            (EV_ABS, code) => self.set_raw(code, ev.value),
            _ => {}
        }
        false
    }

    pub fn state(&self) -> PadState {
        let n = |i: usize| self.ranges[i].normalise(self.raw[i]);
        let hat = |i: usize| {
            let x = n(i);
            if x > 0.5 {
                1
            } else if x < -0.5 {
                -1
            } else {
                0
            }
        };
        let trigger = |t: usize, button: u16| {
            let i = FIRST_TRIGGER + t;
            if bit_held(self.buttons, button) {
                1.0
            } else if self.analog_triggers {
                self.ranges[i].fraction(self.raw[i])
            } else {
                0.0
            }
        };
        PadState {
            sticks: [0, 1, 2, 3].map(|i| apply_dead_zone(n(i), self.dead_zone)),
            triggers: [trigger(0, BTN_TL2), trigger(1, BTN_TR2)],
            hat: [hat(4), hat(5)],
            buttons: self.buttons,
        }
    }
}

// ------------------------------------------------------------------------------------------
// Mapping

/// What a frame asks the teleop to do, in the order given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PadAction {
    /// Set the velocity (vx, vy m/s, yaw rate rad/s), already within the limits given to [`map`].
    Velocity([f64; 3]),
    /// Set the sticks' end-effector increment per message (x, y, z m, roll, pitch, yaw rad),
    /// already within [`STICK_EE_STEP`].
    EeStick([f64; 6]),
    /// Request a mode (on a button's press edge).
    Mode(ModeId),
    /// One torso offset step on axis 0 (x), 1 (y) or 2 (z), in direction `sign`.
    TorsoStep { axis: usize, sign: f64 },
    /// Zero all torso offsets.
    ZeroTorso,
    /// One end-effector step (the keys' [`teleop::EE_STEP`]) of the current side on axis 0..5
    /// (x, y, z, roll, pitch, yaw), in direction `sign`.
    EeStep { axis: usize, sign: f64 },
    /// Open (+1) or close (−1) the current side's gripper one step.
    Gripper { sign: f64 },
    /// Right ↔ left.
    ToggleSide,
    /// Zero velocity and quit.
    Quit,
}

impl PadAction {
    /// The keyboard's action that does the same, for a press (the sticks' actions have none).
    pub const fn action(self) -> Option<Action> {
        Some(match self {
            PadAction::Velocity(_) | PadAction::EeStick(_) => return None,
            PadAction::Mode(mode) => Action::Mode(mode),
            PadAction::TorsoStep { axis, sign } => Action::Torso { axis, sign },
            PadAction::ZeroTorso => Action::ZeroTorso,
            PadAction::EeStep { axis, sign } => Action::EndEffector { axis, sign },
            PadAction::Gripper { sign } => Action::Gripper { sign },
            PadAction::ToggleSide => Action::ToggleSide,
            PadAction::Quit => Action::Quit,
        })
    }
}

/// The layer a press acts in: without LT, with LT held (the arm layer), or in both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layer {
    Base,
    Arm,
    Both,
}

impl Layer {
    /// Whether a press of this layer acts in a frame of layer `frame` (Base or Arm).
    pub fn acts_in(self, frame: Layer) -> bool {
        self == Layer::Both || self == frame
    }
}

/// An input that acts on its press edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    Button(u16),
    /// A d-pad direction: axis 0 (x) or 1 (y), `dir` −1 or 1 in evdev's signs (up is y = −1).
    Hat {
        axis: usize,
        dir: i8,
    },
    /// The right trigger pulled past [`TRIGGER_PRESS`].
    RightTrigger,
}

impl Control {
    /// Whether the input went down from `prev` to `now`. A d-pad rocked straight from one
    /// direction to the opposite one is a press of the new direction.
    pub fn pressed(self, prev: &PadState, now: &PadState) -> bool {
        match self {
            Control::Button(b) => now.held(b) && !prev.held(b),
            Control::Hat { axis, dir } => now.hat[axis] == dir && prev.hat[axis] != dir,
            Control::RightTrigger => {
                now.trigger_held(RIGHT_TRIGGER) && !prev.trigger_held(RIGHT_TRIGGER)
            }
        }
    }

    /// How the help names it: Xbox labels, with the PlayStation ones of the face buttons and
    /// the trigger.
    pub fn label(self) -> &'static str {
        match self {
            Control::Button(BTN_SOUTH) => "A / cross",
            Control::Button(BTN_EAST) => "B / circle",
            Control::Button(BTN_NORTH) => "Y / triangle",
            Control::Button(BTN_WEST) => "X / square",
            Control::Button(BTN_TL) => "LB",
            Control::Button(BTN_TR) => "RB",
            Control::Button(BTN_SELECT) => "Back/Select",
            Control::Button(BTN_START) => "Start",
            Control::Button(_) => "a button",
            Control::Hat { axis: 1, dir: -1 } => "d-pad ↑",
            Control::Hat { axis: 1, .. } => "d-pad ↓",
            Control::Hat { dir: -1, .. } => "d-pad ←",
            Control::Hat { .. } => "d-pad →",
            Control::RightTrigger => "RT / R2",
        }
    }
}

/// Every press of the mapping: the input, its layer and what it asks for, in the order [`map`]
/// pushes them. Among the mode requests of one frame the last wins, and passive comes last.
pub const PRESSES: [(Control, Layer, PadAction); 22] = {
    use Control::{Button as B, Hat, RightTrigger};
    use Layer::{Arm, Base, Both};
    use PadAction as P;
    const UP: Control = Hat { axis: 1, dir: -1 };
    const DOWN: Control = Hat { axis: 1, dir: 1 };
    const LEFT: Control = Hat { axis: 0, dir: -1 };
    const RIGHT: Control = Hat { axis: 0, dir: 1 };
    const fn torso(axis: usize, sign: f64) -> PadAction {
        PadAction::TorsoStep { axis, sign }
    }
    const fn ee(axis: usize, sign: f64) -> PadAction {
        PadAction::EeStep { axis, sign }
    }
    [
        (B(BTN_NORTH), Base, P::Mode(ModeId::Locomotion)),
        (B(BTN_SOUTH), Base, P::Mode(ModeId::Stance)),
        (B(BTN_SOUTH), Arm, P::Mode(ModeId::SingleFootManipulation)),
        (B(BTN_WEST), Arm, P::Mode(ModeId::SingleGripperManipulation)),
        // Both triggers: both arms.
        (RightTrigger, Arm, P::Mode(ModeId::BimanualManipulation)),
        // Y walks in either layer.
        (B(BTN_NORTH), Arm, P::Mode(ModeId::LocoManipulation)),
        // Passive works whatever else is held.
        (B(BTN_EAST), Both, P::Mode(ModeId::Passive)),
        // D-pad up is +x and left is +y, like the keyboard's i and j.
        (UP, Base, torso(0, 1.0)),
        (DOWN, Base, torso(0, -1.0)),
        (LEFT, Base, torso(1, 1.0)),
        (RIGHT, Base, torso(1, -1.0)),
        // The end effector tilts the way the d-pad points: down is +pitch, right is +roll.
        (DOWN, Arm, ee(4, 1.0)),
        (UP, Arm, ee(4, -1.0)),
        (RIGHT, Arm, ee(3, 1.0)),
        (LEFT, Arm, ee(3, -1.0)),
        (B(BTN_TR), Base, torso(2, 1.0)),
        (B(BTN_TL), Base, torso(2, -1.0)),
        (B(BTN_TR), Arm, P::Gripper { sign: 1.0 }),
        (B(BTN_TL), Arm, P::Gripper { sign: -1.0 }),
        (B(BTN_WEST), Base, P::ZeroTorso),
        (B(BTN_START), Both, P::ToggleSide),
        (B(BTN_SELECT), Both, P::Quit),
    ]
};

/// The stick velocity of a frame: left stick up is +vx, left is +vy, right stick left is +yaw
/// rate; full deflection is the limit.
pub fn stick_velocity(s: &PadState, max_velocity: [f64; 3]) -> [f64; 3] {
    // `+ 0.0` turns the −0.0 of a centred stick into 0.0.
    [
        -s.sticks[LEFT_Y] * max_velocity[0] + 0.0,
        -s.sticks[LEFT_X] * max_velocity[1] + 0.0,
        -s.sticks[RIGHT_X] * max_velocity[2] + 0.0,
    ]
}

/// The sticks' end-effector increment per message in the arm layer: left stick up is +x, left
/// is +y, right stick up is +z, left is +yaw; full deflection is [`STICK_EE_STEP`].
pub fn stick_ee(s: &PadState) -> [f64; 6] {
    let k = STICK_EE_STEP;
    [
        -s.sticks[LEFT_Y] * k[0] + 0.0,
        -s.sticks[LEFT_X] * k[1] + 0.0,
        -s.sticks[RIGHT_Y] * k[2] + 0.0,
        0.0,
        0.0,
        -s.sticks[RIGHT_X] * k[5] + 0.0,
    ]
}

/// The actions of going from frame `prev` to frame `now` (see the module docs and
/// [`PRESSES`]). Buttons, triggers and the d-pad act on the press edge only; holding does
/// nothing more. The sticks set the velocity without LT and the end-effector increment with
/// it, each only when its value changes (or the layer does).
pub fn map(prev: &PadState, now: &PadState, max_velocity: [f64; 3], out: &mut Vec<PadAction>) {
    let v_prev = stick_velocity(prev, max_velocity);
    let ee_prev = if prev.arm_layer() {
        stick_ee(prev)
    } else {
        [0.0; 6]
    };
    match (prev.arm_layer(), now.arm_layer()) {
        (false, false) => {
            let v = stick_velocity(now, max_velocity);
            if v != v_prev {
                out.push(PadAction::Velocity(v));
            }
        }
        (was, true) => {
            if !was && v_prev != [0.0; 3] {
                out.push(PadAction::Velocity([0.0; 3]));
            }
            let ee = stick_ee(now);
            if ee != ee_prev {
                out.push(PadAction::EeStick(ee));
            }
        }
        // Released: the arm stops; the sticks set the velocity again when they next move.
        (true, false) => {
            if ee_prev != [0.0; 6] {
                out.push(PadAction::EeStick([0.0; 6]));
            }
        }
    }
    let layer = now.layer();
    for &(control, l, action) in &PRESSES {
        if l.acts_in(layer) && control.pressed(prev, now) {
            out.push(action);
        }
    }
}

// ------------------------------------------------------------------------------------------
// Help

/// The widest input name of the help, characters: the descriptions line up one column after.
pub const PAD_INPUT_WIDTH: usize = 12;

/// One row of the gamepad help: the layer, the input, what it does and the keys that do the
/// same (empty if none).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PadHelp {
    pub layer: Layer,
    pub input: String,
    pub what: String,
    pub like: String,
}

/// What a press does, for the help.
fn describe_press(action: PadAction) -> String {
    let Some(a) = action.action() else {
        return String::new();
    };
    match a {
        Action::Mode(_) | Action::Gripper { .. } | Action::ToggleSide => a.describe(),
        Action::ZeroTorso => "zero the torso offsets".to_owned(),
        Action::Quit => "zero velocity and quit".to_owned(),
        Action::Torso { .. } => format!("torso {}", a.describe()),
        Action::EndEffector { .. } => format!("end effector {}", a.describe()),
        Action::Velocity { .. } | Action::ZeroVelocity => a.describe(),
    }
}

/// The − partner of a stepped press with sign +1 (as [`Action::minus`]).
fn pad_minus(action: PadAction) -> Option<PadAction> {
    match action {
        PadAction::TorsoStep { axis, sign } if sign > 0.0 => {
            Some(PadAction::TorsoStep { axis, sign: -sign })
        }
        PadAction::EeStep { axis, sign } if sign > 0.0 => {
            Some(PadAction::EeStep { axis, sign: -sign })
        }
        PadAction::Gripper { sign } if sign > 0.0 => Some(PadAction::Gripper { sign: -sign }),
        _ => None,
    }
}

/// `d-pad ↓` and `d-pad ↑` as `d-pad ↓/↑`, `RB` and `LB` as `RB/LB`.
fn pair_label(plus: &str, minus: &str) -> String {
    match (plus.strip_prefix("d-pad "), minus.strip_prefix("d-pad ")) {
        (Some(p), Some(m)) => format!("d-pad {p}/{m}"),
        _ => format!("{plus}/{minus}"),
    }
}

/// The whole mapping: the sticks, then [`PRESSES`] without LT and with it, a pair of inputs
/// per stepped axis.
pub fn pad_help() -> Vec<PadHelp> {
    let row = |layer, input: &str, what: String| PadHelp {
        layer,
        input: input.to_owned(),
        what,
        like: String::new(),
    };
    let k = STICK_EE_STEP;
    let mut rows = vec![
        row(
            Layer::Base,
            "left stick",
            "vx (up = +), vy (left = +), proportional: full deflection = the velocity limit, \
             10% dead zone; a stick sets the velocity only when it moves"
                .to_owned(),
        ),
        row(
            Layer::Base,
            "right stick",
            "yaw rate (left = +); up/down unused".to_owned(),
        ),
        row(
            Layer::Base,
            "LT / L2",
            "held: the arm layer below (a stick deflected when LT goes down stops the walk it \
             asked for)"
                .to_owned(),
        ),
    ];
    for layer in [Layer::Base, Layer::Arm] {
        if layer == Layer::Arm {
            rows.push(row(
                Layer::Arm,
                "left stick",
                format!(
                    "end effector x (up = +), y (left = +), proportional: up to {} m per \
                     message ({:.2} m/s at {SEND_RATE_HZ} Hz)",
                    k[0],
                    f64::from(SEND_RATE_HZ) * k[0]
                ),
            ));
            rows.push(row(
                Layer::Arm,
                "right stick",
                format!(
                    "end effector z (up = +), yaw (left = +): up to {} m and {:.1}° per message",
                    k[2],
                    k[5].to_degrees()
                ),
            ));
        }
        for &(control, l, action) in &PRESSES {
            // The presses of both layers are listed once, without LT.
            let listed_in = if l == Layer::Both { Layer::Base } else { l };
            if listed_in != layer {
                continue;
            }
            let is_minus = PRESSES
                .iter()
                .any(|&(_, l2, a2)| l2 == l && pad_minus(a2) == Some(action));
            if is_minus {
                continue;
            }
            let input = match pad_minus(action) {
                Some(m) => {
                    let partner = PRESSES
                        .iter()
                        .find(|&&(_, l2, a2)| l2 == l && a2 == m)
                        .map_or("?", |(c, _, _)| c.label());
                    pair_label(control.label(), partner)
                }
                None => control.label().to_owned(),
            };
            let mut what = describe_press(action);
            if l == Layer::Both {
                what.push_str(", also with LT held");
            }
            rows.push(PadHelp {
                layer,
                input,
                what,
                like: action.action().map(Action::keys).unwrap_or_default(),
            });
        }
    }
    rows
}

/// The gamepad help as text, `indent` spaces in, wrapped at `width`: what the screen and
/// `--help` show.
pub fn pad_help_text(indent: usize, width: usize) -> String {
    let mut out = String::new();
    let mut layer = Layer::Base;
    for r in pad_help() {
        if r.layer != layer {
            layer = r.layer;
            let _ = writeln!(
                out,
                "{:indent$}with LT / L2 held (the manipulation modes):",
                ""
            );
        }
        let mut what = r.what.clone();
        if !r.like.is_empty() {
            what.push_str(&format!(" (like {})", r.like));
        }
        let words: Vec<String> = what.split(' ').map(str::to_owned).collect();
        let column = PAD_INPUT_WIDTH + 1;
        teleop::wrap_items(&mut out, indent, &r.input, column, &words, 1, width);
    }
    out
}

/// The gamepad table in Markdown (`| input | does |`), as the README shows it.
pub fn pad_table_markdown() -> String {
    let mut out = String::from("| input | does |\n|---|---|\n");
    for r in pad_help() {
        let input = match r.layer {
            Layer::Arm => format!("LT + {}", r.input),
            _ => r.input,
        };
        let like = if r.like.is_empty() {
            String::new()
        } else {
            format!(" (like {})", teleop::code_spans(&r.like))
        };
        let _ = writeln!(out, "| {input} | {}{like} |", r.what);
    }
    out
}

// ------------------------------------------------------------------------------------------
// Devices

/// Why no gamepad could be opened. Every message is one line.
#[derive(Debug, thiserror::Error)]
pub enum GamepadError {
    #[error(
        "no {dir} on this machine, so there is no gamepad to read (in a container, pass the \
         device in)"
    )]
    NoInputDir { dir: PathBuf },
    #[error("no gamepad found: none of the {scanned} event devices in {dir} reports BTN_SOUTH")]
    NoGamepad { dir: PathBuf, scanned: usize },
    #[error(
        "cannot open {path}{}: permission denied; add the user to the `input` group (sudo \
         usermod -aG input $USER, then log in again)",
        if *more > 0 { format!(" (and {more} more)") } else { String::new() }
    )]
    PermissionDenied { path: PathBuf, more: usize },
    #[error("gamepad device {path}: no such file or directory")]
    NotFound { path: PathBuf },
    #[error("{path} is an input device but not a gamepad (it reports no BTN_SOUTH)")]
    NotAGamepad { path: PathBuf },
    #[error("cannot open {path}: {error}")]
    Open { path: PathBuf, error: io::Error },
    #[error("cannot list {dir}: {error}")]
    ReadDir { dir: PathBuf, error: io::Error },
}

/// `_IOC(_IOC_READ, 'E', nr, size)` in the generic Linux encoding (x86, ARM, RISC-V).
const fn ioc_read(nr: u32, size: usize) -> u32 {
    (2 << 30) | ((size as u32) << 16) | ((b'E' as u32) << 8) | nr
}

fn eviocgbit(ev: u16, len: usize) -> u32 {
    ioc_read(0x20 + u32::from(ev), len)
}

fn eviocgabs(abs: u16) -> u32 {
    ioc_read(
        0x40 + u32::from(abs),
        std::mem::size_of::<libc::input_absinfo>(),
    )
}

fn eviocgname(len: usize) -> u32 {
    ioc_read(0x06, len)
}

/// Key bits of an evdev device; `None` if `file` is not one (a pipe, a plain file).
fn key_bits(file: &File) -> Option<[u8; 0x300 / 8]> {
    let mut bits = [0u8; 0x300 / 8];
    // SAFETY: EVIOCGBIT writes at most `bits.len()` bytes into `bits`.
    let rc = unsafe {
        libc::ioctl(
            file.as_raw_fd(),
            eviocgbit(EV_KEY, bits.len()) as libc::Ioctl,
            bits.as_mut_ptr(),
        )
    };
    (rc >= 0).then_some(bits)
}

fn has_bit(bits: &[u8], bit: u16) -> bool {
    bits.get(usize::from(bit / 8))
        .is_some_and(|b| b & (1 << (bit % 8)) != 0)
}

fn abs_info(file: &File, abs: u16) -> Option<libc::input_absinfo> {
    // SAFETY: a zeroed input_absinfo is valid; EVIOCGABS fills exactly one.
    unsafe {
        let mut info: libc::input_absinfo = std::mem::zeroed();
        let rc = libc::ioctl(
            file.as_raw_fd(),
            eviocgabs(abs) as libc::Ioctl,
            &mut info as *mut libc::input_absinfo,
        );
        (rc >= 0).then_some(info)
    }
}

fn device_name(file: &File) -> Option<String> {
    let mut name = [0u8; 128];
    // SAFETY: EVIOCGNAME writes at most `name.len()` bytes into `name`.
    let rc = unsafe {
        libc::ioctl(
            file.as_raw_fd(),
            eviocgname(name.len()) as libc::Ioctl,
            name.as_mut_ptr(),
        )
    };
    if rc < 0 {
        return None;
    }
    let end = name.iter().position(|&b| b == 0).unwrap_or(name.len());
    Some(String::from_utf8_lossy(&name[..end]).into_owned())
}

fn open_nonblocking(path: &Path) -> Result<File, GamepadError> {
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|error| match error.kind() {
            io::ErrorKind::NotFound => GamepadError::NotFound { path: path.into() },
            io::ErrorKind::PermissionDenied => GamepadError::PermissionDenied {
                path: path.into(),
                more: 0,
            },
            _ => GamepadError::Open {
                path: path.into(),
                error,
            },
        })
}

/// An opened gamepad (or recorded event stream), non-blocking.
#[derive(Debug)]
pub struct GamepadDevice {
    pub path: PathBuf,
    /// The device's name; `None` for a stream that is not an evdev device.
    pub name: Option<String>,
    pub file: File,
    /// Ranges of [`AXES`]: the device's own, else [`default_ranges`].
    pub ranges: [AxisRange; 8],
    /// Whether ABS_Z / ABS_RZ are the triggers: on a device without BTN_TL2 / BTN_TR2 (Xbox
    /// pads) and on a recorded stream. A device with those buttons has its triggers there,
    /// and many such pads report the right stick on ABS_Z / ABS_RZ, which would hold LT at
    /// half travel.
    pub analog_triggers: bool,
    /// Current raw values of [`AXES`] the device reported at open.
    initial: [Option<i32>; 8],
}

impl GamepadDevice {
    /// A [`Gamepad`] for this device, starting from the axis values it reported at open.
    pub fn gamepad(&self, dead_zone: f64) -> Gamepad {
        let mut pad = Gamepad::new(self.ranges, dead_zone);
        pad.set_analog_triggers(self.analog_triggers);
        for (&code, value) in AXES.iter().zip(self.initial) {
            if let Some(v) = value {
                pad.set_raw(code, v);
            }
        }
        pad
    }
}

/// Opens `path` non-blocking. An evdev device must report BTN_SOUTH and gives its own axis
/// ranges; anything else (a pipe or file of recorded events) is read as is with
/// [`default_ranges`].
pub fn open(path: &Path) -> Result<GamepadDevice, GamepadError> {
    let file = open_nonblocking(path)?;
    let mut ranges = default_ranges();
    let mut initial = [None; 8];
    let mut analog_triggers = true;
    let name = match key_bits(&file) {
        None => None,
        Some(bits) => {
            if !has_bit(&bits, BTN_SOUTH) {
                return Err(GamepadError::NotAGamepad { path: path.into() });
            }
            analog_triggers = !has_bit(&bits, BTN_TL2) && !has_bit(&bits, BTN_TR2);
            for (i, &abs) in AXES.iter().enumerate() {
                if let Some(info) = abs_info(&file, abs) {
                    if info.maximum > info.minimum {
                        ranges[i] = AxisRange {
                            min: info.minimum,
                            max: info.maximum,
                        };
                        initial[i] = Some(info.value);
                    }
                }
            }
            Some(device_name(&file).unwrap_or_else(|| "unnamed gamepad".into()))
        }
    };
    Ok(GamepadDevice {
        path: path.into(),
        name,
        file,
        ranges,
        analog_triggers,
        initial,
    })
}

/// The gamepads among `/dev/input/event*`, sorted by path.
pub fn find_gamepads() -> Result<Vec<PathBuf>, GamepadError> {
    find_gamepads_in(Path::new("/dev/input"))
}

/// The `event*` devices in `dir` that report BTN_SOUTH (= BTN_GAMEPAD), sorted by path. None
/// found is an error that says why: no such directory, permission denied (when any device
/// could not be opened, the gamepad may be among them), or no device is a gamepad.
pub fn find_gamepads_in(dir: &Path) -> Result<Vec<PathBuf>, GamepadError> {
    let entries = std::fs::read_dir(dir).map_err(|error| match error.kind() {
        io::ErrorKind::NotFound => GamepadError::NoInputDir { dir: dir.into() },
        _ => GamepadError::ReadDir {
            dir: dir.into(),
            error,
        },
    })?;
    let mut candidates: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("event"))
        .map(|e| e.path())
        .collect();
    candidates.sort();
    let mut found = Vec::new();
    let mut denied = Vec::new();
    for path in &candidates {
        match open_nonblocking(path) {
            Ok(file) => {
                if key_bits(&file).is_some_and(|bits| has_bit(&bits, BTN_SOUTH)) {
                    found.push(path.clone());
                }
            }
            Err(GamepadError::PermissionDenied { .. }) => denied.push(path.clone()),
            Err(_) => {}
        }
    }
    if !found.is_empty() {
        return Ok(found);
    }
    if let Some(first) = denied.first() {
        return Err(GamepadError::PermissionDenied {
            path: first.clone(),
            more: denied.len() - 1,
        });
    }
    Err(GamepadError::NoGamepad {
        dir: dir.into(),
        scanned: candidates.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(kind: u16, code: u16, value: i32) -> InputEvent {
        InputEvent::new(kind, code, value)
    }

    fn syn() -> InputEvent {
        ev(EV_SYN, SYN_REPORT, 0)
    }

    fn bytes(events: &[InputEvent]) -> Vec<u8> {
        events.iter().flat_map(|e| e.to_bytes()).collect()
    }

    /// Hands out its chunks one per read, like a pipe written in pieces.
    struct Chunks(Vec<Vec<u8>>);

    impl Read for Chunks {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if self.0.is_empty() {
                return Ok(0);
            }
            let chunk = self.0.remove(0);
            assert!(chunk.len() <= buf.len());
            buf[..chunk.len()].copy_from_slice(&chunk);
            Ok(chunk.len())
        }
    }

    #[test]
    fn events_decode_from_the_kernel_layout() {
        let mut raw = [0u8; EVENT_SIZE];
        raw[..8].copy_from_slice(&1_700_000_000i64.to_ne_bytes());
        raw[8..16].copy_from_slice(&123_456i64.to_ne_bytes());
        raw[16..18].copy_from_slice(&EV_ABS.to_ne_bytes());
        raw[18..20].copy_from_slice(&ABS_RX.to_ne_bytes());
        raw[20..24].copy_from_slice(&(-1234i32).to_ne_bytes());
        assert_eq!(InputEvent::from_bytes(&raw), ev(EV_ABS, ABS_RX, -1234));
        let e = ev(EV_KEY, BTN_SELECT, 1);
        assert_eq!(InputEvent::from_bytes(&e.to_bytes()), e);
    }

    #[test]
    fn an_event_split_across_two_reads_is_completed_by_the_second() {
        let stream = bytes(&[ev(EV_KEY, BTN_SOUTH, 1), syn(), ev(EV_ABS, ABS_Y, -500)]);
        // First read: one whole event and 10 bytes of the next; second: the rest.
        let (a, b) = stream.split_at(EVENT_SIZE + 10);
        let mut r = EventReader::new(Chunks(vec![a.to_vec(), b.to_vec()]));
        let mut out = Vec::new();
        assert_eq!(r.read_events(&mut out).unwrap(), ReadStatus::Events(1));
        assert_eq!(out, [ev(EV_KEY, BTN_SOUTH, 1)]);
        assert_eq!(r.pending_bytes(), 10);
        assert_eq!(r.read_events(&mut out).unwrap(), ReadStatus::Events(2));
        assert_eq!(r.pending_bytes(), 0);
        assert_eq!(
            out,
            [ev(EV_KEY, BTN_SOUTH, 1), syn(), ev(EV_ABS, ABS_Y, -500)]
        );
        assert_eq!(r.read_events(&mut out).unwrap(), ReadStatus::Eof);
    }

    #[test]
    fn a_byte_at_a_time_still_gives_every_event() {
        let events = [ev(EV_ABS, ABS_X, 32767), syn(), ev(EV_KEY, BTN_EAST, 0)];
        let stream = bytes(&events);
        let mut r = EventReader::new(Chunks(stream.iter().map(|&b| vec![b]).collect()));
        let mut out = Vec::new();
        let mut reads = 0;
        while r.read_events(&mut out).unwrap() != ReadStatus::Eof {
            reads += 1;
        }
        assert_eq!(reads, 3 * EVENT_SIZE);
        assert_eq!(out, events);
    }

    #[test]
    fn a_would_block_source_reports_it_and_keeps_the_partial_event() {
        struct Blocking(usize);
        impl Read for Blocking {
            fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
                self.0 += 1;
                if self.0 == 1 {
                    buf[..5].fill(0);
                    Ok(5)
                } else {
                    Err(io::ErrorKind::WouldBlock.into())
                }
            }
        }
        let mut r = EventReader::new(Blocking(0));
        let mut out = Vec::new();
        assert_eq!(r.read_events(&mut out).unwrap(), ReadStatus::Events(0));
        assert_eq!(r.read_events(&mut out).unwrap(), ReadStatus::WouldBlock);
        assert_eq!((out.len(), r.pending_bytes()), (0, 5));
    }

    #[test]
    fn axes_normalise_over_their_range() {
        let s = AxisRange::STICK;
        assert_eq!(s.normalise(-32768), -1.0);
        assert_eq!(s.normalise(32767), 1.0);
        assert!(s.normalise(0).abs() < 1e-4);
        assert_eq!(s.normalise(i32::MAX), 1.0, "beyond the range clips");
        // A 0..255 stick (many USB pads): 0 is full one way, the centre is ~0.
        let u8_stick = AxisRange { min: 0, max: 255 };
        assert_eq!(u8_stick.normalise(0), -1.0);
        assert_eq!(u8_stick.normalise(255), 1.0);
        assert!(u8_stick.normalise(u8_stick.centre()).abs() < 0.01);
        assert_eq!(AxisRange { min: 3, max: 3 }.normalise(3), 0.0);
    }

    #[test]
    fn dead_zone_zeroes_small_values_and_rescales_the_rest() {
        assert_eq!(apply_dead_zone(0.1, 0.1), 0.0);
        assert_eq!(apply_dead_zone(-0.05, 0.1), 0.0);
        assert_eq!(apply_dead_zone(1.0, 0.1), 1.0);
        assert_eq!(apply_dead_zone(-1.0, 0.1), -1.0);
        assert!((apply_dead_zone(0.55, 0.1) - 0.5).abs() < 1e-12);
        assert!((apply_dead_zone(-0.55, 0.1) + 0.5).abs() < 1e-12);
        assert_eq!(apply_dead_zone(0.3, 0.0), 0.3);
    }

    #[test]
    fn gamepad_folds_events_into_frames() {
        let mut pad = Gamepad::new(default_ranges(), DEFAULT_DEAD_ZONE);
        assert_eq!(pad.state(), PadState::default(), "starts centred");
        assert!(!pad.apply(ev(EV_ABS, ABS_X, 32767)));
        assert!(!pad.apply(ev(EV_ABS, ABS_RY, 2000)), "inside the dead zone");
        assert!(!pad.apply(ev(EV_ABS, ABS_HAT0Y, -1)));
        assert!(!pad.apply(ev(EV_KEY, BTN_NORTH, 1)));
        assert!(!pad.apply(ev(EV_KEY, 0x2c0, 1)), "a key we do not keep");
        assert!(!pad.apply(ev(0x04, 0x04, 99)), "EV_MSC is ignored");
        assert!(pad.apply(syn()));
        let s = pad.state();
        assert_eq!(s.sticks, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(s.hat, [0, -1]);
        assert!(s.held(BTN_NORTH) && !s.held(BTN_SOUTH));
        pad.apply(ev(EV_KEY, BTN_NORTH, 0));
        assert!(!pad.state().held(BTN_NORTH));
    }

    #[test]
    fn dropped_events_reset_to_centred_and_released() {
        let mut pad = Gamepad::new(default_ranges(), DEFAULT_DEAD_ZONE);
        for e in [ev(EV_ABS, ABS_Y, -32768), ev(EV_KEY, BTN_SOUTH, 1), syn()] {
            pad.apply(e);
        }
        assert!(!pad.apply(ev(EV_SYN, SYN_DROPPED, 0)));
        // The rest of a lost frame is not applied.
        assert!(!pad.apply(ev(EV_ABS, ABS_X, 32767)));
        assert!(pad.apply(syn()));
        assert_eq!(pad.state(), PadState::default());
        pad.apply(ev(EV_ABS, ABS_X, 32767));
        assert_eq!(
            pad.state().sticks[LEFT_X],
            1.0,
            "applied again after the report"
        );
    }

    #[test]
    fn device_ranges_and_dead_zone_are_used() {
        let mut ranges = default_ranges();
        ranges[1] = AxisRange { min: 0, max: 255 };
        let mut pad = Gamepad::new(ranges, 0.2);
        pad.apply(ev(EV_ABS, ABS_Y, 0));
        pad.apply(ev(EV_ABS, ABS_X, (0.15 * 32767.0) as i32));
        let s = pad.state();
        assert_eq!(s.sticks[LEFT_Y], -1.0);
        assert_eq!(s.sticks[LEFT_X], 0.0, "0.15 is inside a 0.2 dead zone");
    }

    const MAX: [f64; 3] = [0.2, 0.15, 0.3];

    fn frame(f: impl FnOnce(&mut PadState)) -> PadState {
        let mut s = PadState::default();
        f(&mut s);
        s
    }

    fn mapped(prev: &PadState, now: &PadState) -> Vec<PadAction> {
        let mut out = Vec::new();
        map(prev, now, MAX, &mut out);
        out
    }

    fn bit(button: u16) -> u16 {
        1 << BUTTONS.iter().position(|&b| b == button).unwrap()
    }

    #[test]
    fn sticks_map_to_velocity_with_the_teleop_signs_and_limits() {
        let rest = PadState::default();
        let up_left = frame(|s| s.sticks = [-1.0, -1.0, -1.0, 0.7]);
        assert_eq!(
            mapped(&rest, &up_left),
            [PadAction::Velocity([0.2, 0.15, 0.3])]
        );
        let down_right_half = frame(|s| s.sticks = [0.5, 1.0, 0.5, 0.0]);
        assert_eq!(
            mapped(&up_left, &down_right_half),
            [PadAction::Velocity([-0.2, -0.075, -0.15])]
        );
        // Back to rest: zero velocity, with no −0.0 to show as "-0.00".
        let back = mapped(&down_right_half, &rest);
        assert_eq!(back, [PadAction::Velocity([0.0; 3])]);
        let PadAction::Velocity(v) = back[0] else {
            unreachable!()
        };
        assert!(v.iter().all(|x| x.is_sign_positive()), "{v:?}");
        // The right stick's y is not mapped; an unchanged stick sets nothing.
        assert_eq!(mapped(&rest, &frame(|s| s.sticks[RIGHT_Y] = 1.0)), []);
        assert_eq!(mapped(&up_left, &up_left), []);
        // Nothing a stick can report leaves the limits.
        for x in [-1.0, -0.3, 0.0, 0.8, 1.0] {
            let v = stick_velocity(&frame(|s| s.sticks = [x, x, x, x]), MAX);
            assert!(v.iter().zip(MAX).all(|(v, m)| v.abs() <= m), "{v:?}");
        }
    }

    #[test]
    fn mode_buttons_fire_on_the_press_edge_only() {
        let rest = PadState::default();
        let north = frame(|s| s.buttons = bit(BTN_NORTH));
        assert_eq!(mapped(&rest, &north), [PadAction::Mode(ModeId::Locomotion)]);
        assert_eq!(mapped(&north, &north), [], "held: nothing more");
        assert_eq!(mapped(&north, &rest), [], "release: nothing");
        let south = frame(|s| s.buttons = bit(BTN_SOUTH));
        assert_eq!(mapped(&rest, &south), [PadAction::Mode(ModeId::Stance)]);
        // East pressed while north is held: only the new press counts.
        let north_east = frame(|s| s.buttons = bit(BTN_NORTH) | bit(BTN_EAST));
        assert_eq!(
            mapped(&north, &north_east),
            [PadAction::Mode(ModeId::Passive)]
        );
        // All three at once: passive comes last, so it is the request that stays pending.
        let all = frame(|s| s.buttons = bit(BTN_NORTH) | bit(BTN_EAST) | bit(BTN_SOUTH));
        assert_eq!(
            mapped(&rest, &all).last(),
            Some(&PadAction::Mode(ModeId::Passive))
        );
        // Start toggles the side (tested with the arm layer); it requests no mode.
        assert_eq!(
            mapped(&rest, &frame(|s| s.buttons = bit(BTN_START))),
            [PadAction::ToggleSide]
        );
    }

    #[test]
    fn dpad_and_shoulders_step_the_torso_like_the_keyboard() {
        let rest = PadState::default();
        let step = |axis, sign| PadAction::TorsoStep { axis, sign };
        let up = frame(|s| s.hat = [0, -1]);
        assert_eq!(mapped(&rest, &up), [step(0, 1.0)], "up is +x (i)");
        assert_eq!(mapped(&up, &up), [], "held: one step only");
        let down = frame(|s| s.hat = [0, 1]);
        assert_eq!(
            mapped(&up, &down),
            [step(0, -1.0)],
            "rocked straight to down"
        );
        assert_eq!(
            mapped(&rest, &frame(|s| s.hat = [-1, 0])),
            [step(1, 1.0)],
            "left is +y (j)"
        );
        assert_eq!(mapped(&rest, &frame(|s| s.hat = [1, 0])), [step(1, -1.0)]);
        assert_eq!(
            mapped(&rest, &frame(|s| s.buttons = bit(BTN_TR))),
            [step(2, 1.0)]
        );
        assert_eq!(
            mapped(&rest, &frame(|s| s.buttons = bit(BTN_TL))),
            [step(2, -1.0)]
        );
        assert_eq!(
            mapped(&rest, &frame(|s| s.buttons = bit(BTN_WEST))),
            [PadAction::ZeroTorso]
        );
        let select = frame(|s| s.buttons = bit(BTN_SELECT));
        assert_eq!(mapped(&rest, &select), [PadAction::Quit]);
        assert_eq!(mapped(&select, &select), []);
    }

    fn lt(f: impl FnOnce(&mut PadState)) -> PadState {
        frame(|s| {
            s.triggers[LEFT_TRIGGER] = 1.0;
            f(s);
        })
    }

    #[test]
    fn triggers_read_from_the_axes_or_the_buttons_and_rest_released() {
        let mut pad = Gamepad::new(default_ranges(), DEFAULT_DEAD_ZONE);
        pad.apply(syn());
        assert_eq!(pad.state().triggers, [0.0, 0.0], "released at start");
        pad.apply(ev(EV_ABS, ABS_Z, 255));
        pad.apply(ev(EV_ABS, ABS_RZ, 100));
        let s = pad.state();
        assert_eq!(s.triggers[LEFT_TRIGGER], 1.0);
        assert!((s.triggers[RIGHT_TRIGGER] - 100.0 / 255.0).abs() < 1e-12);
        assert!(s.arm_layer() && !s.trigger_held(RIGHT_TRIGGER));
        // A pad with trigger buttons: the axes are not the triggers (often the right stick).
        pad.set_analog_triggers(false);
        assert_eq!(pad.state().triggers, [0.0, 0.0]);
        pad.apply(ev(EV_KEY, BTN_TR2, 1));
        assert_eq!(pad.state().triggers, [0.0, 1.0]);
        // A lost frame releases them, like the buttons.
        pad.set_analog_triggers(true);
        pad.apply(ev(EV_SYN, SYN_DROPPED, 0));
        pad.apply(syn());
        assert_eq!(pad.state(), PadState::default());
        // A device's own range (Xbox: 0..1023).
        let mut ranges = default_ranges();
        ranges[FIRST_TRIGGER] = AxisRange { min: 0, max: 1023 };
        let mut pad = Gamepad::new(ranges, DEFAULT_DEAD_ZONE);
        pad.apply(ev(EV_ABS, ABS_Z, 600));
        assert!(pad.state().arm_layer());
        assert_eq!(AxisRange { min: 5, max: 5 }.fraction(5), 0.0);
    }

    #[test]
    fn with_lt_held_the_sticks_move_the_end_effector_not_the_robot() {
        let k = STICK_EE_STEP;
        let rest = PadState::default();
        // Left stick up and left, right stick up and left: +x, +y, +z, +yaw at full step.
        let arm = lt(|s| s.sticks = [-1.0, -1.0, -1.0, -1.0]);
        assert_eq!(
            mapped(&rest, &arm),
            [PadAction::EeStick([k[0], k[1], k[2], 0.0, 0.0, k[5]])]
        );
        assert_eq!(mapped(&arm, &arm), [], "unchanged: nothing more");
        let half = lt(|s| s.sticks = [0.5, 0.0, 0.0, 0.5]);
        assert_eq!(
            mapped(&arm, &half),
            [PadAction::EeStick([
                0.0,
                -0.5 * k[1],
                -0.5 * k[2],
                0.0,
                0.0,
                0.0
            ])]
        );
        // Released with the stick still deflected: the arm stops and the robot stays put
        // until the stick moves again.
        let released = frame(|s| s.sticks = [0.5, 0.0, 0.0, 0.5]);
        assert_eq!(mapped(&half, &released), [PadAction::EeStick([0.0; 6])]);
        let moved = frame(|s| s.sticks = [0.6, 0.0, 0.0, 0.5]);
        assert_eq!(mapped(&released, &moved).len(), 1);
        assert!(matches!(
            mapped(&released, &moved)[0],
            PadAction::Velocity(_)
        ));
        // Walking with the stick when LT goes down: the walk stops.
        let walking = frame(|s| s.sticks[LEFT_Y] = -1.0);
        let grabbed = lt(|s| s.sticks[LEFT_Y] = -1.0);
        assert_eq!(
            mapped(&walking, &grabbed),
            [
                PadAction::Velocity([0.0; 3]),
                PadAction::EeStick([k[0], 0.0, 0.0, 0.0, 0.0, 0.0])
            ]
        );
        // A centred stick leaves a keyboard velocity alone.
        assert_eq!(mapped(&rest, &lt(|_| {})), []);
        // Every deflection stays within the stick step.
        for x in [-1.0, -0.4, 0.0, 0.7, 1.0] {
            let e = stick_ee(&lt(|s| s.sticks = [x, x, x, x]));
            assert!(e.iter().zip(k).all(|(e, k)| e.abs() <= k), "{e:?}");
        }
    }

    #[test]
    fn with_lt_held_the_buttons_request_manipulation_and_work_the_arm() {
        let rest = PadState::default();
        let held = lt(|_| {});
        let press = |f: fn(&mut PadState)| mapped(&held, &lt(f));
        let mode = PadAction::Mode;
        assert_eq!(
            press(|s| s.buttons = bit(BTN_SOUTH)),
            [mode(ModeId::SingleFootManipulation)]
        );
        assert_eq!(
            press(|s| s.buttons = bit(BTN_WEST)),
            [mode(ModeId::SingleGripperManipulation)]
        );
        assert_eq!(
            press(|s| s.triggers[RIGHT_TRIGGER] = 0.8),
            [mode(ModeId::BimanualManipulation)]
        );
        assert_eq!(
            press(|s| s.buttons = bit(BTN_NORTH)),
            [mode(ModeId::LocoManipulation)]
        );
        // Passive, the side and quit work in both layers.
        assert_eq!(
            press(|s| s.buttons = bit(BTN_EAST)),
            [mode(ModeId::Passive)]
        );
        assert_eq!(
            press(|s| s.buttons = bit(BTN_START)),
            [PadAction::ToggleSide]
        );
        assert_eq!(press(|s| s.buttons = bit(BTN_SELECT)), [PadAction::Quit]);
        // The d-pad tilts the end effector the way it points; RB / LB open and close.
        let ee = |axis, sign| PadAction::EeStep { axis, sign };
        assert_eq!(press(|s| s.hat = [0, 1]), [ee(4, 1.0)], "down: +pitch");
        assert_eq!(press(|s| s.hat = [0, -1]), [ee(4, -1.0)]);
        assert_eq!(press(|s| s.hat = [1, 0]), [ee(3, 1.0)], "right: +roll");
        assert_eq!(press(|s| s.hat = [-1, 0]), [ee(3, -1.0)]);
        assert_eq!(
            press(|s| s.buttons = bit(BTN_TR)),
            [PadAction::Gripper { sign: 1.0 }]
        );
        assert_eq!(
            press(|s| s.buttons = bit(BTN_TL)),
            [PadAction::Gripper { sign: -1.0 }]
        );
        // LT and A in one frame: the layer of that frame counts.
        assert_eq!(
            mapped(&rest, &lt(|s| s.buttons = bit(BTN_SOUTH))),
            [mode(ModeId::SingleFootManipulation)]
        );
        // RT without LT, a held trigger, and BTN_TR2 as a trigger.
        assert_eq!(
            mapped(&rest, &frame(|s| s.triggers[RIGHT_TRIGGER] = 1.0)),
            []
        );
        let both = lt(|s| s.triggers[RIGHT_TRIGGER] = 1.0);
        assert_eq!(mapped(&both, &both), []);
        let mut pad = Gamepad::new(default_ranges(), DEFAULT_DEAD_ZONE);
        let before = pad.state();
        for e in [ev(EV_KEY, BTN_TL2, 1), ev(EV_KEY, BTN_TR2, 1), syn()] {
            pad.apply(e);
        }
        assert_eq!(
            mapped(&before, &pad.state()),
            [mode(ModeId::BimanualManipulation)]
        );
    }

    #[test]
    fn no_two_presses_share_an_input_in_a_layer() {
        for (i, (control, layer, action)) in PRESSES.iter().enumerate() {
            for (c2, l2, a2) in &PRESSES[i + 1..] {
                let overlap = layer.acts_in(*l2) || l2.acts_in(*layer);
                assert!(
                    !(control == c2 && overlap),
                    "{control:?} in {layer:?} and {l2:?}: {action:?} and {a2:?}"
                );
            }
        }
    }

    #[test]
    fn every_press_does_what_a_key_does() {
        for (control, _, action) in PRESSES {
            let a = action.action();
            assert!(
                a.is_some_and(|a| !a.keys().is_empty()),
                "{control:?}: {action:?} has no key"
            );
        }
        // Every mode can be asked for from the pad.
        for mode in ModeId::ALL {
            assert!(
                PRESSES.iter().any(|(_, _, a)| *a == PadAction::Mode(mode)),
                "{mode:?}"
            );
        }
    }

    #[test]
    fn stick_increments_stay_far_below_the_controllers_refusal() {
        // Full deflection of every stick: the norms of one message's increment against the
        // controller's manipulation.max_ee_step of 0.15 m and 0.6 rad.
        let e = stick_ee(&lt(|s| s.sticks = [1.0; 4]));
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(norm(&e[..3]) < 0.1 * 0.15, "{e:?}");
        assert!(norm(&e[3..]) < 0.1 * 0.6, "{e:?}");
        // At most the keys' step times a small factor.
        for (s, k) in STICK_EE_STEP.iter().zip(teleop::EE_STEP) {
            assert!(*s <= k, "{s} > {k}");
        }
    }

    #[test]
    fn the_help_lists_every_press_in_a_column() {
        let rows = pad_help();
        for (control, layer, action) in PRESSES {
            let listed = if layer == Layer::Both {
                Layer::Base
            } else {
                layer
            };
            let found = rows.iter().any(|r| {
                r.layer == listed
                    && r.input
                        .contains(control.label().trim_start_matches("d-pad "))
            });
            assert!(found, "{control:?} ({action:?}) not in the help");
        }
        for r in &rows {
            let chars = r.input.chars().count();
            assert!(chars <= PAD_INPUT_WIDTH, "{:?} is too wide", r.input);
        }
        let text = pad_help_text(2, 100);
        for needle in [
            "A / cross    stance (like 1)",
            "d-pad ↓/↑    end effector pitch ±5° (like </>)",
            "RB/LB        gripper open/close ±0.25 (like v/c)",
            "with LT / L2 held",
            "B / circle   passive, also with LT held (like 0)",
        ] {
            assert!(text.contains(needle), "{needle:?} not in\n{text}");
        }
        assert!(text.lines().all(|l| l.chars().count() <= 100), "{text}");
    }

    #[test]
    fn the_readme_shows_the_mapping_the_teleop_runs() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md");
        let readme = std::fs::read_to_string(path).unwrap();
        let table = pad_table_markdown();
        assert!(
            readme.contains(&table),
            "README.md's gamepad table differs from gamepad::PRESSES; the table should \
             read:\n\n{table}"
        );
    }

    #[test]
    fn ioctl_numbers_match_the_kernel_headers() {
        // From <linux/input.h> on x86_64: EVIOCGBIT(EV_KEY, 96), EVIOCGABS(ABS_X), EVIOCGNAME(128).
        assert_eq!(eviocgbit(EV_KEY, 96), 0x8060_4521);
        assert_eq!(eviocgabs(ABS_X), 0x8018_4540);
        assert_eq!(eviocgabs(ABS_HAT0Y), 0x8018_4551);
        assert_eq!(eviocgname(128), 0x8080_4506);
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("locoman-gamepad-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn discovery_says_why_nothing_was_found() {
        let dir = temp_dir("discovery");
        let missing = dir.join("no-input");
        let e = find_gamepads_in(&missing).unwrap_err();
        assert!(matches!(e, GamepadError::NoInputDir { .. }), "{e:?}");
        assert!(e.to_string().contains("no-input on this machine"), "{e}");

        // A plain file named like a device is not a gamepad; other names are not scanned.
        std::fs::write(dir.join("event0"), b"").unwrap();
        std::fs::write(dir.join("mouse0"), b"").unwrap();
        let e = find_gamepads_in(&dir).unwrap_err();
        assert!(
            matches!(e, GamepadError::NoGamepad { scanned: 1, .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("none of the 1 event devices"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn error_messages_are_one_line_and_name_the_fix() {
        let e = GamepadError::PermissionDenied {
            path: "/dev/input/event3".into(),
            more: 2,
        };
        let text = e.to_string();
        assert!(
            text.contains("/dev/input/event3 (and 2 more): permission denied"),
            "{text}"
        );
        assert!(text.contains("`input` group"), "{text}");
        for e in [
            e,
            GamepadError::NoInputDir {
                dir: "/dev/input".into(),
            },
            GamepadError::NotFound { path: "/x".into() },
        ] {
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }

    #[test]
    fn a_recorded_stream_opens_with_default_ranges() {
        let dir = temp_dir("open");
        let path = dir.join("recorded");
        std::fs::write(&path, bytes(&[ev(EV_ABS, ABS_X, 100), syn()])).unwrap();
        let dev = open(&path).unwrap();
        assert_eq!((dev.name.as_deref(), dev.ranges), (None, default_ranges()));
        let mut r = EventReader::new(&dev.file);
        let mut out = Vec::new();
        assert_eq!(r.read_events(&mut out).unwrap(), ReadStatus::Events(2));
        let e = open(&dir.join("absent")).unwrap_err();
        assert!(matches!(e, GamepadError::NotFound { .. }), "{e:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
