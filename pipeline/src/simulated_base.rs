//! The paper's controller and the simulated plant together as a pose-controlled
//! motion base, so the driver stage drives it exactly as it drives hardware.

use controller::Scheme;
use ipc::{ControllerStatus, PlatformReference, nanos_from_seconds};
use motion_base::{DriveCommand, DriveFeedback, DriveState, Driver, DriverError};

use crate::config::LoadedConfig;
use crate::stages::{ControlledPlant, array6};

/// A simulated motion base behind [`motion_base::Driver`]. Each
/// [`Driver::step`] runs the 1 kHz control ticks up to its time, following the
/// commanded pose.
pub struct SimulatedBase {
    controlled: ControlledPlant,
    control_dt_s: f64,
    ticks: u64,
    state: DriveState,
    target: PlatformReference,
    /// The controller's forward kinematics of the legs at its last tick.
    measured_pose: [f64; 6],
}

impl SimulatedBase {
    pub fn new(config: &LoadedConfig, scheme: Scheme) -> anyhow::Result<Self> {
        Ok(Self {
            controlled: ControlledPlant::new(config, scheme, 0.0)?,
            control_dt_s: config.control_period_s(),
            ticks: 0,
            state: DriveState::Idle,
            target: PlatformReference::default(),
            measured_pose: [0.0; 6],
        })
    }
}

impl Driver for SimulatedBase {
    fn engage(&mut self) {
        if self.state == DriveState::Idle {
            self.state = DriveState::Engaging;
        }
    }

    fn park(&mut self) {
        if self.state != DriveState::Idle {
            self.state = DriveState::Parking;
        }
    }

    fn step(&mut self, now_s: f64, command: &DriveCommand) -> Result<DriveFeedback, DriverError> {
        self.target.pose = command.pose;
        self.target.engaged = u32::from(matches!(
            self.state,
            DriveState::Engaging | DriveState::Engaged
        ));
        let fault = |error: crate::stages::StageError| DriverError::Fault(error.to_string());
        while (self.ticks as f64) * self.control_dt_s <= now_s {
            let time_s = self.ticks as f64 * self.control_dt_s;
            self.target.time_ns = nanos_from_seconds(time_s);
            let (_, actuator, control) = self
                .controlled
                .command(time_s, Some(&self.target))
                .map_err(fault)?;
            self.measured_pose = array6(control.measured_pose.as_slice());
            self.controlled.actuate(time_s).map_err(fault)?;
            self.state = match (self.state, ControllerStatus::try_from(actuator.status)) {
                (DriveState::Engaging, Ok(ControllerStatus::Active)) => DriveState::Engaged,
                (DriveState::Parking, Ok(ControllerStatus::Idle)) => DriveState::Idle,
                (state, _) => state,
            };
            self.ticks += 1;
        }
        Ok(DriveFeedback {
            state: self.state,
            pose: Some(self.measured_pose),
        })
    }
}
