//! Cueing, controller and plant in one process on the controller's clock, stepped
//! in a fixed order so a run repeats bit for bit: what `fly`, `listen` and
//! `replay` run.
//!
//! The controller's tick (1 kHz) is the clock. Aircraft motion arrives at its own
//! rate and is held; the washout steps at its rate on the latest motion; between
//! washout steps the controller follows the reference extrapolated along its twist
//! and twist rate. [`Lockstep`] is what `fly` and the report ask of this
//! runner and of [`crate::position_lockstep::PositionPipeline`].

use controller::{ControlOutput, Scheme};
use cueing::perception::MotionSample;
use cueing::{AircraftInput, CueInput, CueOutput, head_motion};
use ipc::{ActuatorCommand, LegFeedback, PlatformReference, seconds_from_nanos};
use platform::{PlantTruth, PlatformModel, TaskTrajectory};

use crate::config::LoadedConfig;
use crate::stages::{ControlledPlant, CueingInput, CueingStage, Stage, StageError};

/// One washout step's record, for CSV, plots and the summary.
pub struct CueRecord {
    pub time_s: f64,
    /// The aircraft's motion (at rest while paused or lost).
    pub aircraft: CueInput,
    pub cue: CueOutput,
    pub control: ControlOutput,
    pub truth: PlantTruth,
    /// What the pilot feels on the platform, from the plant's true motion.
    pub achieved: MotionSample,
}

/// What one tick of the one-process pipeline produced.
pub struct Tick<'a> {
    /// When the tick ran (s).
    pub time_s: f64,
    /// The aircraft input it ran on: running, paused or lost.
    pub input: AircraftInput,
    /// The feedback the controller used on this tick.
    pub feedback: LegFeedback,
    pub command: ActuatorCommand,
    /// The reference and record when the washout stepped on this tick.
    pub stepped: Option<(&'a PlatformReference, &'a CueRecord)>,
    /// The cueing's gains in force.
    pub gains: cueing::CueingGains,
}

/// What `fly` and the run's report ask of a one-process pipeline, this one
/// or [`crate::position_lockstep::PositionPipeline`].
pub trait Lockstep {
    /// Time of the next control tick (s).
    fn time_s(&self) -> f64;
    /// The cueing stage.
    fn cueing_stage(&self) -> &CueingStage;
    fn cueing_stage_mut(&mut self) -> &mut CueingStage;
    /// Inputs the washout refused (not finite).
    fn rejected_inputs(&self) -> u64 {
        self.cueing_stage().rejected_inputs()
    }
    /// The cueing stage's algorithm, its fallback count included.
    fn cueing(&self) -> &cueing::Cueing {
        self.cueing_stage().cueing()
    }
    fn model(&self) -> &PlatformModel;
    /// Parks from the next tick on (a stop asked for in a real-time run).
    fn park(&mut self, stop: crate::clock::Stop);
    /// A park was asked for and the platform has come to neutral.
    fn parked(&self) -> bool;
    /// Actuator-space figures over the run, for a position-driven one.
    fn actuator_totals(&self) -> Option<&crate::position_lockstep::ActuatorTotals> {
        None
    }
    /// Takes gain changes from `receiver` (the dashboard's).
    fn take_gains_from(&mut self, receiver: crate::retune::GainsReceiver) {
        self.cueing_stage_mut().take_gains_from(receiver);
    }
    /// Holds the platform at neutral while `hold` is set (the dashboard's park).
    fn take_hold_from(&mut self, hold: crate::clock::OperatorHold) {
        self.cueing_stage_mut().take_hold_from(hold);
    }
}

impl Lockstep for Pipeline {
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
        self.controlled.plant.model()
    }

    /// Through the same controller input as the serve loops' parks.
    fn park(&mut self, stop: crate::clock::Stop) {
        self.controlled.park(stop);
    }

    /// The controller has faded out to neutral.
    fn parked(&self) -> bool {
        self.controlled.parked()
    }
}

/// Cueing, controller and plant in one process on the controller's clock.
pub struct Pipeline {
    cueing: LockstepCueing,
    controlled: ControlledPlant,
    control_dt_s: f64,
    head_position_m: [f64; 3],
    tick: u64,
    /// The last washout step's record, lent out by [`Pipeline::tick`].
    latest_record: Option<CueRecord>,
}

/// The cueing stage on the control clock: it steps at its own period on the
/// latest aircraft motion, its samples stamped on that period.
pub(crate) struct LockstepCueing {
    stage: CueingStage,
    washout_steps: u64,
    latest_reference: Option<PlatformReference>,
}

impl LockstepCueing {
    pub(crate) fn new(config: &LoadedConfig) -> anyhow::Result<Self> {
        Ok(Self {
            stage: CueingStage::new(config)?,
            washout_steps: 0,
            latest_reference: None,
        })
    }

    pub(crate) fn stage(&self) -> &CueingStage {
        &self.stage
    }

    pub(crate) fn stage_mut(&mut self) -> &mut CueingStage {
        &mut self.stage
    }

    /// The newest reference, if the washout has stepped.
    pub(crate) fn reference(&self) -> Option<&PlatformReference> {
        self.latest_reference.as_ref()
    }

    /// Steps the washout on `aircraft` when a step is due at `time_s`.
    pub(crate) fn step_if_due(
        &mut self,
        time_s: f64,
        aircraft: &AircraftInput,
    ) -> Result<Option<CueOutput>, StageError> {
        let due = match &self.latest_reference {
            Some(reference) => {
                time_s + 1e-12 >= seconds_from_nanos(reference.time_ns) + self.stage.dt_s()
            }
            None => true,
        };
        if !due {
            return Ok(None);
        }
        let washout_s = self.washout_steps as f64 * self.stage.dt_s();
        let mut reference = PlatformReference::default();
        let input = CueingInput {
            aircraft,
            origin_ns: 0,
        };
        let cue = self.stage.step(washout_s, input, &mut reference)?;
        self.washout_steps += 1;
        self.latest_reference = Some(reference);
        Ok(Some(cue))
    }
}

impl Pipeline {
    pub fn new(config: &LoadedConfig, scheme: Scheme) -> anyhow::Result<Self> {
        Ok(Self {
            cueing: LockstepCueing::new(config)?,
            controlled: ControlledPlant::new(config, scheme, 1.0)?,
            control_dt_s: config.control_period_s(),
            head_position_m: config.washout.head_position_m,
            tick: 0,
            latest_record: None,
        })
    }

    /// One control tick with `aircraft` the latest aircraft motion. When it is
    /// lost the platform fades to neutral over about [`crate::stages::FADE_S`];
    /// when paused the washout holds it and takes it to neutral; either comes
    /// back smoothly.
    pub fn tick(&mut self, aircraft: &AircraftInput) -> Result<Tick<'_>, StageError> {
        let time_s = self.time_s();
        let cue = self.cueing.step_if_due(time_s, aircraft)?;
        let due = cue.is_some();
        let (feedback, command, control) =
            self.controlled.command(time_s, self.cueing.reference())?;
        // The true state is only recorded with a washout step; it costs a rate evaluation.
        if let Some(cue) = cue {
            let truth = self.controlled.plant.truth();
            let achieved = head_motion(
                &TaskTrajectory {
                    pose: truth.pose,
                    twist: truth.twist,
                    twist_rate: truth.twist_rate,
                },
                &self.head_position_m,
            );
            self.latest_record = Some(CueRecord {
                time_s,
                aircraft: aircraft.motion(),
                cue,
                control,
                truth,
                achieved,
            });
        }
        self.controlled.actuate(time_s)?;
        self.tick += 1;
        let gains = self.cueing.stage.cueing().gains();
        Ok(Tick {
            gains,
            time_s,
            input: *aircraft,
            feedback,
            command,
            stepped: if due {
                self.cueing.reference().zip(self.latest_record.as_ref())
            } else {
                None
            },
        })
    }
}
