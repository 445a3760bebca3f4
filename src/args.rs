//! Options several commands share.

use std::path::PathBuf;

use clap::Args;
use pipeline::LoadedConfig;
use pipeline::lockstep::Lockstep;

/// From now on counts Ctrl-C, SIGTERM and SIGHUP, and notes SIGUSR1 (an
/// emergency park, from `motioncue park --emergency`).
pub fn stop_signals() -> anyhow::Result<pipeline::clock::StopSignals> {
    use anyhow::Context;
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGUSR1};
    use std::sync::atomic::Ordering;
    let signals = pipeline::clock::StopSignals::default();
    for signal in [SIGINT, SIGTERM, SIGHUP] {
        let count = signals.count.clone();
        // SAFETY: the action only adds to an atomic, which is async-signal-safe.
        unsafe {
            signal_hook::low_level::register(signal, move || {
                count.fetch_add(1, Ordering::SeqCst);
            })
        }
        .with_context(|| format!("cannot install a handler for signal {signal}"))?;
    }
    signal_hook::flag::register(SIGUSR1, signals.emergency.clone())
        .context("cannot install a handler for SIGUSR1")?;
    Ok(signals)
}

/// `--duration`, when given, must be a positive finite number of seconds.
pub fn check_duration(duration: Option<f64>) -> anyhow::Result<()> {
    if let Some(duration) = duration
        && !(duration.is_finite() && duration > 0.0)
    {
        anyhow::bail!("--duration {duration} is out of range: expected a positive number");
    }
    Ok(())
}

/// `--input-timeout` must be a positive finite number of seconds.
pub fn check_input_timeout(timeout_s: f64) -> anyhow::Result<()> {
    anyhow::ensure!(
        timeout_s.is_finite() && timeout_s > 0.0,
        "--input-timeout {timeout_s} is out of range: expected a positive number of seconds"
    );
    Ok(())
}

/// The `--config` option every command shares.
#[derive(Debug, Args)]
pub struct ConfigArg {
    /// Platform, controller and washout TOML; the built-in reference hexapod when absent.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl ConfigArg {
    pub fn load(&self) -> anyhow::Result<LoadedConfig> {
        pipeline::config::load(self.config.as_deref())
    }

    /// The config for a look at the geometry alone: the checks of the driver
    /// settings against it are printed on stderr as warnings.
    pub fn load_geometry(&self) -> anyhow::Result<LoadedConfig> {
        let (loaded, warnings) = pipeline::config::load_geometry(self.config.as_deref())?;
        for warning in warnings {
            eprintln!("warning: {warning}");
        }
        Ok(loaded)
    }

    /// The config with `cueing`'s algorithm, when given, instead of its own.
    pub fn load_with(&self, cueing: &CueingArg) -> anyhow::Result<LoadedConfig> {
        let mut loaded = self.load()?;
        loaded.override_algorithm(cueing.cueing);
        Ok(loaded)
    }
}

/// The `--cueing` option of the commands that cue.
#[derive(Debug, Args)]
pub struct CueingArg {
    /// Cueing algorithm, `classical` or `mpc`; overrides the config's
    /// `[cueing] algorithm`.
    #[arg(long, value_name = "ALGORITHM")]
    pub cueing: Option<cueing::Algorithm>,
}

/// The `--log FILE` option of the commands that run the pipeline.
#[derive(Debug, Args)]
pub struct LogArg {
    /// Record every message of the run to FILE (a motioncue run log), for
    /// `replay`, `export` and `plot`.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Let `--log` replace an existing file.
    #[arg(long, requires = "log")]
    pub overwrite: bool,
}

impl LogArg {
    /// The log asked for, created with `header`.
    pub fn create(
        &self,
        header: &pipeline::run_log::RunHeader,
    ) -> anyhow::Result<Option<pipeline::run_log::RunLog>> {
        pipeline::run_log::RunLog::create(self.log.as_deref(), header, self.overwrite)
    }
}

/// Reads a run log; says on stderr when only its first frames could be read.
pub fn read_log(path: &std::path::Path) -> anyhow::Result<pipeline::run_log::LoadedLog> {
    let log = pipeline::run_log::LoadedLog::read(path)?;
    if let Some(reason) = &log.stopped_early {
        eprintln!(
            "warning: log {}: {reason}; using the {} frames before it",
            path.display(),
            log.frames.len()
        );
    }
    Ok(log)
}

/// The `--dashboard [ADDR]` option of the commands that run live.
#[derive(Debug, Args)]
pub struct DashboardArg {
    /// Serve a live view of the run in the browser at ADDR (PORT or HOST:PORT;
    /// 127.0.0.1:8080 when no ADDR is given, port 0 for any free one). Give
    /// it after any LOG, or as `--dashboard=ADDR` (docs/dashboard.md).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8080",
          value_parser = crate::sources::parse_address)]
    pub dashboard: Option<std::net::SocketAddr>,
}

impl DashboardArg {
    /// Starts the dashboard asked for, and says on `out` where to open it and
    /// the controls' token (with `controls`); returns it and the loop's end of
    /// the frame hand-over.
    pub fn start(
        &self,
        description: impl FnOnce() -> dashboard::RunDescription,
        controls: Option<dashboard::Controls>,
        tuning: Option<dashboard::Tuning>,
        out: &mut impl std::io::Write,
    ) -> anyhow::Result<Option<(dashboard::Dashboard, dashboard::FrameWriter)>> {
        let Some(address) = self.dashboard else {
            return Ok(None);
        };
        start_dashboard(address, description(), controls, None, tuning, out).map(Some)
    }

    /// With a dashboard asked for: the gain controls of the running cueing
    /// (the washout's or the MPC's), `pipeline` taking their changes; saving
    /// writes to `config`'s file.
    fn tuning(
        &self,
        pipeline: &mut impl Lockstep,
        config: &ConfigArg,
    ) -> Option<dashboard::Tuning> {
        self.dashboard?;
        let base = pipeline.cueing().retune_base();
        let (mailbox, receiver) = pipeline::retune::gains_mailbox();
        pipeline.take_gains_from(receiver);
        Some(dashboard::Tuning {
            base,
            config_path: config.config.clone(),
            mailbox,
        })
    }
}

impl DashboardArg {
    /// With a dashboard asked for, a live run's controls: its emergency park
    /// acts on `signals`, its park and engage on an operator's hold that
    /// `pipeline` takes.
    fn controls(
        &self,
        pipeline: &mut impl Lockstep,
        signals: &pipeline::clock::StopSignals,
    ) -> Option<dashboard::Controls> {
        self.dashboard?;
        let hold = pipeline::clock::OperatorHold::default();
        pipeline.take_hold_from(hold.clone());
        Some(dashboard::Controls {
            signals: signals.clone(),
            hold,
        })
    }

    /// For a live one-process run (`fly --realtime`, `listen`): the dashboard
    /// asked for and its feed, with the controls acting on `signals` and on
    /// `pipeline`'s hold, and the gain controls on its washout, saved to
    /// `config`'s file.
    pub fn start_live(
        &self,
        description: impl FnOnce() -> dashboard::RunDescription,
        pipeline: &mut impl Lockstep,
        signals: &pipeline::clock::StopSignals,
        config: &ConfigArg,
        out: &mut impl std::io::Write,
    ) -> anyhow::Result<(
        Option<dashboard::Dashboard>,
        Option<dashboard::LockstepFeed>,
    )> {
        let tuning = self.tuning(pipeline, config);
        let controls = self.controls(pipeline, signals);
        self.start_lockstep(description, pipeline, controls, tuning, out)
    }

    /// For a one-process run (`fly`, `listen`, `replay`): the dashboard asked
    /// for, and the feed its loop writes; `controls` from
    /// [`DashboardArg::controls`], the gain controls on `tuning`
    /// ([`DashboardArg::tuning`]).
    pub fn start_lockstep(
        &self,
        description: impl FnOnce() -> dashboard::RunDescription,
        pipeline: &impl Lockstep,
        controls: Option<dashboard::Controls>,
        tuning: Option<dashboard::Tuning>,
        out: &mut impl std::io::Write,
    ) -> anyhow::Result<(
        Option<dashboard::Dashboard>,
        Option<dashboard::LockstepFeed>,
    )> {
        let hold = controls.as_ref().map(|controls| controls.hold.clone());
        Ok(match self.start(description, controls, tuning, out)? {
            Some((server, writer)) => (
                Some(server),
                Some(dashboard::LockstepFeed::new(
                    writer,
                    pipeline.cueing().dt_s(),
                    hold,
                )),
            ),
            None => (None, None),
        })
    }
}

/// Starts a dashboard at `address`, and says on `out` where to open it and
/// the controls' token; returns it and the writer's end of the frame hand-over.
pub fn start_dashboard(
    address: std::net::SocketAddr,
    description: dashboard::RunDescription,
    controls: Option<dashboard::Controls>,
    playback: Option<std::sync::mpsc::Sender<dashboard::PlaybackRequest>>,
    tuning: Option<dashboard::Tuning>,
    out: &mut impl std::io::Write,
) -> anyhow::Result<(dashboard::Dashboard, dashboard::FrameWriter)> {
    let (writer, frames) = dashboard::frame_channel();
    let server = dashboard::Dashboard::start(dashboard::ServerOptions {
        address,
        description,
        frames,
        controls,
        playback,
        tuning,
    })?;
    writeln!(out, "{}", server.announcement())?;
    out.flush()?;
    Ok((server, writer))
}
