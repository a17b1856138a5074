//! A structure-exploiting interior-point solver for optimal-control QPs:
//! each Newton step is a Riccati recursion over the stages, so the work
//! grows linearly in the horizon (the approach of HPIPM, written for small
//! stages: nx, nu of a few, a handful of rows per stage).
//!
//! The problem ([`OcpQp`]) has stages `k = 0 … N−1` with dynamics
//! `x_{k+1} = A_k x_k + B_k u_k + c_k` from a fixed `x_0`, a stage cost
//! `½ x_kᵀQ_k x_k + x_kᵀS_kᵀu_k + ½ u_kᵀR_k u_k + q_kᵀx_k + r_kᵀu_k`
//! (`x_k` for `k ≥ 1`, with the terminal `x_N`), box bounds on the inputs,
//! rows `lg ≤ C_k x_k + E_k p ≤ ug` on the states `x_1 … x_N`, and a few
//! *global* variables `p` (with a diagonal cost `½ pᵀdiag(w)p + p_gᵀp` and
//! box bounds) that every stage's rows may share — an MPC's obstacle
//! slacks. The global variables are eliminated by a Schur complement: one
//! homogeneous Riccati solve per global variable that any row uses.
//!
//! The method is Mehrotra's predictor–corrector on the primal–dual
//! system, started cold from the inputs' guess (interior points do not
//! warm-start usefully); statuses and limits as the other backends.

use crate::stages::{Barrier, Columns, Iterate, Kernel, MAX_STAGE};
use crate::{QpSettings, SolveStatus, SolverError};
use std::time::{Duration, Instant};

/// Dimensions of an [`OcpQp`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OcpDims {
    /// Horizon N (stages with an input).
    pub horizon: usize,
    /// State dimension.
    pub nx: usize,
    /// Input dimension.
    pub nu: usize,
    /// Rows per state `x_1 … x_N`.
    pub ng: usize,
    /// Global variables.
    pub np: usize,
}

impl OcpDims {
    /// `(horizon, nx, nu, ng, np)`.
    #[must_use]
    pub fn sizes(self) -> (usize, usize, usize, usize, usize) {
        (self.horizon, self.nx, self.nu, self.ng, self.np)
    }
}

/// An optimal-control QP (see the module docs). Matrices are row-major,
/// one block per stage after another: `a[k·nx·nx …]` is `A_k`.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQp {
    /// Dimensions.
    pub dims: OcpDims,
    /// Initial state (nx).
    pub x0: Vec<f64>,
    /// `A_k`, k = 0 … N−1 (N · nx · nx).
    pub a: Vec<f64>,
    /// `B_k` (N · nx · nu).
    pub b: Vec<f64>,
    /// `c_k` (N · nx).
    pub c: Vec<f64>,
    /// `Q` of `x_k`, k = 1 … N, at block k − 1 (N · nx · nx, symmetric).
    pub q: Vec<f64>,
    /// `S_k` (nu × nx) coupling `u_k` and `x_k`, k = 1 … N−1, at block k
    /// (block 0 is unused: `x_0` is fixed) (N · nu · nx).
    pub s: Vec<f64>,
    /// `R_k` (N · nu · nu, symmetric positive definite).
    pub r: Vec<f64>,
    /// Gradient of `x_k`, k = 1 … N, at block k − 1 (N · nx).
    pub qv: Vec<f64>,
    /// Gradient of `u_k` (N · nu).
    pub rv: Vec<f64>,
    /// Input bounds (N · nu each; ±∞ for none).
    pub u_lo: Vec<f64>,
    /// Upper input bounds.
    pub u_hi: Vec<f64>,
    /// `C` of the rows on `x_k`, k = 1 … N, at block k − 1 (N · ng · nx).
    pub cg: Vec<f64>,
    /// `E` of the same rows on the global variables (N · ng · np).
    pub eg: Vec<f64>,
    /// Row bounds (N · ng each; ±∞ for none).
    pub g_lo: Vec<f64>,
    /// Upper row bounds.
    pub g_hi: Vec<f64>,
    /// Diagonal Hessian of the global variables (np, > 0).
    pub w: Vec<f64>,
    /// Gradient of the global variables (np).
    pub pv: Vec<f64>,
    /// Global variables' bounds (np each).
    pub p_lo: Vec<f64>,
    /// Upper bounds of the global variables.
    pub p_hi: Vec<f64>,
}

impl OcpQp {
    /// A problem of `dims` with zero data, no bounds and unit `w`.
    #[must_use]
    pub fn new(dims: OcpDims) -> Self {
        let (n, nx, nu, ng, np) = dims.sizes();
        Self {
            dims,
            x0: vec![0.0; nx],
            a: vec![0.0; n * nx * nx],
            b: vec![0.0; n * nx * nu],
            c: vec![0.0; n * nx],
            q: vec![0.0; n * nx * nx],
            s: vec![0.0; n * nu * nx],
            r: vec![0.0; n * nu * nu],
            qv: vec![0.0; n * nx],
            rv: vec![0.0; n * nu],
            u_lo: vec![f64::NEG_INFINITY; n * nu],
            u_hi: vec![f64::INFINITY; n * nu],
            cg: vec![0.0; n * ng * nx],
            eg: vec![0.0; n * ng * np],
            g_lo: vec![f64::NEG_INFINITY; n * ng],
            g_hi: vec![f64::INFINITY; n * ng],
            w: vec![1.0; np],
            pv: vec![0.0; np],
            p_lo: vec![f64::NEG_INFINITY; np],
            p_hi: vec![f64::INFINITY; np],
        }
    }

    /// Checks sizes, NaNs and bound order.
    ///
    /// # Errors
    /// [`SolverError::Dimension`] or [`SolverError::BadValue`] naming the field.
    pub fn check(&self) -> Result<(), SolverError> {
        let (n, nx, nu, ng, np) = self.dims.sizes();
        let fields: [(&'static str, &[f64], usize); 19] = [
            ("x0", &self.x0, nx),
            ("a", &self.a, n * nx * nx),
            ("b", &self.b, n * nx * nu),
            ("c", &self.c, n * nx),
            ("q", &self.q, n * nx * nx),
            ("s", &self.s, n * nu * nx),
            ("r", &self.r, n * nu * nu),
            ("qv", &self.qv, n * nx),
            ("rv", &self.rv, n * nu),
            ("u_lo", &self.u_lo, n * nu),
            ("u_hi", &self.u_hi, n * nu),
            ("cg", &self.cg, n * ng * nx),
            ("eg", &self.eg, n * ng * np),
            ("g_lo", &self.g_lo, n * ng),
            ("g_hi", &self.g_hi, n * ng),
            ("w", &self.w, np),
            ("pv", &self.pv, np),
            ("p_lo", &self.p_lo, np),
            ("p_hi", &self.p_hi, np),
        ];
        for (field, v, expected) in fields {
            if v.len() != expected {
                return Err(SolverError::Dimension {
                    field,
                    expected,
                    got: v.len(),
                });
            }
            // A branch-free scan first (it vectorises; the solve checks
            // every QP it is given), the position only for the error.
            if v.iter().fold(false, |any, x| any | x.is_nan())
                && let Some(index) = v.iter().position(|x| x.is_nan())
            {
                return Err(SolverError::BadValue {
                    field,
                    index,
                    value: f64::NAN,
                });
            }
        }
        for (field, lo, hi) in [
            ("u_lo", &self.u_lo, &self.u_hi),
            ("g_lo", &self.g_lo, &self.g_hi),
            ("p_lo", &self.p_lo, &self.p_hi),
        ] {
            if let Some(index) = lo.iter().zip(hi.iter()).position(|(l, h)| l > h) {
                return Err(SolverError::BadValue {
                    field,
                    index,
                    value: lo[index],
                });
            }
        }
        if let Some(index) = self.w.iter().position(|&w| w.is_nan() || w <= 0.0) {
            return Err(SolverError::BadValue {
                field: "w",
                index,
                value: self.w[index],
            });
        }
        Ok(())
    }

    /// The objective at `(x_1…x_N, u, p)`.
    #[must_use]
    pub fn objective(&self, x: &[f64], u: &[f64], p: &[f64]) -> f64 {
        let OcpDims {
            horizon: n, nx, nu, ..
        } = self.dims;
        let mut f = 0.0;
        for k in 0..n {
            let xk = &x[k * nx..(k + 1) * nx];
            let uk = &u[k * nu..(k + 1) * nu];
            f += 0.5 * quad(&self.q[k * nx * nx..], xk) + dot(&self.qv[k * nx..], xk);
            f += 0.5 * quad(&self.r[k * nu * nu..], uk) + dot(&self.rv[k * nu..], uk);
            if k >= 1 {
                // S_k couples u_k and x_k (x_k is at block k − 1).
                let xs = &x[(k - 1) * nx..k * nx];
                for i in 0..nu {
                    f += uk[i] * dot(&self.s[(k * nu + i) * nx..], xs);
                }
            }
        }
        for j in 0..p.len() {
            f += 0.5 * self.w[j] * p[j] * p[j] + self.pv[j] * p[j];
        }
        f
    }
}

/// The solution of an [`OcpQp`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OcpSolution {
    /// Status.
    pub status: SolveStatus,
    /// States `x_1 … x_N` (N · nx).
    pub x: Vec<f64>,
    /// Inputs (N · nu).
    pub u: Vec<f64>,
    /// Global variables (np).
    pub p: Vec<f64>,
    /// Multipliers of the rows (N · ng; positive: lower bound active).
    pub y_g: Vec<f64>,
    /// Multipliers of the input bounds (N · nu).
    pub y_u: Vec<f64>,
    /// Multipliers of the global variables' bounds (np).
    pub y_p: Vec<f64>,
    /// Objective.
    pub objective: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall time of the solve.
    pub solve_time: Duration,
}

/// How [`RiccatiQp`] solves; both methods take their Newton steps by the
/// same Riccati recursion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OcpMethod {
    /// Mehrotra's predictor–corrector interior point, started cold (the
    /// default): about ten factorisations a solve whatever the guess.
    InteriorPoint,
    /// A proximal-free augmented Lagrangian (the method of multipliers)
    /// whose inner problems, piecewise quadratic, are solved by
    /// semismooth Newton with an exact line search: each Newton step
    /// factors the Hessian with `rho` on the rows outside their bounds,
    /// and a step whose active set is unchanged reuses the factor. Warm
    /// from the last solve's primal and multipliers
    /// ([`RiccatiQp::solve_from`]) a tick typically needs one or two
    /// factorisations. `rho` (> 0, finite) is the penalty it starts with;
    /// it grows tenfold (to at most 1e10) whenever a multiplier update
    /// reduces the primal residual less than fourfold. A poor guess (stale
    /// multipliers declare rows active that are not) can make semismooth
    /// Newton crawl: a guess whose primal residual exceeds `far_guess`
    /// goes to the interior point at once, and after `budget` Newton steps
    /// without convergence the solve goes on as the interior point from
    /// the iterate, with the rest of the iteration limit, so the worst
    /// case is bounded by the budget plus the interior point's.
    ///
    /// The first Newton step after the multipliers are set (from the
    /// guess, or by an update) predicts the active set as the primal–dual
    /// active-set method does: an expression inside its bounds whose
    /// multiplier y outweighs its gap g (y > `prediction` · g, y of that
    /// side's sign) is taken as active, as the solution the multipliers
    /// came from had it, where the penalty alone (y > ρ·g) would miss it
    /// and semismooth Newton would add such rows one short step at a time.
    /// The step is then taken on the augmented Lagrangian itself (the
    /// exact line search), or not at all when it is no descent.
    ///
    /// With the prediction on and a guess with multipliers (rows' or
    /// inputs'), the first Newton step is taken in full, unsearched: it is
    /// the primal–dual active-set step to the active set the multipliers
    /// and the new problem predict, which the line search would stop at
    /// the first row it crosses (rows along the horizon then enter one
    /// short step at a time). The steps after it are searched, so φ
    /// decreases from there on and the method converges as before.
    /// Without the prediction the semismooth step can drop rows the
    /// multipliers hold, and it stays searched.
    AugmentedLagrangian {
        /// The starting penalty.
        rho: f64,
        /// Newton steps before the interior point takes over.
        budget: u32,
        /// The guess's largest primal residual (> 0; ∞: any guess) the
        /// augmented Lagrangian starts from.
        far_guess: f64,
        /// The active-set prediction's constant c (≥ 0, finite; 0: no
        /// prediction).
        prediction: f64,
    },
}

impl OcpMethod {
    /// The augmented Lagrangian with its default penalty, 1e6, budget, 15
    /// Newton steps, farthest guess, 0.5, and prediction constant, 1
    /// (chosen on closed-loop matches, seeds 1000–1299: docs/DESIGN.md).
    pub const AUGMENTED_LAGRANGIAN: Self = Self::AugmentedLagrangian {
        rho: 1e6,
        budget: 15,
        far_guess: 0.5,
        prediction: 1.0,
    };
}

/// A starting point for [`RiccatiQp::solve_from`]: the inputs and the
/// global variables (the states follow by rollout) and the multipliers in
/// [`OcpSolution`]'s convention (only the augmented Lagrangian uses them).
/// A part of another length than the problem's (an empty slice, say)
/// starts at zero.
#[derive(Debug, Clone, Copy, Default)]
pub struct OcpGuess<'a> {
    /// Inputs (N · nu).
    pub u: &'a [f64],
    /// Global variables (np).
    pub p: &'a [f64],
    /// Multipliers of the rows (N · ng).
    pub y_g: &'a [f64],
    /// Multipliers of the input bounds (N · nu).
    pub y_u: &'a [f64],
    /// Multipliers of the global variables' bounds (np).
    pub y_p: &'a [f64],
}

/// The interior-point solver with its workspace, sized once for its
/// [`OcpDims`]: a solve allocates nothing.
#[derive(Debug, Clone)]
pub struct RiccatiQp {
    dims: OcpDims,
    settings: QpSettings,
    /// Constraint expressions e — the rows that take part (in the order
    /// of `rows`), the inputs, the globals — and per expression its lower
    /// and upper side side by side, each with its bound, a slack and a
    /// multiplier (a side with an infinite bound stays at rest and the
    /// loops skip it), and how many sides have a finite bound.
    e: Vec<f64>,
    sides: Vec<[Side; 2]>,
    finite_sides: usize,
    /// Combined Σ = λ/s per expression and a combined vector ν.
    sigma: Vec<f64>,
    nu: Vec<f64>,
    de: Vec<f64>,
    /// Primal iterate and step.
    x: Vec<f64>,
    u: Vec<f64>,
    p: Vec<f64>,
    dx: Vec<f64>,
    du: Vec<f64>,
    dp: Vec<f64>,
    /// Gradients and residuals.
    gx: Vec<f64>,
    gu: Vec<f64>,
    gp: Vec<f64>,
    rdyn: Vec<f64>,
    /// The stage blocks and the Riccati factors, fixed-size.
    kernel: Kernel,
    /// The columns of one batch of LQ solves ([`Columns`]): column 0 the
    /// Newton step's (the states' linear terms, the steps dx and du),
    /// column `a + 1` the response Z to a unit change of the `a`-th used
    /// global variable, with the coupling G = Cᵀ Σ E of the states and
    /// that global as its linear terms ((np + 1) · N · nx and
    /// (np + 1) · N · nu); the Schur complement (np × np) and its factor.
    gcols: Vec<f64>,
    xcols: Vec<f64>,
    ucols: Vec<f64>,
    /// Whether G has a non-zero: with none (no row of a global has Σ > 0,
    /// as in an augmented Lagrangian step with those rows inside their
    /// bounds) the responses are zero and not solved for.
    coupled: bool,
    schur: Vec<f64>,
    used: Vec<bool>,
    /// The used globals in order, and the non-zeros of E of the rows that
    /// take part: per row, `enz_start[row]..enz_start[row + 1]` into
    /// `(enz_j, enz_v)` (E is one entry per row in an MPC).
    used_list: Vec<usize>,
    enz_start: Vec<usize>,
    enz_j: Vec<usize>,
    enz_v: Vec<f64>,
    /// Per global its place among the used ones; the Schur right-hand side.
    pos: Vec<usize>,
    rhs_q: Vec<f64>,
    /// The rows that take part, ascending, with their stage, and per stage
    /// `k` its rows at `rows[stage_rows[k]..stage_rows[k + 1]]` (an MPC
    /// reserves obstacle slots it does not fill: those rows cost nothing).
    rows: Vec<usize>,
    row_k: Vec<usize>,
    stage_rows: Vec<usize>,
    /// The linear terms ∇f − Jeᵀν of the inputs and globals (the states'
    /// are column 0 of `gcols`).
    lu: Vec<f64>,
    lp: Vec<f64>,
    method: OcpMethod,
    /// The augmented Lagrangian's multiplier estimate per expression, its
    /// products H·(dx, du) for the line search (with zero data to get
    /// them from the gradients), and the line search's breakpoints.
    y: Vec<f64>,
    hx: Vec<f64>,
    hu: Vec<f64>,
    zero_x0: Vec<f64>,
    zero_qv: Vec<f64>,
    zero_rv: Vec<f64>,
    breaks: Vec<(f64, f64)>,
    solution: OcpSolution,
}

impl RiccatiQp {
    /// A solver for problems of `dims`.
    ///
    /// # Errors
    /// [`SolverError::Setting`] for invalid settings;
    /// [`SolverError::Dimension`] for a horizon of 0, or more than 8 states
    /// or inputs per stage (the stage kernel's largest size).
    pub fn new(dims: OcpDims, settings: QpSettings) -> Result<Self, SolverError> {
        settings.validate()?;
        let (n, nx, nu, ng, np) = dims.sizes();
        for (field, got, max) in [
            ("horizon", n, usize::MAX),
            ("nx", nx, MAX_STAGE),
            ("nu", nu, MAX_STAGE),
        ] {
            if got == 0 || got > max {
                let expected = if got == 0 { 1 } else { max };
                return Err(SolverError::Dimension {
                    field,
                    expected,
                    got,
                });
            }
        }
        let ne = n * ng + n * nu + np;
        let z = |len: usize| vec![0.0; len];
        Ok(Self {
            dims,
            settings,
            e: z(ne),
            sides: Vec::with_capacity(ne),
            finite_sides: 0,
            sigma: z(ne),
            nu: z(ne),
            de: z(ne),
            x: z(n * nx),
            u: z(n * nu),
            p: z(np),
            dx: z(n * nx),
            du: z(n * nu),
            dp: z(np),
            gx: z(n * nx),
            gu: z(n * nu),
            gp: z(np),
            rdyn: z(n * nx),
            kernel: Kernel::new(n, nx, nu, np + 1),
            gcols: z((np + 1) * n * nx),
            xcols: z((np + 1) * n * nx),
            ucols: z((np + 1) * n * nu),
            coupled: false,
            schur: z(np * np),
            used: vec![false; np],
            used_list: Vec::with_capacity(np),
            enz_start: vec![0; n * ng + 1],
            enz_j: Vec::with_capacity(n * ng * np),
            enz_v: Vec::with_capacity(n * ng * np),
            pos: vec![0; np],
            rhs_q: vec![0.0; np],
            rows: Vec::with_capacity(n * ng),
            row_k: Vec::with_capacity(n * ng),
            stage_rows: vec![0; n + 1],
            lu: z(n * nu),
            lp: z(np),
            method: OcpMethod::InteriorPoint,
            y: Vec::with_capacity(ne),
            hx: z(n * nx),
            hu: z(n * nu),
            zero_x0: z(nx),
            zero_qv: z(n * nx),
            zero_rv: z(n * nu),
            breaks: Vec::with_capacity(2 * ne),
            solution: OcpSolution {
                x: z(n * nx),
                u: z(n * nu),
                p: z(np),
                y_g: z(n * ng),
                y_u: z(n * nu),
                y_p: z(np),
                ..OcpSolution::default()
            },
        })
    }

    /// The dimensions it solves.
    #[must_use]
    pub fn dims(&self) -> OcpDims {
        self.dims
    }

    /// Sets the wall-time budget of a solve (`None`: none).
    pub fn set_time_limit(&mut self, limit: Option<Duration>) {
        self.settings.time_limit = limit;
    }

    /// The tolerances of the next solves (an SQP loosens them while its
    /// steps are long).
    ///
    /// # Errors
    /// [`SolverError::Setting`] (`eps_abs`, `eps_rel`) for a tolerance that
    /// is not positive and finite; the tolerances stay as they were.
    pub fn set_tolerance(&mut self, eps_abs: f64, eps_rel: f64) -> Result<(), SolverError> {
        let settings = QpSettings {
            eps_abs,
            eps_rel,
            ..self.settings
        };
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// Chooses the method of the next solves.
    ///
    /// # Errors
    /// [`SolverError::Setting`] (`rho`, `far_guess`, `prediction`) for a
    /// penalty that is not positive and finite, a farthest guess that is
    /// not positive, or a prediction constant that is not finite and ≥ 0.
    pub fn set_method(&mut self, method: OcpMethod) -> Result<(), SolverError> {
        if let OcpMethod::AugmentedLagrangian {
            rho,
            far_guess,
            prediction,
            ..
        } = method
        {
            if !(rho > 0.0 && rho.is_finite()) {
                return Err(SolverError::Setting("rho"));
            }
            if far_guess.is_nan() || far_guess <= 0.0 {
                return Err(SolverError::Setting("far_guess"));
            }
            if !(prediction >= 0.0 && prediction.is_finite()) {
                return Err(SolverError::Setting("prediction"));
            }
        }
        self.method = method;
        Ok(())
    }

    /// The method it solves with.
    #[must_use]
    pub fn method(&self) -> OcpMethod {
        self.method
    }

    /// Solves `qp` from the guess `(u, p)` (the states follow by rollout;
    /// `None`, or a part of the wrong length: zeros) and zero multipliers.
    /// An iteration or time limit returns the last
    /// iterate with [`SolveStatus::MaxIterations`] or
    /// [`SolveStatus::MaxTime`].
    ///
    /// # Errors
    /// Dimensions other than the solver's, or invalid data.
    pub fn solve(
        &mut self,
        qp: &OcpQp,
        guess: Option<(&[f64], &[f64])>,
    ) -> Result<&OcpSolution, SolverError> {
        let (u, p) = guess.unwrap_or((&[], &[]));
        self.solve_from(
            qp,
            &OcpGuess {
                u,
                p,
                ..OcpGuess::default()
            },
        )
    }

    /// [`Self::solve`] from a full guess, multipliers included.
    ///
    /// # Errors
    /// Dimensions other than the solver's, or invalid data.
    pub fn solve_from(
        &mut self,
        qp: &OcpQp,
        guess: &OcpGuess<'_>,
    ) -> Result<&OcpSolution, SolverError> {
        let t0 = Instant::now();
        if qp.dims != self.dims {
            return Err(SolverError::Structure(format!(
                "dimensions {:?}, solver built for {:?}",
                qp.dims, self.dims
            )));
        }
        qp.check()?;
        let (status, iterations) = self.run(qp, guess, t0);
        let OcpDims { horizon: n, nu, .. } = self.dims;
        // y = λ_lo − λ_hi per expression: ν as the last residuals left it
        // (every return of `run` follows them).
        let sol = &mut self.solution;
        sol.x.copy_from_slice(&self.x);
        sol.u.copy_from_slice(&self.u);
        sol.p.copy_from_slice(&self.p);
        let (rows, rest) = self.nu.split_at(self.rows.len());
        let (inputs, globals) = rest.split_at(n * nu);
        sol.y_g.iter_mut().for_each(|v| *v = 0.0);
        for (&row, &y) in self.rows.iter().zip(rows) {
            sol.y_g[row] = y;
        }
        sol.y_u.copy_from_slice(inputs);
        sol.y_p.copy_from_slice(globals);
        // As `qp.objective`, on the kernel's fixed-size blocks.
        let at = Iterate {
            x0: &qp.x0,
            x: &self.x,
            u: &self.u,
        };
        let globals = self.p.iter().zip(qp.w.iter().zip(&qp.pv));
        sol.objective = self.kernel.objective(at, &qp.qv, &qp.rv)
            + globals
                .map(|(p, (w, v))| 0.5 * w * p * p + v * p)
                .sum::<f64>();
        sol.status = status;
        sol.iterations = iterations;
        sol.solve_time = t0.elapsed();
        Ok(&self.solution)
    }

    fn run(&mut self, qp: &OcpQp, guess: &OcpGuess<'_>, t0: Instant) -> (SolveStatus, u32) {
        let d = self.dims;
        let (n, ng, np) = (d.horizon, d.ng, d.np);
        // Start: the guess's inputs and globals, the states rolled out.
        copy_or_zero(&mut self.u, guess.u);
        copy_or_zero(&mut self.p, guess.p);
        self.kernel.load(qp);
        self.kernel.rollout(&qp.x0, &qp.c, &self.u, &mut self.x);
        // The rows that take part (a finite bound), E's non-zeros on them,
        // and the globals some row uses (the others decouple).
        self.enz_j.clear();
        self.enz_v.clear();
        self.used.iter_mut().for_each(|u| *u = false);
        self.rows.clear();
        self.row_k.clear();
        self.sides.clear();
        for row in 0..n * ng {
            if row % ng == 0 {
                self.stage_rows[row / ng] = self.rows.len();
            }
            if !finite(qp.g_lo[row]) && !finite(qp.g_hi[row]) {
                continue;
            }
            self.enz_start[self.rows.len()] = self.enz_j.len();
            self.rows.push(row);
            self.row_k.push(row / ng);
            self.sides.push(Side::pair(qp.g_lo[row], qp.g_hi[row]));
            for j in 0..np {
                let v = qp.eg[row * np + j];
                if v != 0.0 {
                    self.enz_j.push(j);
                    self.enz_v.push(v);
                    self.used[j] = true;
                }
            }
        }
        // The expressions: those rows, the inputs, the globals.
        for (&l, &h) in qp
            .u_lo
            .iter()
            .zip(&qp.u_hi)
            .chain(qp.p_lo.iter().zip(&qp.p_hi))
        {
            self.sides.push(Side::pair(l, h));
        }
        let ne = self.sides.len();
        for v in [&mut self.e, &mut self.de, &mut self.nu, &mut self.sigma] {
            v.resize(ne, 0.0);
        }
        self.enz_start[self.rows.len()] = self.enz_j.len();
        self.stage_rows[n] = self.rows.len();
        self.used_list.clear();
        self.used_list.extend((0..np).filter(|&j| self.used[j]));
        for (a, &j) in self.used_list.iter().enumerate() {
            self.pos[j] = a;
        }
        self.expressions(qp);
        match self.method {
            OcpMethod::InteriorPoint => self.interior_point(qp, t0, self.settings.max_iter),
            OcpMethod::AugmentedLagrangian {
                rho,
                budget,
                far_guess,
                prediction,
            } => {
                let max_iter = self.settings.max_iter;
                let limits = (budget.min(max_iter), far_guess);
                let (status, steps) =
                    self.augmented_lagrangian(qp, guess, (rho, prediction), limits, t0);
                if status != SolveStatus::MaxIterations || steps >= max_iter {
                    return (status, steps);
                }
                self.expressions(qp);
                let (status, more) = self.interior_point(qp, t0, max_iter - steps);
                (status, steps + more)
            }
        }
    }

    /// Mehrotra's predictor–corrector from the rolled-out guess, the sides
    /// started at max(gap, 1) with unit multipliers.
    fn interior_point(&mut self, qp: &OcpQp, t0: Instant, max_iter: u32) -> (SolveStatus, u32) {
        self.finite_sides = 0;
        for (pair, &e) in self.sides.iter_mut().zip(&self.e) {
            for (d, sign) in pair.iter_mut().zip(SIGN).filter(|(d, _)| d.finite) {
                d.start(sign, e);
                self.finite_sides += 1;
            }
        }
        let sides = self.finite_sides;
        let eps = self.settings.eps_abs;
        let mut iters = 0u32;
        // The step the sides have yet to take (none before the first).
        let mut pending = 0.0;
        loop {
            self.expressions(qp);
            self.gradients(qp);
            // The residuals also take the sides' last step and leave Σ and
            // the multipliers for the next.
            let (primal, dual, scale, mu) = self.residuals(qp, pending);
            let eps_dual = eps + self.settings.eps_rel * scale;
            if primal <= eps && dual <= eps_dual && mu <= eps {
                return (SolveStatus::Solved, iters);
            }
            if iters >= max_iter {
                return (SolveStatus::MaxIterations, iters);
            }
            if let Some(limit) = self.settings.time_limit {
                if t0.elapsed() >= limit {
                    return (SolveStatus::MaxTime, iters);
                }
            }
            iters += 1;
            // The Riccati factorisation of the Hessian with the barrier
            // terms, and the responses to the global variables.
            if !self.factor_or_cap(qp, self.dims.horizon) {
                // Barrier terms of 1e12 and more can break the factor
                // down near the end even capped: close enough is
                // AlmostSolved.
                let close = primal <= 1e3 * eps && dual <= 1e3 * eps_dual && mu <= 1e3 * eps;
                let status = if close {
                    SolveStatus::AlmostSolved
                } else {
                    SolveStatus::NumericalError
                };
                return (status, iters);
            }
            // Predictor (affine: target 0), then the corrector with
            // Mehrotra's centring σ = (μ_aff/μ)³ and second-order term.
            let affine = self.direction(qp, 0.0, false);
            let alpha = affine.max.min(1.0);
            let mu_aff = mu * sides as f64 + alpha * (affine.b + alpha * affine.c);
            let sigma = if sides == 0 {
                0.0
            } else {
                (mu_aff / sides as f64 / mu.max(1e-300))
                    .clamp(0.0, 1.0)
                    .powi(3)
            };
            let step = self.direction(qp, sigma * mu, true);
            let mut alpha = (0.995 * step.max).min(1.0);
            // μ along the step is a quadratic, (A + αB + α²C)/m. Once the
            // primal and dual residuals have converged only μ is left to
            // reduce, and a step that would raise it is cut to its
            // minimiser (late in a degenerate solve dsᵀdλ = dxᵀH dx > 0
            // can outgrow the decrease and make the iteration cycle).
            // Before that, μ may rise while the residuals fall.
            let feasible = primal <= eps && dual <= eps_dual;
            let (b, c) = (step.b, step.c);
            if feasible && c > 0.0 && b < 0.0 && alpha * (b + alpha * c) > 0.0 {
                alpha = alpha.min(-b / (2.0 * c));
            }
            for (v, dv) in self.x.iter_mut().zip(&self.dx) {
                *v += alpha * dv;
            }
            for (v, dv) in self.u.iter_mut().zip(&self.du) {
                *v += alpha * dv;
            }
            for (v, dv) in self.p.iter_mut().zip(&self.dp) {
                *v += alpha * dv;
            }
            // The sides take the step in the next residuals' pass.
            pending = alpha;
        }
    }

    /// The augmented Lagrangian from the rolled-out guess and the guessed
    /// multipliers y (see [`OcpMethod::AugmentedLagrangian`]). With
    /// w = e − y/ρ per expression, the inner problem minimises
    /// φ = f + (ρ/2)·dist²(w, [lo, hi]); its gradient is ∇f − Jeᵀν with
    /// ν = ρ(Π(w) − w), and its Newton matrix adds Σ = ρ on the
    /// expressions outside their bounds. When the inner problem is solved
    /// (φ's gradient within the dual tolerance) y becomes ν. At y = ν the
    /// point is a KKT point (e = Π(e − ν/ρ) is complementarity in
    /// projection form), so the primal residual is |y − ν|/ρ with the
    /// dynamics' residuals.
    fn augmented_lagrangian(
        &mut self,
        qp: &OcpQp,
        guess: &OcpGuess<'_>,
        (rho0, prediction): (f64, f64),
        (max_steps, far_guess): (u32, f64),
        t0: Instant,
    ) -> (SolveStatus, u32) {
        let (n, _, nu, ng, np) = self.dims.sizes();
        let ne = self.sides.len();
        let nr = self.rows.len();
        self.y.clear();
        self.y.resize(ne, 0.0);
        if guess.y_g.len() == n * ng {
            for (y, &row) in self.y.iter_mut().zip(&self.rows) {
                *y = guess.y_g[row];
            }
        }
        if guess.y_u.len() == n * nu {
            self.y[nr..nr + n * nu].copy_from_slice(guess.y_u);
        }
        if guess.y_p.len() == np {
            self.y[nr + n * nu..].copy_from_slice(guess.y_p);
        }
        // The first Newton step is the primal–dual active-set step, taken
        // in full, when the guess has multipliers to predict from.
        let first_full =
            prediction > 0.0 && (guess.y_g.len() == n * ng || guess.y_u.len() == n * nu);
        let (eps, eps_rel) = (self.settings.eps_abs, self.settings.eps_rel);
        let mut rho = rho0;
        let mut iters = 0u32;
        // The first step of the backward recursion whose terms changed
        // since the last factor (None: the factor matches Σ), and whether
        // the responses to the globals on it are solved. The globals' own
        // Σ is not in the factor or the responses, only in the Schur
        // system that every Newton step forms.
        let mut stale = Some(n);
        let mut responses = false;
        let mut last_primal = f64::INFINITY;
        let mut updates = 0u32;
        // The iterate's expressions (run's, then moved with each step),
        // gradients (likewise) and dynamics residual (kept across a
        // multiplier update, which does not move the iterate).
        self.gradients(qp);
        let mut moved = true;
        let mut dynamics = 0.0;
        // Whether the multipliers are new since the last Newton step (the
        // guess's, or an update's): the next step predicts the active set.
        let mut fresh = prediction > 0.0;
        loop {
            if moved {
                let at = Iterate {
                    x0: &qp.x0,
                    x: &self.x,
                    u: &self.u,
                };
                dynamics = self.kernel.dynamics_residual(at, &qp.c, &mut self.rdyn);
            }
            let mut primal = dynamics;
            let mut scale = 1.0f64;
            let inv = 1.0 / rho;
            for t in 0..ne {
                let w = self.e[t] - self.y[t] * inv;
                let [lo, hi] = &self.sides[t];
                let (nu_t, sigma) = if lo.finite && w < lo.bound {
                    (rho * (lo.bound - w), rho)
                } else if hi.finite && w > hi.bound {
                    (rho * (hi.bound - w), rho)
                } else {
                    (0.0, 0.0)
                };
                if sigma != self.sigma[t] {
                    // A row of block k is on x_{k+1}: step k + 1's term;
                    // an input's is its stage's; a global's is no step's.
                    stale = stale.max(self.factor_step(t));
                }
                self.sigma[t] = sigma;
                self.nu[t] = nu_t;
                primal = primal.max((self.y[t] - nu_t).abs() * inv);
                scale = scale.max(nu_t.abs());
            }
            let (dual, scale) = self.stationarity(qp, scale);
            let eps_dual = eps + eps_rel * scale;
            if primal <= eps && dual <= eps_dual {
                return (SolveStatus::Solved, iters);
            }
            if iters == 0 && updates == 0 && primal > far_guess {
                // Too far for semismooth Newton: the interior point's.
                return (SolveStatus::MaxIterations, 0);
            }
            if let Some(limit) = self.settings.time_limit {
                if t0.elapsed() >= limit {
                    return (SolveStatus::MaxTime, iters);
                }
            }
            if dual <= eps_dual {
                // The inner problem is solved: y ← ν, and ρ tenfold when
                // the last update reduced the primal residual less than
                // fourfold. Rounding bounds what the updates can reach.
                updates += 1;
                if updates > 200 {
                    let close = primal <= 1e3 * eps;
                    let status = if close {
                        SolveStatus::AlmostSolved
                    } else {
                        SolveStatus::NumericalError
                    };
                    return (status, iters);
                }
                if primal > 0.25 * last_primal && rho < 1e10 {
                    rho *= 10.0;
                }
                last_primal = primal;
                self.y.copy_from_slice(&self.nu[..ne]);
                moved = false;
                fresh = prediction > 0.0;
                continue;
            }
            if iters >= max_steps {
                return (SolveStatus::MaxIterations, iters);
            }
            iters += 1;
            let predicted = fresh && self.predict_active(qp, rho, prediction, &mut stale);
            fresh = false;
            if let Some(from) = stale {
                if !self.factor_or_cap(qp, from) {
                    return (SolveStatus::NumericalError, iters);
                }
                stale = None;
                responses = false;
            }
            self.newton(qp, !responses);
            responses = true;
            // The first step from predicted multipliers is taken in full.
            let alpha = self.exact_step(qp, rho, predicted, iters == 1 && first_full);
            if alpha == 0.0 {
                // The prediction gave no descent: the iterate stays, and
                // the next step is semismooth Newton's.
                moved = false;
                continue;
            }
            for (v, dv) in self.x.iter_mut().zip(&self.dx) {
                *v += alpha * dv;
            }
            for (v, dv) in self.u.iter_mut().zip(&self.du) {
                *v += alpha * dv;
            }
            for (v, dv) in self.p.iter_mut().zip(&self.dp) {
                *v += alpha * dv;
            }
            // e and ∇f move with the step: e + α de, ∇f + α H dz (the
            // line search left H dz in hx, hu).
            for (v, dv) in self.e.iter_mut().zip(&self.de) {
                *v += alpha * dv;
            }
            for (g, h) in self.gx.iter_mut().zip(&self.hx) {
                *g += alpha * h;
            }
            for (g, h) in self.gu.iter_mut().zip(&self.hu) {
                *g += alpha * h;
            }
            for ((g, w), dp) in self.gp.iter_mut().zip(&qp.w).zip(&self.dp) {
                *g += alpha * w * dp;
            }
            moved = true;
        }
    }

    /// The first step of the backward recursion whose terms expression `t`
    /// enters: a row of block k is on x_{k+1}, step k + 1's; an input's is
    /// its stage's; a global's is no step's (the Schur system has it).
    fn factor_step(&self, t: usize) -> Option<usize> {
        let (nr, nu) = (self.rows.len(), self.dims.nu);
        if t < nr {
            Some(self.row_k[t] + 1)
        } else {
            (t < nr + self.dims.horizon * nu).then(|| (t - nr) / nu)
        }
    }

    /// The primal–dual active-set prediction ([`OcpMethod::AugmentedLagrangian`]):
    /// each expression inside its bounds whose multiplier y outweighs its
    /// gap g (y > c·g on the lower side, −y > c·g on the upper) enters the
    /// Newton system as active, Σ = ρ and ν = ρ(bound − w), the penalty's
    /// quadratic continued inside the bound; the linear terms are formed
    /// again and `stale` raised to the steps it changes. Whether any did.
    fn predict_active(&mut self, qp: &OcpQp, rho: f64, c: f64, stale: &mut Option<usize>) -> bool {
        let inv = 1.0 / rho;
        let mut any = false;
        for t in 0..self.sides.len() {
            if self.sigma[t] != 0.0 {
                continue;
            }
            let (e, y) = (self.e[t], self.y[t]);
            let [lo, hi] = &self.sides[t];
            let bound = if lo.finite && y > c * (e - lo.bound) {
                lo.bound
            } else if hi.finite && -y > c * (hi.bound - e) {
                hi.bound
            } else {
                continue;
            };
            self.sigma[t] = rho;
            self.nu[t] = rho * (bound - (e - y * inv));
            *stale = (*stale).max(self.factor_step(t));
            any = true;
        }
        if any {
            self.lagrangian_gradient(qp);
        }
        any
    }

    /// The step α > 0 along the Newton step, which also leaves H dz in
    /// (hx, hu): φ'(α) = a + bα + ρ Σ de·(v − Π(v)), v = w + α de, is
    /// piecewise linear and non-decreasing, with a = ∇fᵀdz and
    /// b = dzᵀH dz. The full step (semismooth Newton's) when φ'(1) ≤ 0 or
    /// φ decreases enough along it (Armijo, 1e-4); else the exact
    /// minimiser, the root of φ' found by walking the breakpoints in
    /// (0, 1). A `predicted` step (not semismooth Newton's, so perhaps no
    /// descent) with φ'(0) ≥ 0 is 0. A `full` step (the first from
    /// predicted multipliers, [`OcpMethod::AugmentedLagrangian`]) is
    /// otherwise 1 whatever φ does along it.
    fn exact_step(&mut self, qp: &OcpQp, rho: f64, predicted: bool, full: bool) -> f64 {
        let at = Iterate {
            x0: &self.zero_x0,
            x: &self.dx,
            u: &self.du,
        };
        self.kernel
            .gradients(at, &self.zero_qv, &self.zero_rv, &mut self.hx, &mut self.hu);
        let mut a = dot(&self.gx, &self.dx) + dot(&self.gu, &self.du) + dot(&self.gp, &self.dp);
        let mut b = dot(&self.hx, &self.dx) + dot(&self.hu, &self.du);
        for j in 0..self.dp.len() {
            b += qp.w[j] * self.dp[j] * self.dp[j];
        }
        let inv = 1.0 / rho;
        // φ'(1); φ'(0) and φ(1) − φ(0) (the penalty's parts).
        let (mut d1, mut d0, mut rise) = (a + b, a, a + 0.5 * b);
        for t in 0..self.sides.len() {
            let de = self.de[t];
            if de == 0.0 {
                continue;
            }
            let w = self.e[t] - self.y[t] * inv;
            let [lo, hi] = &self.sides[t];
            let outside = |v: f64| {
                if lo.finite && v < lo.bound {
                    v - lo.bound
                } else if hi.finite && v > hi.bound {
                    v - hi.bound
                } else {
                    0.0
                }
            };
            let (r0, r1) = (outside(w), outside(w + de));
            d1 += rho * de * r1;
            d0 += rho * de * r0;
            rise += 0.5 * rho * (r1 * r1 - r0 * r0);
        }
        // The full step when it decreases φ enough (Armijo): semismooth
        // Newton's step, which can change many rows of the active set at
        // once; the exact minimiser along the step only when it does not.
        if predicted && d0 >= 0.0 {
            return 0.0;
        }
        if full || d1 <= 0.0 || rise <= 1e-4 * d0 {
            return 1.0;
        }
        self.breaks.clear();
        for t in 0..self.sides.len() {
            let de = self.de[t];
            let w = self.e[t] - self.y[t] * inv;
            let [lo, hi] = &self.sides[t];
            let below = lo.finite && (w < lo.bound || (w == lo.bound && de < 0.0));
            let above = hi.finite && (w > hi.bound || (w == hi.bound && de > 0.0));
            if below {
                a += rho * de * (w - lo.bound);
            } else if above {
                a += rho * de * (w - hi.bound);
            }
            if de == 0.0 {
                continue;
            }
            let weight = rho * de * de;
            if below || above {
                b += weight;
            }
            // Crossing a bound: into the box (−) or out of it (+).
            for (side, out_if_rising) in [(lo, false), (hi, true)] {
                if side.finite {
                    let at = (side.bound - w) / de;
                    if at > 0.0 && at < 1.0 {
                        let rising = de > 0.0;
                        let sign = if rising == out_if_rising { 1.0 } else { -1.0 };
                        self.breaks.push((at, sign * weight));
                    }
                }
            }
        }
        // With no breakpoint before 1, or no descent at 0, φ' > 0 at 1 is
        // rounding: the step is the exact minimiser of its piece.
        if self.breaks.is_empty() || a >= 0.0 {
            return 1.0;
        }
        self.breaks.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        // Walk: φ' = a + b(α − from) on the current piece.
        let mut from = 0.0;
        for &(at, delta) in &self.breaks {
            let end = a + b * (at - from);
            if end >= 0.0 {
                break;
            }
            a = end;
            b += delta;
            from = at;
        }
        if b > 0.0 {
            (from - a / b).clamp(f64::MIN_POSITIVE, 1.0)
        } else {
            1.0
        }
    }

    /// e = (rows, inputs, globals) at the iterate.
    fn expressions(&mut self, qp: &OcpQp) {
        let nx = self.dims.nx;
        let nr = self.rows.len();
        for (a, (&row, &k)) in self.rows.iter().zip(&self.row_k).enumerate() {
            let xk = &self.x[k * nx..(k + 1) * nx];
            let mut v = dot(&qp.cg[row * nx..(row + 1) * nx], xk);
            for t in self.enz_start[a]..self.enz_start[a + 1] {
                v += self.enz_v[t] * self.p[self.enz_j[t]];
            }
            self.e[a] = v;
        }
        let (inputs, globals) = self.e[nr..].split_at_mut(self.u.len());
        inputs.copy_from_slice(&self.u);
        globals.copy_from_slice(&self.p);
    }

    /// ∇f at the iterate, in gx, gu, gp.
    fn gradients(&mut self, qp: &OcpQp) {
        let at = Iterate {
            x0: &qp.x0,
            x: &self.x,
            u: &self.u,
        };
        self.kernel
            .gradients(at, &qp.qv, &qp.rv, &mut self.gx, &mut self.gu);
        for j in 0..self.dims.np {
            self.gp[j] = qp.w[j] * self.p[j] + qp.pv[j];
        }
    }

    /// The largest primal (dynamics, bounds) and dual (stationarity)
    /// residuals, with the costate from the states' stationarity, the
    /// scale the dual one is relative to (gradients and multipliers), and
    /// μ. On the way the sides first take the last iteration's `step`
    /// (slacks and multipliers kept above 1e-300); then each side's
    /// residual, and ν = λ_lo − λ_hi and Σ = Σ λ/s per expression, are set.
    fn residuals(&mut self, qp: &OcpQp, step: f64) -> (f64, f64, f64, f64) {
        let at = Iterate {
            x0: &qp.x0,
            x: &self.x,
            u: &self.u,
        };
        let mut primal = self.kernel.dynamics_residual(at, &qp.c, &mut self.rdyn);
        let (mut scale, mut complementarity) = (1.0f64, 0.0);
        for (t, pair) in self.sides.iter_mut().enumerate() {
            let (mut nu, mut sigma) = (0.0, 0.0);
            for (d, sign) in pair.iter_mut().zip(SIGN) {
                if d.finite {
                    d.s = (d.s + step * d.ds).max(1e-300);
                    d.l = (d.l + step * d.dl).max(1e-300);
                    d.r = sign * (self.e[t] - d.bound) - d.s;
                    primal = primal.max(d.r.abs());
                }
                nu += sign * d.l;
                sigma += d.l / d.s;
                complementarity += d.s * d.l;
            }
            self.nu[t] = nu;
            self.sigma[t] = sigma;
            scale = scale.max(nu.abs());
        }
        let mu = if self.finite_sides == 0 {
            0.0
        } else {
            complementarity / self.finite_sides as f64
        };
        let (dual, scale) = self.stationarity(qp, scale);
        (primal, dual, scale, mu)
    }

    /// The dual residual with ν as `self.nu` holds it, and `scale` raised
    /// to the gradients of the inputs and globals. Stationarity:
    /// ∇f − Jeᵀν + the dynamics' terms; with the costate π_N = ∂/∂x_N,
    /// π_k = ∂/∂x_k + A_kᵀ π_{k+1} the states' rows hold exactly, the
    /// inputs' and the globals' are the residual.
    fn stationarity(&mut self, qp: &OcpQp, mut scale: f64) -> (f64, f64) {
        for v in self.gu.iter().chain(&self.gp) {
            scale = scale.max(v.abs());
        }
        self.lagrangian_gradient(qp);
        let lx = &self.gcols[..self.x.len()];
        let mut dual = self.kernel.dual_residual(lx, &self.lu);
        for &v in &self.lp {
            dual = dual.max(v.abs());
        }
        (dual, scale)
    }

    /// (lx, lu, lp) = ∇f − Jeᵀ ν, lx in column 0 of `gcols`.
    fn lagrangian_gradient(&mut self, qp: &OcpQp) {
        let nx = self.dims.nx;
        let lx = &mut self.gcols[..self.gx.len()];
        lx.copy_from_slice(&self.gx);
        self.lu.copy_from_slice(&self.gu);
        self.lp.copy_from_slice(&self.gp);
        let (rows, rest) = self.nu.split_at(self.rows.len());
        let (inputs, globals) = rest.split_at(self.lu.len());
        for (a, ((&row, &k), &v)) in self.rows.iter().zip(&self.row_k).zip(rows).enumerate() {
            if v == 0.0 {
                continue;
            }
            for i in 0..nx {
                lx[k * nx + i] -= v * qp.cg[row * nx + i];
            }
            for t in self.enz_start[a]..self.enz_start[a + 1] {
                self.lp[self.enz_j[t]] -= v * self.enz_v[t];
            }
        }
        for (l, v) in self.lu.iter_mut().zip(inputs) {
            *l -= v;
        }
        for (l, v) in self.lp.iter_mut().zip(globals) {
            *l -= v;
        }
    }

    /// [`Self::factor`]; on a breakdown the barrier terms are capped (at
    /// 1e12, then 1e10 and 1e8) and the factor tried again. Late in a
    /// degenerate solve λ/s reaches 1e17 on the active sides, and P's
    /// stiff directions cancel its soft ones to rounding noise (a negative
    /// pivot); the capped matrix gives an inexact Newton step, which the
    /// exact residuals and step rules still drive to the tolerance. Ticks
    /// that factor at once are untouched. False if every cap fails.
    fn factor_or_cap(&mut self, qp: &OcpQp, from: usize) -> bool {
        if self.factor(qp, from) {
            return true;
        }
        // A breakdown leaves the steps after it redone: the retries redo
        // all of them.
        let all = self.dims.horizon;
        for cap in [1e12, 1e10, 1e8] {
            self.sigma.iter_mut().for_each(|s| *s = s.min(cap));
            if self.factor(qp, all) {
                return true;
            }
        }
        false
    }

    /// Riccati factorisation with the barrier Hessian, and the coupling
    /// of the states to the global variables; false on a breakdown.
    fn factor(&mut self, qp: &OcpQp, from: usize) -> bool {
        let (n, nx, nu, ..) = self.dims.sizes();
        let nr = self.rows.len();
        let barrier = Barrier {
            rows: &self.rows,
            stage_rows: &self.stage_rows,
            sigma: &self.sigma[..nr],
            cg: &qp.cg,
            sigma_u: &self.sigma[nr..nr + n * nu],
        };
        if !self.kernel.factor(&barrier, from) {
            return false;
        }
        // The coupling G = Cᵀ Σ E of the states and the used globals, from
        // E's non-zeros (rows of block k are on the state at block k).
        let m = n * nx;
        let nq = self.used_list.len();
        self.gcols[m..(nq + 1) * m]
            .iter_mut()
            .for_each(|v| *v = 0.0);
        self.coupled = false;
        for (a, (&row, &k)) in self.rows.iter().zip(&self.row_k).enumerate() {
            let sg = self.sigma[a];
            if sg == 0.0 {
                continue;
            }
            for t in self.enz_start[a]..self.enz_start[a + 1] {
                self.coupled = true;
                let (col, v) = (self.pos[self.enz_j[t]] + 1, self.enz_v[t]);
                for i in 0..nx {
                    self.gcols[col * m + k * nx + i] += qp.cg[row * nx + i] * sg * v;
                }
            }
        }
        true
    }

    /// The Newton direction for complementarity target `target` (σμ), with
    /// the second-order term of the last predictor when `corrector`, and
    /// the longest step it can take.
    fn direction(&mut self, qp: &OcpQp, target: f64, corrector: bool) -> Step {
        // ν per expression: (τ − λ r)/s of the lower side minus the upper's.
        let second = if corrector { 1.0 } else { 0.0 };
        for (v, pair) in self.nu.iter_mut().zip(&self.sides) {
            *v = 0.0;
            for (d, sign) in pair.iter().zip(SIGN) {
                if d.finite {
                    let tau = target - second * (d.ds * d.dl);
                    *v += sign * ((tau - d.l * d.r) / d.s);
                }
            }
        }
        // The LQ problem's linear terms ∇f − Jeᵀν.
        self.lagrangian_gradient(qp);
        self.newton(qp, !corrector);
        // ds and dλ per side, the longest step keeping every slack and
        // multiplier positive, and the terms of μ along the step.
        let mut step = Step {
            max: f64::INFINITY,
            b: 0.0,
            c: 0.0,
        };
        for (&de, pair) in self.de.iter().zip(&mut self.sides) {
            for (d, sign) in pair.iter_mut().zip(SIGN) {
                if !d.finite {
                    continue;
                }
                let tau = target - second * (d.ds * d.dl);
                d.ds = sign * de + d.r;
                d.dl = (tau - d.l * d.ds) / d.s - d.l;
                // (A compare, not f64::min's NaN-aware sequence.)
                if d.ds < 0.0 {
                    let ratio = -d.s / d.ds;
                    if ratio < step.max {
                        step.max = ratio;
                    }
                }
                if d.dl < 0.0 {
                    let ratio = -d.l / d.dl;
                    if ratio < step.max {
                        step.max = ratio;
                    }
                }
                step.b += d.s * d.dl + d.l * d.ds;
                step.c += d.ds * d.dl;
            }
        }
        step
    }

    /// The Newton step (dx, du, dp) of the LQ problem with the factor's
    /// Σ and the linear terms ∇f − Jeᵀν ([`Self::lagrangian_gradient`]), the
    /// dynamics residuals as offsets, and de = Je (dx, du, dp). With
    /// `responses` the responses Z to a unit change of each used global
    /// are solved in the same passes (needed once per factor).
    fn newton(&mut self, qp: &OcpQp, responses: bool) {
        let (n, nx, nu, _, np) = self.dims.sizes();
        // The Newton step's solve, with the dynamics residuals as
        // offsets, and with the predictor the responses Z to a unit change
        // of each used global variable in the same passes (the corrector's
        // Σ is the same: it keeps them).
        let m = n * nx;
        let nq = self.used_list.len();
        let solve_responses = responses && self.coupled;
        let columns = Columns {
            columns: if solve_responses { nq + 1 } else { 1 },
            gx: &self.gcols,
            gu0: &self.lu,
            off0: Some(&self.rdyn),
        };
        self.kernel
            .solve(&columns, &mut self.xcols, &mut self.ucols);
        if responses && !self.coupled {
            // G = 0: the responses are zero.
            self.xcols[m..(nq + 1) * m]
                .iter_mut()
                .for_each(|v| *v = 0.0);
            self.ucols[n * nu..(nq + 1) * n * nu]
                .iter_mut()
                .for_each(|v| *v = 0.0);
        }
        let (mut dx, mut du) = (std::mem::take(&mut self.dx), std::mem::take(&mut self.du));
        dx.copy_from_slice(&self.xcols[..m]);
        du.copy_from_slice(&self.ucols[..n * nu]);
        // The Schur system over the used globals,
        // (W + Σ_p + Σ EᵀΣE + Gᵀ Z) dp = −l_p − Gᵀ dx₀; the unused ones
        // decouple: dp_j = −l_j / (w_j + Σ_j).
        let ne0 = self.e.len() - np;
        for j in 0..np {
            if !self.used[j] {
                self.dp[j] = -self.lp[j] / (qp.w[j] + self.sigma[ne0 + j]);
            }
        }
        for a in 0..nq {
            let ja = self.used_list[a];
            let ga = &self.gcols[(a + 1) * m..(a + 2) * m];
            for b in 0..nq {
                let mut v = dot(ga, &self.xcols[(b + 1) * m..(b + 2) * m]);
                if a == b {
                    v += qp.w[ja] + self.sigma[ne0 + ja];
                }
                self.schur[a * nq + b] = v;
            }
            self.rhs_q[a] = -self.lp[ja] - dot(ga, &dx);
        }
        // Σ EᵀΣE from the rows' non-zeros.
        for a in 0..self.rows.len() {
            let sg = self.sigma[a];
            if sg == 0.0 {
                continue;
            }
            let (t0, t1) = (self.enz_start[a], self.enz_start[a + 1]);
            for ta in t0..t1 {
                for tb in t0..t1 {
                    let (a, b) = (self.pos[self.enz_j[ta]], self.pos[self.enz_j[tb]]);
                    self.schur[a * nq + b] += self.enz_v[ta] * sg * self.enz_v[tb];
                }
            }
        }
        if nq > 0 {
            let sq = &mut self.schur[..nq * nq];
            symmetrize(sq, nq);
            // Positive definite by construction (w > 0); a breakdown
            // leaves the right-hand side, and the step length guards.
            if cholesky(sq, nq) {
                chol_solve(sq, nq, &mut self.rhs_q[..nq]);
            }
            for a in 0..nq {
                self.dp[self.used_list[a]] = self.rhs_q[a];
            }
        }
        let mu = n * nu;
        for a in 0..nq {
            let dpj = self.dp[self.used_list[a]];
            let zx = &self.xcols[(a + 1) * m..(a + 2) * m];
            let zu = &self.ucols[(a + 1) * mu..(a + 2) * mu];
            for (v, z) in dx.iter_mut().zip(zx) {
                *v += dpj * z;
            }
            for (v, z) in du.iter_mut().zip(zu) {
                *v += dpj * z;
            }
        }
        // de = Je (dx, du, dp); then ds and dλ per side.
        let nr = self.rows.len();
        for (a, (&row, &k)) in self.rows.iter().zip(&self.row_k).enumerate() {
            let mut v = dot(&qp.cg[row * nx..(row + 1) * nx], &dx[k * nx..(k + 1) * nx]);
            for t in self.enz_start[a]..self.enz_start[a + 1] {
                v += self.enz_v[t] * self.dp[self.enz_j[t]];
            }
            self.de[a] = v;
        }
        let (inputs, globals) = self.de[nr..].split_at_mut(du.len());
        inputs.copy_from_slice(&du);
        globals.copy_from_slice(&self.dp);
        (self.dx, self.du) = (dx, du);
    }
}

/// What a direction allows: the longest step keeping the slacks and
/// multipliers positive (∞ when nothing limits it), and μ along the step
/// as `(A + α b + α² c)/m`.
struct Step {
    max: f64,
    b: f64,
    c: f64,
}

/// The lower (sign 1) and the upper (sign −1) side of an expression.
const SIGN: [f64; 2] = [1.0, -1.0];

/// One side of an expression's bounds: the bound, whether it is finite,
/// the slack s = sign·(e − bound) at a solution, its multiplier λ, their
/// steps, and the primal residual sign·(e − bound) − s at the iterate.
/// Where the bound is infinite s stays 1 and λ, the steps and the residual
/// 0 (the loops skip it), so the side adds nothing to Σ, ν, μ or the step
/// length.
#[derive(Debug, Clone, Copy, Default)]
struct Side {
    bound: f64,
    finite: bool,
    s: f64,
    l: f64,
    ds: f64,
    dl: f64,
    r: f64,
}

impl Side {
    /// The lower and upper side of the bounds `lo`, `hi`, at rest.
    fn pair(lo: f64, hi: f64) -> [Self; 2] {
        [lo, hi].map(|bound| Self {
            bound,
            finite: finite(bound),
            s: 1.0,
            ..Self::default()
        })
    }

    /// Started (`sign` as [`SIGN`]) for its expression at `e`: slack
    /// max(gap, 1), multiplier 1.
    fn start(&mut self, sign: f64, e: f64) {
        self.s = (sign * (e - self.bound)).max(1.0);
        self.l = 1.0;
    }
}

/// `dst` ← `src` when the lengths match, else zeros.
fn copy_or_zero(dst: &mut [f64], src: &[f64]) {
    if src.len() == dst.len() {
        dst.copy_from_slice(src);
    } else {
        dst.iter_mut().for_each(|v| *v = 0.0);
    }
}

fn finite(b: f64) -> bool {
    b.abs() < crate::INFINITY_BOUND
}

#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// xᵀ M x for the n × n row-major block at the start of `m` (n = x.len()).
#[inline(always)]
fn quad(m: &[f64], x: &[f64]) -> f64 {
    let n = x.len();
    (0..n).map(|i| x[i] * dot(&m[i * n..(i + 1) * n], x)).sum()
}

#[inline(always)]
fn symmetrize(m: &mut [f64], n: usize) {
    for i in 0..n {
        for j in i + 1..n {
            let v = 0.5 * (m[i * n + j] + m[j * n + i]);
            m[i * n + j] = v;
            m[j * n + i] = v;
        }
    }
}

/// In-place Cholesky of the n × n row-major `m` (lower factor, upper part
/// left as it was); false when not positive definite.
#[inline(always)]
fn cholesky(m: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = m[j * n + j];
        for k in 0..j {
            d -= m[j * n + k] * m[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        m[j * n + j] = d;
        for i in j + 1..n {
            let mut v = m[i * n + j];
            for k in 0..j {
                v -= m[i * n + k] * m[j * n + k];
            }
            m[i * n + j] = v / d;
        }
    }
    true
}

/// Solves L Lᵀ x = b in place with the factor of [`cholesky`].
#[inline(always)]
fn chol_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i * n + k] * b[k];
        }
        b[i] = v / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = b[i];
        for k in i + 1..n {
            v -= l[k * n + i] * b[k];
        }
        b[i] = v / l[i * n + i];
    }
}
