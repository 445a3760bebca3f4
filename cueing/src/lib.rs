//! Washout motion cueing: turns aircraft motion into platform references
//! (classical washout with tilt coordination and smooth workspace limiting), and
//! judges the result with a vestibular perception model.
//!
//! - [`Washout`] is the stage: [`Washout::step`] takes [`CueInput`] and returns a
//!   [`CueOutput`] at a fixed rate.
//! - [`WashoutConfig`] is the `[washout]` table, validated; [`WashoutGains`]
//!   the part of it that may change mid-run ([`Washout::retune`] cross-fades).
//! - A pause or a gap in the input ([`AircraftInput`]) holds the platform, takes
//!   it to neutral and blends back on resume ([`HoldConfig`]).
//! - [`workspace`] and [`leg_limits`] keep every reference inside the
//!   platform's stroke, braking in time.
//! - [`MpcCueing`] is model-predictive cueing with the same step interface
//!   ([`MpcGains`] may change mid-run: [`MpcCueing::retune`]); [`Cueing`] is
//!   whichever `[cueing] algorithm` selects.
//! - [`perception`] models the otoliths and semicircular canals and compares what
//!   a pilot would perceive in the aircraft and on the platform;
//!   [`scoring`] scores that against perception thresholds ([`PerceptionConfig`]).
//!
//! No I/O, and no allocation per step.

pub mod achieved;
mod config;
mod dispatch;
pub mod filters;
mod gains;
pub mod hold;
pub mod leg_limits;
pub mod mpc;
pub mod perception;
pub mod scoring;
mod washout;
pub mod workspace;

pub use achieved::head_motion;
pub use config::{
    Axes, RotationalConfig, TiltConfig, TranslationalConfig, WashoutConfig, WorkspaceConfig,
};
pub use dispatch::Cueing;
pub use gains::{
    CueingGains, Retune, RetuneBase, RotationalGains, TranslationalGains, WashoutGains,
};
pub use hold::HoldConfig;
pub use mpc::{Algorithm, CueingConfig, DenseQp, MotionLimits, MpcConfig, MpcCueing, MpcGains};
pub use scoring::PerceptionConfig;
pub use washout::{AircraftInput, CueInput, CueOutput, RETUNE_FADE_S, Washout, to_trajectory};
