//! Loading a motioncue config file: platform, controller and washout tables.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use controller::{PlatformConfig, PlatformModel, REFERENCE_HEXAPOD_TOML};
use cueing::WashoutConfig;

/// Everything a config file sets, validated.
pub struct LoadedConfig {
    pub platform: PlatformConfig,
    pub model: PlatformModel,
    pub washout: WashoutConfig,
    /// The TOML it was read from, as written: what a run log records.
    pub text: String,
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
    match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read config {}", path.display()))?;
            load_text(&text, &path.display().to_string())
        }
        None => load_text(REFERENCE_HEXAPOD_TOML, "the reference hexapod"),
    }
}

/// Parses and validates config TOML; `source` names it in errors.
pub fn load_text(text: &str, source: &str) -> anyhow::Result<LoadedConfig> {
    let platform =
        PlatformConfig::from_toml(text).with_context(|| format!("invalid config {source}"))?;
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
        text: text.to_string(),
    })
}
