//! Vestibular perception model and a cueing-fidelity report.
//!
//! Two linear per-axis models from the motion-cueing literature, as restated by
//! Telban and Cardullo, "Motion Cueing Algorithm Development: Human-Centered
//! Linear and Nonlinear Approaches", NASA CR-2005-213747 (2005):
//!
//! - Otolith (Young and Meiry, 1968), specific force to perceived specific force:
//!   `H_oto(s) = K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1))`, with
//!   `K = 0.4`, `tau_a = 13.2 s`, `tau_L = 5.33 s`, `tau_S = 0.66 s`
//!   ([`OtolithParams::YOUNG_MEIRY`]). This is Young and Meiry's
//!   `1.5 (s + 0.076) / ((s + 0.19)(s + 1.5))` in time-constant form.
//!   **DC gain is `K`**: a constant specific force `f` is perceived as `K f`
//!   (at rest, `[0, 0, -0.4 g]`). No renormalisation is applied; set
//!   [`OtolithParams::gain`] to 1 for unit DC gain.
//! - Semicircular canals, angular velocity to perceived angular velocity:
//!   `H_scc(s) = tau_L tau_a s^2 / ((tau_L s + 1)(tau_S s + 1)(tau_a s + 1))`,
//!   with `tau_L = 5.73 s`, `tau_S = 0.005 s`, `tau_a = 80 s` (adaptation)
//!   ([`CanalParams::TELBAN_CARDULLO`]). DC gain 0 (a steady rotation washes
//!   out), mid-band gain about 1.
//!
//! Both are discretised **exactly under a zero-order hold** on the input at the
//! fixed step `dt`: each transfer function is split by partial fractions into
//! first-order modes `r_i / (s + p_i)` (all poles real and distinct), and each mode
//! is advanced by `x <- exp(-p dt) x + (1 - exp(-p dt)) / p * u`. For
//! piecewise-constant input the samples equal the continuous response exactly.
//! `step(u_k)` returns the perceived value at `t_k` (both models are strictly
//! proper, so it depends only on inputs before `t_k`), then advances to `t_k + dt`
//! holding `u_k`. Nothing allocates; there is no I/O.
//!
//! [`fidelity`] compares perceived aircraft motion with perceived platform motion
//! per axis (RMS error and Pearson correlation), and scores the cue against
//! perception thresholds ([`crate::scoring`]).

use platform::ConfigError;
use serde::{Deserialize, Serialize};

use crate::scoring::{self, CueCounts, PerceptionConfig, REST_SPECIFIC_FORCE_MPS2, Scores};

/// Errors from building the models or computing a fidelity report.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    #[error("time step dt_s = {dt_s} must be finite, > 0 and < 1 s")]
    InvalidTimeStep { dt_s: f64 },
    #[error("perception parameter {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("initial state {field} = {value} is not a finite number")]
    NonFiniteInitialState { field: &'static str, value: f64 },
    #[error("{sequence} sample {index}: {field} = {value} is not a finite number")]
    NonFiniteSample {
        sequence: &'static str,
        index: usize,
        field: &'static str,
        value: f64,
    },
    #[error("aircraft has {aircraft} samples but platform has {platform}")]
    LengthMismatch { aircraft: usize, platform: usize },
    #[error("no samples to compare")]
    Empty,
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("cannot merge fidelity streams with different {what}")]
    Incompatible { what: &'static str },
}

const SPECIFIC_FORCE_FIELDS: [&str; 3] = [
    "specific_force_mps2[0]",
    "specific_force_mps2[1]",
    "specific_force_mps2[2]",
];
const ANGULAR_VELOCITY_FIELDS: [&str; 3] = [
    "angular_velocity_rad_s[0]",
    "angular_velocity_rad_s[1]",
    "angular_velocity_rad_s[2]",
];

fn check_dt(dt_s: f64) -> Result<(), PerceptionError> {
    if dt_s.is_finite() && dt_s > 0.0 && dt_s < 1.0 {
        Ok(())
    } else {
        Err(PerceptionError::InvalidTimeStep { dt_s })
    }
}

fn check_time_constant(name: &'static str, value: f64) -> Result<(), PerceptionError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(PerceptionError::InvalidParameter {
            name,
            value,
            reason: "a time constant must be finite and > 0",
        })
    }
}

/// Poles must be distinct for the partial-fraction split.
fn check_distinct(name: &'static str, a: f64, b: f64) -> Result<(), PerceptionError> {
    if (a - b).abs() > 1e-6 * a.max(b) {
        Ok(())
    } else {
        Err(PerceptionError::InvalidParameter {
            name,
            value: a,
            reason: "denominator time constants must be distinct",
        })
    }
}

/// Otolith parameters for `K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OtolithParams {
    /// `K`, the DC gain (perceived / actual at steady state).
    pub gain: f64,
    /// Lead time constant `tau_a` (s).
    pub tau_a_s: f64,
    /// Long time constant `tau_L` (s).
    pub tau_l_s: f64,
    /// Short time constant `tau_S` (s).
    pub tau_s_s: f64,
}

impl OtolithParams {
    /// Young and Meiry (1968) as given by Telban and Cardullo (2005).
    pub const YOUNG_MEIRY: Self = Self {
        gain: 0.4,
        tau_a_s: 13.2,
        tau_l_s: 5.33,
        tau_s_s: 0.66,
    };

    fn validate(&self) -> Result<(), PerceptionError> {
        if !(self.gain.is_finite() && self.gain > 0.0) {
            return Err(PerceptionError::InvalidParameter {
                name: "otolith.gain",
                value: self.gain,
                reason: "the gain must be finite and > 0",
            });
        }
        check_time_constant("otolith.tau_a_s", self.tau_a_s)?;
        check_time_constant("otolith.tau_l_s", self.tau_l_s)?;
        check_time_constant("otolith.tau_s_s", self.tau_s_s)?;
        check_distinct("otolith.tau_l_s", self.tau_l_s, self.tau_s_s)
    }
}

impl Default for OtolithParams {
    fn default() -> Self {
        Self::YOUNG_MEIRY
    }
}

/// Canal parameters for `tau_L tau_a s^2 / ((tau_L s + 1)(tau_S s + 1)(tau_a s + 1))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CanalParams {
    /// Long (cupula) time constant `tau_L` (s).
    pub tau_l_s: f64,
    /// Short time constant `tau_S` (s).
    pub tau_s_s: f64,
    /// Adaptation time constant `tau_a` (s).
    pub tau_a_s: f64,
}

impl CanalParams {
    /// Telban and Cardullo (2005).
    pub const TELBAN_CARDULLO: Self = Self {
        tau_l_s: 5.73,
        tau_s_s: 0.005,
        tau_a_s: 80.0,
    };

    fn validate(&self) -> Result<(), PerceptionError> {
        check_time_constant("canal.tau_l_s", self.tau_l_s)?;
        check_time_constant("canal.tau_s_s", self.tau_s_s)?;
        check_time_constant("canal.tau_a_s", self.tau_a_s)?;
        check_distinct("canal.tau_l_s", self.tau_l_s, self.tau_s_s)?;
        check_distinct("canal.tau_l_s", self.tau_l_s, self.tau_a_s)?;
        check_distinct("canal.tau_s_s", self.tau_s_s, self.tau_a_s)
    }
}

impl Default for CanalParams {
    fn default() -> Self {
        Self::TELBAN_CARDULLO
    }
}

/// Parameters for all six channels, per axis (index 0, 1, 2 = x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VestibularParams {
    pub otolith: [OtolithParams; 3],
    pub canal: [CanalParams; 3],
}

impl Default for VestibularParams {
    fn default() -> Self {
        Self {
            otolith: [OtolithParams::YOUNG_MEIRY; 3],
            canal: [CanalParams::TELBAN_CARDULLO; 3],
        }
    }
}

/// A sum of first-order modes `sum_i r_i / (s + p_i)`, exact ZOH discretisation.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ModalFilter<const N: usize> {
    poles: [f64; N],
    residues: [f64; N],
    decay: [f64; N],
    input_gain: [f64; N],
    state: [f64; N],
}

impl<const N: usize> ModalFilter<N> {
    /// `numerator(s)` over `prod_i (s + p_i)`; poles distinct and > 0.
    fn new(dt_s: f64, poles: [f64; N], numerator: impl Fn(f64) -> f64) -> Self {
        let mut residues = [0.0; N];
        let mut decay = [0.0; N];
        let mut input_gain = [0.0; N];
        for i in 0..N {
            let s = -poles[i];
            let mut denominator = 1.0;
            for (j, &pole) in poles.iter().enumerate() {
                if j != i {
                    denominator *= s + pole;
                }
            }
            residues[i] = numerator(s) / denominator;
            decay[i] = (-poles[i] * dt_s).exp();
            input_gain[i] = -(-poles[i] * dt_s).exp_m1() / poles[i];
        }
        Self {
            poles,
            residues,
            decay,
            input_gain,
            state: [0.0; N],
        }
    }

    fn output(&self) -> f64 {
        self.residues
            .iter()
            .zip(&self.state)
            .map(|(r, x)| r * x)
            .sum()
    }

    fn settle(&mut self, input: f64) {
        for (x, p) in self.state.iter_mut().zip(&self.poles) {
            *x = input / p;
        }
    }

    fn step(&mut self, input: f64) -> f64 {
        let output = self.output();
        for i in 0..N {
            self.state[i] = self.decay[i] * self.state[i] + self.input_gain[i] * input;
        }
        output
    }
}

fn check_initial(field: &'static str, value: f64) -> Result<(), PerceptionError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(PerceptionError::NonFiniteInitialState { field, value })
    }
}

/// One axis of a vestibular organ: a modal filter with its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VestibularAxis<P, const N: usize> {
    filter: ModalFilter<N>,
    params: P,
    dt_s: f64,
}

/// One otolith axis: specific force (m/s^2) to perceived specific force.
pub type Otolith = VestibularAxis<OtolithParams, 2>;
/// One semicircular-canal axis: angular velocity (rad/s) to perceived angular velocity.
pub type SemicircularCanal = VestibularAxis<CanalParams, 3>;

impl<P, const N: usize> VestibularAxis<P, N> {
    /// Returns the perceived value at this sample, then advances by `dt` holding `input`.
    /// The input is not checked: a non-finite value poisons the state.
    pub fn step(&mut self, input: f64) -> f64 {
        self.filter.step(input)
    }

    /// Perceived value at the current time (what the next `step` returns).
    pub fn output(&self) -> f64 {
        self.filter.output()
    }

    /// Resets to steady state for a constant `input` (otolith output `gain * input`,
    /// canal output 0).
    pub fn settle(&mut self, input: f64) {
        self.filter.settle(input);
    }

    pub fn params(&self) -> &P {
        &self.params
    }

    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }
}

impl Otolith {
    /// Builds the filter at steady state for a constant `initial_input`.
    pub fn new(
        dt_s: f64,
        params: &OtolithParams,
        initial_input: f64,
    ) -> Result<Self, PerceptionError> {
        check_dt(dt_s)?;
        params.validate()?;
        check_initial("otolith input", initial_input)?;
        // K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1))
        //   = K tau_a / (tau_L tau_S) * (s + 1/tau_a) / ((s + 1/tau_L)(s + 1/tau_S)).
        let scale = params.gain / (params.tau_l_s * params.tau_s_s);
        let tau_a = params.tau_a_s;
        let mut filter =
            ModalFilter::new(dt_s, [1.0 / params.tau_l_s, 1.0 / params.tau_s_s], |s| {
                scale * (tau_a * s + 1.0)
            });
        filter.settle(initial_input);
        Ok(Self {
            filter,
            params: *params,
            dt_s,
        })
    }
}

impl SemicircularCanal {
    /// Builds the filter at steady state for a constant `initial_input` (output 0).
    pub fn new(
        dt_s: f64,
        params: &CanalParams,
        initial_input: f64,
    ) -> Result<Self, PerceptionError> {
        check_dt(dt_s)?;
        params.validate()?;
        check_initial("canal input", initial_input)?;
        // tau_L tau_a s^2 / ((tau_L s + 1)(tau_S s + 1)(tau_a s + 1))
        //   = (1 / tau_S) s^2 / ((s + 1/tau_L)(s + 1/tau_S)(s + 1/tau_a)).
        let scale = 1.0 / params.tau_s_s;
        let mut filter = ModalFilter::new(
            dt_s,
            [
                1.0 / params.tau_l_s,
                1.0 / params.tau_s_s,
                1.0 / params.tau_a_s,
            ],
            |s| scale * s * s,
        );
        filter.settle(initial_input);
        Ok(Self {
            filter,
            params: *params,
            dt_s,
        })
    }
}

/// A per-axis vestibular model, for [`Triad`].
pub trait AxisModel: Sized {
    type Params;
    /// Names of the three inputs, for errors.
    const FIELDS: [&'static str; 3];
    fn build(dt_s: f64, params: &Self::Params, initial_input: f64)
    -> Result<Self, PerceptionError>;
    fn advance(&mut self, input: f64) -> f64;
}

impl AxisModel for Otolith {
    type Params = OtolithParams;
    const FIELDS: [&'static str; 3] = SPECIFIC_FORCE_FIELDS;
    fn build(
        dt_s: f64,
        params: &OtolithParams,
        initial_input: f64,
    ) -> Result<Self, PerceptionError> {
        Otolith::new(dt_s, params, initial_input)
    }
    fn advance(&mut self, input: f64) -> f64 {
        self.step(input)
    }
}

impl AxisModel for SemicircularCanal {
    type Params = CanalParams;
    const FIELDS: [&'static str; 3] = ANGULAR_VELOCITY_FIELDS;
    fn build(dt_s: f64, params: &CanalParams, initial_input: f64) -> Result<Self, PerceptionError> {
        SemicircularCanal::new(dt_s, params, initial_input)
    }
    fn advance(&mut self, input: f64) -> f64 {
        self.step(input)
    }
}

/// Three axes of one organ: x, y, z (otoliths) or roll, pitch, yaw (canals).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triad<M> {
    pub axes: [M; 3],
}

impl<M: AxisModel> Triad<M> {
    pub fn new(
        dt_s: f64,
        params: &[M::Params; 3],
        initial: &[f64; 3],
    ) -> Result<Self, PerceptionError> {
        for (field, &value) in M::FIELDS.iter().zip(initial) {
            check_initial(field, value)?;
        }
        Ok(Self {
            axes: [
                M::build(dt_s, &params[0], initial[0])?,
                M::build(dt_s, &params[1], initial[1])?,
                M::build(dt_s, &params[2], initial[2])?,
            ],
        })
    }

    pub fn step(&mut self, input: &[f64; 3]) -> [f64; 3] {
        [
            self.axes[0].advance(input[0]),
            self.axes[1].advance(input[1]),
            self.axes[2].advance(input[2]),
        ]
    }
}

/// Three otolith axes (x, y, z).
pub type OtolithTriad = Triad<Otolith>;
/// Three canal axes (roll p, pitch q, yaw r).
pub type CanalTriad = Triad<SemicircularCanal>;

/// Perceived motion at one sample. The specific force is in the otolith model's
/// units: `gain` (0.4 by default) times m/s^2 at steady state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Perceived {
    pub specific_force_mps2: [f64; 3],
    pub angular_velocity_rad_s: [f64; 3],
}

/// Three otoliths and three canals at the pilot's head (body axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VestibularModel {
    pub otoliths: OtolithTriad,
    pub canals: CanalTriad,
}

impl VestibularModel {
    /// Default parameters, otoliths at steady state for `initial_specific_force_mps2`
    /// (e.g. `[0, 0, -9.80665]` at rest), canals at rest.
    pub fn new(dt_s: f64, initial_specific_force_mps2: &[f64; 3]) -> Result<Self, PerceptionError> {
        Self::with_params(
            dt_s,
            &VestibularParams::default(),
            initial_specific_force_mps2,
            &[0.0; 3],
        )
    }

    /// Given parameters, every filter at steady state for the given constant inputs.
    pub fn with_params(
        dt_s: f64,
        params: &VestibularParams,
        initial_specific_force_mps2: &[f64; 3],
        initial_angular_velocity_rad_s: &[f64; 3],
    ) -> Result<Self, PerceptionError> {
        check_dt(dt_s)?;
        Ok(Self {
            otoliths: OtolithTriad::new(dt_s, &params.otolith, initial_specific_force_mps2)?,
            canals: CanalTriad::new(dt_s, &params.canal, initial_angular_velocity_rad_s)?,
        })
    }

    /// Perceived motion at this sample; then advances by `dt` holding the inputs.
    /// Inputs are not checked: non-finite values poison the state.
    pub fn step(
        &mut self,
        specific_force_mps2: &[f64; 3],
        angular_velocity_rad_s: &[f64; 3],
    ) -> Perceived {
        Perceived {
            specific_force_mps2: self.otoliths.step(specific_force_mps2),
            angular_velocity_rad_s: self.canals.step(angular_velocity_rad_s),
        }
    }

    pub fn dt_s(&self) -> f64 {
        self.otoliths.axes[0].dt_s()
    }
}

/// Motion at the pilot's head, body (or platform) axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotionSample {
    pub specific_force_mps2: [f64; 3],
    pub angular_velocity_rad_s: [f64; 3],
}

/// Agreement of one perceived channel, platform against aircraft.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelFidelity {
    /// RMS of (perceived platform - perceived aircraft).
    pub rms_error: f64,
    /// Pearson correlation; see [`fidelity`] for constant signals.
    pub correlation: f64,
    /// RMS of the perceived aircraft signal.
    pub rms_aircraft: f64,
    /// RMS of the perceived platform signal.
    pub rms_platform: f64,
}

/// One [`ChannelFidelity`] per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisFidelity {
    pub x: ChannelFidelity,
    pub y: ChannelFidelity,
    pub z: ChannelFidelity,
}

/// Result of [`fidelity`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FidelityReport {
    /// Otolith channels (perceived fx, fy, fz).
    pub specific_force: AxisFidelity,
    /// Canal channels (perceived p, q, r).
    pub rotation: AxisFidelity,
    pub samples: u64,
    /// Perception-based scores: unit-gain models, 1 g removed, thresholds.
    pub scores: Scores,
}

/// A signal is constant when its standard deviation is at most
/// `CONSTANT_ABS + CONSTANT_REL * rms`; two constants are equal when their means
/// differ by at most `CONSTANT_ABS + CONSTANT_REL * max(rms)`.
const CONSTANT_REL: f64 = 1e-9;
const CONSTANT_ABS: f64 = 1e-12;

/// Streaming moments of a pair of signals (Welford, numerically stable).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct PairStats {
    count: f64,
    mean_a: f64,
    mean_p: f64,
    m2_a: f64,
    m2_p: f64,
    comoment: f64,
    sum_sq_a: f64,
    sum_sq_p: f64,
    sum_sq_error: f64,
}

impl PairStats {
    fn push(&mut self, aircraft: f64, platform: f64) {
        self.count += 1.0;
        let delta_a = aircraft - self.mean_a;
        self.mean_a += delta_a / self.count;
        let delta_p = platform - self.mean_p;
        self.mean_p += delta_p / self.count;
        self.m2_a += delta_a * (aircraft - self.mean_a);
        self.m2_p += delta_p * (platform - self.mean_p);
        self.comoment += delta_a * (platform - self.mean_p);
        self.sum_sq_a += aircraft * aircraft;
        self.sum_sq_p += platform * platform;
        let error = platform - aircraft;
        self.sum_sq_error += error * error;
    }

    /// The moments of both sets of pairs pooled (Chan, Golub and LeVeque's
    /// pairwise update).
    fn merge(&mut self, other: &Self) {
        if other.count == 0.0 {
            return;
        }
        let n = self.count + other.count;
        let delta_a = other.mean_a - self.mean_a;
        let delta_p = other.mean_p - self.mean_p;
        let cross = self.count * other.count / n;
        self.m2_a += other.m2_a + delta_a * delta_a * cross;
        self.m2_p += other.m2_p + delta_p * delta_p * cross;
        self.comoment += other.comoment + delta_a * delta_p * cross;
        self.mean_a += delta_a * other.count / n;
        self.mean_p += delta_p * other.count / n;
        self.count = n;
        self.sum_sq_a += other.sum_sq_a;
        self.sum_sq_p += other.sum_sq_p;
        self.sum_sq_error += other.sum_sq_error;
    }

    fn finish(&self) -> ChannelFidelity {
        let n = self.count;
        let rms_aircraft = (self.sum_sq_a / n).sqrt();
        let rms_platform = (self.sum_sq_p / n).sqrt();
        let std_a = (self.m2_a.max(0.0) / n).sqrt();
        let std_p = (self.m2_p.max(0.0) / n).sqrt();
        let constant_a = std_a <= CONSTANT_ABS + CONSTANT_REL * rms_aircraft;
        let constant_p = std_p <= CONSTANT_ABS + CONSTANT_REL * rms_platform;
        let correlation = match (constant_a, constant_p) {
            (true, true) => {
                let tolerance = CONSTANT_ABS + CONSTANT_REL * rms_aircraft.max(rms_platform);
                if (self.mean_a - self.mean_p).abs() <= tolerance {
                    1.0
                } else {
                    0.0
                }
            }
            (true, false) | (false, true) => 0.0,
            (false, false) => {
                let r = self.comoment / (self.m2_a.sqrt() * self.m2_p.sqrt());
                if r.is_nan() { 0.0 } else { r.clamp(-1.0, 1.0) }
            }
        };
        ChannelFidelity {
            rms_error: (self.sum_sq_error / n).sqrt(),
            correlation,
            rms_aircraft,
            rms_platform,
        }
    }
}

fn check_sample(
    sequence: &'static str,
    index: usize,
    sample: &MotionSample,
) -> Result<(), PerceptionError> {
    let fields = SPECIFIC_FORCE_FIELDS
        .iter()
        .zip(&sample.specific_force_mps2)
        .chain(
            ANGULAR_VELOCITY_FIELDS
                .iter()
                .zip(&sample.angular_velocity_rad_s),
        );
    for (&field, &value) in fields {
        if !value.is_finite() {
            return Err(PerceptionError::NonFiniteSample {
                sequence,
                index,
                field,
                value,
            });
        }
    }
    Ok(())
}

/// Perceived fidelity of `platform` against `aircraft` with the default parameters.
///
/// Both sequences are sampled every `dt_s` and must have the same, non-zero
/// length and finite values (errors name the sequence, sample index and field).
/// Each runs through its own [`VestibularModel`], started at steady state for its
/// first sample (otoliths at its specific force; canals at its angular velocity,
/// so a recording that starts mid-turn perceives no rotation at first).
///
/// Correlation is Pearson's `r`. When both perceived signals are constant it is
/// 1.0 if they are equal and 0.0 otherwise; when exactly one is constant it is 0.0.
/// "Constant" means a standard deviation within `1e-12 + 1e-9 * rms` (rounding
/// noise of a settled filter), "equal" means means within the same tolerance.
/// Nothing is allocated; [`FidelityStream`] gives the same report one pair at a
/// time.
pub fn fidelity(
    dt_s: f64,
    aircraft: &[MotionSample],
    platform: &[MotionSample],
) -> Result<FidelityReport, PerceptionError> {
    fidelity_with_params(dt_s, &VestibularParams::default(), aircraft, platform)
}

/// [`fidelity`] with the given vestibular parameters.
pub fn fidelity_with_params(
    dt_s: f64,
    params: &VestibularParams,
    aircraft: &[MotionSample],
    platform: &[MotionSample],
) -> Result<FidelityReport, PerceptionError> {
    check_dt(dt_s)?;
    if aircraft.len() != platform.len() {
        return Err(PerceptionError::LengthMismatch {
            aircraft: aircraft.len(),
            platform: platform.len(),
        });
    }
    if aircraft.is_empty() {
        return Err(PerceptionError::Empty);
    }
    for (index, (a, p)) in aircraft.iter().zip(platform).enumerate() {
        check_sample("aircraft", index, a)?;
        check_sample("platform", index, p)?;
    }
    let mut stream = FidelityStream::with_params(dt_s, params)?;
    for (a, p) in aircraft.iter().zip(platform) {
        stream.push(a, p)?;
    }
    stream.finish()
}

/// One pair as [`FidelityStream`] scores it: perceived, at unit static gain with
/// the 1 g removed, per channel fx, fy, fz (m/s^2) and p, q, r (rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoredSample {
    pub aircraft: [f64; 6],
    pub platform: [f64; 6],
}

/// [`fidelity`] one sample pair at a time, in bounded memory: for runs too long
/// to keep whole. Pushing the same pairs gives the same report, bit for bit.
#[derive(Debug, Clone)]
pub struct FidelityStream {
    dt_s: f64,
    params: VestibularParams,
    perception: PerceptionConfig,
    /// The two models, started on the first pair.
    models: Option<[VestibularModel; 2]>,
    force_stats: [PairStats; 3],
    rotation_stats: [PairStats; 3],
    /// Unit-gain, 1 g removed, per channel fx, fy, fz, p, q, r.
    score_stats: [PairStats; 6],
    cue_counts: [CueCounts; 6],
    samples: u64,
}

impl FidelityStream {
    /// With the default vestibular parameters and thresholds, samples every `dt_s`.
    pub fn new(dt_s: f64) -> Result<Self, PerceptionError> {
        Self::with_params(dt_s, &VestibularParams::default())
    }

    /// With the given parameters and the default thresholds; they are checked here.
    pub fn with_params(dt_s: f64, params: &VestibularParams) -> Result<Self, PerceptionError> {
        Self::with_config(dt_s, params, &PerceptionConfig::default())
    }

    /// With the given parameters and `[perception]` thresholds and weights.
    pub fn with_config(
        dt_s: f64,
        params: &VestibularParams,
        perception: &PerceptionConfig,
    ) -> Result<Self, PerceptionError> {
        VestibularModel::with_params(dt_s, params, &[0.0; 3], &[0.0; 3])?;
        perception.validate()?;
        Ok(Self {
            dt_s,
            params: *params,
            perception: *perception,
            models: None,
            force_stats: [PairStats::default(); 3],
            rotation_stats: [PairStats::default(); 3],
            score_stats: [PairStats::default(); 6],
            cue_counts: [CueCounts::default(); 6],
            samples: 0,
        })
    }

    /// The next pair, and what it was scored as. A non-finite value is an error
    /// naming its sample index and field, and the pair is left out.
    pub fn push(
        &mut self,
        aircraft: &MotionSample,
        platform: &MotionSample,
    ) -> Result<ScoredSample, PerceptionError> {
        let index = self.samples as usize;
        check_sample("aircraft", index, aircraft)?;
        check_sample("platform", index, platform)?;
        let [aircraft_model, platform_model] = match &mut self.models {
            Some(models) => models,
            None => self.models.insert([
                VestibularModel::with_params(
                    self.dt_s,
                    &self.params,
                    &aircraft.specific_force_mps2,
                    &aircraft.angular_velocity_rad_s,
                )?,
                VestibularModel::with_params(
                    self.dt_s,
                    &self.params,
                    &platform.specific_force_mps2,
                    &platform.angular_velocity_rad_s,
                )?,
            ]),
        };
        let perceived_a = aircraft_model.step(
            &aircraft.specific_force_mps2,
            &aircraft.angular_velocity_rad_s,
        );
        let perceived_p = platform_model.step(
            &platform.specific_force_mps2,
            &platform.angular_velocity_rad_s,
        );
        let thresholds = self.perception.thresholds();
        let mut scored = ScoredSample {
            aircraft: [0.0; 6],
            platform: [0.0; 6],
        };
        for (axis, rest) in REST_SPECIFIC_FORCE_MPS2.iter().enumerate() {
            let (force_a, force_p) = (
                perceived_a.specific_force_mps2[axis],
                perceived_p.specific_force_mps2[axis],
            );
            let (rate_a, rate_p) = (
                perceived_a.angular_velocity_rad_s[axis],
                perceived_p.angular_velocity_rad_s[axis],
            );
            self.force_stats[axis].push(force_a, force_p);
            self.rotation_stats[axis].push(rate_a, rate_p);
            // Unit static gain, and the 1 g a unit-gain otolith perceives at rest removed.
            let gain = self.params.otolith[axis].gain;
            let pairs = [
                (axis, force_a / gain - rest, force_p / gain - rest),
                (axis + 3, rate_a, rate_p),
            ];
            for (channel, a, p) in pairs {
                self.score_stats[channel].push(a, p);
                self.cue_counts[channel].push(scoring::classify(a, p, thresholds[channel]));
                scored.aircraft[channel] = a;
                scored.platform[channel] = p;
            }
        }
        self.samples += 1;
        Ok(scored)
    }

    /// Pairs taken so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Pools `other`'s pairs into this stream's statistics, as if they had been
    /// pushed here (each run keeps its own models): for one report over several
    /// recordings. Both must have the same time step, parameters and thresholds.
    pub fn merge(&mut self, other: &Self) -> Result<(), PerceptionError> {
        if self.dt_s != other.dt_s {
            return Err(PerceptionError::Incompatible { what: "time steps" });
        }
        if self.params != other.params {
            return Err(PerceptionError::Incompatible {
                what: "vestibular parameters",
            });
        }
        if self.perception != other.perception {
            return Err(PerceptionError::Incompatible {
                what: "perception thresholds or weights",
            });
        }
        let stats = self
            .force_stats
            .iter_mut()
            .chain(&mut self.rotation_stats)
            .chain(&mut self.score_stats)
            .zip(
                other
                    .force_stats
                    .iter()
                    .chain(&other.rotation_stats)
                    .chain(&other.score_stats),
            );
        for (mine, theirs) in stats {
            mine.merge(theirs);
        }
        for (mine, theirs) in self.cue_counts.iter_mut().zip(&other.cue_counts) {
            mine.merge(theirs);
        }
        self.samples += other.samples;
        Ok(())
    }

    /// The report on every pair so far; [`PerceptionError::Empty`] before the first.
    pub fn finish(&self) -> Result<FidelityReport, PerceptionError> {
        if self.samples == 0 {
            return Err(PerceptionError::Empty);
        }
        let axes = |stats: &[PairStats; 3]| AxisFidelity {
            x: stats[0].finish(),
            y: stats[1].finish(),
            z: stats[2].finish(),
        };
        let channels = std::array::from_fn(|i| (self.score_stats[i].finish(), self.cue_counts[i]));
        Ok(FidelityReport {
            specific_force: axes(&self.force_stats),
            rotation: axes(&self.rotation_stats),
            samples: self.samples,
            scores: scoring::score(&self.perception, self.dt_s, &channels),
        })
    }
}
