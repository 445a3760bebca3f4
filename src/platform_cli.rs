//! `motioncue platform`: describe a geometry and run its kinematics from the shell.

use std::io::Write;

use anyhow::Context;
use clap::Subcommand;
use platform::{ForwardKinematics, LegVector, PlatformModel, Pose};

use crate::args::ConfigArg;
use serde::Serialize;

#[derive(Debug, Subcommand)]
pub enum PlatformCommand {
    /// Print the geometry, limits and mass properties.
    Describe {
        #[command(flatten)]
        config: ConfigArg,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Leg lengths for a pose relative to neutral (m, rad).
    Ik {
        #[command(flatten)]
        config: ConfigArg,
        /// x y z roll pitch yaw, relative to the neutral pose (m and rad).
        #[arg(long, num_args = 6, value_names = ["X", "Y", "Z", "ROLL", "PITCH", "YAW"], allow_hyphen_values = true, required = true)]
        pose: Vec<f64>,
    },
    /// The pose relative to neutral for six leg lengths (m).
    Fk {
        #[command(flatten)]
        config: ConfigArg,
        /// Joint-to-joint lengths of legs 1 to 6 (m).
        #[arg(long, num_args = 6, value_names = ["L1", "L2", "L3", "L4", "L5", "L6"], allow_hyphen_values = true, required = true)]
        legs: Vec<f64>,
    },
}

#[derive(Serialize)]
struct Description {
    name: String,
    base_joints_m: Vec<[f64; 3]>,
    platform_joints_m: Vec<[f64; 3]>,
    neutral_height_m: f64,
    stroke_m: [f64; 2],
    force_limit_n: f64,
    velocity_limit_mps: f64,
    mass_kg: f64,
    centre_of_mass_m: [f64; 3],
    inertia_kg_m2: [[f64; 3]; 3],
    neutral_legs_m: [f64; 6],
    neutral_static_leg_forces_n: [f64; 6],
    neutral_jacobian_condition: f64,
}

#[derive(Serialize)]
struct IkOutput {
    legs_m: [f64; 6],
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

pub fn run(command: PlatformCommand, out: &mut impl Write) -> anyhow::Result<()> {
    match command {
        PlatformCommand::Describe { config, json } => {
            let model = config.load()?.model;
            let description = describe(&model)?;
            if json {
                writeln!(out, "{}", serde_json::to_string_pretty(&description)?)?;
            } else {
                write_text(&description, out)?;
            }
        }
        PlatformCommand::Ik { config, pose } => {
            let model = config.load()?.model;
            let pose = Pose::from_column_slice(&pose);
            let legs = model
                .inverse_kinematics(&pose)
                .context("pose is not reachable")?;
            let legs_m: [f64; 6] = legs.lengths_m.into();
            writeln!(out, "{}", serde_json::to_string(&IkOutput { legs_m })?)?;
        }
        PlatformCommand::Fk { config, legs } => {
            let model = config.load()?.model;
            let lengths = LegVector::from_column_slice(&legs);
            let pose = ForwardKinematics::new()
                .solve(&model, &lengths)
                .context("leg lengths are not reachable")?;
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
    }
    Ok(())
}

fn describe(model: &PlatformModel) -> anyhow::Result<Description> {
    let neutral = model.legs(&Pose::zeros());
    let static_forces = model.static_leg_forces(&neutral)?;
    let singular_values = neutral.jacobian.singular_values();
    let inertia = model.inertia_kg_m2();
    Ok(Description {
        name: model.name().to_string(),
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
        stroke_m: model.stroke_m(),
        force_limit_n: model.force_limit_n(),
        velocity_limit_mps: model.velocity_limit_mps(),
        mass_kg: model.mass_kg(),
        centre_of_mass_m: model.centre_of_mass_m().into(),
        inertia_kg_m2: std::array::from_fn(|row| std::array::from_fn(|col| inertia[(row, col)])),
        neutral_legs_m: neutral.lengths_m.into(),
        neutral_static_leg_forces_n: static_forces.into(),
        neutral_jacobian_condition: singular_values.max() / singular_values.min(),
    })
}

fn write_text(description: &Description, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "{}", description.name)?;
    writeln!(
        out,
        "  neutral height     {:.4} m",
        description.neutral_height_m
    )?;
    writeln!(
        out,
        "  stroke             {:.4} to {:.4} m (joint to joint)",
        description.stroke_m[0], description.stroke_m[1]
    )?;
    writeln!(
        out,
        "  force limit        {:.1} N per leg",
        description.force_limit_n
    )?;
    writeln!(
        out,
        "  velocity limit     {:.3} m/s per leg",
        description.velocity_limit_mps
    )?;
    writeln!(out, "  payload            {:.2} kg", description.mass_kg)?;
    writeln!(
        out,
        "  Jacobian condition {:.2} at neutral",
        description.neutral_jacobian_condition
    )?;
    writeln!(
        out,
        "  leg  base joint (m)              platform joint (m)        neutral length  static force"
    )?;
    for leg in 0..6 {
        let [bx, by, bz] = description.base_joints_m[leg];
        let [px, py, pz] = description.platform_joints_m[leg];
        writeln!(
            out,
            "  {}    [{bx:7.4} {by:7.4} {bz:7.4}]   [{px:7.4} {py:7.4} {pz:7.4}]   {:.4} m        {:8.2} N",
            leg + 1,
            description.neutral_legs_m[leg],
            description.neutral_static_leg_forces_n[leg]
        )?;
    }
    Ok(())
}
