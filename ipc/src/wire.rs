//! Parsers for what external simulators send over UDP, into SI [`AircraftMotion`].
//!
//! Every datagram is validated: length, header and version, finite values and
//! plausible ranges. Anything else is an [`InputError`] whose [`DropReason`] is
//! counted by [`DropCounters`]; nothing panics on any input.
//!
//! - X-Plane DATA ([`parse_xplane`]) and RREF ([`RrefSubscription`]): the Data Output rows "Mach, VVI,
//!   g-load" (4), "Angular velocities" (16) and "Pitch, roll, & headings" (17),
//!   or subscriptions to the g-load, body-rate, attitude and pause datarefs.
//! - FlightGear native FDM, FGNetFDM version 24 (big-endian, 408 bytes):
//!   attitude (rad), Euler-angle rates (rad/s, turned into body p, q, r) and
//!   `A_X/Y/Z_pilot` (ft/s^2, specific force at the pilot).
//! - JSBSim's socket CSV output: a `<LABELS>` datagram naming the columns, then one
//!   line of values per datagram.
//! - The native format: `AircraftMotion` as fixed-int bincode.

use crate::AircraftMotion;

mod xplane;
pub use xplane::{
    DataLayout, DatarefPathError, GROUP_ATTITUDE, GROUP_LOADS, GROUP_RATES, RREF_DATAREFS,
    RREF_REQUEST_SIZE, RrefReply, RrefSubscription, parse_xplane, rref_request,
};

const FEET_TO_METRES: f64 = 0.3048;
const GRAVITY_MPS2: f64 = 9.80665;
/// Largest plausible specific force on any axis (m/s^2): 20 g.
const MAX_SPECIFIC_FORCE_MPS2: f64 = 20.0 * GRAVITY_MPS2;
/// Largest plausible body rate (rad/s).
const MAX_RATE_RAD_S: f64 = 20.0;
/// Largest datagram any format here produces.
pub const MAX_DATAGRAM: usize = 4096;

/// Why a datagram was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DropReason {
    Truncated,
    Oversized,
    BadHeader,
    WrongVersion,
    NonFinite,
    OutOfRange,
    MissingData,
    Malformed,
    /// An X-Plane RREF value for an index motioncue did not subscribe to.
    Unrequested,
    /// A datagram from another address than the simulator's.
    UnexpectedSender,
}

impl DropReason {
    /// How many reasons there are: the length of every counter array.
    pub const COUNT: usize = 10;

    pub const ALL: [DropReason; DropReason::COUNT] = [
        DropReason::Truncated,
        DropReason::Oversized,
        DropReason::BadHeader,
        DropReason::WrongVersion,
        DropReason::NonFinite,
        DropReason::OutOfRange,
        DropReason::MissingData,
        DropReason::Malformed,
        DropReason::Unrequested,
        DropReason::UnexpectedSender,
    ];

    pub fn name(self) -> &'static str {
        match self {
            DropReason::Truncated => "truncated",
            DropReason::Oversized => "oversized",
            DropReason::BadHeader => "bad_header",
            DropReason::WrongVersion => "wrong_version",
            DropReason::NonFinite => "non_finite",
            DropReason::OutOfRange => "out_of_range",
            DropReason::MissingData => "missing_data",
            DropReason::Malformed => "malformed",
            DropReason::Unrequested => "unrequested",
            DropReason::UnexpectedSender => "unexpected_sender",
        }
    }
}

/// A dropped datagram: the reason and what exactly was wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("dropped datagram ({}): {detail}", reason.name())]
pub struct InputError {
    pub reason: DropReason,
    pub detail: String,
}

fn drop(reason: DropReason, detail: impl Into<String>) -> InputError {
    InputError {
        reason,
        detail: detail.into(),
    }
}

/// Counts of accepted and dropped datagrams, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DropCounters {
    pub accepted: u64,
    pub dropped: [u64; DropReason::COUNT],
}

impl DropCounters {
    /// Counts one parse result.
    pub fn count<T>(&mut self, result: &Result<T, InputError>) {
        match result {
            Ok(_) => self.accepted += 1,
            Err(error) => self.dropped[error.reason as usize] += 1,
        }
    }

    pub fn dropped_total(&self) -> u64 {
        self.dropped.iter().sum()
    }

    pub fn dropped_for(&self, reason: DropReason) -> u64 {
        self.dropped[reason as usize]
    }
}

/// Checks the SI motion: finite, and within plausible ranges.
fn validated(motion: AircraftMotion) -> Result<AircraftMotion, InputError> {
    let groups: [(&str, &[f64; 3], f64); 4] = [
        (
            "specific force",
            &motion.specific_force_body_mps2,
            MAX_SPECIFIC_FORCE_MPS2,
        ),
        (
            "angular velocity",
            &motion.angular_velocity_body_rad_s,
            MAX_RATE_RAD_S,
        ),
        (
            "angular acceleration",
            &motion.angular_acceleration_body_rad_s2,
            1000.0,
        ),
        ("attitude", &motion.attitude_rad, 4.0 * std::f64::consts::PI),
    ];
    for (name, values, limit) in groups {
        for (axis, value) in values.iter().enumerate() {
            if !value.is_finite() {
                return Err(drop(
                    DropReason::NonFinite,
                    format!("{name}[{axis}] = {value}"),
                ));
            }
            if value.abs() > limit {
                return Err(drop(
                    DropReason::OutOfRange,
                    format!("{name}[{axis}] = {value}, expected at most {limit} in magnitude"),
                ));
            }
        }
    }
    Ok(motion)
}

fn f32_be(bytes: &[u8], offset: usize) -> f64 {
    f64::from(f32::from_be_bytes([
        bytes[offset],
        bytes[offset + 1],
        bytes[offset + 2],
        bytes[offset + 3],
    ]))
}

/// FGNetFDM version this parser reads.
pub const FLIGHTGEAR_VERSION: u32 = 24;
/// FGNetFDM version 24 size with 4 engines, 4 tanks and 3 wheels.
pub const FLIGHTGEAR_SIZE: usize = 408;

/// Where to bind a socket that talks to `peer`: loopback for a peer on this
/// machine, else every interface, so the route to a simulator or motion base
/// on the network picks the address; always an ephemeral port. Whoever binds
/// listens only to `peer`.
pub fn local_address_for(peer: std::net::SocketAddr) -> std::net::SocketAddr {
    use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};
    let ip = match (peer.ip().is_loopback(), peer.is_ipv6()) {
        (true, false) => IpAddr::V4(Ipv4Addr::LOCALHOST),
        (true, true) => IpAddr::V6(Ipv6Addr::LOCALHOST),
        (false, false) => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
        (false, true) => IpAddr::V6(Ipv6Addr::UNSPECIFIED),
    };
    std::net::SocketAddr::new(ip, 0)
}

/// Parses a FlightGear native FDM datagram (FGNetFDM version 24).
pub fn parse_flightgear(bytes: &[u8], time_ns: u64) -> Result<AircraftMotion, InputError> {
    if bytes.len() < FLIGHTGEAR_SIZE {
        if bytes.len() >= 4 {
            let version = u32::from_be_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
            if version != FLIGHTGEAR_VERSION {
                return Err(drop(
                    DropReason::WrongVersion,
                    format!("version {version}, expected 24"),
                ));
            }
        }
        return Err(drop(
            DropReason::Truncated,
            format!("{} bytes, expected 408", bytes.len()),
        ));
    }
    if bytes.len() > FLIGHTGEAR_SIZE {
        return Err(drop(
            DropReason::Oversized,
            format!("{} bytes, expected 408", bytes.len()),
        ));
    }
    let version = u32::from_be_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
    if version != FLIGHTGEAR_VERSION {
        return Err(drop(
            DropReason::WrongVersion,
            format!("version {version}, expected 24"),
        ));
    }
    // After version, padding and three f64 (lon, lat, alt): 22 f32 from byte 32.
    let float = |index: usize| f32_be(bytes, 32 + 4 * index);
    let (phi, theta, psi) = (float(1), float(2), float(3));
    let (phi_dot, theta_dot, psi_dot) = (float(6), float(7), float(8));
    let (sin_phi, cos_phi) = phi.sin_cos();
    let (sin_theta, cos_theta) = theta.sin_cos();
    validated(AircraftMotion {
        time_ns,
        specific_force_body_mps2: [float(17), float(18), float(19)].map(|a| a * FEET_TO_METRES),
        angular_velocity_body_rad_s: [
            phi_dot - psi_dot * sin_theta,
            theta_dot * cos_phi + psi_dot * sin_phi * cos_theta,
            -theta_dot * sin_phi + psi_dot * cos_phi * cos_theta,
        ],
        attitude_rad: [phi, theta, psi],
        ..AircraftMotion::default()
    })
}

/// JSBSim socket CSV: learns the columns from `<LABELS>` and reads data lines.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct JsbsimCsv {
    /// Column of time, the three pilot accelerations, then p, q, r.
    columns: Option<[usize; 7]>,
}

/// Column suffixes the JSBSim output directive must name, in order.
pub const JSBSIM_COLUMNS: [&str; 7] = [
    "time",
    "a-pilot-x-ft_sec2",
    "a-pilot-y-ft_sec2",
    "a-pilot-z-ft_sec2",
    "p-rad_sec",
    "q-rad_sec",
    "r-rad_sec",
];

impl JsbsimCsv {
    pub fn new() -> Self {
        Self::default()
    }

    /// Where the time, the accelerations and p, q, r are, once a header came.
    pub fn columns(&self) -> Option<[usize; 7]> {
        self.columns
    }

    /// Whether `bytes` is a `<LABELS>` header.
    pub fn is_header(bytes: &[u8]) -> bool {
        bytes.trim_ascii_start().starts_with(b"<LABELS>")
    }

    /// A header datagram gives `Ok(None)`; a data line gives the motion.
    pub fn parse(&mut self, bytes: &[u8]) -> Result<Option<AircraftMotion>, InputError> {
        if bytes.len() > MAX_DATAGRAM {
            return Err(drop(
                DropReason::Oversized,
                format!("{} bytes", bytes.len()),
            ));
        }
        let text =
            std::str::from_utf8(bytes).map_err(|_| drop(DropReason::Malformed, "not UTF-8"))?;
        let text = text.trim();
        if let Some(labels) = text.strip_prefix("<LABELS>") {
            let names: Vec<String> = labels
                .split(',')
                // JSBSim writes `_` in property names as spaces in its labels.
                .map(|name| name.trim().to_ascii_lowercase().replace(' ', "_"))
                .filter(|name| !name.is_empty())
                .collect();
            let mut columns = [0usize; 7];
            for (slot, wanted) in JSBSIM_COLUMNS.iter().enumerate() {
                columns[slot] = names
                    .iter()
                    .position(|name| name.ends_with(wanted))
                    .ok_or_else(|| {
                        drop(DropReason::MissingData, format!("labels lack `{wanted}`"))
                    })?;
            }
            self.columns = Some(columns);
            return Ok(None);
        }
        let Some(columns) = self.columns else {
            return Err(drop(
                DropReason::BadHeader,
                "data before the <LABELS> header",
            ));
        };
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        let mut values = [0.0; 7];
        for (slot, &column) in columns.iter().enumerate() {
            let field = fields.get(column).ok_or_else(|| {
                drop(
                    DropReason::Truncated,
                    format!("{} fields, column {column} missing", fields.len()),
                )
            })?;
            values[slot] = field
                .parse::<f64>()
                .map_err(|_| drop(DropReason::Malformed, format!("`{field}` is not a number")))?;
        }
        if !(values[0].is_finite() && values[0] >= 0.0) {
            return Err(drop(
                DropReason::OutOfRange,
                format!("time {} s", values[0]),
            ));
        }
        validated(AircraftMotion {
            time_ns: crate::nanos_from_seconds(values[0]),
            specific_force_body_mps2: [values[1], values[2], values[3]].map(|a| a * FEET_TO_METRES),
            angular_velocity_body_rad_s: [values[4], values[5], values[6]],
            ..AircraftMotion::default()
        })
        .map(Some)
    }
}

fn bincode_config() -> impl bincode::config::Config {
    bincode::config::standard().with_fixed_int_encoding()
}

/// Size of a native datagram.
pub const NATIVE_SIZE: usize = std::mem::size_of::<AircraftMotion>();

/// Encodes the native datagram.
pub fn encode_native(motion: &AircraftMotion) -> Result<Vec<u8>, bincode::error::EncodeError> {
    bincode::serde::encode_to_vec(motion, bincode_config())
}

/// Parses a native datagram: [`NATIVE_SIZE`] bytes, or the
/// [`crate::AIRCRAFT_MOTION_V1_SIZE`] bytes of a sender that predates
/// `source_state` (read as running).
pub fn parse_native(bytes: &[u8]) -> Result<AircraftMotion, InputError> {
    let expected = format!(
        "expected {} or {NATIVE_SIZE}",
        crate::AIRCRAFT_MOTION_V1_SIZE
    );
    if bytes.len() < crate::AIRCRAFT_MOTION_V1_SIZE {
        return Err(drop(
            DropReason::Truncated,
            format!("{} bytes, {expected}", bytes.len()),
        ));
    }
    if bytes.len() > NATIVE_SIZE {
        return Err(drop(
            DropReason::Oversized,
            format!("{} bytes, {expected}", bytes.len()),
        ));
    }
    let completed = crate::complete_v1_motion(bytes);
    let bytes = match &completed {
        Some(completed) => completed.as_slice(),
        None if bytes.len() == NATIVE_SIZE => bytes,
        None => {
            return Err(drop(
                DropReason::Truncated,
                format!("{} bytes, {expected}", bytes.len()),
            ));
        }
    };
    let (motion, _) =
        bincode::serde::decode_from_slice::<AircraftMotion, _>(bytes, bincode_config())
            .map_err(|error| drop(DropReason::Malformed, error.to_string()))?;
    if crate::SourceState::try_from(motion.source_state).is_err() {
        return Err(drop(
            DropReason::Malformed,
            format!(
                "source_state {}, expected 0 (running) or 1 (paused)",
                motion.source_state
            ),
        ));
    }
    validated(motion)
}

/// Tells a paused source from a running one. A sample is paused when its source
/// says so, or when its stream has been frozen for the detector's freeze time:
/// every sample identical to the one before in every value of the motion, or a
/// simulation time that does not advance. The first sample that differs runs
/// again.
#[derive(Debug, Clone, PartialEq)]
pub struct PauseDetector {
    freeze_ns: u64,
    last_values: Option<[u64; 12]>,
    last_sim_time_ns: Option<u64>,
    last_arrived_ns: u64,
    frozen_since_ns: Option<u64>,
}

impl PauseDetector {
    /// A detector that calls a stream frozen for `freeze_s` seconds paused.
    pub fn new(freeze_s: f64) -> Self {
        Self {
            freeze_ns: crate::nanos_from_seconds(freeze_s.max(0.0)),
            last_values: None,
            last_sim_time_ns: None,
            last_arrived_ns: 0,
            frozen_since_ns: None,
        }
    }

    /// Marks `motion` paused when its source already did or its stream froze;
    /// `sim_time_ns` is the simulation time the stream carries, if it carries
    /// one, and `arrived_ns` when the sample arrived.
    pub fn mark(&mut self, motion: &mut AircraftMotion, sim_time_ns: Option<u64>, arrived_ns: u64) {
        let values: [u64; 12] = std::array::from_fn(|index| {
            let vector = match index / 3 {
                0 => &motion.specific_force_body_mps2,
                1 => &motion.angular_velocity_body_rad_s,
                2 => &motion.angular_acceleration_body_rad_s2,
                _ => &motion.attitude_rad,
            };
            vector[index % 3].to_bits()
        });
        let same_values = self.last_values == Some(values);
        let same_time = sim_time_ns.is_some() && sim_time_ns == self.last_sim_time_ns;
        if same_values || same_time {
            self.frozen_since_ns.get_or_insert(self.last_arrived_ns);
        } else {
            self.frozen_since_ns = None;
        }
        self.last_values = Some(values);
        self.last_sim_time_ns = sim_time_ns;
        self.last_arrived_ns = arrived_ns;
        let frozen = self
            .frozen_since_ns
            .is_some_and(|since| arrived_ns.saturating_sub(since) >= self.freeze_ns);
        if frozen {
            motion.source_state = crate::SourceState::Paused as u32;
        }
    }
}
