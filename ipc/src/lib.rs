//! The messages that motioncue's stages exchange.
//!
//! ```text
//! AircraftMotion -> [cueing] -> PlatformReference -> [controller] -> ActuatorCommand
//!                                     LegFeedback <- [plant or driver]
//!                                                      [controller] -> Telemetry
//! ```
//!
//! Every message is `#[repr(C)]` and fixed size: arrays of `f64`, `u64` sequence
//! numbers and time stamps, `u32` codes. Nothing owns heap memory and nothing is a
//! `usize`, so a message can live in iceoryx2 shared memory ([`ZeroCopySend`]),
//! cross processes of any word size, and go into a recording as it is. All
//! quantities are SI; the field names carry the unit and the docs the frame.
//!
//! Conventions (docs/conventions.md, sections "Frames", "Pose, Euler angles and
//! twist" and "Signs"): right-handed, x forward, y right, z down; Euler angles
//! roll, pitch, yaw in ZYX order; specific force `f = a - g`.
//!
//! Every message starts with the same header: `sequence` counts messages from one
//! publisher from 0 with no gaps, so a subscriber sees overwritten samples as a
//! jump; `time_ns` is the publisher's time since its run started: simulation time
//! in one-process runs, each stage's own clock under `serve`.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

pub mod recording;
pub mod transport;
pub mod wire;

/// Aircraft motion at the pilot's head, in the aircraft body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("motioncue::AircraftMotion")]
#[repr(C)]
pub struct AircraftMotion {
    pub sequence: u64,
    pub time_ns: u64,
    /// Specific force `a - g` at the pilot's head, body axes (m/s^2). At rest on
    /// level ground it reads `[0, 0, -9.81]`.
    pub specific_force_body_mps2: [f64; 3],
    /// Body angular velocity `[p, q, r]` (rad/s).
    pub angular_velocity_body_rad_s: [f64; 3],
    /// Body angular acceleration `[pdot, qdot, rdot]` (rad/s^2).
    pub angular_acceleration_body_rad_s2: [f64; 3],
    /// Attitude of the body frame relative to local north-east-down,
    /// `[roll, pitch, yaw]` (rad).
    pub attitude_rad: [f64; 3],
    /// [`monotonic_ns`] when this sample arrived from outside; 0 when unknown.
    pub origin_ns: u64,
    /// A [`SourceState`] code: whether the simulator is running or paused.
    pub source_state: u32,
    /// Reserved, zero; keeps the size a multiple of 8 bytes.
    pub reserved: u32,
}

/// What the source of aircraft motion says of its simulation, carried as a `u32`
/// in [`AircraftMotion`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[repr(u32)]
pub enum SourceState {
    /// The simulation runs: the sample is live motion.
    #[default]
    Running = 0,
    /// The simulation is paused: the simulator says so, or its stream froze
    /// (identical samples, or simulation time standing still).
    Paused = 1,
}

impl AircraftMotion {
    /// Whether the source is paused; an unknown state code counts as paused, the
    /// cautious reading.
    pub fn paused(&self) -> bool {
        self.source_state != SourceState::Running as u32
    }
}

/// A `u32` that is not a [`SourceState`] code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownSourceState(pub u32);

impl TryFrom<u32> for SourceState {
    type Error = UnknownSourceState;

    fn try_from(code: u32) -> Result<Self, Self::Error> {
        match code {
            0 => Ok(Self::Running),
            1 => Ok(Self::Paused),
            other => Err(UnknownSourceState(other)),
        }
    }
}

/// Size of an [`AircraftMotion`] before `source_state` was added (recording format
/// 2 and the 120-byte native datagram).
pub const AIRCRAFT_MOTION_V1_SIZE: usize = 120;

/// Bytes of an [`AircraftMotion`] without its state (the first
/// [`AIRCRAFT_MOTION_V1_SIZE`] bytes of fixed-int bincode) completed with a zero
/// `source_state` and `reserved`, so they decode as a running source.
pub fn complete_v1_motion(bytes: &[u8]) -> Option<[u8; std::mem::size_of::<AircraftMotion>()]> {
    let mut full = [0u8; std::mem::size_of::<AircraftMotion>()];
    (bytes.len() == AIRCRAFT_MOTION_V1_SIZE).then(|| {
        full[..AIRCRAFT_MOTION_V1_SIZE].copy_from_slice(bytes);
        full
    })
}

/// A platform reference: pose, twist and twist rate of the moving frame relative to
/// its neutral pose, base-frame axes.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("motioncue::PlatformReference")]
#[repr(C)]
pub struct PlatformReference {
    pub sequence: u64,
    pub time_ns: u64,
    /// `X = [x, y, z, roll, pitch, yaw]` relative to neutral (m, rad).
    pub pose: [f64; 6],
    /// `Xdot = [v; omega]`: velocity of the moving-frame origin (m/s) and angular
    /// velocity (rad/s), base-frame axes. Not Euler-angle rates.
    pub twist: [f64; 6],
    /// `Xddot = [vdot; omegadot]` (m/s^2, rad/s^2), base-frame axes.
    pub twist_rate: [f64; 6],
    /// 1 when the platform should follow this reference; 0 asks the controller to
    /// fade to neutral (input lost, or a park requested).
    pub engaged: u32,
    /// Reserved, zero; keeps the size a multiple of 8 bytes.
    pub reserved: u32,
    /// `origin_ns` of the aircraft motion this reference was computed from.
    pub origin_ns: u64,
}

/// The controller's output: one force per leg.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("motioncue::ActuatorCommand")]
#[repr(C)]
pub struct ActuatorCommand {
    pub sequence: u64,
    pub time_ns: u64,
    /// Force along each leg, legs 1 to 6 (N); positive extends the leg. Already
    /// inside the actuator limit.
    pub leg_force_n: [f64; 6],
    /// Bit i set when leg i+1's demand exceeded the force limit and was clipped.
    pub saturated_mask: u32,
    /// A [`ControllerStatus`] code.
    pub status: u32,
    /// `origin_ns` of the reference this command followed, for end-to-end latency.
    pub origin_ns: u64,
}

/// What the actuators report: leg lengths only, as encoders measure them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("motioncue::LegFeedback")]
#[repr(C)]
pub struct LegFeedback {
    pub sequence: u64,
    pub time_ns: u64,
    /// Joint-to-joint length of legs 1 to 6 (m).
    pub leg_length_m: [f64; 6],
    /// Bit i set when leg i+1's drive reports a fault.
    pub fault_mask: u32,
    /// [`LegFeedback::NOT_FOLLOWING`], or zero. (Zero in logs of format 4 and
    /// older, where this was a reserved field.)
    pub flags: u32,
}

impl LegFeedback {
    /// In `flags`: the base does not follow commands now (it holds on its
    /// brakes, or parks itself), so a controller must not learn from how the
    /// legs answer its commands.
    pub const NOT_FOLLOWING: u32 = 1;

    /// Whether the base follows commands now.
    pub fn following(&self) -> bool {
        self.flags & Self::NOT_FOLLOWING == 0
    }
}

/// A change of the classical washout's gains, for the cueing stage (`serve`'s
/// dashboard sends it). `gains` holds, each x y z (roll pitch yaw):
/// `washout.translational.scale`, `.natural_frequency_rad_s` and
/// `.break_frequency_rad_s`, then `washout.rotational.scale` and
/// `.natural_frequency_rad_s`. The cueing stage checks it as the config
/// loader would and refuses what that refuses.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("motioncue::WashoutGainsChange")]
#[repr(C)]
pub struct WashoutGainsChange {
    /// Counts changes from 1; the stage takes each once.
    pub sequence: u64,
    pub gains: [[f64; 3]; 5],
}

/// A change of the MPC's gains, for the cueing stage (`serve`'s dashboard
/// sends it). `gains` holds, in order: `cueing.mpc.specific_force_scale`,
/// `.specific_force_weight`, `.specific_force_forecast_decay_per_s`,
/// `.specific_force_sustained_time_constant_s`,
/// `.specific_force_sustained_release_s`, `.angular_velocity_scale`,
/// `.angular_velocity_weight` (each x y z or roll pitch yaw), then
/// `.position_weight` and `.velocity_weight` (each x y z roll pitch yaw). The
/// cueing stage checks it as the config loader would and refuses what that
/// refuses.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("motioncue::MpcGainsChange")]
#[repr(C)]
pub struct MpcGainsChange {
    /// Counts changes from 1; the stage takes each once.
    pub sequence: u64,
    pub gains: [f64; MpcGainsChange::VALUES],
}

impl MpcGainsChange {
    /// Values in `gains`: seven of three, two of six.
    pub const VALUES: usize = 33;
}

impl Default for MpcGainsChange {
    fn default() -> Self {
        Self {
            sequence: 0,
            gains: [0.0; Self::VALUES],
        }
    }
}

/// The operator's hold, for the cueing stage (`serve` sends it every
/// supervisor period while it has a dashboard): while `held` is 1 the stage
/// marks its references not engaged, so the platform fades to neutral and
/// holds there; at 0 it engages again on live input.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("motioncue::OperatorHold")]
#[repr(C)]
pub struct OperatorHoldState {
    pub sequence: u64,
    /// 1 holds the platform at neutral, 0 lets it follow the cueing.
    pub held: u32,
    /// Reserved, zero; keeps the size a multiple of 8 bytes.
    pub reserved: u32,
}

/// What the input stage has taken in: datagrams accepted and dropped, by reason
/// (indexed by `wire::DropReason as usize`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("motioncue::InputStatus")]
#[repr(C)]
pub struct InputStatus {
    pub sequence: u64,
    pub time_ns: u64,
    pub accepted: u64,
    pub dropped: [u64; wire::DropReason::COUNT],
}

impl InputStatus {
    /// Datagrams dropped for any reason.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.iter().sum()
    }
}

/// A snapshot of the pipeline for logs, plots and dashboards, one per control tick
/// or less often.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("motioncue::Telemetry")]
#[repr(C)]
pub struct Telemetry {
    pub sequence: u64,
    pub time_ns: u64,
    /// The washout's reference pose relative to neutral (m, rad).
    pub reference_pose: [f64; 6],
    /// The reference after trajectory shaping (m, rad).
    pub shaped_pose: [f64; 6],
    /// The pose from forward kinematics of the measured legs (m, rad).
    pub measured_pose: [f64; 6],
    /// Measured leg lengths (m).
    pub leg_length_m: [f64; 6],
    /// Commanded leg forces (N).
    pub leg_force_n: [f64; 6],
    /// The disturbance observer's estimate, as a force per leg (N).
    pub disturbance_estimate_n: [f64; 6],
    /// Input packets accepted since the start.
    pub input_accepted: u64,
    /// Input packets dropped since the start, for any reason.
    pub input_rejected: u64,
    /// Bit i set when leg i+1 was saturated this tick.
    pub saturated_mask: u32,
    /// A [`ControllerStatus`] code.
    pub status: u32,
}

/// The controller's operating state, carried as a `u32` in messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u32)]
pub enum ControllerStatus {
    /// Not driving the platform; forces are zero or brakes hold it.
    Idle = 0,
    /// Ramping from the parked pose up to following references.
    Engaging = 1,
    /// Following references.
    Active = 2,
    /// Fading to neutral: input lost, a peer died, or a park was requested.
    FadingToNeutral = 3,
    /// A fault stopped the controller.
    Fault = 4,
}

/// A `u32` that is not a [`ControllerStatus`] code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownStatus(pub u32);

impl std::fmt::Display for UnknownStatus {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            formatter,
            "status code {} is not a controller status (expected 0 to 4)",
            self.0
        )
    }
}

impl std::error::Error for UnknownStatus {}

impl TryFrom<u32> for ControllerStatus {
    type Error = UnknownStatus;

    fn try_from(code: u32) -> Result<Self, Self::Error> {
        match code {
            0 => Ok(Self::Idle),
            1 => Ok(Self::Engaging),
            2 => Ok(Self::Active),
            3 => Ok(Self::FadingToNeutral),
            4 => Ok(Self::Fault),
            other => Err(UnknownStatus(other)),
        }
    }
}

impl From<ControllerStatus> for u32 {
    fn from(status: ControllerStatus) -> Self {
        status as u32
    }
}

/// Nanoseconds in a second, for the `time_ns` stamps.
pub const NANOS_PER_SECOND: u64 = 1_000_000_000;

/// Nanoseconds on the machine's monotonic clock (`CLOCK_MONOTONIC`), the same in
/// every process: what `origin_ns` stamps use to measure latency across stages.
pub fn monotonic_ns() -> u64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let result = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now) };
    if result != 0 {
        return 0;
    }
    (now.tv_sec as u64) * NANOS_PER_SECOND + now.tv_nsec as u64
}

/// Converts seconds to a `time_ns` stamp, to the nearest nanosecond.
pub fn nanos_from_seconds(time_s: f64) -> u64 {
    (time_s * NANOS_PER_SECOND as f64).round() as u64
}

/// Converts a `time_ns` stamp to seconds.
pub fn seconds_from_nanos(time_ns: u64) -> f64 {
    time_ns as f64 / NANOS_PER_SECOND as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, size_of};

    /// Sizes are part of the wire and recording format: a change here is a format change.
    #[test]
    fn sizes_are_fixed_and_multiples_of_eight() {
        assert_eq!(size_of::<AircraftMotion>(), 16 + 4 * 24 + 8 + 8);
        assert_eq!(AIRCRAFT_MOTION_V1_SIZE, 16 + 4 * 24 + 8);
        assert_eq!(size_of::<PlatformReference>(), 16 + 3 * 48 + 8 + 8);
        assert_eq!(size_of::<ActuatorCommand>(), 16 + 48 + 8 + 8);
        assert_eq!(size_of::<LegFeedback>(), 16 + 48 + 8);
        assert_eq!(size_of::<Telemetry>(), 16 + 6 * 48 + 16 + 8);
        assert_eq!(size_of::<OperatorHoldState>(), 16);
        assert_eq!(size_of::<MpcGainsChange>(), 8 + 33 * 8);
        assert_eq!(
            size_of::<InputStatus>(),
            16 + 8 + 8 * wire::DropReason::ALL.len()
        );
        for (size, align) in [
            (size_of::<AircraftMotion>(), align_of::<AircraftMotion>()),
            (
                size_of::<PlatformReference>(),
                align_of::<PlatformReference>(),
            ),
            (size_of::<ActuatorCommand>(), align_of::<ActuatorCommand>()),
            (size_of::<LegFeedback>(), align_of::<LegFeedback>()),
            (size_of::<Telemetry>(), align_of::<Telemetry>()),
            (
                size_of::<OperatorHoldState>(),
                align_of::<OperatorHoldState>(),
            ),
        ] {
            assert_eq!(size % 8, 0);
            assert_eq!(align, 8);
        }
    }

    #[test]
    fn status_codes_round_trip_and_unknown_codes_fail() {
        for status in [
            ControllerStatus::Idle,
            ControllerStatus::Engaging,
            ControllerStatus::Active,
            ControllerStatus::FadingToNeutral,
            ControllerStatus::Fault,
        ] {
            assert_eq!(ControllerStatus::try_from(u32::from(status)), Ok(status));
        }
        let error = ControllerStatus::try_from(5).unwrap_err();
        assert_eq!(error, UnknownStatus(5));
        assert!(error.to_string().contains("status code 5"));
    }

    #[test]
    fn the_monotonic_clock_moves_forward() {
        let first = monotonic_ns();
        let second = monotonic_ns();
        assert!(first > 0 && second >= first);
    }

    #[test]
    fn time_stamps_convert_to_seconds() {
        assert_eq!(seconds_from_nanos(1_500_000_000), 1.5);
    }
}
