//! Parameters read and changed while the controller runs, over LCM (`param_request_t` on
//! LOCOMAN_PARAM_REQUEST, answered by `param_response_t` on LOCOMAN_PARAM_RESPONSE; the
//! `locoman-param` command line of the operator crate speaks it).
//!
//! A parameter is a key of the configuration file ([`crate::config`]) whose value is a number
//! or an array of numbers, named by its TOML path: `gait.swing_height`,
//! `wbic.modes.locomotion.torso_position_kp`, `operator.max_velocity_request`. A change is
//! made on the whole configuration, the way the file is read: the configuration in force is
//! serialized, the key replaced, and the text parsed and validated by
//! [`ControllerConfig::from_toml_str`], so a refused value reads exactly as the file's error
//! (same keys, same ranges, written once in each part's `validate`). The new configuration is
//! handed to [`Controller::retune`] between two ticks; parsing and allocation stay outside
//! the tick.
//!
//! What may change while running ([`is_live`]) and how it takes effect:
//!
//! | keys | takes effect |
//! |---|---|
//! | `wbic.modes.<mode>.*` (Table V task gains, Table VI joint gains, arm and posture gains) | ramped linearly from the gains in force over `fsm.blend_time` |
//! | `gait.swing_height`, `manipulation.loco_swing_height` | at each leg's next lift-off |
//! | `gait.period` | at the next gait cycle boundary |
//! | `estimation.{position_process,foot_process,foot_position,foot_velocity,foot_height}_noise`, `estimation.accel_noise` | the Kalman filter's next update (its covariance follows) |
//! | `operator.*` | the next operator message |
//!
//! Every other key is changeable only at start-up: those that shape a motion under way (the
//! stand pose, heights, footholds, transition times) would step a target, and those that size
//! or set up a part (QP, estimator thresholds) are read once.
//!
//! ```
//! use locoman_controller::params;
//! use locoman_controller::ControllerConfig;
//!
//! let cfg = ControllerConfig::default();
//! assert_eq!(params::get(&cfg, "gait.swing_height").unwrap(), vec![0.08]);
//! let new = params::set(&cfg, "gait.swing_height", &[0.1]).unwrap();
//! assert_eq!(new.gait.swing_height, 0.1);
//! let refused = params::set(&cfg, "gait.swing_height", &[0.5]).unwrap_err();
//! assert_eq!(
//!     refused.to_string(),
//!     "`gait.swing_height` = 0.5 is out of range (allowed: 0 ..= 0.2)"
//! );
//! assert!(params::set(&cfg, "fsm.stand_pose", &[0.0, 0.9, -1.8])
//!     .unwrap_err()
//!     .to_string()
//!     .contains("changeable only at start-up"));
//! ```

use std::path::Path;

use locoman_types::channels;
use locoman_types::locoman::{param_request_t, param_response_t, robot_state_t};
use toml::Value;

use crate::config::{ConfigError, ControllerConfig};
use crate::Controller;

/// The name errors of a change give as their source: a refusal reads as the file's error
/// without the file name.
const SOURCE: &str = "request";

/// The keys that may change while the controller runs (module docs): exact keys, or a prefix
/// ending in `.` for a whole table.
const LIVE: [&str; 11] = [
    "wbic.modes.",
    "gait.swing_height",
    "gait.period",
    "manipulation.loco_swing_height",
    "estimation.position_process_noise",
    "estimation.accel_noise",
    "estimation.foot_process_noise",
    "estimation.foot_position_noise",
    "estimation.foot_velocity_noise",
    "estimation.foot_height_noise",
    "operator.",
];

/// Whether `name` may change while the controller runs (see the module docs).
pub fn is_live(name: &str) -> bool {
    LIVE.iter().any(|k| {
        if k.ends_with('.') {
            name.starts_with(k)
        } else {
            name == *k
        }
    })
}

/// Why a request was refused. Its text is the response's `reason`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    #[error("no parameter `{0}` (locoman-param list shows them all)")]
    UnknownName(String),
    #[error("`{0}` is not a number or an array of numbers: change it in the configuration file")]
    NotNumeric(String),
    #[error("`{name}` takes {expected} number{}, got {got}", if *.expected == 1 { "" } else { "s" })]
    WrongLength {
        name: String,
        expected: usize,
        got: usize,
    },
    #[error("`{0}` is changeable only at start-up (in the configuration file)")]
    NotLive(String),
    /// The new configuration fails its checks: the text of [`ConfigError::OutOfRange`]
    /// without the source name.
    #[error("{0}")]
    OutOfRange(String),
    #[error("{0}")]
    BadRequest(String),
}

impl Refusal {
    /// Its `param_response_t.STATUS_*`.
    pub fn status(&self) -> i8 {
        match self {
            Refusal::UnknownName(_) => param_response_t::STATUS_UNKNOWN_NAME,
            Refusal::NotNumeric(_) => param_response_t::STATUS_NOT_NUMERIC,
            Refusal::WrongLength { .. } => param_response_t::STATUS_WRONG_LENGTH,
            Refusal::NotLive(_) => param_response_t::STATUS_NOT_LIVE,
            Refusal::OutOfRange(_) => param_response_t::STATUS_OUT_OF_RANGE,
            Refusal::BadRequest(_) => param_response_t::STATUS_BAD_REQUEST,
        }
    }

    fn from_config(e: ConfigError) -> Refusal {
        let text = e.to_string();
        let text = text
            .strip_prefix(&format!("{SOURCE}: "))
            .unwrap_or(&text)
            .to_owned();
        match e {
            ConfigError::OutOfRange { .. } => Refusal::OutOfRange(text),
            _ => Refusal::BadRequest(text),
        }
    }
}

/// The configuration as a TOML tree (every key, with its value in force).
fn tree(cfg: &ControllerConfig) -> Value {
    Value::try_from(cfg).expect("a configuration serializes to TOML")
}

/// The configuration as the text of a configuration file that loads back to it.
pub fn to_toml_string(cfg: &ControllerConfig) -> String {
    toml::to_string(cfg).expect("a configuration serializes to TOML")
}

/// The value at the dotted path `name`.
fn leaf_mut<'a>(root: &'a mut Value, name: &str) -> Option<&'a mut Value> {
    name.split('.')
        .try_fold(root, |v, part| v.as_table_mut()?.get_mut(part))
}

/// A number or an array of numbers: its entries, and whether they are whole numbers.
fn numbers(v: &Value) -> Option<(Vec<f64>, bool)> {
    let one = |v: &Value| match v {
        Value::Float(x) => Some((*x, false)),
        Value::Integer(i) => Some((*i as f64, true)),
        _ => None,
    };
    match v {
        Value::Array(items) if !items.is_empty() => {
            let entries: Option<Vec<(f64, bool)>> = items.iter().map(one).collect();
            let entries = entries?;
            let integer = entries.iter().all(|e| e.1);
            Some((entries.into_iter().map(|e| e.0).collect(), integer))
        }
        v => one(v).map(|(x, i)| (vec![x], i)),
    }
}

/// The value in force of `name`.
pub fn get(cfg: &ControllerConfig, name: &str) -> Result<Vec<f64>, Refusal> {
    get_in(&mut tree(cfg), name)
}

/// The value of `name` in a configuration's tree.
fn get_in(root: &mut Value, name: &str) -> Result<Vec<f64>, Refusal> {
    let v = leaf_mut(root, name).ok_or_else(|| Refusal::UnknownName(name.to_owned()))?;
    numbers(v)
        .map(|(x, _)| x)
        .ok_or_else(|| Refusal::NotNumeric(name.to_owned()))
}

/// `cfg` with `name` set to `values` and validated, whether or not `name` is live.
fn replaced(
    cfg: &ControllerConfig,
    name: &str,
    values: &[f64],
) -> Result<ControllerConfig, Refusal> {
    let mut root = tree(cfg);
    let v = leaf_mut(&mut root, name).ok_or_else(|| Refusal::UnknownName(name.to_owned()))?;
    let (old, integer) = numbers(v).ok_or_else(|| Refusal::NotNumeric(name.to_owned()))?;
    if values.len() != old.len() {
        return Err(Refusal::WrongLength {
            name: name.to_owned(),
            expected: old.len(),
            got: values.len(),
        });
    }
    let entry = |x: f64| -> Result<Value, Refusal> {
        if !integer {
            return Ok(Value::Float(x));
        }
        if x.fract() != 0.0 || x.abs() > 2f64.powi(53) {
            return Err(Refusal::BadRequest(format!(
                "`{name}` takes whole numbers, got {x}"
            )));
        }
        Ok(Value::Integer(x as i64))
    };
    *v = match v {
        Value::Array(_) => {
            Value::Array(values.iter().map(|&x| entry(x)).collect::<Result<_, _>>()?)
        }
        _ => entry(values[0])?,
    };
    let text = toml::to_string(&root).expect("a TOML tree serializes");
    ControllerConfig::from_toml_str(&text, SOURCE).map_err(Refusal::from_config)
}

/// `cfg` with the live parameter `name` set to `values`, validated as the file is: refused if
/// `name` is unknown, not numeric, given the wrong number of entries, not live, or if the new
/// configuration fails its checks.
pub fn set(
    cfg: &ControllerConfig,
    name: &str,
    values: &[f64],
) -> Result<ControllerConfig, Refusal> {
    // Unknown and non-numeric names first, so that the reason is the most basic one.
    get(cfg, name)?;
    if !is_live(name) {
        return Err(Refusal::NotLive(name.to_owned()));
    }
    replaced(cfg, name, values)
}

/// One parameter: its name, its number of entries, its allowed range and whether it is live.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamInfo {
    pub name: String,
    pub len: usize,
    /// As the configuration file's errors write it; per entry (`[0] a; [1] b`) where the
    /// entries' ranges differ.
    pub range: String,
    pub live: bool,
}

/// Every parameter of `cfg`, in the order of the TOML tree (sorted by name within a table).
/// The ranges come from the checks themselves: each entry in turn is set to a value outside
/// every range (NaN, or the largest whole number for a whole-number key) and the error names
/// its range. A few milliseconds: build it once, outside the control loop.
pub fn table(cfg: &ControllerConfig) -> Vec<ParamInfo> {
    let root = tree(cfg);
    let mut names = Vec::new();
    collect(&root, "", &mut names);
    names
        .into_iter()
        .map(|(name, len, integer)| {
            let bad = if integer {
                f64::from(u32::MAX)
            } else {
                f64::NAN
            };
            let current = get(cfg, &name).expect("a collected name");
            let ranges: Vec<String> = (0..len)
                .map(|i| {
                    let mut probe = current.clone();
                    probe[i] = bad;
                    match replaced(cfg, &name, &probe) {
                        Err(Refusal::OutOfRange(text)) => range_text(&text, &name, i, len),
                        _ => String::new(),
                    }
                })
                .collect();
            let range = if ranges.iter().all(|r| *r == ranges[0]) {
                ranges[0].clone()
            } else {
                ranges
                    .iter()
                    .enumerate()
                    .map(|(i, r)| format!("[{i}] {r}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            };
            ParamInfo {
                live: is_live(&name),
                name,
                len,
                range,
            }
        })
        .collect()
}

/// The range of an out-of-range text if it is about entry `i` of `name`.
fn range_text(text: &str, name: &str, i: usize, len: usize) -> String {
    let key = if len == 1 {
        format!("`{name}`")
    } else {
        format!("`{name}[{i}]`")
    };
    // An array key checked as a whole may name itself without the index.
    let plain = format!("`{name}`");
    if !(text.starts_with(&key) || text.starts_with(&plain)) {
        return String::new();
    }
    text.rsplit_once("(allowed: ")
        .and_then(|(_, r)| r.strip_suffix(')'))
        .unwrap_or_default()
        .to_owned()
}

fn collect(v: &Value, prefix: &str, out: &mut Vec<(String, usize, bool)>) {
    match v {
        Value::Table(t) => {
            for (k, v) in t {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                collect(v, &name, out);
            }
        }
        v => {
            if let Some((x, integer)) = numbers(v) {
                out.push((prefix.to_owned(), x.len(), integer));
            }
        }
    }
}

/// A change as the log records it: applied before tick `tick` (0-based, counted from the
/// controller's start), which answered the state of robot time `utime` (-1: applied while no
/// state arrived).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamChange {
    pub tick: u64,
    pub utime: i64,
    pub name: String,
    pub values: Vec<f64>,
}

/// A log that could not be read for its parameter changes.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ReplayError {
    pub path: String,
    pub message: String,
}

/// Every accepted SET recorded in an LCM log (the responses on LOCOMAN_PARAM_RESPONSE), in
/// the order they took effect.
pub fn recorded_changes(path: &Path) -> Result<Vec<ParamChange>, ReplayError> {
    let err = |message: String| ReplayError {
        path: path.display().to_string(),
        message,
    };
    let mut reader = lcm::log::Reader::open(path).map_err(|e| err(e.to_string()))?;
    let mut changes = Vec::new();
    while let Some(ev) = reader.read_event().map_err(|e| err(e.to_string()))? {
        if ev.channel != channels::PARAM_RESPONSE {
            continue;
        }
        let r: param_response_t = ev
            .decode()
            .map_err(|e| err(format!("event {}: {e}", ev.event_number)))?;
        if r.kind == param_request_t::KIND_SET && r.status == param_response_t::STATUS_OK {
            let tick = u64::try_from(r.applied_tick)
                .map_err(|_| err(format!("event {}: no tick", ev.event_number)))?;
            changes.push(ParamChange {
                tick,
                utime: r.applied_utime,
                name: r.name,
                values: r.values,
            });
        }
    }
    changes.sort_by_key(|c| c.tick);
    Ok(changes)
}

/// The parameter service of the controller process: answers requests, stages accepted
/// changes, hands them to the controller before the next tick and answers them after it.
#[derive(Debug)]
pub struct ParamServer {
    /// The parameter table, built on a thread of its own from the start (it takes tens of
    /// milliseconds, which the control loop cannot wait), taken when first needed.
    table: Vec<ParamInfo>,
    building: Option<std::thread::JoinHandle<Vec<ParamInfo>>>,
    /// The configuration in force plus the accepted changes not yet applied.
    staged: Option<ControllerConfig>,
    /// The answers to those changes, sent after the tick that first ran them.
    pending: Vec<param_response_t>,
    /// Changes from a log, applied again at their ticks.
    replay: Vec<ParamChange>,
    replayed: usize,
}

impl ParamServer {
    /// The service for a controller configured with `cfg` (starts building the parameter
    /// table; the ranges it lists do not change with the live keys).
    pub fn new(cfg: &ControllerConfig) -> ParamServer {
        let cfg = cfg.clone();
        ParamServer {
            table: Vec::new(),
            building: Some(std::thread::spawn(move || table(&cfg))),
            staged: None,
            pending: Vec::new(),
            replay: Vec::new(),
            replayed: 0,
        }
    }

    /// Applies `changes` (from [`recorded_changes`]) again, each before its tick.
    pub fn replay(&mut self, changes: Vec<ParamChange>) {
        self.replay = changes;
        self.replayed = 0;
    }

    /// The parameters, as [`table`] gives them.
    pub fn parameters(&mut self) -> &[ParamInfo] {
        if let Some(h) = self.building.take() {
            self.table = h.join().expect("the parameter table builds");
        }
        &self.table
    }

    /// Whether an accepted change waits for the next tick.
    pub fn has_staged(&self) -> bool {
        self.staged.is_some()
    }

    /// A response to `req` about `name` with its value in `root` (a configuration's tree).
    fn response(
        &mut self,
        req: &param_request_t,
        utime: i64,
        name: &str,
        root: &mut Value,
    ) -> param_response_t {
        let values = get_in(root, name).unwrap_or_default();
        let info = self.parameters().iter().find(|p| p.name == name);
        param_response_t {
            status: param_response_t::STATUS_OK,
            name: name.to_owned(),
            num_values: values.len() as i32,
            values,
            range: info.map(|i| i.range.clone()).unwrap_or_default(),
            live: info.is_some_and(|i| i.live),
            ..answer_to(req, utime)
        }
    }

    fn refusal(req: &param_request_t, utime: i64, why: &Refusal) -> param_response_t {
        param_response_t {
            status: why.status(),
            reason: why.to_string(),
            name: req.name.clone(),
            ..answer_to(req, utime)
        }
    }

    /// Answers `req` (`in_force`: the controller's configuration; `utime`: robot time of the
    /// last state answered). GET, LIST, DUMP and refusals are pushed to `out` at once; an
    /// accepted SET is staged and answered by [`Self::after_tick`].
    pub fn handle(
        &mut self,
        req: &param_request_t,
        in_force: &ControllerConfig,
        utime: i64,
        out: &mut Vec<param_response_t>,
    ) {
        let refuse = |why: Refusal| ParamServer::refusal(req, utime, &why);
        if req.version != param_request_t::VERSION {
            out.push(refuse(Refusal::BadRequest(format!(
                "param_request_t version {}, this controller reads version {}",
                req.version,
                param_request_t::VERSION
            ))));
            return;
        }
        // What a client sees is what is in force once the staged changes are applied.
        let cfg = self.staged.clone().unwrap_or_else(|| in_force.clone());
        let mut root = tree(&cfg);
        match req.kind {
            param_request_t::KIND_GET => match get_in(&mut root, &req.name) {
                Ok(_) => out.push(self.response(req, utime, &req.name, &mut root)),
                Err(why) => out.push(refuse(why)),
            },
            param_request_t::KIND_LIST => {
                let names: Vec<String> = self.parameters().iter().map(|p| p.name.clone()).collect();
                for (i, name) in names.iter().enumerate() {
                    let mut r = self.response(req, utime, name, &mut root);
                    r.index = i as i32;
                    r.count = names.len() as i32;
                    out.push(r);
                }
            }
            param_request_t::KIND_DUMP => {
                let mut r = self.response(req, utime, "", &mut root);
                r.text = to_toml_string(&cfg);
                out.push(r);
            }
            param_request_t::KIND_SET => match set(&cfg, &req.name, &req.values) {
                Ok(new) => {
                    let r = self.response(req, utime, &req.name, &mut tree(&new));
                    self.pending.push(r);
                    self.staged = Some(new);
                }
                Err(why) => out.push(refuse(why)),
            },
            kind => out.push(refuse(Refusal::BadRequest(format!(
                "unknown request kind {kind} (GET {}, SET {}, LIST {}, DUMP {})",
                param_request_t::KIND_GET,
                param_request_t::KIND_SET,
                param_request_t::KIND_LIST,
                param_request_t::KIND_DUMP
            )))),
        }
    }

    /// Before the controller's next tick: stages the replayed changes due at it, then hands
    /// every staged change to the controller. Refused replayed changes (a log of another
    /// configuration) are answered in `out`, as a live request would be.
    pub fn before_tick(&mut self, controller: &mut Controller, out: &mut Vec<param_response_t>) {
        let tick = controller.ticks();
        while let Some(c) = self.replay.get(self.replayed).filter(|c| c.tick <= tick) {
            if c.tick < tick {
                tracing::warn!(tick, logged = c.tick, name = %c.name, "replayed change is late");
            }
            let req = param_request_t {
                version: param_request_t::VERSION,
                utime: c.utime,
                client_id: "replay".into(),
                seq: self.replayed as i64,
                kind: param_request_t::KIND_SET,
                name: c.name.clone(),
                num_values: c.values.len() as i32,
                values: c.values.clone(),
            };
            self.replayed += 1;
            let in_force = controller.config().clone();
            self.handle(&req, &in_force, c.utime, out);
        }
        self.apply(controller);
    }

    /// Applies the staged changes at once, while no state arrives (in force from the next
    /// tick); their answers carry applied_utime -1. Returns whether there were any.
    pub fn apply_idle(
        &mut self,
        controller: &mut Controller,
        out: &mut Vec<param_response_t>,
    ) -> bool {
        if !self.apply(controller) {
            return false;
        }
        self.answer(controller.ticks(), -1, -1, out);
        true
    }

    fn apply(&mut self, controller: &mut Controller) -> bool {
        match self.staged.take() {
            Some(cfg) => {
                if let Err(e) = controller.retune(cfg) {
                    // Validated when staged: a failure here is a bug, reported, not applied.
                    tracing::error!("staged configuration refused: {e}");
                }
                true
            }
            None => false,
        }
    }

    /// After the tick that answered `state` as tick number `tick`: the answers of the changes
    /// it was the first to run.
    pub fn after_tick(
        &mut self,
        tick: u64,
        state: &robot_state_t,
        out: &mut Vec<param_response_t>,
    ) {
        self.answer(tick, state.utime, state.seq, out);
    }

    fn answer(&mut self, tick: u64, utime: i64, seq: i64, out: &mut Vec<param_response_t>) {
        for mut r in self.pending.drain(..) {
            r.applied_tick = tick as i64;
            r.applied_utime = utime;
            r.applied_state_seq = seq;
            if utime >= 0 {
                r.utime = utime;
            }
            tracing::info!(
                tick,
                utime,
                client = %r.client_id,
                "parameter {} = {:?}",
                r.name,
                r.values
            );
            out.push(r);
        }
    }
}

/// The part of every answer to `req` that only the request decides: who asked, which request,
/// `utime`, one entry of one, nothing applied yet.
fn answer_to(req: &param_request_t, utime: i64) -> param_response_t {
    param_response_t {
        version: param_response_t::VERSION,
        utime,
        client_id: req.client_id.clone(),
        seq: req.seq,
        kind: req.kind,
        index: 0,
        count: 1,
        applied_tick: -1,
        applied_utime: -1,
        applied_state_seq: -1,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> ControllerConfig {
        ControllerConfig::default()
    }

    #[test]
    fn a_saved_configuration_loads_back_unchanged() {
        let mut c = cfg();
        c.gait.swing_height = 0.1234567890123;
        c.wbic
            .mode_mut(locoman_types::modes::ModeId::Locomotion)
            .torso_position_kp = [1.0 / 3.0, 7.0, 1e-7];
        c.estimation.accel_noise = 0.7;
        c.righting.enabled = false;
        let text = to_toml_string(&c);
        assert_eq!(ControllerConfig::from_toml_str(&text, "saved").unwrap(), c);
        let sim = include_str!("../config/sim.toml");
        let sim = ControllerConfig::from_toml_str(sim, "sim.toml").unwrap();
        assert_eq!(
            ControllerConfig::from_toml_str(&to_toml_string(&sim), "saved").unwrap(),
            sim
        );
    }

    #[test]
    fn refusals_name_the_reason() {
        let c = cfg();
        let status = |name: &str, values: &[f64]| set(&c, name, values).unwrap_err().status();
        assert_eq!(
            status("gait.swing_hieght", &[0.1]),
            param_response_t::STATUS_UNKNOWN_NAME
        );
        assert_eq!(status("gait", &[0.1]), param_response_t::STATUS_NOT_NUMERIC);
        assert_eq!(
            status("righting.enabled", &[1.0]),
            param_response_t::STATUS_NOT_NUMERIC
        );
        assert_eq!(
            status("gait.swing_height", &[0.1, 0.2]),
            param_response_t::STATUS_WRONG_LENGTH
        );
        assert_eq!(
            status("fsm.max_tilt", &[0.5]),
            param_response_t::STATUS_NOT_LIVE
        );
        assert_eq!(
            status("gait.swing_height", &[f64::NAN]),
            param_response_t::STATUS_OUT_OF_RANGE
        );
        assert_eq!(
            set(&c, "operator.max_velocity_request", &[1.0, 6.0, 1.0])
                .unwrap_err()
                .to_string(),
            "`operator.max_velocity_request[1]` = 6 is out of range (allowed: 0 ..= 5)"
        );
        assert_eq!(
            set(
                &c,
                "wbic.modes.locomotion.stance_leg_kp",
                &[30.0, 30.0, 600.0]
            )
            .unwrap_err()
            .to_string(),
            "`wbic.modes.locomotion.stance_leg_kp[2]` = 600 is out of range (allowed: 0 ..= 500)"
        );
        assert_eq!(
            set(&c, "gait.period", &[0.05]).unwrap_err().to_string(),
            "`gait.period` = 0.05 is out of range (allowed: 0.1 ..= 2)"
        );
        // A whole-number key takes whole numbers only (none of them is live: checked directly).
        assert_eq!(
            replaced(&c, "fsm.max_qp_failures", &[2.5])
                .unwrap_err()
                .status(),
            param_response_t::STATUS_BAD_REQUEST
        );
        assert_eq!(
            replaced(&c, "fsm.max_qp_failures", &[20.0])
                .unwrap()
                .fsm
                .max_qp_failures,
            20
        );
    }

    #[test]
    fn the_table_lists_every_numeric_key_with_its_range() {
        let t = table(&cfg());
        let find = |n: &str| {
            t.iter()
                .find(|p| p.name == n)
                .unwrap_or_else(|| panic!("{n}"))
        };
        assert_eq!(find("gait.swing_height").range, "0 ..= 0.2");
        assert!(find("gait.swing_height").live);
        assert_eq!(find("fsm.max_qp_failures").range, "1 ..= 4000");
        assert!(!find("fsm.max_qp_failures").live);
        assert_eq!(
            find("fsm.stand_pose").range,
            "[0] -0.8 ..= 0.8; [1] -0.6 ..= 4.4; [2] -2.8 ..= -0.9"
        );
        assert_eq!(find("wbic.modes.stance.torso_position_kp").len, 3);
        assert_eq!(find("wbic.qp.fz_min").range, "0 ..< qp.fz_max");
        assert_eq!(find("estimation.accel_noise").range, "0 <..= 100");
        for p in &t {
            assert!(!p.range.is_empty(), "{} has no range", p.name);
        }
        // 18 gains in each of the 6 driven modes are live, with the gait, estimator and
        // operator keys.
        let live = t.iter().filter(|p| p.live).count();
        assert_eq!(
            live,
            6 * 18 + 3 + 6 + 3,
            "{:?}",
            t.iter()
                .filter(|p| p.live)
                .map(|p| &p.name)
                .collect::<Vec<_>>()
        );
        assert!(t.iter().all(|p| !p.name.starts_with("righting.keyframes")));
    }

    fn request(kind: i8, name: &str, values: &[f64]) -> param_request_t {
        param_request_t {
            version: param_request_t::VERSION,
            client_id: "test".into(),
            seq: 7,
            kind,
            name: name.into(),
            num_values: values.len() as i32,
            values: values.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn the_server_answers_every_request_and_stages_accepted_changes() {
        let c = cfg();
        let mut server = ParamServer::new(&c);
        let mut out = Vec::new();
        server.handle(
            &request(param_request_t::KIND_GET, "gait.period", &[]),
            &c,
            5,
            &mut out,
        );
        assert_eq!(
            (out[0].status, out[0].values.as_slice(), out[0].seq),
            (0, &[0.5][..], 7)
        );
        assert_eq!(out[0].range, "0.1 ..= 2");
        out.clear();
        server.handle(
            &request(param_request_t::KIND_SET, "gait.period", &[0.6]),
            &c,
            5,
            &mut out,
        );
        assert!(out.is_empty() && server.has_staged());
        // A GET sees the staged value; a second SET builds on it.
        server.handle(
            &request(param_request_t::KIND_GET, "gait.period", &[]),
            &c,
            5,
            &mut out,
        );
        assert_eq!(out[0].values, [0.6]);
        out.clear();
        server.handle(
            &request(param_request_t::KIND_LIST, "", &[]),
            &c,
            5,
            &mut out,
        );
        assert_eq!(out.len(), server.parameters().len());
        assert!(out
            .iter()
            .enumerate()
            .all(|(i, r)| r.index == i as i32 && r.count == out.len() as i32));
        out.clear();
        let mut bad = request(param_request_t::KIND_SET, "gait.period", &[0.6]);
        bad.version = 9;
        server.handle(&bad, &c, 5, &mut out);
        bad = request(42, "", &[]);
        server.handle(&bad, &c, 5, &mut out);
        server.handle(
            &request(param_request_t::KIND_SET, "gait.period", &[9.0]),
            &c,
            5,
            &mut out,
        );
        let statuses: Vec<i8> = out.iter().map(|r| r.status).collect();
        assert_eq!(
            statuses,
            [
                param_response_t::STATUS_BAD_REQUEST,
                param_response_t::STATUS_BAD_REQUEST,
                param_response_t::STATUS_OUT_OF_RANGE
            ]
        );
        assert!(
            out[2].reason.contains("allowed: 0.1 ..= 2"),
            "{}",
            out[2].reason
        );
        out.clear();
        server.handle(
            &request(param_request_t::KIND_DUMP, "", &[]),
            &c,
            5,
            &mut out,
        );
        let dumped = ControllerConfig::from_toml_str(&out[0].text, "dump").unwrap();
        assert_eq!(dumped.gait.period, 0.6);
    }
}
