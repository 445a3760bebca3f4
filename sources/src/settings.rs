//! Which sources to run and how, without a command line.

use std::net::SocketAddr;

use ipc::wire::DataLayout;

/// The UDP sources, one socket each, and the options they share. Error texts
/// name the command-line options these come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceSettings {
    /// X-Plane DATA: the address to listen on.
    pub xplane: Option<SocketAddr>,
    /// How X-Plane fills DATA row 16: 12 sends P, Q, R in deg/s; 10 and 11
    /// send Q, P, R in rad/s.
    pub xplane_version: u32,
    /// X-Plane RREF: X-Plane's address, to subscribe at.
    pub xplane_rref: Option<SocketAddr>,
    /// Values per second asked of X-Plane for each RREF dataref.
    pub rref_hz: i32,
    /// FlightGear native FDM (FGNetFDM v24): the address to listen on.
    pub flightgear: Option<SocketAddr>,
    /// JSBSim socket CSV output: the address to listen on.
    pub jsbsim_csv: Option<SocketAddr>,
    /// motioncue's native binary AircraftMotion: the address to listen on.
    pub native: Option<SocketAddr>,
    /// Seconds a stream may stay frozen before it counts as a pause.
    pub pause_after: f64,
}

impl SourceSettings {
    /// The configured sources, in a fixed order.
    pub fn list(&self) -> Vec<(Format, SocketAddr)> {
        [
            (Format::Xplane, self.xplane),
            (Format::XplaneRref, self.xplane_rref),
            (Format::Flightgear, self.flightgear),
            (Format::JsbsimCsv, self.jsbsim_csv),
            (Format::Native, self.native),
        ]
        .into_iter()
        .filter_map(|(format, address)| address.map(|address| (format, address)))
        .collect()
    }

    /// Checks the ranges of the options.
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            DataLayout::of_version(self.xplane_version).is_some(),
            "--xplane-version {} is out of range: expected 10, 11 or 12",
            self.xplane_version
        );
        anyhow::ensure!(
            (1..=1000).contains(&self.rref_hz),
            "--rref-hz {} is out of range: expected 1 to 1000 values a second",
            self.rref_hz
        );
        anyhow::ensure!(
            self.pause_after.is_finite() && self.pause_after > 0.0 && self.pause_after <= 60.0,
            "--pause-after {} is out of range: expected more than 0 and at most 60 seconds",
            self.pause_after
        );
        Ok(())
    }
}

/// A description of `sources` for summaries and logs.
pub fn describe(sources: &[(Format, SocketAddr)]) -> String {
    let list = sources
        .iter()
        .map(|(format, address)| match format {
            Format::XplaneRref => format!("{} from X-Plane at {address}", format.name()),
            _ => format!("{} on {address}", format.name()),
        })
        .collect::<Vec<_>>()
        .join(", ");
    format!("UDP {list}")
}

/// What a source receives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Xplane,
    XplaneRref,
    Flightgear,
    JsbsimCsv,
    Native,
}

impl Format {
    /// The name the command line and the logs use.
    pub fn name(self) -> &'static str {
        match self {
            Format::Xplane => "xplane",
            Format::XplaneRref => "xplane-rref",
            Format::Flightgear => "flightgear",
            Format::JsbsimCsv => "jsbsim-csv",
            Format::Native => "native",
        }
    }
}
