//! Acceptance of the controller in MuJoCo under the realistic sim profile, each scenario over
//! the seeds of `locoman_tests::sweep` (10 by default; every seed draws its own robot, floor,
//! latencies and sensor biases, and its own noise), closed loop and lockstep, in process (the
//! same runtime, backend and controller as over LCM, byte for byte: `tests/determinism.rs`).
//! Each test prints a table of its figures per seed with the smallest and largest, and writes it
//! to `target/tmp/sweeps/<scenario>.json`. Every limit stands next to the worst figure it
//! guards, measured over the 10 seeds (`worst …`); limits are about 2× that, and two-sided where
//! too little is as wrong as too much.
//!
//! Metrics come from `locoman_report` on each run's log (the same code as
//! `scripts/run-sim.sh`'s summary), against the simulator's ground truth.

use std::path::Path;

use locoman_report::Report;
use locoman_sim::{Push, Realization, SimConfig};
use locoman_tests::closed_loop::{ClosedLoop, CommandLoss, ControllerRun, Outcome};
use locoman_tests::sweep::{recovery, seeds, truth_series, Figures};
use locoman_tests::timeline::{largest_step, Timeline};
use locoman_types::locoman::controller_status_t;

/// The in-process runs use no bus; the URL is only the struct's field.
const URL: &str = "udpm://239.255.76.67:7667?ttl=0";
const NOMINAL: f64 = 0.28;
const STANCE: &str = "[[step]]\nat = 0\nmode = \"stance\"\n[[step]]\nat = 1\n";

fn closed_loop(
    sim: locoman_sim::SimConfig,
    scenario: &str,
    seconds: f64,
    log: &Path,
) -> ClosedLoop {
    let mut run = ClosedLoop::new(URL, scenario, seconds, log);
    run.sim = sim;
    run
}

/// 1 if the report saw no fall, else 0 (a column, so the table shows which seed fell).
fn upright(r: &Report) -> f64 {
    if r.fall.is_none() {
        1.0
    } else {
        0.0
    }
}

#[test]
fn stance_holds_height_and_attitude_over_10_seeds() {
    let mut f = Figures::new(
        "stance",
        &[
            ("evaluated", "s"),
            ("mean height error", "m"),
            ("max height error", "m"),
            ("max roll", "°"),
            ("max pitch", "°"),
            ("upright", ""),
        ],
    );
    let scenario = "[[step]]\nat = 0\nmode = \"stance\"\n[[step]]\nat = 13\n";
    for seed in seeds() {
        let o = f.run(seed, |sim, log| closed_loop(sim, scenario, 13.0, log));
        let r = o.report(NOMINAL);
        let s = r.stance.first().expect("a stance segment");
        f.push(
            seed,
            &[
                s.end_s - s.window_start_s,
                s.mean_height_error_m,
                s.max_abs_height_error_m,
                s.max_abs_roll_deg,
                s.max_abs_pitch_deg,
                upright(&r),
            ],
        );
    }
    f.print();
    f.at_least("evaluated", 9.99);
    f.at_least("upright", 1.0);
    f.abs_at_most("mean height error", 0.007); // worst 3.4 mm (ideal profile: 1.3 mm)
    f.at_most("max height error", 0.007); // worst 3.4 mm
    f.at_most("max roll", 1.2); // worst 0.56° (the IMU's attitude offset, levelled)
    f.at_most("max pitch", 1.5); // worst 0.71°
}

#[test]
fn trotting_at_0_3_m_s_tracks_velocity_over_10_seeds() {
    let mut f = Figures::new(
        "trot",
        &[
            ("mean forward error", "m/s"),
            ("RMS forward error", "m/s"),
            ("RMS lateral error", "m/s"),
            ("lateral drift", "m"),
            ("feed-forward torque step", "N·m"),
            ("commanded torque step", "N·m"),
            ("upright", ""),
        ],
    );
    let scenario = include_str!("../../controller/scenarios/trot.toml");
    for seed in seeds() {
        let o = f.run(seed, |sim, log| closed_loop(sim, scenario, 17.0, log));
        let r = o.report(NOMINAL);
        let l = r
            .locomotion
            .iter()
            .find(|l| l.command[0] == 0.3)
            .expect("the 0.3 m/s interval");
        assert!(
            l.end_s - l.window_start_s >= 9.99,
            "seed {seed}: evaluated {} s",
            l.end_s - l.window_start_s
        );
        let t = Timeline::of(&o.log);
        f.push(
            seed,
            &[
                l.mean_forward_velocity_error_mps,
                l.rms_forward_velocity_error_mps,
                l.rms_lateral_velocity_error_mps,
                l.lateral_drift_m,
                largest_step(&t.tau_ff),
                largest_step(&t.tau),
                upright(&r),
            ],
        );
    }
    f.print();
    f.at_least("upright", 1.0);
    f.abs_at_most("mean forward error", 0.006); // worst −2.3 mm/s (−3.4 before the footholds followed the weight)
    f.at_most("RMS forward error", 0.045); // worst 0.026 m/s (0.031 before the footholds followed the measured weight, crate::load_centre; 0.046 on seed 11)
                                           // The trot sways sideways at the gait frequency: the RMS lateral error is mostly that.
    f.at_most("RMS lateral error", 0.14); // worst 0.086 m/s
    f.abs_at_most("lateral drift", 0.025); // worst 16 mm
                                           // Torque continuity through stand-up → stance → locomotion → stance and every contact
                                           // switch: the stand-up's command is blended out, a foot's load ramps with the gait.
                                           // Ideal sensors: 9 N·m. Realistic: a thigh's torque jumps by up to 19 N·m once per gait
                                           // cycle at one contact switch, growing with the IMU's attitude offset (to be removed).
    f.at_most("feed-forward torque step", 25.0); // worst 18.6 N·m
    f.at_most("commanded torque step", 25.0); // worst 18.4 N·m
}

#[test]
fn turning_at_0_3_rad_s_is_tracked_over_10_seeds() {
    let mut f = Figures::new(
        "turn",
        &[
            ("yaw rate error", "%"),
            ("RMS yaw rate error", "rad/s"),
            ("upright", ""),
        ],
    );
    let scenario = include_str!("../../controller/scenarios/turn.toml");
    for seed in seeds() {
        let o = f.run(seed, |sim, log| closed_loop(sim, scenario, 17.0, log));
        let r = o.report(NOMINAL);
        let l = r
            .locomotion
            .iter()
            .find(|l| l.command[2] == 0.3)
            .expect("the yaw interval");
        f.push(
            seed,
            &[
                100.0 * l.yaw_rate_relative_error.expect("yaw rate error"),
                l.rms_yaw_rate_error_radps,
                upright(&r),
            ],
        );
    }
    f.print();
    f.at_least("upright", 1.0);
    f.abs_at_most("yaw rate error", 2.0); // worst 0.83 %
    f.at_most("RMS yaw rate error", 0.07); // worst 0.030 rad/s
}

#[test]
fn trotting_in_place_is_stable_for_30_s_over_10_seeds() {
    let mut f = Figures::new(
        "trot-in-place",
        &[
            ("evaluated", "s"),
            ("lateral drift", "m"),
            ("mean forward error", "m/s"),
            ("RMS forward error", "m/s"),
            ("gave up", ""),
            ("upright", ""),
        ],
    );
    let scenario = include_str!("../../controller/scenarios/trot-in-place.toml");
    for seed in seeds() {
        let o = f.run(seed, |sim, log| closed_loop(sim, scenario, 35.0, log));
        let r = o.report(NOMINAL);
        let l = r.locomotion.first().expect("the trot-in-place interval");
        let t = Timeline::of(&o.log);
        f.push(
            seed,
            &[
                l.end_s - l.window_start_s,
                l.lateral_drift_m,
                l.mean_forward_velocity_error_mps,
                l.rms_forward_velocity_error_mps,
                f64::from(u8::from(t.ever_damped())),
                upright(&r),
            ],
        );
    }
    f.print();
    f.at_least("evaluated", 28.0);
    f.at_least("upright", 1.0);
    f.at_most("gave up", 0.0);
    f.abs_at_most("lateral drift", 0.06); // worst 28 mm in 29 s
    f.abs_at_most("mean forward error", 0.003); // worst −1.0 mm/s
    f.at_most("RMS forward error", 0.035); // worst 0.019 m/s
}

#[test]
fn the_estimator_drifts_little_over_a_1_m_trot_over_10_seeds() {
    let mut f = Figures::new(
        "estimator",
        &[
            ("final position error", "m"),
            ("velocity RMS error", "m/s"),
            ("upright", ""),
        ],
    );
    // 1 m at 0.3 m/s (the ramp to 0.3 m/s takes 0.6 s, the stop as long), then stand.
    let scenario = "[[step]]\nat = 0\nmode = \"stance\"\n\
                    [[step]]\nat = 3\nmode = \"locomotion\"\nvelocity = [0.3, 0, 0]\n\
                    [[step]]\nat = 6.33\nvelocity = [0, 0, 0]\n\
                    [[step]]\nat = 7.5\nmode = \"stance\"\n[[step]]\nat = 9\n";
    for seed in seeds() {
        let o = f.run(seed, |sim, log| closed_loop(sim, scenario, 9.0, log));
        let r = o.report(NOMINAL);
        let e = r.estimator.as_ref().expect("estimator metrics");
        f.push(
            seed,
            &[e.final_position_error_m, e.velocity_rms_mps, upright(&r)],
        );
    }
    f.print();
    f.at_least("upright", 1.0);
    f.at_most("final position error", 0.03); // worst 12 mm
    f.at_most("velocity RMS error", 0.04); // worst 0.018 m/s
}

/// A sideways push of `impulse` N·s (over 0.1 s) at `at` s, toward the left of a robot that
/// faces `heading` (rad, world): the start heading the seed drew, which the trot keeps.
fn sideways_push(at: f64, impulse: f64, heading: f64) -> Push {
    let (s, c) = heading.sin_cos();
    let f = impulse / 0.1;
    Push {
        at,
        force: [-s * f, c * f, 0.0],
        duration: 0.1,
    }
}

/// The heading the robot of `sim` starts with, rad (world).
fn start_heading(sim: &SimConfig) -> f64 {
    Realization::draw(sim).start_yaw
}

/// Standing: back within 1 cm of the nominal height and 2° of level. Trotting: within the
/// trot's own band, 3 cm and 5°.
const STAND_BAND: (f64, f64) = (0.01, 2.0);
const TROT_BAND: (f64, f64) = (0.03, 5.0);

#[test]
fn after_a_6_n_s_push_standing_and_trotting_the_trunk_recovers_over_10_seeds() {
    let mut f = Figures::new(
        "push",
        &[
            ("stand: max height deviation", "m"),
            ("stand: max tilt", "°"),
            ("stand: recovered after", "s"),
            ("trot: max height deviation", "m"),
            ("trot: max tilt", "°"),
            ("trot: recovered after", "s"),
            ("upright", ""),
        ],
    );
    let scenario = "[[step]]\nat = 0\nmode = \"stance\"\n\
                    [[step]]\nat = 6\nmode = \"locomotion\"\nvelocity = [0.2, 0, 0]\n\
                    [[step]]\nat = 13\nmode = \"stance\"\n[[step]]\nat = 15\n";
    for seed in seeds() {
        let o = f.run(seed, |sim, log| {
            let mut run = closed_loop(sim, scenario, 15.0, log);
            // 6 N·s: the trunk's velocity jumps by about 0.5 m/s.
            let h = start_heading(&run.sim);
            run.sim.pushes = vec![sideways_push(4.0, 6.0, h), sideways_push(10.0, 6.0, h)];
            run
        });
        let r = o.report(NOMINAL);
        let t = Timeline::of(&o.log);
        assert!(
            !t.ever_damped(),
            "seed {seed}: a push made the controller give up"
        );
        assert_eq!(t.last_fsm(), controller_status_t::FSM_STANCE, "seed {seed}");
        let series = truth_series(&o.log);
        let stand = recovery(&series, 4.0, 6.0, NOMINAL, STAND_BAND);
        let trot = recovery(&series, 10.0, 12.9, NOMINAL, TROT_BAND);
        f.push(
            seed,
            &[
                stand.max_height_deviation_m,
                stand.max_tilt_deg,
                stand.recovered_after_s.unwrap_or(f64::INFINITY),
                trot.max_height_deviation_m,
                trot.max_tilt_deg,
                trot.recovered_after_s.unwrap_or(f64::INFINITY),
                upright(&r),
            ],
        );
    }
    f.print();
    f.at_least("upright", 1.0);
    f.at_most("stand: max height deviation", 0.01); // worst 3.6 mm
    f.at_most("stand: max tilt", 6.0); // worst 3.0°
    f.at_most("stand: recovered after", 0.6); // worst 0.27 s
    f.at_most("trot: max height deviation", 0.07); // worst 37 mm
    f.at_most("trot: max tilt", 20.0); // worst 9.9°
                                       // Elliptic friction cones (feet that stick instead of creeping): worst 2.1 s on seed 2,
                                       // 1.15 s on the others (0.57 s with MuJoCo's default pyramidal cones).
    f.at_most("trot: recovered after", 3.0); // worst 1.14 s (2.1 s before the footholds followed the weight)
}

/// Pushes of growing size, one every `every` s from `first_at` s, until the robot falls or
/// does not recover: the largest impulse it came back from. `None` if it survived them all.
fn push_limit(seed: u64, f: &Figures, trotting: bool) -> (f64, Option<f64>) {
    const STEP: f64 = 1.0; // N·s per push
    const FIRST: f64 = 4.0; // N·s
    const LEVELS: usize = 16;
    let every = 2.5;
    let first_at = if trotting { 6.0 } else { 4.0 };
    let scenario = if trotting {
        "[[step]]\nat = 0\nmode = \"stance\"\n\
         [[step]]\nat = 4\nmode = \"locomotion\"\nvelocity = [0.2, 0, 0]\n[[step]]\nat = 60\n"
    } else {
        STANCE
    };
    let duration = first_at + every * LEVELS as f64;
    let pushes = |heading: f64| -> Vec<Push> {
        (0..LEVELS)
            .map(|k| {
                sideways_push(
                    first_at + every * k as f64,
                    FIRST + STEP * k as f64,
                    heading,
                )
            })
            .collect()
    };
    let mut pushed = Vec::new();
    let o = f.run(seed, |sim, log| {
        let mut run = closed_loop(sim, scenario, duration, log);
        pushed = pushes(start_heading(&run.sim));
        run.sim.pushes = pushed.clone();
        run.stop_on_fall = true;
        run
    });
    let series = truth_series(&o.log);
    let band = if trotting { TROT_BAND } else { STAND_BAND };
    let mut survived = 0.0;
    for p in &pushed {
        let impulse = p.force[0].hypot(p.force[1]) * p.duration;
        let r = recovery(&series, p.at, p.at + every - 0.05, NOMINAL, band);
        let fell = series.last().is_none_or(|x| x.t < p.at + every - 0.1);
        if fell || r.recovered_after_s.is_none_or(|t| t > 2.0) {
            return (survived, Some(impulse));
        }
        survived = impulse;
    }
    (survived, None)
}

#[test]
fn the_largest_sideways_push_survived_standing_and_trotting_is_found_over_10_seeds() {
    let mut f = Figures::new(
        "push-limit",
        &[
            ("stand: largest recovered", "N·s"),
            ("stand: first failed", "N·s"),
            ("trot: largest recovered", "N·s"),
            ("trot: first failed", "N·s"),
        ],
    );
    for seed in seeds() {
        let (stand, stand_failed) = push_limit(seed, &f, false);
        let (trot, trot_failed) = push_limit(seed, &f, true);
        f.push(
            seed,
            &[
                stand,
                stand_failed.unwrap_or(f64::INFINITY),
                trot,
                trot_failed.unwrap_or(f64::INFINITY),
            ],
        );
    }
    f.print();
    let (stand, seed) = f.min("stand: largest recovered");
    let (trot, trot_seed) = f.min("trot: largest recovered");
    println!(
        "push limit over the seeds: {stand} N·s standing (seed {seed}), {trot} N·s trotting (seed {trot_seed})"
    );
    // The search must end in a failure (the limit is real, not the end of the list) …
    f.at_most("stand: first failed", 19.0);
    f.at_most("trot: first failed", 19.0);
    // … above the 6 N·s of the recovery test.
    f.at_least("stand: largest recovered", 5.0); // least 6 N·s (most 7)
                                                 // Elliptic friction cones: least 4 N·s on seed 5 (4 to 16 over the seeds; 8 with the
                                                 // pyramidal default, whose feet crept sideways under the push).
    f.at_least("trot: largest recovered", 3.0); // least 6 N·s (4 before the footholds followed the weight)
}

#[test]
fn losing_10_percent_of_commands_trips_no_watchdog_over_10_seeds() {
    let mut f = Figures::new(
        "command-loss",
        &[
            ("lost", "%"),
            ("watchdog trips", ""),
            ("RMS forward error", "m/s"),
            ("upright", ""),
        ],
    );
    let scenario = include_str!("../../controller/scenarios/trot.toml");
    for seed in seeds() {
        let o = f.run(seed, |sim, log| {
            let mut run = closed_loop(sim, scenario, 17.0, log);
            run.command_loss = Some(CommandLoss::independent(0.1, seed));
            run
        });
        let r = o.report(NOMINAL);
        let l = r
            .locomotion
            .iter()
            .find(|l| l.command[0] == 0.3)
            .expect("trot");
        let t = Timeline::of(&o.log);
        f.push(
            seed,
            &[
                100.0 * o.robot.commands_dropped as f64 / o.robot.states_published as f64,
                f64::from(u8::from(!t.no_watchdog_trip())),
                l.rms_forward_velocity_error_mps,
                upright(&r),
            ],
        );
    }
    f.print();
    f.at_least("upright", 1.0);
    f.at_least("lost", 9.0);
    f.at_most("lost", 11.0);
    f.at_most("watchdog trips", 0.0);
    f.at_most("RMS forward error", 0.045); // worst 0.026 m/s (no loss: 0.026)
}

#[test]
fn bursts_of_lost_commands_just_under_the_watchdog_time_trip_nothing_over_10_seeds() {
    // 17 lost commands in a row are 42.5 ms without a command, under the 45 ms watchdog.
    const MAX_BURST: u32 = 17;
    let mut f = Figures::new(
        "command-bursts",
        &[
            ("bursts", ""),
            ("longest burst", "commands"),
            ("lost", "%"),
            ("watchdog trips", ""),
            ("RMS forward error", "m/s"),
            ("upright", ""),
        ],
    );
    let scenario = include_str!("../../controller/scenarios/trot.toml");
    for seed in seeds() {
        let o = f.run(seed, |sim, log| {
            let mut run = closed_loop(sim, scenario, 17.0, log);
            run.command_loss = Some(CommandLoss {
                probability: 0.01,
                max_burst: MAX_BURST,
                seed,
            });
            run
        });
        let r = o.report(NOMINAL);
        let l = r
            .locomotion
            .iter()
            .find(|l| l.command[0] == 0.3)
            .expect("trot");
        let t = Timeline::of(&o.log);
        f.push(
            seed,
            &[
                o.loss_bursts.len() as f64,
                f64::from(o.loss_bursts.iter().copied().max().unwrap_or(0)),
                100.0 * o.robot.commands_dropped as f64 / o.robot.states_published as f64,
                f64::from(u8::from(!t.no_watchdog_trip())),
                l.rms_forward_velocity_error_mps,
                upright(&r),
            ],
        );
    }
    f.print();
    f.at_least("upright", 1.0);
    f.at_least("bursts", 30.0);
    // The longest burst is long: the test reaches just under the watchdog time.
    let longest = f.max("longest burst").0;
    assert_eq!(
        longest,
        f64::from(MAX_BURST),
        "no burst of {MAX_BURST} in any seed"
    );
    f.at_most("watchdog trips", 0.0);
    f.at_most("RMS forward error", 0.05); // worst 0.026 m/s
}

/// Runs `first` until `kill_after` answered states, leaves the robot without a controller for
/// 200 states (0.5 s), then starts a new controller that asks for stance.
fn kill_and_restart(
    f: &Figures,
    seed: u64,
    first: &str,
    kill_after: u64,
    duration: f64,
) -> Outcome {
    f.run(seed, |sim, log| {
        let mut run = closed_loop(sim, first, duration, log);
        run.runs = vec![
            ControllerRun {
                max_states: Some(kill_after),
                ..ControllerRun::whole(first)
            },
            ControllerRun {
                pause_states: 200,
                ..ControllerRun::whole(STANCE)
            },
        ];
        run
    })
}

/// The final stance of a run, which must start after `after` (µs): its height and tilt errors.
fn final_stance(r: &Report, after: i64) -> (f64, f64) {
    let s = r.stance.last().expect("a final stance");
    assert!(
        s.start_s * 1e6 >= after as f64 - 1.0,
        "the last stance is the restarted one"
    );
    (
        s.max_abs_height_error_m,
        s.max_abs_roll_deg.max(s.max_abs_pitch_deg),
    )
}

#[test]
fn a_controller_killed_in_stance_or_mid_trot_leaves_the_robot_damping_within_45_to_50_ms_and_a_restarted_one_stands_it_up_over_10_seeds(
) {
    let mut f = Figures::new(
        "kill-and-restart",
        &[
            ("stance: damping after", "ms"),
            ("stance: back in stance after re-arming", "s"),
            ("stance: final height error", "m"),
            ("stance: final tilt", "°"),
            ("trot: damping after", "ms"),
            ("trot: fell", ""),
            ("trot: back in stance after re-arming", "s"),
            ("trot: final height error", "m"),
            ("trot: final tilt", "°"),
        ],
    );
    let trot = include_str!("../../controller/scenarios/trot.toml");
    for seed in seeds() {
        let o = kill_and_restart(&f, seed, STANCE, 1600, 12.0);
        let t = Timeline::of(&o.log);
        let (stance_delay, _, rearmed) = t.damping_and_rearm(1600);
        let back = t.stance_after(rearmed);
        let (stance_h, stance_tilt) = final_stance(&o.report(NOMINAL), back);
        let stance_back = (back - rearmed) as f64 * 1e-6;

        // Killed 7 s in, mid-trot: with two feet in the air the damped robot collapses and
        // may roll over; the new controller's stand-up begins with the self-righting.
        let o = kill_and_restart(&f, seed, trot, 2800, 16.0);
        let t = Timeline::of(&o.log);
        let (trot_delay, _, rearmed) = t.damping_and_rearm(2800);
        let r = o.report(NOMINAL);
        let back = t.stance_after(rearmed);
        let (trot_h, trot_tilt) = final_stance(&r, back);
        assert!(
            t.statuses
                .iter()
                .all(|(u, s, _)| *u <= rearmed || *s != controller_status_t::FSM_DAMPING),
            "seed {seed}: the restarted controller damped"
        );
        f.push(
            seed,
            &[
                stance_delay,
                stance_back,
                stance_h,
                stance_tilt,
                trot_delay,
                f64::from(u8::from(r.fall.is_some())),
                (back - rearmed) as f64 * 1e-6,
                trot_h,
                trot_tilt,
            ],
        );
    }
    f.print();
    // The watchdog (45 ms) trips at the first servo tick after it, and the next state (one
    // control period, 2.5 ms, later at most) reports it: within (45, 50] ms, never earlier.
    for c in ["stance: damping after", "trot: damping after"] {
        f.at_least(c, 45.0);
        f.at_most(c, 50.0);
    }
    f.at_most("stance: back in stance after re-arming", 3.0); // worst 2.0 s (the stand-up)
    f.at_most("trot: back in stance after re-arming", 8.0); // worst 6.2 s (righting, then the stand-up)
    for c in ["stance: final height error", "trot: final height error"] {
        f.at_most(c, 0.007); // worst 3.4 mm
    }
    for c in ["stance: final tilt", "trot: final tilt"] {
        f.at_most(c, 1.5); // worst 0.71°
    }
}

#[test]
fn lying_on_its_back_the_robot_rights_itself_and_stands_up_over_10_seeds() {
    let mut f = Figures::new(
        "on-back",
        &[
            ("in stance after", "s"),
            ("final height error", "m"),
            ("final tilt", "°"),
            ("feed-forward torque step", "N·m"),
            ("commanded torque step", "N·m"),
            ("upright", ""),
        ],
    );
    for seed in seeds() {
        let o = f.run(seed, |sim, log| {
            let mut run = closed_loop(sim, STANCE, 9.0, log);
            run.sim.initial_pose = locoman_sim::InitialPose::OnBack;
            run
        });
        let t = Timeline::of(&o.log);
        let r = o.report(NOMINAL);
        let back = t.stance_after(0);
        let (h, tilt) = final_stance(&r, back);
        f.push(
            seed,
            &[
                back as f64 * 1e-6,
                h,
                tilt,
                largest_step(&t.tau_ff),
                largest_step(&t.tau),
                // Passing upright for a moment while turning over is not standing: no fall.
                upright(&r),
            ],
        );
    }
    f.print();
    f.at_least("upright", 1.0);
    f.at_most("in stance after", 7.0); // worst 5.8 s (of a 9 s run)
    f.at_most("final height error", 0.007); // worst 3.4 mm
    f.at_most("final tilt", 1.5); // worst 0.69°
                                  // Through righting, rise and the hand-over to the WBIC.
    f.at_most("feed-forward torque step", 1.0); // worst 0.35 N·m
    f.at_most("commanded torque step", 7.5); // worst 5.3 N·m (3.6 before the drawn start pose)
}

#[test]
fn a_stance_foot_far_from_its_hip_stops_the_trot_and_returns_to_stance_over_10_seeds() {
    let mut f = Figures::new(
        "foot-offset",
        &[
            ("check fired at", "s"),
            ("back in stance after", "s"),
            ("upright", ""),
        ],
    );
    // A limit the trot itself exceeds: at 0.3 m/s the stance feet pass a few cm before and
    // behind their stand positions.
    let scenario = include_str!("../../controller/scenarios/trot.toml");
    for seed in seeds() {
        let o = f.run(seed, |sim, log| {
            let mut run = closed_loop(sim, scenario, 8.0, log);
            run.controller.fsm.max_foot_offset = 0.03;
            run
        });
        let t = Timeline::of(&o.log);
        let stopped = t
            .statuses
            .iter()
            .find(|(_, _, e)| e.contains("max_foot_offset"))
            .expect("the check fired")
            .0;
        let trotted = t
            .statuses
            .iter()
            .any(|(u, s, _)| *u < stopped && *s == controller_status_t::FSM_LOCOMOTION);
        assert!(
            trotted,
            "seed {seed}: the check fired before the trot began"
        );
        let back = t.stance_after(stopped);
        f.push(
            seed,
            &[
                stopped as f64 * 1e-6,
                (back - stopped) as f64 * 1e-6,
                upright(&o.report(NOMINAL)),
            ],
        );
    }
    f.print();
    f.at_least("upright", 1.0);
    // The trot starts at 3 s; the check must not fire before it (above) nor long after.
    f.at_least("check fired at", 3.0);
    f.at_most("check fired at", 4.0); // latest 3.25 s
                                      // The check fires as a foot lands off; then every leg steps once more, around its place
                                      // in the stand pose (the legs that just landed too): one gait period, 0.5 s, on every
                                      // seed. Before the stop placed its steps, stance followed on the next tick with the feet
                                      // where they were.
    f.at_least("back in stance after", 0.4975);
    f.at_most("back in stance after", 0.5025); // 0.500 s on every seed
}
