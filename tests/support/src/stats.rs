//! The figures of a benchmark's samples, with one definition each, for every benchmark of the
//! workspace:
//!
//! * median: the middle sample, or the mean of the two middle ones for an even count;
//! * p99: the nearest-rank 99th percentile, the smallest sample with at least 99 % of all
//!   samples at or below it (`sorted[ceil(0.99 n) − 1]`), so it is always a measured value;
//! * mean, min and max of all samples.
//!
//! ```
//! use locoman_test_support::stats::Summary;
//!
//! let ns: Vec<f64> = (1..=200).map(f64::from).collect();
//! let s = Summary::of(&ns).unwrap();
//! assert_eq!((s.n, s.median, s.p99, s.max), (200, 100.5, 198.0, 200.0));
//! let us = s.scaled(1e-3); // ns → µs
//! assert!((us.p99 - 0.198).abs() < 1e-15);
//! // serde_json::to_string(&s): {"n":200,"min":1.0,"median":100.5,"p99":198.0,"mean":100.5,"max":200.0}
//! ```

use serde::Serialize;

/// Median, p99, mean, min and max of a set of samples (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    pub n: usize,
    pub min: f64,
    pub median: f64,
    pub p99: f64,
    pub mean: f64,
    pub max: f64,
}

impl Summary {
    /// The summary of `samples` in any order; `None` when there are none.
    pub fn of(samples: &[f64]) -> Option<Summary> {
        Summary::of_values(samples.iter().copied())
    }

    /// The summary of samples given one by one, e.g. `ns.iter().map(|&n| n as f64)` for
    /// nanosecond counts; `None` when there are none.
    pub fn of_values(samples: impl IntoIterator<Item = f64>) -> Option<Summary> {
        let mut sorted: Vec<f64> = samples.into_iter().collect();
        if sorted.is_empty() {
            return None;
        }
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
        };
        Some(Summary {
            n,
            min: sorted[0],
            median,
            p99: nearest_rank(&sorted, 0.99),
            mean: sorted.iter().sum::<f64>() / n as f64,
            max: sorted[n - 1],
        })
    }

    /// Every figure times `factor` (> 0), e.g. `1e-3` from ns to µs: the same as the summary
    /// of the scaled samples.
    pub fn scaled(self, factor: f64) -> Summary {
        Summary {
            n: self.n,
            min: self.min * factor,
            median: self.median * factor,
            p99: self.p99 * factor,
            mean: self.mean * factor,
            max: self.max * factor,
        }
    }
}

/// The nearest-rank percentile `p` (0 < p <= 1) of non-empty sorted samples.
pub fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    assert!(!sorted.is_empty(), "a percentile of no samples");
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p99_is_the_nearest_rank_and_the_median_averages_an_even_middle() {
        let s = Summary::of(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(
            (s.min, s.median, s.p99, s.mean, s.max),
            (1.0, 2.5, 4.0, 2.5, 4.0)
        );
        let hundred: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(Summary::of(&hundred).unwrap().p99, 99.0);
        let thousand: Vec<f64> = (1..=1000).rev().map(f64::from).collect();
        let s = Summary::of(&thousand).unwrap();
        assert_eq!((s.median, s.p99), (500.5, 990.0));
        assert_eq!(Summary::of(&[7.0]).unwrap().p99, 7.0);
        assert_eq!(Summary::of(&[]), None);
    }

    #[test]
    fn counts_and_scaling_give_the_same_figures() {
        let ns: [u64; 5] = [1000, 3000, 2000, 5000, 4000];
        let s = Summary::of_values(ns.iter().map(|&n| n as f64))
            .unwrap()
            .scaled(1e-3);
        assert_eq!(s.n, 5);
        for (got, want) in [
            (s.min, 1.0),
            (s.median, 3.0),
            (s.p99, 5.0),
            (s.mean, 3.0),
            (s.max, 5.0),
        ] {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }

    #[test]
    fn serializes_every_figure_by_name() {
        let s = Summary::of(&[1.0, 2.0]).unwrap();
        let v = serde_json::to_value(s).unwrap();
        for key in ["n", "min", "median", "p99", "mean", "max"] {
            assert!(v.get(key).is_some(), "{key} missing in {v}");
        }
        assert_eq!(v["median"], 1.5);
    }
}
