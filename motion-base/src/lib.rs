//! Motion bases: what closes the loop when motioncue drives hardware.
//!
//! - [`moog`]: the Moog 6DOF2000E-style ethernet protocol (32-byte command, 40-byte
//!   status, big-endian), the conversion from motioncue's axes, and
//!   [`moog::MoogBridge`], the engage / stream / park state machine.
//! - [`sim_base`]: a simulated base that speaks the same protocol, for tests and
//!   `motioncue sim-base`.
//! - [`leg_frame`]: actuator-position frames for DIY rigs (binary or ASCII).
//! - [`servo`]: the first-order response a simulated axis follows its command with.
//! - [`envelope`]: the pose, velocity and acceleration envelope every command
//!   passes through.
//! - [`Driver`]: what every base looks like to the pipeline.
//!
//! The codecs and state machines (the [`moog`] codec and [`moog::MoogBridge`],
//! [`sim_base`], the leg-frame encoder and [`envelope`]) are sans I/O: they take
//! bytes and times and return bytes. The drivers own their I/O:
//! [`moog::MoogUdpDriver`] a non-blocking UDP socket, [`leg_frame::LegFrameDriver`]
//! a [`leg_frame::FrameLink`] (a UDP socket or a serial port).

pub mod envelope;
pub mod leg_frame;
pub mod moog;
pub mod servo;
pub mod sim_base;

/// Where a driven base is in its sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum DriveState {
    /// Not moving; parked or powered down.
    Idle,
    /// Being brought up to follow commands.
    Engaging,
    /// Following commands.
    Engaged,
    /// Going back to its park position.
    Parking,
    /// Stopped by a fault and not yet parked ([`Driver::fault`] says why; once
    /// parked the state is `Idle` and the fault stays reported).
    Faulted,
}

/// One command to a base: the pose setpoint relative to neutral (m, rad; x
/// forward, y right, z down; roll, pitch, yaw), and the actuator positions that
/// realise it, so pose-controlled and actuator-controlled bases take the same
/// command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveCommand {
    pub pose: [f64; 6],
    /// Leg lengths (m) of linear legs, or arm angles (rad) of crank arms.
    pub actuator_positions: [f64; 6],
}

/// What a base reported back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveFeedback {
    pub state: DriveState,
    /// The base's own pose feedback when it reports one; for an open-loop rig,
    /// the pose it was last sent.
    pub pose: Option<[f64; 6]>,
}

/// A motion base as the pipeline sees it: engage, follow commands, park. The
/// simulated plant and the hardware drivers all implement it.
pub trait Driver {
    /// Asks the base to engage; it follows commands once [`DriveState::Engaged`].
    fn engage(&mut self);
    /// Asks the base to park.
    fn park(&mut self);
    /// One period at time `now_s`: sends `command` (or what the sequence needs
    /// instead) and returns the latest feedback.
    fn step(&mut self, now_s: f64, command: &DriveCommand) -> Result<DriveFeedback, DriverError>;

    /// The fault that stopped the base, if any; it stays reported after the park.
    fn fault(&self) -> Option<String> {
        None
    }

    /// The base's own last report of its state, for the operator, when it sends
    /// one (a Moog-style base's status word with the bits above the state).
    fn base_status(&self) -> Option<String> {
        None
    }
}

/// A driver failure, naming what failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriverError {
    #[error("motion base I/O failed: {0}")]
    Io(String),
    #[error("motion base fault: {0}")]
    Fault(String),
}
