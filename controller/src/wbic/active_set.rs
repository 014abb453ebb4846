//! A small dense, strictly convex quadratic program
//!
//! ```text
//! minimize ½ xᵀ G x + aᵀ x   subject to   C x ≥ d
//! ```
//!
//! solved by the dual active-set method of Goldfarb and Idnani (Mathematical Programming 27,
//! 1983), with at most `N` variables and `M` inequality rows, everything on the stack.
//!
//! Why by hand and not a crate: the WBIC's QP has at most 18 variables and 36 rows, is solved
//! 400 times a second and must not allocate. A general sparse interior-point solver (clarabel,
//! which the tests use as the reference) spends most of its time on sparse set-up and six to
//! eight iterations of a 24 + 36-row factorization; the Rust ports of this method allocate their
//! work space on every call. The dual method starts at the unconstrained minimum, which is
//! where a standing robot's forces usually already are, and adds only the rows that are
//! violated, so a typical tick takes zero to a few cheap rank-one updates.
//!
//! # The method
//!
//! With `G = L Lᵀ` (Cholesky) the solver keeps `J = L⁻ᵀ Q` for an orthogonal `Q` and an upper
//! triangular `R` such that `Jᵀ N_A = [R; 0]`, `N_A` being the normals (rows of `C`) of the `q`
//! active constraints. Then, for a violated row `p` with normal `n_p`, with `d = Jᵀ n_p`:
//!
//! - the primal step direction is `z = J₂ d₂` (the last `n − q` columns of `J` and entries of
//!   `d`): it moves `x` along `n_p` in the metric of `G` without disturbing the active rows;
//! - the dual step direction is `r = R⁻¹ d₁`: how the active rows' multipliers must change;
//! - the full step `t₂ = −s_p / (zᵀ n_p)` makes row `p` active; the partial step
//!   `t₁ = min u_j / r_j` over `r_j > 0` is where a multiplier would turn negative, and that row
//!   is dropped instead.
//!
//! Adding a row rotates `d` (Givens rotations from the bottom up, applied to `J`'s columns) so
//! that it becomes the new column of `R`; dropping one removes its column from `R` and restores
//! the triangle with rotations applied to `R`'s rows and `J`'s columns. Every multiplier stays
//! non-negative throughout; the solution is reached when no row is violated by more than the
//! tolerance.

// The updates are written with the indices of the method's equations (rows, columns, active
// positions run over different arrays at once).
#![allow(clippy::needless_range_loop)]

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every row holds to the tolerance; `x` is the minimum.
    Solved,
    /// The iteration limit was reached first.
    MaxIterations,
    /// A violated row cannot be satisfied together with the active ones.
    Infeasible,
    /// `G` is not positive definite, or the data or a step is not finite.
    NumericalError,
}

/// Solver and work space for at most `N` variables and `M` rows.
#[derive(Debug, Clone)]
pub struct DualActiveSet<const N: usize, const M: usize> {
    /// The solution of the last solve (first `n` entries).
    pub x: [f64; N],
    /// Multipliers of the active rows, in the order of [`Self::active`].
    pub u: [f64; N],
    /// Indices of the active rows (the first `q`).
    pub active: [usize; N],
    q: usize,
    /// Rank-one updates (row added or dropped) of the last solve.
    pub iterations: u32,
    /// `J`, row-major: `j[row][column]`.
    j: [[f64; N]; N],
    /// `R`, upper triangular in its first `q` rows and columns.
    r: [[f64; N]; N],
    is_active: [bool; M],
}

impl<const N: usize, const M: usize> Default for DualActiveSet<N, M> {
    fn default() -> Self {
        DualActiveSet {
            x: [0.0; N],
            u: [0.0; N],
            active: [0; N],
            q: 0,
            iterations: 0,
            j: [[0.0; N]; N],
            r: [[0.0; N]; N],
            is_active: [false; M],
        }
    }
}

impl<const N: usize, const M: usize> DualActiveSet<N, M> {
    /// Solves the program of the first `n` variables and `m` rows of `g`, `a`, `c`, `d` (only
    /// the lower triangle of `g` is read). A row counts as violated when `cᵢx − dᵢ < −tol`.
    /// At most `max_iterations` rows are added or dropped.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        n: usize,
        g: &[[f64; N]; N],
        a: &[f64; N],
        m: usize,
        c: &[[f64; N]; M],
        d: &[f64; M],
        tol: f64,
        max_iterations: u32,
    ) -> Outcome {
        assert!(
            n <= N && m <= M,
            "{n} variables, {m} rows; at most {N}, {M}"
        );
        self.q = 0;
        self.iterations = 0;
        self.is_active = [false; M];
        if !self.factor(n, g) {
            return Outcome::NumericalError;
        }
        // The unconstrained minimum, x = −G⁻¹a = −J Jᵀ a.
        let mut jta = [0.0; N];
        for (k, out) in jta.iter_mut().enumerate().take(n) {
            *out = (0..n).map(|i| self.j[i][k] * a[i]).sum();
        }
        for i in 0..n {
            self.x[i] = -(0..n).map(|k| self.j[i][k] * jta[k]).sum::<f64>();
        }
        if !self.x[..n].iter().all(|x| x.is_finite()) {
            return Outcome::NumericalError;
        }
        let slack =
            |x: &[f64; N], i: usize| -> f64 { (0..n).map(|k| c[i][k] * x[k]).sum::<f64>() - d[i] };
        loop {
            // The most violated row.
            let mut p = usize::MAX;
            let mut sp = -tol;
            for i in 0..m {
                if self.is_active[i] {
                    continue;
                }
                let s = slack(&self.x, i);
                if s.is_nan() {
                    return Outcome::NumericalError;
                }
                if s < sp {
                    sp = s;
                    p = i;
                }
            }
            if p == usize::MAX {
                return Outcome::Solved;
            }
            let np = &c[p];
            let mut up = 0.0;
            loop {
                if self.iterations >= max_iterations {
                    return Outcome::MaxIterations;
                }
                self.iterations += 1;
                let q = self.q;
                // d = Jᵀ n_p.
                let mut dv = [0.0; N];
                for (k, out) in dv.iter_mut().enumerate().take(n) {
                    *out = (0..n).map(|i| self.j[i][k] * np[i]).sum();
                }
                // z = J₂ d₂ and r = R⁻¹ d₁.
                let mut z = [0.0; N];
                for (i, zi) in z.iter_mut().enumerate().take(n) {
                    *zi = (q..n).map(|k| self.j[i][k] * dv[k]).sum();
                }
                let mut rv = [0.0; N];
                for i in (0..q).rev() {
                    let s: f64 = (i + 1..q).map(|k| self.r[i][k] * rv[k]).sum();
                    rv[i] = (dv[i] - s) / self.r[i][i];
                }
                // Partial step: the first multiplier to reach zero.
                let mut t1 = f64::INFINITY;
                let mut drop = usize::MAX;
                for k in 0..q {
                    if rv[k] > 0.0 {
                        let t = self.u[k] / rv[k];
                        if t < t1 {
                            t1 = t;
                            drop = k;
                        }
                    }
                }
                // Full step: row p becomes active. zᵀn_p = |d₂|²; a direction that is zero to
                // rounding means n_p depends on the active normals.
                let d2: f64 = dv[q..n].iter().map(|x| x * x).sum();
                let dd: f64 = dv[..n].iter().map(|x| x * x).sum();
                let t2 = if d2 > 1e-12 * dd && d2 > 0.0 {
                    -sp / d2
                } else {
                    f64::INFINITY
                };
                if !(t1.is_finite() || t2.is_finite()) {
                    return Outcome::Infeasible;
                }
                let t = t1.min(t2);
                if !t.is_finite() || t.is_nan() {
                    return Outcome::NumericalError;
                }
                for k in 0..q {
                    self.u[k] -= t * rv[k];
                }
                up += t;
                if t2.is_finite() {
                    for i in 0..n {
                        self.x[i] += t * z[i];
                    }
                }
                if t2 <= t1 {
                    self.add(n, p, &mut dv, up);
                    break;
                }
                self.drop(n, drop);
                sp = slack(&self.x, p);
                if sp >= 0.0 {
                    // Rounding in the partial step can leave row p satisfied already.
                    break;
                }
            }
        }
    }

    /// Cholesky `G = L Lᵀ` and `J = L⁻ᵀ`; false if `G` is not positive definite.
    fn factor(&mut self, n: usize, g: &[[f64; N]; N]) -> bool {
        let mut l = [[0.0; N]; N];
        for col in 0..n {
            let mut s = g[col][col];
            for k in 0..col {
                s -= l[col][k] * l[col][k];
            }
            if s.is_nan() || s <= 0.0 {
                return false;
            }
            l[col][col] = s.sqrt();
            for row in col + 1..n {
                let mut s = g[row][col];
                for k in 0..col {
                    s -= l[row][k] * l[col][k];
                }
                l[row][col] = s / l[col][col];
            }
        }
        // L⁻¹ column by column (lower triangular); J is its transpose.
        self.j = [[0.0; N]; N];
        for col in 0..n {
            let mut y = [0.0; N];
            y[col] = 1.0 / l[col][col];
            for row in col + 1..n {
                let s: f64 = (col..row).map(|k| l[row][k] * y[k]).sum();
                y[row] = -s / l[row][row];
            }
            self.j[col][col..n].copy_from_slice(&y[col..n]);
        }
        true
    }

    /// Makes row `p` active: rotates `d = Jᵀn_p` onto its first `q + 1` entries, which become
    /// `R`'s new column.
    fn add(&mut self, n: usize, p: usize, dv: &mut [f64; N], up: f64) {
        let q = self.q;
        for k in (q + 1..n).rev() {
            let (a, b) = (dv[k - 1], dv[k]);
            if b == 0.0 {
                continue;
            }
            let h = a.hypot(b);
            let (cs, sn) = (a / h, b / h);
            dv[k - 1] = h;
            dv[k] = 0.0;
            for row in self.j.iter_mut().take(n) {
                let (x, y) = (row[k - 1], row[k]);
                row[k - 1] = cs * x + sn * y;
                row[k] = -sn * x + cs * y;
            }
        }
        for (i, row) in self.r.iter_mut().enumerate().take(q + 1) {
            row[q] = dv[i];
        }
        self.active[q] = p;
        self.u[q] = up;
        self.is_active[p] = true;
        self.q += 1;
    }

    /// Drops the active row at position `k`.
    fn drop(&mut self, n: usize, k: usize) {
        let q = self.q;
        self.is_active[self.active[k]] = false;
        // Remove R's column k; rows k.. are then upper Hessenberg.
        for row in self.r.iter_mut().take(q) {
            for col in k..q - 1 {
                row[col] = row[col + 1];
            }
            row[q - 1] = 0.0;
        }
        for col in k..q - 1 {
            let (a, b) = (self.r[col][col], self.r[col + 1][col]);
            if b == 0.0 {
                continue;
            }
            let h = a.hypot(b);
            let (cs, sn) = (a / h, b / h);
            for c2 in col..q - 1 {
                let (x, y) = (self.r[col][c2], self.r[col + 1][c2]);
                self.r[col][c2] = cs * x + sn * y;
                self.r[col + 1][c2] = -sn * x + cs * y;
            }
            self.r[col + 1][col] = 0.0;
            for row in self.j.iter_mut().take(n) {
                let (x, y) = (row[col], row[col + 1]);
                row[col] = cs * x + sn * y;
                row[col + 1] = -sn * x + cs * y;
            }
        }
        for i in k..q - 1 {
            self.active[i] = self.active[i + 1];
            self.u[i] = self.u[i + 1];
        }
        self.q -= 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Qp = DualActiveSet<4, 8>;

    fn pad<const K: usize>(v: &[f64]) -> [f64; K] {
        let mut out = [0.0; K];
        out[..v.len()].copy_from_slice(v);
        out
    }

    #[test]
    fn unconstrained_minimum_when_nothing_is_violated() {
        let g = [pad(&[2.0]), pad(&[0.0, 4.0]), [0.0; 4], [0.0; 4]];
        let a = pad(&[-2.0, -4.0]);
        let mut qp = Qp::default();
        let c = [[0.0; 4]; 8];
        let out = qp.solve(2, &g, &a, 0, &c, &[0.0; 8], 1e-12, 10);
        assert_eq!(out, Outcome::Solved);
        assert!((qp.x[0] - 1.0).abs() < 1e-14 && (qp.x[1] - 1.0).abs() < 1e-14);
        assert_eq!((qp.iterations, qp.q), (0, 0));
    }

    #[test]
    fn textbook_example() {
        // minimize ½x² + ½y² + x subject to x + 2y ≥ 1: (−0.6, 0.8), multiplier 0.4.
        let g = [pad(&[1.0]), pad(&[0.0, 1.0]), [0.0; 4], [0.0; 4]];
        let a = pad(&[1.0]);
        let mut c = [[0.0; 4]; 8];
        c[0] = pad(&[1.0, 2.0]);
        let d = pad(&[1.0]);
        let mut qp = Qp::default();
        assert_eq!(qp.solve(2, &g, &a, 1, &c, &d, 1e-12, 10), Outcome::Solved);
        assert!((qp.x[0] + 0.6).abs() < 1e-12 && (qp.x[1] - 0.8).abs() < 1e-12);
        assert_eq!(qp.q, 1);
        assert!((qp.u[0] - 0.4).abs() < 1e-12);
    }

    #[test]
    fn a_row_is_dropped_when_its_multiplier_would_turn_negative() {
        // minimize ½|x|² subject to 2x + 4y ≥ 4 and x ≥ 3. The first row is the most violated
        // at the origin and is added first; once x ≥ 3 is active it no longer binds and must
        // be dropped: the answer is (3, 0) with only the second row active.
        let g = [pad(&[1.0]), pad(&[0.0, 1.0]), [0.0; 4], [0.0; 4]];
        let mut c = [[0.0; 4]; 8];
        c[0] = pad(&[2.0, 4.0]);
        c[1] = pad(&[1.0, 0.0]);
        let d = pad(&[4.0, 3.0]);
        let mut qp = Qp::default();
        let out = qp.solve(2, &g, &[0.0; 4], 2, &c, &d, 1e-12, 10);
        assert_eq!(out, Outcome::Solved);
        assert!(
            (qp.x[0] - 3.0).abs() < 1e-12 && qp.x[1].abs() < 1e-12,
            "{:?}",
            qp.x
        );
        assert_eq!((qp.q, qp.active[0]), (1, 1));
        assert!((qp.u[0] - 3.0).abs() < 1e-12);
        assert!(
            qp.iterations >= 3,
            "added, added, dropped: {}",
            qp.iterations
        );
    }

    #[test]
    fn infeasible_rows_are_reported() {
        let g = [pad(&[1.0]), [0.0; 4], [0.0; 4], [0.0; 4]];
        let mut c = [[0.0; 4]; 8];
        c[0] = pad(&[1.0]);
        c[1] = pad(&[-1.0]);
        let d = pad(&[1.0, 0.0]); // x ≥ 1 and x ≤ 0
        let mut qp = Qp::default();
        let out = qp.solve(1, &g, &[0.0; 4], 2, &c, &d, 1e-12, 10);
        assert_eq!(out, Outcome::Infeasible);
    }

    #[test]
    fn indefinite_or_non_finite_data_is_a_numerical_error() {
        let mut qp = Qp::default();
        let c = [[0.0; 4]; 8];
        let g = [pad(&[-1.0]), [0.0; 4], [0.0; 4], [0.0; 4]];
        let out = qp.solve(1, &g, &[0.0; 4], 0, &c, &[0.0; 8], 1e-12, 10);
        assert_eq!(out, Outcome::NumericalError);
        let g = [pad(&[1.0]), [0.0; 4], [0.0; 4], [0.0; 4]];
        let out = qp.solve(1, &g, &pad(&[f64::NAN]), 0, &c, &[0.0; 8], 1e-12, 10);
        assert_eq!(out, Outcome::NumericalError);
    }

    #[test]
    fn the_iteration_limit_is_reported() {
        let g = [pad(&[1.0]), pad(&[0.0, 1.0]), [0.0; 4], [0.0; 4]];
        let a = pad(&[-2.0, 1.0]);
        let mut c = [[0.0; 4]; 8];
        c[0] = pad(&[0.0, 1.0]);
        c[1] = pad(&[-1.0, -1.0]);
        let d = pad(&[0.0, -1.0]);
        let mut qp = Qp::default();
        assert_eq!(
            qp.solve(2, &g, &a, 2, &c, &d, 1e-12, 1),
            Outcome::MaxIterations
        );
    }
}
