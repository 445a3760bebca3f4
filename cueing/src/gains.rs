//! The gains a tuner changes while a run goes on: the classical washout's
//! ([`WashoutGains`]) or the MPC's ([`MpcGains`]), and a change of them made
//! ready off the control loop ([`Retune`]) for [`crate::Washout::retune`] to
//! cross-fade to or [`crate::MpcCueing::retune`] to plan with.

use platform::ConfigError;
use serde::{Deserialize, Serialize};

use crate::config::{Axes, WashoutConfig};
use crate::mpc::{Algorithm, CueingConfig, MpcConfig, MpcGains, NewPlan};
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

    /// Each gain with its config table and key.
    pub fn entries(&self) -> [(&'static str, &'static str, &[f64]); 5] {
        const TRANSLATIONAL: &str = "washout.translational";
        const ROTATIONAL: &str = "washout.rotational";
        let (t, r) = (&self.translational, &self.rotational);
        [
            (TRANSLATIONAL, "scale", &t.scale),
            (
                TRANSLATIONAL,
                "natural_frequency_rad_s",
                &t.natural_frequency_rad_s,
            ),
            (
                TRANSLATIONAL,
                "break_frequency_rad_s",
                &t.break_frequency_rad_s,
            ),
            (ROTATIONAL, "scale", &r.scale),
            (
                ROTATIONAL,
                "natural_frequency_rad_s",
                &r.natural_frequency_rad_s,
            ),
        ]
    }
}

/// The gains of whichever algorithm runs, as a tuner changes them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum CueingGains {
    Classical(WashoutGains),
    Mpc(MpcGains),
}

impl CueingGains {
    /// Each gain with its config table and key.
    pub fn entries(&self) -> Vec<(&'static str, &'static str, &[f64])> {
        match self {
            CueingGains::Classical(gains) => gains.entries().to_vec(),
            CueingGains::Mpc(gains) => gains.entries().to_vec(),
        }
    }
}

/// What a gain change is built on: the running stage's configs (the MPC's
/// used only when it runs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetuneBase {
    pub washout: WashoutConfig,
    pub cueing: CueingConfig,
}

impl RetuneBase {
    /// The algorithm the gains are for.
    pub fn algorithm(&self) -> Algorithm {
        self.cueing.algorithm
    }

    /// The gains the base itself sets.
    pub fn gains(&self) -> CueingGains {
        match self.cueing.algorithm {
            Algorithm::Classical => CueingGains::Classical(WashoutGains::of(&self.washout)),
            Algorithm::Mpc => CueingGains::Mpc(MpcGains::of(&self.cueing.mpc)),
        }
    }

    /// A change to `gains`, built and checked (it allocates: off the loop).
    /// An error names the key and value refused, or the algorithm when the
    /// gains are the other one's.
    pub fn retune(&self, gains: &CueingGains) -> Result<Retune, ConfigError> {
        match (self.cueing.algorithm, gains) {
            (Algorithm::Classical, CueingGains::Classical(gains)) => {
                Retune::new(&self.washout, gains)
            }
            (Algorithm::Mpc, CueingGains::Mpc(gains)) => {
                Retune::mpc(&self.washout, &self.cueing.mpc, gains)
            }
            _ => Err(ConfigError::Inconsistent {
                key: "cueing.algorithm".into(),
                reason: format!(
                    "these gains are not for the running `{}` cueing",
                    self.algorithm().name()
                ),
            }),
        }
    }
}

/// A gain change, checked and made ready off the control loop (it allocates):
/// the classical washout's filters discretised, or the MPC's QP built and
/// factored. Applied in the loop without allocating.
#[derive(Debug, Clone)]
pub struct Retune {
    pub(crate) change: Change,
}

#[derive(Debug, Clone)]
pub(crate) enum Change {
    Classical(Box<Bank>),
    Mpc(Box<NewPlan>),
}

impl Retune {
    /// Washout `gains` on top of `config` (the running washout's), checked
    /// with the config loader's own checks, so a refusal names the key and
    /// the value.
    pub fn new(config: &WashoutConfig, gains: &WashoutGains) -> Result<Self, ConfigError> {
        let config = gains.applied_to(config);
        config.validate()?;
        Ok(Self {
            change: Change::Classical(Box::new(Bank::new(&config))),
        })
    }

    /// MPC `gains` on top of `config` (the running MPC's, with `washout` the
    /// classical washout's it was built with), checked likewise.
    pub fn mpc(
        washout: &WashoutConfig,
        config: &MpcConfig,
        gains: &MpcGains,
    ) -> Result<Self, ConfigError> {
        Ok(Self {
            change: Change::Mpc(Box::new(NewPlan::new(washout, &gains.applied_to(config))?)),
        })
    }

    /// The gains this change sets.
    pub fn gains(&self) -> CueingGains {
        match &self.change {
            Change::Classical(bank) => CueingGains::Classical(WashoutGains::of(&bank.config)),
            Change::Mpc(new) => CueingGains::Mpc(MpcGains::of(new.plan.config())),
        }
    }
}
