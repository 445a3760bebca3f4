//! `motioncue paper` from outside: files, keys, determinism and the paper's claims
//! on the reference hexapod.

use std::process::Command;

use serde_json::Value;

fn paper(dir: &std::path::Path, extra: &[&str]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .arg("paper")
        .arg("--out")
        .arg(dir)
        .args(extra)
        .output()
        .expect("motioncue runs");
    assert!(
        output.status.success(),
        "paper failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).expect("utf-8 table")
}

fn scheme<'a>(summary: &'a Value, name: &str) -> &'a Value {
    summary["schemes"]
        .as_array()
        .expect("schemes")
        .iter()
        .find(|scheme| scheme["name"] == name)
        .unwrap_or_else(|| panic!("no scheme {name}"))
}

#[test]
fn paper_writes_every_output_deterministically() {
    let first = tempfile::tempdir().expect("temp dir");
    let second = tempfile::tempdir().expect("temp dir");
    let table = paper(first.path(), &[]);
    paper(second.path(), &[]);
    for name in ["CTC", "CTCRTS", "FDORTS", "FDORTS-DP"] {
        assert!(table.contains(name), "table lacks {name}:\n{table}");
    }

    let read = |dir: &tempfile::TempDir, file: &str| {
        std::fs::read(dir.path().join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
    };
    assert_eq!(read(&first, "summary.json"), read(&second, "summary.json"));
    for file in ["CTC.csv", "CTCRTS.csv", "FDORTS.csv", "FDORTS-DP.csv"] {
        assert_eq!(read(&first, file), read(&second, file), "{file} differs");
    }
    for plot in [
        "x.png",
        "y.png",
        "z.png",
        "rotations.png",
        "disturbance.png",
        "forces.png",
    ] {
        let bytes = read(&first, plot);
        assert!(bytes.starts_with(b"\x89PNG"), "{plot} is not a PNG");
    }

    let csv = String::from_utf8(read(&first, "FDORTS.csv")).expect("utf-8");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    for column in [
        "t",
        "ref_x",
        "shaped_y",
        "actual_yaw",
        "force_n_1",
        "saturated_6",
        "disturbance_true_n_1",
        "disturbance_est_n_6",
    ] {
        assert!(header.contains(&column), "CSV lacks {column}");
    }
    assert_eq!(lines.count(), 3000, "3 s at 1 kHz");

    let summary: Value = serde_json::from_slice(&read(&first, "summary.json")).expect("JSON");
    let fdorts = scheme(&summary, "FDORTS");
    for key in [
        "rms_error_m",
        "rms_error_rad",
        "windows",
        "max_abs_leg_force_n",
        "saturated_fraction",
        "disturbance_estimate_n",
        "diverged",
    ] {
        assert!(!fdorts[key].is_null(), "summary lacks {key}");
    }
    for axis in ["x", "y", "z"] {
        assert!(fdorts["windows"]["0-1"]["rms_error_m"][axis].is_f64());
        assert!(fdorts["windows"]["1-3"]["rms_error_m"][axis].is_f64());
    }
    assert_eq!(
        fdorts["disturbance_estimate_n"].as_array().map(Vec::len),
        Some(6)
    );
}

#[test]
fn the_reference_hexapod_shows_the_papers_ordering() {
    let dir = tempfile::tempdir().expect("temp dir");
    paper(dir.path(), &[]);
    let text = std::fs::read(dir.path().join("summary.json")).expect("summary");
    let summary: Value = serde_json::from_slice(&text).expect("JSON");
    let number = |scheme_name: &str, path: &[&str]| {
        let mut value = scheme(&summary, scheme_name);
        for key in path {
            value = &value[*key];
        }
        value
            .as_f64()
            .unwrap_or_else(|| panic!("{scheme_name} {path:?}"))
    };
    // CTC saturates; shaping keeps the actuators inside their limit.
    assert!(number("CTC", &["saturated_fraction"]) > 0.01);
    for name in ["CTCRTS", "FDORTS", "FDORTS-DP"] {
        assert_eq!(
            number(name, &["saturated_fraction"]),
            0.0,
            "{name} saturated"
        );
    }
    // After the disturbance, the FDO halves the heave error of plain shaping.
    let late_z = |name| number(name, &["windows", "1-3", "rms_error_m", "z"]);
    assert!(
        late_z("FDORTS") < 0.5 * late_z("CTCRTS"),
        "{} vs {}",
        late_z("FDORTS"),
        late_z("CTCRTS")
    );
    // The FDO's final estimate on leg 1 is near the true 100 N.
    let estimate = scheme(&summary, "FDORTS")["disturbance_estimate_n"][0]
        .as_f64()
        .expect("estimate");
    assert!((estimate - 100.0).abs() < 25.0, "leg 1 estimate {estimate}");
    for name in ["CTC", "CTCRTS", "FDORTS", "FDORTS-DP"] {
        assert_eq!(scheme(&summary, name)["diverged"], false, "{name} diverged");
    }
}

#[test]
fn paper_rejects_bad_arguments_clearly() {
    let dir = tempfile::tempdir().expect("temp dir");
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["paper", "--duration", "1", "--out"])
        .arg(dir.path())
        .output()
        .expect("runs");
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("duration_s") && stderr.contains("3 to 600 s"),
        "{stderr}"
    );
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["paper", "--schemes", "PID", "--out"])
        .arg(dir.path())
        .output()
        .expect("runs");
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("unknown control scheme `PID`"));
}
