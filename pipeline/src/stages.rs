//! The pipeline's stages under one contract ([`Stage`]): each is handed the time
//! and its inputs, and writes its output message in place.
//!
//! The cueing stage turns aircraft motion into platform references, the
//! controller stage references and leg feedback into actuator commands, the plant
//! stage commands into feedback. The same stage code runs in one process
//! ([`crate::lockstep`]) and as separate processes ([`crate::serve`]).

use anyhow::Context;
use controller::{ControlError, ControlOutput, Controller, Scheme};
use cueing::{AircraftInput, CueOutput, Cueing};
use ipc::transport::Message;
use ipc::{
    ActuatorCommand, ControllerStatus, LegFeedback, PlatformReference, Telemetry,
    nanos_from_seconds, seconds_from_nanos,
};
use platform::{
    LegVector, PlantError, PlantSimulator, PlantTruth, PlatformModel, Pose, TaskTrajectory, Twist,
    advance_pose,
};

use crate::clock::Stop;
use crate::config::LoadedConfig;
use motion_base::envelope::Envelope;

/// Time over which the platform fades out or in (s).
pub const FADE_S: f64 = 2.0;
/// A reference is extrapolated for at most this long (s); older, or none, the
/// target coasts to rest instead.
pub const EXTRAPOLATE_S: f64 = 0.05;
/// The engagement level's natural frequency in a normal fade (rad/s): its
/// triple pole comes within 1% of the target in about 8.4 / w.
const FADE_RATE_RAD_S: f64 = 8.0 / FADE_S;
/// The fastest an emergency fade may be (rad/s).
const EMERGENCY_RATE_LIMIT_RAD_S: f64 = 30.0;

/// The natural frequency of an emergency fade from `pose` (its offset from
/// neutral): the fastest at which a critically damped fade from rest keeps every
/// axis within the envelope's velocity limit and acceleration limit, taking the
/// fade's peak rate as `w/e` and its peak acceleration as `w^2` (a second-order
/// fade's; the third-order one peaks at `0.27 w` and `0.23 w^2`, below them).
/// Never slower than a normal fade.
fn emergency_rate_rad_s(envelope: &Envelope, pose: &Pose) -> f64 {
    let mut rate = EMERGENCY_RATE_LIMIT_RAD_S;
    for axis in 0..6 {
        let offset = pose[axis].abs();
        if offset > 1e-9 {
            rate = rate
                .min(envelope.velocity[axis] * std::f64::consts::E / offset)
                .min((envelope.acceleration[axis] / offset).sqrt());
        }
    }
    rate.max(FADE_RATE_RAD_S)
}

/// One step of a stage at `now_s`: `input` in, `output` written in place (a
/// sample loaned from the transport, or a local message), and what else the
/// step computed (`Detail`) for records and plots.
pub trait Stage {
    type Input<'a>;
    type Output: Message;
    type Detail;
    fn step(
        &mut self,
        now_s: f64,
        input: Self::Input<'_>,
        output: &mut Self::Output,
    ) -> Result<Self::Detail, StageError>;
}

/// A stage that could not step.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error("controller at t = {time_s:.3} s: {source}")]
    Controller { time_s: f64, source: ControlError },
    #[error("plant at t = {time_s:.3} s: {source}")]
    Plant { time_s: f64, source: PlantError },
    #[error("simulated base at t = {time_s:.3} s: {source}")]
    Base {
        time_s: f64,
        source: motion_base::DriverError,
    },
}

/// The first six values as an array (poses, twists and leg vectors in messages).
pub fn array6(values: &[f64]) -> [f64; 6] {
    let mut array = [0.0; 6];
    array.copy_from_slice(values);
    array
}

/// The cueing algorithm as a stage: aircraft motion in, platform references out.
pub struct CueingStage {
    washout: Cueing,
    sequence: u64,
    /// Where gain changes come from, when anything may change them.
    retune: Option<crate::retune::GainsReceiver>,
    /// The operator's hold, when anything may set it.
    operator_hold: Option<crate::clock::OperatorHold>,
}

/// What the cueing stage steps on: the aircraft's state and when its sample
/// arrived (`origin_ns`, 0 when unknown).
#[derive(Debug, Clone, Copy)]
pub struct CueingInput<'a> {
    pub aircraft: &'a AircraftInput,
    pub origin_ns: u64,
}

impl CueingStage {
    pub fn new(config: &LoadedConfig) -> anyhow::Result<Self> {
        Ok(Self {
            washout: config.build_cueing()?,
            sequence: 0,
            retune: None,
            operator_hold: None,
        })
    }

    /// Marks the references not engaged while `hold` is set (the dashboard's
    /// park), so the platform fades to neutral and stays there.
    pub fn take_hold_from(&mut self, hold: crate::clock::OperatorHold) {
        self.operator_hold = Some(hold);
    }

    /// Takes gain changes from `receiver`, polled at each step.
    pub fn take_gains_from(&mut self, receiver: crate::retune::GainsReceiver) {
        self.retune = Some(receiver);
    }

    /// The washout period (s).
    pub fn dt_s(&self) -> f64 {
        self.washout.dt_s()
    }

    /// Inputs the washout refused (not finite).
    pub fn rejected_inputs(&self) -> u64 {
        self.washout.rejected_inputs()
    }

    /// The cueing stage itself.
    pub fn cueing(&self) -> &Cueing {
        &self.washout
    }
}

impl Stage for CueingStage {
    type Input<'a> = CueingInput<'a>;
    type Output = PlatformReference;
    type Detail = CueOutput;

    /// One washout step. A lost input's reference, or one the operator holds,
    /// asks the controller to fade to neutral; a paused one stays engaged while
    /// the washout holds the platform and takes it to neutral itself.
    fn step(
        &mut self,
        now_s: f64,
        input: CueingInput<'_>,
        reference: &mut PlatformReference,
    ) -> Result<CueOutput, StageError> {
        let held = self
            .operator_hold
            .as_ref()
            .is_some_and(crate::clock::OperatorHold::held);
        let engaged = !held && !matches!(input.aircraft, AircraftInput::Lost);
        if let Some(retune) = self.retune.as_mut().and_then(|receiver| receiver.poll()) {
            self.washout.retune(retune);
        }
        let cue = self.washout.step_input(input.aircraft);
        *reference = PlatformReference {
            sequence: self.sequence,
            time_ns: nanos_from_seconds(now_s),
            pose: array6(cue.reference.pose.as_slice()),
            twist: array6(cue.reference.twist.as_slice()),
            twist_rate: array6(cue.reference.twist_rate.as_slice()),
            engaged: u32::from(engaged),
            reserved: 0,
            origin_ns: input.origin_ns,
        };
        self.sequence += 1;
        Ok(cue)
    }
}

/// How engaged the platform is: 1 follows the washout, 0 holds neutral. It moves
/// between them as a critically damped third-order system (a triple pole), so
/// the blended reference keeps a continuous velocity and acceleration whenever
/// input is lost or returns, even when it turns back mid-fade. (A second-order
/// one made the acceleration jump by `w^2` times the reference's pose there,
/// the likely cause of a 0.137 m/s change of a leg's speed in 10 ms that two
/// chaos runs saw.)
#[derive(Debug, Clone, Copy)]
struct Engagement {
    level: f64,
    rate: f64,
    acceleration: f64,
}

impl Engagement {
    fn advance(&mut self, engaged: bool, natural_rad_s: f64, dt_s: f64) {
        let target = if engaged { 1.0 } else { 0.0 };
        let w = natural_rad_s;
        let jerk = w * w * w * (target - self.level)
            - 3.0 * w * w * self.rate
            - 3.0 * w * self.acceleration;
        self.acceleration += jerk * dt_s;
        self.rate += self.acceleration * dt_s;
        self.level += self.rate * dt_s;
    }

    /// `s X`, with velocity `s Xdot + sdot X` and acceleration
    /// `s Xddot + 2 sdot Xdot + sddot X` (pose offsets are small, so Euler angles
    /// stand in for the rotation vector).
    fn blend(&self, reference: &TaskTrajectory) -> TaskTrajectory {
        let (s, sdot, sddot) = (self.level, self.rate, self.acceleration);
        TaskTrajectory {
            pose: reference.pose * s,
            twist: reference.twist * s + reference.pose * sdot,
            twist_rate: reference.twist_rate * s
                + reference.twist * (2.0 * sdot)
                + reference.pose * sddot,
        }
    }

    /// Faded out and at rest: the platform is held at neutral.
    fn parked(&self) -> bool {
        self.level < 1e-3 && self.rate.abs() < 1e-3 && self.acceleration.abs() < 1e-2
    }

    fn status(&self, engaged: bool) -> ControllerStatus {
        match (engaged, self.level) {
            (true, level) if level > 0.999 => ControllerStatus::Active,
            (true, _) => ControllerStatus::Engaging,
            (false, _) if self.parked() => ControllerStatus::Idle,
            (false, _) => ControllerStatus::FadingToNeutral,
        }
    }
}

/// What the controller stage steps on: the newest reference (`None`: none yet,
/// or its stage died), the newest feedback, and whether to park (`emergency`:
/// as fast as the envelope allows).
#[derive(Debug, Clone, Copy)]
pub struct ControllerInput<'a> {
    pub reference: Option<&'a PlatformReference>,
    pub feedback: &'a LegFeedback,
    pub park: bool,
    pub emergency: bool,
}

/// The controller as a stage: the newest reference and feedback in, one actuator
/// command out per tick. Between references it extrapolates; when the reference
/// is not engaged, is missing, or it is told to park, it fades to neutral over
/// about [`FADE_S`].
pub struct ControllerStage {
    engagement: Engagement,
    controller: Controller,
    control_dt_s: f64,
    sequence: u64,
    /// The last reference followed, held still when references stop.
    last_target: TaskTrajectory,
    /// Whether the last step followed references.
    was_engaged: bool,
    /// The engagement's natural frequency: a normal fade's, or once an
    /// emergency park is asked for, the emergency's (kept to the end).
    fade_rate_rad_s: f64,
    emergency: bool,
    envelope: Envelope,
}

impl ControllerStage {
    /// A controller starting from `feedback`, engaged at `initial_level` (1 follows
    /// references at once, 0 starts parked and ramps in).
    pub fn new(
        config: &LoadedConfig,
        scheme: Scheme,
        feedback: &LegFeedback,
        initial_level: f64,
    ) -> anyhow::Result<Self> {
        let controller = Controller::new(
            config.model.clone(),
            config.controller,
            scheme,
            &LegVector::from(feedback.leg_length_m),
        )
        .context("controller")?;
        Ok(Self {
            engagement: Engagement {
                level: initial_level,
                rate: 0.0,
                acceleration: 0.0,
            },
            controller,
            control_dt_s: config.control_period_s(),
            sequence: 0,
            last_target: TaskTrajectory::default(),
            was_engaged: false,
            fade_rate_rad_s: FADE_RATE_RAD_S,
            emergency: false,
            envelope: config.envelope,
        })
    }
}

impl ControllerStage {
    /// Takes over a platform moving along `trajectory` (pose, twist): the
    /// observers and the shaper start on it, and with no references the target
    /// coasts to rest from it rather than stop dead.
    pub fn start_on(&mut self, trajectory: &TaskTrajectory) -> anyhow::Result<()> {
        self.controller
            .start_on(trajectory)
            .context("starting the controller on the platform's motion")?;
        self.last_target = *trajectory;
        Ok(())
    }
}

impl Stage for ControllerStage {
    type Input<'a> = ControllerInput<'a>;
    type Output = ActuatorCommand;
    type Detail = ControlOutput;

    fn step(
        &mut self,
        time_s: f64,
        input: ControllerInput<'_>,
        command: &mut ActuatorCommand,
    ) -> Result<ControlOutput, StageError> {
        let reference = input.reference;
        let engaged = !input.park && reference.is_some_and(|reference| reference.engaged != 0);
        // Whatever the estimate learnt before the platform was parked (a fault,
        // a push) is not carried into a new engagement.
        if engaged && !self.was_engaged && self.engagement.parked() {
            self.controller.reset_disturbance_estimate();
        }
        self.was_engaged = engaged;
        self.controller
            .set_commands_applied(input.feedback.following());
        if input.emergency && !self.emergency {
            let pose = self.engagement.blend(&self.last_target).pose;
            self.fade_rate_rad_s = emergency_rate_rad_s(&self.envelope, &pose);
            self.emergency = true;
        }
        self.engagement
            .advance(engaged, self.fade_rate_rad_s, self.control_dt_s);
        let age_s = reference.map(|reference| time_s - seconds_from_nanos(reference.time_ns));
        let target = match (reference, age_s) {
            (Some(reference), Some(age_s)) if age_s <= EXTRAPOLATE_S => extrapolate(
                &TaskTrajectory {
                    pose: Pose::from(reference.pose),
                    twist: Twist::from(reference.twist),
                    twist_rate: Twist::from(reference.twist_rate),
                },
                age_s,
            ),
            _ => coast(&self.last_target, self.control_dt_s),
        };
        self.last_target = target;
        let blended = self.engagement.blend(&target);
        let control = self
            .controller
            .step(&blended, &LegVector::from(input.feedback.leg_length_m))
            .map_err(|source| StageError::Controller { time_s, source })?;
        *command = ActuatorCommand {
            sequence: self.sequence,
            time_ns: nanos_from_seconds(time_s),
            leg_force_n: array6(control.force_command_n.as_slice()),
            saturated_mask: control.saturated_mask,
            status: self.engagement.status(engaged).into(),
            origin_ns: reference.map_or(0, |reference| reference.origin_ns),
        };
        self.sequence += 1;
        Ok(control)
    }
}

/// The target comes to rest along `coast`, at this rate (1/s).
const COAST_RATE_PER_S: f64 = 3.0;

/// `target` one step of `dt_s` later, coming to rest: its twist decays at
/// [`COAST_RATE_PER_S`], so the pose and velocity stay continuous when
/// references stop (the engagement fades it out meanwhile).
fn coast(target: &TaskTrajectory, dt_s: f64) -> TaskTrajectory {
    let slowing = TaskTrajectory {
        twist_rate: target.twist * -COAST_RATE_PER_S,
        ..*target
    };
    extrapolate(&slowing, dt_s)
}

/// The reference `dt_s` later along its twist and twist rate.
pub(crate) fn extrapolate(reference: &TaskTrajectory, dt_s: f64) -> TaskTrajectory {
    if dt_s <= 0.0 {
        return *reference;
    }
    let twist = reference.twist + reference.twist_rate * dt_s;
    let mean_twist = (reference.twist + twist) * 0.5;
    TaskTrajectory {
        pose: advance_pose(&reference.pose, &mean_twist, dt_s),
        twist,
        twist_rate: reference.twist_rate,
    }
}

/// The simulated plant as a stage: actuator commands in, leg feedback out. It
/// keeps its own clock: each step is one control period.
pub struct PlantStage {
    plant: PlantSimulator,
    feedback: LegFeedback,
}

impl PlantStage {
    /// The plant at rest at neutral.
    pub fn new(config: &LoadedConfig) -> anyhow::Result<Self> {
        let mut plant =
            PlantSimulator::new(config.model.clone(), config.plant_config(), &Pose::zeros())
                .context("plant")?;
        let feedback = LegFeedback {
            leg_length_m: array6(plant.measured_lengths().as_slice()),
            ..LegFeedback::default()
        };
        Ok(Self { plant, feedback })
    }

    /// The latest encoder reading.
    pub fn feedback(&self) -> &LegFeedback {
        &self.feedback
    }

    pub fn model(&self) -> &PlatformModel {
        self.plant.model()
    }

    /// The true state, which the controller never sees.
    pub fn truth(&self) -> PlantTruth {
        self.plant.truth()
    }

    /// Locks or releases the leg brakes (a parked base holds still).
    pub fn set_brakes(&mut self, locked: bool) {
        if locked {
            self.plant.lock_legs();
        } else {
            self.plant.unlock_legs();
        }
    }
}

impl Stage for PlantStage {
    type Input<'a> = &'a ActuatorCommand;
    type Output = LegFeedback;
    type Detail = ();

    /// Applies the command for one control period; `now_s` only names the step
    /// in errors (the plant integrates on its own clock).
    fn step(
        &mut self,
        now_s: f64,
        command: &ActuatorCommand,
        feedback: &mut LegFeedback,
    ) -> Result<(), StageError> {
        let measured = self
            .plant
            .step(&LegVector::from(command.leg_force_n))
            .map_err(|source| StageError::Plant {
                time_s: now_s,
                source,
            })?;
        self.feedback = LegFeedback {
            sequence: self.feedback.sequence + 1,
            time_ns: nanos_from_seconds(self.plant.time_s()),
            leg_length_m: array6(measured.as_slice()),
            fault_mask: 0,
            flags: 0,
        };
        *feedback = self.feedback;
        Ok(())
    }
}

/// The controller driving the simulated plant, one control tick at a time:
/// [`ControlledPlant::command`] then [`ControlledPlant::actuate`].
pub struct ControlledPlant {
    pub controller: ControllerStage,
    pub plant: PlantStage,
    command: ActuatorCommand,
    /// A park asked for: the controller fades to neutral, as under `serve`.
    stop: Stop,
}

impl ControlledPlant {
    /// A plant at neutral and a controller on it, engaged at `initial_level`.
    pub fn new(config: &LoadedConfig, scheme: Scheme, initial_level: f64) -> anyhow::Result<Self> {
        let plant = PlantStage::new(config)?;
        let controller = ControllerStage::new(config, scheme, plant.feedback(), initial_level)?;
        Ok(Self {
            controller,
            plant,
            command: ActuatorCommand::default(),
            stop: Stop::No,
        })
    }

    /// From now on parks along the normal fade, or as fast as the envelope
    /// allows for [`Stop::Emergency`]; an emergency is never taken back.
    pub fn park(&mut self, stop: Stop) {
        if self.stop != Stop::Emergency {
            self.stop = stop;
        }
    }

    /// A park was asked for and the controller has faded out.
    pub fn parked(&self) -> bool {
        self.stop.requested() && self.command.status == u32::from(ControllerStatus::Idle)
    }

    /// The controller's tick at `time_s` on the plant's current reading; returns
    /// the reading it used, its command and its output.
    pub fn command(
        &mut self,
        time_s: f64,
        reference: Option<&PlatformReference>,
    ) -> Result<(LegFeedback, ActuatorCommand, ControlOutput), StageError> {
        let feedback = *self.plant.feedback();
        let input = ControllerInput {
            reference,
            feedback: &feedback,
            park: self.stop.requested(),
            emergency: self.stop == Stop::Emergency,
        };
        let control = self.controller.step(time_s, input, &mut self.command)?;
        Ok((feedback, self.command, control))
    }

    /// Applies the last command to the plant for one period.
    pub fn actuate(&mut self, time_s: f64) -> Result<(), StageError> {
        let mut feedback = LegFeedback::default();
        self.plant.step(time_s, &self.command, &mut feedback)
    }
}

/// A telemetry snapshot of one controller tick: what it followed (`reference_pose`),
/// read, computed and commanded, with the input counts `[accepted, dropped]`.
pub fn telemetry(
    sequence: u64,
    reference_pose: [f64; 6],
    control: &ControlOutput,
    feedback: &LegFeedback,
    command: &ActuatorCommand,
    input: [u64; 2],
) -> Telemetry {
    Telemetry {
        sequence,
        time_ns: command.time_ns,
        reference_pose,
        shaped_pose: array6(control.desired.pose.as_slice()),
        measured_pose: array6(control.measured_pose.as_slice()),
        leg_length_m: feedback.leg_length_m,
        leg_force_n: command.leg_force_n,
        disturbance_estimate_n: array6(control.disturbance_estimate_n.as_slice()),
        input_accepted: input[0],
        input_rejected: input[1],
        saturated_mask: command.saturated_mask,
        status: command.status,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Input lost mid-engage: the level turns back with its acceleration
    /// changing by at most twice `w^3 dt` a step (0.067 per 1 ms measured; a
    /// second-order level's jumped by `w^2`, 16, at once).
    #[test]
    fn turning_back_mid_fade_keeps_the_acceleration_continuous() {
        let mut engagement = Engagement {
            level: 0.0,
            rate: 0.0,
            acceleration: 0.0,
        };
        let (w, dt) = (FADE_RATE_RAD_S, 1e-3);
        let mut largest_change = 0.0f64;
        let mut turned_at = None;
        for step in 0..6000 {
            let before = engagement.acceleration;
            let engaged = step < 700;
            engagement.advance(engaged, w, dt);
            largest_change = largest_change.max((engagement.acceleration - before).abs());
            if !engaged && turned_at.is_none() {
                turned_at = Some(engagement.level);
            }
        }
        let level_at_turn = turned_at.expect("turned back");
        assert!(
            level_at_turn > 0.2 && level_at_turn < 0.9,
            "{level_at_turn}"
        );
        assert!(largest_change <= 2.0 * w * w * w * dt, "{largest_change}");
        assert!(engagement.parked(), "{engagement:?}");
    }
}
