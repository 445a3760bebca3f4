//! The command-line options of the UDP sources, which the `sources` crate runs.

use std::net::SocketAddr;

use clap::Args;
use sources::SourceSettings;

/// The UDP sources, one socket each.
#[derive(Debug, Clone, Args)]
pub struct SourceArgs {
    /// X-Plane DATA (Data Output rows 4, 16, 17): PORT or HOST:PORT to listen on
    /// (host 127.0.0.1 unless given).
    #[arg(long, value_name = "ADDR", value_parser = parse_address)]
    xplane: Option<SocketAddr>,
    /// How X-Plane fills DATA row 16 "Angular velocities": 12 sends P, Q, R in
    /// deg/s; 10 and 11 send Q, P, R in rad/s.
    #[arg(long, value_name = "N", default_value_t = 12, value_parser = clap::value_parser!(u32).range(10..=12))]
    xplane_version: u32,
    /// X-Plane RREF: subscribe to X-Plane's datarefs at its UDP port, HOST:PORT
    /// or PORT (127.0.0.1:49000 when given without a value). Needs no Data
    /// Output setup in X-Plane.
    #[arg(
        long = "xplane-rref",
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = "127.0.0.1:49000",
        value_parser = parse_address
    )]
    xplane_rref: Option<SocketAddr>,
    /// Values per second asked of X-Plane for each RREF dataref.
    #[arg(long, value_name = "HZ", default_value_t = 100)]
    rref_hz: i32,
    /// FlightGear native FDM (FGNetFDM v24): PORT or HOST:PORT.
    #[arg(long, value_name = "ADDR", value_parser = parse_address)]
    flightgear: Option<SocketAddr>,
    /// JSBSim socket CSV output (`<LABELS>` header first): PORT or HOST:PORT.
    #[arg(long = "jsbsim-csv", value_name = "ADDR", value_parser = parse_address)]
    jsbsim_csv: Option<SocketAddr>,
    /// motioncue's native binary AircraftMotion: PORT or HOST:PORT.
    #[arg(long, value_name = "ADDR", value_parser = parse_address)]
    native: Option<SocketAddr>,
    /// Seconds a stream may stay frozen (identical samples, or simulation time
    /// standing still) before it counts as a pause.
    #[arg(long, value_name = "S", default_value_t = 0.5)]
    pause_after: f64,
}

impl SourceArgs {
    /// The options as the `sources` crate takes them.
    pub fn settings(&self) -> SourceSettings {
        SourceSettings {
            xplane: self.xplane,
            xplane_version: self.xplane_version,
            xplane_rref: self.xplane_rref,
            rref_hz: self.rref_hz,
            flightgear: self.flightgear,
            jsbsim_csv: self.jsbsim_csv,
            native: self.native,
            pause_after: self.pause_after,
        }
    }
}

/// PORT (on 127.0.0.1) or HOST:PORT.
pub fn parse_address(text: &str) -> Result<SocketAddr, String> {
    let full = if text.contains(':') {
        text.to_string()
    } else {
        format!("127.0.0.1:{text}")
    };
    full.parse()
        .map_err(|_| format!("`{text}` is not PORT or HOST:PORT (for example 127.0.0.1:49005)"))
}
