//! Once warmed up, publishing and typed receiving allocate nothing on the Rust side.

mod common;

use std::time::Duration;

use common::{pose, Pose};
use lcm_codec::{DecodeError, EncodeError, Message, Reader, Writer};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

use alloc_count::allocations;

/// A message with a variable-length array, so buffers have to grow once.
#[derive(Debug, Default, Clone, PartialEq)]
struct Samples {
    values: Vec<f64>,
}

impl Message for Samples {
    const FINGERPRINT: u64 = 0x5a5a_1234_dead_beef;
    const TYPE_NAME: &'static str = "locoman_test.samples_t";
    fn body_size(&self) -> usize {
        4 + 8 * self.values.len()
    }
    fn encode_body(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.write_i32(self.values.len() as i32)?;
        w.write_f64_slice(&self.values)
    }
    fn decode_body_into(&mut self, r: &mut Reader<'_>) -> Result<(), DecodeError> {
        let n = r.read_i32()?;
        let n = r.check_length("values", n.into(), 8)?;
        lcm_codec::resize_default(&mut self.values, n);
        r.read_f64_slice(&mut self.values)
    }
}

#[test]
fn warmed_up_publish_and_typed_receive_do_not_allocate() {
    let lcm = lcm::Lcm::new(Some("memq://")).unwrap();
    let mut sum = 0.0f64;
    let sum_ptr = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let s = sum_ptr.clone();
    lcm.subscribe::<Samples, _>("SAMPLES", move |m, _| {
        s.store(
            m.values.iter().sum::<f64>().to_bits(),
            std::sync::atomic::Ordering::Relaxed,
        );
    })
    .unwrap();
    lcm.subscribe::<Pose, _>("POSE", |_, _| {}).unwrap();
    let msg = Samples {
        values: (0..256).map(f64::from).collect(),
    };
    // Warm-up: buffers grow to the largest message.
    for _ in 0..3 {
        lcm.publish_message("SAMPLES", &msg).unwrap();
        lcm.publish_message("POSE", &pose(1)).unwrap();
        while lcm.handle_timeout(Duration::ZERO).unwrap() {}
    }
    let before = allocations();
    for i in 0..100 {
        lcm.publish_message("SAMPLES", &msg).unwrap();
        lcm.publish_message("POSE", &pose(i)).unwrap();
        lcm.publish("RAW", b"bytes").unwrap();
        while lcm.handle_timeout(Duration::ZERO).unwrap() {}
        sum += f64::from_bits(sum_ptr.load(std::sync::atomic::Ordering::Relaxed));
    }
    let after = allocations();
    assert_eq!(after - before, 0, "Rust allocations in the warmed-up loop");
    assert_eq!(sum, 100.0 * (0..256).sum::<i32>() as f64);
}
