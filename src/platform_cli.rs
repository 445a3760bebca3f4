//! `motioncue platform`: describe a geometry, run its kinematics and fit a rig
//! from the shell.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{ArgGroup, Subcommand};
use platform::{
    ForwardKinematics, LegVector, POSE_ELEMENTS, PlatformConfig, PlatformModel, Pose, Workspace,
};

use crate::args::ConfigArg;
use serde::Serialize;

#[derive(Debug, Subcommand)]
pub enum PlatformCommand {
    /// Print the geometry, limits, mass properties and the reach from neutral.
    Describe {
        #[command(flatten)]
        config: ConfigArg,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Leg lengths, or arm angles, for a pose relative to neutral (m, rad).
    Ik {
        #[command(flatten)]
        config: ConfigArg,
        /// x y z roll pitch yaw, relative to the neutral pose (m and rad).
        #[arg(long, num_args = 6, value_names = ["X", "Y", "Z", "ROLL", "PITCH", "YAW"], allow_hyphen_values = true, required = true)]
        pose: Vec<f64>,
    },
    /// The pose relative to neutral for six leg lengths (m) or arm angles.
    #[command(group(ArgGroup::new("actuators").required(true).args(["legs", "angles", "angles_deg"])))]
    Fk {
        #[command(flatten)]
        config: ConfigArg,
        /// Joint-to-joint lengths of legs 1 to 6 (m), linear legs.
        #[arg(long, num_args = 6, value_names = ["L1", "L2", "L3", "L4", "L5", "L6"], allow_hyphen_values = true)]
        legs: Option<Vec<f64>>,
        /// Arm angles 1 to 6 (rad), crank arms.
        #[arg(long, num_args = 6, value_names = ["A1", "A2", "A3", "A4", "A5", "A6"], allow_hyphen_values = true)]
        angles: Option<Vec<f64>>,
        /// Arm angles 1 to 6 (deg), crank arms.
        #[arg(long, num_args = 6, value_names = ["A1", "A2", "A3", "A4", "A5", "A6"], allow_hyphen_values = true)]
        angles_deg: Option<Vec<f64>>,
    },
    /// From the geometry and the actuators' travel alone: the neutral height
    /// that centres the actuators, the reach along each axis and the largest
    /// box, and a config whose envelope and cueing limits fit them.
    Fit {
        #[command(flatten)]
        config: ConfigArg,
        /// Travel kept free at both ends of every actuator, as a fraction of it.
        #[arg(long, default_value_t = 0.05)]
        margin: f64,
        /// Write the fitted config here (the input with the fitted values).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Serialize)]
struct Description {
    name: String,
    /// `linear` or `rotary`.
    actuator_kind: &'static str,
    base_joints_m: Vec<[f64; 3]>,
    platform_joints_m: Vec<[f64; 3]>,
    neutral_height_m: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    stroke_m: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    force_limit_n: Option<f64>,
    velocity_limit_mps: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    mass_kg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    centre_of_mass_m: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    inertia_kg_m2: Option<[[f64; 3]; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    neutral_legs_m: Option<[f64; 6]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    neutral_static_leg_forces_n: Option<[f64; 6]>,
    neutral_jacobian_condition: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    arms: Option<Vec<ArmDescription>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    neutral_arm_angles: Option<Angles>,
    /// Each actuator at neutral within its travel: -1 at its lower end, +1 at its upper.
    neutral_travel: [f64; 6],
    /// The reach from neutral with no margin; absent when there is none.
    #[serde(skip_serializing_if = "Option::is_none")]
    reach: Option<Reach>,
}

#[derive(Serialize)]
struct ArmDescription {
    motor_m: [f64; 3],
    axis: [f64; 3],
    zero_direction: [f64; 3],
    arm_length_m: f64,
    rod_length_m: f64,
    limits_rad: [f64; 2],
    limits_deg: [f64; 2],
    /// +1 or -1: the branch of the closed-form solution (docs/platform.md).
    branch: f64,
}

#[derive(Serialize)]
struct Angles {
    rad: [f64; 6],
    deg: [f64; 6],
}

impl Angles {
    fn of(angles_rad: &LegVector) -> Self {
        Self {
            rad: (*angles_rad).into(),
            deg: angles_rad.map(f64::to_degrees).into(),
        }
    }
}

/// Per axis, how far the platform moves alone along it, and the largest box.
#[derive(Serialize)]
struct Reach {
    /// Fraction of each actuator's travel kept free at both ends.
    margin: f64,
    /// `{x: [minus, plus], ...}` as magnitudes (m, rad).
    single_axis: std::collections::BTreeMap<&'static str, [f64; 2]>,
    /// Half-widths x, y, z (m), roll, pitch, yaw (rad).
    box_half_widths: [f64; 6],
}

impl Reach {
    fn of(workspace: &Workspace) -> Self {
        Self {
            margin: workspace.margin,
            single_axis: POSE_ELEMENTS
                .iter()
                .copied()
                .zip(workspace.single_axis)
                .collect(),
            box_half_widths: workspace.box_half_widths,
        }
    }
}

#[derive(Serialize)]
struct IkOutput {
    #[serde(skip_serializing_if = "Option::is_none")]
    legs_m: Option<[f64; 6]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    arm_angles: Option<Angles>,
}

#[derive(Serialize)]
struct FkOutput {
    pose: NamedPose,
}

#[derive(Serialize)]
struct NamedPose {
    x: f64,
    y: f64,
    z: f64,
    roll: f64,
    pitch: f64,
    yaw: f64,
}

#[derive(Serialize)]
struct FitOutput {
    neutral_height_m: f64,
    neutral_travel: [f64; 6],
    reach: Reach,
    #[serde(skip_serializing_if = "Option::is_none")]
    written: Option<String>,
}

pub fn run(command: PlatformCommand, out: &mut impl Write) -> anyhow::Result<()> {
    match command {
        PlatformCommand::Describe { config, json } => {
            let model = config.load_geometry()?.model;
            let description = describe(&model)?;
            if json {
                writeln!(out, "{}", serde_json::to_string_pretty(&description)?)?;
            } else {
                write_text(&description, out)?;
            }
        }
        PlatformCommand::Ik { config, pose } => {
            let model = config.load_geometry()?.model;
            let pose = Pose::from_column_slice(&pose);
            let output = if model.crank_arms().is_some() {
                let arms = model.arm_angles(&pose).context("pose is not reachable")?;
                IkOutput {
                    legs_m: None,
                    arm_angles: Some(Angles::of(&arms.angles_rad)),
                }
            } else {
                let legs = model
                    .inverse_kinematics(&pose)
                    .context("pose is not reachable")?;
                IkOutput {
                    legs_m: Some(legs.lengths_m.into()),
                    arm_angles: None,
                }
            };
            writeln!(out, "{}", serde_json::to_string(&output)?)?;
        }
        PlatformCommand::Fk {
            config,
            legs,
            angles,
            angles_deg,
        } => {
            let model = config.load_geometry()?.model;
            let angles = angles.or_else(|| {
                angles_deg.map(|angles| angles.iter().map(|a| a.to_radians()).collect())
            });
            let pose = match (model.crank_arms().is_some(), legs, angles) {
                (false, Some(legs), _) => ForwardKinematics::new()
                    .solve(&model, &LegVector::from_column_slice(&legs))
                    .context("leg lengths are not reachable")?,
                (true, _, Some(angles)) => ForwardKinematics::new()
                    .solve_arm_angles(&model, &LegVector::from_column_slice(&angles))
                    .context("arm angles are not reachable")?,
                (false, _, _) => {
                    anyhow::bail!("this rig has linear legs: give --legs (m), not arm angles")
                }
                (true, _, _) => anyhow::bail!(
                    "this rig has crank arms: give --angles (rad) or --angles-deg, not --legs"
                ),
            };
            let pose = NamedPose {
                x: pose[0],
                y: pose[1],
                z: pose[2],
                roll: pose[3],
                pitch: pose[4],
                yaw: pose[5],
            };
            writeln!(out, "{}", serde_json::to_string(&FkOutput { pose })?)?;
        }
        PlatformCommand::Fit {
            config,
            margin,
            out: path,
            json,
        } => fit(config.config.as_deref(), margin, path.as_deref(), json, out)?,
    }
    Ok(())
}

fn describe(model: &PlatformModel) -> anyhow::Result<Description> {
    let neutral = model.legs(&Pose::zeros());
    let force_driven = model.is_force_driven();
    let static_forces = if force_driven {
        Some(model.static_leg_forces(&neutral)?.into())
    } else {
        None
    };
    let arms = model.crank_arms();
    let jacobian = match arms {
        Some(_) => model.arm_angles(&Pose::zeros())?.jacobian,
        None => neutral.jacobian,
    };
    let singular_values = jacobian.singular_values();
    let inertia = model.inertia_kg_m2();
    let has_payload = model.missing_force_data() != Some(platform::ForceData::Payload);
    let has_force_limit = model.force_limit_n().is_finite();
    let reach = match platform::workspace_of(model, 0.0) {
        Ok(workspace) => Some(Reach::of(&workspace)),
        Err(error) => {
            eprintln!("warning: no reach to print: {error}");
            None
        }
    };
    Ok(Description {
        name: model.name().to_string(),
        actuator_kind: model.actuator_kind().name(),
        base_joints_m: model
            .base_joints_m()
            .iter()
            .map(|joint| (*joint).into())
            .collect(),
        platform_joints_m: model
            .platform_joints_m()
            .iter()
            .map(|joint| (*joint).into())
            .collect(),
        neutral_height_m: model.neutral_height_m(),
        stroke_m: arms.is_none().then(|| model.stroke_m()),
        force_limit_n: has_force_limit.then(|| model.force_limit_n()),
        velocity_limit_mps: model.velocity_limit_mps(),
        mass_kg: has_payload.then(|| model.mass_kg()),
        centre_of_mass_m: has_payload.then(|| model.centre_of_mass_m().into()),
        inertia_kg_m2: has_payload
            .then(|| std::array::from_fn(|row| std::array::from_fn(|col| inertia[(row, col)]))),
        neutral_legs_m: arms.is_none().then(|| neutral.lengths_m.into()),
        neutral_static_leg_forces_n: static_forces,
        neutral_jacobian_condition: singular_values.max() / singular_values.min(),
        arms: arms.map(|arms| {
            arms.arms()
                .iter()
                .map(|arm| {
                    let limits = arm.limits_rad();
                    ArmDescription {
                        motor_m: arm.motor_m().into(),
                        axis: arm.axis().into(),
                        zero_direction: arm.zero_direction().into(),
                        arm_length_m: arm.arm_length_m(),
                        rod_length_m: arm.rod_length_m(),
                        limits_rad: limits,
                        limits_deg: limits.map(f64::to_degrees),
                        branch: arm.branch(),
                    }
                })
                .collect()
        }),
        neutral_arm_angles: match arms {
            Some(_) => Some(Angles::of(&model.arm_angles(&Pose::zeros())?.angles_rad)),
            None => None,
        },
        neutral_travel: model.actuator_travel(&Pose::zeros())?.into(),
        reach,
    })
}

fn write_text(description: &Description, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "{}", description.name)?;
    writeln!(
        out,
        "  actuators          {} ({})",
        description.actuator_kind,
        if description.neutral_static_leg_forces_n.is_some() {
            "force-driven: payload and force limit given"
        } else {
            "position-driven"
        }
    )?;
    writeln!(
        out,
        "  neutral height     {:.4} m",
        description.neutral_height_m
    )?;
    if let Some(stroke) = description.stroke_m {
        writeln!(
            out,
            "  stroke             {:.4} to {:.4} m (joint to joint)",
            stroke[0], stroke[1]
        )?;
    }
    if let Some(force_limit_n) = description.force_limit_n {
        writeln!(out, "  force limit        {force_limit_n:.1} N per leg")?;
    }
    writeln!(
        out,
        "  velocity limit     {:.3} m/s per {}",
        description.velocity_limit_mps,
        if description.arms.is_some() {
            "arm tip"
        } else {
            "leg"
        }
    )?;
    if let Some(mass_kg) = description.mass_kg {
        writeln!(out, "  payload            {mass_kg:.2} kg")?;
    }
    writeln!(
        out,
        "  Jacobian condition {:.2} at neutral",
        description.neutral_jacobian_condition
    )?;
    match (&description.arms, &description.neutral_arm_angles) {
        (Some(arms), Some(angles)) => {
            writeln!(
                out,
                "  arm  motor (m)                  arm (m)  rod (m)  limits (deg)       neutral angle  travel"
            )?;
            for (index, arm) in arms.iter().enumerate() {
                let [mx, my, mz] = arm.motor_m;
                writeln!(
                    out,
                    "  {}    [{mx:7.4} {my:7.4} {mz:7.4}]   {:.4}   {:.4}   [{:7.2}, {:7.2}]   {:8.3} deg   {:+.3}",
                    index + 1,
                    arm.arm_length_m,
                    arm.rod_length_m,
                    arm.limits_deg[0],
                    arm.limits_deg[1],
                    angles.deg[index],
                    description.neutral_travel[index]
                )?;
            }
        }
        _ => {
            writeln!(
                out,
                "  leg  base joint (m)              platform joint (m)        neutral length  static force  travel"
            )?;
            for leg in 0..6 {
                let [bx, by, bz] = description.base_joints_m[leg];
                let [px, py, pz] = description.platform_joints_m[leg];
                let length = description
                    .neutral_legs_m
                    .map_or(f64::NAN, |legs| legs[leg]);
                let force = description
                    .neutral_static_leg_forces_n
                    .map_or("       -".to_string(), |forces| {
                        format!("{:8.2}", forces[leg])
                    });
                writeln!(
                    out,
                    "  {}    [{bx:7.4} {by:7.4} {bz:7.4}]   [{px:7.4} {py:7.4} {pz:7.4}]   {length:.4} m        {force} N    {:+.3}",
                    leg + 1,
                    description.neutral_travel[leg]
                )?;
            }
        }
    }
    if let Some(reach) = &description.reach {
        write_reach(reach, out)?;
    }
    Ok(())
}

fn write_reach(reach: &Reach, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(
        out,
        "  reach from neutral, each axis alone, keeping {:.1}% of the travel at both ends:",
        100.0 * reach.margin
    )?;
    for (axis, name) in POSE_ELEMENTS.iter().enumerate() {
        let [minus, plus] = reach.single_axis[name];
        let (unit, scale) = if axis < 3 {
            ("mm", 1e3)
        } else {
            ("deg", 1f64.to_degrees())
        };
        writeln!(
            out,
            "    {name:<5}  -{:8.2} / +{:8.2} {unit}    largest box +-{:.2} {unit}",
            minus * scale,
            plus * scale,
            reach.box_half_widths[axis] * scale
        )?;
    }
    Ok(())
}

/// `platform fit`: fits the rig of `input`, prints the values and, with `path`,
/// writes the config, loaded and its cueing built before it is written.
fn fit(
    input: Option<&Path>,
    margin: f64,
    path: Option<&Path>,
    json: bool,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    let (text, source) = match input {
        Some(input) => (
            std::fs::read_to_string(input)
                .with_context(|| format!("cannot read config {}", input.display()))?,
            input.display().to_string(),
        ),
        None => (
            platform::REFERENCE_HEXAPOD_TOML.to_string(),
            "the reference hexapod".to_string(),
        ),
    };
    let platform =
        PlatformConfig::from_toml(&text).with_context(|| format!("invalid config {source}"))?;
    let fitted =
        platform::fit(&platform, margin).with_context(|| format!("cannot fit {source}"))?;
    let written = match path {
        Some(path) => {
            let fitted_text = fitted_config(&text, &source, &fitted)?;
            let loaded = pipeline::config::load_text(&fitted_text, &path.display().to_string())
                .context("the fitted config does not load")?;
            if loaded.model.crank_arms().is_none() {
                loaded
                    .build_cueing()
                    .context("the fitted config's cueing cannot be built")?;
            }
            std::fs::write(path, fitted_text)
                .with_context(|| format!("cannot write {}", path.display()))?;
            Some(path.display().to_string())
        }
        None => None,
    };
    let output = FitOutput {
        neutral_height_m: fitted.neutral_height_m,
        neutral_travel: fitted.model.actuator_travel(&Pose::zeros())?.into(),
        reach: Reach::of(&fitted.workspace),
        written,
    };
    if json {
        writeln!(out, "{}", serde_json::to_string_pretty(&output)?)?;
    } else {
        writeln!(out, "{}", fitted.model.name())?;
        writeln!(
            out,
            "  neutral height     {:.4} m (actuators' travel at neutral {:+.3} to {:+.3})",
            output.neutral_height_m,
            output
                .neutral_travel
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
            output
                .neutral_travel
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max)
        )?;
        write_reach(&output.reach, out)?;
        if let Some(written) = &output.written {
            writeln!(out, "  wrote {written}")?;
        }
    }
    Ok(())
}

/// A crank rig's washout axis limits are at most this many times the largest
/// box: each axis alone reaches much further, but the rods' reach binds on
/// combinations (a held tilt with a translation), so limits at the single-axis
/// reach leave the references out of reach on most steps of a flight.
const CRANK_AXIS_LIMIT_BOXES: f64 = 2.0;

/// `text` with the fitted neutral height, `[envelope] pose` (the box) and the
/// washout's axis limits (the single-axis reach, each axis's smaller side; on a
/// crank rig at most [`CRANK_AXIS_LIMIT_BOXES`] times the box),
/// stroke or arm-angle margin, leg or arm speed and tilt limits made to fit.
/// Comments are not kept.
fn fitted_config(text: &str, source: &str, fitted: &platform::RigFit) -> anyhow::Result<String> {
    let mut file =
        platform::parse_file(text).with_context(|| format!("invalid config {source}"))?;
    let washout = cueing::WashoutConfig::from_toml(text)
        .with_context(|| format!("invalid config {source}"))?;
    let workspace = &fitted.workspace;
    let model = &fitted.model;
    let crank = model.crank_arms().is_some();
    let reach: [f64; 6] = std::array::from_fn(|axis| {
        let alone = workspace.single_axis[axis][0].min(workspace.single_axis[axis][1]);
        if crank {
            alone.min(CRANK_AXIS_LIMIT_BOXES * workspace.box_half_widths[axis])
        } else {
            alone
        }
    });
    let array = |values: &[f64]| {
        toml::Value::Array(
            values
                .iter()
                .map(|value| toml::Value::Float(*value))
                .collect(),
        )
    };
    let table = |file: &mut toml::Table, key: &str| -> anyhow::Result<toml::Table> {
        match file.remove(key) {
            None => Ok(toml::Table::new()),
            Some(toml::Value::Table(table)) => Ok(table),
            Some(_) => anyhow::bail!("invalid config {source}: `{key}` is not a table"),
        }
    };
    let mut geometry = table(&mut file, "geometry")?;
    geometry.insert(
        "neutral_height_m".into(),
        toml::Value::Float(fitted.neutral_height_m),
    );
    file.insert("geometry".into(), toml::Value::Table(geometry));
    let mut envelope = table(&mut file, "envelope")?;
    envelope.insert("pose".into(), array(&workspace.box_half_widths));
    file.insert("envelope".into(), toml::Value::Table(envelope));
    {
        let mut washout_table = table(&mut file, "washout")?;
        let mut limits = match washout_table.remove("workspace") {
            Some(toml::Value::Table(table)) => table,
            _ => toml::Table::new(),
        };
        limits.insert("translation_limit_m".into(), array(&reach[..3]));
        limits.insert("rotation_limit_rad".into(), array(&reach[3..]));
        // The margin is a share of each actuator's travel: of the stroke, or of
        // the narrowest arm's angle range.
        let travel = model
            .actuator_limits()
            .iter()
            .map(|[low, high]| high - low)
            .fold(f64::INFINITY, f64::min);
        let (margin_key, speed_key, speed) = match model.crank_arms() {
            None => (
                "stroke_margin_m",
                "leg_speed_limit_mps",
                washout.workspace.leg_speed_limit_mps,
            ),
            Some(_) => (
                "arm_angle_margin_rad",
                "arm_speed_limit_rad_s",
                washout.workspace.arm_speed_limit_rad_s,
            ),
        };
        limits.insert(
            margin_key.into(),
            toml::Value::Float(workspace.margin * travel),
        );
        limits.insert(
            speed_key.into(),
            toml::Value::Float(speed.min(model.actuator_speed_limit())),
        );
        washout_table.insert("workspace".into(), toml::Value::Table(limits));
        let mut tilt = match washout_table.remove("tilt") {
            Some(toml::Value::Table(table)) => table,
            _ => toml::Table::new(),
        };
        // The tilt must stay below the roll and pitch limits.
        tilt.insert(
            "angle_limit_rad".into(),
            toml::Value::Float(
                washout
                    .tilt
                    .angle_limit_rad
                    .min(0.9 * reach[3].min(reach[4])),
            ),
        );
        washout_table.insert("tilt".into(), toml::Value::Table(tilt));
        file.insert("washout".into(), toml::Value::Table(washout_table));
    }
    let body = toml::to_string(&file).context("cannot write the fitted config")?;
    Ok(format!(
        "# Written by `motioncue platform fit --margin {}` from {source}: the neutral\n\
         # height centres the actuators; [envelope] pose is the largest box the rig\n\
         # reaches and [washout.workspace] the reach along each axis (on a crank rig\n\
         # at most twice the box), both keeping the margin (a fraction of each\n\
         # actuator's travel) free at both ends.\n\n{body}",
        workspace.margin
    ))
}
