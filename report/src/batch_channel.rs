//! A bounded channel between two threads that carries items in batches.
//!
//! `fly` runs JSBSim, the control loop and the CSV formatting on three threads.
//! Sent one item at a time, every item wakes the thread on the other side (a
//! futex call and a context switch), which at 1 kHz simulated and 200x real time
//! costs more than some of the work. Here the threads wake each other once per
//! batch. Emptied batches go back to the sender, so after the first few nothing
//! is allocated.

use std::collections::VecDeque;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};

/// The receiving side has hung up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Disconnected;

/// A channel that moves `batch_len` items at a time, with at most
/// `batches_in_flight` full batches waiting.
pub fn batch_channel<T>(
    batch_len: usize,
    batches_in_flight: usize,
) -> (BatchSender<T>, BatchReceiver<T>) {
    let batch_len = batch_len.max(1);
    let (full_tx, full_rx) = sync_channel(batches_in_flight.max(1));
    // Room for every batch there can be, so returning one never blocks.
    let (empty_tx, empty_rx) = sync_channel(batches_in_flight.max(1) + 2);
    (
        BatchSender {
            filling: VecDeque::with_capacity(batch_len),
            batch_len,
            full: full_tx,
            empty: empty_rx,
        },
        BatchReceiver {
            current: VecDeque::new(),
            full: full_rx,
            empty: empty_tx,
        },
    )
}

/// The sending side; what is still filling goes out on [`BatchSender::flush`] or
/// when the sender is dropped.
pub struct BatchSender<T> {
    filling: VecDeque<T>,
    batch_len: usize,
    full: SyncSender<VecDeque<T>>,
    empty: Receiver<VecDeque<T>>,
}

impl<T> BatchSender<T> {
    /// Queues `item`; sends the batch when it is full, blocking while
    /// `batches_in_flight` batches wait.
    pub fn send(&mut self, item: T) -> Result<(), Disconnected> {
        self.filling.push_back(item);
        if self.filling.len() >= self.batch_len {
            self.flush()?;
        }
        Ok(())
    }

    /// Sends what has been queued, however little.
    pub fn flush(&mut self) -> Result<(), Disconnected> {
        if self.filling.is_empty() {
            return Ok(());
        }
        let next = match self.empty.try_recv() {
            Ok(recycled) => recycled,
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => {
                VecDeque::with_capacity(self.batch_len)
            }
        };
        let batch = std::mem::replace(&mut self.filling, next);
        self.full.send(batch).map_err(|_| Disconnected)
    }
}

impl<T> Drop for BatchSender<T> {
    fn drop(&mut self) {
        // A receiver that has gone needs nothing more.
        let _ = self.flush();
    }
}

/// The receiving side.
pub struct BatchReceiver<T> {
    current: VecDeque<T>,
    full: Receiver<VecDeque<T>>,
    empty: SyncSender<VecDeque<T>>,
}

impl<T> BatchReceiver<T> {
    /// The next item, blocking until a batch arrives; `None` once the sender has
    /// gone and everything it sent has been received.
    pub fn recv(&mut self) -> Option<T> {
        loop {
            if let Some(item) = self.current.pop_front() {
                return Some(item);
            }
            let next = self.full.recv().ok()?;
            let emptied = std::mem::replace(&mut self.current, next);
            // The sender allocates a new batch if this one is not back in time.
            let _ = self.empty.try_send(emptied);
        }
    }
}

impl<T> Iterator for BatchReceiver<T> {
    type Item = T;

    fn next(&mut self) -> Option<T> {
        self.recv()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_arrives_in_order_across_threads() {
        let (mut sender, receiver) = batch_channel::<u64>(7, 2);
        let producer = std::thread::spawn(move || {
            for item in 0..1000 {
                sender.send(item).unwrap();
            }
        });
        let received: Vec<u64> = receiver.collect();
        producer.join().unwrap();
        assert_eq!(received, (0..1000).collect::<Vec<_>>());
    }

    #[test]
    fn a_partial_batch_arrives_on_flush() {
        let (mut sender, mut receiver) = batch_channel::<&str>(64, 2);
        sender.send("first").unwrap();
        sender.flush().unwrap();
        assert_eq!(receiver.recv(), Some("first"));
        drop(sender);
        assert_eq!(receiver.recv(), None);
    }

    #[test]
    fn sending_after_the_receiver_has_gone_is_an_error() {
        let (mut sender, receiver) = batch_channel::<u8>(1, 1);
        drop(receiver);
        assert_eq!(sender.send(1), Err(Disconnected));
    }
}
