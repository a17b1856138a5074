//! PANOC through the `optimization_engine` crate: the constraints `c(z)`
//! handled by its augmented Lagrangian method (F1 = c, C = [c_l, c_u]), the
//! variable bounds by projection.

use crate::{NlpProblem, NlpSettings, NlpSolution, NlpSolver, SolveStatus, SolverError};
use optimization_engine::alm::{
    AlmCache, AlmFactory, AlmOptimizer, AlmProblem, NO_JACOBIAN_MAPPING, NO_MAPPING,
};
use optimization_engine::constraints::{Constraint, Rectangle};
use optimization_engine::core::ExitStatus;
use optimization_engine::panoc::PANOCCache;
use std::cell::RefCell;
use std::time::Instant;

/// PANOC + ALM (optimization_engine) behind [`NlpSolver`]. The ALM's
/// ψ(u; ξ) and ∇ψ are written here on kept buffers (the crate's
/// `AlmFactory` allocates on every call, thousands of times a solve), with
/// the same formulas; with the kept cache a warm solve allocates nothing.
pub struct Panoc {
    settings: NlpSettings,
    /// ψ and ∇ψ by optimization_engine's own `AlmFactory` instead of ours
    /// ([`Panoc::with_factory`]).
    factory: bool,
    cache: Option<(usize, usize, AlmCache)>,
    buffers: Buffers,
    solution: NlpSolution,
}

/// Per-solve vectors kept between solves.
#[derive(Default)]
struct Buffers {
    zl: Vec<f64>,
    zu: Vec<f64>,
    cl: Vec<f64>,
    cu: Vec<f64>,
    y_lo: Vec<f64>,
    y_hi: Vec<f64>,
    pattern: Vec<(usize, usize)>,
    c: Vec<f64>,
    z: Vec<f64>,
    /// ψ's scratch: t = F1(u) + y/c, its projection, Jᵀ·t, the Jacobian.
    t: RefCell<Vec<f64>>,
    s: RefCell<Vec<f64>>,
    jt: RefCell<Vec<f64>>,
    jac: RefCell<Vec<f64>>,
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
            factory: false,
            cache: None,
            buffers: Buffers::default(),
            solution: NlpSolution::unsolved(),
        })
    }
}

impl Panoc {
    /// The same solver with ψ and ∇ψ from optimization_engine's own
    /// `AlmFactory`, as the crate's users write it: the reference the
    /// benchmark times this backend against (the factory allocates on
    /// every call).
    ///
    /// # Errors
    /// Invalid settings.
    pub fn with_factory(settings: NlpSettings) -> Result<Self, SolverError> {
        Ok(Self {
            factory: true,
            ..Self::new(settings)?
        })
    }
}

/// `v` resized to `len` (allocates only when it grows).
fn sized(v: &mut Vec<f64>, len: usize) -> &mut Vec<f64> {
    v.resize(len, 0.0);
    v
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
        let b = &mut self.buffers;
        problem.variable_bounds(sized(&mut b.zl, n), sized(&mut b.zu, n));
        problem.constraint_bounds(sized(&mut b.cl, m), sized(&mut b.cu, m));
        if b.pattern.len() != problem.jacobian_len() {
            b.pattern = problem.jacobian_pattern();
        }
        let nnz = b.pattern.len();
        sized(&mut b.jac.borrow_mut(), nnz);
        sized(&mut b.t.borrow_mut(), m);
        sized(&mut b.s.borrow_mut(), m);
        sized(&mut b.jt.borrow_mut(), n);
        sized(&mut b.y_lo, m).iter_mut().for_each(|v| *v = -1e12);
        sized(&mut b.y_hi, m).iter_mut().for_each(|v| *v = 1e12);
        let (zl, zu, cl, cu) = (&b.zl, &b.zu, &b.cl, &b.cu);
        let (pattern, jac) = (&b.pattern, &b.jac);
        let (tb, sb, jtb) = (&b.t, &b.s, &b.jt);
        let jt = |z: &[f64], d: &[f64], res: &mut [f64]| {
            let mut v = jac.borrow_mut();
            problem.jacobian_values(z, &mut v);
            res.iter_mut().for_each(|r| *r = 0.0);
            for (&(r, c), &val) in pattern.iter().zip(v.iter()) {
                res[c] += val * d[r];
            }
        };
        let f1 = |z: &[f64], c: &mut [f64]| {
            problem.constraints(z, c);
            Ok(())
        };
        let set_c = Rectangle::new(Some(cl), Some(cu));
        let set_y = Rectangle::new(Some(&b.y_lo), Some(&b.y_hi));
        let bounds = Rectangle::new(Some(zl), Some(zu));
        // ψ(u; ξ) = f(u) + c/2 · dist²_C(F1(u) + y / max(1, c)), ξ = (c, y),
        // as optimization_engine's AlmFactory::psi.
        let psi = |u: &[f64], xi: &[f64], cost: &mut f64| {
            *cost = problem.cost(u);
            let (c, y) = (xi[0], &xi[1..]);
            let (mut t, mut s) = (tb.borrow_mut(), sb.borrow_mut());
            problem.constraints(u, &mut t);
            let scale = if c > 1.0 { c } else { 1.0 };
            t.iter_mut().zip(y).for_each(|(ti, yi)| *ti += *yi / scale);
            s.copy_from_slice(&t);
            set_c.project(&mut s)?;
            let dist: f64 = t.iter().zip(s.iter()).map(|(a, b)| (a - b) * (a - b)).sum();
            *cost += 0.5 * c * dist;
            Ok(())
        };
        // ∇ψ = ∇f + c · JF1ᵀ (t − Π_C(t)), t = F1(u) + y / c (AlmFactory::d_psi).
        let d_psi = |u: &[f64], xi: &[f64], grad: &mut [f64]| {
            problem.gradient(u, grad);
            let (c, y) = (xi[0], &xi[1..]);
            let (mut t, mut s, mut jtv) = (tb.borrow_mut(), sb.borrow_mut(), jtb.borrow_mut());
            problem.constraints(u, &mut t);
            t.iter_mut().zip(y).for_each(|(ti, yi)| *ti += *yi / c);
            s.copy_from_slice(&t);
            set_c.project(&mut s)?;
            t.iter_mut().zip(s.iter()).for_each(|(ti, si)| *ti -= *si);
            jt(u, &t, &mut jtv);
            grad.iter_mut()
                .zip(jtv.iter())
                .for_each(|(g, j)| *g += c * *j);
            Ok(())
        };
        let z = &mut b.z;
        z.clear();
        z.extend(z0.iter().enumerate().map(|(i, &v)| v.clamp(zl[i], zu[i])));
        let limits = (tol, self.settings.max_iter, self.settings.time_limit);
        let result = if self.factory {
            let f = |u: &[f64], cost: &mut f64| {
                *cost = problem.cost(u);
                Ok(())
            };
            let df = |u: &[f64], g: &mut [f64]| {
                problem.gradient(u, g);
                Ok(())
            };
            let jf1t = |u: &[f64], d: &[f64], res: &mut [f64]| {
                jt(u, d, res);
                Ok(())
            };
            let factory = AlmFactory::new(
                f,
                df,
                Some(f1),
                Some(jf1t),
                NO_MAPPING,
                NO_JACOBIAN_MAPPING,
                Some(Rectangle::new(Some(cl), Some(cu))),
                0,
            );
            optimise(
                cache,
                (bounds, set_c, set_y),
                |u: &[f64], xi: &[f64], cost: &mut f64| factory.psi(u, xi, cost),
                |u: &[f64], xi: &[f64], g: &mut [f64]| factory.d_psi(u, xi, g),
                f1,
                m,
                limits,
                z,
            )
        } else {
            optimise(cache, (bounds, set_c, set_y), psi, d_psi, f1, m, limits, z)
        };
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
        let c = sized(&mut b.c, m);
        problem.constraints(z, c);
        s.violation = (0..m)
            .map(|i| (cl[i] - c[i]).max(0.0) + (c[i] - cu[i]).max(0.0))
            .sum();
        s.cost = problem.cost(z);
        s.z.clear();
        s.z.extend_from_slice(z);
        s.solve_time = t0.elapsed();
        Ok(&self.solution)
    }
}

/// optimization_engine's ALM over PANOC on `psi` and `d_psi` with the
/// backend's tolerances, iteration limits, penalty schedule and time limit,
/// from `z` (overwritten with the answer).
#[allow(clippy::too_many_arguments)]
fn optimise<'a, Psi, DPsi, F1>(
    cache: &mut AlmCache,
    (bounds, set_c, set_y): (Rectangle<'a>, Rectangle<'a>, Rectangle<'a>),
    psi: Psi,
    d_psi: DPsi,
    f1: F1,
    m: usize,
    (tol, max_iter, time_limit): (f64, u32, Option<std::time::Duration>),
    z: &mut [f64],
) -> Result<optimization_engine::alm::AlmOptimizerStatus, optimization_engine::SolverError>
where
    Psi: Fn(&[f64], &[f64], &mut f64) -> optimization_engine::FunctionCallResult,
    DPsi: Fn(&[f64], &[f64], &mut [f64]) -> optimization_engine::FunctionCallResult,
    F1: Fn(&[f64], &mut [f64]) -> optimization_engine::FunctionCallResult,
{
    let alm = AlmProblem::new(
        bounds,
        Some(set_c),
        Some(set_y),
        psi,
        d_psi,
        Some(f1),
        NO_MAPPING,
        m,
        0,
    );
    let mut optimizer = AlmOptimizer::new(cache, alm)
        .with_delta_tolerance(tol)
        .with_epsilon_tolerance(tol)
        .with_max_outer_iterations((max_iter as usize).min(60))
        .with_max_inner_iterations(2000)
        .with_initial_penalty(100.0)
        .with_penalty_update_factor(2.0);
    if let Some(limit) = time_limit {
        optimizer = optimizer.with_max_duration(limit);
    }
    optimizer.solve(z)
}
