//! QP backends: known solutions, KKT residuals, statuses, updates, and
//! agreement between Clarabel and OSQP.

#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use sidestep_solvers::{
    ClarabelQp, CscMatrix, DenseQp, QpProblem, QpSettings, QpSolver, SolveStatus, SolverError,
};

/// min ½(x² + y²) − x − y  s.t.  x + y ≤ 1, 0 ≤ x ≤ 0.3 → (0.3, 0.7).
fn two_var() -> QpProblem {
    let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]);
    let a = CscMatrix::new(2, 2, vec![0, 2, 3], vec![0, 1, 0], vec![1.0, 1.0, 1.0]);
    QpProblem::new(
        p,
        vec![-1.0, -1.0],
        a,
        vec![f64::NEG_INFINITY, 0.0],
        vec![1.0, 0.3],
    )
    .unwrap()
}

/// ‖Px + q + Aᵀy‖∞ for a solution (stationarity of the KKT conditions).
fn stationarity(qp: &QpProblem, x: &[f64], y: &[f64]) -> f64 {
    let n = qp.n();
    let mut r = qp.q.clone();
    for j in 0..n {
        for k in qp.p.colptr[j]..qp.p.colptr[j + 1] {
            let i = qp.p.rowval[k];
            r[i] += qp.p.nzval[k] * x[j];
            if i != j {
                r[j] += qp.p.nzval[k] * x[i];
            }
        }
        for k in qp.a.colptr[j]..qp.a.colptr[j + 1] {
            r[j] += qp.a.nzval[k] * y[qp.a.rowval[k]];
        }
    }
    r.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn check_two_var<S: QpSolver>(tol: f64) {
    let qp = two_var();
    let mut s = S::setup(&qp, &QpSettings::default()).unwrap();
    let sol = s.solve().unwrap().clone();
    assert_eq!(sol.status, SolveStatus::Solved, "{}", s.name());
    assert!(
        (sol.x[0] - 0.3).abs() < tol && (sol.x[1] - 0.7).abs() < tol,
        "{:?}",
        sol.x
    );
    // Duals by hand: ∂/∂x: x − 1 + y0 + y1 = 0, ∂/∂y: y − 1 + y0 = 0 → y0 = 0.3, y1 = 0.4.
    assert!(
        (sol.y[0] - 0.3).abs() < tol && (sol.y[1] - 0.4).abs() < tol,
        "{:?}",
        sol.y
    );
    assert!(stationarity(&qp, &sol.x, &sol.y) < 10.0 * tol);
    assert!((sol.objective - qp.objective(&sol.x)).abs() < tol);
    // Update q and bounds, re-solve: min ½|x|² − 2y s.t. x + y ≤ 1, 0 ≤ x ≤ 0.3 → (0, 1).
    s.update_q(&[0.0, -2.0]).unwrap();
    s.update_bounds(&[f64::NEG_INFINITY, 0.0], &[1.0, 0.3])
        .unwrap();
    let sol = s.solve().unwrap();
    assert!(
        (sol.x[0]).abs() < tol && (sol.x[1] - 1.0).abs() < tol,
        "{:?}",
        sol.x
    );
    // Scale A's values: 2x + 2y ≤ 1 → (0, 0.5).
    s.update_a(&[2.0, 1.0, 2.0]).unwrap();
    let sol = s.solve().unwrap();
    assert!((sol.x[1] - 0.5).abs() < tol, "{:?}", sol.x);
    // Structure is fixed: an infinite lower bound cannot become an equality or finite.
    assert!(
        matches!(
            s.update_bounds(&[0.0, 0.0], &[1.0, 0.3]),
            Err(SolverError::Structure(_))
        ) || matches!(s.name(), "osqp" | "dense")
    );
    assert!(matches!(
        s.update_q(&[1.0]),
        Err(SolverError::Dimension { .. })
    ));
}

/// x ≥ 1 and x ≤ 0 as two rows.
fn infeasible() -> QpProblem {
    let p = CscMatrix::new(1, 1, vec![0, 1], vec![0], vec![1.0]);
    let a = CscMatrix::new(2, 1, vec![0, 2], vec![0, 1], vec![1.0, 1.0]);
    QpProblem::new(
        p,
        vec![0.0],
        a,
        vec![1.0, f64::NEG_INFINITY],
        vec![f64::INFINITY, 0.0],
    )
    .unwrap()
}

fn check_statuses<S: QpSolver>() {
    // Infeasible: x ≥ 1 and x ≤ 0 as two rows.
    let qp = infeasible();
    let mut s = S::setup(&qp, &QpSettings::default()).unwrap();
    let st = s.solve().unwrap().status;
    assert_eq!(st, SolveStatus::PrimalInfeasible, "{}", s.name());
    // Unbounded: min −x with x ≥ 0 only.
    let p = CscMatrix::new(1, 1, vec![0, 0], vec![], vec![]);
    let a = CscMatrix::new(1, 1, vec![0, 1], vec![0], vec![1.0]);
    let qp = QpProblem::new(p, vec![-1.0], a, vec![0.0], vec![f64::INFINITY]).unwrap();
    let mut s = S::setup(&qp, &QpSettings::default()).unwrap();
    let st = s.solve().unwrap().status;
    assert_eq!(st, SolveStatus::DualInfeasible, "{}", s.name());
    // An iteration limit is data, not an error.
    let settings = QpSettings {
        max_iter: 1,
        ..QpSettings::default()
    };
    let mut s = S::setup(&two_var(), &settings).unwrap();
    let st = s.solve().unwrap().status;
    assert_eq!(st, SolveStatus::MaxIterations, "{}", s.name());
}

#[test]
fn clarabel_two_variable_qp() {
    check_two_var::<ClarabelQp>(1e-7);
    check_statuses::<ClarabelQp>();
}

#[cfg(feature = "osqp")]
#[test]
fn osqp_two_variable_qp() {
    check_two_var::<sidestep_solvers::OsqpQp>(1e-6);
    check_statuses::<sidestep_solvers::OsqpQp>();
}

#[test]
fn dense_two_variable_qp() {
    check_two_var::<DenseQp>(1e-9);
    // Infeasible: x ≥ 1 and x ≤ 0.
    let qp = infeasible();
    let mut s = DenseQp::setup(&qp, &QpSettings::default()).unwrap();
    assert_eq!(s.solve().unwrap().status, SolveStatus::PrimalInfeasible);
    // P must be positive definite: a singular P is a numerical error.
    let p = CscMatrix::new(1, 1, vec![0, 0], vec![], vec![]);
    let a = CscMatrix::new(1, 1, vec![0, 1], vec![0], vec![1.0]);
    let qp = QpProblem::new(p, vec![-1.0], a, vec![0.0], vec![f64::INFINITY]).unwrap();
    let mut s = DenseQp::setup(&qp, &QpSettings::default()).unwrap();
    assert_eq!(s.solve().unwrap().status, SolveStatus::NumericalError);
    let settings = QpSettings {
        max_iter: 1,
        ..QpSettings::default()
    };
    let mut s = DenseQp::setup(&two_var(), &settings).unwrap();
    assert_eq!(s.solve().unwrap().status, SolveStatus::MaxIterations);
}

/// A random strictly convex QP with `n` variables, `m` two-sided rows and
/// one equality, feasible by construction (bounds around a known point).
fn random_qp(n: usize, m: usize, vals: &[f64]) -> QpProblem {
    let mut it = vals.iter().copied().cycle();
    let mut next = || it.next().unwrap();
    // P = MᵀM + I, dense upper triangle.
    let mmat: Vec<f64> = (0..n * n).map(|_| next()).collect();
    let (mut colptr, mut rowval, mut nz) = (vec![0], Vec::new(), Vec::new());
    for c in 0..n {
        for r in 0..=c {
            let v: f64 = (0..n)
                .map(|k| mmat[k * n + r] * mmat[k * n + c])
                .sum::<f64>()
                + f64::from(u8::from(r == c));
            rowval.push(r);
            nz.push(v);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(n, n, colptr, rowval, nz);
    let q: Vec<f64> = (0..n).map(|_| 3.0 * next()).collect();
    let x0: Vec<f64> = (0..n).map(|_| next()).collect();
    let rows = m + 1;
    let a_dense: Vec<f64> = (0..rows * n).map(|_| next()).collect();
    let (mut colptr, mut rowval, mut nz) = (vec![0], Vec::new(), Vec::new());
    for c in 0..n {
        for r in 0..rows {
            rowval.push(r);
            nz.push(a_dense[r * n + c]);
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows, n, colptr, rowval, nz);
    let ax: Vec<f64> = (0..rows)
        .map(|r| (0..n).map(|c| a_dense[r * n + c] * x0[c]).sum())
        .collect();
    let mut l = Vec::new();
    let mut u = Vec::new();
    for (r, &v) in ax.iter().enumerate() {
        if r == m {
            l.push(v);
            u.push(v);
        } else {
            let w = 0.2 + next().abs();
            l.push(if r % 3 == 0 { f64::NEG_INFINITY } else { v - w });
            u.push(if r % 3 == 1 {
                f64::INFINITY
            } else {
                v + 0.5 * w
            });
        }
    }
    QpProblem::new(p, q, a, l, u).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// The dual active set and the interior point agree on random QPs, and
    /// the active-set solution satisfies the KKT conditions by itself.
    #[test]
    fn dense_agrees_with_clarabel(vals in prop::collection::vec(-1.0f64..1.0, 97), n in 2usize..9, m in 1usize..14) {
        let qp = random_qp(n, m, &vals);
        let mut d = DenseQp::setup(&qp, &QpSettings::default()).unwrap();
        let ds = d.solve().unwrap().clone();
        let mut c = ClarabelQp::setup(&qp, &QpSettings::default()).unwrap();
        let cs = c.solve().unwrap().clone();
        prop_assert_eq!(ds.status, SolveStatus::Solved);
        prop_assert!(cs.status.is_success());
        // Clarabel stops at 1e-8 on residuals and gap, which leaves x up to
        // about 1e-5 off on the worse-conditioned draws (a saved regression
        // case: 1.1e-5); the KKT checks below hold the active-set answer to
        // 1e-8 by themselves.
        for i in 0..n {
            prop_assert!((ds.x[i] - cs.x[i]).abs() < 1e-4, "x {:?} vs {:?}", ds.x, cs.x);
        }
        prop_assert!((ds.objective - cs.objective).abs() < 1e-6 * (1.0 + cs.objective.abs()));
        prop_assert!(stationarity(&qp, &ds.x, &ds.y) < 1e-8);
        // Complementarity and dual signs: y < 0 only at the lower bound, > 0 at the upper.
        let ax: Vec<f64> = (0..qp.m()).map(|r| {
            (0..n).map(|col| {
                (qp.a.colptr[col]..qp.a.colptr[col + 1])
                    .find(|&k| qp.a.rowval[k] == r)
                    .map_or(0.0, |k| qp.a.nzval[k] * ds.x[col])
            }).sum::<f64>()
        }).collect();
        for r in 0..qp.m() {
            prop_assert!(ax[r] >= qp.l[r] - 1e-8 && ax[r] <= qp.u[r] + 1e-8);
            if ds.y[r] < -1e-9 { prop_assert!((ax[r] - qp.l[r]).abs() < 1e-8); }
            if ds.y[r] > 1e-9 { prop_assert!((ax[r] - qp.u[r]).abs() < 1e-8); }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// A right guess of the active set (the last solve's duals) is taken in
    /// one direct solve; a wrong one falls back to the full method; both
    /// give the cold answer.
    #[test]
    fn dense_active_set_guess_is_exact_or_ignored(vals in prop::collection::vec(-1.0f64..1.0, 97), n in 2usize..9, m in 1usize..14) {
        let qp = random_qp(n, m, &vals);
        let mut d = DenseQp::setup(&qp, &QpSettings::default()).unwrap();
        let cold = d.solve().unwrap().clone();
        prop_assert_eq!(cold.status, SolveStatus::Solved);
        d.warm_start(&cold.x, &cold.y);
        let hot = d.solve().unwrap().clone();
        prop_assert_eq!(hot.status, SolveStatus::Solved);
        prop_assert!(hot.iterations <= 1);
        for i in 0..n {
            prop_assert!((hot.x[i] - cold.x[i]).abs() < 1e-9, "{:?} vs {:?}", hot.x, cold.x);
        }
        // A wrong guess: every row at its lower bound.
        let wrong: Vec<f64> = (0..qp.m()).map(|_| -1.0).collect();
        d.warm_start(&cold.x, &wrong);
        let again = d.solve().unwrap().clone();
        prop_assert_eq!(again.status, SolveStatus::Solved);
        for i in 0..n {
            prop_assert!((again.x[i] - cold.x[i]).abs() < 1e-9);
        }
        prop_assert!(stationarity(&qp, &again.x, &again.y) < 1e-8);
    }
}

#[test]
fn bad_problems_are_typed_errors() {
    let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]);
    let a = CscMatrix::new(1, 2, vec![0, 1, 2], vec![0, 0], vec![1.0, 1.0]);
    assert!(matches!(
        QpProblem::new(p.clone(), vec![0.0], a.clone(), vec![0.0], vec![1.0]),
        Err(SolverError::Dimension { .. })
    ));
    assert!(matches!(
        QpProblem::new(p.clone(), vec![0.0, 0.0], a.clone(), vec![2.0], vec![1.0]),
        Err(SolverError::BadValue { .. })
    ));
    assert!(matches!(
        QpProblem::new(p, vec![f64::NAN, 0.0], a, vec![0.0], vec![1.0]),
        Err(SolverError::BadValue { field: "q", .. })
    ));
    let bad = QpSettings {
        eps_abs: -1.0,
        ..QpSettings::default()
    };
    assert_eq!(bad.validate(), Err(SolverError::Setting("eps_abs")));
}

/// A guess holding a row that is no longer active (as a shifted warm start
/// often does) is repaired: the row with the negative multiplier is dropped
/// and the rest solved directly — two direct solves. Without a guess the
/// unconstrained minimum violates two rows, which are added at once: two
/// solves as well. min ½|x|² − Σx, x₁ ≤ ½, x₂ ≤ ½, x₃ ≤ 5: x = (½, ½, 1).
#[test]
fn a_guess_with_a_stale_row_is_repaired() {
    let eye = || CscMatrix::new(3, 3, vec![0, 1, 2, 3], vec![0, 1, 2], vec![1.0; 3]);
    let inf = f64::INFINITY;
    let qp = QpProblem::new(
        eye(),
        vec![-1.0; 3],
        eye(),
        vec![-inf; 3],
        vec![0.5, 0.5, 5.0],
    )
    .unwrap();
    let mut d = DenseQp::setup(&qp, &QpSettings::default()).unwrap();
    let cold = d.solve().unwrap().clone();
    assert_eq!(cold.iterations, 2);
    // Every row guessed at its upper bound: x₃ = 5 would need λ₃ = −4.
    d.warm_start(&cold.x, &[1.0, 1.0, 1.0]);
    let hot = d.solve().unwrap().clone();
    assert_eq!(hot.status, SolveStatus::Solved);
    assert_eq!(hot.iterations, 2, "the guess, then its repair");
    for (got, want) in hot.x.iter().zip([0.5, 0.5, 1.0]) {
        assert!((got - want).abs() < 1e-12, "{:?}", hot.x);
    }
    assert!(hot.y[2].abs() < 1e-12 && (hot.y[0] - 0.5).abs() < 1e-12);
}

/// An equality that the unconstrained minimum misses on its upper side is
/// still enforced: min ½|x|² with x₁ + x₂ = −1 gives x = (−½, −½), y = −½
/// (the first try, the unconstrained minimum 0, has x₁ + x₂ above −1).
#[test]
fn an_equality_above_the_unconstrained_minimum_is_enforced() {
    let qp = QpProblem::new(
        CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0; 2]),
        vec![0.0; 2],
        CscMatrix::new(1, 2, vec![0, 1, 2], vec![0, 0], vec![1.0; 2]),
        vec![-1.0],
        vec![-1.0],
    )
    .unwrap();
    let mut d = DenseQp::setup(&qp, &QpSettings::default()).unwrap();
    let sol = d.solve().unwrap();
    assert_eq!(sol.status, SolveStatus::Solved);
    for v in &sol.x {
        assert!((v + 0.5).abs() < 1e-12, "{:?}", sol.x);
    }
    assert!((sol.y[0].abs() - 0.5).abs() < 1e-12, "{:?}", sol.y);
}
