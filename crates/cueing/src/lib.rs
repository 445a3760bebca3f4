//! Washout motion cueing: turns aircraft motion (`ipc::AircraftMotion`) into
//! platform references (classical washout with tilt coordination, workspace
//! limiting and vestibular fidelity metrics).
//!
//! The implementation lands with issue 4; this crate holds only its doc until then.
