//! The arms' USB serial adapter: the port exists, this user may open it, and (FTDI adapters
//! such as the U2D2) its latency timer is 1 ms instead of the 16 ms default, which would
//! hold every servo reply longer than the 2.5 ms arm cycle.

use std::os::unix::fs::MetadataExt as _;
use std::path::{Component, Path, PathBuf};

use crate::report::{Check, Status};
use crate::system::System;
use crate::Config;

const ID: &str = "serial";
const TITLE: &str = "arms' serial adapter";

/// The port of `[arms] port` in `robot/config/locoman.toml`.
pub const DEFAULT_PORT: &str = "/dev/ttyUSB0";

/// The udev rule that sets the latency timer at every plug-in, relative to the repository.
const UDEV_RULE: &str = "robot/config/99-locoman-dynamixel.rules";

/// Follows symbolic links (`/dev/serial/by-id/...` → `/dev/ttyUSB0`) lexically, at most 8.
fn resolve(sys: &dyn System, path: &Path) -> PathBuf {
    let mut path = path.to_path_buf();
    for _ in 0..8 {
        let Ok(target) = sys.read_link(&path) else {
            break;
        };
        let joined = match path.parent() {
            Some(dir) if target.is_relative() => dir.join(target),
            _ => target,
        };
        let mut clean = PathBuf::from("/");
        for c in joined.components() {
            match c {
                Component::ParentDir => {
                    clean.pop();
                }
                Component::Normal(p) => clean.push(p),
                _ => {}
            }
        }
        path = clean;
    }
    path
}

/// The name of group `gid` in `/etc/group`.
fn group_name(sys: &dyn System, gid: u32) -> Option<String> {
    let text = sys.read_to_string(Path::new("/etc/group")).ok()?;
    text.lines().find_map(|l| {
        let mut f = l.split(':');
        let name = f.next()?;
        let id: u32 = f.nth(1)?.parse().ok()?;
        (id == gid).then(|| name.to_owned())
    })
}

/// The port exists, is readable and writable by this user, and its latency timer is 1 ms.
pub fn serial(sys: &dyn System, cfg: &Config) -> Check {
    let explicit = cfg.serial.is_some() || cfg.robot;
    let port = cfg
        .serial
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_PORT));
    let shown = port.display();
    let meta = match sys.metadata(&port) {
        Ok(m) => m,
        Err(_) if !explicit => {
            return Check::new(
                ID,
                TITLE,
                Status::Skipped,
                format!(
                    "no {shown} here, and not on the robot (--robot, or --serial PATH, checks \
                     the arms' adapter)"
                ),
            )
        }
        Err(e) => {
            return Check::new(
                ID,
                TITLE,
                Status::Fail,
                format!(
                    "{shown}: {e}. The arms' USB serial adapter is not plugged in, not \
                     powered, or has another name."
                ),
            )
            .with_fix([
                "ls -l /dev/serial/by-id/   # the adapter's name; then --serial PATH and [arms] port in robot/config/locoman.toml".to_owned(),
                "sudo dmesg | tail -n 20   # whether the kernel saw it being plugged in (ftdi_sio)".to_owned(),
            ]);
        }
    };

    let mut problems = Vec::new();
    let mut fix = Vec::new();
    if !sys.can_read_write(&port) {
        let group = group_name(sys, meta.gid())
            .filter(|g| g != "root")
            .unwrap_or_else(|| "dialout".to_owned());
        problems.push(format!(
            "this user cannot open {shown} for reading and writing (members of group {group} can)"
        ));
        fix.push(format!(
            "sudo usermod -aG {group} \"$USER\"   # then log out and in again"
        ));
    }

    let device = resolve(sys, &port);
    let name = device
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let timer_path = format!("/sys/bus/usb-serial/devices/{name}/latency_timer");
    let timer = match sys.read_to_string(Path::new(&timer_path)) {
        Ok(text) => match text.trim().parse::<u32>() {
            Ok(ms) => Some(ms),
            Err(_) => {
                problems.push(format!(
                    "{timer_path} holds `{}`, not a number",
                    text.trim()
                ));
                None
            }
        },
        Err(_) => None,
    };
    match timer {
        Some(1) => {}
        Some(ms) => {
            problems.push(format!(
                "the latency timer of {name} is {ms} ms: the adapter holds every servo reply \
                 up to that long, longer than the 2.5 ms arm cycle"
            ));
            fix.push(format!("echo 1 | sudo tee {timer_path}"));
            fix.push(format!(
                "sudo cp {UDEV_RULE} /etc/udev/rules.d/   # from the repository root: 1 ms at every plug-in"
            ));
            fix.push("sudo udevadm control --reload-rules && sudo udevadm trigger".to_owned());
        }
        None => {}
    }
    if !problems.is_empty() {
        return Check::new(ID, TITLE, Status::Fail, problems.join("\n")).with_fix(fix);
    }
    match timer {
        Some(_) => Check::new(
            ID,
            TITLE,
            Status::Ok,
            format!("{shown} ({name}): readable and writable, latency timer 1 ms"),
        ),
        None => Check::new(
            ID,
            TITLE,
            Status::Warn,
            format!(
                "{shown} ({name}): readable and writable, but {timer_path} does not exist: not \
                 an FTDI adapter (the U2D2 is one), so its own driver's latency applies"
            ),
        ),
    }
}
