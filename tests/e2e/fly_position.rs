//! `motioncue fly` on position-driven rigs: the hobby crank-arm rig and a
//! linear rig without a payload fly the default take-off on the simulated
//! position-driven base. Checked from the files written: every arm angle,
//! commanded and achieved, is inside the arm limits less cueing's margin and
//! belongs to its pose by an independent construction of the rig (each rod's
//! length from the arm tip at the recorded angle to the platform joint at the
//! recorded pose).

use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;

use serde_json::Value;

const CRANK_ARM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/crank-arm-hobby.toml");
const SMALL_LINEAR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/small-linear.toml");

/// `fly` for `seconds` of the default take-off on `config`; its stdout.
fn fly(config: &Path, seconds: &str, dir: &Path) -> String {
    let args = [
        OsStr::new("--duration"),
        OsStr::new(seconds),
        OsStr::new("--config"),
        config.as_os_str(),
    ];
    crate::fly_cli::fly_in(dir, &args)
}

/// platform.csv: its header and its rows.
fn platform_csv(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("platform.csv")).expect("platform.csv");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|line| {
            line.split(',')
                .map(|value| value.parse().expect("a number"))
                .collect()
        })
        .collect();
    (header, rows)
}

fn summary(dir: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).expect("summary.json"))
        .expect("JSON")
}

type Vec3 = [f64; 3];

fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: Vec3) -> Vec3 {
    scale(a, 1.0 / norm(a))
}

/// The hobby rig rebuilt from its config file as docs/platform.md describes
/// it: the circular layout, the arms and the rods.
struct Rig {
    neutral_height_m: f64,
    motors_m: [Vec3; 6],
    platform_joints_m: [Vec3; 6],
    axes: [Vec3; 6],
    zeros: [Vec3; 6],
    arm_m: f64,
    rod_m: f64,
    limits_rad: [f64; 2],
    margin_rad: f64,
}

impl Rig {
    fn read(path: &str) -> Self {
        let config: toml::Value =
            toml::from_str(&std::fs::read_to_string(path).expect("config")).expect("TOML");
        let number = |table: &str, key: &str| {
            let mut value = &config;
            for part in table.split('.') {
                value = &value[part];
            }
            value[key]
                .as_float()
                .unwrap_or_else(|| panic!("{table}.{key}"))
        };
        let vectors = |key: &str| -> [Vec3; 6] {
            let list = config["actuators"]["rotary"][key].as_array().expect(key);
            std::array::from_fn(|index| {
                let v = list[index].as_array().expect("vector");
                unit(std::array::from_fn(|axis| {
                    v[axis].as_float().expect("number")
                }))
            })
        };
        let circle = |radius: f64, azimuth_deg: f64| {
            let azimuth = azimuth_deg.to_radians();
            [radius * azimuth.cos(), radius * azimuth.sin(), 0.0]
        };
        let layout = "geometry.circular";
        let first = number(layout, "base_first_pair_azimuth_deg");
        let base_half = number(layout, "base_pair_half_spacing_deg");
        let platform_half = number(layout, "platform_pair_half_spacing_deg");
        let mut motors_m = [[0.0; 3]; 6];
        let mut platform_joints_m = [[0.0; 3]; 6];
        for pair in 0..3 {
            let centre = first + 120.0 * pair as f64;
            let base_radius = number(layout, "base_radius_m");
            let platform_radius = number(layout, "platform_radius_m");
            motors_m[2 * pair] = circle(base_radius, centre + base_half);
            motors_m[2 * pair + 1] = circle(base_radius, centre + 120.0 - base_half);
            platform_joints_m[2 * pair] = circle(platform_radius, centre + 60.0 - platform_half);
            platform_joints_m[2 * pair + 1] =
                circle(platform_radius, centre + 60.0 + platform_half);
        }
        let limits = config["actuators"]["rotary"]["arm_angle_limits_deg"]
            .as_array()
            .expect("limits");
        Self {
            neutral_height_m: number("geometry", "neutral_height_m"),
            motors_m,
            platform_joints_m,
            axes: vectors("motor_axes"),
            zeros: vectors("arm_zero_directions"),
            arm_m: number("actuators.rotary", "arm_length_m"),
            rod_m: number("actuators.rotary", "rod_length_m"),
            limits_rad: [0, 1].map(|end| limits[end].as_float().expect("limit").to_radians()),
            margin_rad: number("washout.workspace", "arm_angle_margin_rad"),
        }
    }

    /// The rod length that arm `index` at `angle_rad` and the platform at
    /// `pose` (x, y, z, roll, pitch, yaw from neutral) give.
    fn rod_length_m(&self, index: usize, angle_rad: f64, pose: &[f64]) -> f64 {
        let (roll, pitch, yaw) = (pose[3], pose[4], pose[5]);
        let rotate = |p: Vec3| -> Vec3 {
            // R = Rz(yaw) Ry(pitch) Rx(roll).
            let (sr, cr) = roll.sin_cos();
            let (sp, cp) = pitch.sin_cos();
            let (sy, cy) = yaw.sin_cos();
            let x = [p[0], cr * p[1] - sr * p[2], sr * p[1] + cr * p[2]];
            let y = [cp * x[0] + sp * x[2], x[1], -sp * x[0] + cp * x[2]];
            [cy * y[0] - sy * y[1], sy * y[0] + cy * y[1], y[2]]
        };
        let origin = [pose[0], pose[1], pose[2] - self.neutral_height_m];
        let joint = rotate(self.platform_joints_m[index]);
        let joint = [
            origin[0] + joint[0],
            origin[1] + joint[1],
            origin[2] + joint[2],
        ];
        let zero = self.zeros[index];
        let quarter = cross(self.axes[index], zero);
        let (sin, cos) = angle_rad.sin_cos();
        let tip = [0, 1, 2].map(|axis| {
            self.motors_m[index][axis] + self.arm_m * (cos * zero[axis] + sin * quarter[axis])
        });
        norm(sub(joint, tip))
    }
}

#[test]
fn the_hobby_crank_arm_rig_flies_the_take_off_with_every_arm_inside_its_limits() {
    let dir = tempfile::tempdir().expect("temp dir");
    let report = fly(Path::new(CRANK_ARM), "12", dir.path());
    assert!(report.contains("real time"), "{report}");
    assert!(report.contains("arms commanded"), "{report}");
    let rig = Rig::read(CRANK_ARM);
    let (header, rows) = platform_csv(dir.path());
    let column = |name: &str| {
        header
            .iter()
            .position(|column| column == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let pose_columns = |prefix: &str| {
        ["x", "y", "z", "roll", "pitch", "yaw"].map(|axis| column(&format!("{prefix}_{axis}")))
    };
    let commanded_pose = pose_columns("shaped");
    let achieved_pose = pose_columns("actual");
    let commanded_arm = [1, 2, 3, 4, 5, 6].map(|arm| column(&format!("arm_command_rad_{arm}")));
    let achieved_arm = [1, 2, 3, 4, 5, 6].map(|arm| column(&format!("arm_rad_{arm}")));
    assert!(!header.iter().any(|name| name.starts_with("force_n")));
    // 100 Hz washout steps for 12 s.
    assert!((1190..=1210).contains(&rows.len()), "{} rows", rows.len());

    let [low, high] = rig.limits_rad;
    let (inner_low, inner_high) = (low + rig.margin_rad, high - rig.margin_rad);
    let mut largest_rod_error: f64 = 0.0;
    let mut largest_gap: [f64; 2] = [0.0; 2];
    let mut largest_command: [f64; 2] = [0.0; 2];
    let mut most_arm: f64 = 0.0;
    for row in &rows {
        let commanded: Vec<f64> = commanded_pose.iter().map(|&c| row[c]).collect();
        let achieved: Vec<f64> = achieved_pose.iter().map(|&c| row[c]).collect();
        for arm in 0..6 {
            for (angle, pose) in [
                (row[commanded_arm[arm]], &commanded),
                (row[achieved_arm[arm]], &achieved),
            ] {
                assert!(
                    (inner_low..=inner_high).contains(&angle),
                    "t = {}: arm {} at {angle} rad, outside [{inner_low}, {inner_high}]",
                    row[0],
                    arm + 1
                );
                let rod = rig.rod_length_m(arm, angle, pose);
                largest_rod_error = largest_rod_error.max((rod - rig.rod_m).abs());
            }
            most_arm = most_arm.max(row[commanded_arm[arm]].abs());
        }
        for axis in 0..6 {
            let kind = usize::from(axis >= 3);
            largest_gap[kind] = largest_gap[kind].max((commanded[axis] - achieved[axis]).abs());
            largest_command[kind] = largest_command[kind].max(commanded[axis].abs());
        }
    }
    // Each recorded angle closes its rod at its recorded pose.
    assert!(largest_rod_error < 1e-9, "rod off by {largest_rod_error} m");
    // The take-off moves the rig, and the rig follows: within a fifth of the
    // largest command, on translation and rotation.
    assert!(
        largest_command[0] > 2e-3 && largest_command[1] > 5e-3 && most_arm > 0.02,
        "{largest_command:?}, arms {most_arm} rad"
    );
    assert!(
        largest_gap[0] < 0.2 * largest_command[0] && largest_gap[1] < 0.2 * largest_command[1],
        "tracking gap {largest_gap:?} against commands {largest_command:?}"
    );

    let summary = summary(dir.path());
    assert_eq!(summary["path"], "position", "{summary}");
    assert_eq!(summary["scheme"], "none");
    let number = |key: &str| {
        summary[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key}: {summary}"))
    };
    assert!((number("duration_s") - 12.0).abs() < 0.01);
    // Over every control tick, not only the washout steps written.
    assert!(number("least_spare_arm_angle_rad") >= rig.margin_rad - 1e-9);
    assert!(number("least_spare_achieved_arm_angle_rad") >= rig.margin_rad - 1e-9);
    assert!(
        (number("least_spare_arm_angle_deg") - number("least_spare_arm_angle_rad").to_degrees())
            .abs()
            < 1e-9
    );
    assert!(number("fastest_arm_rad_s") > 0.0);
    assert!(number("fastest_arm_rad_s") <= number("arm_speed_limit_rad_s") + 1e-9);
    assert!(summary.get("max_abs_leg_force_n").is_none());
    assert!(summary["fidelity"]["scores"]["overall"].is_f64());
    let bytes = std::fs::read(dir.path().join("arms.png")).expect("arms.png");
    assert!(bytes.starts_with(b"\x89PNG"));
}

#[test]
fn a_linear_rig_without_a_payload_flies_on_the_position_path() {
    let dir = tempfile::tempdir().expect("temp dir");
    // The small rig as `platform fit` makes it flyable, less its payload.
    let fitted = dir.path().join("fitted.toml");
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["platform", "fit", "--config", SMALL_LINEAR, "--out"])
        .arg(&fitted)
        .output()
        .expect("fit runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let mut config: toml::Table =
        toml::from_str(&std::fs::read_to_string(&fitted).expect("fitted")).expect("TOML");
    assert!(
        config.remove("payload").is_some(),
        "the fitted config has a payload"
    );
    let position = dir.path().join("position.toml");
    std::fs::write(&position, toml::to_string(&config).expect("TOML")).expect("write");
    let out = dir.path().join("out");
    fly(&position, "4", &out);
    let summary = summary(&out);
    assert_eq!(summary["path"], "position", "{summary}");
    let stroke = &summary["stroke_m"];
    let legs = &summary["commanded_leg_length_range_m"];
    assert!(legs[0].as_f64().expect("min") > stroke[0].as_f64().expect("stroke"));
    assert!(legs[1].as_f64().expect("max") < stroke[1].as_f64().expect("stroke"));
    assert!(summary["least_spare_stroke_m"].as_f64().expect("spare") > 0.0);
    let (header, _) = platform_csv(&out);
    assert!(
        header.contains(&"leg_command_m_6".to_string()),
        "{header:?}"
    );
    assert!(std::fs::read(out.join("legs.png")).is_ok());
}

#[test]
fn position_driven_fly_refuses_a_run_log_naming_the_flag() {
    let dir = tempfile::tempdir().expect("temp dir");
    let output = Command::new(env!("CARGO_BIN_EXE_motioncue"))
        .args(["fly", "--duration", "1", "--config", CRANK_ARM, "--log"])
        .arg(dir.path().join("run.mclog"))
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("runs");
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("--log") && stderr.contains("position-driven"),
        "{stderr}"
    );
    assert!(!dir.path().join("run.mclog").exists());
}
