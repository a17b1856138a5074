//! PANOC through the `optimization_engine` crate: the constraints `c(z)`
//! handled by its augmented Lagrangian method (F1 = c, C = [c_l, c_u]), the
//! variable bounds by projection.

use crate::{NlpProblem, NlpSettings, NlpSolution, NlpSolver, SolveStatus, SolverError};
use optimization_engine::alm::{
    AlmCache, AlmFactory, AlmOptimizer, AlmProblem, NO_JACOBIAN_MAPPING, NO_MAPPING,
};
use optimization_engine::constraints::Rectangle;
use optimization_engine::core::ExitStatus;
use optimization_engine::panoc::PANOCCache;
use std::cell::RefCell;
use std::time::Instant;

/// PANOC + ALM (optimization_engine) behind [`NlpSolver`].
pub struct Panoc {
    settings: NlpSettings,
    cache: Option<(usize, usize, AlmCache)>,
    solution: NlpSolution,
}

impl Panoc {
    /// A PANOC solver; `settings.tolerance` is its ε (inner) and δ
    /// (constraint) tolerance, `max_iter` its outer (ALM) iteration limit.
    ///
    /// # Errors
    /// Invalid settings.
    pub fn new(settings: NlpSettings) -> Result<Self, SolverError> {
        settings.validate()?;
        Ok(Self {
            settings,
            cache: None,
            solution: NlpSolution::unsolved(),
        })
    }
}

impl NlpSolver for Panoc {
    fn name(&self) -> &'static str {
        "panoc"
    }

    fn solve(&mut self, problem: &dyn NlpProblem, z0: &[f64]) -> Result<&NlpSolution, SolverError> {
        let t0 = Instant::now();
        let (n, m) = (problem.n(), problem.m());
        crate::check_update("z0", z0, n)?;
        let tol = self.settings.tolerance;
        if !matches!(self.cache, Some((cn, cm, _)) if cn == n && cm == m) {
            self.cache = Some((n, m, AlmCache::new(PANOCCache::new(n, tol, 10), m, 0)));
        }
        let Some((_, _, cache)) = self.cache.as_mut() else {
            return Err(SolverError::Structure("cache missing".into()));
        };
        cache.reset();
        let (mut zl, mut zu) = (vec![0.0; n], vec![0.0; n]);
        problem.variable_bounds(&mut zl, &mut zu);
        let (mut cl, mut cu) = (vec![0.0; m], vec![0.0; m]);
        problem.constraint_bounds(&mut cl, &mut cu);
        let pattern = problem.jacobian_pattern();
        let jac = RefCell::new(vec![0.0; pattern.len()]);
        let f = |z: &[f64], cost: &mut f64| {
            *cost = problem.cost(z);
            Ok(())
        };
        let df = |z: &[f64], g: &mut [f64]| {
            problem.gradient(z, g);
            Ok(())
        };
        let f1 = |z: &[f64], c: &mut [f64]| {
            problem.constraints(z, c);
            Ok(())
        };
        let jt = |z: &[f64], d: &[f64], res: &mut [f64]| {
            let mut v = jac.borrow_mut();
            problem.jacobian_values(z, &mut v);
            res.iter_mut().for_each(|r| *r = 0.0);
            for (&(r, c), &val) in pattern.iter().zip(v.iter()) {
                res[c] += val * d[r];
            }
            Ok(())
        };
        let set_c = Rectangle::new(Some(&cl), Some(&cu));
        let y_box = vec![1e12; m];
        let y_neg = vec![-1e12; m];
        let set_y = Rectangle::new(Some(&y_neg), Some(&y_box));
        let bounds = Rectangle::new(Some(&zl), Some(&zu));
        let factory = AlmFactory::new(
            f,
            df,
            Some(f1),
            Some(jt),
            NO_MAPPING,
            NO_JACOBIAN_MAPPING,
            Some(set_c),
            0,
        );
        let alm = AlmProblem::new(
            bounds,
            Some(set_c),
            Some(set_y),
            |u: &[f64], xi: &[f64], cost: &mut f64| factory.psi(u, xi, cost),
            |u: &[f64], xi: &[f64], grad: &mut [f64]| factory.d_psi(u, xi, grad),
            Some(f1),
            NO_MAPPING,
            m,
            0,
        );
        let mut optimizer = AlmOptimizer::new(cache, alm)
            .with_delta_tolerance(tol)
            .with_epsilon_tolerance(tol)
            .with_max_outer_iterations((self.settings.max_iter as usize).min(60))
            .with_max_inner_iterations(2000)
            .with_initial_penalty(100.0)
            .with_penalty_update_factor(2.0);
        if let Some(limit) = self.settings.time_limit {
            optimizer = optimizer.with_max_duration(limit);
        }
        let mut z: Vec<f64> = z0
            .iter()
            .enumerate()
            .map(|(i, &v)| v.clamp(zl[i], zu[i]))
            .collect();
        let result = optimizer.solve(&mut z);
        let s = &mut self.solution;
        match result {
            Ok(status) => {
                s.status = match status.exit_status() {
                    ExitStatus::Converged => SolveStatus::Solved,
                    ExitStatus::NotConvergedIterations => SolveStatus::MaxIterations,
                    ExitStatus::NotConvergedOutOfTime => SolveStatus::MaxTime,
                };
                s.iterations = status.num_outer_iterations() as u32;
                s.qp_iterations = status.num_inner_iterations() as u32;
            }
            Err(_) => {
                s.status = SolveStatus::NumericalError;
            }
        }
        let mut c = vec![0.0; m];
        problem.constraints(&z, &mut c);
        s.violation = (0..m)
            .map(|i| (cl[i] - c[i]).max(0.0) + (c[i] - cu[i]).max(0.0))
            .sum();
        s.cost = problem.cost(&z);
        s.z = z;
        s.solve_time = t0.elapsed();
        Ok(&self.solution)
    }
}
