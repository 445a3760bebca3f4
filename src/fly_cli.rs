//! `motioncue fly`: JSBSim, washout, controller and plant in one process.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use controller::Scheme;
use cueing::CueInput;
use cueing::perception::{MotionSample, fidelity};
use jsbsim_bridge::{Fdm, PilotMotion, data_root};
use serde::Serialize;

use crate::config::ConfigArg;
use crate::pipeline::{CueRecord, Pipeline};
use crate::plots::{self, Panel, Series};

#[derive(Debug, Args)]
pub struct FlyArgs {
    /// Aircraft to load (with --ic); a script names its own.
    #[arg(long, value_name = "NAME")]
    aircraft: Option<String>,
    /// JSBSim script; resolved against the working directory, then JSBSim's data root.
    #[arg(long, value_name = "PATH", conflicts_with = "ic")]
    script: Option<PathBuf>,
    /// Initial-conditions file for --aircraft, resolved like --script.
    #[arg(long, value_name = "PATH")]
    ic: Option<PathBuf>,
    /// Simulated seconds; the script's own end when absent (60 s without a script).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Run as fast as possible (the default).
    #[arg(long, conflicts_with = "realtime")]
    batch: bool,
    /// Pace to the wall clock.
    #[arg(long)]
    realtime: bool,
    #[command(flatten)]
    config: ConfigArg,
    /// Control scheme: CTC, CTCRTS, FDORTS or FDORTS-DP.
    #[arg(long, default_value = "FDORTS-DP")]
    scheme: Scheme,
    /// FDM rate (Hz).
    #[arg(long, default_value_t = 120.0)]
    fdm_rate: f64,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/fly")]
    out: PathBuf,
}

#[derive(Serialize)]
struct FlySummary {
    aircraft_source: String,
    scheme: String,
    duration_s: f64,
    wall_clock_s: f64,
    real_time_factor: f64,
    fdm_rate_hz: f64,
    control_rate_hz: f64,
    saturated_fraction: f64,
    max_abs_leg_force_n: f64,
    force_limit_n: f64,
    leg_length_range_m: [f64; 2],
    stroke_m: [f64; 2],
    rejected_inputs: u64,
    fidelity: cueing::perception::FidelityReport,
}

pub fn run(args: FlyArgs, out: &mut impl Write) -> anyhow::Result<()> {
    let loaded = args.config.load()?;
    if !(args.fdm_rate.is_finite() && (10.0..=2000.0).contains(&args.fdm_rate)) {
        anyhow::bail!(
            "--fdm-rate {} is out of range: expected 10 to 2000 Hz",
            args.fdm_rate
        );
    }
    if let Some(duration) = args.duration
        && !(duration.is_finite() && duration > 0.0 && duration <= 86_400.0)
    {
        anyhow::bail!("--duration {duration} is out of range: expected 0 to 86400 s");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let root = data_root();
    let mut fdm = Fdm::new(&root)?;
    fdm.set_output_path(&args.out)?;
    let source = match (&args.script, &args.aircraft, &args.ic) {
        (Some(script), _, _) => {
            fdm.load_script(script)?;
            format!("script {}", script.display())
        }
        (None, Some(aircraft), ic) => {
            fdm.load_model(aircraft)?;
            let ic = ic
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("aircraft/{aircraft}/reset00.xml")));
            fdm.load_ic(&ic)?;
            format!("aircraft {aircraft}, initial conditions {}", ic.display())
        }
        (None, None, Some(_)) => anyhow::bail!("--ic needs --aircraft"),
        (None, None, None) => {
            fdm.load_script(Path::new("scripts/c1723.xml"))?;
            "script scripts/c1723.xml (c172x take-off)".to_string()
        }
    };
    fdm.disable_output()?;
    fdm.set_dt(1.0 / args.fdm_rate)?;
    fdm.run_ic()?;
    let duration_s = args
        .duration
        .unwrap_or(if args.script.is_some() || args.aircraft.is_none() {
            f64::INFINITY
        } else {
            60.0
        });

    let mut pipeline = Pipeline::new(&loaded, args.scheme)?;
    let pilot = PilotMotion::new(&fdm)?;
    let fdm_dt = 1.0 / args.fdm_rate;
    let progress = progress_bar(duration_s);
    let started = Instant::now();

    let mut aircraft_csv = String::from("t,fx,fy,fz,p,q,r\n");
    let mut platform_csv = String::from(PLATFORM_HEADER);
    platform_csv.push('\n');
    let mut records: Vec<CueRecord> = Vec::new();
    let mut fdm_steps: u64 = 0;
    let mut motion = pilot.read(&fdm);
    let mut script_running = true;
    write_motion_row(&mut aircraft_csv, fdm.time_s(), &motion);
    loop {
        let time_s = pipeline.time_s();
        if time_s >= duration_s {
            break;
        }
        // Step the FDM to the control clock.
        if time_s + 1e-12 >= (fdm_steps + 1) as f64 * fdm_dt {
            if !fdm.step()? {
                script_running = false;
            }
            fdm_steps += 1;
            motion = pilot.read(&fdm);
            write_motion_row(&mut aircraft_csv, fdm.time_s(), &motion);
            if fdm_steps.is_multiple_of(120) {
                progress.set_position(time_s as u64);
            }
            if args.realtime {
                let target = Duration::from_secs_f64(time_s);
                if let Some(wait) = target.checked_sub(started.elapsed()) {
                    std::thread::sleep(wait);
                }
            }
        }
        if !script_running {
            break;
        }
        let input = CueInput {
            specific_force_mps2: motion.specific_force_body_mps2,
            angular_velocity_rad_s: motion.angular_velocity_body_rad_s,
        };
        if let Some(record) = pipeline.tick(&input)? {
            write_platform_row(&mut platform_csv, &record);
            records.push(record);
        }
    }
    progress.finish_and_clear();
    let wall_clock_s = started.elapsed().as_secs_f64();
    let simulated_s = pipeline.time_s();

    std::fs::write(args.out.join("aircraft_motion.csv"), aircraft_csv)
        .context("aircraft_motion.csv")?;
    std::fs::write(args.out.join("platform.csv"), platform_csv).context("platform.csv")?;
    let summary = summarise(
        &records,
        &pipeline,
        &source,
        args.scheme,
        simulated_s,
        wall_clock_s,
        args.fdm_rate,
        &loaded,
    )?;
    std::fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )
    .context("summary.json")?;
    draw_plots(&args.out, &records, &pipeline)?;

    writeln!(
        out,
        "flew {source} for {:.1} s in {:.2} s: {:.0}x real time",
        simulated_s, wall_clock_s, summary.real_time_factor
    )?;
    writeln!(
        out,
        "scheme {}, saturated {:.2}% of ticks, largest leg force {:.0} N of {:.0} N",
        summary.scheme,
        summary.saturated_fraction * 100.0,
        summary.max_abs_leg_force_n,
        summary.force_limit_n
    )?;
    writeln!(
        out,
        "legs {:.3} to {:.3} m of stroke {:.3} to {:.3} m; {} inputs rejected",
        summary.leg_length_range_m[0],
        summary.leg_length_range_m[1],
        summary.stroke_m[0],
        summary.stroke_m[1],
        summary.rejected_inputs
    )?;
    let f = &summary.fidelity;
    writeln!(
        out,
        "fidelity (perceived, platform vs aircraft): specific force correlation x {:.2} y {:.2} z {:.2}; rotation x {:.2} y {:.2} z {:.2}",
        f.specific_force.x.correlation,
        f.specific_force.y.correlation,
        f.specific_force.z.correlation,
        f.rotation.x.correlation,
        f.rotation.y.correlation,
        f.rotation.z.correlation
    )?;
    writeln!(out, "wrote {}", args.out.display())?;
    Ok(())
}

fn progress_bar(duration_s: f64) -> indicatif::ProgressBar {
    let length = if duration_s.is_finite() {
        duration_s as u64
    } else {
        0
    };
    let bar = indicatif::ProgressBar::new(length);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} s simulated ({elapsed})")
    {
        bar.set_style(style);
    }
    bar
}

fn write_motion_row(text: &mut String, time_s: f64, motion: &ipc::AircraftMotion) {
    use std::fmt::Write as _;
    let [fx, fy, fz] = motion.specific_force_body_mps2;
    let [p, q, r] = motion.angular_velocity_body_rad_s;
    let _ = writeln!(text, "{time_s},{fx},{fy},{fz},{p},{q},{r}");
}

const PLATFORM_HEADER: &str = "t,ref_x,ref_y,ref_z,ref_roll,ref_pitch,ref_yaw,shaped_x,shaped_y,shaped_z,shaped_roll,shaped_pitch,shaped_yaw,actual_x,actual_y,actual_z,actual_roll,actual_pitch,actual_yaw,leg_m_1,leg_m_2,leg_m_3,leg_m_4,leg_m_5,leg_m_6,force_n_1,force_n_2,force_n_3,force_n_4,force_n_5,force_n_6,saturated_mask";

fn write_platform_row(text: &mut String, record: &CueRecord) {
    use std::fmt::Write as _;
    let _ = write!(text, "{}", record.time_s);
    for vector in [
        record.cue.reference.pose.as_slice(),
        record.control.desired.pose.as_slice(),
        record.truth.pose.as_slice(),
        record.truth.leg_lengths_m.as_slice(),
        record.control.force_command_n.as_slice(),
    ] {
        for value in vector {
            let _ = write!(text, ",{value}");
        }
    }
    let _ = writeln!(text, ",{}", record.control.saturated_mask);
}

#[allow(clippy::too_many_arguments)]
fn summarise(
    records: &[CueRecord],
    pipeline: &Pipeline,
    source: &str,
    scheme: Scheme,
    simulated_s: f64,
    wall_clock_s: f64,
    fdm_rate_hz: f64,
    loaded: &crate::config::LoadedConfig,
) -> anyhow::Result<FlySummary> {
    anyhow::ensure!(
        !records.is_empty(),
        "the flight ended before the first reference"
    );
    let aircraft: Vec<MotionSample> = records
        .iter()
        .map(|r| MotionSample {
            specific_force_mps2: r.aircraft.specific_force_mps2,
            angular_velocity_rad_s: r.aircraft.angular_velocity_rad_s,
        })
        .collect();
    let achieved: Vec<MotionSample> = records.iter().map(|r| r.achieved).collect();
    let fidelity = fidelity(1.0 / loaded.washout.rate_hz, &aircraft, &achieved)?;
    let saturated = records
        .iter()
        .filter(|r| r.control.saturated_mask != 0)
        .count();
    let max_force = records
        .iter()
        .map(|r| r.control.force_command_n.amax())
        .fold(0.0, f64::max);
    let shortest = records
        .iter()
        .map(|r| r.truth.leg_lengths_m.min())
        .fold(f64::INFINITY, f64::min);
    let longest = records
        .iter()
        .map(|r| r.truth.leg_lengths_m.max())
        .fold(f64::NEG_INFINITY, f64::max);
    let model = pipeline.model();
    Ok(FlySummary {
        aircraft_source: source.to_string(),
        scheme: scheme.name().to_string(),
        duration_s: simulated_s,
        wall_clock_s,
        real_time_factor: simulated_s / wall_clock_s.max(1e-9),
        fdm_rate_hz,
        control_rate_hz: 1.0 / loaded.platform.controller.control_period_s,
        saturated_fraction: saturated as f64 / records.len() as f64,
        max_abs_leg_force_n: max_force,
        force_limit_n: model.force_limit_n(),
        leg_length_range_m: [shortest, longest],
        stroke_m: model.stroke_m(),
        rejected_inputs: pipeline.rejected_inputs(),
        fidelity,
    })
}

fn draw_plots(dir: &Path, records: &[CueRecord], pipeline: &Pipeline) -> anyhow::Result<()> {
    let series = |name: &str, value: &dyn Fn(&CueRecord) -> f64| Series {
        name: name.to_string(),
        points: records.iter().map(|r| (r.time_s, value(r))).collect(),
        dashed: false,
    };
    let axes = ["x", "y", "z"];
    let force_panels: Vec<Panel> = (0..3)
        .map(|axis| Panel {
            title: format!("specific force {}", axes[axis]),
            y_label: "m/s^2".into(),
            series: vec![
                series("aircraft", &|r| r.aircraft.specific_force_mps2[axis]),
                series("platform (achieved, at the head)", &|r| {
                    r.achieved.specific_force_mps2[axis]
                }),
            ],
            limits: Vec::new(),
        })
        .collect();
    plots::draw(
        &dir.join("specific_force.png"),
        "Aircraft and platform specific force",
        "t (s)",
        &force_panels,
    )?;
    let tilt = Panel {
        title: "tilt coordination".into(),
        y_label: "rad".into(),
        series: vec![
            series("roll tilt", &|r| r.cue.tilt_rad[0]),
            series("pitch tilt", &|r| r.cue.tilt_rad[1]),
            series("platform roll", &|r| r.truth.pose[3]),
            series("platform pitch", &|r| r.truth.pose[4]),
        ],
        limits: Vec::new(),
    };
    plots::draw(&dir.join("tilt.png"), "Tilt", "t (s)", &[tilt])?;
    let model = pipeline.model();
    let [min_m, max_m] = model.stroke_m();
    let legs = Panel {
        title: "leg lengths".into(),
        y_label: "m".into(),
        series: (0..6)
            .map(|leg| series(&format!("leg {}", leg + 1), &|r| r.truth.leg_lengths_m[leg]))
            .collect(),
        limits: vec![
            (min_m, format!("stroke min {min_m} m")),
            (max_m, format!("stroke max {max_m} m")),
        ],
    };
    plots::draw(
        &dir.join("legs.png"),
        "Leg lengths against stroke",
        "t (s)",
        &[legs],
    )?;
    let limit = model.force_limit_n();
    let forces = Panel {
        title: "leg forces".into(),
        y_label: "N".into(),
        series: (0..6)
            .map(|leg| {
                series(&format!("leg {}", leg + 1), &|r| {
                    r.control.force_command_n[leg]
                })
            })
            .collect(),
        limits: vec![
            (limit, format!("+{limit} N limit")),
            (-limit, format!("-{limit} N limit")),
        ],
    };
    plots::draw(
        &dir.join("forces.png"),
        "Leg forces against the limit",
        "t (s)",
        &[forces],
    )
}
