//! Frames for `motioncue serve`, from the stages' own messages: one more
//! subscriber on the telemetry, aircraft-motion and input-status services,
//! which never holds up a publisher (iceoryx2 overwrites the oldest sample).

use std::time::Instant;

use ipc::transport::{Subscribe, Transport};
use ipc::{AircraftMotion, InputStatus, Telemetry, seconds_from_nanos};
use pipeline::input::{Latest, aircraft_input, cue_input};

use crate::feed::{FrameWriter, Perception};
use crate::frame::{Engagement, Frame, InputState, Motion};

/// Reads the newest messages when polled, and writes a frame on new telemetry.
pub struct ServeFeed<T: Transport> {
    writer: FrameWriter,
    telemetry: T::Subscriber<Telemetry>,
    motions: T::Subscriber<AircraftMotion>,
    input_status: T::Subscriber<InputStatus>,
    latest_motion: Latest<AircraftMotion>,
    input_timeout_s: f64,
    /// The aircraft's perceived motion, stepped once a frame.
    perception: Perception,
    frame: Frame,
    started: Instant,
}

impl<T: Transport> ServeFeed<T> {
    /// Polled every `poll_period_s`; input older than `input_timeout_s` is lost.
    pub fn new(
        transport: &T,
        writer: FrameWriter,
        poll_period_s: f64,
        input_timeout_s: f64,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            writer,
            telemetry: transport.subscriber()?,
            motions: transport.subscriber()?,
            input_status: transport.subscriber()?,
            latest_motion: Latest::default(),
            input_timeout_s,
            perception: Perception::new(poll_period_s),
            frame: Frame::default(),
            started: Instant::now(),
        })
    }

    /// Takes in what arrived; `parking` when a stop was asked for.
    pub fn poll(&mut self, parking: bool) -> anyhow::Result<()> {
        let now_s = self.started.elapsed().as_secs_f64();
        self.latest_motion.update(self.motions.latest()?, now_s);
        if let Some(status) = self.input_status.latest()? {
            self.frame.input_accepted = status.accepted;
            self.frame.input_dropped = status.dropped;
        }
        let Some(telemetry) = self.telemetry.latest()? else {
            return Ok(());
        };
        let input = aircraft_input(&self.latest_motion, now_s, Some(self.input_timeout_s));
        let aircraft = self
            .latest_motion
            .get()
            .map_or(Motion::from(cueing::CueInput::AT_REST), |motion| {
                Motion::from(cue_input(motion))
            });
        let frame = &mut self.frame;
        apply_telemetry(frame, &telemetry, parking);
        frame.time_s = seconds_from_nanos(telemetry.time_ns);
        frame.aircraft = aircraft;
        frame.perceived_aircraft = self.perception.step_one(&aircraft);
        frame.input = InputState::of(&input);
        self.writer.write(*frame);
        Ok(())
    }
}

/// What a telemetry snapshot tells of the platform; `parking` when a stop was
/// asked for.
pub(crate) fn apply_telemetry(frame: &mut Frame, telemetry: &Telemetry, parking: bool) {
    frame.commanded_pose = telemetry.reference_pose;
    frame.achieved_pose = telemetry.measured_pose;
    frame.leg_length_m = telemetry.leg_length_m;
    frame.leg_force_n = Some(telemetry.leg_force_n);
    frame.saturated_mask = telemetry.saturated_mask;
    frame.input_accepted = frame.input_accepted.max(telemetry.input_accepted);
    frame.engagement = Engagement::from_status(telemetry.status, parking);
}
