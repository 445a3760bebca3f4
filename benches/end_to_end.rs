//! End-to-end latency of `motioncue serve`'s stages, from a UDP packet's arrival
//! to the actuator command that first uses it, as p50 and p99.
//!
//! Starts the plant, controller, cueing and input stages as separate processes
//! (the release binary), sends native `AircraftMotion` datagrams over loopback at
//! 250 Hz for 12 s, and watches the references and commands over iceoryx2. Each
//! message carries `origin_ns`, the monotonic time its input arrived at the input
//! stage's socket, so the latency is measured on one clock across processes.
//!
//! Run with `cargo bench --bench end_to_end`.

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use ipc::transport::{Iceoryx, Subscribe, Transport};
use ipc::{ActuatorCommand, AircraftMotion, PlatformReference, monotonic_ns};

struct Stages(Vec<Child>);

impl Drop for Stages {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn percentile(sorted: &[f64], fraction: f64) -> f64 {
    let index = ((sorted.len() as f64 - 1.0) * fraction).round() as usize;
    sorted[index]
}

fn report(name: &str, mut latencies_us: Vec<f64>) {
    latencies_us.sort_by(f64::total_cmp);
    if latencies_us.is_empty() {
        println!("{name}: no samples");
        return;
    }
    println!(
        "{name}: p50 {:.0} us, p99 {:.0} us, max {:.0} us ({} samples)",
        percentile(&latencies_us, 0.5),
        percentile(&latencies_us, 0.99),
        latencies_us[latencies_us.len() - 1],
        latencies_us.len()
    );
}

fn main() {
    // `cargo bench` passes --bench; nothing to parse.
    let instance = format!("bench-{}", std::process::id());
    let (lines_in, lines) = mpsc::channel::<String>();
    let mut stages = Stages(Vec::new());
    for (name, extra) in [
        ("plant", &[][..]),
        ("controller", &[][..]),
        ("cueing", &[][..]),
        ("input", &["--native", "0"][..]),
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_motioncue"))
            .args(["stage", name, "--instance", &instance])
            .args(extra)
            .stdout(Stdio::piped())
            .spawn()
            .expect("stage starts");
        let stdout = child.stdout.take().expect("stdout");
        let sink = lines_in.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = sink.send(line);
            }
        });
        stages.0.push(child);
    }
    let mut address = None;
    let mut controlling = false;
    let deadline = Instant::now() + Duration::from_secs(30);
    while address.is_none() || !controlling {
        let line = lines
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("the stages start within 30 s");
        if let Some(bound) = line.strip_prefix("listening native on ") {
            address = Some(bound.to_string());
        }
        controlling |= line.contains("controlling");
    }
    let address = address.expect("input address");

    let transport = Iceoryx::new(&instance).expect("transport");
    let mut references = transport
        .subscriber::<PlatformReference>()
        .expect("subscriber");
    let mut commands = transport
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
    let stop = Arc::new(AtomicBool::new(false));
    let sending = stop.clone();
    let sender = std::thread::spawn(move || {
        let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let started = Instant::now();
        while !sending.load(Ordering::Relaxed) {
            let t = started.elapsed().as_secs_f64();
            let motion = AircraftMotion {
                specific_force_body_mps2: [(t * 2.5).sin(), 0.5 * (t * 1.7).cos(), -9.81],
                angular_velocity_body_rad_s: [0.1 * (t * 3.0).sin(), 0.0, 0.05],
                ..AircraftMotion::default()
            };
            let bytes = ipc::wire::encode_native(&motion).expect("encode");
            let _ = socket.send_to(&bytes, &address);
            std::thread::sleep(Duration::from_millis(4));
        }
    });

    let warm_up_until = Instant::now() + Duration::from_secs(3);
    let end = warm_up_until + Duration::from_secs(12);
    let mut to_reference = Vec::new();
    let mut to_command = Vec::new();
    let mut last_reference_origin = 0;
    let mut last_command_origin = 0;
    while Instant::now() < end {
        let measuring = Instant::now() >= warm_up_until;
        while let Some(reference) = references.receive().expect("receive") {
            let now = monotonic_ns();
            if reference.origin_ns != 0 && reference.origin_ns != last_reference_origin {
                last_reference_origin = reference.origin_ns;
                if measuring {
                    to_reference.push(now.saturating_sub(reference.origin_ns) as f64 / 1e3);
                }
            }
        }
        while let Some(command) = commands.receive().expect("receive") {
            let now = monotonic_ns();
            if command.origin_ns != 0 && command.origin_ns != last_command_origin {
                last_command_origin = command.origin_ns;
                if measuring {
                    to_command.push(now.saturating_sub(command.origin_ns) as f64 / 1e3);
                }
            }
        }
        std::thread::sleep(Duration::from_micros(20));
    }
    stop.store(true, Ordering::Relaxed);
    sender.join().expect("sender");
    println!(
        "end-to-end latency over iceoryx2, separate processes (input -> cueing at 100 Hz -> controller at 1 kHz), 250 Hz native UDP input, 12 s:"
    );
    report(
        "  packet arrival -> first platform reference using it",
        to_reference,
    );
    report(
        "  packet arrival -> first actuator command using it",
        to_command,
    );
    drop(stages);
}
