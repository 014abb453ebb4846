//! A controller tick allocates nothing after warm-up, through self-righting, stand-up, stance,
//! trotting and the manipulation modes (single foot and single gripper with end-effector
//! increments and their reach checks, bimanual with its plan, loco-manipulation): the robot states and operator
//! commands of a closed-loop MuJoCo run (the robot starting on its back) are replayed into a
//! fresh controller, counting this thread's allocations around every tick.

use lcm::log::Reader;
use locoman_controller::modes::Mode;
use locoman_controller::Controller;
use locoman_description::Description;
use locoman_tests::closed_loop::{sim_controller_config, ClosedLoop};
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, robot_state_t, user_command_t};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

#[test]
fn a_controller_tick_allocates_nothing_after_warm_up() {
    locoman_test_support::in_netns!();
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let log = dir.join("controller-no-alloc.lcmlog");
    // Bimanual first of all: it is refused unless the feet stand at the stand pose, and a
    // single-gripper exit leaves them a few centimetres off it.
    let scenario = "[[step]]\nat = 0\nmode = \"stance\"\n\
                    [[step]]\nat = 7\nmode = \"bimanual_manipulation\"\n\
                    [[step]]\nat = 18\nee_delta = { right = [0.03, 0, 0.03, 0, 0.3, 0], left = [0, 0.03, 0, 0.2, 0, 0] }\ngripper = [1, 1]\n\
                    [[step]]\nat = 19\nmode = \"stance\"\n\
                    [[step]]\nat = 35\nmode = \"single_foot_manipulation\"\n\
                    [[step]]\nat = 37.5\nee_delta = { right = [0.05, 0, 0.05, 0, 0, 0] }\n\
                    [[step]]\nat = 38.5\nee_delta = { right = [0, 0.5, 0, 0, 0, 0] }\n\
                    [[step]]\nat = 39\nmode = \"stance\"\n\
                    [[step]]\nat = 43\nmode = \"single_gripper_manipulation\"\nside = \"left\"\n\
                    [[step]]\nat = 47.5\nee_delta = { left = [0.03, 0, 0.03, 0, 0.3, 0] }\ngripper = [0, 1]\n\
                    [[step]]\nat = 48.5\nmode = \"stance\"\n\
                    [[step]]\nat = 54.5\nmode = \"loco_manipulation\"\n\
                    [[step]]\nat = 58.5\nvelocity = [0.2, 0, 0]\n\
                    [[step]]\nat = 60.5\nvelocity = [0, 0, 0]\nmode = \"stance\"\n\
                    [[step]]\nat = 64\nmode = \"locomotion\"\nvelocity = [0.3, 0, 0.2]\n\
                    [[step]]\nat = 68\nmode = \"stance\"\nvelocity = [0, 0, 0]\n\
                    [[step]]\nat = 71\n";
    let mut run = ClosedLoop::new("udpm://239.255.76.67:7781?ttl=0", scenario, 71.0, &log);
    run.sim.initial_pose = locoman_sim::InitialPose::OnBack;
    run.run_in_process();

    let mut controller = Controller::new(&Description::locoman(), sim_controller_config()).unwrap();
    let mut reader = Reader::open(&log).unwrap();
    let (mut ticks, mut counted, mut allocations) = (0u64, 0u64, 0usize);
    let mut seen = [false; 8];
    let mut righted_after_warm_up = 0u64;
    while let Some(ev) = reader.read_event().unwrap() {
        if ev.channel == channels::USER {
            let u: user_command_t = ev.decode().unwrap();
            controller.handle_user(&u);
        } else if ev.channel == channels::STATE {
            let s: robot_state_t = ev.decode().unwrap();
            let before = alloc_count::allocations();
            let out = controller.tick(&s);
            let fsm = out.status.fsm_state;
            let after = alloc_count::allocations();
            if ticks >= 400 && matches!(controller.state(), Mode::StandUp(u) if u.is_righting()) {
                righted_after_warm_up += 1;
            }
            ticks += 1;
            // Warm-up: the first second.
            if ticks > 400 {
                allocations += after - before;
                counted += 1;
                if after > before {
                    println!(
                        "tick {ticks} (robot time {:.4} s, FSM {fsm}): {} allocations",
                        s.utime as f64 * 1e-6,
                        after - before
                    );
                }
            }
            for (k, code) in [
                controller_status_t::FSM_STAND_UP,
                controller_status_t::FSM_STANCE,
                controller_status_t::FSM_LOCOMOTION,
                controller_status_t::FSM_DAMPING,
                controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
                controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION,
                controller_status_t::FSM_LOCO_MANIPULATION,
                controller_status_t::FSM_BIMANUAL_MANIPULATION,
            ]
            .iter()
            .enumerate()
            {
                seen[k] |= fsm == *code;
            }
        }
    }
    println!(
        "{counted} ticks counted after warm-up ({righted_after_warm_up} of them righting), \
         {allocations} allocations"
    );
    assert!(
        righted_after_warm_up > 200,
        "the replay rights the robot after the warm-up"
    );
    assert!(
        seen[0] && seen[1] && seen[2],
        "replay went through stand-up, stance, locomotion: {seen:?}"
    );
    assert!(
        seen[4] && seen[5] && seen[6] && seen[7],
        "replay went through the manipulation modes: {seen:?}"
    );
    assert!(!seen[3], "the replay tripped a safety check");
    assert!(counted > 3000);
    assert_eq!(
        allocations, 0,
        "{allocations} allocations in {counted} ticks"
    );
}
