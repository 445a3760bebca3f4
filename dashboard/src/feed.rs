//! Handing frames from the control loop to the server without a lock: a
//! triple buffer, written at a decimated rate. The writer never waits and
//! never allocates; the server reads the newest frame when it wants one, and
//! frames it had no time for are simply overwritten.

use cueing::AircraftInput;
use cueing::perception::{FidelityStream, MotionSample};
use ipc::InputStatus;
use motion_base::DriveState;
use pipeline::clock::{OperatorHold, Stop};
use pipeline::lockstep::Tick;
use pipeline::position_lockstep::PositionTick;
use platform::PlatformModel;

use crate::frame::{Engagement, Frame, InputState, Motion};

/// Frames at most this often (Hz): within the 30-60 Hz the page draws at.
pub const FRAME_RATE_HZ: f64 = 50.0;

/// The control loop's end of the hand-over.
pub struct FrameWriter {
    input: triple_buffer::Input<Frame>,
    sequence: u64,
}

/// The server's end: the newest frame written.
pub struct FrameReader {
    output: triple_buffer::Output<Frame>,
}

/// A writer and its reader.
pub fn frame_channel() -> (FrameWriter, FrameReader) {
    let (input, output) = triple_buffer::triple_buffer(&Frame::default());
    (FrameWriter { input, sequence: 0 }, FrameReader { output })
}

impl FrameWriter {
    /// Hands `frame` over, numbered; overwrites one the server has not read.
    pub fn write(&mut self, mut frame: Frame) {
        self.sequence += 1;
        frame.sequence = self.sequence;
        self.input.write(frame);
    }
}

impl FrameReader {
    /// The newest frame, when one came since the last call.
    pub fn newest(&mut self) -> Option<Frame> {
        self.output
            .update()
            .then(|| *self.output.peek_output_buffer())
    }
}

impl InputState {
    pub fn of(input: &AircraftInput) -> Self {
        match input {
            AircraftInput::Running(_) => InputState::Running,
            AircraftInput::Paused => InputState::Paused,
            AircraftInput::Lost => InputState::Lost,
        }
    }
}

impl From<MotionSample> for Motion {
    fn from(sample: MotionSample) -> Self {
        Motion {
            specific_force_mps2: sample.specific_force_mps2,
            angular_velocity_rad_s: sample.angular_velocity_rad_s,
        }
    }
}

impl From<cueing::CueInput> for Motion {
    fn from(input: cueing::CueInput) -> Self {
        Motion {
            specific_force_mps2: input.specific_force_mps2,
            angular_velocity_rad_s: input.angular_velocity_rad_s,
        }
    }
}

/// Perceived motion of the aircraft and of the platform, one step at a time,
/// as the summaries score it (`cueing::scoring`): the vestibular models at
/// unit static gain with the 1 g removed, so both read 0 at rest, in m/s^2 and
/// rad/s. Started at the first step.
pub(crate) struct Perception {
    /// `None` if the models could not be built for this period.
    stream: Option<FidelityStream>,
}

impl Perception {
    pub(crate) fn new(dt_s: f64) -> Self {
        Self {
            stream: FidelityStream::new(dt_s).ok(),
        }
    }

    /// The aircraft's alone (the platform's is taken at rest).
    pub(crate) fn step_one(&mut self, aircraft: &Motion) -> Option<Motion> {
        let rest = Motion::from(cueing::CueInput::AT_REST);
        self.step(aircraft, &rest).map(|[aircraft, _]| aircraft)
    }

    /// The aircraft's and the platform's; `None` for a pair the models refuse
    /// (not finite).
    pub(crate) fn step(&mut self, aircraft: &Motion, platform: &Motion) -> Option<[Motion; 2]> {
        let sample = |motion: &Motion| MotionSample {
            specific_force_mps2: motion.specific_force_mps2,
            angular_velocity_rad_s: motion.angular_velocity_rad_s,
        };
        let scored = self
            .stream
            .as_mut()?
            .push(&sample(aircraft), &sample(platform))
            .ok()?;
        let motion = |channels: [f64; 6]| Motion {
            specific_force_mps2: [channels[0], channels[1], channels[2]],
            angular_velocity_rad_s: [channels[3], channels[4], channels[5]],
        };
        Some([motion(scored.aircraft), motion(scored.platform)])
    }
}

/// What one tick of a one-process run (`fly`, `listen`, `replay`) shows,
/// besides the tick itself.
#[derive(Debug, Clone, Copy)]
pub struct TickContext<'a> {
    /// The input counts, for runs with UDP sources.
    pub input_status: Option<&'a InputStatus>,
    pub stop: Stop,
    /// When the run started on the wall clock.
    pub started: std::time::Instant,
}

/// Frames from the lockstep pipeline's ticks, at most [`FRAME_RATE_HZ`]; the
/// perception models step at every washout step.
pub struct LockstepFeed {
    writer: FrameWriter,
    perception: Perception,
    next_frame_s: f64,
    /// The frame being built; its engagement is the one last written.
    frame: Frame,
    /// The operator's hold, for a run with controls.
    hold: Option<OperatorHold>,
}

impl LockstepFeed {
    /// `washout_dt_s` is the cueing stage's period; `hold` the operator's,
    /// for a run with controls.
    pub fn new(writer: FrameWriter, washout_dt_s: f64, hold: Option<OperatorHold>) -> Self {
        Self {
            writer,
            perception: Perception::new(washout_dt_s),
            next_frame_s: 0.0,
            frame: Frame::default(),
            hold,
        }
    }

    /// Takes one tick in; writes a frame when one is due, and at once when
    /// the engagement changes (a park can end on any control tick).
    pub fn tick(&mut self, tick: &Tick<'_>, context: TickContext<'_>) {
        let held = self.held();
        let parking = context.stop.requested() || held;
        let engagement = Engagement::from_status(tick.command.status, parking);
        if let Some((reference, record)) = tick.stepped {
            self.take_motion(
                reference.pose,
                &record.control.measured_pose,
                record.aircraft,
                record.achieved,
            );
        }
        if !self.due(tick.time_s, tick.stepped.is_some(), engagement, held) {
            return;
        }
        let frame = &mut self.frame;
        frame.leg_length_m = tick.feedback.leg_length_m;
        frame.leg_force_n = Some(tick.command.leg_force_n);
        frame.saturated_mask = tick.command.saturated_mask;
        self.write(
            tick.time_s,
            &tick.input,
            engagement,
            held,
            tick.gains,
            &context,
        );
    }

    /// Takes one tick of a position-driven run (`fly` on a crank-arm rig or a
    /// linear rig without a payload) in, on `input`: the legs or arms where the
    /// simulated base has them, and its state.
    pub fn position_tick(
        &mut self,
        tick: &PositionTick<'_>,
        input: &AircraftInput,
        model: &PlatformModel,
        context: TickContext<'_>,
    ) {
        let held = self.held();
        let parking = context.stop.requested() || held;
        // The base follows the cueing while engaged and nothing parks it (held,
        // it follows a neutral target).
        let (engagement, driver) = Engagement::of_driven_base(
            tick.base_state == DriveState::Faulted,
            tick.base_state == DriveState::Engaged && !parking,
            &self.frame.achieved_pose,
            parking,
        );
        if let Some(record) = tick.stepped {
            self.take_motion(
                pipeline::stages::array6(record.cue.reference.pose.as_slice()),
                &record.trajectory.pose,
                record.aircraft,
                record.achieved,
            );
            let frame = &mut self.frame;
            let positions = pipeline::stages::array6(record.positions.as_slice());
            match model.crank_arms() {
                Some(arms) => {
                    frame.arm_angle_rad = Some(positions);
                    frame.arm_tips_m = Some(std::array::from_fn(|index| {
                        let tip = arms.arms()[index].tip_m(positions[index]);
                        [tip.x, tip.y, tip.z]
                    }));
                    frame.leg_length_m = pipeline::stages::array6(
                        model.legs(&record.trajectory.pose).lengths_m.as_slice(),
                    );
                }
                None => frame.leg_length_m = positions,
            }
        }
        if !self.due(tick.time_s, tick.stepped.is_some(), engagement, held) {
            return;
        }
        let frame = &mut self.frame;
        frame.leg_force_n = None;
        frame.saturated_mask = 0;
        frame.driver = Some(driver);
        self.write(tick.time_s, input, engagement, held, tick.gains, &context);
    }

    fn held(&self) -> bool {
        self.hold.as_ref().is_some_and(OperatorHold::held)
    }

    /// A washout step's poses and motion, and their perception.
    fn take_motion(
        &mut self,
        commanded_pose: [f64; 6],
        achieved_pose: &platform::Pose,
        aircraft: cueing::CueInput,
        achieved: MotionSample,
    ) {
        let aircraft = Motion::from(aircraft);
        let platform = Motion::from(achieved);
        let perceived = self.perception.step(&aircraft, &platform);
        let frame = &mut self.frame;
        frame.commanded_pose = commanded_pose;
        frame.achieved_pose = pipeline::stages::array6(achieved_pose.as_slice());
        frame.aircraft = aircraft;
        frame.platform = Some(platform);
        frame.perceived_aircraft = perceived.map(|[aircraft, _]| aircraft);
        frame.perceived_platform = perceived.map(|[_, platform]| platform);
    }

    /// Whether to write a frame at `time_s`: on a washout step once a frame
    /// period has passed, or at once when the engagement or the hold changed.
    fn due(&mut self, time_s: f64, stepped: bool, engagement: Engagement, held: bool) -> bool {
        let changed = engagement != self.frame.engagement || held != self.frame.held;
        let due = stepped && time_s + 1e-9 >= self.next_frame_s;
        if due {
            self.next_frame_s = time_s + 1.0 / FRAME_RATE_HZ;
        }
        due || changed
    }

    /// Fills in what every frame has and writes it.
    fn write(
        &mut self,
        time_s: f64,
        input: &AircraftInput,
        engagement: Engagement,
        held: bool,
        gains: cueing::CueingGains,
        context: &TickContext<'_>,
    ) {
        let frame = &mut self.frame;
        frame.time_s = time_s;
        frame.input = InputState::of(input);
        if let Some(status) = context.input_status {
            frame.input_accepted = status.accepted;
            frame.input_dropped = status.dropped;
        }
        frame.engagement = engagement;
        frame.held = held;
        frame.set_gains(gains);
        frame.real_time_factor = Some(time_s / context.started.elapsed().as_secs_f64().max(1e-9));
        self.writer.write(*frame);
    }
}
