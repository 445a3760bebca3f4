//! Options several commands share.

use std::path::PathBuf;

use clap::Args;
use pipeline::LoadedConfig;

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
}
