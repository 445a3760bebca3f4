//! `motioncue cue` from outside: columns, errors naming line and column, the
//! fidelity report, and non-finite rows counted.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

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
        &surge_csv(40),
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
    // 100 Hz from t = 0 to the last input row at 39.98 s (the washout's
    // slowest pole, 0.2 rad/s, needs that long to wash the surge out).
    assert_eq!(rows.len(), 3999);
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

    // The scores: a sustained 0.5 m/s^2 surge is above the 0.17 m/s^2 threshold.
    let scores = &report["scores"];
    let fx = &scores["fx"];
    assert_eq!(fx["threshold"].as_f64(), Some(0.17));
    assert!(fx["rms_aircraft"].as_f64().expect("rms") > 0.3, "{fx}");
    assert!(scores["overall"].as_f64().expect("overall").is_finite());
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("wrong-sign s  missing s  false s"),
        "{stdout}"
    );
    assert!(stdout.contains("overall score"), "{stdout}");
}

/// `cue --compare` with `files`, in `dir`.
fn compare(dir: &Path, files: &[(&str, String)], extra: &[&str]) -> Output {
    let mut paths = Vec::new();
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::write(&path, text).expect("write flight");
        paths.push(path);
    }
    Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["cue", "--compare"])
        .args(&paths)
        .args(extra)
        .output()
        .expect("motioncue runs")
}

/// As [`compare`], which must succeed; its stdout.
fn compare_ok(dir: &Path, files: &[(&str, String)], extra: &[&str]) -> String {
    let output = compare(dir, files, extra);
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

#[test]
fn compare_scores_each_flight_and_all_of_them() {
    let dir = tempfile::tempdir().expect("temp dir");
    let report = dir.path().join("compare.json");
    let at_rest = surge_csv(5).replace(",0.5,", ",0,");
    let stdout = compare_ok(
        dir.path(),
        &[("surge.csv", surge_csv(20)), ("rest.csv", at_rest)],
        &[
            "--cueing",
            "classical",
            "--report",
            report.to_str().expect("utf-8"),
        ],
    );
    assert!(stdout.contains("surge.csv (19.99 s scored"), "{stdout}");
    assert!(stdout.contains("rest.csv (4.99 s scored"), "{stdout}");
    assert!(
        stdout.contains("all 2 flights pooled (24.98 s scored"),
        "{stdout}"
    );
    assert_eq!(stdout.matches("overall score").count(), 3, "{stdout}");
    // No references are written.
    assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 3);

    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("JSON");
    let algorithms = json["algorithms"].as_array().expect("algorithms");
    assert_eq!(algorithms.len(), 1, "--cueing names one");
    let json = &algorithms[0];
    assert_eq!(json["algorithm"], "classical");
    let flights = json["flights"].as_array().expect("flights");
    assert_eq!(flights.len(), 2);
    let overall = |v: &Value| v["scores"]["overall"].as_f64().expect("overall");
    let surge = overall(&flights[0]["fidelity"]);
    let rest = overall(&flights[1]["fidelity"]);
    let all = overall(&json["all"]);
    // At rest the platform stays at neutral: a perfect score. Pooled, the
    // surge's squared errors are spread over more samples.
    assert!(rest < 1e-9, "{rest}");
    assert!(surge > 0.1, "{surge}");
    let expected = surge * (1999.0f64 / (1999.0 + 499.0)).sqrt();
    assert!(
        (all - expected).abs() < 1e-9 * surge,
        "{all} against {expected}"
    );
    assert_eq!(json["all"]["samples"].as_u64(), Some(1999 + 499));
}

/// Without `--cueing`, both algorithms: each one's tables, the change per
/// axis, and with `--plots` one figure per flight.
#[test]
fn compare_runs_both_algorithms_and_plots_the_perceived_motion() {
    let dir = tempfile::tempdir().expect("temp dir");
    let plots = dir.path().join("plots");
    let report = dir.path().join("compare.json");
    let stdout = compare_ok(
        dir.path(),
        &[("surge.csv", surge_csv(20))],
        &[
            "--plots",
            plots.to_str().expect("utf-8"),
            "--report",
            report.to_str().expect("utf-8"),
        ],
    );
    assert!(stdout.contains("classical cueing"), "{stdout}");
    assert!(stdout.contains("mpc cueing"), "{stdout}");
    assert!(
        stdout.contains("surge.csv: mpc against classical:"),
        "{stdout}"
    );
    assert!(
        stdout.contains("all 1 flights pooled: mpc against classical:"),
        "{stdout}"
    );
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("JSON");
    let algorithms = json["algorithms"].as_array().expect("algorithms");
    let names: Vec<_> = algorithms.iter().map(|a| a["algorithm"].clone()).collect();
    assert_eq!(names, ["classical", "mpc"]);
    // The change line for fx is the two reports' fx RMS errors.
    let fx = |a: &Value| a["all"]["scores"]["fx"]["rms_error"].as_f64().expect("fx");
    let (before, after) = (fx(&algorithms[0]), fx(&algorithms[1]));
    assert!(
        before > 0.0 && after > 0.0 && before != after,
        "{before} {after}"
    );
    let line = stdout
        .lines()
        .rev()
        .find(|line| line.starts_with("fx  "))
        .expect("fx change line");
    let numbers: Vec<f64> = line
        .split_whitespace()
        .skip(1)
        .take(2)
        .map(|n| n.parse().expect("number"))
        .collect();
    assert!((numbers[0] - before).abs() < 1e-4, "{line} {before}");
    assert!((numbers[1] - after).abs() < 1e-4, "{line} {after}");
    let png = plots.join("surge-perceived.png");
    let bytes = std::fs::read(&png).expect("the perceived-motion figure");
    assert!(bytes.starts_with(b"\x89PNG"), "{}", png.display());
    assert!(bytes.len() > 20_000, "{} bytes", bytes.len());
}

#[test]
fn compare_and_the_perception_table_refuse_bad_input() {
    let dir = tempfile::tempdir().expect("temp dir");
    // Neither --input nor --compare.
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["cue", "--output", "x.csv"])
        .current_dir(dir.path())
        .output()
        .expect("motioncue runs");
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("--input"));
    // --compare with --input.
    let output = compare(
        dir.path(),
        &[("a.csv", surge_csv(2))],
        &["--input", "a.csv"],
    );
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("cannot be used with"));
    // A threshold that is not positive, named with its key.
    let config = dir.path().join("bad.toml");
    let reference = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/reference-hexapod.toml"
    ))
    .expect("reference config");
    std::fs::write(
        &config,
        reference.replace(
            "specific_force_threshold_mps2 = [0.17, 0.17, 0.28]",
            "specific_force_threshold_mps2 = [0.17, -0.1, 0.28]",
        ),
    )
    .expect("write config");
    let output = compare(
        dir.path(),
        &[("a.csv", surge_csv(2))],
        &["--config", config.to_str().expect("utf-8")],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("perception.specific_force_threshold_mps2[1]` = -0.1 is out of range"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"));
}

/// The committed corpus: every flight the README names is there, parses, and
/// scores; at least two are held out of tuning.
#[test]
fn the_flight_corpus_scores() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/flights");
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README");
    let mut flights: Vec<_> = std::fs::read_dir(&root)
        .expect("corpus")
        .map(|entry| entry.expect("entry").path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "csv"))
        .collect();
    flights.sort();
    assert!(flights.len() >= 5, "{flights:?}");
    let mut held_out = 0;
    for flight in &flights {
        let name = flight.file_name().expect("name").to_str().expect("utf-8");
        let row = readme
            .lines()
            .find(|line| line.starts_with(&format!("| `{name}`")))
            .unwrap_or_else(|| panic!("README does not list {name}"));
        held_out += usize::from(row.contains("held out"));
    }
    assert!(held_out >= 2, "{held_out} held out");
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["cue", "--compare"])
        .args(&flights)
        .output()
        .expect("motioncue runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        stdout.contains(&format!("all {} flights pooled", flights.len())),
        "{stdout}"
    );
    assert!(!stdout.contains("NaN"), "{stdout}");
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
        (
            "t,fx,fy,fz,p,q,r\n0,0,0,-9.8,0,0,0\nNaN,0,0,-9.8,0,0,0\n",
            "line 3, column t: `NaN` is not a finite time",
        ),
        (
            "t,fx,fy,fz,p,q,r\n0,0,0,-9.8,0,0,0\n-inf,0,0,-9.8,0,0,0\n",
            "line 3, column t: `-inf` is not a finite time",
        ),
    ];
    for (input, message) in cases {
        let output = cue(dir.path(), input, &[]);
        assert!(!output.status.success(), "accepted {input:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(message), "{input:?}: {stderr}");
        assert!(!stderr.contains("panicked"));
        // A failed run leaves no output, not even a partial one.
        assert!(!dir.path().join("refs.csv").exists(), "{input:?}");
        assert!(!dir.path().join("refs.csv.partial").exists(), "{input:?}");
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

/// Runs `cue` on `input` as [`cue`] does; returns whether it succeeded, its
/// stdout and stderr, its peak resident set (kB) and how long it took.
fn cue_measured(dir: &Path, input: &str, extra: &[&str]) -> (bool, String, String, u64, Duration) {
    let input_path = dir.join("motion.csv");
    std::fs::write(&input_path, input).expect("write input");
    let started = Instant::now();
    #[allow(clippy::zombie_processes)] // wait4 below reaps it, with its resource usage
    let mut child = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .arg("cue")
        .arg("--input")
        .arg(&input_path)
        .arg("--output")
        .arg(dir.join("refs.csv"))
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("motioncue runs");
    let mut stdout = String::new();
    let mut stderr = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut stdout)
        .expect("stdout");
    child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut stderr)
        .expect("stderr");
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid, and wait4 writes only to the two
    // locals, for our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let waited = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(waited, child.id() as libc::pid_t, "wait4");
    let success = libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    (
        success,
        stdout,
        stderr,
        usage.ru_maxrss as u64,
        started.elapsed(),
    )
}

#[test]
fn a_gap_of_a_million_seconds_fades_to_neutral_then_is_skipped() {
    let dir = tempfile::tempdir().expect("temp dir");
    // Surging, then nothing for 1e6 s (once a 20 GB allocation), then at rest.
    let input = "t,fx,fy,fz,p,q,r\n0,2,0,-9.80665,0,0,0.05\n1e6,0,0,-9.80665,0,0,0\n";
    let (ok, stdout, stderr, peak_kb, took) = cue_measured(dir.path(), input, &[]);
    assert!(ok, "{stderr}");
    eprintln!("1e6 s gap: {took:?}, peak resident set {peak_kb} kB\n{stdout}");
    assert!(took < Duration::from_secs(20), "took {took:?}");
    assert!(peak_kb < 64 * 1024, "peak resident set {peak_kb} kB");
    assert!(
        stdout.contains("1 gap longer than the 0.5 s input timeout, treated as input loss"),
        "{stdout}"
    );

    let refs = std::fs::read_to_string(dir.path().join("refs.csv")).expect("refs");
    let rows = crate::support::csv_rows(&refs);
    assert!(rows.len() < 20_000, "{} rows", rows.len());
    assert!(rows.windows(2).all(|pair| pair[1][0] > pair[0][0]));
    // The platform moved while the surge was held, then faded to neutral.
    let furthest = rows.iter().map(|row| row[1]).fold(0.0, f64::max);
    assert!(furthest > 1e-3, "surge {furthest} m");
    let (after, before) = rows.split_last().expect("rows");
    let settled = before.last().expect("rows before the skip");
    assert!(
        settled[0] > 5.0 && settled[0] < 200.0,
        "skipped from {}",
        settled[0]
    );
    assert!(
        settled[1..].iter().all(|value| value.abs() <= 1e-9),
        "not at neutral before the skip: {settled:?}"
    );
    // The skip: straight to the next row's time, no rows in between.
    assert_eq!(after[0], 1e6);
    let skipped: f64 = stdout
        .split(" s skipped")
        .next()
        .and_then(|text| text.rsplit(' ').next())
        .and_then(|number| number.parse().ok())
        .expect("skipped seconds");
    assert!(
        (skipped - (1e6 - settled[0] - 0.01)).abs() < 1.0,
        "{skipped}"
    );
}

#[test]
fn a_time_too_large_to_step_is_refused_naming_the_row() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = "t,fx,fy,fz,p,q,r\n0,2,0,-9.80665,0,0,0\n1e300,0,0,-9.80665,0,0,0\n";
    let (ok, stdout, stderr, _, took) = cue_measured(dir.path(), input, &[]);
    assert!(!ok, "accepted a 1e300 s gap: {stdout}");
    assert!(took < Duration::from_secs(20));
    assert!(
        stderr.contains(
            "line 3, column t: `1e300` s is beyond 4.504e10 s, where times are too coarse"
        ),
        "{stderr}"
    );
    assert!(!dir.path().join("refs.csv").exists());
    assert!(!dir.path().join("refs.csv.partial").exists());
}

#[test]
fn a_short_gap_is_cued_as_input_loss_without_a_skip() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut input = String::from("t,fx,fy,fz,p,q,r\n");
    for k in (0..50).chain(150..200) {
        let t = k as f64 * 0.02;
        input.push_str(&format!("{t},1,0,-9.80665,0,0,0\n"));
    }
    let (ok, stdout, stderr, _, _) = cue_measured(dir.path(), &input, &[]);
    assert!(ok, "{stderr}");
    // From 0.98 s to 3 s: lost from 1.48 s on, too short to settle.
    assert!(
        stdout.contains("1 gap longer than the 0.5 s input timeout")
            && stdout.contains(" 0.00 s skipped"),
        "{stdout}"
    );
    let refs = std::fs::read_to_string(dir.path().join("refs.csv")).expect("refs");
    assert_eq!(
        crate::support::csv_rows(&refs).len(),
        399,
        "every step, no skip"
    );
    // A longer timeout bridges the gap: no input loss at all.
    let (ok, stdout, _, _, _) = cue_measured(dir.path(), &input, &["--input-timeout", "3"]);
    assert!(ok);
    assert!(
        stdout.contains("no gaps longer than the 3 s input timeout"),
        "{stdout}"
    );
    // The timeout is checked as listen's is.
    let (ok, _, stderr, _, _) = cue_measured(dir.path(), &input, &["--input-timeout", "0"]);
    assert!(!ok);
    assert!(
        stderr.contains("--input-timeout 0 is out of range"),
        "{stderr}"
    );
}

#[test]
fn cue_runs_the_mpc_by_flag_or_by_config_and_refuses_a_bad_choice() {
    let dir = tempfile::tempdir().expect("temp dir");
    let output = cue(dir.path(), &surge_csv(10), &["--cueing", "mpc"]);
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("cueing mpc: 0 steps fell back"), "{stdout}");
    let by_flag = std::fs::read(dir.path().join("refs.csv")).expect("refs");

    let config = dir.path().join("mpc.toml");
    let text = format!(
        "{}\n[cueing]\nalgorithm = \"mpc\"\n",
        platform::REFERENCE_HEXAPOD_TOML
    );
    std::fs::write(&config, &text).expect("config");
    let config_arg = config.to_str().expect("utf-8");
    let output = cue(dir.path(), &surge_csv(10), &["--config", config_arg]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(
        std::fs::read(dir.path().join("refs.csv")).expect("refs"),
        by_flag
    );
    // The flag wins over the config.
    let output = cue(
        dir.path(),
        &surge_csv(10),
        &["--config", config_arg, "--cueing", "classical"],
    );
    assert!(String::from_utf8_lossy(&output.stdout).contains("cueing classical:"));

    let output = cue(dir.path(), &surge_csv(2), &["--cueing", "fancy"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("fancy") && stderr.contains("mpc"),
        "{stderr}"
    );

    std::fs::write(
        &config,
        format!(
            "{}\n[cueing.mpc]\nhorizon_s = 0.0\n",
            platform::REFERENCE_HEXAPOD_TOML
        ),
    )
    .expect("config");
    let output = cue(dir.path(), &surge_csv(2), &["--config", config_arg]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("cueing.mpc.horizon_s"), "{stderr}");
}
