//! The simulated world as MJCF: physics options, floor and light, into which the robot model is
//! inserted.

use std::fmt::Write as _;

/// World settings. Defaults: a 0.5 ms physics step (the 2 kHz servo rate), Earth gravity, and
/// a rubber-on-floor friction of 1.0 sliding, 0.005 torsional, 0.0001 rolling (MuJoCo's
/// default contact friction).
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Physics time step, s.
    pub timestep: f64,
    /// Gravity, m/s², world frame (z up).
    pub gravity: [f64; 3],
    /// Floor friction: sliding, torsional, rolling.
    pub floor_friction: [f64; 3],
}

impl Default for World {
    fn default() -> Self {
        World {
            timestep: 0.0005,
            gravity: [0.0, 0.0, -9.81],
            floor_friction: [1.0, 0.005, 0.0001],
        }
    }
}

impl World {
    /// A complete MJCF document with `bodies` (MJCF `<body>` elements) placed in the world body.
    pub fn to_mjcf(&self, bodies: &str) -> String {
        let [gx, gy, gz] = self.gravity;
        let [s, t, r] = self.floor_friction;
        let mut xml = String::new();
        let _ = writeln!(xml, "<mujoco model=\"locoman_world\">");
        let _ = writeln!(
            xml,
            "  <option timestep=\"{}\" gravity=\"{gx} {gy} {gz}\" integrator=\"implicitfast\"/>",
            self.timestep
        );
        let _ = writeln!(xml, "  <worldbody>");
        let _ = writeln!(
            xml,
            "    <light pos=\"0 0 3\" dir=\"0 0 -1\" directional=\"true\"/>"
        );
        let _ = writeln!(
            xml,
            "    <geom name=\"floor\" type=\"plane\" size=\"0 0 0.05\" friction=\"{s} {t} {r}\"/>"
        );
        xml.push_str(bodies);
        xml.push('\n');
        let _ = writeln!(xml, "  </worldbody>");
        let _ = writeln!(xml, "</mujoco>");
        xml
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mujoco_rs::prelude::*;

    #[test]
    fn loaded_mujoco_is_the_pinned_version() {
        crate::check_mujoco_version().unwrap();
    }

    #[test]
    fn a_dropped_ball_comes_to_rest_on_the_floor() {
        let radius = 0.05;
        let world = World::default();
        let xml = world.to_mjcf(&format!(
            "<body name=\"ball\" pos=\"0 0 0.5\"><freejoint/><geom type=\"sphere\" size=\"{radius}\" mass=\"1\"/></body>"
        ));
        let model = MjModel::from_xml_string(&xml).expect("the world compiles");
        assert_eq!(model.ffi().opt.timestep, world.timestep);
        let mut data = MjData::new(&model);
        for _ in 0..(2.0 / world.timestep) as usize {
            data.step();
        }
        let z = data.qpos()[2];
        let vz = data.qvel()[2];
        // MuJoCo's soft contacts let the ball sink a little: within 2 mm of touching.
        assert!(
            (z - radius).abs() < 2e-3,
            "ball at z = {z}, expected about {radius}"
        );
        assert!(vz.abs() < 1e-3, "ball still moving at {vz} m/s");
        assert!((data.ffi().time - 2.0).abs() < 1e-9);
    }
}
