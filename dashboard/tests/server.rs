//! The server over loopback: the stream, the controls behind the token, and
//! what it does with bad messages and pages that stop reading.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use dashboard::{Controls, Dashboard, Frame, RunDescription, ServerOptions, frame_channel};
use futures_util::{SinkExt, StreamExt};
use pipeline::clock::{OperatorHold, StopSignals};
use tokio_tungstenite::tungstenite::Message;

fn description() -> RunDescription {
    let config = pipeline::config::load(None).expect("the built-in config");
    RunDescription::new("fly", "a test", &config, "FDORTS-DP")
}

fn start(signals: &StopSignals) -> (Dashboard, dashboard::FrameWriter) {
    start_with(signals, &OperatorHold::default())
}

fn start_with(signals: &StopSignals, hold: &OperatorHold) -> (Dashboard, dashboard::FrameWriter) {
    let (writer, frames) = frame_channel();
    let server = Dashboard::start(ServerOptions {
        address: "127.0.0.1:0".parse().expect("an address"),
        description: description(),
        frames,
        controls: Some(Controls {
            signals: signals.clone(),
            hold: hold.clone(),
        }),
        playback: None,
        tuning: None,
    })
    .expect("the server starts");
    (server, writer)
}

#[path = "support/http.rs"]
mod http;

/// A POST to `path` with `authorization`, if any; the status and the body.
fn post(server: &Dashboard, path: &str, authorization: Option<&str>) -> (u16, String) {
    http::request(server.address(), "POST", path, authorization, "")
}

#[test]
fn controls_need_the_right_token_then_park_holds_engage_releases_and_emergency_stops() {
    let signals = StopSignals::default();
    let hold = OperatorHold::default();
    let (server, mut writer) = start_with(&signals, &hold);
    let token = server.token().expect("a token").to_string();
    assert!(server.announcement().contains(&token));
    for (authorization, expected) in [
        (None, 401),
        (Some("Bearer".to_string()), 401),
        (Some("Basic abc".to_string()), 401),
        (Some("Bearer wrong".to_string()), 403),
        (Some(format!("Bearer {}", &token[1..])), 403),
        (Some(format!("Bearer {token}x")), 403),
    ] {
        for path in [
            "/control/park",
            "/control/emergency-park",
            "/control/engage",
        ] {
            let (status, body) = post(&server, path, authorization.as_deref());
            assert_eq!(status, expected, "{path} with {authorization:?}: {body}");
        }
    }
    assert!(
        !signals.any() && !hold.held(),
        "a refused request changed nothing"
    );
    let bearer = format!("Bearer {token}");
    let (status, body) = post(&server, "/control/launch", Some(&bearer));
    assert_eq!(status, 404);
    assert!(
        body.contains("expected engage, park or emergency-park"),
        "{body}"
    );
    // Engaged, as the newest frame says.
    writer.write(Frame {
        engagement: dashboard::Engagement::Engaged,
        ..Frame::default()
    });
    let engaged = Instant::now();
    while !post(&server, "/control/engage", Some(&bearer))
        .1
        .contains("\"engaged\"")
    {
        assert!(engaged.elapsed() < Duration::from_secs(10), "no frame seen");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Park holds the platform and stops nothing; a second park says it holds.
    let (status, body) = post(&server, "/control/park", Some(&bearer));
    assert_eq!(status, 202, "{body}");
    assert!(hold.held() && !signals.any(), "{body}");
    let (status, body) = post(&server, "/control/park", Some(&bearer));
    assert_eq!(status, 200, "{body}");
    // Engage releases the hold.
    let (status, body) = post(&server, "/control/engage", Some(&bearer));
    assert_eq!(status, 202, "{body}");
    assert!(!hold.held(), "{body}");
    // An emergency park is a stop: the run ends, and nothing engages after it.
    let (status, _) = post(&server, "/control/emergency-park", Some(&bearer));
    assert_eq!(status, 202);
    assert!(signals.emergency.load(Ordering::SeqCst));
    let (status, body) = post(&server, "/control/engage", Some(&bearer));
    assert_eq!(status, 409, "a stop is under way: {body}");
    let (status, body) = post(&server, "/control/park", Some(&bearer));
    assert_eq!(status, 409, "a stop is under way: {body}");
}

#[tokio::test]
async fn the_stream_sends_the_newest_frames_and_refuses_bad_messages() {
    let signals = StopSignals::default();
    let (server, mut writer) = start(&signals);
    let url = format!("ws://{}/ws", server.address());
    let (mut socket, _) = tokio_tungstenite::connect_async(&url)
        .await
        .expect("connect");
    let run = socket.next().await.expect("a message").expect("text");
    let run: serde_json::Value = serde_json::from_str(run.to_text().expect("text")).expect("JSON");
    assert_eq!(run["type"], "run");
    assert_eq!(run["scheme"], "FDORTS-DP");
    assert_eq!(
        run["geometry"]["base_joints_m"]
            .as_array()
            .expect("joints")
            .len(),
        6
    );

    // A burst of frames between two sends reaches the page as its newest one.
    for step in 1..=1000 {
        writer.write(Frame {
            time_s: step as f64 * 1e-3,
            ..Frame::default()
        });
    }
    let frame = loop {
        let message = socket.next().await.expect("a message").expect("text");
        let frame: serde_json::Value =
            serde_json::from_str(message.to_text().expect("text")).expect("JSON");
        if frame["sequence"] == 1000 {
            break frame;
        }
    };
    assert_eq!(frame["type"], "frame");
    assert_eq!(frame["time_s"], 1.0);

    // Malformed, unknown and out-of-place messages get a reason.
    for (message, expected) in [
        ("not json", "expected"),
        (r#"{"type": "launch"}"#, "unknown variant"),
        (r#"{"type": "seek"}"#, "time_s"),
        (r#"{"type": "pause"}"#, "live run"),
    ] {
        socket.send(Message::text(message)).await.expect("send");
        let reply = loop {
            let reply = socket.next().await.expect("a reply").expect("text");
            let reply: serde_json::Value =
                serde_json::from_str(reply.to_text().expect("text")).expect("JSON");
            if reply["type"] == "error" {
                break reply;
            }
        };
        let text = reply["message"].as_str().expect("a message");
        assert!(text.contains(expected), "{message}: {text}");
    }
    // Too long: refused, and the socket closed.
    socket
        .send(Message::text("x".repeat(4096)))
        .await
        .expect("send");
    let mut refused = false;
    while let Some(Ok(message)) = socket.next().await {
        if let Message::Text(text) = &message
            && text.contains("message refused")
        {
            refused = true;
        }
        if let Message::Close(_) = message {
            break;
        }
    }
    assert!(
        refused,
        "an oversized message gets a reason before the close"
    );
}

#[tokio::test]
async fn a_page_that_stops_reading_does_not_hold_up_the_writer() {
    let signals = StopSignals::default();
    let (server, mut writer) = start(&signals);
    let url = format!("ws://{}/ws", server.address());
    // Connected, and never read from again.
    let (_stalled, _) = tokio_tungstenite::connect_async(&url)
        .await
        .expect("connect");
    let started = Instant::now();
    let mut slowest = Duration::ZERO;
    for step in 0..20_000u32 {
        let before = Instant::now();
        writer.write(Frame {
            time_s: f64::from(step),
            ..Frame::default()
        });
        slowest = slowest.max(before.elapsed());
        if step % 1000 == 0 {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
    println!(
        "20000 frames written in {:?} with a stalled page; slowest write {slowest:?}",
        started.elapsed()
    );
    // Another page still gets the newest frame while the stalled one hangs on.
    let (mut fresh, _) = tokio_tungstenite::connect_async(&url)
        .await
        .expect("connect");
    loop {
        let message = fresh.next().await.expect("a message").expect("text");
        let message: serde_json::Value =
            serde_json::from_str(message.to_text().expect("text")).expect("JSON");
        if message["type"] == "frame" && message["sequence"] == 20_000 {
            break;
        }
    }
}

/// A GET of the page with `host` as the Host header; the status.
fn page_status_with_host(server: &Dashboard, host: &str) -> u16 {
    use std::io::{Read, Write};
    let mut stream = std::net::TcpStream::connect(server.address()).expect("connect");
    write!(
        stream,
        "GET / HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
    )
    .expect("send");
    let mut reply = String::new();
    stream.read_to_string(&mut reply).expect("read");
    reply
        .split_whitespace()
        .nth(1)
        .and_then(|code| code.parse().ok())
        .expect("a status")
}

/// A page from another site whose name was made to resolve to 127.0.0.1 (DNS
/// rebinding) names its own host: refused, as is a wrong port.
#[test]
fn a_loopback_server_answers_only_requests_naming_a_loopback_host() {
    let signals = StopSignals::default();
    let (server, _writer) = start(&signals);
    let port = server.address().port();
    for host in [
        format!("127.0.0.1:{port}"),
        format!("localhost:{port}"),
        format!("LOCALHOST:{port}"),
        format!("127.1.2.3:{port}"),
        format!("[::1]:{port}"),
    ] {
        assert_eq!(page_status_with_host(&server, &host), 200, "{host}");
    }
    for host in [
        format!("evil.example:{port}"),
        format!("127.0.0.1.evil.example:{port}"),
        format!("127.0.0.1:{}", port.wrapping_add(1)),
        "127.0.0.1".to_string(),
        String::new(),
    ] {
        assert_eq!(page_status_with_host(&server, &host), 421, "{host:?}");
    }
}
