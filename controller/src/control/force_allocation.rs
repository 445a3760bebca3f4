//! The standard baseline beside the paper's schemes: computed torque whose
//! leg forces come from a small QP that keeps every leg within its limit and
//! changes the desired task-space acceleration least.
//!
//! With `u_d = J^-T (M a_d + H)` the unconstrained computed-torque forces
//! (eq. 4) and `A = J^-T M = M_l J`, forces for the acceleration `a_d + delta`
//! are `u_d + A delta`. Each tick whose `u_d` is over the limit `L` solves
//!
//! `min 1/2 delta' W delta` subject to `-L <= u_d + A delta <= L`,
//!
//! with `W = diag(m, m, m, I_xx, I_yy, I_zz)` of the payload (a kinetic-energy
//! weighting, fixed, so the solver's factor is computed once), by the dual
//! active-set method of the `qp` crate. `A` is invertible where `J` is, so the
//! box always has a solution.

use nalgebra::DMatrix;
use platform::{LegVector, PlatformModel};
use qp::{Constraints, DualActiveSet, QpFailure};

/// Active-set changes allowed per tick: each of the 12 bounds can enter once
/// and leave once.
const MAX_ITERATIONS: usize = 24;

/// A bound is violated beyond this fraction of the limit.
const TOLERANCE: f64 = 1e-9;

/// The QP's data for one tick: `u_d`, `A` and the limit.
struct LegForceBounds {
    demanded: [f64; 6],
    /// Row `i` of `A`.
    rows: [[f64; 6]; 6],
    /// Each leg's limit (N).
    limit: [f64; 6],
    /// The largest limit, which scales the tolerance.
    largest_limit: f64,
}

impl LegForceBounds {
    /// Force on `leg` at `delta`.
    fn force(&self, leg: usize, delta: &[f64]) -> f64 {
        self.demanded[leg]
            + self.rows[leg]
                .iter()
                .zip(delta)
                .map(|(a, d)| a * d)
                .sum::<f64>()
    }
}

/// Constraint `2 i` is `u_i >= -L`, `2 i + 1` is `u_i <= L`.
impl Constraints for LegForceBounds {
    fn most_violated(&mut self, delta: &[f64]) -> Option<usize> {
        let mut worst = None;
        let mut largest = TOLERANCE * self.largest_limit;
        for leg in 0..6 {
            for side in 0..2 {
                let excess = -self.slack(2 * leg + side, delta);
                if excess > largest {
                    largest = excess;
                    worst = Some(2 * leg + side);
                }
            }
        }
        worst
    }

    fn normal(&self, id: usize, normal: &mut [f64], support: &mut [usize]) -> usize {
        let sign = if id.is_multiple_of(2) { 1.0 } else { -1.0 };
        for (axis, value) in self.rows[id / 2].iter().enumerate() {
            normal[axis] = sign * value;
            support[axis] = axis;
        }
        6
    }

    fn slack(&self, id: usize, delta: &[f64]) -> f64 {
        let leg = id / 2;
        let force = self.force(leg, delta);
        if id.is_multiple_of(2) {
            force + self.limit[leg]
        } else {
            self.limit[leg] - force
        }
    }

    fn violated(&self, id: usize, delta: &[f64]) -> bool {
        self.slack(id, delta) < -TOLERANCE * self.largest_limit
    }

    /// The rows are the legs' at this tick's pose.
    fn normal_unchanged(&self, _id: usize) -> bool {
        false
    }
}

/// The QP's weights on the acceleration change, `diag(m, m, m, I_xx, I_yy, I_zz)`
/// of `model`'s payload.
pub fn kinetic_energy_weights(model: &PlatformModel) -> [f64; 6] {
    let inertia = model.inertia_kg_m2();
    let mass = model.mass_kg();
    [
        mass,
        mass,
        mass,
        inertia[(0, 0)],
        inertia[(1, 1)],
        inertia[(2, 2)],
    ]
}

/// The QP and its work space, made once per controller.
#[derive(Debug, Clone)]
pub struct ForceAllocation {
    solver: DualActiveSet,
    delta: [f64; 6],
    /// Ticks on which the QP changed the acceleration, and on which it failed
    /// (the forces were then clipped instead).
    pub allocated_ticks: u64,
    pub failed_ticks: u64,
}

impl ForceAllocation {
    /// For `model`'s payload; `None` if its mass or inertia is not positive.
    pub fn new(model: &PlatformModel) -> Option<Self> {
        let weights = kinetic_energy_weights(model);
        let hessian = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&weights));
        Some(Self {
            solver: DualActiveSet::new(&hessian)?,
            delta: [0.0; 6],
            allocated_ticks: 0,
            failed_ticks: 0,
        })
    }

    /// Leg forces within `limit` for the demand `demanded` (`u_d`), given `A`
    /// column by column through `force_per_acceleration(axis)` (`A e_axis`).
    /// A demand already inside the limit is returned as it is.
    pub fn allocate(
        &mut self,
        demanded: &LegVector,
        limit: f64,
        force_per_acceleration: impl Fn(usize) -> LegVector,
    ) -> LegVector {
        let limits = LegVector::repeat(limit);
        self.allocate_within(demanded, &limits, force_per_acceleration)
            .map_or_else(
                || demanded.map(|force| force.clamp(-limit, limit)),
                |(forces, _)| forces,
            )
    }

    /// As [`Self::allocate`] with a limit per leg (each at least 0), returning the
    /// forces and the acceleration change `delta`; `None` when the QP fails.
    pub fn allocate_within(
        &mut self,
        demanded: &LegVector,
        limits: &LegVector,
        force_per_acceleration: impl Fn(usize) -> LegVector,
    ) -> Option<(LegVector, [f64; 6])> {
        if (0..6).all(|leg| demanded[leg].abs() <= limits[leg]) {
            return Some((*demanded, [0.0; 6]));
        }
        let mut bounds = LegForceBounds {
            demanded: std::array::from_fn(|leg| demanded[leg]),
            rows: [[0.0; 6]; 6],
            limit: std::array::from_fn(|leg| limits[leg]),
            largest_limit: limits.max().max(f64::MIN_POSITIVE),
        };
        for axis in 0..6 {
            let column = force_per_acceleration(axis);
            for leg in 0..6 {
                bounds.rows[leg][axis] = column[leg];
            }
        }
        // The unconstrained minimum is delta = 0.
        self.delta = [0.0; 6];
        self.solver.forget();
        match self
            .solver
            .solve(&mut self.delta, &mut bounds, MAX_ITERATIONS)
        {
            Ok(_) => {
                self.allocated_ticks += 1;
                let forces = LegVector::from_fn(|leg, _| {
                    bounds
                        .force(leg, &self.delta)
                        .clamp(-limits[leg], limits[leg])
                });
                Some((forces, self.delta))
            }
            Err(QpFailure::Infeasible | QpFailure::IterationLimit) => {
                self.failed_ticks += 1;
                None
            }
        }
    }
}
