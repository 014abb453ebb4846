//! Which legs are in stance or in swing, and how far through ([`GaitScheduler`]).

use super::config::GaitConfig;

/// What a leg is doing and how far through it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LegPhase {
    /// Foot on the ground. `progress` ∈ [0, 1] is `1 − (time to lift-off) / stance duration`:
    /// from 0 at touch-down to 1 at lift-off. It is 0 while no lift-off is coming (not
    /// stepping, stopping) and while a leg waits for its first lift-off more than a stance
    /// away.
    Stance { progress: f64 },
    /// Foot in the air, `progress` ∈ [0, 1] from lift-off to touch-down.
    Swing { progress: f64 },
}

impl LegPhase {
    /// True in stance.
    pub fn is_stance(self) -> bool {
        matches!(self, LegPhase::Stance { .. })
    }

    /// Progress through the current stance or swing, 0..1.
    pub fn progress(self) -> f64 {
        match self {
            LegPhase::Stance { progress } | LegPhase::Swing { progress } => progress,
        }
    }
}

/// A change of a leg's phase during the last [`GaitScheduler::step`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// The leg went from stance to swing: latch its foot position as the swing's start.
    LiftOff,
    /// The leg went from swing to stance.
    TouchDown,
}

/// The most substeps one [`GaitScheduler::step`] takes (a bound for misconfigured gaits; a
/// validated one needs at most 20).
const MAX_SUBSTEPS: f64 = 64.0;

/// The gait clock and each leg's state; plain data, nothing allocated.
///
/// # Timing
///
/// One gait clock `c` runs through cycles of [`GaitConfig::period`] while stepping. Leg i's
/// own phase is `s_i = (c − phase_offsets[i]) mod 1`: stance for `s_i ∈ [0, b]` and swing for
/// `s_i ∈ (b, 1)`, with `b = 1 − swing_fraction` the lift-off point; touch-down is where
/// `s_i` wraps to 0. [`GaitScheduler::start`] sets the clock to 0, so with the default trot
/// FR and RL begin their stance and FL and RR lift off first, 0.05 cycles (25 ms) later.
///
/// The schedule is a plan; what a leg does follows it with two exceptions, both keeping feet
/// on the ground rather than cutting or inventing a swing:
///
/// - a leg lifts off only when its phase crosses `b` while stepping, so a leg whose phase is
///   already inside its swing when stepping starts waits for its next lift-off;
/// - after [`GaitScheduler::request_stop`] every leg steps once more and no further: a swing in
///   progress runs to its touch-down, a leg in stance lifts off at its next lift-off point, and
///   when every leg has touched down since the request the scheduler stops with every leg in
///   stance. That last step is each foot's placement for the stance that follows (the caller
///   chooses where it lands). A stop before any leg has lifted off takes effect at once.
///
/// Time steps longer than half the shorter of stance and swing are split internally, and one
/// longer than a period counts as one period; [`GaitScheduler::events`] keeps the last event of
/// each leg in a step.
///
/// ```
/// use locoman_controller::gait::{Event, GaitConfig, GaitScheduler, LegPhase};
///
/// let mut gait = GaitScheduler::new(&GaitConfig::default());
/// assert_eq!(gait.stance(), [true; 4]);
/// gait.start();
/// for _ in 0..20 {
///     gait.step(0.0025); // 50 ms into the trot: FL and RR lifted off at 25 ms
/// }
/// assert_eq!(gait.stance(), [true, false, false, true]);
/// assert!(matches!(gait.phase(1), LegPhase::Swing { progress } if progress > 0.1));
/// assert!((gait.swing_time_left(1) - 0.2).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitScheduler {
    period: f64,
    /// The period from the next cycle boundary on ([`Self::set_period`]).
    next_period: f64,
    swing_fraction: f64,
    /// Lift-off point of each leg's phase, 1 − swing_fraction.
    lift_off: f64,
    offsets: [f64; 4],
    contact_ramp: f64,
    /// The gait clock, cycles in [0, 1); runs only while stepping.
    clock: f64,
    stepping: bool,
    stopping: bool,
    /// Each leg has touched down since the stop request.
    placed: [bool; 4],
    /// A leg has lifted off since [`Self::start`].
    lifted: bool,
    swinging: [bool; 4],
    /// Time since each leg's last touch-down, s; infinite if its stance did not begin with one.
    since_touch_down: [f64; 4],
    events: [Option<Event>; 4],
}

impl GaitScheduler {
    /// A stopped scheduler, every leg in stance. `cfg` should have passed
    /// [`GaitConfig::validate`].
    pub fn new(cfg: &GaitConfig) -> Self {
        GaitScheduler {
            period: cfg.period,
            next_period: cfg.period,
            swing_fraction: cfg.swing_fraction,
            lift_off: 1.0 - cfg.swing_fraction,
            offsets: cfg.phase_offsets.map(wrap),
            contact_ramp: cfg.contact_ramp,
            clock: 0.0,
            stepping: false,
            stopping: false,
            placed: [false; 4],
            lifted: false,
            swinging: [false; 4],
            since_touch_down: [f64::INFINITY; 4],
            events: [None; 4],
        }
    }

    /// Begins stepping with the gait clock at 0 (see [`GaitScheduler`]'s timing). While a stop is
    /// pending it cancels the stop instead and the cycle goes on; while stepping it does
    /// nothing.
    pub fn start(&mut self) {
        if !self.stepping {
            self.clock = 0.0;
            self.stepping = true;
            self.lifted = false;
        }
        self.stopping = false;
    }

    /// Every leg steps once more (a swing in progress is that step), then the scheduler stops
    /// with every leg in stance; at once if no leg has lifted off since [`Self::start`]. A
    /// second request changes nothing.
    pub fn request_stop(&mut self) {
        if self.stepping && !self.stopping {
            self.stopping = true;
            self.placed = [!self.lifted; 4];
            self.stop_if_settled();
        }
    }

    /// Whether a stop is pending: the legs are taking their last steps.
    pub fn is_stopping(&self) -> bool {
        self.stopping
    }

    /// True from [`Self::start`] until stopped (every leg in stance after a stop request).
    pub fn is_stepping(&self) -> bool {
        self.stepping
    }

    /// Changes the cycle's duration to `period` s (validated as `gait.period`) from the next
    /// cycle boundary (the gait clock wrapping to 0) on, at once while not stepping. A trot's
    /// diagonal pair touches down at the boundary and the other is in mid-stance, so no swing
    /// changes its timing half-way; the clock counts cycles, so every leg's phase goes on
    /// from where it was.
    pub fn set_period(&mut self, period: f64) {
        self.next_period = period;
        if !self.stepping {
            self.period = period;
        }
    }

    /// Advances by `dt` s. A `dt` that is not positive and finite changes nothing (and
    /// reports no events).
    pub fn step(&mut self, dt: f64) {
        self.events = [None; 4];
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        let dt = dt.min(self.period);
        if !self.stepping {
            for t in &mut self.since_touch_down {
                *t += dt;
            }
            return;
        }
        let cycles = dt / self.period;
        if !(cycles > 0.0 && cycles.is_finite()) {
            return;
        }
        let largest = 0.5 * self.swing_fraction.min(1.0 - self.swing_fraction);
        let n = (cycles / largest).ceil().clamp(1.0, MAX_SUBSTEPS);
        for _ in 0..n as usize {
            self.substep(cycles / n, dt / n);
        }
    }

    /// One substep of `cycles` (< half the shorter of stance and swing) lasting `dt` s.
    fn substep(&mut self, cycles: f64, dt: f64) {
        let old_clock = self.clock;
        self.clock = wrap(self.clock + cycles);
        if self.clock < old_clock {
            self.period = self.next_period;
        }
        let b = self.lift_off;
        for leg in 0..4 {
            self.since_touch_down[leg] += dt;
            let s = wrap(self.clock - self.offsets[leg]);
            if self.swinging[leg] {
                // A swing ends only where the phase wraps past 1 (to just above 0).
                if s <= b {
                    self.swinging[leg] = false;
                    self.since_touch_down[leg] = s * self.period;
                    self.events[leg] = Some(Event::TouchDown);
                    self.placed[leg] = true;
                }
            } else if self.stepping && !(self.stopping && self.placed[leg]) {
                let s_old = wrap(old_clock - self.offsets[leg]);
                if s_old <= b && s > b {
                    self.swinging[leg] = true;
                    self.lifted = true;
                    self.events[leg] = Some(Event::LiftOff);
                }
            }
        }
        if self.stopping {
            self.stop_if_settled();
        }
    }

    fn stop_if_settled(&mut self) {
        if !self.swinging.contains(&true) && !self.placed.contains(&false) {
            self.stepping = false;
            self.stopping = false;
        }
    }

    /// Leg `leg`'s own phase, cycles in [0, 1).
    fn leg_phase(&self, leg: usize) -> f64 {
        wrap(self.clock - self.offsets[leg])
    }

    /// Time until `leg` lifts off, s; `None` while in swing or while no lift-off is coming.
    fn time_to_lift_off(&self, leg: usize) -> Option<f64> {
        (self.stepping && !(self.stopping && self.placed[leg]) && !self.swinging[leg])
            .then(|| wrap(self.lift_off - self.leg_phase(leg)) * self.period)
    }

    /// What leg `leg` (0..4: FR, FL, RR, RL) does and how far through (see [`LegPhase`]).
    pub fn phase(&self, leg: usize) -> LegPhase {
        if self.swinging[leg] {
            let progress = (self.leg_phase(leg) - self.lift_off) / self.swing_fraction;
            LegPhase::Swing {
                progress: progress.clamp(0.0, 1.0),
            }
        } else {
            let progress = self
                .time_to_lift_off(leg)
                .map_or(0.0, |t| 1.0 - t / self.stance_duration());
            LegPhase::Stance {
                progress: progress.clamp(0.0, 1.0),
            }
        }
    }

    /// True for each leg in stance (FR, FL, RR, RL): the WBIC's contact set.
    pub fn stance(&self) -> [bool; 4] {
        self.swinging.map(|s| !s)
    }

    /// How much the estimator should expect `leg` to be in contact, 0..1. With `t` the time
    /// to the nearer of the leg's last and next phase change and `S` the smoothstep
    /// `3x² − 2x³` of `x = t / contact_ramp` (1 beyond the ramp):
    /// stance `½ + ½·S`, swing `½ − ½·S`. So it is 1 through mid-stance, 0 through mid-swing
    /// and ½ at lift-off and touch-down, continuous across both. A stance that did not begin
    /// with a touch-down or will not end in a lift-off (before start, waiting, stopping) has no
    /// ramp on that side.
    pub fn contact_plan(&self, leg: usize) -> f64 {
        let s = self.leg_phase(leg);
        if self.swinging[leg] {
            let since = (s - self.lift_off) * self.period;
            let until = (1.0 - s) * self.period;
            0.5 - 0.5 * self.ramp(since.min(until))
        } else {
            let until = self.time_to_lift_off(leg).unwrap_or(f64::INFINITY);
            0.5 + 0.5 * self.ramp(self.since_touch_down[leg].min(until))
        }
    }

    /// Smoothstep from 0 at `t = 0` to 1 at `t ≥ contact_ramp`.
    fn ramp(&self, t: f64) -> f64 {
        if t >= self.contact_ramp {
            1.0
        } else {
            let x = (t / self.contact_ramp).max(0.0);
            x * x * (3.0 - 2.0 * x)
        }
    }

    /// Stance time of each leg per cycle, s.
    pub fn stance_duration(&self) -> f64 {
        (1.0 - self.swing_fraction) * self.period
    }

    /// Swing time of each leg per cycle, s.
    pub fn swing_duration(&self) -> f64 {
        self.swing_fraction * self.period
    }

    /// Time until `leg` touches down, s; 0 in stance.
    pub fn swing_time_left(&self, leg: usize) -> f64 {
        if self.swinging[leg] {
            (1.0 - self.leg_phase(leg)) * self.period
        } else {
            0.0
        }
    }

    /// What happened to each leg during the last [`Self::step`].
    pub fn events(&self) -> [Option<Event>; 4] {
        self.events
    }
}

/// `x mod 1` in [0, 1) (rounding can make `rem_euclid` return 1 for tiny negative `x`).
fn wrap(x: f64) -> f64 {
    let r = x.rem_euclid(1.0);
    if r >= 1.0 {
        0.0
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.0025;
    /// Ticks per default cycle.
    const CYCLE: usize = 200;

    fn trot() -> GaitScheduler {
        let mut g = GaitScheduler::new(&GaitConfig::default());
        g.start();
        g
    }

    #[test]
    fn trot_alternates_the_diagonal_pairs() {
        let mut g = trot();
        let (mut fr_rl_swung, mut fl_rr_swung) = (false, false);
        for tick in 0..5 * CYCLE {
            g.step(DT);
            let st = g.stance();
            assert_eq!(st[0], st[3], "tick {tick}: FR and RL out of step: {st:?}");
            assert_eq!(st[1], st[2], "tick {tick}: FL and RR out of step: {st:?}");
            assert!(st[0] || st[1], "tick {tick}: both pairs in the air");
            fr_rl_swung |= !st[0];
            fl_rr_swung |= !st[1];
        }
        assert!(fr_rl_swung && fl_rr_swung);
    }

    #[test]
    fn stance_fraction_over_a_cycle_is_one_minus_the_swing_fraction() {
        for swing_fraction in [0.45, 0.3, 0.6] {
            let cfg = GaitConfig {
                swing_fraction,
                ..GaitConfig::default()
            };
            let mut g = GaitScheduler::new(&cfg);
            g.start();
            for _ in 0..CYCLE {
                g.step(DT);
            }
            let mut stance_ticks = [0usize; 4];
            for _ in 0..4 * CYCLE {
                g.step(DT);
                for (n, st) in stance_ticks.iter_mut().zip(g.stance()) {
                    *n += usize::from(st);
                }
            }
            for (leg, n) in stance_ticks.into_iter().enumerate() {
                let fraction = n as f64 / (4 * CYCLE) as f64;
                assert!(
                    (fraction - (1.0 - swing_fraction)).abs() <= 4.0 / (4 * CYCLE) as f64,
                    "swing fraction {swing_fraction}, leg {leg}: stance fraction {fraction}"
                );
            }
        }
    }

    #[test]
    fn lift_off_and_touch_down_fire_exactly_once_per_cycle_per_leg() {
        let mut g = trot();
        let mut log = Vec::new();
        for tick in 0..10 * CYCLE + 60 {
            g.step(DT);
            for (leg, e) in g.events().into_iter().enumerate() {
                if let Some(e) = e {
                    log.push((tick, leg, e));
                }
            }
        }
        // Windows a quarter cycle off every event time (events fall at 0, 10, 100, 110 ticks
        // modulo a cycle).
        for k in 0..10 {
            let window = k * CYCLE + 50..(k + 1) * CYCLE + 50;
            for leg in 0..4 {
                for kind in [Event::LiftOff, Event::TouchDown] {
                    let n = log
                        .iter()
                        .filter(|&&(t, l, e)| window.contains(&t) && l == leg && e == kind)
                        .count();
                    assert_eq!(n, 1, "cycle {k}, leg {leg}, {kind:?}: {n} events");
                }
            }
        }
        // Alternating, and each swing lasts the swing duration (to a tick).
        for leg in 0..4 {
            let mine: Vec<_> = log.iter().filter(|e| e.1 == leg).collect();
            assert_eq!(
                mine[0].2,
                Event::LiftOff,
                "leg {leg} starts with a lift-off"
            );
            for pair in mine.windows(2) {
                assert_ne!(pair[0].2, pair[1].2, "leg {leg}: {pair:?}");
                if pair[0].2 == Event::LiftOff {
                    let ticks = pair[1].0 - pair[0].0;
                    assert!(
                        (89..=91).contains(&ticks),
                        "leg {leg}: swing of {ticks} ticks"
                    );
                }
            }
        }
    }

    #[test]
    fn events_match_the_reported_phases() {
        let mut g = trot();
        let mut before = g.stance();
        for _ in 0..3 * CYCLE {
            g.step(DT);
            let now = g.stance();
            for leg in 0..4 {
                let expected = match (before[leg], now[leg]) {
                    (true, false) => Some(Event::LiftOff),
                    (false, true) => Some(Event::TouchDown),
                    _ => None,
                };
                assert_eq!(g.events()[leg], expected, "leg {leg}");
                if expected == Some(Event::LiftOff) {
                    let p = g.phase(leg).progress();
                    assert!(!g.phase(leg).is_stance() && p < 0.03, "just lifted: {p}");
                    let left = g.swing_time_left(leg);
                    assert!((left - g.swing_duration()).abs() <= DT, "{left}");
                }
            }
            before = now;
        }
    }

    #[test]
    fn stop_lets_every_leg_step_once_more_then_holds_every_leg_in_stance() {
        let mut g = trot();
        // 100 ms in: FL and RR lifted off at 25 ms and are a third through their swing.
        for _ in 0..40 {
            g.step(DT);
        }
        assert_eq!(g.stance(), [true, false, false, true]);
        g.request_stop();
        assert!(g.is_stepping() && g.is_stopping());
        let mut lift_offs = [0; 4];
        let mut touch_downs = [0; 4];
        let mut ticks = 40;
        let mut fl_left = g.swing_time_left(1);
        while g.is_stepping() {
            g.step(DT);
            ticks += 1;
            assert!(ticks < 40 + CYCLE, "never stopped");
            for leg in 0..4 {
                match g.events()[leg] {
                    Some(Event::LiftOff) => lift_offs[leg] += 1,
                    Some(Event::TouchDown) => touch_downs[leg] += 1,
                    None => {}
                }
            }
            if !g.stance()[1] {
                // The swing in progress is not cut short.
                let now = g.swing_time_left(1);
                assert!(
                    (fl_left - now - DT).abs() < 1e-9,
                    "FL's swing was cut short"
                );
                fl_left = now;
            }
        }
        // FL and RR finished their swing; FR and RL took theirs at the scheduled time (they
        // lift off at 0.55 cycles, 110 ticks, and touch down 90 ticks later).
        assert_eq!(lift_offs, [1, 0, 0, 1]);
        assert_eq!(touch_downs, [1; 4]);
        assert_eq!(ticks, 200, "stopped when FR and RL touched down");
        assert_eq!(g.stance(), [true; 4]);
        assert!(!g.is_stopping());
        let mut last_plan = [0.0; 4];
        for _ in 0..2 * CYCLE {
            g.step(DT);
            assert_eq!(g.stance(), [true; 4]);
            assert_eq!(g.events(), [None; 4]);
            for (leg, last) in last_plan.iter_mut().enumerate() {
                assert_eq!(g.phase(leg), LegPhase::Stance { progress: 0.0 });
                // The feet that just landed ramp up to full contact; the others stay there.
                let c = g.contact_plan(leg);
                assert!(c >= *last && c >= 0.5, "leg {leg}: {c}");
                *last = c;
            }
        }
        assert_eq!(last_plan, [1.0; 4]);
        // Stepping again begins a fresh cycle.
        g.start();
        assert!(g.is_stepping());
        for _ in 0..11 {
            g.step(DT);
        }
        assert_eq!(g.stance(), [true, false, false, true]);
    }

    #[test]
    fn a_stop_before_any_lift_off_takes_effect_at_once_and_start_cancels_a_pending_stop() {
        let mut g = trot();
        g.step(DT); // in the four-foot stance before the first lift-off
        g.request_stop();
        assert!(!g.is_stepping());
        for _ in 0..CYCLE {
            g.step(DT);
            assert_eq!(g.stance(), [true; 4]);
        }

        let mut g = trot();
        for _ in 0..40 {
            g.step(DT);
        }
        g.request_stop();
        g.start();
        // The trot goes on: FR and RL lift off at 0.55 cycles (110 ticks).
        for _ in 40..115 {
            g.step(DT);
        }
        assert_eq!(g.stance(), [false, true, true, false]);
    }

    #[test]
    fn a_leg_scheduled_mid_swing_at_start_waits_for_its_next_lift_off() {
        let cfg = GaitConfig {
            phase_offsets: [0.0, 0.3, 0.6, 0.9],
            ..GaitConfig::default()
        };
        let mut g = GaitScheduler::new(&cfg);
        g.start();
        // Leg 1's phase is 0.7 and leg 2's is 0.4 at start; leg 1's swing would be under way.
        let mut first_lift_off = [None; 4];
        for tick in 0..2 * CYCLE {
            g.step(DT);
            for (first, e) in first_lift_off.iter_mut().zip(g.events()) {
                if e == Some(Event::LiftOff) && first.is_none() {
                    *first = Some(tick + 1);
                }
            }
        }
        // Lift-off where phase 0.55 is crossed: clock 0.55, 0.85, 0.15, 0.45 cycles (to a tick
        // of rounding); leg 1 does not lift off at once but waits for clock 0.85.
        for (leg, expected) in [110, 170, 30, 90].into_iter().enumerate() {
            let tick = first_lift_off[leg].unwrap();
            assert!(
                tick.abs_diff(expected) <= 1,
                "leg {leg}: lift-off at tick {tick}"
            );
        }
        // While it waits, leg 1 is a stance leg with no lift-off in sight.
        let mut g = GaitScheduler::new(&cfg);
        g.start();
        assert_eq!(g.contact_plan(1), 1.0);
        assert_eq!(g.phase(1), LegPhase::Stance { progress: 0.0 });
    }

    #[test]
    fn contact_plan_is_one_mid_stance_zero_mid_swing_and_continuous() {
        let mut g = trot();
        let mut last = [1.0; 4];
        let (mut saw_mid_stance, mut saw_mid_swing, mut saw_half) = (false, false, false);
        for _ in 0..4 * CYCLE {
            g.step(DT);
            for (leg, last) in last.iter_mut().enumerate() {
                let c = g.contact_plan(leg);
                assert!((0.0..=1.0).contains(&c), "leg {leg}: {c}");
                // A ramp of 10 ticks moves at most 0.5·1.5/10 per tick (smoothstep slope ≤ 1.5).
                assert!((c - *last).abs() <= 0.08, "leg {leg}: jump {} → {c}", *last);
                *last = c;
                match g.phase(leg) {
                    LegPhase::Stance { progress } if (progress - 0.5).abs() < 0.05 => {
                        assert_eq!(c, 1.0, "leg {leg} mid-stance");
                        saw_mid_stance = true;
                    }
                    LegPhase::Swing { progress } if (progress - 0.5).abs() < 0.05 => {
                        assert_eq!(c, 0.0, "leg {leg} mid-swing");
                        saw_mid_swing = true;
                    }
                    _ => {}
                }
                if g.events()[leg].is_some() {
                    assert!((c - 0.5).abs() < 0.02, "leg {leg} at an event: {c}");
                    saw_half = true;
                }
            }
        }
        assert!(saw_mid_stance && saw_mid_swing && saw_half);
    }

    #[test]
    fn long_and_invalid_time_steps_keep_the_schedule_consistent() {
        // One 100 ms step equals forty 2.5 ms steps.
        let mut coarse = trot();
        let mut fine = trot();
        coarse.step(0.1);
        for _ in 0..40 {
            fine.step(DT);
        }
        assert_eq!(coarse.stance(), fine.stance());
        assert_eq!(coarse.events()[1], Some(Event::LiftOff));
        assert!((coarse.swing_time_left(1) - fine.swing_time_left(1)).abs() < 1e-9);
        for dt in [0.0, -0.01, f64::NAN, f64::INFINITY] {
            let before = coarse;
            coarse.step(dt);
            assert_eq!(coarse.stance(), before.stance());
            assert_eq!(coarse.swing_time_left(1), before.swing_time_left(1));
            assert_eq!(coarse.events(), [None; 4]);
        }
    }

    #[test]
    fn a_new_period_takes_effect_at_the_next_cycle_boundary() {
        let mut g = trot();
        for _ in 0..CYCLE / 4 {
            g.step(DT);
        }
        // FL and RR are in mid-swing: their timing does not change before the boundary.
        let left = g.swing_time_left(1);
        g.set_period(0.4);
        g.step(DT);
        assert!((g.swing_time_left(1) - (left - DT)).abs() < 1e-9);
        assert_eq!(g.stance_duration(), 0.275);
        // Up to the boundary: the clock wraps one cycle's ticks from the start.
        let mut steps = CYCLE / 4 + 1;
        while g.stance_duration() == 0.275 && steps < 2 * CYCLE {
            g.step(DT);
            steps += 1;
        }
        assert!(
            (CYCLE - 1..=CYCLE + 1).contains(&steps),
            "changed after {steps} ticks"
        );
        assert!((g.stance_duration() - 0.22).abs() < 1e-12);
        // At the boundary FR and RL touch down and FL and RR stand: no swing changes pace.
        assert_eq!(g.stance(), [true; 4]);
        // A stopped scheduler takes it at once.
        let mut idle = GaitScheduler::new(&GaitConfig::default());
        idle.set_period(0.8);
        assert!((idle.swing_duration() - 0.36).abs() < 1e-12);
    }

    #[test]
    fn scheduler_state_is_plain_data() {
        // Copy types own no heap memory: ticking the gait cannot allocate for its state.
        fn copy<T: Copy>() {}
        copy::<GaitScheduler>();
        copy::<crate::gait::CommandShaper>();
    }
}
