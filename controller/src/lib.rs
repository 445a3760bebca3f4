//! The Stewart-platform model and the plant simulator; the paper's controllers
//! (Wu, Gu and Li, "Adaptive Fuzzy Control of Stewart Platform under Actuator
//! Saturation") build on them.
//!
//! - [`PlatformConfig`] loads geometry and mass properties from TOML and validates
//!   them into a [`PlatformModel`].
//! - [`PlatformModel::legs`] is the inverse kinematics with the Jacobian `J`;
//!   [`LegKinematics::jacobian_dot`] is `Jdot` (eq. 3); [`ForwardKinematics`] solves
//!   the pose from leg lengths by Newton-Raphson.
//! - [`PlatformModel::task_space_dynamics`] gives `M` and `H` (eq. 1) and
//!   [`PlatformModel::joint_space_dynamics`] gives `M_l` and `H_l` (eq. 4).
//! - [`PlantSimulator`] integrates the rigid body under saturated leg forces.
//! - [`control`] holds the paper's controllers and [`Controller`] runs a
//!   [`Scheme`]; [`experiment`] runs the paper's section VI simulation.
//!
//! This crate does no I/O beyond reading a config file on request, and nothing in
//! it allocates per control tick.

mod config;
pub mod control;
mod dynamics;
pub mod experiment;
mod kinematics;
mod lu6;
mod model;
mod plant;

pub use config::{
    ActuatorConfig, CircularLayout, ConfigError, ExplicitJoints, GeometryConfig, PayloadConfig,
    PlatformConfig, REFERENCE_HEXAPOD_TOML, check_range,
};
pub use control::computed_torque::{ComputedTorque, ComputedTorqueGains, LegTrajectory};
pub use control::fuzzy_observer::{FuzzyDisturbanceObserver, FuzzyObserverConfig};
pub use control::scheme::{
    ControlError, ControlOutput, Controller, ControllerConfig, Scheme, SchemeFeatures,
    UnknownScheme, gamma_stability_bound,
};
pub use control::shaper::{
    ShapedReference, ShaperConfig, ShapingMode, TaskTrajectory, TrajectoryShaper,
};
pub use control::velocity_observer::{VelocityObserver, VelocityObserverGains};
pub use dynamics::{JointSpaceDynamics, TaskSpaceDynamics};
pub use kinematics::{
    ForwardKinematics, KinematicsError, LegGeometry, LegKinematics, pose_from_frame,
};
pub use model::{
    EulerSines, GRAVITY_MPS2, LegVector, PlatformModel, Pose, Twist, advance_pose,
    advance_pose_with, euler_from_rotation, euler_rate_matrix, euler_rates_from_angular_velocity,
    pose_difference_as_twist, rotation_from_euler, twist_from_pose_rate,
};
pub use plant::{
    EncoderConfig, LegDisturbance, PlantConfig, PlantError, PlantSimulator, PlantTruth,
};
