//! Rigid-body dynamics of the moving platform, in task space (paper eq. 1) and in
//! joint space (eq. 4). Legs are massless.

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::kinematics::{KinematicsError, LegKinematics};
use crate::model::{LegVector, PlatformModel, Twist, skew};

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

/// Mass-related quantities at one orientation, shared by `M`, `H` and `M^-1`.
struct MassTerms {
    /// `c_b = R c` (m).
    centre_of_mass: Vector3<f64>,
    /// `I_o`, inertia about the moving-frame origin, base-frame axes.
    inertia_about_origin: Matrix3<f64>,
    /// Gravity force `m g` on the payload (N), base frame.
    weight: Vector3<f64>,
}

impl PlatformModel {
    fn mass_terms(&self, rotation: &Matrix3<f64>) -> MassTerms {
        let centre_of_mass = rotation * self.centre_of_mass_m;
        let offset = skew(&centre_of_mass);
        let inertia_world = rotation * self.inertia_kg_m2 * rotation.transpose();
        MassTerms {
            centre_of_mass,
            inertia_about_origin: inertia_world - self.mass_kg * offset * offset,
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
    /// `[force; moment about p]`. Solved through the block structure of `M`:
    /// `I_c,world omegadot = n - c_b x f`, then `vdot = f / m + c_b x omegadot`.
    pub fn twist_rate(&self, rotation: &Matrix3<f64>, twist: &Twist, wrench: &Twist) -> Twist {
        let terms = self.mass_terms(rotation);
        let net = wrench - self.bias_wrench(&terms, twist);
        let force = Vector3::new(net[0], net[1], net[2]);
        let moment = Vector3::new(net[3], net[4], net[5]);
        let inverse_inertia_world = rotation * self.inverse_inertia * rotation.transpose();
        let c = terms.centre_of_mass;
        let angular = inverse_inertia_world * (moment - c.cross(&force));
        let linear = force / self.mass_kg + c.cross(&angular);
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
