//! What `fly`, `listen` and `replay` write: aircraft_motion.csv, platform.csv,
//! summary.json and plots, and the summary they print.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use controller::Scheme;
use cueing::perception::{MotionSample, fidelity};
use pipeline::LoadedConfig;
use pipeline::lockstep::{CueRecord, Pipeline};
use platform::LegVector;
use serde::Serialize;

use crate::batch_channel::{BatchSender, batch_channel};
use crate::plots::{self, Panel, Series};

/// Input datagram counts, for runs fed over UDP.
#[derive(Debug, Clone, Serialize)]
pub struct InputCounts {
    pub accepted: u64,
    pub dropped: std::collections::BTreeMap<String, u64>,
    /// Seconds the platform faded to neutral for want of valid input.
    pub stale_s: f64,
    /// Seconds the source was paused (it said so, or its stream froze).
    pub paused_s: f64,
}

#[derive(Serialize)]
pub struct FlySummary {
    aircraft_source: String,
    scheme: String,
    duration_s: f64,
    wall_clock_s: f64,
    real_time_factor: f64,
    fdm_rate_hz: f64,
    control_rate_hz: f64,
    saturated_fraction: f64,
    max_abs_leg_force_n: f64,
    force_limit_n: f64,
    leg_length_range_m: [f64; 2],
    stroke_m: [f64; 2],
    rejected_inputs: u64,
    fidelity: cueing::perception::FidelityReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    input: Option<InputCounts>,
}

/// What a run was: where its motion came from and how long it took.
pub struct RunInfo<'a> {
    pub source: &'a str,
    pub scheme: Scheme,
    pub simulated_s: f64,
    pub wall_clock_s: f64,
    /// FDM rate (Hz); 0 when the motion came from outside.
    pub fdm_rate_hz: f64,
}

/// One CSV row's numbers, formatted off the control thread.
enum Row {
    Aircraft([f64; 7]),
    Platform([f64; PLATFORM_VALUES], u32),
}

/// Values in a platform.csv row before its saturation mask.
const PLATFORM_VALUES: usize = 1 + 5 * 6;

/// Accumulates a run's rows and records. Formatting numbers as text is a large
/// part of a fast run, so a thread of its own does it; the control loop only
/// sends the numbers, in batches (no allocation once running, a bounded channel).
pub struct Recorder {
    rows: Option<BatchSender<Row>>,
    writer: Option<std::thread::JoinHandle<(String, String)>>,
    steps: Vec<StepSample>,
}

/// What the summary and the plots take from one washout step.
struct StepSample {
    time_s: f64,
    aircraft: MotionSample,
    /// What the pilot feels on the platform.
    achieved: MotionSample,
    /// The washout's roll and pitch tilt (rad).
    tilt_rad: [f64; 2],
    /// The platform's true roll and pitch (rad).
    roll_pitch_rad: [f64; 2],
    leg_lengths_m: LegVector,
    force_command_n: LegVector,
    saturated: bool,
}

impl Default for Recorder {
    fn default() -> Self {
        Self::new()
    }
}

impl Recorder {
    /// Starts the thread that formats the rows.
    pub fn new() -> Self {
        let (rows, received) = batch_channel::<Row>(256, 32);
        let writer = std::thread::Builder::new()
            .name("csv".into())
            .spawn(move || {
                let mut aircraft_csv = String::from("t,fx,fy,fz,p,q,r\n");
                let mut platform_csv = String::from(PLATFORM_HEADER);
                platform_csv.push('\n');
                for row in received {
                    match row {
                        Row::Aircraft(values) => write_row(&mut aircraft_csv, &values, None),
                        Row::Platform(values, mask) => {
                            write_row(&mut platform_csv, &values, Some(mask))
                        }
                    }
                }
                (aircraft_csv, platform_csv)
            })
            .ok();
        Self {
            rows: Some(rows),
            writer,
            steps: Vec::new(),
        }
    }

    fn send(&mut self, row: Row) {
        if let Some(rows) = &mut self.rows
            && rows.send(row).is_err()
        {
            // The writer thread is gone; finish() reports it.
            self.rows = None;
        }
    }

    /// One aircraft-motion row, at the motion's own time.
    pub fn aircraft(&mut self, motion: &ipc::AircraftMotion) {
        let [fx, fy, fz] = motion.specific_force_body_mps2;
        let [p, q, r] = motion.angular_velocity_body_rad_s;
        self.send(Row::Aircraft([
            ipc::seconds_from_nanos(motion.time_ns),
            fx,
            fy,
            fz,
            p,
            q,
            r,
        ]));
    }

    /// One washout step's platform row.
    pub fn platform(&mut self, record: &CueRecord) {
        let mut values = [0.0; PLATFORM_VALUES];
        values[0] = record.time_s;
        for (index, vector) in [
            record.cue.reference.pose.as_slice(),
            record.control.desired.pose.as_slice(),
            record.truth.pose.as_slice(),
            record.truth.leg_lengths_m.as_slice(),
            record.control.force_command_n.as_slice(),
        ]
        .into_iter()
        .enumerate()
        {
            values[1 + 6 * index..7 + 6 * index].copy_from_slice(vector);
        }
        self.send(Row::Platform(values, record.control.saturated_mask));
        self.steps.push(StepSample {
            time_s: record.time_s,
            aircraft: MotionSample {
                specific_force_mps2: record.aircraft.specific_force_mps2,
                angular_velocity_rad_s: record.aircraft.angular_velocity_rad_s,
            },
            achieved: record.achieved,
            tilt_rad: record.cue.tilt_rad,
            roll_pitch_rad: [record.truth.pose[3], record.truth.pose[4]],
            leg_lengths_m: record.truth.leg_lengths_m,
            force_command_n: record.control.force_command_n,
            saturated: record.control.saturated_mask != 0,
        });
    }

    /// Writes every file into `dir` and returns the summary.
    pub fn finish(
        mut self,
        dir: &Path,
        pipeline: &Pipeline,
        run: &RunInfo<'_>,
        loaded: &LoadedConfig,
        input: Option<InputCounts>,
    ) -> anyhow::Result<FlySummary> {
        drop(self.rows.take());
        let (aircraft_csv, platform_csv) = self
            .writer
            .take()
            .and_then(|writer| writer.join().ok())
            .context("the CSV writer thread failed")?;
        std::fs::write(dir.join("aircraft_motion.csv"), &aircraft_csv)
            .context("aircraft_motion.csv")?;
        std::fs::write(dir.join("platform.csv"), &platform_csv).context("platform.csv")?;
        let mut summary = summarise(&self.steps, pipeline, run, loaded)?;
        summary.input = input;
        std::fs::write(
            dir.join("summary.json"),
            serde_json::to_string_pretty(&summary)? + "\n",
        )
        .context("summary.json")?;
        draw_plots(dir, &self.steps, pipeline)?;
        Ok(summary)
    }
}

/// Prints the end-of-run summary.
pub fn print_summary(out: &mut impl Write, summary: &FlySummary, dir: &Path) -> anyhow::Result<()> {
    writeln!(
        out,
        "flew {} for {:.1} s in {:.2} s: {:.0}x real time",
        summary.aircraft_source, summary.duration_s, summary.wall_clock_s, summary.real_time_factor
    )?;
    writeln!(
        out,
        "scheme {}, saturated {:.2}% of ticks, largest leg force {:.0} N of {:.0} N",
        summary.scheme,
        summary.saturated_fraction * 100.0,
        summary.max_abs_leg_force_n,
        summary.force_limit_n
    )?;
    writeln!(
        out,
        "legs {:.3} to {:.3} m of stroke {:.3} to {:.3} m; {} inputs rejected",
        summary.leg_length_range_m[0],
        summary.leg_length_range_m[1],
        summary.stroke_m[0],
        summary.stroke_m[1],
        summary.rejected_inputs
    )?;
    let f = &summary.fidelity;
    writeln!(
        out,
        "fidelity (perceived, platform vs aircraft): specific force correlation x {:.2} y {:.2} z {:.2}; rotation x {:.2} y {:.2} z {:.2}",
        f.specific_force.x.correlation,
        f.specific_force.y.correlation,
        f.specific_force.z.correlation,
        f.rotation.x.correlation,
        f.rotation.y.correlation,
        f.rotation.z.correlation
    )?;
    if let Some(input) = &summary.input {
        writeln!(
            out,
            "input: {} datagrams accepted, dropped {:?}, {:.1} s faded to neutral, {:.1} s paused",
            input.accepted, input.dropped, input.stale_s, input.paused_s
        )?;
    }
    writeln!(out, "wrote {}", dir.display())?;
    Ok(())
}

/// `values` joined by commas, then the mask if any, then a newline.
fn write_row(text: &mut String, values: &[f64], mask: Option<u32>) {
    use std::fmt::Write as _;
    for (index, value) in values.iter().enumerate() {
        if index > 0 {
            text.push(',');
        }
        let _ = write!(text, "{value}");
    }
    if let Some(mask) = mask {
        let _ = write!(text, ",{mask}");
    }
    text.push('\n');
}

const PLATFORM_HEADER: &str = "t,ref_x,ref_y,ref_z,ref_roll,ref_pitch,ref_yaw,shaped_x,shaped_y,shaped_z,shaped_roll,shaped_pitch,shaped_yaw,actual_x,actual_y,actual_z,actual_roll,actual_pitch,actual_yaw,leg_m_1,leg_m_2,leg_m_3,leg_m_4,leg_m_5,leg_m_6,force_n_1,force_n_2,force_n_3,force_n_4,force_n_5,force_n_6,saturated_mask";

fn summarise(
    steps: &[StepSample],
    pipeline: &Pipeline,
    run: &RunInfo<'_>,
    loaded: &LoadedConfig,
) -> anyhow::Result<FlySummary> {
    anyhow::ensure!(
        !steps.is_empty(),
        "the flight ended before the first reference"
    );
    let aircraft: Vec<MotionSample> = steps.iter().map(|step| step.aircraft).collect();
    let achieved: Vec<MotionSample> = steps.iter().map(|step| step.achieved).collect();
    let fidelity = fidelity(1.0 / loaded.washout.rate_hz, &aircraft, &achieved)?;
    let saturated = steps.iter().filter(|step| step.saturated).count();
    let max_force = steps
        .iter()
        .map(|step| step.force_command_n.amax())
        .fold(0.0, f64::max);
    let shortest = steps
        .iter()
        .map(|step| step.leg_lengths_m.min())
        .fold(f64::INFINITY, f64::min);
    let longest = steps
        .iter()
        .map(|step| step.leg_lengths_m.max())
        .fold(f64::NEG_INFINITY, f64::max);
    let model = pipeline.model();
    Ok(FlySummary {
        aircraft_source: run.source.to_string(),
        scheme: run.scheme.name().to_string(),
        duration_s: run.simulated_s,
        wall_clock_s: run.wall_clock_s,
        real_time_factor: run.simulated_s / run.wall_clock_s.max(1e-9),
        fdm_rate_hz: run.fdm_rate_hz,
        control_rate_hz: 1.0 / loaded.control_period_s(),
        saturated_fraction: saturated as f64 / steps.len() as f64,
        max_abs_leg_force_n: max_force,
        force_limit_n: model.force_limit_n(),
        leg_length_range_m: [shortest, longest],
        stroke_m: model.stroke_m(),
        rejected_inputs: pipeline.rejected_inputs(),
        fidelity,
        input: None,
    })
}

fn draw_plots(dir: &Path, steps: &[StepSample], pipeline: &Pipeline) -> anyhow::Result<()> {
    let series = |name: &str, value: &dyn Fn(&StepSample) -> f64| Series {
        name: name.to_string(),
        points: steps.iter().map(|r| (r.time_s, value(r))).collect(),
        dashed: false,
    };
    let axes = ["x", "y", "z"];
    let force_panels: Vec<Panel> = (0..3)
        .map(|axis| Panel {
            title: format!("specific force {}", axes[axis]),
            y_label: "m/s^2".into(),
            series: vec![
                series("aircraft", &|r| r.aircraft.specific_force_mps2[axis]),
                series("platform (achieved, at the head)", &|r| {
                    r.achieved.specific_force_mps2[axis]
                }),
            ],
            limits: Vec::new(),
        })
        .collect();
    plots::draw(
        &dir.join("specific_force.png"),
        "Aircraft and platform specific force",
        "t (s)",
        &force_panels,
    )?;
    let tilt = Panel {
        title: "tilt coordination".into(),
        y_label: "rad".into(),
        series: vec![
            series("roll tilt", &|r| r.tilt_rad[0]),
            series("pitch tilt", &|r| r.tilt_rad[1]),
            series("platform roll", &|r| r.roll_pitch_rad[0]),
            series("platform pitch", &|r| r.roll_pitch_rad[1]),
        ],
        limits: Vec::new(),
    };
    plots::draw(&dir.join("tilt.png"), "Tilt", "t (s)", &[tilt])?;
    let model = pipeline.model();
    plots::draw_legs(
        dir,
        (0..6)
            .map(|leg| series(&format!("leg {}", leg + 1), &|r| r.leg_lengths_m[leg]))
            .collect(),
        model.stroke_m(),
    )?;
    plots::draw_leg_forces(
        dir,
        (0..6)
            .map(|leg| series(&format!("leg {}", leg + 1), &|r| r.force_command_n[leg]))
            .collect(),
        model.force_limit_n(),
    )
}
