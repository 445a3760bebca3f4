//! JSBSim steps through the bridge, with the pilot-station motion read each step.
//!
//! `cargo bench -p jsbsim-bridge`

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use jsbsim_bridge::{Fdm, PilotMotion, data_root};

fn fdm_step(c: &mut Criterion) {
    let out = std::env::temp_dir().join("motioncue-jsbsim-bench");
    let _ = std::fs::create_dir_all(&out);
    let mut fdm = Fdm::new(&data_root()).expect("JSBSim");
    fdm.set_output_path(&out).expect("output path");
    fdm.load_model("c172x").expect("c172x");
    fdm.disable_output().expect("output off");
    fdm.load_ic(Path::new("aircraft/c172x/reset00.xml"))
        .expect("IC");
    fdm.set_dt(1.0 / 120.0).expect("dt");
    fdm.run_ic().expect("IC runs");
    let pilot = PilotMotion::new(&fdm).expect("properties");
    c.bench_function("jsbsim/c172x_step_and_read", |b| {
        b.iter(|| {
            fdm.step().expect("step");
            black_box(pilot.read(&fdm))
        })
    });
}

criterion_group!(benches, fdm_step);
criterion_main!(benches);
