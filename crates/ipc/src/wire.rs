//! Parsers for what external simulators send over UDP, into SI [`AircraftMotion`].
//!
//! Every datagram is validated: length, header and version, finite values and
//! plausible ranges. Anything else is an [`InputError`] whose [`DropReason`] is
//! counted by [`DropCounters`]; nothing panics on any input.
//!
//! - X-Plane DATA (little-endian): `"DATA"`, one byte, then 36-byte records
//!   `{i32 group, f32[8]}`. Group 4 (g-loads: normal, axial, side in g), group 16
//!   (angular velocities Q, P, R in rad/s) and group 17 (pitch, roll, heading in
//!   degrees) are needed; others are ignored.
//! - FlightGear native FDM, FGNetFDM version 24 (big-endian, 408 bytes):
//!   attitude (rad), Euler-angle rates (rad/s, turned into body p, q, r) and
//!   `A_X/Y/Z_pilot` (ft/s^2, specific force at the pilot).
//! - JSBSim's socket CSV output: a `<LABELS>` datagram naming the columns, then one
//!   line of values per datagram.
//! - The native format: `AircraftMotion` as fixed-int bincode.

use crate::AircraftMotion;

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
}

impl DropReason {
    pub const ALL: [DropReason; 8] = [
        DropReason::Truncated,
        DropReason::Oversized,
        DropReason::BadHeader,
        DropReason::WrongVersion,
        DropReason::NonFinite,
        DropReason::OutOfRange,
        DropReason::MissingData,
        DropReason::Malformed,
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
    pub dropped: [u64; 8],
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

fn f32_le(bytes: &[u8], offset: usize) -> f64 {
    f64::from(f32::from_le_bytes([
        bytes[offset],
        bytes[offset + 1],
        bytes[offset + 2],
        bytes[offset + 3],
    ]))
}

fn f32_be(bytes: &[u8], offset: usize) -> f64 {
    f64::from(f32::from_be_bytes([
        bytes[offset],
        bytes[offset + 1],
        bytes[offset + 2],
        bytes[offset + 3],
    ]))
}

/// Parses an X-Plane DATA datagram.
pub fn parse_xplane(bytes: &[u8], time_ns: u64) -> Result<AircraftMotion, InputError> {
    const RECORD: usize = 36;
    if bytes.len() > MAX_DATAGRAM {
        return Err(drop(
            DropReason::Oversized,
            format!("{} bytes", bytes.len()),
        ));
    }
    if bytes.len() < 5 {
        return Err(drop(
            DropReason::Truncated,
            format!("{} bytes, no DATA header", bytes.len()),
        ));
    }
    if &bytes[..4] != b"DATA" {
        return Err(drop(DropReason::BadHeader, "does not start with DATA"));
    }
    let body = &bytes[5..];
    if body.is_empty() || !body.len().is_multiple_of(RECORD) {
        return Err(drop(
            DropReason::Truncated,
            format!("{} bytes of records, expected a multiple of 36", body.len()),
        ));
    }
    let (mut loads, mut rates, mut attitude) = (None, None, None);
    for record in body.chunks_exact(RECORD) {
        let group = i32::from_le_bytes([record[0], record[1], record[2], record[3]]);
        let values: [f64; 8] = std::array::from_fn(|i| f32_le(record, 4 + 4 * i));
        match group {
            4 => loads = Some(values),
            16 => rates = Some(values),
            17 => attitude = Some(values),
            _ => {}
        }
    }
    let (Some(loads), Some(rates), Some(attitude)) = (loads, rates, attitude) else {
        return Err(drop(
            DropReason::MissingData,
            "needs DATA groups 4, 16 and 17",
        ));
    };
    // Group 4: Mach, VVI, G normal, G axial, G side. Normal load is +1 at rest (up);
    // body z is down, so the specific force is -G_normal g.
    // Group 16: Q, P, R (rad/s). Group 17: pitch, roll, heading (deg).
    validated(AircraftMotion {
        sequence: 0,
        origin_ns: 0,
        time_ns,
        specific_force_body_mps2: [
            loads[3] * GRAVITY_MPS2,
            loads[4] * GRAVITY_MPS2,
            -loads[2] * GRAVITY_MPS2,
        ],
        angular_velocity_body_rad_s: [rates[1], rates[0], rates[2]],
        angular_acceleration_body_rad_s2: [0.0; 3],
        attitude_rad: [
            attitude[1].to_radians(),
            attitude[0].to_radians(),
            attitude[2].to_radians(),
        ],
    })
}

/// FGNetFDM version this parser reads.
pub const FLIGHTGEAR_VERSION: u32 = 24;
/// FGNetFDM version 24 size with 4 engines, 4 tanks and 3 wheels.
pub const FLIGHTGEAR_SIZE: usize = 408;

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
        sequence: 0,
        origin_ns: 0,
        time_ns,
        specific_force_body_mps2: [float(17), float(18), float(19)].map(|a| a * FEET_TO_METRES),
        angular_velocity_body_rad_s: [
            phi_dot - psi_dot * sin_theta,
            theta_dot * cos_phi + psi_dot * sin_phi * cos_theta,
            -theta_dot * sin_phi + psi_dot * cos_phi * cos_theta,
        ],
        angular_acceleration_body_rad_s2: [0.0; 3],
        attitude_rad: [phi, theta, psi],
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
            sequence: 0,
            origin_ns: 0,
            time_ns: crate::nanos_from_seconds(values[0]),
            specific_force_body_mps2: [values[1], values[2], values[3]].map(|a| a * FEET_TO_METRES),
            angular_velocity_body_rad_s: [values[4], values[5], values[6]],
            angular_acceleration_body_rad_s2: [0.0; 3],
            attitude_rad: [0.0; 3],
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

/// Parses a native datagram.
pub fn parse_native(bytes: &[u8]) -> Result<AircraftMotion, InputError> {
    if bytes.len() < NATIVE_SIZE {
        return Err(drop(
            DropReason::Truncated,
            format!("{} bytes, expected {NATIVE_SIZE}", bytes.len()),
        ));
    }
    if bytes.len() > NATIVE_SIZE {
        return Err(drop(
            DropReason::Oversized,
            format!("{} bytes, expected {NATIVE_SIZE}", bytes.len()),
        ));
    }
    let (motion, _) =
        bincode::serde::decode_from_slice::<AircraftMotion, _>(bytes, bincode_config())
            .map_err(|error| drop(DropReason::Malformed, error.to_string()))?;
    validated(motion)
}
