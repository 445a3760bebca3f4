//! The HTTP server: the page, the frame stream over a WebSocket, and the
//! controls behind the token. It runs on a thread of its own with its own tokio
//! runtime, and only reads frames the control loop left in a triple buffer.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;

use anyhow::Context;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade, close_code};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use pipeline::clock::{OperatorHold, StopSignals};
use serde::{Deserialize, Serialize};
use tokio::sync::{oneshot, watch};

use crate::feed::{FRAME_RATE_HZ, FrameReader};
use crate::frame::{Engagement, Frame, RunDescription};
use crate::token::{new_token, token_matches};
use crate::tuning::{Tuning, TuningState};

/// The page, plain HTML and JavaScript.
const PAGE: &str = include_str!("page.html");
/// The longest message a page may send (bytes).
pub const MAX_CLIENT_MESSAGE_BYTES: usize = 1024;
/// A page that takes longer than this to take one frame is dropped (s).
const SEND_TIMEOUT_S: u64 = 5;

/// What the controls act on: the operator's hold, which the page's park sets
/// and its engage releases (the platform fades to neutral and holds there, the
/// run going on), and the run's stop signals, as Ctrl-C, SIGTERM and
/// `motioncue park --emergency` set them, so an emergency park from the page
/// goes the one way every emergency park goes.
#[derive(Debug, Clone)]
pub struct Controls {
    pub signals: StopSignals,
    pub hold: OperatorHold,
}

/// A request to a log's playback (`motioncue dashboard LOG`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlaybackRequest {
    Pause,
    Play,
    /// To this run time (s).
    Seek {
        time_s: f64,
    },
}

/// What the server is started with.
pub struct ServerOptions {
    pub address: SocketAddr,
    pub description: RunDescription,
    pub frames: FrameReader,
    /// `None` for a log's playback, which has nothing to engage or park.
    pub controls: Option<Controls>,
    /// Where playback requests go, for a log's playback.
    pub playback: Option<mpsc::Sender<PlaybackRequest>>,
    /// The washout gain controls, for a live run on the classical washout.
    pub tuning: Option<Tuning>,
}

/// A running dashboard; dropping it stops the server.
pub struct Dashboard {
    address: SocketAddr,
    token: Option<String>,
    shutdown: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

struct Shared {
    token: Option<String>,
    controls: Option<Controls>,
    playback: Option<mpsc::Sender<PlaybackRequest>>,
    description: Arc<str>,
    frames: watch::Receiver<Arc<str>>,
    /// The newest frame's engagement, as `Engagement as u8`.
    engagement: AtomicU8,
    duration_s: Option<f64>,
    tuning: Option<Mutex<TuningState>>,
    /// The port of a server bound to a loopback address, whose requests must
    /// name a loopback host; `None` when bound to another address.
    loopback_port: Option<u16>,
}

impl Dashboard {
    /// Binds `options.address` and serves from a thread of its own.
    pub fn start(options: ServerOptions) -> anyhow::Result<Self> {
        let listener = std::net::TcpListener::bind(options.address)
            .with_context(|| format!("dashboard: cannot listen on {}", options.address))?;
        listener.set_nonblocking(true)?;
        let address = listener.local_addr()?;
        let token = match options.controls {
            Some(_) => Some(new_token()?),
            None => None,
        };
        let (frames_tx, frames_rx) = watch::channel(Arc::<str>::from(""));
        let shared = Arc::new(Shared {
            token: token.clone(),
            controls: options.controls,
            playback: options.playback,
            description: tagged("run", &options.description)?.into(),
            frames: frames_rx,
            engagement: AtomicU8::new(Engagement::Parked as u8),
            duration_s: options.description.duration_s,
            tuning: options
                .tuning
                .map(|tuning| Mutex::new(TuningState::new(tuning))),
            loopback_port: address.ip().is_loopback().then_some(address.port()),
        });
        let (shutdown, shutdown_rx) = oneshot::channel();
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .context("dashboard: cannot start its runtime")?;
        let mut reader = options.frames;
        let thread = std::thread::Builder::new()
            .name("dashboard".into())
            .spawn(move || {
                runtime.block_on(async move {
                    let Ok(listener) = tokio::net::TcpListener::from_std(listener) else {
                        return;
                    };
                    let pump = pump_frames(&mut reader, frames_tx, shared.clone());
                    let app = Router::new()
                        .route("/", get(page))
                        .route("/ws", get(stream))
                        .route("/control/{command}", post(control))
                        .route("/control/gains", post(set_gains))
                        .route("/control/save-gains", post(save_gains))
                        .route("/gains", get(gains))
                        .layer(axum::middleware::from_fn_with_state(
                            shared.clone(),
                            loopback_host,
                        ))
                        .with_state(shared);
                    tokio::select! {
                        _ = axum::serve(listener, app) => {}
                        _ = pump => {}
                        _ = shutdown_rx => {}
                    }
                });
            })
            .context("dashboard: cannot start its thread")?;
        Ok(Self {
            address,
            token,
            shutdown: Some(shutdown),
            thread: Some(thread),
        })
    }

    /// The address it listens on (the port is the one bound when 0 was asked for).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The controls' token; `None` when there are no controls.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// What to print on the console at start: where to open it, and the token.
    pub fn announcement(&self) -> String {
        let url = format!("http://{}/", self.address);
        match &self.token {
            Some(token) => format!(
                "dashboard: {url} (read-only); with the controls: {url}#token={token}\n\
                 dashboard token: {token}"
            ),
            None => format!("dashboard: {url}"),
        }
    }
}

impl Drop for Dashboard {
    /// Gives the pages the run's last frame, then stops the server.
    fn drop(&mut self) {
        std::thread::sleep(Duration::from_secs_f64(3.0 / FRAME_RATE_HZ));
        if let Some(shutdown) = self.shutdown.take() {
            let _ = shutdown.send(());
        }
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// `{"type": kind, ...body}` as JSON.
fn tagged<T: Serialize>(kind: &str, body: &T) -> anyhow::Result<String> {
    #[derive(Serialize)]
    struct Tagged<'a, T> {
        #[serde(rename = "type")]
        kind: &'a str,
        #[serde(flatten)]
        body: &'a T,
    }
    serde_json::to_string(&Tagged { kind, body }).context("dashboard message")
}

/// At the frame rate, the newest frame as JSON to every page; a page that is
/// still sending the one before misses it.
async fn pump_frames(
    reader: &mut FrameReader,
    frames: watch::Sender<Arc<str>>,
    shared: Arc<Shared>,
) {
    let mut interval = tokio::time::interval(Duration::from_secs_f64(1.0 / FRAME_RATE_HZ));
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        interval.tick().await;
        let Some(frame) = reader.newest() else {
            continue;
        };
        shared
            .engagement
            .store(frame.engagement as u8, Ordering::Relaxed);
        if let Ok(text) = tagged::<Frame>("frame", &frame) {
            frames.send_replace(text.into());
        }
    }
}

/// Whether `host` (a Host header) names this loopback server: `localhost`, an
/// address in 127.0.0.0/8 or `[::1]`, with its port.
fn names_loopback(host: &str, port: u16) -> bool {
    let Some((name, named_port)) = host.rsplit_once(':') else {
        return false;
    };
    if named_port.parse() != Ok(port) {
        return false;
    }
    name.eq_ignore_ascii_case("localhost")
        || name
            .trim_start_matches('[')
            .trim_end_matches(']')
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// On a loopback server, refuses a request whose Host names anything else: a
/// page from another site that had its name resolve to 127.0.0.1 (DNS
/// rebinding) would otherwise pass as same-origin and read the stream.
async fn loopback_host(
    State(shared): State<Arc<Shared>>,
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    if let Some(port) = shared.loopback_port {
        let host = request
            .headers()
            .get(header::HOST)
            .and_then(|host| host.to_str().ok());
        if !host.is_some_and(|host| names_loopback(host, port)) {
            return (
                StatusCode::MISDIRECTED_REQUEST,
                format!(
                    "dashboard: Host {host:?} refused: expected localhost:{port} or \
                     127.0.0.1:{port}, as this server listens on loopback only"
                ),
            )
                .into_response();
        }
    }
    next.run(request).await
}

async fn page() -> impl IntoResponse {
    ([(header::CACHE_CONTROL, "no-store")], Html(PAGE))
}

/// Refuses a WebSocket opened from another site's page (its Origin names
/// another host than the one asked), which could otherwise read the stream.
fn same_origin(headers: &HeaderMap) -> bool {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return true;
    };
    let host = headers
        .get(header::HOST)
        .and_then(|host| host.to_str().ok());
    match (origin.to_str().ok(), host) {
        (Some(origin), Some(host)) => origin
            .strip_prefix("http://")
            .is_some_and(|rest| rest == host),
        _ => false,
    }
}

async fn stream(
    State(shared): State<Arc<Shared>>,
    headers: HeaderMap,
    upgrade: WebSocketUpgrade,
) -> Response {
    if !same_origin(&headers) {
        return (
            StatusCode::FORBIDDEN,
            "dashboard: a page from another origin may not open the stream",
        )
            .into_response();
    }
    upgrade
        .max_message_size(MAX_CLIENT_MESSAGE_BYTES)
        .max_frame_size(MAX_CLIENT_MESSAGE_BYTES)
        .on_upgrade(move |socket| serve_page(socket, shared))
}

fn error_message(text: &str) -> Message {
    let body = serde_json::json!({ "type": "error", "message": text });
    Message::Text(body.to_string().into())
}

/// Sends one message, giving up on a page that takes too long to take it.
async fn send(socket: &mut WebSocket, message: Message) -> bool {
    let sending = socket.send(message);
    matches!(
        tokio::time::timeout(Duration::from_secs(SEND_TIMEOUT_S), sending).await,
        Ok(Ok(()))
    )
}

/// One page's stream: the run's description, then each newest frame; what the
/// page sends is a playback request or is refused with a reason.
async fn serve_page(mut socket: WebSocket, shared: Arc<Shared>) {
    if !send(
        &mut socket,
        Message::Text(shared.description.to_string().into()),
    )
    .await
    {
        return;
    }
    let mut frames = shared.frames.clone();
    frames.mark_changed();
    loop {
        tokio::select! {
            changed = frames.changed() => {
                if changed.is_err() {
                    return;
                }
                let text = frames.borrow_and_update().clone();
                if !text.is_empty() && !send(&mut socket, Message::Text(text.to_string().into())).await {
                    return;
                }
            }
            received = socket.recv() => {
                let reply = match received {
                    None | Some(Ok(Message::Close(_))) => return,
                    Some(Ok(Message::Ping(_) | Message::Pong(_))) => continue,
                    Some(Ok(Message::Text(text))) => match handle_request(&shared, text.as_str()) {
                        Ok(()) => continue,
                        Err(reason) => error_message(&reason),
                    },
                    Some(Ok(Message::Binary(_))) => error_message(
                        "dashboard: binary messages are not accepted: expected a JSON text message",
                    ),
                    Some(Err(error)) => {
                        // Too long or not WebSocket: say why and close.
                        let reason = format!(
                            "dashboard: message refused ({error}): expected at most \
                             {MAX_CLIENT_MESSAGE_BYTES} bytes of JSON"
                        );
                        let _ = send(&mut socket, error_message(&reason)).await;
                        let close = CloseFrame {
                            code: close_code::SIZE,
                            reason: "message refused".into(),
                        };
                        let _ = send(&mut socket, Message::Close(Some(close))).await;
                        return;
                    }
                };
                if !send(&mut socket, reply).await {
                    return;
                }
            }
        }
    }
}

/// A page's message: a playback request, checked.
fn handle_request(shared: &Shared, text: &str) -> Result<(), String> {
    let request: PlaybackRequest = serde_json::from_str(text).map_err(|error| {
        format!(
            "dashboard: message refused: {error}: expected {{\"type\": \"pause\"}}, \
             {{\"type\": \"play\"}} or {{\"type\": \"seek\", \"time_s\": SECONDS}}"
        )
    })?;
    let Some(playback) = &shared.playback else {
        return Err("dashboard: this is a live run: there is nothing to pause or seek".into());
    };
    if let PlaybackRequest::Seek { time_s } = request {
        let duration_s = shared.duration_s.unwrap_or(f64::INFINITY);
        if !(time_s.is_finite() && (0.0..=duration_s).contains(&time_s)) {
            return Err(format!(
                "dashboard: seek time_s {time_s} is out of range: expected 0 to {duration_s} s"
            ));
        }
    }
    playback
        .send(request)
        .map_err(|_| "dashboard: the playback has ended".to_string())
}

/// What a control request gets back.
#[derive(Debug, Serialize)]
struct ControlReply {
    command: String,
    accepted: bool,
    /// The engagement in the newest frame when the request came.
    engagement: &'static str,
    message: String,
}

fn engagement_of(code: u8) -> Engagement {
    [
        Engagement::Engaging,
        Engagement::Engaged,
        Engagement::Fading,
        Engagement::Parking,
        Engagement::Parked,
        Engagement::Fault,
    ]
    .into_iter()
    .find(|engagement| *engagement as u8 == code)
    .unwrap_or(Engagement::Fault)
}

/// Whether `headers` carry the controls' token, as `Authorization: Bearer
/// TOKEN`; the status and message to refuse with when not.
fn authorize(shared: &Shared, headers: &HeaderMap) -> Result<(), (StatusCode, String)> {
    let Some(token) = &shared.token else {
        return Err((
            StatusCode::NOT_FOUND,
            "dashboard: this run has no controls".into(),
        ));
    };
    let given = headers
        .get(header::AUTHORIZATION)
        .and_then(|value| value.to_str().ok())
        .and_then(|value| value.strip_prefix("Bearer "));
    let Some(given) = given else {
        return Err((
            StatusCode::UNAUTHORIZED,
            "dashboard: controls need the token printed on the console at start, \
             as `Authorization: Bearer TOKEN`"
                .into(),
        ));
    };
    if !token_matches(token, given) {
        return Err((
            StatusCode::FORBIDDEN,
            "dashboard: wrong token: expected the one printed on the console at start".into(),
        ));
    }
    Ok(())
}

/// A 401 says which scheme it wants.
fn with_challenge(mut response: Response) -> Response {
    if response.status() == StatusCode::UNAUTHORIZED {
        response.headers_mut().insert(
            header::WWW_AUTHENTICATE,
            "Bearer".parse().expect("a header value"),
        );
    }
    response
}

/// `POST /control/{engage, park, emergency-park}` with `Authorization: Bearer TOKEN`.
async fn control(
    State(shared): State<Arc<Shared>>,
    Path(command): Path<String>,
    headers: HeaderMap,
) -> Response {
    let refuse = |status: StatusCode, message: String| {
        let reply = ControlReply {
            command: command.clone(),
            accepted: false,
            engagement: engagement_of(shared.engagement.load(Ordering::Relaxed)).name(),
            message,
        };
        (status, Json(reply)).into_response()
    };
    let Some(controls) = &shared.controls else {
        return refuse(
            StatusCode::NOT_FOUND,
            "dashboard: this run has no controls".into(),
        );
    };
    if let Err((status, message)) = authorize(&shared, &headers) {
        return with_challenge(refuse(status, message));
    }
    let engagement = engagement_of(shared.engagement.load(Ordering::Relaxed));
    let signals = &controls.signals;
    let hold = &controls.hold;
    let (status, message) = match command.as_str() {
        "engage" => match engagement {
            Engagement::Fault => (
                StatusCode::CONFLICT,
                "not engaging: the base faulted; restart the server".to_string(),
            ),
            _ if signals.any() => (
                StatusCode::CONFLICT,
                "not engaging: a stop was asked for; the run ends once parked".to_string(),
            ),
            _ if hold.held() => {
                hold.release();
                (
                    StatusCode::ACCEPTED,
                    "engaging: the platform blends in to the cueing while input is live"
                        .to_string(),
                )
            }
            Engagement::Engaged | Engagement::Engaging => (
                StatusCode::OK,
                "engaged: the platform follows the cueing whenever input is live".to_string(),
            ),
            _ => (
                StatusCode::CONFLICT,
                "not engaging yet: the platform engages by itself once input is live".to_string(),
            ),
        },
        "park" if signals.any() => (
            StatusCode::CONFLICT,
            "a stop was asked for already: the platform parks and the run ends".to_string(),
        ),
        "park" if hold.held() => (
            StatusCode::OK,
            "held: the platform is parked at neutral or on its way there; engage to follow \
             the cueing again"
                .to_string(),
        ),
        "park" => {
            hold.hold();
            (
                StatusCode::ACCEPTED,
                "park asked for: the platform fades to neutral and holds there, the run going \
                 on; engage to follow the cueing again"
                    .to_string(),
            )
        }
        "emergency-park" => {
            signals.emergency.store(true, Ordering::SeqCst);
            (
                StatusCode::ACCEPTED,
                "emergency park asked for: to neutral as fast as the envelope allows, then the \
                 run ends"
                    .to_string(),
            )
        }
        other => {
            return refuse(
                StatusCode::NOT_FOUND,
                format!(
                    "dashboard: unknown control `{other}`: expected engage, park or emergency-park"
                ),
            );
        }
    };
    eprintln!("dashboard: {command}: {message}");
    let reply = ControlReply {
        command,
        accepted: status.is_success(),
        engagement: engagement.name(),
        message,
    };
    (status, Json(reply)).into_response()
}

/// The gain controls' state, or the reply when the run has none.
fn tuning_of(shared: &Shared) -> Result<std::sync::MutexGuard<'_, TuningState>, Response> {
    let Some(tuning) = &shared.tuning else {
        let message = "dashboard: this run has no gains to change (a log's playback)";
        return Err((StatusCode::NOT_FOUND, message).into_response());
    };
    // A handler that panicked holding the lock left the state as it was.
    Ok(tuning
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner()))
}

/// `GET /gains`: the gains last set, and where saving writes (read-only).
async fn gains(State(shared): State<Arc<Shared>>) -> Response {
    match tuning_of(&shared) {
        Ok(tuning) => Json(tuning.reply("gains", true, String::new())).into_response(),
        Err(response) => response,
    }
}

/// `POST /control/gains` with the token and the JSON of every gain.
async fn set_gains(
    State(shared): State<Arc<Shared>>,
    headers: HeaderMap,
    body: String,
) -> Response {
    let mut tuning = match tuning_of(&shared) {
        Ok(tuning) => tuning,
        Err(response) => return response,
    };
    if let Err((status, message)) = authorize(&shared, &headers) {
        return with_challenge(
            (status, Json(tuning.reply("gains", false, message))).into_response(),
        );
    }
    let (status, reply) = tuning.apply(&body);
    eprintln!("dashboard: gains: {}", reply.message);
    (status, Json(reply)).into_response()
}

/// `POST /control/save-gains` with the token: the gains into the config file.
async fn save_gains(State(shared): State<Arc<Shared>>, headers: HeaderMap) -> Response {
    let tuning = match tuning_of(&shared) {
        Ok(tuning) => tuning,
        Err(response) => return response,
    };
    if let Err((status, message)) = authorize(&shared, &headers) {
        return with_challenge(
            (status, Json(tuning.reply("save-gains", false, message))).into_response(),
        );
    }
    let (status, reply) = tuning.save();
    eprintln!("dashboard: save-gains: {}", reply.message);
    (status, Json(reply)).into_response()
}
