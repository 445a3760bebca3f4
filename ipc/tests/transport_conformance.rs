//! The same cases over both transports: iceoryx2 shared memory and in process.

use std::sync::atomic::{AtomicU32, Ordering};

use ipc::transport::{Iceoryx, InProcess, Message, Publish, Subscribe, Transport, TransportError};
use ipc::{ActuatorCommand, LegFeedback, PlatformReference};

/// An instance name no other test or process uses.
fn unique_instance(case: &str) -> String {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    format!(
        "test-{}-{case}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

fn reference(sequence: u64) -> PlatformReference {
    PlatformReference {
        sequence,
        time_ns: sequence * 10_000_000,
        pose: [0.01 * sequence as f64, 0.0, 0.0, 0.0, 0.0, -0.002],
        ..PlatformReference::default()
    }
}

fn messages_arrive_in_order<T: Transport>(transport: &T) {
    let mut subscriber = transport
        .subscriber::<PlatformReference>()
        .expect("subscriber");
    let mut publisher = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    assert_eq!(subscriber.receive().expect("receive"), None, "nothing yet");
    for sequence in 0..5 {
        publisher.publish(&reference(sequence)).expect("publish");
    }
    for sequence in 0..5 {
        assert_eq!(
            subscriber.receive().expect("receive"),
            Some(reference(sequence))
        );
    }
    assert_eq!(subscriber.receive().expect("receive"), None);
}

fn latest_keeps_only_the_newest<T: Transport>(transport: &T) {
    let mut subscriber = transport
        .subscriber::<PlatformReference>()
        .expect("subscriber");
    let mut publisher = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    for sequence in 10..20 {
        publisher.publish(&reference(sequence)).expect("publish");
    }
    assert_eq!(subscriber.latest().expect("latest"), Some(reference(19)));
    assert_eq!(subscriber.latest().expect("latest"), None, "drained");
}

fn every_subscriber_gets_every_message_and_topics_stay_apart<T: Transport>(transport: &T) {
    let mut first = transport
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
    let mut second = transport
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
    let mut other_topic = transport.subscriber::<LegFeedback>().expect("subscriber");
    let mut publisher = transport.publisher::<ActuatorCommand>().expect("publisher");
    let command = ActuatorCommand {
        sequence: 7,
        time_ns: 1,
        leg_force_n: [1.0, -2.0, 3.0, -4.0, 5.0, f64::NAN],
        saturated_mask: 0b100001,
        status: 2,
        origin_ns: 99,
    };
    publisher.publish(&command).expect("publish");
    for subscriber in [&mut first, &mut second] {
        let received = subscriber.receive().expect("receive").expect("a message");
        assert_eq!(received.sequence, 7);
        assert_eq!(received.saturated_mask, 0b100001);
        assert_eq!(received.leg_force_n[..5], command.leg_force_n[..5]);
        assert!(received.leg_force_n[5].is_nan(), "bits travel unchanged");
    }
    assert_eq!(other_topic.receive().expect("receive"), None);
}

fn a_late_subscriber_sees_only_what_follows<T: Transport>(transport: &T) {
    let mut publisher = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    publisher.publish(&reference(1)).expect("publish");
    let mut late = transport
        .subscriber::<PlatformReference>()
        .expect("subscriber");
    publisher.publish(&reference(2)).expect("publish");
    assert_eq!(late.receive().expect("receive"), Some(reference(2)));
    assert_eq!(late.receive().expect("receive"), None);
}

fn a_loan_written_in_place_arrives_intact<T: Transport>(transport: &T) {
    let mut subscriber = transport
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
    let mut publisher = transport.publisher::<ActuatorCommand>().expect("publisher");
    let mut loan = publisher.loan().expect("loan");
    assert_eq!(
        *loan,
        ActuatorCommand::default(),
        "a loan starts as the default"
    );
    loan.sequence = 3;
    loan.time_ns = 30;
    for (leg, force) in loan.leg_force_n.iter_mut().enumerate() {
        *force = 100.0 * leg as f64 - 250.0;
    }
    loan.leg_force_n[5] = f64::NAN;
    loan.saturated_mask = 0b010010;
    loan.status = 2;
    loan.origin_ns = 12_345;
    let written = *loan;
    assert_eq!(subscriber.receive().expect("receive"), None, "not sent yet");
    publisher.send(loan).expect("send");
    let received = subscriber.receive().expect("receive").expect("a message");
    assert_eq!(received.leg_force_n[..5], written.leg_force_n[..5]);
    assert_eq!(
        received.leg_force_n[5].to_bits(),
        written.leg_force_n[5].to_bits()
    );
    assert_eq!(
        (
            received.sequence,
            received.time_ns,
            received.saturated_mask,
            received.status,
            received.origin_ns
        ),
        (3, 30, 0b010010, 2, 12_345)
    );
    assert_eq!(subscriber.receive().expect("receive"), None);
}

fn a_dropped_loan_is_not_delivered<T: Transport>(transport: &T) {
    let mut subscriber = transport
        .subscriber::<PlatformReference>()
        .expect("subscriber");
    let mut publisher = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    let mut loan = publisher.loan().expect("loan");
    *loan = reference(1);
    drop(loan);
    assert_eq!(subscriber.receive().expect("receive"), None, "discarded");
    // Dropping returns the sample: far more loans than any pool holds still work.
    for sequence in 0..(4 * ipc::transport::SUBSCRIBER_BUFFER) as u64 {
        let mut loan = publisher.loan().expect("loan");
        loan.sequence = sequence;
    }
    assert_eq!(
        subscriber.receive().expect("receive"),
        None,
        "all discarded"
    );
    publisher.publish(&reference(2)).expect("publish");
    assert_eq!(subscriber.receive().expect("receive"), Some(reference(2)));
    assert_eq!(subscriber.receive().expect("receive"), None);
}

fn loans_and_publish_interleave_in_send_order<T: Transport>(transport: &T) {
    let mut subscriber = transport
        .subscriber::<PlatformReference>()
        .expect("subscriber");
    let mut publisher = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    for sequence in 0..6 {
        if sequence % 2 == 0 {
            let mut loan = publisher.loan().expect("loan");
            *loan = reference(sequence);
            publisher.send(loan).expect("send");
        } else {
            publisher.publish(&reference(sequence)).expect("publish");
        }
    }
    // A loan held while another message goes out arrives after it: send order counts.
    let mut held = publisher.loan().expect("loan");
    held.sequence = 7;
    publisher.publish(&reference(6)).expect("publish");
    *held = reference(7);
    publisher.send(held).expect("send");
    for sequence in 0..8 {
        assert_eq!(
            subscriber.receive().expect("receive"),
            Some(reference(sequence))
        );
    }
    assert_eq!(subscriber.receive().expect("receive"), None);
}

macro_rules! conformance {
    ($module:ident, $make:expr) => {
        mod $module {
            use super::*;

            #[test]
            fn messages_arrive_in_order() {
                super::messages_arrive_in_order(&$make("order"));
            }

            #[test]
            fn latest_keeps_only_the_newest() {
                super::latest_keeps_only_the_newest(&$make("latest"));
            }

            #[test]
            fn every_subscriber_gets_every_message_and_topics_stay_apart() {
                super::every_subscriber_gets_every_message_and_topics_stay_apart(&$make("fanout"));
            }

            #[test]
            fn a_late_subscriber_sees_only_what_follows() {
                super::a_late_subscriber_sees_only_what_follows(&$make("late"));
            }

            #[test]
            fn a_loan_written_in_place_arrives_intact() {
                super::a_loan_written_in_place_arrives_intact(&$make("loan"));
            }

            #[test]
            fn a_dropped_loan_is_not_delivered() {
                super::a_dropped_loan_is_not_delivered(&$make("dropped"));
            }

            #[test]
            fn loans_and_publish_interleave_in_send_order() {
                super::loans_and_publish_interleave_in_send_order(&$make("interleave"));
            }
        }
    };
}

conformance!(in_process, |_case: &str| InProcess::new());
conformance!(iceoryx2, |case: &str| Iceoryx::new(&unique_instance(case))
    .expect("node"));

#[test]
fn iceoryx2_publish_copy_mixes_with_loans() {
    let transport = Iceoryx::new(&unique_instance("copy")).expect("node");
    let mut subscriber = transport
        .subscriber::<PlatformReference>()
        .expect("subscriber");
    let mut publisher = transport
        .publisher::<PlatformReference>()
        .expect("publisher");
    publisher.publish_copy(&reference(0)).expect("publish copy");
    let mut loan = publisher.loan().expect("loan");
    *loan = reference(1);
    publisher.send(loan).expect("send");
    publisher.publish_copy(&reference(2)).expect("publish copy");
    for sequence in 0..3 {
        assert_eq!(
            subscriber.receive().expect("receive"),
            Some(reference(sequence))
        );
    }
    assert_eq!(subscriber.receive().expect("receive"), None);
}

#[test]
fn instance_names_are_checked() {
    let error = Iceoryx::new("bad name/with slash").err().expect("rejected");
    assert!(error.to_string().contains("bad name/with slash"));
}

#[test]
fn a_topic_has_one_publisher_over_iceoryx2() {
    let instance = format!("one-pub-{}", std::process::id());
    let controller = Iceoryx::for_stage(&instance, "controller").expect("node");
    let rogue = Iceoryx::new(&instance).expect("node");
    let _commands = controller
        .publisher::<ActuatorCommand>()
        .expect("the controller publishes commands");
    let error = rogue
        .publisher::<ActuatorCommand>()
        .map(|_| ())
        .expect_err("a second publisher is refused");
    assert_eq!(
        error,
        TransportError::PublisherTaken {
            topic: ActuatorCommand::TOPIC,
            instance: instance.clone(),
        }
    );
    assert!(
        error.to_string().contains("already has its one publisher"),
        "{error}"
    );
    // Subscribers are not limited that way.
    let _one = rogue.subscriber::<ActuatorCommand>().expect("subscriber");
    let _two = controller
        .subscriber::<ActuatorCommand>()
        .expect("subscriber");
}

#[test]
fn iceoryx2_files_live_in_a_directory_only_its_owner_can_use() {
    use ipc::transport::ensure_private_directory;
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().expect("temp dir");
    let fresh = dir.path().join("fresh");
    ensure_private_directory(&fresh).expect("created");
    let mode = std::fs::metadata(&fresh)
        .expect("exists")
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode, 0o700);
    ensure_private_directory(&fresh).expect("and accepted again");
    // Open to others (another user could have made it, or loosened it): refused.
    let shared = dir.path().join("shared");
    std::fs::create_dir(&shared).expect("create");
    std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o777)).expect("chmod");
    let error = ensure_private_directory(&shared).unwrap_err().to_string();
    assert!(
        error.contains("has mode 777: expected access for its owner only"),
        "{error}"
    );
    // A symlink planted where the directory should be: refused, not followed.
    let planted = dir.path().join("planted");
    std::os::unix::fs::symlink(&fresh, &planted).expect("symlink");
    let error = ensure_private_directory(&planted).unwrap_err().to_string();
    assert!(error.contains("is not a directory"), "{error}");
    // The directory this user's servers use passes the same checks.
    let used = ipc::transport::private_directory().expect("usable");
    assert_eq!(
        std::fs::metadata(&used)
            .expect("exists")
            .permissions()
            .mode()
            & 0o077,
        0
    );
}
