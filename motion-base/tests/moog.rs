//! The Moog-style protocol: byte layouts against hand-worked examples, the axis
//! conversion, the state word (machine state in the low 4 bits, other bits kept),
//! and the bridge's state machine against the simulated base, including faults,
//! a silent base and slow engages; the UDP driver against a base on loopback.

use motion_base::moog::{
    BridgeConfig, BridgeFault, BridgePhase, MachineState, MoogBridge, MoogDof, MoogStatus,
    MoogUdpDriver, ProtocolError, StateWord, decode_command, decode_status, encode_command,
    encode_status, word,
};
use motion_base::sim_base::{FAULT_ENVELOPE, SimBase, SimBaseConfig};
use motion_base::{DriveCommand, DriveState, Driver};

/// x 1 m forward, z -0.125 m (up), roll 0.5, pitch -0.25, yaw -2 rad: all exact in f32.
const POSE: [f64; 6] = [1.0, 0.0, -0.125, 0.5, -0.25, -2.0];

#[test]
fn a_command_is_word_then_roll_pitch_heave_surge_yaw_lateral_big_endian() {
    let bytes = encode_command(word::NEW_POSITION, &MoogDof::from_pose(&POSE, 0.0));
    #[rustfmt::skip]
    let expected: [u8; 32] = [
        0x00, 0x00, 0x00, 0x82,  // 130 NEW_POSITION
        0x3f, 0x00, 0x00, 0x00,  // roll 0.5
        0xbe, 0x80, 0x00, 0x00,  // pitch -0.25
        0x3e, 0x00, 0x00, 0x00,  // heave +0.125 (up: -z)
        0x3f, 0x80, 0x00, 0x00,  // surge 1.0 (x)
        0xc0, 0x00, 0x00, 0x00,  // yaw -2.0
        0x00, 0x00, 0x00, 0x00,  // lateral 0 (y)
        0x00, 0x00, 0x00, 0x00,  // spare
    ];
    assert_eq!(bytes, expected);
    let (command_word, dof) = decode_command(&bytes).expect("decodes");
    assert_eq!(command_word, 130);
    assert_eq!(dof.to_pose(0.0), POSE);
}

#[test]
fn axes_convert_from_x_forward_y_right_z_down() {
    let dof = MoogDof::from_pose(&[0.1, -0.2, 0.05, 0.01, 0.02, 0.03], 0.3);
    assert_eq!(dof.surge_m, 0.1);
    assert_eq!(dof.lateral_m, -0.2);
    // z down 0.05 is heave 0.05 below the offset.
    assert!((f64::from(dof.heave_m) - 0.25).abs() < 1e-7);
    assert_eq!(
        [dof.roll_rad, dof.pitch_rad, dof.yaw_rad],
        [0.01, 0.02, 0.03]
    );
}

#[test]
fn a_status_is_faults_io_state_then_feedback() {
    let status = MoogStatus {
        faults: 4,
        io: 0x101,
        state: MachineState::Engaged,
        other_bits: 0,
        feedback: MoogDof::from_pose(&POSE, 0.0),
    };
    let bytes = encode_status(&status);
    assert_eq!(&bytes[..12], &[0, 0, 0, 4, 0, 0, 1, 1, 0, 0, 0, 3]);
    assert_eq!(&bytes[12..16], &[0x3f, 0, 0, 0]);
    assert_eq!(&bytes[36..], &[0, 0, 0, 0]);
    assert_eq!(decode_status(&bytes), Ok(status));
}

#[test]
fn bad_datagrams_are_errors_naming_the_problem() {
    assert_eq!(
        decode_command(&[0; 31]),
        Err(ProtocolError::Length {
            what: "command",
            found: 31,
            expected: 32
        })
    );
    let mut status = encode_status(&MoogStatus {
        faults: 0,
        io: 0,
        state: MachineState::Idle,
        other_bits: 0,
        feedback: MoogDof::default(),
    });
    status[11] = 5;
    assert_eq!(
        decode_status(&status),
        Err(ProtocolError::UnknownState(StateWord(5)))
    );
    let mut command = encode_command(word::NEW_POSITION, &MoogDof::default());
    command[12..16].copy_from_slice(&f32::NAN.to_be_bytes());
    let error = decode_command(&command).unwrap_err();
    assert!(error.to_string().contains("heave"), "{error}");
}

/// Runs the bridge against the simulated base at the command rate; returns the
/// bridge and the base after `seconds`.
struct Loop {
    bridge: MoogBridge,
    base: SimBase,
    time_s: f64,
    silent_from_s: f64,
}

impl Loop {
    fn new(base: SimBaseConfig) -> Self {
        Self {
            bridge: MoogBridge::new(BridgeConfig::default()),
            base: SimBase::new(base),
            time_s: 0.0,
            silent_from_s: f64::INFINITY,
        }
    }

    fn run(&mut self, seconds: f64, setpoint: &[f64; 6]) {
        let dt = 1.0 / self.bridge.config().rate_hz;
        let end = self.time_s + seconds;
        while self.time_s < end {
            if let Some(datagram) = self.bridge.tick(self.time_s, setpoint) {
                self.base
                    .on_datagram(self.time_s, &datagram)
                    .expect("valid command");
            }
            self.base.step(self.time_s, dt);
            if self.time_s < self.silent_from_s {
                // Through the bytes, as the UDP driver reads them.
                let status = decode_status(&self.base.status_datagram()).expect("valid status");
                self.bridge.on_status(self.time_s, status);
            }
            self.time_s += dt;
        }
    }
}

#[test]
fn engage_stream_and_park_go_through_every_state() {
    let mut run = Loop::new(SimBaseConfig::default());
    run.run(0.5, &[0.0; 6]);
    assert_eq!(
        run.bridge.phase(),
        BridgePhase::Idle,
        "nothing before a request"
    );
    assert_eq!(run.base.commands(), 0);

    run.bridge.request_engage();
    run.run(0.5, &[0.0; 6]);
    assert_eq!(run.bridge.phase(), BridgePhase::Engaging);
    assert_eq!(run.base.state(), MachineState::Standby);
    run.run(1.0, &[0.0; 6]);
    assert_eq!(run.bridge.phase(), BridgePhase::Engaged);
    assert_eq!(run.base.state(), MachineState::Engaged);

    // Streaming: the base follows the setpoint (first order, 50 ms).
    let setpoint = [0.05, -0.03, -0.02, 0.04, 0.0, 0.1];
    run.run(1.0, &setpoint);
    let reached = MoogDof::from_pose(&setpoint, 0.0);
    let position = run.base.position();
    assert!((position[3] - f64::from(reached.surge_m)).abs() < 1e-4);
    assert!((position[2] - f64::from(reached.heave_m)).abs() < 1e-4);

    run.bridge.request_park();
    run.run(0.1, &setpoint);
    assert_eq!(run.bridge.phase(), BridgePhase::Parking);
    assert_eq!(run.base.state(), MachineState::Parking);
    run.run(2.0, &setpoint);
    assert_eq!(run.base.state(), MachineState::Idle);
    assert_eq!(run.bridge.phase(), BridgePhase::Idle);
    assert!(run.bridge.fault().is_none());
    let phases: Vec<BridgePhase> = run.bridge.transitions().iter().map(|(_, p)| *p).collect();
    assert_eq!(
        phases,
        [
            BridgePhase::SettingMode,
            BridgePhase::Engaging,
            BridgePhase::Engaged,
            BridgePhase::Parking,
            BridgePhase::Idle
        ]
    );
}

#[test]
fn an_envelope_fault_makes_the_bridge_park_and_report_it() {
    let mut run = Loop::new(SimBaseConfig::default());
    run.bridge.request_engage();
    run.run(2.0, &[0.0; 6]);
    assert_eq!(run.bridge.phase(), BridgePhase::Engaged);
    run.run(1.0, &[0.0, 0.0, -0.1, 0.0, 0.0, 0.0]);
    // Heave 0.4 m is outside the simulated base's 0.25 m envelope.
    run.run(0.05, &[0.0, 0.0, -0.4, 0.0, 0.0, 0.0]);
    assert_eq!(run.base.faults() & FAULT_ENVELOPE, FAULT_ENVELOPE);
    assert!(
        matches!(
            run.bridge.fault(),
            Some(BridgeFault::FaultBits { bits: FAULT_ENVELOPE, word })
                if word.state().ok() == Some(MachineState::Fault1)
        ),
        "{:?}",
        run.bridge.fault()
    );
    let text = run.bridge.fault().expect("fault").to_string();
    assert_eq!(
        text,
        "fault bits 0x00000001 (status word 0x00000008: state 8, other bits 0x0)"
    );
    assert_eq!(run.bridge.phase(), BridgePhase::Parking);
    assert_eq!(run.bridge.drive_state(), motion_base::DriveState::Faulted);
    // The faulted base settles at park on its own; the bridge sees it and is idle.
    run.run(1.0, &[0.0; 6]);
    assert_eq!(run.base.state(), MachineState::Fault1);
    assert_eq!(run.bridge.phase(), BridgePhase::Idle);
    // A faulted bridge ignores a new engage request until it is restarted.
    run.bridge.request_engage();
    run.run(0.5, &[0.0; 6]);
    assert_ne!(run.bridge.phase(), BridgePhase::Engaged);
}

#[test]
fn a_silent_base_is_a_timeout_fault_and_the_bridge_parks() {
    let mut run = Loop::new(SimBaseConfig::default());
    run.bridge.request_engage();
    run.run(2.0, &[0.0; 6]);
    assert_eq!(run.bridge.phase(), BridgePhase::Engaged);
    run.silent_from_s = run.time_s;
    run.run(0.2, &[0.0; 6]);
    assert!(
        run.bridge.fault().is_none(),
        "0.2 s is within the 0.25 s timeout"
    );
    run.run(0.2, &[0.0; 6]);
    assert!(
        matches!(run.bridge.fault(), Some(BridgeFault::StatusTimeout(s)) if *s > 0.25),
        "{:?}",
        run.bridge.fault()
    );
    assert_eq!(run.bridge.phase(), BridgePhase::Parking);
    // The base still hears PARK and parks.
    run.run(2.0, &[0.0; 6]);
    assert_eq!(run.base.state(), MachineState::Idle);
}

#[test]
fn a_base_that_never_engages_is_an_engage_timeout() {
    let mut run = Loop::new(SimBaseConfig {
        engage_time_s: 1e9,
        ..SimBaseConfig::default()
    });
    run.bridge.request_engage();
    run.run(21.0, &[0.0; 6]);
    assert_eq!(
        run.bridge.fault(),
        Some(&BridgeFault::EngageTimeout {
            timeout_s: 20.0,
            last: Some(StateWord(MachineState::Standby as u32)),
        })
    );
    // It parked the half-raised base and is idle, still reporting the fault.
    assert_eq!(run.base.state(), MachineState::Idle);
    assert_eq!(run.bridge.phase(), BridgePhase::Idle);
    assert_eq!(run.bridge.drive_state(), motion_base::DriveState::Idle);
}

/// A new bridge, started after the one that engaged the base died mid-motion,
/// knows nothing of the base: taking over, it sends PARK at once and until the
/// base reports idle.
#[test]
fn a_bridge_that_takes_over_parks_a_base_left_engaged() {
    let mut run = Loop::new(SimBaseConfig::default());
    run.bridge.request_engage();
    run.run(2.0, &[0.0; 6]);
    let setpoint = [0.05, -0.03, -0.02, 0.04, 0.0, 0.1];
    run.run(1.0, &setpoint);
    assert_eq!(run.base.state(), MachineState::Engaged);
    // The old bridge is gone; a fresh one would wait for a request and send nothing.
    run.bridge = MoogBridge::new(BridgeConfig::default());
    let commands = run.base.commands();
    run.run(0.3, &[0.0; 6]);
    assert_eq!(
        run.base.commands(),
        commands,
        "a fresh bridge sends nothing"
    );
    run.bridge.take_over_and_park();
    run.run(0.05, &[0.0; 6]);
    assert_eq!(run.bridge.phase(), BridgePhase::Parking);
    assert_eq!(run.base.state(), MachineState::Parking);
    run.run(3.0, &[0.0; 6]);
    assert_eq!(run.base.state(), MachineState::Idle);
    assert_eq!(run.bridge.phase(), BridgePhase::Idle);

    // Later than the base's watchdog: it has faulted and settled; the take-over
    // ends all the same.
    run.bridge = MoogBridge::new(BridgeConfig::default());
    run.bridge.request_engage();
    run.run(2.0, &setpoint);
    assert_eq!(run.base.state(), MachineState::Engaged);
    run.bridge = MoogBridge::new(BridgeConfig::default());
    run.run(3.0, &[0.0; 6]);
    assert!(run.base.state().is_fault(), "{:?}", run.base.state());
    run.bridge.take_over_and_park();
    run.run(3.0, &[0.0; 6]);
    assert_eq!(run.bridge.phase(), BridgePhase::Idle);
}

#[test]
fn the_simulated_base_faults_when_commands_stop() {
    let mut base = SimBase::new(SimBaseConfig::default());
    let neutral = encode_command(word::DOF_MODE, &MoogDof::default());
    base.on_datagram(0.0, &neutral).expect("dof mode");
    base.on_datagram(0.0, &encode_command(word::ENGAGE, &MoogDof::default()))
        .expect("engage");
    for k in 0..100 {
        base.step(f64::from(k) * 0.02, 0.02);
        base.on_datagram(
            f64::from(k) * 0.02,
            &encode_command(word::NEW_POSITION, &MoogDof::default()),
        )
        .expect("position");
    }
    assert_eq!(base.state(), MachineState::Engaged);
    base.step(2.0 + 0.6, 0.6);
    assert_eq!(base.state(), MachineState::Fault1);
    assert_ne!(base.faults() & motion_base::sim_base::FAULT_WATCHDOG, 0);
}

/// Command mode DOF (0x20) and the feedback-type bit (0x80), as an open driver
/// reads a real base's state word, and bits far above them.
const REAL_BASE_BITS: [u32; 3] = [0xa0, 0x120, 0x8000_0020];

#[test]
fn the_machine_state_is_the_low_four_bits_and_the_other_bits_are_kept() {
    let mut bytes = encode_status(&MoogStatus {
        faults: 0,
        io: 0,
        state: MachineState::Idle,
        other_bits: 0,
        feedback: MoogDof::from_pose(&POSE, 0.0),
    });
    // Engaged in DOF mode with the feedback-type bit: 0xa3.
    bytes[8..12].copy_from_slice(&[0x00, 0x00, 0x00, 0xa3]);
    let status = decode_status(&bytes).expect("decodes");
    assert_eq!(status.state, MachineState::Engaged);
    assert_eq!(status.other_bits, 0xa0);
    assert_eq!(status.state_word(), StateWord(0xa3));
    assert_eq!(status.feedback.to_pose(0.0), POSE);
    // It encodes back to the same bytes.
    assert_eq!(encode_status(&status), bytes);
    assert_eq!(
        status.state_word().to_string(),
        "status word 0x000000a3: state 3, other bits 0xa0"
    );
    for (code, state) in [
        (0, MachineState::PowerUp),
        (1, MachineState::Idle),
        (2, MachineState::Standby),
        (3, MachineState::Engaged),
        (7, MachineState::Parking),
        (8, MachineState::Fault1),
        (9, MachineState::Fault2),
        (10, MachineState::Fault3),
        (11, MachineState::Disabled),
        (12, MachineState::Inhibited),
    ] {
        for other in REAL_BASE_BITS.into_iter().chain([0, 0xffff_fff0]) {
            bytes[8..12].copy_from_slice(&(other | code).to_be_bytes());
            let status = decode_status(&bytes).expect("decodes");
            assert_eq!((status.state, status.other_bits), (state, other), "{code}");
        }
    }
}

#[test]
fn an_unknown_state_nibble_is_refused_naming_the_word_and_the_known_states() {
    let mut bytes = encode_status(&MoogStatus {
        faults: 0,
        io: 0,
        state: MachineState::Idle,
        other_bits: 0,
        feedback: MoogDof::default(),
    });
    for code in [4u32, 5, 6, 13, 14, 15] {
        for other in [0, 0xa0] {
            bytes[8..12].copy_from_slice(&(other | code).to_be_bytes());
            let error = decode_status(&bytes).unwrap_err();
            assert_eq!(error, ProtocolError::UnknownState(StateWord(other | code)));
            let text = error.to_string();
            assert!(
                text.contains(&format!("status word {:#010x}", other | code))
                    && text.contains(&format!("machine state {code} "))
                    && text.contains("expected 0 power-up, 1 idle, 2 standby, 3 engaged"),
                "{text}"
            );
        }
    }
    bytes[8..12].copy_from_slice(&0xa5u32.to_be_bytes());
    assert_eq!(
        decode_status(&bytes).unwrap_err().to_string(),
        "status word 0x000000a5: machine state 5 (the low 4 bits) is not a known state; \
         expected 0 power-up, 1 idle, 2 standby, 3 engaged, 7 parking, 8-10 fault, \
         11 disabled or 12 inhibited"
    );
}

#[test]
fn a_base_with_bits_above_the_state_engages_streams_and_parks_without_a_fault() {
    for bits in REAL_BASE_BITS {
        let mut run = Loop::new(SimBaseConfig {
            other_state_bits: bits,
            ..SimBaseConfig::default()
        });
        run.bridge.request_engage();
        run.run(2.0, &[0.0; 6]);
        assert_eq!(run.bridge.phase(), BridgePhase::Engaged, "{bits:#x}");
        let status = run.bridge.last_status().expect("status");
        assert_eq!(status.other_bits, bits);
        assert_eq!(status.state_word(), StateWord(bits | 3));
        run.run(3.0, &[0.05, 0.0, -0.02, 0.0, 0.0, 0.1]);
        assert_eq!(run.bridge.phase(), BridgePhase::Engaged, "{bits:#x}");
        assert!(run.bridge.fault().is_none(), "{:?}", run.bridge.fault());
        run.bridge.request_park();
        run.run(2.0, &[0.0; 6]);
        assert_eq!(run.bridge.phase(), BridgePhase::Idle, "{bits:#x}");
        assert!(run.bridge.fault().is_none(), "{:?}", run.bridge.fault());
    }
}

#[test]
fn the_default_engage_timeout_is_20_s_an_11_s_engage_succeeds_and_a_21_s_one_times_out() {
    assert_eq!(BridgeConfig::default().engage_timeout_s, 20.0);
    let mut slow = Loop::new(SimBaseConfig {
        engage_time_s: 11.0,
        other_state_bits: 0xa0,
        ..SimBaseConfig::default()
    });
    slow.bridge.request_engage();
    slow.run(12.0, &[0.0; 6]);
    assert_eq!(slow.bridge.phase(), BridgePhase::Engaged);
    assert!(slow.bridge.fault().is_none(), "{:?}", slow.bridge.fault());
    let engaged_at = slow.bridge.transitions()[2];
    assert_eq!(engaged_at.1, BridgePhase::Engaged);
    assert!((11.0..11.1).contains(&engaged_at.0), "{engaged_at:?}");

    let mut too_slow = Loop::new(SimBaseConfig {
        engage_time_s: 21.0,
        other_state_bits: 0xa0,
        ..SimBaseConfig::default()
    });
    too_slow.bridge.request_engage();
    too_slow.run(19.9, &[0.0; 6]);
    assert!(too_slow.bridge.fault().is_none(), "still within 20 s");
    too_slow.run(1.2, &[0.0; 6]);
    let fault = too_slow.bridge.fault().expect("engage timeout");
    assert_eq!(
        fault.to_string(),
        "the base did not engage within 20 s (last status word 0x000000a2: state 2, other bits 0xa0)"
    );
    // It parked the half-raised base, which never reached engaged.
    too_slow.run(2.0, &[0.0; 6]);
    assert_eq!(too_slow.base.state(), MachineState::Idle);
    assert_eq!(too_slow.bridge.phase(), BridgePhase::Idle);
}

/// A base on loopback answering every command with a status whose state word
/// `word_for` gives from the command word; returns the driver's feedback states
/// over `seconds` at 60 Hz, and the driver.
fn drive_udp_base(
    seconds: f64,
    word_for: impl Fn(u32) -> u32 + Send + 'static,
) -> (Vec<DriveState>, MoogUdpDriver) {
    let base = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind base");
    base.set_read_timeout(Some(std::time::Duration::from_millis(20)))
        .expect("timeout");
    let address = base.local_addr().expect("address");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let server = std::thread::spawn(move || {
        let mut buffer = [0u8; 64];
        while !flag.load(std::sync::atomic::Ordering::Relaxed) {
            let Ok((length, from)) = base.recv_from(&mut buffer) else {
                continue;
            };
            let (command_word, _) = decode_command(&buffer[..length]).expect("a command");
            let mut reply = encode_status(&MoogStatus {
                faults: 0,
                io: 0,
                state: MachineState::Idle,
                other_bits: 0,
                feedback: MoogDof::default(),
            });
            reply[8..12].copy_from_slice(&word_for(command_word).to_be_bytes());
            base.send_to(&reply, from).expect("reply");
        }
    });
    let mut driver = MoogUdpDriver::new(BridgeConfig::default(), address, None).expect("driver");
    driver.engage();
    let command = DriveCommand {
        pose: [0.0; 6],
        actuator_positions: [1.8; 6],
    };
    let mut states = Vec::new();
    let period = 1.0 / 60.0;
    for tick in 0..(seconds / period) as u32 {
        let feedback = driver
            .step(f64::from(tick) * period, &command)
            .expect("step");
        states.push(feedback.state);
        std::thread::sleep(std::time::Duration::from_secs_f64(period));
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    server.join().expect("base");
    (states, driver)
}

#[test]
fn the_udp_driver_does_not_park_on_state_words_with_bits_above_the_state() {
    // Idle in DOF mode until ENGAGE, then engaged; feedback-type bit set.
    let (states, driver) = drive_udp_base(1.5, |command_word| match command_word {
        word::ENGAGE | word::NEW_POSITION => 0xa3,
        _ => 0xa1,
    });
    assert_eq!(states.last(), Some(&DriveState::Engaged), "{states:?}");
    assert!(
        !states.contains(&DriveState::Parking) && !states.contains(&DriveState::Faulted),
        "{states:?}"
    );
    assert_eq!(driver.fault(), None);
    assert_eq!(driver.bad_replies, 0);
    assert_eq!(
        driver.base_status().as_deref(),
        Some("status word 0x000000a3: state 3, other bits 0xa0")
    );
}

#[test]
fn a_base_that_only_sends_unknown_states_faults_and_the_report_says_why() {
    let (states, driver) = drive_udp_base(1.0, |_| 0xa5);
    assert!(states.contains(&DriveState::Faulted), "{states:?}");
    assert!(driver.bad_replies > 10, "{}", driver.bad_replies);
    let fault = driver.fault().expect("fault");
    assert!(
        fault.starts_with("no status reply for")
            && fault.contains("replies refused since the last valid status, the last: status word 0x000000a5: machine state 5"),
        "{fault}"
    );
}

#[test]
fn the_simulated_base_default_port_is_one_a_normal_user_can_bind() {
    // Ports below 1024 need privileges unless the system lowers the bound.
    const { assert!(motion_base::sim_base::DEFAULT_PORT >= 1024) };
    if let Ok(text) = std::fs::read_to_string("/proc/sys/net/ipv4/ip_unprivileged_port_start") {
        let start: u16 = text.trim().parse().expect("a port");
        assert!(motion_base::sim_base::DEFAULT_PORT >= start, "{start}");
    }
}
