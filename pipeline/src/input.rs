//! The one rule for stale input: the newest message of a kind, when it came,
//! and whether it is still fresh.

use cueing::{AircraftInput, CueInput};
use ipc::AircraftMotion;

/// The newest message of one kind and the time it arrived (s).
#[derive(Debug, Clone, Copy)]
pub struct Latest<M> {
    newest: Option<(M, f64)>,
    /// Updates without a message since the newest came.
    empty_updates: u32,
}

impl<M> Default for Latest<M> {
    fn default() -> Self {
        Self {
            newest: None,
            empty_updates: 0,
        }
    }
}

impl<M: Copy> Latest<M> {
    /// Takes `message` as the newest when there is one; returns it.
    pub fn update(&mut self, message: Option<M>, now_s: f64) -> Option<M> {
        match message {
            Some(message) => {
                self.newest = Some((message, now_s));
                self.empty_updates = 0;
            }
            None => self.empty_updates = self.empty_updates.saturating_add(1),
        }
        message
    }

    /// The newest message, however old.
    pub fn get(&self) -> Option<&M> {
        self.newest.as_ref().map(|(message, _)| message)
    }

    /// The newest message unless it is older than `timeout_s` (never, when `None`).
    pub fn fresh(&self, now_s: f64, timeout_s: Option<f64>) -> Option<&M> {
        self.newest
            .as_ref()
            .filter(|(_, at_s)| timeout_s.is_none_or(|timeout_s| now_s - at_s <= timeout_s))
            .map(|(message, _)| message)
    }

    /// A message came once and none for longer than `timeout_s` since.
    pub fn stale(&self, now_s: f64, timeout_s: f64) -> bool {
        self.newest.is_some() && self.fresh(now_s, Some(timeout_s)).is_none()
    }

    /// [`Self::stale`], and no message over the last `updates` updates either:
    /// a stage that was itself held up (a loaded machine) looks again before it
    /// calls its peer silent.
    pub fn silent(&self, now_s: f64, timeout_s: f64, updates: u32) -> bool {
        self.stale(now_s, timeout_s) && self.empty_updates >= updates
    }
}

/// What the washout takes from an aircraft-motion message.
pub fn cue_input(motion: &AircraftMotion) -> CueInput {
    CueInput {
        specific_force_mps2: motion.specific_force_body_mps2,
        angular_velocity_rad_s: motion.angular_velocity_body_rad_s,
    }
}

/// The washout's input at `now_s` from the newest aircraft motion: lost when
/// there is none or it is older than `timeout_s` (never, when `None`), paused
/// when its source says so, else running.
pub fn aircraft_input(
    latest: &Latest<AircraftMotion>,
    now_s: f64,
    timeout_s: Option<f64>,
) -> AircraftInput {
    match latest.fresh(now_s, timeout_s) {
        Some(motion) if motion.paused() => AircraftInput::Paused,
        Some(motion) => AircraftInput::Running(cue_input(motion)),
        None => AircraftInput::Lost,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silence_needs_the_timeout_and_enough_looks() {
        let mut latest = Latest::default();
        latest.update(Some(1u8), 0.0);
        // One look 0.2 s late, after a stall: stale, but not yet silent.
        latest.update(None, 0.2);
        assert!(latest.stale(0.2, 0.05));
        assert!(!latest.silent(0.2, 0.05, 20));
        for tick in 1..20 {
            latest.update(None, 0.2 + f64::from(tick) * 1e-3);
        }
        assert!(latest.silent(0.22, 0.05, 20));
        // A message resets both.
        latest.update(Some(2), 0.221);
        assert!(!latest.silent(0.3, 0.05, 20));
    }
}
