//! What `cue` reads and writes: the aircraft motion CSV in, the platform
//! reference CSV out.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, bail};
use cueing::CueInput;
use platform::TaskTrajectory;

const INPUT_COLUMNS: [&str; 7] = ["t", "fx", "fy", "fz", "p", "q", "r"];
const OUTPUT_COLUMNS: &str =
    "t,x,y,z,roll,pitch,yaw,vx,vy,vz,wx,wy,wz,ax,ay,az,alpha_x,alpha_y,alpha_z";

/// One input row.
pub struct MotionRow {
    pub time_s: f64,
    pub input: CueInput,
}

/// The platform reference CSV, one row per washout step.
pub struct ReferenceCsv {
    text: String,
}

impl ReferenceCsv {
    /// The header, with room for `steps` rows.
    pub fn new(steps: usize) -> Self {
        let mut text = String::with_capacity(steps * 200);
        text.push_str(OUTPUT_COLUMNS);
        text.push('\n');
        Self { text }
    }

    /// One row: the time, then pose, twist and twist rate.
    pub fn push(&mut self, time_s: f64, reference: &TaskTrajectory) {
        let _ = write!(self.text, "{time_s}");
        for value in reference
            .pose
            .iter()
            .chain(reference.twist.iter())
            .chain(reference.twist_rate.iter())
        {
            let _ = write!(self.text, ",{value}");
        }
        self.text.push('\n');
    }

    /// Writes the CSV to `path`.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        std::fs::write(path, &self.text).with_context(|| format!("cannot write {}", path.display()))
    }
}

/// Reads the motion CSV; every error names the line and the column.
pub fn read_motion(path: &Path) -> anyhow::Result<Vec<MotionRow>> {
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
