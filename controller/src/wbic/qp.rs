//! The contact-force QP of appendix eq. (7) on one persistent clarabel solver.
//!
//! Variables `x = (δ_t, f_1 … f_n)`: the six floating-base acceleration relaxations (linear in
//! the world, angular in the base frame, like `v`) and three world-frame force components per
//! contact point: the four feet (FR, FL, RR, RL), and for a kneeling robot the two rear knee
//! pads after them. The layout is fixed for all `n` points so that the sparsity pattern never
//! changes and the solver is only ever updated:
//!
//! - objective `½xᵀPx` with `P = 2·diag(Q2, Q1·I₁₂)` (eq. 7's `fᵀQ1f + δᵀQ2δ`);
//! - six equality rows, the floating-base part of the dynamics:
//!   `A_ff δ − (J_cᵀ)_f f = −(A q̄̈ + b + g)_f`, where `A q̄̈` uses the whole mass matrix, so the
//!   base–joint coupling is in;
//! - six inequality rows per point: `fz ≥ fz_min`, `μfz ± fx ≥ 0`, `μfz ± fy ≥ 0` (the friction
//!   pyramid `W f ≥ 0`, flat ground with normal +z) and `fz ≤ fz_max`.
//!
//! A point that is not in contact keeps its variables, but its columns in the equality rows are
//! zero, so its force cannot act; it is reported as exactly zero.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Matrix6, SMatrix, Vector6};

use super::config::QpConfig;
use super::linalg::CONTACT_ROWS;

/// Most contact points a QP may have: four feet and two knee pads.
pub const MAX_CONTACTS: usize = 6;
const MAX_NX: usize = 6 + 3 * MAX_CONTACTS;
const NEQ: usize = 6;
const ROWS_PER_FOOT: usize = 6;

/// How the QP of one tick ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to the configured tolerance.
    Solved,
    /// Solved to clarabel's reduced accuracy; the forces are used.
    AlmostSolved,
    /// No point in contact: nothing to solve.
    NotRun,
    /// The iteration or time limit was reached.
    MaxIterations,
    /// Reported infeasible (cannot happen with the relaxation free; kept for completeness).
    Infeasible,
    /// Numerical trouble or lack of progress in the solver.
    NumericalError,
}

impl QpStatus {
    /// Whether the forces came out of this solve.
    pub fn is_solution(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
    }

    fn of(s: SolverStatus) -> QpStatus {
        match s {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => QpStatus::Infeasible,
            _ => QpStatus::NumericalError,
        }
    }
}

/// The persistent QP.
pub struct ContactQp {
    solver: DefaultSolver<f64>,
    /// Contact points (4 or [`MAX_CONTACTS`]) and variables (`6 + 3n`).
    contacts: usize,
    nx: usize,
    /// Nonzero values of the constraint matrix, in the solver's (column-major) order.
    a_values: Vec<f64>,
    /// Index into `a_values` of equality entry (row, column).
    eq_index: [[usize; MAX_NX]; NEQ],
    b: Vec<f64>,
    fz_min: f64,
    fz_max: f64,
    /// Fraction of `fz_max` each foot may carry this tick ([`ContactQp::set_load_limit`]).
    load_limit: [f64; 4],
    /// Forces of the last solve, world frame, per point (the first `contacts` are used).
    pub forces: [[f64; 3]; MAX_CONTACTS],
    /// Relaxation of the last solve.
    pub delta: Vector6<f64>,
    pub status: QpStatus,
    pub iterations: u32,
}

impl std::fmt::Debug for ContactQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactQp")
            .field("forces", &self.forces)
            .field("delta", &self.delta)
            .field("status", &self.status)
            .field("iterations", &self.iterations)
            .finish_non_exhaustive()
    }
}

impl ContactQp {
    /// Sets the solver up for `contacts` points (4 feet, or [`MAX_CONTACTS`] with the knee
    /// pads). Its scaling (equilibration) is computed once from this first data, so pass a
    /// representative state: the floating-base block of the mass matrix and the base rows of
    /// the transposed contact Jacobian of a standing robot (the first `3 × contacts` columns),
    /// and its gravity force.
    pub fn new(
        cfg: &QpConfig,
        contacts: usize,
        a_ff: &Matrix6<f64>,
        jt_f: &SMatrix<f64, 6, CONTACT_ROWS>,
        h_f: &Vector6<f64>,
    ) -> Result<ContactQp, String> {
        if !(1..=MAX_CONTACTS).contains(&contacts) {
            return Err(format!("{contacts} contact points; 1 to {MAX_CONTACTS}"));
        }
        let nx = 6 + 3 * contacts;
        let nrows = NEQ + contacts * ROWS_PER_FOOT;
        // P: diagonal, upper triangle.
        let mut p_diag = vec![0.0; nx];
        for (k, w) in cfg.relaxation_weight.iter().enumerate() {
            p_diag[k] = 2.0 * w;
        }
        for d in p_diag.iter_mut().skip(6) {
            *d = 2.0 * cfg.force_weight;
        }
        let p = CscMatrix::new(nx, nx, (0..=nx).collect(), (0..nx).collect(), p_diag);

        // A: column by column.
        let mu = cfg.friction_coefficient;
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        let mut eq_index = [[0usize; MAX_NX]; NEQ];
        for c in 0..nx {
            for (r, idx) in eq_index.iter_mut().enumerate() {
                idx[c] = nzval.len();
                rowval.push(r);
                nzval.push(if c < 6 {
                    a_ff[(r, c)]
                } else {
                    -jt_f[(r, c - 6)]
                });
            }
            if c >= 6 {
                let foot = (c - 6) / 3;
                let base = NEQ + ROWS_PER_FOOT * foot;
                let entries: &[(usize, f64)] = match (c - 6) % 3 {
                    0 => &[(1, 1.0), (2, -1.0)],
                    1 => &[(3, 1.0), (4, -1.0)],
                    _ => &[(0, -1.0), (1, -mu), (2, -mu), (3, -mu), (4, -mu), (5, 1.0)],
                };
                for &(r, v) in entries {
                    rowval.push(base + r);
                    nzval.push(v);
                }
            }
            colptr.push(nzval.len());
        }
        let a = CscMatrix::new(nrows, nx, colptr, rowval, nzval.clone());
        let mut b = vec![0.0; nrows];
        for r in 0..NEQ {
            b[r] = -h_f[r];
        }
        for foot in 0..contacts {
            let base = NEQ + ROWS_PER_FOOT * foot;
            b[base] = -cfg.fz_min;
            b[base + 5] = cfg.fz_max;
        }
        let cones = [
            SupportedConeT::ZeroConeT(NEQ),
            SupportedConeT::NonnegativeConeT(contacts * ROWS_PER_FOOT),
        ];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(cfg.max_iterations)
            .tol_gap_abs(cfg.tolerance)
            .tol_gap_rel(cfg.tolerance)
            .tol_feas(cfg.tolerance)
            .tol_ktratio(cfg.tolerance.sqrt().min(1e-4))
            .iterative_refinement_enable(false)
            .build()
            .map_err(|e| format!("clarabel settings: {e}"))?;
        let zero_q = vec![0.0; nx];
        let mut solver = DefaultSolver::new(&p, &zero_q, &a, &b, &cones, settings)
            .map_err(|e| format!("clarabel setup: {e}"))?;
        // clarabel resets its root "solve" timer at the start of every solve, which drops the
        // nested timer maps it then builds again: one heap allocation per solve. Opening a
        // timer of our own that is never closed nests every solve's timers under it, where
        // nothing resets them, so after the first solve the maps are reused and a solve
        // allocates nothing. (The solver's reported solve time then reads 0; it is not used.)
        if let Some(timers) = solver.timers.as_mut() {
            timers.start_as_current("locoman-wbic");
        }
        Ok(ContactQp {
            solver,
            contacts,
            nx,
            a_values: nzval,
            eq_index,
            b,
            fz_min: cfg.fz_min,
            fz_max: cfg.fz_max,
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

    /// Changes the solver's iteration limit (not for the control loop: it clones the settings).
    pub fn set_max_iterations(&mut self, max_iterations: u32) -> Result<(), String> {
        let mut settings = self.solver.settings().clone();
        settings.max_iter = max_iterations;
        self.solver
            .update_settings(settings)
            .map_err(|e| format!("clarabel settings: {e}"))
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
        let stance = &stance[..self.contacts];
        if !stance.iter().any(|&s| s) {
            self.status = QpStatus::NotRun;
            self.iterations = 0;
            return self.status;
        }
        for r in 0..NEQ {
            for c in 0..self.nx {
                let v = if c < 6 {
                    a_ff[(r, c)]
                } else if stance[(c - 6) / 3] {
                    -jt_f[(r, c - 6)]
                } else {
                    0.0
                };
                self.a_values[self.eq_index[r][c]] = v;
            }
            self.b[r] = -h_f[r];
        }
        // A swing foot's force is free of the dynamics and pulled to zero by Q1. At zero, the
        // apex of its pyramid, all five cone rows would be active, a degenerate vertex that
        // costs the interior-point method extra iterations; widening its rows by 1 N makes
        // zero an interior point. (Its value is discarded either way.)
        for (foot, &down) in stance.iter().enumerate() {
            let base = NEQ + ROWS_PER_FOOT * foot;
            let (lower, cone) = if down {
                (-self.fz_min, 0.0)
            } else {
                (1.0, 1.0)
            };
            self.b[base] = lower;
            for r in 1..5 {
                self.b[base + r] = cone;
            }
            let limit = self.load_limit.get(foot).copied().unwrap_or(1.0);
            let cap = self.fz_max * limit;
            self.b[base + 5] = cap.max(self.fz_min + 1.0);
        }
        // Updates cannot fail: the pattern and sizes are the ones the solver was built with,
        // and presolve and zero dropping are off.
        let updated =
            self.solver.update_A(&self.a_values).is_ok() && self.solver.update_b(&self.b).is_ok();
        if !updated {
            self.status = QpStatus::NumericalError;
            return self.status;
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        self.iterations = sol.iterations;
        let status = QpStatus::of(sol.status);
        if status.is_solution() && sol.x.iter().all(|x| x.is_finite()) {
            for k in 0..6 {
                self.delta[k] = sol.x[k];
            }
            for (foot, f) in self.forces.iter_mut().enumerate() {
                for (a, fa) in f.iter_mut().enumerate() {
                    *fa = if stance.get(foot) == Some(&true) {
                        sol.x[6 + 3 * foot + a]
                    } else {
                        0.0
                    };
                }
            }
            self.status = status;
        } else {
            self.status = if status.is_solution() {
                QpStatus::NumericalError
            } else {
                status
            };
        }
        self.status
    }
}
