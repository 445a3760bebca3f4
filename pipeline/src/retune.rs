//! Gain changes from outside the control loop (the dashboard) to the cueing
//! stage: a wait-free single-slot mailbox. The sender builds and checks the
//! change ([`cueing::Retune`]) on its own thread; the stage polls once per
//! washout step without waiting, locking or allocating, and takes the newest.

use cueing::{
    Algorithm, CueingGains, MpcGains, Retune, RotationalGains, TranslationalGains, WashoutGains,
};
use ipc::transport::{Publish, Transport, TransportError};
use ipc::{MpcGainsChange, WashoutGainsChange};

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
    /// The change sent since the last call, if any. It stays in the
    /// mailbox's slot, so what applying it leaves there (the MPC's old plan)
    /// is freed by the sender's thread when it next writes, not by the stage.
    pub fn poll(&mut self) -> Option<&mut Retune> {
        if self.output.update() {
            self.output.output_buffer_mut().as_mut()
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

/// MPC `gains` as the message `serve` sends its cueing stage.
pub fn mpc_gains_change(gains: &MpcGains, sequence: u64) -> MpcGainsChange {
    let mut values = [0.0; MpcGainsChange::VALUES];
    let mut at = 0;
    for (_, _, entry) in gains.entries() {
        values[at..at + entry.len()].copy_from_slice(entry);
        at += entry.len();
    }
    MpcGainsChange {
        sequence,
        gains: values,
    }
}

/// The MPC gains an [`MpcGainsChange`] carries.
pub fn mpc_gains_of(change: &MpcGainsChange) -> MpcGains {
    let v = &change.gains;
    let three = |at: usize| [v[at], v[at + 1], v[at + 2]];
    let six = |at: usize| std::array::from_fn(|axis| v[at + axis]);
    MpcGains {
        specific_force_scale: three(0),
        specific_force_weight: three(3),
        specific_force_forecast_decay_per_s: three(6),
        specific_force_sustained_time_constant_s: three(9),
        specific_force_sustained_release_s: three(12),
        angular_velocity_scale: three(15),
        angular_velocity_weight: three(18),
        position_weight: six(21),
        velocity_weight: six(27),
    }
}

/// `serve`'s end of the gain-change messages, for the running algorithm.
pub enum GainsPublisher<T: Transport> {
    Classical(T::Publisher<WashoutGainsChange>),
    Mpc(T::Publisher<MpcGainsChange>),
}

impl<T: Transport> GainsPublisher<T> {
    pub fn new(transport: &T, algorithm: Algorithm) -> Result<Self, TransportError> {
        Ok(match algorithm {
            Algorithm::Classical => GainsPublisher::Classical(transport.publisher()?),
            Algorithm::Mpc => GainsPublisher::Mpc(transport.publisher()?),
        })
    }

    /// Sends `gains` as change `sequence`; gains of the other algorithm than
    /// the one this was made for are not sent.
    pub fn publish(&mut self, gains: &CueingGains, sequence: u64) -> Result<(), TransportError> {
        match (self, gains) {
            (GainsPublisher::Classical(publisher), CueingGains::Classical(gains)) => {
                publisher.publish(&gains_change(gains, sequence))
            }
            (GainsPublisher::Mpc(publisher), CueingGains::Mpc(gains)) => {
                publisher.publish(&mpc_gains_change(gains, sequence))
            }
            _ => Ok(()),
        }
    }
}
