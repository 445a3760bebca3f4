//! One-way latency of one pipeline hop, over iceoryx2 and over UDP loopback, as
//! p50, p99 and p99.9. Two threads play ping-pong with a `PlatformReference`
//! (168 bytes); one-way latency is half the round trip. Both sides busy-poll, so
//! this is the transport's floor, not a sleeping stage's wake-up time.
//!
//! `cargo bench -p ipc --bench latency`

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use ipc::PlatformReference;
use ipc::transport::{Iceoryx, Publish, Subscribe, Transport};

const ROUND_TRIPS: usize = 20_000;
const WARM_UP: usize = 1_000;

fn percentile(sorted: &[f64], fraction: f64) -> f64 {
    let index = ((sorted.len() as f64 - 1.0) * fraction).round() as usize;
    sorted[index]
}

fn report(name: &str, mut one_way_us: Vec<f64>) -> f64 {
    one_way_us.sort_by(f64::total_cmp);
    let p50 = percentile(&one_way_us, 0.5);
    println!(
        "{name:<22} one-way p50 {p50:8.2} us   p99 {:8.2} us   p99.9 {:8.2} us   ({} round trips)",
        percentile(&one_way_us, 0.99),
        percentile(&one_way_us, 0.999),
        one_way_us.len()
    );
    p50
}

fn iceoryx2_hop() -> Vec<f64> {
    let instance = format!("bench-{}", std::process::id());
    let echo_instance = instance.clone();
    let ready = std::sync::Arc::new(std::sync::Barrier::new(2));
    let echo_ready = ready.clone();
    // The echo side: receives on PlatformReference, answers on LegFeedback.
    let echo = std::thread::spawn(move || {
        let transport = Iceoryx::new(&echo_instance).expect("node");
        let mut requests = transport
            .subscriber::<PlatformReference>()
            .expect("subscriber");
        let mut replies = transport
            .publisher::<ipc::LegFeedback>()
            .expect("publisher");
        echo_ready.wait();
        let mut answered = 0;
        while answered < ROUND_TRIPS + WARM_UP {
            if let Some(request) = requests.receive().expect("receive") {
                let reply = ipc::LegFeedback {
                    sequence: request.sequence,
                    ..ipc::LegFeedback::default()
                };
                replies.publish(&reply).expect("publish");
                answered += 1;
            }
        }
    });
    let transport = Iceoryx::new(&instance).expect("node");
    let mut requests = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let mut replies = transport
        .subscriber::<ipc::LegFeedback>()
        .expect("subscriber");
    ready.wait();
    // Let the echo side's ports connect before timing.
    std::thread::sleep(Duration::from_millis(50));
    let mut samples = Vec::with_capacity(ROUND_TRIPS);
    for sequence in 0..(ROUND_TRIPS + WARM_UP) as u64 {
        let started = Instant::now();
        requests
            .publish(&PlatformReference {
                sequence,
                ..PlatformReference::default()
            })
            .expect("publish");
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
    let iceoryx = report("iceoryx2 (busy poll)", iceoryx2_hop());
    let udp = report("UDP loopback (blocking)", udp_hop());
    println!("ratio UDP / iceoryx2 at p50: {:.1}", udp / iceoryx);
}
