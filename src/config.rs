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
    /// Limits on every command to a motion base (`[envelope]`).
    pub envelope: motion_base::envelope::Envelope,
    /// The Moog-style bridge (`[moog]`).
    pub moog: motion_base::moog::BridgeConfig,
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
    let washout: WashoutConfig = table_or_default(&platform.washout, "washout", source)?;
    washout
        .validate()
        .with_context(|| format!("invalid config {source}"))?;
    let envelope: motion_base::envelope::Envelope =
        table_or_default(&platform.envelope, "envelope", source)?;
    envelope
        .validate()
        .with_context(|| format!("invalid config {source}"))?;
    // Every pose the envelope allows must be one the legs can reach.
    cueing::workspace::check_pose_box(&model, &envelope.pose, 0.0, "envelope.pose")
        .with_context(|| format!("invalid config {source}"))?;
    let moog: motion_base::moog::BridgeConfig = table_or_default(&platform.moog, "moog", source)?;
    moog.validate()
        .with_context(|| format!("invalid config {source}"))?;
    Ok(LoadedConfig {
        platform,
        model,
        washout,
        envelope,
        moog,
        text: text.to_string(),
    })
}

/// An optional table as `T`, or `T`'s defaults when absent.
fn table_or_default<T: serde::de::DeserializeOwned + Default>(
    table: &Option<toml::Table>,
    name: &str,
    source: &str,
) -> anyhow::Result<T> {
    match table {
        Some(table) => table
            .clone()
            .try_into::<T>()
            .map_err(|error| anyhow::anyhow!("invalid [{name}] table in {source}: {error}")),
        None => Ok(T::default()),
    }
}
