//! Frames for `motioncue serve`, from the stages' own messages: one more
//! subscriber on the telemetry, aircraft-motion, input-status, reference and
//! leg-feedback services, which never holds up a publisher (iceoryx2
//! overwrites the oldest sample). With the simulated plant, a frame follows
//! each telemetry snapshot; driving a motion base (no controller, so no
//! telemetry), each new leg feedback from the driver stage.

use std::time::Instant;

use ipc::transport::{Subscribe, Transport};
use ipc::{
    AircraftMotion, InputStatus, LegFeedback, PlatformReference, Telemetry, seconds_from_nanos,
};
use pipeline::LoadedConfig;
use pipeline::input::{Latest, aircraft_input, cue_input};
use platform::{ForwardKinematics, LegVector, PlatformModel, Pose, TaskTrajectory, Twist};

use crate::feed::{FrameWriter, Perception};
use crate::frame::{Engagement, Frame, InputState, Motion};

/// Reads the newest messages when polled, and writes a frame on new telemetry
/// or, driving a base, on new leg feedback.
pub struct ServeFeed<T: Transport> {
    writer: FrameWriter,
    telemetry: T::Subscriber<Telemetry>,
    motions: T::Subscriber<AircraftMotion>,
    input_status: T::Subscriber<InputStatus>,
    references: T::Subscriber<PlatformReference>,
    feedback: T::Subscriber<LegFeedback>,
    latest_motion: Latest<AircraftMotion>,
    latest_reference: Option<PlatformReference>,
    input_timeout_s: f64,
    /// The aircraft's and the commanded platform's perceived motion, stepped
    /// once a frame.
    perception: Perception,
    model: PlatformModel,
    forward_kinematics: ForwardKinematics,
    head_m: [f64; 3],
    frame: Frame,
    started: Instant,
}

impl<T: Transport> ServeFeed<T> {
    /// Polled every `poll_period_s`; input older than `input_timeout_s` is
    /// lost; `config` gives the rig and the pilot's head.
    pub fn new(
        transport: &T,
        writer: FrameWriter,
        config: &LoadedConfig,
        poll_period_s: f64,
        input_timeout_s: f64,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            writer,
            telemetry: transport.subscriber()?,
            motions: transport.subscriber()?,
            input_status: transport.subscriber()?,
            references: transport.subscriber()?,
            feedback: transport.subscriber()?,
            latest_motion: Latest::default(),
            latest_reference: None,
            input_timeout_s,
            perception: Perception::new(poll_period_s),
            model: config.model.clone(),
            forward_kinematics: ForwardKinematics::new(),
            head_m: config.washout.head_position_m,
            frame: Frame::default(),
            started: Instant::now(),
        })
    }

    /// The gains `serve` started with or last sent to the cueing stage
    /// (which checks each change as the page did), for the page.
    pub fn set_gains(&mut self, gains: cueing::CueingGains) {
        self.frame.set_gains(gains);
    }

    /// Takes in what arrived; `stopping` when a stop was asked for, `held`
    /// while the operator holds the platform at neutral (either parks it).
    pub fn poll(&mut self, stopping: bool, held: bool) -> anyhow::Result<()> {
        let parking = stopping || held;
        self.frame.held = held;
        let now_s = self.started.elapsed().as_secs_f64();
        self.latest_motion.update(self.motions.latest()?, now_s);
        if let Some(status) = self.input_status.latest()? {
            self.frame.input_accepted = status.accepted;
            self.frame.input_dropped = status.dropped;
        }
        if let Some(reference) = self.references.latest()? {
            self.latest_reference = Some(reference);
        }
        let telemetry = self.telemetry.latest()?;
        let feedback = self.feedback.latest()?;
        match (&telemetry, &feedback) {
            (Some(telemetry), _) => {
                apply_telemetry(&mut self.frame, telemetry, parking);
                self.frame.time_s = seconds_from_nanos(telemetry.time_ns);
            }
            // No controller: the driver stage's feedback is what the base did.
            (None, Some(feedback)) => self.apply_driver_feedback(feedback, parking),
            (None, None) => return Ok(()),
        }
        let input = aircraft_input(&self.latest_motion, now_s, Some(self.input_timeout_s));
        let aircraft = self
            .latest_motion
            .get()
            .map_or(Motion::from(cueing::CueInput::AT_REST), |motion| {
                Motion::from(cue_input(motion))
            });
        // The platform's motion at the head, as the cueing commands it.
        let platform = self.latest_reference.as_ref().map(|reference| {
            Motion::from(cueing::head_motion(
                &TaskTrajectory {
                    pose: Pose::from(reference.pose),
                    twist: Twist::from(reference.twist),
                    twist_rate: Twist::from(reference.twist_rate),
                },
                &self.head_m,
            ))
        });
        let rest = Motion::from(cueing::CueInput::AT_REST);
        let perceived = self
            .perception
            .step(&aircraft, platform.as_ref().unwrap_or(&rest));
        let frame = &mut self.frame;
        frame.aircraft = aircraft;
        frame.platform = platform;
        frame.perceived_aircraft = perceived.map(|[aircraft, _]| aircraft);
        frame.perceived_platform = perceived
            .filter(|_| platform.is_some())
            .map(|[_, platform]| platform);
        frame.input = InputState::of(&input);
        self.writer.write(*frame);
        Ok(())
    }

    /// A driven base's state from the driver stage's feedback: the legs (or a
    /// crank rig's pivot-to-joint distances) it was sent or reported, the pose
    /// they make, and whether it follows the cueing.
    fn apply_driver_feedback(&mut self, feedback: &LegFeedback, parking: bool) {
        let frame = &mut self.frame;
        frame.time_s = seconds_from_nanos(feedback.time_ns);
        frame.leg_length_m = feedback.leg_length_m;
        frame.leg_force_n = None;
        frame.saturated_mask = 0;
        if let Ok(pose) = self
            .forward_kinematics
            .solve(&self.model, &LegVector::from(feedback.leg_length_m))
        {
            frame.achieved_pose = pipeline::stages::array6(pose.as_slice());
            // A crank rig's arms at that pose, for the page to draw.
            if let Ok(arms) = self.model.arm_angles(&pose) {
                frame.arm_angle_rad = Some(pipeline::stages::array6(arms.angles_rad.as_slice()));
                frame.arm_tips_m = Some(arms.tips_m.map(|tip| [tip.x, tip.y, tip.z]));
            }
        }
        if let Some(reference) = &self.latest_reference {
            frame.commanded_pose = reference.pose;
        }
        let (engagement, driver) = Engagement::of_driven_base(
            feedback.fault_mask != 0,
            feedback.following(),
            &frame.achieved_pose,
            parking,
        );
        frame.engagement = engagement;
        frame.driver = Some(driver);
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
