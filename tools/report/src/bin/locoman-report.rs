//! `locoman-report`: metrics and plots of a run from its LCM log (see the `locoman_report`
//! crate docs for what is measured and how).

use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use locoman_report::{
    analyze_with_progress, find_font, write_outputs_with_progress, Progress, ReportError,
    ReportOptions, Thresholds,
};

/// Reads the LCM log of a run (LOCOMAN_SIM_TRUTH, LOCOMAN_STATE, LOCOMAN_ESTIMATE,
/// LOCOMAN_STATUS, LOCOMAN_USER, LOCOMAN_COMMAND, LOCOMAN_WBIC), prints the summary table and
/// writes into DIR: summary.md, summary.json, velocity.png, height.png, attitude.png,
/// foot_forces.png and modes.png, and with a manipulation mode in the log end_effector.png and
/// gripper.png.
#[derive(Debug, Parser)]
#[command(
    name = "locoman-report",
    version,
    after_help = "Exit status: 0 done, 1 error, 2 a --check failed."
)]
struct Cli {
    /// The LCM log of the run (e.g. run.lcmlog from scripts/run-sim.sh).
    #[arg(value_name = "RUN.lcmlog")]
    log: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Name of the run (e.g. the scenario), for the summary and plot titles.
    #[arg(long, value_name = "NAME")]
    title: Option<String>,
    /// Nominal standing trunk height, m.
    #[arg(long, value_name = "M", default_value_t = ReportOptions::default().nominal_height_m,
          value_parser = positive_metres, allow_negative_numbers = true)]
    nominal_height: f64,
    /// Add a pass/fail column with the acceptance thresholds (height within 1 cm, |roll|,
    /// |pitch| < 2°, velocity error < 0.05 m/s, lateral drift < 0.1 m, yaw rate within 20 %,
    /// estimator drift < 5 cm, velocity RMS < 0.05 m/s, no fall); exit status 2 when a check
    /// fails.
    #[arg(long)]
    check: bool,
    /// TrueType font for the plot text (default: DejaVu Sans from /usr/share/fonts, package
    /// fonts-dejavu-core); without one the plots are drawn without text.
    #[arg(long, value_name = "FILE")]
    font: Option<PathBuf>,
    /// Analyze the intact events of a log cut off mid-event (with a warning).
    #[arg(long)]
    allow_truncated: bool,
}

fn positive_metres(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(_) => Err("must be a positive number of metres".into()),
        Err(e) => Err(format!("not a number: {e}")),
    }
}

/// The progress of a long report on stderr, hidden where stderr is not a terminal (a script's
/// log or a test) and for runs too short to need it.
struct Bar(ProgressBar);

impl Bar {
    fn new() -> Self {
        let target = if std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        let bar = ProgressBar::with_draw_target(None, target);
        let style = ProgressStyle::with_template("{msg:16} [{bar:40}] {percent:>3}% {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        bar.set_style(style);
        Bar(bar)
    }
}

impl Progress for Bar {
    fn reading(&mut self, read: u64, size: u64) {
        self.0.set_message("reading the log");
        self.0.set_length(size);
        self.0.set_position(read);
    }

    fn drawing(&mut self, file: &str, done: usize, count: usize) {
        self.0.set_message(file.to_string());
        self.0.set_length(count as u64);
        self.0.set_position(done as u64);
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    let options = ReportOptions {
        nominal_height_m: cli.nominal_height,
        thresholds: cli.check.then(Thresholds::default),
        allow_truncated: cli.allow_truncated,
        title: cli.title,
        ..ReportOptions::default()
    };
    let mut bar = Bar::new();
    let report = match analyze_with_progress(&cli.log, &options, &mut bar) {
        Ok(r) => r,
        Err(
            e @ ReportError::Log {
                source: lcm::log::Error::Truncated { .. },
                ..
            },
        ) => {
            bar.0.finish_and_clear();
            return Err(anyhow::Error::new(e).context(
                "the log ends inside an event (was the logger killed?): pass --allow-truncated to analyze the intact events",
            ));
        }
        Err(e) => {
            bar.0.finish_and_clear();
            return Err(e.into());
        }
    };
    // A closed stdout (`| head`) must not stop the files from being written.
    let mut stdout = std::io::stdout().lock();
    bar.0.suspend(|| {
        let _ = stdout.write_all(report.summary_markdown().as_bytes());
        let _ = stdout.flush();
    });
    let font = cli.font.clone().or_else(find_font);
    let outputs = write_outputs_with_progress(&report, &cli.out, font.as_deref(), &mut bar)
        .with_context(|| format!("writing the report into {}", cli.out.display()));
    bar.0.finish_and_clear();
    let outputs = outputs?;
    if let Some(w) = &outputs.font_warning {
        eprintln!("locoman-report: warning: {w}");
    }
    let _ = writeln!(
        stdout,
        "\nwrote {} files into {}",
        outputs.files.len(),
        cli.out.display()
    );
    Ok(if report.all_passed == Some(false) {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    })
}

fn main() -> ExitCode {
    // Usage errors exit with 1 like every other error: 2 means a --check failed.
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    // Logs go to stderr: stdout is the summary table.
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("locoman-report: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
