//! `motioncue`: the motion-cueing server's command line.

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod config;
mod cue_cli;
mod paper_cli;
mod platform_cli;
mod plots;

/// Open motion-cueing server for flight simulators on 6-DOF Stewart platforms.
#[derive(Debug, Parser)]
#[command(name = "motioncue", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Inspect a platform geometry: describe it, and solve inverse and forward kinematics.
    #[command(subcommand)]
    Platform(platform_cli::PlatformCommand),
    /// Run the paper's section VI experiment for every control scheme: CSV,
    /// summary.json and PNG plots in --out, and a table on stdout.
    Paper(paper_cli::PaperArgs),
    /// Run the washout offline: aircraft motion CSV in, platform reference CSV out,
    /// with a vestibular fidelity report.
    Cue(cue_cli::CueArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut stdout = std::io::stdout().lock();
    let result = match cli.command {
        Command::Platform(command) => platform_cli::run(command, &mut stdout),
        Command::Paper(args) => paper_cli::run(args, &mut stdout),
        Command::Cue(args) => cue_cli::run(args, &mut stdout),
    };
    match result.and_then(|()| stdout.flush().map_err(anyhow::Error::from)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
