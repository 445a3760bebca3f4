//! One washout step. Figures go in docs/PERFORMANCE.md.
//!
//! `cargo bench -p cueing --bench washout`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use cueing::{CueInput, Washout, WashoutConfig};
use platform::PlatformConfig;

fn washout_step(c: &mut Criterion) {
    let model = PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid");
    let mut washout = Washout::new(&WashoutConfig::default(), &model).expect("washout");
    // A manoeuvring aircraft, 10 s at 100 Hz, replayed in a loop.
    let inputs: Vec<CueInput> = (0..1000)
        .map(|k| {
            let t = f64::from(k) * 0.01;
            CueInput {
                specific_force_mps2: [
                    2.0 * (1.3 * t).sin(),
                    1.5 * (0.7 * t).cos(),
                    -9.8 + (2.1 * t).sin(),
                ],
                angular_velocity_rad_s: [0.2 * (0.9 * t).sin(), 0.1 * (0.4 * t).cos(), 0.05],
            }
        })
        .collect();
    let mut tick = 0;
    c.bench_function("washout/step", |b| {
        b.iter(|| {
            let input = &inputs[tick % inputs.len()];
            tick += 1;
            black_box(washout.step(black_box(input)))
        })
    });
}

criterion_group!(benches, washout_step);
criterion_main!(benches);
