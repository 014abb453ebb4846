//! Support for the cross-process and cross-implementation tests in `tests/tests/`.
//!
//! - [`torture`]: types generated from `tests/lcm/*.lcm`, which use every feature of the LCM
//!   type language (all primitives, constants, fixed and variable multi-dimensional arrays,
//!   strings, nested, self-referencing and cross-package structs, keyword member names).
//! - [`registry`]: every LocoMan and torture type behind type-erased function pointers, so a test
//!   can handle a message by its LCM type name.
//! - [`random_value`], [`largest_value`], [`size_fields`] (from `lcm-values`): random and
//!   longest JSON values of any LCM type, built from the parsed `.lcm` files (independently of
//!   the generated code), and where an encoding keeps its sizes.
//! - [`Env`]: where the official LCM tools of the project's `.venv` live.
//! - [`stand`]: a scripted stand-up command stream for the simulation scenarios.
//! - [`closed_loop`]: the robot side in MuJoCo, the controller and a log recorder in one test
//!   process, for the controller's acceptance scenarios (over LCM, or in one thread, with an
//!   operator callback beside the scenario).
//! - [`grasp`]: an operator that grasps the cube scene's cube from what it sees in the truth.
//! - [`timeline`]: a run's robot modes, controller states and commanded torques, from its log.
//! - [`sweep`]: a scenario over many seeds of the realistic sim profile, with per-seed figures,
//!   the worst, and recovery after a disturbance.

use std::path::{Path, PathBuf};
use std::process::Command;

use lcm_codec::json::ToJson;
use lcm_codec::Message;
use lcm_gen_rs::TypeSet;
pub use lcm_values::{largest_value, random_value, size_fields, SizeField, SizeKind};
use serde_json::Value;

pub mod closed_loop;
pub mod grasp;
pub mod stand;
pub mod sweep;
pub mod timeline;

/// The torture types.
pub mod generated {
    include!(concat!(env!("OUT_DIR"), "/mod.rs"));
}
pub use generated::{torture, torture_other};

/// Repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repository")
        .to_path_buf()
}

/// The `.lcm` files of the LocoMan message set and of the torture types.
pub fn lcm_files() -> Vec<PathBuf> {
    lcm_values::lcm_files(&repo_root())
}

/// All LocoMan and torture types, parsed.
pub fn type_set() -> TypeSet {
    TypeSet::from_files(&lcm_files()).expect("the project's .lcm files parse")
}

/// Where the official LCM toolchain is: the `lcm` wheel in the project's `.venv`
/// (installed by scripts/setup.sh).
#[derive(Debug, Clone)]
pub struct Env {
    pub python: PathBuf,
    pub prefix: PathBuf,
}

impl Env {
    /// Finds `.venv` or panics with what to run.
    pub fn get() -> Env {
        let root = repo_root();
        let python = root.join(".venv/bin/python");
        assert!(
            python.exists(),
            "{} is missing: run scripts/setup.sh first",
            python.display()
        );
        let out = Command::new(&python)
            .args([
                "-c",
                "import sysconfig; print(sysconfig.get_paths()['purelib'])",
            ])
            .output()
            .expect("run the venv python");
        let prefix = PathBuf::from(String::from_utf8(out.stdout).unwrap().trim());
        assert!(
            prefix.join("bin/lcm-gen").exists(),
            "lcm-gen not found under {}: run scripts/setup.sh",
            prefix.display()
        );
        Env { python, prefix }
    }

    /// The official `lcm-gen`.
    pub fn lcm_gen(&self) -> PathBuf {
        self.prefix.join("bin/lcm-gen")
    }

    /// Runs `lcm-gen -p` over every project `.lcm` file into `dir`.
    pub fn generate_python(&self, dir: &Path) {
        let status = Command::new(self.lcm_gen())
            .arg("-p")
            .arg("--ppath")
            .arg(dir)
            .args(lcm_files())
            .status()
            .expect("run lcm-gen");
        assert!(status.success(), "lcm-gen -p failed");
    }

    /// The Python peer script.
    pub fn peer_script(&self) -> PathBuf {
        repo_root().join("tests/py/lcm_peer.py")
    }
}

/// A type, type-erased: what the tests need to handle a message by name.
#[derive(Debug, Clone, Copy)]
pub struct TypeEntry {
    pub name: &'static str,
    pub fingerprint: u64,
    /// JSON value → typed value → encoded bytes.
    pub encode_json: fn(&Value) -> Vec<u8>,
    /// Encoded bytes → typed value → JSON value.
    pub decode_json: fn(&[u8]) -> Result<Value, lcm_codec::DecodeError>,
    /// Encoded bytes → typed value → encoded bytes.
    pub reencode: fn(&[u8]) -> Result<Vec<u8>, lcm_codec::DecodeError>,
}

fn entry<T: Message + ToJson>() -> TypeEntry {
    TypeEntry {
        name: T::TYPE_NAME,
        fingerprint: T::FINGERPRINT,
        encode_json: |v| {
            let m = T::from_json(v).unwrap_or_else(|e| panic!("{}: {e}", T::TYPE_NAME));
            m.encode_to_vec()
                .unwrap_or_else(|e| panic!("{}: {e}", T::TYPE_NAME))
        },
        decode_json: |b| T::decode(b).map(|m| m.to_json()),
        reencode: |b| T::decode(b).map(|m| m.encode_to_vec().unwrap()),
    }
}

/// Every LocoMan type and every torture type.
pub fn registry() -> Vec<TypeEntry> {
    use locoman_types::locoman as l;
    vec![
        entry::<l::robot_state_t>(),
        entry::<l::joint_command_t>(),
        entry::<l::user_command_t>(),
        entry::<l::estimator_state_t>(),
        entry::<l::controller_status_t>(),
        entry::<l::wbic_debug_t>(),
        entry::<l::estop_t>(),
        entry::<l::sim_truth_t>(),
        entry::<l::param_request_t>(),
        entry::<l::param_response_t>(),
        entry::<torture::all_t>(),
        entry::<torture::inner_t>(),
        entry::<torture::node_t>(),
        entry::<torture::empty_t>(),
        entry::<torture_other::far_t>(),
    ]
}

/// The registry entry for an LCM type name.
pub fn lookup(name: &str) -> TypeEntry {
    *registry()
        .iter()
        .find(|e| e.name == name)
        .unwrap_or_else(|| panic!("type {name} is not in the registry"))
}

/// Lowercase hex of bytes.
pub fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Bytes of lowercase or uppercase hex.
pub fn from_hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}
