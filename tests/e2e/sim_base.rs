//! The driver path end to end over loopback UDP: `serve --moog` (input, cueing
//! and driver stages) drives `motioncue sim-base`, engages on live input, streams
//! inside the envelope, and parks on SIGTERM; an envelope fault makes it park.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::support::{Process, send_motion};

fn instance(name: &str) -> String {
    format!("sb{}-{name}", std::process::id())
}

/// The largest steps between positions the base printed, in its order.
fn largest_steps(lines: &[String]) -> Vec<f64> {
    let line = lines
        .iter()
        .find(|line| line.contains("largest step"))
        .unwrap_or_else(|| panic!("no summary line in {lines:#?}"));
    let list = line.rsplit('[').next().expect("list").trim_end_matches(']');
    list.split(',')
        .map(|v| v.trim().parse().expect("number"))
        .collect()
}

/// `sim-base` on an ephemeral port with `base_options`, and `serve --moog` on
/// it as instance `name` with native input on an ephemeral port and
/// `serve_options`; with the input's address.
fn serve_on_a_sim_base(
    base_options: &[&str],
    name: &str,
    serve_options: &[&str],
) -> (Process, Process, String) {
    let mut base_args = vec!["sim-base", "--port", "0"];
    base_args.extend_from_slice(base_options);
    let base = Process::start(&base_args);
    let base_address = base.address_after("sim-base listening on ");
    let instance = instance(name);
    let mut serve_args = vec![
        "serve",
        "--instance",
        &instance,
        "--moog",
        &base_address,
        "--native",
        "0",
    ];
    serve_args.extend_from_slice(serve_options);
    let serve = Process::start(&serve_args);
    let input = serve.address_after("listening native on ");
    (base, serve, input)
}

/// A DIY rig's UDP socket on loopback and its address.
fn udp_rig() -> (UdpSocket, String) {
    let rig = UdpSocket::bind("127.0.0.1:0").expect("bind");
    rig.set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    let address = rig.local_addr().expect("address").to_string();
    (rig, address)
}

/// Counts at the reference hexapod's neutral legs (1.8763 m) on a rig config
/// with `stroke_m = [1.6, 2.4]` and `full_scale = 4095`.
fn neutral_counts() -> i32 {
    ((1.876_336_480_242_167_6 - 1.6) / 0.8 * 4095.0_f64).round() as i32
}

/// A rig config in `dir` with the stroke [`neutral_counts`] assumes and `frame`
/// as its `[frame]` table.
fn rig_config(dir: &std::path::Path, frame: &str) -> std::path::PathBuf {
    let path = dir.join("rig.toml");
    let text = format!("stroke_m = [1.6, 2.4]\nfull_scale = 4095\n[frame]\n{frame}");
    std::fs::write(&path, text).expect("write");
    path
}

/// The driver stage's pid, as `serve` said it started it.
fn driver_pid(serve: &Process) -> libc::pid_t {
    let (_, started) = serve.wait_for("started driver stage, pid ", Duration::from_secs(5));
    started
        .rsplit(' ')
        .next()
        .and_then(|pid| pid.parse().ok())
        .expect("driver pid")
}

#[test]
fn serve_engages_a_moog_style_base_streams_inside_the_envelope_and_parks_on_sigterm() {
    // Command mode and feedback-type bits above the state, as a real base sends.
    let (mut base, mut serve, input) = serve_on_a_sim_base(&["--state-bits", "0xa0"], "ok", &[]);
    // Nothing is sent to the base before input is live.
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        !base.lines().iter().any(|l| l.contains("Standby")),
        "engaged before input was live"
    );
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(input, stop.clone());
    base.wait_for("state Engaged", Duration::from_secs(15));
    let (_, engaged) = serve.wait_for("base Engaged", Duration::from_secs(5));
    assert!(
        engaged.contains("base Engaged (status word 0x000000a3: state 3, other bits 0xa0)"),
        "{engaged}"
    );
    std::thread::sleep(Duration::from_secs(2));

    let (serve_ok, serve_lines) = serve.terminate();
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    base.wait_for("state Idle", Duration::from_secs(1));
    let (_, base_lines) = base.terminate();
    assert!(serve_ok, "{serve_lines:#?}");
    let position = |lines: &[String], text: &str| {
        lines
            .iter()
            .position(|line| line.contains(text))
            .unwrap_or_else(|| panic!("no {text:?} in {lines:#?}"))
    };
    // The sequence, in order, on both sides.
    let driver = ["base Engaging", "base Engaged", "base Parking", "base Idle"];
    let indices: Vec<usize> = driver.iter().map(|t| position(&serve_lines, t)).collect();
    assert!(
        indices.windows(2).all(|pair| pair[0] < pair[1]),
        "{serve_lines:#?}"
    );
    assert!(position(&serve_lines, ": parked") > indices[3]);
    let states: Vec<usize> = [
        "state Standby",
        "state Engaged",
        "state Parking",
        "state Idle",
    ]
    .iter()
    .map(|t| position(&base_lines, t))
    .collect();
    assert!(
        states.windows(2).all(|pair| pair[0] < pair[1]),
        "{base_lines:#?}"
    );
    assert!(
        base_lines
            .iter()
            .all(|line| !line.contains("faults 0x1") && !line.contains("Fault")),
        "{base_lines:#?}"
    );
    // Continuous commands inside the envelope's velocity limit (60 Hz), in the
    // base's order: roll, pitch, heave, surge, yaw, lateral.
    let velocity = [0.6, 0.6, 0.4, 0.5, 0.8, 0.5];
    let steps = largest_steps(&base_lines);
    for (axis, step) in steps.iter().enumerate() {
        assert!(*step <= velocity[axis] / 60.0 + 1e-5, "axis {axis}: {step}");
    }
    assert!(
        steps.iter().any(|step| *step > 1e-3),
        "the base moved: {steps:?}"
    );
}

/// Lines of `process` that contain `text`, waiting up to `timeout` for `count` of them.
fn wait_for_count(process: &Process, text: &str, count: usize, timeout: Duration) -> Vec<String> {
    let deadline = Instant::now() + timeout;
    loop {
        let lines = process.lines();
        if lines.iter().filter(|line| line.contains(text)).count() >= count {
            return lines;
        }
        assert!(
            Instant::now() < deadline,
            "{count} x {text:?} not seen in {timeout:?}: {lines:#?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_moog_path_engages_again_after_an_input_gap() {
    let (mut base, mut serve, input) = serve_on_a_sim_base(&[], "gap", &["--input-timeout", "0.3"]);
    for round in 1..=2 {
        let stop = Arc::new(AtomicBool::new(false));
        let sender = send_motion(input.clone(), stop.clone());
        wait_for_count(&serve, "base Engaged", round, Duration::from_secs(20));
        std::thread::sleep(Duration::from_secs(1));
        // The gap: the driver fades to neutral and parks the base.
        stop.store(true, Ordering::Relaxed);
        sender.join().expect("sender");
        wait_for_count(&serve, "base Idle", round, Duration::from_secs(20));
    }
    let (serve_ok, serve_lines) = serve.terminate();
    let (_, base_lines) = base.terminate();
    assert!(serve_ok, "{serve_lines:#?}");
    let engaged = base_lines
        .iter()
        .filter(|line| line.contains("state Engaged"))
        .count();
    assert_eq!(engaged, 2, "{base_lines:#?}");
    assert!(
        base_lines.iter().all(|line| !line.contains("Fault")),
        "{base_lines:#?}"
    );
}

/// A SIGKILLed driver stage leaves the base engaged mid-motion: `serve` takes
/// the base over and parks it, and says so.
#[test]
fn a_killed_driver_stage_makes_serve_park_the_base() {
    let (mut base, mut serve, input) = serve_on_a_sim_base(&[], "kill", &[]);
    let pid = driver_pid(&serve);
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(input, stop.clone());
    serve.wait_for("base Engaged", Duration::from_secs(20));
    std::thread::sleep(Duration::from_secs(1));
    // SAFETY: kill(2) on the driver stage, a child of our child.
    unsafe {
        libc::kill(pid, libc::SIGKILL);
    }
    serve.wait_for("base parked", Duration::from_secs(15));
    base.wait_for("state Idle", Duration::from_secs(5));
    let (serve_ok, serve_lines) = serve.wait();
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    let (_, base_lines) = base.terminate();
    assert!(!serve_ok, "a killed stage is a failure: {serve_lines:#?}");
    assert!(
        serve_lines
            .iter()
            .any(|line| line.contains("driver stage lost: parking the base")),
        "{serve_lines:#?}"
    );
    let position = |text: &str| {
        base_lines
            .iter()
            .rposition(|line| line.contains(text))
            .unwrap_or_else(|| panic!("no {text:?} in {base_lines:#?}"))
    };
    // Parked by the new bridge, not by the base's own watchdog.
    assert!(
        position("state Parking") < position("state Idle"),
        "{base_lines:#?}"
    );
    assert!(
        base_lines.iter().all(|line| !line.contains("Fault")),
        "{base_lines:#?}"
    );
}

#[test]
fn an_envelope_fault_on_the_base_makes_the_driver_park_and_report_it() {
    let (mut base, mut serve, input) = serve_on_a_sim_base(
        &["--envelope", "0.01,0.01,0.01,0.01,0.01,0.01"],
        "fault",
        &[],
    );
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(input, stop.clone());
    let (_, fault) = serve.wait_for("base fault", Duration::from_secs(20));
    assert!(fault.contains("fault bits 0x00000001"), "{fault}");
    serve.wait_for("base Idle", Duration::from_secs(5));
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    let (serve_ok, serve_lines) = serve.terminate();
    let (_, base_lines) = base.terminate();
    assert!(serve_ok, "{serve_lines:#?}");
    assert!(
        base_lines
            .iter()
            .any(|line| line.contains("state Fault1, faults 0x1")),
        "{base_lines:#?}"
    );
    // After the fault the driver never engages again on its own.
    let fault_at = serve_lines
        .iter()
        .position(|line| line.contains("base fault"))
        .expect("fault line");
    assert!(
        !serve_lines[fault_at..]
            .iter()
            .any(|line| line.contains("base Engaged")),
        "{serve_lines:#?}"
    );
}

#[test]
fn the_driver_stage_drives_the_simulated_platform_through_the_same_interface() {
    let name = instance("sim");
    let mut driver = Process::start(&["stage", "driver", "--instance", &name]);
    let _cueing = Process::start(&["stage", "cueing", "--instance", &name]);
    let input = Process::start(&["stage", "input", "--instance", &name, "--native", "0"]);
    let address = input.address_after("listening native on ");
    driver.wait_for("driving the simulated base", Duration::from_secs(20));
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(address, stop.clone());
    driver.wait_for("base Engaged", Duration::from_secs(20));
    std::thread::sleep(Duration::from_secs(1));
    let (ok, lines) = driver.terminate();
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    assert!(ok, "{lines:#?}");
    let order: Vec<usize> = [
        "base Engaging",
        "base Engaged",
        "base Parking",
        "base Idle",
        ": parked",
    ]
    .iter()
    .map(|text| {
        lines
            .iter()
            .position(|line| line.contains(text))
            .unwrap_or_else(|| panic!("no {text:?} in {lines:#?}"))
    })
    .collect();
    assert!(order.windows(2).all(|pair| pair[0] < pair[1]), "{lines:#?}");
}

#[test]
fn a_diy_rig_gets_continuous_leg_frames_from_neutral_and_back() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = rig_config(
        dir.path(),
        "format = \"binary\"\nheader = [255, 255]\nbig_endian = true\nterminator = [13, 10]\n",
    );
    let (rig, rig_address) = udp_rig();
    let name = instance("diy");
    let mut driver = Process::start(&[
        "stage",
        "driver",
        "--instance",
        &name,
        "--leg-frame",
        &rig_address,
        "--leg-frame-config",
        config.to_str().expect("utf-8"),
    ]);
    let _cueing = Process::start(&["stage", "cueing", "--instance", &name]);
    let input = Process::start(&["stage", "input", "--instance", &name, "--native", "0"]);
    let address = input.address_after("listening native on ");
    driver.wait_for("driving a DIY rig", Duration::from_secs(20));
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(address, stop.clone());
    let mut frames: Vec<[u16; 6]> = Vec::new();
    let mut buffer = [0u8; 64];
    let started = Instant::now();
    let mut terminated = None;
    while started.elapsed() < Duration::from_secs(20) {
        match rig.recv(&mut buffer) {
            Ok(length) => {
                assert_eq!(length, 16, "header, six u16, terminator");
                assert_eq!(&buffer[..2], &[0xff, 0xff]);
                assert_eq!(&buffer[14..16], b"\r\n");
                frames.push(std::array::from_fn(|leg| {
                    u16::from_be_bytes([buffer[2 + 2 * leg], buffer[3 + 2 * leg]])
                }));
            }
            Err(_) if terminated.is_some() => break,
            Err(_) => {}
        }
        if frames.len() == 300 && terminated.is_none() {
            terminated = Some(driver.terminate());
        }
    }
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    let (ok, lines) = terminated.expect("the rig received 300 frames");
    assert!(ok, "{lines:#?}");
    assert!(
        lines.iter().any(|line| line.contains(": parked")),
        "{lines:#?}"
    );
    let neutral = neutral_counts();
    let first = frames.first().expect("frames");
    let last = frames.last().expect("frames");
    for leg in 0..6 {
        assert!((i32::from(first[leg]) - neutral).abs() <= 1, "{first:?}");
        assert!((i32::from(last[leg]) - neutral).abs() <= 1, "{last:?}");
    }
    let moved = frames
        .iter()
        .flat_map(|frame| {
            frame
                .iter()
                .map(|count| (i32::from(*count) - neutral).abs())
        })
        .max()
        .expect("counts");
    assert!(moved > 20, "the rig moved: {moved} counts");
    // Continuous: 0.5 m/s at most per axis, 100 Hz, so a leg moves well under
    // 0.02 m (about 100 counts) per frame.
    for pair in frames.windows(2) {
        for (leg, (now, before)) in pair[1].iter().zip(&pair[0]).enumerate() {
            let step = (i32::from(*now) - i32::from(*before)).abs();
            assert!(step < 100, "leg {} jumped {step} counts", leg + 1);
        }
    }
}

/// A DIY rig holds its last frame, so a SIGKILLed driver stage would leave it
/// off neutral: `serve` opens the rig's link itself and fades it back.
#[test]
fn a_killed_driver_stage_makes_serve_bring_a_diy_rig_to_neutral() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = rig_config(
        dir.path(),
        "format = \"ascii\"\nprefix = \"<\"\nseparator = \",\"\nsuffix = \">\\n\"\n",
    );
    let (rig, rig_address) = udp_rig();
    let mut serve = Process::start(&[
        "serve",
        "--instance",
        &instance("diykill"),
        "--leg-frame",
        &rig_address,
        "--leg-frame-config",
        config.to_str().expect("utf-8"),
        "--native",
        "0",
    ]);
    let input = serve.address_after("listening native on ");
    let pid = driver_pid(&serve);
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(input, stop.clone());
    let neutral = neutral_counts();
    let off_neutral = |frame: &[i32; 6]| {
        frame
            .iter()
            .map(|count| (count - neutral).abs())
            .max()
            .expect("six")
    };
    // Each frame with the port it came from: the driver stage's, then serve's.
    let mut frames: Vec<(u16, [i32; 6])> = Vec::new();
    let mut buffer = [0u8; 128];
    let begun = Instant::now();
    let mut killed = false;
    let mut quiet_since = None;
    while begun.elapsed() < Duration::from_secs(40) {
        match rig.recv_from(&mut buffer) {
            Ok((length, from)) => {
                quiet_since = None;
                // Parsed as the ASCII format documents it: "<c1,c2,c3,c4,c5,c6>\n".
                let text = std::str::from_utf8(&buffer[..length]).expect("ASCII");
                let inner = text
                    .strip_prefix('<')
                    .and_then(|rest| rest.strip_suffix(">\n"))
                    .unwrap_or_else(|| panic!("frame {text:?}"));
                let counts: Vec<i32> = inner
                    .split(',')
                    .map(|count| count.parse().expect("count"))
                    .collect();
                frames.push((from.port(), counts.try_into().expect("six counts")));
            }
            Err(_) if killed => {
                if quiet_since.get_or_insert_with(Instant::now).elapsed() > Duration::from_secs(1) {
                    break;
                }
            }
            Err(_) => {}
        }
        // Killed well off neutral, mid-motion.
        let moving_far = frames.len() > 200
            && frames
                .last()
                .is_some_and(|(_, frame)| off_neutral(frame) > 40);
        if !killed && moving_far {
            // SAFETY: kill(2) on the driver stage, a child of our child.
            unsafe {
                libc::kill(pid, libc::SIGKILL);
            }
            killed = true;
        }
    }
    assert!(
        killed,
        "the rig never went 40 counts off neutral: {frames:?}"
    );
    serve.wait_for("at neutral after", Duration::from_secs(15));
    let (serve_ok, lines) = serve.wait();
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    assert!(!serve_ok, "a killed stage is a failure: {lines:#?}");
    assert!(
        lines
            .iter()
            .any(|line| line.contains("driver stage lost: bringing the DIY rig to neutral")),
        "{lines:#?}"
    );
    let driver_port = frames[0].0;
    let handover = frames
        .iter()
        .position(|(port, _)| *port != driver_port)
        .unwrap_or_else(|| panic!("serve sent no frames: {lines:#?}"));
    let (_, left_at) = frames[handover - 1];
    assert!(off_neutral(&left_at) > 40, "left at {left_at:?}");
    let rescue = &frames[handover..];
    assert!(
        rescue.iter().all(|(port, _)| *port == rescue[0].0),
        "only serve's frames after the handover"
    );
    assert!(rescue.len() > 5, "a fade, not a jump: {rescue:?}");
    // From where the rig was left, continuously (under 100 counts a frame), to neutral.
    let mut previous = left_at;
    for (_, frame) in rescue {
        for leg in 0..6 {
            let step = (frame[leg] - previous[leg]).abs();
            assert!(step < 100, "leg {} jumped {step} counts", leg + 1);
        }
        previous = *frame;
    }
    assert!(off_neutral(&previous) <= 1, "ended at {previous:?}");
}

#[test]
fn a_second_signal_parks_anyway_unless_forced() {
    for force in [false, true] {
        let name = instance(if force { "forced" } else { "twice" });
        let mut args = vec!["stage", "driver", "--instance", &name];
        if force {
            args.push("--force");
        }
        let mut driver = Process::start(&args);
        let _cueing = Process::start(&["stage", "cueing", "--instance", &name]);
        let input = Process::start(&["stage", "input", "--instance", &name, "--native", "0"]);
        let address = input.address_after("listening native on ");
        let stop = Arc::new(AtomicBool::new(false));
        let sender = send_motion(address, stop.clone());
        driver.wait_for("base Engaged", Duration::from_secs(20));
        std::thread::sleep(Duration::from_secs(1));
        for _ in 0..2 {
            driver.sigterm();
            std::thread::sleep(Duration::from_millis(50));
        }
        let (ok, lines) = driver.terminate();
        stop.store(true, Ordering::Relaxed);
        sender.join().expect("sender");
        assert!(ok, "{lines:#?}");
        let parked = lines.iter().any(|line| line.contains(": parked"));
        let forced = lines
            .iter()
            .any(|line| line.contains("exiting without parking"));
        assert_eq!(
            (parked, forced),
            (!force, force),
            "force {force}: {lines:#?}"
        );
    }
}

#[test]
fn a_diy_rig_on_a_serial_port_gets_the_same_frames() {
    use std::io::Read;
    use std::os::fd::FromRawFd;

    // A pseudo-terminal stands in for the rig's USB serial adapter.
    let (mut master, mut slave) = (0, 0);
    // SAFETY: openpty writes two descriptors through valid pointers; the name,
    // termios and window-size arguments may be null.
    let opened = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(opened, 0, "openpty");
    // SAFETY: ptsname returns a NUL-terminated name for a valid master descriptor.
    let port = unsafe { std::ffi::CStr::from_ptr(libc::ptsname(master)) }
        .to_str()
        .expect("utf-8")
        .to_string();
    // SAFETY: the test owns both descriptors; each is wrapped once.
    let (mut master, _slave) = unsafe {
        (
            std::fs::File::from_raw_fd(master),
            std::fs::File::from_raw_fd(slave),
        )
    };
    let bytes = Arc::new(Mutex::new(Vec::new()));
    let sink = bytes.clone();
    std::thread::spawn(move || {
        let mut buffer = [0u8; 4096];
        while let Ok(read) = master.read(&mut buffer) {
            if read == 0 {
                break;
            }
            sink.lock()
                .expect("bytes")
                .extend_from_slice(&buffer[..read]);
        }
    });
    let dir = tempfile::tempdir().expect("temp dir");
    let config = dir.path().join("rig.toml");
    std::fs::write(
        &config,
        "stroke_m = [1.6, 2.4]\nfull_scale = 1000\n[frame]\nformat = \"ascii\"\nprefix = \"<\"\nseparator = \",\"\nsuffix = \">\\n\"\n",
    )
    .expect("write");
    let name = instance("serial");
    let mut driver = Process::start(&[
        "stage",
        "driver",
        "--instance",
        &name,
        "--leg-frame-serial",
        &port,
        "--baud",
        "115200",
        "--leg-frame-config",
        config.to_str().expect("utf-8"),
    ]);
    let _cueing = Process::start(&["stage", "cueing", "--instance", &name]);
    let input = Process::start(&["stage", "input", "--instance", &name, "--native", "0"]);
    let address = input.address_after("listening native on ");
    driver.wait_for(
        "driving a DIY rig with leg frames to /dev/pts/",
        Duration::from_secs(20),
    );
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(address, stop.clone());
    driver.wait_for("base Engaged", Duration::from_secs(20));
    std::thread::sleep(Duration::from_secs(2));
    let (ok, lines) = driver.terminate();
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    std::thread::sleep(Duration::from_millis(100));
    assert!(ok, "{lines:#?}");
    let text = String::from_utf8(bytes.lock().expect("bytes").clone()).expect("ASCII frames");
    let frames: Vec<Vec<i32>> = text
        .lines()
        .map(|line| {
            line.strip_prefix('<')
                .and_then(|line| line.strip_suffix('>'))
                .unwrap_or_else(|| panic!("frame {line:?}"))
                .split(',')
                .map(|count| count.parse().expect("count"))
                .collect()
        })
        .collect();
    assert!(frames.len() > 150, "{} frames", frames.len());
    // Neutral legs are 1.8763 m: (1.8763 - 1.6) / 0.8 * 1000 = 345.
    for frame in [frames.first(), frames.last()].into_iter().flatten() {
        assert_eq!(frame.len(), 6);
        assert!(
            frame.iter().all(|count| (count - 345).abs() <= 1),
            "{frame:?}"
        );
    }
    assert!(
        frames.iter().flatten().any(|count| (count - 345).abs() > 5),
        "the rig moved"
    );
}

#[test]
fn sim_base_refuses_a_duration_that_is_not_a_positive_number() {
    for duration in ["nan", "-1", "0", "inf"] {
        let run = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
            .args(["sim-base", "--port", "0", &format!("--duration={duration}")])
            .output()
            .expect("motioncue runs");
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{duration}");
        assert!(
            stderr.contains(&format!("--duration {}", duration.replace("nan", "NaN")))
                && stderr.contains("expected a positive number"),
            "{stderr}"
        );
    }
}

#[test]
fn sim_base_listens_on_an_unprivileged_loopback_port_by_default() {
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["sim-base", "--duration", "0.3"])
        .output()
        .expect("motioncue runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains("sim-base listening on 127.0.0.1:10991"),
        "{stdout}"
    );
}

#[test]
fn sim_base_refuses_state_bits_that_overlap_the_machine_state() {
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["sim-base", "--port", "0", "--state-bits", "0xa3"])
        .output()
        .expect("motioncue runs");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        stderr.contains("0xa3 sets bits of the machine state (the low 4 bits)"),
        "{stderr}"
    );
}

#[test]
fn a_position_driven_config_drives_leg_frames_without_a_payload() {
    let dir = tempfile::tempdir().expect("temp dir");
    let reference = include_str!("../../configs/reference-hexapod.toml");
    let start = reference.find("[payload]").expect("payload");
    let end = reference
        .find("# The paper's controller")
        .expect("controller");
    let text = format!("{}{}", &reference[..start], &reference[end..])
        .replace("force_limit_n = 2000.0\n", "");
    let path = dir.path().join("position-driven.toml");
    std::fs::write(&path, text).expect("write");
    let path = path.to_str().expect("utf-8");
    let frame = rig_config(
        dir.path(),
        "format = \"binary\"\nheader = [255, 255]\nbig_endian = true\nterminator = [13, 10]\n",
    );
    let (rig, rig_address) = udp_rig();
    let name = instance("nopayload");
    let driver = Process::start(&[
        "stage",
        "driver",
        "--instance",
        &name,
        "--config",
        path,
        "--leg-frame",
        &rig_address,
        "--leg-frame-config",
        frame.to_str().expect("utf-8"),
    ]);
    let _cueing = Process::start(&["stage", "cueing", "--instance", &name, "--config", path]);
    let input = Process::start(&["stage", "input", "--instance", &name, "--native", "0"]);
    let address = input.address_after("listening native on ");
    driver.wait_for("driving a DIY rig", Duration::from_secs(20));
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(address, stop.clone());
    let mut buffer = [0u8; 64];
    let started = Instant::now();
    let mut received = false;
    while !received && started.elapsed() < Duration::from_secs(15) {
        received = rig.recv(&mut buffer).is_ok_and(|length| length == 16);
    }
    stop.store(true, Ordering::SeqCst);
    sender.join().expect("sender");
    assert!(received, "no leg frame");
    // The force path refuses the same config, naming what it lacks and who needs it.
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["paper", "--config", path, "--out"])
        .arg(dir.path().join("paper"))
        .output()
        .expect("motioncue runs");
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("no `payload`") && stderr.contains("`paper`"),
        "{stderr}"
    );
    // `listen` runs it on the simulated position-driven base, as `fly` does.
    let listened = dir.path().join("listen");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args([
            "listen",
            "--native",
            "0",
            "--config",
            path,
            "--duration",
            "1",
        ])
        .arg("--out")
        .arg(&listened)
        .output()
        .expect("motioncue runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary = std::fs::read_to_string(listened.join("summary.json")).expect("summary");
    assert!(summary.contains("\"path\": \"position\""), "{summary}");
    // `fly` flies it on the simulated position-driven base.
    let out = dir.path().join("fly");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["fly", "--config", path, "--duration", "1", "--out"])
        .arg(&out)
        .output()
        .expect("motioncue runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("summary");
    assert!(summary.contains("\"path\": \"position\""), "{summary}");
}

/// `serve --leg-frame` on the hobby crank-arm rig: every frame, parsed as the
/// binary format documents it (header, six big-endian 16-bit counts,
/// terminator) and scaled back by `arm_angles_deg`, has every arm inside its
/// limits less the washout's arm margin, and the arms move continuously.
#[test]
fn serve_drives_a_crank_arm_rig_with_leg_frames_inside_the_arm_limits() {
    let dir = tempfile::tempdir().expect("temp dir");
    let crank = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/crank-arm-hobby.toml");
    let frame = dir.path().join("crank-rig.toml");
    std::fs::write(
        &frame,
        "arm_angles_deg = [-70.0, 70.0]\nfull_scale = 4095\nbits = 12\n[frame]\nformat = \"binary\"\nheader = [255, 255]\nbig_endian = true\nterminator = [13, 10]\n",
    )
    .expect("write");
    let (rig, rig_address) = udp_rig();
    let mut serve = Process::start(&[
        "serve",
        "--instance",
        &instance("crankframes"),
        "--config",
        crank,
        "--leg-frame",
        &rig_address,
        "--leg-frame-config",
        frame.to_str().expect("utf-8"),
        "--native",
        "0",
    ]);
    let input = serve.address_after("listening native on ");
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(input, stop.clone());
    // Degrees per count, and the limits less the washout's default 0.09 rad
    // margin, one count of rounding allowed.
    let per_count = 140.0 / 4095.0;
    let inside = 70.0 - 0.09f64.to_degrees() + per_count;
    let mut frames: Vec<[f64; 6]> = Vec::new();
    let mut buffer = [0u8; 64];
    let begun = Instant::now();
    while begun.elapsed() < Duration::from_secs(12) {
        let Ok(length) = rig.recv(&mut buffer) else {
            continue;
        };
        let frame = &buffer[..length];
        assert_eq!(length, 16, "frame {frame:?}");
        assert_eq!(&frame[..2], &[255, 255], "header of {frame:?}");
        assert_eq!(&frame[14..], &[13, 10], "terminator of {frame:?}");
        let angles: [f64; 6] = std::array::from_fn(|arm| {
            let count = u16::from_be_bytes([frame[2 + 2 * arm], frame[3 + 2 * arm]]);
            assert!(count <= 4095, "arm {} count {count}", arm + 1);
            -70.0 + f64::from(count) * per_count
        });
        for (arm, angle) in angles.iter().enumerate() {
            assert!(
                angle.abs() <= inside,
                "arm {} at {angle} deg, outside +-{inside} deg",
                arm + 1
            );
        }
        frames.push(angles);
    }
    stop.store(true, Ordering::SeqCst);
    sender.join().expect("sender");
    // SAFETY: kill(2) with SIGTERM on the serve child: it parks and exits.
    unsafe {
        libc::kill(serve.child.id() as libc::pid_t, libc::SIGTERM);
    }
    let _ = serve.wait();
    assert!(frames.len() > 300, "{} frames", frames.len());
    let moved = frames
        .iter()
        .flat_map(|angles| angles.iter().map(|angle| angle.abs()))
        .fold(0.0f64, f64::max);
    assert!(moved > 1.0, "the arms moved: at most {moved} deg");
    // Continuous: under the 4 rad/s arm limit, 2.3 deg per 10 ms frame.
    for pair in frames.windows(2) {
        for (arm, (now, before)) in pair[1].iter().zip(&pair[0]).enumerate() {
            let step = (now - before).abs();
            assert!(step < 2.4, "arm {} jumped {step} deg", arm + 1);
        }
    }
    println!(
        "{} frames, arms at most {moved:.3} deg from zero, limit less margin {:.3} deg",
        frames.len(),
        70.0 - 0.09f64.to_degrees()
    );
}

#[test]
fn serve_refuses_leg_lengths_for_a_crank_arm_rig() {
    let dir = tempfile::tempdir().expect("temp dir");
    let crank = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/crank-arm-hobby.toml");
    let frame = rig_config(
        dir.path(),
        "format = \"ascii\"\nprefix = \"<\"\nseparator = \",\"\nsuffix = \">\\n\"\n",
    );
    let (_rig, rig_address) = udp_rig();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["stage", "driver", "--instance", &instance("crankstroke")])
        .args(["--config", crank, "--leg-frame", &rig_address])
        .arg("--leg-frame-config")
        .arg(&frame)
        .output()
        .expect("motioncue runs");
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("crank arms") && stderr.contains("`arm_angles_deg`"),
        "{stderr}"
    );
}
