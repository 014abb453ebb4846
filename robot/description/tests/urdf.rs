//! The built-in LocoMan URDF and the loader's rules, checked against hand computations.

use locoman_description::{check_inertia, Description, Error, Shape, LOCOMAN_URDF};
use locoman_types::joints::NAMES;
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn builtin_urdf_loads_with_19_bodies_and_18_joints_in_message_order() {
    let desc = Description::locoman();
    assert_eq!(desc.name, "locoman");
    assert_eq!(desc.bodies.len(), 19);
    assert_eq!(desc.num_joints(), 18);
    assert_eq!(desc.bodies[0].name, "trunk");
    assert!(desc.bodies[0].parent.is_none() && desc.bodies[0].joint.is_none());
    for (i, body) in desc.bodies.iter().enumerate().skip(1) {
        let joint = body.joint.as_ref().unwrap();
        assert_eq!(joint.message_index, i - 1);
        assert_eq!(joint.name, format!("{}_joint", NAMES[i - 1]));
        assert!(body.parent.unwrap() < i, "topological order");
    }
    let parent = |child: &str| {
        let b = &desc.bodies[desc.body(child).unwrap()];
        desc.bodies[b.parent.unwrap()].name.clone()
    };
    assert_eq!(parent("FR_arm_link1"), "FR_calf");
    assert_eq!(parent("FL_arm_link1"), "FL_calf");
    assert_eq!(parent("RL_hip"), "trunk");
    assert_eq!(parent("FL_arm_link3"), "FL_arm_link2");
}

#[test]
fn builtin_urdf_has_a_frame_for_every_link() {
    let desc = Description::locoman();
    let robot = urdf_rs::read_from_string(LOCOMAN_URDF).unwrap();
    assert_eq!(desc.frames.len(), robot.links.len());
    for link in &robot.links {
        desc.frame(&link.name).unwrap();
    }
    for leg in ["FR", "FL", "RR", "RL"] {
        for part in ["hip", "thigh", "calf", "foot"] {
            desc.frame(&format!("{leg}_{part}")).unwrap();
        }
    }
    for arm in ["FR", "FL"] {
        for part in [
            "arm_mount",
            "arm_link1",
            "arm_link2",
            "arm_link3",
            "gripper",
        ] {
            desc.frame(&format!("{arm}_{part}")).unwrap();
        }
    }
    assert!(desc.frame("RR_gripper").is_err());
    // Fixed links sit where the URDF puts them in their body.
    let foot = &desc.frames[desc.frame("FL_foot").unwrap()];
    assert_eq!(desc.bodies[foot.body].name, "FL_calf");
    assert_eq!(
        foot.placement.translation.vector,
        Vector3::new(0.0, 0.0, -0.213)
    );
    let mount = &desc.frames[desc.frame("FR_arm_mount").unwrap()];
    assert_eq!(desc.bodies[mount.body].name, "FR_calf");
    assert_eq!(
        mount.placement.translation.vector,
        Vector3::new(0.0, -0.02, -0.182)
    );
    let gripper = &desc.frames[desc.frame("FL_gripper").unwrap()];
    assert_eq!(desc.bodies[gripper.body].name, "FL_arm_link3");
    assert_eq!(
        gripper.placement.translation.vector,
        Vector3::new(0.0, 0.0, 0.04)
    );
    // Joint 1 of the left arm: the mount's placement folded into the joint origin.
    let j1 = desc.bodies[desc.body("FL_arm_link1").unwrap()]
        .joint
        .as_ref()
        .unwrap();
    assert_eq!(
        j1.origin.translation.vector,
        Vector3::new(0.0, 0.02, -0.182)
    );
    // Frames are grouped by body, each body's own link first.
    for (i, body) in desc.bodies.iter().enumerate() {
        let own = &desc.frames[desc.frame(&body.name).unwrap()];
        assert_eq!(own.body, i);
        assert_eq!(own.placement, nalgebra::Isometry3::identity());
    }
    assert!(desc.frames.windows(2).all(|w| w[0].body <= w[1].body));
}

#[test]
fn total_mass_is_the_sum_of_the_urdf_link_masses() {
    let desc = Description::locoman();
    let robot = urdf_rs::read_from_string(LOCOMAN_URDF).unwrap();
    let urdf_mass: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
    assert!(
        close(desc.total_mass(), urdf_mass, 1e-12),
        "{} vs {urdf_mass}",
        desc.total_mass()
    );
    // Go1 (5.204 + 4 legs of 0.591 + 0.92 + 0.135862 + 0.06) plus two arms of
    // mount 0.035 + links 0.035 + 0.035 + 0.061.
    let expected = 5.204 + 4.0 * (0.591 + 0.92 + 0.135862 + 0.06) + 2.0 * (0.035 + 0.131);
    assert!(close(desc.total_mass(), expected, 1e-12));
    let arm: f64 = ["FR_arm_link1", "FR_arm_link2", "FR_arm_link3"]
        .iter()
        .map(|n| desc.bodies[desc.body(n).unwrap()].inertia.mass)
        .sum();
    assert!(close(arm, 0.131, 1e-15), "moving arm mass {arm}");
}

#[test]
fn every_link_and_body_inertia_is_physical() {
    let desc = Description::locoman();
    for body in &desc.bodies {
        check_inertia(body.inertia.mass, &body.inertia.inertia)
            .unwrap_or_else(|e| panic!("body {}: {e}", body.name));
    }
    let robot = urdf_rs::read_from_string(LOCOMAN_URDF).unwrap();
    for link in &robot.links {
        let i = &link.inertial.inertia;
        let m = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        if link.name.ends_with("_gripper") || link.name.ends_with("_knee") {
            assert_eq!(
                link.inertial.mass.value, 0.0,
                "gripper frames and knee pads carry no mass"
            );
            continue;
        }
        check_inertia(link.inertial.mass.value, &m)
            .unwrap_or_else(|e| panic!("link {}: {e}", link.name));
    }
}

#[test]
fn joint_limits_are_as_specified() {
    let desc = Description::locoman();
    let leg = [
        (-0.863, 0.863, 23.7, 30.1),
        (-0.686, 4.501, 23.7, 30.1),
        (-2.818, -0.888, 35.55, 20.06),
    ];
    let arm = [
        (-30f64.to_radians(), 250f64.to_radians()),
        (-105f64.to_radians(), 105f64.to_radians()),
        (-PI, PI),
    ];
    for (i, body) in desc.bodies.iter().enumerate().skip(1) {
        let j = body.joint.as_ref().unwrap();
        let l = &j.limits;
        let k = (i - 1) % 3;
        if i - 1 < 12 {
            let (lo, hi, effort, velocity) = leg[k];
            assert_eq!(
                (l.lower, l.upper, l.effort, l.velocity),
                (lo, hi, effort, velocity)
            );
        } else {
            let (lo, hi) = arm[k];
            assert_eq!(
                (l.lower, l.upper, l.effort, l.velocity),
                (lo, hi, 0.9, 10.0)
            );
        }
        let expected_axis = match (i - 1 < 12, k) {
            (true, 0) | (false, 1) => Vector3::x(),
            (true, _) | (false, 0) => Vector3::y(),
            (false, _) => Vector3::z(),
        };
        assert_eq!(j.axis, expected_axis, "{}", j.name);
    }
    // Ranges of motion 280°, 210°, 360° (appendix A).
    let j = |n: &str| desc.bodies[desc.body(n).unwrap()].joint.clone().unwrap();
    for (name, degrees) in [
        ("FR_arm_link1", 280.0),
        ("FL_arm_link2", 210.0),
        ("FR_arm_link3", 360.0),
    ] {
        let l = j(name).limits;
        assert!(
            close((l.upper - l.lower).to_degrees(), degrees, 1e-9),
            "{name}"
        );
    }
}

#[test]
fn leg_geometry_matches_the_go1() {
    let desc = Description::locoman();
    let origin = |n: &str| {
        desc.bodies[desc.body(n).unwrap()]
            .joint
            .as_ref()
            .unwrap()
            .origin
            .translation
            .vector
    };
    assert_eq!(origin("FR_hip"), Vector3::new(0.1881, -0.04675, 0.0));
    assert_eq!(origin("RL_hip"), Vector3::new(-0.1881, 0.04675, 0.0));
    assert_eq!(origin("RR_thigh"), Vector3::new(0.0, -0.08, 0.0));
    assert_eq!(origin("FL_thigh"), Vector3::new(0.0, 0.08, 0.0));
    assert_eq!(origin("RL_calf"), Vector3::new(0.0, 0.0, -0.213));
    assert_eq!(origin("FR_arm_link2"), Vector3::new(0.0, 0.0, 0.053));
    assert_eq!(origin("FR_arm_link3"), Vector3::new(0.0, 0.0, 0.086));
    // Foot spheres of radius 0.02 at the foot centres.
    for leg in ["FR", "FL", "RR", "RL"] {
        let feet: Vec<_> = desc
            .collisions
            .iter()
            .filter(|c| c.link == format!("{leg}_foot"))
            .collect();
        assert_eq!(feet.len(), 1);
        assert_eq!(feet[0].shape, Shape::Sphere { radius: 0.02 });
        assert_eq!(
            feet[0].placement.translation.vector,
            Vector3::new(0.0, 0.0, -0.213)
        );
        assert_eq!(desc.bodies[feet[0].body].name, format!("{leg}_calf"));
    }
}

#[test]
fn left_legs_mirror_the_right_legs() {
    let desc = Description::locoman();
    let inertia = |n: &str| desc.bodies[desc.body(n).unwrap()].inertia.clone();
    let s = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
    for part in ["hip", "thigh"] {
        let (r, l) = (
            inertia(&format!("FR_{part}")),
            inertia(&format!("FL_{part}")),
        );
        assert_eq!(l.com, s * r.com, "{part}");
        assert_eq!(l.inertia, s * r.inertia * s, "{part}");
    }
    // Rear hips mirror the front ones in x.
    let sx = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
    let (f, r) = (inertia("FR_hip"), inertia("RR_hip"));
    assert_eq!(r.com, sx * f.com);
    assert_eq!(r.inertia, sx * f.inertia * sx);
}

#[test]
fn generator_output_equals_the_committed_urdf() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new("python3")
        .arg("generate_urdf.py")
        .arg("--stdout")
        .current_dir(dir)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let generated = String::from_utf8(out.stdout).unwrap();
    if generated != LOCOMAN_URDF {
        let line = generated
            .lines()
            .zip(LOCOMAN_URDF.lines())
            .position(|(a, b)| a != b)
            .map_or(
                generated.lines().count().min(LOCOMAN_URDF.lines().count()),
                |i| i,
            );
        panic!(
            "locoman.urdf differs from generate_urdf.py's output from line {}: run \
             `python3 robot/description/generate_urdf.py`",
            line + 1
        );
    }
}

// ------------------------------------------------------------------------------------------
// Small hand-written URDFs
// ------------------------------------------------------------------------------------------

const INERTIAL: &str = r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{INERTIAL}</link>"#)
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="2" velocity="3"/></joint>"#
    )
}

fn robot(parts: &[String]) -> String {
    format!("<robot name=\"test\">{}</robot>", parts.concat())
}

fn load(parts: &[String]) -> Result<Description, Error> {
    Description::from_urdf_str(&robot(parts))
}

#[test]
fn a_chain_loads_in_depth_first_order_with_positions_as_message_indices() {
    let desc = load(&[
        link("base"),
        link("a"),
        link("b"),
        link("c"),
        joint("ja", "revolute", "base", "a"),
        joint("jc", "revolute", "base", "c"),
        joint("jb", "continuous", "a", "b"),
    ])
    .unwrap();
    let names: Vec<_> = desc.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["base", "a", "b", "c"]);
    let parents: Vec<_> = desc.bodies.iter().map(|b| b.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(1), Some(0)]);
    for (i, b) in desc.bodies.iter().enumerate().skip(1) {
        assert_eq!(b.joint.as_ref().unwrap().message_index, i - 1);
    }
    let jb = desc.bodies[2].joint.as_ref().unwrap();
    assert_eq!(jb.limits.lower, f64::NEG_INFINITY);
    assert_eq!(jb.limits.upper, f64::INFINITY);
    assert!(close(desc.total_mass(), 4.0, 0.0));
}

#[test]
fn a_rotated_inertial_and_a_fixed_child_are_merged_by_hand_computation() {
    // base: 2 kg at (0.1, 0, 0), principal moments (1, 2, 3) about the inertial frame's axes,
    // which is yawed by 90° (its x along the link's y): diag(2, 1, 3) in link axes.
    // tip, fixed at (0, 0, 0.5) rolled by 90° (its y along base z, its z along base -y): 1 kg at
    // (0, 0.2, 0) in tip axes = (0, 0, 0.7) in base; diag(0.1, 0.2, 0.3) -> diag(0.1, 0.3, 0.2).
    let urdf = format!(
        r#"<robot name="merge">
          <link name="base"><inertial><origin xyz="0.1 0 0" rpy="0 0 {half_pi}"/><mass value="2"/>
            <inertia ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"/></inertial></link>
          <link name="tip"><inertial><origin xyz="0 0.2 0"/><mass value="1"/>
            <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial>
            <collision><origin xyz="0 0 0.1"/><geometry><box size="0.1 0.2 0.3"/></geometry></collision></link>
          <link name="arm">{INERTIAL}</link>
          <joint name="fix" type="fixed"><origin xyz="0 0 0.5" rpy="{half_pi} 0 0"/>
            <parent link="base"/><child link="tip"/></joint>
          <joint name="hinge" type="revolute"><origin xyz="0.1 0 0"/><parent link="tip"/>
            <child link="arm"/><axis xyz="0 0 2"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        </robot>"#,
        half_pi = PI / 2.0
    );
    let desc = Description::from_urdf_str(&urdf).unwrap();
    assert_eq!(desc.bodies.len(), 2);
    let base = &desc.bodies[0].inertia;
    assert!(close(base.mass, 3.0, 1e-15));
    // CoM: (2·(0.1, 0, 0) + 1·(0, 0, 0.7)) / 3.
    let com = Vector3::new(0.2 / 3.0, 0.0, 0.7 / 3.0);
    assert!((base.com - com).norm() < 1e-15, "com {}", base.com);
    // Parallel axis: d1 = (1/30, 0, -7/30) for the 2 kg, d2 = (-2/30, 0, 14/30) for the 1 kg.
    let expected = Matrix3::new(
        2.0 + 0.1 + 294.0 / 900.0,
        0.0,
        42.0 / 900.0,
        0.0,
        1.0 + 0.3 + 300.0 / 900.0,
        0.0,
        42.0 / 900.0,
        0.0,
        3.0 + 0.2 + 6.0 / 900.0,
    );
    let worst = (base.inertia - expected).abs().max();
    assert!(
        worst < 1e-14,
        "inertia\n{}expected\n{expected}worst {worst:e}",
        base.inertia
    );

    // The fixed link's frame, the joint origin through it, and the normalised axis.
    let tip = &desc.frames[desc.frame("tip").unwrap()];
    assert_eq!(tip.body, 0);
    assert!((tip.placement.translation.vector - Vector3::new(0.0, 0.0, 0.5)).norm() < 1e-15);
    let r = tip.placement.rotation.to_rotation_matrix();
    assert!((r * Vector3::y() - Vector3::z()).norm() < 1e-15);
    let hinge = desc.bodies[1].joint.as_ref().unwrap();
    assert!((hinge.origin.translation.vector - Vector3::new(0.1, 0.0, 0.5)).norm() < 1e-15);
    assert!((hinge.origin.rotation.angle_to(&tip.placement.rotation)).abs() < 1e-15);
    assert_eq!(hinge.axis, Vector3::z());
    assert_eq!(desc.bodies[1].parent, Some(0));
    // The tip's collision box in the base body: (0, 0, 0.5) + Rx(90°)·(0, 0, 0.1).
    let c = &desc.collisions[0];
    assert_eq!((c.link.as_str(), c.body), ("tip", 0));
    assert!((c.placement.translation.vector - Vector3::new(0.0, -0.1, 0.5)).norm() < 1e-15);
}

#[test]
fn rpy_is_yaw_pitch_roll_about_fixed_axes() {
    let (r, p, y) = (0.3, -0.7, 1.1);
    let q = locoman_description::rotation_from_rpy([r, p, y]);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, r.cos(), -r.sin(), 0.0, r.sin(), r.cos());
    let ry = Matrix3::new(p.cos(), 0.0, p.sin(), 0.0, 1.0, 0.0, -p.sin(), 0.0, p.cos());
    let rz = Matrix3::new(y.cos(), -y.sin(), 0.0, y.sin(), y.cos(), 0.0, 0.0, 0.0, 1.0);
    let worst = (q.to_rotation_matrix().matrix() - rz * ry * rx).abs().max();
    assert!(worst < 1e-15, "{worst:e}");
}

#[test]
fn a_link_without_inertial_is_fine_when_something_fixed_to_it_has_mass() {
    let desc = load(&[
        link("base"),
        "<link name=\"a\"/>".into(),
        link("a_tip"),
        joint("ja", "revolute", "base", "a"),
        joint("fixed_tip", "fixed", "a", "a_tip"),
    ])
    .unwrap();
    assert_eq!(desc.bodies[1].inertia.mass, 1.0);
}

#[test]
fn locoman_joint_names_sort_by_message_index() {
    // The URDF lists the left arm's first joint before the FR leg: bodies still follow NAMES.
    let desc = load(&[
        link("trunk"),
        link("x"),
        link("y"),
        joint("FL_arm_j1_joint", "revolute", "trunk", "x"),
        joint("FR_hip_joint", "revolute", "trunk", "y"),
    ])
    .unwrap();
    let names: Vec<_> = desc.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["trunk", "y", "x"]);
    assert_eq!(desc.bodies[1].joint.as_ref().unwrap().message_index, 0);
    assert_eq!(desc.bodies[2].joint.as_ref().unwrap().message_index, 15);
}

#[test]
fn message_order_that_is_not_topological_is_an_error() {
    let err = load(&[
        link("trunk"),
        link("a"),
        link("b"),
        joint("FR_thigh_joint", "revolute", "trunk", "a"),
        joint("FR_hip_joint", "revolute", "a", "b"),
    ])
    .unwrap_err();
    assert_eq!(
        err,
        Error::NotTopological {
            joint: "FR_hip_joint".into(),
            index: 0,
            parent_joint: "FR_thigh_joint".into(),
            parent_index: 1
        }
    );
    assert!(err.to_string().contains("FR_hip_joint"), "{err}");
}

#[test]
fn unknown_parent_and_child_links_name_the_joint_and_the_link() {
    let err = load(&[link("base"), link("a"), joint("j", "revolute", "nope", "a")]).unwrap_err();
    assert_eq!(
        err,
        Error::UnknownParentLink {
            joint: "j".into(),
            link: "nope".into()
        }
    );
    assert!(err.to_string().contains("`j`") && err.to_string().contains("`nope`"));
    let err = load(&[link("base"), joint("j", "revolute", "base", "ghost")]).unwrap_err();
    assert_eq!(
        err,
        Error::UnknownChildLink {
            joint: "j".into(),
            link: "ghost".into()
        }
    );
}

#[test]
fn a_link_with_two_parents_is_an_error() {
    let err = load(&[
        link("base"),
        link("a"),
        link("b"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "a", "b"),
        joint("j3", "fixed", "base", "b"),
    ])
    .unwrap_err();
    assert_eq!(
        err,
        Error::TwoParents {
            link: "b".into(),
            first: "j2".into(),
            second: "j3".into()
        }
    );
}

#[test]
fn cycles_are_errors() {
    // Beside a root: a and b hang from each other.
    let err = load(&[
        link("base"),
        link("a"),
        link("b"),
        joint("j1", "revolute", "a", "b"),
        joint("j2", "revolute", "b", "a"),
    ])
    .unwrap_err();
    assert!(
        matches!(&err, Error::Cycle { link } if link == "a" || link == "b"),
        "{err}"
    );
    // Nothing but the cycle: no root at all.
    let err = load(&[
        link("a"),
        link("b"),
        joint("j1", "revolute", "a", "b"),
        joint("j2", "revolute", "b", "a"),
    ])
    .unwrap_err();
    assert!(matches!(err, Error::Cycle { .. }), "{err}");
    // A joint from a link to itself.
    let err = load(&[link("base"), link("a"), joint("j", "fixed", "a", "a")]).unwrap_err();
    assert_eq!(err, Error::Cycle { link: "a".into() });
}

#[test]
fn more_than_one_root_is_an_error() {
    let err = load(&[
        link("a"),
        link("b"),
        link("c"),
        joint("j", "revolute", "a", "c"),
    ])
    .unwrap_err();
    assert_eq!(
        err,
        Error::MultipleRoots {
            roots: vec!["a".into(), "b".into()]
        }
    );
    assert!(err.to_string().contains("a, b"), "{err}");
}

#[test]
fn a_massless_moving_body_names_its_link() {
    let err = load(&[
        link("base"),
        "<link name=\"ghost\"/>".into(),
        joint("j", "revolute", "base", "ghost"),
    ])
    .unwrap_err();
    assert_eq!(
        err,
        Error::MissingInertial {
            link: "ghost".into()
        }
    );
    // A massless floating base with nothing fixed to it.
    let err = load(&[
        "<link name=\"base\"/>".into(),
        link("a"),
        joint("j", "revolute", "base", "a"),
    ])
    .unwrap_err();
    assert_eq!(
        err,
        Error::MissingInertial {
            link: "base".into()
        }
    );
}

#[test]
fn non_physical_inertias_name_the_link() {
    let with = |inertia: &str, mass: &str| {
        load(&[
            link("base"),
            format!(r#"<link name="bad"><inertial><mass value="{mass}"/><inertia {inertia}/></inertial></link>"#),
            joint("j", "revolute", "base", "bad"),
        ])
        .unwrap_err()
    };
    let diag = |x: f64, y: f64, z: f64| {
        format!(r#"ixx="{x}" ixy="0" ixz="0" iyy="{y}" iyz="0" izz="{z}""#)
    };
    for (err, what) in [
        (with(&diag(1.0, 1.0, 3.0), "1"), "triangle"),
        (with(&diag(-1.0, 1.0, 1.0), "1"), "positive"),
        (with(&diag(1.0, 1.0, 1.0), "-1"), "mass"),
        (with(&diag(1.0, 1.0, 1.0), "0"), "zero mass"),
        (
            with(r#"ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1""#, "1"),
            "positive",
        ),
    ] {
        match &err {
            Error::NonPhysicalInertia { link, reason } => {
                assert_eq!(link, "bad");
                assert!(reason.contains(what), "{reason} should mention {what}");
            }
            other => panic!("expected a non-physical inertia, got {other}"),
        }
        assert!(err.to_string().contains("`bad`"));
    }
}

#[test]
fn unsupported_joint_types_name_the_joint_and_type() {
    for kind in ["prismatic", "floating", "planar"] {
        let err = load(&[link("base"), link("a"), joint("slide", kind, "base", "a")]).unwrap_err();
        assert_eq!(
            err,
            Error::UnsupportedJoint {
                joint: "slide".into(),
                joint_type: kind.into()
            }
        );
        assert!(err.to_string().contains(kind));
    }
}

#[test]
fn a_zero_axis_is_an_error() {
    let j = r#"<joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#;
    let err = load(&[link("base"), link("a"), j.into()]).unwrap_err();
    assert_eq!(err, Error::ZeroAxis { joint: "j".into() });
}

#[test]
fn a_revolute_joint_without_limits_is_an_error() {
    let j = r#"<joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/></joint>"#;
    let err = load(&[link("base"), link("a"), j.into()]).unwrap_err();
    assert!(
        matches!(&err, Error::InvalidLimits { joint, .. } if joint == "j"),
        "{err}"
    );
    let j = r#"<joint name="k" type="revolute"><parent link="base"/><child link="a"/><limit lower="1" upper="-1" effort="1" velocity="1"/></joint>"#;
    let err = load(&[link("base"), link("a"), j.into()]).unwrap_err();
    assert!(
        matches!(&err, Error::InvalidLimits { joint, .. } if joint == "k"),
        "{err}"
    );
}

#[test]
fn duplicate_names_are_errors() {
    let err = load(&[link("base"), link("base")]).unwrap_err();
    assert_eq!(
        err,
        Error::DuplicateLink {
            link: "base".into()
        }
    );
    let err = load(&[
        link("base"),
        link("a"),
        link("b"),
        joint("j", "revolute", "base", "a"),
        joint("j", "revolute", "base", "b"),
    ])
    .unwrap_err();
    assert_eq!(err, Error::DuplicateJoint { joint: "j".into() });
}

#[test]
fn unknown_frame_and_body_names_are_errors() {
    let desc = Description::locoman();
    assert_eq!(
        desc.frame("RR_gripper"),
        Err(Error::UnknownFrame {
            name: "RR_gripper".into()
        })
    );
    assert_eq!(
        desc.body("FR_foot"),
        Err(Error::UnknownBody {
            name: "FR_foot".into()
        })
    );
}

#[test]
fn xml_errors_carry_the_parser_message() {
    let err =
        Description::from_urdf_str("<robot name=\"x\"><link name=\"a\"></robot>").unwrap_err();
    match &err {
        Error::Parse { message } => assert!(!message.is_empty()),
        other => panic!("expected a parse error, got {other}"),
    }
    let err = Description::from_urdf_str("<robot name=\"x\"></robot>").unwrap_err();
    assert_eq!(err, Error::NoLinks);
}

#[test]
fn from_file_reads_the_committed_urdf_and_names_a_missing_file() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/locoman.urdf");
    assert_eq!(
        Description::from_file(path).unwrap(),
        Description::locoman()
    );
    let err = Description::from_file("/nonexistent/robot.urdf").unwrap_err();
    assert!(
        matches!(&err, Error::Io { path, .. } if path.ends_with("robot.urdf")),
        "{err}"
    );
    assert!(err.to_string().contains("/nonexistent/robot.urdf"));
}
