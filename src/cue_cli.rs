//! `motioncue cue`: the washout run offline on recorded aircraft motion.
//!
//! Input: a CSV with a header naming at least `t,fx,fy,fz,p,q,r` (SI, body axes,
//! specific force at the pilot's head), rows in time order; `#` lines are comments.
//! The washout steps at its own rate, holding the latest row at or before each step.
//! Output: one row per step with the platform reference.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use cueing::perception::{MotionSample, fidelity};
use cueing::{CueInput, Washout, head_motion};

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

const INPUT_COLUMNS: [&str; 7] = ["t", "fx", "fy", "fz", "p", "q", "r"];
const OUTPUT_COLUMNS: &str =
    "t,x,y,z,roll,pitch,yaw,vx,vy,vz,wx,wy,wz,ax,ay,az,alpha_x,alpha_y,alpha_z";

/// One input row.
struct MotionRow {
    time_s: f64,
    input: CueInput,
}

pub fn run(args: CueArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load()?;
    let rows = read_motion(&args.input)?;
    let mut washout = Washout::new(&loaded.washout, &loaded.model)?;
    let dt = washout.dt_s();
    let start_s = rows[0].time_s;
    let steps = ((rows[rows.len() - 1].time_s - start_s) / dt).floor() as usize + 1;

    let mut text = String::with_capacity(steps * 200);
    text.push_str(OUTPUT_COLUMNS);
    text.push('\n');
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
        text.push_str(&format!("{time_s}"));
        for value in reference
            .pose
            .iter()
            .chain(reference.twist.iter())
            .chain(reference.twist_rate.iter())
        {
            text.push_str(&format!(",{value}"));
        }
        text.push('\n');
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
    std::fs::write(&args.output, text)
        .with_context(|| format!("cannot write {}", args.output.display()))?;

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

/// Reads the motion CSV; every error names the line and the column.
fn read_motion(path: &Path) -> anyhow::Result<Vec<MotionRow>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let name = path.display();
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(index, line)| (index + 1, line.trim()))
        .filter(|(_, line)| !line.is_empty() && !line.starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        bail!("{name}: empty file, expected a header line `t,fx,fy,fz,p,q,r`");
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut positions = [0usize; 7];
    for (slot, column) in INPUT_COLUMNS.iter().enumerate() {
        match names.iter().position(|name| name == column) {
            Some(position) => positions[slot] = position,
            None => bail!(
                "{name} line {header_line}: the header lacks column `{column}` (expected a header naming t,fx,fy,fz,p,q,r; got `{header}`)"
            ),
        }
    }
    let mut rows: Vec<MotionRow> = Vec::new();
    for (line_number, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            bail!(
                "{name} line {line_number}: {} fields, expected {} as in the header",
                fields.len(),
                names.len()
            );
        }
        let mut values = [0.0; 7];
        for (slot, column) in INPUT_COLUMNS.iter().enumerate() {
            let field = fields[positions[slot]];
            values[slot] = field.parse::<f64>().map_err(|_| {
                anyhow::anyhow!(
                    "{name} line {line_number}, column {column}: `{field}` is not a number"
                )
            })?;
        }
        let time_s = values[0];
        if !time_s.is_finite() {
            bail!(
                "{name} line {line_number}, column t: `{}` is not a finite time",
                fields[positions[0]]
            );
        }
        if let Some(previous) = rows.last()
            && time_s <= previous.time_s
        {
            bail!(
                "{name} line {line_number}, column t: {time_s} s is not after the previous row's {} s",
                previous.time_s
            );
        }
        rows.push(MotionRow {
            time_s,
            input: CueInput {
                specific_force_mps2: [values[1], values[2], values[3]],
                angular_velocity_rad_s: [values[4], values[5], values[6]],
            },
        });
    }
    if rows.is_empty() {
        bail!("{name}: no data rows after the header");
    }
    Ok(rows)
}
