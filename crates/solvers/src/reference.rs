//! The third-party solvers called through their own interfaces, on a
//! [`QpProblem`] stated the way their users state it — no sidestep wrapper
//! in between: the reference that the benchmark's fair-wrapper comparison
//! measures the backends against.

use crate::{QpProblem, QpSettings, SolveStatus, is_finite_bound};
use std::time::{Duration, Instant};

/// A reference solve: status, primal solution and the time of the solve
/// call alone (the solver's setup is not timed, as the backends' is not).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSolve {
    /// Outcome.
    pub status: SolveStatus,
    /// Primal solution.
    pub x: Vec<f64>,
    /// Wall time of the solve call.
    pub time: Duration,
}

/// Clarabel 0.11 as its users call it: `l ≤ Ax ≤ u` as a zero cone for
/// the equalities and a non-negative cone for each finite side, rows with
/// no finite side left out, Clarabel's default settings (presolve and
/// equilibration on) with the tolerances of `settings`; then `solve()`.
#[must_use]
pub fn clarabel(problem: &QpProblem, settings: &QpSettings) -> ReferenceSolve {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
    let (m, n) = (problem.m(), problem.n());
    // Row-wise copies of A's entries, then the stacked rows.
    let mut by_row: Vec<Vec<(usize, f64)>> = vec![Vec::new(); m];
    for j in 0..n {
        for k in problem.a.colptr[j]..problem.a.colptr[j + 1] {
            by_row[problem.a.rowval[k]].push((j, problem.a.nzval[k]));
        }
    }
    let mut rows: Vec<(usize, f64, f64)> = Vec::new(); // (row, sign, b)
    for i in 0..m {
        if problem.l[i] == problem.u[i] {
            rows.push((i, 1.0, problem.u[i]));
        }
    }
    let n_eq = rows.len();
    for i in 0..m {
        if problem.l[i] == problem.u[i] {
            continue;
        }
        if is_finite_bound(problem.u[i]) {
            rows.push((i, 1.0, problem.u[i]));
        }
        if is_finite_bound(problem.l[i]) {
            rows.push((i, -1.0, -problem.l[i]));
        }
    }
    let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
    for (r, &(i, sign, _)) in rows.iter().enumerate() {
        triplets.extend(by_row[i].iter().map(|&(j, v)| (r, j, sign * v)));
    }
    triplets.sort_unstable_by_key(|&(r, j, _)| (j, r));
    let mut colptr = vec![0; n + 1];
    for &(_, j, _) in &triplets {
        colptr[j + 1] += 1;
    }
    for j in 0..n {
        colptr[j + 1] += colptr[j];
    }
    let rowval = triplets.iter().map(|t| t.0).collect();
    let nzval = triplets.iter().map(|t| t.2).collect();
    let a = CscMatrix::new(rows.len(), n, colptr, rowval, nzval);
    let b: Vec<f64> = rows.iter().map(|r| r.2).collect();
    let mut cones = Vec::new();
    if n_eq > 0 {
        cones.push(SupportedConeT::ZeroConeT(n_eq));
    }
    if rows.len() > n_eq {
        cones.push(SupportedConeT::NonnegativeConeT(rows.len() - n_eq));
    }
    let s = DefaultSettings::<f64> {
        verbose: false,
        max_iter: settings.max_iter,
        tol_gap_abs: settings.eps_abs,
        tol_gap_rel: settings.eps_rel,
        tol_feas: settings.eps_abs,
        ..DefaultSettings::default()
    };
    let Ok(mut solver) = DefaultSolver::new(&problem.p, &problem.q, &a, &b, &cones, s) else {
        return ReferenceSolve {
            status: SolveStatus::NumericalError,
            x: vec![0.0; n],
            time: Duration::ZERO,
        };
    };
    let t0 = Instant::now();
    solver.solve();
    let time = t0.elapsed();
    let status = crate::clarabel_qp::status_of(solver.solution.status);
    ReferenceSolve {
        status,
        x: solver.solution.x.clone(),
        time,
    }
}

/// OSQP (the C library of the `osqp` crate, 0.6) as a control loop's
/// users call it: `Problem::new(P, q, A, l, u)` once (not timed), with
/// OSQP's defaults but the tolerances, iteration limit and polishing of
/// `settings` and the backend; then, timed, the tick's update of A, q and
/// the bounds (OSQP refactors its KKT matrix on a new A) and `solve()`.
#[cfg(feature = "osqp")]
#[must_use]
pub fn osqp(problem: &QpProblem, settings: &QpSettings) -> ReferenceSolve {
    use crate::osqp_qp::{clamp, csc};
    use osqp::{Problem, Settings, Status};
    let (n, m) = (problem.n(), problem.m());
    let s = Settings::default()
        .eps_abs(settings.eps_abs)
        .eps_rel(settings.eps_rel)
        .max_iter(settings.max_iter)
        .verbose(false)
        .polish(true);
    let (mut l, mut u) = (Vec::new(), Vec::new());
    clamp(&mut l, &problem.l);
    clamp(&mut u, &problem.u);
    let p = csc(n, n, &problem.p.colptr, &problem.p.rowval, &problem.p.nzval);
    let a = csc(m, n, &problem.a.colptr, &problem.a.rowval, &problem.a.nzval);
    let Ok(mut solver) = Problem::new(p, &problem.q, a, &l, &u, &s) else {
        return ReferenceSolve {
            status: SolveStatus::NumericalError,
            x: vec![0.0; n],
            time: Duration::ZERO,
        };
    };
    let t0 = Instant::now();
    solver.update_A(csc(
        m,
        n,
        &problem.a.colptr,
        &problem.a.rowval,
        &problem.a.nzval,
    ));
    solver.update_lin_cost(&problem.q);
    solver.update_bounds(&l, &u);
    let result = solver.solve();
    let time = t0.elapsed();
    let (status, x) = match result {
        Status::Solved(s) => (SolveStatus::Solved, s.x().to_vec()),
        Status::SolvedInaccurate(s) => (SolveStatus::AlmostSolved, s.x().to_vec()),
        Status::MaxIterationsReached(s) => (SolveStatus::MaxIterations, s.x().to_vec()),
        Status::TimeLimitReached(s) => (SolveStatus::MaxTime, s.x().to_vec()),
        _ => (SolveStatus::NumericalError, vec![0.0; n]),
    };
    ReferenceSolve { status, x, time }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clarabel::algebra::CscMatrix;

    #[test]
    fn clarabel_by_its_own_interface_solves_a_box_qp_by_hand() {
        // min ½(x² + y²) + x − 2y  s.t.  x + y = 1, 0 ≤ x ≤ 0.2: with
        // y = 1 − x the cost is x² + 2x − 3/2, rising from x = 0, where the
        // lower bound holds with multiplier 2: x = 0, y = 1.
        let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]);
        let a = CscMatrix::new(2, 2, vec![0, 2, 3], vec![0, 1, 0], vec![1.0, 1.0, 1.0]);
        let qp =
            QpProblem::new(p, vec![1.0, -2.0], a, vec![1.0, 0.0], vec![1.0, 0.2]).expect("valid");
        let r = clarabel(&qp, &QpSettings::default());
        assert_eq!(r.status, SolveStatus::Solved);
        assert!(
            r.x[0].abs() < 1e-6 && (r.x[1] - 1.0).abs() < 1e-6,
            "{:?}",
            r.x
        );
    }
}

#[cfg(test)]
mod versions {
    #[test]
    fn the_versions_are_the_lock_files() {
        let lock =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../Cargo.lock"))
                .expect("the workspace's Cargo.lock");
        for (name, version) in crate::VERSIONS {
            let entry = format!("name = \"{name}\"\nversion = \"{version}\"");
            assert!(lock.contains(&entry), "{name} {version} not in Cargo.lock");
        }
    }
}
