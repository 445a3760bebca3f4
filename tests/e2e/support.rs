//! Helpers the end-to-end tests share.

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ipc::AircraftMotion;
use ipc::wire::encode_native;

/// Sends a manoeuvring aircraft (surge and sway forces, roll and yaw rates) as
/// native datagrams to `address` at 100 Hz until `stop`.
pub fn send_motion(address: String, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let started = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            let t = started.elapsed().as_secs_f64();
            let motion = AircraftMotion {
                specific_force_body_mps2: [
                    3.0 * (std::f64::consts::TAU * 0.4 * t).sin(),
                    2.0 * (std::f64::consts::TAU * 0.3 * t).cos(),
                    -9.81,
                ],
                angular_velocity_body_rad_s: [
                    0.3 * (std::f64::consts::TAU * 0.5 * t).sin(),
                    0.0,
                    0.1,
                ],
                ..AircraftMotion::default()
            };
            let _ = socket.send_to(&encode_native(&motion).expect("encode"), &address);
            std::thread::sleep(Duration::from_millis(10));
        }
    })
}
