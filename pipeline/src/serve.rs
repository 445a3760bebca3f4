//! The serve loops: each stage of `motioncue serve` as a periodic task, written
//! once and generic over the transport (iceoryx2 between processes, or in
//! process) and run on any [`Clock`].
//!
//! ```text
//! input --AircraftMotion--> cueing --PlatformReference--> controller --ActuatorCommand--> plant
//!                                                              ^-------- LegFeedback ------'
//! ```
//!
//! Every stage is time-triggered and reads the newest message of each input
//! without blocking. Losing the input or cueing stage makes the controller fade to
//! neutral; losing the controller makes the plant stage park the platform itself,
//! with its own controller, along the same smooth fade. Outputs are written in
//! place in samples loaned from the transport.

use std::io::Write;
use std::sync::{Arc, mpsc};

use anyhow::Context;
use controller::Scheme;
use cueing::AircraftInput;
use cueing::leg_limits::ActuatorSpaceLimiter;
use cueing::workspace::Motion1;
use ipc::recording::Frame;
use ipc::transport::{Publish, Subscribe, Transport};
use ipc::{
    ActuatorCommand, AircraftMotion, ControllerStatus, InputStatus, LegFeedback, MpcGainsChange,
    OperatorHoldState, PlatformReference, Telemetry, WashoutGainsChange, nanos_from_seconds,
};
use motion_base::envelope::EnvelopeLimiter;
use motion_base::{DriveCommand, DriveState, Driver};
use platform::{ForwardKinematics, LegVector, Pose, TaskTrajectory, Twist};

use crate::clock::{Clock, Stop, StopRequest, Ticker};
use crate::config::LoadedConfig;
use crate::input::{Latest, aircraft_input};
use crate::peers::{PeerStates, StageName};
use crate::run_log::RunLog;
use crate::stages::{
    ControllerInput, ControllerStage, CueingInput, CueingStage, PlantStage, Stage, array6,
    telemetry,
};

/// Commands to a motion base within this of neutral (m, rad) ...
pub const PARK_POSE_AT_NEUTRAL: f64 = 1e-4;
/// ... and moving slower than this (m/s, rad/s) let it park.
pub const PARK_VELOCITY_AT_REST: f64 = 1e-3;
/// The plant takes over when no command came for this long (s).
pub const COMMAND_TIMEOUT_S: f64 = 0.05;
/// A faulted, silent base cannot confirm the park: the driver gives it this long (s).
pub const PARK_CONFIRM_TIMEOUT_S: f64 = 10.0;
/// The controller stops when no new leg feedback came for this long (s).
pub const FEEDBACK_TIMEOUT_S: f64 = 0.05;
/// A peer is called silent only after this many of the caller's own ticks
/// without a message, besides the timeout: one held-up tick is not a dead peer.
pub const SILENT_TICKS: u32 = 20;
/// "Parked" is said only with the measured pose this close to neutral (m, rad).
pub const PARKED_AT_NEUTRAL: f64 = 2e-3;

/// The command to a motion base for `pose`: the pose and its leg lengths or arm
/// angles. A pose a crank rig's rods cannot reach (the envelope upstream keeps
/// commands inside a reachable box) has NaN angles, which a leg-frame driver
/// refuses, naming the arm, and so parks.
pub fn drive_command(model: &platform::PlatformModel, pose: [f64; 6]) -> DriveCommand {
    let positions = model
        .actuator_kinematics(&Pose::from(pose))
        .map_or([f64::NAN; 6], |actuators| {
            array6(actuators.positions.as_slice())
        });
    DriveCommand {
        pose,
        actuator_positions: positions,
    }
}

/// The limits the driver holds each actuator to: its travel less
/// `[washout.workspace]`'s margin and its own speed limit. The acceleration
/// bound is twice what the envelope's accelerations make at neutral on the
/// busiest actuator, and the jerk bound changes that in one period, so the
/// limits brake only near the travel's ends and never fight the envelope.
fn driver_actuator_limits(
    config: &LoadedConfig,
    period_s: f64,
) -> anyhow::Result<ActuatorSpaceLimiter> {
    let model = &config.model;
    let jacobian = model
        .actuator_kinematics(&Pose::zeros())
        .context("actuator kinematics at neutral")?
        .jacobian;
    let acceleration = 2.0
        * (0..6)
            .map(|actuator| {
                (0..6)
                    .map(|axis| {
                        jacobian[(actuator, axis)].abs() * config.envelope.acceleration[axis]
                    })
                    .sum::<f64>()
            })
            .fold(0.0, f64::max);
    let mut workspace = config.washout.workspace;
    workspace.leg_speed_limit_mps = model.velocity_limit_mps();
    workspace.leg_acceleration_limit_mps2 = acceleration;
    workspace.leg_jerk_limit_mps3 = acceleration / period_s;
    workspace.arm_speed_limit_rad_s = model.actuator_speed_limit();
    workspace.arm_acceleration_limit_rad_s2 = acceleration;
    workspace.arm_jerk_limit_rad_s3 = acceleration / period_s;
    Ok(ActuatorSpaceLimiter::new(model, &workspace, period_s)?)
}

/// What a driven base is commanded: the `[envelope]`, aimed only at poses the
/// actuators reach, then the actuator-space limits (`driver_actuator_limits`),
/// which brake each leg or arm before its travel less the margin whatever the
/// envelope allows. One for the driver stage of `serve` and for the
/// simulated position-driven base of `fly` and `listen`.
pub struct DriveLimits {
    envelope: EnvelopeLimiter,
    actuators: ActuatorSpaceLimiter,
}

impl DriveLimits {
    /// At rest at neutral, stepped every `period_s`.
    pub fn new(config: &LoadedConfig, period_s: f64) -> anyhow::Result<Self> {
        Ok(Self {
            envelope: EnvelopeLimiter::new(config.envelope)?,
            actuators: driver_actuator_limits(config, period_s)?,
        })
    }

    /// The pose to command this period on the way to `target`.
    pub fn step(&mut self, target: &[f64; 6], period_s: f64) -> [f64; 6] {
        // Aim only at poses the actuators reach; the envelope's way there may
        // still leave that set, and the actuator limits brake it.
        let reachable = self.actuators.reachable_pose(&Pose::from(*target));
        self.envelope.step(&array6(reachable.as_slice()), period_s);
        let limited = self.actuators.apply(&enveloped_trajectory(&self.envelope));
        array6(limited.pose.as_slice())
    }

    /// Whether `pose`, the last command, is at rest at neutral: within
    /// [`PARK_POSE_AT_NEUTRAL`], the envelope slower than
    /// [`PARK_VELOCITY_AT_REST`] and every actuator on it.
    pub fn at_rest(&self, pose: &[f64; 6]) -> bool {
        at_neutral(pose, PARK_POSE_AT_NEUTRAL)
            && at_neutral(self.envelope.velocity(), PARK_VELOCITY_AT_REST)
            && self.actuators.following()
    }

    /// Steps on which the actuator limits braked a leg or arm off the envelope.
    pub fn governed_steps(&self) -> u64 {
        self.actuators.governed_steps()
    }
}

/// The envelope's output as a trajectory: its per-axis rates are Euler rates.
fn enveloped_trajectory(limiter: &EnvelopeLimiter) -> platform::TaskTrajectory {
    cueing::to_trajectory(&std::array::from_fn(|axis| Motion1 {
        value: limiter.position()[axis],
        rate: limiter.velocity()[axis],
        acceleration: limiter.acceleration()[axis],
    }))
}

/// Every element within `tolerance` of zero.
pub fn at_neutral(values: &[f64; 6], tolerance: f64) -> bool {
    values.iter().all(|value| value.abs() < tolerance)
}

/// The largest element's distance from zero (a pose's offset from neutral).
pub fn offset_from_neutral(values: &[f64]) -> f64 {
    values
        .iter()
        .fold(0.0, |largest, value| largest.max(value.abs()))
}

/// What a park that has faded out has come to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParkOutcome {
    /// The measured pose is within [`PARKED_AT_NEUTRAL`].
    Parked,
    /// Off neutral still; holding towards it.
    Holding,
    /// Still this far off (m, rad) after [`PARK_CONFIRM_TIMEOUT_S`] of holding.
    NotParked(f64),
}

/// The one rule for saying "parked", for the controller and the plant's parker:
/// only with the measured pose at neutral, else after holding towards it for
/// [`PARK_CONFIRM_TIMEOUT_S`], with how far off it is.
#[derive(Debug, Default)]
pub struct ParkCheck {
    faded_out_since: Option<f64>,
}

impl ParkCheck {
    /// Judges the measured pose at `now_s`, the fade being over.
    pub fn judge(&mut self, now_s: f64, measured_pose: &[f64; 6]) -> ParkOutcome {
        let since = *self.faded_out_since.get_or_insert(now_s);
        if at_neutral(measured_pose, PARKED_AT_NEUTRAL) {
            ParkOutcome::Parked
        } else if now_s - since > PARK_CONFIRM_TIMEOUT_S {
            ParkOutcome::NotParked(offset_from_neutral(measured_pose))
        } else {
            ParkOutcome::Holding
        }
    }
}

/// Whether a serve loop goes on after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Done,
}

/// One stage of a server as a periodic task: handed the time and whether (and
/// how) a stop was asked for, it does one period's work and says what it did on `out`.
pub trait Periodic {
    fn stage(&self) -> StageName;
    fn period_s(&self) -> f64;
    fn tick(&mut self, now_s: f64, stop: Stop, out: &mut dyn Write) -> anyhow::Result<Flow>;
}

/// Says `text` as `stage` at `now_s`.
pub fn say(out: &mut dyn Write, stage: StageName, now_s: f64, text: &str) -> anyhow::Result<()> {
    writeln!(out, "{}: t = {now_s:.3} s: {text}", stage.name())?;
    out.flush()?;
    Ok(())
}

/// Runs `task` on `clock` until it is done, or a forced stop.
pub fn run(
    task: &mut dyn Periodic,
    clock: &impl Clock,
    stop: &StopRequest,
    out: &mut dyn Write,
) -> anyhow::Result<()> {
    let mut ticker = Ticker::new(task.period_s(), clock.now_s());
    loop {
        let now_s = ticker.wait(clock);
        if task.tick(now_s, stop.at(now_s), out)? == Flow::Done {
            return Ok(());
        }
        if stop.forced() {
            let text = "second signal with --force: exiting without parking";
            return say(out, task.stage(), clock.now_s(), text);
        }
    }
}

/// What every serve loop is built from.
pub struct LoopContext<'a, T: Transport> {
    pub transport: &'a T,
    pub config: &'a LoadedConfig,
    pub peers: Arc<PeerStates>,
    /// Seconds without valid input before the platform fades to neutral.
    pub input_timeout_s: f64,
}

/// Writes `stage`'s output in a loaned sample and sends it; returns a copy of it
/// and the stage's detail.
fn publish_step<S: Stage, P: Publish<S::Output>>(
    stage: &mut S,
    now_s: f64,
    input: S::Input<'_>,
    publisher: &mut P,
) -> anyhow::Result<(S::Output, S::Detail)> {
    let mut sample = publisher.loan()?;
    let detail = stage.step(now_s, input, &mut sample)?;
    let output = *sample;
    publisher.send(sample)?;
    Ok((output, detail))
}

/// The washout on the newest aircraft motion, at its own rate.
pub struct CueingLoop<T: Transport> {
    motions: T::Subscriber<AircraftMotion>,
    references: T::Publisher<PlatformReference>,
    /// Gain changes from `serve`'s dashboard (the washout's or the MPC's),
    /// built and checked by `retune` and handed to the stage's mailbox.
    gain_changes: T::Subscriber<WashoutGainsChange>,
    mpc_gain_changes: T::Subscriber<MpcGainsChange>,
    last_gain_change: u64,
    last_mpc_gain_change: u64,
    retune: RetuneBuilder,
    /// The operator's hold from `serve`'s dashboard, and the stage's hold the
    /// newest one heard sets (none heard: not held).
    holds: T::Subscriber<OperatorHoldState>,
    hold: crate::clock::OperatorHold,
    cueing: CueingStage,
    peers: Arc<PeerStates>,
    input_timeout_s: f64,
    latest: Latest<AircraftMotion>,
    /// What the input was on the step before: lost, paused or running.
    was: AircraftInput,
}

impl<T: Transport> CueingLoop<T> {
    pub fn new(context: &LoopContext<'_, T>) -> anyhow::Result<Self> {
        let mut cueing = CueingStage::new(context.config)?;
        let (gains_mailbox, receiver) = crate::retune::gains_mailbox();
        let retune = RetuneBuilder::spawn(cueing.cueing().retune_base(), gains_mailbox)?;
        cueing.take_gains_from(receiver);
        let hold = crate::clock::OperatorHold::default();
        cueing.take_hold_from(hold.clone());
        Ok(Self {
            motions: context.transport.subscriber()?,
            references: context.transport.publisher()?,
            gain_changes: context.transport.subscriber()?,
            mpc_gain_changes: context.transport.subscriber()?,
            last_gain_change: 0,
            last_mpc_gain_change: 0,
            retune,
            holds: context.transport.subscriber()?,
            hold,
            cueing,
            peers: context.peers.clone(),
            input_timeout_s: context.input_timeout_s,
            latest: Latest::default(),
            was: AircraftInput::Lost,
        })
    }
}

impl<T: Transport> CueingLoop<T> {
    /// The gains in force.
    pub fn gains(&self) -> cueing::CueingGains {
        self.cueing.cueing().gains()
    }
}

/// Builds the cueing stage's gain changes on a thread of its own (an MPC
/// change takes milliseconds, about a washout step), checked as the config
/// loader would check them, and leaves them in the stage's mailbox; says what
/// became of each. One change is built at a time and at most one waits, the
/// newest, so a flood of changes neither queues up nor grows memory.
struct RetuneBuilder {
    requests: mpsc::SyncSender<cueing::CueingGains>,
    replies: mpsc::Receiver<String>,
    /// The newest change not yet handed to the builder.
    waiting: Option<cueing::CueingGains>,
}

impl RetuneBuilder {
    fn spawn(
        base: cueing::RetuneBase,
        mut mailbox: crate::retune::GainsSender,
    ) -> anyhow::Result<Self> {
        let (requests, inbox) = mpsc::sync_channel::<cueing::CueingGains>(1);
        let (outbox, replies) = mpsc::channel();
        std::thread::Builder::new()
            .name("retune".into())
            .spawn(move || {
                for gains in inbox {
                    let what = match gains {
                        cueing::CueingGains::Classical(_) => "washout gains",
                        cueing::CueingGains::Mpc(_) => "MPC gains",
                    };
                    let reply = match base.retune(&gains) {
                        Ok(retune) => {
                            mailbox.send(retune);
                            match gains {
                                cueing::CueingGains::Classical(_) => format!(
                                    "{what} changed: cross-fading to them over {} s",
                                    cueing::RETUNE_FADE_S
                                ),
                                cueing::CueingGains::Mpc(_) => {
                                    format!("{what} changed: planning with them from the next step")
                                }
                            }
                        }
                        Err(error) => format!("{what} refused: {error}"),
                    };
                    if outbox.send(reply).is_err() {
                        break;
                    }
                }
            })
            .context("cannot start the thread that builds gain changes")?;
        Ok(Self {
            requests,
            replies,
            waiting: None,
        })
    }

    /// Asks for `gains`, replacing any change still waiting.
    fn request(&mut self, gains: cueing::CueingGains) {
        self.waiting = Some(gains);
        self.hand_over();
    }

    /// Hands the waiting change to the builder if it has room; what it said
    /// of the changes built since the last call.
    fn hand_over(&mut self) -> mpsc::TryIter<'_, String> {
        if let Some(gains) = self.waiting.take()
            && let Err(mpsc::TrySendError::Full(gains)) = self.requests.try_send(gains)
        {
            self.waiting = Some(gains);
        }
        self.replies.try_iter()
    }
}

impl<T: Transport> Periodic for CueingLoop<T> {
    fn stage(&self) -> StageName {
        StageName::Cueing
    }

    fn period_s(&self) -> f64 {
        self.cueing.dt_s()
    }

    fn tick(&mut self, now_s: f64, stop: Stop, out: &mut dyn Write) -> anyhow::Result<Flow> {
        let stopping = stop.requested();
        if stopping {
            return Ok(Flow::Done);
        }
        self.latest.update(self.motions.latest()?, now_s);
        let input = if self.peers.any_lost(StageName::Cueing.watched()) {
            AircraftInput::Lost
        } else {
            aircraft_input(&self.latest, now_s, Some(self.input_timeout_s))
        };
        let origin_ns = match input {
            AircraftInput::Lost => 0,
            _ => self.latest.get().map_or(0, |motion| motion.origin_ns),
        };
        let text = match (&self.was, &input) {
            (AircraftInput::Lost, AircraftInput::Lost)
            | (AircraftInput::Paused, AircraftInput::Paused)
            | (AircraftInput::Running(_), AircraftInput::Running(_)) => None,
            (AircraftInput::Lost, _) => Some("input live: engaging"),
            (_, AircraftInput::Lost) => Some("no valid input: fading to neutral"),
            (_, AircraftInput::Paused) => Some("simulator paused: holding, then to neutral"),
            (AircraftInput::Paused, AircraftInput::Running(_)) => {
                Some("simulator running again: blending back in")
            }
        };
        if let Some(text) = text {
            say(out, StageName::Cueing, now_s, text)?;
        }
        self.was = input;
        if let Some(change) = self.gain_changes.latest()?
            && change.sequence != self.last_gain_change
        {
            self.last_gain_change = change.sequence;
            let gains = cueing::CueingGains::Classical(crate::retune::gains_of(&change));
            self.retune.request(gains);
        }
        if let Some(change) = self.mpc_gain_changes.latest()?
            && change.sequence != self.last_mpc_gain_change
        {
            self.last_mpc_gain_change = change.sequence;
            let gains = cueing::CueingGains::Mpc(crate::retune::mpc_gains_of(&change));
            self.retune.request(gains);
        }
        for text in self.retune.hand_over() {
            say(out, StageName::Cueing, now_s, &text)?;
        }
        if let Some(hold) = self.holds.latest()? {
            let held = hold.held != 0;
            if held != self.hold.held() {
                let text = if held {
                    self.hold.hold();
                    "operator's park: fading to neutral and holding there"
                } else {
                    self.hold.release();
                    "operator's engage: following the cueing again"
                };
                say(out, StageName::Cueing, now_s, text)?;
            }
        }
        let input = CueingInput {
            aircraft: &input,
            origin_ns,
        };
        publish_step(&mut self.cueing, now_s, input, &mut self.references)?;
        Ok(Flow::Continue)
    }
}

/// The 1 kHz controller: newest reference and feedback in, a command out. It
/// waits for the plant's first feedback, engages whenever input is live (the
/// engagement level blends from the neutral it holds, so a late start or a
/// return of input engages smoothly), and fades to neutral when input or an
/// upstream stage is lost, or a stop is asked for; it is done once parked. A
/// base that reports a fault is parked and never engaged again. Each time it
/// holds instead of engaging, it says why.
pub struct ControllerLoop<T: Transport> {
    references: T::Subscriber<PlatformReference>,
    feedback_in: T::Subscriber<LegFeedback>,
    input_status: T::Subscriber<InputStatus>,
    motions: Option<T::Subscriber<AircraftMotion>>,
    commands: T::Publisher<ActuatorCommand>,
    telemetry_out: T::Publisher<Telemetry>,
    config: LoadedConfig,
    scheme: Scheme,
    peers: Arc<PeerStates>,
    input_timeout_s: f64,
    log: Option<RunLog>,
    /// Built on the plant's first feedback.
    running: Option<(ControllerStage, LegFeedback)>,
    latest: Latest<PlatformReference>,
    /// The newest leg feedback and when it came: a frozen plant stops the controller.
    feedback_seen: Latest<LegFeedback>,
    /// Whether a stop that faded the platform out has parked it.
    park_check: ParkCheck,
    /// When the last tick ran: a controller held up for longer than the
    /// plant waits for commands starts over, if the plant has taken over.
    last_tick_s: Option<f64>,
    input_counts: InputStatus,
    status: ControllerStatus,
    /// The first fault mask the feedback reported: it never engages again.
    fault_mask: u32,
    /// Why it last held instead of engaging, as said.
    holding_because: Option<&'static str>,
    ticks: u64,
    telemetry_sequence: u64,
}

impl<T: Transport> ControllerLoop<T> {
    /// `log`, when given, records the controller's view of the run.
    pub fn new(
        context: &LoopContext<'_, T>,
        scheme: Scheme,
        log: Option<RunLog>,
    ) -> anyhow::Result<Self> {
        let transport = context.transport;
        Ok(Self {
            references: transport.subscriber()?,
            feedback_in: transport.subscriber()?,
            input_status: transport.subscriber()?,
            motions: match log {
                Some(_) => Some(transport.subscriber()?),
                None => None,
            },
            commands: transport.publisher()?,
            telemetry_out: transport.publisher()?,
            config: context.config.clone(),
            scheme,
            peers: context.peers.clone(),
            input_timeout_s: context.input_timeout_s,
            log,
            running: None,
            latest: Latest::default(),
            feedback_seen: Latest::default(),
            park_check: ParkCheck::default(),
            last_tick_s: None,
            input_counts: InputStatus::default(),
            status: ControllerStatus::Idle,
            fault_mask: 0,
            holding_because: None,
            ticks: 0,
            telemetry_sequence: 0,
        })
    }
}

impl<T: Transport> Periodic for ControllerLoop<T> {
    fn stage(&self) -> StageName {
        StageName::Controller
    }

    fn period_s(&self) -> f64 {
        self.config.control_period_s()
    }

    fn tick(&mut self, now_s: f64, stop: Stop, out: &mut dyn Write) -> anyhow::Result<Flow> {
        let stopping = stop.requested();
        let newest_feedback = self.feedback_seen.update(self.feedback_in.latest()?, now_s);
        let held_up_s = self.last_tick_s.map_or(0.0, |last_s| now_s - last_s);
        self.last_tick_s = Some(now_s);
        if held_up_s > COMMAND_TIMEOUT_S && self.running.is_some() {
            // Whether the plant took over meanwhile is what its newest reading
            // says. If it did, this state (shaped trajectory, observers,
            // engagement) is that old, and the platform has moved on without
            // it. A stall of the whole machine holds the plant up too: it then
            // never took over, its platform has not moved on in its own time,
            // and starting over at rest under a moving platform would jolt it.
            let taken_over = self
                .feedback_seen
                .get()
                .is_some_and(|feedback| !feedback.following());
            let text = if taken_over {
                self.running = None;
                format!(
                    "held up for {held_up_s:.3} s: the plant has taken over; starting over from the measured legs"
                )
            } else {
                format!(
                    "held up for {held_up_s:.3} s, and the plant with it (it still follows the commands): carrying on"
                )
            };
            say(out, StageName::Controller, now_s, &text)?;
        }
        // Commanding a dead or frozen plant would claim what nobody does.
        if self.peers.lost(StageName::Plant)
            || self
                .feedback_seen
                .silent(now_s, FEEDBACK_TIMEOUT_S, SILENT_TICKS)
        {
            let text = "plant lost: no new leg feedback; the controller stops";
            say(out, StageName::Controller, now_s, text)?;
            anyhow::bail!("the plant stage is lost or frozen");
        }
        let Some((stage, feedback)) = self.running.as_mut() else {
            let Some(feedback) = newest_feedback.or(self.feedback_seen.get().copied()) else {
                return Ok(if stopping { Flow::Done } else { Flow::Continue });
            };
            let stage = ControllerStage::new(&self.config, self.scheme, &feedback, 0.0)?;
            self.running = Some((stage, feedback));
            say(out, StageName::Controller, now_s, "controlling")?;
            return Ok(Flow::Continue);
        };
        let arrived = self.references.latest()?.map(|mut reference| {
            // Extrapolate from when it arrived: the stages' clocks are not shared.
            reference.time_ns = nanos_from_seconds(now_s);
            reference
        });
        self.latest.update(arrived, now_s);
        if let Some(newest) = newest_feedback {
            *feedback = newest;
        }
        if let Some(newest) = self.input_status.latest()? {
            self.input_counts = newest;
        }
        let upstream_lost = self.peers.any_lost(&StageName::UPSTREAM)
            || self.latest.stale(now_s, self.input_timeout_s);
        let reference = self.latest.get().filter(|_| !upstream_lost);
        if self.fault_mask == 0 && feedback.fault_mask != 0 {
            self.fault_mask = feedback.fault_mask;
        }
        let holding_because = if self.fault_mask != 0 {
            Some("the base reported a fault: parked until the server is restarted")
        } else if stopping {
            Some(match stop {
                Stop::Emergency => {
                    "emergency park asked for: parking as fast as the envelope allows"
                }
                _ => "stop asked for: parking",
            })
        } else if !feedback.following() {
            Some(
                "the base is not following commands (on its brakes, or parking itself): holding neutral",
            )
        } else if self.peers.any_lost(&StageName::UPSTREAM) {
            Some("an upstream stage is lost: holding neutral")
        } else if reference.is_none() {
            Some("no fresh reference from the cueing stage: holding neutral")
        } else if reference.is_some_and(|reference| reference.engaged == 0) {
            Some("no valid input at the cueing stage: holding neutral")
        } else {
            None
        };
        if holding_because != self.holding_because {
            let text = match holding_because {
                Some(why) => format!("not engaged: {why}"),
                None => "input live: engaging".to_string(),
            };
            say(out, StageName::Controller, now_s, &text)?;
            self.holding_because = holding_because;
        }
        let input = ControllerInput {
            reference,
            feedback,
            park: holding_because.is_some(),
            emergency: stop == Stop::Emergency,
        };
        let (command, control) = publish_step(stage, now_s, input, &mut self.commands)?;
        if let Some(log) = self.log.as_mut() {
            if let Some(motions) = self.motions.as_mut() {
                while let Some(motion) = motions.receive()? {
                    log.write(now_s, &Frame::AircraftMotion(motion))?;
                }
            }
            if let Some(reference) = arrived {
                log.write(now_s, &Frame::PlatformReference(reference))?;
            }
            log.write(now_s, &Frame::LegFeedback(*feedback))?;
            log.write(now_s, &Frame::ActuatorCommand(command))?;
        }
        let status = ControllerStatus::try_from(command.status).unwrap_or(self.status);
        if status != self.status {
            say(
                out,
                StageName::Controller,
                now_s,
                &format!("controller {status:?}"),
            )?;
            self.status = status;
        }
        self.ticks += 1;
        if self.ticks.is_multiple_of(10) {
            let mut sample = self.telemetry_out.loan()?;
            *sample = telemetry(
                self.telemetry_sequence,
                reference.map_or([0.0; 6], |reference| reference.pose),
                &control,
                feedback,
                &command,
                [
                    self.input_counts.accepted,
                    self.input_counts.dropped_total(),
                ],
            );
            if let Some(log) = self.log.as_mut() {
                log.write(now_s, &Frame::Telemetry(*sample))?;
            }
            self.telemetry_out.send(sample)?;
            self.telemetry_sequence += 1;
        }
        if stopping && status == ControllerStatus::Idle {
            let measured: [f64; 6] = array6(control.measured_pose.as_slice());
            match self.park_check.judge(now_s, &measured) {
                ParkOutcome::Parked => {}
                ParkOutcome::Holding => return Ok(Flow::Continue),
                ParkOutcome::NotParked(offset) => {
                    let text =
                        format!("not parked: the platform is {offset:.4} (m, rad) off neutral");
                    say(out, StageName::Controller, now_s, &text)?;
                    anyhow::bail!("the platform did not come back to neutral");
                }
            }
            say(out, StageName::Controller, now_s, "parked")?;
            if let Some(log) = self.log.take() {
                let path = log.finish()?;
                say(
                    out,
                    StageName::Controller,
                    now_s,
                    &format!("logged {}", path.display()),
                )?;
            }
            return Ok(Flow::Done);
        }
        Ok(Flow::Continue)
    }
}

/// The simulated motion base. It holds still on its brakes until commands
/// arrive, and parks itself if the controller is lost: the park supervisor.
pub struct PlantLoop<T: Transport> {
    commands: T::Subscriber<ActuatorCommand>,
    feedback_out: T::Publisher<LegFeedback>,
    plant: PlantStage,
    config: LoadedConfig,
    peers: Arc<PeerStates>,
    forward_kinematics: ForwardKinematics,
    last_command: Latest<ActuatorCommand>,
    /// Its own controller and the pose it parks from, while the controller is lost.
    parker: Option<ControllerStage>,
    /// Whether the parker, once faded out, has parked the platform.
    parker_check: ParkCheck,
    parked: bool,
}

impl<T: Transport> PlantLoop<T> {
    /// The plant at neutral on its brakes; its first reading is published at
    /// once, flagged as its ticks flag theirs, so it says it does not follow
    /// commands yet: a controller that starts before the plant's first tick
    /// must not engage on it.
    pub fn new(context: &LoopContext<'_, T>) -> anyhow::Result<Self> {
        let mut plant = PlantStage::new(context.config)?;
        plant.set_brakes(true);
        let mut plant_loop = Self {
            commands: context.transport.subscriber()?,
            feedback_out: context.transport.publisher::<LegFeedback>()?,
            plant,
            config: context.config.clone(),
            peers: context.peers.clone(),
            forward_kinematics: ForwardKinematics::new(),
            last_command: Latest::default(),
            parker: None,
            parker_check: ParkCheck::default(),
            parked: false,
        };
        let first = LegFeedback {
            flags: plant_loop.flags(),
            ..*plant_loop.plant.feedback()
        };
        plant_loop.feedback_out.publish(&first)?;
        Ok(plant_loop)
    }

    /// Its readings' flags: [`LegFeedback::NOT_FOLLOWING`] unless a
    /// controller's commands drive it (none yet, its own parker, or parked).
    fn flags(&self) -> u32 {
        let following = self.parker.is_none() && !self.parked && self.last_command.get().is_some();
        if following {
            0
        } else {
            LegFeedback::NOT_FOLLOWING
        }
    }

    /// The plant, for what it truly does (tests).
    pub fn plant(&self) -> &PlantStage {
        &self.plant
    }

    /// Whether it has parked itself (or been left parked) and holds on its brakes.
    pub fn parked(&self) -> bool {
        self.parked
    }
}

impl<T: Transport> Periodic for PlantLoop<T> {
    fn stage(&self) -> StageName {
        StageName::Plant
    }

    fn period_s(&self) -> f64 {
        self.config.control_period_s()
    }

    fn tick(&mut self, now_s: f64, stop: Stop, out: &mut dyn Write) -> anyhow::Result<Flow> {
        let stopping = stop.requested();
        let arrived = self.last_command.update(self.commands.latest()?, now_s);
        // A controller's commands take over from the brakes, once a park the
        // plant started itself has finished: a controller that comes back (a
        // new one, or one that was held up) does not know where the parker
        // has taken the platform.
        if arrived.is_some() && self.parker.is_none() {
            if self.parker.take().is_some() || self.parked {
                let text = "controller back: following its commands";
                say(out, StageName::Plant, now_s, text)?;
            }
            self.parked = false;
            self.plant.set_brakes(false);
        }
        let controller_lost = self.peers.lost(StageName::Controller)
            || self
                .last_command
                .silent(now_s, COMMAND_TIMEOUT_S, SILENT_TICKS);
        let left_parked = self
            .last_command
            .get()
            .is_some_and(|command| command.status == u32::from(ControllerStatus::Idle));
        if controller_lost && left_parked && !self.parked {
            let text = "controller left the platform parked: holding on the brakes";
            say(out, StageName::Plant, now_s, text)?;
            self.parked = true;
            self.plant.set_brakes(true);
        }
        if controller_lost
            && self.last_command.get().is_some()
            && self.parker.is_none()
            && !self.parked
        {
            let legs = LegVector::from(self.plant.feedback().leg_length_m);
            let pose = self
                .forward_kinematics
                .solve(self.plant.model(), &legs)
                .context("forward kinematics of the measured legs")?;
            let mut stage = ControllerStage::new(
                &self.config,
                Scheme::FdoRtsDirectionPreserving,
                self.plant.feedback(),
                1.0,
            )?;
            // The parker stands for the base's own servo loop, which measures
            // its actuators' speeds: it takes the platform over as it moves and
            // brings it to rest, never stopping it dead.
            stage.start_on(&TaskTrajectory {
                pose,
                twist: self.plant.truth().twist,
                twist_rate: Twist::zeros(),
            })?;
            self.parker = Some(stage);
            say(out, StageName::Plant, now_s, "controller lost: parking")?;
        }
        let mut command = ActuatorCommand::default();
        if let Some(stage) = &mut self.parker {
            let feedback = *self.plant.feedback();
            let input = ControllerInput {
                reference: None,
                feedback: &feedback,
                park: true,
                emergency: false,
            };
            let control = stage.step(now_s, input, &mut command)?;
            if command.status == u32::from(ControllerStatus::Idle) {
                // Faded out; the brakes lock once the platform is at neutral,
                // or after holding towards it for PARK_CONFIRM_TIMEOUT_S.
                let measured: [f64; 6] = array6(control.measured_pose.as_slice());
                let text = match self.parker_check.judge(now_s, &measured) {
                    ParkOutcome::Parked => Some("parked at neutral".to_string()),
                    ParkOutcome::Holding => None,
                    ParkOutcome::NotParked(offset) => Some(format!(
                        "not parked: holding on the brakes {offset:.4} (m, rad) off neutral"
                    )),
                };
                if let Some(text) = text {
                    say(out, StageName::Plant, now_s, &text)?;
                    self.parker = None;
                    self.parker_check = ParkCheck::default();
                    self.parked = true;
                    self.plant.set_brakes(true);
                }
            }
        } else if let Some(last) = self.last_command.get().filter(|_| !self.parked) {
            command = *last;
        }
        let flags = self.flags();
        let mut sample = self.feedback_out.loan()?;
        self.plant.step(now_s, &command, &mut sample)?;
        sample.flags |= flags;
        self.feedback_out.send(sample)?;
        let controller_gone = !self.peers.alive(StageName::Controller);
        if stopping && controller_gone && self.parker.is_none() {
            return Ok(Flow::Done);
        }
        Ok(Flow::Continue)
    }
}

/// Drives a motion base (a Moog-style base, a DIY rig, or the simulated base)
/// through [`Driver`]. The newest reference goes through the envelope and the
/// actuator-space limits (`[washout.workspace]`: each leg or arm braked before
/// its travel less the margin, whatever the envelope allows) to the base at the
/// driver's rate. It engages whenever input is live and the base is
/// idle (again after an input gap, never after a fault), ramps in along the
/// envelope from neutral, and on a stop, input loss or a dead upstream stage
/// fades to neutral and parks. Each time live input does not engage it, it says why.
pub struct DriverLoop<T: Transport> {
    references: T::Subscriber<PlatformReference>,
    feedback_out: T::Publisher<LegFeedback>,
    driver: Box<dyn Driver>,
    period_s: f64,
    model: platform::PlatformModel,
    limits: DriveLimits,
    peers: Arc<PeerStates>,
    input_timeout_s: f64,
    latest: Latest<PlatformReference>,
    state: DriveState,
    reported_fault: bool,
    engage_requested: bool,
    parking_since: Option<f64>,
    /// Why live input last did not engage the base, as said.
    waiting_because: Option<&'static str>,
    sequence: u64,
}

impl<T: Transport> DriverLoop<T> {
    /// `driver` stepped every `period_s`.
    pub fn new(
        context: &LoopContext<'_, T>,
        driver: Box<dyn Driver>,
        period_s: f64,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            references: context.transport.subscriber()?,
            feedback_out: context.transport.publisher()?,
            driver,
            period_s,
            model: context.config.model.clone(),
            limits: DriveLimits::new(context.config, period_s)?,
            peers: context.peers.clone(),
            input_timeout_s: context.input_timeout_s,
            latest: Latest::default(),
            state: DriveState::Idle,
            reported_fault: false,
            engage_requested: false,
            parking_since: None,
            waiting_because: None,
            sequence: 0,
        })
    }

    /// The base's state as it last reported it.
    pub fn state(&self) -> DriveState {
        self.state
    }
}

impl<T: Transport> Periodic for DriverLoop<T> {
    fn stage(&self) -> StageName {
        StageName::Driver
    }

    fn period_s(&self) -> f64 {
        self.period_s
    }

    fn tick(&mut self, now_s: f64, stop: Stop, out: &mut dyn Write) -> anyhow::Result<Flow> {
        let stopping = stop.requested();
        self.latest.update(self.references.latest()?, now_s);
        let upstream_lost = self.peers.any_lost(StageName::Driver.watched());
        let live_reference = self
            .latest
            .fresh(now_s, Some(self.input_timeout_s))
            .filter(|reference| reference.engaged != 0 && !upstream_lost);
        let live = live_reference.is_some();
        let follow = live && !stopping && self.state == DriveState::Engaged;
        let target = match live_reference {
            Some(reference) if follow => reference.pose,
            _ => [0.0; 6],
        };
        let pose = self.limits.step(&target, self.period_s);
        let at_rest = self.limits.at_rest(&pose);
        let wants_park = stopping || (!live && self.engage_requested);
        if wants_park && at_rest && self.parking_since.is_none() {
            self.driver.park();
            self.engage_requested = false;
            self.parking_since = Some(now_s);
        }
        // Engage on live input from an idle base, never after a fault.
        let waiting_because = if !live || stopping || self.engage_requested {
            None
        } else if self.reported_fault {
            Some("the base faulted: not engaging until the server is restarted")
        } else if self.state != DriveState::Idle {
            Some("waiting for the base to be idle before engaging")
        } else if !at_rest {
            Some("waiting for the envelope to settle at neutral")
        } else {
            None
        };
        if waiting_because != self.waiting_because {
            if let Some(why) = waiting_because {
                say(out, StageName::Driver, now_s, &format!("input live, {why}"))?;
            }
            self.waiting_because = waiting_because;
        }
        if live && !stopping && !self.engage_requested && waiting_because.is_none() {
            self.driver.engage();
            self.engage_requested = true;
            self.parking_since = None;
        }
        let command = drive_command(&self.model, pose);
        let feedback = self.driver.step(now_s, &command)?;
        if feedback.state != self.state {
            let text = match self.driver.base_status() {
                Some(status) => format!("base {:?} ({status})", feedback.state),
                None => format!("base {:?}", feedback.state),
            };
            say(out, StageName::Driver, now_s, &text)?;
            self.state = feedback.state;
        }
        if let Some(fault) = self.driver.fault()
            && !self.reported_fault
        {
            say(
                out,
                StageName::Driver,
                now_s,
                &format!("base fault: {fault}; parking"),
            )?;
            self.reported_fault = true;
            self.engage_requested = false;
        }
        if let Some(pose) = feedback.pose {
            let measured = self.model.legs(&Pose::from(pose));
            let mut sample = self.feedback_out.loan()?;
            *sample = LegFeedback {
                sequence: self.sequence,
                time_ns: nanos_from_seconds(now_s),
                leg_length_m: array6(measured.lengths_m.as_slice()),
                fault_mask: u32::from(self.reported_fault),
                flags: if self.state == DriveState::Engaged {
                    0
                } else {
                    LegFeedback::NOT_FOLLOWING
                },
            };
            self.feedback_out.send(sample)?;
            self.sequence += 1;
        }
        let parked = self.state == DriveState::Idle && !self.engage_requested;
        let gave_up = self
            .parking_since
            .is_some_and(|since| now_s - since > PARK_CONFIRM_TIMEOUT_S);
        if stopping && (parked || gave_up) {
            let text = if parked {
                "parked"
            } else {
                "park not confirmed"
            };
            say(out, StageName::Driver, now_s, text)?;
            return Ok(Flow::Done);
        }
        Ok(Flow::Continue)
    }
}

/// An open-loop rig's way back to neutral after its driver stage died: from
/// rest where the last frame left it (such a rig holds its last frame, so it
/// stopped there), inside the envelope, ending at rest at neutral.
pub struct NeutralFade {
    limiter: EnvelopeLimiter,
    model: platform::PlatformModel,
    /// Where it starts, off neutral by this much (m, rad).
    pub start_offset: f64,
}

impl NeutralFade {
    /// From the pose whose legs the rig was last sent.
    pub fn from_feedback(config: &LoadedConfig, last: &LegFeedback) -> anyhow::Result<Self> {
        let pose = ForwardKinematics::new()
            .solve(&config.model, &LegVector::from(last.leg_length_m))
            .context("forward kinematics of the rig's last leg lengths")?;
        let pose = array6(pose.as_slice());
        Ok(Self {
            limiter: EnvelopeLimiter::at_rest(config.envelope, &pose)
                .context("the rig's last pose")?,
            model: config.model.clone(),
            start_offset: offset_from_neutral(&pose),
        })
    }

    /// The next period's command, or `None` once at rest at neutral.
    pub fn step(&mut self, dt_s: f64) -> Option<DriveCommand> {
        let at_rest = at_neutral(self.limiter.position(), PARK_POSE_AT_NEUTRAL)
            && at_neutral(self.limiter.velocity(), PARK_VELOCITY_AT_REST);
        if at_rest {
            return None;
        }
        let pose = self.limiter.step(&[0.0; 6], dt_s);
        Some(drive_command(&self.model, pose))
    }
}
