//! Per-axis soft limits on a reference pose, and the pose-box check the
//! command envelope uses.
//!
//! Each pose axis passes through a soft limiter: unchanged up to `knee` times its
//! limit, then bent by a tanh so it approaches the limit and never reaches it. The
//! limiter is twice continuously differentiable, and the velocity and acceleration
//! go through it by the chain rule, so a continuous washout output stays
//! continuous in position, velocity and acceleration. The legs' own limits, which
//! bind on combinations of axes, are [`crate::leg_limits`]'.

use platform::{PlatformModel, Pose, pose_grid};

use platform::ConfigError;

use crate::config::WorkspaceConfig;

/// A value and its first two time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion1 {
    pub value: f64,
    pub rate: f64,
    pub acceleration: f64,
}

/// One axis's soft limit: identity inside `knee * limit`, a tanh beyond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftLimit {
    limit: f64,
    knee: f64,
}

impl SoftLimit {
    pub fn new(limit: f64, knee: f64) -> Self {
        Self { limit, knee }
    }

    /// The limited value, rate and acceleration: `y = g(u)`, `y' = g'(u) u'`,
    /// `y'' = g'(u) u'' + g''(u) u'^2`.
    pub fn apply(&self, input: &Motion1) -> Motion1 {
        let linear = self.knee * self.limit;
        let magnitude = input.value.abs();
        if magnitude <= linear {
            return *input;
        }
        let band = self.limit - linear;
        let sign = input.value.signum();
        let t = ((magnitude - linear) / band).tanh();
        let slope = 1.0 - t * t;
        let curvature = -2.0 * t * slope / band * sign;
        Motion1 {
            value: sign * (linear + band * t),
            rate: slope * input.rate,
            acceleration: slope * input.acceleration + curvature * input.rate * input.rate,
        }
    }
}

/// The six per-axis soft limits.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisLimiter {
    axes: [SoftLimit; 6],
}

impl AxisLimiter {
    pub fn new(config: &WorkspaceConfig) -> Self {
        Self {
            axes: config
                .axis_limits()
                .map(|limit| SoftLimit::new(limit, config.knee)),
        }
    }

    /// Limits a pose with its rate and acceleration, axis by axis.
    pub fn apply(&self, motion: &[Motion1; 6]) -> [Motion1; 6] {
        std::array::from_fn(|axis| self.axes[axis].apply(&motion[axis]))
    }
}

const POSE_AXES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// `[x 0.100, y 0.000, ...]`.
fn pose_text(pose: &Pose) -> String {
    let described: Vec<String> = POSE_AXES
        .iter()
        .zip(pose.iter())
        .map(|(name, value)| format!("{name} {value:.3}"))
        .collect();
    format!("[{}]", described.join(", "))
}

/// Every pose of a 5^6 grid over the box `[-half_widths, half_widths]` (x, y, z,
/// roll, pitch, yaw) must keep all legs `margin_m` inside the stroke; `key` names
/// the config table in the error. On a crank-arm rig every rod must close and
/// every arm stay within its angle limits instead (`margin_m` is for legs).
pub fn check_pose_box(
    model: &PlatformModel,
    half_widths: &[f64; 6],
    margin_m: f64,
    key: &str,
) -> Result<(), ConfigError> {
    if model.crank_arms().is_some() {
        for pose in pose_grid(half_widths) {
            if let Err(error) = model.arm_angles(&pose) {
                return Err(ConfigError::Inconsistent {
                    key: key.into(),
                    reason: format!("at the pose {} {error}; shrink {key}", pose_text(&pose)),
                });
            }
        }
        return Ok(());
    }
    let [min_m, max_m] = model.stroke_m();
    let mut worst: Option<(f64, Pose, usize, f64)> = None;
    for pose in pose_grid(half_widths) {
        let lengths = model.legs(&pose).lengths_m;
        for (leg, &length) in lengths.iter().enumerate() {
            let spare = (length - min_m).min(max_m - length);
            if spare < margin_m && worst.is_none_or(|(least, ..)| spare < least) {
                worst = Some((spare, pose, leg, length));
            }
        }
    }
    match worst {
        None => Ok(()),
        Some((spare, pose, leg, length)) => Err(ConfigError::Inconsistent {
            key: key.into(),
            reason: format!(
                "at the pose {} leg {} is {length:.4} m, {spare:.4} m from its stroke end [{min_m}, {max_m}] m, less than the {margin_m} m margin; shrink {key}",
                pose_text(&pose),
                leg + 1
            ),
        }),
    }
}
