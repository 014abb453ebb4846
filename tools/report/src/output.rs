//! The files of a report: `summary.md`, `summary.json` and the plots, and the font their
//! text is drawn with.

use std::io;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::plots::write_plots;
use crate::{Progress, Report, ReportError};

/// The files [`write_outputs`] writes into its directory.
pub const OUTPUT_FILES: [&str; 7] = [
    "summary.md",
    "summary.json",
    "velocity.png",
    "height.png",
    "attitude.png",
    "foot_forces.png",
    "modes.png",
];

/// The plots [`write_outputs`] writes besides [`OUTPUT_FILES`] when the log has a
/// manipulation segment (single foot, single gripper, bimanual, loco-manipulation): each end
/// effector's position target (the WBIC task's `x_des`, carried into the simulator's world)
/// against its true position, and the grippers' commanded and true openings.
pub const MANIPULATION_FILES: [&str; 2] = ["end_effector.png", "gripper.png"];

/// What [`write_outputs`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// Every file written ([`OUTPUT_FILES`], then [`MANIPULATION_FILES`] if any, in `dir`).
    pub files: Vec<PathBuf>,
    /// Whether the plots have text (titles, labels, legends).
    pub text: bool,
    /// Why they have none, if so.
    pub font_warning: Option<String>,
}

/// Writes `summary.md`, `summary.json` and the plots into `dir` (created if missing). With
/// `font = None`, or a font that cannot be loaded, the plots are drawn without any text and
/// [`Outputs::font_warning`] says why.
pub fn write_outputs(
    report: &Report,
    dir: &Path,
    font: Option<&Path>,
) -> Result<Outputs, ReportError> {
    write_outputs_with_progress(report, dir, font, &mut ())
}

/// [`write_outputs`], telling `progress` which plot it is drawing.
pub fn write_outputs_with_progress(
    report: &Report,
    dir: &Path,
    font: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<Outputs, ReportError> {
    let write_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Write { path, source }
    };
    std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    let md = dir.join("summary.md");
    std::fs::write(&md, report.summary_markdown()).map_err(write_err(&md))?;
    let json = dir.join("summary.json");
    let text = serde_json::to_string_pretty(report).map_err(|e| ReportError::Write {
        path: json.clone(),
        source: io::Error::other(e),
    })?;
    std::fs::write(&json, text + "\n").map_err(write_err(&json))?;

    let (text, font_warning) = match font {
        None => (
            false,
            Some("no TrueType font found (install fonts-dejavu-core, or pass --font): plots have no text".to_string()),
        ),
        Some(path) => match register_font(path) {
            Ok(()) => (true, None),
            Err(why) => (false, Some(format!("{why}: plots have no text"))),
        },
    };
    let mut files = vec![md, json];
    files.extend(write_plots(report, dir, text, progress)?);
    Ok(Outputs {
        files,
        text,
        font_warning,
    })
}

/// A TrueType font for plot text: `DejaVuSans.ttf` (Debian's `fonts-dejavu-core`) where it
/// usually is, else the first `DejaVuSans.ttf`, else the first `.ttf`, under /usr/share/fonts.
pub fn find_font() -> Option<PathBuf> {
    let usual = Path::new("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf");
    if usual.is_file() {
        return Some(usual.to_path_buf());
    }
    let mut ttfs = Vec::new();
    collect_ttf(Path::new("/usr/share/fonts"), 0, &mut ttfs);
    ttfs.sort();
    ttfs.iter()
        .find(|p| p.file_name().is_some_and(|n| n == "DejaVuSans.ttf"))
        .or_else(|| ttfs.first())
        .cloned()
}

fn collect_ttf(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() && depth < 4 {
            collect_ttf(&path, depth + 1, out);
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("ttf"))
        {
            out.push(path);
        }
    }
}

/// Registers `path` as plotters' "sans-serif" font (plotters keeps fonts for the whole
/// process). A file that is not a usable font leaves the registered one as it was.
fn register_font(path: &Path) -> Result<(), String> {
    static REGISTERED: Mutex<Option<PathBuf>> = Mutex::new(None);
    let mut registered = REGISTERED.lock().unwrap_or_else(|e| e.into_inner());
    if registered.as_deref() == Some(path) {
        return Ok(());
    }
    let bytes =
        std::fs::read(path).map_err(|e| format!("cannot read font {}: {e}", path.display()))?;
    // plotters wants the font bytes for the rest of the process.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, bytes)
        .map_err(|_| format!("{} is not a usable TrueType font", path.display()))?;
    *registered = Some(path.to_path_buf());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plots::{MANIPULATION_PLOT_FILES, PLOT_FILES};

    #[test]
    fn the_output_files_are_the_summaries_and_the_plots() {
        let (summaries, plots) = OUTPUT_FILES.split_at(2);
        assert_eq!(summaries, ["summary.md", "summary.json"]);
        assert_eq!(plots, PLOT_FILES);
        assert_eq!(MANIPULATION_FILES, MANIPULATION_PLOT_FILES);
    }
}
