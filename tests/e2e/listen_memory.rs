//! `listen` in bounded memory: its outputs go to disk as the run goes, so its
//! resident set stays flat under steady input. `MOTIONCUE_RSS_SECONDS` runs it
//! longer than the default 20 s (docs/PERFORMANCE.md has a one-hour run).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::support::{Process, send_motion, sleep_until};

/// The resident set of process `pid` (kB), from /proc.
fn resident_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("status");
    status
        .lines()
        .find_map(|line| line.strip_prefix("VmRSS:"))
        .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS")
}

#[test]
fn listen_memory_stays_flat_while_its_files_grow() {
    let seconds: usize = std::env::var("MOTIONCUE_RSS_SECONDS")
        .ok()
        .and_then(|text| text.parse().ok())
        .unwrap_or(20);
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().to_str().expect("utf-8");
    let mut listen = Process::start(&["listen", "--native", "0", "--out", out]);
    let address = listen.address_after("listening native on ");
    let stop = Arc::new(AtomicBool::new(false));
    // 100 Hz, a manoeuvring aircraft.
    let sender = send_motion(address, stop.clone());
    let pid = listen.child.id();
    let platform_csv = dir.path().join("platform.csv");
    let started = Instant::now();
    let mut resident = Vec::new();
    let mut written = Vec::new();
    for second in 0..=seconds {
        sleep_until(started + Duration::from_secs(second as u64));
        resident.push(resident_kb(pid));
        written.push(std::fs::metadata(&platform_csv).map_or(0, |file| file.len()));
    }
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    let (ok, lines) = listen.terminate();
    assert!(ok, "listen failed: {lines:#?}");
    eprintln!("listen resident set (kB), one a second: {resident:?}");
    eprintln!("platform.csv on disk (bytes), one a second: {written:?}");

    // Warmed up after 5 s: the plot traces and the channel batches are all
    // taken by then. Keeping every row in memory, as listen once did, grew
    // 1,400 kB in these 15 s (docs/PERFORMANCE.md).
    let growth_kb = resident[seconds] as i64 - resident[5] as i64;
    assert!(
        growth_kb < 512,
        "the resident set grew {growth_kb} kB from t = 5 s to t = {seconds} s: {resident:?}"
    );
    // Streamed: the rows reach the disk during the run.
    let half = seconds / 2;
    assert!(
        written[half] > 0 && written[seconds] > written[half],
        "platform.csv did not grow on disk during the run: {written:?}"
    );
    let platform = std::fs::read_to_string(&platform_csv).expect("platform.csv");
    let rows = platform.lines().count() - 1;
    assert!(
        rows >= 95 * seconds,
        "{rows} platform rows for {seconds} s at 100 Hz"
    );
    let header = platform.lines().next().expect("header");
    assert!(
        header.starts_with("t,ref_x,") && header.ends_with(",force_n_6,saturated_mask"),
        "{header}"
    );
    let motion = std::fs::read_to_string(dir.path().join("aircraft_motion.csv")).expect("csv");
    assert!(motion.starts_with("t,fx,fy,fz,p,q,r\n"));
    assert!(motion.lines().count() > 90 * seconds);
    for plot in ["specific_force.png", "tilt.png", "legs.png", "forces.png"] {
        assert!(dir.path().join(plot).exists(), "{plot}");
    }
}
