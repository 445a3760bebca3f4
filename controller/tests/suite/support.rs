//! Shared fixtures.

use platform::{PlatformConfig, PlatformModel, Pose};
use proptest::prelude::*;

/// The reference hexapod, parsed once.
pub fn reference() -> PlatformModel {
    static MODEL: std::sync::OnceLock<PlatformModel> = std::sync::OnceLock::new();
    MODEL
        .get_or_init(|| {
            PlatformConfig::reference_hexapod()
                .validate()
                .expect("reference hexapod is valid")
        })
        .clone()
}

/// Poses around the workspace: +-0.5 m in x and y, +-0.15 m heave, +-0.25 rad,
/// kept to those inside the stroke.
pub fn workspace_pose() -> impl Strategy<Value = Pose> {
    (
        -0.5..0.5f64,
        -0.5..0.5f64,
        -0.15..0.15f64,
        -0.25..0.25f64,
        -0.25..0.25f64,
        -0.25..0.25f64,
    )
        .prop_map(|(x, y, z, roll, pitch, yaw)| Pose::new(x, y, z, roll, pitch, yaw))
        .prop_filter("inside the stroke", |pose| {
            reference().inverse_kinematics(pose).is_ok()
        })
}

/// A controller and the plant in closed loop, stepped together.
pub struct ClosedLoop {
    pub plant: platform::PlantSimulator,
    pub controller: controller::Controller,
}

impl ClosedLoop {
    pub fn new(
        model: PlatformModel,
        plant_config: platform::PlantConfig,
        features: controller::SchemeFeatures,
    ) -> Self {
        let mut plant = platform::PlantSimulator::new(model.clone(), plant_config, &Pose::zeros())
            .expect("plant");
        let controller = controller::Controller::with_features(
            model,
            controller::ControllerConfig::default(),
            features,
            &plant.measured_lengths(),
        )
        .expect("controller");
        Self { plant, controller }
    }

    /// One tick: measure, control, apply. Returns the controller's output.
    pub fn tick(
        &mut self,
        reference: &platform::TaskTrajectory,
    ) -> Result<controller::ControlOutput, controller::ControlError> {
        let measured = self.plant.measured_lengths();
        let output = self.controller.step(reference, &measured)?;
        self.plant
            .step(&output.force_command_n)
            .expect("plant step");
        Ok(output)
    }
}

/// A reference holding `pose` still.
pub fn hold(pose: Pose) -> platform::TaskTrajectory {
    platform::TaskTrajectory {
        pose,
        ..platform::TaskTrajectory::default()
    }
}
