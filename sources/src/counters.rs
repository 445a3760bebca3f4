//! Accepted and dropped datagrams, counted by the socket tasks.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

use ipc::wire::{DropReason, InputError};

use crate::Format;

/// Accepted and dropped counts shared between the socket tasks and the loop.
#[derive(Default)]
pub struct Counters {
    accepted: AtomicU64,
    dropped: [AtomicU64; DropReason::COUNT],
    labels_changed: AtomicU64,
}

impl Counters {
    pub(crate) fn count<T>(&self, result: &Result<T, InputError>, source: Format) {
        match result {
            Ok(_) => {
                self.accepted.fetch_add(1, Ordering::Relaxed);
            }
            Err(error) => {
                tracing::debug!(source = source.name(), "{error}");
                self.dropped_one(error.reason);
            }
        }
    }

    /// A JSBSim stream named other columns than before.
    pub(crate) fn labels_changed_once(&self) {
        self.labels_changed.fetch_add(1, Ordering::Relaxed);
    }

    /// How often a JSBSim stream's `<LABELS>` changed its columns.
    pub fn labels_changed(&self) -> u64 {
        self.labels_changed.load(Ordering::Relaxed)
    }

    pub(crate) fn dropped_one(&self, reason: DropReason) {
        self.dropped[reason as usize].fetch_add(1, Ordering::Relaxed);
    }

    /// The counts as a message for the other stages.
    pub fn status(&self, sequence: u64, time_ns: u64) -> ipc::InputStatus {
        ipc::InputStatus {
            sequence,
            time_ns,
            accepted: self.accepted.load(Ordering::Relaxed),
            dropped: std::array::from_fn(|reason| self.dropped[reason].load(Ordering::Relaxed)),
        }
    }

    /// The accepted count, and the dropped counts by reason name (only those
    /// above zero).
    pub fn snapshot(&self) -> (u64, BTreeMap<String, u64>) {
        let dropped = DropReason::ALL
            .iter()
            .map(|reason| {
                (
                    reason.name().to_string(),
                    self.dropped[*reason as usize].load(Ordering::Relaxed),
                )
            })
            .filter(|(_, count)| *count > 0)
            .collect();
        (self.accepted.load(Ordering::Relaxed), dropped)
    }
}
