//! How long the peer watcher takes to notice a stage's iceoryx2 node go away:
//! the dead-peer detection `serve` relies on (a SIGKILLed stage's node is found
//! dead by the same listing). Prints p50 and the largest of the trials.
//!
//! `cargo bench -p pipeline --bench peer_watch`

use std::time::{Duration, Instant};

use ipc::transport::Iceoryx;
use pipeline::peers::{StageName, watch_iceoryx};

const TRIALS: usize = 30;

fn main() {
    let mut detection_ms = Vec::with_capacity(TRIALS);
    for trial in 0..TRIALS {
        let instance = format!("watch-bench-{}-{trial}", std::process::id());
        let peers = watch_iceoryx(&instance, StageName::Plant).expect("watcher");
        let controller = Iceoryx::for_stage(&instance, "controller").expect("node");
        while !peers.alive(StageName::Controller) {
            std::thread::sleep(Duration::from_millis(1));
        }
        let gone = Instant::now();
        drop(controller);
        while !peers.lost(StageName::Controller) {
            std::thread::sleep(Duration::from_micros(200));
        }
        detection_ms.push(gone.elapsed().as_secs_f64() * 1e3);
    }
    detection_ms.sort_by(f64::total_cmp);
    println!(
        "peer lost after: p50 {:.1} ms, max {:.1} ms ({TRIALS} trials, watch period {} ms)",
        detection_ms[TRIALS / 2],
        detection_ms[TRIALS - 1],
        pipeline::peers::WATCH_PERIOD.as_millis()
    );
}
