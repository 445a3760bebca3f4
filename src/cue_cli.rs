//! `motioncue cue`: the washout run offline on recorded aircraft motion.
//!
//! Input: a CSV with a header naming at least `t,fx,fy,fz,p,q,r` (SI, body axes,
//! specific force at the pilot's head), rows in time order; `#` lines are comments.
//! The washout steps at its own rate from the first row's time to the last's,
//! holding the latest row at or before each step. Output: one row per step with
//! the platform reference. Rows are read, stepped and written one at a time, so
//! memory does not depend on the length of the recording or of its gaps.
//!
//! A gap between rows longer than `--input-timeout` is input loss, as in
//! `listen`: from `--input-timeout` after the last row before it, the washout is
//! fed lost input, so the platform holds and fades to neutral while its filters
//! settle on an aircraft at rest. Once they have settled (every state within
//! 1e-12 of rest), further steps would only repeat neutral, so the rest of the
//! gap is skipped: no rows are written for it, and the steps start again at the
//! next row's time, where the platform blends back into the washout. The summary
//! says how many seconds were cued as lost input and how many were skipped.
//! Steps without input (lost or skipped) are left out of the fidelity report.
//!
//! `--compare FLIGHT...` cues each recording with the classical washout and
//! the MPC (or only the algorithm `--cueing` names) without writing
//! references, prints the perception-score table of each and of all of them
//! pooled, then the change per axis from classical to mpc; `--plots DIR` draws
//! the perceived motion of each flight.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use cueing::perception::{
    FidelityReport, FidelityStream, MotionSample, ScoredSample, VestibularParams,
};
use cueing::scoring::{PerceptionConfig, Scores};
use cueing::{AircraftInput, Algorithm, head_motion};
use pipeline::LoadedConfig;
use report::cue::{MotionReader, ReferenceCsv};
use report::decimate::Decimated;
use report::plots::{Panel, Series};
use serde::Serialize;

use crate::args::{ConfigArg, CueingArg};

/// Every washout state within this of rest: the rest of a gap may be skipped.
const SETTLED: f64 = 1e-12;

#[derive(Debug, Args)]
pub struct CueArgs {
    /// Aircraft motion CSV: columns t,fx,fy,fz,p,q,r (s, m/s^2, rad/s).
    #[arg(long, value_name = "FILE", required_unless_present = "compare")]
    input: Option<PathBuf>,
    /// Platform reference CSV to write.
    #[arg(long, value_name = "FILE", required_unless_present = "compare")]
    output: Option<PathBuf>,
    #[command(flatten)]
    config: ConfigArg,
    #[command(flatten)]
    cueing: CueingArg,
    /// Also write the fidelity report as JSON here (with --compare: every
    /// flight's and the pooled one).
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
    /// Seconds after a row without a next one before the input counts as lost
    /// and the platform fades to neutral.
    #[arg(long, value_name = "S", default_value_t = 0.5)]
    input_timeout: f64,
    /// Cue each of these motion CSVs with both algorithms (only the one
    /// --cueing names, if given) and print the perception-score table of each
    /// and of all of them pooled, and the change from classical to mpc; no
    /// references are written.
    #[arg(long, value_name = "FLIGHT", num_args = 1.., conflicts_with_all = ["input", "output"])]
    compare: Vec<PathBuf>,
    /// With --compare: write one figure per flight into this directory,
    /// `<flight>-perceived.png`, of perceived aircraft against perceived
    /// platform motion for each algorithm.
    #[arg(long, value_name = "DIR", requires = "compare")]
    plots: Option<PathBuf>,
}

/// What the gaps in the input came to.
#[derive(Debug, Default)]
struct Gaps {
    /// Gaps longer than the input timeout.
    count: u64,
    /// Washout steps fed lost input.
    lost_steps: u64,
    /// Seconds skipped at neutral, without rows.
    skipped_s: f64,
}

/// One recording cued.
struct Cued {
    rows: u64,
    steps: u64,
    rejected: u64,
    /// Steps on which the MPC fell back to the classical washout.
    fallback_steps: u64,
    /// Steps on which the leg-space limits braked a leg off the reference.
    leg_limited_steps: u64,
    gaps: Gaps,
    fidelity: FidelityStream,
}

pub fn run(args: CueArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load_with(&args.cueing)?;
    crate::args::check_input_timeout(args.input_timeout)?;
    if !args.compare.is_empty() {
        return compare(&args, &loaded, out);
    }
    let (Some(input), Some(output)) = (&args.input, &args.output) else {
        anyhow::bail!("give --input and --output, or --compare");
    };
    // Writing the output over the input would lose the recording.
    if let (Ok(input), Ok(output)) = (input.canonicalize(), output.canonicalize()) {
        anyhow::ensure!(
            input != output,
            "--output {} is the --input file: give another path",
            args.output.as_deref().unwrap_or(&output).display()
        );
    }
    let dt = 1.0 / loaded.washout.rate_hz;
    let mut csv = ReferenceCsv::create(output)?;
    let cued = cue_file(input, Some(&mut csv), &loaded, args.input_timeout, None)?;
    csv.finish()?;

    writeln!(
        out,
        "{} input rows, {} references at {} Hz, {} non-finite rows rejected",
        cued.rows, cued.steps, loaded.washout.rate_hz, cued.rejected
    )?;
    writeln!(
        out,
        "cueing {}: {} steps fell back to the classical washout, legs braked on {} steps",
        loaded.cueing.algorithm.name(),
        cued.fallback_steps,
        cued.leg_limited_steps
    )?;
    let gaps = &cued.gaps;
    if gaps.count == 0 {
        writeln!(
            out,
            "no gaps longer than the {} s input timeout",
            args.input_timeout
        )?;
    } else {
        writeln!(
            out,
            "{} gap{} longer than the {} s input timeout, treated as input loss: {} s cued as \
             lost input (faded to neutral), {} s skipped at neutral with no rows written",
            gaps.count,
            if gaps.count == 1 { "" } else { "s" },
            args.input_timeout,
            seconds(gaps.lost_steps as f64 * dt),
            seconds(gaps.skipped_s)
        )?;
    }
    if cued.fidelity.samples() == 0 {
        writeln!(out, "no finite input: no fidelity report")?;
        return Ok(());
    }
    let report = cued.fidelity.finish()?;
    let json = serde_json::to_string_pretty(&report)?;
    writeln!(out, "perceived motion, platform against aircraft:\n{json}")?;
    report::scores::write_table(out, report::scores::TITLE, &report.scores)?;
    if let Some(path) = &args.report {
        std::fs::write(path, json + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Steps the washout over `input` from its first row's time to its last's,
/// writing each reference to `csv` if given, and scores the steps with input.
fn cue_file(
    input: &Path,
    mut csv: Option<&mut ReferenceCsv>,
    loaded: &LoadedConfig,
    input_timeout_s: f64,
    mut perceived: Option<&mut PerceivedTraces>,
) -> anyhow::Result<Cued> {
    let mut washout = loaded.build_cueing()?;
    let dt = washout.dt_s();
    let mut reader = MotionReader::open(input, dt)?;
    let mut current = reader.next_row()?.context("no data rows")?;
    let mut next = reader.next_row()?;
    let mut fidelity =
        FidelityStream::with_config(dt, &VestibularParams::default(), &loaded.perception)?;

    // Steps are at `base_s + step * dt`: from the first row, and from the row
    // after each skip.
    let mut base_s = current.time_s;
    let mut step: u64 = 0;
    let mut steps: u64 = 0;
    let mut gaps = Gaps::default();
    let mut was_lost = false;
    loop {
        let time_s = base_s + step as f64 * dt;
        while let Some(row) = next.filter(|row| row.time_s <= time_s + 1e-12) {
            current = row;
            next = reader.next_row()?;
        }
        if next.is_none() && step as f64 > ((current.time_s - base_s) / dt).floor() {
            break;
        }
        let lost = time_s - current.time_s > input_timeout_s;
        if lost && !was_lost {
            gaps.count += 1;
        }
        was_lost = lost;
        if lost
            && let Some(row) = next
            && washout.settled_at_neutral(SETTLED)
        {
            gaps.skipped_s += row.time_s - time_s;
            base_s = row.time_s;
            step = 0;
            continue;
        }
        let input = if lost {
            gaps.lost_steps += 1;
            AircraftInput::Lost
        } else {
            AircraftInput::Running(current.input)
        };
        let output = washout.step_input(&input);
        let reference = &output.reference;
        if let Some(csv) = csv.as_deref_mut() {
            csv.push(time_s, reference)?;
        }
        let aircraft = MotionSample {
            specific_force_mps2: current.input.specific_force_mps2,
            angular_velocity_rad_s: current.input.angular_velocity_rad_s,
        };
        if !lost
            && aircraft
                .specific_force_mps2
                .iter()
                .chain(&aircraft.angular_velocity_rad_s)
                .all(|v| v.is_finite())
        {
            let scored = fidelity.push(
                &aircraft,
                &head_motion(reference, &loaded.washout.head_position_m),
            )?;
            if let Some(perceived) = perceived.as_deref_mut() {
                perceived.push(time_s, &scored);
            }
        }
        step += 1;
        steps += 1;
    }
    Ok(Cued {
        rows: reader.rows(),
        steps,
        rejected: washout.rejected_inputs(),
        fallback_steps: washout.fallback_steps(),
        leg_limited_steps: washout.leg_limited_steps(),
        gaps,
        fidelity,
    })
}

/// One flight's entry in the `--compare` report.
#[derive(Serialize)]
struct FlightReport {
    flight: String,
    scored_s: f64,
    fidelity: FidelityReport,
}

/// One algorithm's part of the `--compare` report: every flight's, and all of
/// them pooled.
#[derive(Serialize)]
struct AlgorithmReport {
    algorithm: &'static str,
    flights: Vec<FlightReport>,
    all: FidelityReport,
}

/// The `--compare` report.
#[derive(Serialize)]
struct CompareReport {
    algorithms: Vec<AlgorithmReport>,
}

/// Points kept per plotted trace.
const TRACE_POINTS: usize = 4000;

/// One flight's perceived motion as scored, per channel fx, fy, fz, p, q, r.
struct PerceivedTraces {
    aircraft: [Decimated; 6],
    platform: [Decimated; 6],
}

impl PerceivedTraces {
    fn new() -> Self {
        Self {
            aircraft: std::array::from_fn(|_| Decimated::new(TRACE_POINTS)),
            platform: std::array::from_fn(|_| Decimated::new(TRACE_POINTS)),
        }
    }

    fn push(&mut self, time_s: f64, scored: &ScoredSample) {
        for channel in 0..6 {
            self.aircraft[channel].push(time_s, scored.aircraft[channel]);
            self.platform[channel].push(time_s, scored.platform[channel]);
        }
    }
}

/// The algorithms `--compare` runs: the one `--cueing` names, else both.
fn compared_algorithms(args: &CueArgs) -> Vec<Algorithm> {
    match args.cueing.cueing {
        Some(algorithm) => vec![algorithm],
        None => vec![Algorithm::Classical, Algorithm::Mpc],
    }
}

/// `cue --compare`: for each algorithm, each flight's score table and the
/// pooled one; with two algorithms, the change from the first to the second;
/// with `--plots`, one figure per flight of perceived aircraft against
/// perceived platform motion.
fn compare(args: &CueArgs, loaded: &LoadedConfig, out: &mut impl Write) -> anyhow::Result<()> {
    let dt = 1.0 / loaded.washout.rate_hz;
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create --plots directory {}", dir.display()))?;
    }
    let mut reports = Vec::new();
    // Per flight, per algorithm.
    let mut traces: Vec<Vec<PerceivedTraces>> = args.compare.iter().map(|_| Vec::new()).collect();
    for algorithm in compared_algorithms(args) {
        let mut loaded = loaded.clone();
        loaded.override_algorithm(Some(algorithm));
        let mut pooled: Option<FidelityStream> = None;
        let mut flights = Vec::with_capacity(args.compare.len());
        for (path, flight_traces) in args.compare.iter().zip(&mut traces) {
            let mut perceived = args.plots.as_ref().map(|_| PerceivedTraces::new());
            let cued = cue_file(path, None, &loaded, args.input_timeout, perceived.as_mut())?;
            flight_traces.extend(perceived);
            let report = cued
                .fidelity
                .finish()
                .with_context(|| format!("{}: no finite input to score", path.display()))?;
            let scored_s = report.samples as f64 * dt;
            let title = format!(
                "{} ({scored_s:.2} s scored, {} cueing, {} fallback steps):",
                path.display(),
                algorithm.name(),
                cued.fallback_steps
            );
            report::scores::write_table(out, &title, &report.scores)?;
            writeln!(out)?;
            match &mut pooled {
                Some(pooled) => pooled.merge(&cued.fidelity)?,
                None => pooled = Some(cued.fidelity),
            }
            flights.push(FlightReport {
                flight: path.display().to_string(),
                scored_s,
                fidelity: report,
            });
        }
        let all = pooled.context("no flights given to --compare")?.finish()?;
        let title = format!(
            "all {} flights pooled ({:.2} s scored, {} cueing):",
            flights.len(),
            all.samples as f64 * dt,
            algorithm.name()
        );
        report::scores::write_table(out, &title, &all.scores)?;
        writeln!(out)?;
        write_flight_summary(out, algorithm, &flights, &all, dt)?;
        writeln!(out)?;
        reports.push(AlgorithmReport {
            algorithm: algorithm.name(),
            flights,
            all,
        });
    }
    if let [first, second] = reports.as_slice() {
        for (index, flight) in first.flights.iter().enumerate() {
            let title = format!(
                "{}: {} against {}",
                flight.flight, second.algorithm, first.algorithm
            );
            write_change(
                out,
                &title,
                &flight.fidelity.scores,
                &second.flights[index].fidelity.scores,
            )?;
        }
        let title = format!(
            "all {} flights pooled: {} against {}",
            first.flights.len(),
            second.algorithm,
            first.algorithm
        );
        write_change(out, &title, &first.all.scores, &second.all.scores)?;
    }
    if let Some(dir) = &args.plots {
        let algorithms: Vec<&str> = reports.iter().map(|report| report.algorithm).collect();
        for (path, perceived) in args.compare.iter().zip(&traces) {
            let png = plot_path(dir, path);
            draw_perceived(&png, path, &algorithms, perceived, &loaded.perception)?;
            writeln!(out, "wrote {}", png.display())?;
        }
    }
    if let Some(path) = &args.report {
        let report = CompareReport {
            algorithms: reports,
        };
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// One line per flight and one for all: scored seconds, overall score and cue seconds.
fn write_flight_summary(
    out: &mut impl Write,
    algorithm: Algorithm,
    flights: &[FlightReport],
    all: &FidelityReport,
    dt: f64,
) -> anyhow::Result<()> {
    writeln!(
        out,
        "{:<42} scored s  overall  wrong-sign s  missing s  false s",
        format!("flight ({} cueing)", algorithm.name())
    )?;
    let rows = flights
        .iter()
        .map(|flight| {
            (
                flight.flight.as_str(),
                flight.scored_s,
                &flight.fidelity.scores,
            )
        })
        .chain([("all", all.samples as f64 * dt, &all.scores)]);
    for (name, scored_s, s) in rows {
        writeln!(
            out,
            "{name:<42} {scored_s:>8.2}  {:>7.3}  {:>12.2}  {:>9.2}  {:>7.2}",
            s.overall, s.wrong_sign_s, s.missing_s, s.false_s
        )?;
    }
    Ok(())
}

/// The per-axis RMS error and wrong-sign seconds of `before` and `after`, the
/// change in percent, and the specific force's and angular velocity's RMS
/// error over their three axes (the root of the summed squares).
fn write_change(
    out: &mut impl Write,
    title: &str,
    before: &Scores,
    after: &Scores,
) -> anyhow::Result<()> {
    writeln!(out, "{title}:")?;
    writeln!(
        out,
        "axis              rms before  rms after  change  wrong-sign s before  after"
    )?;
    let change = |b: f64, a: f64| {
        if b > 0.0 {
            format!("{:+.1}%", 100.0 * (a - b) / b)
        } else {
            "-".to_string()
        }
    };
    for (name, (b, a)) in Scores::NAMES
        .iter()
        .zip(before.axes().into_iter().zip(after.axes()))
    {
        writeln!(
            out,
            "{name:<16}  {:>10.4}  {:>9.4}  {:>6}  {:>19.2}  {:>5.2}",
            b.rms_error,
            a.rms_error,
            change(b.rms_error, a.rms_error),
            b.wrong_sign_s,
            a.wrong_sign_s
        )?;
    }
    for (name, range) in [("specific force", 0..3), ("angular velocity", 3..6)] {
        let norm = |scores: &Scores| {
            scores.axes()[range.clone()]
                .iter()
                .map(|axis| axis.rms_error.powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let (b, a) = (norm(before), norm(after));
        writeln!(out, "{name:<16}  {b:>10.4}  {a:>9.4}  {:>6}", change(b, a))?;
    }
    writeln!(
        out,
        "overall score     {:>10.3}  {:>9.3}  {:>6}",
        before.overall,
        after.overall,
        change(before.overall, after.overall)
    )?;
    writeln!(out)?;
    Ok(())
}

/// `DIR/<flight file stem>-perceived.png`.
fn plot_path(dir: &Path, flight: &Path) -> PathBuf {
    let stem = flight
        .file_stem()
        .map(|stem| stem.to_string_lossy().into_owned())
        .unwrap_or_else(|| "flight".into());
    dir.join(format!("{stem}-perceived.png"))
}

/// Six panels (fx, fy, fz in m/s^2; p, q, r in deg/s): the perceived aircraft
/// motion, each algorithm's perceived platform motion, and the thresholds.
fn draw_perceived(
    png: &Path,
    flight: &Path,
    algorithms: &[&str],
    perceived: &[PerceivedTraces],
    perception: &PerceptionConfig,
) -> anyhow::Result<()> {
    let thresholds = perception.thresholds();
    let panels: Vec<Panel> = (0..6)
        .map(|channel| {
            let (unit, scale) = if channel < 3 {
                ("m/s^2", 1.0)
            } else {
                ("deg/s", 1f64.to_degrees())
            };
            let scaled = |trace: &Decimated| -> Vec<(f64, f64)> {
                trace
                    .points()
                    .into_iter()
                    .map(|(t, v)| (t, v * scale))
                    .collect()
            };
            let mut series = vec![Series {
                name: "aircraft".into(),
                points: perceived
                    .first()
                    .map(|p| scaled(&p.aircraft[channel]))
                    .unwrap_or_default(),
                dashed: false,
            }];
            for (index, (algorithm, traces)) in algorithms.iter().zip(perceived).enumerate() {
                series.push(Series {
                    name: format!("platform, {algorithm}"),
                    points: scaled(&traces.platform[channel]),
                    dashed: index > 0,
                });
            }
            let threshold = thresholds[channel] * scale;
            Panel {
                title: format!("perceived {}", Scores::NAMES[channel]),
                y_label: unit.into(),
                series,
                limits: vec![
                    (threshold, format!("threshold +{threshold:.3} {unit}")),
                    (-threshold, format!("threshold -{threshold:.3} {unit}")),
                ],
                markers: Vec::new(),
            }
        })
        .collect();
    let title = format!(
        "{}: perceived motion (unit-gain vestibular models, 1 g removed)",
        flight.display()
    );
    report::plots::draw(png, &title, "t (s)", &panels)
}

/// Seconds to two decimals, or in scientific notation when that is unwieldy.
fn seconds(value: f64) -> String {
    if value < 1e7 {
        format!("{value:.2}")
    } else {
        format!("{value:.3e}")
    }
}
