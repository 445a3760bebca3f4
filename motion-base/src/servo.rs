//! How a simulated position-driven axis follows its command: a first-order
//! response, optionally rate-limited as a servo at its speed limit is. The
//! simulated Moog-style base ([`crate::sim_base`]) moves its degrees of freedom
//! with it, and the simulated actuator-space base of `fly` its arms or legs.

/// A first-order response of six axes, each moving towards its target by
/// `1 - exp(-dt / time_constant)` of the gap per step, and never faster than
/// `rate_limit` when one is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderResponse {
    /// Time constant (s).
    pub time_constant_s: f64,
    /// Largest speed per axis (units per s); `None` for no limit.
    pub rate_limit: Option<f64>,
}

impl FirstOrderResponse {
    /// Moves `position` towards `target` over `dt_s`.
    pub fn step(&self, position: &mut [f64; 6], target: &[f64; 6], dt_s: f64) {
        let blend = 1.0 - (-dt_s / self.time_constant_s).exp();
        let largest = self.rate_limit.map(|limit| limit * dt_s.max(0.0));
        for (position, target) in position.iter_mut().zip(target) {
            let step = (target - *position) * blend;
            *position += match largest {
                Some(largest) => step.clamp(-largest, largest),
                None => step,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unlimited_response_closes_the_first_order_share_of_the_gap() {
        let response = FirstOrderResponse {
            time_constant_s: 0.05,
            rate_limit: None,
        };
        let mut position = [0.0; 6];
        response.step(&mut position, &[1.0; 6], 0.05);
        // One time constant: 1 - 1/e of the way.
        for value in position {
            assert!((value - (1.0 - (-1.0f64).exp())).abs() < 1e-12, "{value}");
        }
    }

    #[test]
    fn a_rate_limited_response_moves_no_faster_than_its_limit() {
        let response = FirstOrderResponse {
            time_constant_s: 0.05,
            rate_limit: Some(2.0),
        };
        let mut position = [0.0; 6];
        let target = [1.0, -1.0, 0.001, 0.0, 10.0, -10.0];
        response.step(&mut position, &target, 0.01);
        assert!((position[0] - 0.02).abs() < 1e-12);
        assert!((position[1] + 0.02).abs() < 1e-12);
        // Far below the limit the first-order step stands.
        let small = 0.001 * (1.0 - (-0.2f64).exp());
        assert!((position[2] - small).abs() < 1e-15);
        assert_eq!(position[3], 0.0);
        // No step at all over no time.
        let before = position;
        response.step(&mut position, &target, 0.0);
        assert_eq!(position, before);
    }
}
