//! The plots: velocity, height, attitude, foot forces and modes over sim time, drawn into an
//! RGB buffer by plotters and encoded as PNG.

use std::f64::consts::PI;
use std::fs::File;
use std::io::{self, BufWriter};
use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use locoman_types::joints::{Arm, Leg};
use locoman_types::locoman::robot_state_t;
use locoman_types::modes::FsmId;
use nalgebra::{Isometry3, Point3, Translation3, Vector3};

use crate::frames::{orientation, rotate_z};
use crate::load::{s, us, Effector, TruthSample};
use crate::metrics::truth_at;
use crate::segments::{window, Span};
use crate::{Progress, Report, ReportError};

/// Points per plotted series at most (min/max per bucket keeps spikes visible).
const MAX_PLOT_POINTS: usize = 4000;

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

const WIDTH: u32 = 1400;
const BLUE_: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREEN_: RGBColor = RGBColor(44, 160, 44);
const RED_: RGBColor = RGBColor(214, 39, 40);
const PURPLE: RGBColor = RGBColor(148, 103, 189);
const GRAY: RGBColor = RGBColor(110, 110, 110);
const PINK: RGBColor = RGBColor(227, 119, 194);
const CYAN: RGBColor = RGBColor(23, 190, 207);
const BROWN: RGBColor = RGBColor(140, 86, 75);

struct Line {
    label: String,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    width: u32,
    dashed: bool,
}

impl Line {
    fn new(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line {
            label: label.into(),
            points: decimate(points.into_iter().filter(|p| p.1.is_finite()).collect()),
            color,
            width: 2,
            dashed: false,
        }
    }

    fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    fn thin(mut self) -> Self {
        self.width = 1;
        self
    }
}

struct Panel {
    title: String,
    y_desc: &'static str,
    lines: Vec<Line>,
    /// Integer-valued step plot with names for the values.
    categories: Option<Categories>,
}

/// The values of an integer-valued step plot and their names.
struct Categories(Vec<(i64, &'static str)>);

impl Categories {
    /// From the lowest value to one past the highest.
    fn range(&self) -> Range<i64> {
        let values = self.0.iter().map(|c| c.0);
        values.clone().min().unwrap_or(0)..values.max().map_or(1, |v| v + 1)
    }

    fn name(&self, value: i64) -> &'static str {
        self.0.iter().find(|c| c.0 == value).map_or("", |c| c.1)
    }
}

/// At most [`MAX_PLOT_POINTS`] points: the min and max of each bucket, in time order.
fn decimate(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if points.len() <= MAX_PLOT_POINTS {
        return points;
    }
    let bucket = points.len().div_ceil(MAX_PLOT_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_PLOT_POINTS + 2);
    for chunk in points.chunks(bucket) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        out.push(chunk[lo.min(hi)]);
        if lo != hi {
            out.push(chunk[lo.max(hi)]);
        }
    }
    out
}

/// A step plot of piecewise-constant values (held until the next sample, the last until
/// `t_end`).
fn steps(samples: impl IntoIterator<Item = (f64, f64)>, t_end: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (t, v) in samples {
        match out.last() {
            Some(&(_, prev)) if prev == v => continue,
            Some(&(_, prev)) => {
                out.push((t, prev));
                out.push((t, v));
            }
            None => out.push((t, v)),
        }
    }
    if let Some(&(t, v)) = out.last() {
        if t_end > t {
            out.push((t_end, v));
        }
    }
    out
}

/// The data range, padded, with room at the top for the legend.
fn y_range(lines: &[Line]) -> Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in lines.iter().flat_map(|l| &l.points) {
        lo = lo.min(p.1);
        hi = hi.max(p.1);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return -1.0..1.0;
    }
    let pad = if hi - lo > 1e-9 {
        0.06 * (hi - lo)
    } else {
        0.1 * lo.abs().max(0.1)
    };
    (lo - pad)..(hi + 8.0 * pad)
}

/// Decimals that tell apart ticks about a tenth of `span` apart.
fn tick_decimals(span: f64) -> usize {
    let step = span / 10.0;
    if step > 0.0 && step.is_finite() {
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        2
    }
}

fn draw_panel(area: &Area<'_>, panel: &Panel, x: Range<f64>, text: bool) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let y = match panel.categories.as_ref().map(Categories::range) {
        Some(r) => (r.start as f64 - 0.5)..(r.end as f64 - 0.5),
        None => y_range(&panel.lines),
    };
    let mut builder = ChartBuilder::on(area);
    builder.margin(12);
    if text {
        let y_area = if panel.categories.is_some() { 120 } else { 80 };
        let empty = panel.lines.iter().all(|l| l.points.is_empty());
        let title = if empty {
            format!("{} (no data)", panel.title)
        } else {
            panel.title.clone()
        };
        builder
            .caption(title, ("sans-serif", 20))
            .x_label_area_size(45)
            .y_label_area_size(y_area);
    }
    let mut chart = builder
        .build_cartesian_2d(x.clone(), y.clone())
        .map_err(|e| err(&e))?;
    {
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(RGBColor(235, 235, 235));
        if text {
            mesh.x_desc("sim time (s)")
                .y_desc(panel.y_desc)
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15));
        }
        let decimals = tick_decimals(y.end - y.start);
        let formatter = |v: &f64| match &panel.categories {
            Some(c) if (v - v.round()).abs() < 1e-6 => c.name(v.round() as i64).to_string(),
            Some(_) => String::new(),
            None => format!("{v:.decimals$}"),
        };
        if let Some(r) = panel.categories.as_ref().map(Categories::range) {
            mesh.y_labels(2 * (r.end - r.start) as usize + 1);
        }
        mesh.y_label_formatter(&formatter)
            .draw()
            .map_err(|e| err(&e))?;
    }
    if !text {
        // Without labels plotters draws no axes: frame the plot area.
        chart
            .plotting_area()
            .draw(&Rectangle::new(
                [(x.start, y.start), (x.end, y.end)],
                BLACK.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
    }
    for line in &panel.lines {
        let style = line.color.stroke_width(line.width);
        let anno = if line.dashed {
            chart
                .draw_series(DashedLineSeries::new(
                    line.points.iter().copied(),
                    8,
                    5,
                    style,
                ))
                .map_err(|e| err(&e))?
        } else {
            chart
                .draw_series(LineSeries::new(line.points.iter().copied(), style))
                .map_err(|e| err(&e))?
        };
        if !line.label.is_empty() {
            anno.label(line.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }
    if text && panel.lines.iter().any(|l| !l.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(&e))?;
    }
    Ok(())
}

fn draw_figure(
    path: &Path,
    run_title: Option<&str>,
    figure: &Figure,
    x: Range<f64>,
    text: bool,
) -> Result<(), ReportError> {
    let panels = &figure.panels;
    let title_h = if text { 40 } else { 0 };
    let title = match run_title {
        Some(t) => format!("{t}: {}", figure.title),
        None => figure.title.to_string(),
    };
    let height = title_h + figure.panel_height * panels.len() as u32;
    let mut buf = vec![0u8; (WIDTH * height * 3) as usize];
    let plot_err = |message: String| ReportError::Plot {
        path: path.to_path_buf(),
        message,
    };
    {
        let root = BitMapBackend::with_buffer(&mut buf, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
        let body = if text {
            root.titled(&title, ("sans-serif", 24))
                .map_err(|e| plot_err(e.to_string()))?
        } else {
            root.clone()
        };
        let areas = body.split_evenly((panels.len(), 1));
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel, x.clone(), text).map_err(plot_err)?;
        }
        root.present().map_err(|e| plot_err(e.to_string()))?;
    }
    write_png(path, &buf, WIDTH, height)
}

fn write_png(path: &Path, rgb: &[u8], width: u32, height: u32) -> Result<(), ReportError> {
    let file = File::create(path).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    let result = encoder.write_header().and_then(|mut w| {
        w.write_image_data(rgb)?;
        w.finish()
    });
    result.map_err(|e| ReportError::Write {
        path: path.to_path_buf(),
        source: io::Error::other(e),
    })
}

/// The aligned Kalman estimates: (t, forward and lateral velocity in the yaw-aligned frame,
/// yaw rate, height, roll, pitch).
fn aligned_estimates(report: &Report) -> Vec<(f64, [f64; 6])> {
    let Some(a) = report.alignment else {
        return Vec::new();
    };
    let t0 = report
        .estimator
        .as_ref()
        .map_or(f64::NEG_INFINITY, |e| e.aligned_at_s);
    report
        .data
        .estimates
        .iter()
        .filter(|e| e.kalman && s(e.t_us) >= t0)
        .map(|e| {
            let at = e.attitude;
            let v = rotate_z(-(at.yaw + a.yaw_rad), &a.vector(&e.v));
            (
                s(e.t_us),
                [v.x, v.y, at.yaw_rate, a.point(&e.p).z, at.roll, at.pitch],
            )
        })
        .collect()
}

/// One PNG: a title and panels stacked vertically, sharing the time axis.
struct Figure {
    file: &'static str,
    title: &'static str,
    panel_height: u32,
    panels: Vec<Panel>,
    /// The time axis, s, when not the whole run's.
    x: Option<Range<f64>>,
}

/// The plot files [`write_plots`] writes, in order.
pub(crate) const PLOT_FILES: [&str; 5] = [
    "velocity.png",
    "height.png",
    "attitude.png",
    "foot_forces.png",
    "modes.png",
];

/// The plot files [`write_plots`] writes after [`PLOT_FILES`] when the log has a manipulation
/// segment.
pub(crate) const MANIPULATION_PLOT_FILES: [&str; 2] = ["end_effector.png", "gripper.png"];

/// Draws the plots into `dir`; with `text = false` without any text (no font needed).
pub(crate) fn write_plots(
    report: &Report,
    dir: &Path,
    text: bool,
    progress: &mut dyn Progress,
) -> Result<Vec<PathBuf>, ReportError> {
    let d = &report.data;
    let t_start = d.truth.first().map_or(0.0, |x| s(x.t_us));
    let mut t_end = d.truth.last().map_or(1.0, |x| s(x.t_us));
    for t in [d.states.last().map(|x| x.0), d.status.last().map(|x| x.0)]
        .into_iter()
        .flatten()
    {
        t_end = t_end.max(s(t));
    }
    if t_end <= t_start {
        t_end = t_start + 1.0;
    }
    let mut figures = figures(report, t_start, t_end);
    debug_assert!(figures.iter().map(|f| f.file).eq(PLOT_FILES));
    figures.extend(manipulation_figures(report));
    debug_assert!(figures[PLOT_FILES.len()..]
        .iter()
        .map(|f| f.file)
        .all(|f| MANIPULATION_PLOT_FILES.contains(&f)));
    let mut files = Vec::new();
    for (k, figure) in figures.iter().enumerate() {
        progress.drawing(figure.file, k, figures.len());
        let path = dir.join(figure.file);
        let x = figure.x.clone().unwrap_or(t_start..t_end);
        draw_figure(&path, report.options.title.as_deref(), figure, x, text)?;
        files.push(path);
    }
    progress.drawing("", figures.len(), figures.len());
    Ok(files)
}

/// The figures of [`PLOT_FILES`] over sim time `t_start..t_end`.
fn figures(report: &Report, t_start: f64, t_end: f64) -> Vec<Figure> {
    let d = &report.data;
    let truth = |f: fn(&TruthSample) -> f64| -> Vec<(f64, f64)> {
        d.truth.iter().map(|p| (s(p.t_us), f(p))).collect()
    };
    let est = aligned_estimates(report);
    let est_line = |k: usize, scale: f64| -> Vec<(f64, f64)> {
        est.iter().map(|(t, v)| (*t, scale * v[k])).collect()
    };
    let cmd = |k: usize| steps(d.user.iter().map(|u| (s(u.0), u.1[k])), t_end);

    let velocity_panel = |title: &str, y_desc, k: usize, f: fn(&TruthSample) -> f64| Panel {
        title: title.to_string(),
        y_desc,
        lines: vec![
            Line::new("truth", BLUE_, truth(f)),
            Line::new("command", ORANGE, cmd(k)),
            Line::new("estimate", GREEN_, est_line(k, 1.0)).thin(),
        ],
        categories: None,
    };
    let velocity = Figure {
        file: "velocity.png",
        title: "Trunk velocity: truth vs command vs estimate (yaw-aligned body frame)",
        panel_height: 330,
        panels: vec![
            velocity_panel("Forward velocity", "vx (m/s)", 0, |p| p.v_fwd),
            velocity_panel("Lateral velocity", "vy (m/s)", 1, |p| p.v_lat),
            velocity_panel("Yaw rate", "yaw rate (rad/s)", 2, |p| p.attitude.yaw_rate),
        ],
        x: None,
    };

    let nominal = report.options.nominal_height_m;
    let height = Figure {
        file: "height.png",
        title: "Trunk height",
        panel_height: 480,
        panels: vec![Panel {
            title: format!("Trunk height (nominal {nominal:.3} m)"),
            y_desc: "height (m)",
            lines: vec![
                Line::new("truth", BLUE_, truth(|p| p.p.z)),
                Line::new("nominal", GRAY, vec![(t_start, nominal), (t_end, nominal)]).dashed(),
                Line::new("estimate", GREEN_, est_line(3, 1.0)).thin(),
            ],
            categories: None,
        }],
        x: None,
    };

    let angle_panel = |title: &str, y_desc, k: usize, f: fn(&TruthSample) -> f64| Panel {
        title: title.to_string(),
        y_desc,
        lines: vec![
            Line::new("truth", BLUE_, truth(f)),
            Line::new("estimate", GREEN_, est_line(k, 180.0 / PI)).thin(),
        ],
        categories: None,
    };
    let attitude = Figure {
        file: "attitude.png",
        title: "Trunk attitude",
        panel_height: 360,
        panels: vec![
            angle_panel("Roll", "roll (°)", 4, |p| p.attitude.roll.to_degrees()),
            angle_panel("Pitch", "pitch (°)", 5, |p| p.attitude.pitch.to_degrees()),
        ],
        x: None,
    };

    const FEET: [&str; 4] = [
        "Front right (FR)",
        "Front left (FL)",
        "Rear right (RR)",
        "Rear left (RL)",
    ];
    let sensor_used = d.states.iter().any(|x| x.2.iter().any(|f| *f != 0.0));
    let foot_panels: Vec<Panel> = (0..4)
        .map(|k| {
            let mut lines = vec![Line::new(
                "truth (sim contact)",
                BLUE_,
                d.truth.iter().map(|p| (s(p.t_us), p.fz[k])).collect(),
            )];
            if sensor_used {
                lines.push(
                    Line::new(
                        "foot sensor (robot state)",
                        RED_,
                        d.states.iter().map(|x| (s(x.0), x.2[k])).collect(),
                    )
                    .thin(),
                );
            }
            Panel {
                title: format!("{} vertical contact force", FEET[k]),
                y_desc: "Fz (N)",
                lines,
                categories: None,
            }
        })
        .collect();
    let foot_forces = Figure {
        file: "foot_forces.png",
        title: "Vertical contact force per foot",
        panel_height: 260,
        panels: foot_panels,
        x: None,
    };

    let mode_panel = |title: &str, y_desc, color, values: Vec<(f64, f64)>, names| Panel {
        title: title.to_string(),
        y_desc,
        lines: vec![Line::new("", color, steps(values, t_end))],
        categories: Some(Categories(names)),
    };
    let modes = Figure {
        file: "modes.png",
        title: "Modes: controller FSM state and robot-side mode",
        panel_height: 360,
        panels: vec![
            mode_panel(
                "Controller FSM state (LOCOMAN_STATUS)",
                "FSM state",
                PURPLE,
                d.status.iter().map(|x| (s(x.0), f64::from(x.1))).collect(),
                FsmId::ALL
                    .map(|state| (i64::from(state.code()), fsm_label(state)))
                    .to_vec(),
            ),
            mode_panel(
                "Robot-side mode (LOCOMAN_STATE)",
                "mode",
                RED_,
                d.states.iter().map(|x| (s(x.0), f64::from(x.1))).collect(),
                ROBOT_MODES
                    .map(|(code, name)| (i64::from(code), name))
                    .to_vec(),
            ),
        ],
        x: None,
    };
    vec![velocity, height, attitude, foot_forces, modes]
}

/// Whether an FSM state's end effector has a position task (single foot, single gripper, and
/// bimanual's grippers).
fn has_effector_task(state: i8) -> bool {
    matches!(
        FsmId::from_code(state),
        Some(
            FsmId::SingleFootManipulation
                | FsmId::SingleGripperManipulation
                | FsmId::BimanualManipulation
        )
    )
}

/// Whether an FSM state is a manipulation mode.
fn is_manipulation(state: i8) -> bool {
    matches!(
        FsmId::from_code(state),
        Some(
            FsmId::SingleFootManipulation
                | FsmId::SingleGripperManipulation
                | FsmId::BimanualManipulation
                | FsmId::LocoManipulation
        )
    )
}

/// One end effector over one manipulation segment: its position task's target, carried into
/// the simulator's world, and its true position, (s, world m).
#[derive(Debug, Clone)]
pub(crate) struct EffectorTrack {
    pub effector: Effector,
    pub target: Vec<(f64, Vector3<f64>)>,
    pub truth: Vec<(f64, Vector3<f64>)>,
}

/// Longest gap between two targets of one task that still counts as one track, µs (a foot's
/// task stops while its gripper's runs, and resumes for the foot's return).
const TRACK_GAP_US: i64 = 100_000;

/// The end effectors of every single-foot or single-gripper segment (loco-manipulation's end
/// effector holds an orientation; the position tasks of its trot are swing feet), one track per
/// stretch of time its position task runs. A mode's targets are in its estimator's world,
/// fixed through the segment: it is tied to the simulator's by the pose of the estimate and of
/// the truth at the segment's first kinematic estimate (where that estimator restarts, in the
/// Kalman filter's world at the filter's pose), else at its first estimate, and every target is
/// carried by that one rigid transform.
pub(crate) fn effector_tracks(report: &Report) -> Vec<EffectorTrack> {
    let d = &report.data;
    let mut tracks = Vec::new();
    for seg in report
        .segments
        .iter()
        .filter(|g| has_effector_task(g.state))
    {
        let span = Span::new(us(seg.start_s), us(seg.end_s));
        let targets = window(&d.effector_targets, span, |x| x.t_us);
        if targets.is_empty() {
            continue;
        }
        let estimates = window(&d.estimates, span, |x| x.t_us);
        let Some(e) = estimates
            .iter()
            .find(|e| e.kinematic)
            .or_else(|| estimates.first())
        else {
            continue;
        };
        let Some(i) = truth_at(&d.truth, e.t_us) else {
            continue;
        };
        let pose = |p: &Vector3<f64>, q: [f64; 4]| {
            Isometry3::from_parts(Translation3::from(*p), orientation(q))
        };
        let truth = &d.truth[i];
        let align = pose(&truth.p, truth.q) * pose(&e.p, e.q).inverse();
        let mut effectors: Vec<Effector> = Vec::new();
        for t in targets {
            if !effectors.contains(&t.effector) {
                effectors.push(t.effector);
            }
        }
        for effector in effectors {
            let mine: Vec<_> = targets.iter().filter(|t| t.effector == effector).collect();
            let mut start = 0;
            for k in 1..=mine.len() {
                if k < mine.len() && mine[k].t_us - mine[k - 1].t_us <= TRACK_GAP_US {
                    continue;
                }
                let run = &mine[start..k];
                start = k;
                let target = run
                    .iter()
                    .map(|t| (s(t.t_us), (align * Point3::from(t.x)).coords))
                    .collect();
                let runs = Span::new(run[0].t_us, run[run.len() - 1].t_us);
                let truth = window(&d.truth, runs, |x| x.t_us)
                    .iter()
                    .map(|x| (s(x.t_us), effector.position(x)))
                    .collect();
                tracks.push(EffectorTrack {
                    effector,
                    target,
                    truth,
                });
            }
        }
    }
    tracks
}

/// `end_effector.png` and `gripper.png`, when the log has a manipulation segment, over the
/// manipulation segments' time (half a second either side).
fn manipulation_figures(report: &Report) -> Vec<Figure> {
    let d = &report.data;
    let spans: Vec<(f64, f64)> = report
        .segments
        .iter()
        .filter(|g| is_manipulation(g.state))
        .map(|g| (g.start_s, g.end_s))
        .collect();
    let (Some(first), Some(last)) = (spans.first(), spans.last()) else {
        return Vec::new();
    };
    let x = (first.0 - 0.5)..(last.1 + 0.5).max(first.0 + 0.5);
    let tracks = effector_tracks(report);
    // The end effectors' time, where there is one.
    let track_times = tracks
        .iter()
        .flat_map(|t| [t.target.first(), t.target.last()])
        .flatten()
        .map(|p| p.0);
    let ee_x = match track_times.fold(None, |r: Option<(f64, f64)>, t| {
        Some(r.map_or((t, t), |(a, b)| (a.min(t), b.max(t))))
    }) {
        Some((a, b)) => (a - 0.5)..(b + 0.5),
        None => x.clone(),
    };
    // Truth and target colours of each end effector.
    let colours = |e: Effector| match e {
        Effector::Foot(Leg::FrontRight | Leg::RearRight) => (BLUE_, ORANGE),
        Effector::Foot(_) => (PURPLE, PINK),
        Effector::Gripper(Arm::Right) => (GREEN_, RED_),
        Effector::Gripper(Arm::Left) => (CYAN, BROWN),
    };
    let axis_panel = |k: usize, name: &str| {
        let mut lines = Vec::new();
        let mut labelled: Vec<Effector> = Vec::new();
        for track in &tracks {
            let first = !labelled.contains(&track.effector);
            labelled.push(track.effector);
            let label = |what: &str| {
                if first {
                    format!("{} {what}", track.effector.label())
                } else {
                    String::new()
                }
            };
            let (truth, target) = colours(track.effector);
            lines.push(Line::new(
                label("truth"),
                truth,
                track.truth.iter().map(|(t, p)| (*t, p[k])).collect(),
            ));
            lines.push(
                Line::new(
                    label("target"),
                    target,
                    track.target.iter().map(|(t, p)| (*t, p[k])).collect(),
                )
                .dashed(),
            );
        }
        Panel {
            title: format!("End effector {name}: target (WBIC x_des) vs truth"),
            y_desc: ["x (m)", "y (m)", "z (m)"][k],
            lines,
            categories: None,
        }
    };
    let end_effector = Figure {
        file: "end_effector.png",
        title: "End effectors of the manipulation modes (simulator world)",
        panel_height: 330,
        panels: vec![axis_panel(0, "x"), axis_panel(1, "y"), axis_panel(2, "z")],
        x: Some(ee_x),
    };
    let t_end = x.end;
    let gripper_panel = |a: Arm| {
        let k = a.index();
        Panel {
            title: format!("{} gripper opening", a.name()),
            y_desc: "opening (rad)",
            lines: vec![
                Line::new(
                    "truth (finger angle)",
                    BLUE_,
                    d.truth.iter().map(|p| (s(p.t_us), p.opening[k])).collect(),
                ),
                Line::new(
                    "commanded (joint_command_t)",
                    ORANGE,
                    steps(d.gripper_commands.iter().map(|c| (s(c.0), c.1[k])), t_end),
                )
                .dashed(),
                Line::new(
                    "measured (robot_state_t)",
                    GREEN_,
                    d.gripper_measured
                        .iter()
                        .map(|m| (s(m.0), m.1[k]))
                        .collect(),
                )
                .thin(),
            ],
            categories: None,
        }
    };
    let gripper = Figure {
        file: "gripper.png",
        title: "Gripper openings: commanded vs true",
        panel_height: 360,
        panels: vec![gripper_panel(Arm::Right), gripper_panel(Arm::Left)],
        x: Some(x),
    };
    vec![end_effector, gripper]
}

/// Short axis labels of the FSM states (their full names do not fit beside the plot).
fn fsm_label(state: FsmId) -> &'static str {
    match state {
        FsmId::Passive => "passive",
        FsmId::StandUp => "stand-up",
        FsmId::Stance => "stance",
        FsmId::Locomotion => "locomotion",
        FsmId::SingleFootManipulation => "foot manip.",
        FsmId::SingleGripperManipulation => "gripper manip.",
        FsmId::BimanualManipulation => "bimanual",
        FsmId::LocoManipulation => "loco-manip.",
        FsmId::Damping => "damping",
    }
}

/// The robot-side modes (`robot_state_t.MODE_*`) with their axis labels.
const ROBOT_MODES: [(i8, &str); 4] = [
    (robot_state_t::MODE_PASSIVE, "passive"),
    (robot_state_t::MODE_ARMED, "armed"),
    (robot_state_t::MODE_DAMPING, "damping"),
    (robot_state_t::MODE_ESTOP, "e-stop"),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes_and_bounds_the_point_count() {
        let mut pts: Vec<(f64, f64)> = (0..20_000).map(|i| (f64::from(i), 0.0)).collect();
        pts[12_345].1 = 9.0;
        pts[777].1 = -4.0;
        let d = decimate(pts);
        assert!(d.len() <= MAX_PLOT_POINTS + 2, "{}", d.len());
        assert!(d.contains(&(12_345.0, 9.0)) && d.contains(&(777.0, -4.0)));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

    /// The targets of a manipulation segment, in an estimator's world turned and moved against
    /// the truth's, land on the truth when carried by the pose of the estimate and the truth at
    /// the segment's first kinematic estimate (the Kalman estimates before it, in another
    /// world, are not used); a task that stops and resumes gives two tracks, the truth only
    /// while the task runs.
    #[test]
    fn end_effector_targets_are_carried_into_the_truth_world_by_the_first_kinematic_estimate() {
        use lcm::log::Writer;
        use locoman_types::channels;
        use locoman_types::locoman::{
            controller_status_t, estimator_state_t, sim_truth_t, wbic_debug_t,
        };
        use nalgebra::UnitQuaternion;

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("manipulation.lcmlog");
        let mut w = Writer::create(&path).unwrap();
        // The estimator's world in the truth's: X_WE.
        let x_we = Isometry3::from_parts(
            Translation3::new(0.4, -1.2, 0.03),
            UnitQuaternion::from_euler_angles(0.01, -0.02, 0.8),
        );
        let quat = |q: UnitQuaternion<f64>| [q.w, q.i, q.j, q.k];
        for k in 0..80_i64 {
            let t_us = 1_000_000 + 2_500 * k;
            let tf = k as f64 * 0.0025;
            // The trunk (truth) and its estimate in the estimator's world.
            let trunk = Isometry3::from_parts(
                Translation3::new(0.1 + 0.01 * tf, 0.02, 0.3),
                UnitQuaternion::from_euler_angles(0.0, 0.05, 0.2 + tf),
            );
            let est = x_we.inverse() * trunk;
            let target = Point3::new(0.3 + tf, -0.1, 0.05 - tf);
            let foot = Point3::new(0.2, -0.13 + tf, 0.06);
            let mut truth = sim_truth_t {
                utime: t_us,
                state_seq: k,
                position: trunk.translation.vector.into(),
                orientation: quat(trunk.rotation),
                ..Default::default()
            };
            truth.gripper_position[1] = (x_we * target).coords.into();
            truth.foot_position[0] = (x_we * foot).coords.into();
            w.write_message(t_us, channels::SIM_TRUTH, &truth).unwrap();
            let status = controller_status_t {
                utime: t_us,
                state_seq: k,
                fsm_state: controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION,
                ..Default::default()
            };
            w.write_message(t_us, channels::STATUS, &status).unwrap();
            // Kalman estimates, in a world off by a metre, before the kinematic ones.
            let kinematic = k >= 10;
            let off = if kinematic { 0.0 } else { 1.0 };
            let estimate = estimator_state_t {
                utime: t_us,
                state_seq: k,
                position: (est.translation.vector + Vector3::new(off, 0.0, 0.0)).into(),
                orientation: quat(est.rotation),
                estimator: if kinematic {
                    estimator_state_t::ESTIMATOR_KINEMATIC
                } else {
                    estimator_state_t::ESTIMATOR_KALMAN
                },
                ..Default::default()
            };
            w.write_message(t_us, channels::ESTIMATE, &estimate)
                .unwrap();
            // The foot's task stops for 125 ms (as while its gripper's runs).
            let foot_task = !(15..65).contains(&k);
            let mut names = vec!["FL_gripper_position", "torso_position"];
            let six = |p: Point3<f64>| [p.x, p.y, p.z, 0.0, 0.0, 0.0];
            let mut x_des = vec![six(target), [9.0; 6]];
            if foot_task {
                names.push("FR_foot_position");
                x_des.push(six(foot));
            }
            let n = names.len();
            let wbic = wbic_debug_t {
                utime: t_us,
                state_seq: k,
                num_tasks: n as i32,
                task_names: names.into_iter().map(String::from).collect(),
                task_dims: vec![3; n],
                x_des,
                x_act: vec![[0.0; 6]; n],
                xd_des: vec![[0.0; 6]; n],
                xd_act: vec![[0.0; 6]; n],
                xdd_cmd: vec![[0.0; 6]; n],
                ..Default::default()
            };
            w.write_message(t_us, channels::WBIC, &wbic).unwrap();
        }
        w.flush().unwrap();
        let report = crate::analyze(&path, &crate::ReportOptions::default()).unwrap();
        let tracks = effector_tracks(&report);
        let names: Vec<(String, usize)> = tracks
            .iter()
            .map(|t| (t.effector.label(), t.target.len()))
            .collect();
        let want = [("FL gripper", 80), ("FR foot", 15), ("FR foot", 15)];
        assert_eq!(names, want.map(|(n, k)| (n.to_owned(), k)));
        for track in &tracks {
            assert_eq!(track.truth.len(), track.target.len());
            let mut worst: f64 = 0.0;
            for (t, p) in &track.target {
                let truth = track
                    .truth
                    .iter()
                    .find(|x| x.0 == *t)
                    .expect("truth at the target's time");
                worst = worst.max((p - truth.1).norm());
            }
            assert!(worst < 1e-12, "{}: {worst:e} m", track.effector.label());
        }
    }

    #[test]
    fn steps_hold_each_value_until_the_next_change() {
        let s = steps([(0.0, 1.0), (1.0, 1.0), (2.0, 3.0)], 5.0);
        assert_eq!(s, vec![(0.0, 1.0), (2.0, 1.0), (2.0, 3.0), (5.0, 3.0)]);
    }
}
