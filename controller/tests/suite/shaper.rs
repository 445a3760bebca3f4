//! The trajectory shaper never demands more than the budget.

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
        Just(ShapingMode::DirectionPreserving)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Random references, random budgets, either mode: the shaped acceleration's leg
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
        let mut shaper = TrajectoryShaper::new(mode, config, &start);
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
    let mut shaper = TrajectoryShaper::new(ShapingMode::PerLeg, ShaperConfig::default(), &start);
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
        TrajectoryShaper::new(mode, ShaperConfig::default(), &Pose::zeros())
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
