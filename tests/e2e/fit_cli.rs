//! `motioncue platform fit` on the small linear rig, then `fly` on what it wrote:
//! one run gives a config that flies and uses most of the stroke; and on the
//! hobby crank-arm rig, whose fitted washout limits `cue` then uses.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

const SMALL_RIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/small-linear.toml");
const CRANK_RIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/crank-arm-hobby.toml");

fn motioncue(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(args)
        .output()
        .expect("motioncue runs")
}

fn succeeded(output: &Output) -> &[u8] {
    assert!(
        output.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    &output.stdout
}

/// A JSON array of numbers.
fn numbers(array: &Value) -> Vec<f64> {
    array
        .as_array()
        .unwrap_or_else(|| panic!("{array} is not an array"))
        .iter()
        .map(|value| value.as_f64().expect("number"))
        .collect()
}

fn json_file(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).expect("read")).expect("JSON")
}

#[test]
fn the_fitted_small_rig_flies_the_take_off_on_most_of_its_stroke() {
    let dir = tempfile::tempdir().expect("temp dir");
    let fitted = dir.path().join("rig.toml");
    let fitted = fitted.to_str().expect("utf-8");
    // As written, the small rig's washout limits (the reference hexapod's) do not fit.
    let output = motioncue(&["fly", "--config", SMALL_RIG, "--duration", "1"]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("washout.workspace"));

    let fit: Value = serde_json::from_slice(succeeded(&motioncue(&[
        "platform", "fit", "--config", SMALL_RIG, "--out", fitted, "--json",
    ])))
    .expect("JSON");
    assert_eq!(fit["written"], fitted);

    let description: Value = serde_json::from_slice(succeeded(&motioncue(&[
        "platform", "describe", "--config", fitted, "--json",
    ])))
    .expect("JSON");
    let stroke = numbers(&description["stroke_m"]);
    assert_eq!(stroke, [0.45, 0.6]);
    let neutral = numbers(&description["neutral_legs_m"]);
    // The fitted height puts every leg at mid-stroke, 0.525 m.
    for length in &neutral {
        assert!((length - 0.525).abs() < 1e-6, "{length}");
    }
    let height = fit["neutral_height_m"].as_f64().expect("height");
    assert!((description["neutral_height_m"].as_f64().expect("height") - height).abs() < 1e-12);

    let out = dir.path().join("fly");
    succeeded(&motioncue(&[
        "fly",
        "--config",
        fitted,
        "--duration",
        "30",
        "--batch",
        "--out",
        out.to_str().expect("utf-8"),
    ]));
    let summary = json_file(&out.join("summary.json"));
    let range = &summary["leg_length_range_m"];
    let shortest = range[0].as_f64().expect("min");
    let longest = range[1].as_f64().expect("max");
    assert!(shortest > stroke[0] && longest < stroke[1], "{range}");
    // The short side of the stroke from neutral, and the most of it any leg used.
    let short_side = neutral
        .iter()
        .map(|length| (length - stroke[0]).min(stroke[1] - length))
        .fold(f64::INFINITY, f64::min);
    let used = neutral
        .iter()
        .map(|length| (length - shortest).max(longest - length))
        .fold(0.0, f64::max);
    let share = used / short_side;
    assert!(
        share > 0.7,
        "the take-off used {:.0}% of the short side",
        100.0 * share
    );
    eprintln!(
        "legs {shortest:.4} to {longest:.4} m: {:.1}% of the short side ({short_side:.4} m)",
        100.0 * share
    );
}

#[test]
fn fit_refuses_a_margin_out_of_range_and_an_empty_workspace() {
    let output = motioncue(&["platform", "fit", "--config", SMALL_RIG, "--margin", "0.6"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("--margin") && stderr.contains("0.6"),
        "{stderr}"
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("short.toml");
    // Legs of 0.1 to 0.15 m cannot span joint circles 0.1 m apart and stand up.
    let text = std::fs::read_to_string(SMALL_RIG)
        .expect("read")
        .replace("min_length_m = 0.45", "min_length_m = 0.01")
        .replace("max_length_m = 0.6", "max_length_m = 0.05");
    std::fs::write(&path, text).expect("write");
    let output = motioncue(&["platform", "fit", "--config", path.to_str().expect("utf-8")]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("workspace is empty"), "{stderr}");
}

#[test]
fn fit_writes_crank_arm_washout_limits_within_the_rods_reach() {
    let dir = tempfile::tempdir().expect("temp dir");
    let fitted = dir.path().join("crank.toml");
    let fitted = fitted.to_str().expect("utf-8");
    let fit: Value = serde_json::from_slice(succeeded(&motioncue(&[
        "platform", "fit", "--config", CRANK_RIG, "--out", fitted, "--json",
    ])))
    .expect("JSON");
    assert_eq!(fit["written"], fitted);
    let written: toml::Table = std::fs::read_to_string(fitted)
        .expect("read")
        .parse()
        .expect("TOML");
    let workspace = &written["washout"]["workspace"];
    // The margin is 5% of the arms' 140 degrees, at both ends.
    let margin = workspace["arm_angle_margin_rad"]
        .as_float()
        .expect("margin");
    assert!(
        (margin - 0.05 * 140f64.to_radians()).abs() < 1e-9,
        "{margin}"
    );
    let heave = workspace["translation_limit_m"][2]
        .as_float()
        .expect("heave");
    let box_heave = written["envelope"]["pose"][2].as_float().expect("box");
    // Up, a rod uses 0.7 of its reach within about 40 mm, long before the arms'
    // limits; with the other axes too, within the 8.6 mm box. The washout's
    // limit is twice the box.
    assert!(
        (heave - 2.0 * box_heave).abs() < 1e-12,
        "{heave} {box_heave}"
    );
    assert!(heave > 0.015 && heave < 0.02, "{heave}");
    let pitch = workspace["rotation_limit_rad"][1]
        .as_float()
        .expect("pitch");
    let tilt = written["washout"]["tilt"]["angle_limit_rad"]
        .as_float()
        .expect("tilt");
    assert!(tilt < pitch && pitch < 0.1, "tilt {tilt}, pitch {pitch}");
    let input = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/flights/takeoff.csv");
    let output = dir.path().join("references.csv");
    succeeded(&motioncue(&[
        "cue",
        "--config",
        fitted,
        "--input",
        input,
        "--output",
        output.to_str().expect("utf-8"),
    ]));
}
