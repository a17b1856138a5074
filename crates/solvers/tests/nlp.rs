//! NLP backends on a small problem with a known solution.

#![allow(clippy::unwrap_used)]

use sidestep_test_support::{Counting, allocations};

use sidestep_solvers::{
    ClarabelQp, DenseQp, NlpProblem, NlpSettings, NlpSolver, Panoc, SolveStatus, Sqp, SqpMode,
    SqpSettings,
};

/// min (x − 2)² + (y − 1)²  s.t.  x² + y² ≤ 1 (a disc), x ≥ 0.
/// Solution: the point of the unit circle towards (2, 1): (2, 1)/√5.
struct Disc;

impl NlpProblem for Disc {
    fn n(&self) -> usize {
        2
    }
    fn m(&self) -> usize {
        1
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&[0.0, f64::NEG_INFINITY]);
        upper.copy_from_slice(&[f64::INFINITY, f64::INFINITY]);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower[0] = f64::NEG_INFINITY;
        upper[0] = 1.0;
    }
    fn cost(&self, z: &[f64]) -> f64 {
        (z[0] - 2.0).powi(2) + (z[1] - 1.0).powi(2)
    }
    fn gradient(&self, z: &[f64], g: &mut [f64]) {
        g[0] = 2.0 * (z[0] - 2.0);
        g[1] = 2.0 * (z[1] - 1.0);
    }
    fn constraints(&self, z: &[f64], c: &mut [f64]) {
        c[0] = z[0] * z[0] + z[1] * z[1];
    }
    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        vec![(0, 0), (0, 1)]
    }
    fn jacobian_len(&self) -> usize {
        2
    }
    fn jacobian_values(&self, z: &[f64], v: &mut [f64]) {
        v[0] = 2.0 * z[0];
        v[1] = 2.0 * z[1];
    }
    fn hessian_pattern(&self) -> Vec<(usize, usize)> {
        vec![(0, 0), (1, 1)]
    }
    fn hessian_values(&self, _z: &[f64], y: &[f64], v: &mut [f64]) {
        // ∇²(f + y c) = 2 + 2y on the diagonal (y ≥ 0 here: upper bound active).
        v[0] = 2.0 + 2.0 * y[0].max(0.0);
        v[1] = 2.0 + 2.0 * y[0].max(0.0);
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn check(solver: &mut dyn NlpSolver, tol: f64) {
    let name = solver.name();
    let sol = solver.solve(&Disc, &[0.5, -0.5]).unwrap();
    let s5 = 5f64.sqrt();
    assert_eq!(sol.status, SolveStatus::Solved, "{name}");
    assert!(
        (sol.z[0] - 2.0 / s5).abs() < tol && (sol.z[1] - 1.0 / s5).abs() < tol,
        "{name} {:?}",
        sol.z
    );
    assert!((sol.cost - (s5 - 1.0).powi(2)).abs() < tol);
}

#[test]
fn sqp_solves_the_disc_problem() {
    check(
        &mut Sqp::<ClarabelQp>::new(SqpSettings::default()).unwrap(),
        1e-6,
    );
}

#[test]
fn panoc_solves_the_disc_problem() {
    check(
        &mut Panoc::new(NlpSettings {
            tolerance: 1e-8,
            ..NlpSettings::default()
        })
        .unwrap(),
        1e-5,
    );
}

/// ψ and ∇ψ written here and optimization_engine's own `AlmFactory` are
/// the same functions: the two take the same path to the same answer, and
/// only the factory allocates in its calls.
#[test]
fn panoc_with_the_crates_own_factory_is_the_same_solver() {
    let settings = NlpSettings {
        tolerance: 1e-8,
        ..NlpSettings::default()
    };
    let mut ours = Panoc::new(settings).unwrap();
    let mut theirs = Panoc::with_factory(settings).unwrap();
    let a = ours.solve(&Disc, &[0.5, -0.5]).unwrap().clone();
    let b = theirs.solve(&Disc, &[0.5, -0.5]).unwrap().clone();
    assert_eq!(
        (a.iterations, a.qp_iterations),
        (b.iterations, b.qp_iterations)
    );
    for (x, y) in a.z.iter().zip(&b.z) {
        assert!((x - y).abs() < 1e-12, "{:?} against {:?}", a.z, b.z);
    }
    let before = allocations();
    theirs.solve(&Disc, &[0.5, -0.5]).unwrap();
    let factory = allocations() - before;
    let before = allocations();
    ours.solve(&Disc, &[0.5, -0.5]).unwrap();
    assert!(factory > 10 * (allocations() - before), "{factory}");
}

/// A warm PANOC solve allocates nothing on our side; inside
/// optimization_engine 0.12, where its API cannot reach, twice per solve
/// and twice per outer (ALM) iteration: `PANOCCache::set_akkt_tolerance`
/// builds a new `gradient_u_previous` (`panoc_cache.rs:137`; at the start
/// and every outer iteration), `PANOCEngine::init` a `LipschitzEstimator`
/// with a new workspace (`lipschitz_estimator.rs:122`; every inner solve),
/// and the status a copy of the multipliers (`with_lagrange_multipliers`).
#[test]
fn a_warm_panoc_solve_allocates_only_inside_optimization_engine() {
    let mut panoc = Panoc::new(NlpSettings {
        tolerance: 1e-8,
        ..NlpSettings::default()
    })
    .unwrap();
    panoc.solve(&Disc, &[0.5, -0.5]).unwrap();
    let before = allocations();
    let outer = panoc.solve(&Disc, &[0.5, -0.5]).unwrap().iterations;
    let counted = allocations() - before;
    assert!(outer >= 2, "{outer} outer iterations");
    assert_eq!(counted, 2 + 2 * outer as usize, "{outer} outer iterations");
}

/// The same answer on the dense backend, with a fresh Hessian each
/// iteration and with one kept after the first (the converged point does not
/// depend on the QP's Hessian).
#[test]
fn dense_sqp_solves_the_disc_problem_with_a_kept_hessian() {
    for hessian_updates in [None, Some(1)] {
        let settings = SqpSettings {
            hessian_updates,
            ..SqpSettings::default()
        };
        let mut sqp = Sqp::<DenseQp>::new(settings).unwrap();
        assert_eq!(sqp.name(), "sqp");
        check(&mut sqp, 1e-6);
    }
}

#[test]
fn rti_takes_one_qp() {
    let settings = SqpSettings {
        mode: SqpMode::RealTime,
        ..SqpSettings::default()
    };
    let mut sqp = Sqp::<ClarabelQp>::new(settings).unwrap();
    let sol = sqp.solve(&Disc, &[0.5, -0.5]).unwrap();
    assert_eq!(sol.iterations, 1);
    assert_eq!(sqp.name(), "sqp-rti");
}

#[test]
fn bad_nlp_settings_are_named() {
    use sidestep_solvers::SolverError;
    let bad = NlpSettings {
        tolerance: 0.0,
        ..NlpSettings::default()
    };
    assert_eq!(
        Panoc::new(bad).err(),
        Some(SolverError::Setting("tolerance"))
    );
    let bad = SqpSettings {
        nlp: NlpSettings {
            max_iter: 0,
            ..NlpSettings::default()
        },
        ..SqpSettings::default()
    };
    assert_eq!(
        Sqp::<ClarabelQp>::new(bad).err(),
        Some(SolverError::Setting("max_iter"))
    );
    let bad = SqpSettings {
        hessian_updates: Some(0),
        ..SqpSettings::default()
    };
    assert_eq!(
        Sqp::<DenseQp>::new(bad).err(),
        Some(SolverError::Setting("hessian_updates"))
    );
}

/// A QP backend that records the time limits it is handed (and solves with
/// Clarabel).
struct Recording(ClarabelQp);

thread_local! {
    static LIMITS: std::cell::RefCell<Vec<Option<std::time::Duration>>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

impl sidestep_solvers::QpSolver for Recording {
    fn name(&self) -> &'static str {
        "recording"
    }
    fn setup(
        problem: &sidestep_solvers::QpProblem,
        settings: &sidestep_solvers::QpSettings,
    ) -> Result<Self, sidestep_solvers::SolverError> {
        ClarabelQp::setup(problem, settings).map(Self)
    }
    fn update_q(&mut self, q: &[f64]) -> Result<(), sidestep_solvers::SolverError> {
        self.0.update_q(q)
    }
    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), sidestep_solvers::SolverError> {
        self.0.update_bounds(l, u)
    }
    fn update_p(&mut self, v: &[f64]) -> Result<(), sidestep_solvers::SolverError> {
        self.0.update_p(v)
    }
    fn update_a(&mut self, v: &[f64]) -> Result<(), sidestep_solvers::SolverError> {
        self.0.update_a(v)
    }
    fn set_time_limit(&mut self, limit: Option<std::time::Duration>) {
        LIMITS.with(|l| l.borrow_mut().push(limit));
        self.0.set_time_limit(limit);
    }
    fn solve(&mut self) -> Result<&sidestep_solvers::QpSolution, sidestep_solvers::SolverError> {
        self.0.solve()
    }
}

/// The SQP's deadline holds inside its QPs: each QP is handed what is left
/// of the solve's budget (positive, never more than the budget, shrinking),
/// and without a budget no limit is set. A budget of zero is a `MaxTime`
/// status with the starting point, not an error.
#[test]
fn sqp_hands_each_qp_the_time_left() {
    let budget = std::time::Duration::from_secs(10);
    let settings = SqpSettings {
        nlp: NlpSettings {
            time_limit: Some(budget),
            ..NlpSettings::default()
        },
        ..SqpSettings::default()
    };
    LIMITS.with(|l| l.borrow_mut().clear());
    check(&mut Sqp::<Recording>::new(settings).unwrap(), 1e-6);
    let limits = LIMITS.with(|l| l.borrow().clone());
    assert!(limits.len() >= 2, "{limits:?}");
    assert!(
        limits
            .iter()
            .all(|l| l.is_some_and(|t| t > std::time::Duration::ZERO && t <= budget))
    );
    assert!(limits.windows(2).all(|w| w[1] <= w[0]), "{limits:?}");
    LIMITS.with(|l| l.borrow_mut().clear());
    check(
        &mut Sqp::<Recording>::new(SqpSettings::default()).unwrap(),
        1e-6,
    );
    assert!(LIMITS.with(|l| l.borrow().is_empty()));
    let zero = SqpSettings {
        nlp: NlpSettings {
            time_limit: Some(std::time::Duration::ZERO),
            ..NlpSettings::default()
        },
        ..SqpSettings::default()
    };
    let mut sqp = Sqp::<Recording>::new(zero).unwrap();
    let sol = sqp.solve(&Disc, &[0.5, -0.5]).unwrap();
    assert_eq!(sol.status, SolveStatus::MaxTime);
    assert_eq!(sol.z, vec![0.5, -0.5]);
}
