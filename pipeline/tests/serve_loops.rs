//! The serve loops in one process on a manual clock, over both transports:
//! fade on input loss, park on a dead controller, engage only at neutral, a
//! dead upstream stage, and the envelope in front of a motion base. The clock
//! moves only when the test says, so every figure here repeats exactly.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use ipc::transport::{Iceoryx, InProcess, Publish, Subscribe, Transport};
use ipc::{ActuatorCommand, AircraftMotion, ControllerStatus, LegFeedback, PlatformReference};
use motion_base::{DriveCommand, DriveFeedback, DriveState, Driver, DriverError};
use pipeline::LoadedConfig;
use pipeline::clock::{Clock, ManualClock, Stop};
use pipeline::peers::{PeerState, PeerStates, StageName};
use pipeline::serve::{
    ControllerLoop, CueingLoop, DriverLoop, Flow, LoopContext, Periodic, PlantLoop,
};

const GRAVITY: f64 = 9.80665;

fn config() -> LoadedConfig {
    pipeline::config::load(None).expect("the reference config loads")
}

/// What the loops are built from, with a 0.5 s input timeout.
fn context<'a, T: Transport>(
    transport: &'a T,
    config: &'a LoadedConfig,
    peers: &Arc<PeerStates>,
) -> LoopContext<'a, T> {
    LoopContext {
        transport,
        config,
        peers: peers.clone(),
        input_timeout_s: 0.5,
    }
}

/// The controller loop with the default scheme and no log.
fn controller_loop<T: Transport>(context: &LoopContext<'_, T>) -> ControllerLoop<T> {
    ControllerLoop::new(context, controller::Scheme::FdoRtsDirectionPreserving, None)
        .expect("controller")
}

/// The controller and plant loops, with every stage marked alive (the
/// cueing and input stages stand for the references a test publishes).
fn controller_and_plant<T: Transport>(
    context: &LoopContext<'_, T>,
    peers: &PeerStates,
) -> (ControllerLoop<T>, PlantLoop<T>) {
    let controller = controller_loop(context);
    let plant = PlantLoop::new(context).expect("plant");
    for stage in [StageName::Controller, StageName::Plant]
        .into_iter()
        .chain(StageName::UPSTREAM)
    {
        peers.set(stage, PeerState::Alive);
    }
    (controller, plant)
}

/// The cueing, controller and plant loops of a simulated server, with the
/// controller marked alive.
fn simulated_stages<T: Transport>(
    context: &LoopContext<'_, T>,
    peers: &PeerStates,
) -> (CueingLoop<T>, ControllerLoop<T>, PlantLoop<T>) {
    let cueing = CueingLoop::new(context).expect("cueing");
    let controller = controller_loop(context);
    let plant = PlantLoop::new(context).expect("plant");
    peers.set(StageName::Controller, PeerState::Alive);
    (cueing, controller, plant)
}

/// Aircraft motion at 100 Hz on a 1 ms clock: each tick on a 10 ms boundary
/// publishes the surge `surge(now_s)` gives, or nothing when it gives `None`.
#[derive(Default)]
struct MotionFeed {
    sequence: u64,
}

impl MotionFeed {
    fn feed(
        &mut self,
        now_s: f64,
        motions: &mut impl Publish<AircraftMotion>,
        surge: impl Fn(f64) -> Option<f64>,
    ) {
        if ((now_s * 1000.0).round() as u64).is_multiple_of(10)
            && let Some(surge) = surge(now_s)
        {
            motions
                .publish(&motion(self.sequence, surge))
                .expect("publish");
            self.sequence += 1;
        }
    }
}

/// Surge swinging by 6 m/s^2 at 0.8 Hz from 0.5 s: the legs are moving fast
/// at 3 s.
fn surge_swinging(now_s: f64) -> Option<f64> {
    let phase = std::f64::consts::TAU * 0.8 * (now_s - 0.5);
    Some(if now_s >= 0.5 { 6.0 * phase.sin() } else { 0.0 })
}

/// No surge for 1 s, then 2 m/s^2 for good.
fn surge_from_1_s(now_s: f64) -> Option<f64> {
    Some(if now_s >= 1.0 { 2.0 } else { 0.0 })
}

/// A live reference at neutral.
fn engaged_at_neutral() -> PlatformReference {
    PlatformReference {
        engaged: 1,
        ..PlatformReference::default()
    }
}

/// An iceoryx2 instance no other test uses.
fn iceoryx() -> Iceoryx {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let name = format!(
        "loops-{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    );
    Iceoryx::new(&name).expect("iceoryx2 node")
}

/// Aircraft motion at `time_s`: a surge of `surge_mps2` on level flight.
fn motion(sequence: u64, surge_mps2: f64) -> AircraftMotion {
    AircraftMotion {
        sequence,
        specific_force_body_mps2: [surge_mps2, 0.0, -GRAVITY],
        ..AircraftMotion::default()
    }
}

/// Periodic tasks stepped in time order on one manual clock, with what they said.
struct Lockstep<'a> {
    clock: ManualClock,
    /// Each task, its next tick, and whether it said it was done.
    tasks: Vec<(&'a mut dyn Periodic, u64, bool)>,
    said: Vec<u8>,
    stop: Stop,
    /// Tasks held up (as by SIGSTOP, or all of them by a stalled machine):
    /// each one's index, from and until when (s).
    held: Vec<(usize, f64, f64)>,
}

impl<'a> Lockstep<'a> {
    fn new(tasks: Vec<&'a mut dyn Periodic>) -> Self {
        Self {
            clock: ManualClock::new(),
            tasks: tasks.into_iter().map(|task| (task, 0, false)).collect(),
            said: Vec::new(),
            stop: Stop::No,
            held: Vec::new(),
        }
    }

    /// Runs every task due up to `until_s`, 1 ms at a time; `each_ms` runs first
    /// at every millisecond (feeding input, reading outputs). Returns whether
    /// every task that ran said it was done.
    fn run(&mut self, until_s: f64, each_ms: impl FnMut(f64)) -> bool {
        self.try_run(until_s, each_ms).expect("every tick")
    }

    /// As [`Lockstep::run`], stopping at the first task that fails.
    fn try_run(&mut self, until_s: f64, mut each_ms: impl FnMut(f64)) -> anyhow::Result<bool> {
        let mut all_done = false;
        loop {
            let now_s = self.clock.now_s();
            if now_s > until_s + 1e-9 {
                return Ok(all_done);
            }
            each_ms(now_s);
            for (index, (task, tick, done)) in self.tasks.iter_mut().enumerate() {
                let period_s = task.period_s();
                if let Some(&(_, _, until_s)) = self.held.iter().find(|(held, from_s, until_s)| {
                    *held == index && (*from_s..*until_s).contains(&now_s)
                }) {
                    // Held up: it ticks again when let go, skipping what it missed.
                    *tick = ((until_s - 1e-9) / period_s).ceil() as u64;
                    continue;
                }
                if !*done && (*tick as f64) * period_s <= now_s + 1e-9 {
                    *done = task.tick(now_s, self.stop, &mut self.said)? == Flow::Done;
                    *tick += 1;
                }
            }
            all_done = self.tasks.iter().all(|(_, _, done)| *done);
            self.clock.advance_to(now_s + 1e-3);
        }
    }

    fn said(&self) -> String {
        String::from_utf8_lossy(&self.said).into_owned()
    }
}

/// Distance of the legs from their lengths at neutral (m).
fn offset_from_neutral(config: &LoadedConfig, feedback: &LegFeedback) -> f64 {
    let neutral = config.model.legs(&platform::Pose::zeros()).lengths_m;
    feedback
        .leg_length_m
        .iter()
        .zip(neutral.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// Leg speeds seen in feedback over 10 ms windows: the largest, and the largest
/// change from one window to the next.
#[derive(Default)]
struct LegMotion {
    previous: Option<([f64; 6], f64)>,
    speed_mps: f64,
    speed_change_mps: f64,
    /// Each leg's speed over the last window, once there was one.
    last_speed: Option<[f64; 6]>,
}

impl LegMotion {
    fn see(&mut self, feedback: &LegFeedback, now_s: f64) {
        if self
            .previous
            .is_some_and(|(_, at_s)| now_s - at_s < 0.01 - 1e-9)
        {
            return;
        }
        if let Some((lengths, at_s)) = self.previous {
            let speeds: [f64; 6] = std::array::from_fn(|leg| {
                (feedback.leg_length_m[leg] - lengths[leg]) / (now_s - at_s)
            });
            for (leg, speed) in speeds.iter().enumerate() {
                self.speed_mps = self.speed_mps.max(speed.abs());
                if let Some(last) = self.last_speed {
                    self.speed_change_mps = self.speed_change_mps.max((speed - last[leg]).abs());
                }
            }
            self.last_speed = Some(speeds);
        }
        self.previous = Some((feedback.leg_length_m, now_s));
    }

    /// No leg moved fast, and no leg's speed jumped.
    fn assert_smooth(&self) {
        println!(
            "leg speed at most {:.3} m/s, change at most {:.4} m/s per 10 ms",
            self.speed_mps, self.speed_change_mps
        );
        assert!(self.speed_mps < 0.3, "leg speed {} m/s", self.speed_mps);
        // The plant's parker taking over from a controller that died mid-surge
        // changed a leg's speed by 0.018 m/s in 10 ms (1.8 m/s^2), the most of
        // these scenarios.
        assert!(
            self.speed_change_mps < 0.05,
            "leg speed change {} m/s per 10 ms",
            self.speed_change_mps
        );
    }
}

fn statuses_seen(commands: &[ActuatorCommand]) -> Vec<ControllerStatus> {
    let mut seen: Vec<ControllerStatus> = Vec::new();
    for command in commands {
        let status = ControllerStatus::try_from(command.status).expect("a known status");
        if seen.last() != Some(&status) {
            seen.push(status);
        }
    }
    seen
}

/// Input for 4 s with a surge, then silence: the controller fades the platform
/// to neutral on the cueing stage's unengaged references, smoothly.
fn fades_to_neutral_when_input_stops<T: Transport>(transport: T) {
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut motions = transport.publisher::<AircraftMotion>().expect("publisher");
    let mut commands_seen = transport
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
    let mut feedback_seen = transport.subscriber::<LegFeedback>().expect("subscriber");
    let (mut cueing, mut controller, mut plant) = simulated_stages(&context, &peers);
    let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller, &mut cueing]);
    let (mut commands, mut legs, mut last_feedback) = (Vec::new(), LegMotion::default(), None);
    let mut offset_at_4_s = 0.0;
    let mut feed = MotionFeed::default();
    lockstep.run(9.0, |now_s| {
        // 100 Hz input for 4 s: 1 s level, 2 s of surge, 1 s level.
        feed.feed(now_s, &mut motions, |t| {
            (t < 4.0).then_some(if (1.0..3.0).contains(&t) { 2.0 } else { 0.0 })
        });
        while let Some(command) = commands_seen.receive().expect("receive") {
            commands.push(command);
        }
        while let Some(feedback) = feedback_seen.receive().expect("receive") {
            legs.see(&feedback, now_s);
            if (now_s - 4.0).abs() < 5e-4 {
                offset_at_4_s = offset_from_neutral(&config, &feedback);
            }
            last_feedback = Some(feedback);
        }
    });
    let said = lockstep.said();
    drop(lockstep);
    assert!(
        said.contains("cueing: t = 0.000 s: input live: engaging"),
        "{said}"
    );
    assert!(said.contains("no valid input: fading to neutral"), "{said}");
    let statuses = statuses_seen(&commands);
    // Idle first: the plant holds on its brakes until the first command.
    assert_eq!(
        statuses,
        [
            ControllerStatus::Idle,
            ControllerStatus::Engaging,
            ControllerStatus::Active,
            ControllerStatus::FadingToNeutral,
            ControllerStatus::Idle
        ],
        "{said}"
    );
    assert!(
        offset_at_4_s > 1e-3,
        "the surge moved the platform: {offset_at_4_s} m"
    );
    let end = offset_from_neutral(&config, &last_feedback.expect("feedback"));
    assert!(end < 1e-3, "back at neutral: {end} m");
    legs.assert_smooth();
    assert!(!plant.parked());
}

/// The controller dies while the platform is displaced: the plant parks it
/// with its own controller and holds it on the brakes.
fn plant_parks_when_the_controller_dies<T: Transport>(transport: T, surge: fn(f64) -> Option<f64>) {
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut motions = transport.publisher::<AircraftMotion>().expect("publisher");
    let mut feedback_seen = transport.subscriber::<LegFeedback>().expect("subscriber");
    let (mut cueing, mut controller, mut plant) = simulated_stages(&context, &peers);
    let mut motion_feed = MotionFeed::default();
    let mut feed = |now_s: f64, motions: &mut T::Publisher<AircraftMotion>| {
        motion_feed.feed(now_s, motions, surge);
    };
    let mut displaced = 0.0;
    let mut before = LegMotion::default();
    {
        let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller, &mut cueing]);
        lockstep.run(3.0, |now_s| {
            feed(now_s, &mut motions);
            while let Some(feedback) = feedback_seen.receive().expect("receive") {
                displaced = offset_from_neutral(&config, &feedback);
                before.see(&feedback, now_s);
            }
        });
    }
    let speed_at_loss = before
        .last_speed
        .unwrap_or_default()
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    println!("fastest leg when the controller is lost: {speed_at_loss:.3} m/s");
    assert!(
        displaced > 1e-3,
        "the surge moved the platform: {displaced} m"
    );
    // SIGKILL: the controller stops ticking and the watcher reports it lost.
    peers.set(StageName::Controller, PeerState::Lost);
    let mut legs = LegMotion::default();
    let mut last_feedback = None;
    let clock_from = 3.001;
    let mut lockstep = Lockstep::new(vec![&mut plant, &mut cueing]);
    lockstep.clock.advance_to(clock_from);
    lockstep.run(clock_from + 6.0, |now_s| {
        feed(now_s, &mut motions);
        while let Some(feedback) = feedback_seen.receive().expect("receive") {
            legs.see(&feedback, now_s);
            last_feedback = Some(feedback);
        }
    });
    let said = lockstep.said();
    drop(lockstep);
    assert!(
        said.contains("plant: t = 3.001 s: controller lost: parking"),
        "{said}"
    );
    assert!(said.contains("parked at neutral"), "{said}");
    assert!(plant.parked());
    let end = offset_from_neutral(&config, &last_feedback.expect("feedback"));
    assert!(end < 1e-3, "parked at neutral: {end} m");
    legs.assert_smooth();
}

/// A controller that starts late sees references already away from neutral:
/// unengaged ones hold it parked and it says why, engaged ones engage it
/// smoothly from neutral onto the reference. A lost cueing stage then fades it
/// although references still come.
fn engages_late_and_smoothly_and_fades_on_a_lost_stage<T: Transport>(transport: T) {
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut references = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let mut commands_seen = transport
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
    let mut feedback_seen = transport.subscriber::<LegFeedback>().expect("subscriber");
    let (mut controller, mut plant) = controller_and_plant(&context, &peers);
    let displaced = [0.05, 0.0, 0.0, 0.0, 0.02, 0.0];
    let reference = |engaged: u32| PlatformReference {
        pose: displaced,
        engaged,
        ..PlatformReference::default()
    };
    let target = offset_from_neutral(
        &config,
        &LegFeedback {
            leg_length_m: pipeline::stages::array6(
                config
                    .model
                    .legs(&platform::Pose::from(displaced))
                    .lengths_m
                    .as_slice(),
            ),
            ..LegFeedback::default()
        },
    );
    let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller]);
    let (mut commands, mut legs, mut offset) = (Vec::new(), LegMotion::default(), 0.0);
    let mut drain = |commands: &mut Vec<ActuatorCommand>,
                     legs: &mut LegMotion,
                     offset: &mut f64,
                     now_s: f64| {
        while let Some(command) = commands_seen.receive().expect("receive") {
            commands.push(command);
        }
        while let Some(feedback) = feedback_seen.receive().expect("receive") {
            legs.see(&feedback, now_s);
            *offset = offset_from_neutral(&config, &feedback);
        }
    };
    lockstep.run(2.0, |now_s| {
        references.publish(&reference(0)).expect("publish");
        drain(&mut commands, &mut legs, &mut offset, now_s);
    });
    assert_eq!(statuses_seen(&commands), [ControllerStatus::Idle]);
    assert!(
        lockstep
            .said()
            .contains("not engaged: no valid input at the cueing stage: holding neutral"),
        "{}",
        lockstep.said()
    );
    lockstep.run(6.0, |now_s| {
        references.publish(&reference(1)).expect("publish");
        drain(&mut commands, &mut legs, &mut offset, now_s);
    });
    assert_eq!(
        statuses_seen(&commands),
        [
            ControllerStatus::Idle,
            ControllerStatus::Engaging,
            ControllerStatus::Active
        ]
    );
    assert!(
        (offset - target).abs() < 2e-3,
        "on the reference: legs {offset} m from neutral, the reference's {target} m"
    );
    assert!(lockstep.said().contains("input live: engaging"));
    peers.set(StageName::Cueing, PeerState::Lost);
    commands.clear();
    lockstep.run(11.0, |now_s| {
        references.publish(&reference(1)).expect("publish");
        drain(&mut commands, &mut legs, &mut offset, now_s);
    });
    let said = lockstep.said();
    drop(lockstep);
    assert_eq!(
        statuses_seen(&commands),
        [
            ControllerStatus::Active,
            ControllerStatus::FadingToNeutral,
            ControllerStatus::Idle
        ],
        "{said}"
    );
    assert!(
        said.contains("not engaged: an upstream stage is lost"),
        "{said}"
    );
    assert!(offset < 1e-3, "back at neutral: {offset} m");
    legs.assert_smooth();
}

/// A motion base that records what it is told.
struct RecordingBase {
    commands: Arc<Mutex<Vec<DriveCommand>>>,
    state: DriveState,
}

impl Driver for RecordingBase {
    fn engage(&mut self) {
        self.state = DriveState::Engaged;
    }

    fn park(&mut self) {
        self.state = DriveState::Idle;
    }

    fn step(&mut self, _now_s: f64, command: &DriveCommand) -> Result<DriveFeedback, DriverError> {
        self.commands.lock().expect("not poisoned").push(*command);
        Ok(DriveFeedback {
            state: self.state,
            pose: Some(command.pose),
        })
    }
}

/// Drives a recording base through the driver stage at 100 Hz: live references
/// at neutral for 0.5 s, then `pose_at(step)` until `wild_until_s`, then a park
/// given until `park_until_s`. Returns what the driver said and the commands.
fn drive_references<T: Transport>(
    transport: &T,
    config: &LoadedConfig,
    pose_at: impl Fn(u64) -> [f64; 6],
    wild_until_s: f64,
    park_until_s: f64,
) -> (String, Vec<DriveCommand>) {
    let peers = PeerStates::new();
    let context = context(transport, config, &peers);
    let mut references = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let commands = Arc::new(Mutex::new(Vec::new()));
    let base = RecordingBase {
        commands: commands.clone(),
        state: DriveState::Idle,
    };
    let mut driver = DriverLoop::new(&context, Box::new(base), DRIVE_PERIOD_S).expect("driver");
    let mut lockstep = Lockstep::new(vec![&mut driver]);
    let mut step = 0u64;
    lockstep.run(0.5, |_| {
        references.publish(&engaged_at_neutral()).expect("publish");
    });
    lockstep.run(wild_until_s, |_| {
        step += 1;
        references
            .publish(&PlatformReference {
                pose: pose_at(step),
                engaged: 1,
                ..PlatformReference::default()
            })
            .expect("publish");
    });
    lockstep.stop = Stop::Park;
    let done = lockstep.run(park_until_s, |_| {});
    let said = lockstep.said();
    drop(lockstep);
    assert!(done, "the driver parked: {said}");
    let commands = commands.lock().expect("not poisoned").clone();
    (said, commands)
}

/// The driver stage's period in [`drive_references`] (s).
const DRIVE_PERIOD_S: f64 = 0.01;

/// Wild references (far outside the box, jumping every tick) reach the base only
/// inside the envelope's pose, velocity and acceleration limits; a stop parks it
/// at neutral.
fn the_envelope_holds_whatever_the_references<T: Transport>(transport: T) {
    let config = config();
    let envelope = config.envelope;
    let period_s = DRIVE_PERIOD_S;
    let (said, commands) = drive_references(
        &transport,
        &config,
        |step| {
            let sign = if step % 7 < 3 { 1.0 } else { -1.0 };
            [sign * 3.0, -sign * 2.0, sign, 1.0, -1.0, sign * 2.0]
        },
        5.0,
        15.0,
    );
    assert!(said.contains("driver: t = "), "{said}");
    assert!(said.ends_with("parked\n"), "{said}");
    let poses: Vec<[f64; 6]> = commands.iter().map(|command| command.pose).collect();
    let moved = poses.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(moved > 0.04, "the base followed: {moved}");
    for pair in poses.windows(3) {
        #[allow(clippy::needless_range_loop)] // three poses, one axis at a time
        for axis in 0..6 {
            assert!(pair[2][axis].abs() <= envelope.pose[axis] + 1e-12);
            let velocity = (pair[2][axis] - pair[1][axis]) / period_s;
            let before = (pair[1][axis] - pair[0][axis]) / period_s;
            assert!(velocity.abs() <= envelope.velocity[axis] * (1.0 + 1e-9));
            let acceleration = (velocity - before) / period_s;
            assert!(
                acceleration.abs() <= envelope.acceleration[axis] * (1.0 + 1e-6),
                "axis {axis}: {acceleration}"
            );
        }
    }
    let last = poses.last().expect("commands");
    assert!(
        last.iter().all(|v| v.abs() < 1e-4),
        "parked at neutral: {last:?}"
    );
}

/// A plant that dies, or freezes, stops the controller with an error (so
/// `serve` stops the server) instead of commanding nobody and calling it parked.
fn the_controller_stops_on_a_lost_or_frozen_plant<T: Transport>(transport: T, frozen: bool) {
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut references = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let (mut controller, mut plant) = controller_and_plant(&context, &peers);
    let reference = engaged_at_neutral();
    {
        let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller]);
        lockstep.run(1.0, |_| references.publish(&reference).expect("publish"));
    }
    let mut lockstep = Lockstep::new(vec![&mut controller]);
    lockstep.clock.advance_to(1.001);
    if !frozen {
        peers.set(StageName::Plant, PeerState::Lost);
    }
    let error = lockstep
        .try_run(2.0, |_| references.publish(&reference).expect("publish"))
        .expect_err("the controller stops");
    let said = lockstep.said();
    assert!(
        error.to_string().contains("plant stage is lost or frozen"),
        "{error}"
    );
    let expected_at = if frozen { "1.05" } else { "1.001" };
    assert!(
        said.contains(&format!("controller: t = {expected_at}")),
        "stopped at once, or 50 ms after the last feedback: {said}"
    );
    assert!(!said.contains("parked"), "{said}");
}

/// Flies `surge` on the simulated stages (plant, controller, cueing: tasks 0,
/// 1 and 2) until `until_s` with the tasks in `held` held up; returns what the
/// stages said, the legs' motion on the plant's own clock, and the offsets
/// from neutral.
fn surge_with_tasks_held<T: Transport>(
    transport: T,
    held: Vec<(usize, f64, f64)>,
    surge: fn(f64) -> Option<f64>,
    until_s: f64,
) -> (String, LegMotion, Vec<(f64, f64)>) {
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut motions = transport.publisher::<AircraftMotion>().expect("publisher");
    let mut feedback_seen = transport.subscriber::<LegFeedback>().expect("subscriber");
    let (mut cueing, mut controller, mut plant) = simulated_stages(&context, &peers);
    let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller, &mut cueing]);
    lockstep.held = held;
    let (mut legs, mut feed, mut offsets) =
        (LegMotion::default(), MotionFeed::default(), Vec::new());
    lockstep.run(until_s, |now_s| {
        feed.feed(now_s, &mut motions, surge);
        while let Some(feedback) = feedback_seen.receive().expect("receive") {
            legs.see(&feedback, ipc::seconds_from_nanos(feedback.time_ns));
            offsets.push((now_s, offset_from_neutral(&config, &feedback)));
        }
    });
    let said = lockstep.said();
    println!("{said}");
    (said, legs, offsets)
}

/// The controller is held up for 1.5 s (as by SIGSTOP) while the surge has
/// moved the platform: the plant parks it itself, the controller starts over
/// when it is let go, and engages again; no leg jumps at any point.
fn a_held_up_controller_starts_over<T: Transport>(transport: T) {
    let (said, legs, offsets) =
        surge_with_tasks_held(transport, vec![(1, 3.0, 4.5)], surge_from_1_s, 12.0);
    assert!(said.contains("plant: t = 3.0"), "{said}");
    assert!(said.contains("controller lost: parking"), "{said}");
    assert!(said.contains("held up for 1.5"), "{said}");
    let back = said
        .find("controller back")
        .expect("the controller came back");
    assert!(
        said[..back].contains("parked at neutral"),
        "parked first: {said}"
    );
    assert!(
        largest_offset(&offsets, 2.5..3.0) > 1e-3,
        "the surge moved it"
    );
    assert!(largest_offset(&offsets, 10.0..12.0) > 1e-3, "engaged again");
    legs.assert_smooth();
}

/// The whole machine stalls for 61 ms mid-swing (every stage held up at once,
/// as a loaded machine does, and as the chaos test caught): the plant, held up
/// too, never took over, so the controller carries on with its state rather
/// than start over at rest under a moving platform. Starting over changed a
/// leg's speed by 0.036 m/s in 10 ms here (0.108 in the chaos run); carrying
/// on, 0.0094, as without the stall. Speeds are on the plant's own clock.
fn a_stalled_machine_carries_on<T: Transport>(transport: T) {
    let everything = (0..3).map(|task| (task, 1.5, 1.561)).collect();
    let (said, legs, offsets) = surge_with_tasks_held(transport, everything, surge_swinging, 6.0);
    assert!(said.contains("held up for 0.06"), "{said}");
    assert!(said.contains("carrying on"), "{said}");
    assert!(!said.contains("starting over"), "{said}");
    assert!(!said.contains("controller lost"), "{said}");
    assert!(
        largest_offset(&offsets, 1.0..1.5) > 1e-3,
        "the surge moved it"
    );
    legs.assert_smooth();
    assert!(
        legs.speed_change_mps < 0.02,
        "leg speed change {} m/s per 10 ms",
        legs.speed_change_mps
    );
}

/// A plant whose loop starts after the controller's (its process slower to
/// get going, as `serve` caught on CI): the reading it publishes on starting
/// up, before its first tick, already says it holds on its brakes, so the
/// controller does not engage on it and then drop out again when the first
/// tick says so. It engages once, when the plant follows its commands.
fn engages_once_on_a_plant_that_starts_late<T: Transport>(transport: T) {
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut references = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let mut commands_seen = transport
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
    let (mut controller, mut plant) = controller_and_plant(&context, &peers);
    let reference = engaged_at_neutral();
    let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller]);
    lockstep.held = vec![(0, 0.0, 0.010)];
    let mut commands = Vec::new();
    lockstep.run(1.0, |_| {
        references.publish(&reference).expect("publish");
        while let Some(command) = commands_seen.receive().expect("receive") {
            commands.push(command);
        }
    });
    let said = lockstep.said();
    assert_eq!(
        statuses_seen(&commands),
        [ControllerStatus::Idle, ControllerStatus::Engaging],
        "{said}"
    );
    assert_eq!(said.matches("input live: engaging").count(), 1, "{said}");
}

#[test]
fn engages_once_on_a_plant_that_starts_late_in_process() {
    engages_once_on_a_plant_that_starts_late(InProcess::new());
}

#[test]
fn engages_once_on_a_plant_that_starts_late_over_iceoryx2() {
    engages_once_on_a_plant_that_starts_late(iceoryx());
}

#[test]
fn a_stalled_machine_carries_on_in_process() {
    a_stalled_machine_carries_on(InProcess::new());
}

#[test]
fn a_stalled_machine_carries_on_over_iceoryx2() {
    a_stalled_machine_carries_on(iceoryx());
}

#[test]
fn a_held_up_controller_starts_over_in_process() {
    a_held_up_controller_starts_over(InProcess::new());
}

#[test]
fn a_held_up_controller_starts_over_over_iceoryx2() {
    a_held_up_controller_starts_over(iceoryx());
}

/// A rogue publisher's command: `force_n` on every leg.
fn push(rogue: &mut impl Publish<ActuatorCommand>, force_n: f64) {
    let push = ActuatorCommand {
        leg_force_n: [force_n; 6],
        ..ActuatorCommand::default()
    };
    rogue.publish(&push).expect("publish");
}

/// Appends the legs' offsets from neutral in the feedback that came, at `now_s`.
fn record_offsets(
    config: &LoadedConfig,
    feedback: &mut impl Subscribe<LegFeedback>,
    now_s: f64,
    offsets: &mut Vec<(f64, f64)>,
) {
    while let Some(feedback) = feedback.receive().expect("receive") {
        offsets.push((now_s, offset_from_neutral(config, &feedback)));
    }
}

/// The largest offset recorded in `during`.
fn largest_offset(offsets: &[(f64, f64)], during: std::ops::Range<f64>) -> f64 {
    offsets
        .iter()
        .filter(|(t, _)| during.contains(t))
        .fold(0.0f64, |m, (_, offset)| m.max(*offset))
}

/// Forces from a rogue publisher throw the platform about while the server
/// parks: the controller says "parked" only once the measured pose is back at
/// neutral. In process only: the in-process transport hands the plant the last
/// command published, the rogue's; iceoryx2 does not order samples across
/// publishers.
fn parked_is_said_only_at_neutral<T: Transport>(transport: T) {
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut references = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let mut rogue = transport.publisher::<ActuatorCommand>().expect("publisher");
    let mut feedback_seen = transport.subscriber::<LegFeedback>().expect("subscriber");
    let mut controller = controller_loop(&context);
    let mut plant = PlantLoop::new(&context).expect("plant");
    peers.set(StageName::Controller, PeerState::Alive);
    let reference = engaged_at_neutral();
    let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller]);
    lockstep.run(3.0, |_| references.publish(&reference).expect("publish"));
    lockstep.stop = Stop::Park;
    let mut offsets = Vec::new();
    let result = lockstep.try_run(20.0, |now_s| {
        if now_s < 3.5 {
            push(&mut rogue, 2000.0);
        }
        record_offsets(&config, &mut feedback_seen, now_s, &mut offsets);
    });
    let said = lockstep.said();
    let pushed = largest_offset(&offsets, 0.0..3.6);
    assert!(pushed > 0.01, "the rogue forces moved the legs: {pushed} m");
    match said.lines().find(|line| line.ends_with(": parked")) {
        Some(line) => {
            let at_s: f64 = line
                .split("t = ")
                .nth(1)
                .and_then(|rest| rest.split(' ').next())
                .and_then(|time| time.parse().ok())
                .expect("a time");
            let (_, offset) = offsets
                .iter()
                .rev()
                .find(|(t, _)| *t <= at_s)
                .expect("feedback before parking");
            assert!(*offset < 3e-3, "parked {offset} m off neutral: {said}");
            assert!(result.is_ok());
        }
        None => assert!(
            result.is_err() && said.contains("not parked"),
            "neither parked nor said why: {said}"
        ),
    }
}

#[test]
fn a_lost_plant_stops_the_controller_in_process() {
    the_controller_stops_on_a_lost_or_frozen_plant(InProcess::new(), false);
}

#[test]
fn a_frozen_plant_stops_the_controller_over_iceoryx2() {
    the_controller_stops_on_a_lost_or_frozen_plant(iceoryx(), true);
}

#[test]
fn parked_only_at_neutral_in_process() {
    parked_is_said_only_at_neutral(InProcess::new());
}

#[test]
fn fade_on_input_loss_in_process() {
    fades_to_neutral_when_input_stops(InProcess::new());
}

#[test]
fn fade_on_input_loss_over_iceoryx2() {
    fades_to_neutral_when_input_stops(iceoryx());
}

#[test]
fn park_on_a_dead_controller_in_process() {
    plant_parks_when_the_controller_dies(InProcess::new(), surge_from_1_s);
}

#[test]
fn park_on_a_dead_controller_over_iceoryx2() {
    plant_parks_when_the_controller_dies(iceoryx(), surge_from_1_s);
}

#[test]
fn late_engage_and_dead_peer_in_process() {
    engages_late_and_smoothly_and_fades_on_a_lost_stage(InProcess::new());
}

#[test]
fn late_engage_and_dead_peer_over_iceoryx2() {
    engages_late_and_smoothly_and_fades_on_a_lost_stage(iceoryx());
}

/// An envelope far wider than the legs reach (every axis at once): wild
/// references reach the base with every leg inside the stroke less the
/// washout's margin, by the platform's own inverse kinematics, and no faster
/// than the actuators' speed limit; a stop parks it at neutral.
#[test]
fn the_legs_hold_when_the_envelope_reaches_beyond_them() {
    let mut config = config();
    config.envelope.pose = [0.8, 0.8, 0.5, 0.5, 0.5, 0.5];
    config.envelope.velocity = [1.5; 6];
    config.envelope.acceleration = [10.0; 6];
    let workspace = config.washout.workspace;
    let period_s = DRIVE_PERIOD_S;
    let (_, commands) = drive_references(
        &InProcess::new(),
        &config,
        |step| {
            let sign = if step % 150 < 75 { 1.0 } else { -1.0 };
            [sign * 0.8, -sign * 0.8, sign * 0.5, 0.5, -sign * 0.5, 0.5]
        },
        8.0,
        20.0,
    );
    let model = &config.model;
    let [shortest_m, longest_m] = model.stroke_m();
    let margin_m = workspace.stroke_margin_m;
    let legs: Vec<Vec<f64>> = commands
        .iter()
        .map(|command| {
            let lengths = model
                .inverse_kinematics(&platform::Pose::from(command.pose))
                .expect("every commanded pose is reachable")
                .lengths_m;
            for (leg, (length, sent)) in lengths.iter().zip(command.actuator_positions).enumerate()
            {
                assert!(
                    (length - sent).abs() < 1e-9,
                    "leg {}: {length} {sent}",
                    leg + 1
                );
            }
            lengths.iter().copied().collect()
        })
        .collect();
    let least_spare = legs
        .iter()
        .flatten()
        .map(|length| (length - shortest_m).min(longest_m - length))
        .fold(f64::INFINITY, f64::min);
    let fastest = legs
        .windows(2)
        .flat_map(|pair| (0..6).map(|leg| ((pair[1][leg] - pair[0][leg]) / period_s).abs()))
        .fold(0.0f64, f64::max);
    eprintln!("least spare stroke {least_spare:.5} m, fastest leg {fastest:.4} m/s");
    // The references' corners are far outside the stroke: the legs got near its end ...
    assert!(least_spare < margin_m + 0.02, "{least_spare}");
    // ... and never past the margin, nor faster than the limit.
    assert!(least_spare >= margin_m - 1e-9, "{least_spare}");
    // (Finite differences: the speed within a period may peak a little above
    // its value at the period's ends.)
    assert!(
        fastest <= model.velocity_limit_mps() * (1.0 + 1e-3),
        "{fastest}"
    );
    let last = commands.last().expect("commands").pose;
    assert!(
        last.iter().all(|v| v.abs() < 1e-4),
        "parked at neutral: {last:?}"
    );
}

#[test]
fn park_on_a_dead_controller_mid_swing_in_process() {
    plant_parks_when_the_controller_dies(InProcess::new(), surge_swinging);
}

#[test]
fn envelope_in_process() {
    the_envelope_holds_whatever_the_references(InProcess::new());
}

#[test]
fn envelope_over_iceoryx2() {
    the_envelope_holds_whatever_the_references(iceoryx());
}

/// 2000 N on every leg from a rogue publisher for 4 s, while live references
/// hold the platform at neutral: the legs hit their end stops, and once the
/// rogue stops the controller brings the platform back to within 5 mm of
/// neutral within 2 s, for every scheme, without the observer's estimate
/// winding up. `alternating` flips the push every 0.25 s, into both end stops.
/// In process only, as above.
fn recovers_from_injected_forces(scheme: controller::Scheme, alternating: bool) {
    let transport = InProcess::new();
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut references = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let mut rogue = transport.publisher::<ActuatorCommand>().expect("publisher");
    let mut feedback_seen = transport.subscriber::<LegFeedback>().expect("subscriber");
    let mut controller = ControllerLoop::new(&context, scheme, None).expect("controller");
    let mut plant = PlantLoop::new(&context).expect("plant");
    peers.set(StageName::Controller, PeerState::Alive);
    let reference = engaged_at_neutral();
    let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller]);
    let mut offsets = Vec::new();
    let (start_s, end_s, until_s) = (3.0, 7.0, 12.0);
    lockstep.run(until_s, |now_s| {
        references.publish(&reference).expect("publish");
        if (start_s..end_s).contains(&now_s) {
            let flipped = alternating && ((now_s - start_s) / 0.25) as u64 % 2 == 1;
            push(&mut rogue, if flipped { -2000.0 } else { 2000.0 });
        }
        record_offsets(&config, &mut feedback_seen, now_s, &mut offsets);
    });
    let said = lockstep.said();
    let pushed = largest_offset(&offsets, start_s..end_s);
    let [shortest, longest] = config.model.stroke_m();
    assert!(
        pushed > 0.5 * (longest - shortest) - 0.05,
        "the rogue forces pushed the legs near an end stop: {pushed} m"
    );
    let recovered_s = offsets
        .iter()
        .filter(|(t, offset)| *t >= end_s && *offset >= 5e-3)
        .map(|(t, _)| t - end_s)
        .fold(0.0f64, f64::max);
    let after = largest_offset(&offsets, end_s + 2.0..f64::INFINITY);
    println!(
        "{scheme}{}: legs up to {pushed:.3} m off neutral during the push, within 5 mm \
         {recovered_s:.3} s after it, then at most {:.2} mm off",
        if alternating { " (alternating)" } else { "" },
        after * 1e3
    );
    assert!(
        recovered_s <= 2.0,
        "{scheme}: {recovered_s} s to come back within 5 mm of neutral: {said}"
    );
}

#[test]
fn recovers_from_injected_forces_every_scheme() {
    for scheme in controller::Scheme::ALL {
        recovers_from_injected_forces(scheme, false);
    }
}

#[test]
fn recovers_from_injected_forces_into_both_end_stops_every_scheme() {
    for scheme in controller::Scheme::ALL {
        recovers_from_injected_forces(scheme, true);
    }
}

/// Runs `cueing` on the manual clock from `from_s` for `length_s`; what it said.
fn run_slice(cueing: &mut CueingLoop<InProcess>, from_s: f64, length_s: f64) -> String {
    let mut lockstep = Lockstep::new(vec![&mut *cueing]);
    lockstep.clock.advance_to(from_s);
    lockstep.run(from_s + length_s, |_| {});
    lockstep.said()
}

/// Runs `cueing` from `from_s` in 0.1 s slices of the manual clock until
/// `done` holds of it and of what it said (its gain changes are built on a
/// thread of its own, in wall-clock time), then one slice more, so the stage
/// has taken what the builder left it; what it said, and the clock's time.
fn run_until(
    cueing: &mut CueingLoop<InProcess>,
    from_s: f64,
    done: impl Fn(&CueingLoop<InProcess>, &str) -> bool,
) -> (String, f64) {
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    let mut said = String::new();
    let mut now_s = from_s;
    while !done(cueing, &said) {
        assert!(std::time::Instant::now() < deadline, "never done: {said}");
        said += &run_slice(cueing, now_s, 0.1);
        now_s += 0.1;
        std::thread::sleep(Duration::from_millis(2));
    }
    said += &run_slice(cueing, now_s, 0.1);
    (said, now_s + 0.1)
}

/// [`run_until`] it has said `text`.
fn run_until_said(cueing: &mut CueingLoop<InProcess>, from_s: f64, text: &str) -> (String, f64) {
    run_until(cueing, from_s, |_, said| said.contains(text))
}

/// The reference config on the MPC.
fn mpc_config() -> LoadedConfig {
    let mut config = config();
    config.override_algorithm(Some(cueing::Algorithm::Mpc));
    config
}

/// The MPC's gains in force.
fn mpc_gains(cueing: &CueingLoop<InProcess>) -> cueing::MpcGains {
    match cueing.gains() {
        cueing::CueingGains::Mpc(gains) => gains,
        other => panic!("the MPC's gains, not {other:?}"),
    }
}

/// `serve`'s dashboard sends washout gains as a message: the cueing stage
/// takes a good change and says so, refuses a bad one naming the key, and takes
/// each change once.
#[test]
fn the_cueing_stage_takes_washout_gains_from_the_dashboard() {
    let transport = InProcess::new();
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut cueing = CueingLoop::new(&context).expect("cueing");
    let mut changes = transport
        .publisher::<ipc::WashoutGainsChange>()
        .expect("publisher");
    let cueing::CueingGains::Classical(before) = cueing.gains() else {
        panic!("classical");
    };
    let mut wanted = before;
    wanted.translational.scale = [0.3, 0.5, 0.05];
    changes
        .publish(&pipeline::retune::gains_change(&wanted, 1))
        .expect("publish");
    let (said, now_s) = run_until_said(&mut cueing, 0.0, "washout gains changed");
    let (more, now_s) = run_until_said(&mut cueing, now_s, "");
    assert_eq!(
        (said + &more).matches("washout gains").count(),
        1,
        "taken once"
    );
    assert_eq!(cueing.gains(), cueing::CueingGains::Classical(wanted));

    let mut bad = wanted;
    bad.rotational.natural_frequency_rad_s[1] = -1.0;
    changes
        .publish(&pipeline::retune::gains_change(&bad, 2))
        .expect("publish");
    let (said, _) = run_until_said(&mut cueing, now_s, "washout gains refused");
    assert!(
        said.contains("washout.rotational.natural_frequency_rad_s"),
        "{said}"
    );
    assert_eq!(
        cueing.gains(),
        cueing::CueingGains::Classical(wanted),
        "the good change stays"
    );
}

/// The same for the MPC's gains, under `serve` a message of their own: a good
/// change is planned with, a bad one refused naming the key.
#[test]
fn the_mpc_cueing_stage_takes_its_gains_from_the_dashboard() {
    let transport = InProcess::new();
    let config = mpc_config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut cueing = CueingLoop::new(&context).expect("cueing");
    let mut changes = transport
        .publisher::<ipc::MpcGainsChange>()
        .expect("publisher");
    let mut wanted = mpc_gains(&cueing);
    wanted.specific_force_weight = [30.0, 60.0, 2.0];
    wanted.velocity_weight[5] = 2.5;
    changes
        .publish(&pipeline::retune::mpc_gains_change(&wanted, 1))
        .expect("publish");
    let (said, now_s) = run_until_said(&mut cueing, 0.0, "MPC gains changed");
    assert_eq!(said.matches("MPC gains").count(), 1, "taken once: {said}");
    assert_eq!(mpc_gains(&cueing), wanted);

    let mut bad = wanted;
    bad.specific_force_sustained_time_constant_s[0] = 0.0;
    changes
        .publish(&pipeline::retune::mpc_gains_change(&bad, 2))
        .expect("publish");
    let (said, _) = run_until_said(&mut cueing, now_s, "MPC gains refused");
    assert!(
        said.contains("cueing.mpc.specific_force_sustained_time_constant_s[0]"),
        "{said}"
    );
    assert_eq!(mpc_gains(&cueing), wanted, "the good change stays");
}

/// A flood of MPC gain changes, a new one every washout step, while each
/// takes milliseconds to build: none queues up behind the others, and the
/// newest is the one in force at the end.
#[test]
fn a_flood_of_mpc_gain_changes_ends_on_the_newest() {
    let transport = InProcess::new();
    let config = mpc_config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut cueing = CueingLoop::new(&context).expect("cueing");
    let mut changes = transport
        .publisher::<ipc::MpcGainsChange>()
        .expect("publisher");
    let shipped = mpc_gains(&cueing);
    let changed = |k: u64| {
        let mut gains = shipped;
        gains.specific_force_weight[0] = 10.0 + k as f64;
        gains
    };
    let mut said = String::new();
    let flood = 60;
    for k in 1..=flood {
        changes
            .publish(&pipeline::retune::mpc_gains_change(&changed(k), k))
            .expect("publish");
        said += &run_slice(&mut cueing, (k - 1) as f64 * 0.01, 0.01);
    }
    let (rest, _) = run_until(&mut cueing, flood as f64 * 0.01, |cueing, _| {
        mpc_gains(cueing) == changed(flood)
    });
    said += &rest;
    let built = said.matches("MPC gains changed").count();
    eprintln!("{flood} changes sent, {built} built");
    // Sent faster than they are built, most are replaced while they wait
    // (a queue would build every one).
    assert!(built >= 1 && built < flood as usize, "{said}");
    assert!(!said.contains("refused"), "{said}");
}

/// `serve`'s dashboard parks and engages through the operator's hold: with
/// the surge held on, the platform fades to neutral and stays there while the
/// stages go on, then engages again when the hold is released, smoothly both
/// ways. Nothing stops.
fn the_operators_hold_parks_and_engage_follows_again<T: Transport>(transport: T) {
    let config = config();
    let peers = PeerStates::new();
    let context = context(&transport, &config, &peers);
    let mut motions = transport.publisher::<AircraftMotion>().expect("publisher");
    let mut holds = transport
        .publisher::<ipc::OperatorHoldState>()
        .expect("publisher");
    let mut commands_seen = transport
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
    let mut feedback_seen = transport.subscriber::<LegFeedback>().expect("subscriber");
    let (mut cueing, mut controller, mut plant) = simulated_stages(&context, &peers);
    let mut lockstep = Lockstep::new(vec![&mut plant, &mut controller, &mut cueing]);
    let (mut commands, mut legs) = (Vec::new(), LegMotion::default());
    let (mut offset_held, mut offset_engaged_again) = (0.0_f64, 0.0_f64);
    let mut feed = MotionFeed::default();
    let mut sequence = 0;
    lockstep.run(14.0, |now_s| {
        feed.feed(now_s, &mut motions, surge_from_1_s);
        // Sent every 20 ms, as `serve` does: held from 4 s to 9 s.
        if ((now_s * 1000.0).round() as u64).is_multiple_of(20) {
            sequence += 1;
            let held = (4.0..9.0).contains(&now_s);
            holds
                .publish(&ipc::OperatorHoldState {
                    sequence,
                    held: u32::from(held),
                    reserved: 0,
                })
                .expect("publish");
        }
        while let Some(command) = commands_seen.receive().expect("receive") {
            commands.push(command);
        }
        while let Some(feedback) = feedback_seen.receive().expect("receive") {
            legs.see(&feedback, now_s);
            let offset = offset_from_neutral(&config, &feedback);
            if (8.0..9.0).contains(&now_s) {
                offset_held = offset_held.max(offset);
            }
            if now_s >= 13.0 {
                offset_engaged_again = offset_engaged_again.max(offset);
            }
        }
    });
    let said = lockstep.said();
    drop(lockstep);
    assert!(
        said.contains("operator's park: fading to neutral and holding there"),
        "{said}"
    );
    assert!(
        said.contains("operator's engage: following the cueing again"),
        "{said}"
    );
    assert_eq!(
        said.matches("operator's").count(),
        2,
        "each said once: {said}"
    );
    assert_eq!(
        statuses_seen(&commands),
        [
            ControllerStatus::Idle,
            ControllerStatus::Engaging,
            ControllerStatus::Active,
            ControllerStatus::FadingToNeutral,
            ControllerStatus::Idle,
            ControllerStatus::Engaging,
            ControllerStatus::Active,
        ],
        "{said}"
    );
    println!(
        "held: at most {:.3} mm off neutral; engaged again: {:.1} mm off",
        offset_held * 1e3,
        offset_engaged_again * 1e3
    );
    assert!(offset_held < 1e-3, "parked while held: {offset_held} m");
    assert!(
        offset_engaged_again > 5e-3,
        "the sustained surge's tilt is cued again: {offset_engaged_again} m"
    );
    legs.assert_smooth();
    assert!(!plant.parked(), "the plant never took over");
}

#[test]
fn the_operators_hold_in_process() {
    the_operators_hold_parks_and_engage_follows_again(InProcess::new());
}

#[test]
fn the_operators_hold_over_iceoryx2() {
    the_operators_hold_parks_and_engage_follows_again(iceoryx());
}
