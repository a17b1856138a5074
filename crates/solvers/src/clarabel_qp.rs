//! The Clarabel backend: `l ≤ Ax ≤ u` as a zero cone for equality rows and a
//! non-negative cone for each finite side, stacked once at setup so that
//! updates only rewrite values (presolve and zero-dropping are off, as
//! Clarabel's in-place updates require).

use crate::{
    QpProblem, QpSettings, QpSolution, QpSolver, SolveStatus, SolverError, check_bounds,
    check_update, is_finite_bound,
};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use std::time::Duration;

/// Clarabel stands in this value for a bound that is finite in the structure
/// but updated to infinite. A row whose coefficients are all zero (an absent
/// obstacle's, say) gets 1 instead: huge right-hand sides wreck the
/// interior-point method's residual norms (measured: NumericalError on every
/// LMPC test problem with 1e9, none with 1).
const CLAMP: f64 = 1e9;

/// Clarabel's status as ours.
pub(crate) fn status_of(status: SolverStatus) -> SolveStatus {
    match status {
        SolverStatus::Solved => SolveStatus::Solved,
        SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
        SolverStatus::MaxIterations => SolveStatus::MaxIterations,
        SolverStatus::MaxTime => SolveStatus::MaxTime,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            SolveStatus::PrimalInfeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            SolveStatus::DualInfeasible
        }
        _ => SolveStatus::NumericalError,
    }
}

#[derive(Clone, Copy)]
enum Side {
    Eq,
    Upper,
    Lower,
}

/// Clarabel (interior point) behind [`QpSolver`]. No warm start.
pub struct ClarabelQp {
    solver: DefaultSolver<f64>,
    /// Per stacked row: original row and which side it encodes.
    rows: Vec<(usize, Side)>,
    /// Per stacked non-zero: original non-zero index and sign.
    a_map: Vec<(usize, f64)>,
    a_stacked: Vec<f64>,
    b: Vec<f64>,
    setup_l: Vec<f64>,
    setup_u: Vec<f64>,
    p_nnz: usize,
    a_nnz: usize,
    /// Scratch for updates (Clarabel takes `&Vec`).
    buf: Vec<f64>,
    /// Stacked row of each stacked non-zero, and which rows are all zero.
    rowval: Vec<usize>,
    zero_row: Vec<bool>,
    /// The current bounds (to refresh `b` when zero rows change).
    bounds: (Vec<f64>, Vec<f64>),
    solution: QpSolution,
}

/// The right-hand side of the stacked rows for bounds `l`, `u`.
fn fill_b(b: &mut [f64], rows: &[(usize, Side)], zero_row: &[bool], l: &[f64], u: &[f64]) {
    for (r, (b, &(i, side))) in b.iter_mut().zip(rows).enumerate() {
        let v = match side {
            Side::Eq | Side::Upper => u[i],
            Side::Lower => -l[i],
        };
        *b = if is_finite_bound(v) {
            v
        } else if zero_row[r] {
            1.0
        } else {
            CLAMP
        };
    }
}

/// Which stacked rows have only zero coefficients.
fn zero_rows(zero: &mut [bool], rowval: &[usize], values: &[f64]) {
    zero.iter_mut().for_each(|z| *z = true);
    for (&r, &v) in rowval.iter().zip(values) {
        if v != 0.0 {
            zero[r] = false;
        }
    }
}

fn settings_for(s: &QpSettings) -> DefaultSettings<f64> {
    let mut d = DefaultSettings::<f64> {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        // Equilibration is computed once, from the setup data; with values
        // replaced every tick that scaling would be stale, so it is off.
        equilibrate_enable: false,
        max_iter: s.max_iter,
        tol_gap_abs: s.eps_abs,
        tol_gap_rel: s.eps_rel,
        tol_feas: s.eps_abs,
        ..DefaultSettings::default()
    };
    if let Some(t) = s.time_limit {
        d.time_limit = t.as_secs_f64();
    }
    d
}

impl QpSolver for ClarabelQp {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn setup(problem: &QpProblem, settings: &QpSettings) -> Result<Self, SolverError> {
        settings.validate()?;
        let (m, n) = (problem.m(), problem.n());
        // Stacked rows: equalities first (zero cone), then one row per finite side.
        let mut stacked_of: Vec<[Option<usize>; 2]> = vec![[None, None]; m];
        let mut rows = Vec::new();
        for i in 0..m {
            if problem.l[i] == problem.u[i] {
                stacked_of[i][0] = Some(rows.len());
                rows.push((i, Side::Eq));
            }
        }
        let n_eq = rows.len();
        for i in 0..m {
            if problem.l[i] == problem.u[i] {
                continue;
            }
            if is_finite_bound(problem.u[i]) {
                stacked_of[i][0] = Some(rows.len());
                rows.push((i, Side::Upper));
            }
            if is_finite_bound(problem.l[i]) {
                stacked_of[i][1] = Some(rows.len());
                rows.push((i, Side::Lower));
            }
        }
        let a = &problem.a;
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut a_map = Vec::new();
        let mut entries: Vec<(usize, usize, f64)> = Vec::new();
        for j in 0..n {
            entries.clear();
            for k in a.colptr[j]..a.colptr[j + 1] {
                let i = a.rowval[k];
                if let Some(r) = stacked_of[i][0] {
                    entries.push((r, k, 1.0));
                }
                if let Some(r) = stacked_of[i][1] {
                    entries.push((r, k, -1.0));
                }
            }
            entries.sort_unstable_by_key(|e| e.0);
            for &(r, k, sign) in &entries {
                rowval.push(r);
                a_map.push((k, sign));
            }
            colptr.push(rowval.len());
        }
        let a_stacked: Vec<f64> = a_map.iter().map(|&(k, s)| s * a.nzval[k]).collect();
        let mut zero_row = vec![true; rows.len()];
        zero_rows(&mut zero_row, &rowval, &a_stacked);
        let a_c = CscMatrix::new(rows.len(), n, colptr, rowval.clone(), a_stacked.clone());
        let mut cones = Vec::new();
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        if rows.len() > n_eq {
            cones.push(SupportedConeT::NonnegativeConeT(rows.len() - n_eq));
        }
        let mut b = vec![0.0; rows.len()];
        fill_b(&mut b, &rows, &zero_row, &problem.l, &problem.u);
        let solver = DefaultSolver::new(
            &problem.p,
            &problem.q,
            &a_c,
            &b,
            &cones,
            settings_for(settings),
        )
        .map_err(|e| SolverError::Setup {
            backend: "clarabel",
            message: e.to_string(),
        })?;
        Ok(Self {
            solver,
            b,
            rows,
            a_map,
            a_stacked,
            setup_l: problem.l.clone(),
            setup_u: problem.u.clone(),
            p_nnz: problem.p.nzval.len(),
            a_nnz: a.nzval.len(),
            buf: Vec::new(),
            rowval,
            zero_row,
            bounds: (problem.l.clone(), problem.u.clone()),
            solution: QpSolution::unsolved(n, m),
        })
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        check_update("q", q, self.solution.x.len())?;
        self.buf.clear();
        self.buf.extend_from_slice(q);
        self.solver
            .update_q(&self.buf)
            .map_err(|e| SolverError::Structure(e.to_string()))
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        check_bounds(l, u, &self.setup_l, &self.setup_u)?;
        for i in 0..l.len() {
            let was = (
                is_finite_bound(self.setup_l[i]),
                is_finite_bound(self.setup_u[i]),
            );
            if (!was.0 && is_finite_bound(l[i])) || (!was.1 && is_finite_bound(u[i])) {
                return Err(SolverError::Structure(format!(
                    "row {i}: a bound infinite at setup became finite"
                )));
            }
        }
        self.bounds.0.copy_from_slice(l);
        self.bounds.1.copy_from_slice(u);
        fill_b(&mut self.b, &self.rows, &self.zero_row, l, u);
        self.solver
            .update_b(&self.b)
            .map_err(|e| SolverError::Structure(e.to_string()))
    }

    fn update_p(&mut self, values: &[f64]) -> Result<(), SolverError> {
        check_update("P values", values, self.p_nnz)?;
        self.buf.clear();
        self.buf.extend_from_slice(values);
        self.solver
            .update_P(&self.buf)
            .map_err(|e| SolverError::Structure(e.to_string()))
    }

    fn update_a(&mut self, values: &[f64]) -> Result<(), SolverError> {
        check_update("A values", values, self.a_nnz)?;
        for (v, &(k, s)) in self.a_stacked.iter_mut().zip(&self.a_map) {
            *v = s * values[k];
        }
        zero_rows(&mut self.zero_row, &self.rowval, &self.a_stacked);
        fill_b(
            &mut self.b,
            &self.rows,
            &self.zero_row,
            &self.bounds.0,
            &self.bounds.1,
        );
        self.solver
            .update_A(&self.a_stacked)
            .map_err(|e| SolverError::Structure(e.to_string()))?;
        self.solver
            .update_b(&self.b)
            .map_err(|e| SolverError::Structure(e.to_string()))
    }

    fn set_time_limit(&mut self, limit: Option<std::time::Duration>) {
        let secs = limit.map_or(f64::INFINITY, |t| t.as_secs_f64());
        if self.solver.settings().time_limit != secs {
            let settings = DefaultSettings {
                time_limit: secs,
                ..self.solver.settings().clone()
            };
            // Only the time limit changes, and any non-negative one is valid.
            let _ = self.solver.update_settings(settings);
        }
    }

    fn solve(&mut self) -> Result<&QpSolution, SolverError> {
        self.solver.solve();
        let s = &self.solver.solution;
        let out = &mut self.solution;
        out.status = status_of(s.status);
        out.x.copy_from_slice(&s.x);
        out.y.iter_mut().for_each(|y| *y = 0.0);
        for (&z, &(i, side)) in s.z.iter().zip(&self.rows) {
            match side {
                Side::Eq | Side::Upper => out.y[i] += z,
                Side::Lower => out.y[i] -= z,
            }
        }
        out.objective = s.obj_val;
        out.iterations = s.iterations;
        out.solve_time = Duration::from_secs_f64(s.solve_time.max(0.0));
        Ok(&self.solution)
    }
}
