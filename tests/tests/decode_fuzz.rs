//! Decoders on hostile input: for every LocoMan and torture type, 100,000 cases of random bytes,
//! truncated encodings and bit-flipped encodings. Decoding must never panic, and what it
//! allocates must be bounded by the input length.
//!
//! A counting global allocator (`alloc-count`) measures the bytes each decode allocates on its
//! own thread.

use lcm_codec::Message;
use locoman_tests::{random_value, registry, type_set, TypeEntry};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

use alloc_count::allocated_bytes as allocated;

/// Bytes a decode may allocate for an input of `len` bytes. Every element of a decoded array
/// stands for at least one input byte (see `Reader::check_length`), and no element type of
/// these messages takes more than 32 bytes of memory per input byte it needs (the worst is an
/// empty `Vec` inside a `Vec`: 24 bytes for 1), so 32 per byte bounds it.
fn allowance(len: usize) -> usize {
    32 * len
}

const CASES: usize = 100_000;

/// Valid encodings of random values, to mutate.
fn seeds(e: &TypeEntry, rng: &mut StdRng) -> Vec<Vec<u8>> {
    let set = type_set();
    (0..64)
        .map(|_| (e.encode_json)(&random_value(&set, e.name, rng, true)))
        .collect()
}

/// Decodes `bytes` as `T`, checks the allocation bound, and returns whether it decoded.
fn decode_checked<T: Message>(bytes: &[u8], worst_ratio: &mut f64) -> bool {
    let before = allocated();
    let result = T::decode(bytes);
    let used = allocated() - before;
    assert!(
        used <= allowance(bytes.len()),
        "{}: decoding {} bytes allocated {used} bytes",
        T::TYPE_NAME,
        bytes.len()
    );
    if !bytes.is_empty() {
        *worst_ratio = worst_ratio.max(used as f64 / bytes.len() as f64);
    }
    result.is_ok()
}

fn fuzz_one<T: Message>(e: &TypeEntry, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed);
    let seeds = seeds(e, &mut rng);
    let mut worst = 0.0f64;
    let mut accepted = 0usize;
    for case in 0..CASES {
        let bytes: Vec<u8> = match case % 3 {
            // Random bytes, most of them behind the right fingerprint so the body is parsed.
            0 => {
                let len = rng.random_range(0..512);
                let mut b: Vec<u8> = (0..len).map(|_| rng.random()).collect();
                if rng.random_range(0..4) != 0 && b.len() >= 8 {
                    b[..8].copy_from_slice(&e.fingerprint.to_be_bytes());
                }
                b
            }
            // A valid encoding cut short (or with bytes appended).
            1 => {
                let s = &seeds[rng.random_range(0..seeds.len())];
                if rng.random_range(0..8) == 0 {
                    let mut b = s.clone();
                    b.push(rng.random());
                    b
                } else {
                    s[..rng.random_range(0..=s.len())].to_vec()
                }
            }
            // A valid encoding with 1..8 bits flipped.
            _ => {
                let mut b = seeds[rng.random_range(0..seeds.len())].clone();
                for _ in 0..rng.random_range(1..=8) {
                    let i = rng.random_range(0..b.len());
                    b[i] ^= 1 << rng.random_range(0..8);
                }
                b
            }
        };
        if decode_checked::<T>(&bytes, &mut worst) {
            accepted += 1;
        }
    }
    println!(
        "{:28} {CASES} cases, {accepted} decoded, worst allocation {worst:.1} B per input byte",
        e.name
    );
}

macro_rules! fuzz_tests {
    ($($test:ident => $ty:ty),* $(,)?) => {$(
        #[test]
        fn $test() {
            let e = locoman_tests::lookup(<$ty as Message>::TYPE_NAME);
            fuzz_one::<$ty>(&e, <$ty as Message>::FINGERPRINT);
        }
    )*};
}

use locoman_tests::{torture, torture_other};
use locoman_types::locoman as l;

fuzz_tests! {
    fuzz_robot_state => l::robot_state_t,
    fuzz_joint_command => l::joint_command_t,
    fuzz_user_command => l::user_command_t,
    fuzz_estimator_state => l::estimator_state_t,
    fuzz_controller_status => l::controller_status_t,
    fuzz_wbic_debug => l::wbic_debug_t,
    fuzz_estop => l::estop_t,
    fuzz_sim_truth => l::sim_truth_t,
    fuzz_torture_all => torture::all_t,
    fuzz_torture_inner => torture::inner_t,
    fuzz_torture_node => torture::node_t,
    fuzz_torture_empty => torture::empty_t,
    fuzz_torture_far => torture_other::far_t,
}

#[test]
fn every_registered_type_is_fuzzed() {
    // The macro list above and the registry must not drift apart.
    let src = include_str!("decode_fuzz.rs");
    for e in registry() {
        let short = e.name.rsplit('.').next().unwrap();
        assert!(
            src.contains(&format!("::{short},")),
            "{} is not fuzzed",
            e.name
        );
    }
}

#[test]
fn control_loop_messages_decode_without_allocating() {
    let mut rng = StdRng::seed_from_u64(3);
    let set = type_set();
    for name in ["locoman.robot_state_t", "locoman.joint_command_t"] {
        let e = locoman_tests::lookup(name);
        let bytes = (e.encode_json)(&random_value(&set, name, &mut rng, false));
        let used = match name {
            "locoman.robot_state_t" => {
                let mut m = l::robot_state_t::default();
                let before = allocated();
                m.decode_into(&bytes).unwrap();
                allocated() - before
            }
            _ => {
                let mut m = l::joint_command_t::default();
                let before = allocated();
                m.decode_into(&bytes).unwrap();
                allocated() - before
            }
        };
        assert_eq!(used, 0, "{name}: decode_into allocated {used} bytes");
    }
}

#[test]
fn decode_into_reuses_storage_of_variable_messages() {
    // After one decode has grown the vectors and strings, decoding another message of the
    // same shape into the same value allocates nothing.
    let mut rng = StdRng::seed_from_u64(4);
    let set = type_set();
    let e = locoman_tests::lookup("locoman.wbic_debug_t");
    let mut value = random_value(&set, e.name, &mut rng, false);
    value["num_tasks"] = 3.into();
    for key in [
        "task_names",
        "task_dims",
        "x_des",
        "x_act",
        "xd_des",
        "xd_act",
        "xdd_cmd",
    ] {
        let arr = value[key].as_array().cloned().unwrap_or_default();
        let first = arr.first().cloned().unwrap_or_else(|| match key {
            "task_names" => "torso".into(),
            "task_dims" => 3.into(),
            _ => serde_json::json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        });
        value[key] = serde_json::Value::Array(vec![first; 3]);
    }
    let bytes = (e.encode_json)(&value);
    let mut m = l::wbic_debug_t::default();
    m.decode_into(&bytes).unwrap();
    let before = allocated();
    m.decode_into(&bytes).unwrap();
    assert_eq!(allocated() - before, 0, "second decode_into allocated");
}
