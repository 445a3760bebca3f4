//! `motioncue platform describe | ik | fk` from outside.

use std::process::{Command, Output};

use serde_json::Value;

fn motioncue(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(args)
        .output()
        .expect("motioncue runs")
}

fn json_of(output: &Output) -> Value {
    assert!(
        output.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("stdout is JSON")
}

fn stderr_of(output: &Output) -> String {
    assert!(!output.status.success(), "should have failed");
    String::from_utf8_lossy(&output.stderr).into_owned()
}

const REFERENCE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/configs/reference-hexapod.toml"
);

#[test]
fn help_lists_the_platform_commands() {
    let output = motioncue(&["--help"]);
    assert!(output.status.success());
    assert!(String::from_utf8_lossy(&output.stdout).contains("platform"));
    let output = motioncue(&["platform", "--help"]);
    let text = String::from_utf8_lossy(&output.stdout).into_owned();
    for command in ["describe", "ik", "fk"] {
        assert!(text.contains(command), "{text}");
    }
}

#[test]
fn describe_prints_the_geometry_as_json() {
    let description = json_of(&motioncue(&[
        "platform", "describe", "--config", REFERENCE, "--json",
    ]));
    for key in ["base_joints_m", "platform_joints_m"] {
        let joints = description[key].as_array().expect(key);
        assert_eq!(joints.len(), 6);
        assert!(
            joints
                .iter()
                .all(|joint| joint.as_array().map(Vec::len) == Some(3))
        );
    }
    assert_eq!(description["neutral_height_m"], 1.8);
    assert_eq!(description["stroke_m"], serde_json::json!([1.6, 2.4]));
    assert_eq!(description["force_limit_n"], 2000.0);
    // Joints lie on the configured circles.
    let radius = |joint: &Value| joint[0].as_f64().unwrap().hypot(joint[1].as_f64().unwrap());
    assert!((radius(&description["base_joints_m"][0]) - 0.9).abs() < 1e-12);
    assert!((radius(&description["platform_joints_m"][0]) - 0.7).abs() < 1e-12);
    // Text output works too, and the default config is the reference hexapod.
    let text = motioncue(&["platform", "describe"]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("reference hexapod"));
}

#[test]
fn ik_then_fk_returns_the_pose() {
    let pose = ["0.3", "-0.2", "0.05", "0.04", "-0.03", "0.1"];
    let mut args = vec!["platform", "ik", "--config", REFERENCE, "--pose"];
    args.extend(pose);
    let ik = json_of(&motioncue(&args));
    let legs: Vec<String> = ik["legs_m"]
        .as_array()
        .expect("legs_m")
        .iter()
        .map(|leg| leg.as_f64().expect("number").to_string())
        .collect();
    assert_eq!(legs.len(), 6);
    let mut args = vec!["platform", "fk", "--config", REFERENCE, "--legs"];
    args.extend(legs.iter().map(String::as_str));
    let fk = json_of(&motioncue(&args));
    for (name, expected) in ["x", "y", "z", "roll", "pitch", "yaw"].iter().zip(pose) {
        let value = fk["pose"][name].as_f64().expect(name);
        let expected: f64 = expected.parse().expect("number");
        assert!(
            (value - expected).abs() < 1e-9,
            "{name}: {value} vs {expected}"
        );
    }
}

#[test]
fn poses_take_negative_numbers_in_any_notation() {
    let run = motioncue(&[
        "platform", "ik", "--pose", "-1e-3", "0", "-2E-3", "0", "-0.01", "0",
    ]);
    assert!(run.status.success(), "{}", stderr_of(&run));
    assert_eq!(json_of(&run)["legs_m"].as_array().map(Vec::len), Some(6));
}

#[test]
fn unreachable_pose_and_legs_fail_with_a_clear_error() {
    let stderr = stderr_of(&motioncue(&[
        "platform", "ik", "--pose", "0", "0", "-0.9", "0", "0", "0",
    ]));
    assert!(
        stderr.contains("pose is not reachable") && stderr.contains("outside the stroke"),
        "{stderr}"
    );
    let stderr = stderr_of(&motioncue(&[
        "platform", "fk", "--legs", "1.8", "1.8", "1.8", "1.8", "1.8", "3.0",
    ]));
    assert!(
        stderr.contains("leg 6 would be 3.000000 m long"),
        "{stderr}"
    );
    let stderr = stderr_of(&motioncue(&[
        "platform", "ik", "--pose", "0", "NaN", "0", "0", "0", "0",
    ]));
    assert!(
        stderr.contains("pose: y = NaN is not a finite number"),
        "{stderr}"
    );
}

#[test]
fn bad_config_and_bad_arguments_fail_without_a_panic() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(REFERENCE)
        .expect("reference")
        .replace("mass_kg = 45.2", "mass_kg = -3.0");
    std::fs::write(&path, text).expect("write");
    let path = path.to_str().expect("utf-8 path");
    let stderr = stderr_of(&motioncue(&["platform", "describe", "--config", path]));
    assert!(stderr.contains("`payload.mass_kg` = -3"), "{stderr}");
    let stderr = stderr_of(&motioncue(&[
        "platform",
        "describe",
        "--config",
        "/nonexistent.toml",
    ]));
    assert!(stderr.contains("/nonexistent.toml"), "{stderr}");
    // Five numbers where six are needed is a usage error.
    let output = motioncue(&["platform", "ik", "--pose", "0", "0", "0", "0", "0"]);
    assert_eq!(output.status.code(), Some(2));
    for output in [
        motioncue(&["platform", "describe", "--config", path]),
        motioncue(&["platform", "ik", "--pose", "0", "0", "0", "0", "0"]),
    ] {
        assert!(!String::from_utf8_lossy(&output.stderr).contains("panicked"));
    }
}

#[test]
fn envelope_and_moog_tables_are_validated() {
    let dir = tempfile::tempdir().expect("temp dir");
    let reference = std::fs::read_to_string(REFERENCE).expect("reference");
    for (from, to, expected) in [
        (
            "pose = [0.2, 0.2, 0.05, 0.14, 0.14, 0.14]",
            "pose = [0.6, 0.6, 0.3, 0.14, 0.14, 0.14]",
            "envelope.pose",
        ),
        (
            "velocity = [0.5, 0.5, 0.4, 0.6, 0.6, 0.8]",
            "velocity = [0.5, 0.5, -0.4, 0.6, 0.6, 0.8]",
            "envelope `velocity[2]` = -0.4",
        ),
        ("rate_hz = 60.0", "rate_hz = 0.0", "`moog.rate_hz` = 0"),
        (
            "heave_offset_m = 0.0",
            "heave_ofset_m = 0.0",
            "heave_ofset_m",
        ),
    ] {
        assert!(reference.contains(from), "{from}");
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, reference.replace(from, to)).expect("write");
        let path = path.to_str().expect("utf-8");
        if expected == "envelope.pose" {
            // `platform describe` warns of an envelope the legs cannot reach;
            // where it drives it is no error, as the driver brakes the legs.
            let output = motioncue(&["platform", "describe", "--config", path]);
            assert!(output.status.success());
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert!(
                stderr.contains("warning") && stderr.contains(expected),
                "{stderr}"
            );
            let stderr = stderr_of(&motioncue(&[
                "cue",
                "--config",
                path,
                "--input",
                "/nonexistent.csv",
                "--output",
                "/nonexistent-dir/x.csv",
            ]));
            assert!(
                !stderr.contains(expected) && stderr.contains("/nonexistent"),
                "{expected}: {stderr}"
            );
            continue;
        }
        let stderr = stderr_of(&motioncue(&["platform", "describe", "--config", path]));
        assert!(stderr.contains(expected), "{expected}: {stderr}");
    }
}

const CRANK_ARM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/crank-arm-hobby.toml");

#[test]
fn a_crank_arm_rig_is_described_and_its_kinematics_round_trip() {
    let output = motioncue(&["platform", "describe", "--config", CRANK_ARM, "--json"]);
    assert!(
        !String::from_utf8_lossy(&output.stderr).contains("warning"),
        "the shipped envelope fits"
    );
    let description = json_of(&output);
    assert_eq!(description["actuator_kind"], "rotary");
    assert_eq!(description["arms"].as_array().map(Vec::len), Some(6));
    assert!(description.get("stroke_m").is_none());
    assert!(description.get("mass_kg").is_none(), "no payload");
    let neutral = &description["neutral_arm_angles"];
    for actuator in 0..6 {
        let rad = neutral["rad"][actuator].as_f64().expect("rad");
        let deg = neutral["deg"][actuator].as_f64().expect("deg");
        assert!((rad.to_degrees() - deg).abs() < 1e-9 && deg.abs() < 1e-3);
    }
    let x = &description["reach"]["single_axis"]["x"];
    assert!(x[0].as_f64().expect("-x") > 0.05 && x[1].as_f64().expect("+x") > 0.05);

    let pose = ["0.01", "-0.005", "-0.01", "0.05", "-0.03", "0.08"];
    let mut args = vec!["platform", "ik", "--config", CRANK_ARM, "--pose"];
    args.extend(pose);
    let angles = json_of(&motioncue(&args))["arm_angles"]["deg"].clone();
    let degrees: Vec<String> = (0..6)
        .map(|actuator| format!("{}", angles[actuator].as_f64().expect("angle")))
        .collect();
    let mut args = vec!["platform", "fk", "--config", CRANK_ARM, "--angles-deg"];
    args.extend(degrees.iter().map(String::as_str));
    let solved = json_of(&motioncue(&args))["pose"].clone();
    for (axis, value) in ["x", "y", "z", "roll", "pitch", "yaw"].iter().zip(pose) {
        let expected: f64 = value.parse().expect("number");
        let got = solved[axis].as_f64().expect(axis);
        assert!(
            (got - expected).abs() < 1e-9,
            "{axis}: {got} against {expected}"
        );
    }
    // Leg lengths mean nothing to crank arms, and a pose out of reach names the actuator.
    let stderr = stderr_of(&motioncue(&[
        "platform", "fk", "--config", CRANK_ARM, "--legs", "1", "1", "1", "1", "1", "1",
    ]));
    assert!(stderr.contains("crank arms"), "{stderr}");
    let stderr = stderr_of(&motioncue(&[
        "platform", "ik", "--config", CRANK_ARM, "--pose", "0", "0", "0.12", "0", "0", "0",
    ]));
    assert!(
        stderr.contains("actuator 1") && stderr.contains("limits"),
        "{stderr}"
    );
}

#[test]
fn fit_prints_the_neutral_height_and_the_reach() {
    let fitted = json_of(&motioncue(&[
        "platform", "fit", "--config", REFERENCE, "--margin", "0.05", "--json",
    ]));
    // Mid-stroke is 2.0 m: the circular layout's legs are all equal at neutral.
    let height = fitted["neutral_height_m"].as_f64().expect("height");
    assert!(height > 1.8 && height < 2.0, "{height}");
    for travel in fitted["neutral_travel"].as_array().expect("travel") {
        assert!(travel.as_f64().expect("travel").abs() < 1e-6, "{travel}");
    }
    let box_half_widths = fitted["reach"]["box_half_widths"].as_array().expect("box");
    assert_eq!(box_half_widths.len(), 6);
    assert!(fitted.get("written").is_none());
}
