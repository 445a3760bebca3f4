//! Fuzzy disturbance observer (paper eq. 19) with bounded adaptation.
//!
//! Design choices, which the paper leaves open:
//! - One fuzzy system per leg. Its inputs are the leg's tracking error
//!   `e1 = x1 - x_d` and its estimated rate `e2 = x2^ - xdot_d`. Each input has three
//!   Gaussian sets (negative, zero, positive) centred at `-s, 0, +s` with standard
//!   deviation `s / 2`, where `s` is the configured spread; the 9 product rules are
//!   normalised so the basis `xi` sums to 1 (Wang and Mendel fuzzy basis functions).
//! - The systems estimate the disturbance as a leg force `d^_i = theta_i^T xi` (N),
//!   and `Omega^ = M_l^-1 d^`. A constant load on a leg is then a constant target,
//!   whereas the paper's acceleration-level `Omega = M_l^-1 D_l` changes with the
//!   pose even for a constant load, which a fuzzy system over tracking errors cannot
//!   follow.
//! - Adaptation, with the measurable error `zeta = x2^ - mu`:
//!   `theta_i_dot = gamma xi (M_l zeta)_i / (xi^T xi) - leakage theta_i`, then each
//!   weight is projected onto `[-limit, +limit]`. Dividing by `xi^T xi` makes the
//!   loop gain exactly `gamma` wherever the inputs are, so the Routh bound of
//!   docs/controller.md, section "Gain bound of the disturbance observer"
//!   (`gamma < 155.6` for `sigma = 20`, `G_D = 10`, `G_P = 100`) applies as it
//!   stands. The projection keeps `|d^_i| <= limit` (the basis is
//!   normalised), so the estimate never asks for more than the actuators have. The
//!   paper's law `gamma Xi^T P B xi^T` needs the unmeasurable full error `Xi`; this
//!   uses only what is measured.
//! - Anti-windup: while the model cannot explain the legs' motion, because a
//!   leg's demand is clipped or a leg is at an end stop, the observer is held
//!   ([`FuzzyDisturbanceObserver::hold`]): the weights do not integrate and leak
//!   towards zero, and `mu` restarts at `x2^`. Otherwise the estimate would take
//!   the end stop's force or a force nobody commanded (another publisher, a
//!   drive's own limit) for a disturbance, reach its bound, and keep pushing
//!   once the cause is gone. Saturation compensation (`f = sat(u)`) covers the
//!   clipping the controller knows about; holding covers what it cannot know.

use nalgebra::{Matrix6, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use platform::LegVector;

/// Rules per leg: 3 sets on each of 2 inputs.
pub const RULES: usize = 9;

/// Fuzzy basis values, one column per leg.
type Basis = SMatrix<f64, RULES, 6>;

/// FDO settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyObserverConfig {
    /// `sigma` of eq. 19 (1/s).
    pub sigma: f64,
    /// Adaptation gain `gamma` (1/s).
    pub gamma: f64,
    /// Leakage on the weights (1/s); 0 relies on projection alone.
    pub leakage_per_s: f64,
    /// Bound on each weight, and so on each leg's estimate (N).
    pub estimate_limit_n: f64,
    /// Spread `s` of the position-error sets (m).
    pub position_error_spread_m: f64,
    /// Spread `s` of the velocity-error sets (m/s).
    pub velocity_error_spread_mps: f64,
    /// Leakage on the weights while the observer is held (1/s).
    pub hold_leakage_per_s: f64,
    /// A measured leg this close to a stroke end holds the observer (m).
    pub end_stop_margin_m: f64,
}

impl Default for FuzzyObserverConfig {
    fn default() -> Self {
        Self {
            sigma: 20.0,
            gamma: 100.0,
            leakage_per_s: 0.0,
            estimate_limit_n: 2000.0,
            position_error_spread_m: 0.05,
            velocity_error_spread_mps: 0.5,
            hold_leakage_per_s: 2.0,
            end_stop_margin_m: 0.005,
        }
    }
}

/// The observer state: `mu` of eq. 19 and the fuzzy weights.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyDisturbanceObserver {
    config: FuzzyObserverConfig,
    mu_mps: LegVector,
    weights_n: Basis,
    basis: Basis,
}

impl FuzzyDisturbanceObserver {
    /// Starts with no disturbance estimate and `mu = x2^`, so `zeta = 0`.
    pub fn new(config: FuzzyObserverConfig, velocity_estimate_mps: &LegVector) -> Self {
        Self {
            config,
            mu_mps: *velocity_estimate_mps,
            weights_n: Basis::zeros(),
            basis: Basis::from_element(1.0 / RULES as f64),
        }
    }

    /// The leg-force estimate `d^` (N) at these tracking errors, and keeps the basis
    /// for the next [`Self::step`].
    pub fn estimate(
        &mut self,
        position_error_m: &LegVector,
        velocity_error_mps: &LegVector,
    ) -> LegVector {
        for leg in 0..6 {
            let column = basis_functions(
                position_error_m[leg] / self.config.position_error_spread_m,
                velocity_error_mps[leg] / self.config.velocity_error_spread_mps,
            );
            self.basis.set_column(leg, &column);
        }
        self.current_estimate()
    }

    /// `d^` at the basis of the last [`Self::estimate`] (N).
    pub fn current_estimate(&self) -> LegVector {
        LegVector::from_fn(|leg, _| self.weights_n.column(leg).dot(&self.basis.column(leg)))
    }

    /// Forgets the estimate, as at the start: zero weights and `mu = x2^`.
    pub fn reset(&mut self, velocity_estimate_mps: &LegVector) {
        self.weights_n.fill(0.0);
        self.mu_mps = *velocity_estimate_mps;
    }

    /// A tick in which the model cannot explain the legs' motion (anti-windup):
    /// the weights leak towards zero instead of integrating, and `mu` follows
    /// `x2^`, so adaptation resumes from a zero observation error.
    pub fn hold(&mut self, velocity_estimate_mps: &LegVector, dt_s: f64) {
        self.weights_n *= (-self.config.hold_leakage_per_s * dt_s).exp();
        self.mu_mps = *velocity_estimate_mps;
    }

    /// The observation error `zeta = x2^ - mu` (m/s).
    pub fn observation_error(&self, velocity_estimate_mps: &LegVector) -> LegVector {
        velocity_estimate_mps - self.mu_mps
    }

    /// Advances `mu` (eq. 19) and the weights by `dt_s`:
    /// `mu_dot = -sigma mu + sigma x2^ + M_l^-1 (-H_l + f) + Omega^`.
    pub fn step(
        &mut self,
        velocity_estimate_mps: &LegVector,
        model_acceleration_mps2: &LegVector,
        disturbance_mps2: &LegVector,
        joint_mass: &Matrix6<f64>,
        dt_s: f64,
    ) {
        let force_error = joint_mass * self.observation_error(velocity_estimate_mps);
        self.step_with_force_error(
            velocity_estimate_mps,
            model_acceleration_mps2,
            disturbance_mps2,
            &force_error,
            dt_s,
        );
    }

    /// As [`Self::step`], with `force_error_n = M_l zeta` given, for callers that
    /// apply `M_l` in factored form.
    pub fn step_with_force_error(
        &mut self,
        velocity_estimate_mps: &LegVector,
        model_acceleration_mps2: &LegVector,
        disturbance_mps2: &LegVector,
        force_error_n: &LegVector,
        dt_s: f64,
    ) {
        let config = self.config;
        for leg in 0..6 {
            let basis = self.basis.column(leg);
            let gain = config.gamma / basis.norm_squared().max(f64::MIN_POSITIVE);
            let mut weights = self.weights_n.column_mut(leg);
            let rate = basis * (gain * force_error_n[leg]) - &weights * config.leakage_per_s;
            weights += rate * dt_s;
            weights.apply(|weight| {
                *weight = weight.clamp(-config.estimate_limit_n, config.estimate_limit_n)
            });
        }
        let mu_rate = -config.sigma * self.mu_mps
            + config.sigma * velocity_estimate_mps
            + model_acceleration_mps2
            + disturbance_mps2;
        self.mu_mps += mu_rate * dt_s;
    }
}

/// `exp(-2)`.
const EXP_MINUS_2: f64 = 0.135_335_283_236_612_7;

/// Normalised basis of the 9 rules at normalised inputs (error / spread).
///
/// The memberships `exp(-2 (x - c)^2)`, `c` in `{-1, 0, 1}`, share the factor
/// `exp(-2 x^2)`, which the normalisation cancels; what is left per input is
/// `[exp(-2 - 4x), 1, exp(4x - 2)]`: one exponential instead of three. The rule
/// basis is the outer product of the two normalised input bases. Within 10 spreads
/// on both inputs, where the direct product cannot underflow (its largest term is at
/// least `exp(-324)`), this is the same function to rounding; beyond, the direct
/// formula and its corner fallback are used as they stand.
fn basis_functions(position: f64, velocity: f64) -> SVector<f64, RULES> {
    if !(position.abs() <= 10.0 && velocity.abs() <= 10.0) {
        return basis_functions_direct(position, velocity);
    }
    let sets = |input: f64| {
        let growth = (4.0 * input).exp();
        let sets = [EXP_MINUS_2 / growth, 1.0, EXP_MINUS_2 * growth];
        let scale = 1.0 / (sets[0] + sets[1] + sets[2]);
        sets.map(|set| set * scale)
    };
    let (first, second) = (sets(position), sets(velocity));
    SVector::<f64, RULES>::from_fn(|rule, _| first[rule / 3] * second[rule % 3])
}

/// [`basis_functions`] straight from its definition.
fn basis_functions_direct(position: f64, velocity: f64) -> SVector<f64, RULES> {
    let memberships = |input: f64| {
        // Centres -1, 0, +1 with standard deviation 1/2.
        [-1.0, 0.0, 1.0].map(|centre: f64| (-2.0 * (input - centre).powi(2)).exp())
    };
    let (first, second) = (memberships(position), memberships(velocity));
    let mut basis = SVector::<f64, RULES>::from_fn(|rule, _| first[rule / 3] * second[rule % 3]);
    let total = basis.sum();
    if total > 1e-300 {
        basis /= total;
    } else {
        // Far outside every set: the nearest corner rule takes over.
        basis.fill(0.0);
        let corner = |input: f64| if input < 0.0 { 0 } else { 2 };
        basis[corner(position) * 3 + corner(velocity)] = 1.0;
    }
    basis
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_normalised_everywhere() {
        for (position, velocity) in [
            (0.0, 0.0),
            (0.7, -0.2),
            (5.0, -9.0),
            (1e6, 1e6),
            (-40.0, 0.0),
        ] {
            let basis = basis_functions(position, velocity);
            assert!((basis.sum() - 1.0).abs() < 1e-12, "{position} {velocity}");
            assert!(basis.iter().all(|value| (0.0..=1.0).contains(value)));
        }
        // At zero error the zero-zero rule dominates.
        assert!(basis_functions(0.0, 0.0)[4] > 0.5);
    }

    #[test]
    fn factored_basis_matches_the_definition() {
        let mut worst: f64 = 0.0;
        for i in -100..=100 {
            for j in -100..=100 {
                let (position, velocity) = (f64::from(i) * 0.1, f64::from(j) * 0.1 + 0.013);
                let fast = basis_functions(position, velocity);
                let direct = basis_functions_direct(position, velocity);
                for rule in 0..RULES {
                    let error = (fast[rule] - direct[rule]).abs();
                    worst = worst.max(error / direct[rule].clamp(1e-300, 1.0));
                    assert!(
                        error <= 1e-12 * direct[rule].max(1e-3),
                        "{position} {velocity}"
                    );
                }
            }
        }
        assert!(worst < 1e-9, "worst relative difference {worst}");
    }

    /// An observer that has learnt a push of about 500 N on every leg.
    fn observer_with_an_estimate() -> FuzzyDisturbanceObserver {
        let mut observer =
            FuzzyDisturbanceObserver::new(FuzzyObserverConfig::default(), &LegVector::zeros());
        let mass = Matrix6::identity() * 50.0;
        for _ in 0..2000 {
            observer.estimate(&LegVector::zeros(), &LegVector::zeros());
            // The legs accelerate at 10 m/s^2 more than the model says.
            let velocity = observer.mu_mps + LegVector::from_element(0.01);
            observer.step(
                &velocity,
                &LegVector::zeros(),
                &LegVector::zeros(),
                &mass,
                1e-3,
            );
        }
        observer
    }

    #[test]
    fn holding_stops_integration_leaks_the_weights_and_clears_the_error() {
        let mut observer = observer_with_an_estimate();
        let learnt = observer.current_estimate();
        assert!(learnt.iter().all(|force| *force > 100.0), "{learnt}");
        // Held for 1 s on a velocity the model cannot explain at all.
        let velocity = LegVector::from_element(3.0);
        for _ in 0..1000 {
            observer.estimate(&LegVector::zeros(), &LegVector::zeros());
            observer.hold(&velocity, 1e-3);
        }
        let held = observer.current_estimate();
        let leak = (-FuzzyObserverConfig::default().hold_leakage_per_s).exp();
        for leg in 0..6 {
            assert!((held[leg] - learnt[leg] * leak).abs() < 1e-6 * learnt[leg].abs());
        }
        assert_eq!(observer.observation_error(&velocity), LegVector::zeros());
    }

    #[test]
    fn reset_forgets_the_estimate() {
        let mut observer = observer_with_an_estimate();
        let velocity = LegVector::from_element(0.2);
        observer.reset(&velocity);
        assert_eq!(observer.current_estimate(), LegVector::zeros());
        assert_eq!(observer.observation_error(&velocity), LegVector::zeros());
    }
}
