//! Self-tests of the dense reference WBIC hierarchy in `tests/reference/mod.rs`.

mod reference;

use locoman_test_support::assert_near;
use nalgebra::{DMatrix, DVector};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use reference::{dyn_pinv, hierarchy, pinv, RefResult, RefTask};

const RCOND: f64 = 1e-10;
const ATOL: f64 = 1e-9;

fn random_matrix(rng: &mut StdRng, rows: usize, cols: usize) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
}

fn random_vector(rng: &mut StdRng, len: usize) -> DVector<f64> {
    DVector::from_fn(len, |_, _| rng.random_range(-1.0..1.0))
}

/// Random SPD matrix `B Bᵀ + I`.
fn random_spd(rng: &mut StdRng, n: usize) -> DMatrix<f64> {
    let b = random_matrix(rng, n, n);
    &b * b.transpose() + DMatrix::identity(n, n)
}

fn random_task(rng: &mut StdRng, rows: usize, n: usize) -> RefTask {
    RefTask {
        jacobian: random_matrix(rng, rows, n),
        jdot_v: random_vector(rng, rows),
        pos_err: random_vector(rng, rows),
        vel_des: random_vector(rng, rows),
        acc_cmd: random_vector(rng, rows),
    }
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0_f64, |acc, x| acc.max(x.abs()))
}

/// Numerical rank: singular values above `tol`.
fn rank(m: &DMatrix<f64>, tol: f64) -> usize {
    m.clone()
        .svd(false, false)
        .singular_values
        .iter()
        .filter(|&&s| s > tol)
        .count()
}

// ---------------------------------------------------------------------------------------------
// 1. pinv
// ---------------------------------------------------------------------------------------------

#[test]
fn pinv_penrose_conditions_full_rank() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0001);
    for &(rows, cols) in &[(3, 24), (12, 24), (24, 12)] {
        for _ in 0..5 {
            let m = random_matrix(&mut rng, rows, cols);
            let p = pinv(&m, RCOND, ATOL);
            assert_eq!(p.shape(), (cols, rows));
            assert_near!(&m * &p * &m, m, 1e-10, "M M† M = M");
            assert_near!(&p * &m * &p, p, 1e-10, "M† M M† = M†");
            let mp = &m * &p;
            assert_near!(mp, mp.transpose(), 1e-10, "M M† symmetric");
            let pm = &p * &m;
            assert_near!(pm, pm.transpose(), 1e-10, "M† M symmetric");
            if rows <= cols {
                // Full row rank: M M† = I.
                assert_near!(mp, DMatrix::<f64>::identity(rows, rows), 1e-10, "M M† = I");
            }
        }
    }
}

#[test]
fn pinv_cuts_zero_singular_value() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0002);
    let mut m = random_matrix(&mut rng, 3, 24);
    let row0 = m.row(0).clone_owned();
    m.set_row(1, &row0); // two equal rows: rank 2
    assert_eq!(rank(&m, 1e-8), 2);

    let p = pinv(&m, RCOND, ATOL);
    assert_eq!(
        rank(&p, 1e-8),
        2,
        "the (numerically) zero singular value must be cut"
    );
    // Had the ~1e-16 singular value been inverted, M† would have entries ~1e15.
    assert!(max_abs(&p) < 1e3, "M† blew up: {}", max_abs(&p));
    assert_near!(&m * &p * &m, m, 1e-10, "M M† M = M (rank deficient)");
    assert_near!(&p * &m * &p, p, 1e-10, "M† M M† = M† (rank deficient)");
    let mp = &m * &p;
    assert_near!(mp, mp.transpose(), 1e-10, "M M† symmetric (rank deficient)");
}

#[test]
fn pinv_thresholds_and_degenerate_shapes() {
    // diag(4, 1e-3, 1e-12): with rcond = 1e-10, atol = 1e-9 only 1e-12 is cut.
    let m = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, 1e-3, 1e-12]));
    let p = pinv(&m, 1e-10, 1e-9);
    let want = DMatrix::from_diagonal(&DVector::from_vec(vec![0.25, 1e3, 0.0]));
    assert_near!(p, want, 1e-9, "threshold on diagonal");
    // Relative threshold: rcond = 1e-3 → cut σ ≤ 4e-3, so 1e-3 goes too.
    let p = pinv(&m, 1e-3, 0.0);
    let want = DMatrix::from_diagonal(&DVector::from_vec(vec![0.25, 0.0, 0.0]));
    assert_near!(p, want, 1e-12, "relative threshold");
    // Absolute threshold dominates: atol = 5 cuts everything.
    let p = pinv(&m, 0.0, 5.0);
    assert_near!(p, DMatrix::<f64>::zeros(3, 3), 0.0, "absolute threshold");

    // Zero rows → n × 0; all-zero → zero transpose-shaped.
    let empty = DMatrix::<f64>::zeros(0, 5);
    assert_eq!(pinv(&empty, RCOND, ATOL).shape(), (5, 0));
    let zero = DMatrix::<f64>::zeros(2, 5);
    let p = pinv(&zero, RCOND, ATOL);
    assert_eq!(p.shape(), (5, 2));
    assert_eq!(max_abs(&p), 0.0);
}

#[test]
fn pinv_hard_rank_deficient_matrices() {
    // All-ones l × k = 1_l 1_kᵀ has the single singular value √(lk): M† = 1_k 1_lᵀ / (lk).
    // (nalgebra 0.33's svd(true, true) gets e.g. the 3 × 5 case wrong.)
    for l in 1..=12 {
        for k in 1..=12 {
            let m = DMatrix::<f64>::from_element(l, k, 1.0);
            let p = pinv(&m, RCOND, ATOL);
            let want = DMatrix::<f64>::from_element(k, l, 1.0 / (l * k) as f64);
            assert_near!(p, want, 1e-14, "all-ones {l}x{k}");
        }
    }

    let mut rng = StdRng::seed_from_u64(0x5eed_000b);
    for trial in 0..200 {
        let rows = 2 + trial % 11;
        let mut m = random_matrix(&mut rng, rows, 24);
        if trial % 2 == 0 {
            // Two nearly parallel rows: a singular value ~1e-7, kept with rcond = 1e-12.
            let r = m.row(0) + m.row(1) * 1e-7;
            m.set_row(1, &r);
            let p = pinv(&m, 1e-12, 0.0);
            assert_eq!(rank(&p, 0.0), rows);
            let scale = max_abs(&p);
            assert!(scale > 1e5, "the small singular value must be inverted");
            assert_near!(&m * &p * &m, m, 1e-8, "M M† M = M (near parallel)");
            let pmp = &p * &m * &p;
            assert_near!(pmp, p, 1e-8 * scale, "M† M M† = M† (near parallel)");
            assert_near!(
                &m * &p,
                DMatrix::<f64>::identity(rows, rows),
                1e-7,
                "M M† = I"
            );
        } else {
            // Two equal rows: rank rows − 1.
            let r = m.row(0).clone_owned();
            m.set_row(1, &r);
            let p = pinv(&m, RCOND, ATOL);
            assert_eq!(
                rank(&p, 1e-8),
                rows - 1,
                "rank of M† ({rows} rows, 2 equal)"
            );
            assert_near!(&m * &p * &m, m, 1e-10, "M M† M = M (equal rows)");
            assert_near!(&p * &m * &p, p, 1e-10, "M† M M† = M† (equal rows)");
            let mp = &m * &p;
            assert_near!(mp, mp.transpose(), 1e-10, "M M† symmetric (equal rows)");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. dyn_pinv
// ---------------------------------------------------------------------------------------------

#[test]
fn dyn_pinv_right_inverse_and_dynamic_consistency() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0003);
    let n = 24;
    for &rows in &[3, 6, 12] {
        for _ in 0..3 {
            let a = random_spd(&mut rng, n);
            let m = random_matrix(&mut rng, rows, n);
            let d = dyn_pinv(&m, &a, RCOND, ATOL);
            assert_eq!(d.shape(), (n, rows));
            assert_near!(
                &m * &d,
                DMatrix::<f64>::identity(rows, rows),
                1e-9,
                "M M‡ = I"
            );
            let proj = DMatrix::identity(n, n) - &d * &m;
            let consistency = d.transpose() * &a * &proj;
            assert_near!(
                consistency,
                DMatrix::<f64>::zeros(rows, n),
                1e-9,
                "(M‡)ᵀ A (I − M‡M)"
            );

            // Cross-check against the literal form A⁻¹ Mᵀ (M A⁻¹ Mᵀ)⁺ with squared thresholds
            // (fine here: M is well conditioned).
            let alt = literal_dyn_pinv(&m, &a, RCOND, ATOL);
            assert_near!(d, alt, 1e-9, "literal form");

            // With A = I the dynamically consistent inverse is the ordinary one.
            let d_identity = dyn_pinv(&m, &DMatrix::identity(n, n), RCOND, ATOL);
            assert_near!(d_identity, pinv(&m, RCOND, ATOL), 1e-9, "A = I");
        }
    }
}

#[test]
fn dyn_pinv_rank_deficient_stays_consistent() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0004);
    let n = 24;
    let a = random_spd(&mut rng, n);
    let mut m = random_matrix(&mut rng, 4, n);
    let row0 = m.row(0).clone_owned();
    m.set_row(2, &row0);
    let d = dyn_pinv(&m, &a, RCOND, ATOL);
    assert!(max_abs(&d) < 1e3, "M‡ blew up: {}", max_abs(&d));
    assert_eq!(rank(&d, 1e-8), 3);
    assert_near!(&m * &d * &m, m, 1e-9, "M M‡ M = M");
    let proj = DMatrix::identity(n, n) - &d * &m;
    assert_near!(
        d.transpose() * &a * &proj,
        DMatrix::<f64>::zeros(4, n),
        1e-9,
        "consistency"
    );
}

#[test]
fn dyn_pinv_hand_computed() {
    // A = diag(1, 4, 1), M = [1 1 0]: A⁻¹Mᵀ = [1, 1/4, 0]ᵀ, M A⁻¹ Mᵀ = 5/4,
    // M‡ = [4/5, 1/5, 0]ᵀ.
    let a = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 4.0, 1.0]));
    let m = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 0.0]);
    let d = dyn_pinv(&m, &a, RCOND, ATOL);
    let want = DMatrix::from_column_slice(3, 1, &[0.8, 0.2, 0.0]);
    assert_near!(d, want, 1e-14, "hand-computed M‡");
    // Ordinary pinv of the same M: [1/2, 1/2, 0]ᵀ.
    let want = DMatrix::from_column_slice(3, 1, &[0.5, 0.5, 0.0]);
    assert_near!(pinv(&m, RCOND, ATOL), want, 1e-14, "hand-computed M†");
    assert_eq!(
        dyn_pinv(&DMatrix::zeros(0, 3), &a, RCOND, ATOL).shape(),
        (3, 0)
    );
}

#[test]
fn dyn_pinv_thresholds_are_squared() {
    // With A = I the singular values of M L⁻ᵀ are those of M: diag(1, s). The squared thresholds
    // on M A⁻¹ Mᵀ = diag(1, s²) must keep / cut s exactly as pinv(M) does.
    let a = DMatrix::<f64>::identity(2, 2);
    // (s, rcond, atol, kept)
    let cases = [
        (1e-6, 0.0, 1e-9, true),   // s > atol although s² < atol
        (1e-10, 0.0, 1e-9, false), // s < atol
        (1e-2, 1e-3, 0.0, true),   // s > rcond·σ_max although s² < rcond
        (1e-4, 1e-3, 0.0, false),  // s < rcond·σ_max
    ];
    for (s, rcond, atol, kept) in cases {
        let m = diag2(1.0, s);
        let d = dyn_pinv(&m, &a, rcond, atol);
        let want = diag2(1.0, if kept { 1.0 / s } else { 0.0 });
        let tol = 1e-9 * max_abs(&want);
        assert_near!(d, want, tol, "dyn_pinv s = {s:e}");
        assert_near!(pinv(&m, rcond, atol), want, tol, "pinv s = {s:e}");
    }

    // Non-trivial A, two nearly parallel rows: a small second singular value s of M L⁻ᵀ.
    let mut rng = StdRng::seed_from_u64(0x5eed_0009);
    let n = 6;
    let a = random_spd(&mut rng, n);
    let base = random_matrix(&mut rng, 2, n);
    for scale in [1e-2, 1e-4, 1e-6, 1e-10] {
        let mut m = base.clone();
        let row = m.row(0) + base.row(1) * scale;
        m.set_row(1, &row);
        // The literal form squares the condition number κ: allow ~ε·κ² relative error, and only
        // where s² is well above the round-off of M A⁻¹ Mᵀ (scale ≥ 1e-6).
        let lambda = &m * a.clone().try_inverse().unwrap() * m.transpose();
        let eig = lambda.symmetric_eigen().eigenvalues;
        let kappa_sq = eig.max() / eig.min().abs().max(f64::MIN_POSITIVE);
        for (rcond, atol) in [(1e-3, 0.0), (0.0, 1e-5), (1e-8, 1e-9)] {
            let d = dyn_pinv(&m, &a, rcond, atol);
            let what = format!("scale {scale:e} rcond {rcond:e} atol {atol:e}");
            // M‡ M M‡ = M‡ holds with or without truncation.
            let dmd = &d * &m * &d;
            assert_near!(dmd, d, 1e-9 * max_abs(&d).max(1.0), "{what}");
            if scale >= 1e-6 {
                let alt = literal_dyn_pinv(&m, &a, rcond, atol);
                let tol = (1e-13 * kappa_sq).max(1e-12) * max_abs(&alt).max(1.0);
                assert_near!(d, alt, tol, "{what}");
            } else {
                // s ≈ 1e-10 is below every threshold used: cut.
                assert_eq!(rank(&d, 1e-8), 1, "{what}");
            }
        }
    }
}

/// The literal eq. (4): `A⁻¹ Mᵀ (M A⁻¹ Mᵀ)⁺`, thresholds squared. Only for well-conditioned M.
fn literal_dyn_pinv(m: &DMatrix<f64>, a: &DMatrix<f64>, rcond: f64, atol: f64) -> DMatrix<f64> {
    let a_inv = a.clone().try_inverse().unwrap();
    let lambda_inv = m * &a_inv * m.transpose();
    &a_inv * m.transpose() * pinv(&lambda_inv, rcond * rcond, atol * atol)
}

fn diag2(a: f64, b: f64) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_vec(vec![a, b]))
}

// ---------------------------------------------------------------------------------------------
// 3. Random 24-DoF hierarchy
// ---------------------------------------------------------------------------------------------

#[test]
fn random_hierarchy_constraints_tasks_and_projectors() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0005);
    let n = 24;
    for _trial in 0..5 {
        let a = random_spd(&mut rng, n);
        let jc = random_matrix(&mut rng, 6, n);
        let jc_dot_v = random_vector(&mut rng, 6);
        let tasks: Vec<RefTask> = (0..3).map(|_| random_task(&mut rng, 3, n)).collect();
        let r = hierarchy(&a, &jc, &jc_dot_v, &tasks, RCOND, ATOL);

        assert_eq!(r.delta_q.len(), n);
        assert_eq!(r.qd.len(), n);
        assert_eq!(r.qdd.len(), n);
        assert_eq!(r.null_kin.len(), tasks.len() + 1);
        assert_eq!(r.null_dyn.len(), tasks.len() + 1);

        // Contact constraint.
        assert_near!(&jc * &r.qdd, -&jc_dot_v, 1e-9, "J_c q̄̈ = −J̇_c q̇");
        assert_near!(
            &jc * &r.delta_q,
            DVector::<f64>::zeros(6),
            1e-9,
            "J_c Δq = 0"
        );
        assert_near!(&jc * &r.qd, DVector::<f64>::zeros(6), 1e-9, "J_c q̄̇ = 0");

        // Task 1 met exactly.
        let t1 = &tasks[0];
        assert_near!(
            &t1.jacobian * &r.qdd + &t1.jdot_v,
            t1.acc_cmd,
            1e-9,
            "J_1 q̄̈ + J̇_1 q̇ = ẍ_cmd,1"
        );
        assert_near!(&t1.jacobian * &r.delta_q, t1.pos_err, 1e-9, "J_1 Δq");
        assert_near!(&t1.jacobian * &r.qd, t1.vel_des, 1e-9, "J_1 q̄̇");

        // 6 + 3·3 = 15 ≤ 24 rows: generically every task is feasible and therefore met too.
        for (i, t) in tasks.iter().enumerate() {
            let what = format!("task {} acc", i + 1);
            assert_near!(&t.jacobian * &r.qdd + &t.jdot_v, t.acc_cmd, 1e-8, "{what}");
            let what = format!("task {} pos", i + 1);
            assert_near!(&t.jacobian * &r.delta_q, t.pos_err, 1e-8, "{what}");
            let what = format!("task {} vel", i + 1);
            assert_near!(&t.jacobian * &r.qd, t.vel_des, 1e-8, "{what}");
        }

        // Projectors: idempotent, kinematic ones symmetric, annihilate every task so far.
        let a_inv = a.clone().try_inverse().unwrap();
        let jacobians: Vec<&DMatrix<f64>> = std::iter::once(&jc)
            .chain(tasks.iter().map(|t| &t.jacobian))
            .collect();
        for i in 0..=tasks.len() {
            let nk = &r.null_kin[i];
            let nd = &r.null_dyn[i];
            assert_near!(nk * nk, nk, 1e-9, "N_{i} idempotent");
            assert_near!(nk, nk.transpose(), 1e-9, "N_{i} symmetric");
            assert_near!(nd * nd, nd, 1e-9, "N_{i}^dyn idempotent");
            // Dynamically consistent projector: N^dyn A⁻¹ is symmetric.
            let nda = nd * &a_inv;
            assert_near!(nda, nda.transpose(), 1e-9, "N_{i}^dyn A⁻¹ sym");
            // Rank: n minus the rows eliminated so far (contact 6, then 3 per task).
            assert_eq!(rank(nk, 1e-6), n - 6 - 3 * i, "rank N_{i}");
            assert_eq!(rank(nd, 1e-6), n - 6 - 3 * i, "rank N_{i}^dyn");
            for (k, jk) in jacobians.iter().enumerate().take(i + 1) {
                let zero = DMatrix::zeros(jk.nrows(), n);
                assert_near!(*jk * nk, zero, 1e-9, "J_{k} N_{i} = 0");
                assert_near!(*jk * nd, zero, 1e-9, "J_{k} N_{i}^dyn = 0");
            }
        }
    }
}

#[test]
fn no_contact_initial_items() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0006);
    let n = 10;
    let a = random_spd(&mut rng, n);
    let jc = DMatrix::<f64>::zeros(0, n);
    let jc_dot_v = DVector::<f64>::zeros(0);

    let r = hierarchy(&a, &jc, &jc_dot_v, &[], RCOND, ATOL);
    let identity = DMatrix::identity(n, n);
    assert_near!(r.null_kin[0], identity, 0.0, "N_0 = I");
    assert_near!(r.null_dyn[0], identity, 0.0, "N_0^dyn = I");
    assert_eq!(r.qdd, DVector::zeros(n));
    assert_eq!(r.qd, DVector::zeros(n));
    assert_eq!(r.delta_q, DVector::zeros(n));

    // One full-rank task without contact: q̄̈ = J‡ (ẍ_cmd − J̇q̇), the A-weighted minimum norm
    // solution.
    let t = random_task(&mut rng, 4, n);
    let r = hierarchy(&a, &jc, &jc_dot_v, std::slice::from_ref(&t), RCOND, ATOL);
    let want = dyn_pinv(&t.jacobian, &a, RCOND, ATOL) * (&t.acc_cmd - &t.jdot_v);
    assert_near!(r.qdd, want, 1e-12, "single task q̄̈");
    let want = pinv(&t.jacobian, RCOND, ATOL) * &t.pos_err;
    assert_near!(r.delta_q, want, 1e-12, "single task Δq");
}

// ---------------------------------------------------------------------------------------------
// 4. Strict priority under conflict
// ---------------------------------------------------------------------------------------------

#[test]
fn lower_priority_duplicate_task_has_no_effect() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0007);
    let n = 24;
    for _trial in 0..5 {
        let a = random_spd(&mut rng, n);
        let jc = random_matrix(&mut rng, 6, n);
        let jc_dot_v = random_vector(&mut rng, 6);
        let t1 = random_task(&mut rng, 3, n);
        // Same Jacobian, conflicting targets.
        let mut t2 = random_task(&mut rng, 3, n);
        t2.jacobian = t1.jacobian.clone();
        assert!((&t2.acc_cmd - &t1.acc_cmd).amax() > 1e-3);

        let only1 = hierarchy(&a, &jc, &jc_dot_v, std::slice::from_ref(&t1), RCOND, ATOL);
        let both = hierarchy(&a, &jc, &jc_dot_v, &[t1.clone(), t2.clone()], RCOND, ATOL);

        assert_near!(
            &t1.jacobian * &both.qdd + &t1.jdot_v,
            t1.acc_cmd,
            1e-9,
            "task 1 met"
        );
        assert_near!(&t1.jacobian * &both.delta_q, t1.pos_err, 1e-9, "task 1 pos");
        assert_near!(&t1.jacobian * &both.qd, t1.vel_des, 1e-9, "task 1 vel");
        // Task 2 is not met (it conflicts) ...
        let t2_err = (&t2.jacobian * &both.qdd + &t2.jdot_v - &t2.acc_cmd).amax();
        assert!(t2_err > 1e-3, "task 2 cannot be met, error {t2_err:e}");
        // ... and contributes nothing.
        assert_near!(both.qdd, only1.qdd, 1e-9, "q̄̈ unchanged by task 2");
        assert_near!(both.delta_q, only1.delta_q, 1e-9, "Δq unchanged by task 2");
        assert_near!(both.qd, only1.qd, 1e-9, "q̄̇ unchanged by task 2");
        assert_near!(both.null_kin[2], only1.null_kin[1], 1e-9, "N_2 = N_1");
        assert_near!(
            both.null_dyn[2],
            only1.null_dyn[1],
            1e-9,
            "N_2^dyn = N_1^dyn"
        );
    }
}

#[test]
fn lower_priority_task_cannot_break_contact() {
    // A task asking for motion exactly along a contact direction gets nothing.
    let mut rng = StdRng::seed_from_u64(0x5eed_0008);
    let n = 24;
    let a = random_spd(&mut rng, n);
    let jc = random_matrix(&mut rng, 6, n);
    let jc_dot_v = random_vector(&mut rng, 6);
    let mut t = random_task(&mut rng, 2, n);
    t.jacobian = jc.rows(1, 2).clone_owned();
    let r = hierarchy(&a, &jc, &jc_dot_v, &[t], RCOND, ATOL);
    let r0 = hierarchy(&a, &jc, &jc_dot_v, &[], RCOND, ATOL);
    assert_near!(r.qdd, r0.qdd, 1e-9, "q̄̈ unchanged");
    assert_near!(r.delta_q, DVector::<f64>::zeros(n), 1e-9, "Δq = 0");
    assert_near!(&jc * &r.qdd, -&jc_dot_v, 1e-9, "contact kept");
}

#[test]
fn partially_conflicting_task_keeps_its_feasible_row() {
    // Task 2 = [row 0 of task 1 (conflicting target); a fresh row]. J_{2|pre} then has one
    // (numerically) zero singular value that must be cut while the other row is still met.
    let mut rng = StdRng::seed_from_u64(0x5eed_000c);
    let n = 24;
    for _trial in 0..5 {
        let a = random_spd(&mut rng, n);
        let jc = random_matrix(&mut rng, 6, n);
        let jc_dot_v = random_vector(&mut rng, 6);
        let t1 = random_task(&mut rng, 3, n);
        let mut t2 = random_task(&mut rng, 2, n);
        t2.jacobian.set_row(0, &t1.jacobian.row(0));
        let r = hierarchy(&a, &jc, &jc_dot_v, &[t1.clone(), t2.clone()], RCOND, ATOL);

        assert_near!(
            &t1.jacobian * &r.qdd + &t1.jdot_v,
            t1.acc_cmd,
            1e-9,
            "task 1"
        );
        assert_near!(&t1.jacobian * &r.delta_q, t1.pos_err, 1e-9, "task 1 pos");
        let row = t2.jacobian.row(1);
        let acc = (row * &r.qdd)[0] + t2.jdot_v[1];
        assert!(
            (acc - t2.acc_cmd[1]).abs() < 1e-9,
            "task 2 free row acc: {acc} vs {}",
            t2.acc_cmd[1]
        );
        let pos = (row * &r.delta_q)[0];
        assert!((pos - t2.pos_err[1]).abs() < 1e-9, "task 2 free row pos");
        let vel = (row * &r.qd)[0];
        assert!((vel - t2.vel_des[1]).abs() < 1e-9, "task 2 free row vel");
        // The level removed exactly one more direction.
        assert_eq!(rank(&r.null_kin[2], 1e-6), n - 6 - 3 - 1);
        assert_eq!(rank(&r.null_dyn[2], 1e-6), n - 6 - 3 - 1);
        assert!(r.qdd.amax() < 1e6, "q̄̈ blew up: {}", r.qdd.amax());
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Hand-computed 3-DoF toy
// ---------------------------------------------------------------------------------------------

fn toy_task(row: [f64; 3], jdot_v: f64, pos_err: f64, vel_des: f64, acc_cmd: f64) -> RefTask {
    RefTask {
        jacobian: DMatrix::from_row_slice(1, 3, &row),
        jdot_v: DVector::from_element(1, jdot_v),
        pos_err: DVector::from_element(1, pos_err),
        vel_des: DVector::from_element(1, vel_des),
        acc_cmd: DVector::from_element(1, acc_cmd),
    }
}

fn diag3(a: f64, b: f64, c: f64) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_vec(vec![a, b, c]))
}

fn vec3(a: f64, b: f64, c: f64) -> DVector<f64> {
    DVector::from_vec(vec![a, b, c])
}

#[test]
fn toy_three_dof_hand_computed() {
    // A = I, no contact.
    //   task 1: J = [1 0 0], J̇q̇ = 0.5, pos_err = 1,  vel_des = 2,  acc_cmd = 3
    //   task 2: J = [1 1 0], J̇q̇ = 1,   pos_err = 4,  vel_des = −1, acc_cmd = 5
    //   task 3: J = [1 1 1], J̇q̇ = 0,   pos_err = 2,  vel_des = 0,  acc_cmd = 1
    //
    // N_0 = I, Δq_0 = q̄̇_0 = q̄̈_0 = 0.
    // Task 1: J_{1|pre} = [1 0 0], J_{1|pre}† = [1 0 0]ᵀ (A = I: ‡ = †).
    //   Δq_1 = [1, 0, 0], q̄̇_1 = [2, 0, 0], q̄̈_1 = (3 − 0.5)·e1 = [2.5, 0, 0],
    //   N_1 = I − diag(1,0,0) = diag(0, 1, 1).
    // Task 2: J_{2|pre} = [1 1 0]·diag(0,1,1) = [0 1 0], pinv = e2.
    //   Δq_2 = Δq_1 + e2·(4 − 1)       = [1, 3, 0]
    //   q̄̇_2 = q̄̇_1 + e2·(−1 − 2)      = [2, −3, 0]
    //   q̄̈_2 = q̄̈_1 + e2·(5 − 1 − 2.5) = [2.5, 1.5, 0]
    //   N_2 = diag(0,1,1)·(I − diag(0,1,0)) = diag(0, 0, 1).
    // Task 3: J_{3|pre} = [1 1 1]·diag(0,0,1) = [0 0 1], pinv = e3.
    //   Δq_3 = Δq_2 + e3·(2 − 4)         = [1, 3, −2]
    //   q̄̇_3 = q̄̇_2 + e3·(0 − (2 − 3))   = [2, −3, 1]
    //   q̄̈_3 = q̄̈_2 + e3·(1 − 0 − 4)     = [2.5, 1.5, −3]
    //   N_3 = 0.
    let a = DMatrix::<f64>::identity(3, 3);
    let jc = DMatrix::<f64>::zeros(0, 3);
    let jc_dot_v = DVector::<f64>::zeros(0);
    let t1 = toy_task([1.0, 0.0, 0.0], 0.5, 1.0, 2.0, 3.0);
    let t2 = toy_task([1.0, 1.0, 0.0], 1.0, 4.0, -1.0, 5.0);
    let t3 = toy_task([1.0, 1.0, 1.0], 0.0, 2.0, 0.0, 1.0);

    let check = |r: &RefResult, dq: DVector<f64>, qd: DVector<f64>, qdd: DVector<f64>| {
        assert_near!(r.delta_q, dq, 1e-14, "Δq");
        assert_near!(r.qd, qd, 1e-14, "q̄̇");
        assert_near!(r.qdd, qdd, 1e-14, "q̄̈");
    };
    let expected_null = [
        diag3(1.0, 1.0, 1.0),
        diag3(0.0, 1.0, 1.0),
        diag3(0.0, 0.0, 1.0),
        diag3(0.0, 0.0, 0.0),
    ];

    let r1 = hierarchy(&a, &jc, &jc_dot_v, std::slice::from_ref(&t1), RCOND, ATOL);
    check(
        &r1,
        vec3(1.0, 0.0, 0.0),
        vec3(2.0, 0.0, 0.0),
        vec3(2.5, 0.0, 0.0),
    );

    let r2 = hierarchy(&a, &jc, &jc_dot_v, &[t1.clone(), t2.clone()], RCOND, ATOL);
    check(
        &r2,
        vec3(1.0, 3.0, 0.0),
        vec3(2.0, -3.0, 0.0),
        vec3(2.5, 1.5, 0.0),
    );

    let r3 = hierarchy(&a, &jc, &jc_dot_v, &[t1, t2, t3], RCOND, ATOL);
    check(
        &r3,
        vec3(1.0, 3.0, -2.0),
        vec3(2.0, -3.0, 1.0),
        vec3(2.5, 1.5, -3.0),
    );
    assert_eq!(r3.null_kin.len(), 4);
    assert_eq!(r3.null_dyn.len(), 4);
    for (i, want) in expected_null.iter().enumerate() {
        assert_near!(r3.null_kin[i], want, 1e-14, "N_{i}");
        assert_near!(r3.null_dyn[i], want, 1e-14, "N_{i}^dyn");
    }
}

#[test]
fn toy_three_dof_weighted_with_contact_hand_computed() {
    // A = diag(1, 4, 1), contact J_c = [0 0 1] with J̇_c q̇ = 2, one task J = [1 1 0] with
    // J̇q̇ = 0, pos_err = 1, vel_des = 2, acc_cmd = 5.
    //
    // Contact: J_c† = e3, J_c‡ = A⁻¹e3/(e3ᵀA⁻¹e3) = e3.
    //   N_0 = N_0^dyn = diag(1, 1, 0), q̄̈_0 = e3·(−2) = [0, 0, −2].
    // Task: J_{1|pre} = J^dyn_{1|pre} = [1 1 0].
    //   J† = [1/2, 1/2, 0]ᵀ → Δq = [1/2, 1/2, 0], q̄̇ = [1, 1, 0].
    //   J‡ = [4/5, 1/5, 0]ᵀ (see dyn_pinv_hand_computed) → q̄̈ = [0,0,−2] + J‡·(5 − 0 − 0)
    //      = [4, 1, −2].
    //   N_1 = diag(1,1,0)·(I − [[.5,.5,0],[.5,.5,0],[0,0,0]]) = [[.5,−.5,0],[−.5,.5,0],[0,0,0]].
    //   N_1^dyn = diag(1,1,0)·(I − [[.8,.8,0],[.2,.2,0],[0,0,0]])
    //           = [[.2,−.8,0],[−.2,.8,0],[0,0,0]].
    let a = diag3(1.0, 4.0, 1.0);
    let jc = DMatrix::from_row_slice(1, 3, &[0.0, 0.0, 1.0]);
    let jc_dot_v = DVector::from_element(1, 2.0);
    let t = toy_task([1.0, 1.0, 0.0], 0.0, 1.0, 2.0, 5.0);
    let r = hierarchy(&a, &jc, &jc_dot_v, &[t], RCOND, ATOL);

    assert_near!(r.delta_q, vec3(0.5, 0.5, 0.0), 1e-14, "Δq");
    assert_near!(r.qd, vec3(1.0, 1.0, 0.0), 1e-14, "q̄̇");
    assert_near!(r.qdd, vec3(4.0, 1.0, -2.0), 1e-14, "q̄̈");
    assert_near!(r.null_kin[0], diag3(1.0, 1.0, 0.0), 1e-14, "N_0");
    assert_near!(r.null_dyn[0], diag3(1.0, 1.0, 0.0), 1e-14, "N_0^dyn");
    #[rustfmt::skip]
    let n1 = DMatrix::from_row_slice(3, 3, &[
         0.5, -0.5, 0.0,
        -0.5,  0.5, 0.0,
         0.0,  0.0, 0.0,
    ]);
    #[rustfmt::skip]
    let n1_dyn = DMatrix::from_row_slice(3, 3, &[
         0.2, -0.8, 0.0,
        -0.2,  0.8, 0.0,
         0.0,  0.0, 0.0,
    ]);
    assert_near!(r.null_kin[1], n1, 1e-14, "N_1");
    assert_near!(r.null_dyn[1], n1_dyn, 1e-14, "N_1^dyn");
}
