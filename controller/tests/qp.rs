//! The contact-force QP (eq. 7) against an independent solver: clarabel's interior-point method
//! on eq. (7) as written, with the relaxation `δ` as variables and the six floating-base rows
//! as equality constraints (the WBIC's solver eliminates `δ` and works on the forces alone).
//! The data are LocoMan's: the mass matrix and contact Jacobians at random standing, trotting
//! and kneeling states, with demands on the base large enough to saturate the friction pyramid
//! and the load limits, so that the active-set solver adds and drops rows.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use locoman_controller::wbic::{
    ContactQp, QpConfig, QpStatus, WbicConfig, CONTACT_ROWS, FRAME_NAMES, MAX_CONTACTS,
};
use locoman_description::Description;
use locoman_model::{frame_jacobian, update, Data, Model};
use nalgebra::{DMatrix, Matrix6, Matrix6xX, SMatrix, UnitQuaternion, Vector6};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Eq. (7) as written, on clarabel with tight tolerances: `x = (δ, f_p for p in stance)`.
/// Returns the forces per point (zero for points not in stance), δ and the objective.
fn reference(
    cfg: &QpConfig,
    a_ff: &Matrix6<f64>,
    jt_f: &SMatrix<f64, 6, CONTACT_ROWS>,
    h_f: &Vector6<f64>,
    stance: &[bool; MAX_CONTACTS],
    caps: &[f64; MAX_CONTACTS],
) -> ([[f64; 3]; MAX_CONTACTS], Vector6<f64>, f64) {
    let points: Vec<usize> = (0..MAX_CONTACTS).filter(|&p| stance[p]).collect();
    let nx = 6 + 3 * points.len();
    let mut p_diag = vec![0.0; nx];
    for (d, w) in p_diag.iter_mut().zip(&cfg.relaxation_weight) {
        *d = 2.0 * w;
    }
    for d in p_diag.iter_mut().skip(6) {
        *d = 2.0 * cfg.force_weight;
    }
    let p = CscMatrix::new(nx, nx, (0..=nx).collect(), (0..nx).collect(), p_diag);
    let rows = 6 + 6 * points.len();
    let mut a = DMatrix::<f64>::zeros(rows, nx);
    let mut b = vec![0.0; rows];
    for r in 0..6 {
        for c in 0..6 {
            a[(r, c)] = a_ff[(r, c)];
        }
        for (i, &pt) in points.iter().enumerate() {
            for ax in 0..3 {
                a[(r, 6 + 3 * i + ax)] = -jt_f[(r, 3 * pt + ax)];
            }
        }
        b[r] = -h_f[r];
    }
    // b − A x ≥ 0 per point: fz ≥ fz_min, |fx|, |fy| ≤ μ fz, fz ≤ cap.
    let mu = cfg.friction_coefficient;
    for (i, &pt) in points.iter().enumerate() {
        let (x, y, z) = (6 + 3 * i, 7 + 3 * i, 8 + 3 * i);
        let r0 = 6 + 6 * i;
        a[(r0, z)] = -1.0;
        b[r0] = -cfg.fz_min;
        for (k, (col, sign)) in [(x, 1.0), (x, -1.0), (y, 1.0), (y, -1.0)]
            .iter()
            .enumerate()
        {
            a[(r0 + 1 + k, *col)] = *sign;
            a[(r0 + 1 + k, z)] = -mu;
        }
        a[(r0 + 5, z)] = 1.0;
        b[r0 + 5] = caps[pt];
    }
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for c in 0..nx {
        for r in 0..rows {
            if a[(r, c)] != 0.0 {
                rowval.push(r);
                nzval.push(a[(r, c)]);
            }
        }
        colptr.push(nzval.len());
    }
    let a = CscMatrix::new(rows, nx, colptr, rowval, nzval);
    let cones = [
        SupportedConeT::ZeroConeT(6),
        SupportedConeT::NonnegativeConeT(6 * points.len()),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .max_iter(200)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&p, &vec![0.0; nx], &a, &b, &cones, settings).unwrap();
    solver.solve();
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "reference: {:?}",
        solver.solution.status
    );
    let x = &solver.solution.x;
    let mut f = [[0.0; 3]; MAX_CONTACTS];
    for (i, &pt) in points.iter().enumerate() {
        f[pt] = [x[6 + 3 * i], x[7 + 3 * i], x[8 + 3 * i]];
    }
    let delta = Vector6::from_fn(|k, _| x[k]);
    (f, delta, objective(cfg, &f, &delta))
}

fn objective(cfg: &QpConfig, f: &[[f64; 3]; MAX_CONTACTS], delta: &Vector6<f64>) -> f64 {
    let ff: f64 = f.iter().flatten().map(|x| x * x).sum();
    let dd: f64 = (0..6)
        .map(|k| cfg.relaxation_weight[k] * delta[k] * delta[k])
        .sum();
    cfg.force_weight * ff + dd
}

/// The QP's data at a random state: standing, or kneeling with the front legs up.
struct Sample {
    a_ff: Matrix6<f64>,
    jt_f: SMatrix<f64, 6, CONTACT_ROWS>,
    h_f: Vector6<f64>,
    stance: [bool; MAX_CONTACTS],
    load: [f64; 4],
}

fn sample(model: &Model, data: &mut Data, rng: &mut StdRng) -> Sample {
    let mut q = [0.0; 25];
    q[2] = rng.random_range(0.22..0.32);
    let rot = UnitQuaternion::from_euler_angles(
        rng.random_range(-0.15..0.15),
        rng.random_range(-0.15..0.15),
        rng.random_range(-3.0..3.0),
    );
    q[3..7].copy_from_slice(&[rot.w, rot.i, rot.j, rot.k]);
    for leg in 0..4 {
        q[7 + 3 * leg] = rng.random_range(-0.2..0.2);
        q[8 + 3 * leg] = rng.random_range(0.6..1.2);
        q[9 + 3 * leg] = rng.random_range(-2.2..-1.4);
    }
    for x in q.iter_mut().skip(19) {
        *x = rng.random_range(-0.5..0.5);
    }
    let v: Vec<f64> = (0..24).map(|_| rng.random_range(-0.5..0.5)).collect();
    update(model, data, &q, &v);
    let mut jac = Matrix6xX::zeros(24);
    let mut jt_f = SMatrix::<f64, 6, CONTACT_ROWS>::zeros();
    for pt in 0..MAX_CONTACTS {
        let name = if pt < 4 {
            FRAME_NAMES[1 + pt]
        } else {
            FRAME_NAMES[3 + pt]
        };
        frame_jacobian(model, data, model.frame(name).unwrap(), &mut jac);
        for ax in 0..3 {
            for r in 0..6 {
                jt_f[(r, 3 * pt + ax)] = jac[(ax, r)];
            }
        }
    }
    let a_ff = Matrix6::from_fn(|r, c| data.mass_matrix[(r, c)]);
    // The bias plus a demanded base acceleration: up to 3 m/s² sideways and forward, a
    // varying vertical one, and angular ones up to 20 rad/s², enough to leave the pyramid.
    let mut acc = Vector6::zeros();
    for k in 0..2 {
        acc[k] = rng.random_range(-3.0..3.0);
    }
    acc[2] = rng.random_range(-4.0..4.0);
    for k in 3..6 {
        acc[k] = rng.random_range(-20.0..20.0);
    }
    let h_f = Vector6::from_fn(|r, _| data.bias[r]) + a_ff * acc;
    let stance = match rng.random_range(0..6) {
        0 => [true, true, true, true, false, false],
        1 => [false, true, true, true, false, false],
        2 => [true, false, true, true, false, false],
        3 => [true, false, false, true, false, false],
        4 => [false, true, true, false, false, false],
        _ => [false, false, true, true, true, true],
    };
    let mut load = [1.0; 4];
    if rng.random_bool(0.3) {
        load[rng.random_range(0..4)] = rng.random_range(0.0..0.3);
    }
    Sample {
        a_ff,
        jt_f,
        h_f,
        stance,
        load,
    }
}

/// Solves `n` random samples with both solvers under `cfg`. Returns the worst force
/// difference (N), the worst relative objective excess over the reference, and the worst
/// difference of the relaxation δ.
fn compare(cfg: &QpConfig, n: usize, seed: u64) -> (f64, f64, f64) {
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let mut data = Data::new(&model);
    let mut qp = ContactQp::new(cfg, MAX_CONTACTS).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut worst_force, mut worst_objective, mut worst_delta, mut worst_row) =
        (0.0f64, f64::MIN, 0.0f64, 0.0f64);
    let mut with_active = 0;
    let mut most_iterations = 0;
    for _ in 0..n {
        let s = sample(&model, &mut data, &mut rng);
        qp.set_load_limit(s.load);
        let status = qp.solve(&s.a_ff, &s.jt_f, &s.h_f, &s.stance);
        assert_eq!(status, QpStatus::Solved);
        most_iterations = most_iterations.max(qp.iterations);
        if qp.iterations > 0 {
            with_active += 1;
        }
        let mut caps = [f64::INFINITY; MAX_CONTACTS];
        for (p, cap) in caps.iter_mut().enumerate() {
            let l = s.load.get(p).copied().unwrap_or(1.0);
            *cap = (cfg.fz_max * l).max(cfg.fz_min + 1.0);
        }
        let (f_ref, delta_ref, obj_ref) =
            reference(cfg, &s.a_ff, &s.jt_f, &s.h_f, &s.stance, &caps);
        for p in 0..MAX_CONTACTS {
            for (a, b) in qp.forces[p].iter().zip(&f_ref[p]) {
                worst_force = worst_force.max((a - b).abs());
            }
            if !s.stance[p] {
                assert_eq!(qp.forces[p], [0.0; 3]);
                continue;
            }
            // The rows hold.
            let [fx, fy, fz] = qp.forces[p];
            let mu = cfg.friction_coefficient;
            let violation = [
                cfg.fz_min - fz,
                fx.abs() - mu * fz,
                fy.abs() - mu * fz,
                fz - caps[p],
            ]
            .into_iter()
            .fold(f64::MIN, f64::max);
            worst_row = worst_row.max(violation);
        }
        // δ is the one of the six rows: A_ff δ = J_cᵀf − h.
        let mut rhs = -s.h_f;
        for (p, f) in qp.forces.iter().enumerate() {
            for (ax, fa) in f.iter().enumerate() {
                rhs += s.jt_f.column(3 * p + ax) * *fa;
            }
        }
        let residual = (s.a_ff * qp.delta - rhs).amax();
        assert!(residual < 1e-9, "base rows: {residual}");
        worst_delta = worst_delta.max((qp.delta - delta_ref).amax());
        let obj = objective(cfg, &qp.forces, &qp.delta);
        worst_objective = worst_objective.max((obj - obj_ref) / obj_ref.abs().max(1e-3));
    }
    println!(
        "Q1 = {:e}: {n} QPs, worst force difference {worst_force:.2e} N, δ difference \
         {worst_delta:.2e}, relative objective excess {worst_objective:.2e}, row violation \
         {worst_row:.2e} N; {with_active} needed active rows, at most {most_iterations} updates",
        cfg.force_weight
    );
    assert!(
        worst_row <= cfg.tolerance,
        "a row is violated by {worst_row} N"
    );
    // The samples exercise the active set, not only unconstrained minima.
    assert!(
        with_active > n / 4,
        "only {with_active} of {n} QPs had an active row"
    );
    (worst_force, worst_objective, worst_delta)
}

#[test]
fn forces_match_an_interior_point_solver_of_eq7_as_written() {
    // Well conditioned (the public LocoMan Q2 = [20, 20, 5, 1, 1, 0.2] against Q1 = 1e-3):
    // the minimum is sharp and both solvers must find the same forces.
    let mut cfg = WbicConfig::default().qp;
    cfg.force_weight = 1e-3;
    cfg.relaxation_weight = [20.0, 20.0, 5.0, 1.0, 1.0, 0.2];
    let (force, objective, delta) = compare(&cfg, 400, 7);
    assert!(force < 5e-6, "forces differ by {force} N");
    assert!(delta < 1e-7, "δ differs by {delta}");
    assert!(
        objective < 1e-11,
        "objective above the reference's by {objective}"
    );

    // The configured weights (Q1 = 1e-5 against Q2 up to 2e4): the internal forces between the
    // feet cost almost nothing, so forces agree only as far as the reference's own tolerance
    // resolves them; the objective and the net wrench (δ) are what must match.
    let cfg = WbicConfig::default().qp;
    let (force, objective, delta) = compare(&cfg, 400, 8);
    assert!(
        objective < 1e-11,
        "objective above the reference's by {objective}"
    );
    assert!(delta < 5e-7, "δ differs by {delta}");
    assert!(force < 0.5, "forces differ by {force} N");
}
