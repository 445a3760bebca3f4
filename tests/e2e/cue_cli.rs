//! `motioncue cue` from outside: columns, errors naming line and column, the
//! fidelity report, and non-finite rows counted.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn cue(dir: &Path, input: &str, extra: &[&str]) -> Output {
    let input_path = dir.join("motion.csv");
    std::fs::write(&input_path, input).expect("write input");
    Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .arg("cue")
        .arg("--input")
        .arg(&input_path)
        .arg("--output")
        .arg(dir.join("refs.csv"))
        .args(extra)
        .output()
        .expect("motioncue runs")
}

/// 1 s at rest, then 0.5 m/s^2 of surge, at 50 Hz for `seconds`.
fn surge_csv(seconds: usize) -> String {
    let mut text = String::from("# a take-off roll\nt,fx,fy,fz,p,q,r\n");
    for k in 0..seconds * 50 {
        let t = k as f64 * 0.02;
        let fx = if t >= 1.0 { 0.5 } else { 0.0 };
        text.push_str(&format!("{t},{fx},0,-9.80665,0,0,0\n"));
    }
    text
}

#[test]
fn cue_writes_references_and_a_fidelity_report() {
    let dir = tempfile::tempdir().expect("temp dir");
    let report = dir.path().join("report.json");
    let output = cue(
        dir.path(),
        &surge_csv(20),
        &["--report", report.to_str().expect("utf-8")],
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let refs = std::fs::read_to_string(dir.path().join("refs.csv")).expect("refs");
    let mut lines = refs.lines();
    assert_eq!(
        lines.next(),
        Some("t,x,y,z,roll,pitch,yaw,vx,vy,vz,wx,wy,wz,ax,ay,az,alpha_x,alpha_y,alpha_z")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|line| {
            line.split(',')
                .map(|v| v.parse().expect("number"))
                .collect()
        })
        .collect();
    // 100 Hz from t = 0 to the last input row at 19.98 s.
    assert_eq!(rows.len(), 1999);
    assert!(rows.iter().all(|row| row.len() == 19));
    let last = rows.last().expect("rows");
    let expected_tilt = (0.5f64 / 9.80665).asin();
    assert!((last[5] - expected_tilt).abs() < 2e-3, "pitch {}", last[5]);
    assert!(last[1].abs() < 5e-3, "surge washed out: x = {}", last[1]);

    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("JSON");
    for group in ["specific_force", "rotation"] {
        for axis in ["x", "y", "z"] {
            let channel = &report[group][axis];
            assert!(
                channel["rms_error"].is_f64() && channel["correlation"].is_f64(),
                "{group}.{axis}"
            );
        }
    }
    // The surge is felt: perceived x specific force correlates with the aircraft's
    // (0.79 here: the rate-limited tilt lags the onset) and is about as strong.
    let surge = &report["specific_force"]["x"];
    let number = |key: &str| surge[key].as_f64().expect("number");
    assert!(number("correlation") > 0.7, "{surge}");
    let ratio = number("rms_platform") / number("rms_aircraft");
    assert!((0.8..1.2).contains(&ratio), "{surge}");
    assert!(String::from_utf8_lossy(&output.stdout).contains("0 non-finite rows rejected"));
}

#[test]
fn bad_rows_are_errors_naming_the_line_and_column() {
    let dir = tempfile::tempdir().expect("temp dir");
    let cases = [
        (
            "t,fx,fy,fz,p,q,r\n0,0,0,-9.8,0,0,0\n0.01,0,abc,-9.8,0,0,0\n",
            "line 3, column fy: `abc` is not a number",
        ),
        (
            "t,fx,fy,fz,p,q\n0,0,0,-9.8,0,0\n",
            "the header lacks column `r`",
        ),
        ("0,0,0,-9.8,0,0,0\n", "the header lacks column `t`"),
        (
            "t,fx,fy,fz,p,q,r\n0,0,0,-9.8,0,0,0\n0.01,0,0,-9.8,0,0\n",
            "line 3: 6 fields, expected 7",
        ),
        (
            "t,fx,fy,fz,p,q,r\n0.5,0,0,-9.8,0,0,0\n0.2,0,0,-9.8,0,0,0\n",
            "line 3, column t: 0.2 s is not after the previous row's 0.5 s",
        ),
        ("t,fx,fy,fz,p,q,r\n", "no data rows"),
    ];
    for (input, message) in cases {
        let output = cue(dir.path(), input, &[]);
        assert!(!output.status.success(), "accepted {input:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(message), "{input:?}: {stderr}");
        assert!(!stderr.contains("panicked"));
    }
}

#[test]
fn non_finite_rows_are_rejected_and_counted() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut input = String::from("r,q,p,fz,fy,fx,t\n");
    for k in 0..100 {
        let t = k as f64 * 0.01;
        let fx = if k % 10 == 5 {
            "NaN".to_string()
        } else {
            "0.2".to_string()
        };
        input.push_str(&format!("0,0,0,-9.80665,0,{fx},{t}\n"));
    }
    let output = cue(dir.path(), &input, &[]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        String::from_utf8_lossy(&output.stdout).contains("10 non-finite rows rejected"),
        "{}",
        String::from_utf8_lossy(&output.stdout)
    );
    let refs = std::fs::read_to_string(dir.path().join("refs.csv")).expect("refs");
    assert!(!refs.contains("NaN"));
}

#[test]
fn cue_refuses_to_write_over_its_input() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("motion.csv");
    let text = surge_csv(2);
    std::fs::write(&input, &text).expect("write input");
    let run = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["cue", "--input"])
        .arg(&input)
        .arg("--output")
        .arg(dir.path().join(".").join("motion.csv"))
        .output()
        .expect("motioncue runs");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(stderr.contains("is the --input file"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&input).expect("read"), text);
}
