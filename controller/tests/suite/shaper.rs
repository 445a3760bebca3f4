//! The trajectory shaper never demands more than the budget.

use controller::control::force_allocation::kinetic_energy_weights;
use controller::{ShaperConfig, ShapingMode, TrajectoryShaper};
use platform::{LegVector, Pose, TaskTrajectory, Twist};
use proptest::prelude::*;

use crate::support::{reference, workspace_pose};

fn six(range: f64) -> impl Strategy<Value = Twist> {
    prop::array::uniform6(-range..range).prop_map(|values| Twist::from_column_slice(&values))
}

fn mode() -> impl Strategy<Value = ShapingMode> {
    prop_oneof![
        Just(ShapingMode::PerLeg),
        Just(ShapingMode::DirectionPreserving),
        Just(ShapingMode::LeastDistortion)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Random references, random budgets, any mode: the shaped acceleration's leg
    /// forces, recomputed here from eq. 1, stay inside the budget at every tick.
    #[test]
    fn shaped_forces_never_exceed_the_budget(
        mode in mode(),
        start in workspace_pose(),
        targets in prop::collection::vec((workspace_pose(), six(5.0), six(200.0)), 20),
        budget in prop::array::uniform6(300.0..2000.0f64),
        reserve in 0.0..200.0f64,
    ) {
        let model = reference();
        let config = ShaperConfig { reserve_n: reserve, ..ShaperConfig::default() };
        let mut shaper = TrajectoryShaper::new(&model, mode, config, &start);
        let budget = LegVector::from_column_slice(&budget);
        for (pose, twist, twist_rate) in targets {
            let target = TaskTrajectory { pose, twist, twist_rate };
            let shaped = shaper.step(&model, &target, &budget, 1e-3).expect("shapes");
            let desired = shaped.trajectory;
            let legs = model.legs(&desired.pose);
            let task = model.task_space_dynamics(&legs, &desired.twist);
            let forces = legs.jacobian.transpose().lu()
                .solve(&(task.mass * desired.twist_rate + task.bias)).expect("regular");
            for leg in 0..6 {
                let allowed = (budget[leg] - reserve).max(0.0);
                prop_assert!(forces[leg].abs() <= allowed * (1.0 + 1e-9) + 1e-6,
                    "{mode:?} leg {} needs {} N of {allowed} N", leg + 1, forces[leg]);
            }
            prop_assert!((forces - shaped.shaped_force_n).amax() < 1e-6 * forces.amax().max(1.0));
        }
    }
}

#[test]
fn a_feasible_reference_passes_through_unchanged() {
    let model = reference();
    let start = Pose::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut shaper =
        TrajectoryShaper::new(&model, ShapingMode::PerLeg, ShaperConfig::default(), &start);
    let target = TaskTrajectory {
        pose: start,
        twist: Twist::zeros(),
        twist_rate: Twist::new(0.5, 0.0, 0.0, 0.0, 0.0, 0.0),
    };
    let shaped = shaper
        .step(&model, &target, &LegVector::repeat(2000.0), 1e-3)
        .expect("shapes");
    assert!(!shaped.limited);
    assert_eq!(shaped.trajectory.twist_rate, target.twist_rate);
    assert_eq!(shaped.required_force_n, shaped.shaped_force_n);
}

#[test]
fn direction_preserving_mode_keeps_the_direction_and_per_leg_mode_turns_it() {
    let model = reference();
    let target = TaskTrajectory {
        pose: Pose::zeros(),
        twist: Twist::zeros(),
        twist_rate: Twist::new(40.0, 40.0, 0.0, 0.0, 0.0, 0.0),
    };
    let budget = LegVector::repeat(2000.0);
    let shape = |mode| {
        TrajectoryShaper::new(&model, mode, ShaperConfig::default(), &Pose::zeros())
            .step(&model, &target, &budget, 1e-3)
            .expect("shapes")
    };
    let kept = shape(ShapingMode::DirectionPreserving);
    assert!(kept.limited);
    let acceleration = kept.trajectory.twist_rate;
    let scale = acceleration[0] / 40.0;
    assert!(scale > 0.0 && scale < 1.0);
    assert!((acceleration - target.twist_rate * scale).amax() < 1e-9);

    let turned = shape(ShapingMode::PerLeg);
    assert!(turned.limited);
    let acceleration = turned.trajectory.twist_rate;
    let off_axis = acceleration.fixed_rows::<4>(2).amax();
    assert!(
        off_axis > 0.1,
        "per-leg clamping should couple into other axes: {acceleration:?}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// On the reference's own pose and twist the shaper wants exactly the
    /// reference's acceleration. Over budget, the least-distortion mode's
    /// acceleration has forces inside the budget (recomputed here from eq. 1),
    /// and no feasible acceleration sampled around it is nearer the wanted one
    /// in the kinetic-energy metric: the optimum is checked by probing, not by
    /// the solver's own conditions.
    #[test]
    fn least_distortion_changes_the_acceleration_least(
        pose in workspace_pose(),
        twist in six(2.0),
        wanted in six(120.0),
        budget in prop::array::uniform6(900.0..2000.0f64),
        probes in prop::collection::vec(six(1.0), 48),
    ) {
        let model = reference();
        let config = ShaperConfig { reserve_n: 0.0, ..ShaperConfig::default() };
        let target = TaskTrajectory { pose, twist, twist_rate: wanted };
        let mut shaper = TrajectoryShaper::new(&model, ShapingMode::LeastDistortion, config, &pose);
        shaper.start_on(&target);
        let budget = LegVector::from_column_slice(&budget);
        let shaped = shaper.step(&model, &target, &budget, 1e-3).expect("shapes");
        let legs = model.legs(&pose);
        let task = model.task_space_dynamics(&legs, &twist);
        let jacobian_transpose = legs.jacobian.transpose().lu();
        let forces_for = |acceleration: &Twist| {
            jacobian_transpose.solve(&(task.mass * acceleration + task.bias)).expect("regular")
        };
        let inside = |forces: &LegVector, slack: f64| {
            (0..6).all(|leg| forces[leg].abs() <= budget[leg] * (1.0 + slack) + 1e-6)
        };
        let weights = kinetic_energy_weights(&model);
        let cost = |acceleration: &Twist| {
            (0..6).map(|axis| weights[axis] * (acceleration[axis] - wanted[axis]).powi(2)).sum::<f64>()
        };
        let chosen = shaped.trajectory.twist_rate;
        prop_assert!(inside(&forces_for(&chosen), 1e-9), "{:?}", forces_for(&chosen));
        if !shaped.limited {
            prop_assert_eq!(chosen, wanted);
            return Ok(());
        }
        prop_assert!(!inside(&shaped.required_force_n, 0.0));
        let best = cost(&chosen);
        for probe in &probes {
            for step in [1e-3, 1e-2, 1e-1] {
                let candidate = chosen + probe * step * (1.0 + wanted.amax());
                if inside(&forces_for(&candidate), 0.0) {
                    prop_assert!(cost(&candidate) >= best * (1.0 - 1e-9) - 1e-9,
                        "a feasible acceleration {candidate:?} costs {} < {best}", cost(&candidate));
                }
            }
        }
    }
}
