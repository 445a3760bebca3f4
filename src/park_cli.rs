//! `motioncue park`: the operator's stop, from another terminal or a stop-button
//! script. It asks a running `serve` (or the stages of an instance started one
//! by one) to park and exit, as Ctrl-C in its terminal would, waits for it, and
//! says where the legs were when it stopped.
//!
//! The request is a signal to the server's process, found through its node in
//! this user's private iceoryx2 directory: SIGTERM parks along the normal fade,
//! SIGUSR1 (`--emergency`) parks as fast as the envelope allows. Only processes
//! of the same user can be signalled.

use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use ipc::LegFeedback;
use ipc::transport::{Iceoryx, InstanceProcess, Subscribe, Transport, instance_processes};
use pipeline::peers::StageName;
use pipeline::serve::PARKED_AT_NEUTRAL;

use crate::args::ConfigArg;

#[derive(Debug, Args)]
pub struct ParkArgs {
    /// The server instance to park (serve's --instance).
    #[arg(long, default_value = "motioncue")]
    instance: String,
    /// Park as fast as the envelope's velocity and acceleration limits allow,
    /// instead of along the normal two-second fade.
    #[arg(long)]
    emergency: bool,
    /// Seconds to wait for the server to park and exit.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    timeout: f64,
    /// The config the server runs (for the legs' lengths at neutral).
    #[command(flatten)]
    config: ConfigArg,
}

pub fn run(args: ParkArgs, out: &mut impl Write) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.timeout.is_finite() && args.timeout > 0.0,
        "--timeout {} is out of range: expected a positive number of seconds",
        args.timeout
    );
    let loaded = args.config.load()?;
    let processes = instance_processes(&args.instance)?;
    let targets = park_targets(&processes);
    anyhow::ensure!(
        !targets.is_empty(),
        "no motioncue server or stage is running as instance `{}`: nothing to park",
        args.instance
    );
    // Feedback until the end tells where the legs stopped.
    let node = Iceoryx::for_stage(&args.instance, "park")?;
    let mut feedback = node.subscriber::<LegFeedback>()?;
    let (signal, what) = if args.emergency {
        (libc::SIGUSR1, "an emergency park")
    } else {
        (libc::SIGTERM, "a park")
    };
    for target in &targets {
        let pid = libc::pid_t::try_from(target.pid).context("process id out of range")?;
        // SAFETY: kill(2) with a pid and a valid signal touches no memory.
        if unsafe { libc::kill(pid, signal) } != 0 {
            let error = std::io::Error::last_os_error();
            anyhow::bail!(
                "cannot signal the {} of instance `{}` (pid {}): {error}",
                target.role,
                args.instance,
                target.pid
            );
        }
    }
    let names: Vec<String> = targets
        .iter()
        .map(|target| format!("{} pid {}", target.role, target.pid))
        .collect();
    writeln!(
        out,
        "asked instance `{}` for {what} ({}); waiting up to {} s",
        args.instance,
        names.join(", "),
        args.timeout
    )?;
    out.flush()?;
    let started = Instant::now();
    let mut last = None;
    loop {
        while let Some(sample) = feedback.receive()? {
            last = Some(sample);
        }
        let running = instance_processes(&args.instance)?;
        if !targets.iter().any(|target| running.contains(target)) {
            break;
        }
        anyhow::ensure!(
            started.elapsed().as_secs_f64() < args.timeout,
            "instance `{}` is still running {} s after the request",
            args.instance,
            args.timeout
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    let Some(last) = last else {
        writeln!(
            out,
            "instance `{}` stopped after {elapsed_s:.1} s; it sent no leg feedback to check",
            args.instance
        )?;
        return Ok(());
    };
    let pose = platform::ForwardKinematics::new()
        .solve(&loaded.model, &platform::LegVector::from(last.leg_length_m))
        .context("forward kinematics of the last leg feedback")?;
    let offset = pipeline::serve::offset_from_neutral(pose.as_slice());
    anyhow::ensure!(
        offset < PARKED_AT_NEUTRAL,
        "instance `{}` stopped after {elapsed_s:.1} s with the platform {:.1} (mm, mrad) off \
         neutral: not parked (the server's output says why)",
        args.instance,
        offset * 1e3
    );
    writeln!(
        out,
        "parked: instance `{}` stopped after {elapsed_s:.1} s, the platform within {:.2} \
         (mm, mrad) of neutral",
        args.instance,
        offset * 1e3
    )?;
    Ok(())
}

/// The `serve` that owns the instance, or else every stage running by itself.
fn park_targets(processes: &[InstanceProcess]) -> Vec<InstanceProcess> {
    let serve: Vec<InstanceProcess> = processes
        .iter()
        .filter(|process| process.role == "serve")
        .cloned()
        .collect();
    if !serve.is_empty() {
        return serve;
    }
    processes
        .iter()
        .filter(|process| process.role.parse::<StageName>().is_ok())
        .cloned()
        .collect()
}
