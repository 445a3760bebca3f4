//! What the page is sent: the run's description once, then frames.

use ipc::ControllerStatus;
use ipc::wire::DropReason;
use serde::Serialize;

/// Specific force (m/s^2) and angular velocity (rad/s), body axes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Motion {
    pub specific_force_mps2: [f64; 3],
    pub angular_velocity_rad_s: [f64; 3],
}

/// Where the aircraft motion stands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InputState {
    Running,
    Paused,
    #[default]
    Lost,
}

/// Where the platform's engagement stands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Engagement {
    /// Ramping up from neutral to following the cueing.
    Engaging,
    Engaged,
    /// Fading to neutral without a stop asked for (input or a peer lost).
    Fading,
    /// Fading to neutral after a park was asked for.
    Parking,
    #[default]
    Parked,
    Fault,
}

impl Engagement {
    /// From a controller status, and whether a park was asked for.
    pub fn from_status(status: u32, parking: bool) -> Self {
        match ControllerStatus::try_from(status) {
            Ok(ControllerStatus::Active) if !parking => Engagement::Engaged,
            Ok(ControllerStatus::Engaging) if !parking => Engagement::Engaging,
            Ok(ControllerStatus::Idle) => Engagement::Parked,
            Ok(ControllerStatus::Fault) | Err(_) => Engagement::Fault,
            Ok(_) if parking => Engagement::Parking,
            Ok(_) => Engagement::Fading,
        }
    }

    /// A driven base's engagement (a motion base under `serve`, or the
    /// simulated position-driven base) and the driver's state to show: from
    /// whether it faulted, follows the cueing, is within 1 mm of neutral at
    /// `achieved_pose`, and whether a stop or the operator's hold parks it.
    pub fn of_driven_base(
        fault: bool,
        following: bool,
        achieved_pose: &[f64; 6],
        parking: bool,
    ) -> (Self, &'static str) {
        if fault {
            (Engagement::Fault, "fault")
        } else if following {
            (Engagement::Engaged, "following the cueing")
        } else if pipeline::serve::offset_from_neutral(achieved_pose) < 1e-3 {
            (Engagement::Parked, "parked")
        } else if parking {
            (Engagement::Parking, "parking")
        } else {
            (Engagement::Fading, "not following")
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Engagement::Engaging => "engaging",
            Engagement::Engaged => "engaged",
            Engagement::Fading => "fading",
            Engagement::Parking => "parking",
            Engagement::Parked => "parked",
            Engagement::Fault => "fault",
        }
    }
}

/// One moment of the run, as the control loop hands it over: fixed size,
/// copied without allocating.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Frame {
    /// Counts frames written; the stream skips frames it had no time for.
    pub sequence: u64,
    /// Run time (s).
    pub time_s: f64,
    /// The cueing's reference pose relative to neutral (m, rad).
    pub commanded_pose: [f64; 6],
    /// The pose from the measured legs (m, rad).
    pub achieved_pose: [f64; 6],
    pub leg_length_m: [f64; 6],
    /// Commanded leg forces (N), where the run has any (not on a motion base).
    pub leg_force_n: Option<[f64; 6]>,
    /// Bit i set when leg i+1's force was clipped.
    pub saturated_mask: u32,
    /// A crank-arm rig's arm angles from each arm's zero (rad).
    pub arm_angle_rad: Option<[f64; 6]>,
    /// Its arms' tips in the base frame (m): the page draws each arm from its
    /// motor to the tip and the rod from there to the top frame.
    pub arm_tips_m: Option<[[f64; 3]; 6]>,
    /// The aircraft's motion at the pilot's head.
    pub aircraft: Motion,
    /// The platform's motion at the pilot's head, where it is known.
    pub platform: Option<Motion>,
    /// After the vestibular models (`cueing::perception`), otolith units.
    pub perceived_aircraft: Option<Motion>,
    pub perceived_platform: Option<Motion>,
    pub input: InputState,
    pub input_accepted: u64,
    /// Datagrams dropped, by reason (the run description names them).
    pub input_dropped: [u64; DropReason::COUNT],
    pub engagement: Engagement,
    /// The operator parked the platform from the page and it holds at
    /// neutral, the run going on, until engage is pressed.
    pub held: bool,
    /// The motion base's state, where a base is driven.
    pub driver: Option<&'static str>,
    /// Run time over wall-clock time since the start, where it is known.
    pub real_time_factor: Option<f64>,
    /// Playback of a log: whether paused (absent for a live run).
    pub paused: Option<bool>,
    /// The classical washout's gains in force (`fly`, `listen`, `replay` on
    /// the classical washout; the page's gain controls show them).
    pub washout_gains: Option<cueing::WashoutGains>,
    /// The MPC's gains in force, likewise on the MPC.
    pub mpc_gains: Option<cueing::MpcGains>,
}

impl Frame {
    /// The gains in force, in the field of their algorithm.
    pub fn set_gains(&mut self, gains: cueing::CueingGains) {
        (self.washout_gains, self.mpc_gains) = match gains {
            cueing::CueingGains::Classical(gains) => (Some(gains), None),
            cueing::CueingGains::Mpc(gains) => (None, Some(gains)),
        };
    }
}

/// The rig's geometry, for drawing it.
#[derive(Debug, Clone, Serialize)]
pub struct Geometry {
    /// Base joints in the base frame (m, z down).
    pub base_joints_m: [[f64; 3]; 6],
    /// Platform joints in the platform frame (m).
    pub platform_joints_m: [[f64; 3]; 6],
    /// The platform frame's origin at neutral in the base frame (m).
    pub neutral_position_m: [f64; 3],
    /// Shortest and longest leg (m).
    pub stroke_m: [f64; 2],
    pub force_limit_n: f64,
    /// A crank-arm rig's motor pivots in the base frame (m).
    pub motors_m: Option<[[f64; 3]; 6]>,
    /// Each arm's angle limits from its zero (rad).
    pub arm_limits_rad: Option<[[f64; 2]; 6]>,
}

impl Geometry {
    pub fn of(model: &platform::PlatformModel) -> Self {
        let point = |v: &nalgebra::Vector3<f64>| [v.x, v.y, v.z];
        let neutral = model.neutral_position_m();
        Self {
            base_joints_m: model.base_joints_m().each_ref().map(point),
            platform_joints_m: model.platform_joints_m().each_ref().map(point),
            neutral_position_m: point(&neutral),
            stroke_m: model.stroke_m(),
            force_limit_n: model.force_limit_n(),
            motors_m: model
                .crank_arms()
                .map(|arms| arms.arms().each_ref().map(|arm| point(&arm.motor_m()))),
            arm_limits_rad: model
                .crank_arms()
                .map(|arms| arms.arms().each_ref().map(|arm| arm.limits_rad())),
        }
    }
}

/// What stays the same through a run, sent once to each page.
#[derive(Debug, Clone, Serialize)]
pub struct RunDescription {
    /// The command: fly, listen, serve, replay or dashboard.
    pub command: String,
    /// Where the aircraft motion comes from.
    pub source: String,
    /// The cueing algorithm's name.
    pub cueing: String,
    pub scheme: String,
    pub geometry: Geometry,
    /// The names of the drop reasons, in the order of `Frame::input_dropped`.
    pub drop_reasons: Vec<&'static str>,
    /// The length of a played-back log (s); absent for a live run.
    pub duration_s: Option<f64>,
}

impl RunDescription {
    pub fn new(command: &str, source: &str, config: &pipeline::LoadedConfig, scheme: &str) -> Self {
        Self {
            command: command.to_string(),
            source: source.to_string(),
            cueing: config.cueing.algorithm.name().to_string(),
            scheme: scheme.to_string(),
            geometry: Geometry::of(&config.model),
            drop_reasons: DropReason::ALL.iter().map(|reason| reason.name()).collect(),
            duration_s: None,
        }
    }
}
