//! `motioncue dashboard LOG`: a run log played back at real speed through the
//! same page, with pause and seek.

use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use ipc::recording::Frame as LogFrame;
use ipc::{AircraftMotion, Telemetry, seconds_from_nanos};
use pipeline::clock::StopSignals;
use pipeline::input::cue_input;
use pipeline::run_log::LoadedLog;

use crate::feed::{FRAME_RATE_HZ, FrameWriter, Perception};
use crate::frame::{Frame, InputState, Motion};
use crate::serve_feed::apply_telemetry;
use crate::server::PlaybackRequest;

/// A log's telemetry and aircraft motion, each with the run time it was used at (s).
pub struct Recorded {
    telemetry: Vec<(f64, Telemetry)>,
    motions: Vec<(f64, AircraftMotion)>,
}

impl Recorded {
    pub fn of(log: &LoadedLog) -> anyhow::Result<Self> {
        let mut telemetry = Vec::new();
        let mut motions = Vec::new();
        for (at_ns, frame) in &log.frames {
            let at_s = seconds_from_nanos(*at_ns);
            match frame {
                LogFrame::Telemetry(sample) => telemetry.push((at_s, *sample)),
                LogFrame::AircraftMotion(motion) => motions.push((at_s, *motion)),
                _ => {}
            }
        }
        anyhow::ensure!(
            !telemetry.is_empty(),
            "the log holds no telemetry to play back"
        );
        Ok(Self { telemetry, motions })
    }

    /// The run time of the last telemetry (s).
    pub fn duration_s(&self) -> f64 {
        self.telemetry.last().map_or(0.0, |(at_s, _)| *at_s)
    }

    /// The newest entry at or before `time_s`.
    fn at<M>(samples: &[(f64, M)], time_s: f64) -> Option<&M> {
        let after = samples.partition_point(|(at_s, _)| *at_s <= time_s);
        after.checked_sub(1).map(|index| &samples[index].1)
    }

    /// The frame at `time_s`, the aircraft's perception stepped by `perception`.
    fn frame(&self, time_s: f64, perception: &mut Perception, paused: bool) -> Frame {
        let mut frame = Frame {
            time_s,
            paused: Some(paused),
            real_time_factor: Some(if paused { 0.0 } else { 1.0 }),
            ..Frame::default()
        };
        if let Some(telemetry) = Self::at(&self.telemetry, time_s) {
            apply_telemetry(&mut frame, telemetry, false);
        }
        if let Some(motion) = Self::at(&self.motions, time_s) {
            let aircraft = Motion::from(cue_input(motion));
            frame.aircraft = aircraft;
            frame.input = InputState::Running;
            if !paused {
                frame.perceived_aircraft = perception.step_one(&aircraft);
            }
        }
        frame
    }
}

/// Plays `recorded` back at real speed from the start, taking pause, play and
/// seek requests, until `stop` (Ctrl-C). At the end it waits, paused.
pub fn play(
    recorded: &Recorded,
    mut writer: FrameWriter,
    requests: Receiver<PlaybackRequest>,
    stop: &StopSignals,
) {
    let period = Duration::from_secs_f64(1.0 / FRAME_RATE_HZ);
    let dt_s = period.as_secs_f64();
    let mut perception = Perception::new(dt_s);
    let mut time_s = 0.0;
    let mut paused = false;
    let mut next = Instant::now();
    while !stop.any() {
        while let Ok(request) = requests.try_recv() {
            match request {
                PlaybackRequest::Pause => paused = true,
                PlaybackRequest::Play => paused = false,
                PlaybackRequest::Seek { time_s: to_s } => {
                    time_s = to_s.clamp(0.0, recorded.duration_s());
                    perception = Perception::new(dt_s);
                }
            }
        }
        if time_s >= recorded.duration_s() {
            paused = true;
        }
        writer.write(recorded.frame(time_s, &mut perception, paused));
        if !paused {
            time_s = (time_s + dt_s).min(recorded.duration_s());
        }
        next += period;
        match next.checked_duration_since(Instant::now()) {
            Some(wait) => std::thread::sleep(wait),
            None => next = Instant::now(),
        }
    }
}
