//! The control tick and the plant step allocate nothing: a counting global
//! allocator watches them over a full paper-experiment second for every scheme.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use controller::experiment::PaperExperiment;
use controller::{Controller, ControllerConfig, Scheme};
use platform::{PlantConfig, PlantSimulator, PlatformConfig, Pose};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

std::thread_local! {
    /// Counting is on for this thread only: the test harness's own threads
    /// allocate when they please (a loaded machine makes them report).
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.try_with(std::cell::Cell::get).unwrap_or(false) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, pointer: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(pointer, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        COUNTING.set(true);
        for reference in &references {
            let measured = plant.measured_lengths();
            let output = controller.step(reference, &measured).expect("step");
            plant.step(&output.force_command_n).expect("plant");
        }
        COUNTING.set(false);
        let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(
            allocations, 0,
            "{scheme} allocated {allocations} times in 1000 ticks"
        );
    }
}
