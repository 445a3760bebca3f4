//! What `paper` writes: a CSV per scheme, summary.json, PNG plots and a table;
//! and what `paper sweep` writes: runs.csv, summary.json, plots and a table.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use anyhow::Context;
use controller::experiment::{ExperimentRun, ExperimentSample, PaperExperiment, RunSummary};
use controller::sweep::{CaseKind, SchemeStatistics, Spread, SweepPlan, SweepResult};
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
    draw_plots(dir, summary.experiment, runs, force_limit_n)?;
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

/// Where a run that stopped early ended on a panel: its last sample.
fn divergence_markers(
    runs: &[ExperimentRun],
    value: impl Fn(&ExperimentSample) -> f64,
) -> Vec<(f64, f64, String)> {
    runs.iter()
        .filter(|run| run.failure.is_some())
        .filter_map(|run| {
            let last = run.samples.last()?;
            Some((last.time_s, value(last), format!("{} diverged", run.name)))
        })
        .collect()
}

/// One series per run (the plots give each its own colour and dash, so
/// traces that coincide stay visible).
fn run_series(runs: &[ExperimentRun], value: impl Fn(&ExperimentSample) -> f64) -> Vec<Series> {
    runs.iter()
        .map(|run| series(run, run.name.clone(), &value))
        .collect()
}

/// The pose on `axis` against the reference, which is drawn over the whole
/// experiment, whichever runs stopped early.
fn axis_panel(
    experiment: &PaperExperiment,
    runs: &[ExperimentRun],
    axis: usize,
    unit: &str,
) -> Panel {
    let period_s = 1e-3;
    let steps = (experiment.duration_s / period_s).round() as usize;
    let reference = Series {
        name: "reference".into(),
        points: (0..steps)
            .map(|step| {
                let time_s = step as f64 * period_s;
                (time_s, experiment.reference(time_s).pose[axis])
            })
            .collect(),
        dashed: true,
    };
    // The runs first, so each keeps its colour on every panel.
    let mut all = run_series(runs, |s| s.actual[axis]);
    all.push(reference);
    Panel {
        title: format!("{} tracking", AXES[axis]),
        y_label: format!("{} ({unit})", AXES[axis]),
        series: all,
        limits: Vec::new(),
        markers: divergence_markers(runs, |s| s.actual[axis]),
    }
}

/// The tracking error on `axis` (actual - reference) scaled to mm or mrad, so
/// the millimetres the comparisons rest on are visible.
fn error_panel(runs: &[ExperimentRun], axis: usize, unit: &str) -> Panel {
    let error = move |s: &ExperimentSample| (s.actual[axis] - s.reference[axis]) * 1e3;
    Panel {
        title: format!("{} error, actual - reference", AXES[axis]),
        y_label: format!("{} error ({unit})", AXES[axis]),
        series: run_series(runs, error),
        limits: Vec::new(),
        markers: divergence_markers(runs, error),
    }
}

fn draw_plots(
    dir: &Path,
    experiment: &PaperExperiment,
    runs: &[ExperimentRun],
    force_limit_n: f64,
) -> anyhow::Result<()> {
    for (axis, file) in [(0, "x.png"), (1, "y.png"), (2, "z.png")] {
        plots::draw(
            &dir.join(file),
            &format!("{} axis (paper fig. {})", AXES[axis], 4 + axis),
            "t (s)",
            &[
                axis_panel(experiment, runs, axis, "m"),
                error_panel(runs, axis, "mm"),
            ],
        )?;
    }
    let rotations: Vec<Panel> = (3..6)
        .flat_map(|axis| {
            [
                axis_panel(experiment, runs, axis, "rad"),
                error_panel(runs, axis, "mrad"),
            ]
        })
        .collect();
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
                markers: Vec::new(),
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
            markers: Vec::new(),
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

/// What a sweep's summary.json holds.
#[derive(Serialize)]
pub struct SweepSummary<'a> {
    pub platform: &'a str,
    pub plan: &'a SweepPlan,
    /// The settings the sweep does not vary.
    pub experiment: &'a PaperExperiment,
    pub controller: &'a controller::ControllerConfig,
    pub statistics: Vec<SchemeStatistics>,
}

/// Writes `runs.csv`, summary.json and the plots into `dir`, then prints the
/// table of medians and worst cases.
pub fn write_sweep(
    dir: &Path,
    summary: &SweepSummary<'_>,
    results: &[SweepResult],
    out: &mut impl Write,
) -> anyhow::Result<()> {
    write_sweep_csv(&dir.join("runs.csv"), results)?;
    let summary_path = dir.join("summary.json");
    std::fs::write(&summary_path, serde_json::to_string_pretty(summary)? + "\n")
        .with_context(|| format!("cannot write {}", summary_path.display()))?;
    draw_sweep(dir, summary, results)?;
    write_sweep_table(out, &summary.statistics)?;
    writeln!(out, "wrote {}", dir.display())?;
    Ok(())
}

/// The columns of `runs.csv`, one row per run.
pub const SWEEP_COLUMNS: [&str; 23] = [
    "kind",
    "index",
    "scheme",
    "disturbance_n",
    "mass_error",
    "com_error_x_m",
    "com_error_y_m",
    "com_error_z_m",
    "inertia_error",
    "noise_m",
    "early_x_m",
    "early_y_m",
    "early_z_m",
    "late_x_m",
    "late_y_m",
    "late_z_m",
    "max_abs_leg_force_n",
    "max_abs_demanded_force_n",
    "saturated_fraction",
    "estimate_error_n",
    "diverged",
    "duration_s",
    "failure",
];

fn write_sweep_csv(path: &Path, results: &[SweepResult]) -> anyhow::Result<()> {
    let mut text = SWEEP_COLUMNS.join(",");
    text.push('\n');
    for result in results {
        let (case, summary) = (&result.case, &result.summary);
        let experiment = &case.experiment;
        let early = &summary.windows["0-1"].rms_error_m;
        let late = &summary.windows["1-3"].rms_error_m;
        let failure = result
            .failure
            .as_deref()
            .unwrap_or("")
            .replace([',', '"', '\n'], " ");
        writeln!(
            text,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{failure}",
            case.kind.name(),
            case.index,
            case.scheme.name(),
            experiment.disturbance_n,
            experiment.mass_error,
            experiment.com_error_m[0],
            experiment.com_error_m[1],
            experiment.com_error_m[2],
            experiment.inertia_error,
            experiment.noise_m,
            early.x,
            early.y,
            early.z,
            late.x,
            late.y,
            late.z,
            summary.max_abs_leg_force_n,
            summary.max_abs_demanded_force_n,
            summary.saturated_fraction,
            result.estimate_error_n,
            summary.diverged,
            summary.duration_s,
        )?;
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// The size of the late-window RMS error over x, y and z (mm); NaN (a gap in a
/// plot) for a run that diverged.
fn late_error_mm(result: &SweepResult) -> f64 {
    if result.summary.diverged {
        return f64::NAN;
    }
    let late = &result.summary.windows["1-3"].rms_error_m;
    (late.x * late.x + late.y * late.y + late.z * late.z).sqrt() * 1e3
}

/// The grid value of `values` nearest `wanted`.
fn nearest(values: &[f64], wanted: f64) -> Option<f64> {
    values
        .iter()
        .copied()
        .min_by(|a, b| (a - wanted).abs().total_cmp(&(b - wanted).abs()))
}

/// Late-window error, saturated fraction and estimate error against the
/// disturbance (at the grid's mass error nearest 0) and against the mass error
/// (at the disturbance nearest the base experiment's). Diverged runs leave a gap.
fn draw_sweep(
    dir: &Path,
    summary: &SweepSummary<'_>,
    results: &[SweepResult],
) -> anyhow::Result<()> {
    let grid: Vec<&SweepResult> = results
        .iter()
        .filter(|result| result.case.kind == CaseKind::Grid)
        .collect();
    if grid.is_empty() {
        return Ok(());
    }
    let plan = summary.plan;
    let schemes: Vec<&str> = summary
        .statistics
        .iter()
        .filter(|stats| stats.kind == CaseKind::Grid)
        .map(|stats| stats.scheme.as_str())
        .collect();
    type Figure = (&'static str, &'static str, fn(&SweepResult) -> f64);
    let figures: [Figure; 3] = [
        (
            "late-window (1-3 s) tracking error",
            "RMS |x, y, z| (mm)",
            late_error_mm,
        ),
        ("saturated ticks", "fraction of ticks", |result| {
            result.summary.saturated_fraction
        }),
        (
            "disturbance estimate error at the end",
            "estimate - truth (N)",
            |result| result.estimate_error_n,
        ),
    ];
    let panels = |along: &dyn Fn(&SweepResult) -> Option<f64>| -> Vec<Panel> {
        figures
            .iter()
            .map(|(title, unit, figure)| Panel {
                title: title.to_string(),
                y_label: unit.to_string(),
                series: schemes
                    .iter()
                    .map(|scheme| Series {
                        name: scheme.to_string(),
                        points: grid
                            .iter()
                            .filter(|result| result.case.scheme.name() == *scheme)
                            .filter_map(|result| along(result).map(|x| (x, figure(result))))
                            .collect(),
                        dashed: false,
                    })
                    .collect(),
                limits: Vec::new(),
                markers: Vec::new(),
            })
            .collect()
    };
    if let Some(mass_error) = nearest(&plan.mass_errors, 0.0) {
        let along = |result: &SweepResult| {
            (result.case.experiment.mass_error == mass_error)
                .then_some(result.case.experiment.disturbance_n)
        };
        plots::draw(
            &dir.join("sweep_disturbance.png"),
            &format!("Against the disturbance, mass error {mass_error:+} (gaps: diverged)"),
            "disturbance (N)",
            &panels(&along),
        )?;
    }
    if let Some(disturbance) = nearest(&plan.disturbances_n, summary.experiment.disturbance_n) {
        let along = |result: &SweepResult| {
            (result.case.experiment.disturbance_n == disturbance)
                .then_some(result.case.experiment.mass_error * 100.0)
        };
        plots::draw(
            &dir.join("sweep_mass_error.png"),
            &format!("Against the mass error, disturbance {disturbance} N (gaps: diverged)"),
            "plant mass off the model (%)",
            &panels(&along),
        )?;
    }
    Ok(())
}

/// Medians and worst cases per scheme, grid and Monte Carlo.
fn write_sweep_table(out: &mut impl Write, statistics: &[SchemeStatistics]) -> anyhow::Result<()> {
    writeln!(
        out,
        "{:<12} {:<10} {:>5} {:>4} | {:>15} {:>15} {:>15} | {:>13} | {:>13} | {:>13}",
        "part",
        "scheme",
        "runs",
        "div",
        "1-3 x mm med/max",
        "1-3 y mm med/max",
        "1-3 z mm med/max",
        "sat % med/max",
        "demand kN",
        "|est err| N"
    )?;
    let pair = |spread: &Spread, scale: f64| {
        let show = |value: f64| {
            let scaled = value * scale;
            if !scaled.is_finite() {
                "inf".to_string()
            } else if scaled.abs() < 1e5 {
                format!("{scaled:.1}")
            } else {
                format!("{scaled:.1e}")
            }
        };
        format!("{}/{}", show(spread.median), show(spread.worst))
    };
    for stats in statistics {
        writeln!(
            out,
            "{:<12} {:<10} {:>5} {:>4} | {:>16} {:>16} {:>16} | {:>13} | {:>13} | {:>13}",
            stats.kind.name(),
            stats.scheme,
            stats.runs,
            stats.diverged,
            pair(&stats.late_error.x_m, 1e3),
            pair(&stats.late_error.y_m, 1e3),
            pair(&stats.late_error.z_m, 1e3),
            pair(&stats.saturated_fraction, 100.0),
            pair(&stats.max_abs_demanded_force_n, 1e-3),
            pair(&stats.estimate_error_n, 1.0),
        )?;
    }
    Ok(())
}
