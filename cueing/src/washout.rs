//! Classical washout (Reid and Nahon family) with tilt coordination.
//!
//! Per step, from the aircraft's specific force `f` and angular velocity `w` at the
//! pilot's head (body axes):
//! - inputs are checked; a non-finite sample is rejected, counted, and the last
//!   good one held;
//! - translational: `K_t (f - f_0)`, with `f_0 = [0, 0, -g]` the specific force the
//!   pilot already feels at rest (gravity handled), limited, smoothed by
//!   `1 / (tau s + 1)`, rotated into the base frame by the platform's attitude, and
//!   passed through `s / ((s^2 + 2 zeta w_n s + w_n^2)(s + w_b))` (a second-order
//!   times first-order high-pass, then a double integration) to position;
//! - tilt coordination: `f - f_0` in x and y, low-passed by
//!   `w^2 / (s^2 + 2 zeta w s + w^2)`, becomes pitch `asin(f_x / g)` and roll
//!   `-asin(f_y / g)`, limited in angle; the tilt follows with a rate limited below
//!   the pilot's rotation threshold;
//! - rotational: `K_r w`, limited, smoothed by `1 / (tau s + 1)^2` (so its rate is
//!   continuous too), turned into Euler rates, and passed
//!   through `s / (s^2 + 2 zeta w_n s + w_n^2)` (a second-order high-pass, then an
//!   integration) to angles, to which the tilt is added;
//! - while the input is paused or lost, the hold ([`crate::hold`]) replaces the
//!   washout's output, and a paused washout's filters stand still;
//! - a gain change ([`Washout::retune`]) runs the old and the new filters side
//!   by side and cross-fades their outputs over [`RETUNE_FADE_S`];
//! - each pose axis goes through its soft limit ([`crate::workspace`]), then the
//!   legs through their stroke, speed, acceleration and jerk limits
//!   ([`crate::leg_limits`]).
//!
//! Position, velocity and acceleration all come from filter states. Filters are
//! discretised exactly for a held input, so the stage is deterministic and
//! allocates nothing.

use nalgebra::{Matrix3, Vector3};
use platform::{Pose, TaskTrajectory, Twist, euler_rate_matrix};

use platform::ConfigError;

use crate::config::WashoutConfig;
use crate::filters::{
    StateSpace, double_low_pass, first_order_low_pass, rotational_washout, second_order_low_pass,
    translational_washout,
};
use crate::gains::{Change, Retune, WashoutGains};
use crate::hold::InputHold;
use crate::leg_limits::ActuatorSpaceLimiter;
use crate::workspace::{AxisLimiter, Motion1};

/// Standard gravity (m/s^2).
const GRAVITY_MPS2: f64 = platform::GRAVITY_MPS2;

/// Aircraft motion at the pilot's head, body axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueInput {
    /// Specific force `a - g` (m/s^2); `[0, 0, -9.81]` at rest.
    pub specific_force_mps2: [f64; 3],
    /// Body angular velocity `[p, q, r]` (rad/s).
    pub angular_velocity_rad_s: [f64; 3],
}

impl CueInput {
    /// An aircraft at rest on level ground.
    pub const AT_REST: CueInput = CueInput {
        specific_force_mps2: [0.0, 0.0, -GRAVITY_MPS2],
        angular_velocity_rad_s: [0.0; 3],
    };

    fn is_finite(&self) -> bool {
        self.specific_force_mps2
            .iter()
            .chain(&self.angular_velocity_rad_s)
            .all(|value| value.is_finite())
    }
}

/// What a washout step is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AircraftInput {
    /// The simulation runs: cue this motion.
    Running(CueInput),
    /// The simulation is paused: hold the platform, then take it to neutral. The
    /// filters keep their state, so the cue goes on where it stopped on resume.
    Paused,
    /// No valid input: hold and go to neutral as for a pause, while the filters
    /// settle on an aircraft at rest.
    Lost,
}

impl AircraftInput {
    /// The aircraft motion this stands for: at rest unless running.
    pub fn motion(&self) -> CueInput {
        match self {
            AircraftInput::Running(input) => *input,
            AircraftInput::Paused | AircraftInput::Lost => CueInput::AT_REST,
        }
    }
}

/// One washout step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueOutput {
    /// Time of this reference since the start (s).
    pub time_s: f64,
    /// The platform reference: pose, twist `[v; omega]` and twist rate.
    pub reference: TaskTrajectory,
    /// The tilt-coordination part of roll and pitch (rad), before limiting.
    pub tilt_rad: [f64; 2],
    /// The tilt rates (rad/s).
    pub tilt_rate_rad_s: [f64; 2],
}

/// The tilt of one axis: angle, rate and the rate's rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct TiltAxis {
    motion: Motion1,
}

/// The filters one set of gains drives: the input smoothing and the
/// high-pass channels. A gain change cross-fades from one bank to another.
#[derive(Debug, Clone)]
pub(crate) struct Bank {
    pub(crate) config: WashoutConfig,
    force_smoothing: [StateSpace<1>; 3],
    rate_smoothing: [StateSpace<2>; 3],
    translational: [StateSpace<3>; 3],
    rotational: [StateSpace<2>; 3],
}

/// What a bank puts out at one step, and the inputs its filters step on.
struct BankMotion {
    translation: [Motion1; 3],
    rotation: [Motion1; 3],
    /// The translational filters' input, base frame (m/s^2).
    acceleration: Vector3<f64>,
    /// The rotational filters' input (rad/s).
    euler_rates: Vector3<f64>,
}

impl Bank {
    /// At rest, for `config` (checked by the caller).
    pub(crate) fn new(config: &WashoutConfig) -> Self {
        let dt = 1.0 / config.rate_hz;
        let t = &config.translational;
        let r = &config.rotational;
        let tau = config.input_time_constant_s;
        Self {
            config: *config,
            force_smoothing: std::array::from_fn(|_| first_order_low_pass(tau, dt)),
            rate_smoothing: std::array::from_fn(|_| double_low_pass(tau, dt)),
            translational: std::array::from_fn(|axis| {
                translational_washout(
                    t.natural_frequency_rad_s[axis],
                    t.damping[axis],
                    t.break_frequency_rad_s[axis],
                    dt,
                )
            }),
            rotational: std::array::from_fn(|axis| {
                rotational_washout(r.natural_frequency_rad_s[axis], r.damping[axis], dt)
            }),
        }
    }

    /// Takes over from `other`, whose motion is `motion` this step: its
    /// smoothing states, and high-pass states set so that translational
    /// position, velocity and acceleration and rotational angle and rate start
    /// where `other`'s are (the rest of the gap the cross-fade closes).
    fn continue_from(&mut self, other: &Bank, motion: &BankMotion) {
        for axis in 0..3 {
            self.force_smoothing[axis].set_state(*other.force_smoothing[axis].state());
            self.rate_smoothing[axis].set_state(*other.rate_smoothing[axis].state());
            let translational = &mut self.translational[axis];
            translational.set_state(*other.translational[axis].state());
            // Position z2 and velocity z3 carry over; z1 sets the acceleration.
            let acceleration = motion.translation[axis].acceleration;
            translational.match_rate(motion.acceleration[axis], 2, acceleration, 0);
            let rotational = &mut self.rotational[axis];
            rotational.set_state(*other.rotational[axis].state());
            // The angle w2 carries over; w1 sets its rate.
            let rate = motion.rotation[axis].rate;
            rotational.match_rate(motion.euler_rates[axis], 1, rate, 0);
        }
    }

    fn settled(&self, tolerance: f64) -> bool {
        let small = |values: &[f64]| values.iter().all(|value| value.abs() <= tolerance);
        (0..3).all(|axis| {
            small(self.force_smoothing[axis].state().as_slice())
                && small(self.rate_smoothing[axis].state().as_slice())
                && small(self.translational[axis].state().as_slice())
                && small(self.rotational[axis].state().as_slice())
        })
    }

    /// The channels' motion at the washout's attitude (`rotation`, and
    /// `to_euler` from body to Euler rates).
    fn motion(&self, rotation: &Matrix3<f64>, to_euler: &Matrix3<f64>) -> BankMotion {
        let tau_s = self.config.input_time_constant_s;
        // Smoothed inputs (the filters' held inputs for this step).
        let force: [f64; 3] = std::array::from_fn(|axis| self.force_smoothing[axis].state()[0]);
        let rates: [f64; 3] = std::array::from_fn(|axis| self.rate_smoothing[axis].state()[1]);
        let rate_rates: [f64; 3] = std::array::from_fn(|axis| {
            let state = self.rate_smoothing[axis].state();
            (state[0] - state[1]) / tau_s
        });

        // Translational channel, in the base frame.
        let acceleration = rotation * Vector3::from(force);
        let translation: [Motion1; 3] = std::array::from_fn(|axis| {
            let filter = &self.translational[axis];
            let state = filter.state();
            Motion1 {
                value: state[1],
                rate: state[2],
                acceleration: filter.rate(acceleration[axis])[2],
            }
        });

        // Rotational channel: body rates to Euler rates at the current attitude.
        let euler_rates = to_euler * Vector3::from(rates);
        let euler_rate_rates = to_euler * Vector3::from(rate_rates);
        let r = &self.config.rotational;
        let rotation: [Motion1; 3] = std::array::from_fn(|axis| {
            let filter = &self.rotational[axis];
            let rate = filter.rate(euler_rates[axis]);
            let w = r.natural_frequency_rad_s[axis];
            let zeta = r.damping[axis];
            Motion1 {
                value: filter.state()[1],
                rate: rate[1],
                acceleration: -w * w * filter.state()[1] - 2.0 * zeta * w * rate[1]
                    + euler_rate_rates[axis],
            }
        });
        BankMotion {
            translation,
            rotation,
            acceleration,
            euler_rates,
        }
    }

    /// Advances every filter one step on `input`, after `motion`.
    fn advance(&mut self, input: &CueInput, motion: &BankMotion) {
        for axis in 0..3 {
            let raw_force = self.raw_force(input, axis);
            let raw_rate = self.raw_rate(input, axis);
            self.force_smoothing[axis].step(raw_force);
            self.rate_smoothing[axis].step(raw_rate);
            self.translational[axis].step(motion.acceleration[axis]);
            self.rotational[axis].step(motion.euler_rates[axis]);
        }
    }

    /// Scaled, limited specific force beyond the 1 g of rest, body axis `axis`.
    fn raw_force(&self, input: &CueInput, axis: usize) -> f64 {
        let t = &self.config.translational;
        let rest = CueInput::AT_REST.specific_force_mps2[axis];
        (t.scale[axis] * (input.specific_force_mps2[axis] - rest))
            .clamp(-t.limit_mps2[axis], t.limit_mps2[axis])
    }

    /// Scaled, limited body rate, axis `axis`.
    fn raw_rate(&self, input: &CueInput, axis: usize) -> f64 {
        let r = &self.config.rotational;
        (r.scale[axis] * input.angular_velocity_rad_s[axis])
            .clamp(-r.limit_rad_s[axis], r.limit_rad_s[axis])
    }
}

/// How long a gain change cross-fades from the old filters' output to the
/// new ones' (s).
pub const RETUNE_FADE_S: f64 = 1.0;

/// A cross-fade under way: the old bank, stepped alongside the new, and how
/// far the fade has gone (s).
#[derive(Debug, Clone)]
struct Fade {
    from: Bank,
    elapsed_s: f64,
}

/// `a + w (b - a)` with `w` a quintic step (zero rate and acceleration at both
/// ends) at `u` in 0..1 over `duration_s`: position, rate and acceleration of
/// the blend, so a cross-fade leaves the reference twice differentiable.
fn blend(a: Motion1, b: Motion1, u: f64, duration_s: f64) -> Motion1 {
    let u = u.clamp(0.0, 1.0);
    let w = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
    let w_rate = 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration_s;
    let w_acceleration = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (duration_s * duration_s);
    let (d, d_rate, d_acceleration) = (
        b.value - a.value,
        b.rate - a.rate,
        b.acceleration - a.acceleration,
    );
    Motion1 {
        value: a.value + w * d,
        rate: a.rate + w * d_rate + w_rate * d,
        acceleration: a.acceleration
            + w * d_acceleration
            + 2.0 * w_rate * d_rate
            + w_acceleration * d,
    }
}

/// The washout stage.
#[derive(Debug, Clone)]
pub struct Washout {
    config: WashoutConfig,
    dt_s: f64,
    axis_limits: AxisLimiter,
    leg_limits: ActuatorSpaceLimiter,
    hold: InputHold,
    bank: Bank,
    /// The cross-fade from the gains before the last change, while it lasts.
    fade: Option<Fade>,
    /// A change that came during a fade, started when it ends.
    pending: Option<Bank>,
    tilt_low_pass: [StateSpace<2>; 2],
    tilt: [TiltAxis; 2],
    last_input: CueInput,
    attitude_rad: Vector3<f64>,
    steps: u64,
    rejected: u64,
}

impl Washout {
    /// A washout for `model`, starting at neutral with the aircraft at rest. The
    /// workspace is checked against the platform here.
    pub fn new(
        config: &WashoutConfig,
        model: &platform::PlatformModel,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        let dt = 1.0 / config.rate_hz;
        Ok(Self {
            config: *config,
            dt_s: dt,
            axis_limits: AxisLimiter::new(&config.workspace),
            leg_limits: ActuatorSpaceLimiter::new(model, &config.workspace, dt)?,
            hold: InputHold::new(&config.hold, dt),
            bank: Bank::new(config),
            fade: None,
            pending: None,
            tilt_low_pass: std::array::from_fn(|_| {
                second_order_low_pass(config.tilt.natural_frequency_rad_s, config.tilt.damping, dt)
            }),
            tilt: [TiltAxis::default(); 2],
            last_input: CueInput::AT_REST,
            attitude_rad: Vector3::zeros(),
            steps: 0,
            rejected: 0,
        })
    }

    /// The step length (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Inputs rejected as non-finite so far.
    pub fn rejected_inputs(&self) -> u64 {
        self.rejected
    }

    pub fn config(&self) -> &WashoutConfig {
        &self.config
    }

    /// The gains in force, or being faded to.
    pub fn gains(&self) -> WashoutGains {
        WashoutGains::of(&self.pending.as_ref().unwrap_or(&self.bank).config)
    }

    /// How far a gain change's cross-fade has gone (0 to 1); `None` when none
    /// is under way.
    pub fn retune_progress(&self) -> Option<f64> {
        self.fade
            .as_ref()
            .map(|fade| fade.elapsed_s / RETUNE_FADE_S)
    }

    /// Changes the gains from the next step on: the new filters start from the
    /// old ones' states and the output cross-fades from the old filters' to
    /// the new ones' over [`RETUNE_FADE_S`], so position, velocity and
    /// acceleration stay continuous; the limiters still come after. A change
    /// during a fade waits for it to end (the newest one wins). Allocates
    /// nothing. `retune` must be a washout change made for this washout's
    /// config (the same rate): one that is not is ignored and `false` returned.
    pub fn retune(&mut self, retune: &Retune) -> bool {
        let Change::Classical(bank) = &retune.change else {
            return false;
        };
        if WashoutGains::of(&bank.config).applied_to(&self.config) != bank.config {
            return false;
        }
        if self.fade.is_some() {
            self.pending = Some((**bank).clone());
        } else {
            self.start_fade((**bank).clone());
        }
        true
    }

    fn start_fade(&mut self, mut bank: Bank) {
        let attitude = self.attitude_rad;
        let rotation = platform::rotation_from_euler(attitude.x, attitude.y, attitude.z);
        let to_euler = body_rates_to_euler_rates(attitude.x, attitude.y);
        bank.continue_from(&self.bank, &self.bank.motion(&rotation, &to_euler));
        self.config = bank.config;
        let from = std::mem::replace(&mut self.bank, bank);
        self.fade = Some(Fade {
            from,
            elapsed_s: 0.0,
        });
    }

    /// Steps on which a leg was braked off the washout's reference.
    pub fn leg_limited_steps(&self) -> u64 {
        self.leg_limits.governed_steps()
    }

    /// Steps whose reference a crank rig's rods could not reach within
    /// [`crate::leg_limits::ROD_REACH_LIMIT`], drawn back towards neutral.
    pub fn unreachable_references(&self) -> u64 {
        self.leg_limits.unreachable_references()
    }

    /// The last good input, held through rejected and paused steps.
    pub(crate) fn last_input(&self) -> CueInput {
        self.last_input
    }

    /// Whether more steps with the input lost would change nothing: the hold
    /// has taken the platform to neutral and every filter has settled on an
    /// aircraft at rest, all within `tolerance` (in the states' SI units). From
    /// here on, each lost step emits neutral (to within `tolerance`) and leaves
    /// the washout as it is, so an offline run may skip the rest of a gap.
    pub fn settled_at_neutral(&self, tolerance: f64) -> bool {
        let small = |values: &[f64]| values.iter().all(|value| value.abs() <= tolerance);
        self.last_input == CueInput::AT_REST
            && self.leg_limits.following()
            && self.hold.at_neutral(tolerance)
            && self.fade.is_none()
            && self.pending.is_none()
            && self.bank.settled(tolerance)
            && self
                .tilt_low_pass
                .iter()
                .all(|f| small(f.state().as_slice()))
            && self.tilt.iter().all(|axis| {
                let motion = axis.motion;
                small(&[motion.value, motion.rate, motion.acceleration])
            })
            && small(self.attitude_rad.as_slice())
    }

    /// Emits the reference for this step's time, then advances one step with the
    /// running aircraft's `input`.
    pub fn step(&mut self, input: &CueInput) -> CueOutput {
        self.step_input(&AircraftInput::Running(*input))
    }

    /// Emits the reference for this step's time, then advances one step: with the
    /// motion when running, with none when paused, with an aircraft at rest when
    /// the input is lost.
    pub fn step_input(&mut self, input: &AircraftInput) -> CueOutput {
        let holding = !matches!(input, AircraftInput::Running(_));
        let (motion, paused) = match input {
            AircraftInput::Running(motion) => (Some(*motion), false),
            AircraftInput::Paused => (None, true),
            AircraftInput::Lost => (Some(CueInput::AT_REST), false),
        };
        match motion {
            Some(motion) if motion.is_finite() => self.last_input = motion,
            Some(_) => self.rejected += 1,
            None => {}
        }
        let input = self.last_input;

        let rotation = platform::rotation_from_euler(
            self.attitude_rad.x,
            self.attitude_rad.y,
            self.attitude_rad.z,
        );
        let to_euler = body_rates_to_euler_rates(self.attitude_rad.x, self.attitude_rad.y);
        let bank = self.bank.motion(&rotation, &to_euler);
        let faded = self.fade.as_ref().map(|fade| {
            let old = fade.from.motion(&rotation, &to_euler);
            let u = fade.elapsed_s / RETUNE_FADE_S;
            let mix = |a: &[Motion1; 3], b: &[Motion1; 3]| -> [Motion1; 3] {
                std::array::from_fn(|axis| blend(a[axis], b[axis], u, RETUNE_FADE_S))
            };
            (
                mix(&old.translation, &bank.translation),
                mix(&old.rotation, &bank.rotation),
                old,
            )
        });
        let (translation, rotation_hp) = match &faded {
            Some((translation, rotation, _)) => (*translation, *rotation),
            None => (bank.translation, bank.rotation),
        };

        // Tilt: index 0 is roll, 1 is pitch.
        let [roll_tilt, pitch_tilt] = [self.tilt[0].motion, self.tilt[1].motion];
        let sum = |a: Motion1, b: Motion1| Motion1 {
            value: a.value + b.value,
            rate: a.rate + b.rate,
            acceleration: a.acceleration + b.acceleration,
        };
        let unlimited = [
            translation[0],
            translation[1],
            translation[2],
            sum(rotation_hp[0], roll_tilt),
            sum(rotation_hp[1], pitch_tilt),
            rotation_hp[2],
        ];
        let washout_alone = self.hold.following() && !holding;
        let limited = self.axis_limits.apply(&self.hold.step(&unlimited, holding));
        let reference = self.leg_limits.apply(&to_trajectory(&limited));
        let output = CueOutput {
            time_s: self.steps as f64 * self.dt_s,
            reference,
            tilt_rad: [roll_tilt.value, pitch_tilt.value],
            tilt_rate_rad_s: [roll_tilt.rate, pitch_tilt.rate],
        };
        self.steps += 1;
        if paused {
            return output;
        }

        // Advance every state one step, on the washout's own attitude: its
        // output within the axis limits, before the hold and the leg limits.
        // (The braked pose of a leg at its limit is not it: the attitude would
        // jump when the hold starts or stops following.)
        let own = if washout_alone {
            limited
        } else {
            self.axis_limits.apply(&unlimited)
        };
        self.attitude_rad = Vector3::new(own[3].value, own[4].value, own[5].value);
        self.bank.advance(&input, &bank);
        if let (Some(fade), Some((_, _, old))) = (self.fade.as_mut(), faded.as_ref()) {
            fade.from.advance(&input, old);
            fade.elapsed_s += self.dt_s;
            if fade.elapsed_s >= RETUNE_FADE_S - 1e-9 {
                self.fade = None;
                if let Some(next) = self.pending.take() {
                    self.start_fade(next);
                }
            }
        }
        self.advance_tilt(&input);
        output
    }

    /// Low-pass the x and y specific force, turn it into a tilt target, and move the
    /// tilt towards it with its rate limited.
    fn advance_tilt(&mut self, input: &CueInput) {
        let tilt = self.config.tilt;
        let dt = self.dt_s;
        // Pitch follows +f_x, roll follows -f_y (a right roll tilts the head right,
        // so gravity then reads as -y specific force).
        let sustained = [-input.specific_force_mps2[1], input.specific_force_mps2[0]];
        for ((low_pass, tilt_axis), sustained) in self
            .tilt_low_pass
            .iter_mut()
            .zip(self.tilt.iter_mut())
            .zip(sustained)
        {
            let filtered = low_pass.state()[0];
            low_pass.step(sustained);
            let target = (filtered / GRAVITY_MPS2)
                .clamp(-1.0, 1.0)
                .asin()
                .clamp(-tilt.angle_limit_rad, tilt.angle_limit_rad);
            let motion = &mut tilt_axis.motion;
            let commanded_rate = (tilt.gain_per_s * (target - motion.value))
                .clamp(-tilt.rate_limit_rad_s, tilt.rate_limit_rad_s);
            motion.acceleration = (commanded_rate - motion.rate) / tilt.rate_time_constant_s;
            motion.rate += motion.acceleration * dt;
            motion.value += motion.rate * dt;
        }
    }
}

/// `[roll_rate, pitch_rate, yaw_rate] = T [p, q, r]` for ZYX Euler angles.
fn body_rates_to_euler_rates(roll: f64, pitch: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let tp = sp / cp;
    Matrix3::new(1.0, sr * tp, cr * tp, 0.0, cr, -sr, 0.0, sr / cp, cr / cp)
}

/// Pose, twist and twist rate from per-axis Euler-coordinate motion:
/// `omega = E beta_dot`, `omega_dot = E beta_ddot + E_dot beta_dot`.
pub fn to_trajectory(motion: &[Motion1; 6]) -> TaskTrajectory {
    let pose = Pose::from_fn(|axis, _| motion[axis].value);
    let euler_rates = Vector3::new(motion[3].rate, motion[4].rate, motion[5].rate);
    let euler_accelerations = Vector3::new(
        motion[3].acceleration,
        motion[4].acceleration,
        motion[5].acceleration,
    );
    let (pitch, yaw) = (pose[4], pose[5]);
    let e = euler_rate_matrix(pitch, yaw);
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let (pitch_rate, yaw_rate) = (euler_rates.y, euler_rates.z);
    // d/dt of E's columns: [cy cp, sy cp, -sp], [-sy, cy, 0], [0, 0, 1].
    let e_dot = Matrix3::new(
        -sy * cp * yaw_rate - cy * sp * pitch_rate,
        -cy * yaw_rate,
        0.0,
        cy * cp * yaw_rate - sy * sp * pitch_rate,
        -sy * yaw_rate,
        0.0,
        -cp * pitch_rate,
        0.0,
        0.0,
    );
    let omega = e * euler_rates;
    let omega_dot = e * euler_accelerations + e_dot * euler_rates;
    TaskTrajectory {
        pose,
        twist: Twist::new(
            motion[0].rate,
            motion[1].rate,
            motion[2].rate,
            omega.x,
            omega.y,
            omega.z,
        ),
        twist_rate: Twist::new(
            motion[0].acceleration,
            motion[1].acceleration,
            motion[2].acceleration,
            omega_dot.x,
            omega_dot.y,
            omega_dot.z,
        ),
    }
}
