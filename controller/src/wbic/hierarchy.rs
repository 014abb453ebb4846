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
///
/// The null-space projectors are never formed: `N_{i−1} = I − J_c⁺J_c − Σ_{k<i} p_k J_{k|pre}`
/// is kept as its factors (the contact's pseudo-inverse and Jacobian, and each task's
/// pseudo-inverse `p_k` and projected Jacobian), so that `J_i N_{i−1}` costs a few products
/// with `J_i`'s nonzero columns instead of a 24 × 24 matrix per task and chain.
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
    /// Tasks of the last solve.
    tasks: usize,
    /// The contact's factors: 12 rows (feet only), or all of them when a knee pad is in
    /// contact (`wide`).
    wide: bool,
    contact12: Box<Contact<12>>,
    contact18: Box<Contact<CONTACT_ROWS>>,
    /// Per task, kinematic and dynamic: `p_k` and `J_{k|pre}`.
    task_pinv: Box<[[SMatrix<f64, NV, 3>; MAX_TASKS]; 2]>,
    task_pre: Box<[[SMatrix<f64, 3, NV>; MAX_TASKS]; 2]>,
}

/// The contact Jacobian and its kinematic and dynamic pseudo-inverses.
#[derive(Debug, Clone)]
struct Contact<const R: usize> {
    jacobian: SMatrix<f64, R, NV>,
    pinv: [SMatrix<f64, NV, R>; 2],
    aux: SMatrix<f64, NV, R>,
}

impl<const R: usize> Default for Contact<R> {
    fn default() -> Self {
        Contact {
            jacobian: SMatrix::zeros(),
            pinv: [SMatrix::zeros(); 2],
            aux: SMatrix::zeros(),
        }
    }
}

impl<const R: usize> Contact<R> {
    /// `out = j − (j P) C` for chain `chain` (0 kinematic, 1 dynamic), `j` nonzero only in
    /// `cols`.
    fn project(
        &self,
        chain: usize,
        j: &SMatrix<f64, 3, NV>,
        cols: &[usize],
        out: &mut SMatrix<f64, 3, NV>,
    ) {
        let jp = sparse_product(j, cols, &self.pinv[chain]);
        out.copy_from(j);
        out.gemm(-1.0, &jp, &self.jacobian, 1.0);
    }

    /// `I − P C`.
    fn null_space(&self, chain: usize) -> MatN {
        let mut n = MatN::identity();
        n.gemm(-1.0, &self.pinv[chain], &self.jacobian, 1.0);
        n
    }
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
            tasks: 0,
            wide: false,
            contact12: Box::default(),
            contact18: Box::default(),
            task_pinv: Box::new([[SMatrix::zeros(); MAX_TASKS]; 2]),
            task_pre: Box::new([[SMatrix::zeros(); MAX_TASKS]; 2]),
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
    /// `N_{i−1}` is a projector whose range holds that of `J_{i|pre}⁺` (for `‡` in the metric
    /// of `A`), so the product is `N_{i−1} − J_{i|pre}⁺J_{i|pre}`: a sum of the factors kept.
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

        // Eq. (6): the contact's pseudo-inverses and q̄̈_0, on its first 12 rows when only
        // feet stand (the common case, at two thirds of the size).
        macro_rules! contact_factors {
            ($c:expr, $jdv:expr, $pinv:ident, $dyn_pinv:ident, $store:expr) => {{
                let store = $store;
                store.jacobian.copy_from($c);
                self.contact_rank = $pinv(&store.jacobian, contact_rows, tol, &mut store.pinv[0]);
                let [_, dynamic] = &mut store.pinv;
                $dyn_pinv(
                    &store.jacobian,
                    contact_rows,
                    mass,
                    tol,
                    &mut store.aux,
                    dynamic,
                );
                self.qdd.gemv(-1.0, &store.pinv[1], $jdv, 0.0);
            }};
        }
        self.wide = contact_rows > 12;
        if self.wide {
            contact_factors!(
                contact,
                contact_jdot_v,
                pinv18,
                dyn_pinv18,
                &mut *self.contact18
            );
        } else {
            let jdv: SVector<f64, 12> = contact_jdot_v.fixed_rows::<12>(0).into_owned();
            contact_factors!(
                &contact.fixed_rows::<12>(0),
                &jdv,
                pinv12,
                dyn_pinv12,
                &mut *self.contact12
            );
        }
        self.delta_q.fill(0.0);
        self.qd.fill(0.0);

        let mut aux = SMatrix::<f64, NV, 3>::zeros();
        let mut j_pre = SMatrix::<f64, 3, NV>::zeros();
        for (i, t) in tasks.iter().enumerate() {
            let j = &t.jacobian;
            // A task's Jacobian touches only its chain's columns (base and a leg, or an arm's
            // joints): the products with it run over those.
            let mut cols = [0usize; NV];
            let mut ncols = 0;
            for c in 0..NV {
                if j[(0, c)] != 0.0 || j[(1, c)] != 0.0 || j[(2, c)] != 0.0 {
                    cols[ncols] = c;
                    ncols += 1;
                }
            }
            let cols = &cols[..ncols];

            for chain in 0..2 {
                // J_{i|pre} = J_i N_{i−1}.
                if self.wide {
                    self.contact18.project(chain, j, cols, &mut j_pre);
                } else {
                    self.contact12.project(chain, j, cols, &mut j_pre);
                }
                for k in 0..i {
                    let jp = sparse_product(j, cols, &self.task_pinv[chain][k]);
                    j_pre.gemm(-1.0, &jp, &self.task_pre[chain][k], 1.0);
                }
                let pinv = &mut self.task_pinv[chain][i];
                if chain == 0 {
                    // Kinematic chain: positions and velocities.
                    self.ranks[i] = pinv3(&j_pre, 3, tol, pinv) as u8;
                    let e = t.pos_err - j * self.delta_q;
                    self.delta_q.gemv(1.0, &*pinv, &e, 1.0);
                    let e = t.vel_des - j * self.qd;
                    self.qd.gemv(1.0, &*pinv, &e, 1.0);
                } else {
                    // Dynamic chain: accelerations.
                    dyn_pinv3(&j_pre, 3, mass, tol, &mut aux, pinv);
                    let e = t.acc_cmd - t.jdot_v - j * self.qdd;
                    self.qdd.gemv(1.0, &*pinv, &e, 1.0);
                }
                self.task_pre[chain][i].copy_from(&j_pre);
            }
        }
        self.tasks = tasks.len();
        for r in self.ranks.iter_mut().skip(tasks.len()) {
            *r = 0;
        }
    }

    fn projector(&self, chain: usize) -> MatN {
        let mut n = if self.wide {
            self.contact18.null_space(chain)
        } else {
            self.contact12.null_space(chain)
        };
        for k in 0..self.tasks {
            n.gemm(
                -1.0,
                &self.task_pinv[chain][k],
                &self.task_pre[chain][k],
                1.0,
            );
        }
        n
    }

    /// The kinematic null-space projector after the last task (formed on request; not used by
    /// the tick).
    pub fn null_space(&self) -> MatN {
        self.projector(0)
    }

    /// The dynamic null-space projector after the last task (formed on request; not used by
    /// the tick).
    pub fn null_space_dyn(&self) -> MatN {
        self.projector(1)
    }
}

/// `j p` for a `j` whose nonzero columns are `cols`.
fn sparse_product<const R: usize>(
    j: &SMatrix<f64, 3, NV>,
    cols: &[usize],
    p: &SMatrix<f64, NV, R>,
) -> SMatrix<f64, 3, R> {
    let mut jp = SMatrix::<f64, 3, R>::zeros();
    for r in 0..R {
        for &c in cols {
            let x = p[(c, r)];
            for a in 0..3 {
                jp[(a, r)] += j[(a, c)] * x;
            }
        }
    }
    jp
}
