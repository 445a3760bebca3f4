//! A recorded MPC step's QP ([`cueing::DenseQp`]) solved by clarabel, the
//! maintained interior-point solver: for the cross-check in tests/mpc.rs and
//! the comparison in benches/mpc.rs.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use cueing::DenseQp;

/// `H`'s upper triangle and `-A` (clarabel's `A u + s = b`, `s >= 0`, for our
/// `A u >= b`), column by column, zeros left out.
fn clarabel_matrices(qp: &DenseQp) -> (CscMatrix<f64>, CscMatrix<f64>) {
    let n = qp.variables;
    let m = qp.lower_bounds.len();
    let mut p = (vec![0], Vec::new(), Vec::new());
    let mut a = (vec![0], Vec::new(), Vec::new());
    for column in 0..n {
        for row in 0..=column {
            let value = qp.hessian[row * n + column];
            if value != 0.0 {
                p.1.push(row);
                p.2.push(value);
            }
        }
        p.0.push(p.1.len());
        for row in 0..m {
            let value = qp.rows[row * n + column];
            if value != 0.0 {
                a.1.push(row);
                a.2.push(-value);
            }
        }
        a.0.push(a.1.len());
    }
    (
        CscMatrix::new(n, n, p.0, p.1, p.2),
        CscMatrix::new(m, n, a.0, a.1, a.2),
    )
}

/// Clarabel's optimum of `qp` and its iteration count, or its status when it
/// finds none.
pub fn solve_with_clarabel(qp: &DenseQp) -> Result<(Vec<f64>, u32), SolverStatus> {
    let (p, a) = clarabel_matrices(qp);
    let b: Vec<f64> = qp.lower_bounds.iter().map(|bound| -bound).collect();
    let cones = [NonnegativeConeT(b.len())];
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver =
        DefaultSolver::new(&p, &qp.linear, &a, &b, &cones, settings).expect("a valid problem");
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved => Ok((solver.solution.x.clone(), solver.solution.iterations)),
        status => Err(status),
    }
}
