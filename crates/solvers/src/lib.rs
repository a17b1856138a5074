//! Swappable solver backends of sidestep.
//!
//! * [`QpSolver`]: the sparse convex QP `min ½xᵀPx + qᵀx  s.t.  l ≤ Ax ≤ u`,
//!   set up once with a fixed sparsity pattern, then values updated and
//!   re-solved every tick. Backends: [`ClarabelQp`] (interior point, always
//!   built), [`DenseQp`] (Goldfarb–Idnani dual active set for small dense
//!   problems with a positive definite `P`, such as a condensed MPC; always
//!   built) and `OsqpQp` (ADMM, warm-started; cargo feature `osqp`).
//! * [`RiccatiQp`]: an interior point for optimal-control QPs ([`OcpQp`]:
//!   stage-wise dynamics, costs and rows, plus a few global variables such
//!   as an MPC's slacks) whose Newton steps are Riccati recursions, so its
//!   work grows linearly in the horizon.
//! * [`NlpSolver`]: a smooth NLP given by an [`NlpProblem`]; backend [`Sqp`],
//!   sequential quadratic programming on top of any [`QpSolver`] with a
//!   Hessian of the Lagrangian kept positive semi-definite, an ℓ1 merit line
//!   search and a real-time-iteration mode; and [`Panoc`], PANOC with an
//!   augmented Lagrangian through the `optimization_engine` crate; and
//!   `Ipopt` (cargo feature `ipopt`, the system's IPOPT).
//!
//! Status is data: an iteration or time limit returns `Ok` with the iterate and
//! its [`SolveStatus`]; `Err` is for bad input, setup failure or a breakdown.
//!
//! ```
//! use sidestep_solvers::{ClarabelQp, CscMatrix, QpProblem, QpSettings, QpSolver, SolveStatus};
//!
//! // min ½(x² + y²) − x − y  s.t.  x + y ≤ 1, 0 ≤ x ≤ 0.3: optimum (0.3, 0.7).
//! let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]);
//! let a = CscMatrix::new(2, 2, vec![0, 2, 3], vec![0, 1, 0], vec![1.0, 1.0, 1.0]);
//! let qp = QpProblem::new(p, vec![-1.0, -1.0], a, vec![f64::NEG_INFINITY, 0.0], vec![1.0, 0.3])?;
//! let mut solver = ClarabelQp::setup(&qp, &QpSettings::default())?;
//! let sol = solver.solve()?;
//! assert_eq!(sol.status, SolveStatus::Solved);
//! assert!((sol.x[0] - 0.3).abs() < 1e-6 && (sol.x[1] - 0.7).abs() < 1e-6);
//! # Ok::<(), sidestep_solvers::SolverError>(())
//! ```
#![deny(missing_docs)]

mod clarabel_qp;
mod dense_qp;
#[cfg(feature = "ipopt")]
mod ipopt;
mod nlp;
#[cfg(feature = "osqp")]
mod osqp_qp;
mod panoc;
pub mod reference;
mod riccati;
mod sqp;
mod stages;

pub use clarabel::algebra::CscMatrix;
pub use clarabel_qp::ClarabelQp;
pub use dense_qp::DenseQp;
#[cfg(feature = "ipopt")]
pub use ipopt::Ipopt;
pub use nlp::{NlpProblem, NlpSettings, NlpSolution, NlpSolver};
#[cfg(feature = "osqp")]
pub use osqp_qp::OsqpQp;
pub use panoc::Panoc;
pub use riccati::{OcpDims, OcpGuess, OcpMethod, OcpQp, OcpSolution, RiccatiQp};
pub use sqp::{Sqp, SqpMode, SqpSettings, csc_from_pattern};

use std::time::Duration;

/// The third-party solvers this build links, with their versions (the
/// crates' in `Cargo.lock`; OSQP's is its C library's, which the `osqp`
/// crate's version follows).
pub const VERSIONS: &[(&str, &str)] = &[
    ("clarabel", "0.11.1"),
    ("optimization_engine", "0.12.0"),
    #[cfg(feature = "osqp")]
    ("osqp", "0.6.3"),
];

/// Bounds at or beyond this magnitude are infinite.
pub const INFINITY_BOUND: f64 = 1e20;

/// Errors of the solver layer (never a solver's status: that is data).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolverError {
    /// A vector or matrix has the wrong size.
    #[error("{field}: expected {expected} entries, got {got}")]
    Dimension {
        /// Which argument.
        field: &'static str,
        /// Expected size.
        expected: usize,
        /// Actual size.
        got: usize,
    },
    /// A value is NaN, or a lower bound exceeds its upper bound.
    #[error("{field}[{index}] is invalid ({value})")]
    BadValue {
        /// Which argument.
        field: &'static str,
        /// Entry index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An update changes the structure fixed at setup (which bounds are
    /// finite, which rows are equalities, the sparsity pattern).
    #[error("update changes the problem structure fixed at setup: {0}")]
    Structure(String),
    /// A setting is out of range.
    #[error("settings.{0} is out of range")]
    Setting(&'static str),
    /// The backend refused the problem at setup.
    #[error("{backend} setup failed: {message}")]
    Setup {
        /// Backend name.
        backend: &'static str,
        /// Its message.
        message: String,
    },
}

/// Outcome of a solve, returned with the iterate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SolveStatus {
    /// Converged to the requested tolerances.
    Solved,
    /// Converged to reduced tolerances.
    AlmostSolved,
    /// Iteration limit reached.
    MaxIterations,
    /// Time limit reached.
    MaxTime,
    /// The constraints admit no point.
    PrimalInfeasible,
    /// The objective is unbounded below.
    DualInfeasible,
    /// The backend broke down numerically or made no progress.
    NumericalError,
    /// The line search found no acceptable step (NLP).
    LineSearchFailed,
    /// Not solved yet.
    Unsolved,
}

impl Default for SolveStatus {
    /// [`SolveStatus::Unsolved`].
    fn default() -> Self {
        Self::Unsolved
    }
}

impl SolveStatus {
    /// Solved or almost solved: the MPC accepts the iterate (SPEC §5).
    #[must_use]
    pub fn is_success(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }

    /// Name as printed in JSON (`Solved`, `MaxIterations`, …).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Solved => "Solved",
            Self::AlmostSolved => "AlmostSolved",
            Self::MaxIterations => "MaxIterations",
            Self::MaxTime => "MaxTime",
            Self::PrimalInfeasible => "PrimalInfeasible",
            Self::DualInfeasible => "DualInfeasible",
            Self::NumericalError => "NumericalError",
            Self::LineSearchFailed => "LineSearchFailed",
            Self::Unsolved => "Unsolved",
        }
    }
}

/// Common settings of the QP backends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// Absolute tolerance (feasibility and gap).
    pub eps_abs: f64,
    /// Relative tolerance.
    pub eps_rel: f64,
    /// Iteration limit.
    pub max_iter: u32,
    /// Wall-clock limit per solve, if any.
    pub time_limit: Option<Duration>,
}

impl Default for QpSettings {
    /// Tolerances 1e-8, at most 4000 iterations (Clarabel needs tens, OSQP
    /// hundreds to thousands at this accuracy), no time limit.
    fn default() -> Self {
        Self {
            eps_abs: 1e-8,
            eps_rel: 1e-8,
            max_iter: 4000,
            time_limit: None,
        }
    }
}

impl QpSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`SolverError::Setting`] naming the field.
    pub fn validate(&self) -> Result<(), SolverError> {
        if !(self.eps_abs > 0.0 && self.eps_abs.is_finite()) {
            return Err(SolverError::Setting("eps_abs"));
        }
        if !(self.eps_rel > 0.0 && self.eps_rel.is_finite()) {
            return Err(SolverError::Setting("eps_rel"));
        }
        if self.max_iter == 0 {
            return Err(SolverError::Setting("max_iter"));
        }
        Ok(())
    }
}

/// The QP `min ½xᵀPx + qᵀx  s.t.  l ≤ Ax ≤ u`, P upper triangular (CSC).
/// Infinite bounds are `±f64::INFINITY` (or beyond ±[`INFINITY_BOUND`]);
/// `l[i] == u[i]` makes row `i` an equality.
#[derive(Debug, Clone, PartialEq)]
pub struct QpProblem {
    /// Upper triangle of the Hessian, n × n.
    pub p: CscMatrix<f64>,
    /// Linear cost, n.
    pub q: Vec<f64>,
    /// Constraint matrix, m × n.
    pub a: CscMatrix<f64>,
    /// Lower bounds, m.
    pub l: Vec<f64>,
    /// Upper bounds, m.
    pub u: Vec<f64>,
}

impl QpProblem {
    /// A validated problem.
    ///
    /// # Errors
    /// [`SolverError::Dimension`] or [`SolverError::BadValue`].
    pub fn new(
        p: CscMatrix<f64>,
        q: Vec<f64>,
        a: CscMatrix<f64>,
        l: Vec<f64>,
        u: Vec<f64>,
    ) -> Result<Self, SolverError> {
        let n = q.len();
        let dim = |field, expected, got| {
            if expected == got {
                Ok(())
            } else {
                Err(SolverError::Dimension {
                    field,
                    expected,
                    got,
                })
            }
        };
        dim("P rows", n, p.m)?;
        dim("P columns", n, p.n)?;
        dim("A columns", n, a.n)?;
        dim("l", a.m, l.len())?;
        dim("u", a.m, u.len())?;
        check_csc("P", &p)?;
        check_csc("A", &a)?;
        for (k, (&lo, &hi)) in l.iter().zip(&u).enumerate() {
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(SolverError::BadValue {
                    field: "l/u",
                    index: k,
                    value: lo,
                });
            }
        }
        finite_all("q", &q)?;
        Ok(Self { p, q, a, l, u })
    }

    /// Number of variables.
    #[must_use]
    pub fn n(&self) -> usize {
        self.q.len()
    }

    /// Number of constraint rows.
    #[must_use]
    pub fn m(&self) -> usize {
        self.l.len()
    }

    /// Objective `½xᵀPx + qᵀx` (P given as its upper triangle).
    #[must_use]
    pub fn objective(&self, x: &[f64]) -> f64 {
        let mut v = self.q.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
        for j in 0..self.p.n {
            for k in self.p.colptr[j]..self.p.colptr[j + 1] {
                let i = self.p.rowval[k];
                let w = if i == j { 0.5 } else { 1.0 };
                v += w * self.p.nzval[k] * x[i] * x[j];
            }
        }
        v
    }
}

fn check_csc(field: &'static str, m: &CscMatrix<f64>) -> Result<(), SolverError> {
    let bad = |index| SolverError::Structure(format!("{field}: malformed CSC at {index}"));
    if m.colptr.len() != m.n + 1
        || m.colptr[m.n] != m.rowval.len()
        || m.rowval.len() != m.nzval.len()
    {
        return Err(bad(0));
    }
    for j in 0..m.n {
        if m.colptr[j] > m.colptr[j + 1] {
            return Err(bad(j));
        }
        for k in m.colptr[j]..m.colptr[j + 1] {
            if m.rowval[k] >= m.m || (k > m.colptr[j] && m.rowval[k] <= m.rowval[k - 1]) {
                return Err(bad(k));
            }
        }
    }
    finite_all(field, &m.nzval)
}

fn finite_all(field: &'static str, v: &[f64]) -> Result<(), SolverError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(SolverError::BadValue {
            field,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

/// A solve's result: status, primal `x`, duals `y` (one per row of A,
/// positive when the upper bound is active, negative for the lower), the
/// objective at `x`, iterations and time.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// Outcome.
    pub status: SolveStatus,
    /// Primal iterate.
    pub x: Vec<f64>,
    /// Dual iterate, one per constraint row.
    pub y: Vec<f64>,
    /// `½xᵀPx + qᵀx` at `x`.
    pub objective: f64,
    /// Iterations taken.
    pub iterations: u32,
    /// Time of the solve.
    pub solve_time: Duration,
}

impl QpSolution {
    /// An unsolved solution for `n` variables and `m` rows.
    #[must_use]
    pub fn unsolved(n: usize, m: usize) -> Self {
        Self {
            status: SolveStatus::Unsolved,
            x: vec![0.0; n],
            y: vec![0.0; m],
            objective: 0.0,
            iterations: 0,
            solve_time: Duration::ZERO,
        }
    }
}

/// A sparse convex QP backend with a fixed structure: set up once, update
/// values, re-solve.
pub trait QpSolver: Send {
    /// Backend name (`clarabel`, `osqp`).
    fn name(&self) -> &'static str;

    /// Sets up the backend for `problem`'s structure and values.
    ///
    /// # Errors
    /// Bad settings or a backend setup failure.
    fn setup(problem: &QpProblem, settings: &QpSettings) -> Result<Self, SolverError>
    where
        Self: Sized;

    /// New linear cost.
    ///
    /// # Errors
    /// Wrong length or a non-finite entry.
    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError>;

    /// New bounds; which are finite and which rows are equalities must stay
    /// as at setup.
    ///
    /// # Errors
    /// Wrong length, NaN, `l > u`, or a structure change.
    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError>;

    /// New values of P's non-zeros, in the order of the setup pattern.
    ///
    /// # Errors
    /// Wrong length or a non-finite entry.
    fn update_p(&mut self, values: &[f64]) -> Result<(), SolverError>;

    /// New values of A's non-zeros, in the order of the setup pattern.
    ///
    /// # Errors
    /// Wrong length or a non-finite entry.
    fn update_a(&mut self, values: &[f64]) -> Result<(), SolverError>;

    /// A starting point for the next solve; backends without warm start
    /// (Clarabel) ignore it.
    fn warm_start(&mut self, _x: &[f64], _y: &[f64]) {}

    /// The wall-clock limit of the next solves (`None`: none), replacing
    /// the setup's `time_limit`: an SQP hands each QP what is left of its
    /// own budget, so the deadline holds inside a QP too. A solve that runs
    /// out returns `MaxTime` with its iterate.
    fn set_time_limit(&mut self, limit: Option<Duration>);

    /// Solves with the current data.
    ///
    /// # Errors
    /// Only for a breakdown that leaves no iterate; limits are statuses.
    fn solve(&mut self) -> Result<&QpSolution, SolverError>;
}

/// Checks an update's length and finiteness.
pub(crate) fn check_update(
    field: &'static str,
    v: &[f64],
    expected: usize,
) -> Result<(), SolverError> {
    if v.len() != expected {
        return Err(SolverError::Dimension {
            field,
            expected,
            got: v.len(),
        });
    }
    finite_all(field, v)
}

/// Checks new bounds against the structure fixed at setup.
pub(crate) fn check_bounds(
    l: &[f64],
    u: &[f64],
    setup_l: &[f64],
    setup_u: &[f64],
) -> Result<(), SolverError> {
    let m = setup_l.len();
    if l.len() != m || u.len() != m {
        return Err(SolverError::Dimension {
            field: "l/u",
            expected: m,
            got: l.len().min(u.len()),
        });
    }
    for i in 0..m {
        if l[i].is_nan() || u[i].is_nan() || l[i] > u[i] {
            return Err(SolverError::BadValue {
                field: "l/u",
                index: i,
                value: l[i],
            });
        }
        let eq = setup_l[i] == setup_u[i];
        if eq != (l[i] == u[i]) {
            return Err(SolverError::Structure(format!("row {i} equality changed")));
        }
    }
    Ok(())
}

/// Is a bound finite in the sense of [`INFINITY_BOUND`]?
pub(crate) fn is_finite_bound(b: f64) -> bool {
    b.abs() < INFINITY_BOUND
}
