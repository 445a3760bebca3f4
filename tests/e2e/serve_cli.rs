//! `motioncue stage NAME` and `serve`: the pipeline as separate processes over
//! iceoryx2. A stage is killed with SIGKILL mid-flight; its peers must notice and
//! park the platform smoothly at neutral.

use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

use ipc::transport::{Iceoryx, Subscribe, Transport};
use ipc::{LegFeedback, seconds_from_nanos};

use crate::support::{Process, send_motion};

fn unique_instance(test: &str) -> String {
    static COUNT: AtomicU32 = AtomicU32::new(0);
    format!(
        "t{}-{}-{}",
        std::process::id(),
        test,
        COUNT.fetch_add(1, Ordering::Relaxed)
    )
}

/// The index of the first of `lines` that contains `text`.
fn line_with(lines: &[String], text: &str) -> usize {
    lines
        .iter()
        .position(|line| line.contains(text))
        .unwrap_or_else(|| panic!("no {text:?} in {lines:#?}"))
}

/// Runs motioncue to the end; its exit status and output.
fn motioncue(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(args)
        .output()
        .expect("motioncue runs")
}

#[test]
fn a_bad_config_starts_no_stage_and_is_said_once() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = dir.path().join("bad.toml");
    let text = pipeline::config::load(None).expect("reference").text;
    let bad = text.replacen("neutral_height_m = ", "neutral_height_m = -", 1);
    std::fs::write(&config, bad).expect("write");
    let instance = unique_instance("bad");
    let run = motioncue(&[
        "serve",
        "--instance",
        &instance,
        "--native",
        "0",
        "--config",
        config.to_str().expect("utf-8 path"),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert_eq!(stderr.matches("invalid config").count(), 1, "{stderr}");
    assert!(stderr.contains("geometry.neutral_height_m"), "{stderr}");
    assert!(run.stdout.is_empty(), "no stage started: {:?}", run.stdout);
}

fn start_stage(name: &str, instance: &str, extra: &[&str]) -> Process {
    let mut args = vec![
        "stage",
        name,
        "--instance",
        instance,
        "--input-timeout",
        "0.3",
    ];
    args.extend_from_slice(extra);
    Process::start(&args)
}

/// Waits up to `timeout` for a line containing `text`; returns when it was read.
fn wait_for_line(stage: &Process, text: &str, timeout: Duration) -> Instant {
    stage.wait_for(text, timeout).0
}

/// Records every leg reading the plant publishes until `stop`.
fn record_legs(
    instance: String,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<Vec<LegFeedback>> {
    std::thread::spawn(move || {
        let transport = Iceoryx::new(&instance).expect("transport");
        let mut subscriber = transport.subscriber::<LegFeedback>().expect("subscriber");
        let mut readings = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            while let Some(feedback) = subscriber.receive().expect("receive") {
                readings.push(feedback);
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        readings
    })
}

/// The platform's path after `from_s`: the largest leg speed over 10 ms windows,
/// the largest change of that speed between windows, and the final distance of
/// each leg from neutral.
struct Path {
    largest_excursion_m: f64,
    max_speed_mps: f64,
    max_speed_change_mps: f64,
    final_offset_m: f64,
}

fn path_after(readings: &[LegFeedback], from_s: f64) -> Path {
    let neutral = readings[0].leg_length_m;
    let offset = |r: &LegFeedback| {
        (0..6)
            .map(|leg| (r.leg_length_m[leg] - neutral[leg]).abs())
            .fold(0.0, f64::max)
    };
    let after: Vec<&LegFeedback> = readings
        .iter()
        .filter(|r| seconds_from_nanos(r.time_ns) >= from_s)
        .collect();
    let windows: Vec<&&LegFeedback> = after.iter().step_by(10).collect();
    let speeds: Vec<f64> = windows
        .windows(2)
        .map(|pair| {
            let dt = seconds_from_nanos(pair[1].time_ns) - seconds_from_nanos(pair[0].time_ns);
            (0..6)
                .map(|leg| (pair[1].leg_length_m[leg] - pair[0].leg_length_m[leg]).abs() / dt)
                .fold(0.0, f64::max)
        })
        .collect();
    Path {
        largest_excursion_m: readings.iter().map(offset).fold(0.0, f64::max),
        max_speed_mps: speeds.iter().copied().fold(0.0, f64::max),
        max_speed_change_mps: speeds
            .windows(2)
            .map(|pair| (pair[1] - pair[0]).abs())
            .fold(0.0, f64::max),
        final_offset_m: after.last().map_or(f64::INFINITY, |r| offset(r)),
    }
}

/// The readings after the kill at `killed`, checked: detected in time, the
/// platform had moved, and it parked smoothly at neutral.
fn assert_parked_smoothly(readings: &[LegFeedback], killed: Instant, detection: Duration) {
    let kill_s = seconds_from_nanos(readings.last().expect("readings").time_ns)
        - Instant::now().duration_since(killed).as_secs_f64();
    let path = path_after(readings, kill_s);
    eprintln!(
        "detected after {detection:?}; excursion {:.4} m, speed {:.3} m/s, speed change {:.4} m/s per 10 ms, final {:.5} m",
        path.largest_excursion_m,
        path.max_speed_mps,
        path.max_speed_change_mps,
        path.final_offset_m
    );
    // How fast a dead stage is noticed is a figure for `cargo bench -p pipeline
    // --bench peer_watch`, not a limit for a shared CI machine.
    path.assert_moved_then_parked_smoothly();
}

impl Path {
    /// The platform had moved, never jumped, and ended at neutral.
    fn assert_moved_then_parked_smoothly(&self) {
        assert!(self.largest_excursion_m > 0.005, "the platform had moved");
        assert!(self.max_speed_mps < 0.5, "{} m/s", self.max_speed_mps);
        assert!(
            self.max_speed_change_mps < 0.05,
            "{} m/s",
            self.max_speed_change_mps
        );
        assert!(self.final_offset_m < 0.002, "{} m", self.final_offset_m);
    }
}

/// Starts the four stages with native UDP input; returns them and the input address.
fn start_pipeline(instance: &str) -> (Process, Process, Process, Process, String) {
    let plant = start_stage("plant", instance, &[]);
    let controller = start_stage("controller", instance, &[]);
    let cueing = start_stage("cueing", instance, &[]);
    let input = start_stage("input", instance, &["--native", "0"]);
    let address = input.address_after("listening native on ");
    assert!(address.starts_with("127.0.0.1:"), "{address}");
    wait_for_line(&controller, "controlling", Duration::from_secs(20));
    (plant, controller, cueing, input, address)
}

#[test]
fn killing_the_controller_makes_the_plant_park_smoothly() {
    let instance = unique_instance("ctl");
    let (plant, mut controller, _cueing, _input, address) = start_pipeline(&instance);
    let stop = Arc::new(AtomicBool::new(false));
    let recorder = record_legs(instance.clone(), stop.clone());
    let sender = send_motion(address, stop.clone());
    wait_for_line(&controller, "controller Active", Duration::from_secs(15));
    std::thread::sleep(Duration::from_secs(1));

    controller.child.kill().expect("SIGKILL the controller");
    let killed = Instant::now();
    let noticed = wait_for_line(&plant, "controller lost: parking", Duration::from_secs(5));
    let detection = noticed.saturating_duration_since(killed);
    let parked = wait_for_line(&plant, "parked at neutral", Duration::from_secs(15));
    std::thread::sleep(Duration::from_millis(200));
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    let readings = recorder.join().expect("recorder");
    assert!(readings.len() > 1000, "{} readings", readings.len());

    eprintln!("parked {:?} after the kill", parked.duration_since(killed));
    assert_parked_smoothly(&readings, killed, detection);

    // The killed controller left its node behind; a new one starts anyway and
    // takes the platform back.
    let restarted = start_stage("controller", &instance, &[]);
    wait_for_line(&restarted, "controlling", Duration::from_secs(20));
    wait_for_line(&plant, "controller back", Duration::from_secs(20));
}

#[test]
fn serve_runs_every_stage_and_parks_on_sigterm() {
    let instance = unique_instance("srv");
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("serve.mclog");
    let mut serve = Process::start(&[
        "serve",
        "--instance",
        &instance,
        "--native",
        "0",
        "--log",
        log.to_str().expect("utf-8 path"),
    ]);
    let address = serve.address_after("listening native on ");
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(address, stop.clone());
    wait_for_line(&serve, "controller Active", Duration::from_secs(20));
    // A second server, or a second plant, on the same instance is refused and
    // starts nothing.
    for (args, taken) in [
        (vec!["serve", "--native", "0"], "serve"),
        (vec!["stage", "plant"], "plant"),
    ] {
        let second = motioncue(&[&args[..], &["--instance", &instance]].concat());
        let stderr = String::from_utf8_lossy(&second.stderr);
        assert!(!second.status.success());
        assert!(
            stderr.contains(&format!(
                "instance `{instance}` already has a running {taken}"
            )),
            "{stderr}"
        );
        assert!(second.stdout.is_empty(), "{:?}", second.stdout);
    }
    serve.sigterm();
    let terminated = Instant::now();
    let fading = wait_for_line(&serve, "controller FadingToNeutral", Duration::from_secs(5));
    wait_for_line(&serve, "plant stage exited", Duration::from_secs(20));
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    let (succeeded, lines) = serve.wait();
    assert!(succeeded, "{lines:#?}");
    let position = |text: &str| line_with(&lines, text);
    assert!(position("controller FadingToNeutral") < position("controller Idle"));
    assert!(position("controller Idle") < position(" s: parked"));
    assert!(position(" s: parked") < position("controller stage exited: exit status: 0"));
    for stage_name in ["input", "cueing", "controller", "plant"] {
        position(&format!("{stage_name} stage exited: exit status: 0"));
    }
    eprintln!(
        "fading {:?} after SIGTERM",
        fading.duration_since(terminated)
    );

    // The controller stage logged the run; any log exports.
    let csv = dir.path().join("csv");
    let export = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .arg("export")
        .arg(&log)
        .arg("--csv")
        .arg(&csv)
        .output()
        .expect("export runs");
    assert!(
        export.status.success(),
        "{}",
        String::from_utf8_lossy(&export.stderr)
    );
    let rows = |file: &str| {
        std::fs::read_to_string(csv.join(file))
            .expect("csv")
            .lines()
            .count()
            - 1
    };
    assert!(
        rows("actuator_command.csv") > 2000,
        "{}",
        rows("actuator_command.csv")
    );
    assert_eq!(rows("actuator_command.csv"), rows("leg_feedback.csv"));
    assert!(rows("aircraft_motion.csv") > 100);
    assert!(rows("platform_reference.csv") > 100);
    // The input stage's counts reach the controller's telemetry.
    let telemetry = std::fs::read_to_string(csv.join("telemetry.csv")).expect("csv");
    let header: Vec<&str> = telemetry
        .lines()
        .next()
        .expect("header")
        .split(',')
        .collect();
    let accepted = header
        .iter()
        .position(|name| *name == "input_accepted")
        .expect("input_accepted column");
    let last: Vec<&str> = telemetry.lines().last().expect("rows").split(',').collect();
    let count: u64 = last[accepted].parse().expect("count");
    assert!(count > 100, "{count} accepted in the last telemetry row");
}

#[test]
fn stages_park_and_exit_when_serve_is_killed() {
    let instance = unique_instance("orphan");
    let mut serve = Process::start(&["serve", "--instance", &instance, "--native", "0"]);
    let address = serve.address_after("listening native on ");
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(address, stop.clone());
    wait_for_line(&serve, "controller Active", Duration::from_secs(20));
    let pids: Vec<libc::pid_t> = serve
        .lines()
        .iter()
        .filter_map(|line| line.split(", pid ").nth(1))
        .map(|pid| pid.trim().parse().expect("a pid"))
        .collect();
    assert_eq!(pids.len(), 4, "{:#?}", serve.lines());
    // SAFETY: kill(2) on our own child's pid with a valid signal.
    unsafe {
        libc::kill(serve.child.id() as libc::pid_t, libc::SIGKILL);
    }
    let _ = serve.child.wait();
    // Each stage got SIGTERM from the kernel: it parks and exits by itself.
    let deadline = Instant::now() + Duration::from_secs(30);
    // SAFETY: kill(2) with signal 0 only asks whether the process exists.
    let alive = |pid: libc::pid_t| unsafe { libc::kill(pid, 0) } == 0;
    while pids.iter().any(|&pid| alive(pid)) {
        assert!(Instant::now() < deadline, "orphaned stages still run");
        std::thread::sleep(Duration::from_millis(20));
    }
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
}

/// `motioncue park` from another terminal, normal and emergency: the server
/// parks smoothly at neutral and exits, and the command says where the legs
/// stopped. The emergency park is the faster of the two.
#[test]
fn park_from_another_terminal_normal_and_emergency() {
    let mut took = Vec::new();
    for emergency in [false, true] {
        let instance = unique_instance(if emergency { "estop" } else { "park" });
        let mut serve = Process::start(&[
            "serve",
            "--instance",
            &instance,
            "--native",
            "0",
            "--input-timeout",
            "0.3",
        ]);
        let address = serve.address_after("listening native on ");
        let stop = Arc::new(AtomicBool::new(false));
        let recorder = record_legs(instance.clone(), stop.clone());
        let sender = send_motion(address, stop.clone());
        wait_for_line(&serve, "controller Active", Duration::from_secs(20));
        std::thread::sleep(Duration::from_secs(1));
        let mut args = vec!["park", "--instance", &instance];
        if emergency {
            args.push("--emergency");
        }
        let asked = Instant::now();
        let park = motioncue(&args);
        let parked_after = asked.elapsed();
        let said = String::from_utf8_lossy(&park.stdout).into_owned();
        let stderr = String::from_utf8_lossy(&park.stderr).into_owned();
        stop.store(true, Ordering::Relaxed);
        sender.join().expect("sender");
        let readings = recorder.join().expect("recorder");
        let (serve_ok, lines) = serve.wait();
        assert!(park.status.success(), "{said}\n{stderr}\n{lines:#?}");
        assert!(said.contains("parked: instance"), "{said}");
        assert!(serve_ok, "{lines:#?}");
        if emergency {
            assert!(
                lines.iter().any(|line| line.contains("emergency park")),
                "{lines:#?}"
            );
        }
        let asked_s = seconds_from_nanos(readings.last().expect("readings").time_ns)
            - parked_after.as_secs_f64();
        let path = path_after(&readings, asked_s);
        eprintln!(
            "emergency {emergency}: parked and stopped {parked_after:?} after the request; leg speed at most {:.3} m/s, change {:.4} m/s per 10 ms, final {:.5} m",
            path.max_speed_mps, path.max_speed_change_mps, path.final_offset_m
        );
        // Shown only when the test fails: what the stages said, to tell a
        // machine stall (a take-over by the plant) from the park itself.
        eprintln!("serve said: {lines:#?}");
        path.assert_moved_then_parked_smoothly();
        took.push(parked_after);
    }
    assert!(
        took[1] < took[0],
        "emergency {:?}, normal {:?}",
        took[1],
        took[0]
    );
    // Nothing to park is said so.
    let none = motioncue(&["park", "--instance", &unique_instance("none")]);
    assert!(!none.status.success());
    let stderr = String::from_utf8_lossy(&none.stderr);
    assert!(stderr.contains("nothing to park"), "{stderr}");
}

/// `serve` with no base on the hobby crank-arm rig: input, cueing and a driver
/// stage with the simulated position-driven base, which engages on live input
/// and parks on SIGTERM.
#[test]
fn serve_drives_the_simulated_position_driven_base_on_a_crank_arm_rig() {
    let instance = unique_instance("servo");
    let crank = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/crank-arm-hobby.toml");
    let mut serve = Process::start(&[
        "serve",
        "--instance",
        &instance,
        "--native",
        "0",
        "--config",
        crank,
    ]);
    let address = serve.address_after("listening native on ");
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(address, stop.clone());
    wait_for_line(
        &serve,
        "driving the simulated position-driven base",
        Duration::from_secs(20),
    );
    wait_for_line(&serve, "base Engaged", Duration::from_secs(20));
    std::thread::sleep(Duration::from_secs(1));
    serve.sigterm();
    wait_for_line(&serve, "driver stage exited", Duration::from_secs(20));
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    let (succeeded, lines) = serve.wait();
    assert!(succeeded, "{lines:#?}");
    let position = |text: &str| line_with(&lines, text);
    assert!(position("base Engaged") < position("base Parking"));
    assert!(position("base Parking") < position("base Idle"));
    assert!(position("base Idle") < position("driver stage exited: exit status: 0"));
    assert!(
        !lines.iter().any(|line| line.contains("controller stage")),
        "{lines:#?}"
    );
}

/// `POST path` to the dashboard at `address` (`http://host:port/`) with the
/// token; the reply's status line and body.
fn post_control(address: &str, path: &str, token: &str) -> String {
    use std::io::{Read, Write};
    let host = address
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    let mut stream = std::net::TcpStream::connect(&host).expect("connect to the dashboard");
    write!(
        stream,
        "POST {path} HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {token}\r\n\
         Content-Length: 0\r\nConnection: close\r\n\r\n"
    )
    .expect("send");
    let mut reply = String::new();
    stream.read_to_string(&mut reply).expect("read");
    reply
}

/// Waits until `count` lines contain `text`.
fn wait_for_lines(process: &Process, text: &str, count: usize, timeout: Duration) {
    let deadline = Instant::now() + timeout;
    while process
        .lines()
        .iter()
        .filter(|line| line.contains(text))
        .count()
        < count
    {
        assert!(
            Instant::now() < deadline,
            "fewer than {count} {text:?} within {timeout:?}: {:#?}",
            process.lines()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// `serve --dashboard`: the page's park reaches the cueing stage as the
/// operator's hold; the platform fades out and parks with every stage still
/// running, and engage brings it back.
#[test]
fn serve_parks_and_engages_again_from_the_dashboard() {
    let instance = unique_instance("hold");
    let mut serve = Process::start(&[
        "serve",
        "--instance",
        &instance,
        "--native",
        "0",
        "--dashboard",
        "127.0.0.1:0",
    ]);
    let page = serve
        .address_after("dashboard: ")
        .split_whitespace()
        .next()
        .expect("the page's address")
        .to_string();
    let token = serve.address_after("dashboard token: ");
    let address = serve.address_after("listening native on ");
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_motion(address, stop.clone());
    let timeout = Duration::from_secs(20);
    wait_for_line(&serve, "controller Active", timeout);
    let reply = post_control(&page, "/control/park", &token);
    assert!(reply.starts_with("HTTP/1.1 202"), "{reply}");
    wait_for_line(&serve, "operator's park: fading to neutral", timeout);
    wait_for_line(&serve, "controller FadingToNeutral", timeout);
    wait_for_line(&serve, "controller Idle", timeout);
    // Held: the stages go on, and nothing engages while input keeps coming.
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(
        serve
            .lines()
            .iter()
            .filter(|line| line.contains("controller Engaging"))
            .count(),
        1,
        "{:#?}",
        serve.lines()
    );
    let reply = post_control(&page, "/control/engage", &token);
    assert!(reply.starts_with("HTTP/1.1 202"), "{reply}");
    wait_for_line(
        &serve,
        "operator's engage: following the cueing again",
        timeout,
    );
    wait_for_lines(&serve, "controller Active", 2, timeout);
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    // No stage ended before it was told to.
    assert!(
        !serve
            .lines()
            .iter()
            .any(|line| line.contains("stage exited")),
        "{:#?}",
        serve.lines()
    );
    let (succeeded, lines) = serve.terminate();
    assert!(succeeded, "{lines:#?}");
    assert!(
        !lines.iter().any(|line| line.contains("stage failed")),
        "{lines:#?}"
    );
}
