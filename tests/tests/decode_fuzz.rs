//! Decoders on hostile input: for every LocoMan and torture type, a million cases of random
//! bytes, truncated, extended, bit-flipped and spliced encodings, and encodings whose array
//! sizes and string lengths are overwritten with extreme values or repeated to build deep
//! nesting ([`Strategy`]). Decoding must never panic,
//! what it allocates must be bounded by the input length, decoding into a used value must
//! agree with decoding into a new one, and whatever decodes must encode back to the same bytes.
//!
//! Every run draws a fresh seed and prints it with the command that replays it:
//!
//! - `LOCOMAN_FUZZ_SEED=0x…` replays a run (hex with `0x`, or decimal);
//! - `LOCOMAN_FUZZ_CASES=N` sets the cases per decoder (default and CI: 1,000,000; `1e7` and
//!   `10_000_000` are understood). Fewer than the default is allowed for a quick look and is
//!   printed as a warning with every decoder's report.
//!
//! A failure prints the seed, the case index, the strategy and the input in hex. Random input
//! lengths go to twice the longest valid encoding of the type (plus 64 bytes), which
//! [`lcm_values::largest_value`] gives. A counting global allocator (`alloc-count`) measures
//! the bytes each decode allocates on its own thread. docs/FUZZING.md describes this test and
//! the longer coverage-guided suite.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::OnceLock;
use std::time::Instant;

use lcm_codec::{Message, FINGERPRINT_SIZE};
use locoman_tests::{
    largest_value, random_value, registry, size_fields, to_hex, type_set, SizeField, TypeEntry,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

use alloc_count::allocated_bytes as allocated;

/// Bytes a decode may allocate for an input of `len` bytes. Every element of every decoded
/// array stands for input bytes of its own, at least one (`Reader::check_length` keeps the
/// bytes allocated arrays still owe, so nested arrays cannot count the same bytes twice), and
/// no element type of these messages takes more than 32 bytes of memory per input byte it
/// needs (the worst is an empty `Vec` inside a `Vec`: 24 bytes for 1), so 32 per byte bounds it.
fn allowance(len: usize) -> usize {
    32 * len
}

/// Cases per decoder in CI, and the default.
const CI_CASES: usize = 1_000_000;

/// What replays a run, given its seed.
const REPLAY: &str = "cargo test --profile test -p locoman-tests --test decode_fuzz";

/// The seed and case count of this run, the same for every decoder.
#[derive(Debug)]
struct Run {
    seed: u64,
    cases: usize,
}

fn run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let seed = match std::env::var("LOCOMAN_FUZZ_SEED") {
            Ok(s) => parse_seed(&s)
                .unwrap_or_else(|| panic!("LOCOMAN_FUZZ_SEED={s:?} is not a u64 (0x… or decimal)")),
            Err(_) => rand::random(),
        };
        let cases = match std::env::var("LOCOMAN_FUZZ_CASES") {
            Ok(s) => parse_count(&s).unwrap_or_else(|| {
                panic!("LOCOMAN_FUZZ_CASES={s:?} is not a positive count (1000000, 1_000_000, 1e6)")
            }),
            Err(_) => CI_CASES,
        };
        println!("decode_fuzz seed {seed:#018x} (replay: LOCOMAN_FUZZ_SEED={seed:#018x} {REPLAY})");
        Run { seed, cases }
    })
}

fn parse_seed(s: &str) -> Option<u64> {
    let s = s.trim().replace('_', "");
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16).ok(),
        None => s.parse().ok(),
    }
}

fn parse_count(s: &str) -> Option<usize> {
    let s = s.trim().replace('_', "");
    let n = match s.split_once(['e', 'E']) {
        Some((mantissa, exponent)) => {
            let m: usize = mantissa.parse().ok()?;
            let e: u32 = exponent.parse().ok()?;
            m.checked_mul(10usize.checked_pow(e)?)?
        }
        None => s.parse().ok()?,
    };
    (n > 0).then_some(n)
}

/// A valid encoding to mutate, with the places of its sizes.
struct Encoding {
    bytes: Vec<u8>,
    fields: Vec<SizeField>,
}

/// The valid encodings of one type and the input lengths drawn from them.
struct Corpus {
    encodings: Vec<Encoding>,
    /// Indices of the encodings that have size fields.
    sized: Vec<usize>,
    /// The longest valid encoding.
    longest: usize,
    /// Random inputs are up to this long.
    limit: usize,
}

impl Corpus {
    /// 56 random values (NaN and friends among the floats) and 8 of the largest shape.
    fn new(e: &TypeEntry, rng: &mut StdRng) -> Corpus {
        let set = type_set();
        let values = (0..64).map(|i| {
            if i % 8 == 0 {
                largest_value(&set, e.name, rng)
            } else {
                random_value(&set, e.name, rng, true)
            }
        });
        let encodings: Vec<Encoding> = values
            .map(|v| {
                let bytes = (e.encode_json)(&v);
                let fields = size_fields(&set, e.name, &bytes).unwrap_or_else(|| {
                    panic!(
                        "{}: lcm-values cannot follow the encoding {}",
                        e.name,
                        to_hex(&bytes)
                    )
                });
                Encoding { bytes, fields }
            })
            .collect();
        let sized = (0..encodings.len())
            .filter(|&i| !encodings[i].fields.is_empty())
            .collect();
        let longest = encodings.iter().map(|c| c.bytes.len()).max().unwrap();
        Corpus {
            encodings,
            sized,
            longest,
            limit: 2 * longest + 64,
        }
    }

    fn pick(&self, rng: &mut StdRng) -> &Encoding {
        &self.encodings[rng.random_range(0..self.encodings.len())]
    }

    /// An encoding that has size fields (only for types that have some).
    fn pick_sized(&self, rng: &mut StdRng) -> &Encoding {
        &self.encodings[self.sized[rng.random_range(0..self.sized.len())]]
    }
}

/// How a case's input is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Strategy {
    /// Random bytes of a random length up to the limit, most behind the right fingerprint.
    RandomBytes,
    /// A valid encoding cut short (or whole).
    Truncated,
    /// A valid encoding with random bytes appended, a few or up to the limit.
    Extended,
    /// A valid encoding with 1 to 8 bits flipped.
    BitFlips,
    /// A valid encoding with one or two of its array sizes or string lengths overwritten by
    /// an extreme value (0, ±1, -1, i32::MAX, the width's limits, one off, what remains).
    SizeField,
    /// The start of one valid encoding and the end of another, or a piece of one inside
    /// another.
    Spliced,
    /// A valid encoding with the bytes from one of its size fields (the field and up to 15
    /// after it) repeated over and over, up to the limit: nested and recursive structs whose
    /// sizes all claim the same bytes that follow.
    Repeated,
}

impl Strategy {
    const ALL: [Strategy; 7] = [
        Strategy::RandomBytes,
        Strategy::Truncated,
        Strategy::Extended,
        Strategy::BitFlips,
        Strategy::SizeField,
        Strategy::Spliced,
        Strategy::Repeated,
    ];

    /// Whether the strategy needs size fields in the encodings.
    fn needs_sizes(self) -> bool {
        matches!(self, Strategy::SizeField | Strategy::Repeated)
    }

    fn name(self) -> &'static str {
        match self {
            Strategy::RandomBytes => "random bytes",
            Strategy::Truncated => "truncated",
            Strategy::Extended => "extended",
            Strategy::BitFlips => "bit flips",
            Strategy::SizeField => "size fields",
            Strategy::Spliced => "spliced",
            Strategy::Repeated => "repeated",
        }
    }

    /// Writes this strategy's next input into `buf`.
    fn make(self, corpus: &Corpus, fingerprint: u64, rng: &mut StdRng, buf: &mut Vec<u8>) {
        buf.clear();
        match self {
            Strategy::RandomBytes => {
                buf.resize(rng.random_range(0..=corpus.limit), 0);
                rng.fill(&mut buf[..]);
                if buf.len() >= FINGERPRINT_SIZE && rng.random_ratio(3, 4) {
                    buf[..FINGERPRINT_SIZE].copy_from_slice(&fingerprint.to_be_bytes());
                }
            }
            Strategy::Truncated => {
                let e = &corpus.pick(rng).bytes;
                buf.extend_from_slice(&e[..rng.random_range(0..=e.len())]);
            }
            Strategy::Extended => {
                let e = &corpus.pick(rng).bytes;
                let extra = if rng.random_bool(0.5) {
                    rng.random_range(1..=8)
                } else {
                    rng.random_range(1..=corpus.limit - e.len())
                };
                buf.extend_from_slice(e);
                buf.resize(e.len() + extra, 0);
                rng.fill(&mut buf[e.len()..]);
            }
            Strategy::BitFlips => {
                buf.extend_from_slice(&corpus.pick(rng).bytes);
                for _ in 0..rng.random_range(1..=8) {
                    let i = rng.random_range(0..buf.len());
                    buf[i] ^= 1 << rng.random_range(0..8);
                }
            }
            Strategy::Repeated => {
                let e = corpus.pick_sized(rng);
                let f = e.fields[rng.random_range(0..e.fields.len())];
                let end = (f.offset + f.width + rng.random_range(0..16)).min(e.bytes.len());
                let unit = &e.bytes[f.offset..end];
                buf.extend_from_slice(&e.bytes[..f.offset]);
                let room = corpus.limit - e.bytes.len();
                for _ in 0..rng.random_range(1..=room / unit.len()) {
                    buf.extend_from_slice(unit);
                }
                buf.extend_from_slice(&e.bytes[f.offset..]);
            }
            Strategy::SizeField => {
                let e = corpus.pick_sized(rng);
                buf.extend_from_slice(&e.bytes);
                for _ in 0..rng.random_range(1..=2) {
                    let f = e.fields[rng.random_range(0..e.fields.len())];
                    overwrite_size(buf, f, rng);
                }
            }
            Strategy::Spliced => {
                let a = &corpus.pick(rng).bytes;
                let b = &corpus.pick(rng).bytes;
                let i = rng.random_range(0..=a.len());
                let j = rng.random_range(0..=b.len());
                buf.extend_from_slice(&a[..i]);
                if rng.random_bool(0.5) {
                    buf.extend_from_slice(&b[j..]);
                } else {
                    let k = rng.random_range(j..=b.len());
                    buf.extend_from_slice(&b[j..k]);
                    buf.extend_from_slice(&a[i..]);
                }
            }
        }
    }
}

/// Overwrites the size field `f` of `buf` with an extreme value for its width.
fn overwrite_size(buf: &mut [u8], f: SizeField, rng: &mut StdRng) {
    let bits = 8 * f.width as u32;
    let max = i64::MAX >> (64 - bits);
    let min = i64::MIN >> (64 - bits);
    let slot = &buf[f.offset..f.offset + f.width];
    let old = slot[1..]
        .iter()
        .fold(i64::from(slot[0] as i8), |v, &b| (v << 8) | i64::from(b));
    let after = (buf.len() - f.offset - f.width) as i64;
    let value = match rng.random_range(0..11) {
        0 => 0,
        1 => 1,
        2 => -1,
        3 => i64::from(i32::MAX),
        4 => i64::from(i32::MIN),
        5 => max,
        6 => min,
        7 => old.wrapping_add(1),
        8 => old.wrapping_sub(1),
        // As many elements (or string bytes) as there are bytes left, and one more.
        9 => after + rng.random_range(0..=1),
        _ => rng.random(),
    };
    // Values wider than the field keep their low bytes, as a cast would.
    buf[f.offset..f.offset + f.width].copy_from_slice(&value.to_be_bytes()[8 - f.width..]);
}

/// What the decoders did with one input.
struct Outcome {
    decoded: bool,
    /// Bytes allocated by the decode into a new value.
    allocated: usize,
}

/// Decodes `input` as `T` into a new value and into `reused`, and checks the allocation bound,
/// that both agree, and that a decoded value encodes back to `input` (into `out`).
fn check<T: Message>(input: &[u8], reused: &mut T, out: &mut [u8]) -> Result<Outcome, String> {
    let bound = allowance(input.len());
    let before = allocated();
    let fresh = T::decode(input);
    let used = allocated() - before;
    if used > bound {
        return Err(format!("decode allocated {used} bytes, more than {bound}"));
    }
    let before = allocated();
    let into = reused.decode_into(input);
    let used_into = allocated() - before;
    if used_into > bound {
        return Err(format!(
            "decode_into a used value allocated {used_into} bytes, more than {bound}"
        ));
    }
    let m = match (fresh, into) {
        (Ok(m), Ok(())) => m,
        (Err(a), Err(b)) if a == b => {
            return Ok(Outcome {
                decoded: false,
                allocated: used,
            })
        }
        (a, b) => {
            return Err(format!(
                "decode gave {:?} but decode_into a used value gave {b:?}",
                a.map(|_| ())
            ))
        }
    };
    for (which, value) in [("decoded", &m), ("decoded into a used value", &*reused)] {
        let n = value.encoded_size();
        if n != input.len() {
            return Err(format!(
                "{which}: encoded_size {n}, input {} bytes",
                input.len()
            ));
        }
        value
            .encode(out)
            .map_err(|e| format!("{which}: does not encode again: {e}"))?;
        if out[..n] != *input {
            return Err(format!(
                "{which}: encodes to other bytes: {}",
                to_hex(&out[..n])
            ));
        }
    }
    Ok(Outcome {
        decoded: true,
        allocated: used,
    })
}

/// Cases and decoded inputs of one strategy.
#[derive(Debug, Clone, Copy, Default)]
struct Tally {
    cases: usize,
    decoded: usize,
}

fn fuzz_one<T: Message>(test: &str) {
    let run = run();
    let e = locoman_tests::lookup(T::TYPE_NAME);
    let seed = run.seed ^ T::FINGERPRINT;
    let start = Instant::now();
    let mut rng = StdRng::seed_from_u64(seed);
    let corpus = Corpus::new(&e, &mut rng);
    let strategies: Vec<Strategy> = Strategy::ALL
        .into_iter()
        .filter(|&s| !s.needs_sizes() || !corpus.sized.is_empty())
        .collect();
    let mut tallies = [Tally::default(); Strategy::ALL.len()];
    let mut input = Vec::with_capacity(corpus.limit);
    let mut out = vec![0u8; corpus.limit];
    let mut reused = T::default();
    // The mutations start from valid inputs: if those did not decode, every case would test
    // only the first checks of the decoder.
    for (i, c) in corpus.encodings.iter().enumerate() {
        match check(&c.bytes, &mut reused, &mut out) {
            Ok(o) if o.decoded => {}
            Ok(_) => panic!(
                "{}: valid encoding {i} does not decode: {}",
                T::TYPE_NAME,
                to_hex(&c.bytes)
            ),
            Err(why) => panic!(
                "{}: valid encoding {i}: {why}: {}",
                T::TYPE_NAME,
                to_hex(&c.bytes)
            ),
        }
    }
    let mut worst = 0.0f64;
    for case in 0..run.cases {
        let strategy = strategies[rng.random_range(0..strategies.len())];
        strategy.make(&corpus, T::FINGERPRINT, &mut rng, &mut input);
        let result = catch_unwind(AssertUnwindSafe(|| check(&input, &mut reused, &mut out)))
            .unwrap_or_else(|_| Err("the decoder panicked".to_owned()));
        let outcome = result.unwrap_or_else(|why| {
            panic!(
                "{}: case {case} ({}) of seed {:#018x}: {why}\ninput ({} bytes): {}\n\
                 replay: LOCOMAN_FUZZ_SEED={:#018x} {REPLAY} -- {test} --exact",
                T::TYPE_NAME,
                strategy.name(),
                run.seed,
                input.len(),
                to_hex(&input),
                run.seed,
            )
        });
        let tally = &mut tallies[strategy as usize];
        tally.cases += 1;
        tally.decoded += usize::from(outcome.decoded);
        if !input.is_empty() {
            worst = worst.max(outcome.allocated as f64 / input.len() as f64);
        }
    }
    let decoded: usize = tallies.iter().map(|t| t.decoded).sum();
    let secs = start.elapsed().as_secs_f64();
    let mut report = format!(
        "{:28} {} cases, {decoded} decoded, worst allocation {worst:.1} B per input byte, \
         inputs up to {} B (longest valid {} B), {secs:.1} s, seed {:#018x}\n   ",
        T::TYPE_NAME,
        run.cases,
        corpus.limit,
        corpus.longest,
        run.seed,
    );
    for s in Strategy::ALL {
        let t = tallies[s as usize];
        report.push_str(&format!(
            " {}: {} ({} decoded);",
            s.name(),
            t.cases,
            t.decoded
        ));
    }
    if run.cases < CI_CASES {
        report.push_str(&format!(
            "\n    WARNING: {} cases per decoder (LOCOMAN_FUZZ_CASES), fewer than the {CI_CASES} of CI",
            run.cases
        ));
    }
    println!("{report}");
}

macro_rules! fuzz_tests {
    ($($test:ident => $ty:ty),* $(,)?) => {$(
        #[test]
        fn $test() {
            fuzz_one::<$ty>(stringify!($test));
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
    fuzz_param_request => l::param_request_t,
    fuzz_param_response => l::param_response_t,
    fuzz_torture_all => torture::all_t,
    fuzz_torture_inner => torture::inner_t,
    fuzz_torture_node => torture::node_t,
    fuzz_torture_empty => torture::empty_t,
    fuzz_torture_far => torture_other::far_t,
}

#[test]
fn every_registered_type_is_fuzzed() {
    // The macro list above, the coverage-guided targets of fuzz/ and the registry must not
    // drift apart.
    let src = include_str!("decode_fuzz.rs");
    let dir = locoman_tests::repo_root().join("fuzz/fuzz_targets");
    let targets: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|f| std::fs::read_to_string(f.unwrap().path()).unwrap())
        .collect();
    for e in registry() {
        let short = e.name.rsplit('.').next().unwrap();
        assert!(
            src.contains(&format!("::{short},")),
            "{} is not fuzzed here",
            e.name
        );
        let module = e.name.replace('.', "::");
        assert!(
            targets
                .iter()
                .any(|t| t.contains(&format!("locoman_fuzz::{module} as T;"))),
            "{} has no target in {}",
            e.name,
            dir.display()
        );
    }
}

#[test]
fn case_counts_and_seeds_parse_as_documented() {
    assert_eq!(parse_count("1000000"), Some(1_000_000));
    assert_eq!(parse_count("1_000_000"), Some(1_000_000));
    assert_eq!(parse_count("1e6"), Some(1_000_000));
    assert_eq!(parse_count("0"), None);
    assert_eq!(parse_count("many"), None);
    assert_eq!(parse_seed("0x00ff"), Some(255));
    assert_eq!(parse_seed("255"), Some(255));
    assert_eq!(parse_seed("0xnope"), None);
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

#[test]
fn deeply_nested_messages_are_refused_instead_of_overflowing_the_stack() {
    // A node_t whose only child has an only child, 100,000 levels down (900 kB): decoding it
    // recursed once per level and aborted the test process with a stack overflow on its 2 MiB
    // thread. Now the reader refuses nesting beyond lcm_codec::MAX_DEPTH.
    let chain = |levels: usize| {
        let mut b = torture::node_t::FINGERPRINT.to_be_bytes().to_vec();
        b.resize(b.len() + levels, 1); // num_children of each level
        b.push(0); // the deepest has none
        b.resize(b.len() + 8 * (levels + 1), 0); // the ids, deepest first
        b
    };
    assert!(torture::node_t::decode(&chain(lcm_codec::MAX_DEPTH)).is_ok());
    for levels in [lcm_codec::MAX_DEPTH + 1, 100_000] {
        assert!(
            matches!(
                torture::node_t::decode(&chain(levels)),
                Err(lcm_codec::DecodeError::TooDeep { .. })
            ),
            "{levels} levels"
        );
    }
}

#[test]
fn nested_arrays_cannot_claim_the_same_input_bytes_twice() {
    // Found by the libFuzzer target torture_all: each level of a node_t chain said it had 40
    // children, and each level's check saw the same remaining bytes, so every level allocated
    // 40 nodes before the first child was read: 52,910 bytes for 648 bytes of input, growing
    // with the input's square. A chain of single children cut short did the same at 40 bytes
    // per level. Now arrays owe their elements' minimum size to the input.
    for (children, levels) in [(40u8, 600usize), (1, 250)] {
        let mut bytes = torture::node_t::FINGERPRINT.to_be_bytes().to_vec();
        bytes.resize(bytes.len() + levels, children);
        let before = allocated();
        let result = torture::node_t::decode(&bytes);
        let used = allocated() - before;
        assert!(result.is_err(), "{children} children per level");
        assert!(
            used <= allowance(bytes.len()),
            "{children} children per level: {used} bytes allocated for {} input bytes",
            bytes.len()
        );
    }
}
