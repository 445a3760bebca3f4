//! Limits in leg space: every reference keeps each leg inside its stroke less a
//! margin, under a leg speed, acceleration and jerk limit, by braking in time.
//!
//! A Stewart platform's six leg lengths are coordinates of its pose, so the
//! reference is limited leg by leg and mapped back by forward kinematics:
//!
//! 1. The washout's pose, twist and twist rate become leg length, speed and
//!    acceleration: `L(X)`, `Ldot = J t`, `Lddot = J tdot + Jdot t`.
//! 2. Each leg passes them through unchanged while they are *safe*: from the
//!    leg's state a stop with jerk at most `j`, acceleration at most `a` and speed
//!    at most `v` ends inside the limits ([`stopping_travel`], closed form).
//! 3. When the next state would not be safe, the leg leaves the reference and
//!    moves with the jerk closest to the one that tracks it
//!    (`a* = Lddot_r + k_v (Ldot_r - Ldot) + k_p (L_r - L)`) that keeps it safe;
//!    the jerk is constant over a step and integrated exactly. It joins the
//!    reference again once within a few micrometres of it.
//! 4. Forward kinematics gives the pose back, `t = J^-1 Ldot` and
//!    `tdot = J^-1 (Lddot - Jdot t)`.
//!
//! So position, velocity and acceleration stay continuous (the jerk is bounded)
//! and a leg never reaches a limit to be clipped there. While every leg follows
//! its reference the output is the input, bit for bit.

use platform::{
    ConfigError, ForwardKinematics, LegVector, Lu6, PlatformModel, TaskTrajectory, Twist,
};

use crate::config::WorkspaceConfig;

/// A leg rejoins its reference within these (m, m/s, m/s^2).
const REJOIN_LENGTH_M: f64 = 2e-6;
const REJOIN_SPEED_MPS: f64 = 2e-5;
const REJOIN_ACCELERATION_MPS2: f64 = 2e-3;
/// Bisection steps for the safe jerk: `2 j / 2^24` is far below any change
/// that matters.
const BISECTIONS: usize = 24;

/// One leg's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegBounds {
    /// Shortest and longest length allowed (m): the stroke less the margin.
    pub length_m: [f64; 2],
    pub speed_mps: f64,
    pub acceleration_mps2: f64,
    pub jerk_mps3: f64,
}

/// A leg's length, speed and acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegState {
    pub length_m: f64,
    pub speed_mps: f64,
    pub acceleration_mps2: f64,
}

impl LegState {
    /// After `dt_s` at constant `jerk`, integrated exactly.
    pub fn advanced(&self, jerk: f64, dt_s: f64) -> Self {
        let (v, a) = (self.speed_mps, self.acceleration_mps2);
        Self {
            length_m: self.length_m
                + v * dt_s
                + a * dt_s * dt_s / 2.0
                + jerk * dt_s * dt_s * dt_s / 6.0,
            speed_mps: v + a * dt_s + jerk * dt_s * dt_s / 2.0,
            acceleration_mps2: a + jerk * dt_s,
        }
    }

    fn mirrored(&self) -> Self {
        Self {
            length_m: -self.length_m,
            speed_mps: -self.speed_mps,
            acceleration_mps2: -self.acceleration_mps2,
        }
    }
}

/// How far forward (towards `+`) a leg at speed `v` and acceleration `a` still
/// travels when it stops as fast as the limits allow: jerk `-j` until the
/// deceleration reaches `a_max` (or less, if the stop is short), hold it, then
/// jerk `+j` back to zero acceleration as the speed reaches zero. Never negative.
pub fn stopping_travel(v: f64, a: f64, a_max: f64, j: f64) -> f64 {
    // Releasing an acceleration (or deceleration) alone changes the speed by a|a|/2j.
    if a <= 0.0 && v - a * a / (2.0 * j) <= 0.0 {
        if v <= 0.0 {
            return 0.0;
        }
        // Stops while the deceleration is released: v + a t + j t^2 / 2 = 0.
        let t = (-a - (a * a - 2.0 * j * v).max(0.0).sqrt()) / j;
        return (v * t + a * t * t / 2.0 + j * t * t * t / 6.0).max(0.0);
    }
    // Peak deceleration a_p: v + (a^2 - a_p^2) / 2j - a_p^2 / 2j - a_p t2 = 0.
    let unbounded = (j * v + a * a / 2.0).max(0.0).sqrt();
    let (peak, plateau_s) = if unbounded <= a_max {
        (unbounded, 0.0)
    } else {
        (
            a_max,
            ((v + (a * a - 2.0 * a_max * a_max) / (2.0 * j)) / a_max).max(0.0),
        )
    };
    let ramp_down_s = ((a + peak) / j).max(0.0);
    let ramp_up_s = peak / j;
    let mut travel = v * ramp_down_s + a * ramp_down_s * ramp_down_s / 2.0
        - j * ramp_down_s * ramp_down_s * ramp_down_s / 6.0;
    let v1 = v + a * ramp_down_s - j * ramp_down_s * ramp_down_s / 2.0;
    travel += v1 * plateau_s - peak * plateau_s * plateau_s / 2.0;
    let v2 = v1 - peak * plateau_s;
    travel += v2 * ramp_up_s - peak * ramp_up_s * ramp_up_s / 2.0
        + j * ramp_up_s * ramp_up_s * ramp_up_s / 6.0;
    travel.max(0.0)
}

/// Safe towards the longer end: acceleration, the speed once the acceleration
/// is released, and the stop all within the limits.
fn safe_towards_longest(state: &LegState, bounds: &LegBounds, longest_m: f64) -> bool {
    let (v, a) = (state.speed_mps, state.acceleration_mps2);
    let j = bounds.jerk_mps3;
    let released_speed = if a > 0.0 { v + a * a / (2.0 * j) } else { v };
    a <= bounds.acceleration_mps2
        && released_speed <= bounds.speed_mps
        && state.length_m + stopping_travel(v, a, bounds.acceleration_mps2, j) <= longest_m
}

impl LegBounds {
    fn safe_up(&self, state: &LegState) -> bool {
        safe_towards_longest(state, self, self.length_m[1])
    }

    fn safe_down(&self, state: &LegState) -> bool {
        safe_towards_longest(&state.mirrored(), self, -self.length_m[0])
    }

    /// Whether a stop within the limits exists from `state` both ways.
    pub fn safe(&self, state: &LegState) -> bool {
        self.safe_up(state) && self.safe_down(state)
    }
}

/// One leg's governor.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LegGovernor {
    state: LegState,
    following: bool,
}

/// Gains of the way back to the reference (1/s^2, 1/s): a double pole at 4 rad/s.
const TRACK_KP: f64 = 16.0;
const TRACK_KV: f64 = 8.0;

impl LegGovernor {
    /// The leg's next state given its reference's.
    fn step(&mut self, reference: &LegState, bounds: &LegBounds, dt_s: f64) -> LegState {
        if self.following && bounds.safe(reference) {
            self.state = *reference;
            return self.state;
        }
        self.following = false;
        let state = self.state;
        let wanted_acceleration = reference.acceleration_mps2
            + TRACK_KV * (reference.speed_mps - state.speed_mps)
            + TRACK_KP * (reference.length_m - state.length_m);
        let j_max = bounds.jerk_mps3;
        let wanted = ((wanted_acceleration - state.acceleration_mps2) / dt_s).clamp(-j_max, j_max);
        let next = |jerk: f64| state.advanced(jerk, dt_s);
        let jerk = if !bounds.safe_up(&next(wanted)) {
            // The largest jerk at or below `wanted` that is safe towards the longest end.
            largest_safe(-j_max, wanted, |jerk| bounds.safe_up(&next(jerk)))
        } else if !bounds.safe_down(&next(wanted)) {
            -largest_safe(-j_max, -wanted, |jerk| bounds.safe_down(&next(-jerk)))
        } else {
            wanted
        };
        self.state = next(jerk);
        let near = (self.state.length_m - reference.length_m).abs() < REJOIN_LENGTH_M
            && (self.state.speed_mps - reference.speed_mps).abs() < REJOIN_SPEED_MPS
            && (self.state.acceleration_mps2 - reference.acceleration_mps2).abs()
                < REJOIN_ACCELERATION_MPS2;
        if near && bounds.safe(reference) {
            self.following = true;
        }
        self.state
    }
}

/// The largest `x` in `[low, high]` with `safe(x)`, for `safe` true below some
/// point; `low` when none is (the hardest brake there is).
fn largest_safe(low: f64, high: f64, safe: impl Fn(f64) -> bool) -> f64 {
    if !safe(low) {
        return low;
    }
    platform::largest_inside(low, high, BISECTIONS, safe)
}

/// The six legs' governors and the kinematics between pose and legs.
#[derive(Debug, Clone)]
pub struct LegSpaceLimiter {
    model: PlatformModel,
    bounds: LegBounds,
    legs: [LegGovernor; 6],
    forward_kinematics: ForwardKinematics,
    dt_s: f64,
    /// Steps on which any leg left its reference.
    governed_steps: u64,
    /// Steps on which forward kinematics failed and the last output was held.
    kinematics_failures: u64,
    last_output: TaskTrajectory,
}

impl LegSpaceLimiter {
    /// For `model` at steps of `dt_s`, starting at rest at neutral. A workspace
    /// the legs cannot have (neutral legs within the margin of a stroke end, or
    /// limits beyond the actuators') is an error naming the key.
    pub fn new(
        model: &PlatformModel,
        config: &WorkspaceConfig,
        dt_s: f64,
    ) -> Result<Self, ConfigError> {
        let [shortest, longest] = model.stroke_m();
        let margin = config.stroke_margin_m;
        let neutral = model.legs(&platform::Pose::zeros()).lengths_m;
        for (leg, length) in neutral.iter().enumerate() {
            if *length - shortest <= margin || longest - *length <= margin {
                return Err(ConfigError::Inconsistent {
                    key: "washout.workspace.stroke_margin_m".into(),
                    reason: format!(
                        "leg {} is {length:.4} m at neutral, within the {margin} m margin of its stroke [{shortest}, {longest}] m: no workspace is left",
                        leg + 1
                    ),
                });
            }
        }
        if config.leg_speed_limit_mps > model.velocity_limit_mps() {
            return Err(ConfigError::OutOfRange {
                key: "washout.workspace.leg_speed_limit_mps".into(),
                value: config.leg_speed_limit_mps.to_string(),
                expected: format!(
                    "at most the actuators' velocity_limit_mps, {} m/s",
                    model.velocity_limit_mps()
                ),
            });
        }
        let rest = LegGovernor {
            state: LegState::default(),
            following: true,
        };
        let mut legs = [rest; 6];
        for (governor, length) in legs.iter_mut().zip(neutral.iter()) {
            governor.state.length_m = *length;
        }
        Ok(Self {
            model: model.clone(),
            bounds: LegBounds {
                length_m: [shortest + margin, longest - margin],
                speed_mps: config.leg_speed_limit_mps,
                acceleration_mps2: config.leg_acceleration_limit_mps2,
                jerk_mps3: config.leg_jerk_limit_mps3,
            },
            legs,
            forward_kinematics: ForwardKinematics::new(),
            dt_s,
            governed_steps: 0,
            kinematics_failures: 0,
            last_output: TaskTrajectory {
                pose: platform::Pose::zeros(),
                twist: Twist::zeros(),
                twist_rate: Twist::zeros(),
            },
        })
    }

    pub fn bounds(&self) -> &LegBounds {
        &self.bounds
    }

    /// Steps on which a leg was braked off its reference.
    pub fn governed_steps(&self) -> u64 {
        self.governed_steps
    }

    /// Steps on which forward kinematics failed (none expected inside the stroke).
    pub fn kinematics_failures(&self) -> u64 {
        self.kinematics_failures
    }

    /// Whether every leg follows its reference.
    pub fn following(&self) -> bool {
        self.legs.iter().all(|leg| leg.following)
    }

    /// The limited trajectory for this step's `reference`.
    pub fn apply(&mut self, reference: &TaskTrajectory) -> TaskTrajectory {
        let kinematics = self.model.legs(&reference.pose);
        let speeds = kinematics.leg_velocities(&reference.twist);
        let accelerations = kinematics.jacobian * reference.twist_rate
            + kinematics.jacobian_dot_twist(&reference.twist);
        let mut lengths = LegVector::zeros();
        let mut leg_speeds = LegVector::zeros();
        let mut leg_accelerations = LegVector::zeros();
        for (leg, governor) in self.legs.iter_mut().enumerate() {
            let wanted = LegState {
                length_m: kinematics.lengths_m[leg],
                speed_mps: speeds[leg],
                acceleration_mps2: accelerations[leg],
            };
            let state = governor.step(&wanted, &self.bounds, self.dt_s);
            lengths[leg] = state.length_m;
            leg_speeds[leg] = state.speed_mps;
            leg_accelerations[leg] = state.acceleration_mps2;
        }
        if self.legs.iter().all(|leg| leg.following) {
            self.forward_kinematics.warm_start(reference.pose);
            self.last_output = *reference;
            return *reference;
        }
        self.governed_steps += 1;
        self.last_output = match self.pose_of_legs(&lengths, &leg_speeds, &leg_accelerations) {
            Some(output) => output,
            None => {
                self.kinematics_failures += 1;
                self.last_output
            }
        };
        self.last_output
    }

    /// Pose, twist and twist rate of legs with these lengths, speeds and accelerations.
    fn pose_of_legs(
        &mut self,
        lengths: &LegVector,
        speeds: &LegVector,
        accelerations: &LegVector,
    ) -> Option<TaskTrajectory> {
        let (pose, kinematics) = self
            .forward_kinematics
            .solve_with_legs(&self.model, lengths)
            .ok()?;
        let lu = Lu6::new(&kinematics.jacobian)?;
        let twist = lu.solve(speeds);
        let twist_rate = lu.solve(&(accelerations - kinematics.jacobian_dot_twist(&twist)));
        Some(TaskTrajectory {
            pose,
            twist,
            twist_rate,
        })
    }
}
