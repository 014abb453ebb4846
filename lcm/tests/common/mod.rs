//! Message types and helpers shared by the integration tests.
#![allow(dead_code)]

use std::time::{Duration, Instant};

use lcm_codec::{
    hash_string, hash_update, rotate_hash, DecodeError, EncodeError, Message, Reader, Writer,
};

/// `struct pose_t { int64_t t; double pos[3]; }` in package `locoman_test`, written by hand.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Pose {
    pub t: i64,
    pub pos: [f64; 3],
}

/// The base hash of `pose_t` per the LCM rules (what lcm-gen prints as the C hash constant).
pub const POSE_BASE_HASH: i64 = {
    let mut v: i64 = 0x12345678;
    // member `t`: name, primitive type, no dimensions
    v = hash_string(v, "t");
    v = hash_string(v, "int64_t");
    v = hash_update(v, 0);
    // member `pos`: name, primitive type, one constant dimension of size "3"
    v = hash_string(v, "pos");
    v = hash_string(v, "double");
    v = hash_update(v, 1);
    v = hash_update(v, 0);
    v = hash_string(v, "3");
    v
};

impl Message for Pose {
    const FINGERPRINT: u64 = rotate_hash(POSE_BASE_HASH as u64);
    const TYPE_NAME: &'static str = "locoman_test.pose_t";

    fn body_size(&self) -> usize {
        8 + 3 * 8
    }

    fn encode_body(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.write_i64(self.t)?;
        w.write_f64_slice(&self.pos)
    }

    fn decode_body_into(&mut self, r: &mut Reader<'_>) -> Result<(), DecodeError> {
        self.t = r.read_i64()?;
        r.read_f64_slice(&mut self.pos)
    }
}

/// `struct other_t { int32_t x; }`: another type, to publish on a `pose_t` channel.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Other {
    pub x: i32,
}

impl Message for Other {
    const FINGERPRINT: u64 = 0x6992dce02262640e_u64.rotate_left(1);
    const TYPE_NAME: &'static str = "locoman_test.other_t";

    fn body_size(&self) -> usize {
        4
    }

    fn encode_body(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.write_i32(self.x)
    }

    fn decode_body_into(&mut self, r: &mut Reader<'_>) -> Result<(), DecodeError> {
        self.x = r.read_i32()?;
        Ok(())
    }
}

pub fn pose(t: i64) -> Pose {
    Pose {
        t,
        pos: [t as f64, 0.5, -1.25],
    }
}

/// Calls `handle_timeout` until `done()` or `limit` passes; returns whether `done()` held.
pub fn handle_until(lcm: &lcm::Lcm, limit: Duration, mut done: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + limit;
    while !done() {
        if Instant::now() >= end {
            return false;
        }
        lcm.handle_timeout(Duration::from_millis(20))
            .expect("handle_timeout");
    }
    true
}

/// Env var set in a child started by [`in_child`].
pub const CHILD_MARKER: &str = "LCM_TEST_CHILD";

/// Runs `test_name` of this test binary in a child process with `env` set (`None` removes the
/// variable) and asserts it passed; returns `true` in that child (where the test body runs).
/// For tests that need their own environment without `set_var` in a multi-threaded process.
pub fn in_child(test_name: &str, env: &[(&str, Option<&str>)]) -> bool {
    if std::env::var(CHILD_MARKER).is_ok_and(|v| v == test_name) {
        return true;
    }
    let mut cmd = std::process::Command::new(std::env::current_exe().unwrap());
    cmd.args([test_name, "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_MARKER, test_name);
    for (k, v) in env {
        match v {
            Some(v) => cmd.env(k, v),
            None => cmd.env_remove(k),
        };
    }
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "child `{test_name}` failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    false
}
