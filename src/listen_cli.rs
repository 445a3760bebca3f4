//! `motioncue listen`: aircraft motion from an external simulator over UDP, through
//! washout, controller and plant, paced to the wall clock.
//!
//! One tokio task per source socket parses and validates datagrams (`ipc::wire`)
//! and hands good ones to the control loop over a channel; the loop never waits on
//! the network. With no valid input for `--input-timeout`, the platform fades to
//! neutral over about two seconds (and the washout is fed an aircraft at rest);
//! when input returns it fades back in as smoothly.

use std::collections::BTreeMap;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use controller::Scheme;
use cueing::CueInput;
use ipc::AircraftMotion;
use ipc::wire::{
    DropReason, InputError, JsbsimCsv, MAX_DATAGRAM, parse_flightgear, parse_native, parse_xplane,
};

use crate::config::ConfigArg;
use crate::flight_output::{InputCounts, Recorder, RunInfo, print_summary};
use crate::pipeline::{Pipeline, cue_input};
use crate::run_log::{LogArg, RunHeader, RunLog};
use ipc::nanos_from_seconds;

/// The UDP sources, one socket each.
#[derive(Debug, Clone, Args)]
pub struct SourceArgs {
    /// X-Plane DATA (groups 4, 16, 17): PORT or HOST:PORT (host 127.0.0.1 unless given).
    #[arg(long, value_name = "ADDR", value_parser = parse_address)]
    xplane: Option<SocketAddr>,
    /// FlightGear native FDM (FGNetFDM v24): PORT or HOST:PORT.
    #[arg(long, value_name = "ADDR", value_parser = parse_address)]
    flightgear: Option<SocketAddr>,
    /// JSBSim socket CSV output (`<LABELS>` header first): PORT or HOST:PORT.
    #[arg(long = "jsbsim-csv", value_name = "ADDR", value_parser = parse_address)]
    jsbsim_csv: Option<SocketAddr>,
    /// motioncue's native bincode AircraftMotion: PORT or HOST:PORT.
    #[arg(long, value_name = "ADDR", value_parser = parse_address)]
    native: Option<SocketAddr>,
}

impl SourceArgs {
    /// The configured sources, in a fixed order.
    pub fn list(&self) -> Vec<(Format, SocketAddr)> {
        [
            (Format::Xplane, self.xplane),
            (Format::Flightgear, self.flightgear),
            (Format::JsbsimCsv, self.jsbsim_csv),
            (Format::Native, self.native),
        ]
        .into_iter()
        .filter_map(|(format, address)| address.map(|address| (format, address)))
        .collect()
    }
}

/// A description of `sources` for summaries and logs.
pub fn describe(sources: &[(Format, SocketAddr)]) -> String {
    let list = sources
        .iter()
        .map(|(format, address)| format!("{} on {address}", format.name()))
        .collect::<Vec<_>>()
        .join(", ");
    format!("UDP {list}")
}

#[derive(Debug, Args)]
pub struct ListenArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// Seconds to run; until Ctrl-C when absent.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Seconds without valid input before the platform fades to neutral.
    #[arg(long, default_value_t = 0.5)]
    input_timeout: f64,
    #[command(flatten)]
    config: ConfigArg,
    /// Control scheme: CTC, CTCRTS, FDORTS or FDORTS-DP.
    #[arg(long, default_value = "FDORTS-DP")]
    scheme: Scheme,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/listen")]
    out: PathBuf,
    #[command(flatten)]
    log: LogArg,
}

pub fn parse_address(text: &str) -> Result<SocketAddr, String> {
    let full = if text.contains(':') {
        text.to_string()
    } else {
        format!("127.0.0.1:{text}")
    };
    full.parse()
        .map_err(|_| format!("`{text}` is not PORT or HOST:PORT (for example 127.0.0.1:49005)"))
}

#[derive(Debug, Clone, Copy)]
pub enum Format {
    Xplane,
    Flightgear,
    JsbsimCsv,
    Native,
}

impl Format {
    fn name(self) -> &'static str {
        match self {
            Format::Xplane => "xplane",
            Format::Flightgear => "flightgear",
            Format::JsbsimCsv => "jsbsim-csv",
            Format::Native => "native",
        }
    }
}

/// Accepted and dropped counts shared between the socket tasks and the loop.
#[derive(Default)]
pub struct Counters {
    accepted: AtomicU64,
    dropped: [AtomicU64; 8],
}

impl Counters {
    /// The counts as a message for the other stages.
    pub fn status(&self, sequence: u64, time_ns: u64) -> ipc::InputStatus {
        ipc::InputStatus {
            sequence,
            time_ns,
            accepted: self.accepted.load(Ordering::Relaxed),
            dropped: std::array::from_fn(|reason| self.dropped[reason].load(Ordering::Relaxed)),
        }
    }

    pub fn snapshot(&self) -> (u64, BTreeMap<String, u64>) {
        let dropped = DropReason::ALL
            .iter()
            .map(|reason| {
                (
                    reason.name().to_string(),
                    self.dropped[*reason as usize].load(Ordering::Relaxed),
                )
            })
            .filter(|(_, count)| *count > 0)
            .collect();
        (self.accepted.load(Ordering::Relaxed), dropped)
    }
}

/// Receives on one socket until the loop ends, forwarding good samples.
async fn serve(
    socket: tokio::net::UdpSocket,
    format: Format,
    counters: Arc<Counters>,
    samples: Sender<AircraftMotion>,
) {
    let mut buffer = vec![0u8; MAX_DATAGRAM + 1];
    let mut csv = JsbsimCsv::new();
    loop {
        let Ok((length, _)) = socket.recv_from(&mut buffer).await else {
            continue;
        };
        let arrived_ns = ipc::monotonic_ns();
        let bytes = &buffer[..length];
        let parsed: Result<Option<AircraftMotion>, InputError> = if length > MAX_DATAGRAM {
            Err(InputError {
                reason: DropReason::Oversized,
                detail: format!("{length} bytes"),
            })
        } else {
            match format {
                Format::Xplane => parse_xplane(bytes, 0).map(Some),
                Format::Flightgear => parse_flightgear(bytes, 0).map(Some),
                Format::JsbsimCsv => csv.parse(bytes),
                Format::Native => parse_native(bytes).map(Some),
            }
        };
        match parsed {
            Ok(Some(mut motion)) => {
                motion.origin_ns = arrived_ns;
                counters.accepted.fetch_add(1, Ordering::Relaxed);
                if samples.send(motion).is_err() {
                    return;
                }
            }
            Ok(None) => {}
            Err(error) => {
                counters.dropped[error.reason as usize].fetch_add(1, Ordering::Relaxed);
                tracing::debug!(source = format.name(), "{error}");
            }
        }
    }
}

/// The running UDP sources: good samples arrive on `samples`.
pub struct RunningSources {
    pub samples: Receiver<AircraftMotion>,
    /// Each source's format and the address it is bound to.
    pub bound: Vec<(Format, SocketAddr)>,
    _thread: std::thread::JoinHandle<()>,
}

/// Binds every configured socket and starts their tasks on a background runtime.
pub fn start_sources(
    sources: &[(Format, SocketAddr)],
    counters: Arc<Counters>,
    out: &mut impl Write,
) -> anyhow::Result<RunningSources> {
    let (sender, receiver) = channel();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .context("tokio runtime")?;
    let mut sockets = Vec::new();
    let mut bound_addresses = Vec::new();
    for (format, address) in sources {
        let socket = runtime
            .block_on(tokio::net::UdpSocket::bind(address))
            .with_context(|| format!("cannot bind {} input to {address}", format.name()))?;
        let bound = socket.local_addr().context("socket address")?;
        writeln!(out, "listening {} on {bound}", format.name())?;
        sockets.push((socket, *format));
        bound_addresses.push((*format, bound));
    }
    out.flush()?;
    let handle = std::thread::spawn(move || {
        runtime.block_on(async move {
            let mut tasks = Vec::new();
            for (socket, format) in sockets {
                tasks.push(tokio::spawn(serve(
                    socket,
                    format,
                    counters.clone(),
                    sender.clone(),
                )));
            }
            drop(sender);
            for task in tasks {
                let _ = task.await;
            }
        });
    });
    Ok(RunningSources {
        samples: receiver,
        bound: bound_addresses,
        _thread: handle,
    })
}

pub fn run(args: ListenArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load()?;
    let sources = args.sources.list();
    anyhow::ensure!(
        !sources.is_empty(),
        "give at least one of --xplane, --flightgear, --jsbsim-csv or --native"
    );
    if !(args.input_timeout.is_finite() && args.input_timeout > 0.0) {
        anyhow::bail!(
            "--input-timeout {} is out of range: expected a positive number of seconds",
            args.input_timeout
        );
    }
    let duration_s = args.duration.unwrap_or(f64::INFINITY);
    anyhow::ensure!(
        duration_s > 0.0,
        "--duration {duration_s} is out of range: expected a positive number"
    );
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let counters = Arc::new(Counters::default());
    let running = start_sources(&sources, counters.clone(), out)?;
    let samples = &running.samples;
    let source = describe(&running.bound);
    let mut pipeline = Pipeline::new(&loaded, args.scheme)?;
    let mut log = RunLog::create(
        &args.log,
        &RunHeader {
            command: "listen".into(),
            source: source.clone(),
            scheme: args.scheme.name().into(),
            input_timeout_s: Some(args.input_timeout),
            config: loaded.text.clone(),
        },
    )?;
    let mut recorder = Recorder::new();
    let started = Instant::now();
    let mut latest: Option<(AircraftMotion, f64)> = None;
    let mut stale_ticks: u64 = 0;
    let mut next_report_s = 5.0;
    loop {
        let time_s = pipeline.time_s();
        if time_s >= duration_s {
            break;
        }
        // Pace to the wall clock.
        if let Some(wait) = Duration::from_secs_f64(time_s).checked_sub(started.elapsed()) {
            std::thread::sleep(wait);
        }
        while let Ok(mut motion) = samples.try_recv() {
            motion.time_ns = nanos_from_seconds(time_s);
            recorder.aircraft(&motion);
            if let Some(log) = log.as_mut() {
                log.aircraft(time_s, &motion)?;
            }
            latest = Some((motion, time_s));
        }
        let (input, live) = match latest {
            Some((motion, at_s)) if time_s - at_s <= args.input_timeout => {
                (cue_input(&motion), true)
            }
            _ => {
                stale_ticks += 1;
                (CueInput::AT_REST, false)
            }
        };
        let tick = pipeline.tick(&input, live)?;
        if let Some(log) = log.as_mut() {
            let status = counters.status(0, 0);
            log.tick(time_s, &tick, [status.accepted, status.dropped_total()])?;
        }
        if let Some((_, record)) = tick.stepped {
            recorder.platform(record);
        }
        if time_s >= next_report_s {
            let (accepted, dropped) = counters.snapshot();
            eprintln!("t = {time_s:.0} s: input {accepted} accepted, dropped {dropped:?}");
            next_report_s += 5.0;
        }
    }
    let (accepted, dropped) = counters.snapshot();
    let input = InputCounts {
        accepted,
        dropped,
        stale_s: stale_ticks as f64 * loaded.platform.controller.control_period_s,
    };
    let run = RunInfo {
        source: &source,
        scheme: args.scheme,
        simulated_s: pipeline.time_s(),
        wall_clock_s: started.elapsed().as_secs_f64(),
        fdm_rate_hz: 0.0,
    };
    let summary = recorder.finish(&args.out, &pipeline, &run, &loaded, Some(input))?;
    print_summary(out, &summary, &args.out)?;
    if let Some(log) = log {
        writeln!(out, "logged {}", log.finish()?.display())?;
    }
    Ok(())
}
