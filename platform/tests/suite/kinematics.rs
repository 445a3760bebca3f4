//! Kinematics invariants on the reference hexapod: FK inverts IK, and J and Jdot
//! match central finite differences.

use nalgebra::{Matrix6, Rotation3, Vector3};
use platform::{
    ForwardKinematics, KinematicsError, LegKinematics, LegVector, PlatformModel, Pose, Twist,
};
use proptest::prelude::*;

use crate::support::{reference, workspace_pose};

fn any_twist() -> impl Strategy<Value = Twist> {
    prop::array::uniform6(-2.0..2.0f64).prop_map(|values| Twist::from_column_slice(&values))
}

/// IK a small time step either side of `legs`, moving with a constant `twist`,
/// for central differences: `(ahead, behind, step_s)`.
fn either_side(
    model: &PlatformModel,
    legs: &LegKinematics,
    twist: &Twist,
) -> (LegKinematics, LegKinematics, f64) {
    let step_s = 1e-6;
    let velocity = Vector3::new(twist[0], twist[1], twist[2]);
    let omega = Vector3::new(twist[3], twist[4], twist[5]);
    let at = |time_s: f64| {
        let turn = Rotation3::new(omega * time_s).into_inner();
        model.legs_at(
            &(legs.position_m + velocity * time_s),
            &(turn * legs.rotation),
        )
    };
    (at(step_s), at(-step_s), step_s)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn forward_kinematics_inverts_inverse_kinematics(pose in workspace_pose()) {
        let model = reference();
        let legs = model.inverse_kinematics(&pose).expect("filtered reachable");
        let solved = ForwardKinematics::new().solve(&model, &legs.lengths_m).expect("converges");
        prop_assert!((solved - pose).amax() < 1e-9, "pose {pose:?} solved as {solved:?}");
    }

    #[test]
    fn warm_started_forward_kinematics_tracks_a_moving_platform(
        start in workspace_pose(),
        offset in prop::array::uniform6(-0.002..0.002f64),
    ) {
        let model = reference();
        let mut solver = ForwardKinematics::new();
        solver.warm_start(start);
        let target = start + Pose::from_column_slice(&offset);
        prop_assume!(model.inverse_kinematics(&target).is_ok());
        let legs = model.legs(&target).lengths_m;
        let solved = solver.solve(&model, &legs).expect("converges");
        prop_assert!((solved - target).amax() < 1e-9);
        prop_assert_eq!(solver.last_pose(), solved);
    }

    #[test]
    fn jacobian_matches_central_differences(pose in workspace_pose(), twist in any_twist()) {
        let model = reference();
        let legs = model.legs(&pose);
        let (ahead, behind, step) = either_side(&model, &legs, &twist);
        let numeric = (ahead.lengths_m - behind.lengths_m) / (2.0 * step);
        let analytic = legs.leg_velocities(&twist);
        prop_assert!((numeric - analytic).amax() < 1e-7, "J twist {analytic:?} vs {numeric:?}");
    }

    #[test]
    fn jacobian_dot_matches_central_differences(pose in workspace_pose(), twist in any_twist()) {
        let model = reference();
        let legs = model.legs(&pose);
        let (ahead, behind, step) = either_side(&model, &legs, &twist);
        let numeric: Matrix6<f64> = (ahead.jacobian - behind.jacobian) / (2.0 * step);
        let analytic = legs.jacobian_dot(&twist);
        prop_assert!((numeric - analytic).amax() < 1e-6, "Jdot\n{analytic}\nvs\n{numeric}");
    }

    /// Whatever the input, IK and FK answer with a value or an error, never a panic,
    /// and what they accept is inside the stroke.
    #[test]
    fn arbitrary_input_never_panics(
        pose in prop::array::uniform6(prop_oneof![any::<f64>(), -3.0..3.0f64]),
        lengths in prop::array::uniform6(prop_oneof![any::<f64>(), 1.5..2.4f64]),
    ) {
        let model = reference();
        let [min_m, max_m] = model.stroke_m();
        if let Ok(legs) = model.inverse_kinematics(&Pose::from_column_slice(&pose)) {
            prop_assert!(legs.lengths_m.iter().all(|l| (min_m..=max_m).contains(l)));
        }
        let lengths = LegVector::from_column_slice(&lengths);
        if let Ok(solved) = ForwardKinematics::new().solve(&model, &lengths) {
            prop_assert!((model.legs(&solved).lengths_m - lengths).amax() < 1e-9);
        }
    }
}

#[test]
fn reference_hexapod_reaches_half_a_metre_in_x_and_y_together() {
    let model = reference();
    let [min_m, max_m] = model.stroke_m();
    let mut shortest = f64::INFINITY;
    let mut longest = f64::NEG_INFINITY;
    for i in 0..=20 {
        for j in 0..=20 {
            let x = -0.5 + f64::from(i) * 0.05;
            let y = -0.5 + f64::from(j) * 0.05;
            let legs = model
                .inverse_kinematics(&Pose::new(x, y, 0.0, 0.0, 0.0, 0.0))
                .unwrap_or_else(|error| panic!("({x}, {y}) unreachable: {error}"));
            shortest = shortest.min(legs.lengths_m.min());
            longest = longest.max(legs.lengths_m.max());
        }
    }
    // The config promises stroke to spare at both ends for heave and rotation.
    assert!(
        shortest - min_m > 0.15,
        "only {} m spare at the short end",
        shortest - min_m
    );
    assert!(
        max_m - longest > 0.15,
        "only {} m spare at the long end",
        max_m - longest
    );
}

#[test]
fn unreachable_pose_is_an_error_naming_the_leg() {
    let model = reference();
    let error = model
        .inverse_kinematics(&Pose::new(0.0, 0.0, -0.6, 0.0, 0.0, 0.0))
        .unwrap_err();
    match error {
        KinematicsError::OutOfStroke {
            length_m, max_m, ..
        } => assert!(length_m > max_m),
        other => panic!("expected OutOfStroke, got {other:?}"),
    }
    assert!(
        error
            .to_string()
            .contains("outside the stroke [1.6, 2.4] m")
    );
}

#[test]
fn nan_pose_and_nan_legs_are_errors_naming_the_element() {
    let model = reference();
    let error = model
        .inverse_kinematics(&Pose::new(0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0))
        .unwrap_err();
    assert_eq!(error.to_string(), "pose: z = NaN is not a finite number");
    let mut lengths = model.legs(&Pose::zeros()).lengths_m;
    lengths[3] = f64::INFINITY;
    let error = ForwardKinematics::new()
        .solve(&model, &lengths)
        .unwrap_err();
    assert_eq!(
        error.to_string(),
        "leg lengths: leg 4 = inf is not a finite number"
    );
}

#[test]
fn non_convergence_is_an_error_and_keeps_the_warm_start() {
    let model = reference();
    let start = Pose::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut solver = ForwardKinematics::new().with_max_iterations(1);
    solver.warm_start(start);
    let far = model
        .legs(&Pose::new(-0.4, 0.4, 0.05, 0.1, -0.1, 0.15))
        .lengths_m;
    model.check_stroke(&far, 0.0).expect("a reachable pose");
    match solver.solve(&model, &far) {
        Err(KinematicsError::NoConvergence {
            iterations: 1,
            residual_m,
        }) => {
            assert!(residual_m > 1e-6)
        }
        other => panic!("expected NoConvergence, got {other:?}"),
    }
    assert_eq!(solver.last_pose(), start);
}

#[test]
fn out_of_stroke_legs_are_an_error() {
    let model = reference();
    let mut lengths = model.legs(&Pose::zeros()).lengths_m;
    lengths[1] = 1.5;
    let error = ForwardKinematics::new()
        .solve(&model, &lengths)
        .unwrap_err();
    assert_eq!(
        error,
        KinematicsError::OutOfStroke {
            leg: 2,
            length_m: 1.5,
            min_m: 1.6,
            max_m: 2.4
        }
    );
    // An end stop compressed by 2 mm reads beyond the stroke; a margin accepts it.
    lengths[1] = 1.598;
    let mut tolerant = ForwardKinematics::new().with_stroke_margin(0.005);
    let pose = tolerant.solve(&model, &lengths).expect("within the margin");
    assert!((model.legs(&pose).lengths_m - lengths).amax() < 1e-9);
}

#[test]
fn jacobian_maps_leg_forces_to_the_wrench() {
    let model = reference();
    let legs = model.legs(&Pose::new(0.1, -0.2, 0.05, 0.1, 0.0, -0.1));
    let forces = LegVector::new(100.0, -50.0, 20.0, 0.0, 10.0, -5.0);
    let wrench = legs.wrench_from_leg_forces(&forces);
    let mut force = Vector3::zeros();
    let mut moment = Vector3::zeros();
    for leg in 0..6 {
        let along = legs.directions[leg] * forces[leg];
        force += along;
        moment += legs.arms_m[leg].cross(&along);
    }
    assert!((Vector3::new(wrench[0], wrench[1], wrench[2]) - force).amax() < 1e-12);
    assert!((Vector3::new(wrench[3], wrench[4], wrench[5]) - moment).amax() < 1e-12);
}

proptest! {
    /// The plant's Jacobian-free leg geometry agrees with `J twist` and `J^T F`.
    #[test]
    fn leg_geometry_matches_the_jacobian(
        pose in workspace_pose(),
        twist in any_twist(),
        forces in prop::array::uniform6(-2000.0..2000.0f64),
    ) {
        let model = reference();
        let legs = model.legs(&pose);
        let geometry = model.leg_geometry_at(&legs.position_m, &legs.rotation);
        prop_assert_eq!(geometry.lengths_m, legs.lengths_m);
        prop_assert!((geometry.leg_velocities(&twist) - legs.leg_velocities(&twist)).amax() < 1e-12);
        let forces = LegVector::from_column_slice(&forces);
        prop_assert!((geometry.wrench_from_leg_forces(&forces) - legs.wrench_from_leg_forces(&forces)).amax() < 1e-9);
    }
}

#[test]
fn poses_past_the_euler_singularity_or_half_a_turn_are_refused() {
    let model = reference();
    for (pose, element) in [
        (
            Pose::new(0.0, 0.0, 0.0, 0.0, std::f64::consts::PI, 0.0),
            "pitch",
        ),
        (Pose::new(0.0, 0.0, 0.0, -1.6, 0.0, 0.0), "roll"),
        (Pose::new(0.0, 0.0, 0.0, 0.0, 0.0, 100.0), "yaw"),
    ] {
        let error = model.inverse_kinematics(&pose).unwrap_err();
        assert!(
            matches!(error, KinematicsError::RotationOutOfRange { element: e, .. } if e == element),
            "{error}"
        );
        assert!(error.to_string().contains(element), "{error}");
    }
    model
        .inverse_kinematics(&Pose::new(0.0, 0.0, 0.0, 0.1, -0.1, 3.0))
        .map(|_| ())
        .or_else(|error| match error {
            KinematicsError::OutOfStroke { .. } => Ok(()),
            other => Err(other),
        })
        .expect("inside the angle limits, only the stroke decides");
}
