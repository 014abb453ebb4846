//! The command line (clap). The three ways to run are one set of flags, not subcommands, as
//! users have always typed them; [`Cli::into_args`] checks the combinations clap cannot.

use std::path::PathBuf;

use clap::error::ErrorKind;
use clap::{CommandFactory, Parser};
use locoman_operator::gamepad;
use locoman_operator::teleop::{self, DEFAULT_MAX_VELOCITY, MAX_EE_MESSAGE};

use crate::screen::HELP_WIDTH;

const USAGE: &str = "\
locoman-teleop [--lcm-url URL] [--max-velocity VX,VY,WZ]
       locoman-teleop [--lcm-url URL] [--max-velocity VX,VY,WZ] --gamepad [DEVICE]
       locoman-teleop [--lcm-url URL] --scenario FILE";

/// The long help after the flags: the three modes, every key and the gamepad mapping (the
/// last two made from the tables the teleop runs on).
fn modes_help() -> String {
    format!(
        "\
Keyboard mode (default; stdin must be a terminal): publishes the current command at 20 Hz and
shows the controller's state from LOCOMAN_STATUS. Keys:
{keys}\
A mode key is sent once, in the next message; every other message asks for no mode change. So is
each end-effector key press: its increment goes out in one message only, on the side's entry of
ee_delta (a held key sends one per autorepeat), and the controller refuses an increment that
leaves the workspace or the joint limits, saying why on the screen. The side and the gripper
openings go with every message. Values clip to the operator limits of DESIGN §6: velocity
+/-0.2 m/s, +/-0.2 m/s, +/-0.3 rad/s (see --max-velocity); torso offset +/-0.06, +/-0.06,
+/-0.2 m, +/-0.3, +/-0.3, +/-0.4 rad; gripper 0 (closed) .. 1 (open); one message's increment
to {ee_m} m and {ee_rad} rad (norms; the controller refuses more than 0.15 m or 0.6 rad).

Gamepad mode (--gamepad [DEVICE]): reads a gamepad from /dev/input/eventN (DEVICE, else the
first one found that has a South/A button; needs read access, usually membership of the `input`
group) and publishes at 20 Hz like keyboard mode. If stdin is a terminal, the screen is shown
and every key above works too; otherwise Ctrl-C (SIGINT/SIGTERM) stops it. Mapping (buttons
act when pressed, once):
{pad}\
Unplugging the gamepad stops the tool like Back/Select. DEVICE may also be a pipe or file of
recorded input_event records (24 bytes each).

Scenario mode (--scenario FILE): no keyboard. Replays a timed list of commands (TOML, see
controller/scenarios/default.toml) against the robot clock read from LOCOMAN_STATE, publishing
each on LOCOMAN_USER when it is due and printing it, and repeating the last one (without its
mode request) every 50 ms of robot time in between, as the controller's operator.timeout
expects of a live operator; exits after the last step. This is for
realtime runs and the real robot: `locoman-controller --scenario FILE` replays in-process
instead, which is what lockstep runs should use, because only that is deterministic.

Exit status: 0 when the keyboard or gamepad mode ends (a quit key, Back/Select, SIGINT, SIGTERM,
SIGHUP, SIGQUIT, the terminal or the gamepad gone; each sends zero velocity first and restores
the terminal) and when a scenario has sent its last step; 1 on an error, on bad arguments and
when a signal interrupts a scenario (after sending zero velocity). A second signal of the same
kind ends the tool at once with status 128 + the signal's number.",
        keys = teleop::key_help_text(2, HELP_WIDTH),
        pad = gamepad::pad_help_text(2, HELP_WIDTH),
        ee_m = MAX_EE_MESSAGE[0],
        ee_rad = MAX_EE_MESSAGE[1],
    )
}

/// Sends operator commands (user_command_t) to locoman-controller on LOCOMAN_USER.
#[derive(Debug, Parser)]
#[command(name = "locoman-teleop", override_usage = USAGE, after_help = modes_help())]
pub struct Cli {
    /// LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
    #[arg(long = "lcm-url", value_name = "URL")]
    lcm_url: Option<String>,

    /// Keyboard and gamepad velocity limits, m/s, m/s, rad/s (default 0.2,0.2,0.3); the
    /// controller refuses requests beyond its own [operator] max_velocity_request
    #[arg(long, value_name = "VX,VY,WZ", value_parser = parse_max_velocity)]
    max_velocity: Option<[f64; 3]>,

    /// Read a gamepad: DEVICE, else the first one in /dev/input (see below)
    #[arg(long, value_name = "DEVICE")]
    gamepad: Option<Option<PathBuf>>,

    /// Replay FILE instead of reading the keyboard
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
}

/// Which gamepad `--gamepad` asked for.
#[derive(Debug, Clone, PartialEq)]
pub enum PadChoice {
    /// The first one in /dev/input.
    Find,
    Device(PathBuf),
}

/// Where the commands come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    Keyboard,
    Gamepad(PadChoice),
    Scenario(PathBuf),
}

/// A checked command line.
#[derive(Debug, Clone, PartialEq)]
pub struct Args {
    pub url: Option<String>,
    pub max_velocity: [f64; 3],
    pub input: Input,
}

fn parse_max_velocity(text: &str) -> Result<[f64; 3], String> {
    let bad = || "expected VX,VY,WZ: three positive numbers (m/s, m/s, rad/s)".to_owned();
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p.parse().map_err(|_| bad())?;
        if !(v.is_finite() && v > 0.0) {
            return Err(bad());
        }
        *o = v;
    }
    Ok(out)
}

impl Cli {
    /// The combinations clap's attributes cannot say why they refuse, as clap errors.
    pub fn into_args(self) -> Result<Args, clap::Error> {
        let conflict = |message: &str| Cli::command().error(ErrorKind::ArgumentConflict, message);
        let input = match (self.gamepad, self.scenario) {
            (Some(_), Some(_)) => {
                return Err(conflict(
                    "--gamepad and --scenario exclude each other: a scenario replays without \
                     input",
                ))
            }
            (None, Some(path)) => {
                if self.max_velocity.is_some() {
                    return Err(conflict(
                        "--max-velocity is for keyboard mode and --gamepad; a scenario's values \
                         are sent as written (the controller refuses requests beyond its limits)",
                    ));
                }
                Input::Scenario(path)
            }
            (Some(device), None) => {
                Input::Gamepad(device.map_or(PadChoice::Find, PadChoice::Device))
            }
            (None, None) => Input::Keyboard,
        };
        Ok(Args {
            url: self.lcm_url,
            max_velocity: self.max_velocity.unwrap_or(DEFAULT_MAX_VELOCITY),
            input,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(list: &[&str]) -> Result<Args, clap::Error> {
        let argv = std::iter::once("locoman-teleop").chain(list.iter().copied());
        Cli::try_parse_from(argv).and_then(Cli::into_args)
    }

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn arguments_parse_and_bad_ones_say_what_is_wrong() {
        let e = args(&["--help"]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::DisplayHelp);
        let a = args(&["--lcm-url", "memq://", "--max-velocity", "0.1, 0.15,0.25"]).unwrap();
        assert_eq!(a.url.as_deref(), Some("memq://"));
        assert_eq!(a.max_velocity, [0.1, 0.15, 0.25]);
        let a = args(&[]).unwrap();
        assert_eq!(
            (a.max_velocity, a.input),
            (DEFAULT_MAX_VELOCITY, Input::Keyboard)
        );
        for (list, needle) in [
            (&["--bogus"][..], "unexpected argument '--bogus'"),
            (&["--max-velocity", "0.1,0.2"], "three positive numbers"),
            (&["--max-velocity", "0.1,x,0.2"], "three positive numbers"),
            (
                &["--max-velocity", "0.1,-0.2,0.2"],
                "three positive numbers",
            ),
            (&["--max-velocity", "0.1,inf,0.2"], "three positive numbers"),
            (&["--max-velocity"], "'--max-velocity <VX,VY,WZ>'"),
            (&["--lcm-url"], "'--lcm-url <URL>'"),
            (&["--scenario"], "'--scenario <FILE>'"),
            (
                &["--scenario", "a.toml", "--max-velocity", "1,1,1"],
                "keyboard mode",
            ),
        ] {
            let e = args(list).unwrap_err().to_string();
            assert!(e.contains(needle), "{list:?}: {e}");
        }
        // A bad value is refused with the flag's name.
        let e = args(&["--max-velocity", "0.3"]).unwrap_err().to_string();
        assert!(e.contains("--max-velocity"), "{e}");
    }

    #[test]
    fn gamepad_takes_an_optional_device() {
        let input = |list: &[&str]| args(list).unwrap().input;
        assert_eq!(input(&["--gamepad"]), Input::Gamepad(PadChoice::Find));
        let a = args(&["--gamepad", "--max-velocity", "0.1,0.1,0.1"]).unwrap();
        assert_eq!(
            (a.input, a.max_velocity),
            (Input::Gamepad(PadChoice::Find), [0.1; 3])
        );
        assert_eq!(
            input(&["--gamepad", "/dev/input/event7"]),
            Input::Gamepad(PadChoice::Device("/dev/input/event7".into()))
        );
        assert_eq!(
            input(&["--scenario", "a.toml"]),
            Input::Scenario("a.toml".into())
        );
        let e = args(&["--gamepad", "--scenario", "a.toml"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("exclude each other"), "{e}");
    }
}
