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

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use cueing::perception::{FidelityStream, MotionSample};
use cueing::{AircraftInput, Washout, head_motion};
use report::cue::{MotionReader, ReferenceCsv};

use crate::args::ConfigArg;

/// Every washout state within this of rest: the rest of a gap may be skipped.
const SETTLED: f64 = 1e-12;

#[derive(Debug, Args)]
pub struct CueArgs {
    /// Aircraft motion CSV: columns t,fx,fy,fz,p,q,r (s, m/s^2, rad/s).
    #[arg(long, value_name = "FILE")]
    input: PathBuf,
    /// Platform reference CSV to write.
    #[arg(long, value_name = "FILE")]
    output: PathBuf,
    #[command(flatten)]
    config: ConfigArg,
    /// Also write the fidelity report as JSON here.
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
    /// Seconds after a row without a next one before the input counts as lost
    /// and the platform fades to neutral.
    #[arg(long, value_name = "S", default_value_t = 0.5)]
    input_timeout: f64,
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

pub fn run(args: CueArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load()?;
    crate::args::check_input_timeout(args.input_timeout)?;
    // Writing the output over the input would lose the recording.
    if let (Ok(input), Ok(output)) = (args.input.canonicalize(), args.output.canonicalize()) {
        anyhow::ensure!(
            input != output,
            "--output {} is the --input file: give another path",
            args.output.display()
        );
    }
    let mut washout = Washout::new(&loaded.washout, &loaded.model)?;
    let dt = washout.dt_s();
    let mut reader = MotionReader::open(&args.input, dt)?;
    let mut current = reader.next_row()?.context("no data rows")?;
    let mut next = reader.next_row()?;
    let mut csv = ReferenceCsv::create(&args.output)?;
    let mut fidelity = FidelityStream::new(dt)?;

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
        let lost = time_s - current.time_s > args.input_timeout;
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
        csv.push(time_s, reference)?;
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
            fidelity.push(
                &aircraft,
                &head_motion(reference, &loaded.washout.head_position_m),
            )?;
        }
        step += 1;
        steps += 1;
    }
    csv.finish()?;

    writeln!(
        out,
        "{} input rows, {steps} references at {} Hz, {} non-finite rows rejected",
        reader.rows(),
        loaded.washout.rate_hz,
        washout.rejected_inputs()
    )?;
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
    if fidelity.samples() == 0 {
        writeln!(out, "no finite input: no fidelity report")?;
        return Ok(());
    }
    let report = fidelity.finish()?;
    let json = serde_json::to_string_pretty(&report)?;
    writeln!(out, "perceived motion, platform against aircraft:\n{json}")?;
    if let Some(path) = &args.report {
        std::fs::write(path, json + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Seconds to two decimals, or in scientific notation when that is unwieldy.
fn seconds(value: f64) -> String {
    if value < 1e7 {
        format!("{value:.2}")
    } else {
        format!("{value:.3e}")
    }
}
