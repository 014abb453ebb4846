//! Keyboard and gamepad modes: the 20 Hz command stream, the screen, and the inputs that change
//! the command.

use std::io::{IsTerminal as _, Write as _};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use lcm::Lcm;
use locoman_operator::gamepad::{
    self, EventReader, GamepadDevice, PadAction, PadState, ReadStatus,
};
use locoman_operator::teleop::{request_name, Effect, TeleopState, SEND_RATE_HZ};
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, user_command_t};

use crate::args::{Args, PadChoice};
use crate::screen::{self, Source};
use crate::terminal::{self, RawTerminal};
use crate::{poll, wall_utime, StopSignals};

/// The keyboard's and gamepad's rate.
const PUBLISH_PERIOD: Duration = Duration::from_millis(1000 / SEND_RATE_HZ as u64);
/// The longest the loop waits without looking at the keys. The keyboard thread's channel
/// cannot wake poll(2), so this bounds how late a key reaches the screen, or a quit key the
/// last message.
const KEY_WAIT: Duration = Duration::from_millis(10);

/// The gamepad side of the interactive loop: the device, its events and the last frame.
pub struct PadInput {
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
    pub fn new(device: GamepadDevice) -> PadInput {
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
                gamepad::map(&self.prev, &now, state.max_velocity(), &mut self.actions);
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
pub fn open_gamepad(choice: &PadChoice) -> Result<GamepadDevice> {
    let path = match choice {
        PadChoice::Device(path) => path.clone(),
        PadChoice::Find => {
            let found = gamepad::find_gamepads()?;
            found[0].clone()
        }
    };
    Ok(gamepad::open(&path)?)
}

/// Keyboard mode, or gamepad mode when `pad` is given. With a gamepad, a terminal on stdin is
/// optional: with one, the screen is drawn and the keys work as in keyboard mode; without one,
/// the tool prints a line when it starts, one per mode request and one when it stops.
pub fn run(args: &Args, mut pad: Option<PadInput>) -> Result<()> {
    let keyboard = pad.is_none() || std::io::stdin().is_terminal();
    if keyboard {
        terminal::require_terminal()?;
    }
    let lcm = Lcm::new(args.url.as_deref()).context("cannot open LCM")?;
    let (_status_sub, statuses) =
        lcm.subscribe_channel::<controller_status_t>(channels::STATUS, 64)?;
    let url = lcm.url().to_owned();

    let stop = StopSignals::install()?;
    let terminal = if keyboard {
        Some(RawTerminal::enter()?)
    } else {
        None
    };
    let keys = if keyboard {
        Some(terminal::spawn_key_reader()?)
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
    let mut next_publish = Instant::now();
    let mut redraw = true;
    let mut out = std::io::stdout();
    let pad_fd = pad.as_ref().map_or(-1, PadInput::fd);

    let why_stopped = loop {
        if stop.received().is_some() {
            state.stop();
            break "signal";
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
                        request_name(msg.mode_request)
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
        if let (true, Some(t)) = (redraw, &terminal) {
            let screen = screen::render(
                &url,
                source,
                &state,
                status.as_ref().map(|(s, t)| (s, t.elapsed())),
                last_sent.as_ref(),
                last_mode,
            );
            let _ = t.draw(&screen);
        }
        redraw = false;

        let mut wait = next_publish.saturating_duration_since(Instant::now());
        if keys.is_some() {
            wait = wait.min(KEY_WAIT);
        }
        // A negative fd is skipped by poll: no keyboard, or no gamepad. The keys themselves
        // are read by the keyboard thread; stdin is here only to see the terminal hang up
        // (no events asked for, so poll reports only POLLHUP, POLLERR and POLLNVAL).
        let mut fds = [
            libc::pollfd {
                fd: if keyboard { libc::STDIN_FILENO } else { -1 },
                events: 0,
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
        if poll(&mut fds, wait)? {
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
                            state.stop();
                            break "gamepad disconnected";
                        }
                        PadRead::Drained { changed, quit } => {
                            redraw |= changed;
                            if quit {
                                break "quit";
                            }
                        }
                    }
                }
            }
            if fds[0].revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
                state.stop();
                break "terminal closed";
            }
        }
        if let Some(keys) = &keys {
            let mut quit = false;
            for k in keys.try_iter() {
                match state.apply(k) {
                    Effect::Quit => quit = true,
                    Effect::Ignored => {}
                    Effect::Changed | Effect::Mode(_) => redraw = true,
                }
            }
            if quit {
                break "quit";
            }
        }
    };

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
