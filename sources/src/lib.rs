//! Aircraft motion from external simulators over UDP, for `listen` and `serve`.
//!
//! One tokio task per source on a background thread parses and validates
//! datagrams (`ipc::wire`), marks paused or frozen streams
//! ([`ipc::wire::PauseDetector`]) and hands good samples over a channel; the
//! control loop never waits on the network. Most sources are sockets that
//! X-Plane, FlightGear or JSBSim send to. X-Plane RREF is a client instead: it
//! subscribes to X-Plane's datarefs from its own socket, subscribes again after
//! [`RREF_SILENCE`] without a reply (X-Plane restarted), and unsubscribes when
//! the sources stop. docs/sources.md is the user's guide to each.
//!
//! [`SourceSettings`] says which sources to run, [`start_sources`] starts them,
//! and [`Counters`] counts what they accept and drop.

use std::io::Write;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, channel};

use anyhow::Context;
use ipc::AircraftMotion;
use ipc::wire::{DataLayout, JsbsimCsv};

mod counters;
mod receive;
mod rref;
mod settings;

pub use counters::Counters;
pub use rref::RREF_SILENCE;
pub use settings::{Format, SourceSettings, describe};

use receive::{Parser, SourceContext, receive};
use rref::rref_client;

/// The running UDP sources: good samples arrive on `samples`. Stopping them
/// (or dropping them) ends every task, and the RREF client unsubscribes first.
pub struct RunningSources {
    pub samples: Receiver<AircraftMotion>,
    /// Each source's format and its address: the socket it is bound to, or
    /// X-Plane's for RREF.
    pub bound: Vec<(Format, SocketAddr)>,
    stop: tokio::sync::watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RunningSources {
    /// Stops every source and waits until they have.
    pub fn stop(mut self) {
        self.join();
    }

    fn join(&mut self) {
        let _ = self.stop.send(true);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for RunningSources {
    fn drop(&mut self) {
        self.join();
    }
}

/// Binds every configured socket and starts their tasks on a background
/// runtime, writing one line per socket to `out`.
pub fn start_sources(
    settings: &SourceSettings,
    counters: Arc<Counters>,
    out: &mut impl Write,
) -> anyhow::Result<RunningSources> {
    settings.validate()?;
    let layout = DataLayout::of_version(settings.xplane_version).unwrap_or_default();
    let (sender, receiver) = channel();
    let (stop, stopped) = tokio::sync::watch::channel(false);
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .context("tokio runtime")?;
    let mut sockets = Vec::new();
    let mut bound_addresses = Vec::new();
    for (format, address) in settings.list() {
        let local = match format {
            Format::XplaneRref => ipc::wire::local_address_for(address),
            _ => address,
        };
        let socket = runtime
            .block_on(tokio::net::UdpSocket::bind(local))
            .with_context(|| format!("cannot bind {} input to {local}", format.name()))?;
        let bound = socket.local_addr().context("socket address")?;
        match format {
            Format::XplaneRref => {
                writeln!(
                    out,
                    "subscribing xplane-rref at {address} from {bound} ({} Hz)",
                    settings.rref_hz
                )?;
                bound_addresses.push((format, address));
            }
            _ => {
                writeln!(out, "listening {} on {bound}", format.name())?;
                bound_addresses.push((format, bound));
            }
        }
        sockets.push((socket, format, address));
    }
    out.flush()?;
    let context = SourceContext {
        counters,
        samples: sender,
        stop: stopped,
        pause_after_s: settings.pause_after,
    };
    let rref_hz = settings.rref_hz;
    let thread = std::thread::Builder::new()
        .name("udp-sources".into())
        .spawn(move || {
            runtime.block_on(async move {
                let mut tasks = Vec::new();
                for (socket, format, address) in sockets {
                    let context = context.clone();
                    let parser = match format {
                        Format::XplaneRref => {
                            tasks
                                .push(tokio::spawn(rref_client(socket, address, rref_hz, context)));
                            continue;
                        }
                        Format::Xplane => Parser::Xplane(layout),
                        Format::Flightgear => Parser::Flightgear,
                        Format::JsbsimCsv => Parser::JsbsimCsv(JsbsimCsv::new()),
                        Format::Native => Parser::Native,
                    };
                    tasks.push(tokio::spawn(receive(socket, parser, context)));
                }
                drop(context);
                for task in tasks {
                    let _ = task.await;
                }
            });
        })
        .context("cannot start the UDP source thread")?;
    Ok(RunningSources {
        samples: receiver,
        bound: bound_addresses,
        stop,
        thread: Some(thread),
    })
}

#[cfg(test)]
mod tests {
    use std::net::UdpSocket;
    use std::time::{Duration, Instant};

    use ipc::wire::DropReason;

    use super::*;

    fn no_sources() -> SourceSettings {
        SourceSettings {
            xplane: None,
            xplane_version: 12,
            xplane_rref: None,
            rref_hz: 100,
            flightgear: None,
            jsbsim_csv: None,
            native: None,
            pause_after: 0.5,
        }
    }

    /// Waits until `done` holds for the counts, for at most five seconds.
    fn wait_for(counters: &Counters, done: impl Fn(u64, &[u64]) -> bool) -> ipc::InputStatus {
        let started = Instant::now();
        loop {
            let status = counters.status(0, 0);
            if done(status.accepted, &status.dropped) || started.elapsed() > Duration::from_secs(5)
            {
                return status;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    #[test]
    fn out_of_range_options_are_refused() {
        let text = |settings: SourceSettings| settings.validate().unwrap_err().to_string();
        let version = text(SourceSettings {
            xplane_version: 9,
            ..no_sources()
        });
        assert_eq!(
            version,
            "--xplane-version 9 is out of range: expected 10, 11 or 12"
        );
        let hz = text(SourceSettings {
            rref_hz: 0,
            ..no_sources()
        });
        assert_eq!(
            hz,
            "--rref-hz 0 is out of range: expected 1 to 1000 values a second"
        );
        let pause = text(SourceSettings {
            pause_after: f64::NAN,
            ..no_sources()
        });
        assert!(pause.starts_with("--pause-after NaN is out of range"));
        assert!(no_sources().validate().is_ok());
    }

    #[test]
    fn a_native_sample_arrives_and_a_short_datagram_is_counted() {
        let settings = SourceSettings {
            native: Some("127.0.0.1:0".parse().unwrap()),
            ..no_sources()
        };
        let counters = Arc::new(Counters::default());
        let mut out = Vec::new();
        let running = start_sources(&settings, counters.clone(), &mut out).unwrap();
        let [(Format::Native, address)] = running.bound[..] else {
            panic!("bound {:?}", running.bound);
        };
        assert_eq!(
            String::from_utf8(out).unwrap(),
            format!("listening native on {address}\n")
        );
        let motion = AircraftMotion {
            specific_force_body_mps2: [0.0, 0.0, -9.81],
            ..AircraftMotion::default()
        };
        let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
        sender.send_to(&[1, 2, 3], address).unwrap();
        sender
            .send_to(&ipc::wire::encode_native(&motion).unwrap(), address)
            .unwrap();
        let received = running
            .samples
            .recv_timeout(Duration::from_secs(5))
            .unwrap();
        assert_eq!(received.specific_force_body_mps2, [0.0, 0.0, -9.81]);
        assert!(received.origin_ns > 0);
        let status = wait_for(&counters, |accepted, dropped| {
            accepted == 1 && dropped.iter().sum::<u64>() == 1
        });
        assert_eq!((status.accepted, status.dropped_total()), (1, 1));
        running.stop();
    }

    #[test]
    fn rref_replies_from_another_address_than_x_planes_are_dropped() {
        let xplane = UdpSocket::bind("127.0.0.1:0").unwrap();
        xplane
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let settings = SourceSettings {
            xplane_rref: Some(xplane.local_addr().unwrap()),
            ..no_sources()
        };
        let counters = Arc::new(Counters::default());
        let running = start_sources(&settings, counters.clone(), &mut Vec::new()).unwrap();
        let mut request = [0u8; ipc::wire::RREF_REQUEST_SIZE];
        let (_, client) = xplane.recv_from(&mut request).unwrap();
        assert!(client.ip().is_loopback());
        // Linux routes all of 127.0.0.0/8 to the loopback interface.
        let stranger = UdpSocket::bind("127.0.0.2:0").unwrap();
        stranger.send_to(b"RREF\0", client).unwrap();
        let status = wait_for(&counters, |_, dropped| {
            dropped[DropReason::UnexpectedSender as usize] == 1
        });
        assert_eq!(status.dropped[DropReason::UnexpectedSender as usize], 1);
        assert_eq!(status.accepted, 0);
        running.stop();
    }

    #[test]
    fn a_jsbsim_stream_takes_labels_only_from_its_sender_and_counts_changes() {
        let settings = SourceSettings {
            jsbsim_csv: Some("127.0.0.1:0".parse().unwrap()),
            ..no_sources()
        };
        let counters = Arc::new(Counters::default());
        let running = start_sources(&settings, counters.clone(), &mut Vec::new()).unwrap();
        let [(Format::JsbsimCsv, address)] = running.bound[..] else {
            panic!("bound {:?}", running.bound);
        };
        // Written as JSBSim's socket output lays it out (FGOutputSocket: a
        // `<LABELS>` line, then comma-separated values).
        let labels = "<LABELS>Time,a-pilot-x-ft_sec2,a-pilot-y-ft_sec2,a-pilot-z-ft_sec2,p-rad_sec,q-rad_sec,r-rad_sec";
        let swapped = "<LABELS>Time,a-pilot-z-ft_sec2,a-pilot-y-ft_sec2,a-pilot-x-ft_sec2,p-rad_sec,q-rad_sec,r-rad_sec";
        let jsbsim = UdpSocket::bind("127.0.0.1:0").unwrap();
        let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
        jsbsim.send_to(labels.as_bytes(), address).unwrap();
        jsbsim.send_to(b"1.0,3.0,0,-32.174,0,0,0", address).unwrap();
        let first = running
            .samples
            .recv_timeout(Duration::from_secs(5))
            .unwrap();
        // Another local process's header is refused: the columns stay JSBSim's.
        stranger.send_to(swapped.as_bytes(), address).unwrap();
        stranger
            .send_to(b"1.1,3.0,0,-32.174,0,0,0", address)
            .unwrap();
        let status = wait_for(&counters, |_, dropped| {
            dropped[DropReason::UnexpectedSender as usize] == 2
        });
        assert_eq!(status.dropped[DropReason::UnexpectedSender as usize], 2);
        jsbsim.send_to(b"1.2,3.0,0,-32.174,0,0,0", address).unwrap();
        let second = running
            .samples
            .recv_timeout(Duration::from_secs(5))
            .unwrap();
        assert_eq!(
            first.specific_force_body_mps2,
            second.specific_force_body_mps2
        );
        assert!((second.specific_force_body_mps2[0] - 3.0 * 0.3048).abs() < 1e-9);
        // The stream's own sender may change its columns: counted, and applied.
        assert_eq!(counters.labels_changed(), 0);
        jsbsim.send_to(swapped.as_bytes(), address).unwrap();
        jsbsim.send_to(b"1.3,3.0,0,-32.174,0,0,0", address).unwrap();
        let third = running
            .samples
            .recv_timeout(Duration::from_secs(5))
            .unwrap();
        assert_eq!(counters.labels_changed(), 1);
        assert!((third.specific_force_body_mps2[2] - 3.0 * 0.3048).abs() < 1e-9);
        running.stop();
    }
}
