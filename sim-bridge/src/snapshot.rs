//! Headless pictures of the simulation: MuJoCo's own OpenGL renderer on an offscreen EGL
//! context (mujoco-rs `renderer` feature; EGL is loaded at run time from the system's
//! `libEGL.so.1`, e.g. Mesa's software rasterizer on a machine without a GPU): [`snapshot`]
//! of a backend's state now, and [`SnapshotAt`], a backend that takes one on its way through a
//! run.

use std::path::Path;

use locoman_robot::backend::{ActuatorCommand, Backend, BackendError, Sensors};
use locoman_types::locoman::sim_truth_t;
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::{png, MjRenderer};

use crate::{MujocoBackend, SimError};

/// Colours by part, so the picture reads without meshes.
const TRUNK_RGBA: [f32; 4] = [0.25, 0.27, 0.30, 1.0];
const LEG_RGBA: [f32; 4] = [0.62, 0.64, 0.68, 1.0];
const FOOT_RGBA: [f32; 4] = [0.08, 0.08, 0.08, 1.0];
const ARM_RGBA: [f32; 4] = [0.95, 0.55, 0.15, 1.0];
const FLOOR_RGBA: [f32; 4] = [0.80, 0.85, 0.80, 1.0];
const TABLE_RGBA: [f32; 4] = [0.55, 0.40, 0.28, 1.0];
const OBJECT_RGBA: [f32; 4] = [0.20, 0.45, 0.85, 1.0];
/// The camera's least distance from what it looks at, m.
const VIEW_DISTANCE: f64 = 0.9;

/// Writes a `width` × `height` PNG of the robot in its current state to `path`, seen from the
/// front right and above, the camera aimed at the middle of the robot and the scene (the box
/// around their geoms' centres) and far enough back for all of it: an arm reaching out and the
/// cube it holds over its table included.
///
/// Allocates and opens a GL context on every call: for pictures, not for the servo loop.
pub fn snapshot(
    backend: &MujocoBackend,
    path: &Path,
    width: u32,
    height: u32,
) -> Result<(), SimError> {
    let render_err = |what: &str, e: &dyn std::fmt::Debug| SimError::Render {
        message: format!("{what}: {e:?}"),
    };
    if width == 0 || height == 0 {
        return Err(SimError::Render {
            message: format!("image size {width}x{height} is empty"),
        });
    }
    // A copy of the model with an offscreen buffer of the picture's size and colours by part,
    // and a copy of the state: the backend itself is not touched.
    let mut model = coloured_model(backend);
    let global = &mut model.vis_mut().global;
    global.offwidth = i32::try_from(width).unwrap_or(i32::MAX);
    global.offheight = i32::try_from(height).unwrap_or(i32::MAX);
    let floor = backend.index().floor_geom;

    let mut data = MjData::new(&model);
    let src = backend.data();
    data.qpos_mut().copy_from_slice(src.qpos());
    data.qvel_mut().copy_from_slice(src.qvel());
    data.ctrl_mut().copy_from_slice(src.ctrl());
    data.forward();

    // The box around the centres of the geoms but the floor (the table's too).
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (g, p) in data.geom_xpos().iter().enumerate() {
        if g == floor {
            continue;
        }
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let span = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    let mut camera = MjvCamera::new_free(&model);
    camera.lookat = std::array::from_fn(|k| (lo[k] + hi[k]) / 2.0);
    camera.distance = (1.5 * span).max(VIEW_DISTANCE);
    camera.azimuth = 120.0;
    camera.elevation = -27.0;
    let mut renderer = MjRenderer::builder()
        .width(width)
        .height(height)
        .camera(camera)
        .png_compression(png::Compression::Balanced)
        .build(&model)
        .map_err(|e| render_err("cannot create the offscreen renderer (EGL)", &e))?;
    renderer
        .sync_data(&mut data)
        .map_err(|e| render_err("cannot update the scene", &e))?;
    renderer
        .render()
        .map_err(|e| render_err("cannot render", &e))?;
    renderer
        .save_rgb(path)
        .map_err(|e| render_err(&format!("cannot write {}", path.display()), &e))
}

/// A copy of `backend`'s model with its geoms coloured by part (trunk, legs, feet, arms, the
/// floor, the table, the scene's objects), so that pictures read without meshes.
pub(crate) fn coloured_model(backend: &MujocoBackend) -> MjModel {
    let mut model = backend.model().clone();
    let trunk = backend.index().trunk_body;
    let feet = backend.index().foot_geoms;
    let floor = backend.index().floor_geom;
    let colours: Vec<[f32; 4]> = (0..model.ffi().ngeom as usize)
        .map(|g| {
            let body = model.geom_bodyid()[g] as usize;
            let name = model.id_to_name(MjtObjBase::mjOBJ_BODY, body).unwrap_or("");
            if g == floor {
                FLOOR_RGBA
            } else if body == 0 {
                TABLE_RGBA
            } else if !backend.index().is_robot_body(&model, body) {
                OBJECT_RGBA
            } else if feet.contains(&g) {
                FOOT_RGBA
            } else if body == trunk {
                TRUNK_RGBA
            } else if name.contains("arm") || name.contains("finger") {
                ARM_RGBA
            } else {
                LEG_RGBA
            }
        })
        .collect();
    model.geom_rgba_mut().copy_from_slice(&colours);
    model
}

/// A [`MujocoBackend`] that writes one [`snapshot`] when its time first reaches `at_us`, on
/// the way through a run (`locoman-sim --snapshot-at`): after the `step` that gets there, from
/// a copy of the state, so the physics, the sensors and the messages are those of a run
/// without it. The picture takes a moment of wall time (a GL context is opened for it), which
/// a lockstep run waits out and a realtime run counts as an overrun.
///
/// A picture that cannot be rendered does not stop the run: the error is kept for
/// [`SnapshotAt::finish`].
#[derive(Debug)]
pub struct SnapshotAt<'a> {
    backend: &'a mut MujocoBackend,
    at_us: i64,
    path: std::path::PathBuf,
    size: (u32, u32),
    /// Simulation time of the picture, µs, once taken, and its outcome.
    taken: Option<(i64, Result<(), SimError>)>,
}

impl<'a> SnapshotAt<'a> {
    /// `backend`, pictured `width` × `height` into `path` at simulation time `at_us`.
    pub fn new(
        backend: &'a mut MujocoBackend,
        at_us: i64,
        path: &Path,
        width: u32,
        height: u32,
    ) -> SnapshotAt<'a> {
        SnapshotAt {
            backend,
            at_us,
            path: path.to_path_buf(),
            size: (width, height),
            taken: None,
        }
    }

    /// The simulation time of the picture, µs, if it was taken.
    pub fn taken_at_us(&self) -> Option<i64> {
        self.taken.as_ref().map(|t| t.0)
    }

    /// The time of the picture (µs) and whether it was written; an error if it could not be
    /// rendered, `Ok(None)` if the run ended before `at_us`.
    pub fn finish(self) -> Result<Option<i64>, SimError> {
        match self.taken {
            None => Ok(None),
            Some((t, r)) => r.map(|()| Some(t)),
        }
    }

    fn maybe_take(&mut self) {
        if self.taken.is_none() && self.backend.time_us() >= self.at_us {
            let r = snapshot(self.backend, &self.path, self.size.0, self.size.1);
            self.taken = Some((self.backend.time_us(), r));
        }
    }
}

impl Backend for SnapshotAt<'_> {
    fn servo_period_us(&self) -> i64 {
        self.backend.servo_period_us()
    }

    fn read(&mut self, out: &mut Sensors) -> Result<(), BackendError> {
        self.backend.read(out)
    }

    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), BackendError> {
        self.backend.write(cmd)
    }

    fn step(&mut self) -> Result<(), BackendError> {
        self.backend.step()?;
        self.maybe_take();
        Ok(())
    }

    fn safe_stop(&mut self) {
        self.backend.safe_stop();
    }

    fn ground_truth(&self, out: &mut sim_truth_t) -> bool {
        self.backend.ground_truth(out)
    }
}
