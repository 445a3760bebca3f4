//! One-way latency of one pipeline hop as p50, p99 and p99.9: iceoryx2 publishing
//! by loan (written in place in shared memory) against by copy (`send_copy`), and
//! UDP loopback. Two threads play ping-pong with a `PlatformReference` both ways;
//! one-way latency is half the round trip. iceoryx2 sides busy-poll, so those
//! figures are the transport's floor, not a sleeping stage's wake-up time.
//!
//! `cargo bench -p ipc --bench latency`

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use ipc::PlatformReference;
use ipc::transport::{Iceoryx, IceoryxPublisher, Publish, Subscribe, Transport};

const ROUND_TRIPS: usize = 20_000;
const WARM_UP: usize = 1_000;
/// Loaned and copied runs alternate this many times, so drift hits both alike.
const ROUNDS: usize = 3;

fn percentile(sorted: &[f64], fraction: f64) -> f64 {
    let index = ((sorted.len() as f64 - 1.0) * fraction).round() as usize;
    sorted[index]
}

fn report(name: &str, mut one_way_us: Vec<f64>) -> f64 {
    one_way_us.sort_by(f64::total_cmp);
    let p50 = percentile(&one_way_us, 0.5);
    println!(
        "{name:<26} one-way p50 {p50:8.2} us   p99 {:8.2} us   p99.9 {:8.2} us   ({} round trips)",
        percentile(&one_way_us, 0.99),
        percentile(&one_way_us, 0.999),
        one_way_us.len()
    );
    p50
}

#[derive(Clone, Copy)]
enum Mode {
    /// `loan`, fill in place, `send`.
    Loaned,
    /// Fill on the stack, `send_copy`.
    Copied,
}

/// The same stage work either way: every field written.
fn fill(message: &mut PlatformReference, sequence: u64) {
    let value = sequence as f64 * 1e-3;
    message.sequence = sequence;
    message.time_ns = sequence * 1_000_000;
    message.pose = [value; 6];
    message.twist = [-value; 6];
    message.twist_rate = [2.0 * value; 6];
    message.engaged = 1;
    message.reserved = 0;
    message.origin_ns = sequence;
}

fn publish(publisher: &mut IceoryxPublisher<PlatformReference>, mode: Mode, sequence: u64) {
    match mode {
        Mode::Loaned => {
            let mut loan = publisher.loan().expect("loan");
            fill(&mut loan, sequence);
            publisher.send(loan).expect("send");
        }
        Mode::Copied => {
            let mut message = PlatformReference::default();
            fill(&mut message, sequence);
            publisher.publish_copy(&message).expect("publish copy");
        }
    }
}

/// Requests go out on one instance's `PlatformReference`, replies come back on
/// another's, so both directions carry the same message the same way.
fn iceoryx2_hop(mode: Mode, round: usize) -> Vec<f64> {
    let name = match mode {
        Mode::Loaned => "loaned",
        Mode::Copied => "copied",
    };
    let ping = format!("bench-{}-{name}-{round}-ping", std::process::id());
    let pong = format!("bench-{}-{name}-{round}-pong", std::process::id());
    let (echo_ping, echo_pong) = (ping.clone(), pong.clone());
    let ready = std::sync::Arc::new(std::sync::Barrier::new(2));
    let echo_ready = ready.clone();
    let echo = std::thread::spawn(move || {
        let requests_node = Iceoryx::new(&echo_ping).expect("node");
        let replies_node = Iceoryx::new(&echo_pong).expect("node");
        let mut requests = requests_node
            .subscriber::<PlatformReference>()
            .expect("subscriber");
        let mut replies = replies_node
            .publisher::<PlatformReference>()
            .expect("publisher");
        echo_ready.wait();
        let mut answered = 0;
        while answered < ROUND_TRIPS + WARM_UP {
            if let Some(request) = requests.receive().expect("receive") {
                publish(&mut replies, mode, request.sequence);
                answered += 1;
            }
        }
    });
    let requests_node = Iceoryx::new(&ping).expect("node");
    let replies_node = Iceoryx::new(&pong).expect("node");
    let mut requests = requests_node
        .publisher::<PlatformReference>()
        .expect("publisher");
    let mut replies = replies_node
        .subscriber::<PlatformReference>()
        .expect("subscriber");
    ready.wait();
    // Let the echo side's ports connect before timing.
    std::thread::sleep(Duration::from_millis(50));
    let mut samples = Vec::with_capacity(ROUND_TRIPS);
    for sequence in 0..(ROUND_TRIPS + WARM_UP) as u64 {
        let started = Instant::now();
        publish(&mut requests, mode, sequence);
        loop {
            if let Some(reply) = replies.receive().expect("receive") {
                assert_eq!(reply.sequence, sequence);
                break;
            }
        }
        if sequence as usize >= WARM_UP {
            samples.push(started.elapsed().as_secs_f64() * 1e6 / 2.0);
        }
    }
    echo.join().expect("echo thread");
    samples
}

fn udp_hop() -> Vec<f64> {
    let echo_socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let echo_address = echo_socket.local_addr().expect("address");
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
    socket.connect(echo_address).expect("connect");
    let echo = std::thread::spawn(move || {
        let mut buffer = [0u8; 512];
        for _ in 0..ROUND_TRIPS + WARM_UP {
            let (length, from) = echo_socket.recv_from(&mut buffer).expect("receive");
            echo_socket.send_to(&buffer[..length], from).expect("send");
        }
    });
    let message = [0u8; std::mem::size_of::<PlatformReference>()];
    let mut buffer = [0u8; 512];
    let mut samples = Vec::with_capacity(ROUND_TRIPS);
    for round in 0..ROUND_TRIPS + WARM_UP {
        let started = Instant::now();
        socket.send(&message).expect("send");
        socket.recv(&mut buffer).expect("receive");
        if round >= WARM_UP {
            samples.push(started.elapsed().as_secs_f64() * 1e6 / 2.0);
        }
    }
    echo.join().expect("echo thread");
    samples
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else to parse.
    println!(
        "message: PlatformReference, {} bytes, both ways",
        std::mem::size_of::<PlatformReference>()
    );
    let (mut loaned, mut copied) = (Vec::new(), Vec::new());
    for round in 0..ROUNDS {
        loaned.extend(iceoryx2_hop(Mode::Loaned, round));
        copied.extend(iceoryx2_hop(Mode::Copied, round));
    }
    let loaned = report("iceoryx2 loan (busy poll)", loaned);
    let copied = report("iceoryx2 copy (busy poll)", copied);
    let udp = report("UDP loopback (blocking)", udp_hop());
    println!("ratio copy / loan at p50: {:.2}", copied / loaned);
    println!("ratio UDP / iceoryx2 loan at p50: {:.1}", udp / loaned);
}
