//! Washout gain changes from outside the control loop (the dashboard) to the
//! cueing stage: a wait-free single-slot mailbox. The sender builds and checks
//! the change ([`cueing::Retune`]) on its own thread; the stage polls once per
//! washout step without waiting, locking or allocating, and takes the newest.

use cueing::Retune;

/// The sending end: the newest change overwrites one not yet taken.
pub struct GainsSender {
    input: triple_buffer::Input<Option<Retune>>,
}

/// The cueing stage's end.
pub struct GainsReceiver {
    output: triple_buffer::Output<Option<Retune>>,
}

/// A sender and its receiver.
pub fn gains_mailbox() -> (GainsSender, GainsReceiver) {
    let (input, output) = triple_buffer::triple_buffer(&None);
    (GainsSender { input }, GainsReceiver { output })
}

impl GainsSender {
    pub fn send(&mut self, retune: Retune) {
        self.input.write(Some(retune));
    }
}

impl GainsReceiver {
    /// The change sent since the last call, if any.
    pub fn poll(&mut self) -> Option<Retune> {
        if self.output.update() {
            self.output.output_buffer_mut().take()
        } else {
            None
        }
    }
}
