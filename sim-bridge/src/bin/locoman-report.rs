//! `locoman-report`: metrics and plots of a simulated run from its LCM log (see
//! `locoman_sim::report` for what is measured and how).

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use locoman_sim::report::{self, ReportError, ReportOptions, Thresholds};

const USAGE: &str = "\
usage: locoman-report RUN.lcmlog --out DIR [--title NAME] [--nominal-height M] [--check]
                      [--font FILE.ttf] [--allow-truncated]

Reads the LCM log of a simulated run (LOCOMAN_SIM_TRUTH, LOCOMAN_STATE, LOCOMAN_ESTIMATE,
LOCOMAN_STATUS, LOCOMAN_USER), prints the summary table and writes into DIR: summary.md,
summary.json, velocity.png, height.png, attitude.png, foot_forces.png and modes.png.

  --out DIR            output directory (created if missing)
  --title NAME         name of the run (e.g. the scenario), for the summary and plot titles
  --nominal-height M   nominal standing trunk height (default 0.28 m)
  --check              add a pass/fail column with the acceptance thresholds (height within
                       1 cm, |roll|, |pitch| < 2°, velocity error < 0.05 m/s, lateral drift
                       < 0.1 m, yaw rate within 20 %, estimator drift < 5 cm, velocity RMS
                       < 0.05 m/s, no fall); exit status 2 when a check fails
  --font FILE          TrueType font for the plot text (default: DejaVu Sans from
                       /usr/share/fonts, package fonts-dejavu-core); without one the plots
                       are drawn without text
  --allow-truncated    analyze the intact events of a log cut off mid-event (with a warning)

Exit status: 0 done, 1 error, 2 a --check failed.";

struct Args {
    log: PathBuf,
    out: PathBuf,
    font: Option<PathBuf>,
    options: ReportOptions,
}

fn parse_args() -> Result<Option<Args>> {
    let mut log = None;
    let mut out = None;
    let mut font = None;
    let mut options = ReportOptions::default();
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().with_context(|| format!("{name} needs a value"));
        match arg.as_str() {
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(None);
            }
            "--out" => out = Some(PathBuf::from(value("--out")?)),
            "--nominal-height" => {
                let v = value("--nominal-height")?;
                options.nominal_height_m = v
                    .parse()
                    .with_context(|| format!("--nominal-height {v:?} is not a number"))?;
            }
            "--check" => options.thresholds = Some(Thresholds::default()),
            "--font" => font = Some(PathBuf::from(value("--font")?)),
            "--allow-truncated" => options.allow_truncated = true,
            "--title" => options.title = Some(value("--title")?),
            other if other.starts_with('-') => bail!("unknown argument {other:?}\n\n{USAGE}"),
            other if log.is_none() => log = Some(PathBuf::from(other)),
            other => bail!("one log at a time (got a second: {other:?})\n\n{USAGE}"),
        }
    }
    let log = log.with_context(|| format!("no log given\n\n{USAGE}"))?;
    let out = out.with_context(|| format!("--out DIR is required\n\n{USAGE}"))?;
    Ok(Some(Args {
        log,
        out,
        font,
        options,
    }))
}

fn run() -> Result<ExitCode> {
    let Some(args) = parse_args()? else {
        return Ok(ExitCode::SUCCESS);
    };
    let report = match report::analyze(&args.log, &args.options) {
        Ok(r) => r,
        Err(
            e @ ReportError::Log {
                source: lcm::log::Error::Truncated { .. },
                ..
            },
        ) => {
            return Err(anyhow::Error::new(e).context(
                "the log ends inside an event (was the logger killed?): pass --allow-truncated to analyze the intact events",
            ));
        }
        Err(e) => return Err(e.into()),
    };
    // A closed stdout (`| head`) must not stop the files from being written.
    let mut stdout = std::io::stdout().lock();
    let _ = stdout.write_all(report.summary_markdown().as_bytes());
    let _ = stdout.flush();
    let font = args.font.clone().or_else(report::find_font);
    let outputs = report::write_outputs(&report, &args.out, font.as_deref())
        .with_context(|| format!("writing the report into {}", args.out.display()))?;
    if let Some(w) = &outputs.font_warning {
        eprintln!("locoman-report: warning: {w}");
    }
    let _ = writeln!(
        stdout,
        "\nwrote {} files into {}",
        outputs.files.len(),
        args.out.display()
    );
    Ok(if report.all_passed == Some(false) {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    })
}

fn main() -> ExitCode {
    // Logs go to stderr: stdout is the summary table.
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .init();
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("locoman-report: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
