//! Smooth NLPs and what every NLP backend shares.
//!
//! An [`NlpProblem`] is `min f(z)  s.t.  c_l ≤ c(z) ≤ c_u,  z_l ≤ z ≤ z_u`
//! with fixed sparsity patterns for the constraint Jacobian and for the
//! (Gauss–Newton or exact) Hessian of the cost. An [`NlpSolver`] (the SQP of
//! [`crate::Sqp`], [`crate::Panoc`], IPOPT) solves it under the common
//! [`NlpSettings`] and answers with an [`NlpSolution`].

use crate::{SolveStatus, SolverError};
use std::time::Duration;

/// A smooth NLP with fixed sparsity (see the module docs).
pub trait NlpProblem {
    /// Number of variables.
    fn n(&self) -> usize;
    /// Number of constraint rows.
    fn m(&self) -> usize;
    /// Variable bounds (infinite allowed; which are finite must not change
    /// between solves with the same solver).
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]);
    /// Constraint bounds; rows with equal bounds are equalities.
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]);
    /// Cost `f(z)`.
    fn cost(&self, z: &[f64]) -> f64;
    /// Gradient `∇f(z)`.
    fn gradient(&self, z: &[f64], g: &mut [f64]);
    /// Constraint values `c(z)`.
    fn constraints(&self, z: &[f64], c: &mut [f64]);
    /// `(row, column)` of every Jacobian entry, in a fixed order.
    fn jacobian_pattern(&self) -> Vec<(usize, usize)>;
    /// Jacobian values in pattern order.
    fn jacobian_values(&self, z: &[f64], values: &mut [f64]);
    /// Entries of [`NlpProblem::jacobian_pattern`]; solvers call it every
    /// solve to see whether the structure changed, so a problem whose
    /// pattern is known should give the count without building it.
    fn jacobian_len(&self) -> usize {
        self.jacobian_pattern().len()
    }
    /// `(row, column)` with `row ≤ column` of the Hessian's upper triangle.
    fn hessian_pattern(&self) -> Vec<(usize, usize)>;
    /// Values in pattern order of the Hessian of the Lagrangian
    /// `f + yᵀc` for constraint multipliers `y` (zero at the first SQP
    /// iteration: the Gauss–Newton Hessian of the cost), made positive
    /// semi-definite where it is not (each QP must stay convex).
    fn hessian_values(&self, z: &[f64], y: &[f64], values: &mut [f64]);
    /// The pattern of [`NlpProblem::exact_hessian_values`], which may be
    /// sparser than [`NlpProblem::hessian_pattern`] (making a block
    /// positive semi-definite can fill it). The default is that pattern.
    fn exact_hessian_pattern(&self) -> Vec<(usize, usize)> {
        self.hessian_pattern()
    }
    /// The same Hessian as it is, not made positive semi-definite, in the
    /// order of [`NlpProblem::exact_hessian_pattern`]: for a solver that
    /// handles indefinite Hessians itself (IPOPT corrects the inertia of
    /// its KKT matrix). The default is [`NlpProblem::hessian_values`].
    fn exact_hessian_values(&self, z: &[f64], y: &[f64], values: &mut [f64]) {
        self.hessian_values(z, y, values);
    }
    /// Whether this problem's constraint rows are the last solve's (an MPC
    /// tick with the same obstacles in its slots): a real-time iteration
    /// then starts its QP from the last QP's active set. `false` (the
    /// default): its QP starts cold.
    fn same_rows_as_last(&self) -> bool {
        false
    }
}

/// Settings every NLP backend reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NlpSettings {
    /// Stop when the step and the constraint violation are below this.
    pub tolerance: f64,
    /// Outer iteration limit.
    pub max_iter: u32,
    /// Wall-clock limit per solve, if any (checked between iterations).
    pub time_limit: Option<Duration>,
}

impl Default for NlpSettings {
    /// Tolerance 1e-6, 300 iterations, no time limit.
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            max_iter: 300,
            time_limit: None,
        }
    }
}

impl NlpSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SolverError::Setting`] naming the field.
    pub fn validate(&self) -> Result<(), SolverError> {
        if !(self.tolerance > 0.0 && self.tolerance.is_finite()) {
            return Err(SolverError::Setting("tolerance"));
        }
        if self.max_iter == 0 {
            return Err(SolverError::Setting("max_iter"));
        }
        Ok(())
    }
}

/// Result of an NLP solve.
#[derive(Debug, Clone, PartialEq)]
pub struct NlpSolution {
    /// Outcome.
    pub status: SolveStatus,
    /// The iterate.
    pub z: Vec<f64>,
    /// `f(z)`.
    pub cost: f64,
    /// ℓ1 constraint violation at `z`.
    pub violation: f64,
    /// Outer iterations.
    pub iterations: u32,
    /// Inner (QP) iterations summed.
    pub qp_iterations: u32,
    /// Time of the solve.
    pub solve_time: Duration,
}

impl NlpSolution {
    /// The empty, unsolved solution backends start from.
    #[must_use]
    pub fn unsolved() -> Self {
        Self {
            status: SolveStatus::Unsolved,
            z: Vec::new(),
            cost: 0.0,
            violation: 0.0,
            iterations: 0,
            qp_iterations: 0,
            solve_time: Duration::ZERO,
        }
    }
}

/// An NLP backend.
pub trait NlpSolver: Send {
    /// Backend name (`sqp`, `sqp-rti`, …).
    fn name(&self) -> &'static str;

    /// Solves `problem` from `z0`.
    ///
    /// # Errors
    /// Wrong dimensions or a QP setup failure; limits are statuses.
    fn solve(&mut self, problem: &dyn NlpProblem, z0: &[f64]) -> Result<&NlpSolution, SolverError>;

    /// Forgets what the last solve leaves for the next (the real-time
    /// iteration's active set): the next solve starts cold. The default
    /// does nothing.
    fn forget_warm_start(&mut self) {}
}
