//! `motioncue replay`, `export` and `plot`: what can be done with a run log.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use ipc::recording::Frame;
use ipc::{ActuatorCommand, AircraftMotion, seconds_from_nanos};
use serde::Serialize;

use crate::args::LogArg;
use crate::flight_output::{Recorder, RunInfo, print_summary};
use crate::plots::{self, Panel, Series};
use ipc::nanos_from_seconds;
use pipeline::LoadedConfig;
use pipeline::config::load_text;
use pipeline::input::{Latest, aircraft_input};
use pipeline::lockstep::Pipeline;
use pipeline::run_log::{LoadedLog, RunHeader, RunLog};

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

/// How the replay's actuator commands compare with the log's.
#[derive(Debug, Serialize)]
struct ReplayReport {
    log: String,
    ticks: u64,
    logged_commands: u64,
    identical_commands: u64,
    /// Tick time of the first command that differs (s).
    first_difference_s: Option<f64>,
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
    std::fs::write(
        args.out.join("replay.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )
    .context("replay.json")?;
    print_summary(out, &summary, &args.out)?;
    writeln!(
        out,
        "actuator commands: {} of {} logged identical bit for bit{}",
        report.identical_commands,
        report.logged_commands,
        report
            .first_difference_s
            .map(|t| format!("; first difference at t = {t:.3} s"))
            .unwrap_or_default()
    )?;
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

fn push_values(row: &mut String, values: &[f64]) {
    for value in values {
        let _ = write!(row, ",{value}");
    }
}

fn columns(prefix: &str, names: &[&str]) -> String {
    names
        .iter()
        .map(|name| format!(",{prefix}{name}"))
        .collect()
}

const POSE: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];
const TWIST: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];
const LEGS: [&str; 6] = ["1", "2", "3", "4", "5", "6"];

/// One CSV per message type. `t` is the message's own time; `tick_t` the
/// control tick at which the pipeline used it.
pub fn export(args: ExportArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let log = LoadedLog::read(&args.log)?;
    std::fs::create_dir_all(&args.csv)
        .with_context(|| format!("cannot create {}", args.csv.display()))?;
    let mut aircraft = String::from(
        "t,fx,fy,fz,p,q,r,pdot,qdot,rdot,roll,pitch,yaw,tick_t,sequence,source_state\n",
    );
    let mut references = format!(
        "t{}{}{},engaged,tick_t,sequence\n",
        columns("", &POSE),
        columns("", &TWIST),
        columns("d", &TWIST)
    );
    let mut commands = format!(
        "t{},saturated_mask,status,sequence\n",
        columns("force_n_", &LEGS)
    );
    let mut feedback = format!("t{},fault_mask,sequence\n", columns("leg_m_", &LEGS));
    let mut telemetry = format!(
        "t{}{}{}{}{}{},input_accepted,input_rejected,saturated_mask,status,sequence\n",
        columns("ref_", &POSE),
        columns("shaped_", &POSE),
        columns("measured_", &POSE),
        columns("leg_m_", &LEGS),
        columns("force_n_", &LEGS),
        columns("disturbance_n_", &LEGS)
    );
    for (at_ns, frame) in &log.frames {
        let tick_s = seconds_from_nanos(*at_ns);
        let (text, row) = match frame {
            Frame::AircraftMotion(m) => {
                let mut row = seconds_from_nanos(m.time_ns).to_string();
                push_values(&mut row, &m.specific_force_body_mps2);
                push_values(&mut row, &m.angular_velocity_body_rad_s);
                push_values(&mut row, &m.angular_acceleration_body_rad_s2);
                push_values(&mut row, &m.attitude_rad);
                let _ = write!(row, ",{tick_s},{},{}", m.sequence, m.source_state);
                (&mut aircraft, row)
            }
            Frame::PlatformReference(m) => {
                let mut row = seconds_from_nanos(m.time_ns).to_string();
                push_values(&mut row, &m.pose);
                push_values(&mut row, &m.twist);
                push_values(&mut row, &m.twist_rate);
                let _ = write!(row, ",{},{tick_s},{}", m.engaged, m.sequence);
                (&mut references, row)
            }
            Frame::ActuatorCommand(m) => {
                let mut row = seconds_from_nanos(m.time_ns).to_string();
                push_values(&mut row, &m.leg_force_n);
                let _ = write!(row, ",{},{},{}", m.saturated_mask, m.status, m.sequence);
                (&mut commands, row)
            }
            Frame::LegFeedback(m) => {
                let mut row = seconds_from_nanos(m.time_ns).to_string();
                push_values(&mut row, &m.leg_length_m);
                let _ = write!(row, ",{},{}", m.fault_mask, m.sequence);
                (&mut feedback, row)
            }
            Frame::Telemetry(m) => {
                let mut row = seconds_from_nanos(m.time_ns).to_string();
                for values in [
                    &m.reference_pose,
                    &m.shaped_pose,
                    &m.measured_pose,
                    &m.leg_length_m,
                    &m.leg_force_n,
                    &m.disturbance_estimate_n,
                ] {
                    push_values(&mut row, values);
                }
                let _ = write!(
                    row,
                    ",{},{},{},{},{}",
                    m.input_accepted, m.input_rejected, m.saturated_mask, m.status, m.sequence
                );
                (&mut telemetry, row)
            }
        };
        text.push_str(&row);
        text.push('\n');
    }
    for (name, text) in [
        ("aircraft_motion.csv", &aircraft),
        ("platform_reference.csv", &references),
        ("actuator_command.csv", &commands),
        ("leg_feedback.csv", &feedback),
        ("telemetry.csv", &telemetry),
    ] {
        std::fs::write(args.csv.join(name), text).with_context(|| name.to_string())?;
    }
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

/// At most this many points per line; longer series are thinned evenly.
const MAX_POINTS: usize = 4000;

fn thinned(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let step = points.len().div_ceil(MAX_POINTS).max(1);
    points.into_iter().step_by(step).collect()
}

/// Leg `leg`'s value in a frame, with its time (ns), if the frame carries one.
type LegValue = fn(&Frame, usize) -> Option<(u64, f64)>;

/// PNG plots of any log: aircraft motion, poses, leg lengths and forces.
pub fn plot(args: PlotArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let log = LoadedLog::read(&args.log)?;
    let loaded = config_of(&log.header, &args.log)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let series_of = |name: String, value: &dyn Fn(&Frame) -> Option<(u64, f64)>| Series {
        name,
        points: thinned(
            log.frames
                .iter()
                .filter_map(|(_, frame)| value(frame))
                .map(|(time_ns, y)| (seconds_from_nanos(time_ns), y))
                .collect(),
        ),
        dashed: false,
    };
    let mut written = Vec::new();
    let axes = ["x", "y", "z"];
    let mut aircraft_panels: Vec<Panel> = (0..3)
        .map(|axis| Panel {
            title: format!("specific force {}", axes[axis]),
            y_label: "m/s^2".into(),
            series: vec![series_of("aircraft".into(), &|frame| match frame {
                Frame::AircraftMotion(m) => Some((m.time_ns, m.specific_force_body_mps2[axis])),
                _ => None,
            })],
            limits: Vec::new(),
        })
        .collect();
    aircraft_panels.extend((0..3).map(|axis| Panel {
        title: format!("angular velocity {}", ["p", "q", "r"][axis]),
        y_label: "rad/s".into(),
        series: vec![series_of("aircraft".into(), &|frame| match frame {
            Frame::AircraftMotion(m) => Some((m.time_ns, m.angular_velocity_body_rad_s[axis])),
            _ => None,
        })],
        limits: Vec::new(),
    }));
    plots::draw(
        &args.out.join("aircraft.png"),
        "Aircraft motion",
        "t (s)",
        &aircraft_panels,
    )?;
    written.push("aircraft.png");

    let pose_panels: Vec<Panel> = (0..6)
        .map(|axis| Panel {
            title: POSE[axis].to_string(),
            y_label: if axis < 3 { "m" } else { "rad" }.into(),
            series: vec![
                series_of("reference".into(), &|frame| match frame {
                    Frame::Telemetry(m) => Some((m.time_ns, m.reference_pose[axis])),
                    _ => None,
                }),
                series_of("shaped".into(), &|frame| match frame {
                    Frame::Telemetry(m) => Some((m.time_ns, m.shaped_pose[axis])),
                    _ => None,
                }),
                series_of("measured".into(), &|frame| match frame {
                    Frame::Telemetry(m) => Some((m.time_ns, m.measured_pose[axis])),
                    _ => None,
                }),
            ],
            limits: Vec::new(),
        })
        .collect();
    plots::draw(
        &args.out.join("pose.png"),
        "Platform pose: reference, shaped and measured",
        "t (s)",
        &pose_panels,
    )?;
    written.push("pose.png");

    let per_leg = |value: LegValue| -> Vec<Series> {
        (0..6)
            .map(|leg| series_of(format!("leg {}", leg + 1), &|frame| value(frame, leg)))
            .collect()
    };
    plots::draw_legs(
        &args.out,
        per_leg(|frame, leg| match frame {
            Frame::LegFeedback(m) => Some((m.time_ns, m.leg_length_m[leg])),
            _ => None,
        }),
        loaded.model.stroke_m(),
    )?;
    written.push("legs.png");
    plots::draw_leg_forces(
        &args.out,
        per_leg(|frame, leg| match frame {
            Frame::ActuatorCommand(m) => Some((m.time_ns, m.leg_force_n[leg])),
            _ => None,
        }),
        loaded.model.force_limit_n(),
    )?;
    written.push("forces.png");
    writeln!(
        out,
        "plotted {} to {}: {}",
        args.log.display(),
        args.out.display(),
        written.join(", ")
    )?;
    Ok(())
}
