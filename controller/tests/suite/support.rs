//! Shared fixtures.

use platform::{PlatformModel, Pose};

// The platform's fixtures, shared rather than copied.
#[path = "../../../platform/tests/suite/support.rs"]
mod platform_fixtures;
pub use platform_fixtures::{reference, workspace_pose};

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
        Self::with_plant(model.clone(), model, plant_config, features)
    }

    /// The plant simulates `plant_model`; the controller's model is `model`.
    pub fn with_plant(
        plant_model: PlatformModel,
        model: PlatformModel,
        plant_config: platform::PlantConfig,
        features: controller::SchemeFeatures,
    ) -> Self {
        let mut plant = platform::PlantSimulator::new(plant_model, plant_config, &Pose::zeros())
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
