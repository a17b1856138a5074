//! The OSQP backend (cargo feature `osqp`): ADMM, warm-started from the last
//! solution. Infinite bounds are clamped to OSQP's own infinity, 1e30 (with
//! `f64::INFINITY` it runs to the iteration limit).

use crate::{
    QpProblem, QpSettings, QpSolution, QpSolver, SolveStatus, SolverError, check_bounds,
    check_update,
};
use osqp::{CscMatrix as OsqpCsc, Problem, Settings, Status};
use std::borrow::Cow;

const OSQP_INFTY: f64 = 1e30;

/// OSQP behind [`QpSolver`], warm-started from its previous solution.
pub struct OsqpQp {
    problem: Problem,
    p_pattern: (Vec<usize>, Vec<usize>, usize),
    a_pattern: (Vec<usize>, Vec<usize>, usize, usize),
    l: Vec<f64>,
    u: Vec<f64>,
    setup_l: Vec<f64>,
    setup_u: Vec<f64>,
    solution: QpSolution,
}

pub(crate) fn csc<'a>(
    nrows: usize,
    ncols: usize,
    indptr: &'a [usize],
    indices: &'a [usize],
    data: &'a [f64],
) -> OsqpCsc<'a> {
    OsqpCsc {
        nrows,
        ncols,
        indptr: Cow::Borrowed(indptr),
        indices: Cow::Borrowed(indices),
        data: Cow::Borrowed(data),
    }
}

pub(crate) fn clamp(dst: &mut Vec<f64>, src: &[f64]) {
    dst.clear();
    dst.extend(src.iter().map(|v| v.clamp(-OSQP_INFTY, OSQP_INFTY)));
}

impl QpSolver for OsqpQp {
    fn name(&self) -> &'static str {
        "osqp"
    }

    fn setup(qp: &QpProblem, settings: &QpSettings) -> Result<Self, SolverError> {
        settings.validate()?;
        let s = Settings::default()
            .eps_abs(settings.eps_abs)
            .eps_rel(settings.eps_rel)
            .max_iter(settings.max_iter)
            .verbose(false)
            .warm_start(true)
            .polish(true)
            .time_limit(settings.time_limit);
        let (mut l, mut u) = (Vec::new(), Vec::new());
        clamp(&mut l, &qp.l);
        clamp(&mut u, &qp.u);
        let (n, m) = (qp.n(), qp.m());
        let p = csc(n, n, &qp.p.colptr, &qp.p.rowval, &qp.p.nzval);
        let a = csc(m, n, &qp.a.colptr, &qp.a.rowval, &qp.a.nzval);
        let problem = Problem::new(p, &qp.q, a, &l, &u, &s).map_err(|e| SolverError::Setup {
            backend: "osqp",
            message: format!("{e:?}"),
        })?;
        Ok(Self {
            problem,
            p_pattern: (qp.p.colptr.clone(), qp.p.rowval.clone(), n),
            a_pattern: (qp.a.colptr.clone(), qp.a.rowval.clone(), m, n),
            l,
            u,
            setup_l: qp.l.clone(),
            setup_u: qp.u.clone(),
            solution: QpSolution::unsolved(n, m),
        })
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        check_update("q", q, self.solution.x.len())?;
        self.problem.update_lin_cost(q);
        Ok(())
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        check_bounds(l, u, &self.setup_l, &self.setup_u)?;
        clamp(&mut self.l, l);
        clamp(&mut self.u, u);
        self.problem.update_bounds(&self.l, &self.u);
        Ok(())
    }

    fn update_p(&mut self, values: &[f64]) -> Result<(), SolverError> {
        let (colptr, rowval, n) = &self.p_pattern;
        check_update("P values", values, rowval.len())?;
        self.problem.update_P(csc(*n, *n, colptr, rowval, values));
        Ok(())
    }

    fn update_a(&mut self, values: &[f64]) -> Result<(), SolverError> {
        let (colptr, rowval, m, n) = &self.a_pattern;
        check_update("A values", values, rowval.len())?;
        self.problem.update_A(csc(*m, *n, colptr, rowval, values));
        Ok(())
    }

    fn set_time_limit(&mut self, limit: Option<std::time::Duration>) {
        self.problem.update_time_limit(limit);
    }

    fn warm_start(&mut self, x: &[f64], y: &[f64]) {
        if x.len() == self.solution.x.len() && y.len() == self.solution.y.len() {
            self.problem.warm_start(x, y);
        }
    }

    fn solve(&mut self) -> Result<&QpSolution, SolverError> {
        let out = &mut self.solution;
        let status = self.problem.solve();
        out.iterations = status.iter();
        out.solve_time = status.solve_time();
        let (code, sol) = match &status {
            Status::Solved(s) => (SolveStatus::Solved, Some(s)),
            Status::SolvedInaccurate(s) => (SolveStatus::AlmostSolved, Some(s)),
            Status::MaxIterationsReached(s) => (SolveStatus::MaxIterations, Some(s)),
            Status::TimeLimitReached(s) => (SolveStatus::MaxTime, Some(s)),
            Status::PrimalInfeasible(_) | Status::PrimalInfeasibleInaccurate(_) => {
                (SolveStatus::PrimalInfeasible, None)
            }
            Status::DualInfeasible(_) | Status::DualInfeasibleInaccurate(_) => {
                (SolveStatus::DualInfeasible, None)
            }
            _ => (SolveStatus::NumericalError, None),
        };
        out.status = code;
        if let Some(s) = sol {
            out.x.copy_from_slice(s.x());
            out.y.copy_from_slice(s.y());
            out.objective = s.obj_val();
        }
        Ok(&self.solution)
    }
}
