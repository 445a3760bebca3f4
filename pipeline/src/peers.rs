//! Which of a server's stages are alive: kept up to date by a watcher thread on
//! iceoryx2's node list, or set by hand in tests, and read without locks.

use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Weak};
use std::time::Duration;

use anyhow::Context;
use ipc::transport::Iceoryx;

/// How often the watcher lists the peers.
pub const WATCH_PERIOD: Duration = Duration::from_millis(20);

/// The pipeline's stages, in start order (the plant first, so a platform is
/// there to hold before anything commands it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageName {
    Plant,
    Controller,
    Cueing,
    Input,
    /// A real (or simulated) Moog-style base instead of controller and plant.
    Driver,
}

impl StageName {
    pub const ALL: [StageName; 5] = [
        StageName::Plant,
        StageName::Controller,
        StageName::Cueing,
        StageName::Input,
        StageName::Driver,
    ];
    /// The stages of a server with the simulated plant.
    pub const SIMULATED: [StageName; 4] = [
        StageName::Plant,
        StageName::Controller,
        StageName::Cueing,
        StageName::Input,
    ];
    /// The stages whose loss takes the platform's input away.
    pub const UPSTREAM: [StageName; 2] = [StageName::Cueing, StageName::Input];
    /// The stages of a server driving a motion base.
    pub const DRIVEN: [StageName; 3] = [StageName::Driver, StageName::Cueing, StageName::Input];

    pub fn name(self) -> &'static str {
        match self {
            StageName::Plant => "plant",
            StageName::Controller => "controller",
            StageName::Cueing => "cueing",
            StageName::Input => "input",
            StageName::Driver => "driver",
        }
    }

    /// The stages whose loss this one acts on.
    pub fn watched(self) -> &'static [StageName] {
        match self {
            StageName::Input => &[],
            StageName::Cueing => &[StageName::Input],
            StageName::Controller => &[StageName::Cueing, StageName::Input, StageName::Plant],
            StageName::Driver => &StageName::UPSTREAM,
            StageName::Plant => &[StageName::Controller],
        }
    }
}

impl std::str::FromStr for StageName {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        StageName::ALL
            .into_iter()
            .find(|stage| stage.name() == text)
            .ok_or_else(|| {
                format!(
                    "unknown stage `{text}`: expected plant, controller, cueing, input or driver"
                )
            })
    }
}

/// A peer's state as last seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum PeerState {
    /// Not seen yet.
    Unseen = 0,
    Alive = 1,
    /// Was alive and is gone, or was reported dead.
    Lost = 2,
}

/// Every stage's [`PeerState`].
#[derive(Debug, Default)]
pub struct PeerStates {
    states: [AtomicU8; 5],
}

impl PeerStates {
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }

    pub fn set(&self, stage: StageName, state: PeerState) {
        self.states[stage as usize].store(state as u8, Ordering::Relaxed);
    }

    pub fn state(&self, stage: StageName) -> PeerState {
        match self.states[stage as usize].load(Ordering::Relaxed) {
            1 => PeerState::Alive,
            2 => PeerState::Lost,
            _ => PeerState::Unseen,
        }
    }

    pub fn lost(&self, stage: StageName) -> bool {
        self.state(stage) == PeerState::Lost
    }

    pub fn alive(&self, stage: StageName) -> bool {
        self.state(stage) == PeerState::Alive
    }

    /// Any of `stages` lost.
    pub fn any_lost(&self, stages: &[StageName]) -> bool {
        stages.iter().any(|stage| self.lost(*stage))
    }
}

/// Starts a thread that lists `instance`'s iceoryx2 nodes every [`WATCH_PERIOD`]
/// and keeps `me`'s watched peers' states; it ends when the states are dropped.
/// A peer that was alive and is gone, or is reported dead (SIGKILL), is lost;
/// listing removes a dead peer's stale resources.
pub fn watch_iceoryx(instance: &str, me: StageName) -> anyhow::Result<Arc<PeerStates>> {
    let states = PeerStates::new();
    let shared: Weak<PeerStates> = Arc::downgrade(&states);
    let instance = instance.to_string();
    let watched = me.watched();
    let watcher_name = format!("watch-{}", me.name());
    let (ready, started) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name(watcher_name.clone())
        .spawn(move || {
            // The node lives on this thread (iceoryx2 nodes are not Send).
            let node = match Iceoryx::for_stage(&instance, &watcher_name) {
                Ok(node) => {
                    let _ = ready.send(Ok(()));
                    node
                }
                Err(error) => {
                    let _ = ready.send(Err(error));
                    return;
                }
            };
            while let Some(states) = shared.upgrade() {
                if let Ok(peers) = node.peers() {
                    for &stage in watched {
                        let alive = peers.alive.iter().any(|name| name == stage.name());
                        let dead = peers.dead.iter().any(|name| name == stage.name());
                        if alive && !dead {
                            states.set(stage, PeerState::Alive);
                        } else if states.alive(stage) || dead {
                            states.set(stage, PeerState::Lost);
                        }
                    }
                }
                drop(states);
                std::thread::sleep(WATCH_PERIOD);
            }
        })
        .context("cannot start the peer watcher")?;
    started
        .recv()
        .context("the peer watcher did not start")?
        .context("peer watcher")?;
    Ok(states)
}
