//! Allowed intervals of configuration values, shared by every configuration table of the
//! controller, and the checks that turn a value outside one into a
//! [`ConfigError::OutOfRange`] naming the key.

use crate::config::ConfigError;

/// An allowed interval; NaN and ±inf are never inside. It prints as its `text` (notation: see
/// [`ConfigError::OutOfRange`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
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

    /// Whether `x` is inside.
    pub fn contains(&self, x: f64) -> bool {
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

    /// The interval as written in errors and in the configuration templates.
    pub fn text(&self) -> &'static str {
        self.text
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.text)
    }
}

/// `lo ..= hi` from two literals, its text written from the same tokens (so a key's range is
/// written once).
macro_rules! closed {
    ($lo:literal, $hi:literal) => {
        $crate::range::Range::closed(
            $lo as f64,
            $hi as f64,
            concat!(stringify!($lo), " ..= ", stringify!($hi)),
        )
    };
}
pub(crate) use closed;

/// A configuration value that can be checked against a [`Range`]: a number, or an array of
/// them (each entry, reported as `key[i]`).
pub(crate) trait Checked {
    fn check_in(&self, source: &str, key: &str, range: &Range) -> Result<(), ConfigError>;
}

impl Checked for f64 {
    fn check_in(&self, source: &str, key: &str, range: &Range) -> Result<(), ConfigError> {
        check(source, key, *self, range)
    }
}

impl Checked for u32 {
    fn check_in(&self, source: &str, key: &str, range: &Range) -> Result<(), ConfigError> {
        check(source, key, f64::from(*self), range)
    }
}

impl<const N: usize> Checked for [f64; N] {
    fn check_in(&self, source: &str, key: &str, range: &Range) -> Result<(), ConfigError> {
        check_each(source, key, self, range)
    }
}

/// Checks fields of a configuration table, each with its key and range written once:
/// `check_fields!(source, "table", self, { field: lo ..= hi, other[1]: lo ..= hi })`.
macro_rules! check_fields {
    ($s:expr, $table:literal, $cfg:expr, { $($field:ident $([$i:literal])?: $lo:literal ..= $hi:literal),* $(,)? }) => {{
        use $crate::range::Checked as _;
        $(
            $cfg.$field $([$i])?.check_in(
                $s,
                concat!($table, ".", stringify!($field) $(, "[", stringify!($i), "]")?),
                &$crate::range::closed!($lo, $hi),
            )?;
        )*
        Ok(())
    }};
}
pub(crate) use check_fields;

/// `value` of `key` (in `source`) inside `range`, or the error naming them.
pub(crate) fn check(source: &str, key: &str, value: f64, range: &Range) -> Result<(), ConfigError> {
    if range.contains(value) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            source_name: source.to_owned(),
            key: key.to_owned(),
            value,
            range: *range,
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

    #[test]
    fn a_range_prints_its_own_text_and_literal_ranges_write_it_from_their_bounds() {
        assert_eq!(
            Range::left_open(0.0, 2.0, "0 <..= 2").to_string(),
            "0 <..= 2"
        );
        let r = closed!(-2.8, -0.9);
        assert_eq!(
            (r.lo, r.hi, r.to_string().as_str()),
            (-2.8, -0.9, "-2.8 ..= -0.9")
        );
        assert_eq!(closed!(1, 4000).to_string(), "1 ..= 4000");
        assert!(closed!(0.2, 10).contains(10.0));
    }

    #[test]
    fn checked_fields_name_their_table_key_and_index() {
        struct T {
            a: f64,
            n: u32,
            v: [f64; 3],
        }
        fn validate(t: &T) -> Result<(), ConfigError> {
            check_fields!("t.toml", "tab", t, { a: 0 ..= 1, n: 1 ..= 5, v[2]: -1 ..= 0, v: -1 ..= 1 })
        }
        let ok = T {
            a: 0.5,
            n: 3,
            v: [1.0, 0.5, -0.5],
        };
        validate(&ok).unwrap();
        let key = |t: &T| match validate(t) {
            Err(ConfigError::OutOfRange { key, range, .. }) => format!("{key} {range}"),
            other => panic!("{other:?}"),
        };
        assert_eq!(key(&T { a: 1.5, ..ok }), "tab.a 0 ..= 1");
        assert_eq!(key(&T { n: 0, ..ok }), "tab.n 1 ..= 5");
        assert_eq!(
            key(&T {
                v: [0.0, 0.0, 0.5],
                ..ok
            }),
            "tab.v[2] -1 ..= 0"
        );
        assert_eq!(
            key(&T {
                v: [0.0, 2.0, 0.0],
                ..ok
            }),
            "tab.v[1] -1 ..= 1"
        );
    }
}
