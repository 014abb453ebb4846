//! Prioritized task resolution, appendix eqs. (1), (5), (6): desired positions and velocities
//! kinematically (SVD pseudo-inverse), desired accelerations dynamically (dynamically
//! consistent pseudo-inverse), each task in the null space of the contact constraint and of
//! every task above it.

use nalgebra::{SMatrix, SVector, Vector3};

use super::linalg::{
    dyn_pinv12, dyn_pinv18, dyn_pinv3, pinv12, pinv18, pinv3, MassFactor, MatN, PinvTolerance,
    CONTACT_ROWS, NV,
};

/// One task as the hierarchy sees it: its Jacobian rows and the task-space quantities of
/// eq. (1), all in the frame of the Jacobian (world-aligned for frames, joint space for posture).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRows {
    /// `J_i`, 3 × nv.
    pub jacobian: SMatrix<f64, 3, NV>,
    /// `J̇_i q̇`.
    pub jdot_v: Vector3<f64>,
    /// `x̄_i − x_i` (for an orientation, the rotation vector of `R̄ Rᵀ`).
    pub pos_err: Vector3<f64>,
    /// `x̄̇_i`.
    pub vel_des: Vector3<f64>,
    /// `ẍ_i^cmd` of eq. (2).
    pub acc_cmd: Vector3<f64>,
}

impl Default for TaskRows {
    fn default() -> TaskRows {
        TaskRows {
            jacobian: SMatrix::zeros(),
            jdot_v: Vector3::zeros(),
            pos_err: Vector3::zeros(),
            vel_des: Vector3::zeros(),
            acc_cmd: Vector3::zeros(),
        }
    }
}

/// Workspace and results of the hierarchy (sized at construction; [`Hierarchy::solve`] does not
/// allocate).
#[derive(Debug, Clone)]
pub struct Hierarchy {
    /// `Δq = q̄ − q` in the tangent space (base linear in the world, base angular in the base
    /// frame, then joints).
    pub delta_q: SVector<f64, NV>,
    /// `q̄̇`.
    pub qd: SVector<f64, NV>,
    /// `q̄̈`.
    pub qdd: SVector<f64, NV>,
    /// Rank of each task's projected Jacobian `J_{i|pre}` (kinematic), in task order; a rank
    /// below 3 means the task conflicts with higher ones or is singular.
    pub ranks: [u8; MAX_TASKS],
    /// Rank of the contact Jacobian.
    pub contact_rank: usize,
    n: Box<MatN>,
    n_dyn: Box<MatN>,
    /// The contact pseudo-inverses' workspace: 12 rows (feet only), or all of them when a knee
    /// pad is in contact.
    contact_pinv12: Box<SMatrix<f64, NV, 12>>,
    contact_aux12: Box<SMatrix<f64, NV, 12>>,
    contact_pinv: Box<SMatrix<f64, NV, CONTACT_ROWS>>,
    contact_aux: Box<SMatrix<f64, NV, CONTACT_ROWS>>,
}

/// Most tasks one tick may have.
pub const MAX_TASKS: usize = 12;

impl Default for Hierarchy {
    fn default() -> Hierarchy {
        Hierarchy {
            delta_q: SVector::zeros(),
            qd: SVector::zeros(),
            qdd: SVector::zeros(),
            ranks: [0; MAX_TASKS],
            contact_rank: 0,
            n: Box::new(MatN::identity()),
            n_dyn: Box::new(MatN::identity()),
            contact_pinv12: Box::new(SMatrix::zeros()),
            contact_aux12: Box::new(SMatrix::zeros()),
            contact_pinv: Box::new(SMatrix::zeros()),
            contact_aux: Box::new(SMatrix::zeros()),
        }
    }
}

impl Hierarchy {
    /// Resolves `tasks` (highest priority first, at most [`MAX_TASKS`]) below the contact
    /// constraint `J_c q̈ = −J̇_c q̇`. `contact` holds the contact points' linear Jacobian rows in
    /// its first `contact_rows` rows (the rest zero), `contact_jdot_v` their `J̇q̇`, `mass` is the factored mass matrix.
    ///
    /// The null-space projectors are accumulated as `N_i = N_{i−1}(I − J_{i|pre}⁺J_{i|pre})`,
    /// `⁺` being `†` for the kinematic chain and `‡` for the dynamic one: each `N_i` is then the
    /// null space of the contact and of tasks 1..i together (the appendix's
    /// `J_{i|i−1} = J_i(I − J_{i−1}†J_{i−1})` is this product for the first task; read
    /// literally for later ones it would let a task disturb the one two levels above it).
    pub fn solve(
        &mut self,
        mass: &MassFactor,
        contact: &SMatrix<f64, CONTACT_ROWS, NV>,
        contact_rows: usize,
        contact_jdot_v: &SVector<f64, CONTACT_ROWS>,
        tasks: &[TaskRows],
        tol: PinvTolerance,
    ) {
        assert!(tasks.len() <= MAX_TASKS, "at most {MAX_TASKS} tasks");
        let id = MatN::identity();

        // Eq. (6): N_0, N_0^dyn and q̄̈_0 from the contact Jacobian, on its first 12 rows
        // when only feet stand (the common case, at two thirds of the size).
        macro_rules! contact_projectors {
            ($c:expr, $jdv:expr, $pinv:ident, $dyn_pinv:ident, $p:expr, $aux:expr) => {{
                let (c, jdv) = ($c, $jdv);
                self.contact_rank = $pinv(c, contact_rows, tol, $p);
                self.n.copy_from(&id);
                self.n.gemm(-1.0, &*$p, c, 1.0);
                $dyn_pinv(c, contact_rows, mass, tol, $aux, $p);
                self.n_dyn.copy_from(&id);
                self.n_dyn.gemm(-1.0, &*$p, c, 1.0);
                self.qdd.gemv(-1.0, &*$p, jdv, 0.0);
            }};
        }
        if contact_rows <= 12 {
            let c: SMatrix<f64, 12, NV> = contact.fixed_rows::<12>(0).into_owned();
            let jdv: SVector<f64, 12> = contact_jdot_v.fixed_rows::<12>(0).into_owned();
            contact_projectors!(
                &c,
                &jdv,
                pinv12,
                dyn_pinv12,
                &mut self.contact_pinv12,
                &mut self.contact_aux12
            );
        } else {
            contact_projectors!(
                contact,
                contact_jdot_v,
                pinv18,
                dyn_pinv18,
                &mut self.contact_pinv,
                &mut self.contact_aux
            );
        }
        self.delta_q.fill(0.0);
        self.qd.fill(0.0);

        let mut pinv = SMatrix::<f64, NV, 3>::zeros();
        let mut aux = SMatrix::<f64, NV, 3>::zeros();
        let mut j_pre = SMatrix::<f64, 3, NV>::zeros();
        for (i, t) in tasks.iter().enumerate() {
            let j = &t.jacobian;
            // A task's Jacobian touches only its chain's columns (base and a leg, or an arm's
            // joints): the products J·N run over those.
            let mut cols = [0usize; NV];
            let mut ncols = 0;
            for c in 0..NV {
                if j[(0, c)] != 0.0 || j[(1, c)] != 0.0 || j[(2, c)] != 0.0 {
                    cols[ncols] = c;
                    ncols += 1;
                }
            }
            let cols = &cols[..ncols];

            // Kinematic chain: positions and velocities.
            sparse_rows_times(j, cols, &self.n, &mut j_pre);
            self.ranks[i] = pinv3(&j_pre, 3, tol, &mut pinv) as u8;
            let e = t.pos_err - j * self.delta_q;
            self.delta_q.gemv(1.0, &pinv, &e, 1.0);
            let e = t.vel_des - j * self.qd;
            self.qd.gemv(1.0, &pinv, &e, 1.0);
            // N_{i−1} is a symmetric projector whose range holds that of J_{i|pre}†, so
            // N_{i−1}(I − J†J) = N_{i−1} − J†J.
            self.n.gemm(-1.0, &pinv, &j_pre, 1.0);

            // Dynamic chain: accelerations.
            sparse_rows_times(j, cols, &self.n_dyn, &mut j_pre);
            dyn_pinv3(&j_pre, 3, mass, tol, &mut aux, &mut pinv);
            let e = t.acc_cmd - t.jdot_v - j * self.qdd;
            self.qdd.gemv(1.0, &pinv, &e, 1.0);
            // N^dyn_{i−1} J‡ = J‡ (N^dyn A⁻¹ = A⁻¹ N^dynᵀ and N^dyn is idempotent), so
            // N^dyn_{i−1}(I − J‡J_pre) = N^dyn_{i−1} − J‡J_pre.
            self.n_dyn.gemm(-1.0, &pinv, &j_pre, 1.0);
        }
        for r in self.ranks.iter_mut().skip(tasks.len()) {
            *r = 0;
        }
    }

    /// The kinematic null-space projector after the last task.
    pub fn null_space(&self) -> &MatN {
        &self.n
    }

    /// The dynamic null-space projector after the last task.
    pub fn null_space_dyn(&self) -> &MatN {
        &self.n_dyn
    }
}

/// `out = j · n` where only the columns `cols` of `j` are nonzero.
fn sparse_rows_times(
    j: &SMatrix<f64, 3, NV>,
    cols: &[usize],
    n: &MatN,
    out: &mut SMatrix<f64, 3, NV>,
) {
    for k in 0..NV {
        let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
        for &col in cols {
            let x = n[(col, k)];
            a += j[(0, col)] * x;
            b += j[(1, col)] * x;
            c += j[(2, col)] * x;
        }
        out[(0, k)] = a;
        out[(1, k)] = b;
        out[(2, k)] = c;
    }
}
