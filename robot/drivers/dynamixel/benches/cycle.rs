//! One arm cycle (sync write of 8 goals + sync read of 8 × present current/velocity/position)
//! against the emulator on a pty. Prints median and p99, and the wire-time limit at 1 Mbps
//! from the actual packet sizes; writes target/bench/dynamixel.json.
//!
//! `cargo bench -p locoman-dynamixel --bench cycle` (under `cargo test --benches`: a short run).

use std::time::{Duration, Instant};

use locoman_dynamixel::arm::read_block;
use locoman_dynamixel::{
    packet, table, ArmBus, ArmConfig, Emulator, EmulatorConfig, SerialConfig, SerialTransport,
};

fn main() {
    let quick = std::env::args().all(|a| a != "--bench");
    let iters = if quick { 50 } else { 5000 };
    let ids = [1u8, 2, 3, 4, 5, 6, 7, 8];
    let emu = Emulator::spawn_pty(&ids, EmulatorConfig::default()).expect("pty");
    let port = SerialTransport::open(&SerialConfig::new(emu.slave_path().expect("path")))
        .expect("open pty");
    let config = ArmConfig {
        reply_timeout_us: 50_000,
        ..ArmConfig::default()
    };
    let (addr, len) = read_block(config.read_current);
    let mut arm = ArmBus::start(port, config).expect("start");

    // Wire bytes per cycle, from the packets themselves.
    let mut buf = [0u8; 256];
    let mut w = packet::begin_sync_write(&mut buf, table::GOAL_POSITION, 4);
    for id in ids {
        w.byte(id).u32(2048);
    }
    let tx_write = w.finish().expect("fits");
    let tx_read = packet::encode_sync_read(&mut buf, addr, len, &ids).expect("fits");
    let rx_one =
        packet::encode_status(&mut buf, 1, 0, &[0u8; 10][..usize::from(len)]).expect("fits");
    let wire_bytes = tx_write + tx_read + ids.len() * rx_one;
    let wire_us = wire_bytes as f64 * 10.0 / 1e6 * 1e6;

    let q = arm.state().q;
    for _ in 0..20 {
        let _ = arm.cycle(&q);
    }
    let mut samples = Vec::with_capacity(iters);
    let mut faults = 0;
    for _ in 0..iters {
        let t = Instant::now();
        if arm.cycle(&q).is_err() {
            faults += 1;
        }
        samples.push(t.elapsed());
    }
    samples.sort();
    let pct = |p: f64| samples[((samples.len() - 1) as f64 * p) as usize];
    let (median, p99) = (pct(0.5), pct(0.99));
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    println!(
        "dynamixel cycle over pty: median {:.1} µs, p99 {:.1} µs ({iters} cycles, {faults} faulted)",
        us(median),
        us(p99)
    );
    println!(
        "wire-time limit at 1 Mbps: {wire_bytes} bytes (sync write {tx_write} + sync read {tx_read} + 8 × {rx_one}) × 10 bit = {wire_us:.0} µs"
    );
    let json = format!(
        "{{\"bench\":\"dynamixel_cycle_pty\",\"iterations\":{iters},\"quick\":{quick},\"median_us\":{:.2},\"p99_us\":{:.2},\"faulted_cycles\":{faults},\"wire_bytes\":{wire_bytes},\"wire_limit_us_1mbps\":{wire_us:.1}}}\n",
        us(median),
        us(p99)
    );
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../target/bench");
    let dir = std::fs::canonicalize(dir.parent().unwrap_or(&dir))
        .map(|p| p.join("bench"))
        .unwrap_or(dir);
    // A smoke run (`cargo test --benches`) leaves the measured figures alone.
    if !quick && std::fs::create_dir_all(&dir).is_ok() {
        let _ = std::fs::write(dir.join("dynamixel.json"), json);
    }
    let _ = arm.stop();
    let _ = emu.stop();
}
