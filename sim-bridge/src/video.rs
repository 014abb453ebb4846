//! Videos of the simulated robot: frames rendered offscreen (the same EGL renderer as
//! [`crate::snapshot()`]) from a camera that follows the trunk, the sim time and the controller
//! mode written over them, and an encoder they are streamed into.
//!
//! - [`FrameRenderer`]: poses the robot and the scene's objects ([`Pose`]) in its own copy of
//!   the model and renders an RGB frame; [`FrameRenderer::project`] gives the pixel a world
//!   point lands on in the last frame (the test of a video compares the robot it shows with
//!   the projected simulator truth).
//! - [`FollowCamera`]: looks at the trunk from a fixed direction and distance; its aim follows
//!   the trunk horizontally with a first-order lag (time constant [`FollowCamera::LAG_S`]), at a
//!   fixed height, so the picture is calm while the robot trots and the robot's own motion
//!   (height, sway) stays visible.
//! - [`Overlay`]: a line of text in a box at the top left, drawn with a TrueType font through
//!   `ab_glyph` (the report's font; without one, no text and a warning).
//! - [`VideoWriter`]: MP4 (H.264) or WebM (VP9) through the `ffmpeg` program, frames piped to
//!   it raw; where there is no `ffmpeg`, an animated PNG written here (the `png` crate).
//!
//! `locoman-replay` ([`crate::replay`]) renders a video from a recorded log of a run;
//! `scripts/run-sim.sh` runs it on every run's log.

use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use ab_glyph::{Font, FontVec, PxScale, ScaleFont};
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::{png, MjRenderer};

use crate::{snapshot, MujocoBackend, SimError};

/// The geom group of the robot's visible geoms in a [`FrameRenderer`]'s model.
const ROBOT_GROUP: usize = 2;

/// Where everything of the robot and the scene is, for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Trunk origin, m, world frame.
    pub trunk_position: [f64; 3],
    /// Trunk orientation, body to world (w, x, y, z).
    pub trunk_orientation: [f64; 4],
    /// Joint angles, rad, in message order (legs FR FL RR RL, then the arms).
    pub q: [f64; 18],
    /// Gripper openings, rad, right then left.
    pub gripper_opening: [f64; 2],
    /// The scene's free bodies in model order: position, m, and orientation (w, x, y, z).
    pub objects: Vec<([f64; 3], [f64; 4])>,
}

/// Renders frames of the robot in given poses, `width` × `height` pixels, in its own copy of
/// the model with the snapshot's colours by part.
pub struct FrameRenderer {
    data: MjData<Box<MjModel>>,
    renderer: MjRenderer,
    qpos_adr: [usize; 18],
    finger_qpos_adr: [usize; 2],
    object_qpos_adr: Vec<usize>,
    width: u32,
    height: u32,
    fovy_deg: f64,
}

impl std::fmt::Debug for FrameRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameRenderer")
            .field("width", &self.width)
            .field("height", &self.height)
            .finish_non_exhaustive()
    }
}

impl FrameRenderer {
    /// A renderer of `backend`'s model (its robot and scene; its state is not used), with the
    /// light casting shadows or not.
    pub fn new(
        backend: &MujocoBackend,
        width: u32,
        height: u32,
        shadows: bool,
    ) -> Result<FrameRenderer, SimError> {
        check_size(width, height)?;
        let mut model = snapshot::coloured_model(backend);
        let global = &mut model.vis_mut().global;
        global.offwidth = i32::try_from(width).unwrap_or(i32::MAX);
        global.offheight = i32::try_from(height).unwrap_or(i32::MAX);
        let fovy_deg = f64::from(global.fovy);
        // Software rendering (Mesa's llvmpipe where there is no GPU) spends most of a frame on
        // multisampling and shadows (640x360 on 2 cores: 41 ms a frame with MuJoCo's defaults,
        // 19 ms without multisampling and with a 1024² shadow map, 8 ms without shadows).
        let quality = &mut model.vis_mut().quality;
        quality.shadowsize = quality.shadowsize.min(1024);
        quality.offsamples = 0;
        if !shadows {
            model.light_castshadow_mut().fill(false);
        }
        let index = backend.index();
        let robot_geoms: Vec<usize> = (0..model.ffi().ngeom as usize)
            .filter(|&g| {
                let body = model.geom_bodyid()[g] as usize;
                body != 0 && index.is_robot_body(&model, body)
            })
            .collect();
        // The robot's visible geoms in a group of their own, so that a frame can leave them out
        // (MuJoCo shows groups 0 to 2 by default).
        for g in 0..model.ffi().ngeom as usize {
            let visible = (0..=2).contains(&model.geom_group()[g]);
            if robot_geoms.contains(&g) && visible {
                model.geom_group_mut()[g] = ROBOT_GROUP as i32;
            } else if model.geom_group()[g] == ROBOT_GROUP as i32 {
                model.geom_group_mut()[g] = 0;
            }
        }
        let renderer = MjRenderer::builder()
            .width(width)
            .height(height)
            .build(&model)
            .map_err(|e| render_error("cannot create the offscreen renderer (EGL)", &e))?;
        let data = MjData::new(Box::new(model));
        Ok(FrameRenderer {
            qpos_adr: index.qpos_adr,
            finger_qpos_adr: index.finger_qpos_adr,
            object_qpos_adr: index.objects.iter().map(|o| o.qpos_adr).collect(),
            data,
            renderer,
            width,
            height,
            fovy_deg,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// The vertical field of view, degrees (the model's `visual/global/fovy`).
    pub fn fovy_deg(&self) -> f64 {
        self.fovy_deg
    }

    /// Draws the robot (`true`, the default) or leaves it out, showing only the scene behind it.
    pub fn show_robot(&mut self, show: bool) {
        self.renderer.opts_mut().geomgroup[ROBOT_GROUP] = u8::from(show);
    }

    /// Renders `pose` seen from `camera`; the frame is RGB, `width * height * 3` bytes, rows from
    /// the top.
    pub fn render(&mut self, pose: &Pose, camera: &MjvCamera) -> Result<&[u8], SimError> {
        let qpos = self.data.qpos_mut();
        qpos[..3].copy_from_slice(&pose.trunk_position);
        qpos[3..7].copy_from_slice(&pose.trunk_orientation);
        for (k, &adr) in self.qpos_adr.iter().enumerate() {
            qpos[adr] = pose.q[k];
        }
        for (g, &adr) in self.finger_qpos_adr.iter().enumerate() {
            qpos[adr] = pose.gripper_opening[g];
        }
        for (&adr, (p, r)) in self.object_qpos_adr.iter().zip(&pose.objects) {
            qpos[adr..adr + 3].copy_from_slice(p);
            qpos[adr + 3..adr + 7].copy_from_slice(r);
        }
        self.data.forward();
        self.renderer.set_camera(camera.clone());
        self.renderer
            .sync_data(&mut self.data)
            .map_err(|e| render_error("cannot update the scene", &e))?;
        self.renderer
            .render()
            .map_err(|e| render_error("cannot render", &e))?;
        self.renderer.rgb_flat().ok_or_else(|| SimError::Render {
            message: "the renderer gave no RGB image".into(),
        })
    }

    /// The pixel (column, row; from the top left, pixel centres at +0.5) at which `point`
    /// (world frame, m) appears in the last frame rendered, or `None` behind the camera.
    pub fn project(&self, point: [f64; 3]) -> Option<[f64; 2]> {
        let cam = &self.renderer.scene().ffi().camera[0];
        let v =
            |a: [f32; 3]| nalgebra::Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
        let (pos, forward, up) = (v(cam.pos), v(cam.forward), v(cam.up));
        let right = forward.cross(&up);
        let d = nalgebra::Vector3::from(point) - pos;
        let depth = d.dot(&forward);
        if depth <= 1e-6 {
            return None;
        }
        let tan_half = (self.fovy_deg.to_radians() / 2.0).tan();
        let aspect = f64::from(self.width) / f64::from(self.height);
        let x = d.dot(&right) / depth / (tan_half * aspect);
        let y = d.dot(&up) / depth / tan_half;
        Some([
            (1.0 + x) * f64::from(self.width) / 2.0,
            (1.0 - y) * f64::from(self.height) / 2.0,
        ])
    }
}

fn render_error(what: &str, e: &dyn std::fmt::Debug) -> SimError {
    SimError::Render {
        message: format!("{what}: {e:?}"),
    }
}

/// Frame sizes: both sides even (the video encoders subsample colour by 2) and at most 4096.
fn check_size(width: u32, height: u32) -> Result<(), SimError> {
    if width < 16
        || height < 16
        || width > 4096
        || height > 4096
        || width % 2 == 1
        || height % 2 == 1
    {
        return Err(SimError::Render {
            message: format!(
                "frame size {width}x{height}: each side must be even, 16 to 4096 pixels"
            ),
        });
    }
    Ok(())
}

/// A camera that follows the trunk: a fixed direction (azimuth, elevation) and distance from
/// its aim, the aim following the trunk's horizontal position with a first-order lag at a fixed
/// height.
#[derive(Debug, Clone, PartialEq)]
pub struct FollowCamera {
    aim: [f64; 2],
    /// The aim's height, m.
    pub height: f64,
    /// Distance from the aim, m.
    pub distance: f64,
    /// Direction, degrees (MuJoCo's free camera: azimuth about z, elevation below 0 looks down).
    pub azimuth: f64,
    pub elevation: f64,
}

impl FollowCamera {
    /// Time constant of the aim's lag, s.
    pub const LAG_S: f64 = 0.5;

    /// Aimed at `trunk` (its horizontal position) from the front left, a little above.
    pub fn new(trunk: [f64; 3]) -> FollowCamera {
        FollowCamera {
            aim: [trunk[0], trunk[1]],
            height: 0.2,
            distance: 1.6,
            azimuth: 135.0,
            elevation: -18.0,
        }
    }

    /// Moves the aim towards `trunk` over `dt_s` seconds.
    pub fn follow(&mut self, trunk: [f64; 3], dt_s: f64) {
        let a = 1.0 - (-dt_s.max(0.0) / Self::LAG_S).exp();
        for (aim, t) in self.aim.iter_mut().zip(trunk) {
            *aim += a * (t - *aim);
        }
    }

    /// The point the camera looks at, m, world frame.
    pub fn lookat(&self) -> [f64; 3] {
        [self.aim[0], self.aim[1], self.height]
    }

    /// The MuJoCo camera.
    pub fn camera(&self) -> MjvCamera {
        MjvCamera {
            type_: MjtCamera::mjCAMERA_FREE as i32,
            fixedcamid: -1,
            trackbodyid: -1,
            lookat: self.lookat(),
            distance: self.distance,
            azimuth: self.azimuth,
            elevation: self.elevation,
            orthographic: 0,
        }
    }
}

/// One line of text in a dark box at the top left of a frame.
pub struct Overlay {
    font: FontVec,
    scale: PxScale,
}

impl std::fmt::Debug for Overlay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Overlay")
            .field("scale", &self.scale)
            .finish_non_exhaustive()
    }
}

impl Overlay {
    /// With the TrueType font in `path`, text `height_px` pixels tall.
    pub fn new(path: &Path, height_px: f32) -> Result<Overlay, SimError> {
        let bytes = std::fs::read(path).map_err(|e| SimError::Render {
            message: format!("cannot read the font {}: {e}", path.display()),
        })?;
        let font = FontVec::try_from_vec(bytes).map_err(|e| SimError::Render {
            message: format!("{} is not a TrueType font: {e}", path.display()),
        })?;
        Ok(Overlay {
            font,
            scale: PxScale::from(height_px),
        })
    }

    /// The box the text takes at the top left: (width, height) in pixels, margins included.
    pub fn extent(&self, text: &str) -> (u32, u32) {
        let font = self.font.as_scaled(self.scale);
        let width: f32 = text.chars().map(|c| font.h_advance(font.glyph_id(c))).sum();
        let pad = self.pad();
        (
            (width + 2.0 * pad).ceil() as u32,
            (font.height() + 2.0 * pad).ceil() as u32,
        )
    }

    fn pad(&self) -> f32 {
        (self.scale.y * 0.3).round()
    }

    /// Writes `text` over `rgb` (`width` pixels a row, rows from the top).
    pub fn draw(&self, rgb: &mut [u8], width: u32, text: &str) {
        let w = width as usize;
        let h = rgb.len() / 3 / w.max(1);
        let (bw, bh) = self.extent(text);
        // The box: the picture darkened to a third.
        for y in 0..(bh as usize).min(h) {
            for x in 0..(bw as usize).min(w) {
                for c in 0..3 {
                    let p = &mut rgb[(y * w + x) * 3 + c];
                    *p /= 3;
                }
            }
        }
        let font = self.font.as_scaled(self.scale);
        let pad = self.pad();
        let mut pen = ab_glyph::point(pad, pad + font.ascent());
        for c in text.chars() {
            let id = font.glyph_id(c);
            let glyph = id.with_scale_and_position(self.scale, pen);
            pen.x += font.h_advance(id);
            let Some(outline) = self.font.outline_glyph(glyph) else {
                continue;
            };
            let b = outline.px_bounds();
            outline.draw(|gx, gy, coverage| {
                let (x, y) = (
                    b.min.x as i64 + i64::from(gx),
                    b.min.y as i64 + i64::from(gy),
                );
                if x < 0 || y < 0 || x as usize >= w || y as usize >= h {
                    return;
                }
                let i = (y as usize * w + x as usize) * 3;
                for p in &mut rgb[i..i + 3] {
                    *p = (f32::from(*p) + coverage.clamp(0.0, 1.0) * (255.0 - f32::from(*p))) as u8;
                }
            });
        }
    }
}

/// Frames per second and size of a video.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VideoFormat {
    pub fps: u32,
    pub width: u32,
    pub height: u32,
}

impl VideoFormat {
    /// Checks the rate (1 to 120 frames per second) and the size (even sides, 16 to 4096).
    pub fn validate(&self) -> Result<(), SimError> {
        if !(1..=120).contains(&self.fps) {
            return Err(SimError::Render {
                message: format!(
                    "frame rate {}: must be 1 to 120 frames per second",
                    self.fps
                ),
            });
        }
        check_size(self.width, self.height)
    }
}

/// The file kind a [`VideoWriter`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Container {
    /// H.264 in MP4, through ffmpeg (`.mp4`).
    Mp4,
    /// VP9 in WebM, through ffmpeg (`.webm`).
    Webm,
    /// An animated PNG, written here (`.png` or `.apng`): no encoder needed, large files.
    AnimatedPng,
}

impl Container {
    /// From the file name's extension.
    pub fn of(path: &Path) -> Result<Container, SimError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("mp4") => Ok(Container::Mp4),
            Some("webm") => Ok(Container::Webm),
            Some("png" | "apng") => Ok(Container::AnimatedPng),
            _ => Err(SimError::Render {
                message: format!(
                    "{}: a video is .mp4, .webm or .png (animated)",
                    path.display()
                ),
            }),
        }
    }
}

/// Whether an `ffmpeg` program answers on the PATH.
pub fn ffmpeg_available() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

enum Sink {
    Ffmpeg {
        child: Child,
        stdin: Option<BufWriter<ChildStdin>>,
    },
    Apng(Box<png::Writer<BufWriter<std::fs::File>>>),
}

/// Streams frames into a video file.
pub struct VideoWriter {
    sink: Sink,
    path: PathBuf,
    format: VideoFormat,
    frames: u64,
}

impl std::fmt::Debug for VideoWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoWriter")
            .field("path", &self.path)
            .field("format", &self.format)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl VideoWriter {
    /// Opens `path` for `frames` frames of `format` (an animated PNG must know its frame count
    /// before the first; the encoders take what comes). The container follows the extension;
    /// MP4 and WebM need `ffmpeg` ([`ffmpeg_available`]).
    pub fn create(path: &Path, format: VideoFormat, frames: u32) -> Result<VideoWriter, SimError> {
        format.validate()?;
        let container = Container::of(path)?;
        let sink = match container {
            Container::Mp4 | Container::Webm => {
                let codec: &[&str] = if container == Container::Mp4 {
                    &[
                        "-c:v",
                        "libx264",
                        "-preset",
                        "veryfast",
                        "-crf",
                        "26",
                        "-movflags",
                        "+faststart",
                    ]
                } else {
                    &[
                        "-c:v",
                        "libvpx-vp9",
                        "-deadline",
                        "realtime",
                        "-cpu-used",
                        "8",
                        "-b:v",
                        "0",
                        "-crf",
                        "40",
                    ]
                };
                let mut child = Command::new("ffmpeg")
                    .args(["-hide_banner", "-loglevel", "error", "-nostdin", "-y"])
                    .args(["-f", "rawvideo", "-pixel_format", "rgb24"])
                    .args(["-video_size", &format!("{}x{}", format.width, format.height)])
                    .args(["-framerate", &format.fps.to_string(), "-i", "pipe:0"])
                    .args(codec)
                    .args(["-pix_fmt", "yuv420p"])
                    .arg(path)
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .map_err(|e| SimError::Render {
                        message: format!(
                            "cannot start ffmpeg for {}: {e} (install it: apt install ffmpeg; or write an animated .png)",
                            path.display()
                        ),
                    })?;
                let stdin = child
                    .stdin
                    .take()
                    .map(|s| BufWriter::with_capacity(1 << 20, s));
                Sink::Ffmpeg { child, stdin }
            }
            Container::AnimatedPng => {
                let file = std::fs::File::create(path).map_err(|e| SimError::Render {
                    message: format!("cannot create {}: {e}", path.display()),
                })?;
                let png_error = |e: png::EncodingError| SimError::Render {
                    message: format!("{}: {e}", path.display()),
                };
                let mut enc = png::Encoder::new(BufWriter::new(file), format.width, format.height);
                enc.set_color(png::ColorType::Rgb);
                enc.set_depth(png::BitDepth::Eight);
                enc.set_compression(png::Compression::Fast);
                enc.set_animated(frames.max(1), 0).map_err(png_error)?;
                let delay = u16::try_from(format.fps).unwrap_or(u16::MAX);
                enc.set_frame_delay(1, delay).map_err(png_error)?;
                Sink::Apng(Box::new(enc.write_header().map_err(png_error)?))
            }
        };
        Ok(VideoWriter {
            sink,
            path: path.to_owned(),
            format,
            frames: 0,
        })
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Appends one RGB frame of the writer's size.
    pub fn write_frame(&mut self, rgb: &[u8]) -> Result<(), SimError> {
        let expected = self.format.width as usize * self.format.height as usize * 3;
        if rgb.len() != expected {
            return Err(SimError::Render {
                message: format!("a frame of {} bytes, not {expected}", rgb.len()),
            });
        }
        let result = match &mut self.sink {
            Sink::Ffmpeg { stdin, .. } => match stdin {
                Some(s) => s.write_all(rgb),
                None => Err(std::io::Error::other("closed")),
            },
            Sink::Apng(w) => w.write_image_data(rgb).map_err(std::io::Error::other),
        };
        if let Err(e) = result {
            // ffmpeg gone: its own words say why.
            let why = self.ffmpeg_words();
            return Err(SimError::Render {
                message: format!(
                    "cannot write frame {} of {}: {e}{why}",
                    self.frames,
                    self.path.display()
                ),
            });
        }
        self.frames += 1;
        Ok(())
    }

    fn ffmpeg_words(&mut self) -> String {
        let Sink::Ffmpeg { child, stdin } = &mut self.sink else {
            return String::new();
        };
        stdin.take();
        let mut text = String::new();
        if let Some(mut err) = child.stderr.take() {
            let _ = err.read_to_string(&mut text);
        }
        let _ = child.wait();
        match text.trim() {
            "" => String::new(),
            t => format!(" (ffmpeg: {t})"),
        }
    }

    /// Finishes the file; the number of frames written.
    pub fn finish(self) -> Result<u64, SimError> {
        let VideoWriter {
            sink, path, frames, ..
        } = self;
        match sink {
            Sink::Ffmpeg { mut child, stdin } => {
                if let Some(mut s) = stdin {
                    s.flush().map_err(|e| SimError::Render {
                        message: format!("cannot write {}: {e}", path.display()),
                    })?;
                }
                let mut text = String::new();
                if let Some(mut err) = child.stderr.take() {
                    let _ = err.read_to_string(&mut text);
                }
                let status = child.wait().map_err(|e| SimError::Render {
                    message: format!("ffmpeg for {}: {e}", path.display()),
                })?;
                if !status.success() {
                    return Err(SimError::Render {
                        message: format!(
                            "ffmpeg could not write {} ({status}): {}",
                            path.display(),
                            text.trim()
                        ),
                    });
                }
            }
            Sink::Apng(w) => w.finish().map_err(|e| SimError::Render {
                message: format!("{}: {e}", path.display()),
            })?,
        }
        Ok(frames)
    }
}
