//! The generated MJCF compiled by real MuJoCo: the same bodies, joints, masses, inertias and
//! frames as the description, checked against a small forward kinematics written here.

use locoman_description::mjcf::{self, mujoco_order, RobotMjcf, World};
use locoman_description::Description;
use mujoco_rs::prelude::*;
use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};

fn compile(desc: &Description, opts: &RobotMjcf) -> MjModel {
    let xml = mjcf::document(desc, &World::default(), opts);
    MjModel::from_xml_string(&xml).unwrap_or_else(|e| panic!("MJCF does not compile: {e}\n{xml}"))
}

fn with_sites() -> RobotMjcf {
    RobotMjcf {
        sites: true,
        ..RobotMjcf::default()
    }
}

fn name(model: &MjModel, kind: MjtObjBase, id: usize) -> String {
    model.id_to_name(kind, id).unwrap_or("").to_string()
}

/// Pose of every body in the world: base pose `x_wb`, joint positions `q` in body order.
fn fk(desc: &Description, x_wb: Isometry3<f64>, q: &[f64]) -> Vec<Isometry3<f64>> {
    let mut x = vec![x_wb; desc.bodies.len()];
    for (i, body) in desc.bodies.iter().enumerate().skip(1) {
        let joint = body.joint.as_ref().unwrap();
        let turn = UnitQuaternion::from_axis_angle(&Unit::new_normalize(joint.axis), q[i - 1]);
        x[i] = x[body.parent.unwrap()]
            * joint.origin
            * Isometry3::from_parts(Translation3::identity(), turn);
    }
    x
}

/// Whole-robot centre of mass from the description's bodies placed by `fk`.
fn com(desc: &Description, x: &[Isometry3<f64>]) -> Vector3<f64> {
    let mut sum = Vector3::zeros();
    for (body, x) in desc.bodies.iter().zip(x) {
        sum += body.inertia.mass * x.transform_point(&body.inertia.com.into()).coords;
    }
    sum / desc.total_mass()
}

/// Sets MuJoCo's qpos from a base pose and our joint vector (body order), through the joint names.
fn set_qpos(
    model: &MjModel,
    data: &mut MjData<&MjModel>,
    desc: &Description,
    x_wb: &Isometry3<f64>,
    q: &[f64],
) {
    let qpos = data.qpos_mut();
    let p = x_wb.translation.vector;
    let r = x_wb.rotation.quaternion();
    qpos[..7].copy_from_slice(&[p.x, p.y, p.z, r.w, r.i, r.j, r.k]);
    for j in 1..model.ffi().njnt as usize {
        let body = desc
            .body(&name(
                model,
                MjtObjBase::mjOBJ_BODY,
                model.jnt_bodyid()[j] as usize,
            ))
            .unwrap();
        qpos[model.jnt_qposadr()[j] as usize] = q[body - 1];
    }
}

#[test]
fn mjcf_compiles_with_the_description_sizes() {
    let desc = Description::locoman();
    let model = compile(&desc, &RobotMjcf::default());
    let m = model.ffi();
    assert_eq!(m.nbody, 20, "world + 19 bodies");
    assert_eq!(m.njnt, 19, "free joint + 18 hinges");
    assert_eq!(m.nq, 25);
    assert_eq!(m.nv, 24);
    assert_eq!(m.nu, 18);
    assert_eq!(name(&model, MjtObjBase::mjOBJ_JOINT, 0), "base");
    // Foot spheres, trunk box, hip cylinders, leg and arm boxes.
    assert_eq!(m.ngeom as usize, 1 + desc.collisions.len());
    assert!(model
        .name_to_id(MjtObjBase::mjOBJ_GEOM, "FR_foot_collision")
        .is_some());
}

#[test]
fn mujoco_joint_order_is_the_depth_first_order_that_mujoco_order_reports() {
    let desc = Description::locoman();
    let model = compile(&desc, &RobotMjcf::default());
    let order = mujoco_order(&desc);
    assert_eq!(order.len(), desc.bodies.len());
    for (k, &b) in order.iter().enumerate() {
        assert_eq!(
            name(&model, MjtObjBase::mjOBJ_BODY, k + 1),
            desc.bodies[b].name
        );
    }
    assert_eq!(model.ffi().njnt as usize, order.len());
    for (j, &b) in order.iter().enumerate().skip(1) {
        let ours = desc.bodies[b].joint.as_ref().unwrap();
        assert_eq!(name(&model, MjtObjBase::mjOBJ_JOINT, j), ours.name);
        assert_eq!(model.jnt_bodyid()[j] as usize, j + 1);
        assert_eq!(model.jnt_qposadr()[j] as usize, 6 + j);
        assert_eq!(model.jnt_dofadr()[j] as usize, 5 + j);
        let range = model.jnt_range()[j];
        assert_eq!((range[0], range[1]), (ours.limits.lower, ours.limits.upper));
        assert!(model.jnt_limited()[j]);
        let axis = model.jnt_axis()[j];
        assert_eq!(Vector3::from(axis), ours.axis);
    }
    let index = mjcf::mujoco_joint_index(&desc);
    for (k, body) in desc.bodies.iter().enumerate().skip(1) {
        let j = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, &body.joint.as_ref().unwrap().name)
            .unwrap();
        assert_eq!(model.jnt_qposadr()[j] as usize, 7 + index[k - 1]);
        assert_eq!(model.jnt_dofadr()[j] as usize, 6 + index[k - 1]);
    }
    // The legs come first and keep their message order; each arm follows its calf.
    let expected: Vec<&str> = [
        "FR_hip",
        "FR_thigh",
        "FR_calf",
        "FR_arm_j1",
        "FR_arm_j2",
        "FR_arm_j3",
        "FL_hip",
        "FL_thigh",
        "FL_calf",
        "FL_arm_j1",
        "FL_arm_j2",
        "FL_arm_j3",
        "RR_hip",
        "RR_thigh",
        "RR_calf",
        "RL_hip",
        "RL_thigh",
        "RL_calf",
    ]
    .to_vec();
    let mujoco: Vec<String> = (1..19)
        .map(|j| name(&model, MjtObjBase::mjOBJ_JOINT, j))
        .collect();
    let stems: Vec<&str> = mujoco
        .iter()
        .map(|n| n.strip_suffix("_joint").unwrap())
        .collect();
    assert_eq!(stems, expected);
    // Actuators stay in description (= message) order.
    for (k, body) in desc.bodies.iter().enumerate().skip(1) {
        let joint = body.joint.as_ref().unwrap();
        assert_eq!(name(&model, MjtObjBase::mjOBJ_ACTUATOR, k - 1), joint.name);
        let target = model.actuator_trnid()[k - 1][0] as usize;
        assert_eq!(name(&model, MjtObjBase::mjOBJ_JOINT, target), joint.name);
        let range = model.actuator_ctrlrange()[k - 1];
        assert_eq!(
            (range[0], range[1]),
            (-joint.limits.effort, joint.limits.effort)
        );
    }
}

#[test]
fn mujoco_masses_and_inertias_equal_the_description() {
    let desc = Description::locoman();
    let model = compile(&desc, &RobotMjcf::default());
    let total: f64 = model.body_mass().iter().sum();
    assert!(
        (total - desc.total_mass()).abs() < 1e-12,
        "{total} vs {}",
        desc.total_mass()
    );
    for (k, &b) in mujoco_order(&desc).iter().enumerate() {
        let ours = &desc.bodies[b].inertia;
        let id = k + 1;
        assert_eq!(model.body_mass()[id], ours.mass, "{}", desc.bodies[b].name);
        let ipos = Vector3::from(model.body_ipos()[id]);
        assert!(
            (ipos - ours.com).norm() < 1e-15,
            "{}: {ipos} vs {}",
            desc.bodies[b].name,
            ours.com
        );
        // MuJoCo stores principal moments in the frame iquat: rotate them back.
        let [w, x, y, z] = model.body_iquat()[id];
        let r = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)).to_rotation_matrix();
        let principal = Matrix3::from_diagonal(&Vector3::from(model.body_inertia()[id]));
        let full = r.matrix() * principal * r.matrix().transpose();
        let worst = (full - ours.inertia).abs().max();
        let scale = ours.inertia.abs().max();
        assert!(
            worst < 1e-12 * scale,
            "{}: MuJoCo\n{full}ours\n{}worst {worst:e}",
            desc.bodies[b].name,
            ours.inertia
        );
    }
}

#[test]
fn frames_and_com_agree_with_our_kinematics_at_zero_and_at_a_random_pose() {
    let desc = Description::locoman();
    let model = compile(&desc, &with_sites());
    assert_eq!(model.ffi().nsite as usize, desc.frames.len());
    let mut data = MjData::new(&model);

    // A fixed pseudo-random pose inside the limits (no rand dependency needed for this).
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let random_q: Vec<f64> = desc.bodies[1..]
        .iter()
        .map(|b| {
            let l = &b.joint.as_ref().unwrap().limits;
            l.lower + (l.upper - l.lower) * uniform()
        })
        .collect();
    let base_zero = Isometry3::translation(0.0, 0.0, 0.45);
    let base_random = Isometry3::from_parts(
        Translation3::new(0.3, -0.2, 0.5),
        UnitQuaternion::from_euler_angles(0.2, -0.3, 1.0),
    );

    for (x_wb, q) in [(base_zero, vec![0.0; 18]), (base_random, random_q)] {
        set_qpos(&model, &mut data, &desc, &x_wb, &q);
        data.forward();
        let x = fk(&desc, x_wb, &q);
        let mut worst: f64 = 0.0;
        for frame in &desc.frames {
            // Sites, like bodies, are numbered in MuJoCo's depth-first order: look them up.
            let s = model
                .name_to_id(MjtObjBase::mjOBJ_SITE, &frame.name)
                .unwrap();
            let x_wf = x[frame.body] * frame.placement;
            let p = Vector3::from(data.site_xpos()[s]);
            let m = data.site_xmat()[s];
            let r = Matrix3::new(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]);
            worst = worst.max((p - x_wf.translation.vector).norm());
            worst = worst.max(
                (r - x_wf.rotation.to_rotation_matrix().matrix())
                    .abs()
                    .max(),
            );
        }
        assert!(worst < 1e-12, "frames differ from MuJoCo by {worst:e}");
        // The root body's subtree is the whole robot.
        let mj_com = Vector3::from(data.subtree_com()[1]);
        let ours = com(&desc, &x);
        assert!((mj_com - ours).norm() < 1e-12, "CoM {mj_com} vs {ours}");
    }
}

#[test]
fn free_joint_velocity_is_linear_in_world_and_angular_in_base_frame() {
    let desc = Description::locoman();
    let model = compile(&desc, &RobotMjcf::default());
    let mut data = MjData::new(&model);
    let x_wb = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.5),
        UnitQuaternion::from_euler_angles(0.4, 0.1, -0.8),
    );
    set_qpos(&model, &mut data, &desc, &x_wb, &[0.0; 18]);
    let v = Vector3::new(0.3, -0.1, 0.2);
    let w_b = Vector3::new(0.5, 1.0, -0.7);
    data.qvel_mut()[..6].copy_from_slice(&[v.x, v.y, v.z, w_b.x, w_b.y, w_b.z]);
    data.forward();
    // cvel: (angular; linear) of the root, world axes, linear at the subtree CoM of the world.
    let c = data.cvel()[1];
    let w_w = x_wb.rotation * w_b;
    assert!((Vector3::new(c[0], c[1], c[2]) - w_w).norm() < 1e-12);
    let reference = Vector3::from(data.subtree_com()[0]);
    let expected = v + w_w.cross(&(reference - x_wb.translation.vector));
    assert!((Vector3::new(c[3], c[4], c[5]) - expected).norm() < 1e-12);
}

#[test]
fn a_small_urdf_with_a_continuous_joint_and_fixed_base_compiles() {
    let urdf = r#"<robot name="pendulum">
      <link name="base"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
      <link name="bob"><inertial><origin xyz="0 0 -0.5" rpy="0.3 0 0"/><mass value="2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial>
        <collision><origin xyz="0 0 -0.5"/><geometry><capsule radius="0.05" length="0.2"/></geometry></collision>
        <collision><geometry><mesh filename="bob.stl"/></geometry></collision></link>
      <joint name="swing" type="continuous"><origin xyz="0 0 1" rpy="0 0.5 0"/><parent link="base"/><child link="bob"/><axis xyz="1 1 0"/></joint>
    </robot>"#;
    let desc = Description::from_urdf_str(urdf).unwrap();
    let opts = RobotMjcf {
        free_joint: false,
        sites: true,
        ..RobotMjcf::default()
    };
    let xml = mjcf::document(&desc, &World::default(), &opts);
    assert!(xml.contains("mesh bob.stl skipped"), "{xml}");
    let model = MjModel::from_xml_string(&xml).unwrap_or_else(|e| panic!("{e}\n{xml}"));
    assert_eq!(
        (model.ffi().njnt, model.ffi().nq, model.ffi().ngeom),
        (1, 1, 2)
    );
    assert!(!model.jnt_limited()[0]);
    assert_eq!(model.ffi().nu, 1);
    let mut data = MjData::new(&model);
    data.qpos_mut()[0] = 0.7;
    data.forward();
    let x = fk(&desc, Isometry3::translation(0.0, 0.0, 0.45), &[0.7]);
    let site = model.name_to_id(MjtObjBase::mjOBJ_SITE, "bob").unwrap();
    let p = Vector3::from(data.site_xpos()[site]);
    assert!((p - x[1].translation.vector).norm() < 1e-12);
    let mj_com = Vector3::from(data.xipos()[2]);
    let ours = x[1]
        .transform_point(&desc.bodies[1].inertia.com.into())
        .coords;
    assert!((mj_com - ours).norm() < 1e-12);
}

#[test]
fn the_robot_stands_on_its_feet_through_its_actuators() {
    // A smoke test of the collision geometry and the actuator order: dropped in the stand pose
    // (0, 0.9, -1.8) with arms stowed, held by a joint PD through ctrl[k] = torque of our joint
    // k, the trunk settles at about the stand height and only the feet touch the floor.
    let desc = Description::locoman();
    let model = compile(&desc, &RobotMjcf::default());
    let mut data = MjData::new(&model);
    let stand: Vec<f64> = (0..18)
        .map(|k| if k < 12 { [0.0, 0.9, -1.8][k % 3] } else { 0.0 })
        .collect();
    let addr: Vec<(usize, usize)> = desc.bodies[1..]
        .iter()
        .map(|b| {
            let j = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, &b.joint.as_ref().unwrap().name)
                .unwrap();
            (
                model.jnt_qposadr()[j] as usize,
                model.jnt_dofadr()[j] as usize,
            )
        })
        .collect();
    set_qpos(
        &model,
        &mut data,
        &desc,
        &Isometry3::translation(0.0, 0.0, 0.3),
        &stand,
    );
    // Foot height in the stand pose: 0.213 (cos 0.9 + cos(0.9 - 1.8)), plus the foot radius.
    let height = 0.213 * (0.9f64.cos() + (-0.9f64).cos()) + 0.02;
    for _ in 0..4000 {
        let (qpos, qvel) = (data.qpos().to_vec(), data.qvel().to_vec());
        for (k, c) in data.ctrl_mut().iter_mut().enumerate() {
            let (kp, kd) = if k < 12 { (100.0, 2.0) } else { (2.0, 0.02) };
            let (qa, va) = addr[k];
            *c = kp * (stand[k] - qpos[qa]) - kd * qvel[va];
        }
        data.step();
    }
    let z = data.qpos()[2];
    assert!(
        (z - height).abs() < 0.03,
        "trunk at {z} m, stand height {height} m"
    );
    assert!(
        data.qvel()[..3].iter().all(|v| v.abs() < 0.05),
        "still moving: {:?}",
        &data.qvel()[..6]
    );
    let ncon = data.ffi().ncon as usize;
    assert!(ncon >= 4, "{ncon} contacts");
    for contact in &data.contact()[..ncon] {
        let names: Vec<String> = contact
            .geom
            .iter()
            .map(|&g| name(&model, MjtObjBase::mjOBJ_GEOM, g as usize))
            .collect();
        assert!(
            names.contains(&"floor".to_string())
                && names.iter().any(|n| n.ends_with("_foot_collision")),
            "unexpected contact {names:?}"
        );
    }
}
