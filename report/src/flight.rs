//! What `fly`, `listen` and `replay` write: aircraft_motion.csv, platform.csv,
//! summary.json and plots, and the summary they print.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use controller::Scheme;
use cueing::perception::{FidelityStream, MotionSample, PerceptionError, VestibularParams};
use pipeline::LoadedConfig;
use pipeline::lockstep::{CueRecord, Pipeline};
use serde::Serialize;

use crate::batch_channel::{BatchSender, batch_channel};
use crate::decimate::Decimated;
use crate::run_plots::{RunSignals, Trace, draw_run_plots};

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
    /// The cueing algorithm, `classical` or `mpc`.
    cueing: String,
    /// MPC steps that fell back to the classical washout (0 for classical).
    cueing_fallback_steps: u64,
    /// Cueing steps on which the leg-space limits braked a leg off the
    /// algorithm's reference.
    cueing_leg_limited_steps: u64,
    fidelity: cueing::perception::FidelityReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    input: Option<InputCounts>,
    /// How late the real-time loop woke for its paced ticks (real-time runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    tick_timing: Option<pipeline::clock::TickTimingSummary>,
}

/// What a run was: where its motion came from and how long it took.
pub struct RunInfo<'a> {
    pub source: &'a str,
    pub scheme: Scheme,
    pub simulated_s: f64,
    pub wall_clock_s: f64,
    /// FDM rate (Hz); 0 when the motion came from outside.
    pub fdm_rate_hz: f64,
    /// The paced ticks' lateness, for a run paced to the wall clock.
    pub tick_timing: Option<pipeline::clock::TickTimingSummary>,
}

/// One CSV row's numbers, formatted off the control thread.
enum Row {
    Aircraft([f64; 7]),
    Platform([f64; PLATFORM_VALUES], u32),
}

/// Values in a platform.csv row before its saturation mask.
const PLATFORM_VALUES: usize = 1 + 5 * 6;

/// Points kept per plot trace: every washout step of a run up to this many
/// steps (164 s at 100 Hz), a min/max decimation of longer ones ([`Decimated`]).
/// The 47 traces take 12 MB, all of it from the start of the run.
const PLOT_POINTS: usize = 16_384;

/// Writes a run's files as the run goes, in memory that does not grow with its
/// length. The CSV rows are streamed to aircraft_motion.csv and platform.csv
/// through buffered writers; formatting numbers as text is a large part of a
/// fast run, so a thread of its own does it, and the control loop only sends
/// the numbers, in batches (no allocation once running, a bounded channel). The
/// summary's figures are accumulated step by step and the plots drawn from
/// bounded, decimated traces.
pub struct Recorder {
    dir: PathBuf,
    rows: Option<BatchSender<Row>>,
    writer: Option<std::thread::JoinHandle<anyhow::Result<()>>>,
    totals: Totals,
    fidelity: FidelityStream,
    /// The first sample the fidelity report could not take.
    fidelity_error: Option<PerceptionError>,
    control_rate_hz: f64,
    traces: [Decimated; TRACES],
}

/// What the summary takes from every washout step.
struct Totals {
    steps: u64,
    saturated: u64,
    max_abs_force_n: f64,
    shortest_m: f64,
    longest_m: f64,
}

/// The plotted traces, in this order: aircraft specific force x, y, z and
/// angular velocity p, q, r; achieved specific force x, y, z; roll and pitch
/// tilt; reference, shaped and achieved pose and the tracking error (six
/// each); six leg lengths; six leg forces.
const TRACES: usize = 3 + 3 + 3 + 2 + 6 * 4 + 6 + 6;
const AIRCRAFT_FORCE: usize = 0;
const AIRCRAFT_RATE: usize = 3;
const ACHIEVED_FORCE: usize = 6;
const TILT: usize = 9;
const REFERENCE_POSE: usize = 11;
const SHAPED_POSE: usize = 17;
const ACHIEVED_POSE: usize = 23;
const TRACKING_ERROR: usize = 29;
const LEG_LENGTH: usize = 35;
const LEG_FORCE: usize = 41;

impl Recorder {
    /// Creates aircraft_motion.csv and platform.csv in `dir` with their headers,
    /// and starts the thread that writes their rows.
    pub fn create(dir: &Path, loaded: &LoadedConfig) -> anyhow::Result<Self> {
        let open = |name: &str, header: &str| -> anyhow::Result<BufWriter<File>> {
            let path = dir.join(name);
            let file =
                File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            let mut writer = BufWriter::with_capacity(1 << 16, file);
            writer
                .write_all(header.as_bytes())
                .and_then(|()| writer.write_all(b"\n"))
                .with_context(|| format!("cannot write {}", path.display()))?;
            Ok(writer)
        };
        let mut aircraft_csv = open("aircraft_motion.csv", AIRCRAFT_HEADER)?;
        let mut platform_csv = open("platform.csv", PLATFORM_HEADER)?;
        let (rows, received) = batch_channel::<Row>(256, 32);
        let writer = std::thread::Builder::new()
            .name("csv".into())
            .spawn(move || -> anyhow::Result<()> {
                let mut line = String::with_capacity(1024);
                for row in received {
                    line.clear();
                    match row {
                        Row::Aircraft(values) => {
                            write_row(&mut line, &values, None);
                            aircraft_csv
                                .write_all(line.as_bytes())
                                .context("cannot write aircraft_motion.csv")?;
                        }
                        Row::Platform(values, mask) => {
                            write_row(&mut line, &values, Some(mask));
                            platform_csv
                                .write_all(line.as_bytes())
                                .context("cannot write platform.csv")?;
                        }
                    }
                }
                aircraft_csv
                    .flush()
                    .context("cannot write aircraft_motion.csv")?;
                platform_csv.flush().context("cannot write platform.csv")
            })
            .context("cannot start the CSV writer thread")?;
        Ok(Self {
            dir: dir.to_path_buf(),
            rows: Some(rows),
            writer: Some(writer),
            totals: Totals {
                steps: 0,
                saturated: 0,
                max_abs_force_n: 0.0,
                shortest_m: f64::INFINITY,
                longest_m: f64::NEG_INFINITY,
            },
            fidelity: FidelityStream::with_config(
                1.0 / loaded.washout.rate_hz,
                &VestibularParams::default(),
                &loaded.perception,
            )?,
            fidelity_error: None,
            control_rate_hz: 1.0 / loaded.control_period_s(),
            traces: std::array::from_fn(|_| Decimated::new(PLOT_POINTS)),
        })
    }

    fn send(&mut self, row: Row) {
        if let Some(rows) = &mut self.rows
            && rows.send(row).is_err()
        {
            // The writer thread is gone; finish() reports why.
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

        let totals = &mut self.totals;
        totals.steps += 1;
        totals.saturated += u64::from(record.control.saturated_mask != 0);
        totals.max_abs_force_n = totals
            .max_abs_force_n
            .max(record.control.force_command_n.amax());
        totals.shortest_m = totals.shortest_m.min(record.truth.leg_lengths_m.min());
        totals.longest_m = totals.longest_m.max(record.truth.leg_lengths_m.max());

        let aircraft = MotionSample {
            specific_force_mps2: record.aircraft.specific_force_mps2,
            angular_velocity_rad_s: record.aircraft.angular_velocity_rad_s,
        };
        if self.fidelity_error.is_none()
            && let Err(error) = self.fidelity.push(&aircraft, &record.achieved)
        {
            self.fidelity_error = Some(error);
        }

        let mut values = [0.0; TRACES];
        let error = record.cue.reference.pose - record.truth.pose;
        for (first, part) in [
            (AIRCRAFT_FORCE, &aircraft.specific_force_mps2[..]),
            (AIRCRAFT_RATE, &aircraft.angular_velocity_rad_s[..]),
            (ACHIEVED_FORCE, &record.achieved.specific_force_mps2[..]),
            (TILT, &record.cue.tilt_rad[..]),
            (REFERENCE_POSE, record.cue.reference.pose.as_slice()),
            (SHAPED_POSE, record.control.desired.pose.as_slice()),
            (ACHIEVED_POSE, record.truth.pose.as_slice()),
            (TRACKING_ERROR, error.as_slice()),
            (LEG_LENGTH, record.truth.leg_lengths_m.as_slice()),
            (LEG_FORCE, record.control.force_command_n.as_slice()),
        ] {
            values[first..first + part.len()].copy_from_slice(part);
        }
        for (trace, value) in self.traces.iter_mut().zip(values) {
            trace.push(record.time_s, value);
        }
    }

    /// Finishes the CSV files, writes summary.json and the plots, and returns
    /// the summary.
    pub fn finish(
        mut self,
        pipeline: &Pipeline,
        run: &RunInfo<'_>,
        input: Option<InputCounts>,
    ) -> anyhow::Result<FlySummary> {
        drop(self.rows.take());
        self.writer
            .take()
            .context("the CSV writer thread failed")?
            .join()
            .map_err(|_| anyhow::anyhow!("the CSV writer thread failed"))??;
        let mut summary = self.summarise(pipeline, run)?;
        summary.input = input;
        std::fs::write(
            self.dir.join("summary.json"),
            serde_json::to_string_pretty(&summary)? + "\n",
        )
        .context("summary.json")?;
        draw_plots(&self.dir, &self.traces, pipeline)?;
        Ok(summary)
    }

    fn summarise(&self, pipeline: &Pipeline, run: &RunInfo<'_>) -> anyhow::Result<FlySummary> {
        let totals = &self.totals;
        anyhow::ensure!(
            totals.steps > 0,
            "the flight ended before the first reference"
        );
        if let Some(error) = &self.fidelity_error {
            return Err(error.clone().into());
        }
        let model = pipeline.model();
        Ok(FlySummary {
            aircraft_source: run.source.to_string(),
            scheme: run.scheme.name().to_string(),
            duration_s: run.simulated_s,
            wall_clock_s: run.wall_clock_s,
            real_time_factor: run.simulated_s / run.wall_clock_s.max(1e-9),
            fdm_rate_hz: run.fdm_rate_hz,
            control_rate_hz: self.control_rate_hz,
            saturated_fraction: totals.saturated as f64 / totals.steps as f64,
            max_abs_leg_force_n: totals.max_abs_force_n,
            force_limit_n: model.force_limit_n(),
            leg_length_range_m: [totals.shortest_m, totals.longest_m],
            stroke_m: model.stroke_m(),
            rejected_inputs: pipeline.rejected_inputs(),
            cueing: pipeline.cueing().algorithm().name().to_string(),
            cueing_fallback_steps: pipeline.cueing().fallback_steps(),
            cueing_leg_limited_steps: pipeline.cueing().leg_limited_steps(),
            fidelity: self.fidelity.finish()?,
            input: None,
            tick_timing: run.tick_timing,
        })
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
    writeln!(
        out,
        "cueing {}: {} steps fell back to the classical washout, legs braked on {} steps",
        summary.cueing, summary.cueing_fallback_steps, summary.cueing_leg_limited_steps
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
    crate::scores::write_table(out, crate::scores::TITLE, &f.scores)?;
    if let Some(input) = &summary.input {
        writeln!(
            out,
            "input: {} datagrams accepted, dropped {:?}, {:.1} s faded to neutral, {:.1} s paused",
            input.accepted, input.dropped, input.stale_s, input.paused_s
        )?;
    }
    if let Some(timing) = &summary.tick_timing {
        writeln!(
            out,
            "tick timing: {} paced ticks woke {:.3} ms late on average, p50 {:.3} ms, p99 {:.3} ms, \
             largest {:.3} ms",
            timing.ticks,
            timing.late_mean_ms,
            timing.late_p50_ms,
            timing.late_p99_ms,
            timing.late_max_ms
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

const AIRCRAFT_HEADER: &str = "t,fx,fy,fz,p,q,r";

const PLATFORM_HEADER: &str = "t,ref_x,ref_y,ref_z,ref_roll,ref_pitch,ref_yaw,shaped_x,shaped_y,shaped_z,shaped_roll,shaped_pitch,shaped_yaw,actual_x,actual_y,actual_z,actual_roll,actual_pitch,actual_yaw,leg_m_1,leg_m_2,leg_m_3,leg_m_4,leg_m_5,leg_m_6,force_n_1,force_n_2,force_n_3,force_n_4,force_n_5,force_n_6,saturated_mask";

/// The run's plots ([`crate::run_plots`]), from the recorded traces.
fn draw_plots(dir: &Path, traces: &[Decimated; TRACES], pipeline: &Pipeline) -> anyhow::Result<()> {
    fn traces_from<const N: usize>(traces: &[Decimated; TRACES], first: usize) -> [Trace; N] {
        std::array::from_fn(|index| traces[first + index].points())
    }
    let signals = RunSignals {
        aircraft_force: traces_from(traces, AIRCRAFT_FORCE),
        aircraft_rate: traces_from(traces, AIRCRAFT_RATE),
        platform_force: traces_from(traces, ACHIEVED_FORCE),
        platform_force_name: "platform (achieved, at the head)",
        reference_pose: traces_from(traces, REFERENCE_POSE),
        shaped_pose: traces_from(traces, SHAPED_POSE),
        achieved_pose: traces_from(traces, ACHIEVED_POSE),
        achieved_name: "achieved",
        tracking_error: traces_from(traces, TRACKING_ERROR),
        tilt: Some(traces_from(traces, TILT)),
        leg_length: traces_from(traces, LEG_LENGTH),
        leg_force: traces_from(traces, LEG_FORCE),
    };
    let model = pipeline.model();
    draw_run_plots(dir, &signals, model.stroke_m(), model.force_limit_n())?;
    Ok(())
}
