//! The one set of plots of a run, drawn the same way whether the run's
//! signals come from a live run's recorder (`fly`, `listen`, `replay`) or
//! from its log (`plot`): [`draw_run_plots`] writes [`RUN_PLOTS`].

use std::path::Path;

use crate::plots::{self, Panel, Series};

/// `(t s, value)` points of one signal.
pub type Trace = Vec<(f64, f64)>;

/// A run's signals, in SI units (m, rad, N), wherever they come from.
pub struct RunSignals {
    /// The aircraft's specific force at the head, body x y z (m/s^2).
    pub aircraft_force: [Trace; 3],
    /// The aircraft's angular velocity p q r (rad/s).
    pub aircraft_rate: [Trace; 3],
    /// The platform's specific force at the head (m/s^2).
    pub platform_force: [Trace; 3],
    /// What `platform_force` is: achieved (from the plant) or commanded (from
    /// the references).
    pub platform_force_name: &'static str,
    /// The cueing's reference pose, x y z roll pitch yaw.
    pub reference_pose: [Trace; 6],
    /// The controller's shaped target pose (or, driving by position, the
    /// commanded pose).
    pub shaped_pose: [Trace; 6],
    /// What `shaped_pose` is: `shaped` or `commanded`.
    pub shaped_name: &'static str,
    /// The pose reached.
    pub achieved_pose: [Trace; 6],
    /// What `achieved_pose` is: the plant's true pose, or the measured one.
    pub achieved_name: &'static str,
    /// Reference minus achieved pose, sample by sample.
    pub tracking_error: [Trace; 6],
    /// The tilt-coordination part of roll and pitch, where it is known.
    pub tilt: Option<[Trace; 2]>,
    pub leg_length: [Trace; 6],
    pub leg_force: [Trace; 6],
}

/// The files [`draw_run_plots`] writes, in this order.
pub const RUN_PLOTS: [&str; 7] = [
    "aircraft.png",
    "specific_force.png",
    "tilt.png",
    "pose.png",
    "tracking_error.png",
    "legs.png",
    "forces.png",
];

const POSE_AXES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// `trace` scaled by `factor` (to mm, degrees).
fn scaled(trace: &Trace, factor: f64) -> Trace {
    trace.iter().map(|&(t, v)| (t, v * factor)).collect()
}

fn series(name: &str, trace: &Trace, factor: f64) -> Series {
    Series {
        name: name.to_string(),
        points: scaled(trace, factor),
        dashed: false,
    }
}

fn panel(title: String, y_label: &str, series: Vec<Series>) -> Panel {
    Panel {
        title,
        y_label: y_label.into(),
        series,
        limits: Vec::new(),
        markers: Vec::new(),
    }
}

/// Pose axis `axis` in mm or degrees: the factor and the unit.
fn pose_unit(axis: usize) -> (f64, &'static str) {
    if axis < 3 {
        (1e3, "mm")
    } else {
        (1f64.to_degrees(), "deg")
    }
}

/// Draws the run's plots into `dir` against `stroke_m` and `force_limit_n`;
/// returns the file names ([`RUN_PLOTS`]).
pub fn draw_run_plots(
    dir: &Path,
    signals: &RunSignals,
    stroke_m: [f64; 2],
    force_limit_n: f64,
) -> anyhow::Result<Vec<&'static str>> {
    draw_motion_plots(dir, signals)?;
    let per_leg = |traces: &[Trace; 6]| -> Vec<Series> {
        (0..6)
            .map(|leg| series(&format!("leg {}", leg + 1), &traces[leg], 1.0))
            .collect()
    };
    plots::draw_legs(dir, per_leg(&signals.leg_length), stroke_m)?;
    plots::draw_leg_forces(dir, per_leg(&signals.leg_force), force_limit_n)?;
    Ok(RUN_PLOTS.to_vec())
}

/// The first five of [`RUN_PLOTS`]: the aircraft, the specific force, the
/// tilt, the pose and the tracking error (no legs or forces).
pub fn draw_motion_plots(dir: &Path, signals: &RunSignals) -> anyhow::Result<()> {
    let deg = 1f64.to_degrees();
    let force_axes = ["x", "y", "z"];
    let mut aircraft: Vec<Panel> = (0..3)
        .map(|axis| {
            panel(
                format!("aircraft specific force {}", force_axes[axis]),
                "m/s^2",
                vec![series("aircraft", &signals.aircraft_force[axis], 1.0)],
            )
        })
        .collect();
    aircraft.extend((0..3).map(|axis| {
        panel(
            format!("aircraft angular velocity {}", ["p", "q", "r"][axis]),
            "deg/s",
            vec![series("aircraft", &signals.aircraft_rate[axis], deg)],
        )
    }));
    plots::draw(
        &dir.join(RUN_PLOTS[0]),
        "Aircraft motion at the pilot's head",
        "t (s)",
        &aircraft,
    )?;

    let forces: Vec<Panel> = (0..3)
        .map(|axis| {
            panel(
                format!("specific force {}", force_axes[axis]),
                "m/s^2",
                vec![
                    series("aircraft", &signals.aircraft_force[axis], 1.0),
                    series(
                        signals.platform_force_name,
                        &signals.platform_force[axis],
                        1.0,
                    ),
                ],
            )
        })
        .collect();
    plots::draw(
        &dir.join(RUN_PLOTS[1]),
        "Aircraft and platform specific force",
        "t (s)",
        &forces,
    )?;

    let tilt: Vec<Panel> = [(3, "roll"), (4, "pitch")]
        .into_iter()
        .enumerate()
        .map(|(index, (axis, name))| {
            let mut lines = Vec::new();
            let title = match &signals.tilt {
                Some(tilt) => {
                    lines.push(series(&format!("{name} tilt"), &tilt[index], deg));
                    format!("{name}: tilt coordination and platform")
                }
                None => format!("{name} (the tilt-coordination part is not in the log)"),
            };
            lines.push(series(
                &format!("reference {name}"),
                &signals.reference_pose[axis],
                deg,
            ));
            lines.push(series(
                &format!("{} {name}", signals.achieved_name),
                &signals.achieved_pose[axis],
                deg,
            ));
            panel(title, "deg", lines)
        })
        .collect();
    plots::draw(&dir.join(RUN_PLOTS[2]), "Tilt", "t (s)", &tilt)?;

    let pose: Vec<Panel> = (0..6)
        .map(|axis| {
            let (factor, unit) = pose_unit(axis);
            panel(
                POSE_AXES[axis].to_string(),
                unit,
                vec![
                    series("reference", &signals.reference_pose[axis], factor),
                    series(signals.shaped_name, &signals.shaped_pose[axis], factor),
                    series(signals.achieved_name, &signals.achieved_pose[axis], factor),
                ],
            )
        })
        .collect();
    plots::draw(
        &dir.join(RUN_PLOTS[3]),
        &format!(
            "Platform pose: reference, {} and {}",
            signals.shaped_name, signals.achieved_name
        ),
        "t (s)",
        &pose,
    )?;

    let errors: Vec<Panel> = (0..6)
        .map(|axis| {
            let (factor, unit) = pose_unit(axis);
            panel(
                format!("{} tracking error", POSE_AXES[axis]),
                unit,
                vec![series(
                    &format!("reference - {}", signals.achieved_name),
                    &signals.tracking_error[axis],
                    factor,
                )],
            )
        })
        .collect();
    plots::draw(
        &dir.join(RUN_PLOTS[4]),
        &format!(
            "Tracking error: reference minus {} pose",
            signals.achieved_name
        ),
        "t (s)",
        &errors,
    )?;
    Ok(())
}
