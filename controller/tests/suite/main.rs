//! Tests of the platform model, the plant simulator and the paper's controllers,
//! in one test binary.

mod control_config;
mod force_allocation;
mod integration_accuracy;
mod mass_adaptation;
mod model_error;
mod observers;
mod shaper;
mod support;
mod tracking;
