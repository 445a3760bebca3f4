//! What `fly` and `listen` drive on the control clock: on a force-driven rig the
//! paper's controller and the simulated plant, with the run log and the
//! dashboard's feed; on any other rig cueing and the simulated position-driven
//! base (docs/platform.md, "Which rigs use which path").

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use cueing::AircraftInput;
use ipc::{AircraftMotion, InputStatus};
use pipeline::LoadedConfig;
use pipeline::clock::Stop;
use pipeline::lockstep::{Lockstep, Pipeline};
use pipeline::position_lockstep::PositionPipeline;
use pipeline::run_log::RunLog;
use report::flight::{InputCounts, Recorder, RunInfo, print_summary};

/// A pipeline on the control clock and what it records.
pub trait LockstepRun {
    type Pipeline: Lockstep;
    fn pipeline(&mut self) -> &mut Self::Pipeline;
    /// Aircraft motion the pipeline takes up on the tick at `time_s`.
    fn aircraft(&mut self, time_s: f64, motion: &AircraftMotion) -> anyhow::Result<()>;
    /// One control tick.
    fn tick(&mut self, input: TickInput<'_>) -> anyhow::Result<()>;
    /// The recorder, the pipeline and the run log, at the run's end.
    fn into_parts(self) -> (Recorder, Self::Pipeline, Option<RunLog>);

    /// Writes the outputs and the summary to `out_dir`, prints the summary, and
    /// finishes the run log.
    fn finish(
        self,
        run: &RunInfo<'_>,
        input: Option<InputCounts>,
        out_dir: &Path,
        out: &mut impl Write,
    ) -> anyhow::Result<()>
    where
        Self: Sized,
    {
        let (recorder, pipeline, log) = self.into_parts();
        let summary = recorder.finish(&pipeline, run, input)?;
        print_summary(out, &summary, out_dir)?;
        if let Some(log) = log {
            writeln!(out, "logged {}", log.finish()?.display())?;
        }
        Ok(())
    }
}

/// What one control tick takes.
pub struct TickInput<'a> {
    pub aircraft: &'a AircraftInput,
    /// Accepted and dropped samples so far, for the run log.
    pub counts: [u64; 2],
    /// The input's counters, for the dashboard.
    pub input_status: Option<&'a InputStatus>,
    pub stop: Stop,
}

/// The paper's controller and the simulated plant, with the run log and the
/// dashboard's feed.
pub struct ForceRun {
    pub pipeline: Pipeline,
    pub recorder: Recorder,
    pub log: Option<RunLog>,
    pub feed: Option<dashboard::LockstepFeed>,
    pub started: Instant,
}

impl LockstepRun for ForceRun {
    type Pipeline = Pipeline;
    fn pipeline(&mut self) -> &mut Pipeline {
        &mut self.pipeline
    }
    fn aircraft(&mut self, time_s: f64, motion: &AircraftMotion) -> anyhow::Result<()> {
        self.recorder.aircraft(motion);
        if let Some(log) = self.log.as_mut() {
            log.aircraft(time_s, motion)?;
        }
        Ok(())
    }
    fn tick(&mut self, input: TickInput<'_>) -> anyhow::Result<()> {
        let time_s = self.pipeline.time_s();
        let tick = self.pipeline.tick(input.aircraft)?;
        if let Some(log) = self.log.as_mut() {
            log.tick(time_s, &tick, input.counts)?;
        }
        if let Some(feed) = self.feed.as_mut() {
            let context = dashboard::TickContext {
                input_status: input.input_status,
                stop: input.stop,
                started: self.started,
            };
            feed.tick(&tick, context);
        }
        if let Some((_, record)) = tick.stepped {
            self.recorder.platform(record);
        }
        Ok(())
    }
    fn into_parts(self) -> (Recorder, Pipeline, Option<RunLog>) {
        (self.recorder, self.pipeline, self.log)
    }
}

/// Cueing and the simulated position-driven base, with the dashboard's feed.
pub struct PositionRun {
    pub pipeline: PositionPipeline,
    pub recorder: Recorder,
    pub feed: Option<dashboard::LockstepFeed>,
    pub started: Instant,
    /// The rig, for the page's drawing of it.
    pub model: platform::PlatformModel,
}

impl LockstepRun for PositionRun {
    type Pipeline = PositionPipeline;
    fn pipeline(&mut self) -> &mut PositionPipeline {
        &mut self.pipeline
    }
    fn aircraft(&mut self, _time_s: f64, motion: &AircraftMotion) -> anyhow::Result<()> {
        self.recorder.aircraft(motion);
        Ok(())
    }
    fn tick(&mut self, input: TickInput<'_>) -> anyhow::Result<()> {
        let tick = self.pipeline.tick(input.aircraft)?;
        if let Some(record) = tick.stepped {
            self.recorder.position(record);
        }
        if let Some(feed) = self.feed.as_mut() {
            let context = dashboard::TickContext {
                input_status: input.input_status,
                stop: input.stop,
                started: self.started,
            };
            feed.position_tick(&tick, input.aircraft, &self.model, context);
        }
        Ok(())
    }
    fn into_parts(self) -> (Recorder, PositionPipeline, Option<RunLog>) {
        (self.recorder, self.pipeline, None)
    }
}

/// On a position-driven rig, an error naming `--log` when given: run logs
/// carry the force controller's messages, which the position path has none
/// of. `command` is `fly` or `listen`.
pub fn refuse_force_only_flags(
    command: &str,
    loaded: &LoadedConfig,
    log: bool,
) -> anyhow::Result<()> {
    if loaded.model.is_force_driven() {
        return Ok(());
    }
    let reason = match loaded.model.missing_force_data() {
        _ if loaded.model.crank_arms().is_some() => "it has crank arms".to_string(),
        Some(missing) => format!("its config has no `{}`", missing.key()),
        None => "it is not force-driven".to_string(),
    };
    let refuse = |flag: &str, why: &str| {
        anyhow::anyhow!(
            "{flag}: {} is position-driven ({reason}), so `{command}` runs it on a simulated position-driven base, and {why}",
            loaded.model.name()
        )
    };
    if log {
        return Err(refuse(
            "--log",
            "run logs record the force controller's messages, which this path has none of (leave out --log; the run's CSV files and summary.json are written to --out)",
        ));
    }
    Ok(())
}
