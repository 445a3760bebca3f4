//! The dashboard in a real browser: headless Chromium driven through
//! chromedriver (Debian's `chromium` and `chromium-driver`).
//!
//! Without them the tests fail, saying what to install, unless
//! `MOTIONCUE_SKIP_BROWSER_TESTS=1` opts out. `MOTIONCUE_DASHBOARD_SCREENSHOTS=DIR`
//! keeps the two screenshots in DIR (docs/ holds the ones made so).

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{Value, json};

use crate::support::Process;

/// Where an executable is on PATH.
fn on_path(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|dir| Path::new(dir).join(name))
        .find(|path| path.is_file())
}

/// chromium and chromedriver, or `None` when absent and the tests are opted out.
fn browser_tools() -> Option<(PathBuf, PathBuf)> {
    match (on_path("chromium"), on_path("chromedriver")) {
        (Some(chromium), Some(driver)) => Some((chromium, driver)),
        _ if std::env::var_os("MOTIONCUE_SKIP_BROWSER_TESTS").is_some() => {
            eprintln!("skipping the browser test: MOTIONCUE_SKIP_BROWSER_TESTS is set");
            None
        }
        _ => panic!(
            "the dashboard's browser tests need headless Chromium and chromedriver: install \
             them with `apt-get install -y chromium chromium-driver` (.ci/run does), or set \
             MOTIONCUE_SKIP_BROWSER_TESTS=1 to skip these tests"
        ),
    }
}

/// Headless Chromium under chromedriver, on ports of their own.
struct Browser {
    client: Client,
    driver: Child,
    _profile: tempfile::TempDir,
}

impl Browser {
    async fn open((chromium, driver): &(PathBuf, PathBuf)) -> Self {
        use std::os::unix::process::CommandExt;
        // A process group of its own, so Chromium goes with it (see Drop).
        let mut driver = Command::new(driver)
            .arg("--port=0")
            .process_group(0)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let stdout = driver.stdout.take().expect("chromedriver's stdout");
        let (port_tx, port_rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                if let Some(rest) = line.split("started successfully on port ").nth(1) {
                    let _ = port_tx.send(rest.trim_end_matches('.').trim().to_string());
                }
            }
        });
        let port = port_rx
            .recv_timeout(Duration::from_secs(20))
            .expect("chromedriver says its port");
        let profile = tempfile::tempdir().expect("a profile directory");
        let mut capabilities = serde_json::Map::new();
        capabilities.insert(
            "goog:chromeOptions".into(),
            json!({
                "binary": chromium,
                "args": [
                    "--headless=new",
                    "--no-sandbox",
                    "--disable-gpu",
                    "--disable-dev-shm-usage",
                    "--window-size=1600,1000",
                    format!("--user-data-dir={}", profile.path().display()),
                ],
            }),
        );
        let client = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
            .capabilities(capabilities)
            .connect(&format!("http://127.0.0.1:{port}"))
            .await
            .expect("a chromedriver session");
        Self {
            client,
            driver,
            _profile: profile,
        }
    }

    async fn run(&self, script: &str) -> Value {
        self.client
            .execute(script, vec![])
            .await
            .unwrap_or_else(|error| panic!("{script}: {error}"))
    }

    /// Types `value` into the gain field `field` and applies it: refused
    /// without the token, then accepted with it; the accepting reply.
    async fn apply_gain(&self, field: &str, value: &str, token: &str) -> Value {
        let input = self
            .client
            .find(Locator::Id(field))
            .await
            .unwrap_or_else(|error| panic!("the gain field {field}: {error}"));
        input.clear().await.expect("clear");
        input.send_keys(value).await.expect("type a gain");
        let (status, reply) = self.press("apply-gains", "").await;
        assert_eq!(status, 401, "{reply}");
        let (status, reply) = self.press("apply-gains", token).await;
        assert_eq!(status, 200, "{reply}");
        reply
    }

    /// Polls `script` until it returns true.
    async fn wait_for(&self, script: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while self.run(script).await != Value::Bool(true) {
            let state = self
                .run("return JSON.stringify({frames: dashboard.frames, frame: dashboard.frame, reply: dashboard.lastReply})")
                .await;
            assert!(
                Instant::now() < deadline,
                "not within {timeout:?}: {script}; page state {state}"
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// Presses a control button with `token` typed in; returns the reply's
    /// HTTP status and body.
    async fn press(&self, button: &str, token: &str) -> (u64, Value) {
        self.run("dashboard.lastReply = null").await;
        let field = self
            .client
            .find(Locator::Id("token"))
            .await
            .expect("token field");
        field.clear().await.expect("clear");
        field.send_keys(token).await.expect("type the token");
        self.client
            .find(Locator::Id(button))
            .await
            .expect("the button")
            .click()
            .await
            .expect("click");
        self.wait_for(
            "return dashboard.lastReply !== null",
            Duration::from_secs(60),
        )
        .await;
        let reply = self.run("return dashboard.lastReply").await;
        (
            reply["status"].as_u64().expect("status"),
            reply["body"].clone(),
        )
    }

    /// Presses `button` with `token`, expects `status`, and waits until
    /// `script` holds on the page.
    async fn press_and_wait(
        &self,
        button: &str,
        token: &str,
        status: u64,
        script: &str,
        timeout: Duration,
    ) {
        let (answered, reply) = self.press(button, token).await;
        assert_eq!(answered, status, "{button}: {reply}");
        self.wait_for(script, timeout).await;
    }

    /// A screenshot of the rig's canvas alone.
    async fn rig_screenshot(&self) -> Vec<u8> {
        let rig = self
            .client
            .find(Locator::Id("rig"))
            .await
            .expect("the rig's canvas");
        rig.screenshot().await.expect("a screenshot of the rig")
    }

    async fn close(self) {
        let _ = self.client.clone().close().await;
    }
}

impl Drop for Browser {
    /// chromedriver and the Chromium it started, even when a test failed.
    fn drop(&mut self) {
        // SAFETY: kill(2) on the process group of our own child.
        unsafe {
            libc::kill(-(self.driver.id() as libc::pid_t), libc::SIGKILL);
        }
        let _ = self.driver.wait();
    }
}

/// A real-time flight with the dashboard on a free port: the process, the
/// page's address and the token.
fn fly_with_dashboard(duration_s: &str, out: &Path) -> (Process, String, String) {
    fly_with_dashboard_on(duration_s, out, &[])
}

/// As [`fly_with_dashboard`], with `extra` arguments (a config).
fn fly_with_dashboard_on(
    duration_s: &str,
    out: &Path,
    extra: &[&str],
) -> (Process, String, String) {
    let mut args = vec![
        "fly",
        "--realtime",
        "--duration",
        duration_s,
        "--out",
        out.to_str().expect("utf-8 path"),
        "--dashboard",
        "127.0.0.1:0",
    ];
    args.extend_from_slice(extra);
    let fly = Process::start(&args);
    let address = fly
        .address_after("dashboard: ")
        .split_whitespace()
        .next()
        .expect("the page's address")
        .to_string();
    let token = fly.address_after("dashboard token: ");
    (fly, address, token)
}

/// Ends `fly`'s run from the page with an emergency park; its summary.
async fn emergency_park(browser: Browser, fly: &mut Process, token: &str, out: &Path) -> Value {
    let (status, reply) = browser.press("emergency", token).await;
    assert_eq!(status, 202, "{reply}");
    let (succeeded, lines) = fly.wait();
    assert!(succeeded, "{lines:#?}");
    browser.close().await;
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    serde_json::from_str(&summary).expect("JSON")
}

fn tick_timing(out: &Path) -> Value {
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    let summary: Value = serde_json::from_str(&summary).expect("JSON");
    summary["tick_timing"].clone()
}

#[tokio::test]
async fn the_page_shows_the_rig_moving_and_its_controls_need_the_token() {
    let Some(tools) = browser_tools() else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let (mut fly, address, token) = fly_with_dashboard("300", &out);
    let browser = Browser::open(&tools).await;
    browser.client.goto(&address).await.expect("the page opens");
    // Generous: the machine may be busy with other builds.
    let timeout = Duration::from_secs(90);
    browser
        .wait_for(
            "return dashboard.frame !== null && dashboard.frame.time_s > 4",
            timeout,
        )
        .await;
    let first_pose = browser.run("return dashboard.frame.achieved_pose").await;
    let first_rig = browser.rig_screenshot().await;
    let first = browser.client.screenshot().await.expect("a screenshot");
    browser
        .wait_for("return dashboard.frame.time_s > 8", timeout)
        .await;
    let second_pose = browser.run("return dashboard.frame.achieved_pose").await;
    let second_rig = browser.rig_screenshot().await;
    let second = browser.client.screenshot().await.expect("a screenshot");
    if let Some(keep) = std::env::var_os("MOTIONCUE_DASHBOARD_SCREENSHOTS") {
        let keep = PathBuf::from(keep);
        std::fs::write(keep.join("dashboard-1.png"), &first).expect("keep screenshot 1");
        std::fs::write(keep.join("dashboard-2.png"), &second).expect("keep screenshot 2");
    }
    // The rig moved: the achieved pose changed, and so did its drawing.
    let moved = first_pose
        .as_array()
        .expect("a pose")
        .iter()
        .zip(second_pose.as_array().expect("a pose"))
        .map(|(a, b)| (a.as_f64().expect("number") - b.as_f64().expect("number")).abs())
        .fold(0.0, f64::max);
    assert!(
        moved > 1e-3,
        "the rig did not move: {first_pose} then {second_pose}"
    );
    assert_ne!(first_rig, second_rig, "the rig's drawing did not change");
    // Every plot has data: 50 Hz frames over 8 s are hundreds of points each.
    let points = browser
        .run("return dashboard.plots.map(p => p.data.reduce((n, d) => n + d.length, 0))")
        .await;
    let points: Vec<u64> = points
        .as_array()
        .expect("a count per plot")
        .iter()
        .map(|n| n.as_u64().expect("a count"))
        .collect();
    assert!(
        points.len() >= 8 && points.iter().all(|n| *n > 100),
        "{points:?}"
    );
    let state = browser
        .run("return ['engagement', 'input', 'cueing', 'scheme'].map(id => document.getElementById(id).textContent)")
        .await;
    assert_eq!(
        state,
        json!(["engaged", "running", "classical", "FDORTS-DP"])
    );

    // Without the token, or with a wrong one, the controls are refused and change nothing.
    let (status, reply) = browser.press("park", "").await;
    assert_eq!(status, 401, "{reply}");
    let (status, reply) = browser.press("emergency", "not-the-token").await;
    assert_eq!(status, 403, "{reply}");
    let (status, reply) = browser.press("park", &token[..token.len() - 1]).await;
    assert_eq!(status, 403, "{reply}");
    tokio::time::sleep(Duration::from_millis(500)).await;
    let engagement = browser.run("return dashboard.frame.engagement").await;
    assert_eq!(engagement, json!("engaged"));

    // A gain change through the page's controls: refused without the token,
    // then applied, and the new value comes back in the frames.
    let reply = browser
        .apply_gain("gain-translational-scale-0", "0.75", &token)
        .await;
    assert_eq!(
        reply["gains"]["translational"]["scale"][0],
        json!(0.75),
        "{reply}"
    );
    browser
        .wait_for(
            "return dashboard.frame.washout_gains.translational.scale[0] === 0.75 && \
             document.getElementById('gain-translational-scale-now').textContent.startsWith('0.75')",
            timeout,
        )
        .await;
    // The run's config is the built-in one: saving is refused, saying why.
    let (status, reply) = browser.press("save-gains", &token).await;
    assert_eq!(status, 409, "{reply}");

    // With it: engage says it is engaged; park fades it out and holds it at
    // neutral while the run goes on; engage brings it back; an emergency park
    // ends the run.
    let (status, reply) = browser.press("engage", &token).await;
    assert_eq!(status, 200, "{reply}");
    assert_eq!(reply["engagement"], json!("engaged"), "{reply}");
    browser
        .press_and_wait(
            "park",
            &token,
            202,
            "return dashboard.frame.engagement === 'parking'",
            timeout,
        )
        .await;
    browser
        .wait_for("return dashboard.frame.engagement === 'parked'", timeout)
        .await;
    let parked_at = browser.run("return dashboard.frame.time_s").await;
    let parked_at = parked_at.as_f64().expect("a time");
    browser
        .wait_for(
            &format!("return dashboard.frame.time_s > {parked_at} + 1"),
            timeout,
        )
        .await;
    let held = browser
        .run("return [dashboard.frame.engagement, dashboard.frame.held, document.getElementById('held').hidden]")
        .await;
    assert_eq!(
        held,
        json!(["parked", true, false]),
        "the run goes on, held"
    );
    let (status, reply) = browser.press("park", &token).await;
    assert_eq!(status, 200, "{reply}");
    let (status, reply) = browser.press("engage", &token).await;
    assert_eq!(status, 202, "{reply}");
    assert_eq!(reply["engagement"], json!("parked"), "{reply}");
    browser
        .wait_for(
            "return dashboard.frame.engagement === 'engaged' && !dashboard.frame.held",
            timeout,
        )
        .await;
    browser
        .press_and_wait(
            "emergency",
            &token,
            202,
            "return dashboard.frame.engagement === 'parked'",
            timeout,
        )
        .await;
    // The run ends once parked; the page says it lost the stream.
    let (succeeded, lines) = fly.wait();
    assert!(succeeded, "{lines:#?}");
    browser.close().await;
    let flown = tick_timing(&out);
    assert!(flown["ticks"].as_u64().expect("ticks") > 100, "{flown}");
}

/// Paces `fly --realtime --dashboard` for 8 s with `browser` (if any) on the
/// page for the first `attached` seconds; returns the tick timing.
async fn timed_flight(browser: Option<Browser>, attached: Duration) -> Value {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let (mut fly, address, _) = fly_with_dashboard("8", &out);
    if let Some(browser) = browser {
        browser.client.goto(&address).await.expect("the page opens");
        browser
            .wait_for("return dashboard.frames > 10", Duration::from_secs(30))
            .await;
        tokio::time::sleep(attached).await;
        // Gone mid-run: the window, the socket and the browser with them.
        browser.close().await;
    }
    let (succeeded, lines) = fly.wait();
    assert!(succeeded, "{lines:#?}");
    tick_timing(&out)
}

#[tokio::test]
async fn a_browser_leaving_mid_run_leaves_the_tick_timing_as_it_was() {
    let Some(tools) = browser_tools() else {
        return;
    };
    let alone = timed_flight(None, Duration::ZERO).await;
    let browser = Browser::open(&tools).await;
    let watched = timed_flight(Some(browser), Duration::from_secs(3)).await;
    println!("tick timing without a browser: {alone}");
    println!("tick timing with a browser attached, then gone mid-run: {watched}");
    let figure = |timing: &Value, key: &str| timing[key].as_f64().expect(key);
    // The median is the loop's own: a loop that waited for the page would
    // move it. The tail is Chromium and the other tests drawing on the same
    // two cores (a p99 of 20 to 100 ms, a largest of 36 to 180 ms seen), so it
    // is printed above, not bounded, except that no wake-up comes a second
    // late: a loop wedged by the browser going would.
    let (before, after) = (
        figure(&alone, "late_p50_ms"),
        figure(&watched, "late_p50_ms"),
    );
    assert!(
        after <= 3.0 * before + 1.0,
        "late_p50_ms: {after} ms with a browser against {before} ms without"
    );
    let largest = figure(&watched, "late_max_ms");
    assert!(largest < 1000.0, "a wake-up came {largest} ms late");
}

#[tokio::test]
async fn a_log_plays_back_in_the_page_with_pause_and_seek() {
    let Some(tools) = browser_tools() else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("run.mclog");
    let flown = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["fly", "--duration", "6", "--out"])
        .arg(dir.path().join("out"))
        .arg("--log")
        .arg(&log)
        .output()
        .expect("fly runs");
    assert!(flown.status.success(), "{flown:?}");
    let mut playback = Process::start(&[
        "dashboard",
        log.to_str().expect("utf-8 path"),
        "--address",
        "127.0.0.1:0",
    ]);
    let address = playback.address_after("dashboard: ");
    let browser = Browser::open(&tools).await;
    browser.client.goto(&address).await.expect("the page opens");
    let timeout = Duration::from_secs(60);
    browser
        .wait_for(
            "return dashboard.frame !== null && dashboard.frame.time_s > 1",
            timeout,
        )
        .await;
    let shown = browser
        .run("return [document.getElementById('playback').hidden, document.getElementById('park').disabled, dashboard.run.duration_s]")
        .await;
    assert_eq!(shown[0], json!(false), "{shown}");
    assert_eq!(shown[1], json!(true), "no controls in a playback: {shown}");
    assert!(
        (shown[2].as_f64().expect("duration") - 6.0).abs() < 0.1,
        "{shown}"
    );
    browser
        .client
        .find(Locator::Id("pause"))
        .await
        .expect("pause")
        .click()
        .await
        .expect("click");
    browser
        .wait_for("return dashboard.frame.paused === true", timeout)
        .await;
    let paused_at = browser.run("return dashboard.frame.time_s").await;
    tokio::time::sleep(Duration::from_millis(600)).await;
    assert_eq!(
        browser.run("return dashboard.frame.time_s").await,
        paused_at
    );
    // Seek with the slider, as a person would drag it.
    browser
        .run("const s = document.getElementById('seek'); s.value = 4.5; s.dispatchEvent(new Event('change'))")
        .await;
    browser
        .wait_for(
            "return Math.abs(dashboard.frame.time_s - 4.5) < 0.05",
            timeout,
        )
        .await;
    browser.close().await;
    let (succeeded, lines) = playback.terminate();
    assert!(succeeded, "{lines:#?}");
}

/// A crank-arm rig flies on its simulated position-driven base with the page
/// open: the arms are drawn from the frames' arm angles and tips, the plot
/// shows arm angles, and park, engage and an emergency park work as on a
/// force-driven rig.
#[tokio::test]
async fn a_crank_arm_rig_shows_its_arms_and_parks_from_the_page() {
    let Some(tools) = browser_tools() else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/crank-arm-hobby.toml");
    let (mut fly, address, token) = fly_with_dashboard_on("300", &out, &["--config", config]);
    let browser = Browser::open(&tools).await;
    browser.client.goto(&address).await.expect("the page opens");
    let timeout = Duration::from_secs(90);
    browser
        .wait_for(
            "return dashboard.frame !== null && dashboard.frame.time_s > 8 && dashboard.frame.arm_tips_m !== null",
            timeout,
        )
        .await;
    let seen = browser
        .run(
            "return [dashboard.run.geometry.motors_m, dashboard.run.geometry.arm_limits_rad, \
             dashboard.frame.arm_angle_rad, dashboard.frame.arm_tips_m, dashboard.frame.leg_force_n, \
             dashboard.plots.map(p => p.section.querySelector('h2').textContent)]",
        )
        .await;
    let numbers = |value: &Value| -> Vec<f64> {
        value
            .as_array()
            .expect("an array")
            .iter()
            .flat_map(|item| match item.as_array() {
                Some(inner) => inner
                    .iter()
                    .map(|v| v.as_f64().expect("a number"))
                    .collect(),
                None => vec![item.as_f64().expect("a number")],
            })
            .collect()
    };
    let (motors, limits, angles, tips) = (
        numbers(&seen[0]),
        numbers(&seen[1]),
        numbers(&seen[2]),
        numbers(&seen[3]),
    );
    // The hobby rig's arms are 0.1 m long and limited to +-70 deg
    // (configs/crank-arm-hobby.toml): every tip is an arm's length from its
    // motor, and every angle inside its limits.
    for arm in 0..6 {
        let reach: f64 = (0..3)
            .map(|axis| (tips[3 * arm + axis] - motors[3 * arm + axis]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((reach - 0.1).abs() < 1e-9, "arm {}: {reach} m", arm + 1);
        assert!(
            (limits[2 * arm] + 70f64.to_radians()).abs() < 1e-9,
            "{limits:?}"
        );
        assert!(
            (limits[2 * arm + 1] - 70f64.to_radians()).abs() < 1e-9,
            "{limits:?}"
        );
        assert!(angles[arm].abs() < 70f64.to_radians(), "{angles:?}");
    }
    assert!(
        angles.iter().any(|angle| angle.abs() > 1e-3),
        "the arms moved: {angles:?}"
    );
    assert_eq!(
        seen[4],
        Value::Null,
        "no leg forces on a position-driven base"
    );
    assert!(
        seen[5]
            .as_array()
            .expect("titles")
            .iter()
            .any(|title| title == "Arm angles (deg)"),
        "{}",
        seen[5]
    );
    if let Some(keep) = std::env::var_os("MOTIONCUE_DASHBOARD_SCREENSHOTS") {
        let shot = browser.client.screenshot().await.expect("a screenshot");
        std::fs::write(PathBuf::from(keep).join("dashboard-crank-arm.png"), shot)
            .expect("keep the screenshot");
    }
    let points = browser
        .run("return dashboard.plots.find(p => p.section.querySelector('h2').textContent === 'Arm angles (deg)').data.reduce((n, d) => n + d.length, 0)")
        .await;
    assert!(points.as_u64().expect("a count") > 600, "{points}");

    browser
        .press_and_wait(
            "park",
            &token,
            202,
            "return dashboard.frame.engagement === 'parked' && dashboard.frame.held",
            timeout,
        )
        .await;
    browser
        .press_and_wait(
            "engage",
            &token,
            202,
            "return dashboard.frame.engagement === 'engaged' && !dashboard.frame.held",
            timeout,
        )
        .await;
    let summary = emergency_park(browser, &mut fly, &token, &out).await;
    assert_eq!(summary["path"], "position", "{summary}");
}

/// With the MPC, the page shows its gains, in the columns of their axes: a
/// change through the page is refused without the token, then planned with,
/// and comes back in the frames as `mpc_gains`.
#[tokio::test]
async fn the_mpc_gains_change_from_the_page() {
    let Some(tools) = browser_tools() else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let (mut fly, address, token) = fly_with_dashboard_on("300", &out, &["--cueing", "mpc"]);
    let browser = Browser::open(&tools).await;
    browser.client.goto(&address).await.expect("the page opens");
    let timeout = Duration::from_secs(90);
    browser
        .wait_for(
            "return dashboard.frame !== null && dashboard.frame.mpc_gains !== null && \
             dashboard.frame.washout_gains === null && !document.getElementById('gains').hidden && \
             document.getElementById('cueing').textContent === 'mpc'",
            timeout,
        )
        .await;
    let shown = browser
        .run(
            "return [document.querySelector('#gains h2').textContent, \
             document.querySelectorAll('#gain-table input').length]",
        )
        .await;
    assert!(
        shown[0].as_str().expect("a title").starts_with("MPC gains"),
        "{shown}"
    );
    // Seven rows of three values and two of six.
    assert_eq!(shown[1], json!(33), "{shown}");
    let reply = browser
        .apply_gain("gain-mpc-specific_force_weight-1", "60", &token)
        .await;
    assert_eq!(reply["algorithm"], json!("mpc"), "{reply}");
    assert_eq!(
        reply["gains"]["specific_force_weight"][1].as_f64(),
        Some(60.0),
        "{reply}"
    );
    browser
        .wait_for(
            "return dashboard.frame.mpc_gains.specific_force_weight[1] === 60 && \
             document.getElementById('gain-mpc-specific_force_weight-now').textContent.startsWith('45, 60')",
            timeout,
        )
        .await;
    let summary = emergency_park(browser, &mut fly, &token, &out).await;
    assert_eq!(summary["cueing"], "mpc", "{summary}");
    assert_eq!(summary["cueing_fallback_steps"], 0, "{summary}");
}
