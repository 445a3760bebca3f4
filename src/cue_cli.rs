//! `motioncue cue`: the washout run offline on recorded aircraft motion.
//!
//! Input: a CSV with a header naming at least `t,fx,fy,fz,p,q,r` (SI, body axes,
//! specific force at the pilot's head), rows in time order; `#` lines are comments.
//! The washout steps at its own rate, holding the latest row at or before each step.
//! Output: one row per step with the platform reference.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use cueing::perception::{MotionSample, fidelity};
use cueing::{Washout, head_motion};
use report::cue::{ReferenceCsv, read_motion};

use crate::args::ConfigArg;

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
}

pub fn run(args: CueArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load()?;
    // Writing the output over the input would lose the recording.
    if let (Ok(input), Ok(output)) = (args.input.canonicalize(), args.output.canonicalize()) {
        anyhow::ensure!(
            input != output,
            "--output {} is the --input file: give another path",
            args.output.display()
        );
    }
    let rows = read_motion(&args.input)?;
    let mut washout = Washout::new(&loaded.washout, &loaded.model)?;
    let dt = washout.dt_s();
    let start_s = rows[0].time_s;
    let steps = ((rows[rows.len() - 1].time_s - start_s) / dt).floor() as usize + 1;

    let mut csv = ReferenceCsv::new(steps);
    let mut aircraft = Vec::with_capacity(steps);
    let mut platform = Vec::with_capacity(steps);
    let mut row = 0;
    for step in 0..steps {
        let time_s = start_s + step as f64 * dt;
        while row + 1 < rows.len() && rows[row + 1].time_s <= time_s + 1e-12 {
            row += 1;
        }
        let input = rows[row].input;
        let output = washout.step(&input);
        let reference = &output.reference;
        csv.push(time_s, reference);
        if input
            .specific_force_mps2
            .iter()
            .chain(&input.angular_velocity_rad_s)
            .all(|v| v.is_finite())
        {
            aircraft.push(MotionSample {
                specific_force_mps2: input.specific_force_mps2,
                angular_velocity_rad_s: input.angular_velocity_rad_s,
            });
            platform.push(head_motion(reference, &loaded.washout.head_position_m));
        }
    }
    csv.write(&args.output)?;

    writeln!(
        out,
        "{} input rows, {steps} references at {} Hz, {} non-finite rows rejected",
        rows.len(),
        loaded.washout.rate_hz,
        washout.rejected_inputs()
    )?;
    if aircraft.is_empty() {
        writeln!(out, "no finite input: no fidelity report")?;
        return Ok(());
    }
    let report = fidelity(dt, &aircraft, &platform)?;
    let json = serde_json::to_string_pretty(&report)?;
    writeln!(out, "perceived motion, platform against aircraft:\n{json}")?;
    if let Some(path) = &args.report {
        std::fs::write(path, json + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
