//! Rigid-body model and dynamics of LocoMan for the whole-body controller: forward kinematics,
//! frame poses, world-aligned frame Jacobians and J̇q̇, the mass matrix (CRBA), and the bias and
//! gravity forces (RNEA), for the floating-base tree of the robot description.
//!
//! An immutable [`Model`] (topology, joint placements, inertias) built from a
//! [`locoman_description::Description`], a preallocated [`Data`] workspace, and algorithms as free
//! functions that write into `Data` — nothing allocates after [`Data::new`].
//!
//! ```
//! use locoman_model::{Model, Data, update};
//!
//! let model = Model::new(&locoman_description::Description::locoman());
//! let mut data = Data::new(&model);
//! let mut q = model.neutral();
//! q[2] = 0.3;
//! let v = vec![0.0; model.nv];
//! update(&model, &mut data, &q, &v);
//! // Standing still, the gravity force on the base is the weight.
//! let weight = model.total_mass() * 9.81;
//! assert!((data.gravity[2] - weight).abs() < 1e-9);
//! ```
//!
//! # Coordinates (stated once, used everywhere)
//!
//! - Configuration `q` (length `nq` = 7 + joints = 25): base position `p_WB` in the world (m),
//!   base orientation as a unit quaternion `(w, x, y, z)` rotating base vectors into the world,
//!   then the joint angles in body order (= the 18-entry LCM joint order).
//! - Velocity `v` (length `nv` = 6 + joints = 24): linear velocity of the base origin **in the
//!   world frame** `v_WB_W`, angular velocity of the base **in the base frame** `ω_WB_B`, then
//!   joint rates. This is MuJoCo's free-joint convention and the one of `estimator_state_t`; the
//!   appendix's x_torso ∈ R⁶ is this tangent space.
//! - Generalized forces are dual to `v`: a force on the base in the world frame, a torque about
//!   the base origin in the base frame, then joint torques. The equations of motion read
//!   `A(q) v̇ + b(q, v) + g(q) = τ + Jᵀ f`.
//! - Frame Jacobians are world-aligned: `[ṗ_WF; ω_WF] = J_F(q) v`, with `ṗ_WF` the velocity of
//!   the frame origin in the world and `ω_WF` the frame's angular velocity in the world;
//!   `J̇q̇` is in the same frame: `[p̈_WF; ω̇_WF] = J_F v̇ + J̇_F v`.
//! - The world's z axis points up; gravity is `(0, 0, −9.81)` m/s² unless set otherwise.

#![allow(non_snake_case)] // Frame and matrix names carry their meaning (X_WB, J_WF, A).

mod algorithms;
mod model;

pub use algorithms::{
    center_of_mass, crba, forward_kinematics, forward_kinematics_velocity, frame_jacobian,
    frame_jdot_v, frame_pose, gravity_forces, integrate, rnea, update,
};
pub use model::{Data, FrameId, Model, ModelError, TaskFrames};
