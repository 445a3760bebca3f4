//! The receiving sockets: X-Plane DATA, FlightGear, JSBSim CSV and native.

use std::sync::Arc;
use std::sync::mpsc::Sender;

use ipc::AircraftMotion;
use ipc::wire::{
    DataLayout, DropReason, InputError, JsbsimCsv, MAX_DATAGRAM, PauseDetector, parse_flightgear,
    parse_native, parse_xplane,
};

use crate::{Counters, Format};

/// What every source task shares.
#[derive(Clone)]
pub(crate) struct SourceContext {
    pub counters: Arc<Counters>,
    pub samples: Sender<AircraftMotion>,
    pub stop: tokio::sync::watch::Receiver<bool>,
    pub pause_after_s: f64,
}

impl SourceContext {
    /// Marks and forwards a good sample; false once the loop has gone.
    pub fn forward(
        &self,
        detector: &mut PauseDetector,
        mut motion: AircraftMotion,
        sim_time_ns: Option<u64>,
        arrived_ns: u64,
    ) -> bool {
        motion.origin_ns = arrived_ns;
        detector.mark(&mut motion, sim_time_ns, arrived_ns);
        self.samples.send(motion).is_ok()
    }
}

/// How one receiving socket reads its datagrams.
pub(crate) enum Parser {
    Xplane(DataLayout),
    Flightgear,
    JsbsimCsv(JsbsimCsv),
    Native,
}

impl Parser {
    fn format(&self) -> Format {
        match self {
            Parser::Xplane(_) => Format::Xplane,
            Parser::Flightgear => Format::Flightgear,
            Parser::JsbsimCsv(_) => Format::JsbsimCsv,
            Parser::Native => Format::Native,
        }
    }

    /// A sample, or `None` for a JSBSim `<LABELS>` header; with the simulation
    /// time when the format carries one (JSBSim's stands still in a hold).
    fn parse(&mut self, bytes: &[u8]) -> Result<Option<(AircraftMotion, Option<u64>)>, InputError> {
        let untimed = |motion: AircraftMotion| Some((motion, None));
        match self {
            Parser::Xplane(layout) => parse_xplane(bytes, *layout, 0).map(untimed),
            Parser::Flightgear => parse_flightgear(bytes, 0).map(untimed),
            Parser::JsbsimCsv(csv) => Ok(csv
                .parse(bytes)?
                .map(|motion| (motion, Some(motion.time_ns)))),
            Parser::Native => parse_native(bytes).map(untimed),
        }
    }
}

/// How long a JSBSim stream must be silent before another sender may take it
/// over with its own `<LABELS>` (a restarted JSBSim sends from a new port).
pub const STREAM_TAKEOVER_S: f64 = 2.0;

/// The one sender a JSBSim CSV stream is read from: the first to send a
/// `<LABELS>` header. Anyone else is refused, so a stray header cannot remap the
/// columns of a running stream.
#[derive(Default)]
struct StreamSender {
    /// The sender and when it was last heard (ns).
    pinned: Option<(std::net::SocketAddr, u64)>,
}

impl StreamSender {
    fn accepts(&mut self, from: std::net::SocketAddr, bytes: &[u8], now_ns: u64) -> bool {
        let silent_ns = ipc::nanos_from_seconds(STREAM_TAKEOVER_S);
        let header = JsbsimCsv::is_header(bytes);
        let (accepted, pin) = match self.pinned {
            Some((sender, _)) if sender == from => (true, true),
            Some((_, heard_ns)) if now_ns.saturating_sub(heard_ns) < silent_ns => (false, false),
            // A silent stream: only a header starts a new one.
            Some(_) => (header, header),
            // No stream yet: the parser refuses data before a header.
            None => (true, header),
        };
        if pin {
            self.pinned = Some((from, now_ns));
        }
        accepted
    }
}

/// Receives on one socket until the sources stop, forwarding good samples.
pub(crate) async fn receive(
    socket: tokio::net::UdpSocket,
    mut parser: Parser,
    mut context: SourceContext,
) {
    let mut buffer = vec![0u8; MAX_DATAGRAM + 1];
    let mut detector = PauseDetector::new(context.pause_after_s);
    let format = parser.format();
    let mut stream = StreamSender::default();
    loop {
        let received = tokio::select! {
            _ = context.stop.changed() => return,
            received = socket.recv_from(&mut buffer) => received,
        };
        let Ok((length, from)) = received else {
            continue;
        };
        let arrived_ns = ipc::monotonic_ns();
        if let Parser::JsbsimCsv(_) = &parser
            && !stream.accepts(from, &buffer[..length.min(MAX_DATAGRAM)], arrived_ns)
        {
            context.counters.dropped_one(DropReason::UnexpectedSender);
            continue;
        }
        let columns_before = match &parser {
            Parser::JsbsimCsv(csv) => csv.columns(),
            _ => None,
        };
        let parsed = if length > MAX_DATAGRAM {
            Err(InputError {
                reason: DropReason::Oversized,
                detail: format!("{length} bytes"),
            })
        } else {
            parser.parse(&buffer[..length])
        };
        // A JSBSim `<LABELS>` header is neither a sample nor a drop.
        if !matches!(parsed, Ok(None)) {
            context.counters.count(&parsed, format);
        } else if let Parser::JsbsimCsv(csv) = &parser
            && columns_before.is_some()
            && csv.columns() != columns_before
        {
            context.counters.labels_changed_once();
            tracing::warn!(
                "the JSBSim stream from {from} changed its columns to {:?}",
                csv.columns()
            );
        }
        if let Ok(Some((motion, sim_time_ns))) = parsed
            && !context.forward(&mut detector, motion, sim_time_ns, arrived_ns)
        {
            return;
        }
    }
}
