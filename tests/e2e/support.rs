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

/// A `motioncue` process whose stdout lines are collected, with the time each
/// was read. Killed when dropped.
pub struct Process {
    pub child: std::process::Child,
    lines: Arc<std::sync::Mutex<Vec<(Instant, String)>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Process {
    pub fn start(args: &[&str]) -> Self {
        use std::io::BufRead;
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::inherit())
            .spawn()
            .expect("motioncue starts");
        let stdout = child.stdout.take().expect("stdout");
        let lines: Arc<std::sync::Mutex<Vec<(Instant, String)>>> = Arc::default();
        let sink = lines.clone();
        let reader = std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                sink.lock().expect("lines").push((Instant::now(), line));
            }
        });
        Self {
            child,
            lines,
            reader: Some(reader),
        }
    }

    /// The lines so far.
    pub fn lines(&self) -> Vec<String> {
        self.lines
            .lock()
            .expect("lines")
            .iter()
            .map(|(_, line)| line.clone())
            .collect()
    }

    /// Waits up to `timeout` for a line containing `text`; returns it and when it
    /// was read.
    pub fn wait_for(&self, text: &str, timeout: Duration) -> (Instant, String) {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(found) = self
                .lines
                .lock()
                .expect("lines")
                .iter()
                .find(|(_, line)| line.contains(text))
            {
                return found.clone();
            }
            assert!(
                Instant::now() < deadline,
                "no {text:?} within {timeout:?}: {:#?}",
                self.lines()
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The address printed after `prefix` (for example "listening native on ").
    pub fn address_after(&self, prefix: &str) -> String {
        let (_, line) = self.wait_for(prefix, Duration::from_secs(20));
        line.split(prefix)
            .nth(1)
            .expect("address")
            .trim()
            .to_string()
    }

    pub fn sigterm(&self) {
        // SAFETY: kill(2) on our own child's pid with a valid signal.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
        }
    }

    /// SIGTERM, then waits for the exit; returns whether it succeeded and every line.
    pub fn terminate(&mut self) -> (bool, Vec<String>) {
        self.sigterm();
        self.wait()
    }

    /// Waits for the exit; returns whether it succeeded and every line.
    pub fn wait(&mut self) -> (bool, Vec<String>) {
        let status = self.child.wait().expect("exits");
        if let Some(reader) = self.reader.take() {
            reader.join().expect("reader");
        }
        (status.success(), self.lines())
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
