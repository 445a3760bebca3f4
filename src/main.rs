//! `motioncue`: the motion-cueing server's command line.

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod args;
mod cue_cli;
mod dashboard_cli;
mod fly_cli;
mod listen_cli;
mod lockstep_run;
mod log_cli;
mod paper_cli;
mod park_cli;
mod platform_cli;
mod serve_cli;
mod sim_base_cli;
mod sources;

/// Open motion-cueing server for flight simulators on 6-DOF Stewart platforms.
#[derive(Debug, Parser)]
#[command(name = "motioncue", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fly JSBSim, washout, controller and plant in one process (the main job):
    /// CSV, summary.json and plots in --out. With no options, the c172x take-off.
    Fly(fly_cli::FlyArgs),
    /// Take aircraft motion from an external simulator over UDP (X-Plane DATA or
    /// RREF, FlightGear, JSBSim socket CSV or native) and drive the platform in
    /// real time.
    Listen(listen_cli::ListenArgs),
    /// Inspect a platform geometry: describe it, and solve inverse and forward kinematics.
    #[command(subcommand)]
    Platform(platform_cli::PlatformCommand),
    /// Run the paper's section VI experiment for every control scheme: CSV,
    /// summary.json and PNG plots in --out, and a table on stdout.
    Paper(paper_cli::PaperArgs),
    /// Run the washout offline: aircraft motion CSV in, platform reference CSV out,
    /// with a vestibular fidelity report.
    Cue(cue_cli::CueArgs),
    /// Re-run cueing, controller and plant from a run log's aircraft motion and
    /// compare the actuator commands with the log's, bit for bit.
    Replay(log_cli::ReplayArgs),
    /// Play a run log back at real speed in the dashboard's page, with pause
    /// and seek.
    Dashboard(dashboard_cli::DashboardArgs),
    /// Write a run log's messages as CSV, one file per message type.
    Export(log_cli::ExportArgs),
    /// Draw PNG plots of a run log.
    Plot(log_cli::PlotArgs),
    /// Run the pipeline as separate processes joined by iceoryx2: input, cueing,
    /// controller and plant. Ctrl-C or SIGTERM parks the platform, then exits.
    Serve(serve_cli::ServeArgs),
    /// Ask a running server to park and exit (as Ctrl-C in its terminal would),
    /// from another terminal or a stop-button script; --emergency parks as
    /// fast as the envelope allows.
    Park(park_cli::ParkArgs),
    /// Run one stage of `serve` by itself.
    Stage(serve_cli::StageArgs),
    /// A simulated Moog-style motion base on a UDP port.
    SimBase(sim_base_cli::SimBaseArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("MOTIONCUE_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let mut stdout = std::io::stdout().lock();
    let result = match cli.command {
        Command::Fly(args) => fly_cli::run(args, &mut stdout),
        Command::Listen(args) => listen_cli::run(args, &mut stdout),
        Command::Platform(command) => platform_cli::run(command, &mut stdout),
        Command::Paper(args) => paper_cli::run(args, &mut stdout),
        Command::Cue(args) => cue_cli::run(args, &mut stdout),
        Command::Replay(args) => log_cli::replay(args, &mut stdout),
        Command::Dashboard(args) => dashboard_cli::run(args, &mut stdout),
        Command::Export(args) => log_cli::export(args, &mut stdout),
        Command::Plot(args) => log_cli::plot(args, &mut stdout),
        Command::Serve(args) => serve_cli::serve(args, &mut stdout),
        Command::Stage(args) => serve_cli::stage(args, &mut stdout),
        Command::Park(args) => park_cli::run(args, &mut stdout),
        Command::SimBase(args) => sim_base_cli::run(args, &mut stdout),
    };
    match result.and_then(|()| stdout.flush().map_err(anyhow::Error::from)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn command_line_is_well_formed() {
        super::Cli::command().debug_assert();
    }
}
