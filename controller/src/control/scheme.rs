//! The paper's control schemes assembled into one controller tick.
//!
//! Per tick, from the measured leg lengths alone:
//! 1. forward kinematics of the measured legs gives the pose, and `M_l`, `H_l`, `J`
//!    are evaluated there with the twist `J^-1 x2^` (eq. 4);
//! 2. the shaper, if the scheme has one, turns the reference into `X_d` (eqs. 21-26);
//! 3. `X_d` maps to legs: `x_d = IK(X_d)`, `xdot_d = J_d Xdot_d`,
//!    `xddot_d = J_d Xddot_d + Jdot_d Xdot_d` (eq. 2);
//! 4. the FDO, if any, gives `Omega^ = M_l^-1 d^`; the law of eq. 13 gives `u`;
//! 5. `u` is clipped to the force limit, and the observers advance with
//!    `f = sat(u)` (compensated, eqs. 19-20) or `f = u` (uncompensated, eq. 7).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::computed_torque::{ComputedTorque, ComputedTorqueGains, LegTrajectory};
use super::force_allocation::ForceAllocation;
use super::fuzzy_observer::{FuzzyDisturbanceObserver, FuzzyObserverConfig};
use super::shaper::{ShapedReference, ShaperConfig, ShapingMode, TrajectoryShaper};
use super::velocity_observer::{VelocityObserver, VelocityObserverGains};
use platform::TaskTrajectory;
use platform::{ConfigError, check_range};
use platform::{
    ForwardKinematics, KinematicsError, LEG_ELEMENTS, POSE_ELEMENTS, TWIST_ELEMENTS, check_finite,
};
use platform::{LegVector, PlatformModel, Pose};

/// A control scheme by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Scheme {
    /// Computed torque with the velocity observer; no shaping, no FDO.
    #[serde(rename = "CTC")]
    Ctc,
    /// CTC with real-time trajectory shaping (paper per-leg mode).
    #[serde(rename = "CTCRTS")]
    CtcRts,
    /// FDO-based adaptive control with shaping (paper per-leg mode).
    #[serde(rename = "FDORTS")]
    FdoRts,
    /// FDORTS with the direction-preserving shaper.
    #[serde(rename = "FDORTS-DP")]
    FdoRtsDirectionPreserving,
    /// Not the paper's: computed torque whose leg forces come from a QP that
    /// keeps them within the limit and changes the task acceleration least
    /// ([`super::force_allocation`]); the baseline the paper's schemes are
    /// measured against.
    #[serde(rename = "CTC-QP")]
    CtcQp,
    /// Not the paper's: FDORTS-DP whose estimate also adapts the payload's
    /// mass error from the observation error, so that it follows the `dM a`
    /// the fuzzy systems (functions of the tracking errors) cannot, and whose
    /// shaper budgets the model's forces scaled by that estimate.
    #[serde(rename = "FDORTS-M")]
    FdoRtsMass,
}

impl Scheme {
    /// Every scheme, in the order reports list them.
    pub const ALL: [Scheme; 6] = [
        Scheme::Ctc,
        Scheme::CtcRts,
        Scheme::FdoRts,
        Scheme::FdoRtsDirectionPreserving,
        Scheme::CtcQp,
        Scheme::FdoRtsMass,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Scheme::Ctc => "CTC",
            Scheme::CtcRts => "CTCRTS",
            Scheme::FdoRts => "FDORTS",
            Scheme::FdoRtsDirectionPreserving => "FDORTS-DP",
            Scheme::CtcQp => "CTC-QP",
            Scheme::FdoRtsMass => "FDORTS-M",
        }
    }

    /// What the scheme switches on.
    pub fn features(self) -> SchemeFeatures {
        let (shaping, disturbance_observer) = match self {
            Scheme::Ctc | Scheme::CtcQp => (None, false),
            Scheme::CtcRts => (Some(ShapingMode::PerLeg), false),
            Scheme::FdoRts => (Some(ShapingMode::PerLeg), true),
            Scheme::FdoRtsMass => (Some(ShapingMode::LeastDistortion), true),
            Scheme::FdoRtsDirectionPreserving => (Some(ShapingMode::DirectionPreserving), true),
        };
        let force_allocation = self == Scheme::CtcQp;
        let mass_adaptation = self == Scheme::FdoRtsMass;
        SchemeFeatures {
            shaping,
            disturbance_observer,
            // The paper compensates saturation in the FDO schemes only; the QP's
            // forces are what the legs apply.
            saturation_compensation: disturbance_observer || force_allocation,
            force_allocation,
            mass_adaptation,
        }
    }
}

impl fmt::Display for Scheme {
    fn fmt(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
        formatter.write_str(self.name())
    }
}

/// A name that is not a scheme.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown control scheme `{0}`: expected one of CTC, CTCRTS, FDORTS, FDORTS-DP, CTC-QP, FDORTS-M"
)]
pub struct UnknownScheme(pub String);

impl FromStr for Scheme {
    type Err = UnknownScheme;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        Scheme::ALL
            .into_iter()
            .find(|scheme| scheme.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| UnknownScheme(name.to_string()))
    }
}

/// The building blocks a controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SchemeFeatures {
    pub shaping: Option<ShapingMode>,
    pub disturbance_observer: bool,
    /// Observers use `sat(u)` (eqs. 19-20) rather than `u`.
    pub saturation_compensation: bool,
    /// Leg forces over the limit are reallocated by a QP rather than clipped.
    pub force_allocation: bool,
    /// The FDO's estimate includes an adapted payload mass error (needs the FDO).
    pub mass_adaptation: bool,
}

/// Controller settings, as the `[controller]` table of a config file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Control period (s).
    pub control_period_s: f64,
    /// How far beyond the stroke a measured leg may read (end stops compress) (m).
    pub fk_stroke_margin_m: f64,
    pub computed_torque: ComputedTorqueGains,
    pub velocity_observer: VelocityObserverGains,
    pub disturbance_observer: FuzzyObserverConfig,
    pub shaper: ShaperConfig,
    /// FDORTS-M's own estimator, in place of the paper's observer gains.
    pub fdorts_m: MassAdaptiveConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            control_period_s: 1e-3,
            fk_stroke_margin_m: 0.02,
            computed_torque: ComputedTorqueGains::default(),
            velocity_observer: VelocityObserverGains::default(),
            disturbance_observer: FuzzyObserverConfig::default(),
            shaper: ShaperConfig::default(),
            fdorts_m: MassAdaptiveConfig::default(),
        }
    }
}

/// FDORTS-M's estimator, the `[controller.fdorts_m]` table: its velocity
/// observer (eq. 20) and FDO (eq. 19) gains, which replace
/// `[controller.velocity_observer]` and the FDO's `sigma` and `gamma` for that
/// scheme only, and the payload mass error's adaptation.
///
/// The defaults place the poles rather than copy the paper's: the velocity
/// observer at 50 rad/s with damping 0.7 (`gd = 70`, `gp = 2500`; the paper's is
/// at 10 rad/s, slower than the control law's 31.6 rad/s), `sigma` at twice
/// that, and `gamma + mass_adaptation_gain` = 1050, which puts the slowest pole
/// of `s (s + sigma)(s^2 + gd s + gp) + (gamma + mass_adaptation_gain) gp` at
/// -24.7 1/s with damping at least 0.76 (the paper's gains: -1.2 1/s, 0.16).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MassAdaptiveConfig {
    /// The velocity observer's `G_D` (1/s).
    pub gd: f64,
    /// The velocity observer's `G_P` (1/s^2).
    pub gp: f64,
    /// The FDO's `sigma` (1/s).
    pub sigma: f64,
    /// The FDO's adaptation gain `gamma` (1/s).
    pub gamma: f64,
    /// The payload mass error's adaptation gain (1/s); with `gamma` it must
    /// stay below the Routh bound.
    pub mass_adaptation_gain: f64,
    /// The largest mass error the estimate may take (a fraction).
    pub mass_error_limit: f64,
}

impl Default for MassAdaptiveConfig {
    fn default() -> Self {
        Self {
            gd: 70.0,
            gp: 2500.0,
            sigma: 100.0,
            gamma: 700.0,
            mass_adaptation_gain: 350.0,
            mass_error_limit: 0.5,
        }
    }
}

impl ControllerConfig {
    /// The `[controller]` table of a config file; the paper's gains when absent.
    /// FDORTS-M's keys in their old place, `[controller.disturbance_observer]`,
    /// are refused with where they went.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let file = platform::parse_file(text)?;
        let old_place = file
            .get("controller")
            .and_then(|controller| controller.get("disturbance_observer"))
            .and_then(|observer| observer.as_table());
        if let Some(key) = ["mass_adaptation_gain", "mass_error_limit"]
            .into_iter()
            .find(|key| old_place.is_some_and(|observer| observer.contains_key(*key)))
        {
            return Err(ConfigError::Inconsistent {
                key: format!("controller.disturbance_observer.{key}"),
                reason: format!(
                    "FDORTS-M's keys moved to [controller.fdorts_m]: write `{key}` there"
                ),
            });
        }
        platform::table_from_toml(text, "controller")
    }

    /// Checks every gain; the FDO gain is checked against its stability bound.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let range = |key: &str, value: f64, min: f64, max: f64| {
            check_range(&format!("controller.{key}"), value, min, max)
        };
        range("control_period_s", self.control_period_s, 1e-5, 0.05)?;
        range("fk_stroke_margin_m", self.fk_stroke_margin_m, 0.0, 0.2)?;
        range("computed_torque.kp", self.computed_torque.kp, 1e-3, 1e7)?;
        range("computed_torque.kd", self.computed_torque.kd, 1e-3, 1e5)?;
        let gd = range("velocity_observer.gd", self.velocity_observer.gd, 1e-3, 1e5)?;
        let gp = range("velocity_observer.gp", self.velocity_observer.gp, 1e-3, 1e7)?;
        let fdo = &self.disturbance_observer;
        let sigma = range("disturbance_observer.sigma", fdo.sigma, 1e-3, 1e5)?;
        let bound = gamma_stability_bound(sigma, gd, gp);
        range("disturbance_observer.gamma", fdo.gamma, 1e-6, bound * (1.0 - 1e-9)).map_err(
            |error| match error {
                ConfigError::OutOfRange { key, value, .. } => ConfigError::OutOfRange {
                    key,
                    value,
                    expected: format!(
                        "a positive number below {bound:.2}, the Routh bound for sigma = {sigma}, gd = {gd}, gp = {gp}"
                    ),
                },
                other => other,
            },
        )?;
        let own = &self.fdorts_m;
        let own_gd = range("fdorts_m.gd", own.gd, 1e-3, 1e5)?;
        let own_gp = range("fdorts_m.gp", own.gp, 1e-3, 1e7)?;
        let own_sigma = range("fdorts_m.sigma", own.sigma, 1e-3, 1e5)?;
        let own_bound = gamma_stability_bound(own_sigma, own_gd, own_gp);
        range("fdorts_m.gamma", own.gamma, 1e-6, own_bound)?;
        range(
            "fdorts_m.mass_adaptation_gain",
            own.mass_adaptation_gain,
            0.0,
            own_bound,
        )?;
        range("fdorts_m.mass_error_limit", own.mass_error_limit, 0.0, 0.9)?;
        range(
            "disturbance_observer.leakage_per_s",
            fdo.leakage_per_s,
            0.0,
            1e3,
        )?;
        range(
            "disturbance_observer.estimate_limit_n",
            fdo.estimate_limit_n,
            0.0,
            1e7,
        )?;
        range(
            "disturbance_observer.hold_leakage_per_s",
            fdo.hold_leakage_per_s,
            0.0,
            1e3,
        )?;
        range(
            "disturbance_observer.end_stop_margin_m",
            fdo.end_stop_margin_m,
            0.0,
            0.5,
        )?;
        range(
            "disturbance_observer.position_error_spread_m",
            fdo.position_error_spread_m,
            1e-6,
            1.0,
        )?;
        range(
            "disturbance_observer.velocity_error_spread_mps",
            fdo.velocity_error_spread_mps,
            1e-6,
            10.0,
        )?;
        range("shaper.ap", self.shaper.ap, 0.0, 1e6)?;
        range("shaper.ad", self.shaper.ad, 0.0, 1e4)?;
        range("shaper.reserve_n", self.shaper.reserve_n, 0.0, 1e7)?;
        Ok(())
    }

    /// This config with FDORTS-M's estimator gains in place of the paper's,
    /// refused when `gamma + mass_adaptation_gain` is not below their Routh bound.
    fn with_mass_adaptive_estimator(mut self) -> Result<Self, ControlError> {
        let own = self.fdorts_m;
        let bound = gamma_stability_bound(own.sigma, own.gd, own.gp);
        if own.gamma + own.mass_adaptation_gain >= bound {
            return Err(ControlError::Config(ConfigError::Inconsistent {
                key: "controller.fdorts_m.mass_adaptation_gain".into(),
                reason: format!(
                    "gamma + mass_adaptation_gain = {} + {} must stay below {bound:.2}, the \
                     Routh bound for sigma = {}, gd = {}, gp = {}",
                    own.gamma, own.mass_adaptation_gain, own.sigma, own.gd, own.gp
                ),
            }));
        }
        self.velocity_observer = VelocityObserverGains {
            gd: own.gd,
            gp: own.gp,
        };
        self.disturbance_observer.sigma = own.sigma;
        self.disturbance_observer.gamma = own.gamma;
        Ok(self)
    }
}

/// The largest adaptation gain for which each leg's estimation loop,
/// `s (s + sigma)(s^2 + G_D s + G_P) + gamma G_P`, is stable (Routh-Hurwitz).
pub fn gamma_stability_bound(sigma: f64, gd: f64, gp: f64) -> f64 {
    // s^4 + a3 s^3 + a2 s^2 + a1 s + gamma gp.
    let a3 = gd + sigma;
    let a2 = gp + sigma * gd;
    let a1 = sigma * gp;
    let b1 = (a3 * a2 - a1) / a3;
    b1 * a1 / (a3 * gp)
}

/// Below this squared regressor norm (N^2), the mass adaptation's step is
/// normalised by it instead, so a platform at rest with no load does not divide by 0.
const MASS_REGRESSOR_FLOOR_N2: f64 = 1.0;

/// A controller failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// Everything one tick produced, for the actuators and for telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Force command, inside the limit (N).
    pub force_command_n: LegVector,
    /// The law's demand before clipping (N).
    pub demanded_force_n: LegVector,
    /// Bit i set when leg i+1 was clipped.
    pub saturated_mask: u32,
    /// Pose from forward kinematics of the measured legs.
    pub measured_pose: Pose,
    /// The `X_d` the law tracked: the shaped reference, or the reference itself.
    pub desired: TaskTrajectory,
    /// The shaper's report, for schemes that shape.
    pub shaping: Option<ShapedReference>,
    /// The FDO's estimate as leg forces (N); zero without an FDO.
    pub disturbance_estimate_n: LegVector,
    /// `x2^` (m/s).
    pub leg_velocity_estimate_mps: LegVector,
}

/// One controller running one scheme.
#[derive(Debug, Clone)]
pub struct Controller {
    model: PlatformModel,
    config: ControllerConfig,
    features: SchemeFeatures,
    forward_kinematics: ForwardKinematics,
    law: ComputedTorque,
    velocity_observer: VelocityObserver,
    disturbance_observer: Option<FuzzyDisturbanceObserver>,
    shaper: Option<TrajectoryShaper>,
    force_allocation: Option<ForceAllocation>,
    /// The adapted payload mass error: the plant needs `(1 - mass_estimate)`
    /// times the model's forces (FDORTS-M; 0 otherwise).
    mass_estimate: f64,
    /// Whether the actuators apply the commands (a braked or self-parking base
    /// does not): the FDO is held while they do not.
    commands_applied: bool,
}

impl Controller {
    /// A controller for `scheme`, starting from the measured legs at rest.
    pub fn new(
        model: PlatformModel,
        config: ControllerConfig,
        scheme: Scheme,
        measured_length_m: &LegVector,
    ) -> Result<Self, ControlError> {
        Self::with_features(model, config, scheme.features(), measured_length_m)
    }

    /// A controller with any combination of building blocks.
    pub fn with_features(
        model: PlatformModel,
        config: ControllerConfig,
        features: SchemeFeatures,
        measured_length_m: &LegVector,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        model.check_force_driven(platform::FORCE_CONTROLLER_USERS)?;
        let config = if features.mass_adaptation {
            config.with_mass_adaptive_estimator()?
        } else {
            config
        };
        let mut forward_kinematics =
            ForwardKinematics::new().with_stroke_margin(config.fk_stroke_margin_m);
        let pose = forward_kinematics.solve(&model, measured_length_m)?;
        let velocity_observer = VelocityObserver::new(config.velocity_observer, measured_length_m);
        let disturbance_observer = features.disturbance_observer.then(|| {
            FuzzyDisturbanceObserver::new(
                config.disturbance_observer,
                velocity_observer.velocity_estimate_mps(),
            )
        });
        let shaper = features
            .shaping
            .map(|mode| TrajectoryShaper::new(&model, mode, config.shaper, &pose));
        let force_allocation = if features.force_allocation {
            Some(ForceAllocation::new(&model).ok_or(ControlError::Config(
                ConfigError::Inconsistent {
                    key: "payload".into(),
                    reason: "the QP's weights need a positive mass and inertia".into(),
                },
            ))?)
        } else {
            None
        };
        Ok(Self {
            model,
            config,
            features,
            forward_kinematics,
            law: ComputedTorque::new(config.computed_torque),
            velocity_observer,
            disturbance_observer,
            shaper,
            force_allocation,
            mass_estimate: 0.0,
            commands_applied: true,
        })
    }

    pub fn model(&self) -> &PlatformModel {
        &self.model
    }

    pub fn features(&self) -> SchemeFeatures {
        self.features
    }

    /// Says whether the actuators apply the commands; while they do not, the FDO
    /// is held, and it is reset when they do again.
    pub fn set_commands_applied(&mut self, applied: bool) {
        if applied && !self.commands_applied {
            self.reset_disturbance_estimate();
        }
        self.commands_applied = applied;
    }

    /// Starts on `trajectory` rather than at rest: the velocity observer at the
    /// legs' speeds `J t`, the shaped trajectory at the trajectory, the FDO's
    /// `mu` at those speeds. For a platform already moving with its reference.
    pub fn start_on(&mut self, trajectory: &TaskTrajectory) -> Result<(), ControlError> {
        let legs = self.model.inverse_kinematics(&trajectory.pose)?;
        let speeds = legs.leg_velocities(&trajectory.twist);
        self.velocity_observer =
            VelocityObserver::moving(self.config.velocity_observer, &legs.lengths_m, &speeds);
        self.reset_disturbance_estimate();
        if let Some(shaper) = self.shaper.as_mut() {
            shaper.start_on(trajectory);
        }
        self.forward_kinematics.warm_start(trajectory.pose);
        Ok(())
    }

    /// Forgets the disturbance estimate (after a fault, before engaging again).
    pub fn reset_disturbance_estimate(&mut self) {
        let velocity_estimate = *self.velocity_observer.velocity_estimate_mps();
        if let Some(observer) = self.disturbance_observer.as_mut() {
            observer.reset(&velocity_estimate);
        }
        self.mass_estimate = 0.0;
    }

    /// The adapted payload mass error (FDORTS-M): the estimate carries
    /// `mass_estimate` times the model's forces; negative for a heavier plant.
    pub fn mass_estimate(&self) -> f64 {
        self.mass_estimate
    }

    /// Whether a measured leg is within the FDO's end-stop margin of a stroke end.
    fn at_end_stop(&self, measured_length_m: &LegVector) -> bool {
        let [shortest, longest] = self.model.stroke_m();
        let margin = self.config.disturbance_observer.end_stop_margin_m;
        measured_length_m
            .iter()
            .any(|length| *length < shortest + margin || *length > longest - margin)
    }

    /// One control tick: `reference` is the task-space reference for this tick,
    /// `measured_length_m` the encoder readings.
    pub fn step(
        &mut self,
        reference: &TaskTrajectory,
        measured_length_m: &LegVector,
    ) -> Result<ControlOutput, ControlError> {
        check_finite("reference pose", &POSE_ELEMENTS, reference.pose.as_slice())?;
        check_finite(
            "reference twist",
            &TWIST_ELEMENTS,
            reference.twist.as_slice(),
        )?;
        check_finite(
            "reference twist rate",
            &TWIST_ELEMENTS,
            reference.twist_rate.as_slice(),
        )?;
        check_finite(
            "measured leg lengths",
            &LEG_ELEMENTS,
            measured_length_m.as_slice(),
        )?;
        let dt = self.config.control_period_s;
        let limit = self.model.force_limit_n();

        // 1. Model at the measured pose: one LU of `J` serves `J^-1 x2^`, `M_l`,
        //    `M_l^-1` and `H_l` for the whole tick.
        let (measured_pose, legs) = self
            .forward_kinematics
            .solve_with_legs(&self.model, measured_length_m)?;
        let velocity_estimate = *self.velocity_observer.velocity_estimate_mps();
        let dynamics = self
            .model
            .factored_joint_dynamics(&legs, &velocity_estimate)?;

        // 2. Shaping, with the budget net of the last disturbance estimate.
        let last_estimate = self
            .disturbance_observer
            .as_ref()
            .map_or_else(LegVector::zeros, FuzzyDisturbanceObserver::current_estimate);
        // With the mass adapted, the plant needs `(1 - mass_estimate)` times what
        // the model says, so the shaper's model-force budget shrinks (or grows) by that.
        let mass_scale = 1.0 - self.mass_estimate;
        let budget = last_estimate.map(|estimate| (limit - estimate.abs()) / mass_scale);
        let (shaping, desired_legs) = match self.shaper.as_mut() {
            Some(shaper) => {
                let (shaped, legs) = shaper.step_with_legs(&self.model, reference, &budget, dt)?;
                (Some(shaped), legs)
            }
            None => (None, self.model.legs(&reference.pose)),
        };
        let desired = shaping
            .as_ref()
            .map_or(*reference, |shaped| shaped.trajectory);

        // 3. Desired leg motion (eq. 2).
        let leg_trajectory = LegTrajectory {
            position_m: desired_legs.lengths_m,
            velocity_mps: desired_legs.jacobian * desired.twist,
            acceleration_mps2: desired_legs.jacobian * desired.twist_rate
                + desired_legs.jacobian_dot_twist(&desired.twist),
        };

        // 4. Disturbance estimate and the control law (eq. 13). With mass
        //    adaptation, the estimate adds `mass_estimate` times the model's
        //    forces for the desired motion (the regressor of the mass error).
        //    The shaper has already worked those forces out for `X_d`.
        let mass_regressor = match (&shaping, self.features.mass_adaptation) {
            (_, false) => LegVector::zeros(),
            (Some(shaped), true) => shaped.shaped_force_n,
            (None, true) => {
                let (dynamic, bias) = self.model.leg_forces_for(
                    &desired_legs,
                    &desired.twist,
                    &desired.twist_rate,
                )?;
                dynamic + bias
            }
        };
        let fuzzy_estimate_n = match self.disturbance_observer.as_mut() {
            Some(observer) => observer.estimate(
                &(measured_length_m - leg_trajectory.position_m),
                &(velocity_estimate - leg_trajectory.velocity_mps),
            ),
            None => LegVector::zeros(),
        };
        let disturbance_estimate_n = fuzzy_estimate_n + mass_regressor * self.mass_estimate;
        let disturbance_mps2 = dynamics.mass_solve(&disturbance_estimate_n);
        let acceleration_command = self.law.acceleration_command(
            &leg_trajectory,
            measured_length_m,
            &velocity_estimate,
            &disturbance_mps2,
        );
        let demanded = dynamics.forces_for(&acceleration_command);
        // A demand that overflowed (a runaway shaped trajectory, a singular
        // pose) stops the controller rather than reach the actuators.
        check_finite("demanded leg forces", &LEG_ELEMENTS, demanded.as_slice())?;

        // 5. Saturate (or reallocate by the QP), then advance the observers.
        let command = match self.force_allocation.as_mut() {
            Some(allocation) => allocation.allocate(&demanded, limit, |axis| {
                dynamics.mass_times(&legs.jacobian.column(axis).into_owned())
            }),
            None => demanded.map(|force| force.clamp(-limit, limit)),
        };
        let mut saturated_mask = 0;
        for (leg, force) in demanded.iter().enumerate() {
            if force.abs() > limit {
                saturated_mask |= 1 << leg;
            }
        }
        let applied = if self.features.saturation_compensation {
            command
        } else {
            demanded
        };
        let model_acceleration = dynamics.acceleration_under(&applied);
        let at_end_stop = self.at_end_stop(measured_length_m);
        if let Some(observer) = self.disturbance_observer.as_mut() {
            let force_error = dynamics.mass_times(&observer.observation_error(&velocity_estimate));
            // The mass error adapts on the ticks the fuzzy weights do: adapting
            // on clipped ticks too was tried and tracked worse.
            if self.features.mass_adaptation
                && !at_end_stop
                && self.commands_applied
                && saturated_mask == 0
            {
                // Normalised gradient: a loop gain of at most
                // `mass_adaptation_gain` on any leg, as the fuzzy weights' `gamma`.
                let config = &self.config.fdorts_m;
                let weight_share_n = self.model.mass_kg() * self.model.gravity_mps2() / 6.0;
                let norm = mass_regressor
                    .norm_squared()
                    .max(6.0 * weight_share_n * weight_share_n)
                    .max(MASS_REGRESSOR_FLOOR_N2);
                let rate = config.mass_adaptation_gain * mass_regressor.dot(&force_error) / norm;
                self.mass_estimate = (self.mass_estimate + rate * dt)
                    .clamp(-config.mass_error_limit, config.mass_error_limit);
            }
            if saturated_mask != 0 || at_end_stop || !self.commands_applied {
                observer.hold(&velocity_estimate, dt);
            } else {
                observer.step_with_force_error(
                    &velocity_estimate,
                    &model_acceleration,
                    &disturbance_mps2,
                    &force_error,
                    dt,
                );
            }
        }
        self.velocity_observer.step(
            measured_length_m,
            &model_acceleration,
            &disturbance_mps2,
            dt,
        );

        Ok(ControlOutput {
            force_command_n: command,
            demanded_force_n: demanded,
            saturated_mask,
            measured_pose,
            desired,
            shaping,
            disturbance_estimate_n,
            leg_velocity_estimate_mps: velocity_estimate,
        })
    }
}
