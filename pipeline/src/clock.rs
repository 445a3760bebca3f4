//! Time for the serve loops: the wall clock in a server, a manual clock that
//! tests advance; and when a stage should stop.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Seconds since a stage started, and waiting for a later time.
pub trait Clock {
    fn now_s(&self) -> f64;
    /// Returns at `time_s` or later (at once when it has passed).
    fn sleep_until(&self, time_s: f64);
}

/// The wall clock, from when it was made.
pub struct WallClock {
    started: Instant,
}

impl WallClock {
    pub fn start() -> Self {
        Self {
            started: Instant::now(),
        }
    }
}

impl Clock for WallClock {
    fn now_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn sleep_until(&self, time_s: f64) {
        let now_s = self.now_s();
        if now_s < time_s {
            std::thread::sleep(Duration::from_secs_f64(time_s - now_s));
        }
    }
}

/// A clock that moves only when told: sleeping advances it to the wake-up time.
#[derive(Default)]
pub struct ManualClock {
    now_ns: AtomicU64,
}

impl ManualClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves the clock to `time_s` if that is later.
    pub fn advance_to(&self, time_s: f64) {
        self.now_ns
            .fetch_max(ipc::nanos_from_seconds(time_s), Ordering::Relaxed);
    }
}

impl Clock for ManualClock {
    fn now_s(&self) -> f64 {
        ipc::seconds_from_nanos(self.now_ns.load(Ordering::Relaxed))
    }

    fn sleep_until(&self, time_s: f64) {
        self.advance_to(time_s);
    }
}

/// The ticks of one period on a clock.
#[derive(Debug, Clone, Copy)]
pub struct Ticker {
    period_s: f64,
    tick: u64,
}

impl Ticker {
    /// Ticks of `period_s` from the first one at or after `now_s`.
    pub fn new(period_s: f64, now_s: f64) -> Self {
        Self {
            period_s,
            tick: (now_s / period_s).ceil() as u64,
        }
    }

    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// When the next tick is due (s).
    pub fn next_s(&self) -> f64 {
        self.tick as f64 * self.period_s
    }

    /// Waits for the next tick and returns its time. A stage that fell more than
    /// ten periods behind skips ahead instead of racing to catch up.
    pub fn wait(&mut self, clock: &impl Clock) -> f64 {
        let target_s = self.next_s();
        let now_s = clock.now_s();
        if now_s < target_s {
            clock.sleep_until(target_s);
        } else if now_s - target_s > 10.0 * self.period_s {
            self.tick = (now_s / self.period_s).ceil() as u64;
        }
        let time_s = self.next_s();
        self.tick += 1;
        time_s
    }
}

/// The stop signals a process has received, as its signal handlers set them:
/// Ctrl-C and SIGTERM counted, and whether an emergency park was asked for
/// (SIGUSR1, from `motioncue park --emergency`).
#[derive(Debug, Clone, Default)]
pub struct StopSignals {
    pub count: Arc<AtomicU32>,
    pub emergency: Arc<AtomicBool>,
}

impl StopSignals {
    /// Ctrl-C or SIGTERM came, or an emergency park was asked for.
    pub fn any(&self) -> bool {
        self.count.load(Ordering::Relaxed) > 0 || self.emergency.load(Ordering::Relaxed)
    }
}

/// The operator's hold: while set, the cueing marks its references not
/// engaged, so the platform fades to neutral and stays there with the run
/// going on; released, it engages again (the dashboard's park and engage).
#[derive(Debug, Clone, Default)]
pub struct OperatorHold(Arc<AtomicBool>);

impl OperatorHold {
    pub fn hold(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    pub fn release(&self) {
        self.0.store(false, Ordering::SeqCst);
    }

    pub fn held(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Whether a serve loop is asked to stop, and how.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Keep going.
    No,
    /// Park along the normal fade, then exit.
    Park,
    /// Park as fast as the envelope allows, then exit.
    Emergency,
}

impl Stop {
    /// Either kind of stop.
    pub fn requested(self) -> bool {
        self != Stop::No
    }
}

/// What asks a stage to stop: Ctrl-C and SIGTERM (counted), an emergency park,
/// the end of its duration, and whether a second signal may cut the park short
/// (`force`).
#[derive(Debug, Clone)]
pub struct StopRequest {
    signals: StopSignals,
    duration_s: f64,
    force: bool,
}

impl StopRequest {
    /// `duration_s` `None` runs until a signal.
    pub fn new(signals: StopSignals, duration_s: Option<f64>, force: bool) -> Self {
        Self {
            signals,
            duration_s: duration_s.unwrap_or(f64::INFINITY),
            force,
        }
    }

    /// A stop nobody will ask for but `signal` (tests).
    pub fn never() -> Self {
        Self::new(StopSignals::default(), None, false)
    }

    /// Counts one more stop signal.
    pub fn signal(&self) {
        self.signals.count.fetch_add(1, Ordering::SeqCst);
    }

    /// Whether to stop at `now_s`, and how: an emergency park wins over a
    /// signal or the end of the duration.
    pub fn at(&self, now_s: f64) -> Stop {
        if self.signals.emergency.load(Ordering::Relaxed) {
            Stop::Emergency
        } else if self.signals.count.load(Ordering::Relaxed) > 0 || now_s >= self.duration_s {
            Stop::Park
        } else {
            Stop::No
        }
    }

    /// A signal came, or `now_s` is past the duration.
    pub fn requested(&self, now_s: f64) -> bool {
        self.at(now_s).requested()
    }

    /// A second signal with `--force`: exit without finishing the park.
    pub fn forced(&self) -> bool {
        self.force && self.signals.count.load(Ordering::Relaxed) >= 2
    }
}

/// Lateness of a paced loop's wake-ups is counted in bins this wide (s) ...
const LATENESS_BIN_S: f64 = 10e-6;
/// ... up to this (s); later ones count in the last bin.
const LATENESS_RANGE_S: f64 = 100e-3;

/// How late a paced loop woke up for its ticks, in memory fixed at the start:
/// a histogram of 10 µs bins up to 100 ms, and the mean and largest.
#[derive(Debug, Clone)]
pub struct TickTiming {
    bins: Box<[u32]>,
    ticks: u64,
    late_sum_s: f64,
    late_max_s: f64,
}

/// [`TickTiming`]'s figures (ms), as a run's summary gives them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TickTimingSummary {
    /// Paced wake-ups counted.
    pub ticks: u64,
    pub late_mean_ms: f64,
    /// Upper edges of the bins holding the median and the 99th percentile.
    pub late_p50_ms: f64,
    pub late_p99_ms: f64,
    pub late_max_ms: f64,
}

impl Default for TickTiming {
    fn default() -> Self {
        Self {
            bins: vec![0; (LATENESS_RANGE_S / LATENESS_BIN_S).round() as usize].into_boxed_slice(),
            ticks: 0,
            late_sum_s: 0.0,
            late_max_s: 0.0,
        }
    }
}

impl TickTiming {
    /// One wake-up, `late_s` after it was due (negative counts as on time).
    pub fn record(&mut self, late_s: f64) {
        let late_s = late_s.max(0.0);
        let bin = ((late_s / LATENESS_BIN_S) as usize).min(self.bins.len() - 1);
        self.bins[bin] += 1;
        self.ticks += 1;
        self.late_sum_s += late_s;
        self.late_max_s = self.late_max_s.max(late_s);
    }

    pub fn summary(&self) -> TickTimingSummary {
        let quantile = |q: f64| {
            let rank = (q * self.ticks as f64).ceil().max(1.0) as u64;
            let mut seen = 0;
            for (bin, count) in self.bins.iter().enumerate() {
                seen += u64::from(*count);
                if seen >= rank {
                    return (bin + 1) as f64 * LATENESS_BIN_S * 1e3;
                }
            }
            LATENESS_RANGE_S * 1e3
        };
        TickTimingSummary {
            ticks: self.ticks,
            late_mean_ms: self.late_sum_s / (self.ticks.max(1)) as f64 * 1e3,
            late_p50_ms: quantile(0.5),
            late_p99_ms: quantile(0.99),
            late_max_ms: self.late_max_s * 1e3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_timing_counts_lateness_in_bins() {
        let mut timing = TickTiming::default();
        for late_us in 1..=100 {
            timing.record(late_us as f64 * 1e-6);
        }
        timing.record(-1.0);
        timing.record(1.0);
        let summary = timing.summary();
        assert_eq!(summary.ticks, 102);
        assert!((summary.late_p50_ms - 0.05).abs() < 0.0101, "{summary:?}");
        assert!((summary.late_p99_ms - 0.1).abs() < 0.0101, "{summary:?}");
        assert_eq!(summary.late_max_ms, 1000.0);
    }
}
