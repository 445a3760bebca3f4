//! Dynamics invariants: task space (eq. 1) and joint space (eq. 4) agree, `M` is
//! symmetric positive definite, and the block solve matches a plain solve.

use platform::{LegVector, Pose, Twist};
use proptest::prelude::*;

use crate::support::{reference, workspace_pose};

fn six(range: f64) -> impl Strategy<Value = Twist> {
    prop::array::uniform6(-range..range).prop_map(|values| Twist::from_column_slice(&values))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Leg forces from eq. 1 reproduce eq. 4 with `Lddot = J Xddot + Jdot Xdot` (eq. 2).
    #[test]
    fn joint_space_and_task_space_dynamics_agree(
        pose in workspace_pose(),
        twist in six(3.0),
        twist_rate in six(30.0),
    ) {
        let model = reference();
        let legs = model.legs(&pose);
        let task = model.task_space_dynamics(&legs, &twist);
        let wrench = task.mass * twist_rate + task.bias;
        let forces: LegVector = legs.jacobian.transpose().lu().solve(&wrench).expect("regular");
        let leg_acceleration = legs.jacobian * twist_rate + legs.jacobian_dot(&twist) * twist;
        let joint = model.joint_space_dynamics(&legs, &twist).expect("regular");
        let joint_forces = joint.mass * leg_acceleration + joint.bias;
        let scale = forces.amax().max(1.0);
        prop_assert!((joint_forces - forces).amax() < 1e-9 * scale,
            "task {forces:?} vs joint {joint_forces:?}");
        prop_assert!((joint.inverse_jacobian * legs.jacobian - nalgebra::Matrix6::identity()).amax() < 1e-9);
    }

    #[test]
    fn mass_matrices_are_symmetric_positive_definite(pose in workspace_pose(), twist in six(3.0)) {
        let model = reference();
        let legs = model.legs(&pose);
        let task = model.task_space_dynamics(&legs, &twist);
        let joint = model.joint_space_dynamics(&legs, &twist).expect("regular");
        for mass in [task.mass, joint.mass] {
            prop_assert!((mass - mass.transpose()).amax() < 1e-9 * mass.amax());
            prop_assert!(mass.symmetric_eigen().eigenvalues.min() > 0.0);
        }
    }

    #[test]
    fn block_solve_matches_a_plain_solve(pose in workspace_pose(), twist in six(3.0), wrench in six(3000.0)) {
        let model = reference();
        let legs = model.legs(&pose);
        let task = model.task_space_dynamics(&legs, &twist);
        let plain = task.mass.lu().solve(&(wrench - task.bias)).expect("regular");
        let block = model.twist_rate(&legs.rotation, &twist, &wrench);
        prop_assert!((plain - block).amax() < 1e-9 * plain.amax().max(1.0));
    }
}

#[test]
fn static_forces_carry_the_weight() {
    let model = reference();
    let legs = model.legs(&Pose::zeros());
    let forces = model.static_leg_forces(&legs).expect("regular");
    let wrench = legs.wrench_from_leg_forces(&forces);
    let weight = model.mass_kg() * model.gravity_mps2();
    // Legs push up (-z) with the weight, and cancel the moment of the weight about
    // the origin (zero here: the centre of mass is on the z axis).
    assert!((wrench[2] + weight).abs() < 1e-9 * weight);
    assert!(wrench.fixed_rows::<2>(0).amax() < 1e-9 * weight);
    assert!(wrench.fixed_rows::<3>(3).amax() < 1e-9 * weight);
    // By symmetry, the six legs share the load equally.
    assert!((forces.max() - forces.min()) < 1e-9 * weight);
    assert!(forces.min() > weight / 6.0);
}

#[test]
fn bias_is_gravity_alone_at_rest_and_grows_with_spin() {
    let model = reference();
    let legs = model.legs(&Pose::new(0.0, 0.0, 0.0, 0.2, 0.0, 0.0));
    let at_rest = model.task_space_dynamics(&legs, &Twist::zeros()).bias;
    let weight = model.mass_kg() * model.gravity_mps2();
    assert!((at_rest[2] + weight).abs() < 1e-9);
    // Rolled 0.2 rad, the centre of mass 0.25 m above the origin swings out to +y,
    // so the weight twists about x: moment -c_b x m g has x component -(c_b,y m g).
    let c_y = 0.25 * 0.2f64.sin();
    assert!(
        (at_rest[3] + c_y * weight).abs() < 1e-9,
        "moment {}",
        at_rest[3]
    );
    let spinning = model
        .task_space_dynamics(&legs, &Twist::new(0.0, 0.0, 0.0, 0.0, 0.0, 2.0))
        .bias;
    // Spinning about z flings the offset centre of mass outwards: a centripetal term.
    assert!((spinning - at_rest).fixed_rows::<3>(0).norm() > 1.0);
}
