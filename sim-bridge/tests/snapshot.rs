//! Offscreen pictures of the simulated robot (EGL). The PNGs are kept in
//! `target/sim-snapshots/` for a look.

use std::path::PathBuf;

use locoman_sim::{snapshot, InitialPose, MujocoBackend, SimConfig, SimError};

fn out_dir() -> PathBuf {
    // CARGO_TARGET_TMPDIR is inside the target directory, kept between runs.
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sim-snapshots");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn snapshots_of_both_start_poses_are_png_images_of_the_robot() {
    for (pose, name) in [
        (InitialPose::Standing, "standing"),
        (InitialPose::Lying, "lying"),
    ] {
        let sim = MujocoBackend::new(SimConfig {
            initial_pose: pose,
            ..SimConfig::default()
        })
        .unwrap();
        let path = out_dir().join(format!("{name}.png"));
        snapshot(&sim, &path, 640, 480).unwrap_or_else(|e| panic!("{e}"));
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        // IHDR: width and height, big-endian.
        assert_eq!(&bytes[16..24], &[0, 0, 2, 128, 0, 0, 1, 224]);
        println!("wrote {} ({} bytes)", path.display(), bytes.len());
    }
}

#[test]
fn an_empty_image_is_refused() {
    let sim = MujocoBackend::new(SimConfig::default()).unwrap();
    let path = out_dir().join("empty.png");
    assert!(matches!(
        snapshot(&sim, &path, 0, 10),
        Err(SimError::Render { .. })
    ));
}

/// A picture on the way through a run leaves the run as it was: the same states, tick for
/// tick, as without it, and the picture is taken at the first tick at or after its time.
#[test]
fn a_snapshot_during_a_run_is_taken_at_its_time_and_changes_nothing() {
    use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
    use locoman_sim::SnapshotAt;

    let config = SimConfig {
        initial_pose: InitialPose::Standing,
        ..SimConfig::realistic(3)
    };
    // The robot held by a joint PD for 0.1 s: a few hundred ticks with the contacts working.
    let run = |backend: &mut dyn Backend| {
        let (mut s, mut cmd) = (Sensors::default(), ActuatorCommand::default());
        backend.read(&mut s).unwrap();
        let hold = s.q;
        let mut states = Vec::new();
        for _ in 0..200 {
            backend.read(&mut s).unwrap();
            for (k, tau) in cmd.tau.iter_mut().enumerate() {
                *tau = 40.0 * (hold[k] - s.q[k]) - 1.0 * s.qd[k];
            }
            cmd.q_des = hold;
            backend.write(&cmd).unwrap();
            backend.step().unwrap();
            states.push((s.time_us, s.q, s.qd));
        }
        states
    };
    let mut plain = MujocoBackend::new(config.clone()).unwrap();
    let without = run(&mut plain);
    let path = out_dir().join("during-a-run.png");
    let _ = std::fs::remove_file(&path);
    let mut sim = MujocoBackend::new(config).unwrap();
    let mut pictured = SnapshotAt::new(&mut sim, 42_250, &path, 320, 240);
    let with = run(&mut pictured);
    assert_eq!(pictured.finish(), Ok(Some(42_500)));
    assert_eq!(without, with, "the picture changed the run");
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(sim.time_us(), plain.time_us());
    assert_eq!(sim.data().qpos(), plain.data().qpos());
}

/// A run that ends before the picture's time says so (no picture, no error).
#[test]
fn a_snapshot_after_the_run_is_not_taken() {
    use locoman_robot::backend::Backend;
    use locoman_sim::SnapshotAt;

    let mut sim = MujocoBackend::new(SimConfig::default()).unwrap();
    let path = out_dir().join("never.png");
    let mut pictured = SnapshotAt::new(&mut sim, 1_000_000, &path, 320, 240);
    pictured.step().unwrap();
    assert_eq!(pictured.taken_at_us(), None);
    assert_eq!(pictured.finish(), Ok(None));
}
