//! The gain controls over HTTP, the classical washout's and the MPC's:
//! refused without the token or out of range (naming the key), applied by a
//! cueing stage that polls the mailbox, and saved into the config file with
//! its comments kept.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use cueing::{AircraftInput, CueInput, CueingGains, MpcGains, WashoutGains};
use dashboard::{Controls, Dashboard, RunDescription, ServerOptions, Tuning, frame_channel};
use pipeline::clock::StopSignals;
use pipeline::stages::{CueingInput, CueingStage, Stage};

#[path = "support/http.rs"]
mod http;

fn request(
    server: &Dashboard,
    method: &str,
    path: &str,
    authorization: Option<&str>,
    body: &str,
) -> (u16, String) {
    http::request(server.address(), method, path, authorization, body)
}

/// A dashboard with the gain controls on `config`'s cueing, saving to
/// `config_path`, sending changes to `mailbox`.
fn start(
    config: &pipeline::LoadedConfig,
    config_path: Option<std::path::PathBuf>,
    mailbox: pipeline::retune::GainsSender,
) -> Dashboard {
    let (_writer, frames) = frame_channel();
    Dashboard::start(ServerOptions {
        address: "127.0.0.1:0".parse().expect("an address"),
        description: RunDescription::new("fly", "a test", config, "FDORTS-DP"),
        frames,
        controls: Some(Controls {
            signals: StopSignals::default(),
            hold: Default::default(),
        }),
        playback: None,
        tuning: Some(Tuning {
            base: config.build_cueing().expect("the cueing").retune_base(),
            config_path,
            mailbox,
        }),
    })
    .expect("the server starts")
}

/// The reference hexapod's config, comments and all, with a comment after a
/// value too.
fn config_text() -> String {
    platform::REFERENCE_HEXAPOD_TOML.replace(
        "scale = [0.6, 1.0, 0.1]",
        "scale = [0.6, 1.0, 0.1] # tuned on the corpus",
    )
}

/// A cueing stage on its own thread, as the control loop runs it: it polls
/// the mailbox each step and reports the gains in force.
struct StageThread {
    stop: mpsc::Sender<()>,
    thread: std::thread::JoinHandle<()>,
}

impl StageThread {
    fn stop(self) {
        self.stop.send(()).expect("stop");
        self.thread.join().expect("the stage thread");
    }
}

fn run_stage(
    config: &pipeline::LoadedConfig,
) -> (
    pipeline::retune::GainsSender,
    mpsc::Receiver<CueingGains>,
    StageThread,
) {
    let (mailbox, receiver) = pipeline::retune::gains_mailbox();
    let mut stage = CueingStage::new(config).expect("the stage");
    stage.take_gains_from(receiver);
    let (in_force_tx, in_force) = mpsc::channel();
    let (stop_tx, stop) = mpsc::channel::<()>();
    let thread = std::thread::spawn(move || {
        let mut reference = ipc::PlatformReference::default();
        let input = AircraftInput::Running(CueInput::AT_REST);
        for step in 0u32.. {
            if stop.try_recv().is_ok() {
                return;
            }
            let input = CueingInput {
                aircraft: &input,
                origin_ns: 0,
            };
            stage
                .step(f64::from(step) * 0.01, input, &mut reference)
                .expect("a step");
            let _ = in_force_tx.send(stage.cueing().gains());
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    (
        mailbox,
        in_force,
        StageThread {
            stop: stop_tx,
            thread,
        },
    )
}

/// The gains in force at the stage's next step, of the algorithm `pick` takes.
fn next_in_force<T>(
    in_force: &mpsc::Receiver<CueingGains>,
    pick: impl Fn(CueingGains) -> Option<T>,
) -> T {
    let gains = in_force
        .recv_timeout(Duration::from_secs(5))
        .expect("a step");
    pick(gains).unwrap_or_else(|| panic!("the other algorithm's gains: {gains:?}"))
}

#[test]
fn gains_need_the_token_are_checked_take_effect_and_save_with_the_comments_kept() {
    let directory = tempfile::tempdir().expect("a directory");
    let path = directory.path().join("rig.toml");
    std::fs::write(&path, config_text()).expect("write the config");
    let config = pipeline::config::load(Some(&path)).expect("the config");

    let (mailbox, in_force, stage) = run_stage(&config);
    let in_force = || {
        next_in_force(&in_force, |gains| match gains {
            CueingGains::Classical(gains) => Some(gains),
            CueingGains::Mpc(_) => None,
        })
    };

    let server = start(&config, Some(path.clone()), mailbox);
    let bearer = format!("Bearer {}", server.token().expect("a token"));

    let (status, body) = request(&server, "GET", "/gains", None, "");
    assert_eq!(status, 200, "{body}");
    let reply: serde_json::Value = serde_json::from_str(&body).expect("JSON");
    assert_eq!(reply["gains"]["translational"]["scale"][0], 0.6);
    let mut gains = WashoutGains::of(&config.washout);
    gains.translational.scale[0] = 0.8;
    gains.rotational.natural_frequency_rad_s[1] = 2.0;
    let good = serde_json::to_string(&gains).expect("JSON");

    // Without the token, or with a wrong one, nothing changes.
    for (authorization, expected) in [(None, 401), (Some("Bearer wrong"), 403)] {
        for path in ["/control/gains", "/control/save-gains"] {
            let (status, body) = request(&server, "POST", path, authorization, &good);
            assert_eq!(status, expected, "{path}: {body}");
        }
    }
    // Out of range: refused, naming the key and the value.
    let mut bad = gains;
    bad.translational.break_frequency_rad_s[2] = 99.0;
    let bad = serde_json::to_string(&bad).expect("JSON");
    let (status, body) = request(&server, "POST", "/control/gains", Some(&bearer), &bad);
    assert_eq!(status, 422, "{body}");
    assert!(
        body.contains("washout.translational.break_frequency_rad_s[2]") && body.contains("99"),
        "{body}"
    );
    let (status, body) = request(
        &server,
        "POST",
        "/control/gains",
        Some(&bearer),
        "{\"x\": 1}",
    );
    assert_eq!(status, 400, "{body}");
    // Nothing reached the stage so far.
    assert_eq!(in_force(), WashoutGains::of(&config.washout));

    // A good change reaches the stage.
    let (status, body) = request(&server, "POST", "/control/gains", Some(&bearer), &good);
    assert_eq!(status, 200, "{body}");
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let now = in_force();
        if now == gains {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the stage never took the gains: {now:?}"
        );
    }
    let (_, body) = request(&server, "GET", "/gains", None, "");
    assert!(body.contains("0.8"), "{body}");

    // Saved: the changed keys rewritten, the rest and every comment kept.
    let (status, body) = request(&server, "POST", "/control/save-gains", Some(&bearer), "");
    assert_eq!(status, 200, "{body}");
    assert!(body.contains("washout.translational.scale"), "{body}");
    assert!(
        body.contains("washout.rotational.natural_frequency_rad_s"),
        "{body}"
    );
    let saved = std::fs::read_to_string(&path).expect("the saved config");
    let original = config_text();
    assert_eq!(saved.lines().count(), original.lines().count(), "{saved}");
    let changed: Vec<(&str, &str)> = original
        .lines()
        .zip(saved.lines())
        .filter(|(before, after)| before != after)
        .collect();
    assert_eq!(
        changed,
        [
            (
                "scale = [0.6, 1.0, 0.1] # tuned on the corpus",
                "scale = [0.8, 1.0, 0.1] # tuned on the corpus"
            ),
            (
                "natural_frequency_rad_s = [1.5, 1.5, 1.5]",
                "natural_frequency_rad_s = [1.5, 2.0, 1.5]"
            ),
        ],
        "only the changed keys, comments kept"
    );
    let reloaded = pipeline::config::load(Some(&path)).expect("the saved config loads");
    assert_eq!(WashoutGains::of(&reloaded.washout), gains);
    let leftovers: Vec<_> = std::fs::read_dir(directory.path())
        .expect("the directory")
        .map(|entry| entry.expect("an entry").file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "no temporary file left: {leftovers:?}");

    stage.stop();
}

#[test]
fn saving_is_refused_when_the_config_came_from_no_file() {
    let config = pipeline::config::load(None).expect("the built-in config");
    let (mailbox, _receiver) = pipeline::retune::gains_mailbox();
    let server = start(&config, None, mailbox);
    let bearer = format!("Bearer {}", server.token().expect("a token"));
    let (status, body) = request(&server, "POST", "/control/save-gains", Some(&bearer), "");
    assert_eq!(status, 409, "{body}");
    assert!(body.contains("came from no file"), "{body}");
}

/// The MPC's gains: the page gets them with `"algorithm": "mpc"`; the
/// washout's shape and out-of-range weights are refused, naming the key; a
/// good change reaches the stage and is saved into `[cueing.mpc]`, which the
/// file did not have, with everything else kept.
#[test]
fn mpc_gains_are_checked_take_effect_and_save_into_their_table() {
    let directory = tempfile::tempdir().expect("a directory");
    let path = directory.path().join("rig.toml");
    let original = format!(
        "{}\n[cueing]\nalgorithm = \"mpc\" # chosen\n",
        config_text()
    );
    std::fs::write(&path, &original).expect("write the config");
    let config = pipeline::config::load(Some(&path)).expect("the config");
    let (mailbox, in_force, stage) = run_stage(&config);
    let in_force = || {
        next_in_force(&in_force, |gains| match gains {
            CueingGains::Mpc(gains) => Some(gains),
            CueingGains::Classical(_) => None,
        })
    };
    let server = start(&config, Some(path.clone()), mailbox);
    let bearer = format!("Bearer {}", server.token().expect("a token"));

    let (status, body) = request(&server, "GET", "/gains", None, "");
    assert_eq!(status, 200, "{body}");
    let reply: serde_json::Value = serde_json::from_str(&body).expect("JSON");
    assert_eq!(reply["algorithm"], "mpc", "{body}");
    let shipped = MpcGains::of(&config.cueing.mpc);
    assert_eq!(
        reply["gains"]["specific_force_weight"][0],
        shipped.specific_force_weight[0]
    );
    assert_eq!(
        reply["gains"]["position_weight"].as_array().map(Vec::len),
        Some(6)
    );

    // The washout's gains are not the MPC's.
    let washout = serde_json::to_string(&WashoutGains::of(&config.washout)).expect("JSON");
    let (status, body) = request(&server, "POST", "/control/gains", Some(&bearer), &washout);
    assert_eq!(status, 400, "{body}");
    assert!(
        body.contains("specific_force_scale"),
        "expected shape: {body}"
    );
    let mut bad = shipped;
    bad.position_weight[2] = -1.0;
    let bad = serde_json::to_string(&bad).expect("JSON");
    let (status, body) = request(&server, "POST", "/control/gains", Some(&bearer), &bad);
    assert_eq!(status, 422, "{body}");
    assert!(
        body.contains("cueing.mpc.position_weight[2]") && body.contains("-1"),
        "{body}"
    );
    assert_eq!(in_force(), shipped, "nothing reached the stage so far");

    let mut gains = shipped;
    gains.specific_force_weight[1] = 60.0;
    gains.specific_force_sustained_time_constant_s[1] = 3.4;
    let good = serde_json::to_string(&gains).expect("JSON");
    let (status, body) = request(&server, "POST", "/control/gains", Some(&bearer), &good);
    assert_eq!(status, 200, "{body}");
    assert!(body.contains("the MPC plans with them"), "{body}");
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let now = in_force();
        if now == gains {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the stage never took the gains: {now:?}"
        );
    }

    let (status, body) = request(&server, "POST", "/control/save-gains", Some(&bearer), "");
    assert_eq!(status, 200, "{body}");
    assert!(
        body.contains("cueing.mpc.specific_force_weight")
            && body.contains("cueing.mpc.specific_force_sustained_time_constant_s"),
        "{body}"
    );
    let saved = std::fs::read_to_string(&path).expect("the saved config");
    assert!(
        saved.starts_with(&original),
        "the file before is kept: {saved}"
    );
    let added = &saved[original.len()..];
    assert_eq!(
        added.trim(),
        format!(
            "[cueing.mpc]\nspecific_force_weight = [{}, 60.0, {}]\nspecific_force_sustained_time_constant_s = [{}, 3.4, {}]",
            toml_float(shipped.specific_force_weight[0]),
            toml_float(shipped.specific_force_weight[2]),
            toml_float(shipped.specific_force_sustained_time_constant_s[0]),
            toml_float(shipped.specific_force_sustained_time_constant_s[2]),
        ),
        "only the changed keys, in their own table"
    );
    let reloaded = pipeline::config::load(Some(&path)).expect("the saved config loads");
    assert_eq!(MpcGains::of(&reloaded.cueing.mpc), gains);
    assert_eq!(reloaded.cueing.algorithm, cueing::Algorithm::Mpc);
    stage.stop();
}

/// A float as TOML writes it: always with a point.
fn toml_float(value: f64) -> String {
    let text = value.to_string();
    if text.contains('.') || text.contains('e') {
        text
    } else {
        format!("{text}.0")
    }
}
