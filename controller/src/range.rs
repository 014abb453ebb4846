//! Allowed intervals of configuration values, shared by every configuration table of the
//! controller, and the checks that turn a value outside one into a
//! [`ConfigError::OutOfRange`] naming the key.

use crate::wbic::ConfigError;

/// An allowed interval; NaN and ±inf are never inside. `text` is the interval as shown in
/// errors (notation: see [`ConfigError::OutOfRange`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Range {
    pub(crate) lo: f64,
    pub(crate) lo_open: bool,
    pub(crate) hi: f64,
    pub(crate) hi_open: bool,
    pub(crate) text: &'static str,
}

impl Range {
    /// `lo ..= hi`.
    pub(crate) const fn closed(lo: f64, hi: f64, text: &'static str) -> Range {
        Range {
            lo,
            lo_open: false,
            hi,
            hi_open: false,
            text,
        }
    }

    /// `lo <..= hi`.
    pub(crate) const fn left_open(lo: f64, hi: f64, text: &'static str) -> Range {
        Range {
            lo_open: true,
            ..Range::closed(lo, hi, text)
        }
    }

    /// `lo ..< hi`.
    pub(crate) const fn right_open(lo: f64, hi: f64, text: &'static str) -> Range {
        Range {
            hi_open: true,
            ..Range::closed(lo, hi, text)
        }
    }

    pub(crate) fn contains(&self, x: f64) -> bool {
        let above = if self.lo_open {
            x > self.lo
        } else {
            x >= self.lo
        };
        let below = if self.hi_open {
            x < self.hi
        } else {
            x <= self.hi
        };
        x.is_finite() && above && below
    }
}

/// `value` of `key` (in `source`) inside `range`, or the error naming them.
pub(crate) fn check(source: &str, key: &str, value: f64, range: &Range) -> Result<(), ConfigError> {
    if range.contains(value) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            source_name: source.to_owned(),
            key: key.to_owned(),
            value,
            range: range.text,
        })
    }
}

/// Every entry of an array key; the error names the entry as `key[i]`.
pub(crate) fn check_each(
    source: &str,
    key: &str,
    values: &[f64],
    range: &Range,
) -> Result<(), ConfigError> {
    match values.iter().position(|&v| !range.contains(v)) {
        None => Ok(()),
        Some(i) => check(source, &format!("{key}[{i}]"), values[i], range),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_are_open_or_closed_as_constructed_and_non_finite_is_outside() {
        let c = Range::closed(0.0, 1.0, "0 ..= 1");
        assert!(c.contains(0.0) && c.contains(1.0) && !c.contains(1.0 + 1e-12));
        assert!(!Range::left_open(0.0, 1.0, "").contains(0.0));
        assert!(!Range::right_open(0.0, 1.0, "").contains(1.0));
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!Range::closed(f64::MIN, f64::MAX, "").contains(x));
        }
        let e = check_each("f.toml", "a.b", &[0.5, 2.0], &c).unwrap_err();
        assert!(e.to_string().contains("`a.b[1]` = 2"), "{e}");
    }
}
