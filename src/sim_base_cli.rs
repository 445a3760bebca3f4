//! `motioncue sim-base`: a simulated Moog-style motion base on a UDP port, for
//! trying the driver path without hardware and for the end-to-end tests.

use std::io::Write;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use motion_base::moog::{MachineState, decode_command, word};
use motion_base::sim_base::{DEFAULT_PORT, SimBase, SimBaseConfig};

use crate::sources::parse_address;

#[derive(Debug, Args)]
pub struct SimBaseArgs {
    /// Where to listen: PORT or HOST:PORT (127.0.0.1 unless a host is given).
    #[arg(long, value_name = "ADDR", value_parser = parse_address, default_value_t = default_address())]
    port: SocketAddr,
    /// Seconds to run; until Ctrl-C when absent.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Envelope per degree of freedom, roll, pitch, heave, surge, yaw, lateral
    /// (rad, m); a command beyond it is an envelope fault.
    #[arg(long, value_name = "R,P,H,S,Y,L", value_delimiter = ',')]
    envelope: Option<Vec<f64>>,
    /// Time constant of the first-order response (s).
    #[arg(long, default_value_t = 0.05)]
    time_constant: f64,
    /// Bits above the machine state to set in every status word (hex with 0x, or
    /// decimal; the low 4 bits must be clear), as a real 6DOF2000E reports its
    /// command mode and feedback type there: for example 0xa0.
    #[arg(long, value_name = "BITS", value_parser = parse_state_bits, default_value = "0")]
    state_bits: u32,
}

/// Where `sim-base` listens by default: 127.0.0.1 on an unprivileged port.
pub fn default_address() -> SocketAddr {
    SocketAddr::from((Ipv4Addr::LOCALHOST, DEFAULT_PORT))
}

fn parse_state_bits(text: &str) -> Result<u32, String> {
    let parsed = match text.strip_prefix("0x").or_else(|| text.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16),
        None => text.parse(),
    };
    let bits = parsed.map_err(|_| format!("`{text}` is not a 32-bit number (e.g. 0xa0)"))?;
    if bits & motion_base::moog::STATE_MASK != 0 {
        return Err(format!(
            "{bits:#x} sets bits of the machine state (the low 4 bits): expected bits above them, e.g. {:#x}",
            bits & !motion_base::moog::STATE_MASK
        ));
    }
    Ok(bits)
}

pub fn run(args: SimBaseArgs, out: &mut impl Write) -> anyhow::Result<()> {
    crate::args::check_duration(args.duration)?;
    let mut config = SimBaseConfig {
        time_constant_s: args.time_constant,
        other_state_bits: args.state_bits,
        ..SimBaseConfig::default()
    };
    if let Some(envelope) = &args.envelope {
        anyhow::ensure!(
            envelope.len() == 6,
            "--envelope has {} values: expected 6 (roll, pitch, heave, surge, yaw, lateral)",
            envelope.len()
        );
        for (index, value) in envelope.iter().enumerate() {
            anyhow::ensure!(
                value.is_finite() && *value > 0.0,
                "--envelope value {} ({value}) is not a positive number",
                index + 1
            );
            config.envelope[index] = *value;
        }
    }
    anyhow::ensure!(
        args.time_constant.is_finite() && args.time_constant > 0.0,
        "--time-constant {} is out of range: expected a positive number of seconds",
        args.time_constant
    );
    let socket =
        UdpSocket::bind(args.port).with_context(|| format!("cannot bind {}", args.port))?;
    socket
        .set_read_timeout(Some(Duration::from_millis(2)))
        .context("socket timeout")?;
    writeln!(
        out,
        "sim-base listening on {}",
        socket.local_addr().context("socket address")?
    )?;
    out.flush()?;
    let stop = crate::args::stop_signals()?;
    let started = Instant::now();
    let duration_s = args.duration.unwrap_or(f64::INFINITY);
    let mut base = SimBase::new(config);
    let mut state = base.state();
    let mut faults = 0;
    let mut last_position: Option<[f32; 6]> = None;
    let mut largest_step = [0.0f32; 6];
    let mut bad = 0u64;
    let mut last_step_s = 0.0;
    let mut buffer = [0u8; 256];
    loop {
        let now_s = started.elapsed().as_secs_f64();
        if now_s >= duration_s || stop.any() {
            break;
        }
        match socket.recv_from(&mut buffer) {
            Ok((length, from)) => {
                let bytes = &buffer[..length];
                if let Ok((command_word, dof)) = decode_command(bytes)
                    && command_word == word::NEW_POSITION
                    && base.state() == MachineState::Engaged
                {
                    let values = dof.values();
                    if let Some(previous) = last_position {
                        for axis in 0..6 {
                            largest_step[axis] =
                                largest_step[axis].max((values[axis] - previous[axis]).abs());
                        }
                    }
                    last_position = Some(values);
                }
                if base.on_datagram(now_s, bytes).is_err() {
                    bad += 1;
                }
                base.step(now_s, now_s - last_step_s);
                last_step_s = now_s;
                // The base answers every datagram with its status.
                let _ = socket.send_to(&base.status_datagram(), from);
            }
            Err(error)
                if matches!(
                    error.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ) => {}
            Err(error) => return Err(error).context("sim-base receive"),
        }
        base.step(now_s, now_s - last_step_s);
        last_step_s = now_s;
        if base.state() != state || base.faults() != faults {
            state = base.state();
            faults = base.faults();
            writeln!(
                out,
                "sim-base: t = {now_s:.3} s: state {state:?}, faults {faults:#x}"
            )?;
            out.flush()?;
            if state != MachineState::Engaged {
                last_position = None;
            }
        }
    }
    writeln!(
        out,
        "sim-base: {} commands, {bad} bad; largest step between positions (roll, pitch, heave, surge, yaw, lateral): {largest_step:?}",
        base.commands()
    )?;
    Ok(())
}
