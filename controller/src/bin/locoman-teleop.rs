//! `locoman-teleop`: the operator's tool. It drives the controller through `user_command_t` on
//! LOCOMAN_USER, either from the keyboard (a raw terminal, 20 Hz, with the controller's
//! LOCOMAN_STATUS shown live), from a gamepad (evdev, `locoman_controller::gamepad`; the same
//! 20 Hz stream and screen) or by replaying a scenario file against the robot clock read from
//! LOCOMAN_STATE.
//!
//! The key → command logic is [`TeleopState`], pure and unit-tested here, and the gamepad's
//! actions go through the same state; the terminal, the signals, the device and LCM are the
//! thin shell around it in `main`.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use lcm::Lcm;
use locoman_controller::gamepad::{
    self, EventReader, GamepadDevice, PadAction, PadMode, PadState, ReadStatus,
};
use locoman_controller::scenario::Scenario;
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, robot_state_t, user_command_t};

const USAGE: &str = "\
usage: locoman-teleop [--lcm-url URL] [--max-velocity VX,VY,WZ]
       locoman-teleop [--lcm-url URL] [--max-velocity VX,VY,WZ] --gamepad [DEVICE]
       locoman-teleop [--lcm-url URL] --scenario FILE

Sends operator commands (user_command_t) to locoman-controller on LOCOMAN_USER.

Keyboard mode (default; stdin must be a terminal): publishes the current command at 20 Hz and
shows the controller's state from LOCOMAN_STATUS. Keys:
  0 passive   1 stance   2 locomotion      (0 and 1 also zero the velocity)
  w/s vx +/-0.05 m/s   a/d vy +/-0.05 m/s   q/e yaw rate +/-0.1 rad/s   space: zero velocity
  torso offset (used in stance):
  i/k x +/-0.01 m   j/l y +/-0.01 m   u/o z +/-0.01 m
  t/g roll +/-0.05 rad   r/f pitch +/-0.05 rad   y/h yaw +/-0.05 rad   z: zero offsets
  x, Esc or Ctrl-C: send zero velocity and quit
A mode key is sent once, in the next message; every other message asks for no mode change.
Values clip to the operator limits of DESIGN §6: velocity +/-0.2 m/s, +/-0.2 m/s, +/-0.3 rad/s
(see --max-velocity); torso offset +/-0.06, +/-0.06, +/-0.2 m, +/-0.3, +/-0.3, +/-0.4 rad.

Gamepad mode (--gamepad [DEVICE]): reads a gamepad from /dev/input/eventN (DEVICE, else the
first one found that has a South/A button; needs read access, usually membership of the `input`
group) and publishes at 20 Hz like keyboard mode. If stdin is a terminal, the screen is shown
and every key above works too; otherwise Ctrl-C (SIGINT/SIGTERM) stops it. Mapping:
  left stick   up/down: vx, left/right: vy (left = +)   right stick left/right: yaw rate (left = +)
               proportional, full deflection = the --max-velocity limit; 10% dead zone; a
               stick only sets the velocity when it moves
  A / cross    stance       Y / triangle  locomotion   B / circle  passive   (on the press;
               stance and passive also zero the velocity, like 1 and 0)
  d-pad        up/down torso x +/-0.01 m, left/right y +/-0.01 m (like i/k, j/l)
  RB / LB      torso z +/-0.01 m (like u/o)   X / square: zero offsets (like z)
  Back/Select  send zero velocity and quit (like x); so does unplugging the gamepad
DEVICE may also be a pipe or file of recorded input_event records (24 bytes each).

Scenario mode (--scenario FILE): no keyboard. Replays a timed list of commands (TOML, see
controller/scenarios/default.toml) against the robot clock read from LOCOMAN_STATE, publishing
each on LOCOMAN_USER when it is due and printing it, and repeating the last one (without its
mode request) every 50 ms of robot time in between, as the controller's operator.timeout
expects of a live operator; exits after the last step. This is for
realtime runs and the real robot: `locoman-controller --scenario FILE` replays in-process
instead, which is what lockstep runs should use, because only that is deterministic.

  --lcm-url URL            LCM URL (default: $LCM_DEFAULT_URL, else
                           udpm://239.255.76.67:7667?ttl=0)
  --max-velocity VX,VY,WZ  keyboard and gamepad velocity limits, m/s, m/s, rad/s (default 0.2,0.2,0.3);
                           the controller refuses requests beyond its own
                           [operator] max_velocity_request
  --gamepad [DEVICE]       read a gamepad (see above)
  --scenario FILE          replay FILE instead of reading the keyboard
  -h, --help               show this help";

/// Scenario mode repeats the last command at least this often (robot time, µs): the
/// teleop's 20 Hz, well inside the controller's default `operator.timeout` of 0.5 s.
const KEEPALIVE_US: i64 = 50_000;

/// Operator velocity limits of DESIGN §6 (real robot): vx, vy m/s, yaw rate rad/s.
const DEFAULT_MAX_VELOCITY: [f64; 3] = [0.2, 0.2, 0.3];
/// Operator torso offset limits of DESIGN §6: x, y, z m, roll, pitch, yaw rad (the
/// controller's default `[operator] max_torso_offset`).
const MAX_TORSO_OFFSET: [f64; 6] = [0.06, 0.06, 0.2, 0.3, 0.3, 0.4];
/// The keyboard's rate.
const PUBLISH_PERIOD: Duration = Duration::from_millis(50);

/// A mode the keyboard can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Passive,
    Stance,
    Locomotion,
}

impl Mode {
    fn code(self) -> i8 {
        match self {
            Mode::Passive => user_command_t::MODE_PASSIVE,
            Mode::Stance => user_command_t::MODE_STANCE,
            Mode::Locomotion => user_command_t::MODE_LOCOMOTION,
        }
    }
}

/// One key press, as read from the raw terminal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Key {
    Char(u8),
    Esc,
    CtrlC,
}

/// Splits raw terminal input into keys. Escape sequences (arrow and function keys) are dropped,
/// so that their leading ESC does not quit; a lone ESC is [`Key::Esc`]. Letters are taken
/// case-insensitively (caps lock must not change what a key does).
fn parse_keys(bytes: &[u8], out: &mut Vec<Key>) {
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            0x03 => out.push(Key::CtrlC),
            0x1b => match bytes.get(i + 1) {
                Some(b'[') | Some(b'O') => {
                    // CSI / SS3: parameters, then one final byte in 0x40..=0x7e.
                    i += 2;
                    while i < bytes.len() && !(0x40..=0x7e).contains(&bytes[i]) {
                        i += 1;
                    }
                }
                _ => out.push(Key::Esc),
            },
            b => out.push(Key::Char(b.to_ascii_lowercase())),
        }
        i += 1;
    }
}

/// What a key did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Effect {
    /// Not a key of ours.
    Ignored,
    /// Velocity or offsets changed (possibly to the same clipped value).
    Changed,
    /// A mode was requested; it goes out in the next message only.
    Mode(Mode),
    /// Quit: the velocity is already zero, send one more message and stop.
    Quit,
}

/// The keyboard's command state: what the next message will say.
#[derive(Debug, Clone)]
struct TeleopState {
    max_velocity: [f64; 3],
    max_offset: [f64; 6],
    velocity: [f64; 3],
    torso_offset: [f64; 6],
    pending_mode: Option<Mode>,
    seq: i64,
}

/// Steps of the velocity keys: vx, vy m/s, yaw rate rad/s.
const VELOCITY_STEP: [f64; 3] = [0.05, 0.05, 0.1];
/// Steps of the offset keys: x, y, z m, roll, pitch, yaw rad.
const OFFSET_STEP: [f64; 6] = [0.01, 0.01, 0.01, 0.05, 0.05, 0.05];

/// `value + delta` clipped to ±`limit`. Rounded to 1e-9 so that repeated steps land on the
/// decimal values shown (0.15, not 0.15000000000000002); the clip comes last, so the result
/// never exceeds the limit, which the controller enforces by refusing the whole message.
fn step_clipped(value: f64, delta: f64, limit: f64) -> f64 {
    (((value + delta) * 1e9).round() / 1e9).clamp(-limit, limit)
}

impl TeleopState {
    fn new(max_velocity: [f64; 3]) -> TeleopState {
        TeleopState {
            max_velocity,
            max_offset: MAX_TORSO_OFFSET,
            velocity: [0.0; 3],
            torso_offset: [0.0; 6],
            pending_mode: None,
            seq: 0,
        }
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

    fn request(&mut self, mode: Mode) -> Effect {
        // Passive and stance stand still; a velocity left over from walking would otherwise
        // start the robot moving at the next `2`.
        if mode != Mode::Locomotion {
            self.velocity = [0.0; 3];
        }
        self.pending_mode = Some(mode);
        Effect::Mode(mode)
    }

    /// Applies one key.
    fn apply(&mut self, key: Key) -> Effect {
        let c = match key {
            Key::Esc | Key::CtrlC => b'x',
            Key::Char(c) => c,
        };
        match c {
            b'0' => self.request(Mode::Passive),
            b'1' => self.request(Mode::Stance),
            b'2' => self.request(Mode::Locomotion),
            b'w' => self.nudge_velocity(0, 1.0),
            b's' => self.nudge_velocity(0, -1.0),
            b'a' => self.nudge_velocity(1, 1.0),
            b'd' => self.nudge_velocity(1, -1.0),
            b'q' => self.nudge_velocity(2, 1.0),
            b'e' => self.nudge_velocity(2, -1.0),
            b' ' => {
                self.velocity = [0.0; 3];
                Effect::Changed
            }
            b'i' => self.nudge_offset(0, 1.0),
            b'k' => self.nudge_offset(0, -1.0),
            b'j' => self.nudge_offset(1, 1.0),
            b'l' => self.nudge_offset(1, -1.0),
            b'u' => self.nudge_offset(2, 1.0),
            b'o' => self.nudge_offset(2, -1.0),
            b't' => self.nudge_offset(3, 1.0),
            b'g' => self.nudge_offset(3, -1.0),
            b'r' => self.nudge_offset(4, 1.0),
            b'f' => self.nudge_offset(4, -1.0),
            b'y' => self.nudge_offset(5, 1.0),
            b'h' => self.nudge_offset(5, -1.0),
            b'z' => {
                self.torso_offset = [0.0; 6];
                Effect::Changed
            }
            b'x' => {
                self.velocity = [0.0; 3];
                Effect::Quit
            }
            _ => Effect::Ignored,
        }
    }

    /// Applies one gamepad action, through the same steps and clips as the keys.
    fn apply_pad(&mut self, action: PadAction) -> Effect {
        match action {
            PadAction::Velocity(v) => {
                for (axis, v) in v.into_iter().enumerate() {
                    self.velocity[axis] = step_clipped(0.0, v, self.max_velocity[axis]);
                }
                Effect::Changed
            }
            PadAction::Mode(mode) => self.request(match mode {
                PadMode::Passive => Mode::Passive,
                PadMode::Stance => Mode::Stance,
                PadMode::Locomotion => Mode::Locomotion,
            }),
            PadAction::TorsoStep { axis, sign } => self.nudge_offset(axis, sign),
            PadAction::ZeroTorso => self.apply(Key::Char(b'z')),
            PadAction::Quit => self.apply(Key::Char(b'x')),
        }
    }

    /// Zero velocity, for leaving on a signal.
    fn stop(&mut self) {
        self.velocity = [0.0; 3];
    }

    /// The next message: seq +1, the pending mode request (then cleared) or MODE_NONE, the
    /// current velocity and offsets. `utime` is the sender's clock, µs.
    fn next_message(&mut self, utime: i64) -> user_command_t {
        self.seq += 1;
        user_command_t {
            utime,
            seq: self.seq,
            mode_request: self
                .pending_mode
                .take()
                .map_or(user_command_t::MODE_NONE, Mode::code),
            side: user_command_t::SIDE_RIGHT,
            velocity: self.velocity,
            torso_offset: self.torso_offset,
            ..Default::default()
        }
    }
}

// ------------------------------------------------------------------------------------------
// Arguments

/// Which gamepad `--gamepad` asked for.
#[derive(Debug, Clone, PartialEq)]
enum PadChoice {
    /// The first one in /dev/input.
    Find,
    Device(PathBuf),
}

#[derive(Debug, Clone, PartialEq)]
struct Args {
    url: Option<String>,
    max_velocity: [f64; 3],
    scenario: Option<PathBuf>,
    gamepad: Option<PadChoice>,
}

#[derive(Debug, Clone, PartialEq)]
enum Invocation {
    Help,
    Run(Args),
}

fn parse_max_velocity(text: &str) -> Result<[f64; 3]> {
    let bad = || {
        format!(
            "--max-velocity expects VX,VY,WZ: three positive numbers (m/s, m/s, rad/s), got \
             {text:?}"
        )
    };
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!(bad());
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p.parse().with_context(bad)?;
        if !(v.is_finite() && v > 0.0) {
            bail!(bad());
        }
        *o = v;
    }
    Ok(out)
}

fn parse_args(args: impl IntoIterator<Item = String>) -> Result<Invocation> {
    let mut out = Args {
        url: None,
        max_velocity: DEFAULT_MAX_VELOCITY,
        scenario: None,
        gamepad: None,
    };
    let mut max_velocity_given = false;
    let mut it = args.into_iter().peekable();
    while let Some(a) = it.next() {
        match a.as_str() {
            "-h" | "--help" => return Ok(Invocation::Help),
            "--lcm-url" => out.url = Some(it.next().context("--lcm-url needs a URL")?),
            "--scenario" => {
                out.scenario = Some(it.next().context("--scenario needs a file")?.into())
            }
            "--gamepad" => {
                // The device is optional: a following option is not one.
                out.gamepad = Some(match it.next_if(|next| !next.starts_with('-')) {
                    Some(device) => PadChoice::Device(device.into()),
                    None => PadChoice::Find,
                });
            }
            "--max-velocity" => {
                let v = it.next().context("--max-velocity needs VX,VY,WZ")?;
                out.max_velocity = parse_max_velocity(&v)?;
                max_velocity_given = true;
            }
            other => bail!(
                "unknown argument {other:?}\nusage: locoman-teleop [--lcm-url URL] \
                 [--max-velocity VX,VY,WZ] [--gamepad [DEVICE]] [--scenario FILE]  (--help \
                 for more)"
            ),
        }
    }
    if out.gamepad.is_some() && out.scenario.is_some() {
        bail!("--gamepad and --scenario exclude each other: a scenario replays without input");
    }
    if max_velocity_given && out.scenario.is_some() {
        bail!(
            "--max-velocity is for keyboard mode and --gamepad; a scenario's values are sent as \
             written (the controller refuses requests beyond its limits)"
        );
    }
    Ok(Invocation::Run(out))
}

// ------------------------------------------------------------------------------------------
// Names and the screen

fn mode_name(code: i8) -> &'static str {
    match code {
        user_command_t::MODE_NONE => "none",
        user_command_t::MODE_PASSIVE => "passive",
        user_command_t::MODE_STANCE => "stance",
        user_command_t::MODE_LOCOMOTION => "locomotion",
        user_command_t::MODE_SINGLE_FOOT_MANIPULATION => "single_foot_manipulation",
        user_command_t::MODE_SINGLE_GRIPPER_MANIPULATION => "single_gripper_manipulation",
        user_command_t::MODE_BIMANUAL_MANIPULATION => "bimanual_manipulation",
        user_command_t::MODE_LOCO_MANIPULATION => "loco_manipulation",
        _ => "unknown",
    }
}

fn fsm_name(code: i8) -> &'static str {
    use controller_status_t as s;
    match code {
        s::FSM_PASSIVE => "PASSIVE",
        s::FSM_STAND_UP => "STAND_UP",
        s::FSM_STANCE => "STANCE",
        s::FSM_LOCOMOTION => "LOCOMOTION",
        s::FSM_SINGLE_FOOT_MANIPULATION => "SINGLE_FOOT_MANIPULATION",
        s::FSM_SINGLE_GRIPPER_MANIPULATION => "SINGLE_GRIPPER_MANIPULATION",
        s::FSM_BIMANUAL_MANIPULATION => "BIMANUAL_MANIPULATION",
        s::FSM_LOCO_MANIPULATION => "LOCO_MANIPULATION",
        s::FSM_DAMPING => "DAMPING",
        _ => "UNKNOWN",
    }
}

fn qp_name(code: i8) -> &'static str {
    use controller_status_t as s;
    match code {
        s::QP_SOLVED => "SOLVED",
        s::QP_NOT_RUN => "NOT_RUN",
        s::QP_MAX_ITERATIONS => "MAX_ITERATIONS",
        s::QP_INFEASIBLE => "INFEASIBLE",
        s::QP_NUMERICAL_ERROR => "NUMERICAL_ERROR",
        s::QP_FALLBACK => "FALLBACK",
        _ => "UNKNOWN",
    }
}

/// `last_error` comes off the wire: keep it on one line and of bounded length, so it cannot
/// move the cursor or scroll the screen.
fn one_line(text: &str, max_chars: usize) -> String {
    let mut out: String = text
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .take(max_chars)
        .collect();
    if text.chars().count() > max_chars {
        out.push('…');
    }
    out
}

/// Where the commands come from, for the screen's header and help.
#[derive(Debug, Clone, Copy)]
enum Source<'a> {
    Keyboard,
    /// A gamepad (its device name, or its path for a recorded stream); keys work too.
    Gamepad(&'a str),
}

const KEYBOARD_HELP: &str = "\
  0 passive   1 stance   2 locomotion      (0 and 1 also zero the velocity)
  w/s vx ±0.05   a/d vy ±0.05   q/e yaw rate ±0.1   space zero velocity
  torso (stance)  i/k x ±0.01  j/l y ±0.01  u/o z ±0.01 m
                  t/g roll ±0.05  r/f pitch ±0.05  y/h yaw ±0.05 rad   z zero
  x, Esc or Ctrl-C  zero velocity and quit
";

const GAMEPAD_HELP: &str = "\
  A stance   Y locomotion   B passive   (stance and passive also zero the velocity)
  left stick vx, vy   right stick yaw rate   (full deflection = the limits)
  torso (stance)  d-pad x/y ±0.01 m   RB/LB z ±0.01 m   X zero
  Back/Select, x, Esc or Ctrl-C  zero velocity and quit   (the keyboard's keys work too)
";

/// The whole screen, one `String` per refresh. `status` is the last LOCOMAN_STATUS and its
/// age; `last` the last message sent.
fn render(
    url: &str,
    source: Source,
    state: &TeleopState,
    status: Option<(&controller_status_t, Duration)>,
    last: Option<&user_command_t>,
    last_mode: Option<(i8, i64)>,
) -> String {
    let mut s = String::with_capacity(2048);
    let v = &state.velocity;
    let o = &state.torso_offset;
    let mv = &state.max_velocity;
    match source {
        Source::Keyboard => {
            let _ = writeln!(s, "locoman-teleop  keyboard  LCM {url}");
            s.push('\n');
            s.push_str(KEYBOARD_HELP);
        }
        Source::Gamepad(name) => {
            let _ = writeln!(
                s,
                "locoman-teleop  gamepad {}  LCM {url}",
                one_line(name, 60)
            );
            s.push('\n');
            s.push_str(GAMEPAD_HELP);
        }
    }
    s.push('\n');
    match status {
        None => s.push_str("controller  no LOCOMAN_STATUS yet\n\n"),
        Some((st, age)) => {
            let _ = write!(s, "controller  {}", fsm_name(st.fsm_state));
            if st.target_state != st.fsm_state || st.transition_progress < 1.0 {
                let _ = write!(
                    s,
                    " → {} {:3.0}%",
                    fsm_name(st.target_state),
                    100.0 * st.transition_progress.clamp(0.0, 1.0)
                );
            }
            let _ = write!(
                s,
                "   QP {} ({} it)   tick {} µs",
                qp_name(st.qp_status),
                st.qp_iterations,
                st.tick_time_us
            );
            if age > Duration::from_millis(500) {
                let _ = write!(s, "   STALE: {:.1} s old", age.as_secs_f64());
            }
            s.push('\n');
            let err = if st.last_error.is_empty() {
                "-".to_owned()
            } else {
                one_line(&st.last_error, 110)
            };
            let _ = writeln!(s, "last_error  {err}");
        }
    }
    s.push('\n');
    match last {
        None => s.push_str("sending     (nothing sent yet)\n"),
        Some(m) => {
            let _ = write!(
                s,
                "sending     seq {}  at 20 Hz on {}",
                m.seq,
                channels::USER
            );
            if let Some((mode, seq)) = last_mode {
                let _ = write!(s, "   last mode request: {} (seq {seq})", mode_name(mode));
            }
            s.push('\n');
        }
    }
    let _ = writeln!(
        s,
        "  velocity  vx {:+.2} m/s  vy {:+.2} m/s  yaw rate {:+.2} rad/s   (limits ±{}, ±{}, ±{})",
        v[0], v[1], v[2], mv[0], mv[1], mv[2]
    );
    let _ = writeln!(
        s,
        "  torso     x {:+.2}  y {:+.2}  z {:+.2} m   roll {:+.2}  pitch {:+.2}  yaw {:+.2} rad",
        o[0], o[1], o[2], o[3], o[4], o[5]
    );
    s
}

// ------------------------------------------------------------------------------------------
// Terminal and signals. Everything a signal handler touches is a static read with atomics
// and restored with async-signal-safe calls (tcsetattr, write), so a second Ctrl-C or a
// SIGTERM while the main loop is stuck still leaves the terminal as it was.

/// The terminal settings before raw mode; set once, before raw mode starts.
static SAVED_TERMIOS: OnceLock<libc::termios> = OnceLock::new();
/// Whether the terminal is raw now (restore exactly once).
static RAW_ACTIVE: AtomicBool = AtomicBool::new(false);
/// The first stop signal received, 0 if none.
static STOP_SIGNAL: AtomicI32 = AtomicI32::new(0);

/// Alternate screen, cursor hidden, cleared.
const ENTER_SCREEN: &[u8] = b"\x1b[?1049h\x1b[?25l\x1b[2J\x1b[H";
/// Cursor shown, back to the normal screen.
const LEAVE_SCREEN: &[u8] = b"\x1b[?25h\x1b[?1049l";

/// Restores the terminal if it is raw. Async-signal-safe.
fn restore_terminal() {
    if !RAW_ACTIVE.swap(false, Ordering::SeqCst) {
        return;
    }
    if let Some(saved) = SAVED_TERMIOS.get() {
        // SAFETY: `saved` is a termios filled by tcgetattr on this fd; write gets a valid
        // buffer and length. Both are async-signal-safe.
        unsafe {
            libc::tcsetattr(libc::STDIN_FILENO, libc::TCSAFLUSH, saved);
            libc::write(
                libc::STDOUT_FILENO,
                LEAVE_SCREEN.as_ptr().cast(),
                LEAVE_SCREEN.len(),
            );
        }
    }
}

extern "C" fn on_stop_signal(sig: libc::c_int) {
    if STOP_SIGNAL
        .compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst)
        .is_err()
    {
        // A second signal: the main loop has not got round to the first. Leave now.
        restore_terminal();
        // SAFETY: _exit is async-signal-safe.
        unsafe { libc::_exit(128 + sig) };
    }
}

/// SIGINT, SIGTERM, SIGHUP and SIGQUIT set [`STOP_SIGNAL`]; the loops stop cleanly on it. No
/// SA_RESTART, so a blocking poll returns at once.
fn install_signal_handlers() -> Result<()> {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGQUIT] {
        // SAFETY: a zeroed sigaction is valid; the handler only touches atomics and calls
        // async-signal-safe functions.
        let rc = unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_stop_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut())
        };
        if rc != 0 {
            bail!(
                "cannot install a handler for signal {sig}: {}",
                std::io::Error::last_os_error()
            );
        }
    }
    Ok(())
}

/// The raw terminal; dropping it (also while unwinding from a panic) restores it.
#[derive(Debug)]
struct RawTerminal;

fn require_terminal() -> Result<()> {
    // SAFETY: isatty has no preconditions.
    if unsafe { libc::isatty(libc::STDIN_FILENO) } != 1 {
        bail!(
            "stdin is not a terminal: keyboard mode needs one (use --scenario FILE to replay a \
             script without a keyboard)"
        );
    }
    Ok(())
}

impl RawTerminal {
    fn enter() -> Result<RawTerminal> {
        require_terminal()?;
        // SAFETY: tcgetattr fills the zeroed termios.
        let mut saved: libc::termios = unsafe { std::mem::zeroed() };
        if unsafe { libc::tcgetattr(libc::STDIN_FILENO, &mut saved) } != 0 {
            bail!(
                "cannot read the terminal settings: {}",
                std::io::Error::last_os_error()
            );
        }
        if SAVED_TERMIOS.set(saved).is_err() {
            bail!("raw terminal mode entered twice");
        }
        let mut raw = saved;
        // No line editing, no echo, and Ctrl-C / Ctrl-Z / Ctrl-\ arrive as bytes (ISIG off), so
        // a quit always sends zero velocity and the process is never stopped with the
        // terminal raw. Output processing stays on, so `\n` still starts a line.
        raw.c_lflag &= !(libc::ICANON | libc::ECHO | libc::ISIG | libc::IEXTEN);
        raw.c_iflag &= !(libc::IXON | libc::ICRNL | libc::BRKINT | libc::INPCK | libc::ISTRIP);
        // Reads return at once with what is there (the loop polls first).
        raw.c_cc[libc::VMIN] = 0;
        raw.c_cc[libc::VTIME] = 0;
        RAW_ACTIVE.store(true, Ordering::SeqCst);
        // SAFETY: `raw` is a valid termios derived from the current one.
        if unsafe { libc::tcsetattr(libc::STDIN_FILENO, libc::TCSAFLUSH, &raw) } != 0 {
            RAW_ACTIVE.store(false, Ordering::SeqCst);
            bail!(
                "cannot put the terminal into raw mode: {}",
                std::io::Error::last_os_error()
            );
        }
        let mut out = std::io::stdout().lock();
        let _ = out.write_all(ENTER_SCREEN);
        let _ = out.flush();
        Ok(RawTerminal)
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        let _ = std::io::stdout().flush();
        restore_terminal();
    }
}

/// Waits at most `timeout` (rounded up to whole ms) for one of `fds`; `false` on timeout or
/// when a signal interrupted the wait.
fn poll(fds: &mut [libc::pollfd], timeout: Duration) -> Result<bool> {
    let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as libc::c_int;
    // SAFETY: `fds` is a valid, writable array of `fds.len()` pollfds.
    let n = unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, ms) };
    if n < 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() == std::io::ErrorKind::Interrupted {
            return Ok(false);
        }
        return Err(e).context("poll");
    }
    Ok(n > 0)
}

fn wall_utime() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}

// ------------------------------------------------------------------------------------------
// Keyboard mode

/// The gamepad side of the interactive loop: the device, its events and the last frame.
struct PadInput {
    label: String,
    reader: EventReader<std::fs::File>,
    pad: gamepad::Gamepad,
    prev: PadState,
    events: Vec<gamepad::InputEvent>,
    actions: Vec<PadAction>,
}

/// What reading the gamepad came to.
enum PadRead {
    /// Everything available was read and applied.
    Drained { changed: bool, quit: bool },
    /// The stream ended or the device went away.
    Gone,
}

impl PadInput {
    fn new(device: GamepadDevice) -> PadInput {
        let label = match &device.name {
            Some(name) => format!("{name} ({})", device.path.display()),
            None => device.path.display().to_string(),
        };
        let pad = device.gamepad(gamepad::DEFAULT_DEAD_ZONE);
        PadInput {
            label,
            prev: pad.state(),
            pad,
            reader: EventReader::new(device.file),
            events: Vec::with_capacity(64),
            actions: Vec::with_capacity(16),
        }
    }

    fn fd(&self) -> libc::c_int {
        use std::os::fd::AsRawFd as _;
        self.reader.get_ref().as_raw_fd()
    }

    /// Reads until the device has nothing more and applies every complete frame to `state`.
    fn read_into(&mut self, state: &mut TeleopState) -> Result<PadRead> {
        let mut changed = false;
        let mut quit = false;
        loop {
            self.events.clear();
            match self.reader.read_events(&mut self.events) {
                Ok(ReadStatus::Events(_)) => {}
                Ok(ReadStatus::WouldBlock) => return Ok(PadRead::Drained { changed, quit }),
                Ok(ReadStatus::Eof) => return Ok(PadRead::Gone),
                // An unplugged device.
                Err(e) if e.raw_os_error() == Some(libc::ENODEV) => return Ok(PadRead::Gone),
                Err(e) => return Err(e).with_context(|| format!("reading {}", self.label)),
            }
            for &ev in &self.events {
                if !self.pad.apply(ev) {
                    continue;
                }
                let now = self.pad.state();
                self.actions.clear();
                gamepad::map(&self.prev, &now, state.max_velocity, &mut self.actions);
                self.prev = now;
                for &a in &self.actions {
                    match state.apply_pad(a) {
                        Effect::Quit => quit = true,
                        Effect::Ignored => {}
                        Effect::Changed | Effect::Mode(_) => changed = true,
                    }
                }
            }
        }
    }
}

/// Opens the gamepad `--gamepad` asked for; every failure is one line.
fn open_gamepad(choice: &PadChoice) -> Result<GamepadDevice> {
    let path = match choice {
        PadChoice::Device(path) => path.clone(),
        PadChoice::Find => {
            let found = gamepad::find_gamepads()?;
            found[0].clone()
        }
    };
    Ok(gamepad::open(&path)?)
}

fn stdin_is_terminal() -> bool {
    // SAFETY: isatty has no preconditions.
    unsafe { libc::isatty(libc::STDIN_FILENO) == 1 }
}

/// Keyboard mode, or gamepad mode when `pad` is given. With a gamepad, a terminal on stdin is
/// optional: with one, the screen is drawn and the keys work as in keyboard mode; without one,
/// the tool prints a line when it starts, one per mode request and one when it stops.
fn run_interactive(args: &Args, mut pad: Option<PadInput>) -> Result<()> {
    let keyboard = pad.is_none() || stdin_is_terminal();
    if keyboard {
        require_terminal()?;
    }
    let lcm = Lcm::new(args.url.as_deref()).context("cannot open LCM")?;
    let (_status_sub, statuses) =
        lcm.subscribe_channel::<controller_status_t>(channels::STATUS, 64)?;
    let url = lcm.url().to_owned();

    if keyboard {
        let default_hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            restore_terminal();
            default_hook(info);
        }));
    }
    install_signal_handlers()?;
    let terminal = if keyboard {
        Some(RawTerminal::enter()?)
    } else {
        None
    };
    let pad_label = pad.as_ref().map(|p| p.label.clone());
    let source = match &pad_label {
        Some(label) => Source::Gamepad(label),
        None => Source::Keyboard,
    };
    if terminal.is_none() {
        if let Source::Gamepad(label) = source {
            println!(
                "locoman-teleop: gamepad {label}; publishing on {} at 20 Hz on {url}; Ctrl-C \
                 to stop",
                channels::USER
            );
        }
    }

    let mut state = TeleopState::new(args.max_velocity);
    let mut status: Option<(controller_status_t, Instant)> = None;
    let mut last_sent: Option<user_command_t> = None;
    let mut last_mode: Option<(i8, i64)> = None;
    let mut keys = Vec::with_capacity(64);
    let mut buf = [0u8; 64];
    let mut next_publish = Instant::now();
    let mut redraw = true;
    let mut why_stopped = "quit";
    let mut out = std::io::stdout();
    let pad_fd = pad.as_ref().map_or(-1, PadInput::fd);

    loop {
        let sig = STOP_SIGNAL.load(Ordering::SeqCst);
        if sig != 0 {
            why_stopped = "signal";
            state.stop();
            break;
        }
        let now = Instant::now();
        if now >= next_publish {
            let msg = state.next_message(wall_utime());
            lcm.publish_message(channels::USER, &msg)?;
            if msg.mode_request != user_command_t::MODE_NONE {
                last_mode = Some((msg.mode_request, msg.seq));
                if terminal.is_none() {
                    let _ = writeln!(
                        out,
                        "seq {}: mode request {}",
                        msg.seq,
                        mode_name(msg.mode_request)
                    );
                }
            }
            last_sent = Some(msg);
            next_publish += PUBLISH_PERIOD;
            if next_publish < now {
                next_publish = now + PUBLISH_PERIOD;
            }
            redraw = true;
        }
        if redraw && terminal.is_some() {
            let age = |t: &Instant| t.elapsed();
            let screen = render(
                &url,
                source,
                &state,
                status.as_ref().map(|(s, t)| (s, age(t))),
                last_sent.as_ref(),
                last_mode,
            );
            let mut frame = String::with_capacity(screen.len() + 256);
            frame.push_str("\x1b[H");
            for line in screen.lines() {
                frame.push_str(line);
                frame.push_str("\x1b[K\n");
            }
            frame.push_str("\x1b[J");
            let _ = out.write_all(frame.as_bytes());
            let _ = out.flush();
        }
        redraw = false;

        let wait = next_publish.saturating_duration_since(Instant::now());
        // A negative fd is skipped by poll: no keyboard, or no gamepad.
        let mut fds = [
            libc::pollfd {
                fd: if keyboard { libc::STDIN_FILENO } else { -1 },
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: lcm.fileno(),
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: pad_fd,
                events: libc::POLLIN,
                revents: 0,
            },
        ];
        if !poll(&mut fds, wait)? {
            continue;
        }
        if fds[1].revents & libc::POLLIN != 0 {
            while lcm.handle_timeout(Duration::ZERO)? {}
            // Statuses come at the controller's rate; the screen shows them at 20 Hz.
            while let Ok(s) = statuses.try_recv() {
                status = Some((s, Instant::now()));
            }
        }
        if let Some(p) = pad.as_mut() {
            if fds[2].revents & libc::POLLNVAL != 0 {
                bail!("{}: not readable (poll reports POLLNVAL)", p.label);
            }
            // POLLHUP and POLLERR too: the read then says whether the device is gone.
            if fds[2].revents != 0 {
                match p.read_into(&mut state)? {
                    PadRead::Gone => {
                        why_stopped = "gamepad disconnected";
                        state.stop();
                        break;
                    }
                    PadRead::Drained { changed, quit } => {
                        redraw |= changed;
                        if quit {
                            break;
                        }
                    }
                }
            }
        }
        if fds[0].revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
            why_stopped = "terminal closed";
            state.stop();
            break;
        }
        if fds[0].revents & libc::POLLIN != 0 {
            // SAFETY: `buf` is writable for its length.
            let got = unsafe { libc::read(libc::STDIN_FILENO, buf.as_mut_ptr().cast(), buf.len()) };
            if got == 0 {
                why_stopped = "terminal closed";
                state.stop();
                break;
            }
            if got > 0 {
                keys.clear();
                parse_keys(&buf[..got as usize], &mut keys);
                let mut quit = false;
                for &k in &keys {
                    match state.apply(k) {
                        Effect::Quit => quit = true,
                        Effect::Ignored => {}
                        Effect::Changed | Effect::Mode(_) => redraw = true,
                    }
                }
                if quit {
                    break;
                }
            }
        }
    }

    let last = state.next_message(wall_utime());
    let sent = lcm.publish_message(channels::USER, &last);
    drop(terminal);
    sent?;
    println!(
        "locoman-teleop: {why_stopped}; sent zero velocity (seq {}) on {}",
        last.seq,
        channels::USER
    );
    Ok(())
}

// ------------------------------------------------------------------------------------------
// Scenario mode

fn describe(cmd: &user_command_t, t: f64) -> String {
    let v = &cmd.velocity;
    let o = &cmd.torso_offset;
    format!(
        "t = {t:8.3} s  seq {:3}  mode {:<10}  velocity [{:+.3}, {:+.3}, {:+.3}]  torso_offset \
         [{:+.3}, {:+.3}, {:+.3}, {:+.3}, {:+.3}, {:+.3}]",
        cmd.seq,
        mode_name(cmd.mode_request),
        v[0],
        v[1],
        v[2],
        o[0],
        o[1],
        o[2],
        o[3],
        o[4],
        o[5]
    )
}

fn run_scenario(args: &Args, path: &std::path::Path) -> Result<()> {
    let mut scenario = Scenario::load(path)?;
    let lcm = Lcm::new(args.url.as_deref()).context("cannot open LCM")?;
    let (state_sub, states) = lcm.subscribe_channel::<robot_state_t>(channels::STATE, 1024)?;
    // A dropped state at a step's time would send that step one state late.
    lcm.set_queue_capacity(&state_sub, 1024)?;
    install_signal_handlers()?;
    println!(
        "scenario {:?}: {} steps over {:.3} s; waiting for {} on {}",
        scenario.title,
        scenario.steps.len(),
        scenario.duration(),
        channels::STATE,
        lcm.url()
    );

    let started = Instant::now();
    let mut warned = false;
    let mut t0: Option<i64> = None;
    let mut last_utime = 0;
    let mut sent = 0usize;
    let mut last_sent: Option<user_command_t> = None;
    // Every message gets the next seq; between steps the last one is repeated (without its
    // mode request) every KEEPALIVE_US of robot time, so the controller's operator.timeout
    // knows the operator is there.
    let mut seq = 0i64;
    let mut keepalives = 0usize;
    let mut stdout = std::io::stdout();
    while !scenario.finished() {
        let sig = STOP_SIGNAL.load(Ordering::SeqCst);
        if sig != 0 {
            let steps = scenario.steps.len();
            let Some(mut stop) = last_sent.take() else {
                bail!("interrupted by signal {sig} before the first of {steps} steps");
            };
            // Stop walking; keep the torso where the scenario last put it.
            stop.utime = last_utime;
            seq += 1;
            stop.seq = seq;
            stop.mode_request = user_command_t::MODE_NONE;
            stop.velocity = [0.0; 3];
            lcm.publish_message(channels::USER, &stop)?;
            bail!(
                "interrupted by signal {sig} after {sent} of {steps} steps; sent zero velocity \
                 (seq {})",
                stop.seq
            );
        }
        // Wait with poll rather than in lcm_handle_timeout: a stop signal interrupts the wait,
        // and LCM reports that as a failure.
        let mut fds = [libc::pollfd {
            fd: lcm.fileno(),
            events: libc::POLLIN,
            revents: 0,
        }];
        if poll(&mut fds, Duration::from_millis(100))? {
            while lcm.handle_timeout(Duration::ZERO)? {}
        }
        while let Ok(state) = states.try_recv() {
            let start = *t0.get_or_insert(state.utime);
            last_utime = state.utime;
            while let Some(mut cmd) = scenario.due(state.utime) {
                seq += 1;
                cmd.seq = seq;
                lcm.publish_message(channels::USER, &cmd)?;
                sent += 1;
                let t = (cmd.utime - start) as f64 * 1e-6;
                let _ = writeln!(stdout, "{}", describe(&cmd, t));
                let _ = stdout.flush();
                last_sent = Some(cmd);
            }
            if scenario.finished() {
                break;
            }
            if let Some(last) = &mut last_sent {
                if state.utime - last.utime >= KEEPALIVE_US {
                    seq += 1;
                    last.seq = seq;
                    last.utime = state.utime;
                    last.mode_request = user_command_t::MODE_NONE;
                    lcm.publish_message(channels::USER, &*last)?;
                    keepalives += 1;
                }
            }
        }
        if t0.is_none() && !warned && started.elapsed() > Duration::from_secs(5) {
            eprintln!(
                "locoman-teleop: no {} after 5 s on {}; is the robot side (sim-bridge or the \
                 robot) running?",
                channels::STATE,
                lcm.url()
            );
            warned = true;
        }
    }
    println!("scenario done: {sent} commands sent ({keepalives} repeated between them)");
    Ok(())
}

/// Errors go out as one line, `locoman-teleop: reason: cause`, whatever RUST_BACKTRACE says
/// (anyhow's default report adds a stack trace), and exit with status 1.
fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("locoman-teleop: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<()> {
    let args = match parse_args(std::env::args().skip(1))? {
        Invocation::Help => {
            println!("{USAGE}");
            return Ok(());
        }
        Invocation::Run(args) => args,
    };
    if let Some(path) = &args.scenario {
        return run_scenario(&args, path);
    }
    // The device is opened before LCM, so a missing gamepad is the one line that comes out.
    let pad = args
        .gamepad
        .as_ref()
        .map(open_gamepad)
        .transpose()?
        .map(PadInput::new);
    run_interactive(&args, pad)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn press(state: &mut TeleopState, keys: &str) {
        for b in keys.bytes() {
            state.apply(Key::Char(b));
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
        for b in "wasdqeikjluotgrfyh".bytes().cycle().take(5000) {
            s.apply(Key::Char(b));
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
        assert_eq!(s.apply(Key::Char(b'2')), Effect::Mode(Mode::Locomotion));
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
        for key in [Key::Char(b'x'), Key::Esc, Key::CtrlC] {
            let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
            press(&mut s, "wwaq");
            assert_eq!(s.apply(key), Effect::Quit);
            assert_eq!(s.next_message(0).velocity, [0.0; 3]);
        }
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        assert_eq!(s.apply(Key::Char(b'?')), Effect::Ignored);
    }

    #[test]
    fn raw_input_splits_into_keys_and_drops_escape_sequences() {
        let mut keys = Vec::new();
        // w, up arrow (CSI A), F5 (CSI 15~), SS3 P (F1), W, Ctrl-C, lone Esc.
        parse_keys(b"w\x1b[A\x1b[15~\x1bOPW\x03\x1b", &mut keys);
        assert_eq!(
            keys,
            [Key::Char(b'w'), Key::Char(b'w'), Key::CtrlC, Key::Esc]
        );
        keys.clear();
        parse_keys(b"\x1bx", &mut keys);
        assert_eq!(keys, [Key::Esc, Key::Char(b'x')]);
    }

    fn args(list: &[&str]) -> Result<Invocation> {
        parse_args(list.iter().map(|s| s.to_string()))
    }

    #[test]
    fn arguments_parse_and_bad_ones_say_what_is_wrong() {
        assert_eq!(args(&["--help"]).unwrap(), Invocation::Help);
        let Invocation::Run(a) =
            args(&["--lcm-url", "memq://", "--max-velocity", "0.1, 0.15,0.25"]).unwrap()
        else {
            panic!("not a run");
        };
        assert_eq!(a.url.as_deref(), Some("memq://"));
        assert_eq!(a.max_velocity, [0.1, 0.15, 0.25]);
        let Invocation::Run(a) = args(&[]).unwrap() else {
            panic!("not a run");
        };
        assert_eq!((a.max_velocity, a.scenario), (DEFAULT_MAX_VELOCITY, None));
        for (list, needle) in [
            (&["--bogus"][..], "unknown argument \"--bogus\""),
            (&["--max-velocity", "0.1,0.2"], "three positive numbers"),
            (&["--max-velocity", "0.1,x,0.2"], "three positive numbers"),
            (
                &["--max-velocity", "0.1,-0.2,0.2"],
                "three positive numbers",
            ),
            (&["--max-velocity", "0.1,inf,0.2"], "three positive numbers"),
            (&["--max-velocity"], "needs VX,VY,WZ"),
            (&["--lcm-url"], "needs a URL"),
            (&["--scenario"], "needs a file"),
            (
                &["--scenario", "a.toml", "--max-velocity", "1,1,1"],
                "keyboard mode",
            ),
        ] {
            let e = format!("{:#}", args(list).unwrap_err());
            assert!(e.contains(needle), "{list:?}: {e}");
        }
    }

    #[test]
    fn gamepad_takes_an_optional_device() {
        let run = |list: &[&str]| match args(list).unwrap() {
            Invocation::Run(a) => a,
            Invocation::Help => panic!("help"),
        };
        assert_eq!(run(&["--gamepad"]).gamepad, Some(PadChoice::Find));
        let a = run(&["--gamepad", "--max-velocity", "0.1,0.1,0.1"]);
        assert_eq!(
            (a.gamepad, a.max_velocity),
            (Some(PadChoice::Find), [0.1; 3])
        );
        assert_eq!(
            run(&["--gamepad", "/dev/input/event7"]).gamepad,
            Some(PadChoice::Device("/dev/input/event7".into()))
        );
        assert_eq!(run(&[]).gamepad, None);
        let e = format!(
            "{:#}",
            args(&["--gamepad", "--scenario", "a.toml"]).unwrap_err()
        );
        assert!(e.contains("exclude each other"), "{e}");
    }

    #[test]
    fn gamepad_actions_go_through_the_keyboard_steps_and_clips() {
        let mut s = TeleopState::new([0.1, 0.2, 0.3]);
        // A velocity beyond the limits (it cannot come from map, but must not get through).
        s.apply_pad(PadAction::Velocity([0.5, -0.05, -1.0]));
        assert_eq!(s.velocity, [0.1, -0.05, -0.3]);
        assert_eq!(
            s.apply_pad(PadAction::Mode(PadMode::Stance)),
            Effect::Mode(Mode::Stance)
        );
        assert_eq!(s.velocity, [0.0; 3], "stance zeroes the velocity, like 1");
        s.apply_pad(PadAction::Velocity([0.1, 0.0, 0.0]));
        s.apply_pad(PadAction::Mode(PadMode::Locomotion));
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
    fn gamepad_screen_names_the_device_and_its_buttons() {
        let s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        let screen = render(
            "memq://",
            Source::Gamepad("Xbox Wireless Controller (/dev/input/event5)"),
            &s,
            None,
            None,
            None,
        );
        assert!(
            screen.contains("gamepad Xbox Wireless Controller (/dev/input/event5)"),
            "{screen}"
        );
        assert!(
            screen.contains("A stance   Y locomotion   B passive"),
            "{screen}"
        );
        assert!(!screen.contains("w/s vx"), "{screen}");
    }

    #[test]
    fn screen_shows_the_status_or_that_there_is_none() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        press(&mut s, "w");
        let screen = render("memq://", Source::Keyboard, &s, None, None, None);
        assert!(screen.contains("no LOCOMAN_STATUS yet"), "{screen}");
        assert!(screen.contains("vx +0.05"), "{screen}");
        let st = controller_status_t {
            fsm_state: controller_status_t::FSM_STAND_UP,
            target_state: controller_status_t::FSM_STANCE,
            transition_progress: 0.25,
            qp_status: controller_status_t::QP_INFEASIBLE,
            tick_time_us: 321,
            last_error: "user command: velocity[0] = 9 beyond ±1\n\x1b[2J".into(),
            ..Default::default()
        };
        let msg = s.next_message(1);
        let screen = render(
            "memq://",
            Source::Keyboard,
            &s,
            Some((&st, Duration::from_secs(3))),
            Some(&msg),
            None,
        );
        for needle in [
            "STAND_UP → STANCE  25%",
            "QP INFEASIBLE",
            "tick 321 µs",
            "STALE",
            "velocity[0] = 9 beyond",
            "seq 1",
        ] {
            assert!(screen.contains(needle), "{needle:?} not in\n{screen}");
        }
        assert!(
            !screen.contains('\x1b'),
            "wire text reached the terminal: {screen:?}"
        );
    }
}
