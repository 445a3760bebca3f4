//! Fitting a rig from its geometry and actuator travel alone: the neutral
//! height that centres the actuators, the single-axis ranges and the largest
//! box of poses they reach (docs/platform.md, "Fitting a rig").

use crate::config::{ConfigError, PlatformConfig};
use crate::crank_arm::ROD_REACH_LIMIT;
use crate::kinematics::{KinematicsError, check_rotation};
use crate::model::{EulerSines, LegVector, PlatformModel, Pose};

/// Heights tried before refining (m), from 0.05 m to the longest reach.
const HEIGHT_STEPS: usize = 400;
/// Largest translation (m) and rotation (rad) a range is searched to.
pub const FIT_TRANSLATION_CAP_M: f64 = 2.0;
pub const FIT_ROTATION_CAP_RAD: f64 = 1.0;

/// What [`fit`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct RigFit {
    /// The neutral height that centres the actuators best (m).
    pub neutral_height_m: f64,
    /// The model at that height.
    pub model: PlatformModel,
    /// What it reaches from there.
    pub workspace: Workspace,
}

/// The poses a rig reaches from its neutral pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    /// The margin kept at each end of every actuator's travel, as a fraction of it.
    pub margin: f64,
    /// Per axis (x, y, z, roll, pitch, yaw) the reach alone along it, `[-, +]`
    /// as magnitudes (m, rad), with the margin kept.
    pub single_axis: [[f64; 2]; 6],
    /// Half-widths of the largest box, the shape of the smaller single-axis side
    /// of each axis, whose every pose of the 5^6 grid keeps the margin.
    pub box_half_widths: [f64; 6],
}

impl PlatformModel {
    /// Each actuator's position within its travel at `pose`: -1 at its lower end
    /// (shortest leg, smallest arm angle), +1 at its upper end. An error when the
    /// pose is insane or a rod cannot close.
    pub fn actuator_travel(&self, pose: &Pose) -> Result<LegVector, KinematicsError> {
        check_rotation(pose)?;
        match &self.crank_arms {
            None => {
                let [min_m, max_m] = self.stroke_m;
                let lengths = self.legs(pose).lengths_m;
                Ok(lengths.map(|length| (2.0 * length - min_m - max_m) / (max_m - min_m)))
            }
            Some(arms) => {
                let angles = self
                    .arm_kinematics(arms, pose, &EulerSines::of_pose(pose))?
                    .angles_rad;
                Ok(LegVector::from_fn(|index, _| {
                    let [min_rad, max_rad] = arms.arms[index].limits_rad;
                    (2.0 * angles[index] - min_rad - max_rad) / (max_rad - min_rad)
                }))
            }
        }
    }

    /// Whether every actuator at `pose` keeps `margin` of its travel free at
    /// both ends, and every crank rig's rod uses at most [`ROD_REACH_LIMIT`]
    /// of its reach.
    pub fn reaches_with_margin(&self, pose: &Pose, margin: f64) -> bool {
        let rods_within_reach = match &self.crank_arms {
            None => true,
            Some(arms) => {
                check_rotation(pose).is_ok()
                    && self
                        .arm_kinematics(arms, pose, &EulerSines::of_pose(pose))
                        .is_ok_and(|kinematics| kinematics.reach_used.amax() <= ROD_REACH_LIMIT)
            }
        };
        rods_within_reach
            && self
                .actuator_travel(pose)
                .is_ok_and(|travel| travel.amax() <= 1.0 - 2.0 * margin)
    }
}

/// Fits `config`'s rig, ignoring its neutral height: the height whose neutral
/// pose puts every actuator nearest the middle of its travel, then the reach
/// along each axis and the largest box, keeping `margin` (a fraction of each
/// actuator's travel, in [0, 0.4]) free at both ends.
pub fn fit(config: &PlatformConfig, margin: f64) -> Result<RigFit, ConfigError> {
    let margin = crate::config::check_range("--margin", margin, 0.0, 0.4)?;
    let spread_at = |height: f64| -> Option<(f64, PlatformModel)> {
        let mut trial = config.clone();
        trial.geometry.neutral_height_m = height;
        let model = trial.validate().ok()?;
        let travel = model.actuator_travel(&Pose::zeros()).ok()?;
        Some((travel.amax(), model))
    };
    let highest = highest_reach_m(config);
    let mut best: Option<(f64, f64)> = None;
    for step in 0..=HEIGHT_STEPS {
        let height = 0.05 + (highest - 0.05) * step as f64 / HEIGHT_STEPS as f64;
        if let Some((spread, _)) = spread_at(height)
            && best.is_none_or(|(least, _)| spread < least)
        {
            best = Some((spread, height));
        }
    }
    let Some((_, coarse)) = best else {
        return Err(ConfigError::Inconsistent {
            key: "geometry".into(),
            reason: format!(
                "no neutral height from 0.05 to {highest:.3} m puts every actuator inside its travel: the workspace is empty"
            ),
        });
    };
    // Golden-section refinement within one coarse step either side.
    let step = (highest - 0.05) / HEIGHT_STEPS as f64;
    let (mut low, mut high) = (coarse - step, coarse + step);
    let score = |height: f64| spread_at(height).map_or(f64::INFINITY, |(spread, _)| spread);
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let a = high - ratio * (high - low);
        let b = low + ratio * (high - low);
        if score(a) <= score(b) {
            high = b;
        } else {
            low = a;
        }
    }
    let refined = 0.5 * (low + high);
    let neutral_height_m = if score(refined) <= score(coarse) {
        refined
    } else {
        coarse
    };
    let mut chosen = config.clone();
    chosen.geometry.neutral_height_m = neutral_height_m;
    let model = chosen.validate()?;
    let workspace = workspace_of(&model, margin)?;
    Ok(RigFit {
        neutral_height_m,
        model,
        workspace,
    })
}

/// The single-axis ranges and the largest box `model` reaches from neutral,
/// keeping `margin` of every actuator's travel free at both ends; an error
/// when neutral itself does not, or some axis cannot move.
pub fn workspace_of(model: &PlatformModel, margin: f64) -> Result<Workspace, ConfigError> {
    if !model.reaches_with_margin(&Pose::zeros(), margin) {
        return Err(ConfigError::Inconsistent {
            key: "geometry.neutral_height_m".into(),
            reason: format!(
                "at the neutral height {:.4} m some actuator is within the {margin} margin of its travel's end: no workspace is left",
                model.neutral_height_m()
            ),
        });
    }
    let single_axis: [[f64; 2]; 6] =
        std::array::from_fn(|axis| [-1.0, 1.0].map(|sign| reach_along(model, axis, sign, margin)));
    let shape: [f64; 6] =
        std::array::from_fn(|axis| single_axis[axis][0].min(single_axis[axis][1]));
    if let Some(axis) = shape
        .iter()
        .position(|reach| reach.partial_cmp(&0.0).is_none_or(|order| order.is_le()))
    {
        return Err(ConfigError::Inconsistent {
            key: "geometry".into(),
            reason: format!(
                "the rig cannot move along {} at all with the {margin} margin: the workspace is empty",
                crate::POSE_ELEMENTS[axis]
            ),
        });
    }
    let fits = |scale: f64| {
        let half_widths = shape.map(|reach| reach * scale);
        pose_grid(&half_widths).all(|pose| model.reaches_with_margin(&pose, margin))
    };
    let inside = if fits(1.0) {
        1.0
    } else {
        largest_inside(0.0, 1.0, 30, fits)
    };
    Ok(Workspace {
        margin,
        single_axis,
        box_half_widths: shape.map(|reach| reach * inside),
    })
}

/// The highest the platform could stand (m): the longest leg, or the longest
/// arm and rod together.
fn highest_reach_m(config: &PlatformConfig) -> f64 {
    let actuators = &config.actuators;
    let longest = match &actuators.rotary {
        Some(rotary) => {
            let longest = |values: &crate::config::PerActuator<f64>| match values {
                crate::config::PerActuator::All(value) => *value,
                crate::config::PerActuator::Each(values) => {
                    values.iter().copied().fold(0.0, f64::max)
                }
            };
            longest(&rotary.arm_length_m) + longest(&rotary.rod_length_m)
        }
        None => actuators.max_length_m.unwrap_or(0.0),
    };
    if longest.is_finite() {
        longest.clamp(0.1, 20.0)
    } else {
        0.1
    }
}

/// How far (m or rad) the platform moves from neutral along `axis` in the
/// direction `sign` before some actuator comes within `margin` of its end.
fn reach_along(model: &PlatformModel, axis: usize, sign: f64, margin: f64) -> f64 {
    let cap = if axis < 3 {
        FIT_TRANSLATION_CAP_M
    } else {
        FIT_ROTATION_CAP_RAD
    };
    let reaches = |distance: f64| {
        let mut pose = Pose::zeros();
        pose[axis] = sign * distance;
        model.reaches_with_margin(&pose, margin)
    };
    // Walk out in small steps to the first pose out of reach, then bisect.
    let steps = 400;
    let mut inside = 0.0;
    for step in 1..=steps {
        let distance = cap * step as f64 / steps as f64;
        if !reaches(distance) {
            return largest_inside(inside, distance, 40, reaches);
        }
        inside = distance;
    }
    cap
}

/// The largest value between `inside` (which `holds`) and `outside` (which does
/// not) that holds, by `iterations` bisections.
pub fn largest_inside(
    mut inside: f64,
    mut outside: f64,
    iterations: usize,
    holds: impl Fn(f64) -> bool,
) -> f64 {
    for _ in 0..iterations {
        let middle = 0.5 * (inside + outside);
        if holds(middle) {
            inside = middle;
        } else {
            outside = middle;
        }
    }
    inside
}

/// The 5^6 grid of poses over the box `[-half_widths, half_widths]`, in steps of
/// half a half-width: the grid start-up checks a pose box on.
pub fn pose_grid(half_widths: &[f64; 6]) -> impl Iterator<Item = Pose> + '_ {
    const STEPS: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];
    (0..STEPS.len().pow(6)).map(move |index| {
        let mut rest = index;
        Pose::from_fn(|axis, _| {
            let step = STEPS[rest % STEPS.len()];
            rest /= STEPS.len();
            step * half_widths[axis]
        })
    })
}
