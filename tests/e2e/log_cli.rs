//! Run logs: `fly --log`, then `replay`, `export` and `plot`; and the golden log
//! committed in tests/golden, replayed and compared exactly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn motioncue(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("motioncue runs")
}

fn ok(output: &Output) -> String {
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

#[test]
fn a_fly_log_replays_bit_for_bit_and_exports_and_plots() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path();
    ok(&motioncue(
        &[
            "fly",
            "--duration",
            "8",
            "--out",
            "fly",
            "--log",
            "fly/run.mclog",
        ],
        path,
    ));
    let stdout = ok(&motioncue(
        &["replay", "fly/run.mclog", "--out", "replay", "--verify"],
        path,
    ));
    assert!(
        stdout.contains("actuator commands: 8000 of 8000 logged identical bit for bit"),
        "{stdout}"
    );
    for file in ["platform.csv", "aircraft_motion.csv"] {
        assert_eq!(
            std::fs::read(path.join("fly").join(file)).expect("fly output"),
            std::fs::read(path.join("replay").join(file)).expect("replay output"),
            "{file} differs between fly and its replay"
        );
    }

    ok(&motioncue(
        &["export", "fly/run.mclog", "--csv", "csv"],
        path,
    ));
    let aircraft = std::fs::read_to_string(path.join("csv/aircraft_motion.csv")).expect("csv");
    assert!(
        aircraft.starts_with("t,fx,fy,fz,p,q,r,"),
        "{}",
        &aircraft[..40]
    );
    // The initial sample, then one per FDM step (120 Hz) up to the last tick at 7.999 s.
    assert_eq!(aircraft.lines().count(), 1 + 1 + 959);
    let commands = std::fs::read_to_string(path.join("csv/actuator_command.csv")).expect("csv");
    assert_eq!(commands.lines().count(), 1 + 8000);
    for file in [
        "platform_reference.csv",
        "leg_feedback.csv",
        "telemetry.csv",
        "run.toml",
    ] {
        assert!(path.join("csv").join(file).exists(), "{file}");
    }

    ok(&motioncue(
        &["plot", "fly/run.mclog", "--out", "plots"],
        path,
    ));
    for png in ["aircraft.png", "pose.png", "legs.png", "forces.png"] {
        let bytes = std::fs::read(path.join("plots").join(png)).expect("png");
        assert!(
            bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000,
            "{png}"
        );
    }
    // One set of plots: fly, its replay and plot of its log draw the same files.
    let pngs = |dir: &str| -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(path.join(dir))
            .expect("the output directory")
            .map(|entry| {
                entry
                    .expect("an entry")
                    .file_name()
                    .to_string_lossy()
                    .into_owned()
            })
            .filter(|name| name.ends_with(".png"))
            .collect();
        names.sort();
        names
    };
    let flown = pngs("fly");
    assert_eq!(
        flown,
        [
            "aircraft.png",
            "forces.png",
            "legs.png",
            "pose.png",
            "specific_force.png",
            "tilt.png",
            "tracking_error.png"
        ]
    );
    assert_eq!(pngs("plots"), flown, "plot draws what fly drew");
    assert_eq!(pngs("replay"), flown, "replay draws what fly drew");
}

#[test]
fn the_golden_log_replays_to_the_committed_outputs() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = golden().join("c172x-glide-1s.mclog");
    let stdout = ok(&motioncue(
        &[
            "replay",
            log.to_str().expect("utf-8"),
            "--out",
            "replay",
            "--verify",
        ],
        dir.path(),
    ));
    assert!(stdout.contains("1000 of 1000 logged identical"), "{stdout}");
    for file in ["platform.csv", "aircraft_motion.csv"] {
        let expected = std::fs::read_to_string(golden().join("expected").join(file))
            .expect("committed output");
        let replayed =
            std::fs::read_to_string(dir.path().join("replay").join(file)).expect("replayed");
        if let Some((line, (want, got))) = expected
            .lines()
            .zip(replayed.lines())
            .enumerate()
            .find(|(_, (want, got))| want != got)
        {
            panic!("{file} line {}: expected\n{want}\ngot\n{got}", line + 1);
        }
        assert_eq!(expected.lines().count(), replayed.lines().count(), "{file}");
    }
}

#[test]
fn a_log_is_never_written_over_unless_asked() {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::copy(
        golden().join("c172x-glide-1s.mclog"),
        dir.path().join("in.mclog"),
    )
    .expect("copy");
    std::fs::write(dir.path().join("taken.mclog"), b"precious").expect("write");
    let replay = |extra: &[&str]| {
        let args = [
            &["replay", "in.mclog", "--out", "out", "--log", "taken.mclog"],
            extra,
        ]
        .concat();
        motioncue(&args, dir.path())
    };
    let refused = replay(&[]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success());
    assert!(
        stderr.contains("log taken.mclog already exists: give another path, or --overwrite"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(dir.path().join("taken.mclog")).expect("read"),
        b"precious"
    );
    let replaced = replay(&["--overwrite"]);
    assert!(
        replaced.status.success(),
        "{}",
        String::from_utf8_lossy(&replaced.stderr)
    );
    assert!(
        std::fs::read(dir.path().join("taken.mclog"))
            .expect("read")
            .starts_with(b"MCUELOG\0")
    );
}

#[test]
fn a_tampered_or_corrupt_log_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut bytes = std::fs::read(golden().join("c172x-glide-1s.mclog")).expect("golden log");
    // The last frame is the last actuator command; its payload ends with leg
    // force 6 (8 bytes), the saturation mask and the status (4 bytes each) and
    // origin_ns (8 bytes). Flip a mantissa bit of leg force 6.
    let force_6 = bytes.len() - 8 - 8 - 8;
    bytes[force_6 + 3] ^= 1;
    std::fs::write(dir.path().join("tampered.mclog"), &bytes).expect("write");
    let output = motioncue(
        &["replay", "tampered.mclog", "--out", "out", "--verify"],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("1 of 1000 actuator commands differ from the log"),
        "{stderr}"
    );

    // A log cut short (a crash mid-write) is read up to its last whole frame,
    // with a warning that says where it stopped and how much was read.
    std::fs::write(dir.path().join("cut.mclog"), &bytes[..bytes.len() - 3]).expect("write");
    let output = motioncue(&["export", "cut.mclog", "--csv", "csv"], dir.path());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: log cut.mclog: recording ends inside the frame starting at byte")
            && stderr.contains("whole frames read); using the"),
        "{stderr}"
    );
    let commands =
        std::fs::read_to_string(dir.path().join("csv/actuator_command.csv")).expect("exported");
    assert_eq!(
        commands.lines().count(),
        1 + 999,
        "all but the cut last command"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");

    std::fs::write(dir.path().join("junk.mclog"), b"definitely not a log").expect("write");
    let output = motioncue(&["plot", "junk.mclog"], dir.path());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("not a motioncue recording"), "{stderr}");
}

#[test]
fn an_mpc_fly_log_replays_bit_for_bit_and_the_flag_chooses_the_algorithm() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path();
    let stdout = ok(&motioncue(
        &[
            "fly",
            "--cueing",
            "mpc",
            "--duration",
            "5",
            "--out",
            "fly",
            "--log",
            "fly/run.mclog",
        ],
        path,
    ));
    assert!(stdout.contains("cueing mpc:"), "{stdout}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(path.join("fly/summary.json")).expect("summary"),
    )
    .expect("JSON");
    assert_eq!(summary["cueing"], "mpc");
    assert!(summary["cueing_fallback_steps"].is_u64());
    // The log says which algorithm ran, so replay uses it without a flag.
    let stdout = ok(&motioncue(
        &["replay", "fly/run.mclog", "--out", "replay", "--verify"],
        path,
    ));
    assert!(
        stdout.contains("actuator commands: 5000 of 5000 logged identical bit for bit"),
        "{stdout}"
    );
    // Replayed with the classical washout instead, the commands differ.
    let output = motioncue(
        &[
            "replay",
            "fly/run.mclog",
            "--cueing",
            "classical",
            "--out",
            "classical",
            "--verify",
        ],
        path,
    );
    assert!(!output.status.success());
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("cueing classical:"), "{stdout}");
}
