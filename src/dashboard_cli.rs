//! `motioncue dashboard LOG`: a run log played back at real speed in the
//! dashboard's page, with pause and seek (docs/dashboard.md).

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use dashboard::RunDescription;
use dashboard::playback::{Recorded, play};

#[derive(Debug, Args)]
pub struct DashboardArgs {
    /// The run log to play back.
    #[arg(value_name = "LOG")]
    log: PathBuf,
    /// Where to serve the page: PORT or HOST:PORT, port 0 for any free one.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8080",
          value_parser = crate::sources::parse_address)]
    address: SocketAddr,
}

pub fn run(args: DashboardArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let log = crate::args::read_log(&args.log)?;
    let loaded = log.header.config(&args.log)?;
    let recorded = Recorded::of(&log).with_context(|| format!("log {}", args.log.display()))?;
    let source = format!("log {} ({})", args.log.display(), log.header.source);
    let mut description = RunDescription::new("dashboard", &source, &loaded, &log.header.scheme);
    description.duration_s = Some(recorded.duration_s());
    let stop = crate::args::stop_signals()?;
    let (requests, received) = std::sync::mpsc::channel();
    let (_server, writer) =
        crate::args::start_dashboard(args.address, description, None, Some(requests), None, out)?;
    writeln!(
        out,
        "playing {} ({:.1} s) at real speed; Ctrl-C stops",
        args.log.display(),
        recorded.duration_s()
    )?;
    out.flush()?;
    play(&recorded, writer, received, &stop);
    Ok(())
}
