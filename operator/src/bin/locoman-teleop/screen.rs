//! The keyboard and gamepad modes' screen: one `String` per refresh, pure, so what it shows is
//! unit-tested here.

use std::fmt::Write as _;
use std::time::Duration;

use locoman_operator::gamepad;
use locoman_operator::teleop::{self, request_name, TeleopState};
use locoman_types::channels;
use locoman_types::joints::Side;
use locoman_types::locoman::{controller_status_t, user_command_t};
use locoman_types::modes::FsmId;

/// The width the help is wrapped to.
pub const HELP_WIDTH: usize = 100;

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

/// Text that came off the wire or from a device: kept on one line and of bounded length, so it
/// cannot move the cursor or scroll the screen.
pub fn one_line(text: &str, max_chars: usize) -> String {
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
pub enum Source<'a> {
    Keyboard,
    /// A gamepad (its device name, or its path for a recorded stream); keys work too.
    Gamepad(&'a str),
}

/// The side of a single-arm mode the controller is in, if it is in one.
fn controller_side(st: &controller_status_t) -> Option<Side> {
    let sided = FsmId::from_code(st.fsm_state)
        .and_then(FsmId::mode)
        .is_some_and(|m| m.is_sided());
    sided.then(|| Side::from_code(st.side)).flatten()
}

/// `x +0.010  y +0.000  z +0.000 m   roll +0.000  pitch +0.000  yaw +0.000 rad`.
fn pose6(v: &[f64; 6], digits: usize) -> String {
    format!(
        "x {:+.d$}  y {:+.d$}  z {:+.d$} m   roll {:+.d$}  pitch {:+.d$}  yaw {:+.d$} rad",
        v[0],
        v[1],
        v[2],
        v[3],
        v[4],
        v[5],
        d = digits
    )
}

/// The whole screen. `status` is the last LOCOMAN_STATUS and its age; `last` the last message
/// sent; `last_mode` the last mode request sent and its seq.
pub fn render(
    url: &str,
    source: Source,
    state: &TeleopState,
    status: Option<(&controller_status_t, Duration)>,
    last: Option<&user_command_t>,
    last_mode: Option<(i8, i64)>,
) -> String {
    let mut s = String::with_capacity(4096);
    let v = state.velocity();
    let o = state.torso_offset();
    let mv = state.max_velocity();
    match source {
        Source::Keyboard => {
            let _ = writeln!(s, "locoman-teleop  keyboard  LCM {url}");
        }
        Source::Gamepad(name) => {
            let _ = writeln!(
                s,
                "locoman-teleop  gamepad {}  LCM {url}",
                one_line(name, 60)
            );
        }
    }
    s.push('\n');
    let mut their_side = None;
    match status {
        None => s.push_str("controller  no LOCOMAN_STATUS yet\n\n"),
        Some((st, age)) => {
            let _ = write!(s, "controller  {}", FsmId::name_of(st.fsm_state));
            their_side = controller_side(st);
            if let Some(side) = their_side {
                let _ = write!(s, " ({})", side.name());
            }
            if st.target_state != st.fsm_state || st.transition_progress < 1.0 {
                let _ = write!(
                    s,
                    " → {} {:3.0}%",
                    FsmId::name_of(st.target_state),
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
                let _ = write!(
                    s,
                    "   last mode request: {} (seq {seq})",
                    request_name(mode)
                );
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
    let g = state.gripper();
    let _ = write!(
        s,
        "  arm       side {}   gripper right {:.2}  left {:.2}",
        state.side().name(),
        g[0],
        g[1]
    );
    if let Some(theirs) = their_side.filter(|&t| t != state.side()) {
        let _ = write!(s, "   controller's arm: {} (Tab switches)", theirs.name());
    }
    s.push('\n');
    let stick = state.ee_stick();
    if stick != [0.0; 6] {
        let _ = writeln!(s, "  stick     {} per message", pose6(&stick, 4));
    }
    match state.last_ee() {
        None => s.push_str("  increment (none sent yet)\n"),
        Some(sent) => {
            for side in Side::ALL {
                let d = &sent.delta[side.index()];
                if *d != [0.0; 6] {
                    let _ = writeln!(
                        s,
                        "  increment seq {} {:<5}  {}",
                        sent.seq,
                        side.name(),
                        pose6(d, 3)
                    );
                }
            }
        }
    }
    s.push('\n');
    match source {
        Source::Keyboard => s.push_str(&teleop::key_help_text(2, HELP_WIDTH)),
        Source::Gamepad(_) => {
            s.push_str(&gamepad::pad_help_text(2, HELP_WIDTH));
            s.push_str("  (x, Esc or Ctrl-C quit too, and every key works as in keyboard mode)\n");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use locoman_operator::teleop::{Key, DEFAULT_MAX_VELOCITY};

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
        for needle in [
            "A / cross    stance (like 1)",
            "with LT / L2 held",
            "A / cross    single_foot_manipulation (like 3)",
            "every key works as in keyboard mode",
        ] {
            assert!(screen.contains(needle), "{needle:?} not in\n{screen}");
        }
        assert!(!screen.contains("w/s vx"), "{screen}");
    }

    #[test]
    fn screen_shows_the_side_the_grippers_and_the_last_increment() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        let screen = render("memq://", Source::Keyboard, &s, None, None, None);
        for needle in [
            "side RIGHT   gripper right 0.00  left 0.00",
            "increment (none sent yet)",
            "[/] x ±0.01 m",
            "Tab side right/left",
        ] {
            assert!(screen.contains(needle), "{needle:?} not in\n{screen}");
        }
        for c in ['\t', 'v', 'v', '[', '<'] {
            let key = if c == '\t' { Key::Tab } else { Key::Char(c) };
            s.apply(key);
        }
        let msg = s.next_message(1);
        // The controller holds the right arm in single-gripper manipulation.
        let st = controller_status_t {
            fsm_state: controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION,
            target_state: controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION,
            side: user_command_t::SIDE_RIGHT,
            transition_progress: 1.0,
            ..Default::default()
        };
        let screen = render(
            "memq://",
            Source::Keyboard,
            &s,
            Some((&st, Duration::ZERO)),
            Some(&msg),
            None,
        );
        for needle in [
            "controller  SINGLE_GRIPPER_MANIPULATION (RIGHT)   QP",
            "side LEFT   gripper right 0.00  left 0.50",
            "left 0.50   controller's arm: RIGHT (Tab switches)",
            "increment seq 1 LEFT   x +0.010  y +0.000  z +0.000 m   roll +0.000  pitch +0.087",
        ] {
            assert!(screen.contains(needle), "{needle:?} not in\n{screen}");
        }
        assert!(!screen.contains("stick "), "{screen}");
        if std::env::var_os("LOCOMAN_PRINT_SCREEN").is_some() {
            println!("{screen}");
            println!(
                "{}",
                render("memq://", Source::Gamepad("pad"), &s, None, None, None)
            );
        }
    }

    #[test]
    fn screen_shows_the_status_or_that_there_is_none() {
        let mut s = TeleopState::new(DEFAULT_MAX_VELOCITY);
        s.apply(Key::Char('w'));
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
            Some((user_command_t::MODE_STANCE, 1)),
        );
        for needle in [
            "STAND_UP → STANCE  25%",
            "QP INFEASIBLE",
            "tick 321 µs",
            "STALE",
            "velocity[0] = 9 beyond",
            "seq 1",
            "last mode request: stance (seq 1)",
        ] {
            assert!(screen.contains(needle), "{needle:?} not in\n{screen}");
        }
        assert!(
            !screen.contains('\x1b'),
            "wire text reached the terminal: {screen:?}"
        );
    }
}
