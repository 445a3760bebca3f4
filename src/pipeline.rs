//! The one-process pipeline: washout, controller and plant on one clock.
//!
//! The controller's tick (1 kHz) is the clock. Aircraft motion arrives at its own
//! rate and is held; the washout steps at its rate on the latest motion; between
//! washout steps the controller follows the reference extrapolated along its twist
//! and twist rate. Everything is stepped in a fixed order, so a run repeats bit
//! for bit.

use anyhow::Context;
use controller::{
    ControlOutput, Controller, PlantConfig, PlantSimulator, PlantTruth, Pose, Scheme,
    TaskTrajectory, advance_pose,
};
use cueing::perception::MotionSample;
use cueing::{CueInput, CueOutput, Washout, head_motion};

use crate::config::LoadedConfig;

/// One washout step's record.
pub struct CueRecord {
    pub time_s: f64,
    pub aircraft: CueInput,
    pub cue: CueOutput,
    pub control: ControlOutput,
    pub truth: PlantTruth,
    /// What the pilot feels on the platform, from the plant's true motion.
    pub achieved: MotionSample,
}

/// How engaged the platform is: 1 follows the washout, 0 holds neutral. It moves
/// between them as a critically damped second-order system, so the blended
/// reference keeps a continuous velocity whenever input is lost or returns.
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
        self.acceleration = w * w * (target - self.level) - 2.0 * w * self.rate;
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
}

/// Time over which the platform fades out or in (s).
pub const FADE_S: f64 = 2.0;

pub struct Pipeline {
    engagement: Engagement,
    washout: Washout,
    controller: Controller,
    plant: PlantSimulator,
    control_dt_s: f64,
    cue_dt_s: f64,
    head_position_m: [f64; 3],
    tick: u64,
    cue_steps: u64,
    last_cue: Option<CueOutput>,
}

impl Pipeline {
    pub fn new(config: &LoadedConfig, scheme: Scheme) -> anyhow::Result<Self> {
        let model = config.model.clone();
        let washout = Washout::new(&config.washout, &model).context("washout")?;
        let plant_config = PlantConfig {
            control_period_s: config.platform.controller.control_period_s,
            ..PlantConfig::default()
        };
        let mut plant =
            PlantSimulator::new(model.clone(), plant_config, &Pose::zeros()).context("plant")?;
        let controller = Controller::new(
            model,
            config.platform.controller,
            scheme,
            &plant.measured_lengths(),
        )
        .context("controller")?;
        Ok(Self {
            engagement: Engagement {
                level: 1.0,
                rate: 0.0,
                acceleration: 0.0,
            },
            cue_dt_s: washout.dt_s(),
            washout,
            controller,
            plant,
            control_dt_s: config.platform.controller.control_period_s,
            head_position_m: config.washout.head_position_m,
            tick: 0,
            cue_steps: 0,
            last_cue: None,
        })
    }

    /// Time of the next control tick (s).
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.control_dt_s
    }

    pub fn rejected_inputs(&self) -> u64 {
        self.washout.rejected_inputs()
    }

    pub fn model(&self) -> &controller::PlatformModel {
        self.plant.model()
    }

    /// One control tick with `aircraft` the latest aircraft motion. With `engaged`
    /// false the platform fades to neutral over about [`FADE_S`], and comes back
    /// as smoothly when it is true again. Returns the record when the washout
    /// stepped on this tick.
    pub fn tick(
        &mut self,
        aircraft: &CueInput,
        engaged: bool,
    ) -> anyhow::Result<Option<CueRecord>> {
        let time_s = self.time_s();
        let mut stepped = None;
        let cue = match self.last_cue {
            Some(cue) if time_s + 1e-12 < self.cue_steps as f64 * self.cue_dt_s => cue,
            _ => {
                let cue = self.washout.step(aircraft);
                self.cue_steps += 1;
                self.last_cue = Some(cue);
                stepped = Some(cue);
                cue
            }
        };
        self.engagement
            .advance(engaged, 6.0 / FADE_S, self.control_dt_s);
        let reference = self
            .engagement
            .blend(&extrapolate(&cue.reference, time_s - cue.time_s));
        let measured = self.plant.measured_lengths();
        let control = self
            .controller
            .step(&reference, &measured)
            .with_context(|| format!("controller at t = {time_s:.3} s"))?;
        // The true state is only recorded with a washout step; it costs a rate evaluation.
        let truth = stepped.map(|_| self.plant.truth());
        self.plant
            .step(&control.force_command_n)
            .with_context(|| format!("plant at t = {time_s:.3} s"))?;
        self.tick += 1;
        Ok(stepped.zip(truth).map(|(cue, truth)| CueRecord {
            time_s,
            aircraft: *aircraft,
            cue,
            control,
            achieved: head_motion(
                &TaskTrajectory {
                    pose: truth.pose,
                    twist: truth.twist,
                    twist_rate: truth.twist_rate,
                },
                &self.head_position_m,
            ),
            truth,
        }))
    }
}

/// The reference `dt_s` later along its twist and twist rate.
fn extrapolate(reference: &TaskTrajectory, dt_s: f64) -> TaskTrajectory {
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
