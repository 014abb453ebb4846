//! The contact-force QP of appendix eq. (7), solved densely by the dual active-set method
//! ([`super::active_set`]).
//!
//! Eq. (7)'s variables are the six floating-base acceleration relaxations `δ` (linear in the
//! world, angular in the base frame, like `v`) and three world-frame force components per
//! contact point in stance: the four feet (FR, FL, RR, RL), and for a kneeling robot the two
//! rear knee pads after them. Its six equality rows are the floating-base part of the dynamics,
//! `A_ff δ − (J_cᵀ)_f f = −(A q̄̈ + b + g)_f`, where `A q̄̈` uses the whole mass matrix, so the
//! base–joint coupling is in. `A_ff` is positive definite, so they give `δ` in closed form:
//!
//! ```text
//! δ = M f − e,   M = A_ff⁻¹ (J_cᵀ)_f,   e = A_ff⁻¹ (A q̄̈ + b + g)_f
//! ```
//!
//! and the program becomes one in the forces alone, with `Q1 = force_weight·I` and
//! `Q2 = diag(relaxation_weight)`:
//!
//! ```text
//! minimize fᵀQ1f + (Mf − e)ᵀQ2(Mf − e)
//! subject to, per point, fz ≥ fz_min, μfz ± fx ≥ 0, μfz ± fy ≥ 0 (the friction pyramid
//! W f ≥ 0, flat ground with normal +z) and fz ≤ fz_max
//! ```
//!
//! that is `½fᵀGf + aᵀf` with `G = 2(Q1 + MᵀQ2M)` and `a = −2MᵀQ2e`. A point that is not in
//! contact has no variables; its force is exactly zero.

use nalgebra::{Matrix6, SMatrix, Vector6};

use super::active_set::{DualActiveSet, Outcome};
use super::config::QpConfig;
use super::linalg::CONTACT_ROWS;

/// Most contact points a QP may have: four feet and two knee pads.
pub const MAX_CONTACTS: usize = 6;
const MAX_NF: usize = 3 * MAX_CONTACTS;
const ROWS_PER_POINT: usize = 6;
const MAX_ROWS: usize = ROWS_PER_POINT * MAX_CONTACTS;

/// How the QP of one tick ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved: no force constraint violated by more than the tolerance.
    Solved,
    /// No point in contact: nothing to solve.
    NotRun,
    /// The iteration limit was reached.
    MaxIterations,
    /// Reported infeasible (cannot happen: the pyramid's apex above `fz_min` is always
    /// feasible; kept for completeness).
    Infeasible,
    /// `A_ff` or the reduced Hessian not positive definite, or non-finite data.
    NumericalError,
}

impl QpStatus {
    /// Whether the forces came out of this solve.
    pub fn is_solution(self) -> bool {
        self == QpStatus::Solved
    }
}

/// The QP and its work space (sized at construction; [`ContactQp::solve`] does not allocate).
#[derive(Debug, Clone)]
pub struct ContactQp {
    solver: DualActiveSet<MAX_NF, MAX_ROWS>,
    g: [[f64; MAX_NF]; MAX_NF],
    lin: [f64; MAX_NF],
    rows: [[f64; MAX_NF]; MAX_ROWS],
    bounds: [f64; MAX_ROWS],
    /// Contact points read from the stance flags (4 or [`MAX_CONTACTS`]).
    contacts: usize,
    force_weight: f64,
    relaxation_weight: [f64; 6],
    mu: f64,
    fz_min: f64,
    fz_max: f64,
    tolerance: f64,
    max_iterations: u32,
    /// Fraction of `fz_max` each foot may carry this tick ([`ContactQp::set_load_limit`]).
    load_limit: [f64; 4],
    /// Forces of the last solve, world frame, per point (the first `contacts` are used).
    pub forces: [[f64; 3]; MAX_CONTACTS],
    /// Relaxation of the last solve.
    pub delta: Vector6<f64>,
    pub status: QpStatus,
    /// Rows added to or dropped from the active set in the last solve.
    pub iterations: u32,
}

impl ContactQp {
    /// A QP for `contacts` points (4 feet, or [`MAX_CONTACTS`] with the knee pads).
    pub fn new(cfg: &QpConfig, contacts: usize) -> Result<ContactQp, String> {
        if !(1..=MAX_CONTACTS).contains(&contacts) {
            return Err(format!("{contacts} contact points; 1 to {MAX_CONTACTS}"));
        }
        Ok(ContactQp {
            solver: DualActiveSet::default(),
            g: [[0.0; MAX_NF]; MAX_NF],
            lin: [0.0; MAX_NF],
            rows: [[0.0; MAX_NF]; MAX_ROWS],
            bounds: [0.0; MAX_ROWS],
            contacts,
            force_weight: cfg.force_weight,
            relaxation_weight: cfg.relaxation_weight,
            mu: cfg.friction_coefficient,
            fz_min: cfg.fz_min,
            fz_max: cfg.fz_max,
            tolerance: cfg.tolerance,
            max_iterations: cfg.max_iterations,
            load_limit: [1.0; 4],
            forces: [[0.0; 3]; MAX_CONTACTS],
            delta: Vector6::zeros(),
            status: QpStatus::NotRun,
            iterations: 0,
        })
    }

    /// Limits each stance foot's normal force to `fraction × fz_max` (clamped to 0..1, at least
    /// 1 N above `fz_min`) from the next solve on. A gait ramps it up after touch-down and down
    /// before lift-off, so that the load moves between feet over a few ticks instead of in one.
    pub fn set_load_limit(&mut self, fraction: [f64; 4]) {
        self.load_limit = fraction.map(|f| {
            if f.is_finite() {
                f.clamp(0.0, 1.0)
            } else {
                1.0
            }
        });
    }

    /// Changes the solver's iteration limit (a limit too small to converge exercises the
    /// WBIC's fallback).
    pub fn set_max_iterations(&mut self, max_iterations: u32) {
        self.max_iterations = max_iterations;
    }

    /// The contact points this QP was set up for.
    pub fn contacts(&self) -> usize {
        self.contacts
    }

    /// Solves eq. (7) for this tick. `a_ff` is the floating-base block of `A`, `jt_f` the base
    /// rows of `J_cᵀ` for every point (columns of points not in `stance` are ignored), `h_f` the
    /// base rows of `A q̄̈ + b + g`, `stance` which points are in contact (the first
    /// [`Self::contacts`] are read). On success the forces and relaxation are in `self`; on
    /// failure they are left as they were and the status says why.
    pub fn solve(
        &mut self,
        a_ff: &Matrix6<f64>,
        jt_f: &SMatrix<f64, 6, CONTACT_ROWS>,
        h_f: &Vector6<f64>,
        stance: &[bool; MAX_CONTACTS],
    ) -> QpStatus {
        self.iterations = 0;
        let mut points = [0usize; MAX_CONTACTS];
        let mut k = 0;
        for (p, _) in stance[..self.contacts]
            .iter()
            .enumerate()
            .filter(|(_, s)| **s)
        {
            points[k] = p;
            k += 1;
        }
        let points = &points[..k];
        if points.is_empty() {
            self.status = QpStatus::NotRun;
            return self.status;
        }
        let Some(chol) = a_ff.cholesky() else {
            self.status = QpStatus::NumericalError;
            return self.status;
        };
        // M and e.
        let n = 3 * points.len();
        let mut m = SMatrix::<f64, 6, MAX_NF>::zeros();
        for (i, &p) in points.iter().enumerate() {
            for a in 0..3 {
                let col: Vector6<f64> = chol.solve(&jt_f.fixed_columns::<1>(3 * p + a));
                m.set_column(3 * i + a, &col);
            }
        }
        let e = chol.solve(h_f);
        // G = 2(Q1 + MᵀQ2M), a = −2MᵀQ2e.
        let q2 = &self.relaxation_weight;
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = (0..6).map(|r| m[(r, i)] * q2[r] * m[(r, j)]).sum();
                self.g[i][j] = 2.0 * s;
                self.g[j][i] = 2.0 * s;
            }
            self.g[i][i] += 2.0 * self.force_weight;
            self.lin[i] = -2.0 * (0..6).map(|r| m[(r, i)] * q2[r] * e[r]).sum::<f64>();
        }
        // Per point: fz ≥ fz_min, μfz − fx ≥ 0, μfz + fx ≥ 0, μfz − fy ≥ 0, μfz + fy ≥ 0,
        // −fz ≥ −cap.
        let mu = self.mu;
        for (i, &p) in points.iter().enumerate() {
            let limit = self.load_limit.get(p).copied().unwrap_or(1.0);
            let cap = (self.fz_max * limit).max(self.fz_min + 1.0);
            let (x, y, z) = (3 * i, 3 * i + 1, 3 * i + 2);
            let block: [(&[(usize, f64)], f64); ROWS_PER_POINT] = [
                (&[(z, 1.0)], self.fz_min),
                (&[(z, mu), (x, -1.0)], 0.0),
                (&[(z, mu), (x, 1.0)], 0.0),
                (&[(z, mu), (y, -1.0)], 0.0),
                (&[(z, mu), (y, 1.0)], 0.0),
                (&[(z, -1.0)], -cap),
            ];
            for (r, (entries, bound)) in block.iter().enumerate() {
                let row = &mut self.rows[ROWS_PER_POINT * i + r];
                row.fill(0.0);
                for &(col, v) in entries.iter() {
                    row[col] = v;
                }
                self.bounds[ROWS_PER_POINT * i + r] = *bound;
            }
        }
        let outcome = self.solver.solve(
            n,
            &self.g,
            &self.lin,
            ROWS_PER_POINT * points.len(),
            &self.rows,
            &self.bounds,
            self.tolerance,
            self.max_iterations,
        );
        self.iterations = self.solver.iterations;
        let x = &self.solver.x;
        self.status = match outcome {
            Outcome::Solved if x[..n].iter().all(|v| v.is_finite()) => QpStatus::Solved,
            Outcome::Solved | Outcome::NumericalError => QpStatus::NumericalError,
            Outcome::MaxIterations => QpStatus::MaxIterations,
            Outcome::Infeasible => QpStatus::Infeasible,
        };
        if self.status != QpStatus::Solved {
            return self.status;
        }
        self.forces = [[0.0; 3]; MAX_CONTACTS];
        for (i, &p) in points.iter().enumerate() {
            self.forces[p] = [x[3 * i], x[3 * i + 1], x[3 * i + 2]];
        }
        self.delta = -e;
        for (col, xv) in x[..n].iter().enumerate() {
            self.delta += m.column(col) * *xv;
        }
        self.status
    }
}
