//! One full model update of a control tick — forward kinematics, A, b + g, g, and the
//! Jacobians and J̇q̇ of every task frame — allocates nothing after warm-up.

#![allow(non_snake_case)] // matrix and frame names (J, R_WB) as in the dynamics code

use locoman_description::Description;
use locoman_model::{update, Data, Model, TaskFrames};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

#[test]
fn a_full_model_update_allocates_nothing_after_warm_up() {
    let model = Model::new(&Description::locoman());
    let mut data = Data::new(&model);
    let mut tasks = TaskFrames::new(&model, &locoman_description::END_EFFECTOR_FRAMES).unwrap();
    let mut q = model.neutral();
    q[2] = 0.3;
    let v: Vec<f64> = (0..model.nv).map(|i| 0.01 * i as f64).collect();
    update(&model, &mut data, &q, &v);
    tasks.update(&model, &data);
    let before = alloc_count::allocations();
    for k in 0..100 {
        q[7 + k % 18] += 0.001;
        update(&model, &mut data, &q, &v);
        tasks.update(&model, &data);
    }
    let allocated = alloc_count::allocations() - before;
    assert_eq!(
        allocated, 0,
        "100 model updates allocated {allocated} times"
    );
    assert!(data.mass_matrix[(0, 0)] > 0.0);
}
