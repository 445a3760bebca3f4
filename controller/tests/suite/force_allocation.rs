//! The QP baseline's force allocation against cases solved independently.

use controller::control::force_allocation::{ForceAllocation, kinetic_energy_weights};
use platform::{LegVector, PlatformConfig};
use proptest::prelude::*;

fn allocation() -> (ForceAllocation, f64, [f64; 6]) {
    let model = PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid");
    let weights = kinetic_energy_weights(&model);
    (
        ForceAllocation::new(&model).expect("allocation"),
        model.force_limit_n(),
        weights,
    )
}

#[test]
fn a_demand_inside_the_limit_is_left_alone() {
    let (mut allocation, limit, _) = allocation();
    let demanded = LegVector::from([100.0, -1999.0, 1999.0, 0.0, 5.0, -5.0]);
    let forces = allocation.allocate(&demanded, limit, |axis| {
        LegVector::from_fn(|leg, _| if leg == axis { 1.0 } else { 0.0 })
    });
    assert_eq!(forces, demanded);
    assert_eq!(allocation.allocated_ticks, 0);
}

/// With `A = diag(a)`, each leg is its own problem: the least weighted change
/// puts each over-limit leg exactly on its limit and leaves the others.
#[test]
fn with_a_diagonal_map_each_leg_is_clipped_to_its_limit() {
    let (mut allocation, limit, _) = allocation();
    let scale = [2.0, 0.5, 1.0, 3.0, 1.5, 0.7];
    let demanded = LegVector::from([2500.0, -3000.0, 1500.0, 2100.0, -100.0, -2001.0]);
    let forces = allocation.allocate(&demanded, limit, |axis| {
        LegVector::from_fn(|leg, _| if leg == axis { scale[leg] } else { 0.0 })
    });
    let expected = demanded.map(|force| force.clamp(-limit, limit));
    assert!((forces - expected).amax() < 1e-6, "{forces:?}");
    assert_eq!(allocation.allocated_ticks, 1);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// For any demand and any well-conditioned `A`, the forces are inside the
    /// limit, and no feasible change of acceleration nearby costs less: the
    /// solution is checked by sampling, not by the solver's own conditions.
    #[test]
    fn forces_are_inside_the_limit_and_the_change_is_least(
        demand in prop::array::uniform6(-6000.0..6000.0f64),
        entries in prop::collection::vec(-1.0..1.0f64, 36),
        probes in prop::collection::vec(prop::array::uniform6(-1.0..1.0f64), 64),
    ) {
        let (mut allocation, limit, weights) = allocation();
        // A = 100 (I + 0.3 R): invertible and well conditioned.
        let a = |leg: usize, axis: usize| {
            100.0 * (f64::from(u8::from(leg == axis)) + 0.3 * entries[leg * 6 + axis])
        };
        let demanded = LegVector::from(demand);
        let forces = allocation.allocate(&demanded, limit, |axis| {
            LegVector::from_fn(|leg, _| a(leg, axis))
        });
        prop_assert!(forces.iter().all(|force| force.abs() <= limit * (1.0 + 1e-9)));
        if demanded.iter().all(|force| force.abs() <= limit) {
            prop_assert_eq!(forces, demanded);
            return Ok(());
        }
        // Recover delta from the forces: A delta = forces - demanded.
        let matrix = nalgebra::Matrix6::from_fn(a);
        let delta = matrix.lu().solve(&(forces - demanded)).expect("invertible");
        let cost = |d: &nalgebra::Vector6<f64>| {
            0.5 * (0..6).map(|i| weights[i] * d[i] * d[i]).sum::<f64>()
        };
        let best = cost(&delta);
        for probe in &probes {
            for size in [1e-3, 1e-1, 1.0] {
                let candidate = delta + nalgebra::Vector6::from(*probe) * size * delta.amax().max(1.0);
                let candidate_forces = demanded + matrix * candidate;
                if candidate_forces.iter().all(|force| force.abs() <= limit) {
                    prop_assert!(cost(&candidate) >= best * (1.0 - 1e-9) - 1e-9,
                        "a feasible change costs {} < {best}", cost(&candidate));
                }
            }
        }
    }
}
