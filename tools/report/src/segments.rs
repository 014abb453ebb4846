//! Cutting a run into the pieces the metrics are evaluated over: runs of one FSM state, pieces
//! of one operator command, and the samples inside a time span.

/// An interval of sim time, µs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Span {
    pub start_us: i64,
    pub end_us: i64,
}

impl Span {
    pub fn new(start_us: i64, end_us: i64) -> Self {
        Span { start_us, end_us }
    }

    /// The span without its first `settle_us` (empty if it is shorter: `start > end`).
    pub fn skip(self, settle_us: i64) -> Self {
        Span::new(self.start_us + settle_us, self.end_us)
    }
}

/// Maximal runs of one state in `(utime, state)` samples (sorted by time). A run ends where the
/// next starts; the last at its last sample.
pub(crate) fn state_runs(samples: &[(i64, i8)]) -> Vec<(i8, Span)> {
    let mut runs: Vec<(i8, Span)> = Vec::new();
    for &(t, state) in samples {
        if let Some((current, span)) = runs.last_mut() {
            span.end_us = t;
            if *current == state {
                continue;
            }
        }
        runs.push((state, Span::new(t, t)));
    }
    runs
}

/// The pieces of `span` with one command (the last one at or before each time; `None` before
/// the first), in order.
pub(crate) fn command_pieces(
    user: &[(i64, [f64; 3])],
    span: Span,
) -> Vec<(Span, Option<[f64; 3]>)> {
    let first_after = user.partition_point(|u| u.0 <= span.start_us);
    let mut current = first_after.checked_sub(1).map(|i| user[i].1);
    let mut start = span.start_us;
    let mut pieces = Vec::new();
    for &(t, cmd) in &user[first_after..] {
        if t >= span.end_us {
            break;
        }
        if current != Some(cmd) {
            if t > start {
                pieces.push((Span::new(start, t), current));
            }
            start = t;
            current = Some(cmd);
        }
    }
    if span.end_us > start {
        pieces.push((Span::new(start, span.end_us), current));
    }
    pieces
}

/// The samples with `start_us ≤ t ≤ end_us` of a series sorted by time.
pub(crate) fn window<T>(series: &[T], span: Span, t: impl Fn(&T) -> i64) -> &[T] {
    let lo = series.partition_point(|x| t(x) < span.start_us);
    let hi = series.partition_point(|x| t(x) <= span.end_us);
    &series[lo..hi.max(lo)]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn span(a: i64, b: i64) -> Span {
        Span::new(a, b)
    }

    #[test]
    fn state_runs_are_maximal_and_end_where_the_next_starts() {
        let samples = [(0, 1), (10, 1), (20, 2), (30, 2), (40, 2), (50, 3), (60, 2)];
        let runs = state_runs(&samples);
        assert_eq!(
            runs,
            vec![
                (1, span(0, 20)),
                (2, span(20, 50)),
                (3, span(50, 60)),
                (2, span(60, 60)),
            ]
        );
        assert!(state_runs(&[]).is_empty());
    }

    #[test]
    fn command_pieces_split_at_changes_and_hold_the_last_command() {
        let a = [0.3, 0.0, 0.0];
        let b = [0.3, 0.0, 0.2];
        // Repeated identical commands do not split a piece; one before the span is held.
        let user = [
            (0, a),
            (500, a),
            (1_000, a),
            (2_000, b),
            (2_500, b),
            (9_000, a),
        ];
        assert_eq!(
            command_pieces(&user, span(700, 5_000)),
            vec![(span(700, 2_000), Some(a)), (span(2_000, 5_000), Some(b))]
        );
        // Before the first command there is none.
        assert_eq!(
            command_pieces(&user[3..], span(1_000, 3_000)),
            vec![(span(1_000, 2_000), None), (span(2_000, 3_000), Some(b))]
        );
        // A change exactly at the start opens the span with the new command.
        assert_eq!(
            command_pieces(&user, span(2_000, 3_000)),
            vec![(span(2_000, 3_000), Some(b))]
        );
        // An empty span has no pieces; a command at its end starts none.
        assert!(command_pieces(&user, span(2_000, 2_000)).is_empty());
        assert_eq!(
            command_pieces(&user, span(1_500, 2_000)),
            vec![(span(1_500, 2_000), Some(a))]
        );
    }

    #[test]
    fn window_is_inclusive_on_both_ends() {
        let t = [0i64, 10, 20, 30, 40];
        assert_eq!(window(&t, span(10, 30), |x| *x), &[10, 20, 30]);
        assert_eq!(window(&t, span(11, 19), |x| *x), &[] as &[i64]);
        assert_eq!(window(&t, span(35, 5), |x| *x), &[] as &[i64]);
    }
}
