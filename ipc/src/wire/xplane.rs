//! X-Plane's two UDP outputs: DATA (the Data Output screen's "Network via UDP"
//! rows) and RREF (dataref subscriptions, the way X-Plane 11 and 12 prefer).
//! docs/sources.md gives the source of every slot, unit and sign used here.
//!
//! Both are little-endian (X-Plane writes the machine's byte order; every machine
//! it runs on is little-endian). Their header is four ASCII letters and a fifth
//! byte that X-Plane versions fill differently (`'@'`, `'*'`, `','`, `'\0'`,
//! `'O'` have been seen), so the fifth byte is not checked.
//!
//! The body-axis specific force comes from X-Plane's g-loads, which are the total
//! non-gravitational force over the weight in X-Plane's aircraft axes (x right,
//! y up, z aft): `f = g [-axial, +side, -normal]` in x forward, y right, z down.
//! At rest `normal` is +1, so `f_z = -g`.

use crate::AircraftMotion;

use super::{DropReason, GRAVITY_MPS2, InputError, MAX_DATAGRAM, drop, validated};

/// Bytes of a DATA record: an `i32` group index and eight `f32` values.
const DATA_RECORD: usize = 36;
/// Data Output group "Mach, VVI, g-load": `[Mach, -, VVI fpm, -, G normal,
/// G axial, G side, -]`.
pub const GROUP_LOADS: i32 = 4;
/// Data Output group "Angular velocities" (see [`DataLayout`]).
pub const GROUP_RATES: i32 = 16;
/// Data Output group "Pitch, roll, & headings": `[pitch, roll, heading true,
/// heading magnetic]` in degrees.
pub const GROUP_ATTITUDE: i32 = 17;

/// How a version of X-Plane fills the "Angular velocities" group (16).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DataLayout {
    /// X-Plane 10 and 11: `[Q, P, R]` in rad/s.
    QprRadians,
    /// X-Plane 12: `[P, Q, R]` in deg/s.
    #[default]
    PqrDegrees,
}

impl DataLayout {
    /// The layout of X-Plane `version` (10, 11 or 12).
    pub fn of_version(version: u32) -> Option<Self> {
        match version {
            10 | 11 => Some(Self::QprRadians),
            12 => Some(Self::PqrDegrees),
            _ => None,
        }
    }

    /// Body rates `[p, q, r]` (rad/s) from the group's slots.
    fn body_rates(self, slots: &[f64; 8]) -> [f64; 3] {
        match self {
            Self::QprRadians => [slots[1], slots[0], slots[2]],
            Self::PqrDegrees => [slots[0], slots[1], slots[2]].map(f64::to_radians),
        }
    }
}

/// What both outputs carry, in X-Plane's units.
struct XplaneSample {
    /// Normal, axial and side load (g).
    loads_g: [f64; 3],
    /// Body rates `[p, q, r]` (rad/s).
    rates_rad_s: [f64; 3],
    /// Pitch, roll and true heading (deg).
    attitude_deg: [f64; 3],
}

impl XplaneSample {
    fn motion(&self, time_ns: u64) -> Result<AircraftMotion, InputError> {
        let [normal, axial, side] = self.loads_g;
        let [pitch, roll, heading] = self.attitude_deg;
        validated(AircraftMotion {
            time_ns,
            specific_force_body_mps2: [-axial, side, -normal].map(|load| load * GRAVITY_MPS2),
            angular_velocity_body_rad_s: self.rates_rad_s,
            attitude_rad: [roll, pitch, heading].map(f64::to_radians),
            ..AircraftMotion::default()
        })
    }
}

fn i32_le(bytes: &[u8], offset: usize) -> i32 {
    i32::from_le_bytes([
        bytes[offset],
        bytes[offset + 1],
        bytes[offset + 2],
        bytes[offset + 3],
    ])
}

fn f32_le(bytes: &[u8], offset: usize) -> f64 {
    f64::from(f32::from_le_bytes([
        bytes[offset],
        bytes[offset + 1],
        bytes[offset + 2],
        bytes[offset + 3],
    ]))
}

/// The records after a 5-byte header `tag` + any byte: at least one, each
/// `record` bytes long (`what` names them in errors); or why there are none.
fn body<'a>(
    bytes: &'a [u8],
    tag: &[u8; 4],
    record: usize,
    what: &str,
) -> Result<&'a [u8], InputError> {
    let name = std::str::from_utf8(tag).unwrap_or("?");
    if bytes.len() > MAX_DATAGRAM {
        return Err(drop(
            DropReason::Oversized,
            format!("{} bytes", bytes.len()),
        ));
    }
    if bytes.len() < 5 {
        return Err(drop(
            DropReason::Truncated,
            format!("{} bytes, no {name} header", bytes.len()),
        ));
    }
    if &bytes[..4] != tag {
        return Err(drop(
            DropReason::BadHeader,
            format!("does not start with {name}"),
        ));
    }
    let records = &bytes[5..];
    if records.is_empty() || !records.len().is_multiple_of(record) {
        return Err(drop(
            DropReason::Truncated,
            format!(
                "{} bytes of {what}, expected a multiple of {record}",
                records.len()
            ),
        ));
    }
    Ok(records)
}

/// Parses an X-Plane DATA datagram in `layout`. Groups 4, 16 and 17 are needed;
/// any others are skipped.
pub fn parse_xplane(
    bytes: &[u8],
    layout: DataLayout,
    time_ns: u64,
) -> Result<AircraftMotion, InputError> {
    let records = body(bytes, b"DATA", DATA_RECORD, "records")?;
    let (mut loads, mut rates, mut attitude) = (None, None, None);
    for record in records.chunks_exact(DATA_RECORD) {
        let slots: [f64; 8] = std::array::from_fn(|slot| f32_le(record, 4 + 4 * slot));
        match i32_le(record, 0) {
            GROUP_LOADS => loads = Some(slots),
            GROUP_RATES => rates = Some(slots),
            GROUP_ATTITUDE => attitude = Some(slots),
            _ => {}
        }
    }
    let (Some(loads), Some(rates), Some(attitude)) = (loads, rates, attitude) else {
        let missing: Vec<String> = [
            (GROUP_LOADS, loads.is_none()),
            (GROUP_RATES, rates.is_none()),
            (GROUP_ATTITUDE, attitude.is_none()),
        ]
        .iter()
        .filter(|(_, missing)| *missing)
        .map(|(group, _)| group.to_string())
        .collect();
        return Err(drop(
            DropReason::MissingData,
            format!(
                "needs DATA groups 4, 16 and 17; group {} missing (tick them in Data Output)",
                missing.join(" and ")
            ),
        ));
    };
    XplaneSample {
        loads_g: [loads[4], loads[5], loads[6]],
        rates_rad_s: layout.body_rates(&rates),
        attitude_deg: [attitude[0], attitude[1], attitude[2]],
    }
    .motion(time_ns)
}

/// Bytes of an RREF subscription request: `"RREF\0"`, `i32` frequency, `i32`
/// index and the NUL-padded dataref path.
pub const RREF_REQUEST_SIZE: usize = 413;
/// Bytes of the dataref path field of a request.
const DATAREF_PATH_SIZE: usize = 400;
/// Bytes of one reply value: `i32` index, `f32` value.
const RREF_PAIR: usize = 8;

/// The datarefs motioncue subscribes to, in index order.
pub const RREF_DATAREFS: [&str; 10] = [
    "sim/flightmodel/forces/g_nrml",
    "sim/flightmodel/forces/g_axil",
    "sim/flightmodel/forces/g_side",
    "sim/flightmodel/position/Prad",
    "sim/flightmodel/position/Qrad",
    "sim/flightmodel/position/Rrad",
    "sim/flightmodel/position/theta",
    "sim/flightmodel/position/phi",
    "sim/flightmodel/position/psi",
    "sim/time/paused",
];

/// Index of `sim/time/paused` in [`RREF_DATAREFS`].
const PAUSED: usize = 9;
/// Every dataref's bit in a frame's mask.
const COMPLETE: u16 = (1 << RREF_DATAREFS.len()) - 1;

/// A dataref path that cannot go into an RREF request.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "dataref `{path}` cannot be requested: expected ASCII without NUL, under {DATAREF_PATH_SIZE} bytes"
)]
pub struct DatarefPathError {
    pub path: String,
}

/// One RREF request: subscribe `index` to `path` at `frequency_hz` values a
/// second, or unsubscribe with 0.
pub fn rref_request(
    frequency_hz: i32,
    index: i32,
    path: &str,
) -> Result<[u8; RREF_REQUEST_SIZE], DatarefPathError> {
    if path.is_empty() || !path.is_ascii() || path.contains('\0') || path.len() >= DATAREF_PATH_SIZE
    {
        return Err(DatarefPathError { path: path.into() });
    }
    let mut request = [0u8; RREF_REQUEST_SIZE];
    request[..4].copy_from_slice(b"RREF");
    request[5..9].copy_from_slice(&frequency_hz.to_le_bytes());
    request[9..13].copy_from_slice(&index.to_le_bytes());
    request[13..13 + path.len()].copy_from_slice(path.as_bytes());
    Ok(request)
}

/// What one RREF reply datagram gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RrefReply {
    /// The motion, when this datagram completed a frame.
    pub motion: Option<AircraftMotion>,
    /// Values for indices this subscription never asked for (not applied).
    pub unrequested: u32,
}

/// motioncue's RREF subscription to [`RREF_DATAREFS`] under indices
/// `index_base..index_base + 10`, and the frames assembled from X-Plane's
/// replies. A reply may hold any of the values and a frame may span datagrams;
/// a frame is complete, and becomes motion, once every dataref has a value newer
/// than the last frame's.
#[derive(Debug, Clone, PartialEq)]
pub struct RrefSubscription {
    index_base: i32,
    values: [f64; RREF_DATAREFS.len()],
    fresh: u16,
}

impl RrefSubscription {
    /// A subscription numbering its datarefs from `index_base` (pick one that an
    /// earlier run on the same port did not use, so its values are not taken).
    pub fn new(index_base: i32) -> Self {
        Self {
            index_base,
            values: [0.0; RREF_DATAREFS.len()],
            fresh: 0,
        }
    }

    /// The request datagrams: every dataref at `frequency_hz`, or unsubscribing
    /// every one with 0.
    pub fn requests(&self, frequency_hz: i32) -> Vec<[u8; RREF_REQUEST_SIZE]> {
        RREF_DATAREFS
            .iter()
            .zip(self.index_base..)
            .filter_map(|(path, index)| rref_request(frequency_hz, index, path).ok())
            .collect()
    }

    /// Takes one reply datagram. Nothing of a datagram that fails is applied;
    /// values for unrequested indices never are.
    pub fn parse(&mut self, bytes: &[u8], time_ns: u64) -> Result<RrefReply, InputError> {
        let pairs = body(bytes, b"RREF", RREF_PAIR, "values")?;
        let mut values = self.values;
        let mut fresh = self.fresh;
        let (mut applied, mut unrequested) = (0, 0);
        for pair in pairs.chunks_exact(RREF_PAIR) {
            let index = i32_le(pair, 0);
            let value = f32_le(pair, 4);
            let Some(slot) = index
                .checked_sub(self.index_base)
                .and_then(|slot| usize::try_from(slot).ok())
                .filter(|slot| *slot < RREF_DATAREFS.len())
            else {
                unrequested += 1;
                continue;
            };
            if !value.is_finite() {
                return Err(drop(
                    DropReason::NonFinite,
                    format!("{} = {value}", RREF_DATAREFS[slot]),
                ));
            }
            values[slot] = value;
            fresh |= 1 << slot;
            applied += 1;
        }
        if applied == 0 {
            return Err(drop(
                DropReason::Unrequested,
                format!("{unrequested} values for indices never requested"),
            ));
        }
        self.values = values;
        if fresh != COMPLETE {
            self.fresh = fresh;
            return Ok(RrefReply {
                motion: None,
                unrequested,
            });
        }
        self.fresh = 0;
        let sample = XplaneSample {
            loads_g: [values[0], values[1], values[2]],
            rates_rad_s: [values[3], values[4], values[5]],
            attitude_deg: [values[6], values[7], values[8]],
        };
        let mut motion = sample.motion(time_ns)?;
        if values[PAUSED] != 0.0 {
            motion.source_state = crate::SourceState::Paused as u32;
        }
        Ok(RrefReply {
            motion: Some(motion),
            unrequested,
        })
    }
}
