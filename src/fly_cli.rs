//! `motioncue fly`: JSBSim, washout, controller and plant in one process; on a
//! position-driven rig, JSBSim, washout and a simulated position-driven base.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::sync_channel;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use controller::Scheme;
use ipc::AircraftMotion;
use jsbsim_bridge::{Fdm, PilotMotion, data_root};

use cueing::AircraftInput;
use pipeline::LoadedConfig;
use pipeline::clock::{StopRequest, TickTiming};
use pipeline::input::cue_input;
use pipeline::lockstep::{Lockstep, Pipeline};
use pipeline::position_lockstep::PositionPipeline;
use pipeline::run_log::RunHeader;
use report::batch_channel::{BatchReceiver, batch_channel};
use report::flight::{Recorder, RunInfo};

use crate::args::{ConfigArg, CueingArg, DashboardArg, LogArg};
use crate::lockstep_run::{ForceRun, LockstepRun, PositionRun, TickInput, refuse_force_only_flags};

#[derive(Debug, Args)]
pub struct FlyArgs {
    /// Aircraft to load (with --ic); a script names its own.
    #[arg(long, value_name = "NAME")]
    aircraft: Option<String>,
    /// JSBSim script; resolved against the working directory, then JSBSim's data root.
    #[arg(long, value_name = "PATH", conflicts_with = "ic")]
    script: Option<PathBuf>,
    /// Initial-conditions file for --aircraft, resolved like --script.
    #[arg(long, value_name = "PATH")]
    ic: Option<PathBuf>,
    /// Simulated seconds; the script's own end when absent (60 s without a script).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Run as fast as possible (the default).
    #[arg(long, conflicts_with = "realtime")]
    batch: bool,
    /// Pace to the wall clock.
    #[arg(long)]
    realtime: bool,
    #[command(flatten)]
    config: ConfigArg,
    #[command(flatten)]
    cueing: CueingArg,
    /// Control scheme: CTC, CTCRTS, FDORTS, FDORTS-DP, CTC-QP or FDORTS-M.
    #[arg(long, default_value = "FDORTS-DP")]
    scheme: Scheme,
    /// FDM rate (Hz).
    #[arg(long, default_value_t = 120.0)]
    fdm_rate: f64,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/fly")]
    out: PathBuf,
    #[command(flatten)]
    log: LogArg,
    #[command(flatten)]
    dashboard: DashboardArg,
}

pub fn run(args: FlyArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load_with(&args.cueing)?;
    if !(args.fdm_rate.is_finite() && (10.0..=2000.0).contains(&args.fdm_rate)) {
        anyhow::bail!(
            "--fdm-rate {} is out of range: expected 10 to 2000 Hz",
            args.fdm_rate
        );
    }
    if let Some(duration) = args.duration
        && !(duration.is_finite() && duration > 0.0 && duration <= 86_400.0)
    {
        anyhow::bail!("--duration {duration} is out of range: expected 0 to 86400 s");
    }
    anyhow::ensure!(
        args.dashboard.dashboard.is_none() || args.realtime,
        "--dashboard needs --realtime: a batch flight is over before a page could show it"
    );
    // Force-driven rigs fly the paper's controller and the plant; any other rig
    // a simulated position-driven base (docs/platform.md, "Which rigs use which
    // path").
    let force_driven = loaded.model.is_force_driven();
    refuse_force_only_flags("fly", &loaded, args.log.log.is_some())?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    // JSBSim resolves relative paths against its data root: give it an absolute one.
    let out_dir = std::fs::canonicalize(&args.out)
        .with_context(|| format!("cannot resolve {}", args.out.display()))?;
    let flight = FlightSpec {
        script: args.script.clone(),
        aircraft: args.aircraft.clone(),
        ic: args.ic.clone(),
        output_dir: out_dir,
        fdm_dt_s: 1.0 / args.fdm_rate,
    };
    let (source, motion, samples) = start_flight(flight)?;
    let duration_s = args
        .duration
        .unwrap_or(if args.script.is_some() || args.aircraft.is_none() {
            f64::INFINITY
        } else {
            60.0
        });
    let flight = Flight {
        source,
        motion,
        samples,
        duration_s,
        fdm_dt_s: 1.0 / args.fdm_rate,
        realtime: args.realtime,
    };
    if force_driven {
        fly_force(&args, &loaded, flight, out)
    } else {
        fly_position(&args, &loaded, flight, out)
    }
}

/// A flight under way: JSBSim's first motion and its stream of steps.
struct Flight {
    source: String,
    motion: AircraftMotion,
    samples: BatchReceiver<FlightSample>,
    duration_s: f64,
    fdm_dt_s: f64,
    realtime: bool,
}

/// `fly` on a force-driven rig.
fn fly_force(
    args: &FlyArgs,
    loaded: &LoadedConfig,
    flight: Flight,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    let mut pipeline = Pipeline::new(loaded, args.scheme)?;
    let log = args.log.create(&RunHeader {
        command: "fly".into(),
        source: flight.source.clone(),
        scheme: args.scheme.name().into(),
        input_timeout_s: None,
        config: loaded.text.clone(),
        cueing: Some(loaded.cueing.algorithm),
    })?;
    // Ctrl-C or SIGTERM ends the flight early; the outputs and the log are
    // finished. In real time the platform parks first, as under `serve`, and a
    // second signal ends it at once.
    let stop = crate::args::stop_signals()?;
    let stop_request = StopRequest::new(stop.clone(), None, true);
    let source = flight.source.clone();
    let description = || dashboard::RunDescription::new("fly", &source, loaded, args.scheme.name());
    let (_dashboard, feed) =
        args.dashboard
            .start_live(description, &mut pipeline, &stop, &args.config, out)?;
    let started = Instant::now();
    let mut run = ForceRun {
        pipeline,
        recorder: Recorder::create(&args.out, loaded)?,
        log,
        feed,
        started,
    };
    let (wall_clock_s, timing) = fly_loop(&mut run, flight, &stop_request, started)?;
    let run_info = RunInfo {
        source: &source,
        scheme: Some(args.scheme),
        simulated_s: run.pipeline.time_s(),
        wall_clock_s,
        fdm_rate_hz: args.fdm_rate,
        tick_timing: args.realtime.then(|| timing.summary()),
    };
    run.finish(&run_info, None, &args.out, out)
}

/// `fly` on a position-driven rig: the simulated base follows the commands.
fn fly_position(
    args: &FlyArgs,
    loaded: &LoadedConfig,
    flight: Flight,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    let mut pipeline = PositionPipeline::new(loaded)?;
    let stop = crate::args::stop_signals()?;
    let stop_request = StopRequest::new(stop.clone(), None, true);
    let source = flight.source.clone();
    let description = || dashboard::RunDescription::new("fly", &source, loaded, "none");
    let (_dashboard, feed) =
        args.dashboard
            .start_live(description, &mut pipeline, &stop, &args.config, out)?;
    let started = Instant::now();
    let mut run = PositionRun {
        pipeline,
        recorder: Recorder::create(&args.out, loaded)?,
        feed,
        started,
        model: loaded.model.clone(),
    };
    let (wall_clock_s, timing) = fly_loop(&mut run, flight, &stop_request, started)?;
    let run_info = RunInfo {
        source: &source,
        scheme: None,
        simulated_s: run.pipeline.time_s(),
        wall_clock_s,
        fdm_rate_hz: args.fdm_rate,
        tick_timing: args.realtime.then(|| timing.summary()),
    };
    run.finish(&run_info, None, &args.out, out)
}

/// Steps the FDM to the control clock and `run` on it until the duration, the
/// script's end or a stop; returns the wall-clock time it took and the paced
/// ticks' timing.
fn fly_loop(
    run: &mut impl LockstepRun,
    flight: Flight,
    stop_request: &StopRequest,
    started: Instant,
) -> anyhow::Result<(f64, TickTiming)> {
    let Flight {
        mut motion,
        mut samples,
        duration_s,
        fdm_dt_s: fdm_dt,
        realtime,
        ..
    } = flight;
    let mut timing = TickTiming::default();
    let progress = progress_bar(duration_s);
    let mut fdm_steps: u64 = 0;
    let mut script_running = true;
    run.aircraft(0.0, &motion)?;
    loop {
        let time_s = run.pipeline().time_s();
        if time_s >= duration_s {
            break;
        }
        let stopping = stop_request.at(time_s);
        if stopping.requested() {
            if !realtime || stop_request.forced() || run.pipeline().parked() {
                break;
            }
            run.pipeline().park(stopping);
        }
        // Step the FDM to the control clock.
        if time_s + 1e-12 >= (fdm_steps + 1) as f64 * fdm_dt {
            match samples.recv() {
                Some(FlightSample::Motion { motion: next, last }) => {
                    motion = next;
                    script_running = !last;
                }
                Some(FlightSample::Failed(message)) => anyhow::bail!("{message}"),
                None => anyhow::bail!("the JSBSim thread stopped unexpectedly"),
            }
            fdm_steps += 1;
            run.aircraft(time_s, &motion)?;
            if fdm_steps.is_multiple_of(120) {
                progress.set_position(time_s as u64);
            }
            if realtime {
                let target = Duration::from_secs_f64(time_s);
                if let Some(wait) = target.checked_sub(started.elapsed()) {
                    std::thread::sleep(wait);
                }
                timing.record(started.elapsed().as_secs_f64() - time_s);
            }
        }
        if !script_running {
            break;
        }
        run.tick(TickInput {
            aircraft: &AircraftInput::Running(cue_input(&motion)),
            counts: [fdm_steps + 1, 0],
            input_status: None,
            stop: stopping,
        })?;
    }
    progress.finish_and_clear();
    Ok((started.elapsed().as_secs_f64(), timing))
}

/// What to fly.
struct FlightSpec {
    script: Option<PathBuf>,
    aircraft: Option<String>,
    ic: Option<PathBuf>,
    output_dir: PathBuf,
    fdm_dt_s: f64,
}

/// One FDM step's pilot motion; `last` when the script ended on it.
enum FlightSample {
    Motion { motion: AircraftMotion, last: bool },
    Failed(String),
}

/// Steps JSBSim on its own thread, ahead of the control loop, through a bounded
/// channel that carries about a second of steps at a time. The aircraft does not feel the platform, so its motion sequence is
/// the same however the two threads are scheduled: the run stays deterministic,
/// and on two cores JSBSim no longer adds to the control loop's time. Returns
/// the source's description, the initial motion and the stream of steps.
fn start_flight(
    spec: FlightSpec,
) -> anyhow::Result<(String, AircraftMotion, BatchReceiver<FlightSample>)> {
    let (ready_tx, ready_rx) = sync_channel::<anyhow::Result<(String, AircraftMotion)>>(1);
    let (mut samples_tx, samples_rx) = batch_channel::<FlightSample>(128, 32);
    std::thread::Builder::new()
        .name("jsbsim".into())
        .spawn(move || {
            let setup = || -> anyhow::Result<(Fdm, String)> {
                let mut fdm = Fdm::new(&data_root())?;
                fdm.set_output_path(&spec.output_dir)?;
                let source = match (&spec.script, &spec.aircraft, &spec.ic) {
                    (Some(script), _, _) => {
                        fdm.load_script(script)?;
                        format!("script {}", script.display())
                    }
                    (None, Some(aircraft), ic) => {
                        fdm.load_model(aircraft)?;
                        let ic = ic.clone().unwrap_or_else(|| {
                            PathBuf::from(format!("aircraft/{aircraft}/reset00.xml"))
                        });
                        fdm.load_ic(&ic)?;
                        format!("aircraft {aircraft}, initial conditions {}", ic.display())
                    }
                    (None, None, Some(_)) => anyhow::bail!("--ic needs --aircraft"),
                    (None, None, None) => {
                        fdm.load_script(Path::new("scripts/c1723.xml"))?;
                        "script scripts/c1723.xml (c172x take-off)".to_string()
                    }
                };
                fdm.disable_output()?;
                fdm.set_dt(spec.fdm_dt_s)?;
                fdm.run_ic()?;
                Ok((fdm, source))
            };
            let (fdm, source) = match setup() {
                Ok(ready) => ready,
                Err(error) => {
                    let _ = ready_tx.send(Err(error));
                    return;
                }
            };
            let pilot = match PilotMotion::new(&fdm) {
                Ok(pilot) => pilot,
                Err(error) => {
                    let _ = ready_tx.send(Err(error.into()));
                    return;
                }
            };
            if ready_tx.send(Ok((source, pilot.read(&fdm)))).is_err() {
                return;
            }
            for step in 1u64.. {
                let sample = match fdm.step() {
                    Ok(running) => {
                        let mut motion = pilot.read(&fdm);
                        motion.sequence = step;
                        FlightSample::Motion {
                            motion,
                            last: !running,
                        }
                    }
                    Err(error) => FlightSample::Failed(format!("{error:#}")),
                };
                let end = !matches!(sample, FlightSample::Motion { last: false, .. });
                // The control loop hangs up when its run is over.
                if samples_tx.send(sample).is_err() || end {
                    return;
                }
            }
        })
        .context("cannot start the JSBSim thread")?;
    let (source, initial) = ready_rx
        .recv()
        .context("the JSBSim thread stopped before the flight started")??;
    Ok((source, initial, samples_rx))
}

fn progress_bar(duration_s: f64) -> indicatif::ProgressBar {
    let length = if duration_s.is_finite() {
        duration_s as u64
    } else {
        0
    };
    let bar = indicatif::ProgressBar::new(length);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} s simulated ({elapsed})")
    {
        bar.set_style(style);
    }
    bar
}
