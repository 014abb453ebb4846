//! Phased transitions as data: a mode that moves through timed phases (the stand-up's rise
//! and settle; later stance → shift torso → lift foot → unfold arm) holds a [`Phases`] and asks
//! it where it is, instead of the controller keeping a timer and a branch per phase.
//!
//! One clock runs through all phases, so the part of a tick that overshoots a phase's end is
//! already time spent in the next one; the status's `transition_progress` is the elapsed time
//! over the total.
//!
//! ```
//! use locoman_controller::modes::{Phase, Phases};
//!
//! #[derive(Debug, Clone, Copy, PartialEq)]
//! enum Lift { ShiftTorso, LiftFoot }
//!
//! let mut p = Phases::new([Phase::new(Lift::ShiftTorso, 1.0), Phase::new(Lift::LiftFoot, 0.5)]);
//! p.advance(0.75);
//! p.advance(0.375); // 0.125 s past the shift's end: in the lift already
//! assert_eq!(p.current(), Some((Lift::LiftFoot, 0.25)));
//! assert_eq!(p.progress(), 0.75);
//! p.advance(1.0);
//! assert!(p.finished());
//! assert_eq!(p.current(), None);
//! ```

/// One named phase and how long it lasts, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase<P> {
    pub id: P,
    pub duration: f64,
}

impl<P> Phase<P> {
    pub const fn new(id: P, duration: f64) -> Phase<P> {
        Phase { id, duration }
    }
}

/// A fixed sequence of `N` phases and the time spent in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phases<P, const N: usize> {
    phases: [Phase<P>; N],
    elapsed: f64,
}

impl<P: Copy + PartialEq, const N: usize> Phases<P, N> {
    /// At the start of the first phase.
    pub const fn new(phases: [Phase<P>; N]) -> Phases<P, N> {
        Phases {
            phases,
            elapsed: 0.0,
        }
    }

    /// Spends `dt` s.
    pub fn advance(&mut self, dt: f64) {
        self.elapsed += dt;
    }

    /// Back to the start of the first phase.
    pub fn restart(&mut self) {
        self.elapsed = 0.0;
    }

    /// Time since the start of the first phase, s.
    pub fn elapsed(&self) -> f64 {
        self.elapsed
    }

    /// Sum of the durations, s.
    pub fn total(&self) -> f64 {
        self.phases.iter().fold(0.0, |sum, p| sum + p.duration)
    }

    /// Whether the last phase has ended.
    pub fn finished(&self) -> bool {
        self.elapsed >= self.total()
    }

    /// Elapsed over total time, 0..1.
    pub fn progress(&self) -> f64 {
        (self.elapsed / self.total()).min(1.0)
    }

    /// The phase in progress and how far through it, 0..1; `None` once finished.
    pub fn current(&self) -> Option<(P, f64)> {
        let mut start = 0.0;
        for p in &self.phases {
            let end = start + p.duration;
            if self.elapsed < end {
                return Some((p.id, (self.elapsed - start) / p.duration));
            }
            start = end;
        }
        None
    }

    /// How far through phase `id`, 0 before it began and 1 after it ended.
    pub fn progress_of(&self, id: P) -> f64 {
        let mut start = 0.0;
        for p in &self.phases {
            if p.id == id {
                return if p.duration > 0.0 {
                    ((self.elapsed - start) / p.duration).clamp(0.0, 1.0)
                } else if self.elapsed >= start {
                    1.0
                } else {
                    0.0
                };
            }
            start += p.duration;
        }
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum P {
        A,
        B,
        C,
    }

    #[test]
    fn the_overshoot_of_a_tick_is_time_in_the_next_phase() {
        let mut p = Phases::new([Phase::new(P::A, 1.0), Phase::new(P::B, 2.0)]);
        assert_eq!(p.current(), Some((P::A, 0.0)));
        p.advance(1.5);
        assert_eq!(p.current(), Some((P::B, 0.25)));
        assert_eq!(p.progress_of(P::A), 1.0);
        assert_eq!(p.progress_of(P::B), 0.25);
        assert_eq!(p.progress(), 0.5);
        assert!(!p.finished());
        p.advance(1.5);
        assert!(p.finished());
        assert_eq!((p.current(), p.progress()), (None, 1.0));
        p.restart();
        assert_eq!((p.current(), p.elapsed()), (Some((P::A, 0.0)), 0.0));
    }

    #[test]
    fn a_phase_of_zero_length_is_passed_at_once() {
        let mut p = Phases::new([
            Phase::new(P::A, 0.5),
            Phase::new(P::B, 0.0),
            Phase::new(P::C, 0.5),
        ]);
        assert_eq!(p.progress_of(P::B), 0.0);
        p.advance(0.5);
        assert_eq!(p.current(), Some((P::C, 0.0)));
        assert_eq!(p.progress_of(P::B), 1.0);
    }
}
