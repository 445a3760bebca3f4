//! `motioncue listen`: aircraft motion from an external simulator over UDP, through
//! washout, controller and plant (on a position-driven rig: washout and the
//! simulated position-driven base, as under `fly`), paced to the wall clock.
//!
//! The sources ([`sources`]) hand good samples to the control loop over a
//! channel; the loop never waits on the network. With no valid input for
//! `--input-timeout`, the platform fades to neutral over about two seconds (and
//! the washout is fed an aircraft at rest); when the simulator pauses, the
//! washout holds the platform and then takes it to neutral. Either way it comes
//! back smoothly when running input returns. Ctrl-C or SIGTERM (or a park
//! from the dashboard) parks the platform along the fade and then ends the run
//! as `--duration` does: the outputs are written and RREF subscriptions
//! cancelled. A second one ends it at once.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use controller::Scheme;
use cueing::AircraftInput;

use crate::args::{ConfigArg, CueingArg, DashboardArg, LogArg};
use crate::lockstep_run::{ForceRun, LockstepRun, PositionRun, TickInput, refuse_force_only_flags};
use crate::sources::SourceArgs;
use ipc::nanos_from_seconds;
use pipeline::clock::{StopRequest, TickTiming};
use pipeline::input::{Latest, aircraft_input};
use pipeline::lockstep::{Lockstep, Pipeline};
use pipeline::position_lockstep::PositionPipeline;
use pipeline::run_log::RunHeader;
use report::flight::{InputCounts, Recorder, RunInfo};
use sources::{Counters, describe, start_sources};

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
    #[command(flatten)]
    cueing: CueingArg,
    /// Control scheme: CTC, CTCRTS, FDORTS, FDORTS-DP, CTC-QP or FDORTS-M.
    #[arg(long, default_value = "FDORTS-DP")]
    scheme: Scheme,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/listen")]
    out: PathBuf,
    #[command(flatten)]
    log: LogArg,
    #[command(flatten)]
    dashboard: DashboardArg,
}

pub fn run(args: ListenArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load_with(&args.cueing)?;
    refuse_force_only_flags("listen", &loaded, args.log.log.is_some())?;
    let settings = args.sources.settings();
    anyhow::ensure!(
        !settings.list().is_empty(),
        "give at least one of --xplane, --xplane-rref, --flightgear, --jsbsim-csv or --native"
    );
    crate::args::check_input_timeout(args.input_timeout)?;
    crate::args::check_duration(args.duration)?;
    let duration_s = args.duration.unwrap_or(f64::INFINITY);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let stop = crate::args::stop_signals()?;
    let counters = Arc::new(Counters::default());
    let running = start_sources(&settings, counters.clone(), out)?;
    let source = describe(&running.bound);
    // Ctrl-C or SIGTERM parks the platform, then ends the run; a second one
    // ends it at once.
    let stop_request = StopRequest::new(stop.clone(), None, true);
    let recorder = Recorder::create(&args.out, &loaded)?;
    let started = Instant::now();
    let listen = Listen {
        running,
        counters: &counters,
        tick_s: loaded.control_period_s(),
        duration_s,
        input_timeout_s: args.input_timeout,
        stop_request: &stop_request,
        started,
    };
    // Force-driven rigs run the paper's controller and the plant; any other
    // rig the simulated position-driven base, as under `fly`.
    if loaded.model.is_force_driven() {
        let mut pipeline = Pipeline::new(&loaded, args.scheme)?;
        let log = args.log.create(&RunHeader {
            command: "listen".into(),
            source: source.clone(),
            scheme: args.scheme.name().into(),
            input_timeout_s: Some(args.input_timeout),
            config: loaded.text.clone(),
            cueing: Some(loaded.cueing.algorithm),
        })?;
        let description =
            || dashboard::RunDescription::new("listen", &source, &loaded, args.scheme.name());
        let (_dashboard, feed) =
            args.dashboard
                .start_live(description, &mut pipeline, &stop, &args.config, out)?;
        let run = ForceRun {
            pipeline,
            recorder,
            log,
            feed,
            started,
        };
        listen.run(run, &source, Some(args.scheme), &args.out, out)
    } else {
        let mut pipeline = PositionPipeline::new(&loaded)?;
        let description = || dashboard::RunDescription::new("listen", &source, &loaded, "none");
        let (_dashboard, feed) =
            args.dashboard
                .start_live(description, &mut pipeline, &stop, &args.config, out)?;
        let run = PositionRun {
            pipeline,
            recorder,
            feed,
            started,
            model: loaded.model.clone(),
        };
        listen.run(run, &source, None, &args.out, out)
    }
}

/// The sources and the clock a `listen` run paces to.
struct Listen<'a> {
    running: sources::RunningSources,
    counters: &'a Counters,
    /// The control period (s).
    tick_s: f64,
    duration_s: f64,
    input_timeout_s: f64,
    stop_request: &'a StopRequest,
    started: Instant,
}

impl Listen<'_> {
    /// Runs `run` on the wall clock until the duration or a stop, then stops
    /// the sources and writes the outputs.
    fn run(
        self,
        mut run: impl LockstepRun,
        source: &str,
        scheme: Option<Scheme>,
        out_dir: &std::path::Path,
        out: &mut impl Write,
    ) -> anyhow::Result<()> {
        let mut timing = TickTiming::default();
        let mut latest = Latest::default();
        let (mut stale_ticks, mut paused_ticks) = (0u64, 0u64);
        let mut next_report_s = 5.0;
        let started = self.started;
        loop {
            let time_s = run.pipeline().time_s();
            if time_s >= self.duration_s {
                break;
            }
            let stopping = self.stop_request.at(time_s);
            if stopping.requested() {
                if self.stop_request.forced() || run.pipeline().parked() {
                    break;
                }
                run.pipeline().park(stopping);
            }
            // Pace to the wall clock.
            if let Some(wait) = Duration::from_secs_f64(time_s).checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
            timing.record(started.elapsed().as_secs_f64() - time_s);
            while let Ok(mut motion) = self.running.samples.try_recv() {
                motion.time_ns = nanos_from_seconds(time_s);
                run.aircraft(time_s, &motion)?;
                latest.update(Some(motion), time_s);
            }
            let input = aircraft_input(&latest, time_s, Some(self.input_timeout_s));
            match input {
                AircraftInput::Lost => stale_ticks += 1,
                AircraftInput::Paused => paused_ticks += 1,
                AircraftInput::Running(_) => {}
            }
            let status = self.counters.status(0, 0);
            run.tick(TickInput {
                aircraft: &input,
                counts: [status.accepted, status.dropped_total()],
                input_status: Some(&status),
                stop: stopping,
            })?;
            if time_s >= next_report_s {
                let (accepted, dropped) = self.counters.snapshot();
                eprintln!("t = {time_s:.0} s: input {accepted} accepted, dropped {dropped:?}");
                next_report_s += 5.0;
            }
        }
        self.running.stop();
        let (accepted, dropped) = self.counters.snapshot();
        let tick_s = self.tick_s;
        let input = InputCounts {
            accepted,
            dropped,
            stale_s: stale_ticks as f64 * tick_s,
            paused_s: paused_ticks as f64 * tick_s,
        };
        let run_info = RunInfo {
            source,
            scheme,
            simulated_s: run.pipeline().time_s(),
            wall_clock_s: started.elapsed().as_secs_f64(),
            fdm_rate_hz: 0.0,
            tick_timing: Some(timing.summary()),
        };
        run.finish(&run_info, Some(input), out_dir, out)
    }
}
