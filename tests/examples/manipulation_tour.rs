//! Writes `controller/scenarios/manipulation.toml`, the tour of the modes in the cube scene,
//! to stdout:
//!
//! ```sh
//! cargo run --release -p locoman-tests --example manipulation_tour > controller/scenarios/manipulation.toml
//! ```
//!
//! The tour: stand up; single-foot manipulation (the right foot stepped 5 cm forward, 3 cm up
//! and back); stance; single-gripper manipulation (right), where the grasp is found by
//! [`GraspOperator`] (it opens the gripper, approaches the cube, closes on it, lifts it 10 cm,
//! holds it 5 s and puts it back on its table, then draws the gripper back) watching the truth
//! of a run of the tour so far, and its messages become the scenario's steps; stance;
//! loco-manipulation (right), trotting 3 m backward, away from the table; stance.
//!
//! The steps are for that one run: seed 1 of the realistic sim profile, the default cube
//! position, the shipped controller settings. A replay sends each message at the controller
//! tick the operator sent it, so the tour repeats the operator's run (the increments are
//! rounded to 10 µm); another seed, cube position or controller change needs the steps found
//! again with this program. Progress and the grasp's phases go to stderr.

use std::process::ExitCode;

use locoman_sim::{Scene, SimConfig};
use locoman_tests::closed_loop::ClosedLoop;
use locoman_tests::grasp::{GraspOperator, Phase, HOLD_S};

const SEED: u64 = 1;

/// The tour up to the single-gripper mode: stance, single foot, stance, single gripper.
const BEFORE_THE_GRASP: &str = r#"[[step]]
at = 0.0
mode = "stance"

# Single foot (right): HOLD from about 4.8 s.
[[step]]
at = 3.0
mode = "single_foot_manipulation"
side = "right"

[[step]]
at = 5.5
ee_delta = { right = [0.05, 0, 0, 0, 0, 0] }

[[step]]
at = 7.0
ee_delta = { right = [0, 0, 0.03, 0, 0, 0] }

[[step]]
at = 8.5
ee_delta = { right = [-0.05, 0, -0.03, 0, 0, 0] }

[[step]]
at = 10.0
mode = "stance"

# Single gripper (right): HOLD from about 17.3 s, then the operator's grasp.
[[step]]
at = 13.5
mode = "single_gripper_manipulation"
side = "right"
"#;

/// Trot backward, m/s, and for how long, s (after the 1 s ramp-up).
const TROT: f64 = -0.2;
const TROT_S: f64 = 15.0;

fn main() -> ExitCode {
    let log = std::env::temp_dir().join("locoman-manipulation-tour.lcmlog");
    let mut run = ClosedLoop::new(
        "udpm://239.255.76.67:7667?ttl=0",
        BEFORE_THE_GRASP,
        45.0,
        &log,
    );
    run.sim = SimConfig {
        scene: Scene::Cube,
        ..SimConfig::realistic(SEED)
    };
    let mut op = GraspOperator::releasing();
    let o = run.run_in_process_with_operator(|truth, status| {
        if op.phase == Phase::Done {
            return None;
        }
        op.step(truth, status)
    });
    eprintln!(
        "{:.1} s simulated in {:.1} s",
        o.robot.end_time_us as f64 * 1e-6,
        o.robot.wall.as_secs_f64()
    );
    for (t, p) in &op.phases {
        eprintln!("{t:8.3} s {p:?}");
    }
    for (t, e) in &op.refusals {
        eprintln!("{t:8.3} s refused: {e}");
    }
    let _ = std::fs::remove_file(&log);
    let (Some(done), Some((hold, _))) = (op.began(Phase::Done), op.hold) else {
        eprintln!("the operator did not finish the grasp: {:?}", op.phase);
        return ExitCode::FAILURE;
    };
    if !op.refusals.is_empty() {
        eprintln!("the controller refused increments");
        return ExitCode::FAILURE;
    }
    // After the grasp: stance a second later; loco-manipulation once the exit (4.75 s) and
    // stance's dwell are over; the trot once the arm is unfolded and turned (3.5 s).
    let stance = (done + 1.0).ceil();
    let loco = stance + 5.5;
    let trot = loco + 4.0;
    let stop = trot + 1.0 + TROT_S;
    // The swings finish and the arm stows (2 s) after the stance request.
    let stance_again = stop + 1.0;
    let end = stance_again + 4.0;
    let snapshot = hold + HOLD_S / 2.0;
    print!(
        "# A tour of the modes in the cube scene (`scene`; scripts/run-sim.sh picks it): stand up;
# single-foot manipulation, the right foot stepped 5 cm forward, 3 cm up and back; stance;
# single-gripper manipulation (right): open, approach the cube, close on it, lift it 10 cm, hold
# it {HOLD_S} s, put it back on its table and let go; stance; loco-manipulation (right), trotting
# {dist:.0} m backward, away from the table; stance.
#
# The grasp's steps are tuned for seed 1 of the realistic sim profile and the default cube
# position ([0.40, -0.15, 0.04]): they are the messages of an operator that watched the cube
# and the gripper in the simulator's truth (locoman_tests::grasp::GraspOperator) in a run of
# this tour, written by `cargo run --release -p locoman-tests --example manipulation_tour`.
# Another seed, cube or controller setting needs them found again with that command.
# `snapshot_at`: in the middle of the hold, for run-sim's snapshot.png.
title = \"manipulation tour: single foot, grasp and lift the cube, loco-manipulation\"
scene = \"cube\"
snapshot_at = {snapshot:.1}

{BEFORE_THE_GRASP}
# The grasp (HOLD from {hold_began:.3} s; the hold from {hold:.3} s to {hold_end:.3} s).
{steps}# Back to stance, the cube on its table.
[[step]]
at = {stance:.1}
mode = \"stance\"

[[step]]
at = {loco:.1}
mode = \"loco_manipulation\"
side = \"right\"

[[step]]
at = {trot:.1}
velocity = [{TROT}, 0.0, 0.0]

[[step]]
at = {stop:.1}
velocity = [0.0, 0.0, 0.0]

[[step]]
at = {stance_again:.1}
mode = \"stance\"

[[step]]
at = {end:.1}
",
        dist = -TROT * TROT_S,
        hold_began = op.began(Phase::Open).unwrap_or(f64::NAN),
        hold_end = hold + HOLD_S,
        steps = op.scenario_steps(),
    );
    ExitCode::SUCCESS
}
