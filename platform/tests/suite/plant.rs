//! The plant simulator: conservation laws, statics, saturation, disturbances, end
//! stops, encoders and bad input.

use nalgebra::Vector3;
use platform::{
    EncoderConfig, LegDisturbance, LegVector, PlantConfig, PlantError, PlantSimulator, PlantTruth,
    PlatformModel, Pose, Twist,
};

use crate::braked::assert_held;
use crate::support::reference;

fn run(plant: &mut PlantSimulator, command: &LegVector, steps: usize) {
    for _ in 0..steps {
        plant.step(command).expect("plant step");
    }
}

/// Kinetic energy, linear momentum and angular momentum about the centre of mass.
fn energy_and_momenta(
    model: &PlatformModel,
    truth: &PlantTruth,
) -> (f64, Vector3<f64>, Vector3<f64>) {
    let rotation = truth.orientation.to_rotation_matrix().into_inner();
    let centre = rotation * model.centre_of_mass_m();
    let velocity = Vector3::new(truth.twist[0], truth.twist[1], truth.twist[2]);
    let omega = Vector3::new(truth.twist[3], truth.twist[4], truth.twist[5]);
    let centre_velocity = velocity + omega.cross(&centre);
    let inertia = rotation * model.inertia_kg_m2() * rotation.transpose();
    let energy = 0.5 * model.mass_kg() * centre_velocity.norm_squared()
        + 0.5 * omega.dot(&(inertia * omega));
    (energy, model.mass_kg() * centre_velocity, inertia * omega)
}

#[test]
fn free_body_conserves_energy_and_momentum() {
    let model = reference().with_gravity(0.0);
    let [min_m, max_m] = model.stroke_m();
    let mut plant =
        PlantSimulator::new(model.clone(), PlantConfig::default(), &Pose::zeros()).expect("plant");
    // A tumbling, drifting platform whose centre of mass is off the origin, so every
    // term of H is exercised.
    plant
        .set_twist(&Twist::new(0.05, -0.03, 0.02, 0.15, -0.12, 0.2))
        .expect("twist");
    let (energy0, linear0, angular0) = energy_and_momenta(&model, &plant.truth());
    for _ in 0..1000 {
        plant.step(&LegVector::zeros()).expect("step");
        let truth = plant.truth();
        // The test is void if a leg met an end stop.
        assert!(
            truth
                .leg_lengths_m
                .iter()
                .all(|l| (min_m..=max_m).contains(l))
        );
        assert_eq!(truth.leg_forces_n, LegVector::zeros());
    }
    let truth = plant.truth();
    assert!(
        truth.pose.fixed_rows::<3>(3).amax() > 0.1,
        "the body did tumble"
    );
    let (energy, linear, angular) = energy_and_momenta(&model, &truth);
    assert!(
        (energy - energy0).abs() < 1e-10 * energy0,
        "energy {energy0} -> {energy}"
    );
    assert!((linear - linear0).norm() < 1e-10 * linear0.norm());
    assert!(
        (angular - angular0).norm() < 1e-10 * angular0.norm(),
        "{angular0} -> {angular}"
    );
}

#[test]
fn locked_legs_hold_the_pose_under_gravity_with_the_static_forces() {
    let model = reference();
    let start = Pose::new(0.2, -0.1, 0.05, 0.05, -0.04, 0.1);
    let mut plant =
        PlantSimulator::new(model.clone(), PlantConfig::default(), &start).expect("plant");
    plant.lock_legs();
    // Commands are ignored while the brakes hold.
    run(&mut plant, &LegVector::repeat(1500.0), 2000);
    assert_held(&model, &plant, &start, "under load");
    let expected = model
        .static_leg_forces(&model.legs(&plant.truth().pose))
        .expect("regular");
    // Not a trivial answer: the pose is asymmetric, so the legs share unevenly.
    assert!(expected.max() - expected.min() > 5.0);
}

/// Before any command a new plant is at rest on its actuators: its truth is
/// not falling. (It used to read a free fall at time 0, which the perception
/// models took as their starting state: a 9.8 m/s^2 heave cue decaying over
/// seconds in every `fly` summary's scores.)
#[test]
fn a_new_plant_is_at_rest_before_its_first_command() {
    let model = reference();
    let start = Pose::new(0.1, -0.05, 0.02, 0.03, -0.02, 0.05);
    let plant = PlantSimulator::new(model.clone(), PlantConfig::default(), &start).expect("plant");
    let truth = plant.truth();
    assert!(
        truth.twist_rate.amax() < 1e-9,
        "at rest at time 0: {:?}",
        truth.twist_rate
    );
    let holding = model
        .static_leg_forces(&model.legs(&start))
        .expect("regular");
    assert!((truth.actuator_forces_n - holding).amax() < 1e-9);
}

#[test]
fn static_forces_hold_the_platform_still_until_a_disturbance_pushes_it() {
    let model = reference();
    let start = Pose::new(-0.1, 0.3, 0.0, 0.0, 0.05, 0.0);
    let config = PlantConfig::default().with_disturbance(1, 100.0, 0.5);
    let mut plant = PlantSimulator::new(model.clone(), config, &start).expect("plant");
    let legs = model.legs(&start);
    let hold = model.static_leg_forces(&legs).expect("regular");
    run(&mut plant, &hold, 499);
    let truth = plant.truth();
    assert!(
        (truth.pose - start).amax() < 1e-12,
        "moved before the disturbance"
    );
    assert_eq!(truth.disturbance_forces_n, LegVector::zeros());

    // The disturbance starts at the end of step 500 and acts through 5 more.
    run(&mut plant, &hold, 6);
    let truth = plant.truth();
    assert_eq!(
        truth.disturbance_forces_n,
        LegVector::new(100.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    );
    // After 5 ms the twist is the disturbance's acceleration times 5 ms, to first order.
    let push = legs.wrench_from_leg_forces(&LegVector::new(100.0, 0.0, 0.0, 0.0, 0.0, 0.0));
    let task = model.task_space_dynamics(&legs, &Twist::zeros());
    let acceleration = task.mass.lu().solve(&push).expect("regular");
    let expected = acceleration * 0.005;
    assert!(
        (truth.twist - expected).amax() < 0.02 * expected.amax(),
        "{:?} vs {expected:?}",
        truth.twist
    );
}

#[test]
fn commands_saturate_at_the_force_limit() {
    let model = reference();
    let mut plant =
        PlantSimulator::new(model.clone(), PlantConfig::default(), &Pose::zeros()).expect("plant");
    let command = LegVector::new(5000.0, -2500.0, 100.0, 2000.0, -1999.0, 0.0);
    plant.step(&command).expect("step");
    let truth = plant.truth();
    assert_eq!(
        truth.actuator_forces_n,
        LegVector::new(2000.0, -2000.0, 100.0, 2000.0, -1999.0, 0.0)
    );
    assert_eq!(truth.saturated_mask, 0b000011);
}

#[test]
fn end_stops_catch_a_platform_driven_into_them() {
    let model = reference();
    let [min_m, max_m] = model.stroke_m();
    let mut plant =
        PlantSimulator::new(model.clone(), PlantConfig::default(), &Pose::zeros()).expect("plant");
    // Full force up on every leg for 2 s drives the legs into their long end stops.
    let mut longest: f64 = 0.0;
    for _ in 0..2000 {
        plant.step(&LegVector::repeat(2000.0)).expect("step");
        longest = longest.max(plant.truth().leg_lengths_m.max());
    }
    assert!(longest > max_m, "never reached the end stop");
    assert!(longest < max_m + 0.01, "overran the end stop to {longest}");
    // Then full force down drives them into the short end stops.
    let mut shortest = f64::INFINITY;
    for _ in 0..2000 {
        plant.step(&LegVector::repeat(-2000.0)).expect("step");
        shortest = shortest.min(plant.truth().leg_lengths_m.min());
    }
    assert!(
        shortest < min_m && shortest > min_m - 0.01,
        "shortest {shortest}"
    );
}

#[test]
fn encoders_quantise_and_add_seeded_noise() {
    let model = reference();
    let truth_lengths = model.legs(&Pose::zeros()).lengths_m;
    let quantised = PlantConfig {
        encoder: EncoderConfig {
            resolution_m: 1e-4,
            noise_std_m: 0.0,
            seed: 1,
        },
        ..PlantConfig::default()
    };
    let mut plant = PlantSimulator::new(model.clone(), quantised, &Pose::zeros()).expect("plant");
    let reading = plant.measured_lengths();
    for leg in 0..6 {
        let counts = reading[leg] / 1e-4;
        assert!((counts - counts.round()).abs() < 1e-6);
        assert!((reading[leg] - truth_lengths[leg]).abs() <= 0.5e-4 + 1e-12);
    }

    let noisy = |seed| PlantConfig {
        encoder: EncoderConfig {
            resolution_m: 0.0,
            noise_std_m: 1e-5,
            seed,
        },
        ..PlantConfig::default()
    };
    let readings = |seed| {
        let mut plant =
            PlantSimulator::new(model.clone(), noisy(seed), &Pose::zeros()).expect("plant");
        (0..2000)
            .map(|_| plant.measured_lengths()[0])
            .collect::<Vec<_>>()
    };
    let first = readings(7);
    assert_eq!(first, readings(7), "the same seed repeats exactly");
    assert_ne!(first, readings(8), "another seed differs");
    let errors: Vec<f64> = first.iter().map(|l| l - truth_lengths[0]).collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let std = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
    assert!(mean.abs() < 1e-6, "mean {mean}");
    assert!((std - 1e-5).abs() < 1e-6, "std {std}");
}

#[test]
fn bad_input_is_an_error_and_leaves_the_plant_unchanged() {
    let model = reference();
    let mut plant =
        PlantSimulator::new(model.clone(), PlantConfig::default(), &Pose::zeros()).expect("plant");
    let before = plant.truth();
    let error = plant
        .step(&LegVector::new(0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0))
        .unwrap_err();
    assert_eq!(
        error.to_string(),
        "force command: leg 3 = NaN is not a finite number"
    );
    assert_eq!(plant.truth(), before);
    assert!(plant.set_twist(&Twist::repeat(f64::INFINITY)).is_err());

    let unreachable = PlantSimulator::new(
        model.clone(),
        PlantConfig::default(),
        &Pose::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
    );
    assert!(matches!(unreachable, Err(PlantError::Kinematics(_))));

    let bad_configs = [
        (
            "substeps",
            PlantConfig {
                substeps: 0,
                ..PlantConfig::default()
            },
        ),
        (
            "control_period_s",
            PlantConfig {
                control_period_s: f64::NAN,
                ..PlantConfig::default()
            },
        ),
        (
            "disturbances[0].leg",
            PlantConfig::default().with_disturbance(7, 1.0, 0.0),
        ),
        (
            "disturbances[0].end_s",
            PlantConfig {
                disturbances: vec![LegDisturbance {
                    leg: 1,
                    force_n: 1.0,
                    start_s: 2.0,
                    end_s: Some(1.0),
                }],
                ..PlantConfig::default()
            },
        ),
    ];
    for (key, config) in bad_configs {
        let error = PlantSimulator::new(model.clone(), config, &Pose::zeros()).unwrap_err();
        assert!(
            error.to_string().contains(&format!("`plant.{key}`")),
            "{error}"
        );
    }
}

#[test]
fn plant_config_parses_from_toml_and_rejects_unknown_keys() {
    let config: PlantConfig = toml::from_str(
        r#"
        substeps = 8
        [encoder]
        resolution_m = 1e-5
        [[disturbances]]
        leg = 1
        force_n = 100.0
        start_s = 1.0
        "#,
    )
    .expect("parses");
    assert_eq!(config.substeps, 8);
    assert_eq!(config.encoder.resolution_m, 1e-5);
    assert_eq!(config.disturbances.len(), 1);
    assert_eq!(config.control_period_s, 1e-3);
    let error = toml::from_str::<PlantConfig>("sub_steps = 8").unwrap_err();
    assert!(error.to_string().contains("sub_steps"), "{error}");
}
