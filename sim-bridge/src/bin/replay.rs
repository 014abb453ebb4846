//! `locoman-replay`: a video of a recorded simulated run, from its LCM log alone (no
//! simulation, no controller): the robot as LOCOMAN_SIM_TRUTH and LOCOMAN_STATE place it,
//! seen by a camera that follows the trunk, the sim time and the controller's mode written
//! over each frame. Beside the video, `<video>.json`: each frame's time, mode, camera aim and
//! the pixel of the trunk origin.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Parser;
use locoman_sim::replay::{frame_plan, render_video, Recording, ReplayOptions};
use locoman_sim::video::{ffmpeg_available, VideoFormat};

/// A video of a simulated run from its LCM log.
#[derive(Debug, Parser)]
#[command(
    name = "locoman-replay",
    after_help = "The log must hold LOCOMAN_SIM_TRUTH and LOCOMAN_STATE (scripts/run-sim.sh records \
                  them in run.lcmlog; so does lcm-logger beside locoman-sim). MP4 and WebM are \
                  encoded by ffmpeg; without it, an animated PNG is written instead."
)]
struct Args {
    /// The LCM log of the run
    log: PathBuf,
    /// The video: .mp4 (H.264), .webm (VP9) or .png (animated PNG) [default: video.mp4 beside
    /// the log]
    #[arg(long, short, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Frames per second (1 to 120)
    #[arg(long, value_name = "N", default_value_t = 30)]
    fps: u32,
    /// Frame size, WIDTHxHEIGHT (even sides, 16 to 4096)
    #[arg(long, value_name = "WxH", default_value = "640x360", value_parser = size)]
    size: (u32, u32),
    /// Start, s of sim time [default: the log's first sample]
    #[arg(long, value_name = "SECONDS")]
    from: Option<f64>,
    /// End, s of sim time [default: the log's end]
    #[arg(long, value_name = "SECONDS")]
    to: Option<f64>,
    /// No sim time and mode over the frames
    #[arg(long)]
    no_overlay: bool,
    /// Shadows under the robot (clearer steps; rendering takes about twice as long)
    #[arg(long)]
    shadows: bool,
    /// No progress bar
    #[arg(long)]
    quiet: bool,
}

fn size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{text}: a size is WIDTHxHEIGHT, e.g. 640x360"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| format!("{text}: {v} is not a whole number"))
    };
    Ok((parse(w)?, parse(h)?))
}

/// The video's path: the one asked for, an animated PNG where ffmpeg is missing.
fn video_path(args: &Args) -> PathBuf {
    let out = args.out.clone().unwrap_or_else(|| {
        args.log
            .parent()
            .unwrap_or(Path::new("."))
            .join("video.mp4")
    });
    let encoded = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mp4") || e.eq_ignore_ascii_case("webm"));
    if encoded && !ffmpeg_available() {
        let png = out.with_extension("png");
        tracing::warn!(
            "no ffmpeg on the PATH (apt install ffmpeg): writing an animated PNG, {}, instead of {}",
            png.display(),
            out.display()
        );
        return png;
    }
    out
}

fn main() -> Result<()> {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            // MuJoCo's model-compilation timings are not news here.
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,mujoco::time_cmp=warn".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    // SAFETY: called once, before any MuJoCo model exists and before other threads use MuJoCo.
    unsafe { mujoco_rs::logging::install_logging_hook() };
    locoman_sim::check_mujoco_version().map_err(anyhow::Error::msg)?;

    let font = if args.no_overlay {
        None
    } else {
        let f = locoman_report::find_font();
        if f.is_none() {
            tracing::warn!("no TrueType font under /usr/share/fonts (apt install fonts-dejavu-core): frames without text");
        }
        f
    };
    let opts = ReplayOptions {
        format: VideoFormat {
            fps: args.fps,
            width: args.size.0,
            height: args.size.1,
        },
        from_s: args.from,
        to_s: args.to,
        font,
        shadows: args.shadows,
    };
    opts.format.validate()?;
    let rec = Recording::read(&args.log)?;
    if rec.truncated {
        tracing::warn!(
            "{} ends inside an event (a run cut off): its last event is left out",
            args.log.display()
        );
    }
    if rec.skipped > 0 {
        tracing::warn!(
            "{}: {} events or corrupt stretches skipped",
            args.log.display(),
            rec.skipped
        );
    }
    let (_, frames) = frame_plan(&rec, &opts)?;
    let out = video_path(&args);

    let bar = if args.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(u64::from(frames))
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} frames, {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix("rendering");
    let summary = render_video(&rec, &out, &opts, |done, _| {
        bar.set_position(u64::from(done))
    })
    .with_context(|| format!("cannot render {}", out.display()))?;
    bar.finish_and_clear();

    let json = out.with_extension("json");
    let text = serde_json::to_string_pretty(&summary).context("frames as JSON")?;
    std::fs::write(&json, text + "\n")
        .with_context(|| format!("cannot write {}", json.display()))?;
    println!(
        "{}: {} frames ({:.2} s at {} fps, {}x{}) in {:.1} s ({:.1} ms a frame, {} rendering threads); frames in {}",
        out.display(),
        summary.frames,
        summary.duration_s,
        summary.fps,
        summary.width,
        summary.height,
        summary.wall_s,
        1e3 * summary.wall_s / f64::from(summary.frames.max(1)),
        summary.render_threads,
        json.display()
    );
    Ok(())
}
