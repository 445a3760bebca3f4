//! `serve`'s frames when it drives a motion base: no controller, so no
//! telemetry; each frame comes from the driver stage's leg feedback and the
//! cueing's references, with the commanded platform motion perceived.

use dashboard::{Engagement, ServeFeed, frame_channel};
use ipc::transport::{InProcess, Publish, Transport};
use ipc::{LegFeedback, PlatformReference};

#[test]
fn a_driven_base_gets_frames_from_its_feedback_and_the_references() {
    let config = pipeline::config::load(None).expect("the reference config");
    let transport = InProcess::new();
    let (writer, mut reader) = frame_channel();
    let mut feed = ServeFeed::new(&transport, writer, &config, 0.02, 0.5).expect("feed");
    let mut references = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let mut feedback = transport.publisher::<LegFeedback>().expect("publisher");

    // Nothing yet: no frame.
    feed.poll(false, false).expect("poll");
    assert!(reader.newest().is_none());

    // Level, so that the head feels the surge alone beside the 1 g.
    let pose = [0.05, -0.02, 0.01, 0.0, 0.0, 0.0];
    let legs = config.model.legs(&platform::Pose::from(pose)).lengths_m;
    for step in 0..50u64 {
        let time_ns = step * 20_000_000;
        references
            .publish(&PlatformReference {
                time_ns,
                pose,
                // Surging forward at 1 m/s^2.
                twist_rate: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                engaged: 1,
                ..PlatformReference::default()
            })
            .expect("publish");
        feedback
            .publish(&LegFeedback {
                sequence: step,
                time_ns,
                leg_length_m: ipc_legs(&legs),
                ..LegFeedback::default()
            })
            .expect("publish");
        feed.poll(false, false).expect("poll");
    }
    let frame = reader.newest().expect("a frame");
    assert_eq!(frame.engagement, Engagement::Engaged);
    assert_eq!(frame.driver, Some("following the cueing"));
    assert_eq!(frame.commanded_pose, pose);
    for (achieved, commanded) in frame.achieved_pose.iter().zip(pose) {
        assert!(
            (achieved - commanded).abs() < 1e-9,
            "{:?}",
            frame.achieved_pose
        );
    }
    assert_eq!(frame.leg_force_n, None);
    let platform = frame.platform.expect("the commanded platform motion");
    // At the head: the surge, and 1 g up (z down).
    assert!(
        (platform.specific_force_mps2[0] - 1.0).abs() < 0.1,
        "{platform:?}"
    );
    assert!(platform.specific_force_mps2[2] < -9.0, "{platform:?}");
    let perceived = frame.perceived_platform.expect("perceived");
    assert!(perceived.specific_force_mps2[0] > 0.0, "{perceived:?}");
    // As the scores take it: unit static gain with the 1 g removed, so a
    // level platform perceives no heave.
    assert!(
        perceived.specific_force_mps2[2].abs() < 0.05,
        "{perceived:?}"
    );

    // A fault in the feedback is a fault on the page.
    feedback
        .publish(&LegFeedback {
            sequence: 50,
            time_ns: 50 * 20_000_000,
            leg_length_m: ipc_legs(&legs),
            fault_mask: 1,
            flags: LegFeedback::NOT_FOLLOWING,
        })
        .expect("publish");
    feed.poll(false, false).expect("poll");
    let frame = reader.newest().expect("a frame");
    assert_eq!(frame.engagement, Engagement::Fault);
    assert_eq!(frame.driver, Some("fault"));
}

fn ipc_legs(legs: &platform::LegVector) -> [f64; 6] {
    pipeline::stages::array6(legs.as_slice())
}

/// Under the operator's hold a base on its way to neutral is parking, the
/// frame says it is held, and it carries the gains `serve` last sent.
#[test]
fn a_held_base_is_parking_and_the_frame_carries_the_gains_sent() {
    let config = pipeline::config::load(None).expect("the reference config");
    let transport = InProcess::new();
    let (writer, mut reader) = frame_channel();
    let mut feed = ServeFeed::new(&transport, writer, &config, 0.02, 0.5).expect("feed");
    let mut feedback = transport.publisher::<LegFeedback>().expect("publisher");
    let mut gains = cueing::WashoutGains::of(&config.washout);
    gains.translational.scale[0] *= 0.5;
    feed.set_gains(cueing::CueingGains::Classical(gains));
    let legs = config
        .model
        .legs(&platform::Pose::from([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .lengths_m;
    feedback
        .publish(&LegFeedback {
            sequence: 1,
            time_ns: 20_000_000,
            leg_length_m: ipc_legs(&legs),
            flags: LegFeedback::NOT_FOLLOWING,
            ..LegFeedback::default()
        })
        .expect("publish");
    feed.poll(false, true).expect("poll");
    let frame = reader.newest().expect("a frame");
    assert_eq!(frame.engagement, Engagement::Parking);
    assert!(frame.held);
    assert_eq!(frame.washout_gains, Some(gains));
}

/// `serve` driving a crank-arm rig: the frames carry the arms at the pose the
/// driver's feedback gives, each tip the config's 0.1 m arm from its motor and
/// the 0.3 m rod from its top-frame joint (configs/crank-arm-hobby.toml).
#[test]
fn a_driven_crank_rig_gets_its_arms_in_the_frames() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/crank-arm-hobby.toml"
    );
    let config =
        pipeline::config::load(Some(std::path::Path::new(path))).expect("the hobby config");
    let transport = InProcess::new();
    let (writer, mut reader) = frame_channel();
    let mut feed = ServeFeed::new(&transport, writer, &config, 0.02, 0.5).expect("feed");
    let mut feedback = transport.publisher::<LegFeedback>().expect("publisher");
    let pose = platform::Pose::from([0.01, -0.005, 0.004, 0.02, -0.01, 0.03]);
    let legs = config.model.legs(&pose).lengths_m;
    feedback
        .publish(&LegFeedback {
            sequence: 1,
            time_ns: 20_000_000,
            leg_length_m: ipc_legs(&legs),
            ..LegFeedback::default()
        })
        .expect("publish");
    feed.poll(false, false).expect("poll");
    let frame = reader.newest().expect("a frame");
    let tips = frame.arm_tips_m.expect("arm tips");
    let angles = frame.arm_angle_rad.expect("arm angles");
    let arms = config.model.crank_arms().expect("a crank rig");
    let joints = config.model.legs(&pose);
    for (index, arm) in arms.arms().iter().enumerate() {
        let tip = nalgebra::Vector3::from(tips[index]);
        let motor = arm.motor_m();
        let joint = joints.position_m + joints.arms_m[index];
        assert!(((tip - motor).norm() - 0.1).abs() < 1e-6, "arm {index}");
        assert!(((joint - tip).norm() - 0.3).abs() < 1e-6, "rod {index}");
        assert!(angles[index].abs() < 70f64.to_radians());
    }
}
