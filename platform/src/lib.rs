//! The Stewart platform that cueing and control share: its geometry and mass
//! properties, pose and twist types, kinematics and dynamics, and a simulator of
//! the real thing.
//!
//! - [`PlatformConfig`] reads the platform's tables of a config file and
//!   validates them into a [`PlatformModel`]; [`table_from_toml`] is how the
//!   other crates read the tables they own.
//! - [`PlatformModel::legs`] is the inverse kinematics with the Jacobian `J`;
//!   [`LegKinematics::jacobian_dot`] is `Jdot` (eq. 3); [`ForwardKinematics`] solves
//!   the pose from leg lengths by Newton-Raphson.
//! - [`PlatformModel::arm_angles`] is the closed-form inverse kinematics of a
//!   crank-arm (rotary) rig with its Jacobian; [`ForwardKinematics::solve_arm_angles`]
//!   its forward kinematics.
//! - [`PlatformModel::task_space_dynamics`] gives `M` and `H` (eq. 1) and
//!   [`PlatformModel::joint_space_dynamics`] gives `M_l` and `H_l` (eq. 4).
//! - [`fit()`] finds the neutral height that centres the actuators and the
//!   workspace they reach.
//! - [`PlantSimulator`] integrates the rigid body under saturated leg forces.
//!
//! Equation numbers are the paper's (Wu, Gu and Li, "Adaptive Fuzzy Control of
//! Stewart Platform under Actuator Saturation"). This crate does no I/O beyond
//! reading a config file on request, and nothing in it allocates per control tick.

mod actuator_space;
mod config;
mod crank_arm;
mod dynamics;
mod fit;
mod kinematics;
mod lu6;
mod model;
mod plant;

pub use actuator_space::ActuatorKinematics;
pub use config::{
    ActuatorConfig, ActuatorKind, CircularLayout, ConfigError, ExplicitJoints, GeometryConfig,
    PLATFORM_TABLES, PayloadConfig, PerActuator, PlatformConfig, REFERENCE_HEXAPOD_TOML,
    RotaryConfig, check_range, parse_file, table_from_toml,
};
pub use crank_arm::{
    ARM_ELEMENTS, ArmEquation, ArmKinematics, CrankArm, CrankArms, ROD_REACH_LIMIT,
};
pub use dynamics::{
    FactoredJointDynamics, JointSpaceDynamics, STATIC_LOAD_SHARE, TaskSpaceDynamics,
};
pub use fit::{
    FIT_ROTATION_CAP_RAD, FIT_TRANSLATION_CAP_M, RigFit, Workspace, fit, largest_inside, pose_grid,
    workspace_of,
};
pub use kinematics::{
    ForwardKinematics, KinematicsError, LEG_ELEMENTS, LegGeometry, LegKinematics, MAX_TILT_RAD,
    POSE_ELEMENTS, TWIST_ELEMENTS, check_finite, check_rotation, pose_from_frame,
};
pub use lu6::Lu6;

pub use model::{
    EulerSines, FORCE_CONTROLLER_USERS, ForceData, GRAVITY_MPS2, LegVector, PlatformModel, Pose,
    TaskTrajectory, Twist, advance_pose, advance_pose_with, euler_from_rotation, euler_rate_matrix,
    euler_rates_from_angular_velocity, pose_difference_as_twist, rotation_from_euler,
    twist_from_pose_rate,
};
pub use plant::{
    EncoderConfig, LegDisturbance, MAX_STIFF_SUBSTEPS, PLANT_USERS, PlantConfig, PlantError,
    PlantSimulator, PlantTruth, check_braked_plant,
};
