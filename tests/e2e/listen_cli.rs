//! `motioncue listen`: X-Plane DATA over loopback UDP, good and malformed datagrams,
//! then silence, which fades the platform to neutral.

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::Duration;

use serde_json::Value;

/// X-Plane 12 DATA as the Data Output screen lays it out (docs/sources.md): row 4
/// `[Mach, -999, VVI, -999, G normal, G axial, G side, -999]`, row 16 `[P, Q, R]`
/// deg/s, row 17 `[pitch, roll, true heading, magnetic heading]` deg. X-Plane's
/// axial load is negative when the aircraft is pushed forward.
fn xplane(axial_g: f32, pitch_deg: f32) -> Vec<u8> {
    let mut bytes = b"DATA*".to_vec();
    let unused = -999.0;
    let groups: [(i32, [f32; 8]); 3] = [
        (4, [0.1, unused, 20.0, unused, 1.0, axial_g, 0.0, unused]),
        (16, [0.0, 0.0, 0.0, unused, unused, unused, unused, unused]),
        (
            17,
            [pitch_deg, 0.0, 90.0, 88.0, unused, unused, unused, unused],
        ),
    ];
    for (group, values) in groups {
        bytes.extend_from_slice(&group.to_le_bytes());
        for value in values {
            bytes.extend_from_slice(&value.to_le_bytes());
        }
    }
    bytes
}

/// `motioncue listen --xplane 0 --duration 7` with `extra` arguments, writing
/// to `dir`: the running process, its stdout after the first line, and the
/// loopback address it listens on.
fn listen_on_xplane(dir: &Path, extra: &[&str]) -> (Child, BufReader<ChildStdout>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["listen", "--xplane", "0", "--duration", "7"])
        .args(extra)
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("motioncue starts");
    let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    stdout.read_line(&mut line).expect("first line");
    let address = line
        .trim()
        .strip_prefix("listening xplane on ")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();
    assert!(
        address.starts_with("127.0.0.1:"),
        "binds loopback: {address}"
    );
    (child, stdout, address)
}

/// The rest of `stdout` once `child` has exited, which it must have done
/// successfully.
fn finished(mut child: Child, stdout: BufReader<ChildStdout>) -> String {
    let mut rest = String::new();
    for next in stdout.lines() {
        rest.push_str(&next.expect("line"));
        rest.push('\n');
    }
    let status = child.wait().expect("exits");
    assert!(status.success(), "listen failed:\n{rest}");
    rest
}

#[test]
fn listen_takes_xplane_counts_bad_datagrams_and_fades_when_input_stops() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (child, stdout, address) = listen_on_xplane(dir.path(), &[]);
    let sender = UdpSocket::bind("127.0.0.1:0").expect("bind");
    // The axial load's slot (5) of row 4, the first record.
    let axial_at = 5 + 4 + 4 * 5;
    let mut nan = xplane(-0.2, 1.0);
    nan[axial_at..axial_at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    for k in 0..60 {
        // A flying aircraft's attitude moves a little from one datagram to the next.
        let good = xplane(-0.2, 1.0 + 0.01 * k as f32);
        sender.send_to(&good, &address).expect("send");
        if k % 20 == 0 {
            sender
                .send_to(&good[..30], &address)
                .expect("send truncated");
            sender.send_to(&nan, &address).expect("send NaN");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // Then silence for the rest of the 7 s.
    finished(child, stdout);

    let summary: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).expect("summary"))
            .expect("JSON");
    let input = &summary["input"];
    assert_eq!(input["accepted"], 60, "{input}");
    assert_eq!(input["dropped"]["truncated"], 3, "{input}");
    assert_eq!(input["dropped"]["non_finite"], 3, "{input}");
    assert!(input["stale_s"].as_f64().expect("stale") > 4.0, "{input}");
    assert_eq!(
        input["paused_s"], 0.0,
        "a running stream is no pause: {input}"
    );
    let motion = std::fs::read_to_string(dir.path().join("aircraft_motion.csv")).expect("csv");
    assert_eq!(
        motion.lines().count(),
        61,
        "header and one row per accepted datagram"
    );
    let legs = &summary["leg_length_range_m"];
    assert!(legs[0].as_f64().expect("min") > summary["stroke_m"][0].as_f64().expect("stroke"));
    assert!(legs[1].as_f64().expect("max") < summary["stroke_m"][1].as_f64().expect("stroke"));
    let platform = std::fs::read_to_string(dir.path().join("platform.csv")).expect("csv");
    moved_and_faded_back(&platform, 0.01);
}

/// Faded back: 5.8 s after the input stopped (the washout's slowest time
/// constant is 2 s), what the platform was sent and where it is are near
/// neutral in x, having moved forward by more than `moved_m` before.
fn moved_and_faded_back(platform: &str, moved_m: f64) {
    let furthest = platform_x(platform);
    assert!(
        furthest > moved_m,
        "the surge moved the platform {furthest} m"
    );
    let last: Vec<f64> = platform
        .lines()
        .last()
        .expect("rows")
        .split(',')
        .map(|v| v.parse().expect("number"))
        .collect();
    // Columns: t, ref_* (the washout's), shaped_* (what the controller tracks
    // or the base is sent, faded), actual_* (the plant or the simulated base).
    assert!(
        last[7].abs() < 1e-3,
        "tracked x {} after the input stopped",
        last[7]
    );
    assert!(
        last[13].abs() < 1e-3,
        "platform x {} after the input stopped",
        last[13]
    );
}

/// The largest reference x in a platform.csv.
fn platform_x(platform: &str) -> f64 {
    platform
        .lines()
        .skip(1)
        .filter_map(|line| line.split(',').nth(1)?.parse::<f64>().ok())
        .fold(0.0, f64::max)
}

/// Ctrl-C (SIGINT) ends `listen` as `--duration` does: the outputs are written
/// and the run log is whole.
#[test]
fn ctrl_c_in_listen_writes_its_outputs_and_a_whole_log() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let log = dir.path().join("listen.mclog");
    let mut listen = crate::support::Process::start(&[
        "listen",
        "--native",
        "0",
        "--out",
        out.to_str().expect("utf-8 path"),
        "--log",
        log.to_str().expect("utf-8 path"),
    ]);
    let address = listen.address_after("listening native on ");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let sender = crate::support::send_motion(address, stop.clone());
    std::thread::sleep(Duration::from_secs(3));
    // SAFETY: kill(2) on our own child with a valid signal.
    unsafe {
        libc::kill(listen.child.id() as libc::pid_t, libc::SIGINT);
    }
    let (succeeded, lines) = listen.wait();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    sender.join().expect("sender");
    assert!(succeeded, "{lines:#?}");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("JSON");
    let ran = summary["duration_s"].as_f64().expect("duration_s");
    assert!(ran > 1.0 && ran < 30.0, "{ran} s");
    let rows = std::fs::read_to_string(out.join("platform.csv"))
        .expect("platform.csv")
        .lines()
        .count();
    assert!(rows > 100, "{rows} rows");
    crate::support::assert_log_exports_whole(&log, &dir.path().join("csv"));
}

const CRANK_ARM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/crank-arm-hobby.toml");

/// On a position-driven rig `listen` runs the washout and the simulated
/// position-driven base, as `fly` does: X-Plane DATA over loopback moves the
/// arms, inside their limits less the margin, and silence fades them home.
#[test]
fn listen_flies_a_crank_arm_rig_on_the_simulated_position_driven_base() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (child, stdout, address) = listen_on_xplane(dir.path(), &["--config", CRANK_ARM]);
    let sender = UdpSocket::bind("127.0.0.1:0").expect("bind");
    for k in 0..60 {
        let good = xplane(-0.2, 1.0 + 0.01 * k as f32);
        sender.send_to(&good, &address).expect("send");
        std::thread::sleep(Duration::from_millis(20));
    }
    let rest = finished(child, stdout);
    assert!(rest.contains("arms commanded"), "{rest}");

    let summary: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).expect("summary"))
            .expect("JSON");
    assert_eq!(summary["path"], "position", "{summary}");
    assert_eq!(summary["input"]["accepted"], 60, "{summary}");
    assert!(summary["input"]["stale_s"].as_f64().expect("stale") > 4.0);
    let spare = summary["least_spare_arm_angle_rad"]
        .as_f64()
        .expect("spare");
    let margin = summary["arm_angle_margin_rad"].as_f64().expect("margin");
    assert!(spare >= margin, "an arm came {spare} rad from a limit");
    let fastest = summary["fastest_arm_rad_s"].as_f64().expect("fastest");
    assert!(
        fastest <= summary["arm_speed_limit_rad_s"].as_f64().expect("limit"),
        "{fastest}"
    );
    let platform = std::fs::read_to_string(dir.path().join("platform.csv")).expect("csv");
    let header: Vec<&str> = platform
        .lines()
        .next()
        .expect("header")
        .split(',')
        .collect();
    assert!(header.contains(&"arm_rad_1"), "{header:?}");
    moved_and_faded_back(&platform, 0.005);
}

#[test]
fn listen_refuses_a_run_log_on_a_position_driven_rig() {
    let dir = tempfile::tempdir().expect("temp dir");
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args([
            "listen",
            "--xplane",
            "0",
            "--duration",
            "1",
            "--config",
            CRANK_ARM,
            "--log",
        ])
        .arg(dir.path().join("run.mlog"))
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("motioncue runs");
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("--log")
            && stderr.contains("position-driven")
            && stderr.contains("`listen`"),
        "{stderr}"
    );
}
