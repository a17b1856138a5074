//! What the two linear forms share around their QP backend.

use crate::MpcError;
use sidestep_solvers::{QpSolution, QpSolver};

/// The QP's vectors as a linear form fills them each tick — A's values in
/// emission order with their places in CSC order, `q`, `l`, `u` — and the
/// warm start carried from one tick to the next.
#[derive(Default)]
pub(crate) struct QpBuffers {
    /// A's values in emission order, and their place in CSC order.
    pub(crate) emitted: Vec<f64>,
    pub(crate) perm: Vec<usize>,
    pub(crate) a_values: Vec<f64>,
    pub(crate) q: Vec<f64>,
    pub(crate) l: Vec<f64>,
    pub(crate) u: Vec<f64>,
    /// Shifted previous primal and dual, and whether they are usable.
    warm: bool,
    warm_x: Vec<f64>,
    warm_y: Vec<f64>,
}

impl QpBuffers {
    /// Zero `q`, `l`, `u` for `vars` variables and `rows` constraints; A's
    /// values and places come from the form.
    pub(crate) fn new(vars: usize, rows: usize) -> Self {
        Self {
            q: vec![0.0; vars],
            l: vec![0.0; rows],
            u: vec![0.0; rows],
            ..Self::default()
        }
    }

    /// Scatters the emitted values into CSC order, hands A, `q`, the bounds
    /// and (when usable) the warm start to `solver`, and solves.
    pub(crate) fn solve<'s, S: QpSolver>(
        &mut self,
        solver: &'s mut S,
    ) -> Result<&'s QpSolution, MpcError> {
        for (&v, &at) in self.emitted.iter().zip(&self.perm) {
            self.a_values[at] = v;
        }
        solver.update_a(&self.a_values)?;
        solver.update_q(&self.q)?;
        solver.update_bounds(&self.l, &self.u)?;
        if self.warm {
            solver.warm_start(&self.warm_x, &self.warm_y);
        }
        Ok(solver.solve()?)
    }

    /// Keeps the primal `x` and dual `y` as the next tick's warm start,
    /// shifted in place by `shift`; usable when `usable`.
    pub(crate) fn keep_warm(
        &mut self,
        x: &[f64],
        y: &[f64],
        usable: bool,
        shift: impl FnOnce(&mut [f64], &mut [f64]),
    ) {
        self.warm_x.clear();
        self.warm_x.extend_from_slice(x);
        self.warm_y.clear();
        self.warm_y.extend_from_slice(y);
        shift(&mut self.warm_x, &mut self.warm_y);
        self.warm = usable;
    }

    /// Drops the warm start.
    pub(crate) fn forget_warm_start(&mut self) {
        self.warm = false;
    }
}
