//! End-to-end tests: the `motioncue` binary as a user runs it.

mod platform_cli;
