//! Model-predictive motion cueing (after Dagdelen et al. 2009, Katliar et al.
//! 2017, Bruschetta et al. 2017), at the washout's rate with the washout's step
//! interface.
//!
//! Model (continuous time, exact block discretisation): per pose axis a triple
//! integrator `[p, v, a]` driven by jerk; the pilot's otoliths (unit static
//! gain) driven by the platform's linearised specific force beyond 1 g,
//! `[a_x + g theta, a_y - g phi, a_z] + alpha x h`, so tilt coordination comes
//! from gravity in the model; the canals driven by the Euler rates; and the
//! same organs driven by the aircraft's motion, forecast over the horizon:
//! its rates held, its specific force returning from where it is to its
//! sustained level at `specific_force_forecast_decay_per_s` (a low-pass of
//! it while it grows, following it back faster once it falls), so a swing is
//! not planned for as if it lasted.
//! The cost integrates the perceived specific-force and angular-velocity
//! errors, the angular-velocity error beyond a dead zone at the perception
//! thresholds (a slack per block end and axis, heavily weighted), the washout
//! terms `p' W_p p + v' W_v v` and the jerk. Move blocking:
//! `blocks` constant jerks per axis over `horizon_s`, lengths growing
//! geometrically. The QP (condensed, dense, fixed Hessian) has constraints at
//! every block end on the `[envelope]` pose, velocity and acceleration and on
//! leg length, speed and acceleration linearised at the current pose through
//! the Jacobian. It is solved by [`qp::DualActiveSet`] within an
//! iteration budget; on failure the platform follows the classical washout (run
//! alongside) through a third-order follower for that step, braked per axis
//! inside the pose, velocity and acceleration limits, so it never jumps. Every output then passes the
//! washout's leg-space limiter ([`ActuatorSpaceLimiter`]), which a solved step
//! never needs and a follower may.

mod config;

use nalgebra::{DMatrix, DVectorView, DVectorViewMut, SVector, Vector3};
use platform::{ConfigError, PlatformModel, Pose, Twist, euler_rate_matrix};

pub use config::{Algorithm, CueingConfig, MpcConfig, MpcGains};

use crate::config::WashoutConfig;
use crate::filters::{StateSpace, first_order_low_pass};
use crate::hold::InputHold;
use crate::leg_limits::{ActuatorBounds, ActuatorSpaceLimiter, ActuatorState, ROD_REACH_LIMIT};
use crate::perception::VestibularParams;
use crate::washout::{AircraftInput, CueInput, CueOutput, Washout, to_trajectory};
use crate::workspace::Motion1;
use qp::{Constraints, DualActiveSet};

const GRAVITY_MPS2: f64 = platform::GRAVITY_MPS2;
/// Pose axes, each a triple integrator.
const AXES: usize = 6;
/// Index of the first platform otolith state, canal state, aircraft input
/// (3 specific forces, 3 rates), aircraft otolith and aircraft canal state.
const PLATFORM_OTOLITH: usize = 18;
const PLATFORM_CANAL: usize = 24;
const AIRCRAFT_INPUT: usize = 33;
const AIRCRAFT_OTOLITH: usize = 39;
const AIRCRAFT_CANAL: usize = 45;
/// Index of the first state of the aircraft's sustained specific force, the
/// level its forecast returns to.
const AIRCRAFT_SUSTAINED: usize = 54;
/// Model states.
const STATES: usize = 57;
/// Constrained quantities per block end: pose, velocity and acceleration per
/// axis, then leg length (or arm angle), speed and acceleration per actuator,
/// then each crank rig's rod's share of its reach (0 for linear legs).
const QUANTITIES: usize = 42;
/// The first leg quantity.
const LEG: usize = 18;
/// The first rod-reach quantity.
const REACH: usize = 36;
/// Reach kept free below the leg limiter's [`ROD_REACH_LIMIT`], for the
/// linearisation's error.
const REACH_MARGIN: f64 = 0.05;
/// Pose step of the reach's central differences (m, rad).
const REACH_STEP: f64 = 1e-6;
/// Rotational axes, each with a canal and a dead-zone slack per block end.
const ROTATIONS: usize = 3;

/// Pose, velocity and acceleration limits per axis (the `[envelope]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    pub pose: [f64; 6],
    pub velocity: [f64; 6],
    pub acceleration: [f64; 6],
}

/// The predicted platform over the horizon and the constraints on it.
#[derive(Debug, Clone)]
struct Horizon {
    blocks: usize,
    /// `S[k][j]`: effect of block `j`'s jerk on `[p, v, a]` at the end of block `k`.
    forced: Vec<[f64; 3]>,
    /// `T[k]`: the free response of `[p, v, a]` at the end of block `k`.
    free_map: Vec<[[f64; 3]; 3]>,
    /// Free response per block end and axis, for this step.
    free: Vec<[[f64; 3]; AXES]>,
    /// Trajectory for the candidate moves, per block end and axis.
    trajectory: Vec<[[f64; 3]; AXES]>,
    /// `dL / d pose` at the current pose: `J diag(I, E)`.
    leg_map: [[f64; AXES]; 6],
    /// Leg length at the current pose less `leg_map` times the pose.
    length_offset: [f64; 6],
    /// `Jdot twist` at the current state.
    acceleration_offset: [f64; 6],
    /// `d reach / d pose` of each rod at the current pose, and the reach there
    /// less that times the pose (zeros for linear legs).
    reach_map: [[f64; AXES]; 6],
    reach_offset: [f64; 6],
    lower: [f64; QUANTITIES],
    upper: [f64; QUANTITIES],
    tolerance: [f64; QUANTITIES],
    /// Perceived angular-velocity error left free, per rotational axis.
    dead_zone: [f64; ROTATIONS],
    /// The running plan's canal rows.
    canal: CanalRows,
    /// The error's free response per block end and axis, for this step.
    canal_free: Vec<f64>,
}

/// The perceived angular-velocity error's rows over the horizon:
/// `e_k = C_w Phi_k x_0 + C_w Gamma_k U` at each block end `k`.
#[derive(Debug, Clone, Default)]
struct CanalRows {
    /// `C_w Phi_k`, one row per block end and axis: the perceived
    /// angular-velocity error's free response, from the whole model state.
    free_map: DMatrix<f64>,
    /// `C_w Gamma_k` per block end `k` and block `j`: the effect of block
    /// `j`'s jerk on rotational axis `i` on that axis's error at `k`.
    forced: Vec<[f64; ROTATIONS]>,
}

impl Horizon {
    /// For blocks of `lengths_s`, each actuator within `actuators` (position,
    /// speed and acceleration) and each pose axis within `limits`.
    fn new(
        lengths_s: &[f64],
        actuators: &[ActuatorBounds; 6],
        limits: &MotionLimits,
        dead_zone: [f64; ROTATIONS],
        canal: CanalRows,
    ) -> Self {
        let blocks = lengths_s.len();
        let transition = |t: f64| [[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]];
        let mut ends = vec![0.0; blocks + 1];
        for k in 0..blocks {
            ends[k + 1] = ends[k] + lengths_s[k];
        }
        let mut forced = vec![[0.0; 3]; blocks * blocks];
        for k in 0..blocks {
            for j in 0..=k {
                let d = lengths_s[j];
                let input = [d * d * d / 6.0, 0.5 * d * d, d];
                let t = transition(ends[k + 1] - ends[j + 1]);
                forced[k * blocks + j] =
                    std::array::from_fn(|r| (0..3).map(|c| t[r][c] * input[c]).sum());
            }
        }
        let free_map = (0..blocks).map(|k| transition(ends[k + 1])).collect();
        let mut lower = [0.0; QUANTITIES];
        let mut upper = [0.0; QUANTITIES];
        for axis in 0..AXES {
            for (kind, limit) in [limits.pose, limits.velocity, limits.acceleration]
                .iter()
                .enumerate()
            {
                upper[kind * AXES + axis] = limit[axis];
                lower[kind * AXES + axis] = -limit[axis];
            }
        }
        for (leg, bounds) in actuators.iter().enumerate() {
            [lower[LEG + leg], upper[LEG + leg]] = bounds.position;
            upper[LEG + 6 + leg] = bounds.speed;
            lower[LEG + 6 + leg] = -bounds.speed;
            upper[LEG + 12 + leg] = bounds.acceleration;
            lower[LEG + 12 + leg] = -bounds.acceleration;
        }
        for rod in 0..6 {
            lower[REACH + rod] = -1.0;
            upper[REACH + rod] = ROD_REACH_LIMIT - REACH_MARGIN;
        }
        let tolerance = std::array::from_fn(|q| 1e-9 * (upper[q] - lower[q]));
        Self {
            blocks,
            forced,
            free_map,
            free: vec![[[0.0; 3]; AXES]; blocks],
            trajectory: vec![[[0.0; 3]; AXES]; blocks],
            leg_map: [[0.0; AXES]; 6],
            length_offset: [0.0; 6],
            acceleration_offset: [0.0; 6],
            reach_map: [[0.0; AXES]; 6],
            reach_offset: [0.0; 6],
            lower,
            upper,
            tolerance,
            dead_zone,
            canal,
            canal_free: vec![0.0; blocks * ROTATIONS],
        }
    }

    /// The perceived angular-velocity error's free response from the model
    /// `state`.
    fn update_perception(&mut self, state: &[f64]) {
        let state = DVectorView::from_slice(state, STATES);
        let mut free =
            DVectorViewMut::from_slice(&mut self.canal_free, self.canal.free_map.nrows());
        self.canal.free_map.mul_to(&state, &mut free);
    }

    /// Constraint rows: the motion rows, then two dead-zone rows per block
    /// end and rotational axis.
    fn rows(&self) -> usize {
        self.blocks * (QUANTITIES + ROTATIONS) * 2
    }

    /// The first dead-zone row's id.
    fn dead_zone_rows(&self) -> usize {
        self.blocks * QUANTITIES * 2
    }

    /// Rotational axis `axis`'s perceived angular-velocity error at block end
    /// `k` for moves `u`.
    fn canal_error(&self, k: usize, axis: usize, u: &[f64]) -> f64 {
        let forced: f64 = (0..=k)
            .map(|j| self.canal.forced[k * self.blocks + j][axis] * u[j * AXES + 3 + axis])
            .sum();
        self.canal_free[k * ROTATIONS + axis] + forced
    }

    /// Splits a dead-zone row (`offset` from the first) into block end,
    /// rotational axis and side (0: the lower bound).
    fn split_dead_zone(offset: usize) -> (usize, usize, usize) {
        (
            offset / (2 * ROTATIONS),
            (offset / 2) % ROTATIONS,
            offset % 2,
        )
    }

    /// Where in `u` the dead-zone slack of block end `k` and `axis` is, of
    /// `blocks`: after the jerk moves.
    fn dead_zone_variable(blocks: usize, k: usize, axis: usize) -> usize {
        blocks * AXES + k * ROTATIONS + axis
    }

    /// `+-e + s + dead zone` of a dead-zone row with error `error`: negative
    /// when the error is beyond the dead zone by more than its slack.
    fn dead_zone_slack_at(
        &self,
        (k, axis, side): (usize, usize, usize),
        error: f64,
        u: &[f64],
    ) -> f64 {
        let sign = if side == 0 { 1.0 } else { -1.0 };
        sign * error + u[Self::dead_zone_variable(self.blocks, k, axis)] + self.dead_zone[axis]
    }

    fn dead_zone_slack(&self, offset: usize, u: &[f64]) -> f64 {
        let row = Self::split_dead_zone(offset);
        self.dead_zone_slack_at(row, self.canal_error(row.0, row.1, u), u)
    }

    /// A dead-zone row counts as violated beyond this (its scale, the dead
    /// zone's width, times 1e-9, as the hard rows').
    fn dead_zone_tolerance(&self, axis: usize) -> f64 {
        2e-9 * self.dead_zone[axis]
    }

    /// Linearises at the platform state `axes` (`[p, v, a]` per pose axis);
    /// `false` when the actuators' kinematics fail there (a crank rig's rod
    /// that cannot close).
    fn update(&mut self, axes: &[[f64; 3]; AXES], model: &PlatformModel) -> bool {
        for (free, t) in self.free.iter_mut().zip(&self.free_map) {
            for (free, state) in free.iter_mut().zip(axes) {
                *free = std::array::from_fn(|r| (0..3).map(|c| t[r][c] * state[c]).sum());
            }
        }
        let pose = Pose::from_fn(|axis, _| axes[axis][0]);
        let Ok(actuators) = model.actuator_kinematics(&pose) else {
            return false;
        };
        let e = euler_rate_matrix(pose[4], pose[5]);
        let euler_rates = Vector3::new(axes[3][1], axes[4][1], axes[5][1]);
        let omega = e * euler_rates;
        let twist = Twist::new(
            axes[0][1], axes[1][1], axes[2][1], omega.x, omega.y, omega.z,
        );
        let Ok(jdot_twist) = model.actuator_jacobian_dot_twist(&pose, &twist) else {
            return false;
        };
        let jacobian = &actuators.jacobian;
        for leg in 0..6 {
            for axis in 0..3 {
                self.leg_map[leg][axis] = jacobian[(leg, axis)];
                self.leg_map[leg][3 + axis] =
                    (0..3).map(|b| jacobian[(leg, 3 + b)] * e[(b, axis)]).sum();
            }
            let linear: f64 = (0..AXES).map(|a| self.leg_map[leg][a] * axes[a][0]).sum();
            self.length_offset[leg] = actuators.positions[leg] - linear;
            self.acceleration_offset[leg] = jdot_twist[leg];
        }
        model.crank_arms().is_none() || self.linearise_reach(model, &pose)
    }

    /// The rods' reach linearised at `pose` by central differences; `false`
    /// when a rod cannot close within a step of it.
    fn linearise_reach(&mut self, model: &PlatformModel, pose: &Pose) -> bool {
        let reach = |pose: &Pose| model.arm_angles(pose).map(|arms| arms.reach_used);
        let Ok(here) = reach(pose) else {
            return false;
        };
        for axis in 0..AXES {
            let mut ahead = *pose;
            ahead[axis] += REACH_STEP;
            let mut behind = *pose;
            behind[axis] -= REACH_STEP;
            let (Ok(ahead), Ok(behind)) = (reach(&ahead), reach(&behind)) else {
                return false;
            };
            for rod in 0..6 {
                self.reach_map[rod][axis] = (ahead[rod] - behind[rod]) / (2.0 * REACH_STEP);
            }
        }
        for rod in 0..6 {
            let linear: f64 = (0..AXES).map(|a| self.reach_map[rod][a] * pose[a]).sum();
            self.reach_offset[rod] = here[rod] - linear;
        }
        true
    }

    /// `[p, v, a]` per axis at the end of block `k` for moves `u`.
    fn predict(&self, k: usize, u: &[f64]) -> [[f64; 3]; AXES] {
        let mut state = self.free[k];
        for j in 0..=k {
            let s = &self.forced[k * self.blocks + j];
            for (axis, state) in state.iter_mut().enumerate() {
                let jerk = u[j * AXES + axis];
                for c in 0..3 {
                    state[c] += s[c] * jerk;
                }
            }
        }
        state
    }

    /// Quantity `q` (see [`QUANTITIES`]) of the state `state`.
    fn quantity(&self, q: usize, state: &[[f64; 3]; AXES]) -> f64 {
        if q < LEG {
            return state[q % AXES][q / AXES];
        }
        if q >= REACH {
            let rod = q - REACH;
            let map = &self.reach_map[rod];
            return self.reach_offset[rod] + (0..AXES).map(|a| map[a] * state[a][0]).sum::<f64>();
        }
        let (kind, leg) = ((q - LEG) / 6, (q - LEG) % 6);
        let map = &self.leg_map[leg];
        let sum: f64 = (0..AXES).map(|a| map[a] * state[a][kind]).sum();
        match kind {
            0 => sum + self.length_offset[leg],
            1 => sum,
            _ => sum + self.acceleration_offset[leg],
        }
    }

    /// Splits a constraint id into block end, quantity and side (0: lower bound).
    fn split(id: usize) -> (usize, usize, usize) {
        (id / (2 * QUANTITIES), (id / 2) % QUANTITIES, id % 2)
    }
}

impl Constraints for Horizon {
    fn most_violated(&mut self, u: &[f64]) -> Option<usize> {
        let mut worst = None;
        let mut largest = 0.0;
        for k in 0..self.blocks {
            self.trajectory[k] = self.predict(k, u);
        }
        for k in 0..self.blocks {
            let state = self.trajectory[k];
            for q in 0..QUANTITIES {
                let value = self.quantity(q, &state);
                let scale = self.upper[q] - self.lower[q];
                for (side, excess) in [(0, self.lower[q] - value), (1, value - self.upper[q])] {
                    if excess > self.tolerance[q] && excess / scale > largest {
                        largest = excess / scale;
                        worst = Some((k * QUANTITIES + q) * 2 + side);
                    }
                }
            }
        }
        let first = self.dead_zone_rows();
        for k in 0..self.blocks {
            for axis in 0..ROTATIONS {
                let error = self.canal_error(k, axis, u);
                let scale = 2.0 * self.dead_zone[axis];
                for side in 0..2 {
                    let excess = -self.dead_zone_slack_at((k, axis, side), error, u);
                    if excess > self.dead_zone_tolerance(axis) && excess / scale > largest {
                        largest = excess / scale;
                        worst = Some(first + (k * ROTATIONS + axis) * 2 + side);
                    }
                }
            }
        }
        worst
    }

    fn normal(&self, id: usize, normal: &mut [f64], support: &mut [usize]) -> usize {
        if let Some(offset) = id.checked_sub(self.dead_zone_rows()) {
            let (k, axis, side) = Self::split_dead_zone(offset);
            let sign = if side == 0 { 1.0 } else { -1.0 };
            for (j, entry) in support[..=k].iter_mut().enumerate() {
                let column = j * AXES + 3 + axis;
                normal[column] = sign * self.canal.forced[k * self.blocks + j][axis];
                *entry = column;
            }
            let slack = Self::dead_zone_variable(self.blocks, k, axis);
            normal[slack] = 1.0;
            support[k + 1] = slack;
            return k + 2;
        }
        let (k, q, side) = Self::split(id);
        let sign = if side == 0 { 1.0 } else { -1.0 };
        let mut nonzeros = 0;
        let kind = match q {
            0..LEG => q / AXES,
            REACH.. => 0,
            _ => (q - LEG) / 6,
        };
        for axis in 0..AXES {
            let coefficient = match q {
                0..LEG => f64::from(u8::from(q % AXES == axis)),
                REACH.. => self.reach_map[q - REACH][axis],
                _ => self.leg_map[(q - LEG) % 6][axis],
            };
            if coefficient == 0.0 {
                continue;
            }
            for j in 0..=k {
                normal[j * AXES + axis] =
                    sign * coefficient * self.forced[k * self.blocks + j][kind];
                support[nonzeros] = j * AXES + axis;
                nonzeros += 1;
            }
        }
        nonzeros
    }

    fn violated(&self, id: usize, u: &[f64]) -> bool {
        if let Some(offset) = id.checked_sub(self.dead_zone_rows()) {
            let axis = Self::split_dead_zone(offset).1;
            return self.dead_zone_slack(offset, u) < -self.dead_zone_tolerance(axis);
        }
        let q = Self::split(id).1;
        self.slack(id, u) < -self.tolerance[q]
    }

    /// The pose, velocity, acceleration and dead-zone rows' normals come from
    /// the fixed block responses; the legs' and rods' from this step's pose.
    fn normal_unchanged(&self, id: usize) -> bool {
        id >= self.dead_zone_rows() || Self::split(id).1 < LEG
    }

    fn slack(&self, id: usize, u: &[f64]) -> f64 {
        if let Some(offset) = id.checked_sub(self.dead_zone_rows()) {
            return self.dead_zone_slack(offset, u);
        }
        let (k, q, side) = Self::split(id);
        let value = self.quantity(q, &self.predict(k, u));
        if side == 0 {
            value - self.lower[q]
        } else {
            self.upper[q] - value
        }
    }
}

/// One step's QP written out densely, `min 1/2 u' H u + q' u` subject to
/// `A u >= b`, with the solution this stage found: to check the solver against
/// another and to benchmark one ([`MpcCueing::record_qps`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DenseQp {
    /// Number of moves (variables).
    pub variables: usize,
    /// `H`, row-major, `variables` x `variables`.
    pub hessian: Vec<f64>,
    /// `q`.
    pub linear: Vec<f64>,
    /// `A`, row-major, one row per constraint.
    pub rows: Vec<f64>,
    /// `b`.
    pub lower_bounds: Vec<f64>,
    /// The moves this stage's solver found, when it found them (else `None`:
    /// the step fell back).
    pub solution: Option<Vec<f64>>,
}

impl DenseQp {
    /// `1/2 u' H u + q' u`.
    pub fn objective(&self, u: &[f64]) -> f64 {
        let n = self.variables;
        (0..n)
            .map(|i| {
                let row = &self.hessian[i * n..(i + 1) * n];
                u[i] * (0.5 * row.iter().zip(u).map(|(h, x)| h * x).sum::<f64>() + self.linear[i])
            })
            .sum()
    }

    /// The largest `b_i - a_i' u` (positive: violated).
    pub fn largest_violation(&self, u: &[f64]) -> f64 {
        let n = self.variables;
        self.lower_bounds
            .iter()
            .enumerate()
            .map(|(i, b)| {
                b - self.rows[i * n..(i + 1) * n]
                    .iter()
                    .zip(u)
                    .map(|(a, x)| a * x)
                    .sum::<f64>()
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The model-predictive cueing stage.
#[derive(Debug, Clone)]
pub struct MpcCueing {
    model: PlatformModel,
    classical: Washout,
    hold: InputHold,
    /// Per pose axis, the limits a fallback step's follower keeps (the QP's).
    fallback_bounds: [ActuatorBounds; AXES],
    /// The washout's actuator-space limits on every output: the QP keeps the
    /// legs inside them, a fallback step's follower may not.
    leg_guard: ActuatorSpaceLimiter,
    horizon: Horizon,
    /// The cost, dynamics and solver the gains in force make.
    plan: Plan,
    /// The last step's QP, when recording ([`Self::record_qps`]).
    recorded: Option<Box<DenseQp>>,
    state: Vec<f64>,
    scratch: Vec<f64>,
    moves: Vec<f64>,
    steps: u64,
    fallbacks: u64,
    iterations: u64,
    largest_iterations: usize,
    /// Constraints dropped by the solvers of plans retuned away.
    retired_drops: u64,
}

/// What the MPC's gains ([`MpcGains`]) shape, but for the dead zone's canal
/// rows (the horizon's, [`NewPlan`]): its model's step, the condensed QP's
/// cost and the solver factored for it, and the sustained-force filters.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    config: MpcConfig,
    dt_s: f64,
    solver: DualActiveSet,
    /// `-K = -H^-1 F`: the unconstrained moves are `-K x`.
    unconstrained_gain: DMatrix<f64>,
    /// `H`, row-major, kept for [`DenseQp`] only.
    hessian: Vec<f64>,
    /// One step's transition and its jerk input matrix.
    step_state: DMatrix<f64>,
    step_input: DMatrix<f64>,
    /// Per axis, the sustained level the aircraft's specific force is
    /// forecast to return to.
    sustained_force: [SustainedForce; 3],
}

/// The level an axis's specific force is forecast to return to: a low-pass
/// of the force while the force grows beyond it, and a faster one that
/// follows the force back once it has fallen below the level or changed
/// sign. A force that has fallen back is then not forecast to return to
/// where it was, and a tilt held for it is taken out as the force goes.
#[derive(Debug, Clone)]
struct SustainedForce {
    rising: StateSpace<1>,
    falling: StateSpace<1>,
}

impl SustainedForce {
    fn new(rise_s: f64, fall_s: f64, dt_s: f64) -> Self {
        Self {
            rising: first_order_low_pass(rise_s, dt_s),
            falling: first_order_low_pass(fall_s, dt_s),
        }
    }

    fn level(&self) -> f64 {
        self.rising.state()[0]
    }

    fn set_level(&mut self, level: f64) {
        self.rising.set_state(SVector::from([level]));
    }

    /// Advances one step with the aircraft's `force` held; returns the level.
    fn step(&mut self, force: f64) -> f64 {
        let level = self.level();
        if force.abs() < level.abs() || force * level < 0.0 {
            self.falling.set_state(SVector::from([level]));
            self.falling.step(force);
            self.set_level(self.falling.state()[0]);
        } else {
            self.rising.step(force);
        }
        self.level()
    }
}

/// A plan and its canal rows, built off the loop: at start and for a
/// [`crate::Retune`].
#[derive(Debug, Clone)]
pub(crate) struct NewPlan {
    pub(crate) plan: Plan,
    canal: CanalRows,
}

impl NewPlan {
    /// The plan for `config`, at the rate and head position of `washout`.
    pub(crate) fn new(washout: &WashoutConfig, config: &MpcConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        washout.validate()?;
        let dt = 1.0 / washout.rate_hz;
        let lengths = config.block_lengths_s();
        let (a, b, q, canal_error) = continuous_model(config, &washout.head_position_m);
        let blocks = lengths.len();
        let moves = blocks * AXES;
        // The decision variables: the jerk moves, then one dead-zone slack
        // per block end and rotational axis.
        let variables = moves + blocks * ROTATIONS;
        let mut transition = DMatrix::<f64>::identity(STATES, STATES);
        let mut forced = DMatrix::<f64>::zeros(STATES, moves);
        let mut hessian = DMatrix::<f64>::zeros(variables, variables);
        let mut linear = DMatrix::<f64>::zeros(variables, STATES);
        let mut canal = CanalRows {
            free_map: DMatrix::zeros(blocks * ROTATIONS, STATES),
            forced: vec![[0.0; ROTATIONS]; blocks * blocks],
        };
        for (k, &length) in lengths.iter().enumerate() {
            let (ad, bd) = discretise(&a, &b, length);
            transition = &ad * transition;
            forced = &ad * forced;
            let mut block = forced.view_mut((0, k * AXES), (STATES, AXES));
            block += &bd;
            let weighted = (&q * &forced) * length;
            let mut jerks = hessian.view_mut((0, 0), (moves, moves));
            jerks += forced.transpose() * &weighted;
            let mut jerk_rows = linear.view_mut((0, 0), (moves, STATES));
            jerk_rows += weighted.transpose() * &transition;
            for axis in 0..AXES {
                hessian[(k * AXES + axis, k * AXES + axis)] += length * config.jerk_weight[axis];
            }
            for axis in 0..ROTATIONS {
                let slack = Horizon::dead_zone_variable(blocks, k, axis);
                hessian[(slack, slack)] = length * config.angular_velocity_excess_weight[axis];
            }
            let error_forced = &canal_error * &forced;
            canal
                .free_map
                .rows_mut(k * ROTATIONS, ROTATIONS)
                .copy_from(&(&canal_error * &transition));
            for axis in 0..ROTATIONS {
                // Each canal is driven by its own axis's Euler rate only.
                for j in 0..=k {
                    canal.forced[k * blocks + j][axis] = error_forced[(axis, j * AXES + 3 + axis)];
                }
            }
        }
        let hessian = (&hessian + hessian.transpose()) * 0.5;
        let inconsistent = |reason: &str| ConfigError::Inconsistent {
            key: "cueing.mpc".into(),
            reason: reason.into(),
        };
        let solver = DualActiveSet::new(&hessian)
            .ok_or_else(|| inconsistent("the QP's Hessian is not positive definite"))?;
        let hessian_row_major = row_major(&hessian);
        let gain = hessian
            .cholesky()
            .ok_or_else(|| inconsistent("the QP's Hessian is not positive definite"))?
            .solve(&linear);
        let (step_state, step_input) = discretise(&a, &b, dt);
        let plan = Plan {
            config: *config,
            dt_s: dt,
            solver,
            unconstrained_gain: -gain,
            hessian: hessian_row_major,
            step_state,
            step_input,
            sustained_force: std::array::from_fn(|axis| {
                SustainedForce::new(
                    config.specific_force_sustained_time_constant_s[axis],
                    config.specific_force_sustained_release_s[axis],
                    dt,
                )
            }),
        };
        Ok(Self { plan, canal })
    }
}

impl Plan {
    pub(crate) fn config(&self) -> &MpcConfig {
        &self.config
    }
}

/// The modal residues `r_i` of `numerator(s) / prod_i (s + p_i)`.
fn residues<const N: usize>(poles: [f64; N], numerator: impl Fn(f64) -> f64) -> [f64; N] {
    std::array::from_fn(|i| {
        let s = -poles[i];
        let denominator: f64 = (0..N).filter(|&j| j != i).map(|j| s + poles[j]).product();
        numerator(s) / denominator
    })
}

/// The continuous-time model `x' = A x + B jerk`, its cost weight
/// `Q = C' W C` (see the module docs) and `C_w`, the rows of `C` that give the
/// perceived angular-velocity error.
fn continuous_model(
    config: &MpcConfig,
    head_m: &[f64; 3],
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let params = VestibularParams::default();
    let mut a = DMatrix::<f64>::zeros(STATES, STATES);
    let mut b = DMatrix::<f64>::zeros(STATES, AXES);
    for axis in 0..AXES {
        a[(axis * 3, axis * 3 + 1)] = 1.0;
        a[(axis * 3 + 1, axis * 3 + 2)] = 1.0;
        b[(axis * 3 + 2, axis)] = 1.0;
    }
    // Platform specific force beyond 1 g, linearised: translation, gravity
    // through the tilt, and alpha x h (alpha: the Euler accelerations).
    let accel = |axis: usize| axis * 3 + 2;
    let [hx, hy, hz] = *head_m;
    let specific_force: [Vec<(usize, f64)>; 3] = [
        vec![
            (accel(0), 1.0),
            (4 * 3, GRAVITY_MPS2),
            (accel(4), hz),
            (accel(5), -hy),
        ],
        vec![
            (accel(1), 1.0),
            (3 * 3, -GRAVITY_MPS2),
            (accel(5), hx),
            (accel(3), -hz),
        ],
        vec![(accel(2), 1.0), (accel(3), hy), (accel(4), -hx)],
    ];
    let mut outputs = DMatrix::<f64>::zeros(6 + 12, STATES);
    let mut weights = vec![0.0; 6 + 12];
    for axis in 0..3 {
        let o = &params.otolith[axis];
        let otolith_poles = [1.0 / o.tau_l_s, 1.0 / o.tau_s_s];
        let scale = 1.0 / (o.tau_l_s * o.tau_s_s);
        let otolith = residues(otolith_poles, |s| scale * (o.tau_a_s * s + 1.0));
        let c = &params.canal[axis];
        let canal_poles = [1.0 / c.tau_l_s, 1.0 / c.tau_s_s, 1.0 / c.tau_a_s];
        let canal = residues(canal_poles, |s| s * s / c.tau_s_s);
        for m in 0..2 {
            let (platform, aircraft) = (
                PLATFORM_OTOLITH + axis * 2 + m,
                AIRCRAFT_OTOLITH + axis * 2 + m,
            );
            a[(platform, platform)] = -otolith_poles[m];
            a[(aircraft, aircraft)] = -otolith_poles[m];
            for &(from, gain) in &specific_force[axis] {
                a[(platform, from)] += gain;
            }
            a[(aircraft, AIRCRAFT_INPUT + axis)] = 1.0;
            outputs[(axis, platform)] = otolith[m];
            outputs[(axis, aircraft)] = -otolith[m];
        }
        for m in 0..3 {
            let (platform, aircraft) =
                (PLATFORM_CANAL + axis * 3 + m, AIRCRAFT_CANAL + axis * 3 + m);
            a[(platform, platform)] = -canal_poles[m];
            a[(aircraft, aircraft)] = -canal_poles[m];
            a[(platform, (3 + axis) * 3 + 1)] = 1.0;
            a[(aircraft, AIRCRAFT_INPUT + 3 + axis)] = 1.0;
            outputs[(3 + axis, platform)] = canal[m];
            outputs[(3 + axis, aircraft)] = -canal[m];
        }
        weights[axis] = config.specific_force_weight[axis];
        weights[3 + axis] = config.angular_velocity_weight[axis];
    }
    // The aircraft's forecast: its specific force returns to its sustained
    // level, f' = -lambda (f - f_sustained), f_sustained' = 0.
    for (axis, &decay) in config
        .specific_force_forecast_decay_per_s
        .iter()
        .enumerate()
    {
        a[(AIRCRAFT_INPUT + axis, AIRCRAFT_INPUT + axis)] = -decay;
        a[(AIRCRAFT_INPUT + axis, AIRCRAFT_SUSTAINED + axis)] = decay;
    }
    for axis in 0..AXES {
        outputs[(6 + axis, axis * 3)] = 1.0;
        outputs[(12 + axis, axis * 3 + 1)] = 1.0;
        weights[6 + axis] = config.position_weight[axis];
        weights[12 + axis] = config.velocity_weight[axis];
    }
    let weighted = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(weights)) * &outputs;
    let q = outputs.transpose() * weighted;
    let canal_error = outputs.rows(3, ROTATIONS).into_owned();
    (a, b, q, canal_error)
}

/// What the QP holds each actuator to: the leg limiter's bounds, so that a
/// solved step never needs the limiter, with its travel less
/// `linearisation_margin_m` more, for the error of the linearisation (as
/// arm-tip travel, `/` the shortest arm, on crank arms), and on linear legs
/// the acceleration also within `leg_acceleration_limit_mps2`.
fn actuator_bounds(
    model: &PlatformModel,
    config: &MpcConfig,
    guard: &[ActuatorBounds; 6],
) -> [ActuatorBounds; 6] {
    let (margin, acceleration) = match model.crank_arms() {
        None => (
            config.linearisation_margin_m,
            config.leg_acceleration_limit_mps2,
        ),
        Some(arms) => {
            let shortest_arm_m = arms
                .arms()
                .iter()
                .map(|arm| arm.arm_length_m())
                .fold(f64::INFINITY, f64::min);
            (
                config.linearisation_margin_m / shortest_arm_m,
                f64::INFINITY,
            )
        }
    };
    guard.map(|bounds| ActuatorBounds {
        position: [bounds.position[0] + margin, bounds.position[1] - margin],
        acceleration: bounds.acceleration.min(acceleration),
        ..bounds
    })
}

/// Multiplies `states` by `to / from`, unless `from` is 0.
fn rescale(states: &mut [f64], from: f64, to: f64) {
    if from != 0.0 {
        let ratio = to / from;
        states.iter_mut().for_each(|x| *x *= ratio);
    }
}

/// `(A_d, B_d)` for a jerk held over `dt_s`: the exponential of `[[A, B], [0, 0]] dt`.
fn discretise(a: &DMatrix<f64>, b: &DMatrix<f64>, dt_s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut augmented = DMatrix::<f64>::zeros(n + m, n + m);
    augmented.view_mut((0, 0), (n, n)).copy_from(&(a * dt_s));
    augmented.view_mut((0, n), (n, m)).copy_from(&(b * dt_s));
    let exponential = augmented.exp();
    (
        exponential.view((0, 0), (n, n)).into_owned(),
        exponential.view((0, n), (n, m)).into_owned(),
    )
}

fn row_major(matrix: &DMatrix<f64>) -> Vec<f64> {
    matrix.transpose().as_slice().to_vec()
}

impl MpcCueing {
    /// An MPC stage for `model`, starting at neutral with the aircraft at rest.
    /// The classical washout it falls back on is built from `washout`, whose
    /// rate, hold, head position and stroke margin it shares.
    pub fn new(
        washout: &WashoutConfig,
        config: &MpcConfig,
        model: &PlatformModel,
        limits: &MotionLimits,
    ) -> Result<Self, ConfigError> {
        let classical = Washout::new(washout, model)?;
        let NewPlan { plan, canal } = NewPlan::new(washout, config)?;
        let dt = plan.dt_s;
        let leg_guard = ActuatorSpaceLimiter::new(model, &washout.workspace, dt)?;
        let horizon = Horizon::new(
            &config.block_lengths_s(),
            &actuator_bounds(model, config, leg_guard.bounds()),
            limits,
            config.angular_velocity_dead_zone_rad_s,
            canal,
        );
        let w = config.fallback_frequency_rad_s;
        let fallback_bounds = std::array::from_fn(|axis| ActuatorBounds {
            position: [-limits.pose[axis], limits.pose[axis]],
            speed: limits.velocity[axis],
            acceleration: limits.acceleration[axis],
            // The full acceleration built up or released in one time constant.
            jerk: w * limits.acceleration[axis],
        });
        let variables = plan.unconstrained_gain.nrows();
        Ok(Self {
            model: model.clone(),
            hold: InputHold::new(&washout.hold, dt),
            fallback_bounds,
            leg_guard,
            classical,
            horizon,
            plan,
            recorded: None,
            state: vec![0.0; STATES],
            scratch: vec![0.0; STATES],
            moves: vec![0.0; variables],
            steps: 0,
            fallbacks: 0,
            iterations: 0,
            largest_iterations: 0,
            retired_drops: 0,
        })
    }

    /// The step length (s).
    pub fn dt_s(&self) -> f64 {
        self.plan.dt_s
    }

    /// Inputs rejected as non-finite so far.
    pub fn rejected_inputs(&self) -> u64 {
        self.classical.rejected_inputs()
    }

    /// Steps whose QP failed or ran out of iterations, so the platform
    /// followed the classical washout.
    pub fn fallback_steps(&self) -> u64 {
        self.fallbacks
    }

    /// Steps on which the leg guard braked a leg off the MPC's output (a
    /// fallback step's follower, or the linearisation's error).
    pub fn leg_limited_steps(&self) -> u64 {
        self.leg_guard.governed_steps()
    }

    /// Steps whose output the leg guard found out of a crank rig's reach.
    pub fn unreachable_references(&self) -> u64 {
        self.leg_guard.unreachable_references()
    }

    /// Constraints dropped from the QP's active set over all solves.
    pub fn solver_drops(&self) -> u64 {
        self.retired_drops + self.plan.solver.drops()
    }

    /// Active-set changes over all solves, and the most in one solve.
    pub fn solver_iterations(&self) -> (u64, usize) {
        (self.iterations, self.largest_iterations)
    }

    /// The classical washout's config it was built with (the fallback's).
    pub fn washout_config(&self) -> &WashoutConfig {
        self.classical.config()
    }

    /// The config in force: as built, with the gains of the last retune.
    pub fn config(&self) -> &MpcConfig {
        &self.plan.config
    }

    /// The gains in force.
    pub fn gains(&self) -> MpcGains {
        MpcGains::of(&self.plan.config)
    }

    /// Plans with `retune`'s gains from the next step on. The platform's
    /// state carries on and only its jerk changes, so pose, velocity and
    /// acceleration stay continuous and the QP's constraints hold as before.
    /// The aircraft's perception states are rescaled by the new scales over
    /// the old (where the old is not 0), as if the new ones had always been
    /// in force. Allocates nothing: the old plan is left in `retune`, to be
    /// freed with it. A change not made for this MPC's config (another
    /// algorithm's, or other settings than the gains) is ignored and `false`
    /// returned.
    pub fn retune(&mut self, retune: &mut crate::Retune) -> bool {
        let crate::gains::Change::Mpc(change) = &mut retune.change else {
            return false;
        };
        let plan = &mut change.plan;
        if plan.dt_s != self.plan.dt_s
            || MpcGains::of(&plan.config).applied_to(&self.plan.config) != plan.config
        {
            return false;
        }
        let (old, new) = (self.plan.config, plan.config);
        for axis in 0..3 {
            let (from, to) = (
                old.specific_force_scale[axis],
                new.specific_force_scale[axis],
            );
            let otolith = AIRCRAFT_OTOLITH + axis * 2;
            rescale(&mut self.state[otolith..otolith + 2], from, to);
            let sustained = AIRCRAFT_SUSTAINED + axis;
            rescale(&mut self.state[sustained..=sustained], from, to);
            plan.sustained_force[axis].set_level(self.state[sustained]);
            let (from, to) = (
                old.angular_velocity_scale[axis],
                new.angular_velocity_scale[axis],
            );
            let canal = AIRCRAFT_CANAL + axis * 3;
            rescale(&mut self.state[canal..canal + 3], from, to);
        }
        self.retired_drops += self.plan.solver.drops();
        std::mem::swap(&mut self.plan, &mut change.plan);
        std::mem::swap(&mut self.horizon.canal, &mut change.canal);
        true
    }

    /// From now on, write each step's QP out ([`Self::last_qp`]). That
    /// allocates every step: for tests and benchmarks, never a real run.
    pub fn record_qps(&mut self) {
        self.recorded = Some(Box::default());
    }

    /// The last step's QP, when recording and a step has solved one.
    pub fn last_qp(&self) -> Option<&DenseQp> {
        self.recorded.as_deref().filter(|qp| qp.variables > 0)
    }

    /// As [`Washout::settled_at_neutral`]: the hold at neutral, every model
    /// state and the classical washout run alongside settled.
    pub fn settled_at_neutral(&self, tolerance: f64) -> bool {
        self.hold.at_neutral(tolerance)
            && self.leg_guard.following()
            && self.state.iter().all(|value| value.abs() <= tolerance)
            && self.classical.settled_at_neutral(tolerance)
    }

    /// Emits the reference for this step's time, then advances one step with the
    /// running aircraft's `input`.
    pub fn step(&mut self, input: &CueInput) -> CueOutput {
        self.step_input(&AircraftInput::Running(*input))
    }

    /// Emits the reference for this step's time, then solves and advances one
    /// step: with the motion when running, not at all when paused, with an
    /// aircraft at rest when the input is lost.
    pub fn step_input(&mut self, input: &AircraftInput) -> CueOutput {
        // The washout alongside checks the input and holds the last good one.
        let classical = self.classical.step_input(input);
        let holding = !matches!(input, AircraftInput::Running(_));
        let paused = matches!(input, AircraftInput::Paused);
        let axes = self.axes();
        let own: [Motion1; 6] = std::array::from_fn(|axis| Motion1 {
            value: axes[axis][0],
            rate: axes[axis][1],
            acceleration: axes[axis][2],
        });
        let reference = self
            .leg_guard
            .apply(&to_trajectory(&self.hold.step(&own, holding)));
        let output = CueOutput {
            time_s: self.steps as f64 * self.plan.dt_s,
            reference,
            tilt_rad: [axes[3][0], axes[4][0]],
            tilt_rate_rad_s: [axes[3][1], axes[4][1]],
        };
        self.steps += 1;
        if paused {
            return output;
        }
        self.set_aircraft_input();
        if matches!(input, AircraftInput::Lost) {
            // No pilot to cue: the organs are taken as long at rest, so only
            // the washout terms act and the model settles as the washout's does.
            self.state[PLATFORM_OTOLITH..AIRCRAFT_INPUT].fill(0.0);
            self.state[AIRCRAFT_OTOLITH..].fill(0.0);
            for level in &mut self.plan.sustained_force {
                level.set_level(0.0);
            }
        }
        let jerk = match self.solve(&axes) {
            Some(jerk) => jerk,
            None => {
                self.fallbacks += 1;
                self.follow(&axes, &classical)
            }
        };
        self.advance(&jerk);
        output
    }

    /// `[p, v, a]` of each pose axis.
    fn axes(&self) -> [[f64; 3]; AXES] {
        std::array::from_fn(|axis| std::array::from_fn(|c| self.state[axis * 3 + c]))
    }

    fn set_aircraft_input(&mut self) {
        let c = &self.plan.config;
        let input = self.classical.last_input();
        for axis in 0..3 {
            let rest = CueInput::AT_REST.specific_force_mps2[axis];
            let force = c.specific_force_scale[axis] * (input.specific_force_mps2[axis] - rest);
            let limit = c.specific_force_limit_mps2[axis];
            self.state[AIRCRAFT_INPUT + axis] = force.clamp(-limit, limit);
            let rate = c.angular_velocity_scale[axis] * input.angular_velocity_rad_s[axis];
            let limit = c.angular_velocity_limit_rad_s[axis];
            self.state[AIRCRAFT_INPUT + 3 + axis] = rate.clamp(-limit, limit);
        }
        for (axis, level) in self.plan.sustained_force.iter_mut().enumerate() {
            self.state[AIRCRAFT_SUSTAINED + axis] = level.step(self.state[AIRCRAFT_INPUT + axis]);
        }
    }

    /// This step's jerk from the QP; `None` when it fails.
    fn solve(&mut self, axes: &[[f64; 3]; AXES]) -> Option<[f64; AXES]> {
        if !self.horizon.update(axes, &self.model) {
            return None;
        }
        self.horizon.update_perception(&self.state);
        let n = self.moves.len();
        self.plan.unconstrained_gain.mul_to(
            &DVectorView::from_slice(&self.state, STATES),
            &mut DVectorViewMut::from_slice(&mut self.moves, n),
        );
        if self.recorded.is_some() {
            self.record_qp();
        }
        let solved = self.plan.solver.solve(
            &mut self.moves,
            &mut self.horizon,
            self.plan.config.max_iterations,
        );
        if let Some(recorded) = self.recorded.as_mut() {
            recorded.solution = solved.is_ok().then(|| self.moves.clone());
        }
        let iterations = match solved {
            Ok(iterations) => iterations,
            Err(_) => self.plan.config.max_iterations,
        };
        self.iterations += iterations as u64;
        self.largest_iterations = self.largest_iterations.max(iterations);
        let jerk: [f64; AXES] = std::array::from_fn(|axis| self.moves[axis]);
        (solved.is_ok() && jerk.iter().all(|j| j.is_finite())).then_some(jerk)
    }

    /// Writes this step's QP into `recorded`: `q = -H u0` from the
    /// unconstrained optimum `u0` in `moves`, and every constraint's row.
    fn record_qp(&mut self) {
        let n = self.moves.len();
        let hessian = &self.plan.hessian;
        let linear = (0..n)
            .map(|i| {
                -hessian[i * n..(i + 1) * n]
                    .iter()
                    .zip(&self.moves)
                    .map(|(h, u)| h * u)
                    .sum::<f64>()
            })
            .collect();
        let count = self.horizon.rows();
        let zeros = vec![0.0; n];
        let mut normal = vec![0.0; n];
        let mut support = vec![0; n];
        let mut rows = Vec::with_capacity(count * n);
        let mut lower_bounds = Vec::with_capacity(count);
        for id in 0..count {
            normal.fill(0.0);
            self.horizon.normal(id, &mut normal, &mut support);
            rows.extend_from_slice(&normal);
            lower_bounds.push(-self.horizon.slack(id, &zeros));
        }
        self.recorded = Some(Box::new(DenseQp {
            variables: n,
            hessian: self.plan.hessian.clone(),
            linear,
            rows,
            lower_bounds,
            solution: None,
        }));
    }

    /// The jerk of a third-order critically damped follower of the classical
    /// washout's reference `classical`, from the platform's `axes`, braked per
    /// axis so that each stays inside its limits (as the leg limiter brakes a
    /// leg, [`ActuatorBounds::safe_jerk`]).
    fn follow(&self, axes: &[[f64; 3]; AXES], classical: &CueOutput) -> [f64; AXES] {
        let w = self.plan.config.fallback_frequency_rad_s;
        let reference = &classical.reference;
        let pose = &reference.pose;
        let to_euler =
            |v: Vector3<f64>| platform::euler_rates_from_angular_velocity(pose[4], pose[5], &v);
        let rates = to_euler(Vector3::new(
            reference.twist[3],
            reference.twist[4],
            reference.twist[5],
        ));
        let accelerations = to_euler(Vector3::new(
            reference.twist_rate[3],
            reference.twist_rate[4],
            reference.twist_rate[5],
        ));
        std::array::from_fn(|axis| {
            let (rate, acceleration) = if axis < 3 {
                (reference.twist[axis], reference.twist_rate[axis])
            } else {
                (rates[axis - 3], accelerations[axis - 3])
            };
            let [p, v, a] = axes[axis];
            let wanted = w * w * w * (pose[axis] - p)
                + 3.0 * w * w * (rate - v)
                + 3.0 * w * (acceleration - a);
            let state = ActuatorState {
                position: p,
                speed: v,
                acceleration: a,
            };
            self.fallback_bounds[axis].safe_jerk(&state, wanted, self.plan.dt_s)
        })
    }

    fn advance(&mut self, jerk: &[f64; AXES]) {
        let mut next = DVectorViewMut::from_slice(&mut self.scratch, STATES);
        self.plan
            .step_state
            .mul_to(&DVectorView::from_slice(&self.state, STATES), &mut next);
        next.gemv(
            1.0,
            &self.plan.step_input,
            &DVectorView::from_slice(jerk, AXES),
            1.0,
        );
        std::mem::swap(&mut self.state, &mut self.scratch);
    }
}
