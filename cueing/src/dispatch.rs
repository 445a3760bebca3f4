//! One cueing stage whatever the algorithm: [`Cueing`] holds the classical
//! washout or the MPC and forwards the step interface to it.

use platform::{ConfigError, PlatformModel};

use crate::config::WashoutConfig;
use crate::gains::{CueingGains, Retune, RetuneBase};
use crate::mpc::{Algorithm, CueingConfig, MotionLimits, MpcCueing};
use crate::washout::{AircraftInput, CueInput, CueOutput, Washout};

/// The cueing algorithm chosen by `[cueing] algorithm`.
#[derive(Debug, Clone)]
pub enum Cueing {
    Classical(Box<Washout>),
    Mpc(Box<MpcCueing>),
}

impl Cueing {
    /// The algorithm `cueing` selects, for `model` within `limits`.
    pub fn new(
        washout: &WashoutConfig,
        cueing: &CueingConfig,
        model: &PlatformModel,
        limits: &MotionLimits,
    ) -> Result<Self, ConfigError> {
        Ok(match cueing.algorithm {
            Algorithm::Classical => Cueing::Classical(Box::new(Washout::new(washout, model)?)),
            Algorithm::Mpc => Cueing::Mpc(Box::new(MpcCueing::new(
                washout,
                &cueing.mpc,
                model,
                limits,
            )?)),
        })
    }

    pub fn algorithm(&self) -> Algorithm {
        match self {
            Cueing::Classical(_) => Algorithm::Classical,
            Cueing::Mpc(_) => Algorithm::Mpc,
        }
    }

    /// The step length (s).
    pub fn dt_s(&self) -> f64 {
        match self {
            Cueing::Classical(washout) => washout.dt_s(),
            Cueing::Mpc(mpc) => mpc.dt_s(),
        }
    }

    /// Inputs rejected as non-finite so far.
    pub fn rejected_inputs(&self) -> u64 {
        match self {
            Cueing::Classical(washout) => washout.rejected_inputs(),
            Cueing::Mpc(mpc) => mpc.rejected_inputs(),
        }
    }

    /// Steps that fell back to the classical washout (always 0 for it).
    pub fn fallback_steps(&self) -> u64 {
        match self {
            Cueing::Classical(_) => 0,
            Cueing::Mpc(mpc) => mpc.fallback_steps(),
        }
    }

    /// Steps on which a leg was braked off the algorithm's reference.
    pub fn leg_limited_steps(&self) -> u64 {
        match self {
            Cueing::Classical(washout) => washout.leg_limited_steps(),
            Cueing::Mpc(mpc) => mpc.leg_limited_steps(),
        }
    }

    /// Steps whose reference a crank rig's rods could not reach, drawn back
    /// towards neutral.
    pub fn unreachable_references(&self) -> u64 {
        match self {
            Cueing::Classical(washout) => washout.unreachable_references(),
            Cueing::Mpc(mpc) => mpc.unreachable_references(),
        }
    }

    /// See [`Washout::settled_at_neutral`].
    pub fn settled_at_neutral(&self, tolerance: f64) -> bool {
        match self {
            Cueing::Classical(washout) => washout.settled_at_neutral(tolerance),
            Cueing::Mpc(mpc) => mpc.settled_at_neutral(tolerance),
        }
    }

    /// The gains in force.
    pub fn gains(&self) -> CueingGains {
        match self {
            Cueing::Classical(washout) => CueingGains::Classical(washout.gains()),
            Cueing::Mpc(mpc) => CueingGains::Mpc(mpc.gains()),
        }
    }

    /// What a change of its gains is built on.
    pub fn retune_base(&self) -> RetuneBase {
        match self {
            Cueing::Classical(washout) => RetuneBase {
                washout: *washout.config(),
                cueing: CueingConfig::default(),
            },
            Cueing::Mpc(mpc) => RetuneBase {
                washout: *mpc.washout_config(),
                cueing: CueingConfig {
                    algorithm: Algorithm::Mpc,
                    mpc: *mpc.config(),
                },
            },
        }
    }

    /// Applies `retune` ([`Washout::retune`], [`MpcCueing::retune`]); `false`
    /// when it was made for another config or algorithm.
    pub fn retune(&mut self, retune: &mut Retune) -> bool {
        match self {
            Cueing::Classical(washout) => washout.retune(retune),
            Cueing::Mpc(mpc) => mpc.retune(retune),
        }
    }

    /// One step with the running aircraft's `input`.
    pub fn step(&mut self, input: &CueInput) -> CueOutput {
        self.step_input(&AircraftInput::Running(*input))
    }

    /// One step: see [`Washout::step_input`].
    pub fn step_input(&mut self, input: &AircraftInput) -> CueOutput {
        match self {
            Cueing::Classical(washout) => washout.step_input(input),
            Cueing::Mpc(mpc) => mpc.step_input(input),
        }
    }
}
