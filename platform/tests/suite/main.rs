//! Tests of the platform model (config, kinematics, dynamics) and the plant
//! simulator, in one test binary.

mod braked;
mod config;
mod crank_arm;
mod dynamics;
mod kinematics;
mod plant;
mod support;
