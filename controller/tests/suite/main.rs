//! Tests of the platform model, the plant simulator and the paper's controllers,
//! in one test binary.

mod config;
mod control_config;
mod dynamics;
mod integration_accuracy;
mod kinematics;
mod observers;
mod plant;
mod shaper;
mod support;
mod tracking;
