//! A simulated Moog-style motion base: the machine-state sequence, a first-order
//! response of each degree of freedom, an envelope fault and a watchdog. Sans
//! I/O: feed it command datagrams, step it, and read its status datagram.

use crate::moog::{
    COMMAND_SIZE, MachineState, MoogDof, MoogStatus, ProtocolError, STATE_MASK, decode_command,
    encode_status, word,
};
use crate::servo::FirstOrderResponse;

/// The port `motioncue sim-base` listens on unless told otherwise: above 1023,
/// so a normal user can bind it.
pub const DEFAULT_PORT: u16 = 10991;

/// Fault bit: a commanded degree of freedom outside the envelope.
pub const FAULT_ENVELOPE: u32 = 1 << 0;
/// Fault bit: commands stopped while engaged.
pub const FAULT_WATCHDOG: u32 = 1 << 1;
/// Fault bit: a datagram that is not a command.
pub const FAULT_BAD_COMMAND: u32 = 1 << 2;

/// Simulated base settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimBaseConfig {
    /// Time constant of each degree of freedom's response (s).
    pub time_constant_s: f64,
    /// Largest |value| per degree of freedom, in the base's order (roll, pitch,
    /// heave, surge, yaw, lateral; rad and m). Beyond it: envelope fault.
    pub envelope: [f64; 6],
    /// Time from ENGAGE to the engaged state (s): the rise from park.
    pub engage_time_s: f64,
    /// Engaged without a command for this long is a watchdog fault (s).
    pub watchdog_s: f64,
    /// Bits above the machine state in every state word (the low 4 bits are
    /// ignored), as a real base reports its command mode and feedback type there.
    pub other_state_bits: u32,
}

impl Default for SimBaseConfig {
    fn default() -> Self {
        Self {
            time_constant_s: 0.05,
            envelope: [0.35, 0.35, 0.25, 0.3, 0.5, 0.3],
            engage_time_s: 1.0,
            watchdog_s: 0.5,
            other_state_bits: 0,
        }
    }
}

/// The simulated base.
#[derive(Debug, Clone)]
pub struct SimBase {
    config: SimBaseConfig,
    state: MachineState,
    dof_mode: bool,
    position: [f64; 6],
    target: [f64; 6],
    faults: u32,
    engage_started_s: f64,
    last_command_s: f64,
    commands: u64,
}

impl SimBase {
    pub fn new(config: SimBaseConfig) -> Self {
        Self {
            config,
            state: MachineState::Idle,
            dof_mode: false,
            position: [0.0; 6],
            target: [0.0; 6],
            faults: 0,
            engage_started_s: 0.0,
            last_command_s: 0.0,
            commands: 0,
        }
    }

    pub fn state(&self) -> MachineState {
        self.state
    }

    pub fn faults(&self) -> u32 {
        self.faults
    }

    /// Degrees of freedom now, in the base's order.
    pub fn position(&self) -> [f64; 6] {
        self.position
    }

    /// Command datagrams accepted.
    pub fn commands(&self) -> u64 {
        self.commands
    }

    fn fault(&mut self, bit: u32) {
        self.faults |= bit;
        self.state = MachineState::Fault1;
        // A faulted base settles to its park position on its own.
        self.target = [0.0; 6];
    }

    /// A datagram received at `now_s`.
    pub fn on_datagram(&mut self, now_s: f64, bytes: &[u8]) -> Result<(), ProtocolError> {
        let (command_word, dof) = match decode_command(bytes) {
            Ok(command) => command,
            Err(error) => {
                if bytes.len() != COMMAND_SIZE {
                    self.fault(FAULT_BAD_COMMAND);
                }
                return Err(error);
            }
        };
        self.commands += 1;
        self.last_command_s = now_s;
        match (command_word, self.state) {
            (word::DOF_MODE, MachineState::Idle) => self.dof_mode = true,
            (word::ENGAGE, MachineState::Idle) if self.dof_mode => {
                self.state = MachineState::Standby;
                self.engage_started_s = now_s;
            }
            (word::NEW_POSITION, MachineState::Engaged) => {
                let values = dof.values().map(f64::from);
                if values
                    .iter()
                    .zip(&self.config.envelope)
                    .any(|(value, limit)| value.abs() > *limit)
                {
                    self.fault(FAULT_ENVELOPE);
                } else {
                    self.target = values;
                }
            }
            (word::PARK, MachineState::Engaged | MachineState::Standby) => {
                self.state = MachineState::Parking;
                self.target = [0.0; 6];
            }
            // Anything else is ignored, as a real base ignores out-of-sequence words.
            _ => {}
        }
        Ok(())
    }

    /// Advances the model by `dt_s` to `now_s`.
    pub fn step(&mut self, now_s: f64, dt_s: f64) {
        if self.state == MachineState::Engaged
            && now_s - self.last_command_s > self.config.watchdog_s
        {
            self.fault(FAULT_WATCHDOG);
        }
        if self.state == MachineState::Standby
            && now_s - self.engage_started_s >= self.config.engage_time_s
        {
            self.state = MachineState::Engaged;
        }
        let response = FirstOrderResponse {
            time_constant_s: self.config.time_constant_s,
            rate_limit: None,
        };
        response.step(&mut self.position, &self.target, dt_s);
        let settled = self.position.iter().all(|value| value.abs() < 1e-4);
        if self.state == MachineState::Parking && settled {
            self.state = MachineState::Idle;
            self.dof_mode = false;
        }
    }

    /// The status reply.
    pub fn status(&self) -> MoogStatus {
        let p = self.position.map(|value| value as f32);
        MoogStatus {
            faults: self.faults,
            io: 0,
            state: self.state,
            other_bits: self.config.other_state_bits & !STATE_MASK,
            feedback: MoogDof {
                roll_rad: p[0],
                pitch_rad: p[1],
                heave_m: p[2],
                surge_m: p[3],
                yaw_rad: p[4],
                lateral_m: p[5],
            },
        }
    }

    pub fn status_datagram(&self) -> [u8; crate::moog::STATUS_SIZE] {
        encode_status(&self.status())
    }
}
