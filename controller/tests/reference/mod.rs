//! Dense reference implementation of the whole-body impulse controller (WBIC) task hierarchy,
//! LocoMan paper appendix B, eqs. (1)–(6).
//!
//! This module exists only to cross-check the production implementation in tests. It is written
//! independently of it, allocates freely (nalgebra `DMatrix` / `DVector`) and favours clarity over
//! speed: every formula below is implemented as written, with full `n × n` matrix products. The
//! two places where the *numerics* deliberately differ from the obvious transcription (not the
//! mathematics) are the SVD and the evaluation of `M‡`; both are explained below.
//!
//! # Notation
//!
//! `n` is the number of generalised velocities (tangent space), `A` the `n × n` joint-space mass
//! matrix (symmetric positive definite), `J_c` the stacked contact Jacobian (may have zero rows),
//! `J̇_c q̇` its drift term, and `J_i` / `J̇_i q̇` the Jacobian and drift of task `i`, tasks in
//! priority order `i = 1..n_tasks`.
//!
//! # Pseudo-inverses
//!
//! * `pinv(M)` (eq. 3): SVD `M = U Σ Vᵀ`; a singular value `σ_i` counts as zero when
//!   `σ_i ≤ max(rcond·σ_max, atol)`; `M† = V Σ† Uᵀ` with `Σ†_ii = 1/σ_i` for kept values and `0`
//!   otherwise. A matrix with zero rows (or zero columns) or an all-zero matrix gives the `n × m`
//!   zero matrix.
//!
//!   The SVD is computed here by a plain one-sided Jacobi iteration, *not* nalgebra's
//!   `svd(true, true)`: in nalgebra 0.33 that routine returns decompositions with
//!   `U Σ Vᵀ ≠ M` for a noticeable fraction of (nearly) rank-deficient matrices (for instance the
//!   all-ones 3 × 5 matrix, or most random 2 × 24 matrices whose two rows differ by 1e-7), which
//!   are exactly the matrices a task hierarchy produces. A reference must not inherit that.
//! * `dyn_pinv(M, A)` (eq. 4, dynamically consistent pseudo-inverse):
//!   `M‡ = A⁻¹ Mᵀ (M A⁻¹ Mᵀ)⁺`, where `(·)⁺` is the SVD pseudo-inverse of that symmetric matrix
//!   with the thresholds squared: `σ` is kept iff `σ > max(rcond²·σ_max, atol²)`. Equivalently,
//!   with `A = L Lᵀ`, `M‡ = L⁻ᵀ pinv(M L⁻ᵀ)` with the thresholds applied to the singular values
//!   of `M L⁻ᵀ` (whose squares are the singular values of `M A⁻¹ Mᵀ`).
//!
//!   This module evaluates the Cholesky form. The two are identical in exact arithmetic, but
//!   forming `M A⁻¹ Mᵀ` squares the condition number: a singular value that is exactly zero
//!   comes out as round-off of size `ε·‖M A⁻¹ Mᵀ‖` (≈ 1e-16 at unit scale), far *above* a squared threshold such
//!   as `atol² = 1e-18`, so the literal form inverts noise whenever `M` is partially rank
//!   deficient (a lower-priority task that partly conflicts with a higher one). The Cholesky form
//!   sees that singular value as `≈ 1e-16 ≪ atol` and cuts it, as intended.
//!
//! # Initial items (eq. 6)
//!
//! ```text
//! N_0     = I − J_c† J_c
//! N_0^dyn = I − J_c‡ J_c
//! Δq_0    = 0
//! q̄̇_0     = 0
//! q̄̈_0     = J_c‡ (−J̇_c q̇)
//! ```
//!
//! With no contact (`J_c` has zero rows) this gives `N_0 = N_0^dyn = I` and `q̄̈_0 = 0`.
//!
//! # Recursion (eqs. 1, 2, 5), for task `i = 1..n_tasks` in order
//!
//! ```text
//! J_{i|pre}     = J_i N_{i−1}
//! Δq_i          = Δq_{i−1} + J_{i|pre}† (pos_err_i − J_i Δq_{i−1})
//! q̄̇_i           = q̄̇_{i−1} + J_{i|pre}† (vel_des_i − J_i q̄̇_{i−1})
//! N_i           = N_{i−1} (I − J_{i|pre}† J_{i|pre})
//! J^dyn_{i|pre} = J_i N^dyn_{i−1}
//! q̄̈_i           = q̄̈_{i−1} + (J^dyn_{i|pre})‡ (acc_cmd_i − jdot_v_i − J_i q̄̈_{i−1})
//! N^dyn_i       = N^dyn_{i−1} (I − (J^dyn_{i|pre})‡ J^dyn_{i|pre})
//! ```
//!
//! where `pos_err_i = x̄_i − x_i`, `vel_des_i = x̄̇_i` and `acc_cmd_i = ẍ_cmd` of eq. (2) (already
//! computed by the caller). The results are `Δq = Δq_{n_tasks}` (so `q̄ = q ⊕ Δq`),
//! `q̄̇ = q̄̇_{n_tasks}` and `q̄̈ = q̄̈_{n_tasks}`.
//!
//! # Product form of the null-space projectors
//!
//! The projectors are accumulated in the *product form* `N_i = N_{i−1} (I − J_{i|pre}† J_{i|pre})`
//! (and likewise for the dynamically consistent ones). This makes every projector `N_i` the
//! null-space projector of *all* tasks so far, contact included: `J_k N_i = 0` for every
//! `k ≤ i` (and `J_c N_i = 0`), so a lower-priority task can never disturb a higher-priority one.
//! The paper prints the projected Jacobian as `J_{i|i−1} = J_i (I − J_{i−1}† J_{i−1})`, which uses
//! only the immediately preceding task; for the first task (whose predecessor is the contact
//! constraint, `N_0 = I − J_c† J_c`) that coincides exactly with `J_{1|pre} = J_1 N_0` used here.
//! For later tasks the product form is the one that keeps the whole hierarchy strict.
#![allow(dead_code)]

use nalgebra::{DMatrix, DVector};

/// One task of the hierarchy, in priority order.
#[derive(Debug, Clone)]
pub struct RefTask {
    /// `m × n` task Jacobian `J_i`.
    pub jacobian: DMatrix<f64>,
    /// `m`, drift term `J̇_i q̇`.
    pub jdot_v: DVector<f64>,
    /// `m`, position error `x̄ − x` used in the kinematic line of eq. (1).
    pub pos_err: DVector<f64>,
    /// `m`, desired task velocity `x̄̇`.
    pub vel_des: DVector<f64>,
    /// `m`, commanded task acceleration `ẍ_cmd` of eq. (2), already computed by the caller.
    pub acc_cmd: DVector<f64>,
}

/// Result of [`hierarchy`].
#[derive(Debug, Clone)]
pub struct RefResult {
    /// `n`, `Δq = q̄_n − q` (tangent space).
    pub delta_q: DVector<f64>,
    /// `n`, `q̄̇_n`.
    pub qd: DVector<f64>,
    /// `n`, `q̄̈_n`.
    pub qdd: DVector<f64>,
    /// `N_0, N_1, …, N_{n_tasks}`: kinematic null-space projectors after each level.
    pub null_kin: Vec<DMatrix<f64>>,
    /// `N_0^dyn, N_1^dyn, …, N_{n_tasks}^dyn`: dynamically consistent projectors after each level.
    pub null_dyn: Vec<DMatrix<f64>>,
}

/// Thin singular value decomposition `M = U Σ Vᵀ` of an `r × c` matrix, `k = min(r, c)`.
///
/// `u` is `r × k`, `sigma` has `k` entries (unsorted, all `≥ 0`), `v` is `c × k`. A column of
/// `u` whose singular value is exactly zero is left zero (it never contributes to anything).
struct Svd {
    u: DMatrix<f64>,
    sigma: DVector<f64>,
    v: DMatrix<f64>,
}

/// One-sided (Hestenes) Jacobi SVD of a matrix with at least as many rows as columns.
///
/// Plane rotations `V` are applied to the columns of `G = M` until every pair of columns is
/// orthogonal (to working precision); then `M V = G = U Σ` with `σ_j = ‖g_j‖` and
/// `u_j = g_j / σ_j`. This is slow but simple and accurate, also for (nearly) rank-deficient
/// matrices, which nalgebra 0.33's `svd(true, true)` gets wrong surprisingly often (e.g. it returns
/// `U Σ Vᵀ ≠ M` for the all-ones 3 × 5 matrix and for most random 2 × 24 matrices with two nearly
/// equal rows).
fn jacobi_svd_tall(m: &DMatrix<f64>) -> Svd {
    let (rows, cols) = m.shape();
    assert!(rows >= cols, "jacobi_svd_tall needs rows >= cols");
    let mut g = m.clone();
    let mut v = DMatrix::<f64>::identity(cols, cols);
    // A pair is orthogonal when |g_iᵀg_j| ≤ tol·‖g_i‖‖g_j‖. A column whose norm is below
    // ε·‖M‖_F is zero to working precision: rotating it against the others only shuffles
    // round-off (and can keep the iteration from terminating), so such pairs are skipped.
    let tol = f64::EPSILON * rows as f64;
    let negligible = (f64::EPSILON * m.norm()).powi(2);

    const MAX_SWEEPS: usize = 100;
    let mut converged = false;
    for _sweep in 0..MAX_SWEEPS {
        let mut rotated = false;
        for i in 0..cols {
            for j in (i + 1)..cols {
                let alpha = g.column(i).norm_squared();
                let beta = g.column(j).norm_squared();
                let gamma = g.column(i).dot(&g.column(j));
                if alpha <= negligible
                    || beta <= negligible
                    || gamma.abs() <= tol * (alpha * beta).sqrt()
                {
                    continue;
                }
                rotated = true;
                // Rotation [[c, s], [−s, c]] that makes columns i and j orthogonal:
                // t = s / c is the smaller root of t² + 2ζt − 1 = 0, ζ = (β − α) / (2γ).
                let zeta = (beta - alpha) / (2.0 * gamma);
                let sign = if zeta >= 0.0 { 1.0 } else { -1.0 };
                let t = sign / (zeta.abs() + zeta.hypot(1.0));
                let c = 1.0 / t.hypot(1.0);
                let s = c * t;
                for r in 0..rows {
                    let (gi, gj) = (g[(r, i)], g[(r, j)]);
                    g[(r, i)] = c * gi - s * gj;
                    g[(r, j)] = s * gi + c * gj;
                }
                for r in 0..cols {
                    let (vi, vj) = (v[(r, i)], v[(r, j)]);
                    v[(r, i)] = c * vi - s * vj;
                    v[(r, j)] = s * vi + c * vj;
                }
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    assert!(
        converged,
        "Jacobi SVD did not converge in {MAX_SWEEPS} sweeps"
    );

    let mut sigma = DVector::<f64>::zeros(cols);
    let mut u = DMatrix::<f64>::zeros(rows, cols);
    for j in 0..cols {
        sigma[j] = g.column(j).norm();
        if sigma[j] > 0.0 {
            u.set_column(j, &(g.column(j) / sigma[j]));
        }
    }
    Svd { u, sigma, v }
}

/// Thin SVD of any non-empty matrix (wide matrices via their transpose:
/// `Mᵀ = U' Σ V'ᵀ` ⇔ `M = V' Σ U'ᵀ`).
fn svd(m: &DMatrix<f64>) -> Svd {
    if m.nrows() >= m.ncols() {
        jacobi_svd_tall(m)
    } else {
        let t = jacobi_svd_tall(&m.transpose());
        Svd {
            u: t.v,
            sigma: t.sigma,
            v: t.u,
        }
    }
}

/// SVD pseudo-inverse (eq. 3). Singular values `σ ≤ max(rcond·σ_max, atol)` are treated as zero.
/// Returns the `ncols × nrows` matrix `M†`.
pub fn pinv(m: &DMatrix<f64>, rcond: f64, atol: f64) -> DMatrix<f64> {
    let (rows, cols) = m.shape();
    if rows == 0 || cols == 0 || m.iter().all(|&x| x == 0.0) {
        return DMatrix::zeros(cols, rows);
    }

    let Svd { u, sigma, v } = svd(m);
    let sigma_max = sigma.iter().cloned().fold(0.0_f64, f64::max);
    let threshold = (rcond * sigma_max).max(atol);

    // Σ† as a k × k diagonal matrix, k = min(rows, cols).
    let k = sigma.len();
    let mut sigma_pinv = DMatrix::<f64>::zeros(k, k);
    for i in 0..k {
        if sigma[i] > threshold {
            sigma_pinv[(i, i)] = 1.0 / sigma[i];
        }
    }

    // M† = V Σ† Uᵀ.
    v * sigma_pinv * u.transpose()
}

/// Dynamically consistent pseudo-inverse (eq. 4): `M‡ = A⁻¹ Mᵀ (M A⁻¹ Mᵀ)⁺`, with the
/// thresholds of `(·)⁺` squared. Returns the `ncols × nrows` matrix.
///
/// Computed in the equivalent Cholesky form `M‡ = L⁻ᵀ pinv(M L⁻ᵀ)` with `A = L Lᵀ` (see the
/// module documentation for why): `W = M L⁻ᵀ` has `W Wᵀ = M A⁻¹ Mᵀ`, so the singular values of
/// `M A⁻¹ Mᵀ` are the squares of those of `W`, the squared-threshold rule on the former is the
/// plain rule on the latter, and `L⁻ᵀ W† = L⁻ᵀ Wᵀ (W Wᵀ)⁺ = A⁻¹ Mᵀ (M A⁻¹ Mᵀ)⁺`.
pub fn dyn_pinv(m: &DMatrix<f64>, mass: &DMatrix<f64>, rcond: f64, atol: f64) -> DMatrix<f64> {
    let (rows, cols) = m.shape();
    assert!(mass.is_square(), "mass matrix must be square");
    assert_eq!(
        mass.nrows(),
        cols,
        "mass matrix size must match the columns of M"
    );
    if rows == 0 || cols == 0 {
        return DMatrix::zeros(cols, rows);
    }

    let l = mass
        .clone()
        .cholesky()
        .expect("mass matrix must be symmetric positive definite")
        .l();
    let l_inv = l
        .solve_lower_triangular(&DMatrix::identity(cols, cols))
        .expect("Cholesky factor of an SPD matrix is invertible");
    let l_inv_t = l_inv.transpose();
    let w = m * &l_inv_t;
    l_inv_t * pinv(&w, rcond, atol)
}

/// The full WBIC task hierarchy of eqs. (1)–(6); see the module documentation.
pub fn hierarchy(
    mass: &DMatrix<f64>,
    contact_jacobian: &DMatrix<f64>,
    contact_jdot_v: &DVector<f64>,
    tasks: &[RefTask],
    rcond: f64,
    atol: f64,
) -> RefResult {
    let n = mass.nrows();
    assert!(mass.is_square(), "mass matrix must be square");
    assert_eq!(
        contact_jacobian.ncols(),
        n,
        "contact Jacobian must have n columns"
    );
    assert_eq!(
        contact_jacobian.nrows(),
        contact_jdot_v.len(),
        "contact drift must have one entry per contact row"
    );
    let identity = DMatrix::<f64>::identity(n, n);

    // Initial items (eq. 6).
    let (n_prev, n_dyn_prev, qdd_prev) = if contact_jacobian.nrows() == 0 {
        (identity.clone(), identity.clone(), DVector::<f64>::zeros(n))
    } else {
        let jc = contact_jacobian;
        let jc_pinv = pinv(jc, rcond, atol);
        let jc_dyn_pinv = dyn_pinv(jc, mass, rcond, atol);
        let n0 = &identity - &jc_pinv * jc;
        let n0_dyn = &identity - &jc_dyn_pinv * jc;
        let qdd0 = &jc_dyn_pinv * (-contact_jdot_v);
        (n0, n0_dyn, qdd0)
    };

    let mut null_kin = vec![n_prev];
    let mut null_dyn = vec![n_dyn_prev];
    let mut delta_q = DVector::<f64>::zeros(n);
    let mut qd = DVector::<f64>::zeros(n);
    let mut qdd = qdd_prev;

    for (index, task) in tasks.iter().enumerate() {
        let j = &task.jacobian;
        let m = j.nrows();
        assert_eq!(j.ncols(), n, "task {index}: Jacobian must have n columns");
        assert_eq!(task.jdot_v.len(), m, "task {index}: jdot_v length");
        assert_eq!(task.pos_err.len(), m, "task {index}: pos_err length");
        assert_eq!(task.vel_des.len(), m, "task {index}: vel_des length");
        assert_eq!(task.acc_cmd.len(), m, "task {index}: acc_cmd length");

        let n_km1 = null_kin.last().expect("N_0 is always present").clone();
        let n_dyn_km1 = null_dyn.last().expect("N_0^dyn is always present").clone();

        // Kinematic level (eq. 1).
        let j_pre = j * &n_km1;
        let j_pre_pinv = pinv(&j_pre, rcond, atol);
        delta_q = &delta_q + &j_pre_pinv * (&task.pos_err - j * &delta_q);
        qd = &qd + &j_pre_pinv * (&task.vel_des - j * &qd);
        let n_k = &n_km1 * (&identity - &j_pre_pinv * &j_pre);

        // Dynamic level (eq. 2).
        let j_dyn_pre = j * &n_dyn_km1;
        let j_dyn_pre_pinv = dyn_pinv(&j_dyn_pre, mass, rcond, atol);
        qdd = &qdd + &j_dyn_pre_pinv * (&task.acc_cmd - &task.jdot_v - j * &qdd);
        let n_dyn_k = &n_dyn_km1 * (&identity - &j_dyn_pre_pinv * &j_dyn_pre);

        null_kin.push(n_k);
        null_dyn.push(n_dyn_k);
    }

    RefResult {
        delta_q,
        qd,
        qdd,
        null_kin,
        null_dyn,
    }
}
