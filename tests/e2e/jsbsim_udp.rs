//! A real external simulator: JSBSim's own program, built from the same source
//! distribution, sends FlightGear FDM and socket CSV datagrams to `listen`.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use serde_json::Value;

fn flightgear_directive(port: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<output name="127.0.0.1" type="FLIGHTGEAR" port="{port}" protocol="UDP" rate="60"/>
"#
    )
}

fn socket_directive(port: &str) -> String {
    let properties: String = [
        "accelerations/a-pilot-x-ft_sec2",
        "accelerations/a-pilot-y-ft_sec2",
        "accelerations/a-pilot-z-ft_sec2",
        "velocities/p-rad_sec",
        "velocities/q-rad_sec",
        "velocities/r-rad_sec",
    ]
    .iter()
    .map(|property| format!("  <property> {property} </property>\n"))
    .collect();
    format!(
        r#"<?xml version="1.0"?>
<output name="127.0.0.1" type="SOCKET" port="{port}" protocol="UDP" rate="60">
{properties}</output>
"#
    )
}

#[test]
fn jsbsim_program_feeds_listen_over_flightgear_and_socket_udp() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let mut listen = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args([
            "listen",
            "--flightgear",
            "0",
            "--jsbsim-csv",
            "0",
            "--duration",
            "6",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("motioncue starts");
    let mut stdout = BufReader::new(listen.stdout.take().expect("stdout"));
    let mut port_of = |prefix: &str| {
        let mut line = String::new();
        stdout.read_line(&mut line).expect("a line");
        line.trim()
            .strip_prefix(prefix)
            .and_then(|address| address.strip_prefix("127.0.0.1:"))
            .unwrap_or_else(|| panic!("expected {prefix:?}, got {line:?}"))
            .to_string()
    };
    let flightgear_port = port_of("listening flightgear on ");
    let socket_port = port_of("listening jsbsim-csv on ");
    let flightgear = dir.path().join("flightgear.xml");
    let socket = dir.path().join("socket.xml");
    std::fs::write(&flightgear, flightgear_directive(&flightgear_port)).expect("write");
    std::fs::write(&socket, socket_directive(&socket_port)).expect("write");

    let jsbsim = Command::new(jsbsim_bridge::standalone_program())
        .arg(format!("--root={}", jsbsim_bridge::data_root().display()))
        .arg("--script=scripts/c1723.xml")
        .arg(format!("--logdirectivefile={}", flightgear.display()))
        .arg(format!("--logdirectivefile={}", socket.display()))
        .args(["--realtime", "--end=3"])
        .output()
        .expect("the JSBSim program runs");
    assert!(
        jsbsim.status.success(),
        "JSBSim failed: {}",
        String::from_utf8_lossy(&jsbsim.stderr)
    );
    let mut rest = String::new();
    for line in stdout.lines() {
        rest.push_str(&line.expect("line"));
        rest.push('\n');
    }
    let status = listen.wait().expect("listen exits");
    assert!(status.success(), "{rest}");

    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    let input = &summary["input"];
    // 3 s at 60 Hz from each output; loopback may lose a few.
    let accepted = input["accepted"].as_u64().expect("accepted");
    assert!(accepted > 300, "{accepted} accepted: {input}");
    assert_eq!(input["dropped"], serde_json::json!({}), "{input}");
    let csv = std::fs::read_to_string(out.join("aircraft_motion.csv")).expect("csv");
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|line| {
            line.split(',')
                .map(|v| v.parse().expect("number"))
                .collect()
        })
        .collect();
    assert!(rows.len() as u64 >= accepted - 1);
    // The c172x starts its take-off run: specific force about -g down, small rates.
    for row in &rows {
        assert!((-13.0..-7.0).contains(&row[3]), "fz {}", row[3]);
        assert!(row[4].abs() < 0.5 && row[5].abs() < 0.5, "{row:?}");
    }
}
