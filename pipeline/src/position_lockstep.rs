//! Cueing and a simulated position-driven base in one process on the control
//! clock, for rigs the force controller does not drive (crank arms, linear
//! legs without a payload or force limit): what `fly` runs on them.
//!
//! Each tick the newest reference, extrapolated along its twist, goes through
//! the `[envelope]` and the actuator-space limits ([`DriveLimits`]) as it does
//! under `serve --leg-frame`; the model's inverse
//! kinematics turns the pose into leg lengths or arm angles, which
//! [`ServoBase`] takes only inside the actuators' limits; forward kinematics
//! of where its actuators are gives the achieved pose. On a lost input or a
//! park the target is neutral, which the envelope fades to.

use cueing::perception::MotionSample;
use cueing::{AircraftInput, CueInput, CueOutput, head_motion};
use ipc::seconds_from_nanos;
use motion_base::{DriveState, Driver, DriverError};
use platform::{LegVector, PlatformModel, Pose, TaskTrajectory, Twist};

use crate::clock::Stop;
use crate::config::LoadedConfig;
use crate::lockstep::{Lockstep, LockstepCueing};
use crate::serve::{DriveLimits, drive_command};
use crate::simulated_base::ServoBase;
use crate::stages::{CueingStage, EXTRAPOLATE_S, StageError, extrapolate};

/// One washout step's record of a position-driven run.
pub struct PositionRecord {
    pub time_s: f64,
    /// The aircraft's motion (at rest while paused or lost).
    pub aircraft: CueInput,
    pub cue: CueOutput,
    /// The pose sent to the base: the reference through the envelope and the
    /// actuator-space limits.
    pub commanded_pose: Pose,
    /// Its leg lengths (m) or arm angles (rad), by the model's inverse kinematics.
    pub commanded_positions: LegVector,
    /// The base's pose, twist and twist rate, by forward kinematics of its actuators.
    pub trajectory: TaskTrajectory,
    /// Where its actuators are (m or rad).
    pub positions: LegVector,
    /// What the pilot feels on the platform, from the achieved motion.
    pub achieved: MotionSample,
}

/// What one tick produced.
pub struct PositionTick<'a> {
    pub time_s: f64,
    /// The record when the washout stepped on this tick.
    pub stepped: Option<&'a PositionRecord>,
    /// Where the simulated base stands after the tick.
    pub base_state: DriveState,
    /// The cueing's gains in force.
    pub gains: cueing::CueingGains,
}

/// Figures over every tick of a run, in actuator units (m or rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorTotals {
    /// `[min, max]` over all actuators of the commanded positions.
    pub commanded_range: [f64; 2],
    /// `[min, max]` of the achieved positions.
    pub achieved_range: [f64; 2],
    /// The smallest distance of any commanded position from its nearer limit.
    pub least_spare_commanded: f64,
    /// The same for the achieved positions.
    pub least_spare_achieved: f64,
    /// The fastest any actuator moved (m/s or rad/s).
    pub fastest: f64,
    /// The largest gap between the commanded and the achieved pose: translation
    /// (m) and rotation (rad), largest axis.
    pub largest_tracking_error: [f64; 2],
    /// Ticks on which the actuator-space limits braked a leg or arm off the
    /// envelope's command.
    pub braked_ticks: u64,
}

impl Default for ActuatorTotals {
    fn default() -> Self {
        Self {
            commanded_range: [f64::INFINITY, f64::NEG_INFINITY],
            achieved_range: [f64::INFINITY, f64::NEG_INFINITY],
            least_spare_commanded: f64::INFINITY,
            least_spare_achieved: f64::INFINITY,
            fastest: 0.0,
            largest_tracking_error: [0.0; 2],
            braked_ticks: 0,
        }
    }
}

/// The smallest distance of `positions` from their limits (negative outside).
fn least_spare(positions: &[f64; 6], limits: &[[f64; 2]; 6]) -> f64 {
    positions
        .iter()
        .zip(limits)
        .fold(f64::INFINITY, |least, (value, [min, max])| {
            least.min(value - min).min(max - value)
        })
}

fn widen(range: &mut [f64; 2], values: &[f64; 6]) {
    for value in values {
        range[0] = range[0].min(*value);
        range[1] = range[1].max(*value);
    }
}

impl Lockstep for PositionPipeline {
    fn time_s(&self) -> f64 {
        self.tick as f64 * self.control_dt_s
    }

    fn cueing_stage(&self) -> &CueingStage {
        self.cueing.stage()
    }

    fn cueing_stage_mut(&mut self) -> &mut CueingStage {
        self.cueing.stage_mut()
    }

    fn model(&self) -> &PlatformModel {
        &self.model
    }

    /// The target is neutral from the next tick on; the base parks there. An
    /// emergency is never taken back.
    fn park(&mut self, stop: Stop) {
        if self.stop != Stop::Emergency {
            self.stop = stop;
        }
    }

    /// The base is parked at neutral.
    fn parked(&self) -> bool {
        self.stop.requested() && self.base.state() == DriveState::Idle
    }

    fn actuator_totals(&self) -> Option<&ActuatorTotals> {
        Some(&self.totals)
    }
}

/// Cueing and the simulated position-driven base on the control clock.
pub struct PositionPipeline {
    cueing: LockstepCueing,
    drive_limits: DriveLimits,
    base: ServoBase,
    model: PlatformModel,
    limits: [[f64; 2]; 6],
    control_dt_s: f64,
    head_position_m: [f64; 3],
    tick: u64,
    stop: Stop,
    last_twist: Twist,
    totals: ActuatorTotals,
    latest_record: Option<PositionRecord>,
}

impl PositionPipeline {
    /// The base at rest at neutral, engaging on the first tick.
    pub fn new(config: &LoadedConfig) -> anyhow::Result<Self> {
        let mut base = ServoBase::new(&config.model)?;
        base.engage();
        Ok(Self {
            cueing: LockstepCueing::new(config)?,
            drive_limits: DriveLimits::new(config, config.control_period_s())?,
            base,
            model: config.model.clone(),
            limits: config.model.actuator_limits(),
            control_dt_s: config.control_period_s(),
            head_position_m: config.washout.head_position_m,
            tick: 0,
            stop: Stop::No,
            last_twist: Twist::zeros(),
            totals: ActuatorTotals::default(),
            latest_record: None,
        })
    }

    /// The figures so far.
    pub fn totals(&self) -> &ActuatorTotals {
        &self.totals
    }

    /// One control tick with `aircraft` the latest aircraft motion.
    pub fn tick(&mut self, aircraft: &AircraftInput) -> Result<PositionTick<'_>, StageError> {
        let time_s = self.time_s();
        let cue = self.cueing.step_if_due(time_s, aircraft)?;
        let due = cue.is_some();
        let follow = !self.stop.requested() && self.base.state() == DriveState::Engaged;
        let reference = self.cueing.reference().filter(|r| r.engaged != 0);
        let target = match reference {
            Some(reference) if follow => {
                let age_s = time_s - seconds_from_nanos(reference.time_ns);
                if age_s <= EXTRAPOLATE_S {
                    let sampled = TaskTrajectory {
                        pose: Pose::from(reference.pose),
                        twist: Twist::from(reference.twist),
                        twist_rate: Twist::from(reference.twist_rate),
                    };
                    extrapolate(&sampled, age_s).pose
                } else {
                    Pose::zeros()
                }
            }
            _ => Pose::zeros(),
        };
        let pose = self
            .drive_limits
            .step(&crate::stages::array6(target.as_slice()), self.control_dt_s);
        let at_rest = self.drive_limits.at_rest(&pose);
        if self.stop.requested() && at_rest {
            self.base.park();
        }
        let command = drive_command(&self.model, pose);
        let base_error = |source: DriverError| StageError::Base { time_s, source };
        self.base.step(time_s, &command).map_err(base_error)?;
        if let Some(fault) = self.base.fault() {
            return Err(base_error(DriverError::Fault(fault)));
        }
        let motion = self.base.motion();
        let totals = &mut self.totals;
        totals.braked_ticks = self.drive_limits.governed_steps();
        widen(&mut totals.commanded_range, &command.actuator_positions);
        widen(&mut totals.achieved_range, &motion.positions);
        totals.least_spare_commanded = totals
            .least_spare_commanded
            .min(least_spare(&command.actuator_positions, &self.limits));
        totals.least_spare_achieved = totals
            .least_spare_achieved
            .min(least_spare(&motion.positions, &self.limits));
        for velocity in motion.velocities {
            totals.fastest = totals.fastest.max(velocity.abs());
        }
        for (axis, (commanded, achieved)) in pose.iter().zip(motion.pose.iter()).enumerate() {
            let gap = (commanded - achieved).abs();
            let kind = usize::from(axis >= 3);
            totals.largest_tracking_error[kind] = totals.largest_tracking_error[kind].max(gap);
        }
        let twist_rate = (motion.twist - self.last_twist) / self.control_dt_s;
        self.last_twist = motion.twist;
        if let Some(cue) = cue {
            let trajectory = TaskTrajectory {
                pose: motion.pose,
                twist: motion.twist,
                // The first tick has no rate before it.
                twist_rate: if self.tick == 0 {
                    Twist::zeros()
                } else {
                    twist_rate
                },
            };
            self.latest_record = Some(PositionRecord {
                time_s,
                aircraft: aircraft.motion(),
                cue,
                commanded_pose: Pose::from(pose),
                commanded_positions: LegVector::from(command.actuator_positions),
                trajectory,
                positions: LegVector::from(motion.positions),
                achieved: head_motion(&trajectory, &self.head_position_m),
            });
        }
        self.tick += 1;
        Ok(PositionTick {
            base_state: self.base.state(),
            gains: self.cueing.stage().cueing().gains(),
            time_s,
            stepped: if due {
                self.latest_record.as_ref()
            } else {
                None
            },
        })
    }
}
