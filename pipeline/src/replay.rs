//! A run log's aircraft motion fed back through the lockstep pipeline, each
//! sample taken up on the tick it was taken up in the original run, with the new
//! actuator commands compared with the logged ones bit for bit.

use std::path::Path;

use ipc::recording::Frame;
use ipc::{ActuatorCommand, AircraftMotion, nanos_from_seconds, seconds_from_nanos};

use crate::config::LoadedConfig;
use crate::input::{Latest, aircraft_input};
use crate::lockstep::{Lockstep, Pipeline, Tick};
use crate::run_log::LoadedLog;

/// The same command to the bit: time, forces, saturation and status.
pub fn same_bits(a: &ActuatorCommand, b: &ActuatorCommand) -> bool {
    a.time_ns == b.time_ns
        && a.saturated_mask == b.saturated_mask
        && a.status == b.status
        && a.leg_force_n
            .iter()
            .zip(&b.leg_force_n)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A replay in progress.
pub struct Replay {
    pipeline: Pipeline,
    aircraft: Vec<(u64, AircraftMotion)>,
    next_motion: usize,
    logged: Vec<ActuatorCommand>,
    input_timeout_s: Option<f64>,
    latest: Latest<AircraftMotion>,
    ticks: u64,
    tick_index: u64,
    identical: u64,
    first_difference_s: Option<f64>,
}

impl Replay {
    /// A replay of `log` (read from `path`) on `config`: as many ticks as it
    /// logged commands, or up to its last aircraft motion when it logged none.
    pub fn new(log: &LoadedLog, config: &LoadedConfig, path: &Path) -> anyhow::Result<Self> {
        let aircraft: Vec<(u64, AircraftMotion)> = log
            .frames
            .iter()
            .filter_map(|(at_ns, frame)| match frame {
                Frame::AircraftMotion(motion) => Some((*at_ns, *motion)),
                _ => None,
            })
            .collect();
        let logged: Vec<ActuatorCommand> = log
            .frames
            .iter()
            .filter_map(|(_, frame)| match frame {
                Frame::ActuatorCommand(command) => Some(*command),
                _ => None,
            })
            .collect();
        let Some(&(last_ns, _)) = aircraft.last() else {
            anyhow::bail!("log {} has no aircraft motion to replay", path.display());
        };
        let ticks = if logged.is_empty() {
            (seconds_from_nanos(last_ns) / config.control_period_s()).floor() as u64 + 1
        } else {
            logged.len() as u64
        };
        Ok(Self {
            pipeline: Pipeline::new(config, log.header.scheme()?)?,
            aircraft,
            next_motion: 0,
            logged,
            input_timeout_s: log.header.input_timeout_s,
            latest: Latest::default(),
            ticks,
            tick_index: 0,
            identical: 0,
            first_difference_s: None,
        })
    }

    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// Ticks the replay runs.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    pub fn logged_commands(&self) -> u64 {
        self.logged.len() as u64
    }

    /// Commands identical to the logged ones so far.
    pub fn identical_commands(&self) -> u64 {
        self.identical
    }

    /// When the first command differed, if one did.
    pub fn first_difference_s(&self) -> Option<f64> {
        self.first_difference_s
    }

    /// The next tick, after `take_up` has seen each aircraft motion taken up on
    /// it; `None` once every tick has run.
    pub fn tick(
        &mut self,
        mut take_up: impl FnMut(f64, &AircraftMotion) -> anyhow::Result<()>,
    ) -> anyhow::Result<Option<Tick<'_>>> {
        if self.tick_index >= self.ticks {
            return Ok(None);
        }
        let time_s = self.pipeline.time_s();
        let time_ns = nanos_from_seconds(time_s);
        while let Some((at_ns, motion)) = self.aircraft.get(self.next_motion)
            && *at_ns <= time_ns
        {
            take_up(time_s, motion)?;
            self.latest.update(Some(*motion), time_s);
            self.next_motion += 1;
        }
        // The same rule as the run that made the log.
        let input = aircraft_input(&self.latest, time_s, self.input_timeout_s);
        let tick = self.pipeline.tick(&input)?;
        match self.logged.get(self.tick_index as usize) {
            Some(expected) if same_bits(expected, &tick.command) => self.identical += 1,
            Some(_) => {
                self.first_difference_s.get_or_insert(time_s);
            }
            None => {}
        }
        self.tick_index += 1;
        Ok(Some(tick))
    }
}
