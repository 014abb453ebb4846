//! Kinematics and dynamics algorithms (Featherstone's spatial algebra in body coordinates).
//!
//! Spatial vectors are kept as pairs of 3-vectors: motion = (angular ω, linear v of the body
//! origin), force = (moment n about the body origin, force f), both in the body's own frame.
//! Body `i`'s joint maps parent to child motion with `R = R_PB[i]`, `t = p_PJ[i]`:
//! `ω_i = Rᵀ ω_p + s q̇`, `v_i = Rᵀ (v_p + ω_p × t)`; forces go back with `f_p = R f_i`,
//! `n_p = R n_i + t × f_p`.

use nalgebra::{DMatrix, Matrix3, Matrix6xX, UnitQuaternion, Vector3, Vector6};

use crate::model::{skew, Data, FrameId, Model, TaskFrames};

#[inline(always)]
fn v3(s: &[f64], i: usize) -> Vector3<f64> {
    Vector3::new(s[i], s[i + 1], s[i + 2])
}

/// Rotation about the unit `axis` by the angle with sine `s` and cosine `c` (Rodrigues).
#[inline(always)]
fn axis_rotation(axis: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let k = skew(axis);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// `R · Rot_k(θ)` for the coordinate axis `k` (0 x, 1 y, 2 z), from sin θ and cos θ: column k
/// stays, the other two turn in their plane.
#[inline(always)]
fn rotate_columns(R: &Matrix3<f64>, k: u8, c: f64, s: f64) -> Matrix3<f64> {
    let (a, b) = match k {
        0 => (1, 2),
        1 => (2, 0),
        _ => (0, 1),
    };
    let mut out = *R;
    let (ca, cb) = (R.column(a).into_owned(), R.column(b).into_owned());
    out.set_column(a, &(ca * c + cb * s));
    out.set_column(b, &(cb * c - ca * s));
    out
}

/// Base orientation from the configuration's quaternion (w, x, y, z); normalized here, so a
/// slightly denormalized quaternion from integration is harmless.
#[inline]
fn base_rotation(q: &[f64]) -> Matrix3<f64> {
    let quat = nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]);
    *UnitQuaternion::from_quaternion(quat)
        .to_rotation_matrix()
        .matrix()
}

/// Forward kinematics: the world pose of every body (`data.R_WB`, `data.p_WB`).
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    assert_eq!(
        q.len(),
        model.nq,
        "q has {} entries, the model nq = {}",
        q.len(),
        model.nq
    );
    data.R_WB[0] = base_rotation(q);
    data.p_WB[0] = v3(q, 0);
    for i in 1..model.nbodies {
        let p = model.parent[i];
        let (s, c) = q[6 + i].sin_cos();
        let R_WP = data.R_WB[p];
        data.p_WB[i] = data.p_WB[p] + R_WP * model.p_PJ[i];
        let identity = model.R_PJ_identity[i];
        let kind = model.axis_kind[i];
        if kind < 3 {
            // A rotation about a coordinate axis mixes two columns only.
            let (R_PB, R_WB) = if identity {
                (
                    rotate_columns(&Matrix3::identity(), kind, c, s),
                    rotate_columns(&R_WP, kind, c, s),
                )
            } else {
                let R_PB = rotate_columns(&model.R_PJ[i], kind, c, s);
                (R_PB, R_WP * R_PB)
            };
            data.R_PB[i] = R_PB;
            data.R_WB[i] = R_WB;
        } else {
            let R_PB = model.R_PJ[i] * axis_rotation(&model.axis[i], s, c);
            data.R_PB[i] = R_PB;
            data.R_WB[i] = R_WP * R_PB;
        }
    }
    data.velocities_valid = false;
}

/// Forward kinematics with velocities: poses, body velocities and the velocity-product
/// accelerations that [`frame_jdot_v`] needs.
pub fn forward_kinematics_velocity(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics(model, data, q);
    forward_velocities(model, data, v);
}

/// Body velocities and the body accelerations at v̇ = 0 without gravity (the velocity-product
/// terms), for the configuration of the last [`forward_kinematics`].
fn forward_velocities(model: &Model, data: &mut Data, v: &[f64]) {
    assert_eq!(
        v.len(),
        model.nv,
        "v has {} entries, the model nv = {}",
        v.len(),
        model.nv
    );
    let R0 = data.R_WB[0];
    data.w[0] = v3(v, 3);
    data.vl[0] = R0.transpose() * v3(v, 0);
    data.aw[0] = Vector3::zeros();
    data.al[0] = -data.w[0].cross(&data.vl[0]);
    for i in 1..model.nbodies {
        let p = model.parent[i];
        let Rt = data.R_PB[i].transpose();
        let t = &model.p_PJ[i];
        let sqd = model.axis[i] * v[5 + i];
        let (wp, vp, awp, alp) = (data.w[p], data.vl[p], data.aw[p], data.al[p]);
        let w = Rt * wp + sqd;
        let vl = Rt * (vp + wp.cross(t));
        data.aw[i] = Rt * awp + w.cross(&sqd);
        data.al[i] = Rt * (alp + awp.cross(t)) + vl.cross(&sqd);
        data.w[i] = w;
        data.vl[i] = vl;
    }
    data.velocities_valid = true;
}

/// Spatial force `I a + v ×* (I v)` of a rigid body with mass `m`, first moment `h` and
/// inertia `I` about its origin, moving with (ω, v) and accelerating with (α, a).
#[inline(always)]
fn body_force(
    m: f64,
    h: &Vector3<f64>,
    I: &Matrix3<f64>,
    w: &Vector3<f64>,
    vl: &Vector3<f64>,
    aw: &Vector3<f64>,
    al: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let P = vl * m + w.cross(h);
    let L = I * w + h.cross(vl);
    let n = I * aw + h.cross(al) + w.cross(&L) + vl.cross(&P);
    let f = al * m + aw.cross(h) + w.cross(&P);
    (n, f)
}

/// Backward pass: joint torques from body forces (which it accumulates into parents), and the
/// base's generalized force in our coordinates (world force, body torque).
fn backward_pass(model: &Model, data: &mut Data, out: Out) {
    for i in (1..model.nbodies).rev() {
        let p = model.parent[i];
        let (n, f) = (data.fn_[i], data.ff[i]);
        let tau_i = model.axis[i].dot(&n);
        let R = &data.R_PB[i];
        let fp = R * f;
        let np = R * n + model.p_PJ[i].cross(&fp);
        data.fn_[p] += np;
        data.ff[p] += fp;
        out.get(data)[5 + i] = tau_i;
    }
    let base_force = data.R_WB[0] * data.ff[0];
    let base_moment = data.fn_[0];
    let tau = out.get(data);
    tau.fixed_rows_mut::<3>(0).copy_from(&base_force);
    tau.fixed_rows_mut::<3>(3).copy_from(&base_moment);
}

#[derive(Clone, Copy)]
enum Out {
    Tau,
    Bias,
    Gravity,
}

impl Out {
    fn get(self, data: &mut Data) -> &mut nalgebra::DVector<f64> {
        match self {
            Out::Tau => &mut data.tau,
            Out::Bias => &mut data.bias,
            Out::Gravity => &mut data.gravity,
        }
    }
}

/// Body accelerations due to gravity, body frame: the base accelerating upward at −g.
#[inline(always)]
fn gravity_acceleration(model: &Model, data: &Data, i: usize) -> Vector3<f64> {
    data.R_WB[i].transpose() * (-model.gravity)
}

/// Each body's force `I (a + a_g) + v ×* (I v)` from the stored velocities and accelerations,
/// gravity added, into `data.fn_`, `data.ff`.
fn body_forces_with_gravity(model: &Model, data: &mut Data) {
    for i in 0..model.nbodies {
        let al = data.al[i] + gravity_acceleration(model, data, i);
        let (n, f) = body_force(
            model.mass[i],
            &model.h[i],
            &model.I_O[i],
            &data.w[i],
            &data.vl[i],
            &data.aw[i],
            &al,
        );
        data.fn_[i] = n;
        data.ff[i] = f;
    }
}

/// `b(q, v) + g(q)` into `data.bias`, from the velocities of the last [`forward_velocities`].
fn bias_from_velocities(model: &Model, data: &mut Data) {
    body_forces_with_gravity(model, data);
    backward_pass(model, data, Out::Bias);
}

/// `g(q)` into `data.gravity`, for the configuration of the last [`forward_kinematics`].
fn gravity_from_kinematics(model: &Model, data: &mut Data) {
    for i in 0..model.nbodies {
        let al = gravity_acceleration(model, data, i);
        data.fn_[i] = model.h[i].cross(&al);
        data.ff[i] = al * model.mass[i];
    }
    backward_pass(model, data, Out::Gravity);
}

/// Recursive Newton–Euler: the generalized forces `A v̇ + b + g` for (q, v, v̇), into
/// `data.tau` (also returned).
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    vdot: &[f64],
) -> &'d nalgebra::DVector<f64> {
    assert_eq!(
        vdot.len(),
        model.nv,
        "v̇ has {} entries, the model nv = {}",
        vdot.len(),
        model.nv
    );
    forward_kinematics(model, data, q);
    forward_velocities(model, data, v);
    // Add the acceleration terms to the velocity-product accelerations, body by body.
    let R0 = data.R_WB[0];
    // Base: α = ω̇, a = R0ᵀ v̇_W (the −ω × v part is already in data.al[0]).
    data.aw[0] += v3(vdot, 3);
    data.al[0] += R0.transpose() * v3(vdot, 0);
    for i in 1..model.nbodies {
        let p = model.parent[i];
        let Rt = data.R_PB[i].transpose();
        let t = &model.p_PJ[i];
        // The velocity-product part of body i's acceleration came from its parent's; rebuild
        // it from the parent's now complete acceleration plus the joint's own terms.
        let sqd = model.axis[i] * v[5 + i];
        let sqdd = model.axis[i] * vdot[5 + i];
        let (awp, alp) = (data.aw[p], data.al[p]);
        data.aw[i] = Rt * awp + data.w[i].cross(&sqd) + sqdd;
        data.al[i] = Rt * (alp + awp.cross(t)) + data.vl[i].cross(&sqd);
    }
    body_forces_with_gravity(model, data);
    backward_pass(model, data, Out::Tau);
    // The stored accelerations now include v̇: they no longer are J̇q̇'s.
    data.velocities_valid = false;
    &data.tau
}

/// Gravity forces `g(q)` into `data.gravity`.
pub fn gravity_forces(model: &Model, data: &mut Data, q: &[f64]) {
    forward_kinematics(model, data, q);
    gravity_from_kinematics(model, data);
}

/// The mass matrix `A(q)` into `data.mass_matrix`, by the composite rigid-body algorithm.
pub fn crba(model: &Model, data: &mut Data, q: &[f64]) {
    forward_kinematics(model, data, q);
    crba_from_kinematics(model, data);
}

fn crba_from_kinematics(model: &Model, data: &mut Data) {
    let n = model.nbodies;
    for i in 0..n {
        data.cm[i] = model.mass[i];
        data.ch[i] = model.h[i];
        data.cI[i] = model.I_O[i];
    }
    // Composite inertias, leaves first, moved into each parent's frame and origin.
    for i in (1..n).rev() {
        let p = model.parent[i];
        let R = &data.R_PB[i];
        let t = &model.p_PJ[i];
        let m = data.cm[i];
        let h = R * data.ch[i];
        let I = R * data.cI[i] * R.transpose();
        let (tx, hx) = (skew(t), skew(&h));
        data.cI[p] += I - (tx * tx) * m - tx * hx - hx * tx;
        data.ch[p] += h + t * m;
        data.cm[p] += m;
    }
    let A: &mut DMatrix<f64> = &mut data.mass_matrix;
    let R0 = data.R_WB[0];
    for i in 1..n {
        let col = 5 + i;
        let s = &model.axis[i];
        let mut nn = data.cI[i] * s;
        let mut ff = s.cross(&data.ch[i]);
        A[(col, col)] = s.dot(&nn);
        let mut j = i;
        loop {
            let p = model.parent[j];
            let R = &data.R_PB[j];
            let fp = R * ff;
            nn = R * nn + model.p_PJ[j].cross(&fp);
            ff = fp;
            if p == 0 {
                break;
            }
            j = p;
            let a = model.axis[j].dot(&nn);
            A[(5 + j, col)] = a;
            A[(col, 5 + j)] = a;
        }
        let lin = R0 * ff;
        for k in 0..3 {
            A[(k, col)] = lin[k];
            A[(col, k)] = lin[k];
            A[(3 + k, col)] = nn[k];
            A[(col, 3 + k)] = nn[k];
        }
    }
    // Entries between joints on different branches are never written: zero since Data::new.
    let (m, h, I) = (data.cm[0], data.ch[0], data.cI[0]);
    let lin_ang = -(R0 * skew(&h));
    for r in 0..3 {
        for c in 0..3 {
            A[(r, c)] = if r == c { m } else { 0.0 };
            A[(r, 3 + c)] = lin_ang[(r, c)];
            A[(3 + c, r)] = lin_ang[(r, c)];
            A[(3 + r, 3 + c)] = I[(r, c)];
        }
    }
}

/// Pose of a frame in the world, `(R_WF, p_WF)`, after [`forward_kinematics`].
pub fn frame_pose(model: &Model, data: &Data, frame: FrameId) -> (Matrix3<f64>, Vector3<f64>) {
    let f = &model.frames[frame.0];
    let R = &data.R_WB[f.body];
    (R * f.R_BF, data.p_WB[f.body] + R * f.p_BF)
}

/// The world-aligned Jacobian `J_WF` (6 × nv, linear rows first) of a frame into `J`, after
/// [`forward_kinematics`].
pub fn frame_jacobian(model: &Model, data: &Data, frame: FrameId, J: &mut Matrix6xX<f64>) {
    let f = &model.frames[frame.0];
    let p_WF = data.p_WB[f.body] + data.R_WB[f.body] * f.p_BF;
    J.fill(0.0);
    let mut j = f.body;
    while j != 0 {
        let a = data.R_WB[j] * model.axis[j];
        let lin = a.cross(&(p_WF - data.p_WB[j]));
        let col = 5 + j;
        for k in 0..3 {
            J[(k, col)] = lin[k];
            J[(3 + k, col)] = a[k];
        }
        j = model.parent[j];
    }
    let R0 = &data.R_WB[0];
    let r = p_WF - data.p_WB[0];
    let lin_ang = -(skew(&r) * R0);
    for a in 0..3 {
        J[(a, a)] = 1.0;
        for b in 0..3 {
            J[(a, 3 + b)] = lin_ang[(a, b)];
            J[(3 + a, 3 + b)] = R0[(a, b)];
        }
    }
}

/// `J̇_WF v` of a frame (linear, then angular; world-aligned like [`frame_jacobian`]): the
/// frame origin's acceleration and the frame's angular acceleration at v̇ = 0. Needs the
/// velocities of the last [`update`] or [`forward_kinematics_velocity`].
pub fn frame_jdot_v(model: &Model, data: &Data, frame: FrameId) -> Vector6<f64> {
    assert!(
        data.velocities_valid,
        "frame_jdot_v needs update(q, v) first"
    );
    let f = &model.frames[frame.0];
    let b = f.body;
    let r = &f.p_BF;
    let (w, vl, aw, al) = (&data.w[b], &data.vl[b], &data.aw[b], &data.al[b]);
    let lin = al + aw.cross(r) + w.cross(&(vl + w.cross(r)));
    let R = &data.R_WB[b];
    let (lin, ang) = (R * lin, R * aw);
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

/// Total mass and centre of mass in the world, after [`forward_kinematics`].
pub fn center_of_mass(model: &Model, data: &Data) -> (f64, Vector3<f64>) {
    let mut m = 0.0;
    let mut mc = Vector3::zeros();
    for i in 0..model.nbodies {
        m += model.mass[i];
        mc += data.p_WB[i] * model.mass[i] + data.R_WB[i] * model.h[i];
    }
    (m, mc / m)
}

/// The full model update of a control tick: forward kinematics, body velocities, mass matrix
/// `A`, `b + g` and `g`. Frame Jacobians and J̇q̇ follow with [`TaskFrames::update`].
pub fn update(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics(model, data, q);
    forward_velocities(model, data, v);
    crba_from_kinematics(model, data);
    bias_from_velocities(model, data);
    gravity_from_kinematics(model, data);
}

impl TaskFrames {
    /// Jacobians and J̇q̇ of every task frame, after [`update`].
    pub fn update(&mut self, model: &Model, data: &Data) {
        for (k, &f) in self.frames.iter().enumerate() {
            frame_jacobian(model, data, f, &mut self.jacobians[k]);
            self.jdot_v[k] = frame_jdot_v(model, data, f);
        }
    }
}

/// `q ⊕ v·dt` on the configuration manifold: the base moves with its world-frame linear
/// velocity, turns with its body-frame angular velocity, joints add their rates.
pub fn integrate(model: &Model, q: &[f64], v: &[f64], dt: f64, out: &mut [f64]) {
    for k in 0..3 {
        out[k] = q[k] + v[k] * dt;
    }
    let quat = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]));
    let turned = quat * UnitQuaternion::from_scaled_axis(v3(v, 3) * dt);
    out[3] = turned.w;
    out[4] = turned.i;
    out[5] = turned.j;
    out[6] = turned.k;
    for i in 7..model.nq {
        out[i] = q[i] + v[i - 1] * dt;
    }
}
