//! The iceoryx2 peer watcher: a stage's node appearing makes it alive, its node
//! going away makes it lost. Polls with a generous bound; how fast is a figure
//! for `cargo bench -p pipeline --bench peer_watch`.

use std::time::{Duration, Instant};

use ipc::transport::Iceoryx;
use pipeline::peers::{PeerState, StageName, watch_iceoryx};

fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let started = Instant::now();
    while !done() {
        assert!(started.elapsed() < Duration::from_secs(20), "{what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_watched_stage_is_alive_while_its_node_lives_and_lost_after() {
    let instance = format!("watch-test-{}", std::process::id());
    let peers = watch_iceoryx(&instance, StageName::Plant).expect("watcher");
    assert_eq!(peers.state(StageName::Controller), PeerState::Unseen);
    let controller = Iceoryx::for_stage(&instance, "controller").expect("node");
    wait_for("the controller is seen", || {
        peers.alive(StageName::Controller)
    });
    // The plant watches only the controller.
    let _cueing = Iceoryx::for_stage(&instance, "cueing").expect("node");
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(peers.state(StageName::Cueing), PeerState::Unseen);
    drop(controller);
    wait_for("the controller is lost", || {
        peers.lost(StageName::Controller)
    });
}
