//! Linear filters in state-space form, discretised exactly for a zero-order-held
//! input, so every output and its derivatives come from the states (no finite
//! differences).

use nalgebra::{DMatrix, SMatrix, SVector};

/// `x' = A x + B u`, advanced in steps of `dt` with `u` held over each step.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace<const N: usize> {
    a: SMatrix<f64, N, N>,
    b: SVector<f64, N>,
    a_discrete: SMatrix<f64, N, N>,
    b_discrete: SVector<f64, N>,
    state: SVector<f64, N>,
}

impl<const N: usize> StateSpace<N> {
    /// Discretises with the exponential of `[[A, B], [0, 0]] dt`.
    pub fn new(a: SMatrix<f64, N, N>, b: SVector<f64, N>, dt_s: f64) -> Self {
        let mut augmented = DMatrix::<f64>::zeros(N + 1, N + 1);
        augmented.view_mut((0, 0), (N, N)).copy_from(&(a * dt_s));
        augmented.view_mut((0, N), (N, 1)).copy_from(&(b * dt_s));
        let exponential = augmented.exp();
        let a_discrete = SMatrix::<f64, N, N>::from_fn(|r, c| exponential[(r, c)]);
        let b_discrete = SVector::<f64, N>::from_fn(|r, _| exponential[(r, N)]);
        Self {
            a,
            b,
            a_discrete,
            b_discrete,
            state: SVector::zeros(),
        }
    }

    pub fn state(&self) -> &SVector<f64, N> {
        &self.state
    }

    /// Sets the state, for steady-state starts.
    pub fn set_state(&mut self, state: SVector<f64, N>) {
        self.state = state;
    }

    /// `x'` at the current state for input `u`.
    pub fn rate(&self, input: f64) -> SVector<f64, N> {
        self.a * self.state + self.b * input
    }

    /// Moves state `free` so that state `row`'s rate for `input` is `target`
    /// (the others kept): how a filter with new coefficients takes over from
    /// an old one without a step in that rate. Does nothing when `free` does
    /// not drive `row`.
    pub fn match_rate(&mut self, input: f64, row: usize, target: f64, free: usize) {
        let gain = self.a[(row, free)];
        if gain.abs() > f64::EPSILON {
            let rate = self.rate(input)[row];
            self.state[free] += (target - rate) / gain;
        }
    }

    /// Advances one step with `input` held.
    pub fn step(&mut self, input: f64) {
        self.state = self.a_discrete * self.state + self.b_discrete * input;
    }
}

/// `1 / (tau s + 1)`: smooths an input so that what follows has a continuous
/// derivative. State: the output.
pub fn first_order_low_pass(time_constant_s: f64, dt_s: f64) -> StateSpace<1> {
    StateSpace::new(
        SMatrix::<f64, 1, 1>::new(-1.0 / time_constant_s),
        SVector::<f64, 1>::new(1.0 / time_constant_s),
        dt_s,
    )
}

/// `1 / (tau s + 1)^2`: smooths an input so that its own derivative is continuous
/// too. States `[p1, p2]`: the output is `p2`, its rate `(p1 - p2) / tau`.
pub fn double_low_pass(time_constant_s: f64, dt_s: f64) -> StateSpace<2> {
    let k = 1.0 / time_constant_s;
    StateSpace::new(
        SMatrix::<f64, 2, 2>::new(-k, 0.0, k, -k),
        SVector::<f64, 2>::new(k, 0.0),
        dt_s,
    )
}

/// `w^2 / (s^2 + 2 zeta w s + w^2)`. States: output and its rate.
pub fn second_order_low_pass(natural_rad_s: f64, damping: f64, dt_s: f64) -> StateSpace<2> {
    let w = natural_rad_s;
    StateSpace::new(
        SMatrix::<f64, 2, 2>::new(0.0, 1.0, -w * w, -2.0 * damping * w),
        SVector::<f64, 2>::new(0.0, w * w),
        dt_s,
    )
}

/// Position from acceleration through the translational washout:
/// `(1 / s^2) s^2 / (s^2 + 2 zeta w s + w^2) s / (s + w_b)`, i.e.
/// `s / ((s^2 + 2 zeta w s + w^2)(s + w_b))`. Controllable canonical form with states
/// `[z1, z2, z3]`: position `z2`, velocity `z3`, acceleration `z3'`.
pub fn translational_washout(
    natural_rad_s: f64,
    damping: f64,
    break_rad_s: f64,
    dt_s: f64,
) -> StateSpace<3> {
    let w = natural_rad_s;
    let a2 = 2.0 * damping * w + break_rad_s;
    let a1 = w * w + 2.0 * damping * w * break_rad_s;
    let a0 = w * w * break_rad_s;
    StateSpace::new(
        SMatrix::<f64, 3, 3>::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -a0, -a1, -a2),
        SVector::<f64, 3>::new(0.0, 0.0, 1.0),
        dt_s,
    )
}

/// Angle from angular rate through the rotational washout:
/// `(1 / s) s^2 / (s^2 + 2 zeta w s + w^2)`, i.e. `s / (s^2 + 2 zeta w s + w^2)`.
/// States `[w1, w2]`: angle `w2`, angle rate `w2'`.
pub fn rotational_washout(natural_rad_s: f64, damping: f64, dt_s: f64) -> StateSpace<2> {
    let w = natural_rad_s;
    StateSpace::new(
        SMatrix::<f64, 2, 2>::new(0.0, 1.0, -w * w, -2.0 * damping * w),
        SVector::<f64, 2>::new(0.0, 1.0),
        dt_s,
    )
}
