//! MJCF for MuJoCo: the simulated world ([`World`]: physics options, floor, light) and the robot
//! of a [`Description`] as a nested `<body>` tree ([`robot_body`]), put together by
//! [`document`].
//!
//! The generated model is exactly the description's rigid-body tree: one MuJoCo body per
//! [`Body`](crate::Body) named after its link, placed by the joint origin, with the merged
//! mass properties as `fullinertia` (`inertiafromgeom="false"`, so geoms add no mass), one hinge
//! per joint named as in the URDF with its limits, and the URDF collision shapes as geoms.
//! With [`RobotMjcf::sites`] every [`Frame`](crate::Frame) becomes a site of the same name.
//! What the URDF does not have is added as MJCF text: parts inside a robot body
//! ([`RobotMjcf::attachments`], their actuators [`RobotMjcf::extra_actuators`]) and the scene
//! around the robot ([`World::scene`]).
//!
//! # Orders and conventions
//!
//! - MuJoCo numbers bodies, and so hinge joints and their `qpos`/`qvel` entries, depth-first
//!   through the XML. The description's body order (message order for LocoMan) is topological
//!   but not depth-first: the arm bodies (message indices 12..17) hang from the front calves.
//!   [`mujoco_order`] gives, for each MuJoCo body after the world body, the description body;
//!   MuJoCo hinge joint `j` (after the free joint) belongs to MuJoCo body `j + 1`, and
//!   [`mujoco_joint_index`] gives each description joint's place among MuJoCo's hinges.
//!   Attachments with joints of their own take their depth-first places among them too (a
//!   finger's hinge right after its link's), which these maps do not count: look joints up
//!   by name then.
//! - Actuators (with [`RobotMjcf::actuators`]) are declared in description order, so `ctrl[k]`
//!   drives joint `k` (the message index for LocoMan) whatever MuJoCo's body order is.
//! - The free joint (`<freejoint name="base"/>`) has `qpos` = (position, quaternion w x y z) of
//!   the base frame in the world and `qvel` = (linear velocity of the base origin in the WORLD
//!   frame, angular velocity in the BASE frame).
//! - The IMU (with [`RobotMjcf::imu_frame`]) is a site [`IMU_SITE`] at that frame carrying the
//!   sensors [`IMU_QUAT_SENSOR`] (`framequat`: site to world, w x y z), [`IMU_GYRO_SENSOR`]
//!   (`gyro`: angular velocity, site frame) and [`IMU_ACC_SENSOR`] (`accelerometer`: specific
//!   force, site frame, +g on z at rest), in that order in `sensordata`.

use crate::{Description, Shape};
use nalgebra::{Isometry3, Vector3};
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
    /// Contact softness of the floor, MuJoCo `solref` (time constant s, damping ratio).
    /// Default `None`: not written, so MuJoCo's default (0.02, 1) applies.
    pub floor_solref: Option<[f64; 2]>,
    /// MJCF elements of the scene (tables, objects), put into the world body after the robot
    /// so that the robot's bodies and its free joint come first. Default empty.
    pub scene: String,
}

impl Default for World {
    fn default() -> Self {
        World {
            timestep: 0.0005,
            gravity: [0.0, 0.0, -9.81],
            floor_friction: [1.0, 0.005, 0.0001],
            floor_solref: None,
            scene: String::new(),
        }
    }
}

impl World {
    /// A complete MJCF document with `bodies` (MJCF `<body>` elements) placed in the world body.
    pub fn to_mjcf(&self, bodies: &str) -> String {
        self.render("locoman_world", "", bodies, "")
    }

    /// The document: `head` goes before `<option>` (e.g. `<compiler>`), `bodies` into the world
    /// body, `tail` after it (e.g. `<actuator>`).
    fn render(&self, model: &str, head: &str, bodies: &str, tail: &str) -> String {
        let [gx, gy, gz] = self.gravity;
        let [s, t, r] = self.floor_friction;
        let solref = match self.floor_solref {
            Some([tc, dr]) => format!(" solref=\"{} {}\"", num(tc), num(dr)),
            None => String::new(),
        };
        let mut xml = String::new();
        let _ = writeln!(xml, "<mujoco model=\"{model}\">");
        xml.push_str(head);
        let _ = writeln!(
            xml,
            "  <option timestep=\"{}\" gravity=\"{gx} {gy} {gz}\" integrator=\"implicitfast\" cone=\"elliptic\" impratio=\"10\"/>",
            self.timestep
        );
        let _ = writeln!(xml, "  <worldbody>");
        let _ = writeln!(
            xml,
            "    <light pos=\"0 0 3\" dir=\"0 0 -1\" directional=\"true\"/>"
        );
        let _ = writeln!(
            xml,
            "    <geom name=\"floor\" type=\"plane\" size=\"0 0 0.05\" friction=\"{s} {t} {r}\"{solref}/>"
        );
        xml.push_str(bodies);
        xml.push('\n');
        xml.push_str(&self.scene);
        let _ = writeln!(xml, "  </worldbody>");
        xml.push_str(tail);
        let _ = writeln!(xml, "</mujoco>");
        xml
    }
}

/// Visualisation group of the frame sites ([`RobotMjcf::sites`]): one that MuJoCo's renderer
/// hides by default (it shows groups 0 to 2), so that pictures show the geoms only.
pub const FRAME_SITE_GROUP: u8 = 4;

/// Name of the IMU site (see [`RobotMjcf::imu_frame`]).
pub const IMU_SITE: &str = "imu";
/// Name of the IMU orientation sensor (`framequat` of [`IMU_SITE`], 4 values w x y z).
pub const IMU_QUAT_SENSOR: &str = "imu_quat";
/// Name of the IMU rate gyro (`gyro` at [`IMU_SITE`], 3 values, rad/s, site frame).
pub const IMU_GYRO_SENSOR: &str = "imu_gyro";
/// Name of the IMU accelerometer (`accelerometer` at [`IMU_SITE`], 3 values, m/s², site frame).
pub const IMU_ACC_SENSOR: &str = "imu_acc";

/// Options of the robot's MJCF.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotMjcf {
    /// Give the base a free joint named `base` (default true); without it the base is welded to
    /// the world.
    pub free_joint: bool,
    /// Position of the base in the world at `qpos0`, m. Default (0, 0, 0.45): with straight legs
    /// (q = 0) the feet then hang 4 mm above the floor.
    pub base_pos: [f64; 3],
    /// Armature (reflected rotor inertia) of every hinge, kg·m². Default 0, so that MuJoCo's
    /// mass matrix is exactly the description's; the sim-bridge may add the motors' rotors.
    pub armature: f64,
    /// Viscous damping of every hinge, N·m·s/rad. Default 0 (the URDF has none).
    pub damping: f64,
    /// Armature per joint, kg·m², in description joint order (joint `k` = body `k + 1`),
    /// overriding [`RobotMjcf::armature`]; joints past its end use the scalar. Default empty.
    pub joint_armature: Vec<f64>,
    /// Damping per joint, N·m·s/rad, in description joint order, overriding
    /// [`RobotMjcf::damping`] like `joint_armature`. Default empty.
    pub joint_damping: Vec<f64>,
    /// Dry (Coulomb) friction per joint, N·m (MuJoCo `frictionloss`), in description joint
    /// order; joints past its end, and zeros, get none (the attribute is not written).
    /// Default empty.
    pub joint_frictionloss: Vec<f64>,
    /// Put an IMU at this frame (e.g. `"trunk"`): a site [`IMU_SITE`] with the sensors
    /// [`IMU_QUAT_SENSOR`], [`IMU_GYRO_SENSOR`] and [`IMU_ACC_SENSOR`]. Default `None`. A name
    /// that is not a frame of the description leaves the site out, so MuJoCo refuses the
    /// document (unknown site).
    pub imu_frame: Option<String>,
    /// Emit the URDF collision shapes as geoms (default true).
    pub collisions: bool,
    /// Let the robot's geoms collide with each other (default false: they touch only the world,
    /// e.g. the floor). The stowed arms lie along the calves, so self-contact would need
    /// per-pair exclusions to be quiet.
    pub self_collisions: bool,
    /// Emit a site for every frame, named as the frame, in [`FRAME_SITE_GROUP`] (default
    /// false).
    pub sites: bool,
    /// Emit a `<motor>` per joint, named as the joint, in description order, with
    /// `ctrlrange` = ± the joint's effort limit (default true).
    pub actuators: bool,
    /// MJCF elements for parts the URDF does not have (a gripper's finger on its own hinge),
    /// by the name of the body they go into: written inside that body after its geoms and
    /// sites, before its child bodies. Default empty.
    pub attachments: Vec<(String, String)>,
    /// `<actuator>` children written after the joints' motors (so `ctrl[k]` still drives
    /// joint `k`), e.g. for the joints of [`RobotMjcf::attachments`]. Default empty.
    pub extra_actuators: String,
}

impl Default for RobotMjcf {
    fn default() -> Self {
        RobotMjcf {
            free_joint: true,
            base_pos: [0.0, 0.0, 0.45],
            armature: 0.0,
            damping: 0.0,
            joint_armature: Vec::new(),
            joint_damping: Vec::new(),
            joint_frictionloss: Vec::new(),
            imu_frame: None,
            collisions: true,
            self_collisions: false,
            sites: false,
            actuators: true,
            attachments: Vec::new(),
            extra_actuators: String::new(),
        }
    }
}

/// Shortest text that reads back as the same double (no negative zero).
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".to_string()
    } else if x.abs() < 1e-4 || x.abs() >= 1e7 {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn vec3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", num(v.x), num(v.y), num(v.z))
}

/// ` pos="..." quat="..."` of a pose, leaving out what is zero or identity.
fn placement(x: &Isometry3<f64>) -> String {
    let mut s = String::new();
    let p = x.translation.vector;
    if p != Vector3::zeros() {
        let _ = write!(s, " pos=\"{}\"", vec3(&p));
    }
    let q = x.rotation.quaternion();
    if q.i != 0.0 || q.j != 0.0 || q.k != 0.0 {
        let _ = write!(
            s,
            " quat=\"{} {} {} {}\"",
            num(q.w),
            num(q.i),
            num(q.j),
            num(q.k)
        );
    }
    s
}

/// The description bodies in MuJoCo's order: element `k` is the description body that becomes
/// MuJoCo body `k + 1` (MuJoCo body 0 is the world). It is the depth-first pre-order of the
/// tree with children in description order, which is how [`robot_body`] nests them.
pub fn mujoco_order(desc: &Description) -> Vec<usize> {
    let mut order = Vec::with_capacity(desc.bodies.len());
    let mut stack = vec![0];
    while let Some(b) = stack.pop() {
        order.push(b);
        let children = desc.bodies.iter().enumerate().rev();
        stack.extend(
            children
                .filter(|(_, c)| c.parent == Some(b))
                .map(|(i, _)| i),
        );
    }
    order
}

/// For each description joint `k` (body `k + 1`), its position among MuJoCo's hinge joints:
/// with the free joint, joint `k` is at `qpos[7 + index[k]]` and `qvel[6 + index[k]]`.
pub fn mujoco_joint_index(desc: &Description) -> Vec<usize> {
    let mut index = vec![0; desc.num_joints()];
    for (k, &b) in mujoco_order(desc).iter().enumerate().skip(1) {
        index[b - 1] = k - 1;
    }
    index
}

/// The robot as a nested MJCF `<body>` tree, to be placed in the world body.
pub fn robot_body(desc: &Description, opts: &RobotMjcf) -> String {
    let mut xml = String::new();
    write_body(&mut xml, desc, opts, 0, 2);
    xml
}

fn write_body(xml: &mut String, desc: &Description, opts: &RobotMjcf, b: usize, depth: usize) {
    let ind = "  ".repeat(depth);
    let body = &desc.bodies[b];
    match &body.joint {
        None => {
            let base = Isometry3::translation(opts.base_pos[0], opts.base_pos[1], opts.base_pos[2]);
            let _ = writeln!(
                xml,
                "{ind}<body name=\"{}\"{}>",
                body.name,
                placement(&base)
            );
            if opts.free_joint {
                let _ = writeln!(xml, "{ind}  <freejoint name=\"base\"/>");
            }
        }
        Some(joint) => {
            let _ = writeln!(
                xml,
                "{ind}<body name=\"{}\"{}>",
                body.name,
                placement(&joint.origin)
            );
            let l = &joint.limits;
            let range = if l.lower.is_finite() && l.upper.is_finite() {
                format!(
                    " range=\"{} {}\" limited=\"true\"",
                    num(l.lower),
                    num(l.upper)
                )
            } else {
                " limited=\"false\"".to_string()
            };
            let k = b - 1;
            let armature = opts.joint_armature.get(k).copied().unwrap_or(opts.armature);
            let damping = opts.joint_damping.get(k).copied().unwrap_or(opts.damping);
            let friction = match opts.joint_frictionloss.get(k) {
                Some(&f) if f != 0.0 => format!(" frictionloss=\"{}\"", num(f)),
                _ => String::new(),
            };
            let _ = writeln!(
                xml,
                "{ind}  <joint name=\"{}\" type=\"hinge\" axis=\"{}\"{range} armature=\"{}\" damping=\"{}\"{friction}/>",
                joint.name,
                vec3(&joint.axis),
                num(armature),
                num(damping)
            );
        }
    }
    let m = &body.inertia;
    let i = &m.inertia;
    let _ = writeln!(
        xml,
        "{ind}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
        vec3(&m.com),
        num(m.mass),
        num(i[(0, 0)]),
        num(i[(1, 1)]),
        num(i[(2, 2)]),
        num(i[(0, 1)]),
        num(i[(0, 2)]),
        num(i[(1, 2)])
    );
    if opts.collisions {
        // Robot geoms: contype 1 touches the world's geoms (contype = conaffinity = 1 by
        // default); conaffinity 0 keeps robot geoms from touching each other.
        let affinity = if opts.self_collisions { 1 } else { 0 };
        let on_body: Vec<_> = desc.collisions.iter().filter(|c| c.body == b).collect();
        for (k, c) in on_body.iter().enumerate() {
            let same_link = on_body.iter().filter(|o| o.link == c.link).count();
            let index = on_body[..k].iter().filter(|o| o.link == c.link).count();
            let name = if same_link == 1 {
                format!("{}_collision", c.link)
            } else {
                format!("{}_collision_{index}", c.link)
            };
            let (kind, size) = match &c.shape {
                Shape::Sphere { radius } => ("sphere", num(*radius)),
                Shape::Box { size } => ("box", vec3(&(size / 2.0))),
                Shape::Cylinder { radius, length } => (
                    "cylinder",
                    format!("{} {}", num(*radius), num(length / 2.0)),
                ),
                Shape::Capsule { radius, length } => {
                    ("capsule", format!("{} {}", num(*radius), num(length / 2.0)))
                }
                Shape::Mesh { filename } => {
                    let _ = writeln!(
                        xml,
                        "{ind}  <!-- {name}: mesh {filename} skipped (no mesh assets) -->"
                    );
                    continue;
                }
            };
            let _ = writeln!(
                xml,
                "{ind}  <geom name=\"{name}\" type=\"{kind}\" size=\"{size}\"{} contype=\"1\" conaffinity=\"{affinity}\"/>",
                placement(&c.placement)
            );
        }
    }
    if let Some(imu) = &opts.imu_frame {
        for f in desc.frames.iter().filter(|f| f.body == b && &f.name == imu) {
            let _ = writeln!(
                xml,
                "{ind}  <site name=\"{IMU_SITE}\"{} size=\"0.01\"/>",
                placement(&f.placement)
            );
        }
    }
    if opts.sites {
        for f in desc.frames.iter().filter(|f| f.body == b) {
            let _ = writeln!(
                xml,
                "{ind}  <site name=\"{}\"{} size=\"0.005\" group=\"{FRAME_SITE_GROUP}\"/>",
                f.name,
                placement(&f.placement)
            );
        }
    }
    for (name, part) in &opts.attachments {
        if *name == body.name {
            xml.push_str(part);
        }
    }
    for (c, child) in desc.bodies.iter().enumerate() {
        if child.parent == Some(b) {
            write_body(xml, desc, opts, c, depth + 1);
        }
    }
    let _ = writeln!(xml, "{ind}</body>");
}

/// A complete MJCF document: the world with the robot in it, `angle="radian"`,
/// `inertiafromgeom="false"`, the actuators when [`RobotMjcf::actuators`] is set and the IMU
/// sensors when [`RobotMjcf::imu_frame`] is.
pub fn document(desc: &Description, world: &World, opts: &RobotMjcf) -> String {
    let head = "  <compiler angle=\"radian\" autolimits=\"true\" inertiafromgeom=\"false\"/>\n";
    let mut tail = String::new();
    if (opts.actuators && desc.num_joints() > 0) || !opts.extra_actuators.is_empty() {
        let _ = writeln!(tail, "  <actuator>");
        let joints = desc.bodies.iter().filter_map(|b| b.joint.as_ref());
        for joint in joints.filter(|_| opts.actuators) {
            let e = joint.limits.effort;
            let range = if e.is_finite() {
                format!(" ctrlrange=\"{} {}\"", num(-e), num(e))
            } else {
                String::new()
            };
            let _ = writeln!(
                tail,
                "    <motor name=\"{0}\" joint=\"{0}\"{range}/>",
                joint.name
            );
        }
        tail.push_str(&opts.extra_actuators);
        let _ = writeln!(tail, "  </actuator>");
    }
    if opts.imu_frame.is_some() {
        let _ = writeln!(tail, "  <sensor>");
        let _ = writeln!(
            tail,
            "    <framequat name=\"{IMU_QUAT_SENSOR}\" objtype=\"site\" objname=\"{IMU_SITE}\"/>"
        );
        let _ = writeln!(
            tail,
            "    <gyro name=\"{IMU_GYRO_SENSOR}\" site=\"{IMU_SITE}\"/>"
        );
        let _ = writeln!(
            tail,
            "    <accelerometer name=\"{IMU_ACC_SENSOR}\" site=\"{IMU_SITE}\"/>"
        );
        let _ = writeln!(tail, "  </sensor>");
    }
    world.render(&desc.name, head, &robot_body(desc, opts), &tail)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mujoco_rs::prelude::*;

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

    #[test]
    fn per_joint_armature_and_damping_and_the_imu_reach_mujoco() {
        let desc = Description::locoman();
        let n = desc.num_joints();
        let opts = RobotMjcf {
            armature: 0.5,
            damping: 0.25,
            // One entry short: the last joint falls back to the scalars.
            joint_armature: (0..n - 1).map(|k| 0.001 * (k + 1) as f64).collect(),
            joint_damping: (0..n - 1).map(|k| 0.01 * (k + 1) as f64).collect(),
            imu_frame: Some("trunk".to_string()),
            ..RobotMjcf::default()
        };
        let xml = document(&desc, &World::default(), &opts);
        let model = MjModel::from_xml_string(&xml).unwrap_or_else(|e| panic!("{e}\n{xml}"));
        let index = mujoco_joint_index(&desc);
        for (k, i) in index.iter().enumerate() {
            let dof = 6 + i;
            let (a, d) = if k < n - 1 {
                (0.001 * (k + 1) as f64, 0.01 * (k + 1) as f64)
            } else {
                (0.5, 0.25)
            };
            assert_eq!(model.dof_armature()[dof], a, "joint {k}");
            assert_eq!(model.dof_damping()[dof], d, "joint {k}");
        }
        assert_eq!(model.ffi().nsensor, 3);
        assert_eq!(model.ffi().nsensordata, 10);
        let site = model.name_to_id(MjtObjBase::mjOBJ_SITE, IMU_SITE).unwrap();
        assert_eq!(model.site_bodyid()[site], 1, "on the trunk");
        for (name, adr) in [
            (IMU_QUAT_SENSOR, 0),
            (IMU_GYRO_SENSOR, 4),
            (IMU_ACC_SENSOR, 7),
        ] {
            let id = model.name_to_id(MjtObjBase::mjOBJ_SENSOR, name).unwrap();
            assert_eq!(model.sensor_adr()[id], adr, "{name}");
        }
        // Dropped from rest with every joint inside its limits, the robot falls freely: the
        // accelerometer measures no specific force (standing on the floor it reads +g on z:
        // sim-bridge tests).
        let mut data = MjData::new(&model);
        for j in 1..model.ffi().njnt as usize {
            let [lo, hi] = model.jnt_range()[j];
            data.qpos_mut()[model.jnt_qposadr()[j] as usize] = 0.5 * (lo + hi);
        }
        data.forward();
        let s = data.sensordata();
        assert_eq!(&s[..4], &[1.0, 0.0, 0.0, 0.0]);
        assert!(s[4..].iter().all(|v| v.abs() < 1e-9), "{s:?}");
        // Without the option the document has no IMU.
        let plain = document(&desc, &World::default(), &RobotMjcf::default());
        assert!(!plain.contains("<sensor>") && !plain.contains(IMU_SITE));
    }

    #[test]
    fn joint_friction_and_the_floor_solref_reach_mujoco_only_when_given() {
        let desc = Description::locoman();
        let n = desc.num_joints();
        let world = World {
            floor_solref: Some([0.03, 0.8]),
            ..World::default()
        };
        let opts = RobotMjcf {
            joint_frictionloss: (0..n).map(|k| if k == 2 { 0.0 } else { 0.1 }).collect(),
            ..RobotMjcf::default()
        };
        let model = MjModel::from_xml_string(&document(&desc, &world, &opts)).unwrap();
        let index = mujoco_joint_index(&desc);
        for (k, i) in index.iter().enumerate() {
            let want = if k == 2 { 0.0 } else { 0.1 };
            assert_eq!(model.dof_frictionloss()[6 + i], want, "joint {k}");
        }
        let floor = model.name_to_id(MjtObjBase::mjOBJ_GEOM, "floor").unwrap();
        assert_eq!(model.geom_solref()[floor], [0.03, 0.8]);
        let plain = document(&desc, &World::default(), &RobotMjcf::default());
        assert!(!plain.contains("frictionloss") && !plain.contains("solref"));
    }

    #[test]
    fn attachments_their_actuators_and_the_scene_land_where_they_are_named() {
        let desc = Description::locoman();
        let world = World {
            scene: "    <body name=\"box\" pos=\"1 0 0.1\"><freejoint/><inertial pos=\"0 0 0\" mass=\"1\" diaginertia=\"0.01 0.01 0.01\"/><geom type=\"box\" size=\"0.1 0.1 0.1\"/></body>\n".into(),
            ..World::default()
        };
        let opts = RobotMjcf {
            attachments: vec![(
                "FR_arm_link3".into(),
                "<body name=\"extra\"><joint name=\"extra\" axis=\"1 0 0\"/><inertial pos=\"0 0 0\" mass=\"0.01\" diaginertia=\"1e-6 1e-6 1e-6\"/></body>\n".into(),
            )],
            extra_actuators: "    <motor name=\"extra\" joint=\"extra\"/>\n".into(),
            ..RobotMjcf::default()
        };
        let xml = document(&desc, &world, &opts);
        let model = MjModel::from_xml_string(&xml).unwrap_or_else(|e| panic!("{e}\n{xml}"));
        let body = |name| model.name_to_id(MjtObjBase::mjOBJ_BODY, name).unwrap();
        assert_eq!(
            model.body_parentid()[body("extra")] as usize,
            body("FR_arm_link3")
        );
        // The robot's joints and motors first; the extra motor after them.
        let n = desc.num_joints();
        assert_eq!(model.ffi().nu as usize, n + 1);
        let extra = model.name_to_id(MjtObjBase::mjOBJ_JOINT, "extra").unwrap();
        assert_eq!(model.actuator_trnid()[n][0] as usize, extra);
        // The scene's body after the robot's, its free joint after the robot's.
        assert_eq!(body("trunk"), 1);
        assert_eq!(model.jnt_qposadr()[0], 0);
        assert!(body("box") > body("extra"));
        assert_eq!(model.body_parentid()[body("box")], 0);
    }

    #[test]
    fn numbers_are_written_so_they_read_back_exactly() {
        for x in [
            0.0,
            -0.0,
            0.1881,
            -2.4787446e-05,
            1.0 / 3.0,
            5.204,
            1e-20,
            3e9,
        ] {
            assert_eq!(num(x).parse::<f64>().unwrap(), x, "{}", num(x));
        }
        assert_eq!(num(-0.0), "0");
    }
}
