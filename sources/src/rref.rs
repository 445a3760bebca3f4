//! The X-Plane RREF client: it subscribes to X-Plane's datarefs from its own
//! socket and listens to X-Plane's address only.

use std::net::SocketAddr;
use std::time::Duration;

use ipc::wire::{DropReason, InputError, MAX_DATAGRAM, PauseDetector, RrefSubscription};

use crate::Format;
use crate::receive::SourceContext;

/// Silence after which the RREF client subscribes again.
pub const RREF_SILENCE: Duration = Duration::from_secs(2);

/// A base for this run's RREF indices, so that values X-Plane still sends for an
/// earlier run's subscriptions on a reused port are told apart.
fn rref_index_base() -> i32 {
    let mixed = u64::from(std::process::id()).wrapping_mul(0x9E37_79B9) ^ ipc::monotonic_ns();
    1000 + 16 * (mixed % 100_000) as i32
}

/// Sends every request, logging a failure (X-Plane not started yet is normal).
async fn send_requests(
    socket: &tokio::net::UdpSocket,
    xplane: SocketAddr,
    requests: &[[u8; ipc::wire::RREF_REQUEST_SIZE]],
) {
    for request in requests {
        if let Err(error) = socket.send_to(request, xplane).await {
            tracing::debug!("RREF request to {xplane} failed: {error}");
        }
    }
}

/// Subscribes to X-Plane's datarefs and assembles its replies, until the sources
/// stop; then unsubscribes.
pub(crate) async fn rref_client(
    socket: tokio::net::UdpSocket,
    xplane: SocketAddr,
    frequency_hz: i32,
    mut context: SourceContext,
) {
    let mut subscription = RrefSubscription::new(rref_index_base());
    let subscribe = subscription.requests(frequency_hz);
    let unsubscribe = subscription.requests(0);
    let mut buffer = vec![0u8; MAX_DATAGRAM + 1];
    let mut detector = PauseDetector::new(context.pause_after_s);
    send_requests(&socket, xplane, &subscribe).await;
    let mut last_reply = tokio::time::Instant::now();
    // Whether X-Plane has gone quiet; said once, not at every new subscription.
    let mut silent = false;
    let mut check = tokio::time::interval(Duration::from_millis(100));
    loop {
        let received = tokio::select! {
            _ = context.stop.changed() => break,
            _ = check.tick() => {
                if last_reply.elapsed() >= RREF_SILENCE {
                    if !silent {
                        eprintln!(
                            "xplane-rref: no reply from X-Plane at {xplane} for {} s: subscribing again every {} s",
                            RREF_SILENCE.as_secs(),
                            RREF_SILENCE.as_secs()
                        );
                        silent = true;
                    }
                    send_requests(&socket, xplane, &subscribe).await;
                    last_reply = tokio::time::Instant::now();
                }
                continue;
            }
            received = socket.recv_from(&mut buffer) => received,
        };
        let Ok((length, from)) = received else {
            continue;
        };
        let arrived_ns = ipc::monotonic_ns();
        let parsed = if from.ip() != xplane.ip() {
            Err(InputError {
                reason: DropReason::UnexpectedSender,
                detail: format!("from {from}, expected X-Plane at {}", xplane.ip()),
            })
        } else if length > MAX_DATAGRAM {
            Err(InputError {
                reason: DropReason::Oversized,
                detail: format!("{length} bytes"),
            })
        } else {
            subscription.parse(&buffer[..length], 0)
        };
        match &parsed {
            // Its requested values are applied; the datagram counts as unrequested.
            Ok(reply) if reply.unrequested > 0 => {
                context.counters.dropped_one(DropReason::Unrequested);
            }
            other => context.counters.count(other, Format::XplaneRref),
        }
        if let Ok(reply) = parsed {
            last_reply = tokio::time::Instant::now();
            if silent {
                eprintln!("xplane-rref: X-Plane at {xplane} replies again");
                silent = false;
            }
            if let Some(motion) = reply.motion
                && !context.forward(&mut detector, motion, None, arrived_ns)
            {
                break;
            }
        }
    }
    send_requests(&socket, xplane, &unsubscribe).await;
}
