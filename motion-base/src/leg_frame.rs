//! Actuator-position frames for DIY rigs: leg lengths or crank-arm angles
//! scaled to counts and
//! framed as binary (header, six values of 8 to 24 bits, terminator) or ASCII
//! text (prefix, six decimal or hex values, separators, suffix), in any leg
//! order and with any leg inverted; and [`LegFrameDriver`], which sends them to
//! a rig over UDP or a serial port.
//!
//! The scaling is explicit: a leg of length `L` on a stroke `[min, max]` is
//! `round((L - min) / (max - min) * full_scale)` counts, clamped to
//! `[0, full_scale]`; an inverted leg sends `full_scale` minus that. A crank
//! arm at angle `a` on `arm_angles_deg = [min, max]` is scaled the same way.

use std::io::Write as _;

use crate::{DriveCommand, DriveFeedback, DriveState, Driver, DriverError};

/// How a frame is written.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "format", rename_all = "snake_case", deny_unknown_fields)]
pub enum FrameFormat {
    /// `header`, then six values of `bits` each in whole bytes (1 byte for 8
    /// bits, 2 for 10 to 16, 3 for 24), then `terminator`.
    Binary {
        header: Vec<u8>,
        big_endian: bool,
        terminator: Vec<u8>,
    },
    /// `prefix`, six counts joined by `separator`, then `suffix`; for example
    /// `"<"`, `","`, `">\n"`. Each count is decimal, or upper-case hex with
    /// `hex = true`, zero-padded to `digits` characters (0: no padding).
    Ascii {
        prefix: String,
        separator: String,
        suffix: String,
        #[serde(default)]
        digits: usize,
        #[serde(default)]
        hex: bool,
    },
}

/// Value widths a frame can carry.
pub const FRAME_BITS: [u8; 5] = [8, 10, 12, 16, 24];

fn sixteen_bits() -> u8 {
    16
}

fn frame_order() -> [u8; 6] {
    [1, 2, 3, 4, 5, 6]
}

/// A DIY rig's frame and scaling. In TOML: `stroke_m` (linear legs) or
/// `arm_angles_deg` (crank arms), `full_scale`, optional
/// `bits` (16), `invert` (none) and `order` (1 to 6), and a `[frame]` table with
/// `format = "binary"` or `"ascii"` and its fields.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegFrameConfig {
    #[serde(rename = "frame")]
    pub format: FrameFormat,
    /// Leg lengths (m) that map to count 0 and to `full_scale`: the stroke.
    #[serde(default)]
    pub stroke_m: Option<[f64; 2]>,
    /// Crank arms: the arm angles (deg, from each arm's zero) that map to
    /// count 0 and to `full_scale`, for example the arms' limits.
    #[serde(default)]
    pub arm_angles_deg: Option<[f64; 2]>,
    /// Counts at the longest leg, for example 4095 for a 12-bit drive.
    pub full_scale: u32,
    /// Bits per value: 8, 10, 12, 16 or 24.
    #[serde(default = "sixteen_bits")]
    pub bits: u8,
    /// Per leg (1 to 6), whether its counts run the other way (`full_scale` at
    /// the shortest leg).
    #[serde(default)]
    pub invert: [bool; 6],
    /// The leg in each position of the frame, 1-based: `[2, 1, 3, 4, 5, 6]`
    /// sends leg 2 first.
    #[serde(default = "frame_order")]
    pub order: [u8; 6],
}

/// A frame config that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LegFrameError {
    #[error("`stroke_m` = {0:?}: expected two finite lengths, shortest first")]
    Stroke([f64; 2]),
    #[error("`arm_angles_deg` = {0:?}: expected two finite angles, smallest first")]
    ArmAngles([f64; 2]),
    #[error(
        "expected exactly one of `stroke_m` (linear legs, m) and `arm_angles_deg` (crank arms, deg): the values at count 0 and at `full_scale`"
    )]
    Scale,
    #[error("`full_scale` = {full_scale}: expected 1 to {largest} for {bits}-bit values")]
    FullScale {
        full_scale: u32,
        bits: u8,
        largest: u32,
    },
    #[error("`bits` = {0}: expected one of 8, 10, 12, 16, 24")]
    Bits(u8),
    #[error("`order` = {0:?}: expected each leg 1 to 6 once")]
    Order([u8; 6]),
    #[error("`frame.digits` = {0}: expected 0 to 10")]
    Digits(usize),
    #[error("{actuator} {leg}: {value} is not finite (a pose out of reach)")]
    NotFinite {
        /// `leg` or `arm`.
        actuator: &'static str,
        leg: usize,
        value: f64,
    },
}

impl LegFrameConfig {
    pub fn validate(&self) -> Result<(), LegFrameError> {
        let increasing = |[low, high]: [f64; 2]| low.is_finite() && high.is_finite() && low < high;
        match (self.stroke_m, self.arm_angles_deg) {
            (Some(stroke), None) if !increasing(stroke) => {
                return Err(LegFrameError::Stroke(stroke));
            }
            (None, Some(angles)) if !increasing(angles) => {
                return Err(LegFrameError::ArmAngles(angles));
            }
            (Some(_), None) | (None, Some(_)) => {}
            _ => return Err(LegFrameError::Scale),
        }
        if !FRAME_BITS.contains(&self.bits) {
            return Err(LegFrameError::Bits(self.bits));
        }
        let largest = (1u32 << self.bits) - 1;
        if self.full_scale == 0 || self.full_scale > largest {
            return Err(LegFrameError::FullScale {
                full_scale: self.full_scale,
                bits: self.bits,
                largest,
            });
        }
        let mut seen = [false; 6];
        for leg in self.order {
            match seen.get_mut(usize::from(leg).wrapping_sub(1)) {
                Some(slot) if !*slot => *slot = true,
                _ => return Err(LegFrameError::Order(self.order)),
            }
        }
        if let FrameFormat::Ascii { digits, .. } = &self.format
            && *digits > 10
        {
            return Err(LegFrameError::Digits(*digits));
        }
        Ok(())
    }

    /// Whether the frames carry crank-arm angles (`arm_angles_deg`) rather
    /// than leg lengths.
    pub fn carries_arm_angles(&self) -> bool {
        self.arm_angles_deg.is_some()
    }

    /// The values at count 0 and at `full_scale`: m for legs, rad for arms.
    fn scale(&self) -> [f64; 2] {
        match (self.stroke_m, self.arm_angles_deg) {
            (Some(stroke), _) => stroke,
            (None, Some([low, high])) => [low.to_radians(), high.to_radians()],
            (None, None) => [0.0, 1.0],
        }
    }

    /// Counts for a leg length (m) or arm angle (rad), clamped to the scale.
    pub fn counts(&self, position: f64) -> u32 {
        let [low, high] = self.scale();
        let fraction = ((position - low) / (high - low)).clamp(0.0, 1.0);
        (fraction * f64::from(self.full_scale)).round() as u32
    }

    /// Appends the frame for six leg lengths (m) or arm angles (rad) to `out`.
    pub fn encode(&self, lengths_m: &[f64; 6], out: &mut Vec<u8>) -> Result<(), LegFrameError> {
        if let Some((leg, value)) = lengths_m
            .iter()
            .enumerate()
            .find(|(_, value)| !value.is_finite())
        {
            return Err(LegFrameError::NotFinite {
                actuator: if self.carries_arm_angles() {
                    "arm"
                } else {
                    "leg"
                },
                leg: leg + 1,
                value: *value,
            });
        }
        let counts = self.order.map(|leg| {
            // A validated order is a permutation of 1..=6; clamped so an
            // unvalidated one cannot index out of bounds.
            let leg = usize::from(leg.clamp(1, 6) - 1);
            let count = self.counts(lengths_m[leg]);
            if self.invert[leg] {
                self.full_scale - count
            } else {
                count
            }
        });
        match &self.format {
            FrameFormat::Binary {
                header,
                big_endian,
                terminator,
            } => {
                out.extend_from_slice(header);
                let width = usize::from(self.bits.div_ceil(8));
                for count in counts {
                    let bytes = count.to_le_bytes();
                    if *big_endian {
                        out.extend(bytes[..width].iter().rev());
                    } else {
                        out.extend_from_slice(&bytes[..width]);
                    }
                }
                out.extend_from_slice(terminator);
            }
            FrameFormat::Ascii {
                prefix,
                separator,
                suffix,
                digits,
                hex,
            } => {
                out.extend_from_slice(prefix.as_bytes());
                for (index, count) in counts.iter().enumerate() {
                    if index > 0 {
                        out.extend_from_slice(separator.as_bytes());
                    }
                    // Writing to a Vec cannot fail; it only grows past its capacity once.
                    let _ = if *hex {
                        write!(out, "{count:0digits$X}")
                    } else {
                        write!(out, "{count:0digits$}")
                    };
                }
                out.extend_from_slice(suffix.as_bytes());
            }
        }
        Ok(())
    }
}

/// Where a DIY rig's frames go.
pub enum FrameLink {
    /// One frame per datagram to `rig`.
    Udp {
        socket: std::net::UdpSocket,
        rig: std::net::SocketAddr,
    },
    /// A serial port (USB adapters, Arduino-style boards).
    Serial(Box<dyn serialport::SerialPort>),
}

impl FrameLink {
    /// A UDP link to `rig`, from loopback for a rig on this machine, else from
    /// every interface (any port).
    pub fn udp(rig: std::net::SocketAddr) -> Result<Self, DriverError> {
        let socket = std::net::UdpSocket::bind(ipc::wire::local_address_for(rig))
            .map_err(|error| DriverError::Io(format!("bind: {error}")))?;
        Ok(Self::Udp { socket, rig })
    }

    /// The serial port at `path`, 8N1 at `baud`.
    pub fn serial(path: &str, baud: u32) -> Result<Self, DriverError> {
        let port = serialport::new(path, baud)
            .timeout(std::time::Duration::from_millis(20))
            .open()
            .map_err(|error| DriverError::Io(format!("cannot open serial port {path}: {error}")))?;
        Ok(Self::Serial(port))
    }

    fn send(&mut self, frame: &[u8]) -> Result<(), DriverError> {
        match self {
            FrameLink::Udp { socket, rig } => match socket.send_to(frame, *rig) {
                Ok(_) => Ok(()),
                // Nobody listening yet: a rig that is off. Keep going.
                Err(error) if error.kind() == std::io::ErrorKind::ConnectionRefused => Ok(()),
                Err(error) => Err(DriverError::Io(format!("send to {rig}: {error}"))),
            },
            FrameLink::Serial(port) => port
                .write_all(frame)
                .map_err(|error| DriverError::Io(format!("serial write: {error}"))),
        }
    }
}

/// A DIY rig driven open loop: each period's leg lengths as one frame. The rig
/// has no handshake, so engaging and parking are immediate; the envelope upstream
/// makes both gradual, and the driver stage only parks at neutral.
pub struct LegFrameDriver {
    config: LegFrameConfig,
    link: FrameLink,
    state: DriveState,
    frame: Vec<u8>,
}

impl LegFrameDriver {
    pub fn new(config: LegFrameConfig, link: FrameLink) -> Result<Self, DriverError> {
        config
            .validate()
            .map_err(|error| DriverError::Fault(error.to_string()))?;
        Ok(Self {
            config,
            link,
            state: DriveState::Idle,
            frame: Vec::with_capacity(256),
        })
    }
}

impl Driver for LegFrameDriver {
    fn engage(&mut self) {
        self.state = DriveState::Engaged;
    }

    fn park(&mut self) {
        if self.state == DriveState::Engaged {
            self.state = DriveState::Parking;
        }
    }

    /// Sends the command's frame unless idle. Open loop, the pose fed back is
    /// the one just sent: the rig holds it until the next frame.
    fn step(&mut self, _now_s: f64, command: &DriveCommand) -> Result<DriveFeedback, DriverError> {
        if self.state == DriveState::Idle {
            return Ok(DriveFeedback {
                state: self.state,
                pose: None,
            });
        }
        self.frame.clear();
        self.config
            .encode(&command.actuator_positions, &mut self.frame)
            .map_err(|error| DriverError::Fault(error.to_string()))?;
        self.link.send(&self.frame)?;
        if self.state == DriveState::Parking {
            self.state = DriveState::Idle;
        }
        Ok(DriveFeedback {
            state: self.state,
            pose: Some(command.pose),
        })
    }
}
