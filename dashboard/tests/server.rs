//! The server over loopback: the stream, the controls behind the token, and
//! what it does with bad messages and pages that stop reading.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use dashboard::{Controls, Dashboard, Frame, RunDescription, ServerOptions, frame_channel};
use futures_util::{SinkExt, StreamExt};
use pipeline::clock::StopSignals;
use tokio_tungstenite::tungstenite::Message;

fn description() -> RunDescription {
    let config = pipeline::config::load(None).expect("the built-in config");
    RunDescription::new("fly", "a test", &config, "FDORTS-DP")
}

fn start(signals: &StopSignals) -> (Dashboard, dashboard::FrameWriter) {
    let (writer, frames) = frame_channel();
    let server = Dashboard::start(ServerOptions {
        address: "127.0.0.1:0".parse().expect("an address"),
        description: description(),
        frames,
        controls: Some(Controls {
            signals: signals.clone(),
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
fn controls_need_the_right_token_and_then_park_as_a_signal_would() {
    let signals = StopSignals::default();
    let (server, _writer) = start(&signals);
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
    assert!(!signals.any(), "a refused request changed nothing");
    let bearer = format!("Bearer {token}");
    let (status, body) = post(&server, "/control/launch", Some(&bearer));
    assert_eq!(status, 404);
    assert!(
        body.contains("expected engage, park or emergency-park"),
        "{body}"
    );
    let (status, _) = post(&server, "/control/park", Some(&bearer));
    assert_eq!(status, 202);
    assert_eq!(signals.count.load(Ordering::SeqCst), 1);
    let (status, body) = post(&server, "/control/engage", Some(&bearer));
    assert_eq!(status, 409, "a park is under way: {body}");
    let (status, _) = post(&server, "/control/emergency-park", Some(&bearer));
    assert_eq!(status, 202);
    assert!(signals.emergency.load(Ordering::SeqCst));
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
