//! The video of a run (locoman_sim::replay, what `locoman-replay` and `scripts/run-sim.sh`
//! make): a closed-loop run with the realistic sensor profile is recorded, its video rendered
//! from the log and encoded by ffmpeg, then read back: its frame count against duration × rate,
//! and decoded frames against the simulator truth of the log, projected here with a pinhole
//! camera of our own (not the renderer's): the robot must be where the truth puts it, nowhere
//! else, and each frame must show its own time, not a neighbour's.

use std::path::{Path, PathBuf};
use std::process::Command;

use locoman_sim::replay::{render_video, Recording, ReplayOptions, VideoSummary};
use locoman_sim::video::{FrameRenderer, VideoFormat};
use locoman_sim::{MujocoBackend, SimConfig};
use locoman_tests::closed_loop::ClosedLoop;
use locoman_types::channels;
use locoman_types::locoman::sim_truth_t;
use mujoco_rs::prelude::{MjtCamera, MjvCamera};

/// Stand up, trot at 0.3 m/s from 3 to 5 s, stance: 6 s.
const SCENARIO: &str = "[[step]]\nat = 0\nmode = \"stance\"\n\
                        [[step]]\nat = 3\nmode = \"locomotion\"\nvelocity = [0.3, 0, 0]\n\
                        [[step]]\nat = 5\nvelocity = [0, 0, 0]\n[[step]]\nat = 5.5\nmode = \"stance\"\n";
const DURATION_S: f64 = 6.0;
const FORMAT: VideoFormat = VideoFormat {
    fps: 30,
    width: 640,
    height: 360,
};

fn dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("video");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The frame count ffprobe reads from the file.
fn counted_frames(video: &Path) -> u64 {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=nb_read_frames", "-of", "csv=p=0"])
        .arg(video)
        .output()
        .expect("ffprobe (scripts/setup.sh installs ffmpeg)");
    assert!(
        out.status.success(),
        "ffprobe: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().parse().unwrap()
}

/// Frame `k` of the video, decoded to RGB.
fn decoded_frame(video: &Path, k: u32) -> Vec<u8> {
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(video)
        .args(["-vf", &format!("select=eq(n\\,{k})"), "-frames:v", "1"])
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .expect("ffmpeg");
    assert!(
        out.status.success(),
        "ffmpeg: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        out.stdout.len(),
        (FORMAT.width * FORMAT.height * 3) as usize,
        "frame {k}"
    );
    out.stdout
}

/// The truth samples of the log, in time order (read here, not through the replay code).
fn truth(log: &Path) -> Vec<sim_truth_t> {
    let mut out: Vec<sim_truth_t> = lcm::log::Reader::open(log)
        .unwrap()
        .filter_map(|ev| ev.ok())
        .filter(|ev| ev.channel == channels::SIM_TRUTH)
        .map(|ev| ev.decode::<sim_truth_t>().unwrap())
        .collect();
    out.sort_by_key(|t| t.utime);
    out
}

fn truth_at(samples: &[sim_truth_t], utime: i64) -> &sim_truth_t {
    let k = samples.partition_point(|t| t.utime <= utime);
    &samples[k.saturating_sub(1)]
}

/// A pinhole camera as MuJoCo's free camera places it: looking at `lookat` from `distance`
/// along azimuth/elevation, vertical field of view `fovy_deg`. The pixel of `p`.
fn project(summary: &VideoSummary, lookat: [f64; 3], p: [f64; 3]) -> [f64; 2] {
    let (az, el) = (
        summary.camera.azimuth_deg.to_radians(),
        summary.camera.elevation_deg.to_radians(),
    );
    let forward = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
    let up = [-el.sin() * az.cos(), -el.sin() * az.sin(), el.cos()];
    let right = [
        forward[1] * up[2] - forward[2] * up[1],
        forward[2] * up[0] - forward[0] * up[2],
        forward[0] * up[1] - forward[1] * up[0],
    ];
    let eye: Vec<f64> = (0..3)
        .map(|k| lookat[k] - summary.camera.distance * forward[k])
        .collect();
    let d: Vec<f64> = (0..3).map(|k| p[k] - eye[k]).collect();
    let dot = |a: &[f64], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let depth = dot(&d, &forward);
    let t = (summary.camera.fovy_deg.to_radians() / 2.0).tan();
    let aspect = f64::from(summary.width) / f64::from(summary.height);
    let x = dot(&d, &right) / depth / (t * aspect);
    let y = dot(&d, &up) / depth / t;
    [
        (1.0 + x) * f64::from(summary.width) / 2.0,
        (1.0 - y) * f64::from(summary.height) / 2.0,
    ]
}

fn camera(summary: &VideoSummary, lookat: [f64; 3]) -> MjvCamera {
    MjvCamera {
        type_: MjtCamera::mjCAMERA_FREE as i32,
        fixedcamid: -1,
        trackbodyid: -1,
        lookat,
        distance: summary.camera.distance,
        azimuth: summary.camera.azimuth_deg,
        elevation: summary.camera.elevation_deg,
        orthographic: 0,
    }
}

/// Mean absolute difference of two frames, per channel value.
fn difference(a: &[u8], b: &[u8]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum::<f64>()
        / a.len() as f64
}

/// The share of the pixels within `r` of `at` that differ from the background by more than
/// `threshold` (sum over the channels): how much of that window is robot.
fn robot_share(frame: &[u8], background: &[u8], at: [f64; 2], r: i64, threshold: u32) -> f64 {
    let (w, h) = (i64::from(FORMAT.width), i64::from(FORMAT.height));
    let (cx, cy) = (at[0].floor() as i64, at[1].floor() as i64);
    let (mut robot, mut all) = (0u32, 0u32);
    for y in (cy - r).max(0)..=(cy + r).min(h - 1) {
        for x in (cx - r).max(0)..=(cx + r).min(w - 1) {
            let i = ((y * w + x) * 3) as usize;
            let d: u32 = (0..3)
                .map(|c| u32::from(frame[i + c].abs_diff(background[i + c])))
                .sum();
            all += 1;
            robot += u32::from(d > threshold);
        }
    }
    f64::from(robot) / f64::from(all.max(1))
}

#[test]
fn the_video_of_a_run_shows_the_robot_where_the_truth_has_it() {
    let log = dir().join("run.lcmlog");
    let outcome = ClosedLoop::new(
        "udpm://239.255.76.67:7791?ttl=0",
        SCENARIO,
        DURATION_S,
        &log,
    )
    .run_in_process();
    assert!(outcome.robot.states_published > 0);

    let rec = Recording::read(&log).unwrap();
    let video = dir().join("video.mp4");
    let opts = ReplayOptions {
        format: FORMAT,
        font: locoman_report::find_font(),
        ..ReplayOptions::default()
    };
    let summary = render_video(&rec, &video, &opts, |_, _| {}).unwrap();
    println!(
        "{} frames in {:.1} s ({:.1} ms a frame, {} rendering threads)",
        summary.frames,
        summary.wall_s,
        1e3 * summary.wall_s / f64::from(summary.frames),
        summary.render_threads
    );
    // Duration × rate, in the summary and in the file.
    let expected = (DURATION_S * f64::from(FORMAT.fps)).round() as u64;
    assert_eq!(u64::from(summary.frames), expected);
    assert_eq!(counted_frames(&video), expected);
    assert_eq!(summary.frame.len() as u64, expected);
    for (k, f) in summary.frame.iter().enumerate() {
        assert!(
            (f.time_s - k as f64 / f64::from(FORMAT.fps)).abs() < 1e-6,
            "frame {k} at {}",
            f.time_s
        );
        assert!(
            f.sample_time_s <= f.time_s + 1e-9 && f.time_s - f.sample_time_s < 0.0025,
            "frame {k}"
        );
    }
    // The mode overlay follows the controller: stand-up first, trotting at 4 s.
    assert_eq!(summary.frame[(4.0 * 30.0) as usize].mode, "LOCOMOTION");

    let samples = truth(&log);
    let backend = MujocoBackend::new(SimConfig::ideal()).unwrap();
    let mut renderer = FrameRenderer::new(&backend, FORMAT.width, FORMAT.height, false).unwrap();
    // Lying at the start, rising, standing, trotting, standing again.
    for t in [0.5, 1.2, 2.5, 4.0, 5.8] {
        let k = (t * f64::from(FORMAT.fps)).round() as u32;
        let info = &summary.frame[k as usize];
        let frame = decoded_frame(&video, k);
        let at = truth_at(&samples, (info.time_s * 1e6).round() as i64);
        let pixel = project(&summary, info.lookat, at.position);

        renderer.show_robot(false);
        let pose = &rec.sample_at(at.utime).pose;
        let background = renderer
            .render(pose, &camera(&summary, info.lookat))
            .unwrap()
            .to_vec();
        renderer.show_robot(true);
        // The trunk is where the truth projects: its window is robot; 0.45 m above it, and
        // 0.5 m to its left in the picture, is the scene behind.
        let here = robot_share(&frame, &background, pixel, 4, 60);
        let az = summary.camera.azimuth_deg.to_radians();
        let p = at.position;
        let away = [
            [p[0], p[1], p[2] + 0.45],
            [p[0] - 0.5 * az.sin(), p[1] + 0.5 * az.cos(), p[2]],
        ];
        let there = away
            .iter()
            .map(|&q| {
                robot_share(
                    &frame,
                    &background,
                    project(&summary, info.lookat, q),
                    4,
                    60,
                )
            })
            .fold(0.0, f64::max);
        println!(
            "t {t:.1} s (frame {k}): trunk at ({:.3}, {:.3}, {:.3}) m -> pixel ({:.1}, {:.1}); robot share {here:.2} there, {there:.2} away from it",
            p[0], p[1], p[2], pixel[0], pixel[1]
        );
        assert!(
            here > 0.8,
            "frame {k}: the trunk's window is {here:.2} robot"
        );
        assert!(
            there < 0.1,
            "frame {k}: away from the trunk is {there:.2} robot"
        );

        // Each frame is its own time's: the renders of the neighbouring frames' samples match it
        // worse while the robot moves (rising, trotting).
        if t == 1.2 || t == 4.0 {
            let mut best = (f64::INFINITY, 0i64);
            let mut all = Vec::new();
            for dk in -3i64..=3 {
                let tk = ((info.time_s + dk as f64 / f64::from(FORMAT.fps)) * 1e6).round() as i64;
                let pose = &rec.sample_at(tk).pose;
                let mut ours = renderer
                    .render(pose, &camera(&summary, info.lookat))
                    .unwrap()
                    .to_vec();
                if let Some(font) = &opts.font {
                    // The same overlay as the video's, so that it does not decide.
                    let overlay = locoman_sim::video::Overlay::new(font, 18.0).unwrap();
                    overlay.draw(
                        &mut ours,
                        FORMAT.width,
                        &format!("{:7.2} s   {}", info.time_s, info.mode),
                    );
                }
                let d = difference(&frame, &ours);
                all.push(format!("{dk:+}: {d:.2}"));
                if d < best.0 {
                    best = (d, dk);
                }
            }
            println!(
                "  difference to the renders of frames k-3 ..= k+3: {}",
                all.join(", ")
            );
            assert_eq!(
                best.1,
                0,
                "frame {k} looks most like frame {}",
                i64::from(k) + best.1
            );
        }
    }
}
