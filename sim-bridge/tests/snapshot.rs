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
