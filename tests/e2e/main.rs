//! End-to-end tests: the `motioncue` binary as a user runs it.

mod cue_cli;
mod dashboard;
mod fake_xplane;
mod fit_cli;
mod fly_cli;
mod fly_position;
mod jsbsim_udp;
mod listen_cli;
mod listen_memory;
mod log_cli;
mod paper_cli;
mod platform_cli;
mod python_example;
mod serve_cli;
mod sim_base;
mod support;
mod xplane;
