//! Crank-arm (rotary) rigs: the closed-form inverse kinematics against an
//! independent construction, the Jacobian against finite differences, forward
//! kinematics round trips, and the geometry errors.

use nalgebra::{Matrix3, Vector3};
use platform::{
    ConfigError, ForwardKinematics, KinematicsError, LegVector, PlatformConfig, PlatformModel,
    Pose, twist_from_pose_rate,
};
use proptest::prelude::*;

const HOBBY_TOML: &str = include_str!("../../../configs/crank-arm-hobby.toml");

fn hobby() -> PlatformModel {
    PlatformConfig::from_toml(HOBBY_TOML)
        .and_then(|config| config.validate())
        .expect("the hobby crank-arm config is valid")
}

fn error_of(text: &str) -> ConfigError {
    match PlatformConfig::from_toml(text).and_then(|config| config.validate()) {
        Ok(_) => panic!("should be refused"),
        Err(error) => error,
    }
}

/// `Rz(yaw) Ry(pitch) Rx(roll)` multiplied out from the three elementary rotations.
fn rotation(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// The arm's tip rebuilt from the config's own numbers: the motor on the base
/// circle, the arm's zero direction, and the axis, by Rodrigues' formula.
fn tip_from_config(model: &PlatformModel, actuator: usize, angle: f64) -> Vector3<f64> {
    let config = PlatformConfig::from_toml(HOBBY_TOML).expect("parses");
    let rotary = config.actuators.rotary.expect("rotary");
    let axis = Vector3::from(rotary.motor_axes[actuator]).normalize();
    let zero = Vector3::from(rotary.arm_zero_directions[actuator]).normalize();
    let turned = zero * angle.cos()
        + axis.cross(&zero) * angle.sin()
        + axis * axis.dot(&zero) * (1.0 - angle.cos());
    model.base_joints_m()[actuator] + 0.1 * turned
}

fn platform_joint(model: &PlatformModel, pose: &Pose, actuator: usize) -> Vector3<f64> {
    Vector3::new(pose[0], pose[1], pose[2] - model.neutral_height_m())
        + rotation(pose[3], pose[4], pose[5]) * model.platform_joints_m()[actuator]
}

/// Poses within about a third of the hobby rig's reach, kept to reachable ones.
fn hobby_pose() -> impl Strategy<Value = Pose> {
    (
        -0.04..0.04f64,
        -0.04..0.04f64,
        -0.04..0.04f64,
        -0.2..0.2f64,
        -0.2..0.2f64,
        -0.3..0.3f64,
    )
        .prop_map(|(x, y, z, roll, pitch, yaw)| Pose::new(x, y, z, roll, pitch, yaw))
        .prop_filter("reachable", |pose| hobby().arm_angles(pose).is_ok())
}

/// Reachable poses whose rods all use less than 99% of their reach. Within a
/// few 1e-5 of full reach (the rod square to the arm's swing, where the angle
/// folds back) the angle's third derivative is so large that a 1e-6 central
/// difference is off by 0.07% (CI found 378.13 against an exact 377.88, which a
/// 1e-7 step reproduces to 7 digits), and Newton from neutral needs more than its
/// 25 iterations. The cueing keeps rods within 70% of their reach.
fn hobby_pose_short_of_full_reach() -> impl Strategy<Value = Pose> {
    hobby_pose().prop_filter("short of full reach", |pose| {
        hobby()
            .arm_angles(pose)
            .is_ok_and(|arms| arms.reach_used.amax() < 0.99)
    })
}

#[test]
fn the_hobby_rig_stands_at_zero_at_neutral() {
    let model = hobby();
    let neutral = model.arm_angles(&Pose::zeros()).expect("neutral");
    // The neutral height was chosen so that the arms stand horizontal (0 deg).
    assert!(neutral.angles_rad.amax() < 1e-5, "{:?}", neutral.angles_rad);
    assert!(model.crank_arms().is_some());
    assert!(!model.is_force_driven());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn the_solved_angle_closes_the_rod(pose in hobby_pose()) {
        let model = hobby();
        let arms = model.arm_angles(&pose).expect("reachable");
        for actuator in 0..6 {
            let tip = tip_from_config(&model, actuator, arms.angles_rad[actuator]);
            let rod = (platform_joint(&model, &pose, actuator) - tip).norm();
            prop_assert!((rod - 0.3).abs() < 1e-12, "actuator {}: rod {rod}", actuator + 1);
        }
    }

    #[test]
    fn the_jacobian_matches_finite_differences(pose in hobby_pose_short_of_full_reach()) {
        let model = hobby();
        let jacobian = model.arm_angles(&pose).expect("reachable").jacobian;
        let step = 1e-6;
        for axis in 0..6 {
            let mut ahead = pose;
            ahead[axis] += step;
            let mut behind = pose;
            behind[axis] -= step;
            let (Ok(ahead), Ok(behind)) = (model.arm_angles(&ahead), model.arm_angles(&behind))
            else {
                continue;
            };
            let finite_difference = (ahead.angles_rad - behind.angles_rad) / (2.0 * step);
            let mut rate = Pose::zeros();
            rate[axis] = 1.0;
            let analytic = jacobian * twist_from_pose_rate(&pose, &rate);
            let error = (finite_difference - analytic).amax();
            prop_assert!(error < 1e-6 * analytic.amax().max(1.0), "axis {axis}: {error:e}");
        }
    }

    #[test]
    fn forward_kinematics_inverts_the_arm_angles(pose in hobby_pose_short_of_full_reach()) {
        let model = hobby();
        let angles = model.arm_angles(&pose).expect("reachable").angles_rad;
        let solved = ForwardKinematics::new()
            .solve_arm_angles(&model, &angles)
            .expect("converges");
        prop_assert!((solved - pose).amax() < 1e-9, "{solved:?} for {pose:?}");
        // And independently: every rod closes at the solved pose.
        for actuator in 0..6 {
            let tip = tip_from_config(&model, actuator, angles[actuator]);
            let rod = (platform_joint(&model, &solved, actuator) - tip).norm();
            prop_assert!((rod - 0.3).abs() < 1e-10);
        }
    }
}

#[test]
fn unreachable_poses_name_the_actuator() {
    let model = hobby();
    // 0.2 m up: no 0.1 m arm and 0.3 m rod reach the joints.
    match model.arm_angles(&Pose::new(0.0, 0.0, -0.2, 0.0, 0.0, 0.0)) {
        Err(KinematicsError::RodCannotClose { actuator, k, reach }) => {
            assert_eq!(actuator, 1);
            assert!(k.abs() > reach);
        }
        other => panic!("{other:?}"),
    }
    // 12 cm down: the rods close, but the arms would swing past -70 deg.
    match model.arm_angles(&Pose::new(0.0, 0.0, 0.12, 0.0, 0.0, 0.0)) {
        Err(KinematicsError::ArmOutOfLimits {
            actuator,
            angle_deg,
            min_deg,
            ..
        }) => {
            assert_eq!(actuator, 1);
            assert!(angle_deg < min_deg && min_deg == -70.0, "{angle_deg}");
        }
        other => panic!("{other:?}"),
    }
    let error = ForwardKinematics::new()
        .solve_arm_angles(&model, &LegVector::from_element(1.5))
        .expect_err("past the limits");
    assert!(error.to_string().contains("actuator 1"), "{error}");
    let error = model
        .legs(&Pose::zeros())
        .lengths_m
        .iter()
        .all(|length| length.is_finite());
    assert!(error);
}

#[test]
fn bad_geometry_names_the_actuator_and_the_value() {
    let cases = [
        // Rods too short to reach the top frame at neutral.
        (
            "rod_length_m = 0.3",
            "rod_length_m = 0.15",
            "actuators.rotary.rod_length_m",
            "actuator 1",
        ),
        // Limits that keep the arm off its neutral angle (0 deg).
        (
            "arm_angle_limits_deg = [-70.0, 70.0]",
            "arm_angle_limits_deg = [10.0, 70.0]",
            "actuators.rotary.arm_angle_limits_deg",
            "actuator 1",
        ),
        // Coincident motors.
        (
            "base_pair_half_spacing_deg = 15.0",
            "base_pair_half_spacing_deg = 0.0",
            "geometry",
            "actuators 1 and 6",
        ),
        // An axis of zero length.
        (
            "    [-0.707107, 0.707107, 0.0],\n    [0.707107, 0.707107, 0.0],",
            "    [0.0, 0.0, 0.0],\n    [0.707107, 0.707107, 0.0],",
            "actuators.rotary.motor_axes[0]",
            "[0.0000, 0.0000, 0.0000]",
        ),
        // An arm zero along its axis.
        (
            "    [0.707107, 0.707107, 0.0],\n    [0.707107, -0.707107, 0.0],",
            "    [-0.707107, 0.707107, 0.0],\n    [0.707107, -0.707107, 0.0],",
            "actuators.rotary.arm_zero_directions[0]",
            "not along the motor axis",
        ),
        // Six arm lengths expected, two given.
        (
            "arm_length_m = 0.1",
            "arm_length_m = [0.1, 0.1]",
            "actuators.rotary.arm_length_m",
            "2 values",
        ),
        // A stroke on crank arms.
        (
            "kind = \"rotary\"",
            "kind = \"rotary\"\nmin_length_m = 0.2",
            "actuators.min_length_m",
            "no leg stroke",
        ),
    ];
    for (from, to, key, detail) in cases {
        assert!(HOBBY_TOML.contains(from), "{from}");
        let error = error_of(&HOBBY_TOML.replacen(from, to, 1));
        let text = error.to_string();
        assert!(text.contains(key), "{key}: {text}");
        assert!(text.contains(detail), "{detail}: {text}");
    }
    // Limits beyond a half turn, and a missing table.
    let error = error_of(&HOBBY_TOML.replace("[-70.0, 70.0]", "[-70.0, 200.0]"));
    assert!(error.to_string().contains("200"), "{error}");
    let without_table = &HOBBY_TOML[..HOBBY_TOML.find("[actuators.rotary]").expect("table")];
    let error = error_of(without_table);
    assert!(matches!(error, ConfigError::Missing { ref key, .. } if key == "actuators.rotary"));
}

#[test]
fn a_crank_arm_rig_is_not_force_driven() {
    let model = hobby();
    let error = model
        .check_force_driven("the plant simulator")
        .expect_err("crank arms");
    let text = error.to_string();
    assert!(
        text.contains("rotary") && text.contains("the plant simulator"),
        "{text}"
    );
}
