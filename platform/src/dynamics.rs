//! Rigid-body dynamics of the moving platform, in task space (paper eq. 1) and in
//! joint space (eq. 4). Legs are massless.

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::kinematics::{KinematicsError, LegKinematics};
use crate::lu6::Lu6;
use crate::model::{LegVector, PlatformModel, Pose, Twist, skew};

/// The share of a leg's force limit that holding the payload still may take.
pub const STATIC_LOAD_SHARE: f64 = 0.5;

/// Task-space dynamics `M(X) Xddot + H(X, Xdot) = J^T F + D` (eq. 1), with `Xddot`
/// the twist rate `[vdot; omegadot]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSpaceDynamics {
    /// `M = [[m I, -m [c_b]x], [m [c_b]x, I_o]]`, `I_o = R I_c R^T - m [c_b]x [c_b]x`.
    pub mass: Matrix6<f64>,
    /// `H = [m omega x (omega x c_b) - m g; omega x (I_o omega) - c_b x m g]`.
    pub bias: Twist,
}

/// Joint-space dynamics `M_l Lddot + H_l = F + D_l` (eq. 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSpaceDynamics {
    /// `M_l = J^-T M J^-1`.
    pub mass: Matrix6<f64>,
    /// `H_l = J^-T H - M_l Jdot Xdot`.
    pub bias: LegVector,
    /// `J^-1`, kept because callers map leg quantities back to task space.
    pub inverse_jacobian: Matrix6<f64>,
    /// `Jdot` (eq. 3) at this pose and twist, kept for `Lddot = J Xddot + Jdot Xdot` (eq. 2).
    pub jacobian_dot: Matrix6<f64>,
}

/// Joint-space dynamics (eq. 4) kept factored: one LU of `J` and the block
/// structure of `M`, so `M_l x = J^-T M J^-1 x`, `M_l^-1 x = J M^-1 J^T x` and the
/// forces and accelerations of eq. 4 each cost at most two triangular solves and a
/// few matrix-vector products; no 6x6 inverse or product is formed, nor `H_l`
/// itself. This is what the controller tick uses.
#[derive(Debug, Clone, Copy)]
pub struct FactoredJointDynamics<'a> {
    legs: &'a LegKinematics,
    jacobian_lu: Lu6,
    mass_kg: f64,
    terms: MassTerms,
    inverse_inertia: Matrix3<f64>,
    /// `H(X, Xdot)` of eq. 1.
    task_bias: Twist,
    /// `Jdot Xdot`: the leg accelerations the motion alone makes (eq. 2).
    jacobian_dot_twist: LegVector,
}

impl FactoredJointDynamics<'_> {
    /// `M_l x = J^-T M J^-1 x`.
    pub fn mass_times(&self, leg_acceleration: &LegVector) -> LegVector {
        let twist_rate = self.jacobian_lu.solve(leg_acceleration);
        self.jacobian_lu
            .solve_transpose(&self.task_mass_times(&twist_rate))
    }

    /// `M_l^-1 f = J M^-1 J^T f`.
    pub fn mass_solve(&self, leg_forces_n: &LegVector) -> LegVector {
        let wrench = self.legs.wrench_from_leg_forces(leg_forces_n);
        self.legs.jacobian * self.task_mass_solve(&wrench)
    }

    /// The leg forces `M_l Lddot + H_l` of eq. 4 for leg accelerations `Lddot`. With
    /// `H_l = J^-T H - M_l Jdot Xdot` that is `J^-T (M J^-1 (Lddot - Jdot Xdot) + H)`.
    pub fn forces_for(&self, leg_acceleration: &LegVector) -> LegVector {
        let twist_rate = self
            .jacobian_lu
            .solve(&(leg_acceleration - self.jacobian_dot_twist));
        self.jacobian_lu
            .solve_transpose(&(self.task_mass_times(&twist_rate) + self.task_bias))
    }

    /// The leg accelerations `M_l^-1 (F - H_l)` under leg forces `F` (eq. 4), as
    /// `J M^-1 (J^T F - H) + Jdot Xdot`.
    pub fn acceleration_under(&self, leg_forces_n: &LegVector) -> LegVector {
        let wrench = self.legs.wrench_from_leg_forces(leg_forces_n) - self.task_bias;
        self.legs.jacobian * self.task_mass_solve(&wrench) + self.jacobian_dot_twist
    }

    fn task_mass_times(&self, twist_rate: &Twist) -> Twist {
        self.terms.times(self.mass_kg, twist_rate)
    }

    /// `M^-1 [f; n]`: `I_c,world alpha = n - c_b x f`, `a = f / m + c_b x alpha`.
    fn task_mass_solve(&self, wrench: &Twist) -> Twist {
        let force = Vector3::new(wrench[0], wrench[1], wrench[2]);
        let moment = Vector3::new(wrench[3], wrench[4], wrench[5]);
        let c = self.terms.centre_of_mass;
        let rotation = &self.legs.rotation;
        let angular =
            rotation * (self.inverse_inertia * rotation.tr_mul(&(moment - c.cross(&force))));
        let linear = force / self.mass_kg + c.cross(&angular);
        Twist::new(
            linear.x, linear.y, linear.z, angular.x, angular.y, angular.z,
        )
    }
}

/// Mass-related quantities at one orientation, shared by `M`, `H` and `M^-1`.
#[derive(Debug, Clone, Copy)]
struct MassTerms {
    /// `c_b = R c` (m).
    centre_of_mass: Vector3<f64>,
    /// `I_o`, inertia about the moving-frame origin, base-frame axes.
    inertia_about_origin: Matrix3<f64>,
    /// Gravity force `m g` on the payload (N), base frame.
    weight: Vector3<f64>,
}

impl MassTerms {
    /// `M [a; alpha] = [m (a - c_b x alpha); m c_b x a + I_o alpha]`, without forming `M`.
    fn times(&self, mass_kg: f64, twist_rate: &Twist) -> Twist {
        let linear = Vector3::new(twist_rate[0], twist_rate[1], twist_rate[2]);
        let angular = Vector3::new(twist_rate[3], twist_rate[4], twist_rate[5]);
        let c = self.centre_of_mass;
        let force = mass_kg * (linear - c.cross(&angular));
        let moment = mass_kg * c.cross(&linear) + self.inertia_about_origin * angular;
        Twist::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }
}

impl PlatformModel {
    fn mass_terms(&self, rotation: &Matrix3<f64>) -> MassTerms {
        let centre_of_mass = rotation * self.centre_of_mass_m;
        let inertia_world = rotation * (self.inertia_kg_m2 * rotation.transpose());
        // -m [c]x [c]x = m (|c|^2 I - c c^T).
        let offset = self.mass_kg
            * (Matrix3::from_diagonal_element(centre_of_mass.norm_squared())
                - centre_of_mass * centre_of_mass.transpose());
        MassTerms {
            centre_of_mass,
            inertia_about_origin: inertia_world + offset,
            weight: Vector3::new(0.0, 0.0, self.mass_kg * self.gravity_mps2),
        }
    }

    /// `M(X)` and `H(X, Xdot)` of eq. 1 at the pose of `legs`, moving with `twist`.
    pub fn task_space_dynamics(&self, legs: &LegKinematics, twist: &Twist) -> TaskSpaceDynamics {
        let terms = self.mass_terms(&legs.rotation);
        let mass = self.mass_kg;
        let offset = skew(&terms.centre_of_mass);
        let mut inertia = Matrix6::zeros();
        inertia
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * mass));
        inertia
            .fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-mass * offset));
        inertia
            .fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(mass * offset));
        inertia
            .fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&terms.inertia_about_origin);
        TaskSpaceDynamics {
            mass: inertia,
            bias: self.bias_wrench(&terms, twist),
        }
    }

    fn bias_wrench(&self, terms: &MassTerms, twist: &Twist) -> Twist {
        let omega = Vector3::new(twist[3], twist[4], twist[5]);
        let c = terms.centre_of_mass;
        let force = self.mass_kg * omega.cross(&omega.cross(&c)) - terms.weight;
        let moment = omega.cross(&(terms.inertia_about_origin * omega)) - c.cross(&terms.weight);
        Twist::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }

    /// `Xddot = M^-1 (wrench - H)` at orientation `rotation`: the twist rate under an applied `wrench`
    /// `[force; moment about p]`. Solved through the block structure of `M`, which
    /// reduces to Euler's equation about the centre of mass in moving-frame axes,
    /// `I_c omegadot_m = R^T (n - c_b x f) - omega_m x I_c omega_m` with
    /// `omegadot = R omegadot_m`, then `vdot = f / m + g - omega x (omega x c_b) + c_b x omegadot`.
    /// (The Coriolis terms of `H` about the origin cancel against the offset of the
    /// centre of mass, by the Jacobi identity.) Only matrix-vector products.
    pub fn twist_rate(&self, rotation: &Matrix3<f64>, twist: &Twist, wrench: &Twist) -> Twist {
        let omega = Vector3::new(twist[3], twist[4], twist[5]);
        let force = Vector3::new(wrench[0], wrench[1], wrench[2]);
        let moment = Vector3::new(wrench[3], wrench[4], wrench[5]);
        let c = rotation * self.centre_of_mass_m;
        let torque = rotation.tr_mul(&(moment - c.cross(&force)));
        let omega_moving = rotation.tr_mul(&omega);
        let spin = omega_moving.cross(&(self.inertia_kg_m2 * omega_moving));
        let angular = rotation * (self.inverse_inertia * (torque - spin));
        let linear = force / self.mass_kg - omega.cross(&omega.cross(&c))
            + Vector3::new(0.0, 0.0, self.gravity_mps2)
            + c.cross(&angular);
        Twist::new(
            linear.x, linear.y, linear.z, angular.x, angular.y, angular.z,
        )
    }

    /// `M_l` and `H_l` of eq. 4 at the pose of `legs`, moving with `twist`.
    pub fn joint_space_dynamics(
        &self,
        legs: &LegKinematics,
        twist: &Twist,
    ) -> Result<JointSpaceDynamics, KinematicsError> {
        let inverse_jacobian = inverse_jacobian(legs)?;
        Ok(self.joint_space_dynamics_with(legs, twist, inverse_jacobian))
    }

    /// `M_l` and `H_l` of eq. 4 at the pose of `legs`, for legs moving at
    /// `leg_velocity_mps`: the twist is `J^-1 Ldot`.
    pub fn joint_space_dynamics_at_leg_velocity(
        &self,
        legs: &LegKinematics,
        leg_velocity_mps: &LegVector,
    ) -> Result<JointSpaceDynamics, KinematicsError> {
        let inverse_jacobian = inverse_jacobian(legs)?;
        let twist = inverse_jacobian * leg_velocity_mps;
        Ok(self.joint_space_dynamics_with(legs, &twist, inverse_jacobian))
    }

    /// Refuses a payload whose weight alone takes more than
    /// [`STATIC_LOAD_SHARE`] of a leg's force limit at any of `poses`: the
    /// controller would have too little force left to move it, or none.
    pub fn check_static_load(
        &self,
        poses: impl IntoIterator<Item = Pose>,
        key: &str,
    ) -> Result<(), crate::ConfigError> {
        let budget_n = STATIC_LOAD_SHARE * self.force_limit_n;
        for pose in poses {
            let forces = self.static_leg_forces(&self.legs(&pose)).map_err(|error| {
                crate::ConfigError::Inconsistent {
                    key: key.into(),
                    reason: format!("at pose {:?}: {error}", pose.as_slice()),
                }
            })?;
            let leg = forces.iamax();
            let force_n = forces[leg];
            if force_n.abs() > budget_n {
                return Err(crate::ConfigError::Inconsistent {
                    key: key.into(),
                    reason: format!(
                        "holding the payload still at pose {:?} takes {:.0} N on leg {}, over \
                         {:.0}% of the {:.0} N force limit: too little is left to move it \
                         (lighten payload.mass_kg or raise actuators.force_limit_n)",
                        pose.as_slice(),
                        force_n.abs(),
                        leg + 1,
                        STATIC_LOAD_SHARE * 100.0,
                        self.force_limit_n
                    ),
                });
            }
        }
        Ok(())
    }

    /// The leg forces `(J^-T M a, J^-T H)` that an acceleration `a` needs at the pose
    /// of `legs`, moving with `twist` (eq. 1 mapped to the legs), with one LU of `J`.
    pub fn leg_forces_for(
        &self,
        legs: &LegKinematics,
        twist: &Twist,
        twist_rate: &Twist,
    ) -> Result<(LegVector, LegVector), KinematicsError> {
        let jacobian_lu = Lu6::new(&legs.jacobian).ok_or(KinematicsError::Singular)?;
        let terms = self.mass_terms(&legs.rotation);
        let dynamic = jacobian_lu.solve_transpose(&terms.times(self.mass_kg, twist_rate));
        let bias = jacobian_lu.solve_transpose(&self.bias_wrench(&terms, twist));
        Ok((dynamic, bias))
    }

    /// `J^-T M` at the pose of `legs`: column `i` is the leg forces one unit of
    /// task acceleration along axis `i` needs (eq. 1 mapped to the legs).
    pub fn leg_forces_per_acceleration(
        &self,
        legs: &LegKinematics,
    ) -> Result<Matrix6<f64>, KinematicsError> {
        let jacobian_lu = Lu6::new(&legs.jacobian).ok_or(KinematicsError::Singular)?;
        let terms = self.mass_terms(&legs.rotation);
        let mut columns = Matrix6::zeros();
        for axis in 0..6 {
            let mut unit = Twist::zeros();
            unit[axis] = 1.0;
            columns.set_column(
                axis,
                &jacobian_lu.solve_transpose(&terms.times(self.mass_kg, &unit)),
            );
        }
        Ok(columns)
    }

    /// `M_l` and `H_l` of eq. 4 at the pose of `legs`, for legs moving at
    /// `leg_velocity_mps`, in factored form (one LU of `J`).
    pub fn factored_joint_dynamics<'a>(
        &self,
        legs: &'a LegKinematics,
        leg_velocity_mps: &LegVector,
    ) -> Result<FactoredJointDynamics<'a>, KinematicsError> {
        let jacobian_lu = Lu6::new(&legs.jacobian).ok_or(KinematicsError::Singular)?;
        let twist = jacobian_lu.solve(leg_velocity_mps);
        let terms = self.mass_terms(&legs.rotation);
        Ok(FactoredJointDynamics {
            legs,
            jacobian_lu,
            mass_kg: self.mass_kg,
            task_bias: self.bias_wrench(&terms, &twist),
            terms,
            inverse_inertia: self.inverse_inertia,
            jacobian_dot_twist: legs.jacobian_dot_twist(&twist),
        })
    }

    fn joint_space_dynamics_with(
        &self,
        legs: &LegKinematics,
        twist: &Twist,
        inverse_jacobian: Matrix6<f64>,
    ) -> JointSpaceDynamics {
        let task = self.task_space_dynamics(legs, twist);
        let inverse_transpose = inverse_jacobian.transpose();
        let mass = inverse_transpose * task.mass * inverse_jacobian;
        let jacobian_dot = legs.jacobian_dot(twist);
        let bias = inverse_transpose * task.bias - mass * (jacobian_dot * twist);
        JointSpaceDynamics {
            mass,
            bias,
            inverse_jacobian,
            jacobian_dot,
        }
    }

    /// The largest eigenvalue of `J M^-1 J^T` at the pose of `legs` (1/kg): the
    /// inverse of the smallest effective mass that some combination of leg forces
    /// accelerates. A spring or damper on every leg (the brakes, the end stops) is
    /// fastest against it. A centre of mass off the axis makes it larger: a leg far
    /// from the centre of mass turns a payload of small inertia about it.
    pub fn largest_inverse_leg_mass(&self, legs: &LegKinematics) -> f64 {
        let mass = self.task_space_dynamics(legs, &Twist::zeros()).mass;
        let Some(cholesky) = mass.cholesky() else {
            return f64::INFINITY;
        };
        let compliance = legs.jacobian * cholesky.solve(&legs.jacobian.transpose());
        let symmetric = 0.5 * (compliance + compliance.transpose());
        symmetric.symmetric_eigenvalues().max()
    }

    /// Leg forces that hold the platform still at the pose of `legs`:
    /// `F = J^-T H(X, 0)`.
    pub fn static_leg_forces(&self, legs: &LegKinematics) -> Result<LegVector, KinematicsError> {
        let terms = self.mass_terms(&legs.rotation);
        let bias = self.bias_wrench(&terms, &Twist::zeros());
        legs.jacobian
            .transpose()
            .lu()
            .solve(&bias)
            .ok_or(KinematicsError::Singular)
    }
}

fn inverse_jacobian(legs: &LegKinematics) -> Result<Matrix6<f64>, KinematicsError> {
    legs.jacobian.try_inverse().ok_or(KinematicsError::Singular)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PlatformConfig;
    use crate::model::Pose;

    #[test]
    fn factored_dynamics_match_the_formed_matrices() {
        let model = PlatformConfig::reference_hexapod()
            .validate()
            .expect("reference hexapod");
        for step in 0..20 {
            let t = f64::from(step) * 0.37;
            let pose = Pose::new(
                0.3 * t.sin(),
                -0.2 * t.cos(),
                0.05 * (2.0 * t).sin(),
                0.1 * t.cos(),
                -0.08 * t.sin(),
                0.12 * (1.5 * t).sin(),
            );
            let legs = model.legs(&pose);
            let leg_velocity = LegVector::from_fn(|leg, _| 0.3 * (t + leg as f64).sin());
            let formed = model
                .joint_space_dynamics_at_leg_velocity(&legs, &leg_velocity)
                .expect("regular");
            let factored = model
                .factored_joint_dynamics(&legs, &leg_velocity)
                .expect("regular");
            let acceleration = LegVector::from_fn(|leg, _| 2.0 * (t * 0.7 + leg as f64).cos());
            let forces = LegVector::from_fn(|leg, _| 500.0 + 300.0 * (t + 2.0 * leg as f64).sin());
            let close = |a: &LegVector, b: &LegVector| (a - b).amax() <= 1e-9 * b.amax();
            let expected_forces = formed.mass * acceleration + formed.bias;
            assert!(close(&factored.forces_for(&acceleration), &expected_forces));
            assert!(close(
                &factored.mass_times(&acceleration),
                &(formed.mass * acceleration)
            ));
            let inverse_mass = formed.mass.try_inverse().expect("regular");
            let expected_acceleration = inverse_mass * (forces - formed.bias);
            assert!(close(
                &factored.acceleration_under(&forces),
                &expected_acceleration
            ));
            assert!(close(
                &factored.mass_solve(&forces),
                &(inverse_mass * forces)
            ));
        }
    }
}
