//! What `fly`, `listen` and `replay` write: aircraft_motion.csv, platform.csv,
//! summary.json and plots, and the summary they print. A force-driven run
//! records the controller's forces and the plant's legs; a position-driven one
//! (`fly` on crank arms, or linear legs without a payload) the commanded and
//! achieved actuator positions, and figures in actuator space.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use controller::Scheme;
use cueing::perception::{FidelityStream, MotionSample, PerceptionError, VestibularParams};
use pipeline::LoadedConfig;
use pipeline::lockstep::{CueRecord, Lockstep};
use pipeline::position_lockstep::{ActuatorTotals, PositionRecord};
use platform::{LegVector, PlatformModel, Pose};
use serde::Serialize;

use crate::batch_channel::{BatchSender, batch_channel};
use crate::decimate::Decimated;
use crate::plots::{self, Panel, Series};
use crate::run_plots::{RunSignals, Trace, draw_motion_plots, draw_run_plots};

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
    /// The control scheme; `none` on the position-driven path.
    scheme: String,
    /// `force` (the paper's controller and the plant) or `position` (a
    /// simulated position-driven base).
    path: &'static str,
    duration_s: f64,
    wall_clock_s: f64,
    real_time_factor: f64,
    fdm_rate_hz: f64,
    control_rate_hz: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    saturated_fraction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_abs_leg_force_n: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    force_limit_n: Option<f64>,
    /// Linear legs: the achieved leg lengths' range, and the stroke.
    #[serde(skip_serializing_if = "Option::is_none")]
    leg_length_range_m: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    stroke_m: Option<[f64; 2]>,
    /// Actuator-space figures of a position-driven run.
    #[serde(flatten)]
    actuators: Option<ActuatorSummary>,
    rejected_inputs: u64,
    /// The cueing algorithm, `classical` or `mpc`.
    cueing: String,
    /// MPC steps that fell back to the classical washout (0 for classical).
    cueing_fallback_steps: u64,
    /// Cueing steps on which the leg-space limits braked a leg off the
    /// algorithm's reference.
    cueing_leg_limited_steps: u64,
    /// Cueing steps whose reference a crank rig's rods could not reach within
    /// the reach limit, drawn back towards neutral (0 for linear legs).
    cueing_unreachable_references: u64,
    fidelity: cueing::perception::FidelityReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    input: Option<InputCounts>,
    /// How late the real-time loop woke for its paced ticks (real-time runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    tick_timing: Option<pipeline::clock::TickTimingSummary>,
}

/// Actuator-space figures of a position-driven run, over every control tick.
#[derive(Serialize)]
#[serde(untagged)]
pub enum ActuatorSummary {
    Arms(ArmSummary),
    Legs(LegSummary),
}

/// Crank arms: angles in degrees and radians.
#[derive(Serialize)]
pub struct ArmSummary {
    /// The tightest arm limits `[largest min, smallest max]`.
    arm_angle_limits_deg: [f64; 2],
    arm_angle_limits_rad: [f64; 2],
    /// The margin inside the limits cueing keeps its references
    /// (`washout.workspace.arm_angle_margin_rad`).
    arm_angle_margin_deg: f64,
    arm_angle_margin_rad: f64,
    commanded_arm_angle_range_deg: [f64; 2],
    commanded_arm_angle_range_rad: [f64; 2],
    achieved_arm_angle_range_deg: [f64; 2],
    achieved_arm_angle_range_rad: [f64; 2],
    /// The least distance of any commanded arm angle from its nearer limit.
    least_spare_arm_angle_deg: f64,
    least_spare_arm_angle_rad: f64,
    least_spare_achieved_arm_angle_deg: f64,
    least_spare_achieved_arm_angle_rad: f64,
    /// The fastest any arm moved, and the motors' speed limit.
    fastest_arm_deg_s: f64,
    fastest_arm_rad_s: f64,
    arm_speed_limit_deg_s: f64,
    arm_speed_limit_rad_s: f64,
    #[serde(flatten)]
    tracking: Tracking,
}

/// Linear legs driven by position.
#[derive(Serialize)]
pub struct LegSummary {
    commanded_leg_length_range_m: [f64; 2],
    /// The least distance of any commanded leg length from the stroke's ends.
    least_spare_stroke_m: f64,
    least_spare_achieved_stroke_m: f64,
    fastest_leg_mps: f64,
    leg_speed_limit_mps: f64,
    #[serde(flatten)]
    tracking: Tracking,
}

/// How closely the base followed its commands.
#[derive(Serialize)]
pub struct Tracking {
    /// The largest gap between the commanded and the achieved pose, largest
    /// axis: translation (m) and rotation (rad).
    largest_tracking_error_m: f64,
    largest_tracking_error_rad: f64,
    /// The simulated actuators' first-order time constant (s).
    servo_time_constant_s: f64,
    /// Control ticks on which the actuator-space limits braked a leg or arm
    /// off the envelope's command.
    actuator_braked_ticks: u64,
}

impl ActuatorSummary {
    fn new(model: &PlatformModel, margin_rad: f64, totals: &ActuatorTotals) -> Self {
        let tracking = Tracking {
            largest_tracking_error_m: totals.largest_tracking_error[0],
            largest_tracking_error_rad: totals.largest_tracking_error[1],
            servo_time_constant_s: pipeline::simulated_base::SERVO_TIME_CONSTANT_S,
            actuator_braked_ticks: totals.braked_ticks,
        };
        if model.crank_arms().is_none() {
            return Self::Legs(LegSummary {
                commanded_leg_length_range_m: totals.commanded_range,
                least_spare_stroke_m: totals.least_spare_commanded,
                least_spare_achieved_stroke_m: totals.least_spare_achieved,
                fastest_leg_mps: totals.fastest,
                leg_speed_limit_mps: model.actuator_speed_limit(),
                tracking,
            });
        }
        let limits = tightest_actuator_limits(model);
        let degrees = |range: [f64; 2]| range.map(f64::to_degrees);
        Self::Arms(ArmSummary {
            arm_angle_limits_deg: degrees(limits),
            arm_angle_limits_rad: limits,
            arm_angle_margin_deg: margin_rad.to_degrees(),
            arm_angle_margin_rad: margin_rad,
            commanded_arm_angle_range_deg: degrees(totals.commanded_range),
            commanded_arm_angle_range_rad: totals.commanded_range,
            achieved_arm_angle_range_deg: degrees(totals.achieved_range),
            achieved_arm_angle_range_rad: totals.achieved_range,
            least_spare_arm_angle_deg: totals.least_spare_commanded.to_degrees(),
            least_spare_arm_angle_rad: totals.least_spare_commanded,
            least_spare_achieved_arm_angle_deg: totals.least_spare_achieved.to_degrees(),
            least_spare_achieved_arm_angle_rad: totals.least_spare_achieved,
            fastest_arm_deg_s: totals.fastest.to_degrees(),
            fastest_arm_rad_s: totals.fastest,
            arm_speed_limit_deg_s: model.actuator_speed_limit().to_degrees(),
            arm_speed_limit_rad_s: model.actuator_speed_limit(),
            tracking,
        })
    }
}

/// What a run was: where its motion came from and how long it took.
pub struct RunInfo<'a> {
    pub source: &'a str,
    /// The control scheme; `None` on the position-driven path.
    pub scheme: Option<Scheme>,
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
    /// The values and, on the force path, the saturation mask.
    Platform([f64; PLATFORM_VALUES], Option<u32>),
}

/// Values in a platform.csv row before its saturation mask: the time and five
/// groups of six.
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
    /// `washout.workspace.arm_angle_margin_rad`, for the summary.
    arm_angle_margin_rad: f64,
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
/// each); six leg lengths (or achieved actuator positions); six leg forces (or
/// commanded actuator positions).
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

/// The tightest actuator limits `[largest min, smallest max]` of `model`.
fn tightest_actuator_limits(model: &PlatformModel) -> [f64; 2] {
    model.actuator_limits().iter().fold(
        [f64::NEG_INFINITY, f64::INFINITY],
        |tightest, [min, max]| [tightest[0].max(*min), tightest[1].min(*max)],
    )
}

/// One washout step's platform signals for the plot traces: the tilt, the
/// reference, shaped (or commanded) and achieved pose, and per actuator the
/// achieved position and the force (or commanded position).
struct PlatformTraces<'a> {
    tilt: &'a [f64; 2],
    reference: &'a Pose,
    shaped: &'a Pose,
    achieved: &'a Pose,
    actuators: &'a LegVector,
    commands: &'a LegVector,
}

impl PlatformTraces<'_> {
    /// The platform.csv row at `time_s`, before its saturation mask: reference,
    /// shaped (or commanded) and achieved pose, then the actuators and the
    /// forces (or commands).
    fn row(&self, time_s: f64) -> [f64; PLATFORM_VALUES] {
        let mut values = [0.0; PLATFORM_VALUES];
        values[0] = time_s;
        let groups = [
            self.reference,
            self.shaped,
            self.achieved,
            self.actuators,
            self.commands,
        ];
        for (index, group) in groups.into_iter().enumerate() {
            values[1 + 6 * index..7 + 6 * index].copy_from_slice(group.as_slice());
        }
        values
    }
}

impl Recorder {
    /// Creates aircraft_motion.csv and platform.csv in `dir` with their headers
    /// (platform.csv's for the force path, or for the position path when the
    /// rig is not force-driven), and starts the thread that writes their rows.
    pub fn create(dir: &Path, loaded: &LoadedConfig) -> anyhow::Result<Self> {
        let platform_header = if loaded.model.is_force_driven() {
            PLATFORM_HEADER.to_string()
        } else {
            position_header(&loaded.model)
        };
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
        let mut platform_csv = open("platform.csv", &platform_header)?;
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
                            write_row(&mut line, &values, mask);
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
            arm_angle_margin_rad: loaded.washout.workspace.arm_angle_margin_rad,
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
        let traces = PlatformTraces {
            tilt: &record.cue.tilt_rad,
            reference: &record.cue.reference.pose,
            shaped: &record.control.desired.pose,
            achieved: &record.truth.pose,
            actuators: &record.truth.leg_lengths_m,
            commands: &record.control.force_command_n,
        };
        self.send(Row::Platform(
            traces.row(record.time_s),
            Some(record.control.saturated_mask),
        ));

        let totals = &mut self.totals;
        totals.steps += 1;
        totals.saturated += u64::from(record.control.saturated_mask != 0);
        totals.max_abs_force_n = totals
            .max_abs_force_n
            .max(record.control.force_command_n.amax());
        totals.shortest_m = totals.shortest_m.min(record.truth.leg_lengths_m.min());
        totals.longest_m = totals.longest_m.max(record.truth.leg_lengths_m.max());

        self.perceive_and_trace(record.time_s, &record.aircraft, &record.achieved, &traces);
    }

    /// One washout step's platform row of a position-driven run: the
    /// reference, the commanded pose, the achieved pose, and the achieved and
    /// commanded actuator positions.
    pub fn position(&mut self, record: &PositionRecord) {
        let traces = PlatformTraces {
            tilt: &record.cue.tilt_rad,
            reference: &record.cue.reference.pose,
            shaped: &record.commanded_pose,
            achieved: &record.trajectory.pose,
            actuators: &record.positions,
            commands: &record.commanded_positions,
        };
        self.send(Row::Platform(traces.row(record.time_s), None));
        self.totals.steps += 1;
        self.perceive_and_trace(record.time_s, &record.aircraft, &record.achieved, &traces);
    }

    /// Feeds the fidelity report and the plot traces.
    fn perceive_and_trace(
        &mut self,
        time_s: f64,
        aircraft: &cueing::CueInput,
        achieved: &MotionSample,
        platform: &PlatformTraces<'_>,
    ) {
        let aircraft = MotionSample {
            specific_force_mps2: aircraft.specific_force_mps2,
            angular_velocity_rad_s: aircraft.angular_velocity_rad_s,
        };
        if self.fidelity_error.is_none()
            && let Err(error) = self.fidelity.push(&aircraft, achieved)
        {
            self.fidelity_error = Some(error);
        }

        let mut values = [0.0; TRACES];
        let error = platform.reference - platform.achieved;
        for (first, part) in [
            (AIRCRAFT_FORCE, &aircraft.specific_force_mps2[..]),
            (AIRCRAFT_RATE, &aircraft.angular_velocity_rad_s[..]),
            (ACHIEVED_FORCE, &achieved.specific_force_mps2[..]),
            (TILT, &platform.tilt[..]),
            (REFERENCE_POSE, platform.reference.as_slice()),
            (SHAPED_POSE, platform.shaped.as_slice()),
            (ACHIEVED_POSE, platform.achieved.as_slice()),
            (TRACKING_ERROR, error.as_slice()),
            (LEG_LENGTH, platform.actuators.as_slice()),
            (LEG_FORCE, platform.commands.as_slice()),
        ] {
            values[first..first + part.len()].copy_from_slice(part);
        }
        for (trace, value) in self.traces.iter_mut().zip(values) {
            trace.push(time_s, value);
        }
    }

    /// Finishes the CSV files, writes summary.json and the plots, and returns
    /// the summary.
    pub fn finish(
        mut self,
        pipeline: &impl Lockstep,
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
        draw_plots(&self.dir, &self.traces, pipeline, self.arm_angle_margin_rad)?;
        Ok(summary)
    }

    fn summarise(&self, pipeline: &impl Lockstep, run: &RunInfo<'_>) -> anyhow::Result<FlySummary> {
        let totals = &self.totals;
        anyhow::ensure!(
            totals.steps > 0,
            "the flight ended before the first reference"
        );
        if let Some(error) = &self.fidelity_error {
            return Err(error.clone().into());
        }
        let model = pipeline.model();
        let actuators = pipeline
            .actuator_totals()
            .map(|actuators| ActuatorSummary::new(model, self.arm_angle_margin_rad, actuators));
        let force = actuators.is_none();
        let linear = model.crank_arms().is_none();
        let leg_length_range_m = match pipeline.actuator_totals() {
            None => Some([totals.shortest_m, totals.longest_m]),
            Some(actuators) => linear.then_some(actuators.achieved_range),
        };
        Ok(FlySummary {
            aircraft_source: run.source.to_string(),
            scheme: run
                .scheme
                .map_or("none", |scheme| scheme.name())
                .to_string(),
            path: if force { "force" } else { "position" },
            duration_s: run.simulated_s,
            wall_clock_s: run.wall_clock_s,
            real_time_factor: run.simulated_s / run.wall_clock_s.max(1e-9),
            fdm_rate_hz: run.fdm_rate_hz,
            control_rate_hz: self.control_rate_hz,
            saturated_fraction: force.then(|| totals.saturated as f64 / totals.steps as f64),
            max_abs_leg_force_n: force.then_some(totals.max_abs_force_n),
            force_limit_n: force.then(|| model.force_limit_n()),
            leg_length_range_m,
            stroke_m: linear.then(|| model.stroke_m()),
            actuators,
            rejected_inputs: pipeline.rejected_inputs(),
            cueing: pipeline.cueing().algorithm().name().to_string(),
            cueing_fallback_steps: pipeline.cueing().fallback_steps(),
            cueing_leg_limited_steps: pipeline.cueing().leg_limited_steps(),
            cueing_unreachable_references: pipeline.cueing().unreachable_references(),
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
    if let (Some(saturated), Some(largest), Some(limit)) = (
        summary.saturated_fraction,
        summary.max_abs_leg_force_n,
        summary.force_limit_n,
    ) {
        writeln!(
            out,
            "scheme {}, saturated {:.2}% of ticks, largest leg force {largest:.0} N of {limit:.0} N",
            summary.scheme,
            saturated * 100.0,
        )?;
    } else {
        writeln!(
            out,
            "position-driven: a simulated base whose actuators follow their commands"
        )?;
    }
    if let (Some(legs), Some(stroke)) = (summary.leg_length_range_m, summary.stroke_m) {
        writeln!(
            out,
            "legs {:.3} to {:.3} m of stroke {:.3} to {:.3} m; {} inputs rejected",
            legs[0], legs[1], stroke[0], stroke[1], summary.rejected_inputs
        )?;
    } else {
        writeln!(out, "{} inputs rejected", summary.rejected_inputs)?;
    }
    match &summary.actuators {
        Some(ActuatorSummary::Arms(arms)) => {
            let [min, max] = arms.commanded_arm_angle_range_deg;
            let [low, high] = arms.arm_angle_limits_deg;
            writeln!(
                out,
                "arms commanded {min:.2} to {max:.2} deg of limits {low:.1} to {high:.1} deg: at least {:.2} deg spare ({:.2} deg achieved); fastest arm {:.1} deg/s of {:.1} deg/s",
                arms.least_spare_arm_angle_deg,
                arms.least_spare_achieved_arm_angle_deg,
                arms.fastest_arm_deg_s,
                arms.arm_speed_limit_deg_s
            )?;
            write_tracking(out, &arms.tracking)?;
        }
        Some(ActuatorSummary::Legs(legs)) => {
            let [min, max] = legs.commanded_leg_length_range_m;
            writeln!(
                out,
                "legs commanded {min:.4} to {max:.4} m: at least {:.4} m of stroke spare ({:.4} m achieved); fastest leg {:.3} m/s of {:.3} m/s",
                legs.least_spare_stroke_m,
                legs.least_spare_achieved_stroke_m,
                legs.fastest_leg_mps,
                legs.leg_speed_limit_mps
            )?;
            write_tracking(out, &legs.tracking)?;
        }
        None => {}
    }
    writeln!(
        out,
        "cueing {}: {} steps fell back to the classical washout, legs braked on {} steps, {} references out of the rods' reach",
        summary.cueing,
        summary.cueing_fallback_steps,
        summary.cueing_leg_limited_steps,
        summary.cueing_unreachable_references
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

fn write_tracking(out: &mut impl Write, tracking: &Tracking) -> anyhow::Result<()> {
    writeln!(
        out,
        "achieved pose within {:.2} mm and {:.3} deg of the command",
        tracking.largest_tracking_error_m * 1e3,
        tracking.largest_tracking_error_rad.to_degrees()
    )?;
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

/// platform.csv's header on the position path: the commanded pose in the
/// `shaped_` columns, then the achieved and the commanded actuator positions,
/// `arm_rad_i` and `arm_command_rad_i` for crank arms, `leg_m_i` and
/// `leg_command_m_i` for linear legs; no forces and no saturation mask.
fn position_header(model: &PlatformModel) -> String {
    let (achieved, commanded) = if model.crank_arms().is_some() {
        ("arm_rad", "arm_command_rad")
    } else {
        ("leg_m", "leg_command_m")
    };
    let mut header = PLATFORM_HEADER
        .split(",leg_m_1")
        .next()
        .unwrap_or_default()
        .to_string();
    for name in [achieved, commanded] {
        for actuator in 1..=6 {
            header.push_str(&format!(",{name}_{actuator}"));
        }
    }
    header
}

const PLATFORM_HEADER: &str = "t,ref_x,ref_y,ref_z,ref_roll,ref_pitch,ref_yaw,shaped_x,shaped_y,shaped_z,shaped_roll,shaped_pitch,shaped_yaw,actual_x,actual_y,actual_z,actual_roll,actual_pitch,actual_yaw,leg_m_1,leg_m_2,leg_m_3,leg_m_4,leg_m_5,leg_m_6,force_n_1,force_n_2,force_n_3,force_n_4,force_n_5,force_n_6,saturated_mask";

/// The run's plots ([`crate::run_plots`]), from the recorded traces. A
/// position-driven run draws its actuators' positions in place of the legs and
/// forces.
fn draw_plots(
    dir: &Path,
    traces: &[Decimated; TRACES],
    pipeline: &impl Lockstep,
    margin_rad: f64,
) -> anyhow::Result<()> {
    fn traces_from<const N: usize>(traces: &[Decimated; TRACES], first: usize) -> [Trace; N] {
        std::array::from_fn(|index| traces[first + index].points())
    }
    let position_driven = pipeline.actuator_totals().is_some();
    let signals = RunSignals {
        aircraft_force: traces_from(traces, AIRCRAFT_FORCE),
        aircraft_rate: traces_from(traces, AIRCRAFT_RATE),
        platform_force: traces_from(traces, ACHIEVED_FORCE),
        platform_force_name: "platform (achieved, at the head)",
        reference_pose: traces_from(traces, REFERENCE_POSE),
        shaped_pose: traces_from(traces, SHAPED_POSE),
        shaped_name: if position_driven {
            "commanded"
        } else {
            "shaped"
        },
        achieved_pose: traces_from(traces, ACHIEVED_POSE),
        achieved_name: "achieved",
        tracking_error: traces_from(traces, TRACKING_ERROR),
        tilt: Some(traces_from(traces, TILT)),
        leg_length: traces_from(traces, LEG_LENGTH),
        leg_force: traces_from(traces, LEG_FORCE),
    };
    let model = pipeline.model();
    if position_driven {
        draw_motion_plots(dir, &signals)?;
        return draw_actuator_positions(dir, traces, model, margin_rad);
    }
    draw_run_plots(dir, &signals, model.stroke_m(), model.force_limit_n())?;
    Ok(())
}

/// A position-driven run's actuators: legs.png (linear legs, achieved) or
/// arms.png (crank arms in degrees: achieved and commanded, against the limits
/// and the limits less cueing's margin).
fn draw_actuator_positions(
    dir: &Path,
    traces: &[Decimated; TRACES],
    model: &PlatformModel,
    margin_rad: f64,
) -> anyhow::Result<()> {
    let arms = model.crank_arms().is_some();
    let scale = if arms {
        180.0 / std::f64::consts::PI
    } else {
        1.0
    };
    let series = |first: usize| -> Vec<Series> {
        (0..6)
            .map(|index| Series {
                name: format!("{} {}", if arms { "arm" } else { "leg" }, index + 1),
                points: traces[first + index]
                    .points()
                    .into_iter()
                    .map(|(t, value)| (t, value * scale))
                    .collect(),
                dashed: false,
            })
            .collect()
    };
    if !arms {
        return plots::draw_legs(dir, series(LEG_LENGTH), model.stroke_m());
    }
    let [low, high] = tightest_actuator_limits(model);
    let margin = margin_rad.to_degrees();
    let (low, high) = (low.to_degrees(), high.to_degrees());
    let limits = vec![
        (low, format!("limit {low:.1} deg")),
        (high, format!("limit {high:.1} deg")),
        (low + margin, format!("less margin {:.1} deg", low + margin)),
        (
            high - margin,
            format!("less margin {:.1} deg", high - margin),
        ),
    ];
    let panel = |title: &str, first: usize| Panel {
        title: title.into(),
        y_label: "deg".into(),
        series: series(first),
        limits: limits.clone(),
        markers: Vec::new(),
    };
    plots::draw(
        &dir.join("arms.png"),
        "Arm angles against their limits",
        "t (s)",
        &[
            panel("achieved arm angles", LEG_LENGTH),
            panel("commanded arm angles", LEG_FORCE),
        ],
    )
}
