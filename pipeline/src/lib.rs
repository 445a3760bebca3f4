//! The stage library: motioncue's pipeline without its command line.
//!
//! - [`config`]: a config file, each crate's table read by the crate that owns it.
//! - [`stages`]: the cueing, controller and plant stages under one contract,
//!   [`stages::Stage`], handed the time.
//! - [`lockstep`]: the stages in one process on the controller's clock, as `fly`,
//!   `listen` and `replay` run them; [`simulated_base`]: controller and plant
//!   as a motion base, and a position-driven base ([`simulated_base::ServoBase`]);
//!   [`position_lockstep`]: cueing and that base in one process, as `fly` runs
//!   position-driven rigs.
//! - [`serve`]: each stage of `serve` as a periodic task, generic over the
//!   transport and run on a [`clock::Clock`] (wall clock, or manual in tests);
//!   [`peers`] says which stages are alive.
//! - [`input`]: the one staleness rule; [`run_log`]: run logs; [`replay`]: a
//!   log run again, bit for bit; [`retune`]: washout gain changes from outside
//!   the loop.
//!
//! No JSBSim and no sockets here: UDP sources are the `sources` crate, JSBSim
//! is the binary's.

pub mod clock;
pub mod config;
pub mod input;
pub mod lockstep;
pub mod peers;
pub mod position_lockstep;
pub mod replay;
pub mod retune;
pub mod run_log;
pub mod serve;
pub mod simulated_base;
pub mod stages;

pub use config::LoadedConfig;
