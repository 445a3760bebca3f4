//! A 6x6 LU factorisation with partial pivoting, on the stack, that solves with the
//! matrix and with its transpose. One factorisation of `J` per control tick then
//! serves `J^-1`, `J^-T`, `M_l = J^-T M J^-1` and `M_l^-1 = J M^-1 J^T` alike.

use nalgebra::{Matrix6, Vector6};

/// `P A = L U`, `L` unit lower triangular, stored together row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lu6 {
    /// Row `i` of `L` (below the diagonal) and `U` (on and above it).
    factors: [[f64; 6]; 6],
    /// Row `i` of `P A` is row `permutation[i]` of `A`.
    permutation: [usize; 6],
    /// `1 / U_ii`, so solves multiply rather than divide.
    inverse_pivots: [f64; 6],
}

impl Lu6 {
    /// Factorises `matrix`; `None` when a pivot is exactly zero (singular), as
    /// nalgebra's LU reports it.
    pub fn new(matrix: &Matrix6<f64>) -> Option<Self> {
        // nalgebra stores columns; the rows are what elimination works on.
        let mut lu = Self {
            factors: [[0.0; 6]; 6],
            permutation: [0, 1, 2, 3, 4, 5],
            inverse_pivots: [0.0; 6],
        };
        for (column, values) in matrix.column_iter().enumerate() {
            for (row, value) in values.iter().enumerate() {
                lu.factors[row][column] = *value;
            }
        }
        // One call per column, so every loop has a fixed length and unrolls.
        let eliminated = lu.eliminate::<0>()
            && lu.eliminate::<1>()
            && lu.eliminate::<2>()
            && lu.eliminate::<3>()
            && lu.eliminate::<4>()
            && lu.eliminate::<5>();
        eliminated.then_some(lu)
    }

    /// Column `K`: picks the largest pivot at or below the diagonal, swaps it up
    /// and eliminates below it. False when the pivot is zero.
    fn eliminate<const K: usize>(&mut self) -> bool {
        let a = &mut self.factors;
        let mut pivot_row = K;
        let mut pivot_size = a[K][K].abs();
        for (row, values) in a.iter().enumerate().skip(K + 1) {
            let size = values[K].abs();
            if size > pivot_size {
                pivot_size = size;
                pivot_row = row;
            }
        }
        if pivot_size == 0.0 {
            return false;
        }
        a.swap(pivot_row, K);
        self.permutation.swap(pivot_row, K);
        let (done, below) = a.split_at_mut(K + 1);
        let pivot = &done[K];
        let inverse_pivot = 1.0 / pivot[K];
        self.inverse_pivots[K] = inverse_pivot;
        for row in below {
            let factor = row[K] * inverse_pivot;
            row[K] = factor;
            for (value, pivot_value) in row[K + 1..].iter_mut().zip(&pivot[K + 1..]) {
                *value -= factor * pivot_value;
            }
        }
        true
    }

    /// `x` with `A x = b`.
    pub fn solve(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let a = &self.factors;
        let mut x = [0.0; 6];
        for row in 0..6 {
            let mut sum = b[self.permutation[row]];
            for column in 0..row {
                sum -= a[row][column] * x[column];
            }
            x[row] = sum;
        }
        for row in (0..6).rev() {
            let mut sum = x[row];
            for column in row + 1..6 {
                sum -= a[row][column] * x[column];
            }
            x[row] = sum * self.inverse_pivots[row];
        }
        Vector6::from(x)
    }

    /// `x` with `A^T x = b`: `U^T L^T P x = b`.
    pub fn solve_transpose(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let a = &self.factors;
        let mut y = [0.0; 6];
        for row in 0..6 {
            let mut sum = b[row];
            for column in 0..row {
                sum -= a[column][row] * y[column];
            }
            y[row] = sum * self.inverse_pivots[row];
        }
        for row in (0..6).rev() {
            let mut sum = y[row];
            for column in row + 1..6 {
                sum -= a[column][row] * y[column];
            }
            y[row] = sum;
        }
        let mut x = Vector6::zeros();
        for (row, &original) in self.permutation.iter().enumerate() {
            x[original] = y[row];
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_with_the_matrix_and_its_transpose() {
        let matrix = Matrix6::from_fn(|row, column| {
            let (row, column) = (row as f64, column as f64);
            (row * 1.7 + column * 0.3).sin() + if row == column { 0.1 } else { 0.0 }
        });
        let lu = Lu6::new(&matrix).expect("regular");
        let b = Vector6::new(1.0, -2.0, 0.5, 3.0, -1.5, 0.25);
        let x = lu.solve(&b);
        assert!((matrix * x - b).amax() < 1e-12 * x.amax());
        let y = lu.solve_transpose(&b);
        assert!((matrix.transpose() * y - b).amax() < 1e-12 * y.amax());
        let expected = matrix.lu().solve(&b).expect("regular");
        assert!((x - expected).amax() < 1e-12 * x.amax());
    }

    #[test]
    fn a_singular_matrix_has_no_factorisation() {
        let mut matrix = Matrix6::identity();
        matrix[(3, 3)] = 0.0;
        assert!(Lu6::new(&matrix).is_none());
        assert!(Lu6::new(&Matrix6::zeros()).is_none());
    }
}
