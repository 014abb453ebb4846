//! Reading a log: the series the metrics and plots are computed from, each sorted by the
//! messages' own `utime`.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use lcm::log::{Event, Reader};
use locoman_types::joints::{Arm, Leg};
use locoman_types::locoman::{
    controller_status_t, estimator_state_t, joint_command_t, robot_state_t, sim_truth_t,
    user_command_t, wbic_debug_t,
};
use locoman_types::{channels, Message};
use nalgebra::Vector3;

use crate::frames::{rotate_z, Attitude};
use crate::{Progress, ReportError, ReportOptions};

/// Events read between two calls of the progress callback.
const PROGRESS_EVERY: usize = 4096;

#[derive(Debug, Clone, Default)]
pub(crate) struct TruthSample {
    pub t_us: i64,
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub attitude: Attitude,
    /// Velocity in the yaw-aligned body frame: forward, lateral.
    pub v_fwd: f64,
    pub v_lat: f64,
    /// Vertical contact force per foot, N.
    pub fz: [f64; 4],
    /// Trunk orientation, body to world (w, x, y, z).
    pub q: [f64; 4],
    /// Foot centres (FR FL RR RL) and gripper frames (right, left), world m.
    pub feet: [Vector3<f64>; 4],
    pub grippers: [Vector3<f64>; 2],
    /// True gripper openings (right, left), rad.
    pub opening: [f64; 2],
}

/// An end effector with a position task in the WBIC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Effector {
    Foot(Leg),
    Gripper(Arm),
}

impl Effector {
    /// The effector whose position task is called `name` in `wbic_debug_t.task_names`
    /// (`FR_foot_position`, `FL_gripper_position`, ...).
    fn of_task(name: &str) -> Option<Effector> {
        let (prefix, what) = name.split_once('_')?;
        match what {
            "foot_position" => Leg::ALL
                .into_iter()
                .find(|l| l.name() == prefix)
                .map(Effector::Foot),
            "gripper_position" => Arm::ALL
                .into_iter()
                .find(|a| a.name() == prefix)
                .map(Effector::Gripper),
            _ => None,
        }
    }

    /// Its true position in a truth sample.
    pub fn position(self, t: &TruthSample) -> Vector3<f64> {
        match self {
            Effector::Foot(l) => t.feet[l.index()],
            Effector::Gripper(a) => t.grippers[a.index()],
        }
    }

    pub fn label(self) -> String {
        match self {
            Effector::Foot(l) => format!("{} foot", l.name()),
            Effector::Gripper(a) => format!("{} gripper", a.name()),
        }
    }
}

/// An end-effector position task's desired value (`wbic_debug_t.x_des`), in the world of the
/// controller's estimator.
#[derive(Debug, Clone)]
pub(crate) struct EffectorTarget {
    pub t_us: i64,
    pub effector: Effector,
    pub x: Vector3<f64>,
}

#[derive(Debug, Clone)]
pub(crate) struct EstimateSample {
    pub t_us: i64,
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub attitude: Attitude,
    pub kalman: bool,
    pub kinematic: bool,
    /// Orientation, body to world (w, x, y, z).
    pub q: [f64; 4],
}

#[derive(Debug, Clone, Default)]
pub(crate) struct RunData {
    pub truth: Vec<TruthSample>,
    pub estimates: Vec<EstimateSample>,
    /// (utime, fsm_state, tick_time_us)
    pub status: Vec<(i64, i8, i32)>,
    /// (utime, mode, foot_force)
    pub states: Vec<(i64, i8, [f64; 4])>,
    /// (utime, velocity)
    pub user: Vec<(i64, [f64; 3])>,
    /// End-effector position targets of the WBIC.
    pub effector_targets: Vec<EffectorTarget>,
    /// (utime, gripper_q_des) of `joint_command_t`, rad.
    pub gripper_commands: Vec<(i64, [f64; 2])>,
    /// (utime, gripper_q) of `robot_state_t`: the measured openings, rad.
    pub gripper_measured: Vec<(i64, [f64; 2])>,
    /// `seq` of every `LOCOMAN_STATE` and `state_seq` of every `LOCOMAN_SIM_TRUTH`, as logged.
    pub state_seqs: Vec<i64>,
    pub truth_seqs: Vec<i64>,
    /// `sim_truth_t.profile` and `seed` of the first truth sample, and whether a later sample
    /// named a different pair (a log of more than one run).
    pub sim_profile: Option<(i8, i64)>,
    pub mixed_profiles: bool,
    pub events: usize,
    pub other_events: usize,
}

/// Seconds of a `utime`.
pub(crate) fn s(t_us: i64) -> f64 {
    t_us as f64 * 1e-6
}

/// The `utime` of a number of seconds.
pub(crate) fn us(t_s: f64) -> i64 {
    (t_s * 1e6).round() as i64
}

fn decode<M: Message>(ev: &Event, path: &Path, channel: &'static str) -> Result<M, ReportError> {
    ev.decode::<M>().map_err(|source| ReportError::Decode {
        path: path.to_path_buf(),
        channel,
        type_name: M::TYPE_NAME,
        event_number: ev.event_number,
        source,
    })
}

/// Reads every event of the log at `path`, telling `progress` now and then how far it got.
pub(crate) fn load(
    path: &Path,
    opts: &ReportOptions,
    warnings: &mut Vec<String>,
    progress: &mut dyn Progress,
) -> Result<RunData, ReportError> {
    let open_err = |source| ReportError::Open {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(open_err)?;
    let size = file.metadata().map_err(open_err)?.len();
    let mut reader = Reader::new(BufReader::new(file));
    let mut data = RunData::default();
    let mut ev = Event::default();
    loop {
        match reader.read_event_into(&mut ev) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e @ lcm::log::Error::Truncated { .. }) if opts.allow_truncated => {
                warnings.push(format!("{e}: analyzed the {} intact events", data.events));
                break;
            }
            Err(source) => {
                return Err(ReportError::Log {
                    path: path.to_path_buf(),
                    source,
                })
            }
        }
        data.events += 1;
        if data.events % PROGRESS_EVERY == 0 {
            progress.reading(reader.offset(), size);
        }
        match ev.channel.as_str() {
            channels::SIM_TRUTH => {
                let m: sim_truth_t = decode(&ev, path, channels::SIM_TRUTH)?;
                data.truth.push(truth_sample(&m));
                data.truth_seqs.push(m.state_seq);
                let profile = (m.profile, m.seed);
                match data.sim_profile {
                    None => data.sim_profile = Some(profile),
                    Some(first) => data.mixed_profiles |= first != profile,
                }
            }
            channels::ESTIMATE => {
                let m: estimator_state_t = decode(&ev, path, channels::ESTIMATE)?;
                data.estimates.push(EstimateSample {
                    t_us: m.utime,
                    p: m.position.into(),
                    v: m.velocity.into(),
                    attitude: Attitude::new(m.orientation, m.angular_velocity),
                    kalman: m.estimator == estimator_state_t::ESTIMATOR_KALMAN,
                    kinematic: m.estimator == estimator_state_t::ESTIMATOR_KINEMATIC,
                    q: m.orientation,
                });
            }
            channels::STATUS => {
                let m: controller_status_t = decode(&ev, path, channels::STATUS)?;
                data.status.push((m.utime, m.fsm_state, m.tick_time_us));
            }
            channels::STATE => {
                let m: robot_state_t = decode(&ev, path, channels::STATE)?;
                data.states.push((m.utime, m.mode, m.foot_force));
                data.state_seqs.push(m.seq);
                data.gripper_measured.push((m.utime, m.gripper_q));
            }
            channels::COMMAND => {
                let m: joint_command_t = decode(&ev, path, channels::COMMAND)?;
                data.gripper_commands.push((m.utime, m.gripper_q_des));
            }
            channels::WBIC => {
                let m: wbic_debug_t = decode(&ev, path, channels::WBIC)?;
                for (name, x) in m.task_names.iter().zip(&m.x_des) {
                    if let Some(effector) = Effector::of_task(name) {
                        data.effector_targets.push(EffectorTarget {
                            t_us: m.utime,
                            effector,
                            x: Vector3::new(x[0], x[1], x[2]),
                        });
                    }
                }
            }
            channels::USER => {
                let m: user_command_t = decode(&ev, path, channels::USER)?;
                data.user.push((m.utime, m.velocity));
            }
            _ => data.other_events += 1,
        }
    }
    progress.reading(reader.offset(), size);
    // Messages of different processes may be logged slightly out of order.
    data.truth.sort_by_key(|x| x.t_us);
    data.estimates.sort_by_key(|x| x.t_us);
    data.status.sort_by_key(|x| x.0);
    data.states.sort_by_key(|x| x.0);
    data.user.sort_by_key(|x| x.0);
    data.effector_targets.sort_by_key(|x| x.t_us);
    data.gripper_commands.sort_by_key(|x| x.0);
    data.gripper_measured.sort_by_key(|x| x.0);
    Ok(data)
}

fn truth_sample(m: &sim_truth_t) -> TruthSample {
    let attitude = Attitude::new(m.orientation, m.angular_velocity);
    let v = Vector3::from(m.velocity);
    let v_yaw = rotate_z(-attitude.yaw, &v);
    TruthSample {
        t_us: m.utime,
        p: m.position.into(),
        v,
        attitude,
        v_fwd: v_yaw.x,
        v_lat: v_yaw.y,
        fz: m.foot_forces.map(|f| f[2]),
        q: m.orientation,
        feet: m.foot_position.map(Vector3::from),
        grippers: m.gripper_position.map(Vector3::from),
        opening: m.gripper_opening,
    }
}
