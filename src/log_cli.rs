//! `motioncue replay`, `export` and `plot`: what can be done with a run log.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use pipeline::lockstep::Lockstep;
use pipeline::replay::Replay;
use pipeline::run_log::RunHeader;
use report::flight::{Recorder, RunInfo, print_summary};
use report::log::ReplayReport;

use crate::args::{CueingArg, DashboardArg, LogArg};

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The run log to replay.
    #[arg(value_name = "LOG")]
    input: PathBuf,
    /// Output directory: the same files as `fly`, and replay.json.
    #[arg(long, value_name = "DIR", default_value = "out/replay")]
    out: PathBuf,
    /// Fail unless every actuator command equals the logged one bit for bit.
    #[arg(long)]
    verify: bool,
    #[command(flatten)]
    log_out: LogArg,
    #[command(flatten)]
    cueing: CueingArg,
    /// With `--dashboard` the replay is paced to the wall clock, to be watched.
    #[command(flatten)]
    dashboard: DashboardArg,
}

/// Re-runs cueing, controller and plant on the log's aircraft motion, each
/// sample taken up on the tick it was in the original run.
pub fn replay(args: ReplayArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let log = crate::args::read_log(&args.input)?;
    let mut loaded = log.header.config(&args.input)?;
    loaded.override_algorithm(args.cueing.cueing);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let source = format!("replay of {} ({})", args.input.display(), log.header.source);
    let mut relog = args.log_out.create(&RunHeader {
        command: "replay".into(),
        source: source.clone(),
        cueing: Some(loaded.cueing.algorithm),
        ..log.header.clone()
    })?;
    let mut replay = Replay::new(&log, &loaded, &args.input)?;
    // A replay drives no platform: the page has nothing to engage or park.
    let scheme = log.header.scheme()?;
    let description = || dashboard::RunDescription::new("replay", &source, &loaded, scheme.name());
    let (_dashboard, mut feed) =
        args.dashboard
            .start_lockstep(description, replay.pipeline(), None, None, out)?;
    let mut recorder = Recorder::create(&args.out, &loaded)?;
    let started = Instant::now();
    while let Some(tick) = replay.tick(|time_s, motion| {
        recorder.aircraft(motion);
        match relog.as_mut() {
            Some(relog) => relog.aircraft(time_s, motion),
            None => Ok(()),
        }
    })? {
        if let Some(relog) = relog.as_mut() {
            relog.tick(tick.time_s, &tick, [0, 0])?;
        }
        if let Some(feed) = feed.as_mut() {
            let ahead = std::time::Duration::from_secs_f64(tick.time_s);
            if let Some(wait) = ahead.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
            let context = dashboard::TickContext {
                input_status: None,
                stop: pipeline::clock::Stop::No,
                started,
            };
            feed.tick(&tick, context);
        }
        if let Some((_, record)) = tick.stepped {
            recorder.platform(record);
        }
    }
    let run = RunInfo {
        source: &source,
        scheme: Some(log.header.scheme()?),
        simulated_s: replay.pipeline().time_s(),
        wall_clock_s: started.elapsed().as_secs_f64(),
        fdm_rate_hz: 0.0,
        tick_timing: None,
    };
    let summary = recorder.finish(replay.pipeline(), &run, None)?;
    let report = ReplayReport {
        log: args.input.display().to_string(),
        ticks: replay.ticks(),
        logged_commands: replay.logged_commands(),
        identical_commands: replay.identical_commands(),
        first_difference_s: replay.first_difference_s(),
    };
    report.write(&args.out)?;
    print_summary(out, &summary, &args.out)?;
    report.print(out)?;
    if let Some(relog) = relog {
        writeln!(out, "logged {}", relog.finish()?.display())?;
    }
    if args.verify {
        anyhow::ensure!(
            report.logged_commands > 0,
            "--verify: log {} holds no actuator commands to compare",
            args.input.display()
        );
        anyhow::ensure!(
            report.identical_commands == report.logged_commands,
            "--verify: {} of {} actuator commands differ from the log (first at t = {:.3} s)",
            report.logged_commands - report.identical_commands,
            report.logged_commands,
            report.first_difference_s.unwrap_or(f64::NAN)
        );
    }
    Ok(())
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The run log to export.
    #[arg(value_name = "LOG")]
    log: PathBuf,
    /// Directory for one CSV per message type and the run's header (run.toml).
    #[arg(long, value_name = "DIR")]
    csv: PathBuf,
}

/// One CSV per message type, and the run's header.
pub fn export(args: ExportArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let log = crate::args::read_log(&args.log)?;
    report::log::export(&log, &args.csv)?;
    std::fs::write(
        args.csv.join("run.toml"),
        toml::to_string(&log.header).context("run.toml")?,
    )
    .context("run.toml")?;
    writeln!(
        out,
        "exported {} frames of {} to {}",
        log.frames.len(),
        args.log.display(),
        args.csv.display()
    )?;
    Ok(())
}

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The run log to plot.
    #[arg(value_name = "LOG")]
    log: PathBuf,
    /// Directory for the PNG files.
    #[arg(long, value_name = "DIR", default_value = "out/plot")]
    out: PathBuf,
}

/// PNG plots of any log: the set `fly`, `listen` and `replay` draw.
pub fn plot(args: PlotArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let log = crate::args::read_log(&args.log)?;
    let loaded = log.header.config(&args.log)?;
    let written = report::log::plot(&log, &loaded, &args.out)?;
    writeln!(
        out,
        "plotted {} to {}: {}",
        args.log.display(),
        args.out.display(),
        written.join(", ")
    )?;
    Ok(())
}
