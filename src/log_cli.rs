//! `motioncue replay`, `export` and `plot`: what can be done with a run log.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use ipc::recording::Frame;
use ipc::{ActuatorCommand, AircraftMotion, nanos_from_seconds, seconds_from_nanos};
use pipeline::LoadedConfig;
use pipeline::config::load_text;
use pipeline::input::{Latest, aircraft_input};
use pipeline::lockstep::Pipeline;
use pipeline::run_log::{LoadedLog, RunHeader, RunLog};
use report::flight::{Recorder, RunInfo, print_summary};
use report::log::ReplayReport;

use crate::args::LogArg;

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
}

fn config_of(header: &RunHeader, path: &Path) -> anyhow::Result<LoadedConfig> {
    load_text(&header.config, &format!("recorded in {}", path.display()))
}

fn same_bits(a: &ActuatorCommand, b: &ActuatorCommand) -> bool {
    a.time_ns == b.time_ns
        && a.saturated_mask == b.saturated_mask
        && a.status == b.status
        && a.leg_force_n
            .iter()
            .zip(&b.leg_force_n)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Re-runs cueing, controller and plant on the log's aircraft motion, each
/// sample taken up on the tick it was in the original run.
pub fn replay(args: ReplayArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let log = LoadedLog::read(&args.input)?;
    let loaded = config_of(&log.header, &args.input)?;
    let scheme = log.header.scheme()?;
    let aircraft: Vec<(u64, AircraftMotion)> = log
        .frames
        .iter()
        .filter_map(|(at_ns, frame)| match frame {
            Frame::AircraftMotion(motion) => Some((*at_ns, *motion)),
            _ => None,
        })
        .collect();
    let logged: Vec<ActuatorCommand> = log
        .frames
        .iter()
        .filter_map(|(_, frame)| match frame {
            Frame::ActuatorCommand(command) => Some(*command),
            _ => None,
        })
        .collect();
    let Some(&(last_ns, _)) = aircraft.last() else {
        anyhow::bail!(
            "log {} has no aircraft motion to replay",
            args.input.display()
        );
    };
    let dt_s = loaded.control_period_s();
    let ticks = if logged.is_empty() {
        (seconds_from_nanos(last_ns) / dt_s).floor() as u64 + 1
    } else {
        logged.len() as u64
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let source = format!("replay of {} ({})", args.input.display(), log.header.source);
    let mut relog = RunLog::create(
        args.log_out.log.as_deref(),
        &RunHeader {
            command: "replay".into(),
            source: source.clone(),
            ..log.header.clone()
        },
    )?;
    let mut pipeline = Pipeline::new(&loaded, scheme)?;
    let mut recorder = Recorder::new();
    let started = Instant::now();
    let mut next = aircraft.iter().peekable();
    let mut latest = Latest::default();
    let mut identical = 0u64;
    let mut first_difference_s = None;
    for tick_index in 0..ticks {
        let time_s = pipeline.time_s();
        let time_ns = nanos_from_seconds(time_s);
        while let Some((_, motion)) = next.next_if(|(at_ns, _)| *at_ns <= time_ns) {
            recorder.aircraft(motion);
            if let Some(relog) = relog.as_mut() {
                relog.aircraft(time_s, motion)?;
            }
            latest.update(Some(*motion), time_s);
        }
        // The same rule as the run that made the log.
        let input = aircraft_input(&latest, time_s, log.header.input_timeout_s);
        let tick = pipeline.tick(&input)?;
        match logged.get(tick_index as usize) {
            Some(expected) if same_bits(expected, &tick.command) => identical += 1,
            Some(_) => {
                first_difference_s.get_or_insert(time_s);
            }
            None => {}
        }
        if let Some(relog) = relog.as_mut() {
            relog.tick(time_s, &tick, [0, 0])?;
        }
        if let Some((_, record)) = tick.stepped {
            recorder.platform(record);
        }
    }
    let run = RunInfo {
        source: &source,
        scheme,
        simulated_s: pipeline.time_s(),
        wall_clock_s: started.elapsed().as_secs_f64(),
        fdm_rate_hz: 0.0,
    };
    let summary = recorder.finish(&args.out, &pipeline, &run, &loaded, None)?;
    let report = ReplayReport {
        log: args.input.display().to_string(),
        ticks,
        logged_commands: logged.len() as u64,
        identical_commands: identical,
        first_difference_s,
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
    let log = LoadedLog::read(&args.log)?;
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

/// PNG plots of any log: aircraft motion, poses, leg lengths and forces.
pub fn plot(args: PlotArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let log = LoadedLog::read(&args.log)?;
    let loaded = config_of(&log.header, &args.log)?;
    let written = report::log::plot(&log, &loaded.model, &args.out)?;
    writeln!(
        out,
        "plotted {} to {}: {}",
        args.log.display(),
        args.out.display(),
        written.join(", ")
    )?;
    Ok(())
}
