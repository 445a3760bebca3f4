//! `motioncue paper`: the paper's section VI experiment for every scheme, written
//! as CSV, JSON and PNG.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use controller::Scheme;
use controller::experiment::{ExperimentRun, ExperimentSample, PaperExperiment, RunSummary};
use serde::Serialize;

use crate::args::ConfigArg;
use crate::plots::{self, Panel, Series};

#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Directory for the CSV files, summary.json and the plots; created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    #[command(flatten)]
    config: ConfigArg,
    /// Simulated time per scheme (s), at least 3.
    #[arg(long, default_value_t = 3.0)]
    duration: f64,
    /// Schemes to run, comma-separated (CTC, CTCRTS, FDORTS, FDORTS-DP); all when absent.
    #[arg(long, value_delimiter = ',')]
    schemes: Vec<Scheme>,
}

#[derive(Serialize)]
struct Summary<'a> {
    platform: &'a str,
    experiment: &'a PaperExperiment,
    controller: &'a controller::ControllerConfig,
    schemes: Vec<RunSummary>,
}

pub fn run(args: PaperArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load()?;
    let (controller, model) = (loaded.controller, loaded.model);
    let experiment = PaperExperiment {
        duration_s: args.duration,
        ..PaperExperiment::default()
    };
    let schemes = if args.schemes.is_empty() {
        Scheme::ALL.to_vec()
    } else {
        args.schemes.clone()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let mut runs = Vec::with_capacity(schemes.len());
    for scheme in &schemes {
        let run = experiment
            .run(scheme.name(), &model, &controller, scheme.features())
            .with_context(|| format!("scheme {scheme} did not start"))?;
        write_csv(&args.out.join(format!("{scheme}.csv")), &run)?;
        runs.push(run);
    }
    let summary = Summary {
        platform: model.name(),
        experiment: &experiment,
        controller: &controller,
        schemes: runs.iter().map(ExperimentRun::summary).collect(),
    };
    let summary_path = args.out.join("summary.json");
    std::fs::write(
        &summary_path,
        serde_json::to_string_pretty(&summary)? + "\n",
    )
    .with_context(|| format!("cannot write {}", summary_path.display()))?;
    draw_plots(&args.out, &runs, model.force_limit_n())?;
    write_table(out, &summary.schemes, &runs)?;
    writeln!(out, "wrote {}", args.out.display())?;
    Ok(())
}

const AXES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

fn write_csv(path: &Path, run: &ExperimentRun) -> anyhow::Result<()> {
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
