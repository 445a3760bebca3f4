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

/// The MPC gains an [`MpcGainsChange`] carries: read in the order of
/// [`MpcGains::entries`], which is the fields' (and a struct's fields are
/// evaluated in the order written).
pub fn mpc_gains_of(change: &MpcGainsChange) -> MpcGains {
    let mut rest: &[f64] = &change.gains;
    MpcGains {
        specific_force_scale: take(&mut rest),
        specific_force_weight: take(&mut rest),
        specific_force_forecast_decay_per_s: take(&mut rest),
        specific_force_sustained_time_constant_s: take(&mut rest),
        specific_force_sustained_release_s: take(&mut rest),
        angular_velocity_scale: take(&mut rest),
        angular_velocity_weight: take(&mut rest),
        position_weight: take(&mut rest),
        velocity_weight: take(&mut rest),
    }
}

/// The first `N` values of `rest`, which then starts after them.
fn take<const N: usize>(rest: &mut &[f64]) -> [f64; N] {
    let (head, tail) = rest.split_at(N);
    *rest = tail;
    head.try_into().expect("split_at gave N values")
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mpc_gains_come_back_from_their_message_value_for_value() {
        let mut gains = MpcGains::of(&cueing::MpcConfig::default());
        let mut value = 0.0;
        let mut next = || {
            value += 1.0;
            value
        };
        for axes in [
            &mut gains.specific_force_scale,
            &mut gains.specific_force_weight,
            &mut gains.specific_force_forecast_decay_per_s,
            &mut gains.specific_force_sustained_time_constant_s,
            &mut gains.specific_force_sustained_release_s,
            &mut gains.angular_velocity_scale,
            &mut gains.angular_velocity_weight,
        ] {
            axes.iter_mut().for_each(|v| *v = next());
        }
        for pose in [&mut gains.position_weight, &mut gains.velocity_weight] {
            pose.iter_mut().for_each(|v| *v = next());
        }
        let change = mpc_gains_change(&gains, 7);
        assert_eq!(change.gains[MpcGainsChange::VALUES - 1], value);
        assert_eq!(mpc_gains_of(&change), gains);
    }
}
