//! What `export` and `plot` make of a run log, and the report `replay` writes.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use anyhow::Context;
use ipc::recording::Frame;
use ipc::seconds_from_nanos;
use pipeline::run_log::LoadedLog;
use serde::Serialize;

use crate::run_plots::{RunSignals, draw_run_plots};

/// How the replay's actuator commands compare with the log's.
#[derive(Debug, Serialize)]
pub struct ReplayReport {
    pub log: String,
    pub ticks: u64,
    pub logged_commands: u64,
    pub identical_commands: u64,
    /// Tick time of the first command that differs (s).
    pub first_difference_s: Option<f64>,
}

impl ReplayReport {
    /// Writes replay.json into `dir`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        std::fs::write(
            dir.join("replay.json"),
            serde_json::to_string_pretty(self)? + "\n",
        )
        .context("replay.json")
    }

    /// Prints how many commands matched.
    pub fn print(&self, out: &mut impl Write) -> anyhow::Result<()> {
        writeln!(
            out,
            "actuator commands: {} of {} logged identical bit for bit{}",
            self.identical_commands,
            self.logged_commands,
            self.first_difference_s
                .map(|t| format!("; first difference at t = {t:.3} s"))
                .unwrap_or_default()
        )?;
        Ok(())
    }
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

/// One CSV per message type in `dir`. `t` is the message's own time; `tick_t` the
/// control tick at which the pipeline used it.
pub fn export(log: &LoadedLog, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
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
        std::fs::write(dir.join(name), text).with_context(|| name.to_string())?;
    }
    Ok(())
}

/// At most this many points per line; longer series are thinned evenly.
const MAX_POINTS: usize = 4000;

fn thinned(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let step = points.len().div_ceil(MAX_POINTS).max(1);
    points.into_iter().step_by(step).collect()
}

/// The run's plots ([`crate::run_plots`]) from a log, against `loaded`'s
/// stroke and force limit: the same files `fly`, `listen` and `replay` draw.
/// The platform's specific force is the commanded one (from the references,
/// at `loaded`'s head position): a log holds the measured legs, not the
/// plant's true motion. Returns the file names.
pub fn plot(
    log: &LoadedLog,
    loaded: &pipeline::LoadedConfig,
    dir: &Path,
) -> anyhow::Result<Vec<&'static str>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut signals = RunSignals {
        aircraft_force: Default::default(),
        aircraft_rate: Default::default(),
        platform_force: Default::default(),
        platform_force_name: "platform (commanded, at the head)",
        reference_pose: Default::default(),
        shaped_pose: Default::default(),
        shaped_name: "shaped",
        achieved_pose: Default::default(),
        achieved_name: "measured",
        tracking_error: Default::default(),
        tilt: None,
        leg_length: Default::default(),
        leg_force: Default::default(),
    };
    let head_m = loaded.washout.head_position_m;
    let push = |traces: &mut [Vec<(f64, f64)>], time_ns: u64, values: &[f64]| {
        let t = seconds_from_nanos(time_ns);
        for (trace, value) in traces.iter_mut().zip(values) {
            trace.push((t, *value));
        }
    };
    for (_, frame) in &log.frames {
        match frame {
            Frame::AircraftMotion(m) => {
                push(
                    &mut signals.aircraft_force,
                    m.time_ns,
                    &m.specific_force_body_mps2,
                );
                push(
                    &mut signals.aircraft_rate,
                    m.time_ns,
                    &m.angular_velocity_body_rad_s,
                );
            }
            Frame::PlatformReference(m) => {
                let trajectory = platform::TaskTrajectory {
                    pose: platform::Pose::from(m.pose),
                    twist: platform::Twist::from(m.twist),
                    twist_rate: platform::Twist::from(m.twist_rate),
                };
                let head = cueing::head_motion(&trajectory, &head_m);
                push(
                    &mut signals.platform_force,
                    m.time_ns,
                    &head.specific_force_mps2,
                );
            }
            Frame::Telemetry(m) => {
                push(&mut signals.reference_pose, m.time_ns, &m.reference_pose);
                push(&mut signals.shaped_pose, m.time_ns, &m.shaped_pose);
                push(&mut signals.achieved_pose, m.time_ns, &m.measured_pose);
                let error: [f64; 6] =
                    std::array::from_fn(|axis| m.reference_pose[axis] - m.measured_pose[axis]);
                push(&mut signals.tracking_error, m.time_ns, &error);
            }
            Frame::LegFeedback(m) => push(&mut signals.leg_length, m.time_ns, &m.leg_length_m),
            Frame::ActuatorCommand(m) => push(&mut signals.leg_force, m.time_ns, &m.leg_force_n),
        }
    }
    for trace in signals
        .aircraft_force
        .iter_mut()
        .chain(&mut signals.aircraft_rate)
        .chain(&mut signals.platform_force)
        .chain(&mut signals.reference_pose)
        .chain(&mut signals.shaped_pose)
        .chain(&mut signals.achieved_pose)
        .chain(&mut signals.tracking_error)
        .chain(&mut signals.leg_length)
        .chain(&mut signals.leg_force)
    {
        *trace = thinned(std::mem::take(trace));
    }
    let model = &loaded.model;
    draw_run_plots(dir, &signals, model.stroke_m(), model.force_limit_n())
}
