//! Washout gain changes from outside the control loop (the dashboard) to the
//! cueing stage: a wait-free single-slot mailbox. The sender builds and checks
//! the change ([`cueing::Retune`]) on its own thread; the stage polls once per
//! washout step without waiting, locking or allocating, and takes the newest.

use cueing::{Retune, RotationalGains, TranslationalGains, WashoutGains};
use ipc::WashoutGainsChange;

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

/// `gains` as the message `serve` sends its cueing stage.
pub fn gains_change(gains: &WashoutGains, sequence: u64) -> WashoutGainsChange {
    let (t, r) = (&gains.translational, &gains.rotational);
    WashoutGainsChange {
        sequence,
        gains: [
            t.scale,
            t.natural_frequency_rad_s,
            t.break_frequency_rad_s,
            r.scale,
            r.natural_frequency_rad_s,
        ],
    }
}

/// The gains a [`WashoutGainsChange`] carries.
pub fn gains_of(change: &WashoutGainsChange) -> WashoutGains {
    let [t_scale, t_natural, t_break, r_scale, r_natural] = change.gains;
    WashoutGains {
        translational: TranslationalGains {
            scale: t_scale,
            natural_frequency_rad_s: t_natural,
            break_frequency_rad_s: t_break,
        },
        rotational: RotationalGains {
            scale: r_scale,
            natural_frequency_rad_s: r_natural,
        },
    }
}
