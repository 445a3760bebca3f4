//! The chaos test: the four `serve` stages as separate processes, while a seeded
//! schedule SIGKILLs and SIGSTOPs them, cuts and floods the input and sends bad
//! datagrams. Throughout, every leg reading of the plant must stay inside the
//! stroke, the measured pose inside the washout's axis limits (with 10% for
//! tracking error), and the legs must never jump;
//! at the end the platform must be parked at neutral.
//!
//! `MOTIONCUE_CHAOS_S` sets how long faults are injected (60 s by default) and
//! `MOTIONCUE_CHAOS_SEED` the schedule (1 by default). A killed stage is started
//! again, as a supervisor would; the plant is only ever stopped, not killed,
//! since a new simulated plant would start at neutral wherever the old one was.

#[path = "e2e/support.rs"]
#[allow(dead_code)]
mod support;

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::time::{Duration, Instant};

use ipc::transport::{Iceoryx, Subscribe, Transport};
use ipc::wire::encode_native;
use ipc::{AircraftMotion, LegFeedback, seconds_from_nanos};
use platform::{ForwardKinematics, LegVector, Pose};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use support::Process;

/// What the input sender does.
const SEND_NORMAL: u8 = 0;
const SEND_NOTHING: u8 = 1;
const SEND_FLOOD: u8 = 2;
const SEND_BAD: u8 = 3;

/// Leg speed over 10 ms windows that counts as a jump (m/s), and the largest
/// change of it from one window to the next (m/s per 10 ms): a leg
/// acceleration of 10 m/s^2, twice the envelope's per-axis acceleration limit.
/// Before their fixes, the faults this test found made 0.82 m/s and 0.44 m/s
/// per 10 ms; after them a 10-minute run's largest was 0.052.
const MAX_LEG_SPEED_MPS: f64 = 0.5;
const MAX_LEG_SPEED_CHANGE_MPS: f64 = 0.1;

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .map(|value| {
            value
                .parse()
                .unwrap_or_else(|_| panic!("{name}={value}: expected a whole number"))
        })
        .unwrap_or(default)
}

/// A manoeuvring aircraft at `t`.
fn motion(t: f64) -> AircraftMotion {
    let tau = std::f64::consts::TAU;
    AircraftMotion {
        specific_force_body_mps2: [
            3.0 * (tau * 0.4 * t).sin(),
            2.0 * (tau * 0.3 * t).cos(),
            -9.81 + 1.5 * (tau * 0.7 * t).sin(),
        ],
        angular_velocity_body_rad_s: [0.3 * (tau * 0.5 * t).sin(), 0.1, 0.1],
        ..AircraftMotion::default()
    }
}

/// A datagram no parser should accept: random bytes, a cut or padded native
/// datagram, or one with a non-finite value.
fn bad_datagram(rng: &mut Pcg64, t: f64) -> Vec<u8> {
    match rng.random_range(0..4) {
        0 => (0..rng.random_range(0..600))
            .map(|_| rng.random())
            .collect(),
        1 => {
            let mut bytes = encode_native(&motion(t)).expect("encode");
            bytes.truncate(rng.random_range(0..bytes.len()));
            bytes
        }
        2 => {
            let mut bytes = encode_native(&motion(t)).expect("encode");
            bytes.extend((0..rng.random_range(1..64)).map(|_| rng.random::<u8>()));
            bytes
        }
        _ => {
            let mut bad = motion(t);
            bad.specific_force_body_mps2[rng.random_range(0..3)] = f64::NAN;
            bad.angular_velocity_body_rad_s[rng.random_range(0..3)] = f64::INFINITY;
            encode_native(&bad).expect("encode")
        }
    }
}

/// Sends to `address` at 100 Hz, or as `mode` says, until `stop`; returns how
/// many bad datagrams and flood datagrams it sent.
fn sender(
    address: String,
    mode: Arc<AtomicU8>,
    stop: Arc<AtomicBool>,
    seed: u64,
) -> std::thread::JoinHandle<(u64, u64)> {
    std::thread::spawn(move || {
        let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let mut rng = Pcg64::seed_from_u64(seed ^ 0x5eed);
        let started = Instant::now();
        let (mut bad, mut flood) = (0u64, 0u64);
        while !stop.load(Ordering::Relaxed) {
            let t = started.elapsed().as_secs_f64();
            let good = encode_native(&motion(t)).expect("encode");
            match mode.load(Ordering::Relaxed) {
                SEND_NOTHING => {}
                SEND_FLOOD => {
                    for _ in 0..200 {
                        let _ = socket.send_to(&good, &address);
                        flood += 1;
                    }
                }
                SEND_BAD => {
                    let _ = socket.send_to(&good, &address);
                    for _ in 0..5 {
                        let _ = socket.send_to(&bad_datagram(&mut rng, t), &address);
                        bad += 1;
                    }
                }
                _ => {
                    let _ = socket.send_to(&good, &address);
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        (bad, flood)
    })
}

/// What the monitor saw in the plant's leg readings.
#[derive(Debug, Default)]
struct Watch {
    readings: u64,
    shortest_m: f64,
    longest_m: f64,
    /// Largest |pose| over the washout's axis limit (`[washout.workspace]`).
    workspace_use: f64,
    max_speed_mps: f64,
    max_speed_change_mps: f64,
    /// When the largest speed and speed change were seen.
    max_speed_at: Option<Instant>,
    max_speed_change_at: Option<Instant>,
    last: Option<LegFeedback>,
    /// Every 10 ms window: when the monitor saw it, the plant's time, the leg
    /// speeds and whether the plant followed the controller, for a failure to
    /// show what happened around its worst moment.
    windows: Vec<(Instant, f64, [f64; 6], bool)>,
}

/// Checks every leg reading until `stop`.
fn monitor(instance: String, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Watch> {
    std::thread::spawn(move || {
        let config = pipeline::config::load(None).expect("config");
        let transport = Iceoryx::new(&instance).expect("transport");
        let mut subscriber = transport.subscriber::<LegFeedback>().expect("subscriber");
        let mut forward = ForwardKinematics::new();
        let axis_limits = config.washout.workspace.axis_limits();
        let mut watch = Watch {
            shortest_m: f64::INFINITY,
            longest_m: 0.0,
            ..Watch::default()
        };
        let mut window: Option<(f64, [f64; 6])> = None;
        let mut last_speed: Option<[f64; 6]> = None;
        while !stop.load(Ordering::Relaxed) {
            while let Some(reading) = subscriber.receive().expect("receive") {
                watch.readings += 1;
                for length in reading.leg_length_m {
                    watch.shortest_m = watch.shortest_m.min(length);
                    watch.longest_m = watch.longest_m.max(length);
                }
                let pose = forward
                    .solve(&config.model, &LegVector::from(reading.leg_length_m))
                    .expect("forward kinematics of a reading");
                for axis in 0..6 {
                    let used = pose[axis].abs() / axis_limits[axis];
                    watch.workspace_use = watch.workspace_use.max(used);
                }
                let time_s = seconds_from_nanos(reading.time_ns);
                match window {
                    Some((from_s, lengths)) if time_s - from_s >= 0.01 - 1e-9 => {
                        let speed: [f64; 6] = std::array::from_fn(|leg| {
                            (reading.leg_length_m[leg] - lengths[leg]) / (time_s - from_s)
                        });
                        for leg in 0..6 {
                            if speed[leg].abs() > watch.max_speed_mps {
                                watch.max_speed_mps = speed[leg].abs();
                                watch.max_speed_at = Some(Instant::now());
                            }
                            if let Some(last) = last_speed
                                && (speed[leg] - last[leg]).abs() > watch.max_speed_change_mps
                            {
                                watch.max_speed_change_mps = (speed[leg] - last[leg]).abs();
                                watch.max_speed_change_at = Some(Instant::now());
                            }
                        }
                        last_speed = Some(speed);
                        window = Some((time_s, reading.leg_length_m));
                        watch
                            .windows
                            .push((Instant::now(), time_s, speed, reading.following()));
                    }
                    Some(_) => {}
                    None => window = Some((time_s, reading.leg_length_m)),
                }
                watch.last = Some(reading);
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        watch
    })
}

const STAGES: [&str; 4] = ["plant", "controller", "cueing", "input"];

struct Server {
    instance: String,
    native: String,
    stages: Vec<Option<Process>>,
    /// When each running stage's process was started.
    spawned: Vec<Instant>,
    /// Output of the stage processes that have exited, with when each started.
    finished: Vec<(String, bool, Vec<String>, Instant)>,
}

impl Server {
    fn start_stage(&mut self, index: usize) {
        let name = STAGES[index];
        let mut args = vec![
            "stage",
            name,
            "--instance",
            &self.instance,
            "--input-timeout",
            "0.3",
        ];
        if name == "input" {
            args.extend(["--native", &self.native]);
        }
        self.spawned[index] = Instant::now();
        self.stages[index] = Some(Process::start(&args));
    }

    /// Restarts any stage whose process has exited; returns how many.
    fn restart_exited(&mut self) -> u32 {
        let mut restarted = 0;
        for (index, name) in STAGES.iter().enumerate() {
            let exited = self.stages[index]
                .as_mut()
                .is_some_and(|stage| stage.child.try_wait().expect("status").is_some());
            if exited {
                let (ok, lines) = self.stages[index].take().expect("stage").wait();
                self.finished
                    .push((name.to_string(), ok, lines, self.spawned[index]));
                self.start_stage(index);
                restarted += 1;
            }
        }
        restarted
    }

    /// Waits for a controller to follow the input, starting again any stage that
    /// exits meanwhile (a loaded machine can starve a stage at start-up).
    fn wait_until_active(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        loop {
            let active = self.stages[1].as_ref().is_some_and(|controller| {
                controller
                    .lines()
                    .iter()
                    .any(|line| line.contains("controller Active"))
            });
            if active {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "no controller active within {timeout:?}: {:#?}",
                self.finished
            );
            self.restart_exited();
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn signal(&self, index: usize, signal: libc::c_int) {
        if let Some(stage) = &self.stages[index] {
            // SAFETY: kill(2) on our own child's pid with a valid signal.
            unsafe {
                libc::kill(stage.child.id() as libc::pid_t, signal);
            }
        }
    }
}

#[test]
fn chaos_keeps_the_platform_safe_and_ends_parked() {
    let chaos_s = env_or("MOTIONCUE_CHAOS_S", 60);
    let seed = env_or("MOTIONCUE_CHAOS_SEED", 1);
    let mut rng = Pcg64::seed_from_u64(seed);
    let instance = format!("chaos{}", std::process::id());
    // The input stage binds an ephemeral port first, and the same one on restarts.
    let mut server = Server {
        instance: instance.clone(),
        native: "0".into(),
        stages: (0..STAGES.len()).map(|_| None).collect(),
        spawned: vec![Instant::now(); STAGES.len()],
        finished: Vec::new(),
    };
    for index in 0..STAGES.len() {
        server.start_stage(index);
    }
    let input = server.stages[3].as_ref().expect("input");
    let address = input.address_after("listening native on ");
    server.native = address.clone();

    let stop = Arc::new(AtomicBool::new(false));
    let mode = Arc::new(AtomicU8::new(SEND_NORMAL));
    let watch = monitor(instance.clone(), stop.clone());
    let sending = sender(address, mode.clone(), stop.clone(), seed);
    server.wait_until_active(Duration::from_secs(60));

    let mut counts = std::collections::BTreeMap::<String, u32>::new();
    // Each fault with when it began and when it ended.
    let mut events: Vec<(Instant, Instant, String)> = Vec::new();
    let mut count = |began: Instant, what: String| {
        events.push((began, Instant::now(), what.clone()));
        *counts.entry(what).or_default() += 1;
    };
    let started = Instant::now();
    let mut restarts = 0;
    while started.elapsed().as_secs_f64() < chaos_s as f64 {
        let began = Instant::now();
        let fault = rng.random_range(0..5);
        let lasts = Duration::from_millis(rng.random_range(100..2500));
        match fault {
            0 => {
                // SIGKILL a stage other than the plant; it is started again.
                let index = rng.random_range(1..STAGES.len());
                server.signal(index, libc::SIGKILL);
                count(began, format!("SIGKILL {}", STAGES[index]));
                std::thread::sleep(lasts);
            }
            1 => {
                // SIGSTOP any stage, the plant only briefly.
                let index = rng.random_range(0..STAGES.len());
                let stopped = if index == 0 {
                    Duration::from_millis(rng.random_range(20..300))
                } else {
                    lasts
                };
                server.signal(index, libc::SIGSTOP);
                std::thread::sleep(stopped);
                server.signal(index, libc::SIGCONT);
                count(began, format!("SIGSTOP {}", STAGES[index]));
            }
            2 => {
                mode.store(SEND_NOTHING, Ordering::Relaxed);
                std::thread::sleep(lasts);
                count(began, "input cut".into());
            }
            3 => {
                mode.store(SEND_FLOOD, Ordering::Relaxed);
                std::thread::sleep(lasts.min(Duration::from_millis(1000)));
                count(began, "input flood".into());
            }
            _ => {
                mode.store(SEND_BAD, Ordering::Relaxed);
                std::thread::sleep(lasts);
                count(began, "bad datagrams".into());
            }
        }
        mode.store(SEND_NORMAL, Ordering::Relaxed);
        // Calm between faults, for the stages to come back.
        std::thread::sleep(Duration::from_millis(rng.random_range(300..2000)));
        restarts += server.restart_exited();
    }
    // The end: a calm spell of live input, then SIGTERM to every stage.
    std::thread::sleep(Duration::from_secs(3));
    restarts += server.restart_exited();
    for index in (0..STAGES.len()).rev() {
        server.signal(index, libc::SIGTERM);
    }
    let mut outcome = Vec::new();
    for (index, stage) in server.stages.iter_mut().enumerate() {
        if let Some(mut stage) = stage.take() {
            let (ok, lines) = stage.wait();
            outcome.push((STAGES[index].to_string(), ok, lines, server.spawned[index]));
        }
    }
    stop.store(true, Ordering::Relaxed);
    let (bad, flood) = sending.join().expect("sender");
    let watch = watch.join().expect("monitor");

    let config = pipeline::config::load(None).expect("config");
    let [shortest, longest] = config.model.stroke_m();
    let neutral = config.model.legs(&Pose::zeros()).lengths_m;
    let last = watch.last.expect("leg readings");
    let final_offset_m = (0..6)
        .map(|leg| (last.leg_length_m[leg] - neutral[leg]).abs())
        .fold(0.0, f64::max);
    let final_pose = ForwardKinematics::new()
        .solve(&config.model, &LegVector::from(last.leg_length_m))
        .expect("forward kinematics");
    let final_pose_offset = pipeline::serve::offset_from_neutral(final_pose.as_slice());
    let too_fast = watch.max_speed_mps >= MAX_LEG_SPEED_MPS
        || watch.max_speed_change_mps >= MAX_LEG_SPEED_CHANGE_MPS;
    for (stage, ok, lines, spawned) in outcome.iter().chain(server.finished.iter()) {
        let shown = if too_fast { 200 } else { 6 };
        let tail = &lines[lines.len().saturating_sub(shown)..];
        // On the monitor's time line, roughly: each stage's clock starts as
        // its process does.
        let spawned_s = if *spawned > started {
            spawned.duration_since(started).as_secs_f64()
        } else {
            -started.duration_since(*spawned).as_secs_f64()
        };
        println!("{stage} started at {spawned_s:.3} s (monitor's time)");
        println!(
            "{stage} exited {}: {tail:#?}",
            if *ok { "ok" } else { "with an error" }
        );
    }
    println!(
        "chaos for {chaos_s} s, seed {seed}: {counts:?}; {restarts} stage restarts; \
         {bad} bad datagrams and {flood} flood datagrams sent"
    );
    println!(
        "{} leg readings: legs {:.4} to {:.4} m (stroke {shortest} to {longest} m), \
         pose up to {:.0}% of the washout's axis limits, leg speed up to {:.3} m/s, change up to \
         {:.4} m/s per 10 ms, final leg offset {:.2} mm, pose offset {:.2} (mm, mrad)",
        watch.readings,
        watch.shortest_m,
        watch.longest_m,
        watch.workspace_use * 100.0,
        watch.max_speed_mps,
        watch.max_speed_change_mps,
        final_offset_m * 1e3,
        final_pose_offset * 1e3
    );
    // The faults around the worst moments, for a failure to be read.
    for (what, at) in [
        ("largest leg speed", watch.max_speed_at),
        ("largest speed change", watch.max_speed_change_at),
    ] {
        let Some(at) = at else { continue };
        let near: Vec<String> = events
            .iter()
            .filter(|(_, when, _)| {
                let apart = if *when > at { *when - at } else { at - *when };
                apart < Duration::from_secs(4)
            })
            .map(|(began, when, fault)| {
                let from_s = began.duration_since(started).as_secs_f64();
                let offset_s = when.duration_since(started).as_secs_f64();
                format!("{fault} from {from_s:.2} s, ended at {offset_s:.2} s")
            })
            .collect();
        let at_s = at.saturating_duration_since(started).as_secs_f64();
        println!("{what} at {at_s:.1} s; faults ending within 4 s of it: {near:?}");
        // The leg speeds from 0.3 s before to 0.1 s after, when they are too high.
        if too_fast {
            for (seen, plant_s, speed, following) in &watch.windows {
                let offset_s = seen.saturating_duration_since(started).as_secs_f64();
                if (at_s - 0.3..=at_s + 0.1).contains(&offset_s) {
                    println!(
                        "  seen {offset_s:.3} s, plant {plant_s:.3} s, {}: speeds {:.3?} m/s",
                        if *following {
                            "following"
                        } else {
                            "not following"
                        },
                        speed
                    );
                }
            }
        }
    }
    let said = |name: &str| {
        outcome
            .iter()
            .filter(|(stage, _, _, _)| stage == name)
            .flat_map(|(_, _, lines, _)| lines.iter().cloned())
            .collect::<Vec<String>>()
    };
    assert!(
        watch.readings > 1000 * chaos_s / 2,
        "{} readings",
        watch.readings
    );
    assert!(
        shortest <= watch.shortest_m && watch.longest_m <= longest,
        "legs left the stroke"
    );
    assert!(
        watch.workspace_use <= 1.1,
        "the pose left the washout's axis limits"
    );
    assert!(
        watch.max_speed_mps < MAX_LEG_SPEED_MPS,
        "a leg jumped: {} m/s",
        watch.max_speed_mps
    );
    assert!(
        watch.max_speed_change_mps < MAX_LEG_SPEED_CHANGE_MPS,
        "a leg's speed jumped: {} m/s in 10 ms",
        watch.max_speed_change_mps
    );
    // Parked as the controller says it: the pose within 2 mm and 2 mrad.
    assert!(
        final_pose_offset < pipeline::serve::PARKED_AT_NEUTRAL,
        "ended {final_pose_offset} (m, rad) off neutral"
    );
    let parked = said("controller")
        .iter()
        .chain(said("plant").iter())
        .any(|line| line.ends_with(": parked") || line.contains("parked at neutral"));
    assert!(
        parked,
        "{:#?}",
        outcome
            .iter()
            .map(|(stage, ok, lines, _)| (stage, ok, lines.len(), lines.last()))
            .collect::<Vec<_>>()
    );
}
