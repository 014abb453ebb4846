//! A video of a recorded run: the poses come from the log (LOCOMAN_SIM_TRUTH for the trunk,
//! the grippers and the scene's objects; LOCOMAN_STATE for the joint angles, answered by the
//! truth's `state_seq`), the mode from LOCOMAN_STATUS; nothing is simulated or controlled
//! again. `locoman-replay` is the command; `scripts/run-sim.sh` runs it on every run's log.
//!
//! Frame `k` shows the last sample at or before `start + k / fps` (the samples come every
//! servo tick of the log, 2 ms in the simulator), so a video of `duration` seconds has
//! `round(duration × fps)` frames; each frame's time, mode, camera aim and the pixel the
//! trunk's origin projects to go into [`VideoSummary::frames`] (`locoman-replay` writes them
//! beside the video as JSON).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use lcm::log::Reader;
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, robot_state_t, sim_truth_t};
use locoman_types::modes::FsmId;
use serde::Serialize;

use crate::video::{FollowCamera, FrameRenderer, Overlay, Pose, VideoFormat, VideoWriter};
use crate::{MujocoBackend, Scene, SimConfig, SimError};

/// Why a log gives no video.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("cannot read {path}: {source}")]
    Log {
        path: PathBuf,
        #[source]
        source: lcm::log::Error,
    },
    #[error("{path} holds no LOCOMAN_SIM_TRUTH with its LOCOMAN_STATE: a video needs a log of a simulated run (locoman-sim, scripts/run-sim.sh)")]
    NoTruth { path: PathBuf },
    #[error("{0}")]
    Range(String),
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// One sample of the run: its sim time and where everything was.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub utime: i64,
    pub pose: Pose,
}

/// What a log holds for a video.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Truth samples with their robot state's joints, in time order.
    pub samples: Vec<Sample>,
    /// (utime, fsm_state, target_state) of each controller status, in time order.
    pub modes: Vec<(i64, i8, i8)>,
    /// Names of the scene's free bodies (from the truth).
    pub object_names: Vec<String>,
    /// Events that could not be decoded, and corrupt stretches skipped.
    pub skipped: u64,
    /// The log ends inside an event (a run that was cut off).
    pub truncated: bool,
}

impl Recording {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Recording, ReplayError> {
        let log_err = |source| ReplayError::Log {
            path: path.to_owned(),
            source,
        };
        let mut reader = Reader::open(path).map_err(log_err)?;
        let mut rec = Recording::default();
        // Joint angles by state seq until their truth comes (published right after the state).
        let mut joints: HashMap<i64, ([f64; 18], i64)> = HashMap::new();
        loop {
            let ev = match reader.read_event() {
                Ok(Some(ev)) => ev,
                Ok(None) => break,
                Err(lcm::log::Error::Truncated { .. }) => {
                    rec.truncated = true;
                    break;
                }
                Err(lcm::log::Error::Io(e)) => return Err(log_err(lcm::log::Error::Io(e))),
                Err(_) => {
                    rec.skipped += 1;
                    if !reader.resync().map_err(log_err)? {
                        break;
                    }
                    continue;
                }
            };
            match ev.channel.as_str() {
                channels::STATE => match ev.decode::<robot_state_t>() {
                    Ok(s) => {
                        joints.insert(s.seq, (s.q, s.utime));
                    }
                    Err(_) => rec.skipped += 1,
                },
                channels::SIM_TRUTH => match ev.decode::<sim_truth_t>() {
                    Ok(t) => {
                        let Some((q, _)) = joints.remove(&t.state_seq) else {
                            continue;
                        };
                        if rec.object_names.is_empty() {
                            rec.object_names = t.object_names.clone();
                        }
                        let objects = t
                            .object_position
                            .iter()
                            .zip(&t.object_orientation)
                            .map(|(p, r)| (*p, *r))
                            .collect();
                        rec.samples.push(Sample {
                            utime: t.utime,
                            pose: Pose {
                                trunk_position: t.position,
                                trunk_orientation: t.orientation,
                                q,
                                gripper_opening: t.gripper_opening,
                                objects,
                            },
                        });
                        // States whose truth never came are dropped as time moves on.
                        if joints.len() > 64 {
                            joints.retain(|_, (_, u)| *u >= t.utime);
                        }
                    }
                    Err(_) => rec.skipped += 1,
                },
                channels::STATUS => match ev.decode::<controller_status_t>() {
                    Ok(s) => rec.modes.push((s.utime, s.fsm_state, s.target_state)),
                    Err(_) => rec.skipped += 1,
                },
                _ => {}
            }
        }
        if rec.samples.is_empty() {
            return Err(ReplayError::NoTruth {
                path: path.to_owned(),
            });
        }
        rec.samples.sort_by_key(|s| s.utime);
        rec.modes.sort_by_key(|m| m.0);
        Ok(rec)
    }

    /// The sample period, µs: the most common gap between samples.
    pub fn period_us(&self) -> i64 {
        let mut gaps: HashMap<i64, usize> = HashMap::new();
        for w in self.samples.windows(2) {
            *gaps.entry(w[1].utime - w[0].utime).or_default() += 1;
        }
        gaps.into_iter()
            .filter(|(g, _)| *g > 0)
            .max_by_key(|&(g, n)| (n, -g))
            .map_or(2000, |(g, _)| g)
    }

    /// First sample's time and the end of the last sample's period, µs.
    pub fn span_us(&self) -> (i64, i64) {
        let first = self.samples.first().map_or(0, |s| s.utime);
        let last = self.samples.last().map_or(0, |s| s.utime);
        (first, last + self.period_us())
    }

    /// The scene the run had, from its objects' names.
    pub fn scene(&self) -> Scene {
        if self.object_names.iter().any(|n| n == "cube") {
            Scene::Cube
        } else {
            Scene::Flat
        }
    }

    /// The last sample at or before `utime` (the first one before the first).
    pub fn sample_at(&self, utime: i64) -> &Sample {
        let k = self.samples.partition_point(|s| s.utime <= utime);
        &self.samples[k.saturating_sub(1)]
    }

    /// The controller's mode at `utime`, e.g. `LOCOMOTION` or `STANCE → LOCOMOTION`; `—`
    /// before its first status.
    pub fn mode_at(&self, utime: i64) -> String {
        let k = self.modes.partition_point(|m| m.0 <= utime);
        match k.checked_sub(1).map(|k| self.modes[k]) {
            None => "—".to_owned(),
            Some((_, fsm, target)) if target != fsm => {
                format!("{} → {}", FsmId::name_of(fsm), FsmId::name_of(target))
            }
            Some((_, fsm, _)) => FsmId::name_of(fsm).to_owned(),
        }
    }
}

/// What to render.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    pub format: VideoFormat,
    /// Start and end, s of sim time (default: the whole log).
    pub from_s: Option<f64>,
    pub to_s: Option<f64>,
    /// The overlay's TrueType font (none: no overlay).
    pub font: Option<PathBuf>,
    /// Shadows under the robot: clearer steps, twice the rendering time (default off).
    pub shadows: bool,
}

impl Default for ReplayOptions {
    fn default() -> ReplayOptions {
        ReplayOptions {
            format: VideoFormat {
                fps: 30,
                width: 640,
                height: 360,
            },
            from_s: None,
            to_s: None,
            font: None,
            shadows: false,
        }
    }
}

/// One frame of a video as rendered.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameInfo {
    pub index: u32,
    /// The frame's time and that of the sample it shows, s of sim time.
    pub time_s: f64,
    pub sample_time_s: f64,
    pub mode: String,
    /// The camera's aim, m, world frame.
    pub lookat: [f64; 3],
    /// The trunk origin in the sample, m, and the pixel (column, row) it projects to.
    pub trunk_position: [f64; 3],
    pub trunk_pixel: Option<[f64; 2]>,
}

/// What was rendered.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VideoSummary {
    pub path: PathBuf,
    pub fps: u32,
    pub width: u32,
    pub height: u32,
    pub frames: u32,
    /// First frame's time and the video's length, s.
    pub start_s: f64,
    pub duration_s: f64,
    /// Wall time spent: rendering (posing, drawing, overlay; summed over the rendering
    /// threads) and all of it (with encoding).
    pub render_s: f64,
    pub wall_s: f64,
    /// How many threads rendered.
    pub render_threads: usize,
    pub camera: CameraSetup,
    pub frame: Vec<FrameInfo>,
}

/// The follow camera's fixed part, as it was.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraSetup {
    pub distance: f64,
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    pub aim_height: f64,
    pub lag_s: f64,
    pub fovy_deg: f64,
}

/// One frame to render: its time, the sample it shows, the mode, the camera.
struct Job<'a> {
    t: i64,
    sample: &'a Sample,
    mode: String,
    camera: FollowCamera,
}

/// A rendered frame, the trunk's pixel in it, the rendering's wall time.
struct Rendered {
    rgb: Vec<u8>,
    trunk_pixel: Option<[f64; 2]>,
    seconds: f64,
}

/// The frames of `rec` between the options' times: (first frame's time µs, count).
pub fn frame_plan(rec: &Recording, opts: &ReplayOptions) -> Result<(i64, u32), ReplayError> {
    let (first, end) = rec.span_us();
    let us = |s: f64| (s * 1e6).round() as i64;
    let start = opts.from_s.map_or(first, us);
    let stop = opts.to_s.map_or(end, us);
    for (name, v) in [("--from", opts.from_s), ("--to", opts.to_s)] {
        if v.is_some_and(|v| !v.is_finite() || v < 0.0) {
            return Err(ReplayError::Range(format!("{name} must be a time ≥ 0 s")));
        }
    }
    if start < first || stop > end || stop <= start {
        return Err(ReplayError::Range(format!(
            "the log covers {:.3} to {:.3} s of sim time; asked {:.3} to {:.3} s",
            first as f64 / 1e6,
            end as f64 / 1e6,
            start as f64 / 1e6,
            stop as f64 / 1e6
        )));
    }
    let frames = ((stop - start) as f64 * f64::from(opts.format.fps) / 1e6).round();
    if frames < 1.0 {
        return Err(ReplayError::Range("shorter than one frame".into()));
    }
    Ok((start, frames.min(f64::from(u32::MAX)) as u32))
}

/// The time of frame `k`, µs.
pub fn frame_time_us(start_us: i64, k: u32, fps: u32) -> i64 {
    start_us + (f64::from(k) * 1e6 / f64::from(fps)).round() as i64
}

/// Renders `rec` into `out` (the container from its extension); `progress(done, total)` after
/// each frame.
pub fn render_video(
    rec: &Recording,
    out: &Path,
    opts: &ReplayOptions,
    mut progress: impl FnMut(u32, u32),
) -> Result<VideoSummary, ReplayError> {
    let started = Instant::now();
    opts.format.validate()?;
    let (start, frames) = frame_plan(rec, opts)?;
    let fps = opts.format.fps;
    let config = SimConfig {
        scene: rec.scene(),
        ..SimConfig::ideal()
    };
    let fovy_deg = f64::from(
        MujocoBackend::new(config.clone())?
            .model()
            .vis()
            .global
            .fovy,
    );
    let overlay = opts
        .font
        .as_deref()
        .map(|f| Overlay::new(f, (opts.format.height as f32 / 20.0).clamp(10.0, 48.0)))
        .transpose()?;
    let mut writer = VideoWriter::create(out, opts.format, frames)?;

    // The frames' samples, modes and camera aims, in order (the camera's lag runs through them).
    let mut camera = FollowCamera::new(rec.sample_at(start).pose.trunk_position);
    let jobs: Vec<Job> = (0..frames)
        .map(|k| {
            let t = frame_time_us(start, k, fps);
            let sample = rec.sample_at(t);
            if k > 0 {
                camera.follow(sample.pose.trunk_position, 1.0 / f64::from(fps));
            }
            Job {
                t,
                sample,
                mode: rec.mode_at(t),
                camera: camera.clone(),
            }
        })
        .collect();

    // Rendering threads, each with its own GL context, take every `workers`-th frame; this
    // thread writes them in order. Software rendering gains about 1.6× from two.
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 4);
    let mut infos = Vec::with_capacity(frames as usize);
    let mut render_s = 0.0;
    std::thread::scope(|scope| -> Result<(), ReplayError> {
        let mut done = Vec::with_capacity(workers);
        for w in 0..workers {
            let (tx, rx) = std::sync::mpsc::sync_channel::<Result<Rendered, ReplayError>>(2);
            let (jobs, config, overlay) = (&jobs, &config, overlay.as_ref());
            scope.spawn(move || {
                let mut renderer = match MujocoBackend::new(config.clone()).and_then(|b| {
                    FrameRenderer::new(&b, opts.format.width, opts.format.height, opts.shadows)
                }) {
                    Ok(r) => r,
                    Err(e) => {
                        let _ = tx.send(Err(e.into()));
                        return;
                    }
                };
                for job in jobs.iter().skip(w).step_by(workers) {
                    let r0 = Instant::now();
                    let rendered = renderer
                        .render(&job.sample.pose, &job.camera.camera())
                        .map(|rgb| rgb.to_vec())
                        .map(|mut rgb| {
                            if let Some(o) = overlay {
                                let text = format!("{:7.2} s   {}", job.t as f64 / 1e6, job.mode);
                                o.draw(&mut rgb, opts.format.width, &text);
                            }
                            Rendered {
                                rgb,
                                trunk_pixel: renderer.project(job.sample.pose.trunk_position),
                                seconds: r0.elapsed().as_secs_f64(),
                            }
                        })
                        .map_err(ReplayError::from);
                    let failed = rendered.is_err();
                    // The writer gone (it failed) or this frame failed: this thread is done.
                    if tx.send(rendered).is_err() || failed {
                        return;
                    }
                }
            });
            done.push(rx);
        }
        for (k, job) in jobs.iter().enumerate() {
            let rendered = done[k % workers].recv().map_err(|_| {
                ReplayError::Range(format!("a rendering thread ended before frame {k}"))
            })??;
            render_s += rendered.seconds;
            writer.write_frame(&rendered.rgb)?;
            infos.push(FrameInfo {
                index: k as u32,
                time_s: job.t as f64 / 1e6,
                sample_time_s: job.sample.utime as f64 / 1e6,
                mode: job.mode.clone(),
                lookat: job.camera.lookat(),
                trunk_position: job.sample.pose.trunk_position,
                trunk_pixel: rendered.trunk_pixel,
            });
            progress(k as u32 + 1, frames);
        }
        Ok(())
    })?;
    let written = writer.finish()?;
    Ok(VideoSummary {
        path: out.to_owned(),
        fps,
        width: opts.format.width,
        height: opts.format.height,
        frames: written as u32,
        start_s: start as f64 / 1e6,
        duration_s: f64::from(frames) / f64::from(fps),
        render_s,
        wall_s: started.elapsed().as_secs_f64(),
        render_threads: workers,
        camera: CameraSetup {
            distance: camera.distance,
            azimuth_deg: camera.azimuth,
            elevation_deg: camera.elevation,
            aim_height: camera.height,
            lag_s: FollowCamera::LAG_S,
            fovy_deg,
        },
        frame: infos,
    })
}
