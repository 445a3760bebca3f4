//! What `paper` writes: a CSV per scheme, summary.json, PNG plots and a table.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use anyhow::Context;
use controller::experiment::{ExperimentRun, ExperimentSample, PaperExperiment, RunSummary};
use serde::Serialize;

use crate::plots::{self, Panel, Series};

/// What summary.json holds.
#[derive(Serialize)]
pub struct Summary<'a> {
    pub platform: &'a str,
    pub experiment: &'a PaperExperiment,
    pub controller: &'a controller::ControllerConfig,
    pub schemes: Vec<RunSummary>,
}

/// Writes summary.json and the plots into `dir`, then prints the table.
pub fn write_report(
    dir: &Path,
    summary: &Summary<'_>,
    runs: &[ExperimentRun],
    force_limit_n: f64,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    let summary_path = dir.join("summary.json");
    std::fs::write(&summary_path, serde_json::to_string_pretty(summary)? + "\n")
        .with_context(|| format!("cannot write {}", summary_path.display()))?;
    draw_plots(dir, runs, force_limit_n)?;
    write_table(out, &summary.schemes, runs)?;
    writeln!(out, "wrote {}", dir.display())?;
    Ok(())
}

const AXES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// `<scheme>.csv`: one row per sample.
pub fn write_csv(path: &Path, run: &ExperimentRun) -> anyhow::Result<()> {
    let mut text = String::with_capacity(run.samples.len() * 900);
    let mut header = vec!["t".to_string()];
    for prefix in ["ref", "shaped", "actual"] {
        header.extend(AXES.iter().map(|axis| format!("{prefix}_{axis}")));
    }
    for prefix in [
        "force_n",
        "demanded_n",
        "saturated",
        "disturbance_true_n",
        "disturbance_est_n",
    ] {
        header.extend((1..=6).map(|leg| format!("{prefix}_{leg}")));
    }
    text.push_str(&header.join(","));
    text.push('\n');
    for sample in &run.samples {
        write!(text, "{}", sample.time_s)?;
        for vector in [&sample.reference, &sample.shaped, &sample.actual] {
            for value in vector.iter() {
                write!(text, ",{value}")?;
            }
        }
        for vector in [&sample.leg_force_n, &sample.demanded_force_n] {
            for value in vector.iter() {
                write!(text, ",{value}")?;
            }
        }
        for leg in 0..6 {
            write!(text, ",{}", (sample.saturated_mask >> leg) & 1)?;
        }
        for vector in [&sample.true_disturbance_n, &sample.estimated_disturbance_n] {
            for value in vector.iter() {
                write!(text, ",{value}")?;
            }
        }
        text.push('\n');
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

fn series(run: &ExperimentRun, name: String, value: impl Fn(&ExperimentSample) -> f64) -> Series {
    Series {
        name,
        points: run.samples.iter().map(|s| (s.time_s, value(s))).collect(),
        dashed: false,
    }
}

fn axis_panel(runs: &[ExperimentRun], axis: usize, unit: &str) -> Panel {
    let mut all = Vec::with_capacity(runs.len() + 1);
    if let Some(first) = runs.first() {
        let mut reference = series(first, "reference".into(), |s| s.reference[axis]);
        reference.dashed = true;
        all.push(reference);
    }
    all.extend(
        runs.iter()
            .map(|run| series(run, run.name.clone(), |s| s.actual[axis])),
    );
    Panel {
        title: format!("{} tracking", AXES[axis]),
        y_label: format!("{} ({unit})", AXES[axis]),
        series: all,
        limits: Vec::new(),
    }
}

fn draw_plots(dir: &Path, runs: &[ExperimentRun], force_limit_n: f64) -> anyhow::Result<()> {
    for (axis, file) in [(0, "x.png"), (1, "y.png"), (2, "z.png")] {
        let panel = axis_panel(runs, axis, "m");
        plots::draw(
            &dir.join(file),
            &format!("{} axis (paper fig. {})", AXES[axis], 4 + axis),
            "t (s)",
            &[panel],
        )?;
    }
    let rotations: Vec<Panel> = (3..6).map(|axis| axis_panel(runs, axis, "rad")).collect();
    plots::draw(
        &dir.join("rotations.png"),
        "Rotations (paper fig. 7)",
        "t (s)",
        &rotations,
    )?;

    let observed: Vec<&ExperimentRun> = runs
        .iter()
        .filter(|run| {
            run.samples
                .iter()
                .any(|s| s.estimated_disturbance_n.amax() > 0.0)
        })
        .collect();
    let disturbance: Vec<Panel> = (0..6)
        .map(|leg| {
            let mut all = Vec::new();
            if let Some(first) = runs.first() {
                let mut truth = series(first, "true".into(), |s| s.true_disturbance_n[leg]);
                truth.dashed = true;
                all.push(truth);
            }
            all.extend(observed.iter().map(|run| {
                series(run, format!("{} estimate", run.name), |s| {
                    s.estimated_disturbance_n[leg]
                })
            }));
            Panel {
                title: format!("leg {}", leg + 1),
                y_label: "disturbance (N)".into(),
                series: all,
                limits: Vec::new(),
            }
        })
        .collect();
    plots::draw(
        &dir.join("disturbance.png"),
        "Disturbance estimate per leg (paper fig. 8)",
        "t (s)",
        &disturbance,
    )?;

    let forces: Vec<Panel> = runs
        .iter()
        .map(|run| Panel {
            title: format!("{} actuator forces", run.name),
            y_label: "force (N)".into(),
            series: (0..6)
                .map(|leg| series(run, format!("leg {}", leg + 1), |s| s.leg_force_n[leg]))
                .collect(),
            limits: vec![
                (force_limit_n, format!("+{force_limit_n} N limit")),
                (-force_limit_n, format!("-{force_limit_n} N limit")),
            ],
        })
        .collect();
    plots::draw(&dir.join("forces.png"), "Actuator forces", "t (s)", &forces)
}

/// The table of errors, forces and saturation per scheme.
fn write_table(
    out: &mut impl Write,
    summaries: &[RunSummary],
    runs: &[ExperimentRun],
) -> anyhow::Result<()> {
    writeln!(
        out,
        "{:<10} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} | {:>8} {:>8} | {:>7} {:>6} {:>9} {:>8}",
        "scheme",
        "x mm",
        "y mm",
        "z mm",
        "roll mr",
        "pitch mr",
        "yaw mr",
        "1-3 x mm",
        "1-3 z mm",
        "max F N",
        "sat %",
        "leg 1 est",
        "diverged"
    )?;
    for (summary, run) in summaries.iter().zip(runs) {
        let errors = &summary.errors;
        let late = &summary.windows["1-3"];
        writeln!(
            out,
            "{:<10} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} | {:>8.2} {:>8.2} | {:>7.0} {:>6.1} {:>9.1} {:>8}",
            summary.name,
            errors.rms_error_m.x * 1e3,
            errors.rms_error_m.y * 1e3,
            errors.rms_error_m.z * 1e3,
            errors.rms_error_rad.roll * 1e3,
            errors.rms_error_rad.pitch * 1e3,
            errors.rms_error_rad.yaw * 1e3,
            late.rms_error_m.x * 1e3,
            late.rms_error_m.z * 1e3,
            summary.max_abs_leg_force_n,
            summary.saturated_fraction * 100.0,
            summary.disturbance_estimate_n[0],
            if summary.diverged { "yes" } else { "no" },
        )?;
        if let Some(failure) = &run.failure {
            writeln!(out, "           {failure}")?;
        }
    }
    Ok(())
}
