//! The braked plant off the axis: a centre of mass 0.5 m off the axis made the
//! 4-sub-step RK4 diverge within a few milliseconds on the brakes (their fast
//! mode `c mu`, `mu` the largest eigenvalue of `J M^-1 J^T`, went from 5.9e3 to
//! 1.3e4 to 1.5e4 /s). The plant now takes the sub-steps that mode needs, and
//! refuses a payload that would need more than `MAX_STIFF_SUBSTEPS`.

use platform::{
    LegVector, MAX_STIFF_SUBSTEPS, PlantConfig, PlantError, PlantSimulator, PlatformConfig,
    PlatformModel, Pose, Twist, check_braked_plant,
};

/// The reference hexapod with its centre of mass at `centre_m`, validated.
fn reference_with_centre(centre_m: [f64; 3]) -> PlatformModel {
    let mut config = PlatformConfig::reference_hexapod();
    if let Some(payload) = config.payload.as_mut() {
        payload.centre_of_mass_m = centre_m;
    }
    config.validate().expect("valid platform config")
}

/// Locks the legs at `pose` and steps `seconds` with zero force; every step must
/// be finite with the legs inside the stroke. Returns the plant afterwards.
fn hold_on_the_brakes(model: &PlatformModel, pose: &Pose, seconds: f64) -> PlantSimulator {
    let config = PlantConfig::default();
    let steps = (seconds / config.control_period_s).round() as usize;
    let mut plant = PlantSimulator::new(model.clone(), config, pose).expect("plant");
    plant.lock_legs();
    let [min_m, max_m] = model.stroke_m();
    for step in 0..steps {
        if let Err(error) = plant.step(&LegVector::zeros()) {
            panic!("step {step}: {error}");
        }
        let truth = plant.truth();
        assert!(
            truth
                .leg_lengths_m
                .iter()
                .all(|l| (min_m..=max_m).contains(l)),
            "step {step}: legs {:?}",
            truth.leg_lengths_m
        );
    }
    plant
}

#[test]
fn an_off_axis_centre_of_mass_lowers_the_smallest_effective_leg_mass() {
    for (centre, smallest_kg) in [
        ([0.0, 0.0, -0.25], 8.19),
        ([0.5, 0.0, -0.25], 3.75),
        ([0.0, 0.5, -0.25], 3.41),
        ([0.5, 0.5, -0.25], 2.53),
    ] {
        let model = reference_with_centre(centre);
        let legs = model.legs(&Pose::zeros());
        let inverse = model.largest_inverse_leg_mass(&legs);
        // The same as the smallest eigenvalue of M_l = J^-T M J^-1 (eq. 4).
        let joint = model
            .joint_space_dynamics(&legs, &Twist::zeros())
            .expect("regular");
        let smallest = joint.mass.symmetric_eigenvalues().min();
        assert!(
            (1.0 / inverse - smallest).abs() < 1e-9 * smallest,
            "{centre:?}"
        );
        assert!(
            (smallest - smallest_kg).abs() < 0.01,
            "{centre:?}: {smallest}"
        );
    }
}

#[test]
fn the_braked_plant_holds_a_centre_of_mass_half_a_metre_off_the_axis_for_5_s() {
    // Each of these diverged within 1 to 5 ms on 4 sub-steps.
    for centre in [
        [0.5, 0.0, -0.25],
        [-0.5, 0.0, -0.25],
        [0.0, 0.5, -0.25],
        [0.0, -0.5, -0.25],
        [0.35, 0.35, -0.25],
        [0.5, 0.5, -0.25],
        [-0.4, 0.3, 0.0],
        [0.5, 0.0, -0.6],
    ] {
        let model = reference_with_centre(centre);
        let plant = hold_on_the_brakes(&model, &Pose::zeros(), 5.0);
        assert_held(&model, &plant, &Pose::zeros(), &format!("{centre:?}"));
    }
}

#[test]
fn the_braked_plant_holds_off_axis_away_from_neutral() {
    let model = reference_with_centre([0.5, -0.5, -0.25]);
    let pose = Pose::new(0.2, -0.1, 0.05, 0.05, -0.04, 0.1);
    let plant = hold_on_the_brakes(&model, &pose, 2.0);
    assert_held(&model, &plant, &pose, "off neutral");
}

/// The largest share of `direction` (m) the plant accepts as the centre of mass.
fn edge_of(direction: [f64; 3]) -> f64 {
    let accepted = |share: f64| {
        let centre = [direction[0] * share, direction[1] * share, direction[2]];
        let model = reference_with_centre(centre);
        PlantSimulator::new(model, PlantConfig::default(), &Pose::zeros()).is_ok()
    };
    assert!(accepted(0.0) && !accepted(1.0), "{direction:?}");
    let (mut inside, mut outside) = (0.0, 1.0);
    for _ in 0..30 {
        let share = 0.5 * (inside + outside);
        if accepted(share) {
            inside = share;
        } else {
            outside = share;
        }
    }
    inside
}

#[test]
fn at_the_edge_of_what_the_plant_accepts_it_holds_and_just_beyond_it_is_refused() {
    // The platform's own checks (the static load at neutral) accept a centre of
    // mass up to about 4.2 m off the axis at 0 deg; the brakes would need 176
    // sub-steps there.
    let far = [4.2, 0.0, -0.25];
    let model = reference_with_centre(far);
    let error = PlantSimulator::new(model, PlantConfig::default(), &Pose::zeros()).unwrap_err();
    let PlantError::Config(error) = error else {
        panic!("{error}");
    };
    let text = error.to_string();
    assert!(
        text.starts_with("config key `payload.centre_of_mass_m` = [4.2, 0.0, -0.25] is out of range: expected a centre of mass at most 2.4")
            && text.contains("m off the axis in this direction")
            && text.contains("(it is 4.200 m off)")
            && text.contains(&format!("over the {MAX_STIFF_SUBSTEPS} the plant may take")),
        "{text}"
    );
    for direction in [[4.2, 0.0, -0.25], [0.0, 4.2, -0.25], [-2.9, 2.9, -0.25]] {
        let share = edge_of(direction);
        let off_m = share * direction[0].hypot(direction[1]);
        assert!((2.0..3.0).contains(&off_m), "{direction:?}: {off_m}");
        // The refusal says where the edge is.
        let beyond = reference_with_centre([
            direction[0] * share * 1.001,
            direction[1] * share * 1.001,
            direction[2],
        ]);
        let error = check_braked_plant(&beyond, &PlantConfig::default(), &Pose::zeros())
            .unwrap_err()
            .to_string();
        assert!(
            error.contains(&format!("at most {off_m:.3} m off the axis")),
            "{off_m}: {error}"
        );
        // Just inside, the braked plant holds (on about 64 sub-steps).
        let inside = [
            direction[0] * share * 0.999,
            direction[1] * share * 0.999,
            direction[2],
        ];
        let model = reference_with_centre(inside);
        let plant = hold_on_the_brakes(&model, &Pose::zeros(), 1.0);
        assert_held(&model, &plant, &Pose::zeros(), &format!("{inside:?}"));
    }
}

#[test]
fn a_payload_the_brakes_cannot_hold_even_on_the_axis_is_refused_saying_so() {
    let mut config = PlatformConfig::reference_hexapod();
    let payload = config
        .payload
        .as_mut()
        .expect("the reference has a payload");
    payload.centre_of_mass_m = [0.3, 0.0, -0.25];
    payload.inertia_kg_m2 = [[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-3]];
    let model = config.validate().expect("valid platform config");
    let error = check_braked_plant(&model, &PlantConfig::default(), &Pose::zeros())
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("`payload.centre_of_mass_m` = [0.3, 0.0, -0.25]")
            && error.contains("even on the axis")
            && error.contains("raise payload.inertia_kg_m2 or payload.mass_kg"),
        "{error}"
    );
}

#[test]
fn end_stops_catch_an_off_axis_payload_without_diverging() {
    // The end stops (2e6 N/m, 2e4 N s/m) only push, so too few sub-steps make a
    // bounce wrong rather than diverge; near them the plant takes the sub-steps
    // their fastest mode needs, as on the brakes.
    let model = reference_with_centre([2.0, 0.0, -0.25]);
    let [min_m, max_m] = model.stroke_m();
    let mut plant =
        PlantSimulator::new(model.clone(), PlantConfig::default(), &Pose::zeros()).expect("plant");
    let mut longest: f64 = 0.0;
    for step in 0..1500 {
        if let Err(error) = plant.step(&LegVector::repeat(2000.0)) {
            panic!("step {step}: {error}");
        }
        longest = longest.max(plant.truth().leg_lengths_m.max());
    }
    assert!(longest > max_m, "never reached the end stop");
    assert!(longest < max_m + 0.05, "overran the end stop to {longest}");
    let mut shortest = f64::INFINITY;
    for step in 0..1500 {
        if let Err(error) = plant.step(&LegVector::repeat(-2000.0)) {
            panic!("step {step}: {error}");
        }
        shortest = shortest.min(plant.truth().leg_lengths_m.min());
    }
    assert!(
        shortest < min_m && shortest > min_m - 0.05,
        "shortest {shortest}"
    );
}

/// It holds `pose` to within the brakes' static give, at rest, with the static
/// leg forces.
pub(crate) fn assert_held(model: &PlatformModel, plant: &PlantSimulator, pose: &Pose, what: &str) {
    let truth = plant.truth();
    let drift = (truth.pose - pose).amax();
    // The brakes give F / k: at most 200 N / 1e7 N/m = 20 um per leg here.
    assert!(drift < 1e-4, "{what}: drifted {drift:.3e}");
    assert!(
        truth.twist.amax() < 1e-6,
        "{what}: still moving {:?}",
        truth.twist
    );
    let expected = model
        .static_leg_forces(&model.legs(&truth.pose))
        .expect("regular");
    let error = (truth.leg_forces_n - expected).amax();
    assert!(
        error < 1e-3 * expected.amax(),
        "{what}: forces {:?} vs static {expected:?}",
        truth.leg_forces_n
    );
}
