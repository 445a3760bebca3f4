//! `motioncue paper`: the paper's section VI experiment for every scheme, written
//! as CSV, JSON and PNG; and `motioncue paper sweep`, the same experiment over
//! disturbance, model error and noise, on all cores.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use controller::experiment::{ExperimentRun, PaperExperiment, Start};
use controller::sweep::{SweepPlan, SweepResult, run_case, statistics};
use controller::{ControllerConfig, Scheme};
use rayon::prelude::*;
use report::paper::{Summary, SweepSummary, write_csv, write_report, write_sweep};

use crate::args::ConfigArg;

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct PaperArgs {
    #[command(subcommand)]
    command: Option<PaperCommand>,
    #[command(flatten)]
    run: ExperimentArgs,
}

#[derive(Debug, Subcommand)]
enum PaperCommand {
    /// The experiment over a grid of disturbance size and mass error and a seeded
    /// Monte Carlo over model error and noise, for every scheme: runs.csv,
    /// summary.json, plots and a table of medians and worst cases.
    Sweep(SweepArgs),
}

/// Where the run starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum StartArg {
    /// At rest at neutral while the reference already moves (the paper's figures).
    Rest,
    /// On the reference, moving with it.
    OnReference,
}

/// The experiment and what it writes, for one run per scheme or for a sweep.
#[derive(Debug, Args)]
struct ExperimentArgs {
    /// Directory for the CSV files, summary.json and the plots; created if missing.
    #[arg(long, value_name = "DIR", required = true)]
    out: Option<PathBuf>,
    #[command(flatten)]
    config: ConfigArg,
    /// Simulated time per scheme (s), at least 3.
    #[arg(long, default_value_t = 3.0)]
    duration: f64,
    /// Schemes to run, comma-separated (CTC, CTCRTS, FDORTS, FDORTS-DP, CTC-QP, FDORTS-M); all when absent.
    #[arg(long, value_delimiter = ',')]
    schemes: Vec<Scheme>,
    /// Disturbance force along the disturbed leg (N).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 100.0,
        allow_hyphen_values = true
    )]
    disturbance_n: f64,
    /// The leg the disturbance pushes, 1 to 6.
    #[arg(long, value_name = "LEG", default_value_t = 1)]
    disturbance_leg: u8,
    /// When the disturbance starts (s).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 1.0,
        allow_hyphen_values = true
    )]
    disturbance_at: f64,
    /// The plant's payload mass off the controller's model, a fraction (0.1: 10% heavier).
    #[arg(
        long,
        value_name = "FRACTION",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    mass_error: f64,
    /// The plant's centre of mass off the model's, x,y,z (m, moving frame).
    #[arg(long, value_name = "X,Y,Z", value_delimiter = ',',
          default_values_t = [0.0, 0.0, 0.0], allow_hyphen_values = true)]
    com_error_m: Vec<f64>,
    /// The plant's inertia off the model's, a fraction.
    #[arg(
        long,
        value_name = "FRACTION",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    inertia_error: f64,
    /// Standard deviation of Gaussian noise on every leg reading (m).
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    noise_m: f64,
    /// Seed of that noise.
    #[arg(long, value_name = "SEED", default_value_t = 1)]
    noise_seed: u64,
    /// How each run starts.
    #[arg(long, value_enum, default_value_t = StartArg::Rest)]
    start: StartArg,
    /// The shaper's pull-back gain on pose error, A_p (1/s^2); the config's when absent.
    #[arg(long, value_name = "GAIN")]
    shaper_ap: Option<f64>,
    /// The shaper's pull-back gain on velocity error, A_d (1/s); the config's when absent.
    #[arg(long, value_name = "GAIN")]
    shaper_ad: Option<f64>,
}

#[derive(Debug, Args)]
struct SweepArgs {
    #[command(flatten)]
    experiment: ExperimentArgs,
    /// Disturbance sizes of the grid (N), comma-separated.
    #[arg(long, value_name = "N,...", value_delimiter = ',',
          default_values_t = SweepPlan::default().disturbances_n, allow_hyphen_values = true)]
    disturbances: Vec<f64>,
    /// Mass errors of the grid (fractions), comma-separated.
    #[arg(long, value_name = "FRACTION,...", value_delimiter = ',',
          default_values_t = SweepPlan::default().mass_errors, allow_hyphen_values = true)]
    mass_errors: Vec<f64>,
    /// Monte Carlo runs per scheme (0 for none).
    #[arg(long, default_value_t = SweepPlan::default().runs)]
    runs: usize,
    /// Seed of the Monte Carlo draws.
    #[arg(long, default_value_t = SweepPlan::default().seed)]
    seed: u64,
    /// Monte Carlo mass error, uniform in +-this fraction.
    #[arg(long, value_name = "FRACTION", default_value_t = SweepPlan::default().max_mass_error)]
    max_mass_error: f64,
    /// Monte Carlo inertia error, uniform in +-this fraction.
    #[arg(long, value_name = "FRACTION", default_value_t = SweepPlan::default().max_inertia_error)]
    max_inertia_error: f64,
    /// Monte Carlo centre-of-mass error, uniform in +-this per axis (m).
    #[arg(long, value_name = "M", default_value_t = SweepPlan::default().max_com_error_m)]
    max_com_error_m: f64,
    /// Monte Carlo encoder noise, uniform in 0 to this (m).
    #[arg(long, value_name = "M", default_value_t = SweepPlan::default().max_noise_m, allow_hyphen_values = true)]
    max_noise_m: f64,
}

/// The loaded config's controller with the shaper gains given, the experiment,
/// the schemes and the output directory (created).
struct Prepared {
    model: platform::PlatformModel,
    controller: ControllerConfig,
    experiment: PaperExperiment,
    schemes: Vec<Scheme>,
    out: PathBuf,
}

impl ExperimentArgs {
    fn prepare(&self) -> anyhow::Result<Prepared> {
        let loaded = self.config.load()?;
        let mut controller = loaded.controller;
        if let Some(ap) = self.shaper_ap {
            controller.shaper.ap = ap;
        }
        if let Some(ad) = self.shaper_ad {
            controller.shaper.ad = ad;
        }
        controller
            .validate()
            .context("--shaper-ap or --shaper-ad")?;
        let &[com_x, com_y, com_z] = self.com_error_m.as_slice() else {
            anyhow::bail!(
                "--com-error-m {:?}: expected three offsets X,Y,Z (m)",
                self.com_error_m
            );
        };
        let experiment = PaperExperiment {
            duration_s: self.duration,
            disturbance_leg: self.disturbance_leg,
            disturbance_n: self.disturbance_n,
            disturbance_start_s: self.disturbance_at,
            start: match self.start {
                StartArg::Rest => Start::Rest,
                StartArg::OnReference => Start::OnReference,
            },
            mass_error: self.mass_error,
            com_error_m: [com_x, com_y, com_z],
            inertia_error: self.inertia_error,
            noise_m: self.noise_m,
            noise_seed: self.noise_seed,
            ..PaperExperiment::default()
        };
        experiment.validate()?;
        let schemes = if self.schemes.is_empty() {
            Scheme::ALL.to_vec()
        } else {
            self.schemes.clone()
        };
        let out = self.out.clone().context("--out DIR is required")?;
        std::fs::create_dir_all(&out)
            .with_context(|| format!("cannot create {}", out.display()))?;
        Ok(Prepared {
            model: loaded.model,
            controller,
            experiment,
            schemes,
            out,
        })
    }
}

pub fn run(args: PaperArgs, out: &mut impl Write) -> anyhow::Result<()> {
    match args.command {
        Some(PaperCommand::Sweep(sweep)) => run_sweep(sweep, out),
        None => run_once(args.run, out),
    }
}

fn run_once(args: ExperimentArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let prepared = args.prepare()?;
    let mut runs = Vec::with_capacity(prepared.schemes.len());
    for scheme in &prepared.schemes {
        let run = prepared
            .experiment
            .run(
                scheme.name(),
                &prepared.model,
                &prepared.controller,
                scheme.features(),
            )
            .with_context(|| format!("scheme {scheme} did not start"))?;
        write_csv(&prepared.out.join(format!("{scheme}.csv")), &run)?;
        runs.push(run);
    }
    let summary = Summary {
        platform: prepared.model.name(),
        experiment: &prepared.experiment,
        controller: &prepared.controller,
        schemes: runs.iter().map(ExperimentRun::summary).collect(),
    };
    write_report(
        &prepared.out,
        &summary,
        &runs,
        prepared.model.force_limit_n(),
        out,
    )
}

fn run_sweep(args: SweepArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let prepared = args.experiment.prepare()?;
    let plan = SweepPlan {
        disturbances_n: args.disturbances,
        mass_errors: args.mass_errors,
        runs: args.runs,
        seed: args.seed,
        max_mass_error: args.max_mass_error,
        max_inertia_error: args.max_inertia_error,
        max_com_error_m: args.max_com_error_m,
        max_noise_m: args.max_noise_m,
    };
    plan.validate()?;
    let cases = plan.cases(&prepared.experiment, &prepared.schemes);
    // Every case is checked before any runs, so a bad value stops the sweep at once.
    for case in &cases {
        case.experiment
            .validate()
            .with_context(|| format!("sweep {} case {}", case.kind.name(), case.index))?;
    }
    let started = std::time::Instant::now();
    let progress = indicatif::ProgressBar::new(cases.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs ({eta} left)",
        )
        .context("progress bar template")?,
    );
    let results: Vec<SweepResult> = cases
        .par_iter()
        .map(|case| {
            let result = run_case(case, &prepared.model, &prepared.controller);
            progress.inc(1);
            result.with_context(|| format!("{} case {} did not start", case.scheme, case.index))
        })
        .collect::<anyhow::Result<_>>()?;
    progress.finish_and_clear();
    let summary = SweepSummary {
        platform: prepared.model.name(),
        plan: &plan,
        experiment: &prepared.experiment,
        controller: &prepared.controller,
        statistics: statistics(&results, &prepared.schemes),
    };
    write_sweep(&prepared.out, &summary, &results, out)?;
    writeln!(
        out,
        "{} runs on {} threads in {:.1} s",
        results.len(),
        rayon::current_num_threads(),
        started.elapsed().as_secs_f64()
    )?;
    Ok(())
}
