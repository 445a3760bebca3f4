//! Washout settings: the `[washout]` table of a motioncue config. Every key has a
//! documented default for the reference hexapod; every value is range-checked.

use platform::{ConfigError, check_range};
use serde::{Deserialize, Serialize};

use crate::hold::HoldConfig;

/// Per-axis values `[x, y, z]` (translation) or `[roll, pitch, yaw]` (rotation).
pub type Axes = [f64; 3];

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WashoutConfig {
    /// Output rate of the washout stage (Hz).
    pub rate_hz: f64,
    /// Pilot's head in the moving frame (m), for the achieved-motion report.
    pub head_position_m: Axes,
    /// Time constant of the input smoothing filter (s): a step in aircraft motion
    /// becomes a ramp this long, so references have a continuous acceleration.
    pub input_time_constant_s: f64,
    pub translational: TranslationalConfig,
    pub tilt: TiltConfig,
    pub rotational: RotationalConfig,
    pub workspace: WorkspaceConfig,
    /// What a pause or a gap in the input does (`[washout.hold]`).
    pub hold: HoldConfig,
}

/// The translational (high-pass) channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TranslationalConfig {
    /// Gain on the aircraft's specific force, per body axis.
    pub scale: Axes,
    /// Limit on the scaled specific force, per axis (m/s^2).
    pub limit_mps2: Axes,
    /// Second-order high-pass natural frequency, per axis (rad/s).
    pub natural_frequency_rad_s: Axes,
    /// Second-order high-pass damping ratio, per axis.
    pub damping: Axes,
    /// First-order high-pass break frequency, per axis (rad/s).
    pub break_frequency_rad_s: Axes,
}

/// Tilt coordination: sustained specific force in x and y becomes pitch and roll.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TiltConfig {
    /// Second-order low-pass natural frequency (rad/s).
    pub natural_frequency_rad_s: f64,
    /// Second-order low-pass damping ratio.
    pub damping: f64,
    /// Largest tilt angle (rad).
    pub angle_limit_rad: f64,
    /// Largest tilt rate (rad/s): below the pilot's rotation threshold, about 3 deg/s.
    pub rate_limit_rad_s: f64,
    /// Gain from tilt angle error to commanded tilt rate (1/s).
    pub gain_per_s: f64,
    /// Time constant with which the tilt rate follows its command (s).
    pub rate_time_constant_s: f64,
}

/// The rotational (high-pass) channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RotationalConfig {
    /// Gain on the aircraft's angular velocity, per body axis.
    pub scale: Axes,
    /// Limit on the scaled angular velocity, per axis (rad/s).
    pub limit_rad_s: Axes,
    /// Second-order high-pass natural frequency, per axis (rad/s).
    pub natural_frequency_rad_s: Axes,
    /// Second-order high-pass damping ratio, per axis.
    pub damping: Axes,
}

/// Where the references may go: each leg inside its stroke (or each crank arm
/// inside its angle limits) less a margin, under speed, acceleration and jerk
/// limits ([`crate::leg_limits`]), and each pose axis inside a soft limit of its own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorkspaceConfig {
    /// Soft limits on x, y, z, each alone (m); the legs limit their combinations.
    pub translation_limit_m: Axes,
    /// Soft limits on roll, pitch, yaw, each alone (rad).
    pub rotation_limit_rad: Axes,
    /// Fraction of each axis limit passed unchanged; beyond it the reference bends
    /// smoothly towards the limit and never reaches it.
    pub knee: f64,
    /// Leg stroke kept free at both ends (m).
    pub stroke_margin_m: f64,
    /// Largest leg speed of a reference (m/s), at most the actuators' limit.
    pub leg_speed_limit_mps: f64,
    /// Largest leg acceleration a reference brakes with (m/s^2).
    pub leg_acceleration_limit_mps2: f64,
    /// Largest leg jerk while braking (m/s^3): what keeps the acceleration continuous.
    pub leg_jerk_limit_mps3: f64,
    /// Crank rigs: arm angle kept free at both limits (rad).
    pub arm_angle_margin_rad: f64,
    /// Crank rigs: largest arm speed of a reference (rad/s), at most the motors' limit.
    pub arm_speed_limit_rad_s: f64,
    /// Crank rigs: largest arm acceleration a reference brakes with (rad/s^2).
    pub arm_acceleration_limit_rad_s2: f64,
    /// Crank rigs: largest arm jerk while braking (rad/s^3).
    pub arm_jerk_limit_rad_s3: f64,
}

impl WorkspaceConfig {
    /// The per-axis limits as one pose: x, y, z (m), roll, pitch, yaw (rad).
    pub fn axis_limits(&self) -> [f64; 6] {
        let [x, y, z] = self.translation_limit_m;
        let [roll, pitch, yaw] = self.rotation_limit_rad;
        [x, y, z, roll, pitch, yaw]
    }
}

impl Default for WashoutConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            head_position_m: [0.0, 0.0, -1.0],
            input_time_constant_s: 0.05,
            translational: TranslationalConfig::default(),
            tilt: TiltConfig::default(),
            rotational: RotationalConfig::default(),
            workspace: WorkspaceConfig::default(),
            hold: HoldConfig::default(),
        }
    }
}

impl Default for TranslationalConfig {
    fn default() -> Self {
        Self {
            scale: [0.6, 1.0, 0.1],
            limit_mps2: [1.5, 1.5, 1.5],
            natural_frequency_rad_s: [1.0, 1.0, 4.0],
            damping: [1.0, 1.0, 1.0],
            break_frequency_rad_s: [0.2, 0.2, 0.2],
        }
    }
}

impl Default for TiltConfig {
    fn default() -> Self {
        Self {
            natural_frequency_rad_s: 8.0,
            damping: 1.0,
            angle_limit_rad: 0.29,
            rate_limit_rad_s: 3f64.to_radians(),
            gain_per_s: 2.0,
            rate_time_constant_s: 0.1,
        }
    }
}

impl Default for RotationalConfig {
    fn default() -> Self {
        Self {
            scale: [0.3, 0.3, 0.3],
            limit_rad_s: [0.2, 0.2, 0.2],
            natural_frequency_rad_s: [1.5, 1.5, 1.5],
            damping: [1.0, 1.0, 1.0],
        }
    }
}

impl Default for WorkspaceConfig {
    fn default() -> Self {
        Self {
            translation_limit_m: [0.5, 0.5, 0.2],
            rotation_limit_rad: [0.3, 0.3, 0.3],
            knee: 0.5,
            stroke_margin_m: 0.02,
            leg_speed_limit_mps: 0.8,
            leg_acceleration_limit_mps2: 6.0,
            leg_jerk_limit_mps3: 60.0,
            arm_angle_margin_rad: 0.09,
            arm_speed_limit_rad_s: 4.0,
            arm_acceleration_limit_rad_s2: 60.0,
            arm_jerk_limit_rad_s3: 600.0,
        }
    }
}

fn range(key: &str, value: f64, min: f64, max: f64) -> Result<(), ConfigError> {
    check_range(&format!("washout.{key}"), value, min, max).map(|_| ())
}

fn axes(key: &str, values: &Axes, min: f64, max: f64) -> Result<(), ConfigError> {
    for (axis, value) in values.iter().enumerate() {
        range(&format!("{key}[{axis}]"), *value, min, max)?;
    }
    Ok(())
}

impl WashoutConfig {
    /// The `[washout]` table of a config file; the defaults when absent.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        platform::table_from_toml(text, "washout")
    }

    /// Checks every value's range (the workspace is checked against the
    /// platform when the stage is built).
    pub fn validate(&self) -> Result<(), ConfigError> {
        range("rate_hz", self.rate_hz, 10.0, 2000.0)?;
        axes("head_position_m", &self.head_position_m, -5.0, 5.0)?;
        let dt = 1.0 / self.rate_hz;
        range("input_time_constant_s", self.input_time_constant_s, dt, 1.0)?;
        let t = &self.translational;
        axes("translational.scale", &t.scale, 0.0, 2.0)?;
        axes("translational.limit_mps2", &t.limit_mps2, 0.0, 50.0)?;
        axes(
            "translational.natural_frequency_rad_s",
            &t.natural_frequency_rad_s,
            0.05,
            50.0,
        )?;
        axes("translational.damping", &t.damping, 0.1, 5.0)?;
        axes(
            "translational.break_frequency_rad_s",
            &t.break_frequency_rad_s,
            0.01,
            50.0,
        )?;
        let tilt = &self.tilt;
        range(
            "tilt.natural_frequency_rad_s",
            tilt.natural_frequency_rad_s,
            0.05,
            50.0,
        )?;
        range("tilt.damping", tilt.damping, 0.1, 5.0)?;
        range("tilt.angle_limit_rad", tilt.angle_limit_rad, 0.0, 0.6)?;
        range("tilt.rate_limit_rad_s", tilt.rate_limit_rad_s, 0.0, 1.0)?;
        range("tilt.gain_per_s", tilt.gain_per_s, 0.01, 100.0)?;
        range(
            "tilt.rate_time_constant_s",
            tilt.rate_time_constant_s,
            dt,
            10.0,
        )?;
        let r = &self.rotational;
        axes("rotational.scale", &r.scale, 0.0, 2.0)?;
        axes("rotational.limit_rad_s", &r.limit_rad_s, 0.0, 10.0)?;
        axes(
            "rotational.natural_frequency_rad_s",
            &r.natural_frequency_rad_s,
            0.05,
            50.0,
        )?;
        axes("rotational.damping", &r.damping, 0.1, 5.0)?;
        let w = &self.workspace;
        axes(
            "workspace.translation_limit_m",
            &w.translation_limit_m,
            1e-3,
            2.0,
        )?;
        axes(
            "workspace.rotation_limit_rad",
            &w.rotation_limit_rad,
            1e-3,
            1.0,
        )?;
        range("workspace.knee", w.knee, 0.0, 0.95)?;
        range("workspace.stroke_margin_m", w.stroke_margin_m, 0.0, 0.5)?;
        range(
            "workspace.leg_speed_limit_mps",
            w.leg_speed_limit_mps,
            1e-3,
            10.0,
        )?;
        range(
            "workspace.leg_acceleration_limit_mps2",
            w.leg_acceleration_limit_mps2,
            1e-2,
            100.0,
        )?;
        range(
            "workspace.leg_jerk_limit_mps3",
            w.leg_jerk_limit_mps3,
            0.1,
            10_000.0,
        )?;
        range(
            "workspace.arm_angle_margin_rad",
            w.arm_angle_margin_rad,
            0.0,
            1.0,
        )?;
        range(
            "workspace.arm_speed_limit_rad_s",
            w.arm_speed_limit_rad_s,
            1e-3,
            100.0,
        )?;
        range(
            "workspace.arm_acceleration_limit_rad_s2",
            w.arm_acceleration_limit_rad_s2,
            1e-2,
            1_000.0,
        )?;
        range(
            "workspace.arm_jerk_limit_rad_s3",
            w.arm_jerk_limit_rad_s3,
            0.1,
            100_000.0,
        )?;
        let hold = &self.hold;
        range("hold.hold_s", hold.hold_s, 0.0, 60.0)?;
        range(
            "hold.stop_frequency_rad_s",
            hold.stop_frequency_rad_s,
            0.5,
            50.0,
        )?;
        range(
            "hold.neutral_frequency_rad_s",
            hold.neutral_frequency_rad_s,
            0.1,
            50.0,
        )?;
        range("hold.resume_s", hold.resume_s, dt, 60.0)?;
        if tilt.angle_limit_rad >= w.rotation_limit_rad[0].min(w.rotation_limit_rad[1]) {
            return Err(ConfigError::OutOfRange {
                key: "washout.tilt.angle_limit_rad".into(),
                value: tilt.angle_limit_rad.to_string(),
                expected: "less than the roll and pitch half-widths of washout.workspace.rotation_limit_rad".into(),
            });
        }
        Ok(())
    }
}
