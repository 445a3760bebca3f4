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

/// Receives on one socket until the sources stop, forwarding good samples.
pub(crate) async fn receive(
    socket: tokio::net::UdpSocket,
    mut parser: Parser,
    mut context: SourceContext,
) {
    let mut buffer = vec![0u8; MAX_DATAGRAM + 1];
    let mut detector = PauseDetector::new(context.pause_after_s);
    let format = parser.format();
    loop {
        let received = tokio::select! {
            _ = context.stop.changed() => return,
            received = socket.recv_from(&mut buffer) => received,
        };
        let Ok((length, _)) = received else {
            continue;
        };
        let arrived_ns = ipc::monotonic_ns();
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
        }
        if let Ok(Some((motion, sim_time_ns))) = parsed
            && !context.forward(&mut detector, motion, sim_time_ns, arrived_ns)
        {
            return;
        }
    }
}
