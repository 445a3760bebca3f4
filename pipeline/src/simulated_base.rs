//! Simulated motion bases behind [`motion_base::Driver`], so the driver stage
//! drives them exactly as it drives hardware: [`SimulatedBase`], the paper's
//! controller and the simulated plant as a pose-controlled base (force-driven
//! rigs), and [`ServoBase`], actuators that follow their commanded positions
//! (position-driven rigs).

use controller::Scheme;
use ipc::{ControllerStatus, PlatformReference, nanos_from_seconds};
use motion_base::servo::FirstOrderResponse;
use motion_base::{DriveCommand, DriveFeedback, DriveState, Driver, DriverError};
use platform::{ForwardKinematics, LegVector, Pose, Twist};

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

/// The time constant with which each actuator of [`ServoBase`] follows its
/// command (s): the simulated Moog-style base's (`sim-base`) default.
pub const SERVO_TIME_CONSTANT_S: f64 = 0.05;

/// A simulated position-driven base in actuator space: each arm angle or leg
/// length follows its commanded position as a servo does, through the
/// simulated Moog-style base's first-order response ([`FirstOrderResponse`],
/// time constant [`SERVO_TIME_CONSTANT_S`]) no faster than the actuators' speed
/// limit, and forward kinematics of the positions gives the pose it reports. A
/// command outside the actuators' limits, or not finite, is never taken: the
/// base faults, settles to neutral and reports the fault.
pub struct ServoBase {
    model: platform::PlatformModel,
    response: FirstOrderResponse,
    limits: [[f64; 2]; 6],
    neutral: [f64; 6],
    positions: [f64; 6],
    target: [f64; 6],
    velocities: [f64; 6],
    last_step_s: Option<f64>,
    state: DriveState,
    fault: Option<String>,
    forward: ForwardKinematics,
    pose: Pose,
    twist: Twist,
}

/// Where a [`ServoBase`] is: its actuators and the pose and twist they give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoMotion {
    /// Leg lengths (m) or arm angles (rad).
    pub positions: [f64; 6],
    /// Their rates (m/s or rad/s) over the last step.
    pub velocities: [f64; 6],
    pub pose: Pose,
    /// `J^-1 qdot`: the twist the actuators' rates give.
    pub twist: Twist,
}

impl ServoBase {
    /// At rest at neutral, idle.
    pub fn new(model: &platform::PlatformModel) -> anyhow::Result<Self> {
        let neutral = model
            .actuator_kinematics(&Pose::zeros())
            .map_err(|error| anyhow::anyhow!("{}: at neutral, {error}", model.name()))?
            .positions;
        let neutral = array6(neutral.as_slice());
        Ok(Self {
            model: model.clone(),
            response: FirstOrderResponse {
                time_constant_s: SERVO_TIME_CONSTANT_S,
                rate_limit: Some(model.actuator_speed_limit()),
            },
            limits: model.actuator_limits(),
            neutral,
            positions: neutral,
            target: neutral,
            velocities: [0.0; 6],
            last_step_s: None,
            state: DriveState::Idle,
            fault: None,
            forward: ForwardKinematics::new(),
            pose: Pose::zeros(),
            twist: Twist::zeros(),
        })
    }

    pub fn state(&self) -> DriveState {
        self.state
    }

    pub fn motion(&self) -> ServoMotion {
        ServoMotion {
            positions: self.positions,
            velocities: self.velocities,
            pose: self.pose,
            twist: self.twist,
        }
    }

    /// Why `positions` cannot be taken: the first actuator not finite or
    /// outside its limits.
    fn refusal(&self, positions: &[f64; 6]) -> Option<String> {
        let (unit, scale, what) = if self.model.crank_arms().is_some() {
            ("deg", 180.0 / std::f64::consts::PI, "arm")
        } else {
            ("m", 1.0, "leg")
        };
        positions
            .iter()
            .zip(&self.limits)
            .enumerate()
            .find(|(_, (value, [min, max]))| !(*min..=*max).contains(*value))
            .map(|(index, (value, [min, max]))| {
                format!(
                    "{what} {} commanded to {:.4} {unit}, outside its limits [{:.4}, {:.4}] {unit}: not taken",
                    index + 1,
                    value * scale,
                    min * scale,
                    max * scale
                )
            })
    }
}

impl Driver for ServoBase {
    fn engage(&mut self) {
        if self.state == DriveState::Idle && self.fault.is_none() {
            self.state = DriveState::Engaging;
        }
    }

    fn park(&mut self) {
        if matches!(self.state, DriveState::Engaging | DriveState::Engaged) {
            self.state = DriveState::Parking;
        }
    }

    fn fault(&self) -> Option<String> {
        self.fault.clone()
    }

    fn step(&mut self, now_s: f64, command: &DriveCommand) -> Result<DriveFeedback, DriverError> {
        let dt_s = self.last_step_s.map_or(0.0, |last| (now_s - last).max(0.0));
        self.last_step_s = Some(now_s);
        match self.state {
            DriveState::Engaging => self.state = DriveState::Engaged,
            DriveState::Engaged => match self.refusal(&command.actuator_positions) {
                None => self.target = command.actuator_positions,
                Some(why) => {
                    self.fault = Some(why);
                    self.state = DriveState::Faulted;
                    self.target = self.neutral;
                }
            },
            DriveState::Parking | DriveState::Faulted | DriveState::Idle => {
                self.target = self.neutral;
            }
        }
        let before = self.positions;
        self.response.step(&mut self.positions, &self.target, dt_s);
        for ((velocity, now), before) in
            self.velocities.iter_mut().zip(&self.positions).zip(&before)
        {
            *velocity = if dt_s > 0.0 {
                (now - before) / dt_s
            } else {
                0.0
            };
        }
        let settled = self
            .positions
            .iter()
            .zip(&self.neutral)
            .all(|(position, neutral)| (position - neutral).abs() < 1e-6);
        if matches!(self.state, DriveState::Parking | DriveState::Faulted) && settled {
            self.state = DriveState::Idle;
        }
        let (pose, jacobian) = self
            .forward
            .solve_actuator_positions(&self.model, &LegVector::from(self.positions))
            .map_err(|error| {
                DriverError::Fault(format!("forward kinematics of the actuators: {error}"))
            })?;
        self.pose = pose;
        self.twist = jacobian
            .lu()
            .solve(&LegVector::from(self.velocities))
            .ok_or_else(|| DriverError::Fault("the actuators' Jacobian is singular".into()))?;
        Ok(DriveFeedback {
            state: self.state,
            pose: Some(array6(pose.as_slice())),
        })
    }
}
