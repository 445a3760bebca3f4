//! Limits in actuator space: every reference keeps each actuator (a linear
//! leg's length or a crank arm's angle) inside its travel less a margin, under
//! a speed, acceleration and jerk limit, by braking in time.
//!
//! Six actuator coordinates are coordinates of the pose, so the reference is
//! limited actuator by actuator and mapped back by forward kinematics
//! ([`platform::ActuatorKinematics`]; lengths in m or angles in rad):
//!
//! 1. The washout's pose, twist and twist rate become actuator position, speed
//!    and acceleration: `q(X)`, `qdot = J t`, `qddot = J tdot + Jdot t`.
//! 2. Each actuator passes them through unchanged while they are *safe*: from
//!    its state a stop with jerk at most `j`, acceleration at most `a` and speed
//!    at most `v` ends inside the limits ([`stopping_travel`], closed form).
//! 3. When the next state would not be safe, the actuator leaves the reference
//!    and moves with the jerk closest to the one that tracks it
//!    (`a* = qddot_r + k_v (qdot_r - qdot) + k_p (q_r - q)`) that keeps it safe;
//!    the jerk is constant over a step and integrated exactly. It joins the
//!    reference again once within a few micrometres (microradians) of it. A
//!    reference whose rods a crank rig cannot close, or would close using more
//!    than [`ROD_REACH_LIMIT`] of their reach, is drawn back towards neutral
//!    to the nearest one they can, and the arms track that until the
//!    reference is within reach again. Braking arms keep the rods within
//!    [`BRAKING_REACH_LIMIT`] where they stand and along their stop: when
//!    their own jerks would not, all six take the same share of the way to
//!    their stopping jerks. Following arms leave their reference when the
//!    stop from their next state would take a rod past that limit.
//! 4. Forward kinematics gives the pose back, `t = J^-1 qdot` and
//!    `tdot = J^-1 (qddot - Jdot t)`.
//!
//! So position, velocity and acceleration stay continuous (the jerk is bounded)
//! and an actuator never reaches a limit to be clipped there. While every
//! actuator follows its reference the output is the input, bit for bit.

use platform::{
    ActuatorKind, ActuatorKinematics, ConfigError, ForwardKinematics, KinematicsError, LegVector,
    Lu6, PlatformModel, Pose, TaskTrajectory, Twist,
};

use crate::config::WorkspaceConfig;

/// An actuator rejoins its reference within these (m, m/s, m/s^2, or the same
/// in rad).
const REJOIN_LENGTH_M: f64 = 2e-6;
const REJOIN_SPEED_MPS: f64 = 2e-5;
const REJOIN_ACCELERATION_MPS2: f64 = 2e-3;
/// Bisection steps for the safe jerk: `2 j / 2^24` is far below any change
/// that matters.
const BISECTIONS: usize = 24;
/// A reference whose rods use more of their reach than this is drawn back
/// towards neutral.
pub use platform::ROD_REACH_LIMIT;
/// The largest share of its reach a rod may use while the arms brake off their
/// references, where they stand and where their stops end: room between
/// [`ROD_REACH_LIMIT`] and 1, where a rod would stand in line with its arm.
pub const BRAKING_REACH_LIMIT: f64 = 0.85;

/// One actuator's limits, in m (legs) or rad (arms) and their time derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorBounds {
    /// Lowest and highest position allowed: the travel less the margin.
    pub position: [f64; 2],
    pub speed: f64,
    pub acceleration: f64,
    pub jerk: f64,
}

/// An actuator's position, speed and acceleration (m or rad, per s, per s^2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorState {
    pub position: f64,
    pub speed: f64,
    pub acceleration: f64,
}

impl ActuatorState {
    /// After `dt_s` at constant `jerk`, integrated exactly.
    pub fn advanced(&self, jerk: f64, dt_s: f64) -> Self {
        let (v, a) = (self.speed, self.acceleration);
        Self {
            position: self.position
                + v * dt_s
                + a * dt_s * dt_s / 2.0
                + jerk * dt_s * dt_s * dt_s / 6.0,
            speed: v + a * dt_s + jerk * dt_s * dt_s / 2.0,
            acceleration: a + jerk * dt_s,
        }
    }

    /// The safe jerk after which the acceleration is `-k v` at the step's end,
    /// `k` = [`STOP_RATE`]: the speed then decays to rest without reversing.
    fn stopping_jerk(&self, bounds: &ActuatorBounds, dt: f64) -> f64 {
        bounds.safe_jerk(self, self.unchecked_stopping_jerk(dt), dt)
    }

    /// [`Self::stopping_jerk`] before the travel limits are applied.
    fn unchecked_stopping_jerk(&self, dt: f64) -> f64 {
        let (v, a) = (self.speed, self.acceleration);
        (-STOP_RATE * (v + a * dt) - a) / (dt + STOP_RATE * dt * dt / 2.0)
    }

    fn mirrored(&self) -> Self {
        Self {
            position: -self.position,
            speed: -self.speed,
            acceleration: -self.acceleration,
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

/// Safe towards the upper end: acceleration, the speed once the acceleration
/// is released, and the stop all within the limits.
fn safe_towards_highest(state: &ActuatorState, bounds: &ActuatorBounds, highest: f64) -> bool {
    let (v, a) = (state.speed, state.acceleration);
    let j = bounds.jerk;
    let released_speed = if a > 0.0 { v + a * a / (2.0 * j) } else { v };
    a <= bounds.acceleration
        && released_speed <= bounds.speed
        && state.position + stopping_travel(v, a, bounds.acceleration, j) <= highest
}

impl ActuatorBounds {
    fn safe_up(&self, state: &ActuatorState) -> bool {
        safe_towards_highest(state, self, self.position[1])
    }

    fn safe_down(&self, state: &ActuatorState) -> bool {
        safe_towards_highest(&state.mirrored(), self, -self.position[0])
    }

    /// Whether a stop within the limits exists from `state` both ways.
    pub fn safe(&self, state: &ActuatorState) -> bool {
        self.safe_up(state) && self.safe_down(state)
    }

    /// The jerk nearest `wanted` (clamped to the jerk limit) after which, held
    /// for `dt_s` from `state`, a stop within the limits still exists; the
    /// hardest brake when none does.
    pub fn safe_jerk(&self, state: &ActuatorState, wanted: f64, dt_s: f64) -> f64 {
        let j_max = self.jerk;
        let wanted = wanted.clamp(-j_max, j_max);
        let next = |jerk: f64| state.advanced(jerk, dt_s);
        if !self.safe_up(&next(wanted)) {
            // The largest jerk at or below `wanted` that is safe towards the upper end.
            largest_safe(-j_max, wanted, |jerk| self.safe_up(&next(jerk)))
        } else if !self.safe_down(&next(wanted)) {
            -largest_safe(-j_max, -wanted, |jerk| self.safe_down(&next(-jerk)))
        } else {
            wanted
        }
    }
}

/// One actuator's governor.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LegGovernor {
    state: ActuatorState,
    following: bool,
}

/// Gains of the way back to the reference (1/s^2, 1/s): a double pole at 4 rad/s.
const TRACK_KP: f64 = 16.0;
const TRACK_KV: f64 = 8.0;
/// The rate (1/s) at which a coherent stop's speed decays.
const STOP_RATE: f64 = 20.0;
/// A coherent stop is predicted this many steps ahead, each at least this
/// long (s): 0.32 s, in which the fastest arm comes to rest.
const STOP_PREDICTION_STEPS: usize = 16;
const STOP_PREDICTION_STEP_S: f64 = 0.02;
/// Bisection steps for the share of the coherent stop: `2^-10` of the way
/// between tracking and stopping.
const STOP_BISECTIONS: usize = 10;
/// Following arms skip the prediction of their whole stop when the rods are
/// this far inside [`BRAKING_REACH_LIMIT`] where it starts and where it ends.
const FOLLOWING_REACH_BAND: f64 = 0.05;

impl LegGovernor {
    /// The safe jerk after which the state meets `a = a_r + k_v (v_r - v) + k_p (p_r - p)`
    /// at the step's end, where the reference is: exact for a reference of
    /// constant jerk, so a braked actuator catches a moving reference up
    /// rather than lag it by the step.
    fn tracking_jerk(&self, reference: &ActuatorState, bounds: &ActuatorBounds, dt: f64) -> f64 {
        let ActuatorState {
            position: p,
            speed: v,
            acceleration: a,
        } = self.state;
        let wanted = (reference.acceleration - a
            + TRACK_KV * (reference.speed - v - a * dt)
            + TRACK_KP * (reference.position - p - v * dt - a * dt * dt / 2.0))
            / (dt + TRACK_KV * dt * dt / 2.0 + TRACK_KP * dt * dt * dt / 6.0);
        bounds.safe_jerk(&self.state, wanted, dt)
    }

    /// The actuator's next state given its reference's.
    fn step(
        &mut self,
        reference: &ActuatorState,
        bounds: &ActuatorBounds,
        dt_s: f64,
    ) -> ActuatorState {
        if self.following && bounds.safe(reference) {
            self.state = *reference;
            return self.state;
        }
        self.following = false;
        self.state = self
            .state
            .advanced(self.tracking_jerk(reference, bounds, dt_s), dt_s);
        let near = (self.state.position - reference.position).abs() < REJOIN_LENGTH_M
            && (self.state.speed - reference.speed).abs() < REJOIN_SPEED_MPS
            && (self.state.acceleration - reference.acceleration).abs() < REJOIN_ACCELERATION_MPS2;
        if near && bounds.safe(reference) {
            self.following = true;
        }
        self.state
    }
}

/// Which limits a predicted coherent stop keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StopLimits {
    /// Travel, speed, acceleration and jerk, as the governors' own stops.
    All,
    /// The jerk limit alone: a cheap estimate of where the stop ends.
    JerkOnly,
}

/// Whether every actuator is at rest, as a coherent stop ends.
fn at_rest(states: &[ActuatorState; 6]) -> bool {
    states.iter().all(|state| {
        state.speed.abs() < REJOIN_SPEED_MPS && state.acceleration.abs() < REJOIN_ACCELERATION_MPS2
    })
}

/// The largest `x` in `[low, high]` with `safe(x)`, for `safe` true below some
/// point; `low` when none is (the hardest brake there is).
fn largest_safe(low: f64, high: f64, safe: impl Fn(f64) -> bool) -> f64 {
    if !safe(low) {
        return low;
    }
    platform::largest_inside(low, high, BISECTIONS, safe)
}

/// What bounds one kind of actuator in `[washout.workspace]`, with its keys.
struct KindLimits {
    margin: f64,
    speed: f64,
    acceleration: f64,
    jerk: f64,
    margin_key: &'static str,
    speed_key: &'static str,
    /// `m` or `rad`.
    unit: &'static str,
    /// `leg` or `arm`, and what its travel is called.
    actuator: &'static str,
    travel: &'static str,
}

impl KindLimits {
    fn of(kind: ActuatorKind, config: &WorkspaceConfig) -> Self {
        match kind {
            ActuatorKind::Linear => Self {
                margin: config.stroke_margin_m,
                speed: config.leg_speed_limit_mps,
                acceleration: config.leg_acceleration_limit_mps2,
                jerk: config.leg_jerk_limit_mps3,
                margin_key: "washout.workspace.stroke_margin_m",
                speed_key: "washout.workspace.leg_speed_limit_mps",
                unit: "m",
                actuator: "leg",
                travel: "stroke",
            },
            ActuatorKind::Rotary => Self {
                margin: config.arm_angle_margin_rad,
                speed: config.arm_speed_limit_rad_s,
                acceleration: config.arm_acceleration_limit_rad_s2,
                jerk: config.arm_jerk_limit_rad_s3,
                margin_key: "washout.workspace.arm_angle_margin_rad",
                speed_key: "washout.workspace.arm_speed_limit_rad_s",
                unit: "rad",
                actuator: "arm",
                travel: "limits",
            },
        }
    }
}

/// The six actuators' governors and the kinematics between pose and actuators.
#[derive(Debug, Clone)]
pub struct ActuatorSpaceLimiter {
    model: PlatformModel,
    bounds: [ActuatorBounds; 6],
    actuators: [LegGovernor; 6],
    forward_kinematics: ForwardKinematics,
    dt_s: f64,
    /// Steps on which any actuator left its reference.
    governed_steps: u64,
    /// Steps on which forward kinematics failed and the last output was held.
    kinematics_failures: u64,
    /// Steps whose reference a crank rig's rods could not reach.
    unreachable_references: u64,
    /// [`Self::braking_reach`] of the governors' states after the last
    /// governed step; `None` after a step that followed the reference.
    braking_reach_before: Option<f64>,
    last_output: TaskTrajectory,
}

impl ActuatorSpaceLimiter {
    /// For `model` at steps of `dt_s`, starting at rest at neutral. A workspace
    /// the actuators cannot have (neutral within the margin of a travel end, or
    /// a speed limit beyond the actuators') is an error naming the key.
    pub fn new(
        model: &PlatformModel,
        config: &WorkspaceConfig,
        dt_s: f64,
    ) -> Result<Self, ConfigError> {
        let kind = model.actuator_kind();
        let limits = KindLimits::of(kind, config);
        let unit = limits.unit;
        let margin = limits.margin;
        let neutral = model
            .actuator_kinematics(&Pose::zeros())
            .map_err(|error| ConfigError::Inconsistent {
                key: "geometry".into(),
                reason: format!("at the neutral pose, {error}"),
            })?
            .positions;
        let travel = model.actuator_limits();
        for (index, (position, [low, high])) in neutral.iter().zip(travel).enumerate() {
            if *position - low <= margin || high - *position <= margin {
                return Err(ConfigError::Inconsistent {
                    key: limits.margin_key.into(),
                    reason: format!(
                        "{} {} is {position:.4} {unit} at neutral, within the {margin} {unit} margin of its {} [{low}, {high}] {unit}: no workspace is left",
                        limits.actuator,
                        index + 1,
                        limits.travel
                    ),
                });
            }
        }
        if limits.speed > model.actuator_speed_limit() {
            return Err(ConfigError::OutOfRange {
                key: limits.speed_key.into(),
                value: limits.speed.to_string(),
                expected: format!(
                    "at most the actuators' speed limit, {} {unit}/s",
                    model.actuator_speed_limit()
                ),
            });
        }
        let mut actuators = [LegGovernor {
            state: ActuatorState::default(),
            following: true,
        }; 6];
        for (governor, position) in actuators.iter_mut().zip(neutral.iter()) {
            governor.state.position = *position;
        }
        Ok(Self {
            model: model.clone(),
            bounds: travel.map(|[low, high]| ActuatorBounds {
                position: [low + margin, high - margin],
                speed: limits.speed,
                acceleration: limits.acceleration,
                jerk: limits.jerk,
            }),
            actuators,
            forward_kinematics: ForwardKinematics::new(),
            dt_s,
            governed_steps: 0,
            kinematics_failures: 0,
            unreachable_references: 0,
            braking_reach_before: None,
            last_output: TaskTrajectory {
                pose: Pose::zeros(),
                twist: Twist::zeros(),
                twist_rate: Twist::zeros(),
            },
        })
    }

    /// Each actuator's limits, in m (legs) or rad (arms).
    pub fn bounds(&self) -> &[ActuatorBounds; 6] {
        &self.bounds
    }

    /// Steps on which an actuator was braked off its reference.
    pub fn governed_steps(&self) -> u64 {
        self.governed_steps
    }

    /// Steps on which forward kinematics failed (none expected inside the travel).
    pub fn kinematics_failures(&self) -> u64 {
        self.kinematics_failures
    }

    /// Steps whose reference pose a crank rig's rods could not reach.
    pub fn unreachable_references(&self) -> u64 {
        self.unreachable_references
    }

    /// Whether every actuator follows its reference.
    pub fn following(&self) -> bool {
        self.actuators.iter().all(|actuator| actuator.following)
    }

    /// `pose` scaled towards neutral by the largest factor (within 1e-7) at
    /// which every actuator is inside its travel less the margin and every rod
    /// within [`ROD_REACH_LIMIT`]; `pose` itself when it already is. A target to
    /// aim at: the trajectory towards it still goes through [`Self::apply`].
    pub fn reachable_pose(&self, pose: &Pose) -> Pose {
        let inside =
            |factor: f64| {
                self.model
                    .actuator_kinematics(&(pose * factor))
                    .is_ok_and(|actuators| {
                        actuators.reach_used <= ROD_REACH_LIMIT
                            && actuators.positions.iter().zip(&self.bounds).all(
                                |(position, bounds)| {
                                    (bounds.position[0]..=bounds.position[1]).contains(position)
                                },
                            )
                    })
            };
        if !pose.iter().all(|value| value.is_finite()) || inside(1.0) {
            return *pose;
        }
        pose * platform::largest_inside(0.0, 1.0, BISECTIONS, inside)
    }

    /// The reference's actuator positions, speeds and accelerations; an error
    /// when a rod cannot close or uses more than [`ROD_REACH_LIMIT`] of its reach.
    fn actuator_motion(
        &self,
        reference: &TaskTrajectory,
    ) -> Result<[ActuatorState; 6], KinematicsError> {
        self.reachable_motion(reference).map(|(motion, _)| motion)
    }

    /// [`Self::actuator_motion`], and the kinematics at the reference's pose.
    fn reachable_motion(
        &self,
        reference: &TaskTrajectory,
    ) -> Result<([ActuatorState; 6], ActuatorKinematics), KinematicsError> {
        let (motion, kinematics) = self.actuator_motion_and_kinematics(reference)?;
        if kinematics.reach_used > ROD_REACH_LIMIT {
            return Err(KinematicsError::Singular);
        }
        Ok((motion, kinematics))
    }

    /// The actuator motion of `reference` wherever its rods close, and the
    /// kinematics at its pose.
    fn actuator_motion_and_kinematics(
        &self,
        reference: &TaskTrajectory,
    ) -> Result<([ActuatorState; 6], ActuatorKinematics), KinematicsError> {
        let kinematics = self.model.actuator_kinematics(&reference.pose)?;
        let ActuatorKinematics {
            positions,
            jacobian,
            ..
        } = kinematics;
        let speeds = jacobian * reference.twist;
        let accelerations = jacobian * reference.twist_rate
            + self
                .model
                .actuator_jacobian_dot_twist(&reference.pose, &reference.twist)?;
        let motion = std::array::from_fn(|index| ActuatorState {
            position: positions[index],
            speed: speeds[index],
            acceleration: accelerations[index],
        });
        Ok((motion, kinematics))
    }

    /// `reference` scaled towards neutral (pose, twist and twist rate alike) by
    /// the largest factor whose rods stay within [`ROD_REACH_LIMIT`], and its
    /// actuator motion; neutral at rest if even that fails.
    fn drawn_back(&self, reference: &TaskTrajectory) -> [ActuatorState; 6] {
        let scaled = |factor: f64| TaskTrajectory {
            pose: reference.pose * factor,
            twist: reference.twist * factor,
            twist_rate: reference.twist_rate * factor,
        };
        let factor = platform::largest_inside(0.0, 1.0, BISECTIONS, |factor| {
            self.actuator_motion(&scaled(factor)).is_ok()
        });
        self.actuator_motion(&scaled(factor))
            .or_else(|_| self.actuator_motion(&TaskTrajectory::default()))
            .unwrap_or_else(|_| {
                self.actuators.map(|actuator| ActuatorState {
                    position: actuator.state.position,
                    ..ActuatorState::default()
                })
            })
    }

    /// The limited trajectory for this step's `reference`.
    pub fn apply(&mut self, reference: &TaskTrajectory) -> TaskTrajectory {
        let motion = self.reachable_motion(reference);
        let reachable = motion.is_ok();
        let (wanted, reference_kinematics) = match motion {
            Ok((motion, kinematics)) => (motion, Some(kinematics)),
            Err(_) => {
                self.unreachable_references += 1;
                (self.drawn_back(reference), None)
            }
        };
        let before = self.actuators;
        let mut next = [ActuatorState::default(); 6];
        for (index, governor) in self.actuators.iter_mut().enumerate() {
            if !reachable {
                governor.following = false;
            }
            next[index] = governor.step(&wanted[index], &self.bounds[index], self.dt_s);
            // The stop is no reference to rejoin: the next reachable one is.
            governor.following &= reachable;
        }
        // Following, each actuator is safe on its own; the rods must also stay
        // within reach along the stop from where the reference takes them, or
        // the arms leave it here rather than find out when it is drawn back.
        // (Following implies the reference was reachable, so its kinematics are known.)
        let keep_following = match (self.following(), &reference_kinematics) {
            (true, Some(kinematics)) => self.may_keep_following(&next, &reference.pose, kinematics),
            _ => false,
        };
        if keep_following {
            self.braking_reach_before = None;
            self.forward_kinematics.warm_start(reference.pose);
            self.last_output = *reference;
            return *reference;
        }
        self.governed_steps += 1;
        // The rods may use no more of their reach, on the way to a stop, than
        // the limit or than they would have from the last step's state.
        let allowed = BRAKING_REACH_LIMIT.max(
            self.braking_reach_before
                .unwrap_or_else(|| self.braking_reach(&before.map(|governor| governor.state))),
        );
        let mut reach = self.braking_reach(&next);
        if reach > allowed {
            self.actuators = before;
            (next, reach) = self.coherent_step(&wanted, allowed);
        }
        self.braking_reach_before = Some(reach);
        let positions = LegVector::from_fn(|index, _| next[index].position);
        let speeds = LegVector::from_fn(|index, _| next[index].speed);
        let accelerations = LegVector::from_fn(|index, _| next[index].acceleration);
        self.last_output = match self.pose_of_actuators(&positions, &speeds, &accelerations) {
            Some(output) => output,
            None => {
                // Independent braking can reach lengths no nearby pose realises:
                // the output holds, and the governors go back to what it is, so
                // they brake on from there and the output never jumps to them.
                self.kinematics_failures += 1;
                self.braking_reach_before = None;
                if let Ok((held, _)) = self.actuator_motion_and_kinematics(&self.last_output) {
                    for (governor, state) in self.actuators.iter_mut().zip(held) {
                        governor.state = state;
                        governor.following = false;
                    }
                }
                self.last_output
            }
        };
        self.last_output
    }

    /// The next states when the governors' own would take a rod past
    /// [`BRAKING_REACH_LIMIT`]: every actuator's jerk the same share of the way
    /// from the one that tracks its reference to the one that stops it, the
    /// least share that keeps the rods within reach (all the way when none
    /// does). Both jerks are safe, so every share between is: the arms keep
    /// their limits, and no actuator follows its reference until it rejoins.
    fn coherent_step(
        &mut self,
        wanted: &[ActuatorState; 6],
        allowed: f64,
    ) -> ([ActuatorState; 6], f64) {
        let dt = self.dt_s;
        let tracking: [f64; 6] = std::array::from_fn(|index| {
            self.actuators[index].tracking_jerk(&wanted[index], &self.bounds[index], dt)
        });
        let stopping: [f64; 6] = std::array::from_fn(|index| {
            self.actuators[index]
                .state
                .stopping_jerk(&self.bounds[index], dt)
        });
        let states = self.actuators.map(|governor| governor.state);
        let blended = |stop_share: f64| -> [ActuatorState; 6] {
            std::array::from_fn(|index| {
                let jerk = tracking[index] + stop_share * (stopping[index] - tracking[index]);
                states[index].advanced(jerk, dt)
            })
        };
        // The largest share of tracking, 1 - stop share, that stays within reach.
        let tracking_share =
            platform::largest_inside(0.0, 1.0, STOP_BISECTIONS, |tracking_share| {
                self.braking_reach(&blended(1.0 - tracking_share)) <= allowed
            });
        let next = blended(1.0 - tracking_share);
        for (governor, state) in self.actuators.iter_mut().zip(next) {
            governor.state = state;
            governor.following = false;
        }
        (next, self.braking_reach(&next))
    }

    /// The largest share of its reach any rod uses in the poses that set the
    /// actuators at `states` and along their coherent stop from there,
    /// predicted in steps of at least [`STOP_PREDICTION_STEP_S`]; infinite
    /// where no such pose is found, 0 for linear legs.
    fn braking_reach(&self, states: &[ActuatorState; 6]) -> f64 {
        if self.model.actuator_kind() == ActuatorKind::Linear {
            return 0.0;
        }
        let mut solver = self.forward_kinematics.clone();
        let mut states = *states;
        let mut most = 0.0f64;
        for _ in 0..=STOP_PREDICTION_STEPS {
            most = most.max(self.reach_of_actuators(&mut solver, &states));
            if !most.is_finite() || at_rest(&states) {
                break;
            }
            self.advance_stop(&mut states, StopLimits::All);
        }
        most
    }

    /// Whether arms that follow their reference into `next`, at `pose` (whose
    /// kinematics are `start`), may go
    /// on following: the rods stay within [`BRAKING_REACH_LIMIT`] along their
    /// stop from there. A stop is short (its speed decays at [`STOP_RATE`]),
    /// so when the rods clear the limit by [`FOLLOWING_REACH_BAND`] where it
    /// starts and where it ends, the points between are not predicted.
    fn may_keep_following(
        &self,
        next: &[ActuatorState; 6],
        pose: &Pose,
        start: &ActuatorKinematics,
    ) -> bool {
        if self.model.actuator_kind() == ActuatorKind::Linear {
            return true;
        }
        let clear = BRAKING_REACH_LIMIT - FOLLOWING_REACH_BAND;
        if start.reach_used <= clear
            && let Some(lu) = Lu6::new(&start.jacobian)
        {
            // Where the stop ends, its jerk within the jerk limit only, and the
            // pose there to first order from here (the twist's angular part
            // taken as Euler-angle increments, as near level).
            let mut end = *next;
            for _ in 0..STOP_PREDICTION_STEPS {
                self.advance_stop(&mut end, StopLimits::JerkOnly);
            }
            let travel = LegVector::from_fn(|index, _| end[index].position - next[index].position);
            let end_pose = pose + lu.solve(&travel);
            if self
                .model
                .actuator_kinematics(&end_pose)
                .is_ok_and(|end| end.reach_used <= clear)
            {
                return true;
            }
        }
        self.braking_reach(next) <= BRAKING_REACH_LIMIT
    }

    /// One step of [`STOP_PREDICTION_STEP_S`] (or the period, if longer) of
    /// the actuators' coherent stop, within `limits`.
    fn advance_stop(&self, states: &mut [ActuatorState; 6], limits: StopLimits) {
        let step_s = self.dt_s.max(STOP_PREDICTION_STEP_S);
        for (state, bounds) in states.iter_mut().zip(&self.bounds) {
            let jerk = match limits {
                StopLimits::All => state.stopping_jerk(bounds, step_s),
                StopLimits::JerkOnly => state
                    .unchecked_stopping_jerk(step_s)
                    .clamp(-bounds.jerk, bounds.jerk),
            };
            *state = state.advanced(jerk, step_s);
        }
    }

    /// The largest share of its reach any rod uses in the pose that sets the
    /// actuators at `states`, solved from `solver`'s last pose; infinite where
    /// none is found.
    fn reach_of_actuators(
        &self,
        solver: &mut ForwardKinematics,
        states: &[ActuatorState; 6],
    ) -> f64 {
        let positions = LegVector::from_fn(|index, _| states[index].position);
        solver
            .solve_actuator_positions(&self.model, &positions)
            .ok()
            .and_then(|(pose, _)| self.model.actuator_kinematics(&pose).ok())
            .map_or(f64::INFINITY, |actuators| actuators.reach_used)
    }

    /// Pose, twist and twist rate of actuators with these positions, speeds and
    /// accelerations.
    fn pose_of_actuators(
        &mut self,
        positions: &LegVector,
        speeds: &LegVector,
        accelerations: &LegVector,
    ) -> Option<TaskTrajectory> {
        let (pose, jacobian) = self
            .forward_kinematics
            .solve_actuator_positions(&self.model, positions)
            .ok()?;
        let lu = Lu6::new(&jacobian)?;
        let twist = lu.solve(speeds);
        let jacobian_dot_twist = self.model.actuator_jacobian_dot_twist(&pose, &twist).ok()?;
        let twist_rate = lu.solve(&(accelerations - jacobian_dot_twist));
        Some(TaskTrajectory {
            pose,
            twist,
            twist_rate,
        })
    }
}
