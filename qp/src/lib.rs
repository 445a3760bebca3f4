//! A dense dual active-set QP solver (Goldfarb and Idnani, "A numerically stable
//! dual method for solving strictly convex quadratic programs", Math.
//! Programming 27, 1983) for `min 1/2 u' H u + g' u` subject to `n_i' u >= b_i`.
//!
//! `H` is fixed, so its Cholesky factor is computed once; each solve starts
//! from the unconstrained minimum `-H^-1 g` and adds the most violated
//! constraint until none is violated, dropping constraints whose multiplier
//! would turn negative. `J = L^-T Q` and the triangular `R` are updated by
//! Givens rotations (their section 4). The constraints are not stored: they are
//! asked for through [`Constraints`], so a caller can generate them from a
//! trajectory. Warm start: the last solve's active constraints whose normals
//! have not changed keep their factors (only the bounds and `g` moved), and the
//! solve starts from the minimum with them held as equalities, dropping any
//! whose multiplier turned negative. The other constraints active last time are
//! then tried first, in their order, each added if it is violated, before the
//! search for the most violated one; a sequence of similar problems then makes
//! few changes. `J` is rebuilt from `L^-T` after [`REFACTOR_INTERVAL`] solves
//! (at the latest after [`REFACTOR_LIMIT`]), which bounds the round-off its
//! rotations gather. Every buffer is allocated at construction.

use nalgebra::DMatrix;

/// Solves after which `J` is rebuilt from `L^-T` at the first solve that
/// keeps no factors, which costs only the copy.
pub const REFACTOR_INTERVAL: u32 = 1000;
/// Solves after which `J` is rebuilt even if that discards kept factors.
pub const REFACTOR_LIMIT: u32 = 10 * REFACTOR_INTERVAL;

/// The constraints of one solve, generated on demand.
pub trait Constraints {
    /// The constraint most violated at `u` by more than its tolerance, if any.
    fn most_violated(&mut self, u: &[f64]) -> Option<usize>;
    /// Writes constraint `id`'s normal `n_id` into `normal` and the indices of
    /// its non-zero entries into `support`; returns how many there are.
    fn normal(&self, id: usize, normal: &mut [f64], support: &mut [usize]) -> usize;
    /// `n_id' u - b_id`: negative when violated.
    fn slack(&self, id: usize, u: &[f64]) -> f64;
    /// Whether constraint `id` is violated at `u` by more than its tolerance.
    fn violated(&self, id: usize, u: &[f64]) -> bool;
    /// Whether constraint `id`'s normal is the one it had at the last solve
    /// (its bound may have moved), so the factors built with it still hold.
    fn normal_unchanged(&self, id: usize) -> bool;
}

/// Why a solve stopped without an optimum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpFailure {
    /// The constraints cannot all hold.
    Infeasible,
    /// More active-set changes than the budget allows.
    IterationLimit,
}

/// The solver's factors and work space, for one fixed `H`.
#[derive(Debug, Clone)]
pub struct DualActiveSet {
    n: usize,
    /// `L^-T`, column-major, with `H = L L'`.
    j_initial: Vec<f64>,
    /// `J`, column-major.
    j: Vec<f64>,
    /// `R`, column-major, upper triangular in its first `active.len()` columns.
    r: Vec<f64>,
    active: Vec<usize>,
    /// The last solve's active set.
    previous: Vec<usize>,
    /// Solves since `J` was last rebuilt from `j_initial`.
    solves_since_refactor: u32,
    dual: Vec<f64>,
    d: Vec<f64>,
    z: Vec<f64>,
    step: Vec<f64>,
    normal: Vec<f64>,
    support: Vec<usize>,
    drops: u64,
}

impl DualActiveSet {
    /// Factors `hessian` (symmetric positive definite); `None` if it is not.
    pub fn new(hessian: &DMatrix<f64>) -> Option<Self> {
        let n = hessian.nrows();
        let cholesky = hessian.clone().cholesky()?;
        let l_inverse = cholesky.l().try_inverse()?;
        let j_initial: Vec<f64> = l_inverse.transpose().as_slice().to_vec();
        Some(Self {
            n,
            j: j_initial.clone(),
            j_initial,
            r: vec![0.0; n * n],
            active: Vec::with_capacity(n),
            previous: Vec::with_capacity(n),
            solves_since_refactor: 0,
            dual: vec![0.0; n],
            d: vec![0.0; n],
            z: vec![0.0; n],
            step: vec![0.0; n],
            normal: vec![0.0; n],
            support: vec![0; n],
            drops: 0,
        })
    }

    /// Constraints dropped from the active set over all solves.
    pub fn drops(&self) -> u64 {
        self.drops
    }

    /// Constraints active at the last solve's end.
    pub fn active(&self) -> &[usize] {
        &self.active
    }

    /// Clears the warm start, for a problem whose constraint ids mean other
    /// constraints than the last one's.
    pub fn forget(&mut self) {
        self.active.clear();
    }

    /// Solves from `u`, which must hold the unconstrained minimum `-H^-1 g` on
    /// entry, and holds the solution on return, warm-started from the last
    /// solve's active set (see [`Self::forget`]). At most `max_iterations`
    /// active-set changes. Returns how many were made.
    pub fn solve(
        &mut self,
        u: &mut [f64],
        constraints: &mut impl Constraints,
        max_iterations: usize,
    ) -> Result<usize, QpFailure> {
        let n = self.n;
        self.previous.clear();
        self.previous.extend_from_slice(&self.active);
        for index in (0..self.active.len()).rev() {
            if !constraints.normal_unchanged(self.active[index]) {
                self.drop(index);
            }
        }
        self.solves_since_refactor += 1;
        let since = self.solves_since_refactor;
        if since >= REFACTOR_LIMIT || (since >= REFACTOR_INTERVAL && self.active.is_empty()) {
            self.solves_since_refactor = 0;
            self.j.copy_from_slice(&self.j_initial);
            self.active.clear();
        }
        let mut iterations = self.hold_kept_rows(u, constraints);
        let mut hinted = 0;
        loop {
            let added = if hinted < self.previous.len() {
                let id = self.previous[hinted];
                hinted += 1;
                if self.active.contains(&id) || !constraints.violated(id, u) {
                    continue;
                }
                id
            } else {
                match constraints.most_violated(u) {
                    Some(id) => id,
                    None => break,
                }
            };
            let nonzeros = constraints.normal(added, &mut self.normal, &mut self.support);
            let normal_squared: f64 = self.support[..nonzeros]
                .iter()
                .map(|&i| self.normal[i].powi(2))
                .sum();
            let mut added_dual = 0.0;
            loop {
                iterations += 1;
                if iterations > max_iterations {
                    return Err(QpFailure::IterationLimit);
                }
                let q = self.active.len();
                let support = &self.support[..nonzeros];
                // d = J' n, z = J2 d2 (the primal step), r = R^-1 d1 (the dual step).
                for column in 0..n {
                    let j = &self.j[column * n..(column + 1) * n];
                    self.d[column] = support.iter().map(|&i| j[i] * self.normal[i]).sum();
                }
                self.z.fill(0.0);
                for column in q..n {
                    let scale = self.d[column];
                    let j = &self.j[column * n..(column + 1) * n];
                    for (z, j) in self.z.iter_mut().zip(j) {
                        *z += scale * j;
                    }
                }
                for row in (0..q).rev() {
                    let mut sum = self.d[row];
                    for column in row + 1..q {
                        sum -= self.r[row + column * n] * self.step[column];
                    }
                    self.step[row] = sum / self.r[row + row * n];
                }
                // Partial step: the largest before an active multiplier hits 0.
                let mut partial = f64::INFINITY;
                let mut dropped = None;
                for index in 0..q {
                    if self.step[index] > 0.0 {
                        let ratio = self.dual[index] / self.step[index];
                        if ratio < partial {
                            partial = ratio;
                            dropped = Some(index);
                        }
                    }
                }
                // Full step: the one that makes the added constraint hold.
                let curvature: f64 = support.iter().map(|&i| self.z[i] * self.normal[i]).sum();
                let full = if curvature > 1e-14 * normal_squared {
                    -constraints.slack(added, u) / curvature
                } else {
                    f64::INFINITY
                };
                let length = partial.min(full);
                if !length.is_finite() {
                    return Err(QpFailure::Infeasible);
                }
                for index in 0..q {
                    self.dual[index] -= length * self.step[index];
                }
                added_dual += length;
                if full.is_finite() {
                    for (u, z) in u.iter_mut().zip(&self.z) {
                        *u += length * z;
                    }
                }
                if full <= partial {
                    self.add(added, added_dual);
                    break;
                }
                if let Some(index) = dropped {
                    self.drop(index);
                    self.drops += 1;
                }
            }
        }
        Ok(iterations)
    }

    /// Moves `u` from the unconstrained minimum `u0` to the minimum with the
    /// active constraints held as equalities, whose factors are current:
    /// `t = R^-T (b - N' u0)`, multipliers `R^-1 t` and `u = u0 + J1 t`.
    /// Drops the constraint with the most negative multiplier until none is
    /// negative; returns how many it dropped.
    fn hold_kept_rows(&mut self, u: &mut [f64], constraints: &impl Constraints) -> usize {
        let n = self.n;
        let mut dropped = 0;
        loop {
            let q = self.active.len();
            if q == 0 {
                return dropped;
            }
            for (row, &id) in self.active.iter().enumerate() {
                let mut sum = -constraints.slack(id, u);
                for column in 0..row {
                    sum -= self.r[column + row * n] * self.d[column];
                }
                self.d[row] = sum / self.r[row + row * n];
            }
            for row in (0..q).rev() {
                let mut sum = self.d[row];
                for column in row + 1..q {
                    sum -= self.r[row + column * n] * self.dual[column];
                }
                self.dual[row] = sum / self.r[row + row * n];
            }
            let most_negative = (0..q)
                .filter(|&index| self.dual[index] < 0.0)
                .min_by(|&a, &b| self.dual[a].total_cmp(&self.dual[b]));
            if let Some(index) = most_negative {
                self.drop(index);
                self.drops += 1;
                dropped += 1;
                continue;
            }
            for column in 0..q {
                let scale = self.d[column];
                let j = &self.j[column * n..(column + 1) * n];
                for (u, j) in u.iter_mut().zip(j) {
                    *u += scale * j;
                }
            }
            return dropped;
        }
    }

    /// Adds `id` with multiplier `dual`, using `d = J' n` of the current `J`.
    fn add(&mut self, id: usize, dual: f64) {
        let n = self.n;
        let q = self.active.len();
        for column in (q + 1..n).rev() {
            let (a, b) = (self.d[column - 1], self.d[column]);
            if b == 0.0 {
                continue;
            }
            let (c, s, h) = givens(a, b);
            self.d[column - 1] = h;
            self.d[column] = 0.0;
            self.rotate_j(column - 1, c, s);
        }
        for row in 0..=q {
            self.r[row + q * n] = self.d[row];
        }
        self.active.push(id);
        self.dual[q] = dual;
    }

    /// Drops the active constraint at `index` and restores `R`'s triangle.
    fn drop(&mut self, index: usize) {
        let n = self.n;
        let q = self.active.len();
        self.active.remove(index);
        for k in index..q - 1 {
            self.dual[k] = self.dual[k + 1];
            for row in 0..q {
                self.r[row + k * n] = self.r[row + (k + 1) * n];
            }
        }
        for row in 0..q {
            self.r[row + (q - 1) * n] = 0.0;
        }
        for column in index..q - 1 {
            let (a, b) = (self.r[column + column * n], self.r[column + 1 + column * n]);
            if b == 0.0 {
                continue;
            }
            let (c, s, _) = givens(a, b);
            for k in column..q - 1 {
                let (x, y) = (self.r[column + k * n], self.r[column + 1 + k * n]);
                self.r[column + k * n] = c * x + s * y;
                self.r[column + 1 + k * n] = -s * x + c * y;
            }
            self.rotate_j(column, c, s);
        }
    }

    /// Columns `first` and `first + 1` of `J` by the rotation `(c, s)`.
    fn rotate_j(&mut self, first: usize, c: f64, s: f64) {
        let n = self.n;
        let (left, right) = self.j.split_at_mut((first + 1) * n);
        let a = &mut left[first * n..];
        let b = &mut right[..n];
        for (x, y) in a.iter_mut().zip(b.iter_mut()) {
            let (p, q) = (*x, *y);
            *x = c * p + s * q;
            *y = -s * p + c * q;
        }
    }
}

/// The rotation `(c, s)` that takes `(a, b)`, `b != 0`, to `(h, 0)`, and `h`.
/// `a` and `b` are scaled first: `hypot` of subnormals (round-off left in `d`)
/// loses precision, and a rotation with `c^2 + s^2 != 1` would corrupt `J`,
/// which is kept from solve to solve.
fn givens(a: f64, b: f64) -> (f64, f64, f64) {
    let scale = a.abs().max(b.abs());
    let (x, y) = (a / scale, b / scale);
    let length = x.hypot(y);
    (x / length, y / length, scale * length)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    /// Box and general constraints given as dense rows `n' u >= b`.
    struct Rows {
        rows: Vec<(Vec<f64>, f64)>,
        /// Per row, whether its normal counts as changed since the last solve.
        moving: Vec<bool>,
    }

    impl Rows {
        fn fixed(rows: Vec<(Vec<f64>, f64)>) -> Self {
            let moving = vec![false; rows.len()];
            Self { rows, moving }
        }
    }

    impl Constraints for Rows {
        fn most_violated(&mut self, u: &[f64]) -> Option<usize> {
            let mut worst = None;
            let mut least = -1e-10;
            for id in 0..self.rows.len() {
                let slack = self.slack(id, u);
                if slack < least {
                    least = slack;
                    worst = Some(id);
                }
            }
            worst
        }
        fn normal(&self, id: usize, normal: &mut [f64], support: &mut [usize]) -> usize {
            normal.copy_from_slice(&self.rows[id].0);
            for (i, s) in support.iter_mut().enumerate() {
                *s = i;
            }
            normal.len()
        }
        fn slack(&self, id: usize, u: &[f64]) -> f64 {
            dot(&self.rows[id].0, u) - self.rows[id].1
        }
        fn violated(&self, id: usize, u: &[f64]) -> bool {
            self.slack(id, u) < -1e-10
        }
        fn normal_unchanged(&self, id: usize) -> bool {
            !self.moving[id]
        }
    }

    fn unconstrained(h: &DMatrix<f64>, g: &[f64]) -> Vec<f64> {
        let g = nalgebra::DVector::from_column_slice(g);
        (-(h.clone().cholesky().unwrap().solve(&g)))
            .as_slice()
            .to_vec()
    }

    #[test]
    fn solves_a_small_qp_with_its_known_optimum() {
        // min (u1 - 1)^2 + (u2 - 2.5)^2 s.t. the five constraints of Nocedal and
        // Wright's example 16.4; the optimum is (1.4, 1.7).
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0]);
        let g = [-2.0, -5.0];
        let mut rows = Rows::fixed(vec![
            (vec![1.0, -2.0], -2.0),
            (vec![-1.0, -2.0], -6.0),
            (vec![-1.0, 2.0], -2.0),
            (vec![1.0, 0.0], 0.0),
            (vec![0.0, 1.0], 0.0),
        ]);
        let mut solver = DualActiveSet::new(&h).unwrap();
        let mut u = unconstrained(&h, &g);
        solver.solve(&mut u, &mut rows, 20).unwrap();
        assert!(
            (u[0] - 1.4).abs() < 1e-12 && (u[1] - 1.7).abs() < 1e-12,
            "{u:?}"
        );
    }

    #[test]
    fn drops_a_constraint_that_stops_binding_and_reports_failures() {
        // A 4-variable problem where the first constraint added is later dropped:
        // checked against the KKT conditions.
        let h = DMatrix::from_row_slice(
            4,
            4,
            &[
                4.0, 1.0, 0.0, 0.5, 1.0, 3.0, 0.2, 0.0, 0.0, 0.2, 2.0, 0.3, 0.5, 0.0, 0.3, 1.5,
            ],
        );
        let g = [-1.0, 2.0, -3.0, 0.5];
        let rows = vec![
            (vec![1.0, 1.0, 1.0, 1.0], 2.0),
            (vec![-1.0, 0.0, 0.0, 0.0], -0.2),
            (vec![0.0, -1.0, 0.0, 1.0], 0.5),
            (vec![0.0, 0.0, -1.0, 0.0], -0.8),
        ];
        let mut constraints = Rows::fixed(rows.clone());
        let mut solver = DualActiveSet::new(&h).unwrap();
        let mut u = unconstrained(&h, &g);
        solver.solve(&mut u, &mut constraints, 50).unwrap();
        for (row, b) in &rows {
            assert!(dot(row, &u) - b > -1e-9);
        }
        // Stationarity: H u + g = sum of multipliers times normals, multipliers
        // >= 0, from a least-squares fit on the active set.
        let active = solver.active().to_vec();
        let hu = &h * nalgebra::DVector::from_column_slice(&u)
            + nalgebra::DVector::from_column_slice(&g);
        let normals = DMatrix::from_fn(4, active.len(), |r, c| rows[active[c]].0[r]);
        let multipliers = normals.clone().svd(true, true).solve(&hu, 1e-12).unwrap();
        assert!((normals * &multipliers - hu).norm() < 1e-9);
        assert!(multipliers.iter().all(|m| *m > -1e-9));

        // Contradictory constraints are infeasible; a tiny budget runs out.
        let mut contradictory = Rows::fixed(vec![
            (vec![1.0, 0.0, 0.0, 0.0], 1.0),
            (vec![-1.0, 0.0, 0.0, 0.0], 0.0),
        ]);
        let mut u = unconstrained(&h, &g);
        solver.forget();
        assert_eq!(
            solver.solve(&mut u, &mut contradictory, 50),
            Err(QpFailure::Infeasible)
        );
        let mut u = unconstrained(&h, &g);
        solver.forget();
        assert_eq!(
            solver.solve(&mut u, &mut Rows::fixed(rows), 1),
            Err(QpFailure::IterationLimit)
        );
    }

    #[test]
    fn a_warm_start_reaches_the_cold_start_optimum() {
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0]);
        let rows = vec![
            (vec![1.0, -2.0], -2.0),
            (vec![-1.0, -2.0], -6.0),
            (vec![-1.0, 2.0], -2.0),
            (vec![1.0, 0.0], 0.0),
            (vec![0.0, 1.0], 0.0),
        ];
        let mut warm = DualActiveSet::new(&h).unwrap();
        for g in [
            [-2.0, -5.0],
            [-2.2, -4.0],
            [1.0, -6.0],
            [-8.0, 1.0],
            [-2.0, -5.0],
        ] {
            let mut cold = DualActiveSet::new(&h).unwrap();
            let mut u_cold = unconstrained(&h, &g);
            cold.solve(&mut u_cold, &mut Rows::fixed(rows.clone()), 20)
                .unwrap();
            let mut u_warm = unconstrained(&h, &g);
            warm.solve(&mut u_warm, &mut Rows::fixed(rows.clone()), 20)
                .unwrap();
            for (a, b) in u_cold.iter().zip(&u_warm) {
                assert!((a - b).abs() < 1e-12, "{u_cold:?} {u_warm:?}");
            }
        }
    }

    #[test]
    fn rotations_stay_orthonormal_for_subnormal_entries() {
        // Round-off left in `d` can be subnormal; `hypot` of such values
        // alone gave c^2 + s^2 = 1 - 7.7e-9 here, which corrupted the kept `J`.
        for (a, b) in [
            (-4.65857986e-316, -1.07986263e-316),
            (1.2320243e-317, 4.7820989e-316),
            (1e-300, 2e-320),
            (3.0, -4.0),
        ] {
            let (c, s, h) = givens(a, b);
            assert!(
                (c * c + s * s - 1.0).abs() < 4.0 * f64::EPSILON,
                "{a:e} {b:e}"
            );
            // It takes (a, b) to (h, 0) to within round-off and, for
            // subnormals, their spacing; checked scaled by 2^1000 (exactly), so
            // that the products are not subnormal themselves.
            let scale = 2f64.powi(1000);
            let tolerance = 4.0 * f64::EPSILON * h * scale + f64::from_bits(1) * scale;
            let (a, b, h) = (a * scale, b * scale, h * scale);
            assert!((-s * a + c * b).abs() <= tolerance, "{a:e} {b:e}");
            assert!((c * a + s * b - h).abs() <= tolerance, "{a:e} {b:e}");
        }
    }

    /// Deterministic values in [-1, 1) for the drifting problems below.
    fn sequence(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    #[test]
    fn kept_factors_follow_drifting_bounds_and_gradients_to_the_cold_optimum() {
        // An 8-variable problem whose gradient and bounds drift from solve to
        // solve, as the cueing's do, past rebuilds of J; each solve is checked
        // against a fresh solver's. With fixed normals the warm solver holds its
        // kept rows; rows reported as moved it re-adds. In the mixed case every
        // other row's normal really turns from solve to solve, as a leg's does
        // with the pose.
        let n = 8;
        let mut seed = 7;
        let h = {
            let a = DMatrix::from_fn(n, n, |_, _| sequence(&mut seed));
            &a * a.transpose() + DMatrix::identity(n, n)
        };
        let normals: Vec<Vec<f64>> = (0..24)
            .map(|_| (0..n).map(|_| sequence(&mut seed)).collect())
            .collect();
        let turn: Vec<Vec<f64>> = (0..24)
            .map(|_| (0..n).map(|_| 0.3 * sequence(&mut seed)).collect())
            .collect();
        let g0: Vec<f64> = (0..n).map(|_| 4.0 * sequence(&mut seed)).collect();
        #[derive(Clone, Copy, Debug, PartialEq)]
        enum Normals {
            Fixed,
            AllReportedMoved,
            EveryOtherTurning,
        }
        for mode in [
            Normals::Fixed,
            Normals::AllReportedMoved,
            Normals::EveryOtherTurning,
        ] {
            let mut warm = DualActiveSet::new(&h).unwrap();
            let mut changes = 0;
            let solves = REFACTOR_LIMIT as usize + 200;
            for step in 0..solves {
                let t = step as f64 * 0.01;
                let g: Vec<f64> = g0
                    .iter()
                    .enumerate()
                    .map(|(i, g)| g * (t + i as f64).cos())
                    .collect();
                let turning = |i: usize| mode == Normals::EveryOtherTurning && i % 2 == 1;
                let rows: Vec<(Vec<f64>, f64)> = normals
                    .iter()
                    .enumerate()
                    .map(|(i, row)| {
                        let angle = if turning(i) {
                            (0.5 * t + i as f64).sin()
                        } else {
                            0.0
                        };
                        let normal = row
                            .iter()
                            .zip(&turn[i])
                            .map(|(a, b)| a + angle * b)
                            .collect();
                        (normal, -0.5 + 0.3 * (0.7 * t + i as f64).sin())
                    })
                    .collect();
                let mut u_cold = unconstrained(&h, &g);
                DualActiveSet::new(&h)
                    .unwrap()
                    .solve(&mut u_cold, &mut Rows::fixed(rows.clone()), 100)
                    .unwrap();
                let moving = (0..rows.len())
                    .map(|i| mode == Normals::AllReportedMoved || turning(i))
                    .collect();
                let mut u_warm = unconstrained(&h, &g);
                changes += warm
                    .solve(&mut u_warm, &mut Rows { rows, moving }, 100)
                    .unwrap();
                for (a, b) in u_cold.iter().zip(&u_warm) {
                    assert!(
                        (a - b).abs() < 1e-10,
                        "{mode:?}, step {step}: {u_cold:?} {u_warm:?}"
                    );
                }
                assert!(
                    !warm.active().is_empty(),
                    "{mode:?}, step {step}: nothing binds"
                );
            }
            let per_solve = changes as f64 / solves as f64;
            eprintln!("{mode:?}: {per_solve:.3} active-set changes per solve");
            match mode {
                Normals::Fixed => assert!(per_solve < 0.5, "{per_solve}"),
                Normals::AllReportedMoved => assert!(per_solve > 1.0, "{per_solve}"),
                Normals::EveryOtherTurning => {}
            }
        }
    }
}
