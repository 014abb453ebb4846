//! Entry-by-entry comparison of vectors and matrices, behind [`assert_near!`](crate::assert_near).
//!
//! ```
//! use locoman_test_support::near::{compare, Entries};
//! use nalgebra::Matrix2;
//!
//! let a = Matrix2::new(1.0, 2.0, 3.0, 4.0);
//! let b = [[1.0, 2.0], [3.0, 4.5]];
//! let m = compare(&a, &b, 0.1).unwrap_err();
//! assert_eq!(m.worst.unwrap().index, (1, 1));
//! assert!(m.to_string().contains("(1, 1)"), "{m}");
//! assert_eq!(b.shape(), (2, 2));
//! ```

use std::fmt;

use nalgebra::{Dim, Matrix, RawStorage};

/// Something with rows and columns of `f64`: what [`compare`] and
/// [`assert_near!`](crate::assert_near) accept. A slice, array or `Vec` is a column.
pub trait Entries {
    /// (rows, columns).
    fn shape(&self) -> (usize, usize);
    /// The entry at (row, column), both in range.
    fn entry(&self, row: usize, col: usize) -> f64;
}

impl<R: Dim, C: Dim, S: RawStorage<f64, R, C>> Entries for Matrix<f64, R, C, S> {
    fn shape(&self) -> (usize, usize) {
        Matrix::shape(self)
    }

    fn entry(&self, row: usize, col: usize) -> f64 {
        self[(row, col)]
    }
}

impl Entries for [f64] {
    fn shape(&self) -> (usize, usize) {
        (self.len(), 1)
    }

    fn entry(&self, row: usize, _col: usize) -> f64 {
        self[row]
    }
}

impl<const N: usize> Entries for [f64; N] {
    fn shape(&self) -> (usize, usize) {
        (N, 1)
    }

    fn entry(&self, row: usize, _col: usize) -> f64 {
        self[row]
    }
}

/// An array of rows.
impl<const R: usize, const C: usize> Entries for [[f64; C]; R] {
    fn shape(&self) -> (usize, usize) {
        (R, C)
    }

    fn entry(&self, row: usize, col: usize) -> f64 {
        self[row][col]
    }
}

impl Entries for Vec<f64> {
    fn shape(&self) -> (usize, usize) {
        (self.len(), 1)
    }

    fn entry(&self, row: usize, _col: usize) -> f64 {
        self[row]
    }
}

impl<T: Entries + ?Sized> Entries for &T {
    fn shape(&self) -> (usize, usize) {
        (**self).shape()
    }

    fn entry(&self, row: usize, col: usize) -> f64 {
        (**self).entry(row, col)
    }
}

/// The entry that differs most.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Worst {
    /// (row, column); column 0 for a vector.
    pub index: (usize, usize),
    pub actual: f64,
    pub expected: f64,
    /// |actual − expected|, infinite where an entry is not finite and the two differ.
    pub difference: f64,
}

/// Why two sides are not near each other.
#[derive(Debug, Clone, PartialEq)]
pub struct Mismatch {
    pub actual_shape: (usize, usize),
    pub expected_shape: (usize, usize),
    pub tolerance: f64,
    /// The worst entry, when the shapes agree.
    pub worst: Option<Worst>,
    /// Entries outside the tolerance.
    pub failed: usize,
}

fn shape_text((rows, cols): (usize, usize)) -> String {
    if cols == 1 {
        format!("{rows}-vector")
    } else {
        format!("{rows}×{cols} matrix")
    }
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(w) = self.worst else {
            return write!(
                f,
                "shapes differ: actual {}, expected {}",
                shape_text(self.actual_shape),
                shape_text(self.expected_shape)
            );
        };
        let (rows, cols) = self.actual_shape;
        let index = if cols == 1 {
            format!("[{}]", w.index.0)
        } else {
            format!("({}, {})", w.index.0, w.index.1)
        };
        write!(
            f,
            "worst entry {index} of the {}: actual {:e}, expected {:e}, |difference| {:e} > \
             tolerance {:e} ({} of {} entries outside it)",
            shape_text(self.actual_shape),
            w.actual,
            w.expected,
            w.difference,
            self.tolerance,
            self.failed,
            rows * cols
        )
    }
}

/// Compares entry by entry: `Ok` with the largest |difference| (0 for empty sides) when every
/// entry is within `tolerance` (or both sides hold the same infinity), else the mismatch.
///
/// # Panics
///
/// If `tolerance` is negative or NaN: a test bug, not a comparison result.
pub fn compare<A, B>(actual: &A, expected: &B, tolerance: f64) -> Result<f64, Mismatch>
where
    A: Entries + ?Sized,
    B: Entries + ?Sized,
{
    assert!(
        tolerance >= 0.0,
        "assert_near: the tolerance must be >= 0, got {tolerance}"
    );
    let shape = actual.shape();
    let mismatch = |worst, failed| Mismatch {
        actual_shape: shape,
        expected_shape: expected.shape(),
        tolerance,
        worst,
        failed,
    };
    if shape != expected.shape() {
        return Err(mismatch(None, 0));
    }
    let mut worst: Option<Worst> = None;
    let mut failed = 0;
    for col in 0..shape.1 {
        for row in 0..shape.0 {
            let (a, e) = (actual.entry(row, col), expected.entry(row, col));
            // Equal infinities have a NaN difference but agree; NaN agrees with nothing.
            let difference = if a == e {
                0.0
            } else {
                let d = (a - e).abs();
                if d.is_nan() {
                    f64::INFINITY
                } else {
                    d
                }
            };
            if difference > tolerance {
                failed += 1;
            }
            if worst.is_none_or(|w| difference > w.difference) {
                worst = Some(Worst {
                    index: (row, col),
                    actual: a,
                    expected: e,
                    difference,
                });
            }
        }
    }
    match worst {
        Some(w) if failed > 0 => Err(mismatch(Some(w), failed)),
        w => Ok(w.map_or(0.0, |w| w.difference)),
    }
}

/// What [`assert_near!`](crate::assert_near) expands to.
#[doc(hidden)]
#[track_caller]
pub fn assert_near<A, B>(
    actual: &A,
    expected: &B,
    tolerance: f64,
    actual_text: &str,
    expected_text: &str,
    message: Option<fmt::Arguments<'_>>,
) -> f64
where
    A: Entries + ?Sized,
    B: Entries + ?Sized,
{
    match compare(actual, expected, tolerance) {
        Ok(worst) => worst,
        Err(m) => {
            let context = message.map_or(String::new(), |m| format!("{m}: "));
            panic!(
                "assert_near!({actual_text}, {expected_text}) failed: {context}{m}\n  actual:   \
             {}\n  expected: {}",
                row_text(actual),
                row_text(expected)
            );
        }
    }
}

/// Small sides in full (as rows), large ones by shape only: the worst entry is in the message.
fn row_text<T: Entries + ?Sized>(m: &T) -> String {
    let (rows, cols) = m.shape();
    if rows * cols > 36 {
        return format!("({})", shape_text((rows, cols)));
    }
    let row = |r| {
        (0..cols)
            .map(|c| format!("{:e}", m.entry(r, c)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if cols == 1 {
        format!("[{}]", (0..rows).map(&row).collect::<Vec<_>>().join(", "))
    } else {
        (0..rows)
            .map(|r| format!("[{}]", row(r)))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Matrix2x3, Vector3};

    #[test]
    fn the_worst_entry_is_reported_with_its_index_and_the_count_of_failures() {
        let a = Matrix2x3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        let mut b = a;
        b[(0, 2)] += 1e-3;
        b[(1, 1)] -= 1e-2;
        let m = compare(&a, &b, 1e-6).unwrap_err();
        let w = m.worst.unwrap();
        assert_eq!(w.index, (1, 1));
        assert_eq!((w.actual, w.expected), (5.0, b[(1, 1)]));
        assert_eq!(m.failed, 2);
        let text = m.to_string();
        assert!(
            text.contains("worst entry (1, 1) of the 2×3 matrix"),
            "{text}"
        );
        assert!(text.contains("2 of 6 entries"), "{text}");
    }

    #[test]
    fn within_the_tolerance_gives_the_largest_difference() {
        let a = [1.0, 2.0, 3.0];
        let b = Vector3::new(1.0, 2.0 + 1e-10, 3.0);
        let d = compare(&a, &b, 1e-9).unwrap();
        assert!(d > 0.0 && d < 2e-10, "{d}");
        assert_eq!(compare(&a[..0], &Vec::new(), 0.0), Ok(0.0));
    }

    #[test]
    fn nan_never_passes_and_equal_infinities_do() {
        let m = compare(&[f64::NAN], &[f64::NAN], 1.0).unwrap_err();
        assert_eq!(m.worst.unwrap().difference, f64::INFINITY);
        assert!(compare(&[f64::INFINITY, 0.0], &[f64::INFINITY, 0.0], 0.0).is_ok());
        assert!(compare(&[f64::INFINITY], &[f64::NEG_INFINITY], 1e300).is_err());
        assert!(compare(&[f64::INFINITY], &[1.0], 1e300).is_err());
    }

    #[test]
    fn shapes_must_agree() {
        let m = compare(
            &DMatrix::<f64>::zeros(2, 3),
            &DMatrix::<f64>::zeros(3, 2),
            1.0,
        )
        .unwrap_err();
        assert_eq!(m.worst, None);
        assert!(m.to_string().contains("shapes differ"), "{m}");
    }

    #[test]
    fn a_vector_entry_is_named_by_one_index() {
        let m = compare(&vec![0.0, 0.0, 1.0], &[0.0; 3], 0.5).unwrap_err();
        assert!(
            m.to_string().contains("worst entry [2] of the 3-vector"),
            "{m}"
        );
    }

    #[test]
    #[should_panic(expected = "assert_near!(a, b) failed: frame FR_foot: worst entry [1]")]
    fn the_macro_panics_with_the_expressions_and_the_message() {
        let (a, b) = ([0.0, 1.0], [0.0, 0.0]);
        crate::assert_near!(a, b, 1e-3, "frame {}", "FR_foot");
    }
}
