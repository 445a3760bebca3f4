//! The simulated plant: the rigid platform driven by six force-controlled legs.
//!
//! Each control period the plant takes six force commands, saturates them at the
//! actuator limit, adds the injected leg disturbances, the stroke end stops and (when
//! engaged) the leg brakes, and integrates the rigid body (eq. 1) with RK4. It
//! reports only leg lengths, as encoders would.
//!
//! The brakes (1e7 N/m, 5e4 N s/m) and end stops are stiff: RK4 needs the full
//! `substeps` (4; at least 3) to stay stable with the brakes locked on the
//! reference hexapod, and more for other payloads (below). Away from them the
//! rigid body is smooth, and one RK4 step per period (`smooth_substeps`)
//! reproduces a 64-sub-step integration to about 1e-11 m in closed loop. So a
//! period uses `substeps` when the brakes are locked or any leg starts it within
//! reach of an end stop (1 mm plus twice its travel at the current speed),
//! `smooth_substeps` otherwise. Disturbances are piecewise constant: a period is
//! split where one starts or ends, so RK4 never integrates across the jump.
//!
//! How many sub-steps the stiff forces need depends on the payload. Linearised at
//! a pose, a spring `k` and damper `c` on every leg give one mode per eigenvalue
//! `mu` of `J M^-1 J^T` (the inverse effective masses along the legs), with
//! `s^2 + c mu s + k mu = 0`. The brakes are overdamped, and their fast root is
//! about `c mu`: 5.9e3 /s on the reference hexapod (smallest effective mass
//! 8.2 kg), but 1.3e4 to 1.5e4 /s with its centre of mass 0.5 m off the axis
//! (3.4 to 3.7 kg: a leg far from the centre of mass turns a payload of small
//! inertia about it). RK4 is stable for `h |s|` up to 2.785 on the real axis, so
//! 4 sub-steps of a 1 ms period (`h |s|` 3.3 to 3.6) threw the legs out of the
//! stroke within 5 ms and the state went non-finite by 73 ms. A period therefore
//! takes at least enough sub-steps for `h |s| <= 2` (RK4's region holds the left
//! half-disk of radius 2.5; the rest is margin) at the fastest mode of the forces
//! acting: the brakes' at the pose they locked, the end stops' (plus the brakes')
//! at the current pose. [`PlantSimulator::new`] refuses a payload whose braked
//! plant would need more than [`MAX_STIFF_SUBSTEPS`] at its initial pose
//! ([`check_braked_plant`]).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check_range};
use crate::kinematics::{
    KinematicsError, LEG_ELEMENTS, LegGeometry, LegKinematics, TWIST_ELEMENTS, check_finite,
    pose_from_frame,
};
use crate::model::{LegVector, PlatformModel, Pose, Twist, rotation_from_euler};

/// The largest `h |s|` one RK4 sub-step of `h` may take on a mode `s` of the stiff
/// leg forces. RK4 is stable on the left half-disk of radius 2.5 (its amplification
/// is at most 0.87 on the rim) and on the real axis to 2.785; 2 keeps a margin for
/// what the linearisation leaves out.
const STIFF_STEP_REACH: f64 = 2.0;

/// The most RK4 sub-steps a control period may take on the stiff forces of the
/// brakes or end stops, so the plant keeps real time at 1 kHz: 16 times the
/// default `substeps`.
pub const MAX_STIFF_SUBSTEPS: u32 = 64;

/// The most sub-steps any period takes (the bound on `plant.substeps`).
const SUBSTEP_CEILING: u32 = 1000;

/// The fastest rate `|s|` (1/s) of the modes `s^2 + c mu s + k mu = 0` of a spring
/// `stiffness` and damper `damping` on every leg, for the largest inverse effective
/// leg mass `mu` (1/kg). Both roots grow with `mu`.
fn fastest_leg_mode(inverse_mass: f64, stiffness: f64, damping: f64) -> f64 {
    let damping_rate = damping * inverse_mass;
    let stiffness_rate = stiffness * inverse_mass;
    let discriminant = damping_rate * damping_rate - 4.0 * stiffness_rate;
    if discriminant >= 0.0 {
        0.5 * (damping_rate + discriminant.sqrt())
    } else {
        stiffness_rate.sqrt()
    }
}

/// The RK4 sub-steps (unrounded) a period of `period_s` needs to stay stable on a
/// spring `stiffness` and damper `damping` along every leg at the pose of `legs`.
fn stiff_substeps_needed(
    model: &PlatformModel,
    legs: &LegKinematics,
    period_s: f64,
    stiffness: f64,
    damping: f64,
) -> f64 {
    let inverse_mass = model.largest_inverse_leg_mass(legs);
    period_s * fastest_leg_mode(inverse_mass, stiffness, damping) / STIFF_STEP_REACH
}

/// Sub-steps for a period with those stiff forces: at least `config.substeps`,
/// at most the ceiling.
fn stiff_substeps(
    model: &PlatformModel,
    config: &PlantConfig,
    legs: &LegKinematics,
    stiffness: f64,
    damping: f64,
) -> u32 {
    let needed = stiff_substeps_needed(model, legs, config.control_period_s, stiffness, damping);
    let needed = needed.ceil().min(f64::from(SUBSTEP_CEILING)) as u32;
    needed.max(config.substeps)
}

/// The plant simulator and the commands that run it, as errors name them.
pub const PLANT_USERS: &str = "the plant simulator (`replay` and `paper`; `fly`, `listen` and `serve` run position-driven rigs on a simulated position-driven base)";

/// Refuses a payload whose plant cannot be held on its brakes at `pose`: RK4 would
/// need more than [`MAX_STIFF_SUBSTEPS`] sub-steps per period to stay stable on
/// them. The error names `payload.centre_of_mass_m`, the value, and how far off
/// the axis it may be in its direction with this mass and inertia.
pub fn check_braked_plant(
    model: &PlatformModel,
    config: &PlantConfig,
    pose: &Pose,
) -> Result<(), ConfigError> {
    model.check_force_driven(PLANT_USERS)?;
    let needed = |model: &PlatformModel| {
        stiff_substeps_needed(
            model,
            &model.legs(pose),
            config.control_period_s,
            config.brake_stiffness_n_per_m,
            config.brake_damping_n_s_per_m,
        )
    };
    let limit = f64::from(MAX_STIFF_SUBSTEPS);
    let here = needed(model);
    if here <= limit {
        return Ok(());
    }
    let centre = model.centre_of_mass_m;
    let off_axis_m = centre.xy().norm();
    let with_offset = |share: f64| {
        let mut trial = model.clone();
        trial.centre_of_mass_m = Vector3::new(centre.x * share, centre.y * share, centre.z);
        trial
    };
    let brakes = format!(
        "the leg brakes ({} N/m, {} N s/m) would need {:.0} RK4 sub-steps per {} s period \
         to hold it stably (smallest effective leg mass {:.3} kg at pose {:?}), over the {} \
         the plant may take",
        config.brake_stiffness_n_per_m,
        config.brake_damping_n_s_per_m,
        here.ceil(),
        config.control_period_s,
        1.0 / model.largest_inverse_leg_mass(&model.legs(pose)),
        pose.as_slice(),
        MAX_STIFF_SUBSTEPS
    );
    let expected = if needed(&with_offset(0.0)) > limit {
        format!(
            "a payload the braked plant can hold, but even on the axis {brakes}: raise \
             payload.inertia_kg_m2 or payload.mass_kg"
        )
    } else {
        // The largest share of the offset that still holds, by bisection.
        let inside =
            crate::fit::largest_inside(0.0, 1.0, 40, |share| needed(&with_offset(share)) <= limit);
        format!(
            "a centre of mass at most {:.3} m off the axis in this direction with this \
             payload.mass_kg and payload.inertia_kg_m2 (it is {off_axis_m:.3} m off): {brakes}",
            inside * off_axis_m
        )
    };
    Err(ConfigError::OutOfRange {
        key: "payload.centre_of_mass_m".into(),
        value: format!("{:?}", [centre.x, centre.y, centre.z]),
        expected,
    })
}

/// Plant settings. All have defaults; TOML tables use these key names.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Control period: the time one [`PlantSimulator::step`] advances (s).
    pub control_period_s: f64,
    /// RK4 sub-steps per control period while the brakes are locked or a leg is
    /// near an end stop (stiff forces).
    pub substeps: u32,
    /// RK4 sub-steps per control period otherwise (smooth rigid-body motion); never
    /// more than `substeps`.
    pub smooth_substeps: u32,
    /// End-stop spring stiffness beyond the stroke (N/m).
    pub end_stop_stiffness_n_per_m: f64,
    /// End-stop damping while compressed (N s/m).
    pub end_stop_damping_n_s_per_m: f64,
    /// Leg brake stiffness when the legs are locked (N/m).
    pub brake_stiffness_n_per_m: f64,
    /// Leg brake damping when the legs are locked (N s/m).
    pub brake_damping_n_s_per_m: f64,
    pub encoder: EncoderConfig,
    /// Forces added along the legs over time.
    pub disturbances: Vec<LegDisturbance>,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            control_period_s: 1e-3,
            substeps: 4,
            smooth_substeps: 1,
            end_stop_stiffness_n_per_m: 2.0e6,
            end_stop_damping_n_s_per_m: 2.0e4,
            brake_stiffness_n_per_m: 1.0e7,
            brake_damping_n_s_per_m: 5.0e4,
            encoder: EncoderConfig::default(),
            disturbances: Vec::new(),
        }
    }
}

impl PlantConfig {
    /// This config with a constant `force_n` on leg `leg` (1 to 6) from `start_s` on.
    pub fn with_disturbance(mut self, leg: u8, force_n: f64, start_s: f64) -> Self {
        self.disturbances.push(LegDisturbance {
            leg,
            force_n,
            start_s,
            end_s: None,
        });
        self
    }
}

/// Leg-length encoder model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    /// Quantisation step (m); 0 reads the exact length.
    pub resolution_m: f64,
    /// Standard deviation of Gaussian read noise (m); 0 is noiseless.
    pub noise_std_m: f64,
    /// Seed of the noise generator, so runs repeat exactly.
    pub seed: u64,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            resolution_m: 0.0,
            noise_std_m: 0.0,
            seed: 1,
        }
    }
}

/// A force along one leg (positive extends it) from `start_s` until `end_s`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LegDisturbance {
    /// Leg number, 1 to 6.
    pub leg: u8,
    pub force_n: f64,
    pub start_s: f64,
    /// End of the disturbance; absent means it lasts forever.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
}

impl LegDisturbance {
    /// Where the force switches on or off.
    fn edges_s(&self) -> [Option<f64>; 2] {
        [Some(self.start_s), self.end_s]
    }

    fn force_at(&self, time_s: f64) -> f64 {
        let after_start = time_s >= self.start_s;
        let before_end = self.end_s.is_none_or(|end| time_s < end);
        if after_start && before_end {
            self.force_n
        } else {
            0.0
        }
    }
}

/// A plant failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    #[error("the plant state became non-finite at t = {time_s} s")]
    Diverged { time_s: f64 },
}

/// The true state of the simulated platform, for logging and tests. The controller
/// sees only [`PlantSimulator::measured_lengths`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantTruth {
    pub time_s: f64,
    /// Moving-frame origin in the base frame (m).
    pub position_m: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
    /// Twist `[v; omega]`, base-frame axes.
    pub twist: Twist,
    /// Its rate `[vdot; omegadot]` under the current forces (eq. 1).
    pub twist_rate: Twist,
    /// Pose relative to neutral.
    pub pose: Pose,
    pub leg_lengths_m: LegVector,
    pub leg_velocities_mps: LegVector,
    /// Total force along each leg at the end of the step: actuator, disturbance,
    /// end stop and brake (N).
    pub leg_forces_n: LegVector,
    /// The actuator part after saturation (N).
    pub actuator_forces_n: LegVector,
    /// The injected disturbance part (N).
    pub disturbance_forces_n: LegVector,
    /// Bit i set when leg i+1's command exceeded the force limit this step.
    pub saturated_mask: u32,
}

#[derive(Debug, Clone, Copy)]
struct BodyState {
    position: Vector3<f64>,
    orientation: Quaternion<f64>,
    twist: Twist,
}

#[derive(Debug, Clone, Copy)]
struct BodyRate {
    velocity: Vector3<f64>,
    orientation_rate: Quaternion<f64>,
    twist_rate: Twist,
}

impl BodyState {
    fn advanced(&self, rate: &BodyRate, dt: f64) -> Self {
        Self {
            position: self.position + rate.velocity * dt,
            orientation: self.orientation + rate.orientation_rate * dt,
            twist: self.twist + rate.twist_rate * dt,
        }
    }
}

/// Forces along the legs at one state.
struct LegForces {
    total: LegVector,
    disturbance: LegVector,
}

/// The simulated Stewart platform.
#[derive(Debug, Clone)]
pub struct PlantSimulator {
    model: PlatformModel,
    config: PlantConfig,
    state: BodyState,
    steps: u64,
    actuator_forces_n: LegVector,
    saturated_mask: u32,
    brake_lengths_m: Option<LegVector>,
    /// Sub-steps per period on the brakes, from the pose they locked at.
    braked_substeps: u32,
    noise: Option<(Pcg64Mcg, Normal<f64>)>,
    /// The legs at the current state, computed once per step.
    legs: LegGeometry,
}

impl PlantSimulator {
    /// A plant at rest at `initial_pose` (relative to neutral), time 0.
    pub fn new(
        model: PlatformModel,
        config: PlantConfig,
        initial_pose: &Pose,
    ) -> Result<Self, PlantError> {
        validate(&config)?;
        model.inverse_kinematics(initial_pose)?;
        check_braked_plant(&model, &config, initial_pose)?;
        let rotation = rotation_from_euler(initial_pose[3], initial_pose[4], initial_pose[5]);
        let orientation = UnitQuaternion::from_matrix(&rotation).into_inner();
        let position = model.neutral_position_m()
            + Vector3::new(initial_pose[0], initial_pose[1], initial_pose[2]);
        let noise = if config.encoder.noise_std_m > 0.0 {
            let normal = Normal::new(0.0, config.encoder.noise_std_m).map_err(|error| {
                PlantError::Config(ConfigError::OutOfRange {
                    key: "plant.encoder.noise_std_m".into(),
                    value: config.encoder.noise_std_m.to_string(),
                    expected: format!("a valid standard deviation ({error})"),
                })
            })?;
            Some((Pcg64Mcg::seed_from_u64(config.encoder.seed), normal))
        } else {
            None
        };
        let state = BodyState {
            position,
            orientation,
            twist: Twist::zeros(),
        };
        let legs = legs_at(&model, &state);
        // At rest on its actuators until the first command: the truth at time 0
        // is held still, not falling (no command has acted yet).
        let holding_forces_n = model
            .static_leg_forces(&model.legs(initial_pose))
            .unwrap_or_else(|_| LegVector::zeros());
        Ok(Self {
            model,
            state,
            steps: 0,
            actuator_forces_n: holding_forces_n,
            saturated_mask: 0,
            brake_lengths_m: None,
            braked_substeps: config.substeps,
            noise,
            legs,
            config,
        })
    }

    /// Simulated time since the start (s).
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.config.control_period_s
    }

    pub fn model(&self) -> &PlatformModel {
        &self.model
    }

    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// Sets the twist `[v; omega]` (base-frame axes), for tests and initial conditions.
    pub fn set_twist(&mut self, twist: &Twist) -> Result<(), PlantError> {
        check_finite("twist", &TWIST_ELEMENTS, twist.as_slice())?;
        self.state.twist = *twist;
        Ok(())
    }

    /// Engages the leg brakes at the current leg lengths. While locked, actuator
    /// commands are ignored; disturbances still act.
    pub fn lock_legs(&mut self) {
        self.brake_lengths_m = Some(self.legs.lengths_m);
        let config = &self.config;
        self.braked_substeps = stiff_substeps(
            &self.model,
            config,
            &self.kinematics_now(),
            config.brake_stiffness_n_per_m,
            config.brake_damping_n_s_per_m,
        );
    }

    /// The inverse kinematics (with the Jacobian) at the current state.
    fn kinematics_now(&self) -> LegKinematics {
        self.model
            .legs_at(&self.state.position, &rotation_of(&self.state))
    }

    /// Releases the leg brakes.
    pub fn unlock_legs(&mut self) {
        self.brake_lengths_m = None;
    }

    /// Advances one control period with leg force commands `force_command_n` (N) and
    /// returns the encoder readings. A non-finite command is rejected and the plant
    /// does not move.
    pub fn step(&mut self, force_command_n: &LegVector) -> Result<LegVector, PlantError> {
        check_finite("force command", &LEG_ELEMENTS, force_command_n.as_slice())?;
        let limit = self.model.force_limit_n;
        let mut saturated_mask = 0;
        for (leg, command) in force_command_n.iter().enumerate() {
            if command.abs() > limit {
                saturated_mask |= 1 << leg;
            }
        }
        let actuator = force_command_n.map(|command| command.clamp(-limit, limit));
        let substeps = self.substeps_now();
        let period_s = self.config.control_period_s;
        let end_s = (self.steps + 1) as f64 * period_s;
        let mut state = self.state;
        let mut piece_start_s = self.time_s();
        while piece_start_s < end_s {
            let piece_end_s = self.next_disturbance_edge_s(piece_start_s, end_s);
            let disturbance = self.disturbance_at(0.5 * (piece_start_s + piece_end_s));
            // A share of the sub-steps in proportion to the piece's length (the
            // margin keeps rounding in the times from adding one).
            let share = f64::from(substeps) * (piece_end_s - piece_start_s) / period_s;
            let pieces = (share - 1e-6).ceil().max(1.0);
            let dt = (piece_end_s - piece_start_s) / pieces;
            for _ in 0..pieces as u32 {
                state = self.rk4(&state, dt, &actuator, &disturbance);
            }
            piece_start_s = piece_end_s;
        }
        let finite = state.position.iter().all(|v| v.is_finite())
            && state.orientation.coords.iter().all(|v| v.is_finite())
            && state.twist.iter().all(|v| v.is_finite());
        if !finite {
            return Err(PlantError::Diverged { time_s: end_s });
        }
        self.state = state;
        self.legs = legs_at(&self.model, &state);
        self.steps += 1;
        self.actuator_forces_n = actuator;
        self.saturated_mask = saturated_mask;
        Ok(self.measured_lengths())
    }

    /// Encoder readings of the current leg lengths: quantised and noisy as configured.
    pub fn measured_lengths(&mut self) -> LegVector {
        let mut lengths = self.legs.lengths_m;
        let resolution = self.config.encoder.resolution_m;
        for length in lengths.iter_mut() {
            if let Some((rng, normal)) = self.noise.as_mut() {
                *length += normal.sample(rng);
            }
            if resolution > 0.0 {
                *length = (*length / resolution).round() * resolution;
            }
        }
        lengths
    }

    /// The true state, which the controller must not use.
    pub fn truth(&self) -> PlantTruth {
        let rotation = rotation_of(&self.state);
        let legs = &self.legs;
        let forces = self.leg_forces(&self.state, legs, self.time_s(), &self.actuator_forces_n);
        let wrench = legs.wrench_from_leg_forces(&forces.total);
        let twist_rate = self.model.twist_rate(&rotation, &self.state.twist, &wrench);
        PlantTruth {
            time_s: self.time_s(),
            position_m: self.state.position,
            orientation: UnitQuaternion::new_normalize(self.state.orientation),
            twist: self.state.twist,
            twist_rate,
            pose: pose_from_frame(&self.model, &self.state.position, &rotation),
            leg_lengths_m: legs.lengths_m,
            leg_velocities_mps: legs.leg_velocities(&self.state.twist),
            leg_forces_n: forces.total,
            actuator_forces_n: self.actuator_forces_n,
            disturbance_forces_n: forces.disturbance,
            saturated_mask: self.saturated_mask,
        }
    }

    /// Sub-steps for the coming period: `substeps` if the brakes are locked or a leg
    /// may reach an end stop within it, else `smooth_substeps`; more when the
    /// stiff forces' fastest mode needs them (module docs).
    fn substeps_now(&self) -> u32 {
        let config = &self.config;
        let smooth = config.smooth_substeps.min(config.substeps);
        let braked = self.brake_lengths_m.is_some();
        let legs = &self.legs;
        let speeds = legs.leg_velocities(&self.state.twist);
        let [min_m, max_m] = self.model.stroke_m;
        let near_end_stop = (0..6).any(|leg| {
            let reach = 1e-3 + 2.0 * speeds[leg].abs() * config.control_period_s;
            let length = legs.lengths_m[leg];
            !(length - reach > min_m && length + reach < max_m)
        });
        match (braked, near_end_stop) {
            (false, false) => smooth,
            (true, false) => self.braked_substeps,
            (_, true) => {
                let (mut stiffness, mut damping) = (
                    config.end_stop_stiffness_n_per_m,
                    config.end_stop_damping_n_s_per_m,
                );
                if braked {
                    stiffness += config.brake_stiffness_n_per_m;
                    damping += config.brake_damping_n_s_per_m;
                }
                let kinematics = self.kinematics_now();
                stiff_substeps(&self.model, config, &kinematics, stiffness, damping)
            }
        }
    }

    /// The first time a disturbance starts or ends in `(from_s, to_s)`, or `to_s`.
    /// Edges within a nanosecond of either end count as on it.
    fn next_disturbance_edge_s(&self, from_s: f64, to_s: f64) -> f64 {
        let margin_s = 1e-9;
        self.config
            .disturbances
            .iter()
            .flat_map(LegDisturbance::edges_s)
            .flatten()
            .filter(|edge_s| *edge_s > from_s + margin_s && *edge_s < to_s - margin_s)
            .fold(to_s, f64::min)
    }

    fn rk4(
        &self,
        state: &BodyState,
        dt: f64,
        actuator: &LegVector,
        disturbance: &LegVector,
    ) -> BodyState {
        let k1 = self.rate(state, actuator, disturbance);
        let k2 = self.rate(&state.advanced(&k1, dt / 2.0), actuator, disturbance);
        let k3 = self.rate(&state.advanced(&k2, dt / 2.0), actuator, disturbance);
        let k4 = self.rate(&state.advanced(&k3, dt), actuator, disturbance);
        // The RK4 weighted mean, applied as four linear updates.
        let mut next = state
            .advanced(&k1, dt / 6.0)
            .advanced(&k2, dt / 3.0)
            .advanced(&k3, dt / 3.0)
            .advanced(&k4, dt / 6.0);
        next.orientation = next.orientation.normalize();
        next
    }

    /// The state derivative: `pdot = v`, `qdot = 1/2 omega q`, `Xddot` from eq. 1.
    ///
    /// One pass over the legs computes each leg's geometry, speed and force and adds
    /// its wrench, without building the leg arrays; then the block solve of `M`.
    fn rate(&self, state: &BodyState, actuator: &LegVector, disturbance: &LegVector) -> BodyRate {
        let rotation = rotation_of(state);
        let velocity = Vector3::new(state.twist[0], state.twist[1], state.twist[2]);
        let omega = Vector3::new(state.twist[3], state.twist[4], state.twist[5]);
        let mut force = Vector3::zeros();
        let mut moment = Vector3::zeros();
        for leg in 0..6 {
            let arm = rotation * self.model.platform_joints_m[leg];
            let leg_vector = state.position + arm - self.model.base_joints_m[leg];
            let length = leg_vector.norm();
            let direction = leg_vector * length.recip();
            let speed = direction.dot(&(velocity + omega.cross(&arm)));
            let total = self.leg_force(leg, length, speed, actuator[leg], disturbance[leg]);
            let along = direction * total;
            force += along;
            moment += arm.cross(&along);
        }
        let wrench = Twist::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
        let twist_rate = self.model.twist_rate(&rotation, &state.twist, &wrench);
        let omega = Quaternion::new(0.0, state.twist[3], state.twist[4], state.twist[5]);
        BodyRate {
            velocity,
            orientation_rate: omega * state.orientation * 0.5,
            twist_rate,
        }
    }

    /// The injected disturbance on each leg at `time_s` (N).
    fn disturbance_at(&self, time_s: f64) -> LegVector {
        let mut disturbance = LegVector::zeros();
        for entry in &self.config.disturbances {
            disturbance[usize::from(entry.leg - 1)] += entry.force_at(time_s);
        }
        disturbance
    }

    /// Total force along leg `leg` (0-based) of length `length` extending at `speed`:
    /// the disturbance, the actuator (or the brake when locked) and the end stops,
    /// which push back, never pull.
    fn leg_force(
        &self,
        leg: usize,
        length: f64,
        speed: f64,
        actuator: f64,
        disturbance: f64,
    ) -> f64 {
        let config = &self.config;
        let [min_m, max_m] = self.model.stroke_m;
        let mut total = disturbance
            + match &self.brake_lengths_m {
                Some(locked) => {
                    -config.brake_stiffness_n_per_m * (length - locked[leg])
                        - config.brake_damping_n_s_per_m * speed
                }
                None => actuator,
            };
        if length < min_m {
            let push = config.end_stop_stiffness_n_per_m * (min_m - length)
                - config.end_stop_damping_n_s_per_m * speed;
            total += push.max(0.0);
        } else if length > max_m {
            let push = config.end_stop_stiffness_n_per_m * (length - max_m)
                + config.end_stop_damping_n_s_per_m * speed;
            total -= push.max(0.0);
        }
        total
    }

    fn leg_forces(
        &self,
        state: &BodyState,
        legs: &LegGeometry,
        time_s: f64,
        actuator: &LegVector,
    ) -> LegForces {
        let velocities = legs.leg_velocities(&state.twist);
        let disturbance = self.disturbance_at(time_s);
        let total = LegVector::from_fn(|leg, _| {
            self.leg_force(
                leg,
                legs.lengths_m[leg],
                velocities[leg],
                actuator[leg],
                disturbance[leg],
            )
        });
        LegForces { total, disturbance }
    }
}

/// The rotation matrix of the state's (normalised) orientation.
fn rotation_of(state: &BodyState) -> nalgebra::Matrix3<f64> {
    UnitQuaternion::new_unchecked(state.orientation.normalize())
        .to_rotation_matrix()
        .into_inner()
}

fn legs_at(model: &PlatformModel, state: &BodyState) -> LegGeometry {
    model.leg_geometry_at(&state.position, &rotation_of(state))
}

fn validate(config: &PlantConfig) -> Result<(), PlantError> {
    let range = |key: &str, value: f64, min: f64, max: f64| {
        check_range(&format!("plant.{key}"), value, min, max).map(|_| ())
    };
    range("control_period_s", config.control_period_s, 1e-5, 0.1)?;
    let ceiling = f64::from(SUBSTEP_CEILING);
    range("substeps", f64::from(config.substeps), 1.0, ceiling)?;
    range(
        "smooth_substeps",
        f64::from(config.smooth_substeps),
        1.0,
        ceiling,
    )?;
    range(
        "end_stop_stiffness_n_per_m",
        config.end_stop_stiffness_n_per_m,
        0.0,
        1e9,
    )?;
    range(
        "end_stop_damping_n_s_per_m",
        config.end_stop_damping_n_s_per_m,
        0.0,
        1e8,
    )?;
    range(
        "brake_stiffness_n_per_m",
        config.brake_stiffness_n_per_m,
        0.0,
        1e9,
    )?;
    range(
        "brake_damping_n_s_per_m",
        config.brake_damping_n_s_per_m,
        0.0,
        1e8,
    )?;
    range(
        "encoder.resolution_m",
        config.encoder.resolution_m,
        0.0,
        0.01,
    )?;
    range("encoder.noise_std_m", config.encoder.noise_std_m, 0.0, 0.01)?;
    for (index, disturbance) in config.disturbances.iter().enumerate() {
        range(
            &format!("disturbances[{index}].leg"),
            f64::from(disturbance.leg),
            1.0,
            6.0,
        )?;
        range(
            &format!("disturbances[{index}].force_n"),
            disturbance.force_n,
            -1e6,
            1e6,
        )?;
        range(
            &format!("disturbances[{index}].start_s"),
            disturbance.start_s,
            0.0,
            1e9,
        )?;
        if let Some(end) = disturbance.end_s {
            range(
                &format!("disturbances[{index}].end_s"),
                end,
                disturbance.start_s,
                1e9,
            )?;
        }
    }
    Ok(())
}
