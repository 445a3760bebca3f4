//! The classical washout's gains a tuner changes while a run goes on
//! ([`WashoutGains`]), and a change of them made ready off the control loop
//! ([`Retune`]) for [`crate::Washout::retune`] to cross-fade to.

use platform::ConfigError;
use serde::{Deserialize, Serialize};

use crate::config::{Axes, WashoutConfig};
use crate::washout::Bank;

/// The gains of the translational channel that may change mid-run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TranslationalGains {
    /// `washout.translational.scale`.
    pub scale: Axes,
    /// `washout.translational.natural_frequency_rad_s` (rad/s).
    pub natural_frequency_rad_s: Axes,
    /// `washout.translational.break_frequency_rad_s` (rad/s).
    pub break_frequency_rad_s: Axes,
}

/// The gains of the rotational channel that may change mid-run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationalGains {
    /// `washout.rotational.scale`.
    pub scale: Axes,
    /// `washout.rotational.natural_frequency_rad_s` (rad/s).
    pub natural_frequency_rad_s: Axes,
}

/// The washout gains a tuner changes at run time: the scales and high-pass
/// frequencies of both channels, named as in the `[washout]` table. Limits,
/// tilt and workspace stay as configured: the limiters after the washout keep
/// every reference inside the platform whatever these are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WashoutGains {
    pub translational: TranslationalGains,
    pub rotational: RotationalGains,
}

impl WashoutGains {
    /// The gains `config` sets.
    pub fn of(config: &WashoutConfig) -> Self {
        let (t, r) = (&config.translational, &config.rotational);
        Self {
            translational: TranslationalGains {
                scale: t.scale,
                natural_frequency_rad_s: t.natural_frequency_rad_s,
                break_frequency_rad_s: t.break_frequency_rad_s,
            },
            rotational: RotationalGains {
                scale: r.scale,
                natural_frequency_rad_s: r.natural_frequency_rad_s,
            },
        }
    }

    /// `config` with these gains instead of its own.
    pub fn applied_to(&self, config: &WashoutConfig) -> WashoutConfig {
        let mut config = *config;
        let (t, r) = (&self.translational, &self.rotational);
        config.translational.scale = t.scale;
        config.translational.natural_frequency_rad_s = t.natural_frequency_rad_s;
        config.translational.break_frequency_rad_s = t.break_frequency_rad_s;
        config.rotational.scale = r.scale;
        config.rotational.natural_frequency_rad_s = r.natural_frequency_rad_s;
        config
    }

    /// Each gain with its table (under `[washout]`) and key.
    pub fn entries(&self) -> [(&'static str, &'static str, &Axes); 5] {
        let (t, r) = (&self.translational, &self.rotational);
        [
            ("translational", "scale", &t.scale),
            (
                "translational",
                "natural_frequency_rad_s",
                &t.natural_frequency_rad_s,
            ),
            (
                "translational",
                "break_frequency_rad_s",
                &t.break_frequency_rad_s,
            ),
            ("rotational", "scale", &r.scale),
            (
                "rotational",
                "natural_frequency_rad_s",
                &r.natural_frequency_rad_s,
            ),
        ]
    }
}

/// A gain change, checked and with its filters discretised: built off the
/// control loop (it allocates), applied in it without allocating.
#[derive(Debug, Clone)]
pub struct Retune {
    pub(crate) bank: Bank,
}

impl Retune {
    /// `gains` on top of `config` (the running washout's), checked with the
    /// config loader's own checks, so a refusal names the key and the value.
    pub fn new(config: &WashoutConfig, gains: &WashoutGains) -> Result<Self, ConfigError> {
        let config = gains.applied_to(config);
        config.validate()?;
        Ok(Self {
            bank: Bank::new(&config),
        })
    }

    pub fn gains(&self) -> WashoutGains {
        WashoutGains::of(&self.bank.config)
    }
}
