//! The Moog 6DOF2000E-style ethernet interface (docs/motion-base.md, section
//! "Moog 6DOF2000E-style bases").
//!
//! ```text
//! command (32 bytes, big-endian)  u32 word | f32 roll pitch heave surge yaw lateral | u32 spare
//! status  (40 bytes, big-endian)  u32 faults | u32 io | u32 state word
//!                                 | f32 roll pitch heave surge yaw lateral | u32 spare
//! state word                      bits 0-3 machine state | bits 4-31 other bits
//! ```
//!
//! The machine state is the state word's low 4 bits. A real base sets bits above
//! them too (its command mode and feedback type); they are kept as
//! [`MoogStatus::other_bits`] and shown with every state change and fault, but
//! nothing acts on them.
//!
//! Axes: roll, pitch and yaw are motioncue's (rad); surge is x (m, forward),
//! lateral is y (m, right) and heave is up, `-z` (m), measured from the neutral
//! pose plus a configurable offset (sites differ on where heave 0 is).

use crate::{DriveCommand, DriveFeedback, DriveState, Driver, DriverError};

/// Bytes in a command datagram.
pub const COMMAND_SIZE: usize = 32;
/// Bytes in a status datagram.
pub const STATUS_SIZE: usize = 40;

/// Command words.
pub mod word {
    pub const NEW_POSITION: u32 = 130;
    pub const DOF_MODE: u32 = 170;
    pub const ENGAGE: u32 = 180;
    pub const PARK: u32 = 210;
}

/// The bits of the state word that hold the machine state.
pub const STATE_MASK: u32 = 0x0F;

/// Machine states as the state word's low 4 bits carry them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[repr(u32)]
pub enum MachineState {
    PowerUp = 0,
    Idle = 1,
    Standby = 2,
    Engaged = 3,
    Parking = 7,
    Fault1 = 8,
    Fault2 = 9,
    Fault3 = 10,
    Disabled = 11,
    Inhibited = 12,
}

impl MachineState {
    /// The state for a machine-state code (the state word's low 4 bits), if it is one.
    pub fn from_code(code: u32) -> Option<Self> {
        Some(match code {
            0 => Self::PowerUp,
            1 => Self::Idle,
            2 => Self::Standby,
            3 => Self::Engaged,
            7 => Self::Parking,
            8 => Self::Fault1,
            9 => Self::Fault2,
            10 => Self::Fault3,
            11 => Self::Disabled,
            12 => Self::Inhibited,
            _ => return None,
        })
    }

    pub fn is_fault(self) -> bool {
        matches!(
            self,
            Self::Fault1 | Self::Fault2 | Self::Fault3 | Self::Disabled | Self::Inhibited
        )
    }
}

/// The status datagram's third word as received: the machine state in its low 4
/// bits ([`STATE_MASK`]) and whatever the base reports above them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct StateWord(pub u32);

impl StateWord {
    /// The machine-state code: the low 4 bits.
    pub fn state_code(self) -> u32 {
        self.0 & STATE_MASK
    }

    /// Every bit but the machine state's.
    pub fn other_bits(self) -> u32 {
        self.0 & !STATE_MASK
    }

    /// The machine state its low 4 bits name, or the error naming the word.
    pub fn state(self) -> Result<MachineState, ProtocolError> {
        MachineState::from_code(self.state_code()).ok_or(ProtocolError::UnknownState(self))
    }
}

impl std::fmt::Display for StateWord {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            formatter,
            "status word {:#010x}: state {}, other bits {:#x}",
            self.0,
            self.state_code(),
            self.other_bits()
        )
    }
}

/// The six degrees of freedom in the base's order and axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MoogDof {
    pub roll_rad: f32,
    pub pitch_rad: f32,
    pub heave_m: f32,
    pub surge_m: f32,
    pub yaw_rad: f32,
    pub lateral_m: f32,
}

impl MoogDof {
    /// From a motioncue pose `[x, y, z, roll, pitch, yaw]` relative to neutral.
    pub fn from_pose(pose: &[f64; 6], heave_offset_m: f64) -> Self {
        let [x, y, z, roll, pitch, yaw] = *pose;
        Self {
            roll_rad: roll as f32,
            pitch_rad: pitch as f32,
            heave_m: (-z + heave_offset_m) as f32,
            surge_m: x as f32,
            yaw_rad: yaw as f32,
            lateral_m: y as f32,
        }
    }

    /// Back to a motioncue pose.
    pub fn to_pose(&self, heave_offset_m: f64) -> [f64; 6] {
        [
            f64::from(self.surge_m),
            f64::from(self.lateral_m),
            -(f64::from(self.heave_m) - heave_offset_m),
            f64::from(self.roll_rad),
            f64::from(self.pitch_rad),
            f64::from(self.yaw_rad),
        ]
    }

    /// The values in the base's order: roll, pitch, heave, surge, yaw, lateral.
    pub fn values(&self) -> [f32; 6] {
        [
            self.roll_rad,
            self.pitch_rad,
            self.heave_m,
            self.surge_m,
            self.yaw_rad,
            self.lateral_m,
        ]
    }

    fn from_values(values: [f32; 6]) -> Self {
        let [roll_rad, pitch_rad, heave_m, surge_m, yaw_rad, lateral_m] = values;
        Self {
            roll_rad,
            pitch_rad,
            heave_m,
            surge_m,
            yaw_rad,
            lateral_m,
        }
    }
}

/// A datagram that is not what the protocol says, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    #[error("{what} datagram has {found} bytes, expected {expected}")]
    Length {
        what: &'static str,
        found: usize,
        expected: usize,
    },
    #[error(
        "status word {:#010x}: machine state {} (the low 4 bits) is not a known state; expected \
         0 power-up, 1 idle, 2 standby, 3 engaged, 7 parking, 8-10 fault, 11 disabled or \
         12 inhibited",
        .0.0,
        .0.state_code()
    )]
    UnknownState(StateWord),
    #[error("{what} field {field} is not finite")]
    NotFinite {
        what: &'static str,
        field: &'static str,
    },
}

const FIELDS: [&str; 6] = ["roll", "pitch", "heave", "surge", "yaw", "lateral"];

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

fn dof_at(bytes: &[u8], at: usize, what: &'static str) -> Result<MoogDof, ProtocolError> {
    let mut values = [0.0f32; 6];
    for (index, value) in values.iter_mut().enumerate() {
        *value = f32::from_bits(u32_at(bytes, at + 4 * index));
        if !value.is_finite() {
            return Err(ProtocolError::NotFinite {
                what,
                field: FIELDS[index],
            });
        }
    }
    Ok(MoogDof::from_values(values))
}

fn put_dof(out: &mut [u8], at: usize, dof: &MoogDof) {
    for (index, value) in dof.values().iter().enumerate() {
        out[at + 4 * index..at + 4 * index + 4].copy_from_slice(&value.to_be_bytes());
    }
}

/// A command datagram.
pub fn encode_command(command_word: u32, dof: &MoogDof) -> [u8; COMMAND_SIZE] {
    let mut out = [0u8; COMMAND_SIZE];
    out[..4].copy_from_slice(&command_word.to_be_bytes());
    put_dof(&mut out, 4, dof);
    out
}

/// Reads a command datagram: its word and degrees of freedom.
pub fn decode_command(bytes: &[u8]) -> Result<(u32, MoogDof), ProtocolError> {
    if bytes.len() != COMMAND_SIZE {
        return Err(ProtocolError::Length {
            what: "command",
            found: bytes.len(),
            expected: COMMAND_SIZE,
        });
    }
    Ok((u32_at(bytes, 0), dof_at(bytes, 4, "command")?))
}

/// A status reply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoogStatus {
    /// Fault bits; 0 is healthy.
    pub faults: u32,
    /// Discrete inputs and outputs.
    pub io: u32,
    /// The machine state: the state word's low 4 bits.
    pub state: MachineState,
    /// The state word's other bits, as received, with the low 4 bits clear. A
    /// real base reports its command mode and feedback type here.
    pub other_bits: u32,
    /// The base's measured degrees of freedom.
    pub feedback: MoogDof,
}

impl MoogStatus {
    /// The state word: the machine state in the low 4 bits, the other bits above.
    pub fn state_word(&self) -> StateWord {
        StateWord((self.other_bits & !STATE_MASK) | self.state as u32)
    }
}

pub fn encode_status(status: &MoogStatus) -> [u8; STATUS_SIZE] {
    let mut out = [0u8; STATUS_SIZE];
    out[..4].copy_from_slice(&status.faults.to_be_bytes());
    out[4..8].copy_from_slice(&status.io.to_be_bytes());
    out[8..12].copy_from_slice(&status.state_word().0.to_be_bytes());
    put_dof(&mut out, 12, &status.feedback);
    out
}

pub fn decode_status(bytes: &[u8]) -> Result<MoogStatus, ProtocolError> {
    if bytes.len() != STATUS_SIZE {
        return Err(ProtocolError::Length {
            what: "status",
            found: bytes.len(),
            expected: STATUS_SIZE,
        });
    }
    let word = StateWord(u32_at(bytes, 8));
    Ok(MoogStatus {
        faults: u32_at(bytes, 0),
        io: u32_at(bytes, 4),
        state: word.state()?,
        other_bits: word.other_bits(),
        feedback: dof_at(bytes, 12, "status")?,
    })
}

/// Bridge settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// Command rate (Hz).
    pub rate_hz: f64,
    /// No status for this long is a fault (s).
    pub status_timeout_s: f64,
    /// Longest wait for the engaged state (s); real bases have been seen to take 11 s.
    pub engage_timeout_s: f64,
    /// Added to heave (m): where the base's heave 0 is relative to neutral.
    pub heave_offset_m: f64,
}

/// A bridge setting out of range: the key, its value and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`moog.{key}` = {value}: expected {expected}")]
pub struct BridgeConfigError {
    pub key: &'static str,
    pub value: f64,
    pub expected: &'static str,
}

impl BridgeConfig {
    pub fn validate(&self) -> Result<(), BridgeConfigError> {
        let checks = [
            ("rate_hz", self.rate_hz, 1.0, 1000.0, "1 to 1000 Hz"),
            (
                "status_timeout_s",
                self.status_timeout_s,
                0.01,
                10.0,
                "0.01 to 10 s",
            ),
            (
                "engage_timeout_s",
                self.engage_timeout_s,
                0.1,
                600.0,
                "0.1 to 600 s",
            ),
            (
                "heave_offset_m",
                self.heave_offset_m,
                -5.0,
                5.0,
                "-5 to 5 m",
            ),
        ];
        for (key, value, min, max, expected) in checks {
            if !(value.is_finite() && (min..=max).contains(&value)) {
                return Err(BridgeConfigError {
                    key,
                    value,
                    expected,
                });
            }
        }
        Ok(())
    }
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            rate_hz: 60.0,
            status_timeout_s: 0.25,
            engage_timeout_s: 20.0,
            heave_offset_m: 0.0,
        }
    }
}

/// Why the bridge stopped following commands.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum BridgeFault {
    /// No status reply for this long (s).
    StatusTimeout(f64),
    /// The base reported these fault bits, in a status with this state word.
    FaultBits { bits: u32, word: StateWord },
    /// The base went to a fault state (codes 8 to 12), with this state word.
    MachineFault {
        state: MachineState,
        word: StateWord,
    },
    /// The base did not reach the engaged state within this many seconds; the
    /// last state word it sent, if any.
    EngageTimeout {
        timeout_s: f64,
        last: Option<StateWord>,
    },
}

impl std::fmt::Display for BridgeFault {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BridgeFault::StatusTimeout(s) => write!(formatter, "no status reply for {s:.3} s"),
            BridgeFault::FaultBits { bits, word } => {
                write!(formatter, "fault bits {bits:#010x} ({word})")
            }
            BridgeFault::MachineFault { state, word } => {
                write!(formatter, "machine state {state:?} ({word})")
            }
            BridgeFault::EngageTimeout { timeout_s, last } => {
                write!(formatter, "the base did not engage within {timeout_s} s")?;
                match last {
                    Some(word) => write!(formatter, " (last {word})"),
                    None => write!(formatter, " (no status reply)"),
                }
            }
        }
    }
}

/// The bridge's sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum BridgePhase {
    /// Waiting for an engage request.
    Idle,
    /// Sending DOF_MODE.
    SettingMode,
    /// Sending ENGAGE until the base reports engaged.
    Engaging,
    /// Streaming NEW_POSITION.
    Engaged,
    /// Sending PARK until the base reports idle.
    Parking,
}

/// The engage, stream and park sequence, sans I/O: feed it status replies and
/// call [`MoogBridge::tick`] at the command rate for the datagram to send.
#[derive(Debug, Clone)]
pub struct MoogBridge {
    config: BridgeConfig,
    phase: BridgePhase,
    phase_since_s: f64,
    engage_requested: bool,
    park_requested: bool,
    last_status: Option<(f64, MoogStatus)>,
    started_s: Option<f64>,
    fault: Option<BridgeFault>,
    transitions: Vec<(f64, BridgePhase)>,
    /// Send PARK from the first tick, whatever the base's state.
    taking_over: bool,
}

impl MoogBridge {
    pub fn new(config: BridgeConfig) -> Self {
        Self {
            config,
            phase: BridgePhase::Idle,
            phase_since_s: 0.0,
            engage_requested: false,
            park_requested: false,
            last_status: None,
            started_s: None,
            fault: None,
            transitions: Vec::new(),
            taking_over: false,
        }
    }

    pub fn config(&self) -> &BridgeConfig {
        &self.config
    }

    pub fn phase(&self) -> BridgePhase {
        self.phase
    }

    /// The fault that made the bridge park, if any.
    pub fn fault(&self) -> Option<&BridgeFault> {
        self.fault.as_ref()
    }

    /// Every phase change with its time.
    pub fn transitions(&self) -> &[(f64, BridgePhase)] {
        &self.transitions
    }

    pub fn last_status(&self) -> Option<&MoogStatus> {
        self.last_status.as_ref().map(|(_, status)| status)
    }

    /// Asks for engagement (ignored after a fault).
    pub fn request_engage(&mut self) {
        self.engage_requested = true;
        self.park_requested = false;
    }

    pub fn request_park(&mut self) {
        self.park_requested = true;
        self.engage_requested = false;
    }

    /// For a bridge started after the one driving the base died, with the base
    /// in whatever state it was left: sends PARK from the first tick and
    /// until the base reports idle (or faulted and settled).
    pub fn take_over_and_park(&mut self) {
        self.request_park();
        self.taking_over = true;
    }

    /// A status reply received at `now_s`.
    pub fn on_status(&mut self, now_s: f64, status: MoogStatus) {
        self.last_status = Some((now_s, status));
        if self.fault.is_none() {
            let word = status.state_word();
            if status.faults != 0 {
                self.fault = Some(BridgeFault::FaultBits {
                    bits: status.faults,
                    word,
                });
            } else if status.state.is_fault() {
                self.fault = Some(BridgeFault::MachineFault {
                    state: status.state,
                    word,
                });
            }
        }
    }

    fn enter(&mut self, now_s: f64, phase: BridgePhase) {
        if phase != self.phase {
            self.phase = phase;
            self.phase_since_s = now_s;
            self.transitions.push((now_s, phase));
        }
    }

    /// The datagram to send at `now_s` with `setpoint` (a motioncue pose), or none.
    pub fn tick(&mut self, now_s: f64, setpoint: &[f64; 6]) -> Option<[u8; COMMAND_SIZE]> {
        let started_s = *self.started_s.get_or_insert(now_s);
        let state = self.last_status.map(|(_, status)| status.state);
        // A silent base is a fault once the bridge is talking to it.
        if self.phase != BridgePhase::Idle && self.fault.is_none() {
            let heard_s = self.last_status.map_or(started_s, |(at, _)| at);
            let silent_s = now_s - heard_s;
            if silent_s > self.config.status_timeout_s
                && now_s - self.phase_since_s > self.config.status_timeout_s
            {
                self.fault = Some(BridgeFault::StatusTimeout(silent_s));
            }
        }
        if self.fault.is_some() && self.phase != BridgePhase::Idle {
            self.park_requested = true;
            self.engage_requested = false;
        }
        let neutral = MoogDof::from_pose(&[0.0; 6], self.config.heave_offset_m);
        match self.phase {
            BridgePhase::Idle if self.taking_over => {
                self.taking_over = false;
                self.enter(now_s, BridgePhase::Parking);
                Some(encode_command(word::PARK, &neutral))
            }
            BridgePhase::Idle => {
                if self.engage_requested && self.fault.is_none() {
                    self.enter(now_s, BridgePhase::SettingMode);
                    return Some(encode_command(word::DOF_MODE, &neutral));
                }
                None
            }
            _ if self.park_requested => {
                if self.phase == BridgePhase::Parking
                    && self.base_parked()
                    && now_s > self.phase_since_s
                {
                    self.enter(now_s, BridgePhase::Idle);
                    self.park_requested = false;
                    return None;
                }
                self.enter(now_s, BridgePhase::Parking);
                Some(encode_command(word::PARK, &neutral))
            }
            BridgePhase::SettingMode => {
                self.enter(now_s, BridgePhase::Engaging);
                Some(encode_command(word::ENGAGE, &neutral))
            }
            BridgePhase::Engaging => {
                if matches!(state, Some(MachineState::Engaged)) {
                    self.enter(now_s, BridgePhase::Engaged);
                    return Some(encode_command(
                        word::NEW_POSITION,
                        &MoogDof::from_pose(setpoint, self.config.heave_offset_m),
                    ));
                }
                if now_s - self.phase_since_s > self.config.engage_timeout_s {
                    self.fault = Some(BridgeFault::EngageTimeout {
                        timeout_s: self.config.engage_timeout_s,
                        last: self.last_status().map(MoogStatus::state_word),
                    });
                    self.enter(now_s, BridgePhase::Parking);
                    return Some(encode_command(word::PARK, &neutral));
                }
                Some(encode_command(word::ENGAGE, &neutral))
            }
            BridgePhase::Engaged => Some(encode_command(
                word::NEW_POSITION,
                &MoogDof::from_pose(setpoint, self.config.heave_offset_m),
            )),
            BridgePhase::Parking => {
                // A park that was cancelled by a new engage request waits for idle first.
                if self.base_parked() {
                    self.enter(now_s, BridgePhase::Idle);
                    return None;
                }
                Some(encode_command(word::PARK, &neutral))
            }
        }
    }

    /// Idle, or faulted and settled at its park position.
    fn base_parked(&self) -> bool {
        match self.last_status {
            Some((_, status)) if status.state == MachineState::Idle => true,
            Some((_, status)) if status.state.is_fault() => {
                let settled = |value: f32| value.abs() < 1e-3;
                let dof = status.feedback;
                [
                    dof.roll_rad,
                    dof.pitch_rad,
                    dof.surge_m,
                    dof.yaw_rad,
                    dof.lateral_m,
                ]
                .into_iter()
                .all(settled)
                    && (f64::from(dof.heave_m) - self.config.heave_offset_m).abs() < 1e-3
            }
            _ => false,
        }
    }

    /// The phase as a [`DriveState`].
    pub fn drive_state(&self) -> DriveState {
        match (self.phase, self.fault.is_some()) {
            (BridgePhase::Idle, _) => DriveState::Idle,
            (_, true) => DriveState::Faulted,
            (BridgePhase::SettingMode | BridgePhase::Engaging, false) => DriveState::Engaging,
            (BridgePhase::Engaged, false) => DriveState::Engaged,
            (BridgePhase::Parking, false) => DriveState::Parking,
        }
    }
}

/// A Moog-style base over UDP: the bridge plus a non-blocking socket.
pub struct MoogUdpDriver {
    bridge: MoogBridge,
    socket: std::net::UdpSocket,
    base: std::net::SocketAddr,
    /// Datagrams from the base that were not a valid status, by count.
    pub bad_replies: u64,
    /// Bad replies since the last valid status, and why the last was refused:
    /// a base that only sends what motioncue refuses looks silent, and the fault
    /// report says why.
    refused: Option<(u64, String)>,
}

impl MoogUdpDriver {
    /// Binds a local socket for talking to the base at `base` (loopback for a base
    /// on this machine, else every interface; any port), unless `local` says
    /// where. Only datagrams from `base` are read as its replies.
    pub fn new(
        config: BridgeConfig,
        base: std::net::SocketAddr,
        local: Option<std::net::SocketAddr>,
    ) -> Result<Self, DriverError> {
        let local = local.unwrap_or_else(|| ipc::wire::local_address_for(base));
        let socket = std::net::UdpSocket::bind(local)
            .map_err(|e| DriverError::Io(format!("bind {local}: {e}")))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| DriverError::Io(e.to_string()))?;
        Ok(Self {
            bridge: MoogBridge::new(config),
            socket,
            base,
            bad_replies: 0,
            refused: None,
        })
    }

    pub fn bridge(&self) -> &MoogBridge {
        &self.bridge
    }

    /// Parks a base another driver left in an unknown state
    /// ([`MoogBridge::take_over_and_park`]).
    pub fn take_over_and_park(&mut self) {
        self.bridge.take_over_and_park();
    }

    fn refuse(&mut self, why: String) {
        self.bad_replies += 1;
        let count = self.refused.as_ref().map_or(0, |(count, _)| *count);
        self.refused = Some((count + 1, why));
    }
}

impl Driver for MoogUdpDriver {
    fn engage(&mut self) {
        self.bridge.request_engage();
    }

    fn park(&mut self) {
        self.bridge.request_park();
    }

    fn step(&mut self, now_s: f64, command: &DriveCommand) -> Result<DriveFeedback, DriverError> {
        let mut buffer = [0u8; 64];
        loop {
            match self.socket.recv_from(&mut buffer) {
                Ok((length, from)) if from == self.base => match decode_status(&buffer[..length]) {
                    Ok(status) => {
                        self.bridge.on_status(now_s, status);
                        self.refused = None;
                    }
                    Err(error) => self.refuse(error.to_string()),
                },
                Ok((_, from)) => self.refuse(format!("a datagram from {from}, not the base")),
                Err(error) if error.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(error) if error.kind() == std::io::ErrorKind::Interrupted => continue,
                // A refused send shows up here on Linux: the base is not listening.
                Err(error) if error.kind() == std::io::ErrorKind::ConnectionRefused => break,
                Err(error) => return Err(DriverError::Io(error.to_string())),
            }
        }
        if let Some(datagram) = self.bridge.tick(now_s, &command.pose) {
            match self.socket.send_to(&datagram, self.base) {
                Ok(_) => {}
                Err(error) if error.kind() == std::io::ErrorKind::ConnectionRefused => {}
                Err(error) => {
                    return Err(DriverError::Io(format!("send to {}: {error}", self.base)));
                }
            }
        }
        let heave_offset_m = self.bridge.config().heave_offset_m;
        Ok(DriveFeedback {
            state: self.bridge.drive_state(),
            pose: self
                .bridge
                .last_status()
                .map(|status| status.feedback.to_pose(heave_offset_m)),
        })
    }

    fn fault(&self) -> Option<String> {
        let fault = self.bridge.fault()?;
        Some(match (&self.refused, fault) {
            (
                Some((count, why)),
                BridgeFault::StatusTimeout(_) | BridgeFault::EngageTimeout { .. },
            ) => format!(
                "{fault}; {count} replies refused since the last valid status, the last: {why}"
            ),
            _ => fault.to_string(),
        })
    }

    fn base_status(&self) -> Option<String> {
        self.bridge
            .last_status()
            .map(|status| status.state_word().to_string())
    }
}
