//! Options several commands share.

use std::path::PathBuf;

use clap::Args;
use pipeline::LoadedConfig;

/// Counts Ctrl-C and SIGTERM from now on.
pub fn stop_signals() -> anyhow::Result<std::sync::Arc<std::sync::atomic::AtomicU32>> {
    use anyhow::Context;
    let count = std::sync::Arc::new(std::sync::atomic::AtomicU32::new(0));
    let counter = count.clone();
    ctrlc::set_handler(move || {
        counter.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    })
    .context("cannot install the Ctrl-C and SIGTERM handler")?;
    Ok(count)
}

/// `--duration`, when given, must be a positive finite number of seconds.
pub fn check_duration(duration: Option<f64>) -> anyhow::Result<()> {
    if let Some(duration) = duration
        && !(duration.is_finite() && duration > 0.0)
    {
        anyhow::bail!("--duration {duration} is out of range: expected a positive number");
    }
    Ok(())
}

/// `--input-timeout` must be a positive finite number of seconds.
pub fn check_input_timeout(timeout_s: f64) -> anyhow::Result<()> {
    anyhow::ensure!(
        timeout_s.is_finite() && timeout_s > 0.0,
        "--input-timeout {timeout_s} is out of range: expected a positive number of seconds"
    );
    Ok(())
}

/// The `--config` option every command shares.
#[derive(Debug, Args)]
pub struct ConfigArg {
    /// Platform, controller and washout TOML; the built-in reference hexapod when absent.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl ConfigArg {
    pub fn load(&self) -> anyhow::Result<LoadedConfig> {
        pipeline::config::load(self.config.as_deref())
    }
}

/// The `--log FILE` option of the commands that run the pipeline.
#[derive(Debug, Args)]
pub struct LogArg {
    /// Record every message of the run to FILE (a motioncue run log), for
    /// `replay`, `export` and `plot`.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Let `--log` replace an existing file.
    #[arg(long, requires = "log")]
    pub overwrite: bool,
}

impl LogArg {
    /// The log asked for, created with `header`.
    pub fn create(
        &self,
        header: &pipeline::run_log::RunHeader,
    ) -> anyhow::Result<Option<pipeline::run_log::RunLog>> {
        pipeline::run_log::RunLog::create(self.log.as_deref(), header, self.overwrite)
    }
}

/// Reads a run log; says on stderr when only its first frames could be read.
pub fn read_log(path: &std::path::Path) -> anyhow::Result<pipeline::run_log::LoadedLog> {
    let log = pipeline::run_log::LoadedLog::read(path)?;
    if let Some(reason) = &log.stopped_early {
        eprintln!(
            "warning: log {}: {reason}; using the {} frames before it",
            path.display(),
            log.frames.len()
        );
    }
    Ok(log)
}
