//! Holding the platform through a pause or a gap in the input, then blending back.
//!
//! A paused simulator sends frozen motion, or nothing. Cueing frozen motion keeps
//! a sustained acceleration tilted in for as long as the pause lasts; cueing an
//! aircraft at rest instead jerks the platform the other way. So from the step
//! the input pauses or stops, the washout's output is replaced by a held
//! trajectory, per pose axis (Euler coordinates, before the workspace limiter):
//!
//! 1. it brakes to a stop near where it is, starting from the reference's pose,
//!    rate and acceleration: a third-order critically damped follower (triple pole
//!    at `-stop_frequency_rad_s`) aimed at `x + v / w`, about where it comes to
//!    rest;
//! 2. after `hold_s` it goes to neutral along the same kind of follower, at
//!    `neutral_frequency_rad_s`;
//! 3. when running input returns, the reference blends from the held trajectory
//!    into the washout's over `resume_s`, with the quintic smoothstep
//!    `b(s) = 10 s^3 - 15 s^4 + 6 s^5`, whose first two derivatives vanish at both
//!    ends.
//!
//! A third-order follower starts with the acceleration it is given and changes it
//! continuously; the blend adds no acceleration at its ends. So neither a pause
//! nor a resume steps the reference's acceleration. The held trajectory passes
//! through the workspace limiter like the washout's, so it stays inside the box.

use serde::{Deserialize, Serialize};

use crate::filters::StateSpace;
use crate::workspace::Motion1;
use nalgebra::{SMatrix, SVector};

/// The `[washout.hold]` table: what a pause or an input gap does to the platform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoldConfig {
    /// How long the platform holds still before it goes to neutral (s).
    pub hold_s: f64,
    /// Bandwidth of the stop at the start of a hold (rad/s): the triple pole of
    /// the follower that brakes the reference.
    pub stop_frequency_rad_s: f64,
    /// Bandwidth of the move to neutral after `hold_s` (rad/s); it settles in
    /// about `6.3 / neutral_frequency_rad_s` seconds.
    pub neutral_frequency_rad_s: f64,
    /// Time over which the reference blends back into the washout when running
    /// input returns (s).
    pub resume_s: f64,
}

impl Default for HoldConfig {
    fn default() -> Self {
        Self {
            hold_s: 1.0,
            stop_frequency_rad_s: 6.0,
            neutral_frequency_rad_s: 2.5,
            resume_s: 2.0,
        }
    }
}

/// `w^3 / (s + w)^3` from target to position. States: position, rate, acceleration.
fn third_order_follower(natural_rad_s: f64, dt_s: f64) -> StateSpace<3> {
    let w = natural_rad_s;
    StateSpace::new(
        SMatrix::<f64, 3, 3>::new(
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            1.0,
            -w * w * w,
            -3.0 * w * w,
            -3.0 * w,
        ),
        SVector::<f64, 3>::new(0.0, 0.0, w * w * w),
        dt_s,
    )
}

/// The quintic smoothstep at `s` in `[0, 1]`, with its first and second
/// derivatives with respect to `s`.
fn smoothstep(s: f64) -> [f64; 3] {
    let s = s.clamp(0.0, 1.0);
    let s2 = s * s;
    [
        s2 * s * (10.0 - 15.0 * s + 6.0 * s2),
        30.0 * s2 * (1.0 - 2.0 * s + s2),
        60.0 * s * (1.0 - 3.0 * s + 2.0 * s2),
    ]
}

/// Where the hold is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// The washout's output passes through.
    Following,
    /// The held trajectory is the output.
    Holding,
    /// Blending from the held trajectory into the washout's, `elapsed_s` in.
    Resuming { elapsed_s: f64 },
}

/// The hold of the module docs, one per washout.
#[derive(Debug, Clone)]
pub(crate) struct InputHold {
    config: HoldConfig,
    dt_s: f64,
    stop: StateSpace<3>,
    to_neutral: StateSpace<3>,
    phase: Phase,
    /// Time since the hold began (s), counted on through a resume.
    held_for_s: f64,
    held: [Motion1; 6],
    stop_target: [f64; 6],
}

impl InputHold {
    pub(crate) fn new(config: &HoldConfig, dt_s: f64) -> Self {
        Self {
            config: *config,
            dt_s,
            stop: third_order_follower(config.stop_frequency_rad_s, dt_s),
            to_neutral: third_order_follower(config.neutral_frequency_rad_s, dt_s),
            phase: Phase::Following,
            held_for_s: 0.0,
            held: [Motion1::default(); 6],
            stop_target: [0.0; 6],
        }
    }

    /// Whether the output is the washout's alone.
    pub(crate) fn following(&self) -> bool {
        self.phase == Phase::Following
    }

    /// Holding at neutral: past `hold_s`, the held trajectory's values, rates and
    /// accelerations all within `tolerance` of zero.
    pub(crate) fn at_neutral(&self, tolerance: f64) -> bool {
        self.phase == Phase::Holding
            && self.held_for_s >= self.config.hold_s
            && self.held.iter().all(|motion| {
                [motion.value, motion.rate, motion.acceleration]
                    .iter()
                    .all(|value| value.abs() <= tolerance)
            })
    }

    /// This step's reference from the washout's `washout` (its output from its
    /// current states); `hold` when the input is paused or lost. Then advances.
    pub(crate) fn step(&mut self, washout: &[Motion1; 6], hold: bool) -> [Motion1; 6] {
        let output = match (self.phase, hold) {
            (Phase::Following, false) => *washout,
            (Phase::Following, true) => self.start(washout),
            (Phase::Resuming { elapsed_s }, true) => {
                let blended = self.blend(washout, elapsed_s);
                self.start(&blended)
            }
            (Phase::Holding, true) => self.held,
            (Phase::Holding, false) => {
                self.phase = Phase::Resuming { elapsed_s: 0.0 };
                self.held
            }
            (Phase::Resuming { elapsed_s }, false) => self.blend(washout, elapsed_s),
        };
        self.advance();
        output
    }

    /// Holds from `from`, the reference this step would have had.
    fn start(&mut self, from: &[Motion1; 6]) -> [Motion1; 6] {
        let w = self.config.stop_frequency_rad_s;
        self.phase = Phase::Holding;
        self.held_for_s = 0.0;
        self.held = *from;
        self.stop_target = std::array::from_fn(|axis| from[axis].value + from[axis].rate / w);
        self.held
    }

    /// `(1 - b) held + b washout`, with rate and acceleration by the product rule.
    fn blend(&self, washout: &[Motion1; 6], elapsed_s: f64) -> [Motion1; 6] {
        let duration = self.config.resume_s;
        let [b, db, ddb] = smoothstep(elapsed_s / duration);
        let (db, ddb) = (db / duration, ddb / (duration * duration));
        std::array::from_fn(|axis| {
            let (h, w) = (self.held[axis], washout[axis]);
            Motion1 {
                value: (1.0 - b) * h.value + b * w.value,
                rate: (1.0 - b) * h.rate + b * w.rate + db * (w.value - h.value),
                acceleration: (1.0 - b) * h.acceleration
                    + b * w.acceleration
                    + 2.0 * db * (w.rate - h.rate)
                    + ddb * (w.value - h.value),
            }
        })
    }

    fn advance(&mut self) {
        if self.phase == Phase::Following {
            return;
        }
        let to_neutral = self.held_for_s >= self.config.hold_s;
        let follower = if to_neutral {
            &mut self.to_neutral
        } else {
            &mut self.stop
        };
        for (axis, motion) in self.held.iter_mut().enumerate() {
            follower.set_state(SVector::<f64, 3>::new(
                motion.value,
                motion.rate,
                motion.acceleration,
            ));
            follower.step(if to_neutral {
                0.0
            } else {
                self.stop_target[axis]
            });
            let state = follower.state();
            *motion = Motion1 {
                value: state[0],
                rate: state[1],
                acceleration: state[2],
            };
        }
        self.held_for_s += self.dt_s;
        if let Phase::Resuming { elapsed_s } = &mut self.phase {
            *elapsed_s += self.dt_s;
            if *elapsed_s >= self.config.resume_s - 1e-9 {
                self.phase = Phase::Following;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smoothstep_is_flat_at_both_ends() {
        assert_eq!(smoothstep(0.0), [0.0, 0.0, 0.0]);
        let [b, db, ddb] = smoothstep(1.0);
        assert!((b - 1.0).abs() < 1e-12 && db.abs() < 1e-12 && ddb.abs() < 1e-12);
        // Its derivatives are the derivatives of its value.
        let h = 1e-6;
        for s in [0.2, 0.5, 0.8] {
            let numeric = (smoothstep(s + h)[0] - smoothstep(s - h)[0]) / (2.0 * h);
            assert!((numeric - smoothstep(s)[1]).abs() < 1e-6);
            let numeric = (smoothstep(s + h)[1] - smoothstep(s - h)[1]) / (2.0 * h);
            assert!((numeric - smoothstep(s)[2]).abs() < 1e-5);
        }
    }

    #[test]
    fn a_follower_settles_on_its_target() {
        let mut follower = third_order_follower(6.0, 0.01);
        for _ in 0..300 {
            follower.step(0.1);
        }
        assert!((follower.state()[0] - 0.1).abs() < 1e-6);
        assert!(follower.state()[1].abs() < 1e-5);
    }
}
