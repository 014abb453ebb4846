//! An in-memory [`CanBus`] on virtual time, with emulated motors attached.
//!
//! Sending a frame advances virtual time by one frame time (default 130 µs, an 8-byte
//! standard frame with bit stuffing at 1 Mbit/s) and hands the frame to every attached
//! [`EmulatedMotor`]; a reply becomes receivable `reply_latency` later (default 50 µs).
//! `recv` jumps virtual time forward to the next receivable frame, or by the whole timeout
//! when none comes. Nothing allocates after construction: the receive queue has a fixed
//! capacity and frames beyond it are dropped and counted.

use std::collections::VecDeque;
use std::time::Duration;

use crate::bus::{BusError, CanBus, CanFrame};
use crate::emulator::EmulatedMotor;

/// See the module docs.
#[derive(Debug)]
pub struct MemoryBus {
    now: Duration,
    frame_time: Duration,
    reply_latency: Duration,
    motors: Vec<EmulatedMotor>,
    queue: VecDeque<(Duration, CanFrame)>,
    capacity: usize,
    sent: u64,
    dropped: u64,
    last_sent: Option<CanFrame>,
}

impl MemoryBus {
    /// Queue capacity: enough for several cycles of replies from a full robot.
    pub const DEFAULT_CAPACITY: usize = 256;

    pub fn new(motors: Vec<EmulatedMotor>) -> MemoryBus {
        MemoryBus {
            now: Duration::ZERO,
            frame_time: Duration::from_micros(130),
            reply_latency: Duration::from_micros(50),
            motors,
            queue: VecDeque::with_capacity(Self::DEFAULT_CAPACITY),
            capacity: Self::DEFAULT_CAPACITY,
            sent: 0,
            dropped: 0,
            last_sent: None,
        }
    }

    pub fn with_reply_latency(mut self, latency: Duration) -> Self {
        self.reply_latency = latency;
        self
    }

    pub fn with_frame_time(mut self, frame_time: Duration) -> Self {
        self.frame_time = frame_time;
        self
    }

    pub fn motors(&self) -> &[EmulatedMotor] {
        &self.motors
    }

    /// The emulated motor with CAN id `id`, to inspect or inject faults.
    pub fn motor_mut(&mut self, id: u8) -> Option<&mut EmulatedMotor> {
        self.motors.iter_mut().find(|m| m.id() == id)
    }

    pub fn motor(&self, id: u8) -> Option<&EmulatedMotor> {
        self.motors.iter().find(|m| m.id() == id)
    }

    /// Lets virtual time pass (the rest of a control period), advancing every motor's model.
    pub fn advance(&mut self, dt: Duration) {
        self.now += dt;
        let now = self.now;
        for m in &mut self.motors {
            m.advance(now);
        }
    }

    /// Puts a frame on the bus as if another node sent it, receivable after `delay`.
    pub fn inject(&mut self, frame: CanFrame, delay: Duration) {
        self.enqueue(self.now + delay, frame);
    }

    /// Frames sent so far.
    pub fn frames_sent(&self) -> u64 {
        self.sent
    }

    /// Frames dropped because the receive queue was full.
    pub fn frames_dropped(&self) -> u64 {
        self.dropped
    }

    pub fn last_sent(&self) -> Option<CanFrame> {
        self.last_sent
    }

    fn enqueue(&mut self, at: Duration, frame: CanFrame) {
        if self.queue.len() >= self.capacity {
            self.dropped += 1;
            return;
        }
        // Keep the queue ordered by delivery time (stable for equal times).
        let pos = self
            .queue
            .iter()
            .position(|(t, _)| *t > at)
            .unwrap_or(self.queue.len());
        self.queue.insert(pos, (at, frame));
    }
}

impl CanBus for MemoryBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        self.now += self.frame_time;
        self.sent += 1;
        self.last_sent = Some(*frame);
        let now = self.now;
        let at = now + self.reply_latency;
        for i in 0..self.motors.len() {
            if let Some(reply) = self.motors[i].handle(frame, now) {
                self.enqueue(at, reply);
            }
        }
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BusError> {
        let limit = self.now + timeout;
        match self.queue.front() {
            Some(&(at, _)) if at <= limit => {
                self.now = self.now.max(at);
                Ok(self.queue.pop_front().map(|(_, f)| f))
            }
            _ => {
                self.now = limit;
                Ok(None)
            }
        }
    }

    fn now(&self) -> Duration {
        self.now
    }
}
