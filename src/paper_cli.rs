//! `motioncue paper`: the paper's section VI experiment for every scheme, written
//! as CSV, JSON and PNG.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use controller::Scheme;
use controller::experiment::{ExperimentRun, PaperExperiment};
use report::paper::{Summary, write_csv, write_report};

use crate::args::ConfigArg;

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
    write_report(&args.out, &summary, &runs, model.force_limit_n(), out)
}
