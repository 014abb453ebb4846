//! The interactive MuJoCo viewer of `locoman-sim --viewer` (mujoco-rs's Rust viewer with its
//! side panel): orbit, pan and zoom with the mouse, the panel (`X`) for contact points and
//! forces, frames, transparency and the other visual options, `F1` for the keys; and a
//! "LocoMan" window of ours with the sim time, the frame rate and a pause switch.
//!
//! OpenGL and the window live on the main thread ([`run_window`]); the simulation runs on
//! another, through [`Viewed`], a backend that hands the state to the window about 60 times a
//! second of wall time (a copy of what is visible, under the viewer's lock, allocation-free)
//! and holds still while paused. The window only shows: nothing in it changes the simulation
//! (drags, edits in the panel act on a copy).
//!
//! Pausing stops sim time: in lockstep the controller simply waits for the next state; in
//! realtime pacing the servo loop counts one overrun and carries on from the wall time of the
//! resume.

use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use locoman_robot::backend::{ActuatorCommand, Backend, BackendError, Sensors};
use locoman_types::locoman::sim_truth_t;
use mujoco_rs::prelude::*;
use mujoco_rs::viewer::{egui, MjViewer, ViewerSharedState};

use crate::{snapshot, MujocoBackend, SimError};

/// What the window and the simulation share.
#[derive(Debug, Default)]
pub struct ViewerControl {
    /// The simulation holds still while set.
    pub paused: AtomicBool,
    /// Set by the window when it is closed (the run stops as on SIGINT); the caller's stop flag.
    pub stop: Arc<AtomicBool>,
    /// Set when the simulation has ended: the window closes.
    pub finished: AtomicBool,
    /// Sim time of the last state handed over, µs.
    pub time_us: AtomicI64,
}

/// How often the simulation hands the window a state (wall time).
const SYNC_EVERY: Duration = Duration::from_millis(16);
/// The window's frame rate cap.
const FRAME_EVERY: Duration = Duration::from_millis(16);

/// The window, made on the main thread: its model (the snapshot's colours by part) and the
/// viewer.
pub struct Window {
    viewer: MjViewer,
    model: Box<MjModel>,
}

impl std::fmt::Debug for Window {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Window").finish_non_exhaustive()
    }
}

impl Window {
    /// Opens the window for `backend`'s model. Needs a display (X11 or Wayland).
    pub fn open(backend: &MujocoBackend, control: &Arc<ViewerControl>) -> Result<Window, SimError> {
        if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
            return Err(SimError::Render {
                message: "--viewer needs a display (DISPLAY and WAYLAND_DISPLAY are unset): run without it (headless), or under xvfb-run".into(),
            });
        }
        let model = Box::new(snapshot::coloured_model(backend));
        let mut viewer = MjViewer::builder()
            .window_name("LocoMan — locoman-sim")
            .build_passive(&model)
            .map_err(|e| SimError::Render {
                message: format!("cannot open the viewer window: {e:?}"),
            })?;
        let c = Arc::clone(control);
        let mut fps = FpsMeter::default();
        viewer.add_ui_callback(move |ui, _| {
            fps.tick();
            egui::Window::new("LocoMan")
                .anchor(egui::Align2::RIGHT_TOP, [-10.0, 10.0])
                .show(ui.ctx(), |ui| {
                    ui.label(format!(
                        "sim time {:.3} s",
                        c.time_us.load(Ordering::Relaxed) as f64 * 1e-6
                    ));
                    ui.label(format!("{:.0} frames/s", fps.rate()));
                    let mut paused = c.paused.load(Ordering::Relaxed);
                    if ui.checkbox(&mut paused, "pause").changed() {
                        c.paused.store(paused, Ordering::Relaxed);
                    }
                    ui.label("X: panel (contacts, frames)   F1: keys");
                });
        });
        Ok(Window { viewer, model })
    }

    /// A [`Viewed`] backend handing `backend`'s state to this window.
    pub fn link<'a>(
        &self,
        backend: &'a mut MujocoBackend,
        control: &Arc<ViewerControl>,
    ) -> Viewed<'a> {
        Viewed {
            mirror: MjData::new(self.model.clone()),
            state: Arc::clone(self.viewer.state()),
            backend,
            control: Arc::clone(control),
            last_sync: None,
        }
    }

    /// Draws frames until the window is closed (which sets `control.stop`) or the simulation
    /// has finished; what was drawn.
    pub fn run(mut self, control: &ViewerControl) -> Result<WindowStats, SimError> {
        let start = Instant::now();
        let mut frames = 0u64;
        let mut next_report = start + Duration::from_secs(5);
        while self.viewer.running() && !control.finished.load(Ordering::Relaxed) {
            let t = Instant::now();
            self.viewer.render().map_err(|e| SimError::Render {
                message: format!("viewer: {e:?}"),
            })?;
            frames += 1;
            if t >= next_report {
                let s = start.elapsed().as_secs_f64();
                tracing::info!(
                    "viewer: {frames} frames in {s:.1} s ({:.1} frames/s)",
                    frames as f64 / s
                );
                next_report += Duration::from_secs(5);
            }
            if let Some(rest) = FRAME_EVERY.checked_sub(t.elapsed()) {
                std::thread::sleep(rest);
            }
        }
        if !control.finished.load(Ordering::Relaxed) {
            tracing::info!("viewer window closed: stopping the run");
            control.stop.store(true, Ordering::Relaxed);
        }
        let wall = start.elapsed();
        Ok(WindowStats { frames, wall })
    }
}

/// What a window drew.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowStats {
    pub frames: u64,
    pub wall: Duration,
}

impl WindowStats {
    pub fn fps(&self) -> f64 {
        self.frames as f64 / self.wall.as_secs_f64().max(1e-9)
    }
}

#[derive(Debug, Default)]
struct FpsMeter {
    last: Option<Instant>,
    rate: f64,
}

impl FpsMeter {
    fn tick(&mut self) {
        let now = Instant::now();
        if let Some(last) = self.last {
            let dt = (now - last).as_secs_f64().max(1e-6);
            self.rate += 0.1 * (1.0 / dt - self.rate);
        }
        self.last = Some(now);
    }

    fn rate(&self) -> f64 {
        self.rate
    }
}

/// A [`MujocoBackend`] whose state a [`Window`] shows; see the module docs.
pub struct Viewed<'a> {
    backend: &'a mut MujocoBackend,
    mirror: MjData<Box<MjModel>>,
    state: Arc<Mutex<ViewerSharedState>>,
    control: Arc<ViewerControl>,
    last_sync: Option<Instant>,
}

impl std::fmt::Debug for Viewed<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Viewed").finish_non_exhaustive()
    }
}

impl Viewed<'_> {
    fn hand_over(&mut self) {
        // The viewer never changes the simulation: it gets a copy.
        if self.backend.data().copy_visual_to(&mut self.mirror).is_ok() {
            if let Ok(mut state) = self.state.lock() {
                state.sync_data(&mut self.mirror);
            }
        }
        self.control
            .time_us
            .store(self.backend.time_us(), Ordering::Relaxed);
        self.last_sync = Some(Instant::now());
    }
}

impl Backend for Viewed<'_> {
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
        if self.last_sync.is_none_or(|t| t.elapsed() >= SYNC_EVERY) {
            self.hand_over();
        }
        while self.control.paused.load(Ordering::Relaxed)
            && !self.control.stop.load(Ordering::Relaxed)
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(())
    }
    fn safe_stop(&mut self) {
        self.backend.safe_stop()
    }
    fn ground_truth(&self, out: &mut sim_truth_t) -> bool {
        self.backend.ground_truth(out)
    }
}
