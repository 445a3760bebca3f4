//! The gain controls (the classical washout's or the MPC's): a change from
//! the page, checked as the config loader checks it and sent to the cueing
//! stage's mailbox, and the gains saved back to the run's config file.

use std::path::PathBuf;

use axum::http::StatusCode;
use cueing::{Algorithm, CueingGains, MpcGains, RetuneBase, WashoutGains};
use pipeline::retune::GainsSender;
use serde::Serialize;

/// What the gain controls act on.
pub struct Tuning {
    /// The running cueing's configs: the gains' base.
    pub base: RetuneBase,
    /// The config file the run read, where gains are saved; `None` when the
    /// config came from no file (the built-in one, or a log's).
    pub config_path: Option<PathBuf>,
    /// Where changes go: the cueing stage polls it.
    pub mailbox: GainsSender,
}

/// The gains as the page last set them.
pub(crate) struct TuningState {
    tuning: Tuning,
    gains: CueingGains,
}

/// What `GET /gains` and a gain request get back.
#[derive(Debug, Serialize)]
pub(crate) struct GainsReply {
    pub command: &'static str,
    /// `"classical"` or `"mpc"`: whose gains `gains` are.
    pub algorithm: &'static str,
    pub accepted: bool,
    pub message: String,
    /// The gains last sent to the cueing stage (frames carry the ones in force).
    pub gains: CueingGains,
    /// Where saving writes, if anywhere.
    pub config_file: Option<String>,
}

impl TuningState {
    pub(crate) fn new(tuning: Tuning) -> Self {
        let gains = tuning.base.gains();
        Self { tuning, gains }
    }

    pub(crate) fn reply(
        &self,
        command: &'static str,
        accepted: bool,
        message: String,
    ) -> GainsReply {
        GainsReply {
            command,
            algorithm: self.tuning.base.algorithm().name(),
            accepted,
            message,
            gains: self.gains,
            config_file: self
                .tuning
                .config_path
                .as_ref()
                .map(|path| path.display().to_string()),
        }
    }

    /// A change: `body` is the JSON of [`WashoutGains`] or [`MpcGains`]
    /// (whichever algorithm runs), every gain given.
    pub(crate) fn apply(&mut self, body: &str) -> (StatusCode, GainsReply) {
        let parsed = match self.tuning.base.algorithm() {
            Algorithm::Classical => {
                serde_json::from_str::<WashoutGains>(body).map(CueingGains::Classical)
            }
            Algorithm::Mpc => serde_json::from_str::<MpcGains>(body).map(CueingGains::Mpc),
        };
        let gains = match parsed {
            Ok(gains) => gains,
            Err(error) => {
                let message = format!(
                    "dashboard: gains refused: {error}: expected {}",
                    serde_json::to_string(&self.gains).unwrap_or_default()
                );
                return (StatusCode::BAD_REQUEST, self.reply("gains", false, message));
            }
        };
        match self.tuning.base.retune(&gains) {
            Ok(retune) => {
                self.tuning.mailbox.send(retune);
                self.gains = gains;
                let message = match gains {
                    CueingGains::Classical(_) => format!(
                        "gains sent: the washout cross-fades to them over {} s",
                        cueing::RETUNE_FADE_S
                    ),
                    CueingGains::Mpc(_) => {
                        "gains sent: the MPC plans with them from its next step".to_string()
                    }
                };
                (StatusCode::OK, self.reply("gains", true, message))
            }
            Err(error) => (
                StatusCode::UNPROCESSABLE_ENTITY,
                self.reply("gains", false, format!("dashboard: gains refused: {error}")),
            ),
        }
    }

    /// Writes the gains into the run's config file.
    pub(crate) fn save(&self) -> (StatusCode, GainsReply) {
        let Some(path) = &self.tuning.config_path else {
            let message = "dashboard: not saved: this run's config came from no file \
                           (give one with --config to save gains into it)"
                .to_string();
            return (
                StatusCode::CONFLICT,
                self.reply("save-gains", false, message),
            );
        };
        match pipeline::config::save_gains(path, &self.gains) {
            Ok(keys) if keys.is_empty() => {
                let message = format!("{} already has these gains", path.display());
                (StatusCode::OK, self.reply("save-gains", true, message))
            }
            Ok(keys) => {
                let message = format!("saved {} into {}", keys.join(", "), path.display());
                (StatusCode::OK, self.reply("save-gains", true, message))
            }
            Err(error) => (
                StatusCode::INTERNAL_SERVER_ERROR,
                self.reply(
                    "save-gains",
                    false,
                    format!("dashboard: not saved: {error:#}"),
                ),
            ),
        }
    }
}
