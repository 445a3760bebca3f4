//! What `cue` reads and writes: the aircraft motion CSV in, the platform
//! reference CSV out, both a row at a time.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Lines, Write as _};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use cueing::CueInput;
use platform::TaskTrajectory;

const INPUT_COLUMNS: [&str; 7] = ["t", "fx", "fy", "fz", "p", "q", "r"];
const OUTPUT_COLUMNS: &str =
    "t,x,y,z,roll,pitch,yaw,vx,vy,vz,wx,wy,wz,ax,ay,az,alpha_x,alpha_y,alpha_z";

/// One input row.
#[derive(Debug, Clone, Copy)]
pub struct MotionRow {
    pub time_s: f64,
    pub input: CueInput,
}

/// The motion CSV, read a row at a time; every error names the line and the
/// column.
pub struct MotionReader {
    name: String,
    lines: std::iter::Enumerate<Lines<BufReader<File>>>,
    header: Vec<String>,
    positions: [usize; 7],
    step_s: f64,
    max_abs_time_s: f64,
    previous_s: Option<f64>,
    rows: u64,
}

impl MotionReader {
    /// Opens `path` and reads its header. Times must step finely enough for
    /// `step_s` (the washout's step): within `step_s * 1e-3 / f64::EPSILON` of
    /// zero (4.5e10 s at 10 ms), where consecutive times are at most a
    /// thousandth of a step apart.
    pub fn open(path: &Path, step_s: f64) -> anyhow::Result<Self> {
        let file = File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
        let mut reader = Self {
            name: path.display().to_string(),
            lines: BufReader::new(file).lines().enumerate(),
            header: Vec::new(),
            positions: [0; 7],
            step_s,
            max_abs_time_s: step_s * 1e-3 / f64::EPSILON,
            previous_s: None,
            rows: 0,
        };
        let name = reader.name.clone();
        let Some((header_line, header)) = reader.next_line()? else {
            bail!("{name}: empty file, expected a header line `t,fx,fy,fz,p,q,r`");
        };
        reader.header = header
            .split(',')
            .map(|name| name.trim().to_string())
            .collect();
        for (slot, column) in INPUT_COLUMNS.iter().enumerate() {
            match reader.header.iter().position(|name| name == column) {
                Some(position) => reader.positions[slot] = position,
                None => bail!(
                    "{name} line {header_line}: the header lacks column `{column}` (expected a header naming t,fx,fy,fz,p,q,r; got `{header}`)"
                ),
            }
        }
        Ok(reader)
    }

    /// The next line that is neither blank nor a `#` comment, trimmed, with its
    /// number.
    fn next_line(&mut self) -> anyhow::Result<Option<(usize, String)>> {
        for (index, line) in self.lines.by_ref() {
            let line =
                line.with_context(|| format!("cannot read {} line {}", self.name, index + 1))?;
            let trimmed = line.trim();
            if !trimmed.is_empty() && !trimmed.starts_with('#') {
                return Ok(Some((index + 1, trimmed.to_string())));
            }
        }
        Ok(None)
    }

    /// The next row; `None` at the end of the file (an error when it had none).
    pub fn next_row(&mut self) -> anyhow::Result<Option<MotionRow>> {
        let name = &self.name.clone();
        let Some((line_number, line)) = self.next_line()? else {
            if self.rows == 0 {
                bail!("{name}: no data rows after the header");
            }
            return Ok(None);
        };
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != self.header.len() {
            bail!(
                "{name} line {line_number}: {} fields, expected {} as in the header",
                fields.len(),
                self.header.len()
            );
        }
        let mut values = [0.0; 7];
        for (slot, column) in INPUT_COLUMNS.iter().enumerate() {
            let field = fields[self.positions[slot]];
            values[slot] = field.parse::<f64>().map_err(|_| {
                anyhow::anyhow!(
                    "{name} line {line_number}, column {column}: `{field}` is not a number"
                )
            })?;
        }
        let time_s = values[0];
        let time_field = fields[self.positions[0]];
        if !time_s.is_finite() {
            bail!("{name} line {line_number}, column t: `{time_field}` is not a finite time");
        }
        if time_s.abs() > self.max_abs_time_s {
            bail!(
                "{name} line {line_number}, column t: `{time_field}` s is beyond {:.3e} s, where \
                 times are too coarse for the washout's {} s steps: give times from the start of \
                 the recording",
                self.max_abs_time_s,
                self.step_s
            );
        }
        if let Some(previous) = self.previous_s
            && time_s <= previous
        {
            bail!(
                "{name} line {line_number}, column t: {time_s} s is not after the previous row's {previous} s"
            );
        }
        self.previous_s = Some(time_s);
        self.rows += 1;
        Ok(Some(MotionRow {
            time_s,
            input: CueInput {
                specific_force_mps2: [values[1], values[2], values[3]],
                angular_velocity_rad_s: [values[4], values[5], values[6]],
            },
        }))
    }

    /// Rows read so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }
}

/// The platform reference CSV, one row per washout step, streamed to a file
/// beside the destination that takes its name on [`ReferenceCsv::finish`]; a
/// run that fails leaves no output behind.
pub struct ReferenceCsv {
    path: PathBuf,
    partial: PathBuf,
    file: Option<BufWriter<File>>,
    line: String,
}

impl ReferenceCsv {
    /// Starts `path` with its header.
    pub fn create(path: &Path) -> anyhow::Result<Self> {
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let file = File::create(&partial)
            .with_context(|| format!("cannot write {}", partial.display()))?;
        let mut csv = Self {
            path: path.to_path_buf(),
            partial,
            file: Some(BufWriter::with_capacity(1 << 16, file)),
            line: String::with_capacity(512),
        };
        csv.line.push_str(OUTPUT_COLUMNS);
        csv.line.push('\n');
        csv.write_line()?;
        Ok(csv)
    }

    fn write_line(&mut self) -> anyhow::Result<()> {
        if let Some(file) = self.file.as_mut() {
            file.write_all(self.line.as_bytes())
                .with_context(|| format!("cannot write {}", self.partial.display()))?;
        }
        Ok(())
    }

    /// One row: the time, then pose, twist and twist rate.
    pub fn push(&mut self, time_s: f64, reference: &TaskTrajectory) -> anyhow::Result<()> {
        self.line.clear();
        let _ = write!(self.line, "{time_s}");
        for value in reference
            .pose
            .iter()
            .chain(reference.twist.iter())
            .chain(reference.twist_rate.iter())
        {
            let _ = write!(self.line, ",{value}");
        }
        self.line.push('\n');
        self.write_line()
    }

    /// Flushes the rows and gives the file its name.
    pub fn finish(mut self) -> anyhow::Result<()> {
        if let Some(mut file) = self.file.take() {
            file.flush()
                .with_context(|| format!("cannot write {}", self.partial.display()))?;
        }
        let renamed = std::fs::rename(&self.partial, &self.path);
        if renamed.is_err() {
            let _ = std::fs::remove_file(&self.partial);
        }
        renamed.with_context(|| format!("cannot write {}", self.path.display()))
    }
}

impl Drop for ReferenceCsv {
    fn drop(&mut self) {
        // Not finished: the run failed, so its partial output goes.
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}
