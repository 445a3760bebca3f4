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

/// `motioncue export` of `log` into `csv_dir` succeeds with no warning: the log
/// is whole.
pub fn assert_log_exports_whole(log: &std::path::Path, csv_dir: &std::path::Path) {
    let export = std::process::Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .arg("export")
        .arg(log)
        .arg("--csv")
        .arg(csv_dir)
        .output()
        .expect("motioncue runs");
    let stderr = String::from_utf8_lossy(&export.stderr);
    assert!(export.status.success(), "{stderr}");
    assert!(!stderr.contains("warning"), "the log is whole: {stderr}");
}

/// The numbers of a CSV file's rows, after its header line.
pub fn csv_rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .skip(1)
        .map(|line| {
            line.split(',')
                .map(|value| value.parse().expect("number"))
                .collect()
        })
        .collect()
}

/// The largest acceleration per axis (m/s^2, rad/s^2 on Euler angles) of the pose
/// in columns `first..first + 6` of a platform.csv, from second differences of its
/// rows (one per washout step), over rows with `t >= from_s`.
pub fn largest_acceleration(platform_csv: &str, first: usize, from_s: f64) -> [f64; 6] {
    let rows: Vec<Vec<f64>> = csv_rows(platform_csv)
        .into_iter()
        .filter(|row| row[0] >= from_s)
        .collect();
    let mut largest = [0.0f64; 6];
    for window in rows.windows(3) {
        let dt = window[1][0] - window[0][0];
        for (axis, value) in largest.iter_mut().enumerate() {
            let column = first + axis;
            let second =
                (window[2][column] - 2.0 * window[1][column] + window[0][column]) / (dt * dt);
            *value = value.max(second.abs());
        }
    }
    largest
}

/// Checks that the tracked (`shaped_*`) and achieved (`actual_*`) poses of a
/// platform.csv accelerate less than the command envelope allows on every axis,
/// after the first 0.2 s; prints the figures.
pub fn assert_inside_envelope(platform_csv: &str) {
    let limits = envelope_acceleration();
    for (name, first) in [("shaped", 7), ("actual", 13)] {
        let largest = largest_acceleration(platform_csv, first, 0.2);
        eprintln!("{name} pose: largest acceleration {largest:.3?} (envelope {limits:?})");
        for axis in 0..6 {
            assert!(
                largest[axis] < limits[axis],
                "{name} axis {axis}: {} over {}",
                largest[axis],
                limits[axis]
            );
        }
    }
}

/// The command envelope's acceleration limits, `[envelope] acceleration` of the
/// reference hexapod, the default config (m/s^2, rad/s^2).
fn envelope_acceleration() -> [f64; 6] {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/reference-hexapod.toml"
    );
    let config: toml::Table = std::fs::read_to_string(path)
        .expect("reference config")
        .parse()
        .expect("TOML");
    let values = config["envelope"]["acceleration"]
        .as_array()
        .expect("[envelope] acceleration");
    std::array::from_fn(|axis| values[axis].as_float().expect("number"))
}

/// Sleeps until `deadline`, so a sender keeps its rate however long each send took.
pub fn sleep_until(deadline: Instant) {
    if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
        std::thread::sleep(wait);
    }
}
