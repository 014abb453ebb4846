//! The raw terminal and the keyboard, through crossterm.
//!
//! Raw mode also turns off ISIG, so Ctrl-C, Ctrl-Z and Ctrl-\ arrive as keys: a quit from the
//! keyboard always sends zero velocity, and the process is never stopped with the terminal
//! raw. The terminal is restored when the [`RawTerminal`] drops (a normal end, an error, a
//! stop signal: all of them return through it) and by the panic hook before a panic message
//! is printed.

use std::io::{IsTerminal as _, Write as _};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;

use anyhow::{bail, Context as _, Result};
use crossbeam_channel::Receiver;
use crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use crossterm::style::Print;
use crossterm::terminal::{self, ClearType};
use crossterm::{cursor, execute, queue};
use locoman_operator::teleop::Key;

/// Whether this process has the terminal raw now, so that it is restored exactly once.
static RAW: AtomicBool = AtomicBool::new(false);

/// Keyboard mode needs a terminal on stdin; this says so before anything else is set up.
pub fn require_terminal() -> Result<()> {
    if !std::io::stdin().is_terminal() {
        bail!(
            "stdin is not a terminal: keyboard mode needs one (use --scenario FILE to replay a \
             script without a keyboard)"
        );
    }
    Ok(())
}

/// The terminal in raw mode on the alternate screen; dropping it (also while unwinding from a
/// panic) restores it.
#[derive(Debug)]
pub struct RawTerminal(());

impl RawTerminal {
    pub fn enter() -> Result<RawTerminal> {
        require_terminal()?;
        static HOOK: Once = Once::new();
        HOOK.call_once(|| {
            // The default hook prints the message: on a raw alternate screen it would be
            // garbled and then wiped, so the terminal is restored first.
            let default_hook = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                restore();
                default_hook(info);
            }));
        });
        terminal::enable_raw_mode().context("cannot put the terminal into raw mode")?;
        RAW.store(true, Ordering::SeqCst);
        let raw = RawTerminal(());
        execute!(
            std::io::stdout(),
            terminal::EnterAlternateScreen,
            cursor::Hide,
            terminal::Clear(ClearType::All),
            cursor::MoveTo(0, 0)
        )
        .context("cannot set up the screen")?;
        Ok(raw)
    }

    /// Draws `screen` over the last one, clearing what is left of it. Raw mode turns off the
    /// terminal's newline translation, so lines end in `\r\n`. A screen taller than the
    /// terminal is cut ([`fit_rows`]): the line after the last row would scroll it.
    pub fn draw(&self, screen: &str) -> std::io::Result<()> {
        // window_size, not size: size falls back to running tput, twice per frame.
        let rows = terminal::window_size().map_or(0, |w| usize::from(w.rows));
        let mut out = std::io::stdout().lock();
        queue!(out, cursor::MoveTo(0, 0))?;
        for line in fit_rows(screen, rows) {
            queue!(
                out,
                Print(line),
                terminal::Clear(ClearType::UntilNewLine),
                Print("\r\n")
            )?;
        }
        queue!(out, terminal::Clear(ClearType::FromCursorDown))?;
        out.flush()
    }
}

/// The lines of `screen` that fit in `rows` terminal rows, one left free; the last one says
/// what was cut. `rows` 0 (a size the terminal does not tell) cuts nothing.
pub fn fit_rows(screen: &str, rows: usize) -> Vec<&str> {
    let lines: Vec<&str> = screen.lines().collect();
    if rows < 2 || lines.len() < rows {
        return lines;
    }
    let mut kept = lines[..rows - 2].to_vec();
    kept.push("… (a taller terminal shows the rest of the help)");
    kept
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        restore();
    }
}

/// Leaves the alternate screen and raw mode if this process entered them.
fn restore() {
    if !RAW.swap(false, Ordering::SeqCst) {
        return;
    }
    let _ = execute!(
        std::io::stdout(),
        cursor::Show,
        terminal::LeaveAlternateScreen
    );
    let _ = terminal::disable_raw_mode();
}

/// The keys of one key event. crossterm reads ESC followed by a key as Alt+key; the teleop
/// has always taken that as Esc, then the key. Other control chords, arrows, function keys,
/// Shift+Tab and key releases are no keys of the teleop.
pub fn keys_of(ev: KeyEvent) -> impl Iterator<Item = Key> {
    let keys = if ev.kind == KeyEventKind::Release {
        [None, None]
    } else {
        let ctrl = ev.modifiers.contains(KeyModifiers::CONTROL);
        let alt = ev.modifiers.contains(KeyModifiers::ALT);
        match ev.code {
            KeyCode::Char('c' | 'C') if ctrl => [Some(Key::CtrlC), None],
            KeyCode::Char(_) if ctrl => [None, None],
            KeyCode::Char(c) if alt => [Some(Key::Esc), Some(Key::Char(c))],
            KeyCode::Char(c) => [Some(Key::Char(c)), None],
            KeyCode::Esc => [Some(Key::Esc), None],
            KeyCode::Tab => [Some(Key::Tab), None],
            _ => [None, None],
        }
    };
    keys.into_iter().flatten()
}

/// Reads the keyboard on its own thread, so the main loop never blocks on it, and hands the
/// keys over in order. The thread ends when the receiver is dropped (at the next key) or
/// when reading fails. A terminal that hangs up is seen by the main loop (POLLHUP on stdin),
/// not here: crossterm keeps retrying a read that returns nothing.
pub fn spawn_key_reader() -> Result<Receiver<Key>> {
    let (tx, rx) = crossbeam_channel::bounded(256);
    std::thread::Builder::new()
        .name("keyboard".into())
        .spawn(move || {
            while let Ok(ev) = event::read() {
                if let Event::Key(key) = ev {
                    for k in keys_of(key) {
                        if tx.send(k).is_err() {
                            return;
                        }
                    }
                }
            }
        })
        .context("cannot start the keyboard thread")?;
    Ok(rx)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(code: KeyCode, modifiers: KeyModifiers) -> Vec<Key> {
        keys_of(KeyEvent::new(code, modifiers)).collect()
    }

    #[test]
    fn key_events_become_the_teleop_keys() {
        let none = KeyModifiers::NONE;
        assert_eq!(keys(KeyCode::Char('w'), none), [Key::Char('w')]);
        // Shift (or caps lock) gives the capital; the teleop's keys ignore case.
        assert_eq!(
            keys(KeyCode::Char('W'), KeyModifiers::SHIFT),
            [Key::Char('W')]
        );
        assert_eq!(keys(KeyCode::Char(' '), none), [Key::Char(' ')]);
        assert_eq!(
            keys(KeyCode::Char('c'), KeyModifiers::CONTROL),
            [Key::CtrlC]
        );
        assert_eq!(keys(KeyCode::Esc, none), [Key::Esc]);
        assert_eq!(keys(KeyCode::Tab, none), [Key::Tab]);
        // Shifted punctuation arrives as its own character: `{` is not `[`.
        assert_eq!(
            keys(KeyCode::Char('{'), KeyModifiers::SHIFT),
            [Key::Char('{')]
        );
        // ESC then x, read as Alt+x.
        assert_eq!(
            keys(KeyCode::Char('x'), KeyModifiers::ALT),
            [Key::Esc, Key::Char('x')]
        );
    }

    #[test]
    fn a_screen_taller_than_the_terminal_is_cut_before_it_scrolls() {
        let screen = "a\nb\nc\nd\n";
        assert_eq!(fit_rows(screen, 0), ["a", "b", "c", "d"], "size unknown");
        assert_eq!(fit_rows(screen, 5), ["a", "b", "c", "d"]);
        let cut = fit_rows(screen, 4);
        assert_eq!(cut.len(), 3);
        assert_eq!(&cut[..2], ["a", "b"]);
        assert!(cut[2].contains("taller terminal"));
    }

    #[test]
    fn arrows_function_keys_chords_and_releases_are_no_keys() {
        for (code, modifiers) in [
            (KeyCode::Up, KeyModifiers::NONE),
            (KeyCode::Left, KeyModifiers::NONE),
            (KeyCode::F(5), KeyModifiers::NONE),
            (KeyCode::Enter, KeyModifiers::NONE),
            (KeyCode::BackTab, KeyModifiers::SHIFT),
            (KeyCode::Char('w'), KeyModifiers::CONTROL),
        ] {
            assert_eq!(keys(code, modifiers), [], "{code:?} {modifiers:?}");
        }
        let release = KeyEvent::new_with_kind(
            KeyCode::Char('w'),
            KeyModifiers::NONE,
            KeyEventKind::Release,
        );
        assert_eq!(keys_of(release).count(), 0);
    }
}
