//! What is around the robot besides the floor ([`crate::Scene`]): the MJCF of each scene, put
//! into the world after the robot.
//!
//! - `flat`: the floor only.
//! - `cube`: a 50 g cube of side [`CUBE_SIZE`] (a free body named [`CUBE`], reported in
//!   `sim_truth_t`'s objects) resting on a fixed table, a box [`TABLE_SIZE`] wide whose top is
//!   at the cube's bottom, centred under it, standing on the floor. The cube's centre is
//!   [`crate::SimConfig::cube_position`] in the robot's start frame (both turned with the
//!   start heading, [`crate::Realization::start_to_world`]); its default puts it within
//!   reach of the right gripper (docs/SIMULATION.md has the computation).

use std::fmt::Write as _;

use crate::{Realization, Scene, SimConfig};

/// Name of the cube's body, joint and geom in the `cube` scene.
pub const CUBE: &str = "cube";
/// Name of the table's geom in the `cube` scene.
pub const TABLE: &str = "table";
/// Side of the cube, m.
pub const CUBE_SIZE: f64 = 0.03;
/// Mass of the cube, kg.
pub const CUBE_MASS: f64 = 0.05;
/// Footprint of the table, m (x, y): 10 × 10 cm, room for the cube and a gripper's jaws
/// around it, small enough to stay clear of the legs.
pub const TABLE_SIZE: [f64; 2] = [0.1, 0.1];
/// Lowest table drawn, m: a cube closer to the floor than this rests on the floor itself.
const MIN_TABLE_HEIGHT: f64 = 1e-3;

/// Height of the table under a cube centred at `cube_position`, m (0: no table).
pub fn table_height(cube_position: [f64; 3]) -> f64 {
    let h = cube_position[2] - CUBE_SIZE / 2.0;
    if h < MIN_TABLE_HEIGHT {
        0.0
    } else {
        h
    }
}

/// The scene's MJCF elements (for the world body, after the robot), placed in the start
/// frame of `real`.
pub fn mjcf(config: &SimConfig, real: &Realization) -> String {
    let mut xml = String::new();
    match config.scene {
        Scene::Flat => {}
        Scene::Cube => {
            let [x, y, z] = real.start_to_world(config.cube_position);
            let [qw, qx, qy, qz] = real.start_quat();
            let h = table_height(config.cube_position);
            if h > 0.0 {
                let [sx, sy] = TABLE_SIZE;
                let _ = writeln!(
                    xml,
                    "    <geom name=\"{TABLE}\" type=\"box\" size=\"{} {} {}\" pos=\"{x} {y} {}\" quat=\"{qw} {qx} {qy} {qz}\"/>",
                    sx / 2.0,
                    sy / 2.0,
                    h / 2.0,
                    h / 2.0
                );
            }
            // A solid cube's inertia about its centre: m·s²/6 on every axis.
            let s = CUBE_SIZE / 2.0;
            let i = CUBE_MASS * CUBE_SIZE * CUBE_SIZE / 6.0;
            let _ = writeln!(
                xml,
                "    <body name=\"{CUBE}\" pos=\"{x} {y} {z}\" quat=\"{qw} {qx} {qy} {qz}\">\n      <freejoint name=\"{CUBE}\"/>\n      \
                 <inertial pos=\"0 0 0\" mass=\"{CUBE_MASS}\" diaginertia=\"{i:e} {i:e} {i:e}\"/>\n      \
                 <geom name=\"{CUBE}\" type=\"box\" size=\"{s} {s} {s}\"/>\n    </body>"
            );
        }
    }
    xml
}
