//! `motioncue fly`: 30 s of the default c172x take-off, twice.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// `fly --batch` with `args`, its outputs in `dir`; its stdout, once it has
/// succeeded.
pub fn fly_in(dir: &Path, args: &[&std::ffi::OsStr]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .arg("fly")
        .args(args)
        .args(["--batch", "--out"])
        .arg(dir)
        .output()
        .expect("motioncue runs");
    assert!(
        output.status.success(),
        "fly failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).expect("utf-8")
}

#[test]
fn thirty_seconds_of_flight_complete_deterministically_inside_the_limits() {
    let first = tempfile::tempdir().expect("temp dir");
    let second = tempfile::tempdir().expect("temp dir");
    let thirty = ["--duration", "30"].map(std::ffi::OsStr::new);
    let report = fly_in(first.path(), &thirty);
    fly_in(second.path(), &thirty);
    assert!(report.contains("real time"), "{report}");

    for file in ["aircraft_motion.csv", "platform.csv"] {
        let a = std::fs::read(first.path().join(file)).expect(file);
        let b = std::fs::read(second.path().join(file)).expect(file);
        assert!(!a.is_empty());
        assert!(a == b, "{file} differs between runs");
    }
    for plot in ["specific_force.png", "tilt.png", "legs.png", "forces.png"] {
        let bytes = std::fs::read(first.path().join(plot)).expect(plot);
        assert!(bytes.starts_with(b"\x89PNG"), "{plot}");
    }

    let motion = std::fs::read_to_string(first.path().join("aircraft_motion.csv")).expect("csv");
    let mut lines = motion.lines();
    assert_eq!(lines.next(), Some("t,fx,fy,fz,p,q,r"));
    // 120 Hz for 30 s, plus the initial row.
    let rows = lines.count();
    assert!((3600..=3602).contains(&rows), "{rows} rows");

    let summary: Value =
        serde_json::from_slice(&std::fs::read(first.path().join("summary.json")).expect("summary"))
            .expect("JSON");
    let number = |key: &str| summary[key].as_f64().unwrap_or_else(|| panic!("{key}"));
    // The default config is force-driven: the paper's controller and the plant.
    assert_eq!(summary["path"], "force");
    assert_eq!(summary["scheme"], "FDORTS-DP");
    let platform = std::fs::read_to_string(first.path().join("platform.csv")).expect("csv");
    let header = platform.lines().next().expect("header");
    assert!(
        header.ends_with(",force_n_6,saturated_mask") && header.contains(",leg_m_1,"),
        "{header}"
    );
    assert!(summary.get("least_spare_arm_angle_rad").is_none());
    assert!((number("duration_s") - 30.0).abs() < 0.01, "completed 30 s");
    let stroke = &summary["stroke_m"];
    let legs = &summary["leg_length_range_m"];
    assert!(legs[0].as_f64().expect("min") > stroke[0].as_f64().expect("stroke min"));
    assert!(legs[1].as_f64().expect("max") < stroke[1].as_f64().expect("stroke max"));
    assert!(number("max_abs_leg_force_n") <= number("force_limit_n"));
    assert!(summary["fidelity"]["specific_force"]["x"]["correlation"].is_f64());
    // The perception scores, beside the old keys.
    let scores = &summary["fidelity"]["scores"];
    for axis in ["fx", "fy", "fz", "p", "q", "r"] {
        for key in [
            "rms_error",
            "correlation",
            "wrong_sign_s",
            "missing_s",
            "false_s",
        ] {
            assert!(scores[axis][key].is_f64(), "scores.{axis}.{key}: {scores}");
        }
    }
    assert!(scores["overall"].as_f64().expect("overall") > 0.0);
}

#[test]
fn a_bad_aircraft_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("temp dir");
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args([
            "fly",
            "--aircraft",
            "no_such_plane",
            "--duration",
            "1",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .expect("runs");
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no_such_plane"), "{stderr}");
    assert!(!stderr.contains("panicked"));
}

#[test]
fn sigterm_ends_a_realtime_flight_with_its_outputs_and_a_whole_log() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let log = dir.path().join("run.mclog");
    let mut fly = crate::support::Process::start(&[
        "fly",
        "--realtime",
        "--duration",
        "60",
        "--out",
        out.to_str().expect("utf-8 path"),
        "--log",
        log.to_str().expect("utf-8 path"),
    ]);
    std::thread::sleep(std::time::Duration::from_secs(2));
    let (succeeded, lines) = fly.terminate();
    assert!(succeeded, "{lines:#?}");
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("summary written");
    let summary: serde_json::Value = serde_json::from_str(&summary).expect("JSON");
    let flown = summary["duration_s"].as_f64().expect("duration_s");
    assert!(flown > 0.5 && flown < 30.0, "stopped early: {flown} s");
    crate::support::assert_log_exports_whole(&log, &dir.path().join("csv"));
}
