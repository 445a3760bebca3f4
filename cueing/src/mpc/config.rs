//! The `[cueing]` table: which algorithm, and the MPC's horizon, weights and
//! limits (`[cueing.mpc]`). Every value is range-checked with its key named.

use platform::{ConfigError, check_range};
use serde::{Deserialize, Serialize};

use crate::config::Axes;

/// Which cueing algorithm turns aircraft motion into platform references.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// The classical washout ([`crate::Washout`]).
    #[default]
    Classical,
    /// Model-predictive cueing ([`crate::MpcCueing`]).
    Mpc,
}

impl Algorithm {
    pub fn name(&self) -> &'static str {
        match self {
            Algorithm::Classical => "classical",
            Algorithm::Mpc => "mpc",
        }
    }
}

impl std::str::FromStr for Algorithm {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "classical" => Ok(Algorithm::Classical),
            "mpc" => Ok(Algorithm::Mpc),
            other => Err(format!(
                "unknown cueing algorithm `{other}`: expected `classical` or `mpc`"
            )),
        }
    }
}

/// The `[cueing]` table.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CueingConfig {
    /// `"classical"` (the default) or `"mpc"`.
    pub algorithm: Algorithm,
    /// The MPC's settings (`[cueing.mpc]`), used when `algorithm = "mpc"`.
    pub mpc: MpcConfig,
}

/// The `[cueing.mpc]` table. Weights are per second of horizon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// Prediction horizon (s).
    pub horizon_s: f64,
    /// Number of blocked moves (each a constant jerk per axis) over the horizon.
    pub blocks: usize,
    /// Length of the first block (s); the others grow geometrically to fill
    /// the horizon.
    pub first_block_s: f64,
    /// Gain on the aircraft's specific force beyond 1 g, per axis.
    pub specific_force_scale: Axes,
    /// Limit on the scaled specific force, per axis (m/s^2).
    pub specific_force_limit_mps2: Axes,
    /// Rate at which the aircraft's specific force is forecast to return to
    /// its sustained level over the horizon, per axis (1/s); 0 holds it.
    pub specific_force_forecast_decay_per_s: Axes,
    /// Time constant of the low-pass that gives that sustained level while
    /// the force grows beyond it, per axis (s).
    pub specific_force_sustained_time_constant_s: Axes,
    /// Time constant with which the sustained level follows the force back
    /// once the force has fallen below it or changed sign, per axis (s).
    pub specific_force_sustained_release_s: Axes,
    /// Gain on the aircraft's angular velocity, per axis.
    pub angular_velocity_scale: Axes,
    /// Limit on the scaled angular velocity, per axis (rad/s).
    pub angular_velocity_limit_rad_s: Axes,
    /// Weight on the perceived specific-force error, per axis (1/(m/s^2)^2).
    pub specific_force_weight: Axes,
    /// Weight on the perceived angular-velocity error, per axis (1/(rad/s)^2).
    pub angular_velocity_weight: Axes,
    /// Perceived angular-velocity error the pilot is taken not to feel, per
    /// axis (rad/s): beyond it, `angular_velocity_excess_weight` applies.
    pub angular_velocity_dead_zone_rad_s: Axes,
    /// Weight on the perceived angular-velocity error beyond the dead zone,
    /// per axis (1/(rad/s)^2).
    pub angular_velocity_excess_weight: Axes,
    /// Washout weight on the pose, x y z roll pitch yaw (1/m^2, 1/rad^2).
    pub position_weight: [f64; 6],
    /// Washout weight on the pose rate.
    pub velocity_weight: [f64; 6],
    /// Weight on the jerk (the decision variable), per pose axis.
    pub jerk_weight: [f64; 6],
    /// Largest leg acceleration the plan may use (m/s^2), within the leg
    /// limiter's (`washout.workspace.leg_acceleration_limit_mps2`): a smaller
    /// one leaves the controller headroom.
    pub leg_acceleration_limit_mps2: f64,
    /// Stroke kept free beyond `washout.workspace.stroke_margin_m` for the
    /// error of the leg lengths' linearisation (m).
    pub linearisation_margin_m: f64,
    /// Largest number of active-set changes per solve; beyond it the step
    /// falls back to the classical washout.
    pub max_iterations: usize,
    /// Bandwidth with which a failed step's platform follows the classical
    /// washout (rad/s): the triple pole of the follower.
    pub fallback_frequency_rad_s: f64,
}

impl Default for MpcConfig {
    /// Tuned on the corpus's tuning flights (tests/flights) and on swings of
    /// surge and sway, by the perception score and the wrong-sign seconds,
    /// keeping the acceleration continuous on aggressive input; heave is not
    /// cued (its onsets were mostly of the wrong sign), nor is roll rate (the
    /// platform's roll is left to tilt coordination, within the dead zone).
    fn default() -> Self {
        Self {
            horizon_s: 3.0,
            blocks: 10,
            first_block_s: 0.02,
            specific_force_scale: [1.0, 1.0, 0.0],
            specific_force_limit_mps2: [5.0; 3],
            specific_force_forecast_decay_per_s: [2.0, 3.0, 0.0],
            specific_force_sustained_time_constant_s: [3.4, 0.67, 2.0],
            specific_force_sustained_release_s: [0.1, 0.1, 0.1],
            angular_velocity_scale: [0.0, 0.55, 0.55],
            angular_velocity_limit_rad_s: [0.5; 3],
            specific_force_weight: [45.0, 30.0, 1.25],
            angular_velocity_weight: [100.0, 100.0, 20.0],
            // 0.9 of the rotation thresholds (Reid and Nahon 1985).
            angular_velocity_dead_zone_rad_s: [0.0472, 0.0565, 0.0409],
            angular_velocity_excess_weight: [1e5; 3],
            position_weight: [0.18, 0.18, 12.0, 0.7, 0.7, 10.0],
            velocity_weight: [0.2, 0.2, 4.0, 1.0, 1.0, 1.0],
            jerk_weight: [0.0067, 0.0067, 0.0067, 0.022, 0.022, 0.022],
            leg_acceleration_limit_mps2: 10.0,
            linearisation_margin_m: 0.003,
            max_iterations: 200,
            fallback_frequency_rad_s: 6.0,
        }
    }
}

fn range(key: &str, value: f64, min: f64, max: f64) -> Result<(), ConfigError> {
    check_range(&format!("cueing.mpc.{key}"), value, min, max).map(|_| ())
}

fn each(key: &str, values: &[f64], min: f64, max: f64) -> Result<(), ConfigError> {
    for (axis, value) in values.iter().enumerate() {
        range(&format!("{key}[{axis}]"), *value, min, max)?;
    }
    Ok(())
}

fn count(key: &str, value: usize, min: usize, max: usize) -> Result<(), ConfigError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            key: format!("cueing.mpc.{key}"),
            value: value.to_string(),
            expected: format!("a whole number in [{min}, {max}]"),
        })
    }
}

impl CueingConfig {
    /// The `[cueing]` table of a config file; the defaults when absent.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        platform::table_from_toml(text, "cueing")
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.mpc.validate()
    }
}

impl MpcConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        range("horizon_s", self.horizon_s, 0.1, 20.0)?;
        count("blocks", self.blocks, 1, 40)?;
        range("first_block_s", self.first_block_s, 1e-3, self.horizon_s)?;
        if self.first_block_s * self.blocks as f64 > self.horizon_s * (1.0 + 1e-9) {
            return Err(ConfigError::Inconsistent {
                key: "cueing.mpc.first_block_s".into(),
                reason: format!(
                    "{} blocks of at least {} s are longer than horizon_s = {} s",
                    self.blocks, self.first_block_s, self.horizon_s
                ),
            });
        }
        each("specific_force_scale", &self.specific_force_scale, 0.0, 2.0)?;
        each(
            "specific_force_limit_mps2",
            &self.specific_force_limit_mps2,
            0.0,
            50.0,
        )?;
        each(
            "specific_force_forecast_decay_per_s",
            &self.specific_force_forecast_decay_per_s,
            0.0,
            100.0,
        )?;
        each(
            "specific_force_sustained_time_constant_s",
            &self.specific_force_sustained_time_constant_s,
            0.01,
            100.0,
        )?;
        each(
            "specific_force_sustained_release_s",
            &self.specific_force_sustained_release_s,
            0.01,
            100.0,
        )?;
        each(
            "angular_velocity_scale",
            &self.angular_velocity_scale,
            0.0,
            2.0,
        )?;
        each(
            "angular_velocity_limit_rad_s",
            &self.angular_velocity_limit_rad_s,
            0.0,
            10.0,
        )?;
        each(
            "specific_force_weight",
            &self.specific_force_weight,
            0.0,
            1e6,
        )?;
        each(
            "angular_velocity_weight",
            &self.angular_velocity_weight,
            0.0,
            1e6,
        )?;
        each(
            "angular_velocity_dead_zone_rad_s",
            &self.angular_velocity_dead_zone_rad_s,
            1e-4,
            1.0,
        )?;
        each(
            "angular_velocity_excess_weight",
            &self.angular_velocity_excess_weight,
            1e-3,
            1e9,
        )?;
        each("position_weight", &self.position_weight, 0.0, 1e6)?;
        each("velocity_weight", &self.velocity_weight, 0.0, 1e6)?;
        each("jerk_weight", &self.jerk_weight, 1e-9, 1e6)?;
        range(
            "leg_acceleration_limit_mps2",
            self.leg_acceleration_limit_mps2,
            0.01,
            1000.0,
        )?;
        range(
            "linearisation_margin_m",
            self.linearisation_margin_m,
            0.0,
            0.1,
        )?;
        count("max_iterations", self.max_iterations, 1, 10_000)?;
        range(
            "fallback_frequency_rad_s",
            self.fallback_frequency_rad_s,
            0.5,
            50.0,
        )
    }

    /// The block lengths (s): the first `first_block_s`, each next one `ratio`
    /// times the one before, summing to `horizon_s`.
    pub fn block_lengths_s(&self) -> Vec<f64> {
        let n = self.blocks;
        let total = |ratio: f64| (0..n).map(|k| ratio.powi(k as i32)).sum::<f64>();
        let wanted = self.horizon_s / self.first_block_s;
        let (mut low, mut high) = (1.0, 2.0);
        while total(high) < wanted && high < 1e6 {
            high *= 2.0;
        }
        for _ in 0..200 {
            let middle = 0.5 * (low + high);
            if total(middle) < wanted {
                low = middle;
            } else {
                high = middle;
            }
        }
        let ratio = 0.5 * (low + high);
        let scale = self.horizon_s / total(ratio);
        (0..n).map(|k| scale * ratio.powi(k as i32)).collect()
    }
}

/// The MPC's settings a tuner changes while a run goes on
/// ([`crate::MpcCueing::retune`]): the aircraft's scaling and forecast and the
/// cost's weights, named as in `[cueing.mpc]`. The horizon, the blocks, the
/// dead zone and every limit stay as configured, so the QP's constraints keep
/// the platform inside its workspace whatever these are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcGains {
    pub specific_force_scale: Axes,
    pub specific_force_weight: Axes,
    pub specific_force_forecast_decay_per_s: Axes,
    pub specific_force_sustained_time_constant_s: Axes,
    pub specific_force_sustained_release_s: Axes,
    pub angular_velocity_scale: Axes,
    pub angular_velocity_weight: Axes,
    pub position_weight: [f64; 6],
    pub velocity_weight: [f64; 6],
}

impl MpcGains {
    /// The gains `config` sets.
    pub fn of(config: &MpcConfig) -> Self {
        Self {
            specific_force_scale: config.specific_force_scale,
            specific_force_weight: config.specific_force_weight,
            specific_force_forecast_decay_per_s: config.specific_force_forecast_decay_per_s,
            specific_force_sustained_time_constant_s: config
                .specific_force_sustained_time_constant_s,
            specific_force_sustained_release_s: config.specific_force_sustained_release_s,
            angular_velocity_scale: config.angular_velocity_scale,
            angular_velocity_weight: config.angular_velocity_weight,
            position_weight: config.position_weight,
            velocity_weight: config.velocity_weight,
        }
    }

    /// `config` with these gains instead of its own.
    pub fn applied_to(&self, config: &MpcConfig) -> MpcConfig {
        MpcConfig {
            specific_force_scale: self.specific_force_scale,
            specific_force_weight: self.specific_force_weight,
            specific_force_forecast_decay_per_s: self.specific_force_forecast_decay_per_s,
            specific_force_sustained_time_constant_s: self.specific_force_sustained_time_constant_s,
            specific_force_sustained_release_s: self.specific_force_sustained_release_s,
            angular_velocity_scale: self.angular_velocity_scale,
            angular_velocity_weight: self.angular_velocity_weight,
            position_weight: self.position_weight,
            velocity_weight: self.velocity_weight,
            ..*config
        }
    }

    /// Each gain with its config table and key.
    pub fn entries(&self) -> [(&'static str, &'static str, &[f64]); 9] {
        const TABLE: &str = "cueing.mpc";
        [
            (TABLE, "specific_force_scale", &self.specific_force_scale),
            (TABLE, "specific_force_weight", &self.specific_force_weight),
            (
                TABLE,
                "specific_force_forecast_decay_per_s",
                &self.specific_force_forecast_decay_per_s,
            ),
            (
                TABLE,
                "specific_force_sustained_time_constant_s",
                &self.specific_force_sustained_time_constant_s,
            ),
            (
                TABLE,
                "specific_force_sustained_release_s",
                &self.specific_force_sustained_release_s,
            ),
            (
                TABLE,
                "angular_velocity_scale",
                &self.angular_velocity_scale,
            ),
            (
                TABLE,
                "angular_velocity_weight",
                &self.angular_velocity_weight,
            ),
            (TABLE, "position_weight", &self.position_weight),
            (TABLE, "velocity_weight", &self.velocity_weight),
        ]
    }
}
