//! The position-driven pipeline's control tick (cueing, envelope, inverse
//! kinematics, the simulated base and its forward kinematics) allocates
//! nothing: a counting global allocator watches two seconds of ticks on the
//! hobby crank-arm rig, washout steps included.

use cueing::{AircraftInput, CueInput};
use pipeline::position_lockstep::PositionPipeline;

#[path = "../../controller/tests/support/counting_allocator.rs"]
mod counting_allocator;
use counting_allocator::allocations_during;

#[test]
fn position_driven_ticks_do_not_allocate() {
    let config = pipeline::config::load_text(
        include_str!("../../configs/crank-arm-hobby.toml"),
        "the hobby rig",
    )
    .expect("the hobby rig loads");
    let mut pipeline = PositionPipeline::new(&config).expect("pipeline");
    let input = |tick: u32| {
        let t = f64::from(tick) * 1e-3;
        AircraftInput::Running(CueInput {
            specific_force_mps2: [2.0 * (1.3 * t).sin(), 1.5 * (0.9 * t).cos(), -9.81],
            angular_velocity_rad_s: [0.1 * (2.0 * t).sin(), 0.05, 0.1 * (0.7 * t).cos()],
        })
    };
    for tick in 0..500 {
        pipeline.tick(&input(tick)).expect("tick");
    }
    let (steps, allocations) = allocations_during(|| {
        let mut steps = 0;
        for tick in 500..2500 {
            steps += usize::from(pipeline.tick(&input(tick)).expect("tick").stepped.is_some());
        }
        steps
    });
    assert!(steps >= 190, "{steps} washout steps");
    assert_eq!(allocations, 0, "{allocations} allocations in 2000 ticks");
}
