//! What the tests and benchmarks of the LocoMan workspace share, so that none of them rebuilds
//! it: a dev-dependency only, never part of a production crate.
//!
//! * [`in_netns!`] and [`netns`]: run a test (or a benchmark program) that uses LCM multicast
//!   inside a private network namespace, where traffic cannot leave the process tree.
//! * [`assert_near!`] and [`near`]: compare vectors and matrices (nalgebra types, slices,
//!   arrays) entry by entry; a failure names the worst entry, its index, both values and the
//!   tolerance, as Drake's `CompareMatrices` does.
//! * [`stats`]: the figures every benchmark prints and writes (median, p99, mean, min, max),
//!   with one definition of each.
//!
//! ```
//! use locoman_test_support::{assert_near, stats::Summary};
//! use nalgebra::Vector3;
//!
//! // Passes: every entry within 1e-9.
//! assert_near!(Vector3::new(1.0, 2.0, 3.0), [1.0, 2.0, 3.0 + 1e-12], 1e-9);
//!
//! let s = Summary::of(&[3.0, 1.0, 2.0, 10.0]).unwrap();
//! assert_eq!((s.median, s.p99, s.max), (2.5, 10.0, 10.0));
//! ```
//!
//! A test using multicast starts with `locoman_test_support::in_netns!();` (see [`netns`]).

pub mod near;
pub mod netns;
pub mod stats;

/// Runs the rest of the enclosing `#[test]` inside a private network namespace.
///
/// Inside a namespace (`LOCOMAN_NETNS=1`), nothing happens. Outside, the test binary is run
/// again for exactly this test inside a new namespace, the test fails if that run fails, and
/// the enclosing test returns. The test's name is taken from the function it is written in,
/// so it cannot be misspelled. `in_netns!(Setup::LoopbackOnly)` makes a namespace without the
/// multicast route. See [`netns`].
#[macro_export]
macro_rules! in_netns {
    () => {
        $crate::in_netns!($crate::netns::Setup::Multicast)
    };
    ($setup:expr) => {{
        fn here() {}
        let test = $crate::netns::test_path(::std::any::type_name_of_val(&here));
        if !$crate::netns::enter_or_reexec_with(test, $setup) {
            return;
        }
    }};
}

/// Asserts that two vectors or matrices agree entry by entry within an absolute tolerance:
/// `assert_near!(actual, expected, tol)`, optionally followed by a message with format
/// arguments. Either side may be any [`near::Entries`]: a nalgebra matrix, vector or view, a
/// slice, an array, an array of rows, a `Vec<f64>`.
///
/// An entry passes when `|actual − expected| <= tol` or both are the same infinity; NaN never
/// passes. On failure the panic names the worst entry, its index, both values, the
/// difference, the tolerance, and how many entries failed. Otherwise it evaluates to the
/// largest |difference|, for a test that reports how close it came. For a relative comparison,
/// scale the tolerance: `assert_near!(a, b, 1e-9 * scale)`.
#[macro_export]
macro_rules! assert_near {
    (@message $actual:expr, $expected:expr, $tol:expr, $message:expr) => {
        $crate::near::assert_near(
            &$actual,
            &$expected,
            $tol,
            ::std::stringify!($actual),
            ::std::stringify!($expected),
            $message,
        )
    };
    ($actual:expr, $expected:expr, $tol:expr $(,)?) => {
        $crate::assert_near!(@message $actual, $expected, $tol, ::std::option::Option::None)
    };
    ($actual:expr, $expected:expr, $tol:expr, $($arg:tt)+) => {
        $crate::assert_near!(
            @message $actual,
            $expected,
            $tol,
            ::std::option::Option::Some(::std::format_args!($($arg)+))
        )
    };
}
