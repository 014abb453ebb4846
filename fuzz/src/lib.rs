//! Coverage-guided fuzzing of the LCM decoders: one libFuzzer target per LocoMan and torture
//! type (`fuzz_targets/`), the checks they share ([`check`]), and the types and seed values the
//! corpus program (`src/bin/corpus.rs`) writes from.
//!
//! This crate is outside the project's workspace: its targets are built with the stable
//! toolchain's sanitizer-coverage instrumentation and linked with libFuzzer, which the normal
//! build does without. `scripts/fuzz.sh [TARGET|all] [SECONDS]` builds and runs them;
//! docs/FUZZING.md says how to replay what it finds.
//!
//! A target is three lines:
//!
//! ```ignore
//! #![no_main]
//! use locoman_fuzz::locoman::estop_t as T;
//! libfuzzer_sys::fuzz_target!(|data: &[u8]| locoman_fuzz::check::<T>(data));
//! ```

use std::any::Any;
use std::path::PathBuf;
use std::sync::OnceLock;

use lcm_codec::json::ToJson;
use lcm_codec::Message;
use lcm_gen_rs::TypeSet;
use rand::SeedableRng;
use serde_json::Value;

pub use locoman_types::locoman;

/// The torture types of tests/lcm/.
pub mod generated {
    include!(concat!(env!("OUT_DIR"), "/mod.rs"));
}
pub use generated::{torture, torture_other};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

/// Bytes a decode may allocate per input byte: the bound of tests/tests/decode_fuzz.rs (every
/// decoded array element stands for at least one input byte, and no element takes more than
/// 32 bytes of memory).
pub const ALLOWANCE_PER_BYTE: usize = 32;

/// What every target checks of one input: decoding never panics and allocates at most
/// [`ALLOWANCE_PER_BYTE`] per input byte; decoding into a value that already holds the largest
/// message gives the same result as decoding into a new one; and a decoded message encodes back
/// to exactly the input. A failed check panics, which libFuzzer reports as a crash.
pub fn check<T: Message + ToJson + Clone + Send + Sync + 'static>(data: &[u8]) {
    let before = alloc_count::allocated_bytes();
    let fresh = T::decode(data);
    let used = alloc_count::allocated_bytes() - before;
    assert!(
        used <= ALLOWANCE_PER_BYTE * data.len(),
        "{}: decoding {} bytes allocated {used} bytes",
        T::TYPE_NAME,
        data.len()
    );
    let mut reused = warm::<T>().clone();
    let into = reused.decode_into(data);
    match (fresh, into) {
        (Ok(m), Ok(())) => {
            assert_eq!(
                m.encode_to_vec().as_deref(),
                Ok(data),
                "{}: a decoded message encodes to other bytes",
                T::TYPE_NAME
            );
            assert_eq!(
                reused.encode_to_vec().as_deref(),
                Ok(data),
                "{}: decoding into a used value left something of the old one",
                T::TYPE_NAME
            );
        }
        (Err(a), Err(b)) => assert_eq!(a, b, "{}: decode and decode_into disagree", T::TYPE_NAME),
        (a, b) => panic!(
            "{}: decode gave {:?}, decode_into a used value {b:?}",
            T::TYPE_NAME,
            a.map(|_| ())
        ),
    }
}

/// A value of `T` with every array and string at its largest, made once per process (a target
/// fuzzes one type).
fn warm<T: Message + ToJson + Clone + Send + Sync + 'static>() -> &'static T {
    static WARM: OnceLock<Box<dyn Any + Send + Sync>> = OnceLock::new();
    WARM.get_or_init(|| {
        let set = type_set();
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let v = lcm_values::largest_value(&set, T::TYPE_NAME, &mut rng);
        Box::new(T::from_json(&v).unwrap_or_else(|e| panic!("{}: {e}", T::TYPE_NAME)))
    })
    .downcast_ref()
    .expect("a target fuzzes one type")
}

/// The `.lcm` files of the LocoMan message set and of the torture types, parsed.
pub fn type_set() -> TypeSet {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    TypeSet::from_files(&lcm_values::lcm_files(&root)).expect("the project's .lcm files parse")
}

/// A fuzz target: its name (the file `fuzz_targets/<name>.rs`) and its type.
#[derive(Debug, Clone, Copy)]
pub struct Target {
    pub name: &'static str,
    pub type_name: &'static str,
    /// JSON value → typed value → encoded bytes.
    pub encode_json: fn(&Value) -> Vec<u8>,
}

fn target<T: Message + ToJson>(name: &'static str) -> Target {
    Target {
        name,
        type_name: T::TYPE_NAME,
        encode_json: |v| {
            let m = T::from_json(v).unwrap_or_else(|e| panic!("{}: {e}", T::TYPE_NAME));
            m.encode_to_vec()
                .unwrap_or_else(|e| panic!("{}: {e}", T::TYPE_NAME))
        },
    }
}

/// Every target, one per decoder (the list of decode_fuzz.rs, which checks that each registered
/// type has a file in `fuzz_targets/`).
pub fn targets() -> Vec<Target> {
    use locoman as l;
    vec![
        target::<l::robot_state_t>("robot_state"),
        target::<l::joint_command_t>("joint_command"),
        target::<l::user_command_t>("user_command"),
        target::<l::estimator_state_t>("estimator_state"),
        target::<l::controller_status_t>("controller_status"),
        target::<l::wbic_debug_t>("wbic_debug"),
        target::<l::estop_t>("estop"),
        target::<l::sim_truth_t>("sim_truth"),
        target::<l::param_request_t>("param_request"),
        target::<l::param_response_t>("param_response"),
        target::<torture::all_t>("torture_all"),
        target::<torture::inner_t>("torture_inner"),
        target::<torture::node_t>("torture_node"),
        target::<torture::empty_t>("torture_empty"),
        target::<torture_other::far_t>("torture_far"),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_target_has_a_file_and_a_bin_entry() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
        for t in targets() {
            let file = format!("fuzz_targets/{}.rs", t.name);
            assert!(root.join(&file).is_file(), "{file} is missing");
            assert!(
                manifest.contains(&format!("path = \"{file}\"")),
                "no [[bin]] for {file}"
            );
        }
    }

    #[test]
    fn valid_encodings_pass_the_checks() {
        let set = type_set();
        let mut rng = rand::rngs::StdRng::seed_from_u64(2);
        let v = lcm_values::random_value(&set, "locoman.wbic_debug_t", &mut rng, true);
        let bytes = (target::<locoman::wbic_debug_t>("wbic_debug").encode_json)(&v);
        check::<locoman::wbic_debug_t>(&bytes);
        check::<locoman::wbic_debug_t>(&bytes[..bytes.len() - 1]);
    }
}
