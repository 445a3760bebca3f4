//! `motioncue serve` and `motioncue stage NAME`: the pipeline as separate
//! processes joined by iceoryx2.
//!
//! ```text
//! input --AircraftMotion--> cueing --PlatformReference--> controller --ActuatorCommand--> plant
//!                                                              ^-------- LegFeedback ------'
//! ```
//!
//! `serve` starts each stage as a child process and passes Ctrl-C and SIGTERM
//! on; `stage` runs one of [`pipeline::serve`]'s loops on the wall clock, with a
//! [`pipeline::peers::watch_iceoryx`] watcher for its peers. The input stage is
//! not periodic: it blocks on its UDP sockets, or paces a JSBSim script.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Child, Command};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use controller::Scheme;
use ipc::nanos_from_seconds;
use ipc::transport::{Iceoryx, Publish, Subscribe, Transport};
use ipc::{AircraftMotion, LegFeedback};
use jsbsim_bridge::{Fdm, PilotMotion, data_root};
use motion_base::Driver;
use motion_base::leg_frame::{FrameLink, LegFrameConfig, LegFrameDriver};
use motion_base::moog::MoogUdpDriver;
use pipeline::LoadedConfig;
use pipeline::clock::{Clock, StopRequest, Ticker, WallClock};
use pipeline::peers::{StageName, watch_iceoryx};
use pipeline::run_log::RunHeader;
use pipeline::serve::{
    ControllerLoop, CueingLoop, DriverLoop, LoopContext, NeutralFade, PARK_CONFIRM_TIMEOUT_S,
    Periodic, PlantLoop, drive_command, say,
};
use pipeline::simulated_base::{ServoBase, SimulatedBase};
use sources::{Counters, describe, start_sources};

use crate::args::{ConfigArg, CueingArg, DashboardArg, LogArg, stop_signals};
use crate::sources::SourceArgs;

/// Options every stage shares; `serve` passes its own to each stage.
#[derive(Debug, Args)]
pub struct StageOptions {
    /// Name of this motioncue server, so two can share a machine.
    #[arg(long, default_value = "motioncue")]
    instance: String,
    #[command(flatten)]
    config: ConfigArg,
    #[command(flatten)]
    cueing: CueingArg,
    /// Control scheme: CTC, CTCRTS, FDORTS, FDORTS-DP, CTC-QP or FDORTS-M.
    #[arg(long, default_value = "FDORTS-DP")]
    scheme: Scheme,
    #[command(flatten)]
    sources: SourceArgs,
    /// JSBSim script flown in real time when no UDP source is given.
    #[arg(long, value_name = "PATH", default_value = "scripts/c1723.xml")]
    script: PathBuf,
    /// Seconds without valid input before the platform fades to neutral.
    #[arg(long, default_value_t = 0.5)]
    input_timeout: f64,
    /// Seconds to run; until Ctrl-C or SIGTERM when absent.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Drive a Moog 6DOF2000E-style base at ADDR (PORT or HOST:PORT) instead of
    /// the simulated plant: `serve` then runs input, cueing and driver stages.
    #[arg(long, value_name = "ADDR", value_parser = crate::sources::parse_address)]
    moog: Option<std::net::SocketAddr>,
    /// Drive a DIY rig: leg-length frames over UDP to ADDR (PORT or HOST:PORT),
    /// framed and scaled as `--leg-frame-config` says.
    #[arg(long, value_name = "ADDR", value_parser = crate::sources::parse_address, requires = "leg_frame_config", conflicts_with = "moog")]
    leg_frame: Option<std::net::SocketAddr>,
    /// Drive a DIY rig: leg-length frames to the serial port PATH (8N1 at
    /// `--baud`), framed and scaled as `--leg-frame-config` says.
    #[arg(long, value_name = "PATH", requires = "leg_frame_config", conflicts_with_all = ["moog", "leg_frame"])]
    leg_frame_serial: Option<String>,
    /// Baud rate for `--leg-frame-serial`.
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// TOML for `--leg-frame` and `--leg-frame-serial`: `stroke_m`, `full_scale`,
    /// optional `bits`, `invert` and `order`, and a `[frame]` table
    /// (docs/motion-base.md).
    #[arg(long, value_name = "FILE")]
    leg_frame_config: Option<PathBuf>,
    /// Record the controller stage's view of the run (aircraft motion,
    /// references, feedback, commands, telemetry) to FILE.
    #[command(flatten)]
    log: LogArg,
    /// Let a second Ctrl-C or SIGTERM exit at once instead of finishing the park.
    #[arg(long)]
    force: bool,
}

impl StageOptions {
    /// A DIY rig driven by leg frames, over UDP or a serial port.
    fn diy_rig(&self) -> bool {
        self.leg_frame.is_some() || self.leg_frame_serial.is_some()
    }

    /// A real base (Moog or DIY) rather than the simulated plant.
    fn drives_a_base(&self) -> bool {
        self.moog.is_some() || self.diy_rig()
    }

    fn validate(&self) -> anyhow::Result<()> {
        self.sources.settings().validate()?;
        crate::args::check_input_timeout(self.input_timeout)?;
        crate::args::check_duration(self.duration)
    }
}

/// Refuses to run `name` on `instance` when another process already does (the
/// node `node` of this process is one of those listed).
fn refuse_if_running(node: &Iceoryx, instance: &str, name: &str) -> anyhow::Result<()> {
    let running = node
        .peers()?
        .alive
        .iter()
        .filter(|peer| *peer == name)
        .count();
    anyhow::ensure!(
        running <= 1,
        "instance `{instance}` already has a running {name}: stop it, or give this one \
         another --instance"
    );
    Ok(())
}

/// Makes the kernel send this stage SIGTERM when the process that started it
/// dies, so an orphaned stage parks and exits instead of driving on.
fn die_with_parent() -> anyhow::Result<()> {
    // SAFETY: prctl(PR_SET_PDEATHSIG) takes a signal number and touches no memory.
    let result = unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) };
    anyhow::ensure!(
        result == 0,
        "cannot ask to be stopped with the parent: {}",
        std::io::Error::last_os_error()
    );
    // The parent may have died before the request: then stop now.
    // SAFETY: getppid has no preconditions.
    anyhow::ensure!(
        unsafe { libc::getppid() } != 1,
        "the process that started this stage is gone"
    );
    Ok(())
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    options: StageOptions,
    /// Served by `serve` itself, from the stages' telemetry.
    #[command(flatten)]
    dashboard: DashboardArg,
}

/// `serve`'s own options less `--dashboard [ADDR]`, which is not a stage's.
fn stage_options(arguments: impl Iterator<Item = String>) -> Vec<String> {
    let mut options = Vec::new();
    let mut arguments = arguments.peekable();
    while let Some(argument) = arguments.next() {
        if argument == "--dashboard" {
            let value = arguments
                .peek()
                .map(|next| crate::sources::parse_address(next));
            if matches!(value, Some(Ok(_))) {
                arguments.next();
            }
        } else if !argument.starts_with("--dashboard=") {
            options.push(argument);
        }
    }
    options
}

#[derive(Debug, Args)]
pub struct StageArgs {
    /// The stage to run.
    #[arg(value_parser = stage_names())]
    name: StageName,
    #[command(flatten)]
    options: StageOptions,
}

/// The stage names, listed in `--help` and in errors.
fn stage_names() -> impl clap::builder::TypedValueParser<Value = StageName> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(StageName::ALL.map(StageName::name))
        .try_map(|name| name.parse::<StageName>())
}

/// How often `serve` looks at its stages (and feeds the dashboard).
const SUPERVISOR_PERIOD: Duration = Duration::from_millis(20);

/// Starts every stage as a child process and waits for them. Ctrl-C or SIGTERM
/// is passed on to the stages, which park before they exit.
pub fn serve(args: ServeArgs, out: &mut impl Write) -> anyhow::Result<()> {
    // Checked once here, so a bad option or config starts nothing.
    args.options.validate()?;
    let loaded = args.options.config.load_with(&args.options.cueing)?;
    // The `serve` node marks the instance as taken while this server runs.
    let owner = Iceoryx::for_stage(&args.options.instance, "serve")?;
    refuse_if_running(&owner, &args.options.instance, "serve")?;
    let signals = stop_signals()?;
    let executable = std::env::current_exe().context("cannot find the motioncue executable")?;
    // The stages take exactly the options serve was given.
    let options = stage_options(
        std::env::args()
            .skip_while(|argument| argument != "serve")
            .skip(1),
    );
    let mut children: Vec<(StageName, Child)> = Vec::new();
    let driven = &args.options;
    // A position-driven rig without a base runs the simulated position-driven
    // base in the driver stage; only force-driven rigs run controller and plant.
    let stages: &[StageName] = if driven.drives_a_base() || !loaded.model.is_force_driven() {
        &StageName::DRIVEN
    } else {
        &StageName::SIMULATED
    };
    for &stage in stages {
        let child = Command::new(&executable)
            .arg("stage")
            .arg(stage.name())
            .args(&options)
            .spawn()
            .with_context(|| format!("cannot start the {} stage", stage.name()))?;
        writeln!(out, "started {} stage, pid {}", stage.name(), child.id())?;
        children.push((stage, child));
    }
    out.flush()?;
    // What a DIY rig was last sent, to bring it back from if its driver dies.
    let mut rig_feedback = if driven.diy_rig() {
        Some(owner.subscriber::<LegFeedback>()?)
    } else {
        None
    };
    let hold = pipeline::clock::OperatorHold::default();
    let controls = dashboard::Controls {
        signals: signals.clone(),
        hold: hold.clone(),
    };
    let source = format!("serve instance {}", args.options.instance);
    let scheme = args.options.scheme.name();
    let description = || dashboard::RunDescription::new("serve", &source, &loaded, scheme);
    // The page's gains go to the cueing stage as a message: it checks them
    // and changes to them as a one-process run does.
    let mut start_gains = None;
    let (tuning, mut gains_from_page) = match &args.dashboard.dashboard {
        Some(_) => {
            // The cueing stage's own configs, as it loads them.
            let base = cueing::RetuneBase {
                washout: loaded.washout,
                cueing: loaded.cueing,
            };
            start_gains = Some(base.gains());
            let (mailbox, receiver) = pipeline::retune::gains_mailbox();
            let tuning = dashboard::Tuning {
                base,
                config_path: args.options.config.config.clone(),
                mailbox,
            };
            let publisher = pipeline::retune::GainsPublisher::new(&owner, base.algorithm())?;
            (Some(tuning), Some((receiver, publisher, 0u64)))
        }
        None => (None, None),
    };
    let (_dashboard, mut feed) =
        match args
            .dashboard
            .start(description, Some(controls), tuning, out)?
        {
            Some((server, writer)) => {
                let period_s = SUPERVISOR_PERIOD.as_secs_f64();
                let mut feed = dashboard::ServeFeed::new(
                    &owner,
                    writer,
                    &loaded,
                    period_s,
                    driven.input_timeout,
                )?;
                // The page's park and engage reach the cueing stage as the
                // operator's hold, sent every period so a restarted stage
                // learns it within one.
                let holds = owner.publisher::<ipc::OperatorHoldState>()?;
                if let Some(gains) = start_gains {
                    feed.set_gains(gains);
                }
                (Some(server), Some((feed, holds, 0u64)))
            }
            None => (None, None),
        };
    let mut last_feedback = None;
    let mut forwarded = 0;
    let mut emergency_forwarded = false;
    let mut failures = Vec::new();
    let signal_children = |children: &[(StageName, Child)], signal: libc::c_int| {
        for (_, child) in children {
            // SAFETY: kill(2) with a child's pid and a valid signal has no
            // memory effects; a child that already exited just makes it fail.
            unsafe {
                libc::kill(child.id() as libc::pid_t, signal);
            }
        }
    };
    while !children.is_empty() {
        // Each signal is passed on once; the stages decide what a second one means.
        // A failed stage stops the server as one signal would: the others park.
        let received = signals
            .count
            .load(Ordering::SeqCst)
            .max(u32::from(!failures.is_empty()));
        while forwarded < received {
            signal_children(&children, libc::SIGTERM);
            forwarded += 1;
        }
        if signals.emergency.load(Ordering::SeqCst) && !emergency_forwarded {
            writeln!(out, "emergency park: passed on to the stages")?;
            signal_children(&children, libc::SIGUSR1);
            emergency_forwarded = true;
        }
        if let Some(feedback) = rig_feedback
            .as_mut()
            .map(|rig| rig.latest())
            .transpose()?
            .flatten()
        {
            last_feedback = Some(feedback);
        }
        let mut index = 0;
        while index < children.len() {
            if let Some(status) = children[index].1.try_wait()? {
                let (stage, _) = children.remove(index);
                writeln!(out, "{} stage exited: {status}", stage.name())?;
                if !status.success() {
                    if failures.is_empty() && !children.is_empty() {
                        writeln!(out, "{} stage failed: stopping the server", stage.name())?;
                    }
                    failures.push(stage.name());
                    // Nothing else talks to the base: bring it back from here.
                    if stage == StageName::Driver && driven.drives_a_base() {
                        signal_children(&children, libc::SIGTERM);
                        forwarded = forwarded.max(1);
                        let brought_back = match driven.moog {
                            Some(base) => park_the_moog_base(&loaded, base, out),
                            None => {
                                let newest = rig_feedback.as_mut().map(|rig| rig.latest());
                                if let Some(feedback) = newest.transpose()?.flatten() {
                                    last_feedback = Some(feedback);
                                }
                                let last = last_feedback.as_ref();
                                bring_the_diy_rig_to_neutral(&loaded, driven, last, out)
                            }
                        };
                        if let Err(error) = brought_back {
                            writeln!(out, "serve: {error:#}")?;
                        }
                    }
                }
            } else {
                index += 1;
            }
        }
        if let Some((receiver, publisher, sequence)) = gains_from_page.as_mut()
            && let Some(retune) = receiver.poll()
        {
            *sequence += 1;
            publisher.publish(&retune.gains(), *sequence)?;
            if let Some((running, _, _)) = feed.as_mut() {
                running.set_gains(retune.gains());
            }
        }
        if let Some((running, holds, sequence)) = feed.as_mut() {
            *sequence += 1;
            let state = ipc::OperatorHoldState {
                sequence: *sequence,
                held: u32::from(hold.held()),
                reserved: 0,
            };
            let sent = holds
                .publish(&state)
                .context("sending the operator's hold to the cueing stage");
            if let Err(error) = sent.and_then(|()| running.poll(signals.any(), hold.held())) {
                writeln!(out, "dashboard: {error:#}; no more frames or controls")?;
                feed = None;
            }
        }
        std::thread::sleep(SUPERVISOR_PERIOD);
    }
    anyhow::ensure!(
        failures.is_empty(),
        "stages failed: {}",
        failures.join(", ")
    );
    Ok(())
}

pub fn stage(args: StageArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let options = &args.options;
    options.validate()?;
    let loaded = options.config.load_with(&options.cueing)?;
    die_with_parent()?;
    let stop = StopRequest::new(stop_signals()?, options.duration, options.force);
    let transport = Iceoryx::for_stage(&options.instance, args.name.name())
        .with_context(|| format!("{} stage", args.name.name()))?;
    refuse_if_running(&transport, &options.instance, args.name.name())?;
    // Listing the peers once removes what a killed earlier run left behind.
    let stale = transport.peers()?;
    if !stale.dead.is_empty() {
        writeln!(
            out,
            "removed stale resources of dead stages: {}",
            stale.dead.join(", ")
        )?;
    }
    let context = LoopContext {
        transport: &transport,
        config: &loaded,
        peers: watch_iceoryx(&options.instance, args.name)?,
        input_timeout_s: options.input_timeout,
    };
    let clock = WallClock::start();
    let mut task: Box<dyn Periodic> = match args.name {
        StageName::Input => return run_input(&context, options, &clock, &stop, out),
        StageName::Cueing => Box::new(CueingLoop::new(&context)?),
        StageName::Controller => {
            let log = options.log.create(&RunHeader {
                command: "serve".into(),
                source: format!("serve instance {}", options.instance),
                scheme: options.scheme.name().into(),
                input_timeout_s: Some(options.input_timeout),
                config: loaded.text.clone(),
                cueing: Some(loaded.cueing.algorithm),
            })?;
            say(
                out,
                StageName::Controller,
                clock.now_s(),
                "waiting for leg feedback",
            )?;
            Box::new(ControllerLoop::new(&context, options.scheme, log)?)
        }
        StageName::Plant => Box::new(PlantLoop::new(&context)?),
        StageName::Driver => {
            let (driver, period_s) = start_driver(&loaded, options, &clock, out)?;
            Box::new(DriverLoop::new(&context, driver, period_s)?)
        }
    };
    pipeline::serve::run(task.as_mut(), &clock, &stop, out)
}

/// After the driver stage died: a new bridge takes the Moog base over where it
/// was left and parks it, waiting up to `PARK_CONFIRM_TIMEOUT_S` for the base to
/// report idle.
fn park_the_moog_base(
    loaded: &LoadedConfig,
    base: std::net::SocketAddr,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    writeln!(out, "serve: driver stage lost: parking the base at {base}")?;
    out.flush()?;
    let mut driver = MoogUdpDriver::new(loaded.moog, base, None)?;
    driver.take_over_and_park();
    let hold = drive_command(&loaded.model, [0.0; 6]);
    let started = std::time::Instant::now();
    loop {
        let now_s = started.elapsed().as_secs_f64();
        driver.step(now_s, &hold)?;
        let bridge = driver.bridge();
        if bridge.phase() == motion_base::moog::BridgePhase::Idle && bridge.last_status().is_some()
        {
            let status = driver.base_status().unwrap_or_default();
            writeln!(out, "serve: base parked ({status})")?;
            return Ok(());
        }
        anyhow::ensure!(
            now_s < PARK_CONFIRM_TIMEOUT_S,
            "the base at {base} did not confirm the park within {PARK_CONFIRM_TIMEOUT_S} s"
        );
        std::thread::sleep(Duration::from_secs_f64(1.0 / loaded.moog.rate_hz));
    }
}

/// The motion base `--moog`, `--leg-frame` or `--leg-frame-serial` names, else
/// the simulated base; with the period to drive it at.
fn start_driver(
    loaded: &LoadedConfig,
    options: &StageOptions,
    clock: &WallClock,
    out: &mut impl Write,
) -> anyhow::Result<(Box<dyn Driver>, f64)> {
    let now_s = clock.now_s();
    match (options.moog, open_diy_rig(&loaded.model, options)?) {
        (Some(base), _) => {
            let config = loaded.moog;
            say(
                out,
                StageName::Driver,
                now_s,
                &format!("driving a Moog-style base at {base}"),
            )?;
            Ok((
                Box::new(MoogUdpDriver::new(config, base, None)?),
                1.0 / config.rate_hz,
            ))
        }
        (None, Some((driver, target))) => {
            let text = format!("driving a DIY rig with leg frames to {target}");
            say(out, StageName::Driver, now_s, &text)?;
            Ok((Box::new(driver), DIY_PERIOD_S))
        }
        (None, None) if loaded.model.is_force_driven() => {
            let text = "driving the simulated base (controller and plant)";
            say(out, StageName::Driver, now_s, text)?;
            Ok((Box::new(SimulatedBase::new(loaded, options.scheme)?), 0.01))
        }
        (None, None) => {
            let text =
                "driving the simulated position-driven base (actuators follow their commands)";
            say(out, StageName::Driver, now_s, text)?;
            Ok((Box::new(ServoBase::new(&loaded.model)?), 0.01))
        }
    }
}

/// A DIY rig's frames go out at 100 Hz.
const DIY_PERIOD_S: f64 = 0.01;

/// The DIY rig `--leg-frame` or `--leg-frame-serial` names, with where its
/// frames go; `None` for any other base. Its frames must carry what `model`'s
/// actuators take: leg lengths (`stroke_m`) or arm angles (`arm_angles_deg`).
fn open_diy_rig(
    model: &platform::PlatformModel,
    options: &StageOptions,
) -> anyhow::Result<Option<(LegFrameDriver, String)>> {
    let (link, target) = match (options.leg_frame, &options.leg_frame_serial) {
        (Some(rig), _) => (FrameLink::udp(rig)?, rig.to_string()),
        (None, Some(port)) => (
            FrameLink::serial(port, options.baud)?,
            format!("{port} at {} baud", options.baud),
        ),
        (None, None) => return Ok(None),
    };
    let path = options
        .leg_frame_config
        .as_ref()
        .context("a DIY rig needs --leg-frame-config FILE")?;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let config: LegFrameConfig = toml::from_str(&text)
        .with_context(|| format!("invalid leg-frame config {}", path.display()))?;
    let crank_arms = model.crank_arms().is_some();
    anyhow::ensure!(
        config.carries_arm_angles() == crank_arms,
        "leg-frame config {}: {} has {}, so its frames need `{}` (the {} at count 0 and at full_scale), not `{}`",
        path.display(),
        model.name(),
        if crank_arms {
            "crank arms"
        } else {
            "linear legs"
        },
        if crank_arms {
            "arm_angles_deg"
        } else {
            "stroke_m"
        },
        if crank_arms {
            "arm angles in deg"
        } else {
            "leg lengths in m"
        },
        if crank_arms {
            "stroke_m"
        } else {
            "arm_angles_deg"
        },
    );
    Ok(Some((LegFrameDriver::new(config, link)?, target)))
}

/// After the driver stage died: a DIY rig holds the last frame it was sent, so
/// `serve` opens the rig's link itself and fades it from there to neutral.
fn bring_the_diy_rig_to_neutral(
    loaded: &LoadedConfig,
    options: &StageOptions,
    last: Option<&LegFeedback>,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    writeln!(
        out,
        "serve: driver stage lost: bringing the DIY rig to neutral"
    )?;
    out.flush()?;
    let Some(last) = last else {
        writeln!(
            out,
            "serve: the driver stage sent the rig no frame: nothing to bring back"
        )?;
        return Ok(());
    };
    let mut fade = NeutralFade::from_feedback(loaded, last)?;
    let (mut driver, target) =
        open_diy_rig(&loaded.model, options)?.context("no DIY rig was given")?;
    driver.engage();
    let clock = WallClock::start();
    let mut ticker = Ticker::new(DIY_PERIOD_S, 0.0);
    let mut now_s = ticker.wait(&clock);
    while let Some(command) = fade.step(DIY_PERIOD_S) {
        driver.step(now_s, &command)?;
        now_s = ticker.wait(&clock);
    }
    // Parking sends one last frame, at neutral exactly.
    driver.park();
    driver.step(now_s, &drive_command(&loaded.model, [0.0; 6]))?;
    writeln!(
        out,
        "serve: DIY rig at {target} at neutral after {now_s:.2} s, from {:.1} (mm, mrad) off",
        fade.start_offset * 1e3
    )?;
    Ok(())
}

/// UDP sources, or a JSBSim script flown in real time.
fn run_input(
    context: &LoopContext<'_, Iceoryx>,
    options: &StageOptions,
    clock: &WallClock,
    stop: &StopRequest,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    let transport = context.transport;
    let stage = StageName::Input;
    let mut publisher = transport.publisher::<AircraftMotion>()?;
    let mut sequence = 0;
    let settings = options.sources.settings();
    if !settings.list().is_empty() {
        let counters = Arc::new(Counters::default());
        let running = start_sources(&settings, counters.clone(), out)?;
        let samples = &running.samples;
        let text = format!("input from {}", describe(&running.bound));
        say(out, stage, clock.now_s(), &text)?;
        let mut next_report_s = 5.0;
        let mut status_out = transport.publisher::<ipc::InputStatus>()?;
        let mut next_status_s = 0.0;
        let mut status_sequence = 0;
        // This stage has no period: it blocks until a sample arrives and passes it
        // on at once (docs/timing.md).
        while !stop.requested(clock.now_s()) {
            if let Ok(mut motion) = samples.recv_timeout(Duration::from_millis(50)) {
                motion.sequence = sequence;
                motion.time_ns = nanos_from_seconds(clock.now_s());
                publisher.publish(&motion)?;
                sequence += 1;
            }
            let now_s = clock.now_s();
            // The counts, ten times a second, for the controller's telemetry.
            if now_s >= next_status_s {
                status_out.publish(&counters.status(status_sequence, nanos_from_seconds(now_s)))?;
                status_sequence += 1;
                next_status_s = now_s + 0.1;
            }
            if now_s >= next_report_s {
                let (accepted, dropped) = counters.snapshot();
                let text = format!("input {accepted} accepted, dropped {dropped:?}");
                say(out, stage, now_s, &text)?;
                next_report_s += 5.0;
            }
        }
        running.stop();
        return Ok(());
    }
    let mut fdm = Fdm::new(&data_root())?;
    fdm.load_script(&options.script)?;
    fdm.disable_output()?;
    let fdm_dt = 1.0 / 120.0;
    fdm.set_dt(fdm_dt)?;
    fdm.run_ic()?;
    let pilot = PilotMotion::new(&fdm)?;
    let text = format!("input from JSBSim {}", options.script.display());
    say(out, stage, clock.now_s(), &text)?;
    let mut ticker = Ticker::new(fdm_dt, 0.0);
    while !stop.requested(clock.now_s()) {
        let now_s = ticker.wait(clock);
        if !fdm.step()? {
            say(out, stage, now_s, "the script ended")?;
            break;
        }
        let mut motion = pilot.read(&fdm);
        motion.sequence = sequence;
        motion.time_ns = nanos_from_seconds(now_s);
        motion.origin_ns = ipc::monotonic_ns();
        publisher.publish(&motion)?;
        sequence += 1;
    }
    Ok(())
}
