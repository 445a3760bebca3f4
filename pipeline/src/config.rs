//! A motioncue config file: every crate's table, each read and validated by the
//! crate that owns it.

use std::path::Path;

use anyhow::Context;
use controller::ControllerConfig;
use cueing::{Algorithm, Cueing, CueingConfig, MotionLimits, PerceptionConfig, WashoutConfig};
use motion_base::envelope::Envelope;
use motion_base::moog::BridgeConfig;
use platform::{
    PLATFORM_TABLES, PlantConfig, PlatformConfig, PlatformModel, REFERENCE_HEXAPOD_TOML,
};

/// The top-level keys of a config file besides the platform's own
/// ([`PLATFORM_TABLES`]), with the crate that reads each.
pub const OTHER_TABLES: [&str; 6] = [
    "controller",
    "washout",
    "cueing",
    "envelope",
    "moog",
    "perception",
];

/// Everything a config file sets, validated.
#[derive(Clone)]
pub struct LoadedConfig {
    pub platform: PlatformConfig,
    pub model: PlatformModel,
    /// Controller gains and the control period (`[controller]`).
    pub controller: ControllerConfig,
    pub washout: WashoutConfig,
    /// Which cueing algorithm, and the MPC's settings (`[cueing]`).
    pub cueing: CueingConfig,
    /// Limits on every command to a motion base (`[envelope]`).
    pub envelope: Envelope,
    /// The Moog-style bridge (`[moog]`).
    pub moog: BridgeConfig,
    /// Perception thresholds and weights of the cueing scores (`[perception]`).
    pub perception: PerceptionConfig,
    /// The TOML it was read from, as written: what a run log records.
    pub text: String,
}

impl LoadedConfig {
    /// The controller's tick (s): the clock of the whole pipeline.
    pub fn control_period_s(&self) -> f64 {
        self.controller.control_period_s
    }

    /// The MPC's pose, velocity and acceleration limits: per axis, the washout's
    /// own axis limits (`[washout.workspace]`; the legs bound their
    /// combinations, as for the classical washout), and the `[envelope]`'s
    /// velocity and acceleration.
    pub fn motion_limits(&self) -> MotionLimits {
        MotionLimits {
            pose: self.washout.workspace.axis_limits(),
            velocity: self.envelope.velocity,
            acceleration: self.envelope.acceleration,
        }
    }

    /// The cueing stage `[cueing] algorithm` selects: the one place it is built.
    pub fn build_cueing(&self) -> anyhow::Result<Cueing> {
        Cueing::new(
            &self.washout,
            &self.cueing,
            &self.model,
            &self.motion_limits(),
        )
        .with_context(|| format!("{} cueing", self.cueing.algorithm.name()))
    }

    /// Uses `algorithm` instead of the config's, when given (a `--cueing` flag).
    pub fn override_algorithm(&mut self, algorithm: Option<Algorithm>) {
        if let Some(algorithm) = algorithm {
            self.cueing.algorithm = algorithm;
        }
    }

    /// The simulated plant's settings: the defaults, stepped at the control period.
    pub fn plant_config(&self) -> PlantConfig {
        plant_config(self.control_period_s())
    }
}

/// The plant settings every simulated run uses at `control_period_s`.
fn plant_config(control_period_s: f64) -> PlantConfig {
    PlantConfig {
        control_period_s,
        ..PlantConfig::default()
    }
}

/// Reads and validates `path`, or the built-in reference hexapod.
pub fn load(path: Option<&Path>) -> anyhow::Result<LoadedConfig> {
    load_with(path, Checks::Strict).map(|(loaded, _)| loaded)
}

/// As [`load`], for commands that look at the geometry alone (`platform`): the
/// checks of the driver settings against the geometry (the load at the
/// `[envelope]` pose box's corners) come back as warnings, not errors, with a
/// warning where the box reaches beyond the actuators.
pub fn load_geometry(path: Option<&Path>) -> anyhow::Result<(LoadedConfig, Vec<String>)> {
    load_with(path, Checks::DriverAsWarnings)
}

/// How the checks of driver settings against the geometry count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Checks {
    Strict,
    DriverAsWarnings,
}

fn load_with(path: Option<&Path>, checks: Checks) -> anyhow::Result<(LoadedConfig, Vec<String>)> {
    match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read config {}", path.display()))?;
            load_text_with(&text, &path.display().to_string(), checks)
        }
        None => load_text_with(REFERENCE_HEXAPOD_TOML, "the reference hexapod", checks),
    }
}

/// The payload's weight must leave the legs force to move it at every corner of
/// the envelope's pose box the legs reach (the others are never commanded).
fn check_envelope_load(
    model: &PlatformModel,
    envelope: &Envelope,
) -> Result<(), platform::ConfigError> {
    let [shortest_m, longest_m] = model.stroke_m();
    let corners = (0..64u32)
        .map(|corner| {
            platform::Pose::from_fn(|axis, _| {
                let sign = if corner >> axis & 1 == 1 { 1.0 } else { -1.0 };
                sign * envelope.pose[axis]
            })
        })
        .filter(|pose| {
            model
                .legs(pose)
                .lengths_m
                .iter()
                .all(|length| (shortest_m..=longest_m).contains(length))
        });
    model.check_static_load(corners, "envelope.pose")
}

/// Parses and validates config TOML; `source` names it in errors.
pub fn load_text(text: &str, source: &str) -> anyhow::Result<LoadedConfig> {
    load_text_with(text, source, Checks::Strict).map(|(loaded, _)| loaded)
}

fn load_text_with(
    text: &str,
    source: &str,
    checks: Checks,
) -> anyhow::Result<(LoadedConfig, Vec<String>)> {
    let invalid = || format!("invalid config {source}");
    let mut warnings = Vec::new();
    let mut driver_check = |result: Result<(), platform::ConfigError>| match (result, checks) {
        (Ok(()), _) => Ok(()),
        (Err(error), Checks::DriverAsWarnings) => {
            warnings.push(format!("config {source}: {error}"));
            Ok(())
        }
        (Err(error), Checks::Strict) => Err(anyhow::Error::new(error).context(invalid())),
    };
    let file = platform::parse_file(text).with_context(invalid)?;
    if let Some(key) = file.keys().find(|key| {
        let key: &str = key.as_ref();
        !PLATFORM_TABLES.contains(&key) && !OTHER_TABLES.contains(&key)
    }) {
        anyhow::bail!(
            "invalid config {source}: unknown top-level key `{key}`: expected one of {}",
            PLATFORM_TABLES
                .iter()
                .chain(&OTHER_TABLES)
                .copied()
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let platform = PlatformConfig::from_toml(text).with_context(invalid)?;
    let model = platform.validate().with_context(invalid)?;
    let controller = ControllerConfig::from_toml(text).with_context(invalid)?;
    controller.validate().with_context(invalid)?;
    // The simulated plant must hold the payload on its brakes at neutral, where
    // `serve` parks it (force-driven rigs; the others never run the plant).
    if model.is_force_driven() {
        let plant = plant_config(controller.control_period_s);
        platform::check_braked_plant(&model, &plant, &platform::Pose::zeros())
            .with_context(invalid)?;
    }
    let washout = WashoutConfig::from_toml(text).with_context(invalid)?;
    washout.validate().with_context(invalid)?;
    let cueing = CueingConfig::from_toml(text).with_context(invalid)?;
    cueing.validate().with_context(invalid)?;
    let envelope: Envelope = platform::table_from_toml(text, "envelope").with_context(invalid)?;
    envelope.validate().with_context(invalid)?;
    // Poses of the envelope the actuators cannot reach are no error where it
    // drives: the driver brakes each actuator before its travel less the margin
    // (`serve::DriverLoop`). `platform describe` says where they are.
    let unreachable_envelope = match checks {
        Checks::DriverAsWarnings => {
            cueing::workspace::check_pose_box(&model, &envelope.pose, 0.0, "envelope.pose").err()
        }
        Checks::Strict => None,
    };
    // The payload's weight must leave the legs force to move it where they reach.
    if model.is_force_driven() {
        driver_check(check_envelope_load(&model, &envelope))?;
    }
    warnings.extend(unreachable_envelope.map(|error| {
        format!(
            "config {source}: {error} (`serve` does not command these poses: it brakes each actuator before its travel less washout.workspace's margin)"
        )
    }));
    let moog: BridgeConfig = platform::table_from_toml(text, "moog").with_context(invalid)?;
    moog.validate().with_context(invalid)?;
    let perception = PerceptionConfig::from_toml(text).with_context(invalid)?;
    perception.validate().with_context(invalid)?;
    Ok((
        LoadedConfig {
            platform,
            model,
            controller,
            washout,
            cueing,
            envelope,
            moog,
            perception,
            text: text.to_string(),
        },
        warnings,
    ))
}

/// Writes `gains` into the config file at `path`: only the keys whose values
/// differ from the file's own (or its defaults), in their tables
/// (`[washout.*]`, `[cueing.mpc]`), with every other line and comment kept.
/// The edited file is loaded and checked as any config is before it replaces
/// the old one, through a temporary file and a rename, so the file is never
/// half written. Returns the keys written (none when nothing changed).
pub fn save_gains(path: &Path, gains: &cueing::CueingGains) -> anyhow::Result<Vec<String>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config {}", path.display()))?;
    let source = path.display().to_string();
    let file = load_text(&text, &source)?;
    let file_gains = match gains {
        cueing::CueingGains::Classical(_) => {
            cueing::CueingGains::Classical(cueing::WashoutGains::of(&file.washout))
        }
        cueing::CueingGains::Mpc(_) => {
            cueing::CueingGains::Mpc(cueing::MpcGains::of(&file.cueing.mpc))
        }
    };
    let mut document: toml_edit::DocumentMut = text
        .parse()
        .with_context(|| format!("cannot parse config {source}"))?;
    let mut written = Vec::new();
    for ((table, key, values), (_, _, file_values)) in
        gains.entries().into_iter().zip(file_gains.entries())
    {
        if values == file_values {
            continue;
        }
        let mut item = document.as_item_mut();
        let mut path = String::new();
        for name in table.split('.') {
            path = if path.is_empty() {
                name.to_string()
            } else {
                format!("{path}.{name}")
            };
            let Some(parent) = item.as_table_like_mut() else {
                anyhow::bail!("config {source}: `{path}` is not in a table");
            };
            // A table made only to hold another gets no header of its own.
            let mut new_table = toml_edit::Table::new();
            new_table.set_implicit(path != table);
            item = parent
                .entry(name)
                .or_insert(toml_edit::Item::Table(new_table));
        }
        let Some(table_item) = item.as_table_like_mut() else {
            anyhow::bail!("config {source}: `{table}` is not a table");
        };
        let mut array: toml_edit::Array = values.iter().copied().collect();
        match table_item.get_mut(key).and_then(|item| item.as_value_mut()) {
            Some(old) => {
                // Keep the comment after the old value, and its spacing.
                let decor = old.decor().clone();
                *array.decor_mut() = decor;
                *old = toml_edit::Value::Array(array);
            }
            None => {
                array.decor_mut().set_prefix(" ");
                table_item.insert(key, toml_edit::Item::Value(toml_edit::Value::Array(array)));
            }
        }
        written.push(format!("{table}.{key}"));
    }
    if written.is_empty() {
        return Ok(written);
    }
    let edited = document.to_string();
    load_text(&edited, &source).context("the config with the new gains")?;
    let name = path
        .file_name()
        .with_context(|| format!("config {source} has no file name"))?;
    let temporary = path.with_file_name(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let write = || -> std::io::Result<()> {
        use std::io::Write;
        let mut file = std::fs::File::create(&temporary)?;
        file.write_all(edited.as_bytes())?;
        file.sync_all()?;
        std::fs::rename(&temporary, path)
    };
    if let Err(error) = write() {
        let _ = std::fs::remove_file(&temporary);
        return Err(error).with_context(|| format!("cannot write config {source}"));
    }
    Ok(written)
}
