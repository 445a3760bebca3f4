//! The Moog-style protocol: byte layouts against hand-worked examples, the axis
//! conversion, and the bridge's state machine against the simulated base,
//! including faults and a silent base.

use motion_base::moog::{
    BridgeConfig, BridgeFault, BridgePhase, MachineState, MoogBridge, MoogDof, MoogStatus,
    ProtocolError, decode_command, decode_status, encode_command, encode_status, word,
};
use motion_base::sim_base::{FAULT_ENVELOPE, SimBase, SimBaseConfig};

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
        feedback: MoogDof::default(),
    });
    status[11] = 5;
    assert_eq!(decode_status(&status), Err(ProtocolError::UnknownState(5)));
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
                self.bridge.on_status(self.time_s, self.base.status());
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
    assert_eq!(
        run.bridge.fault(),
        Some(&BridgeFault::FaultBits(FAULT_ENVELOPE))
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
    run.run(16.0, &[0.0; 6]);
    assert_eq!(run.bridge.fault(), Some(&BridgeFault::EngageTimeout));
    // It parked the half-raised base and is idle, still reporting the fault.
    assert_eq!(run.base.state(), MachineState::Idle);
    assert_eq!(run.bridge.phase(), BridgePhase::Idle);
    assert_eq!(run.bridge.drive_state(), motion_base::DriveState::Idle);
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
