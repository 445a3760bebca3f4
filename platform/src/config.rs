//! Platform configuration: the TOML schema and its validation into a [`PlatformModel`].
//!
//! Every key is checked; a misspelt key is an error (`deny_unknown_fields`), and a
//! value out of range names the key, the value and the allowed range.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::crank_arm::{CrankArm, CrankArms};
use crate::model::{ForceData, GRAVITY_MPS2, PlatformModel};

/// A Stewart platform has six legs.
const LEGS: usize = 6;

/// One joint per leg (m).
type Joints = [Vector3<f64>; LEGS];

/// A configuration error: which key, which value, what was expected.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ConfigError {
    /// The TOML did not parse or did not match the schema (unknown or missing key).
    #[error("config is not valid TOML: {message}")]
    Parse { message: String },
    /// A table or key the config must have is not there.
    #[error("config has no `{key}`: expected {expected}")]
    Missing { key: String, expected: String },
    /// A value is outside its allowed range.
    #[error("config key `{key}` = {value} is out of range: expected {expected}")]
    OutOfRange {
        key: String,
        value: String,
        expected: String,
    },
    /// The geometry is inconsistent as a whole (for example the neutral pose is
    /// outside the stroke, or the Jacobian is singular there).
    #[error("config key `{key}` is inconsistent: {reason}")]
    Inconsistent { key: String, reason: String },
    /// The config file could not be read.
    #[error("cannot read config file {path}: {reason}")]
    Io { path: String, reason: String },
}

/// The top-level keys of a config file that describe the platform itself.
pub const PLATFORM_TABLES: [&str; 4] = ["name", "geometry", "actuators", "payload"];

/// A config file's text as a TOML table.
pub fn parse_file(text: &str) -> Result<toml::Table, ConfigError> {
    text.parse()
        .map_err(|error: toml::de::Error| ConfigError::Parse {
            message: error.to_string(),
        })
}

/// The table `name` of a config file as `T`, or `T`'s defaults when the file has
/// none: how each crate reads the table it owns.
pub fn table_from_toml<T: serde::de::DeserializeOwned + Default>(
    text: &str,
    name: &str,
) -> Result<T, ConfigError> {
    match parse_file(text)?.remove(name) {
        Some(table) => table
            .try_into()
            .map_err(|error: toml::de::Error| ConfigError::Parse {
                message: format!("[{name}]: {error}"),
            }),
        None => Ok(T::default()),
    }
}

/// The platform's part of a config file: its name, geometry, actuators and payload.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlatformConfig {
    /// A human-readable name for the rig.
    pub name: String,
    pub geometry: GeometryConfig,
    pub actuators: ActuatorConfig,
    /// Needed only by the force controller and the plant simulator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload: Option<PayloadConfig>,
}

/// Joint positions, either generated from a circular layout or listed explicitly.
/// Exactly one of the two tables must be present.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GeometryConfig {
    /// Height of the moving-frame origin above the base-frame origin at the
    /// neutral pose (m). The moving frame sits at `[0, 0, -neutral_height_m]`
    /// in the base frame (z is down).
    pub neutral_height_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub circular: Option<CircularLayout>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<ExplicitJoints>,
}

/// The classic 6-6 layout: joints in three pairs on a circle in the base and on a
/// circle in the platform, the platform pairs turned 60 degrees from the base pairs.
///
/// Azimuths are measured from +x towards +y. Base pair k (k = 0, 1, 2) is centred at
/// `base_first_pair_azimuth_deg + 120 k`; its joints sit at +-`base_pair_half_spacing_deg`.
/// Platform pairs are centred 60 degrees further on. Leg `2k` joins the base joint at
/// `centre_k + half_spacing` to the platform joint at `centre_k + 60 - half_spacing`,
/// and leg `2k+1` joins the base joint at `centre_{k+1} - half_spacing` to the platform
/// joint at `centre_k + 60 + half_spacing`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CircularLayout {
    pub base_radius_m: f64,
    pub base_pair_half_spacing_deg: f64,
    pub base_first_pair_azimuth_deg: f64,
    pub platform_radius_m: f64,
    pub platform_pair_half_spacing_deg: f64,
}

/// Joint positions listed leg by leg.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ExplicitJoints {
    /// Base joints in the base frame (m), z = 0 is the base joint plane.
    pub base_m: Vec<[f64; 3]>,
    /// Platform joints in the moving frame (m), z = 0 is the platform joint plane.
    pub platform_m: Vec<[f64; 3]>,
}

/// What moves the platform: six linear legs, or six motors swinging crank arms.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum ActuatorKind {
    /// Prismatic legs between the base and platform joints (the default).
    #[default]
    Linear,
    /// Crank arms: each motor at a base joint swings an arm, a rod joins its tip
    /// to the platform joint (`[actuators.rotary]`).
    Rotary,
}

impl ActuatorKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Rotary => "rotary",
        }
    }
}

/// The six actuators. Linear legs need the stroke and `velocity_limit_mps`;
/// crank arms need `[actuators.rotary]`. `force_limit_n` is needed only by the
/// force controller and the plant simulator.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    /// `"linear"` (the default) or `"rotary"`.
    #[serde(default)]
    pub kind: ActuatorKind,
    /// Shortest joint-to-joint leg length (m), linear legs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_length_m: Option<f64>,
    /// Longest joint-to-joint leg length (m), linear legs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_length_m: Option<f64>,
    /// Largest force an actuator can apply, either sign (N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_limit_n: Option<f64>,
    /// Largest leg speed the actuator can reach (m/s), linear legs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_limit_mps: Option<f64>,
    /// The crank arms, for `kind = "rotary"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotary: Option<RotaryConfig>,
}

/// One value for all six actuators, or six values, actuator by actuator.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum PerActuator<T> {
    All(T),
    Each(Vec<T>),
}

impl<T: Copy> PerActuator<T> {
    /// The six values; `key` names the list when it does not hold six.
    fn six(&self, key: &str) -> Result<[T; LEGS], ConfigError> {
        match self {
            Self::All(value) => Ok([*value; LEGS]),
            Self::Each(values) => {
                <[T; LEGS]>::try_from(values.as_slice()).map_err(|_| ConfigError::OutOfRange {
                    key: key.into(),
                    value: format!("{} values", values.len()),
                    expected: "one value, or exactly 6 (one per actuator)".into(),
                })
            }
        }
    }
}

/// Crank arms (`[actuators.rotary]`). The motors' pivots are the base joints of
/// `[geometry]`; angles are measured from each arm's zero direction, right-handed
/// about its motor axis.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RotaryConfig {
    /// Pivot to rod joint on the arm (m): one value or six.
    pub arm_length_m: PerActuator<f64>,
    /// Rod, arm joint to platform joint (m): one value or six.
    pub rod_length_m: PerActuator<f64>,
    /// Arm-angle limits `[min, max]` from the arm's zero (deg): one pair or six.
    pub arm_angle_limits_deg: PerActuator<[f64; 2]>,
    /// Largest arm speed (rad/s).
    pub speed_limit_rad_s: f64,
    /// Each motor's shaft axis, base frame (any length but zero).
    pub motor_axes: Vec<[f64; 3]>,
    /// Each arm's direction at angle zero, base frame; its part normal to the
    /// motor axis is used.
    pub arm_zero_directions: Vec<[f64; 3]>,
}

/// The moving mass: platform, cockpit and occupant together.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PayloadConfig {
    pub mass_kg: f64,
    /// Centre of mass in the moving frame (m). Negative z is above the joint plane.
    pub centre_of_mass_m: [f64; 3],
    /// Inertia about the centre of mass, moving-frame axes (kg m^2), row-major.
    pub inertia_kg_m2: [[f64; 3]; 3],
}

/// The reference hexapod's TOML (`configs/reference-hexapod.toml`), built in.
pub const REFERENCE_HEXAPOD_TOML: &str = include_str!("../../configs/reference-hexapod.toml");

impl PlatformConfig {
    /// The reference hexapod that the paper experiment runs on.
    pub fn reference_hexapod() -> Self {
        Self::from_toml(REFERENCE_HEXAPOD_TOML)
            .unwrap_or_else(|error| unreachable!("the built-in reference config parses: {error}"))
    }

    /// The platform's tables ([`PLATFORM_TABLES`]) of a config file. Other top-level
    /// tables belong to other crates and are left to them; unknown keys inside
    /// these tables are errors.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let mut file = parse_file(text)?;
        file.retain(|key, _| {
            let key: &str = key;
            PLATFORM_TABLES.contains(&key)
        });
        for (key, expected) in [
            ("name", "a `name = \"...\"` for the rig"),
            (
                "geometry",
                "a [geometry] table: neutral_height_m and [geometry.circular] or [geometry.joints]",
            ),
            (
                "actuators",
                "an [actuators] table: min_length_m, max_length_m and velocity_limit_mps for linear legs, or kind = \"rotary\" and [actuators.rotary]",
            ),
        ] {
            if !file.contains_key(key) {
                return Err(ConfigError::Missing {
                    key: key.into(),
                    expected: expected.into(),
                });
            }
        }
        toml::Value::Table(file)
            .try_into()
            .map_err(|error: toml::de::Error| ConfigError::Parse {
                message: error.to_string(),
            })
    }

    /// Reads and parses a TOML file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
            path: path.display().to_string(),
            reason: error.to_string(),
        })?;
        Self::from_toml(&text)
    }

    /// Checks every value and builds the model.
    pub fn validate(&self) -> Result<PlatformModel, ConfigError> {
        let geometry = &self.geometry;
        let neutral_height_m = check_range(
            "geometry.neutral_height_m",
            geometry.neutral_height_m,
            0.05,
            20.0,
        )?;
        let (base, platform) = match (&geometry.circular, &geometry.joints) {
            (Some(layout), None) => layout.joints()?,
            (None, Some(joints)) => joints.joints()?,
            (Some(_), Some(_)) | (None, None) => {
                return Err(ConfigError::Inconsistent {
                    key: "geometry".into(),
                    reason: "give exactly one of [geometry.circular] or [geometry.joints]".into(),
                });
            }
        };

        let actuators = &self.actuators;
        let (stroke_m, velocity_limit_mps, rotary) = match actuators.kind {
            ActuatorKind::Linear => {
                if actuators.rotary.is_some() {
                    return Err(ConfigError::Inconsistent {
                        key: "actuators.rotary".into(),
                        reason: "crank arms need `kind = \"rotary\"` in [actuators]".into(),
                    });
                }
                let min_length_m = check_range(
                    "actuators.min_length_m",
                    required("actuators.min_length_m", actuators.min_length_m)?,
                    0.01,
                    50.0,
                )?;
                let max_length_m = check_range(
                    "actuators.max_length_m",
                    required("actuators.max_length_m", actuators.max_length_m)?,
                    min_length_m * (1.0 + 1e-6),
                    50.0,
                )?;
                let velocity_limit_mps = check_range(
                    "actuators.velocity_limit_mps",
                    required("actuators.velocity_limit_mps", actuators.velocity_limit_mps)?,
                    1e-3,
                    100.0,
                )?;
                ([min_length_m, max_length_m], velocity_limit_mps, None)
            }
            ActuatorKind::Rotary => {
                for (key, value) in [
                    ("actuators.min_length_m", actuators.min_length_m),
                    ("actuators.max_length_m", actuators.max_length_m),
                    ("actuators.velocity_limit_mps", actuators.velocity_limit_mps),
                ] {
                    if value.is_some() {
                        return Err(ConfigError::Inconsistent {
                            key: key.into(),
                            reason: "crank arms have no leg stroke: give arm_length_m, rod_length_m, arm_angle_limits_deg and speed_limit_rad_s in [actuators.rotary]".into(),
                        });
                    }
                }
                let rotary = actuators.rotary.as_ref().ok_or(ConfigError::Missing {
                    key: "actuators.rotary".into(),
                    expected: "an [actuators.rotary] table for kind = \"rotary\": arm_length_m, rod_length_m, arm_angle_limits_deg, speed_limit_rad_s, motor_axes, arm_zero_directions".into(),
                })?;
                let arms = rotary.arms(&base)?;
                let stroke_m = [
                    arms.iter()
                        .map(|arm| (arm.rod_m - arm.arm_m).abs())
                        .fold(f64::INFINITY, f64::min),
                    arms.iter()
                        .map(|arm| arm.rod_m + arm.arm_m)
                        .fold(0.0, f64::max),
                ];
                let longest_arm_m = arms.iter().map(|arm| arm.arm_m).fold(0.0, f64::max);
                (
                    stroke_m,
                    rotary.speed_limit_rad_s * longest_arm_m,
                    Some((arms, rotary.speed_limit_rad_s)),
                )
            }
        };
        let force_limit_n = actuators
            .force_limit_n
            .map(|limit| check_range("actuators.force_limit_n", limit, 1.0, 1.0e7))
            .transpose()?;
        let payload = self
            .payload
            .as_ref()
            .map(PayloadConfig::checked)
            .transpose()?;
        let missing_force_data = match (&payload, force_limit_n) {
            (None, _) => Some(ForceData::Payload),
            (Some(_), None) => Some(ForceData::ForceLimit),
            (Some(_), Some(_)) => None,
        };
        let (mass_kg, centre_of_mass_m, inertia) = payload.unwrap_or((
            f64::NAN,
            Vector3::repeat(f64::NAN),
            Matrix3::repeat(f64::NAN),
        ));

        let model = PlatformModel::new(
            self.name.clone(),
            base,
            platform,
            neutral_height_m,
            stroke_m,
            force_limit_n.unwrap_or(f64::NAN),
            velocity_limit_mps,
            mass_kg,
            centre_of_mass_m,
            inertia,
            GRAVITY_MPS2,
        );
        let mut model = model.with_missing_force_data(missing_force_data);
        if let Some((mut arms, speed_limit_rad_s)) = rotary {
            let neutral = model.neutral_position_m();
            for (index, arm) in arms.iter_mut().enumerate() {
                arm.branch = arm.neutral_branch(index + 1, &(neutral + platform[index]))?;
            }
            model = model.with_crank_arms(CrankArms {
                arms,
                speed_limit_rad_s,
            });
        }
        model
            .check_neutral()
            .map_err(|reason| ConfigError::Inconsistent {
                key: "geometry".into(),
                reason,
            })?;
        if model.is_force_driven() {
            model.check_static_load([crate::Pose::zeros()], "payload.mass_kg")?;
        }
        Ok(model)
    }
}

impl RotaryConfig {
    /// The six arms with the motors at `motors_m`, their branches not yet chosen.
    fn arms(&self, motors_m: &Joints) -> Result<[CrankArm; LEGS], ConfigError> {
        let key = "actuators.rotary";
        let arm_lengths = self.arm_length_m.six(&format!("{key}.arm_length_m"))?;
        let rod_lengths = self.rod_length_m.six(&format!("{key}.rod_length_m"))?;
        let limits = self
            .arm_angle_limits_deg
            .six(&format!("{key}.arm_angle_limits_deg"))?;
        check_range(
            &format!("{key}.speed_limit_rad_s"),
            self.speed_limit_rad_s,
            1e-3,
            1000.0,
        )?;
        let axes = six_vectors(&format!("{key}.motor_axes"), "axes", &self.motor_axes, 1e3)?;
        let zeros = six_vectors(
            &format!("{key}.arm_zero_directions"),
            "directions",
            &self.arm_zero_directions,
            1e3,
        )?;
        for first in 0..LEGS {
            for second in first + 1..LEGS {
                let apart_m = (motors_m[first] - motors_m[second]).norm();
                if apart_m < 1e-3 {
                    return Err(ConfigError::Inconsistent {
                        key: "geometry".into(),
                        reason: format!(
                            "the motors of actuators {} and {} coincide: both at [{:.4}, {:.4}, {:.4}] m ({apart_m:.2e} m apart, expected at least 1 mm)",
                            first + 1,
                            second + 1,
                            motors_m[first].x,
                            motors_m[first].y,
                            motors_m[first].z
                        ),
                    });
                }
            }
        }
        let mut arms = [CrankArm {
            motor_m: Vector3::zeros(),
            axis: Vector3::z(),
            zero: Vector3::x(),
            quarter: Vector3::y(),
            arm_m: 0.0,
            rod_m: 0.0,
            limits_rad: [0.0; 2],
            branch: 1.0,
        }; LEGS];
        for (index, arm) in arms.iter_mut().enumerate() {
            let arm_m = check_range(
                &format!("{key}.arm_length_m[{index}]"),
                arm_lengths[index],
                1e-3,
                20.0,
            )?;
            let rod_m = check_range(
                &format!("{key}.rod_length_m[{index}]"),
                rod_lengths[index],
                1e-3,
                50.0,
            )?;
            let limits_key = format!("{key}.arm_angle_limits_deg[{index}]");
            let [min_deg, max_deg] = limits[index];
            check_range(&limits_key, min_deg, -180.0, 180.0)?;
            check_range(&limits_key, max_deg, min_deg + 1e-3, 180.0)?;
            let axis_key = format!("{key}.motor_axes[{index}]");
            let axis_length = axes[index].norm();
            if axis_length <= 1e-9 {
                return Err(ConfigError::OutOfRange {
                    key: axis_key,
                    value: vector_text(&axes[index]),
                    expected: "an axis of non-zero length".into(),
                });
            }
            let axis = axes[index] / axis_length;
            let zero_key = format!("{key}.arm_zero_directions[{index}]");
            let zero = zeros[index] - axis * axis.dot(&zeros[index]);
            let zero_length = zero.norm();
            if zero_length <= 1e-6 * zeros[index].norm() {
                return Err(ConfigError::OutOfRange {
                    key: zero_key,
                    value: vector_text(&zeros[index]),
                    expected: format!(
                        "a direction not along the motor axis {} (and not zero)",
                        vector_text(&axis)
                    ),
                });
            }
            let zero = zero / zero_length;
            *arm = CrankArm {
                motor_m: motors_m[index],
                axis,
                zero,
                quarter: axis.cross(&zero),
                arm_m,
                rod_m,
                limits_rad: [min_deg.to_radians(), max_deg.to_radians()],
                branch: 1.0,
            };
        }
        Ok(arms)
    }
}

/// Six vectors (`noun`, plural) from `list`, each element in `[-limit, limit]`,
/// or an error naming `key`.
fn six_vectors(
    key: &str,
    noun: &str,
    list: &[[f64; 3]],
    limit: f64,
) -> Result<Joints, ConfigError> {
    if list.len() != LEGS {
        return Err(ConfigError::OutOfRange {
            key: key.into(),
            value: format!("{} {noun}", list.len()),
            expected: format!("exactly 6 {noun}"),
        });
    }
    let mut vectors = [Vector3::zeros(); LEGS];
    for (index, vector) in list.iter().enumerate() {
        for (axis, value) in vector.iter().enumerate() {
            check_range(&format!("{key}[{index}][{axis}]"), *value, -limit, limit)?;
        }
        vectors[index] = Vector3::from(*vector);
    }
    Ok(vectors)
}

/// `[x, y, z]` with four decimals.
fn vector_text(vector: &Vector3<f64>) -> String {
    format!("[{:.4}, {:.4}, {:.4}]", vector.x, vector.y, vector.z)
}

impl PayloadConfig {
    /// The mass (kg), centre of mass (m) and inertia (kg m^2), checked.
    fn checked(&self) -> Result<(f64, Vector3<f64>, Matrix3<f64>), ConfigError> {
        let payload = self;
        let mass_kg = check_range("payload.mass_kg", payload.mass_kg, 0.1, 1.0e6)?;
        for (axis, value) in payload.centre_of_mass_m.iter().enumerate() {
            check_range(
                &format!("payload.centre_of_mass_m[{axis}]"),
                *value,
                -20.0,
                20.0,
            )?;
        }
        let inertia = Matrix3::from_fn(|row, col| payload.inertia_kg_m2[row][col]);
        for row in 0..3 {
            for col in 0..3 {
                finite(
                    &format!("payload.inertia_kg_m2[{row}][{col}]"),
                    inertia[(row, col)],
                )?;
            }
        }
        if (inertia - inertia.transpose()).abs().max() > 1e-9 * inertia.abs().max().max(1.0) {
            return Err(ConfigError::Inconsistent {
                key: "payload.inertia_kg_m2".into(),
                reason: "the inertia matrix must be symmetric".into(),
            });
        }
        let eigenvalues = inertia.symmetric_eigen().eigenvalues;
        let smallest = eigenvalues.min();
        if smallest <= 1e-6 {
            return Err(ConfigError::OutOfRange {
                key: "payload.inertia_kg_m2".into(),
                value: format!("smallest principal moment {smallest}"),
                expected: "a positive definite matrix (all principal moments > 1e-6 kg m^2)".into(),
            });
        }
        let mut sorted = [eigenvalues[0], eigenvalues[1], eigenvalues[2]];
        sorted.sort_by(f64::total_cmp);
        if sorted[0] + sorted[1] < sorted[2] * (1.0 - 1e-9) {
            return Err(ConfigError::Inconsistent {
                key: "payload.inertia_kg_m2".into(),
                reason: format!(
                    "principal moments {sorted:?} break the triangle inequality: no rigid body has them"
                ),
            });
        }
        Ok((mass_kg, Vector3::from(payload.centre_of_mass_m), inertia))
    }
}

impl CircularLayout {
    fn joints(&self) -> Result<(Joints, Joints), ConfigError> {
        let base_radius = check_range(
            "geometry.circular.base_radius_m",
            self.base_radius_m,
            0.05,
            20.0,
        )?;
        let platform_radius = check_range(
            "geometry.circular.platform_radius_m",
            self.platform_radius_m,
            0.05,
            20.0,
        )?;
        let base_half = check_range(
            "geometry.circular.base_pair_half_spacing_deg",
            self.base_pair_half_spacing_deg,
            0.0,
            59.0,
        )?;
        let platform_half = check_range(
            "geometry.circular.platform_pair_half_spacing_deg",
            self.platform_pair_half_spacing_deg,
            0.0,
            59.0,
        )?;
        let first = check_range(
            "geometry.circular.base_first_pair_azimuth_deg",
            self.base_first_pair_azimuth_deg,
            -360.0,
            360.0,
        )?;
        let on_circle = |radius: f64, azimuth_deg: f64| {
            let azimuth = azimuth_deg.to_radians();
            Vector3::new(radius * azimuth.cos(), radius * azimuth.sin(), 0.0)
        };
        let mut base = [Vector3::zeros(); LEGS];
        let mut platform = [Vector3::zeros(); LEGS];
        for pair in 0..3 {
            let centre = first + 120.0 * pair as f64;
            let next_centre = centre + 120.0;
            let platform_centre = centre + 60.0;
            base[2 * pair] = on_circle(base_radius, centre + base_half);
            platform[2 * pair] = on_circle(platform_radius, platform_centre - platform_half);
            base[2 * pair + 1] = on_circle(base_radius, next_centre - base_half);
            platform[2 * pair + 1] = on_circle(platform_radius, platform_centre + platform_half);
        }
        Ok((base, platform))
    }
}

impl ExplicitJoints {
    fn joints(&self) -> Result<(Joints, Joints), ConfigError> {
        Ok((
            six_vectors("geometry.joints.base_m", "joints", &self.base_m, 20.0)?,
            six_vectors(
                "geometry.joints.platform_m",
                "joints",
                &self.platform_m,
                20.0,
            )?,
        ))
    }
}

/// `value`, or a [`ConfigError::Missing`] naming `key`.
fn required(key: &str, value: Option<f64>) -> Result<f64, ConfigError> {
    value.ok_or_else(|| ConfigError::Missing {
        key: key.into(),
        expected: "a number, for linear legs".into(),
    })
}

fn finite(key: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ConfigError::OutOfRange {
            key: key.into(),
            value: value.to_string(),
            expected: "a finite number".into(),
        })
    }
}

/// `value` if it is finite and in `[min, max]`, else an error naming `key`.
pub fn check_range(key: &str, value: f64, min: f64, max: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(ConfigError::OutOfRange {
            key: key.into(),
            value: value.to_string(),
            expected: format!("a number in [{min}, {max}]"),
        })
    }
}
