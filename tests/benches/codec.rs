//! Encode and decode speed of the generated Rust types against the official `lcm-gen -c` code
//! for the same `.lcm` files, compiled into this benchmark by tests/build.rs (with
//! tests/bench-c/codec_bench.c holding the C timing loops, so no FFI call is measured).
//!
//! `cargo bench -p locoman-tests --bench codec` prints a table and writes
//! `target/bench/codec.json` under the workspace root. Each measurement is repeated in batches
//! (default 200 batches of 2000 messages, `LOCOMAN_BENCH_BATCHES` / `LOCOMAN_BENCH_ITERS`
//! change that), the four variants interleaved batch by batch so that drift in machine load hits
//! them alike, and reported as the median and p99 of the per-batch ns/message.
//!
//! Before timing, the bench checks that both sides do the same work: the message filled in
//! Rust and the one filled in C (same deterministic values) encode to the same bytes, C
//! decodes and re-encodes the Rust bytes unchanged, and Rust decodes the C bytes to the value
//! it filled.
//!
//! Without `--bench` (as `cargo test --benches` runs it) only the checks and a few short
//! batches run, and no results file is written.

use std::hint::black_box;
use std::os::raw::c_int;
use std::time::Instant;

use locoman_test_support::stats::Summary;
use locoman_types::locoman::{joint_command_t, robot_state_t};
use locoman_types::Message;
use serde_json::{json, Value};

// tests/bench-c/codec_bench.c, linked through the locoman-tests library by its build script.
extern "C" {
    fn c_fill_robot_state(seed: u64);
    fn c_fill_joint_command(seed: u64);
    fn c_robot_state_encoded_size() -> c_int;
    fn c_joint_command_encoded_size() -> c_int;
    fn c_encode_robot_state(seq: i64, buf: *mut u8, buflen: c_int) -> c_int;
    fn c_encode_joint_command(seq: i64, buf: *mut u8, buflen: c_int) -> c_int;
    fn c_reencode_robot_state(input: *const u8, inlen: c_int, out: *mut u8, outlen: c_int)
        -> c_int;
    fn c_reencode_joint_command(
        input: *const u8,
        inlen: c_int,
        out: *mut u8,
        outlen: c_int,
    ) -> c_int;
    fn c_bench_encode_robot_state(iters: c_int, buf: *mut u8, buflen: c_int) -> f64;
    fn c_bench_encode_joint_command(iters: c_int, buf: *mut u8, buflen: c_int) -> f64;
    fn c_bench_decode_robot_state(iters: c_int, buf: *const u8, len: c_int) -> f64;
    fn c_bench_decode_joint_command(iters: c_int, buf: *const u8, len: c_int) -> f64;
}

/// The deterministic values both sides fill messages with: splitmix64, doubles that are
/// integers over 1024 (exact, so nothing can round differently), int64s in [-2^62, 2^62).
/// Must produce the same sequence as the C side (`f64_value`, `i64_value` in codec_bench.c).
struct Values(u64);

impl Values {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn f64(&mut self) -> f64 {
        ((self.next() % 2_000_001) as i64 - 1_000_000) as f64 / 1024.0
    }

    fn i64(&mut self) -> i64 {
        (self.next() >> 1) as i64 - (1 << 62)
    }

    fn fill(&mut self, v: &mut [f64]) {
        v.iter_mut().for_each(|x| *x = self.f64());
    }
}

/// A benchmarked type and its C counterpart.
trait Bench: Message + PartialEq + std::fmt::Debug {
    const SEED: u64;
    /// Fills with [`Values`] from [`Self::SEED`], in declaration order as the C side does.
    fn filled() -> Self;
    fn set_seq(&mut self, seq: i64);
    fn c_fill();
    fn c_encoded_size() -> usize;
    fn c_encode(seq: i64, buf: &mut [u8]) -> Result<usize, c_int>;
    fn c_reencode(input: &[u8], out: &mut [u8]) -> Result<usize, c_int>;
    /// ns/message over one batch, or negative on a C error.
    fn c_bench_encode(iters: usize, buf: &mut [u8]) -> f64;
    fn c_bench_decode(iters: usize, bytes: &[u8]) -> f64;
}

fn c_len(len: usize) -> c_int {
    c_int::try_from(len).expect("length fits in a C int")
}

fn c_result(n: c_int) -> Result<usize, c_int> {
    usize::try_from(n).map_err(|_| n)
}

impl Bench for robot_state_t {
    const SEED: u64 = 1;

    fn filled() -> Self {
        let mut v = Values(Self::SEED);
        let mut m = Self {
            utime: v.i64(),
            seq: v.i64(),
            ..Self::default()
        };
        v.fill(&mut m.q);
        v.fill(&mut m.qd);
        v.fill(&mut m.tau_est);
        v.fill(&mut m.tau_cmd);
        v.fill(&mut m.gripper_q);
        v.fill(&mut m.imu_quat);
        v.fill(&mut m.imu_gyro);
        v.fill(&mut m.imu_acc);
        v.fill(&mut m.foot_force);
        m.mode = (v.next() % 4) as i8;
        m.fault_flags = (v.next() & 0xff) as i32;
        m.last_command_seq = v.i64();
        m.commands_accepted = v.i64();
        m.commands_rejected.iter_mut().for_each(|x| *x = v.i64());
        m
    }

    fn set_seq(&mut self, seq: i64) {
        self.seq = seq;
    }

    fn c_fill() {
        // SAFETY: writes the C side's static message only.
        unsafe { c_fill_robot_state(Self::SEED) }
    }

    fn c_encoded_size() -> usize {
        // SAFETY: reads the C side's static message only.
        c_result(unsafe { c_robot_state_encoded_size() }).unwrap()
    }

    fn c_encode(seq: i64, buf: &mut [u8]) -> Result<usize, c_int> {
        // SAFETY: the C code writes at most buflen bytes into buf.
        c_result(unsafe { c_encode_robot_state(seq, buf.as_mut_ptr(), c_len(buf.len())) })
    }

    fn c_reencode(input: &[u8], out: &mut [u8]) -> Result<usize, c_int> {
        // SAFETY: the C code reads at most inlen bytes and writes at most outlen bytes.
        c_result(unsafe {
            c_reencode_robot_state(
                input.as_ptr(),
                c_len(input.len()),
                out.as_mut_ptr(),
                c_len(out.len()),
            )
        })
    }

    fn c_bench_encode(iters: usize, buf: &mut [u8]) -> f64 {
        // SAFETY: as c_encode.
        unsafe { c_bench_encode_robot_state(c_len(iters), buf.as_mut_ptr(), c_len(buf.len())) }
    }

    fn c_bench_decode(iters: usize, bytes: &[u8]) -> f64 {
        // SAFETY: the C code reads at most len bytes of bytes.
        unsafe { c_bench_decode_robot_state(c_len(iters), bytes.as_ptr(), c_len(bytes.len())) }
    }
}

impl Bench for joint_command_t {
    const SEED: u64 = 2;

    fn filled() -> Self {
        let mut v = Values(Self::SEED);
        let mut m = Self {
            utime: v.i64(),
            seq: v.i64(),
            state_seq: v.i64(),
            ..Self::default()
        };
        v.fill(&mut m.q_des);
        v.fill(&mut m.qd_des);
        v.fill(&mut m.tau_ff);
        v.fill(&mut m.kp);
        v.fill(&mut m.kd);
        v.fill(&mut m.gripper_q_des);
        m.enable = v.next() & 1 == 1;
        m
    }

    fn set_seq(&mut self, seq: i64) {
        self.seq = seq;
    }

    fn c_fill() {
        // SAFETY: writes the C side's static message only.
        unsafe { c_fill_joint_command(Self::SEED) }
    }

    fn c_encoded_size() -> usize {
        // SAFETY: reads the C side's static message only.
        c_result(unsafe { c_joint_command_encoded_size() }).unwrap()
    }

    fn c_encode(seq: i64, buf: &mut [u8]) -> Result<usize, c_int> {
        // SAFETY: the C code writes at most buflen bytes into buf.
        c_result(unsafe { c_encode_joint_command(seq, buf.as_mut_ptr(), c_len(buf.len())) })
    }

    fn c_reencode(input: &[u8], out: &mut [u8]) -> Result<usize, c_int> {
        // SAFETY: the C code reads at most inlen bytes and writes at most outlen bytes.
        c_result(unsafe {
            c_reencode_joint_command(
                input.as_ptr(),
                c_len(input.len()),
                out.as_mut_ptr(),
                c_len(out.len()),
            )
        })
    }

    fn c_bench_encode(iters: usize, buf: &mut [u8]) -> f64 {
        // SAFETY: as c_encode.
        unsafe { c_bench_encode_joint_command(c_len(iters), buf.as_mut_ptr(), c_len(buf.len())) }
    }

    fn c_bench_decode(iters: usize, bytes: &[u8]) -> f64 {
        // SAFETY: the C code reads at most len bytes of bytes.
        unsafe { c_bench_decode_joint_command(c_len(iters), bytes.as_ptr(), c_len(bytes.len())) }
    }
}

/// Checks that Rust and C do the same work on the same values; returns the encoded message.
fn check_equal_work<M: Bench>() -> Vec<u8> {
    let name = M::TYPE_NAME;
    const SEQ: i64 = 12345;
    let mut msg = M::filled();
    msg.set_seq(SEQ);
    let rust_bytes = msg.encode_to_vec().unwrap();
    assert_eq!(rust_bytes.len(), msg.encoded_size(), "{name}: Rust size");

    M::c_fill();
    assert_eq!(
        M::c_encoded_size(),
        rust_bytes.len(),
        "{name}: C encoded size"
    );
    let mut c_bytes = vec![0u8; rust_bytes.len() + 64];
    let n =
        M::c_encode(SEQ, &mut c_bytes).unwrap_or_else(|e| panic!("{name}: C encode failed ({e})"));
    c_bytes.truncate(n);
    assert_eq!(
        c_bytes, rust_bytes,
        "{name}: the C-filled message encodes differently from the Rust-filled one"
    );

    let mut re = vec![0u8; rust_bytes.len() + 64];
    let n = M::c_reencode(&rust_bytes, &mut re)
        .unwrap_or_else(|e| panic!("{name}: C decode + encode of the Rust bytes failed ({e})"));
    re.truncate(n);
    assert_eq!(
        re, rust_bytes,
        "{name}: C re-encoding of the Rust bytes differs"
    );

    assert_eq!(
        M::decode(&c_bytes).unwrap(),
        msg,
        "{name}: Rust decoding of the C bytes differs from the filled value"
    );
    rust_bytes
}

fn rust_encode<M: Bench>(msg: &mut M, buf: &mut [u8], iters: usize) -> f64 {
    let t0 = Instant::now();
    for i in 0..iters {
        msg.set_seq(i as i64);
        let n = black_box(&*msg).encode(black_box(&mut *buf)).unwrap();
        black_box(n);
    }
    t0.elapsed().as_nanos() as f64 / iters as f64
}

fn rust_decode_into<M: Bench>(out: &mut M, bytes: &[u8], iters: usize) -> f64 {
    let t0 = Instant::now();
    for _ in 0..iters {
        black_box(&mut *out).decode_into(black_box(bytes)).unwrap();
    }
    t0.elapsed().as_nanos() as f64 / iters as f64
}

fn rust_decode_value<M: Bench>(bytes: &[u8], iters: usize) -> f64 {
    let t0 = Instant::now();
    for _ in 0..iters {
        black_box(M::decode(black_box(bytes)).unwrap());
    }
    t0.elapsed().as_nanos() as f64 / iters as f64
}

/// Per-batch ns/message of every variant of one type.
#[derive(Default)]
struct Samples {
    rust_encode: Vec<f64>,
    c_encode: Vec<f64>,
    rust_decode: Vec<f64>,
    c_decode: Vec<f64>,
    rust_decode_value: Vec<f64>,
}

/// Runs `batches` interleaved batches of every variant.
fn measure<M: Bench>(bytes: &[u8], batches: usize, iters: usize, samples: &mut Samples) {
    let name = M::TYPE_NAME;
    let mut msg = M::filled();
    let mut decoded = M::default();
    let mut rust_buf = vec![0u8; bytes.len()];
    let mut c_buf = vec![0u8; bytes.len()];
    M::c_fill();
    for _ in 0..batches {
        samples
            .rust_encode
            .push(rust_encode(&mut msg, &mut rust_buf, iters));
        let c = M::c_bench_encode(iters, &mut c_buf);
        assert!(c >= 0.0, "{name}: C encode failed");
        samples.c_encode.push(c);
        samples
            .rust_decode
            .push(rust_decode_into(&mut decoded, bytes, iters));
        let c = M::c_bench_decode(iters, bytes);
        assert!(c >= 0.0, "{name}: C decode failed");
        samples.c_decode.push(c);
        samples
            .rust_decode_value
            .push(rust_decode_value::<M>(bytes, iters));
    }
    // Both loops ended with seq = iters - 1.
    assert_eq!(rust_buf, c_buf, "{name}: last encodings differ");
}

fn stats(samples: &[f64]) -> Summary {
    Summary::of(samples).expect("at least one batch")
}

fn stats_json(s: Summary) -> Value {
    json!(s)
}

fn env_usize(name: &str, default: usize) -> usize {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|e| panic!("{name}={v:?}: not a count: {e}")),
        Err(_) => default,
    }
}

/// The goal: Rust no slower than this factor times C.
const MAX_RATIO: f64 = 1.2;

fn main() {
    let bench_mode = std::env::args().any(|a| a == "--bench");
    let (batches, iters) = if bench_mode {
        (
            env_usize("LOCOMAN_BENCH_BATCHES", 200),
            env_usize("LOCOMAN_BENCH_ITERS", 2000),
        )
    } else {
        (3, 100)
    };
    assert!(
        batches > 0 && iters > 0,
        "batches and iterations must be > 0"
    );

    let state_bytes = check_equal_work::<robot_state_t>();
    let cmd_bytes = check_equal_work::<joint_command_t>();
    println!(
        "codec: Rust and C encode the same values to the same bytes \
         (robot_state_t {} B, joint_command_t {} B)",
        state_bytes.len(),
        cmd_bytes.len()
    );

    // Warm-up: caches, branch predictors, CPU frequency.
    let mut scratch = Samples::default();
    measure::<robot_state_t>(&state_bytes, batches.div_ceil(10), iters, &mut scratch);
    measure::<joint_command_t>(&cmd_bytes, batches.div_ceil(10), iters, &mut scratch);

    let mut state = Samples::default();
    let mut cmd = Samples::default();
    // Alternate the two types too, one batch of each at a time.
    for _ in 0..batches {
        measure::<robot_state_t>(&state_bytes, 1, iters, &mut state);
        measure::<joint_command_t>(&cmd_bytes, 1, iters, &mut cmd);
    }

    println!(
        "\nns per message: median and p99 of {batches} batches x {iters} messages \
         (rust/C: ratio of the medians, of the p99s)"
    );
    println!(
        "{:<24} {:<7} {:>5}  {:>9} {:>9}  {:>9} {:>9}  {:>7} {:>7}",
        "type", "op", "bytes", "rust med", "rust p99", "C med", "C p99", "med r/C", "p99 r/C"
    );
    let mut results = Vec::new();
    let mut slower = Vec::new();
    for (name, size, s) in [
        (robot_state_t::TYPE_NAME, state_bytes.len(), &state),
        (joint_command_t::TYPE_NAME, cmd_bytes.len(), &cmd),
    ] {
        let by_value = stats(&s.rust_decode_value);
        for (op, rust, c) in [
            ("encode", &s.rust_encode, &s.c_encode),
            ("decode", &s.rust_decode, &s.c_decode),
        ] {
            let (r, c) = (stats(rust), stats(c));
            let ratio = r.median / c.median;
            let ratio_p99 = r.p99 / c.p99;
            println!(
                "{:<24} {:<7} {:>5}  {:>9.1} {:>9.1}  {:>9.1} {:>9.1}  {:>7.2} {:>7.2}",
                name.trim_start_matches("locoman."),
                op,
                size,
                r.median,
                r.p99,
                c.median,
                c.p99,
                ratio,
                ratio_p99
            );
            if ratio > MAX_RATIO {
                slower.push(format!("{name} {op}: rust/C = {ratio:.2}"));
            }
            let mut row = json!({
                "type": name,
                "op": op,
                "encoded_size": size,
                "rust": stats_json(r),
                "c": stats_json(c),
                "ratio_median": ratio,
                "ratio_p99": ratio_p99,
            });
            if op == "decode" {
                row["rust_decode_by_value"] = stats_json(by_value);
            }
            results.push(row);
        }
        println!(
            "{:<24} {:<7} {:>5}  {:>9.1} {:>9.1}  (Rust `decode()` returning the value, for reference)",
            "",
            "decode()",
            "",
            by_value.median,
            by_value.p99
        );
    }
    if slower.is_empty() {
        println!("\nRust is within {MAX_RATIO}x of C (median) everywhere.");
    } else {
        println!(
            "\nRust is slower than {MAX_RATIO}x C (median): {}",
            slower.join("; ")
        );
    }

    if !bench_mode {
        println!("(smoke run without --bench: numbers not meaningful, no results file written)");
        return;
    }
    let report = json!({
        "bench": "codec",
        "unit": "ns/message",
        "batches": batches,
        "messages_per_batch": iters,
        "statistics": "median, p99 (nearest rank), mean, min and max of the per-batch mean ns/message",
        "rust": "locoman-types (lcm-gen-rs + lcm-codec), cargo bench profile",
        "c": env!("LOCOMAN_BENCH_C_COMPILER"),
        "max_ratio_goal": MAX_RATIO,
        "results": results,
    });
    let dir = locoman_tests::repo_root().join("target/bench");
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let path = dir.join("codec.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report).unwrap() + "\n")
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    println!("wrote {}", path.display());
}
