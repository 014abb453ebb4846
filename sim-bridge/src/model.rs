//! The simulated LocoMan as MuJoCo sees it: the MJCF built from the description (the same
//! URDF as the controller's model) with what only the simulation needs, and the indices the
//! backend uses to move between MuJoCo's arrays and message order, resolved by name once.

use locoman_description::mjcf::{
    self, RobotMjcf, World, IMU_ACC_SENSOR, IMU_GYRO_SENSOR, IMU_QUAT_SENSOR,
};
use locoman_description::Description;
use locoman_robot::NUM_JOINTS;
use locoman_types::joints::{Arm, Leg};
use mujoco_rs::prelude::*;

use crate::randomize::Realization;
use crate::{gripper, scene, SimConfig, SimError};

/// The frame the IMU sits at: the trunk frame (the Go1 URDF's `imu_link` is at the trunk
/// origin too), so the gyro reads the trunk's body-frame angular velocity.
pub const IMU_FRAME: &str = "trunk";

/// The MJCF document of the simulated robot for `config`: free base, the description's bodies,
/// inertias, joint limits and collision geoms, the config's armature, damping and dry friction
/// per joint, one torque motor per joint in message order (`ctrl[k]` drives joint `k`, clamped
/// to ± its effort limit), the grippers' jaws and fingers with the fingers' motors after them
/// ([`crate::gripper`]), a site at every frame, the IMU at [`IMU_FRAME`], the floor with the
/// config's friction and the config's scene ([`crate::scene`]), with the randomisation of
/// `config`'s seed ([`Realization::draw`]). Robot geoms touch the world only (the floor and the
/// scene, no self-collision, as the description's default).
pub fn locoman_mjcf(desc: &Description, config: &SimConfig) -> Result<String, SimError> {
    locoman_mjcf_with(desc, config, &Realization::draw(config))
}

/// [`locoman_mjcf`] with the drawn values given: the trunk's mass (its inertia scaled with it)
/// and centre of mass moved by the realisation, the floor's sliding friction and `solref`.
pub fn locoman_mjcf_with(
    desc: &Description,
    config: &SimConfig,
    real: &Realization,
) -> Result<String, SimError> {
    let mut floor_friction = config.floor_friction;
    floor_friction[0] = real.floor_friction;
    let world = World {
        timestep: config.timestep,
        gravity: config.gravity,
        floor_friction,
        floor_solref: real.floor_solref,
        scene: scene::mjcf(config, real),
    };
    let opts = RobotMjcf {
        joint_armature: config.joint_armature().to_vec(),
        joint_damping: config.joint_damping().to_vec(),
        imu_frame: Some(IMU_FRAME.to_string()),
        sites: true,
        attachments: Arm::ALL
            .map(|arm| (gripper::link3(arm), gripper::mjcf(arm, config)))
            .to_vec(),
        extra_actuators: gripper::actuators(config),
        ..RobotMjcf::default()
    };
    let mut desc = desc.clone();
    gripper::split_link3(&mut desc).map_err(|message| SimError::Model { message })?;
    if real.trunk_mass_delta != 0.0 || real.trunk_com_offset != [0.0; 3] {
        let trunk = &mut desc.bodies[0].inertia;
        let mass = (trunk.mass + real.trunk_mass_delta).max(0.1 * trunk.mass);
        trunk.inertia *= mass / trunk.mass;
        trunk.mass = mass;
        trunk.com += nalgebra::Vector3::from(real.trunk_com_offset);
    }
    Ok(mjcf::document(&desc, &world, &opts))
}

/// A free body of the scene (not part of the robot).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SceneObject {
    /// Its body's name (`sim_truth_t.object_names`).
    pub name: String,
    /// Its body.
    pub body: usize,
    /// `qpos` address of its free joint (position, then quaternion w x y z).
    pub qpos_adr: usize,
    /// `qvel` address of its free joint.
    pub dof_adr: usize,
}

/// Where the backend finds each message quantity in the compiled model.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelIndex {
    /// `qpos` address of message joint `k` (MuJoCo stores hinges depth-first, the fingers'
    /// among them).
    pub qpos_adr: [usize; NUM_JOINTS],
    /// `qvel` address of message joint `k`.
    pub dof_adr: [usize; NUM_JOINTS],
    /// The trunk (floating base) body, root of every robot body.
    pub trunk_body: usize,
    /// Foot sphere geoms, FR FL RR RL.
    pub foot_geoms: [usize; 4],
    /// Sites of the foot frames (the sphere centres), FR FL RR RL.
    pub foot_sites: [usize; 4],
    /// Sites of the gripper frames, right then left.
    pub gripper_sites: [usize; 2],
    /// `qpos` and `qvel` addresses of the finger hinges (the gripper openings), right then left.
    pub finger_qpos_adr: [usize; 2],
    pub finger_dof_adr: [usize; 2],
    /// `ctrl` index of the finger motors, right then left (after the 18 joint motors).
    pub finger_actuators: [usize; 2],
    /// The floor plane.
    pub floor_geom: usize,
    /// The free bodies of the scene, in body order.
    pub objects: Vec<SceneObject>,
    /// `sensordata` addresses of the IMU orientation (4), gyro (3) and accelerometer (3).
    pub imu_quat_adr: usize,
    pub imu_gyro_adr: usize,
    pub imu_acc_adr: usize,
}

impl ModelIndex {
    /// Resolves every index by name and checks the model is the one [`locoman_mjcf`] builds:
    /// the robot's free joint first, one hinge per description joint and per finger, actuator
    /// `k` on joint `k` and the finger motors after them, and nothing else but free bodies of
    /// the scene.
    pub fn new(model: &MjModel, desc: &Description) -> Result<ModelIndex, SimError> {
        let bad = |message: String| SimError::Model { message };
        let id = |kind: MjtObjBase, name: &str| {
            model
                .name_to_id(kind, name)
                .ok_or_else(|| bad(format!("no {kind:?} named `{name}`")))
        };
        if desc.num_joints() != NUM_JOINTS {
            return Err(bad(format!(
                "the description has {} joints, the messages {NUM_JOINTS}",
                desc.num_joints()
            )));
        }
        let m = model.ffi();
        if m.nu as usize != NUM_JOINTS + 2 {
            return Err(bad(format!(
                "{} actuators, expected {NUM_JOINTS} joint motors and 2 finger motors",
                m.nu
            )));
        }
        let trunk_body = id(MjtObjBase::mjOBJ_BODY, &desc.bodies[0].name)?;
        if model.jnt_type()[0] != MjtJoint::mjJNT_FREE
            || model.jnt_qposadr()[0] != 0
            || model.jnt_bodyid()[0] as usize != trunk_body
        {
            return Err(bad("joint 0 is not the trunk's free joint at qpos 0".into()));
        }
        let mut qpos_adr = [0; NUM_JOINTS];
        let mut dof_adr = [0; NUM_JOINTS];
        for (k, body) in desc.bodies[1..].iter().enumerate() {
            let name = &body
                .joint
                .as_ref()
                .expect("bodies after the base have joints")
                .name;
            let j = id(MjtObjBase::mjOBJ_JOINT, name)?;
            qpos_adr[k] = model.jnt_qposadr()[j] as usize;
            dof_adr[k] = model.jnt_dofadr()[j] as usize;
            if model.actuator_trnid()[k][0] as usize != j {
                return Err(bad(format!("actuator {k} does not drive joint `{name}`")));
            }
        }
        let mut finger_qpos_adr = [0; 2];
        let mut finger_dof_adr = [0; 2];
        let mut finger_actuators = [0; 2];
        let mut gripper_sites = [0; 2];
        for arm in Arm::ALL {
            let a = arm.index();
            let j = id(MjtObjBase::mjOBJ_JOINT, &gripper::finger_joint(arm))?;
            finger_qpos_adr[a] = model.jnt_qposadr()[j] as usize;
            finger_dof_adr[a] = model.jnt_dofadr()[j] as usize;
            finger_actuators[a] = NUM_JOINTS + a;
            if model.actuator_trnid()[NUM_JOINTS + a][0] as usize != j {
                return Err(bad(format!(
                    "actuator {} does not drive `{}`",
                    NUM_JOINTS + a,
                    gripper::finger_joint(arm)
                )));
            }
            gripper_sites[a] = id(MjtObjBase::mjOBJ_SITE, arm.gripper_frame())?;
        }
        let mut foot_geoms = [0; 4];
        let mut foot_sites = [0; 4];
        for leg in Leg::ALL {
            let l = leg.index();
            foot_geoms[l] = id(
                MjtObjBase::mjOBJ_GEOM,
                &format!("{}_foot_collision", leg.name()),
            )?;
            foot_sites[l] = id(MjtObjBase::mjOBJ_SITE, leg.foot_frame())?;
        }
        // Every other joint is the free joint of a scene body.
        let mut objects = Vec::new();
        let robot_joints = 1 + NUM_JOINTS + 2;
        for j in 0..m.njnt as usize {
            let body = model.jnt_bodyid()[j] as usize;
            if model.body_rootid()[body] as usize == trunk_body {
                continue;
            }
            if model.jnt_type()[j] != MjtJoint::mjJNT_FREE {
                return Err(bad(format!(
                    "joint {j} of scene body {body} is not a free joint"
                )));
            }
            objects.push(SceneObject {
                name: model
                    .id_to_name(MjtObjBase::mjOBJ_BODY, body)
                    .unwrap_or_default()
                    .to_string(),
                body,
                qpos_adr: model.jnt_qposadr()[j] as usize,
                dof_adr: model.jnt_dofadr()[j] as usize,
            });
        }
        if m.njnt as usize != robot_joints + objects.len() {
            return Err(bad(format!(
                "{} joints: expected the free base, {NUM_JOINTS} joints, 2 fingers and {} scene bodies",
                m.njnt,
                objects.len()
            )));
        }
        let sensor = |name: &str| -> Result<usize, SimError> {
            Ok(model.sensor_adr()[id(MjtObjBase::mjOBJ_SENSOR, name)?] as usize)
        };
        Ok(ModelIndex {
            qpos_adr,
            dof_adr,
            trunk_body,
            foot_geoms,
            foot_sites,
            gripper_sites,
            finger_qpos_adr,
            finger_dof_adr,
            finger_actuators,
            floor_geom: id(MjtObjBase::mjOBJ_GEOM, "floor")?,
            objects,
            imu_quat_adr: sensor(IMU_QUAT_SENSOR)?,
            imu_gyro_adr: sensor(IMU_GYRO_SENSOR)?,
            imu_acc_adr: sensor(IMU_ACC_SENSOR)?,
        })
    }

    /// Whether body `body` is part of the robot (the trunk's subtree: the fingers too).
    pub fn is_robot_body(&self, model: &MjModel, body: usize) -> bool {
        model.body_rootid()[body] as usize == self.trunk_body
    }
}

/// Height of the lowest point of geom `g` (sphere, capsule, cylinder, box; others by their
/// bounding radius), from the kinematics in `data`.
pub(crate) fn geom_bottom(model: &MjModel, data: &MjData<Box<MjModel>>, g: usize) -> f64 {
    let z = data.geom_xpos()[g][2];
    let r = data.geom_xmat()[g];
    // Row 2 of the rotation: the world-z components of the geom's local axes.
    let (ax, ay, az) = (r[6].abs(), r[7].abs(), r[8].abs());
    let s = model.geom_size()[g];
    let t = model.geom_type()[g];
    let extent = if t == MjtGeomBase::mjGEOM_SPHERE {
        s[0]
    } else if t == MjtGeomBase::mjGEOM_CAPSULE {
        s[0] + s[1] * az
    } else if t == MjtGeomBase::mjGEOM_CYLINDER {
        s[0] * (1.0 - az * az).max(0.0).sqrt() + s[1] * az
    } else if t == MjtGeomBase::mjGEOM_BOX {
        s[0] * ax + s[1] * ay + s[2] * az
    } else {
        model.geom_rbound()[g]
    };
    z - extent
}
