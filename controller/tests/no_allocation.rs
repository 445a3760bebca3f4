//! The control tick and the plant step allocate nothing: a counting global
//! allocator watches them over a full paper-experiment second for every scheme.

use controller::experiment::PaperExperiment;
use controller::{Controller, ControllerConfig, Scheme};
use platform::{PlantConfig, PlantSimulator, PlatformConfig, Pose};

#[path = "support/counting_allocator.rs"]
mod counting_allocator;
use counting_allocator::allocations_during;

#[test]
fn control_ticks_and_plant_steps_do_not_allocate() {
    let model = PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid");
    let experiment = PaperExperiment::default();
    let mut references = Vec::with_capacity(1000);
    for tick in 0..1000 {
        references.push(experiment.reference(f64::from(tick) * 1e-3));
    }
    for scheme in Scheme::ALL {
        let plant_config = PlantConfig::default().with_disturbance(1, 100.0, 0.5);
        let mut plant =
            PlantSimulator::new(model.clone(), plant_config, &Pose::zeros()).expect("plant");
        let mut controller = Controller::new(
            model.clone(),
            ControllerConfig::default(),
            scheme,
            &plant.measured_lengths(),
        )
        .expect("controller");
        let mut shaper_limited_ticks = 0;
        let ((), allocations) = allocations_during(|| {
            for reference in &references {
                let measured = plant.measured_lengths();
                let output = controller.step(reference, &measured).expect("step");
                if output.shaping.is_some_and(|shaped| shaped.limited) {
                    shaper_limited_ticks += 1;
                }
                plant.step(&output.force_command_n).expect("plant");
            }
        });
        assert_eq!(
            allocations, 0,
            "{scheme} allocated {allocations} times in 1000 ticks"
        );
        // The start from rest is over budget: every shaping mode's limiting
        // path (the least-distortion QP included) ran inside the count.
        if scheme.features().shaping.is_some() {
            assert!(shaper_limited_ticks > 0, "{scheme} never limited");
        }
    }
}
