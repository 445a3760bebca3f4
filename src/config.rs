//! Loading a motioncue config file: platform, controller and washout tables.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use controller::{PlatformConfig, PlatformModel};
use cueing::WashoutConfig;

/// Everything a config file sets, validated.
pub struct LoadedConfig {
    pub platform: PlatformConfig,
    pub model: PlatformModel,
    pub washout: WashoutConfig,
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
        load(self.config.as_deref())
    }
}

/// Reads and validates `path`, or the built-in reference hexapod.
pub fn load(path: Option<&Path>) -> anyhow::Result<LoadedConfig> {
    let platform = match path {
        Some(path) => PlatformConfig::from_file(path)?,
        None => PlatformConfig::reference_hexapod(),
    };
    let source = path.map_or_else(
        || "the reference hexapod".to_string(),
        |path| path.display().to_string(),
    );
    let model = platform
        .validate()
        .with_context(|| format!("invalid config {source}"))?;
    let washout = match &platform.washout {
        Some(table) => table
            .clone()
            .try_into::<WashoutConfig>()
            .map_err(|error| anyhow::anyhow!("invalid [washout] table in {source}: {error}"))?,
        None => WashoutConfig::default(),
    };
    washout
        .validate()
        .with_context(|| format!("invalid config {source}"))?;
    Ok(LoadedConfig {
        platform,
        model,
        washout,
    })
}
