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

use crate::stages::{Barrier, Kernel, MAX_STAGE, Rhs};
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
            if let Some(index) = v.iter().position(|x| x.is_nan()) {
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

/// The interior-point solver with its workspace, sized once for its
/// [`OcpDims`]: a solve allocates nothing.
#[derive(Debug, Clone)]
pub struct RiccatiQp {
    dims: OcpDims,
    settings: QpSettings,
    /// Constraint expressions e (rows, inputs, globals: ne of them), their
    /// slacks and multipliers per side (a side with an infinite bound has
    /// s = 1, λ = 0 and takes no part).
    e: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    s_lo: Vec<f64>,
    s_hi: Vec<f64>,
    l_lo: Vec<f64>,
    l_hi: Vec<f64>,
    ds_lo: Vec<f64>,
    ds_hi: Vec<f64>,
    dl_lo: Vec<f64>,
    dl_hi: Vec<f64>,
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
    costate: Vec<f64>,
    /// The stage blocks and the Riccati factors, fixed-size.
    kernel: Kernel,
    /// Homogeneous responses to each used global variable: dx and du per
    /// global (np · N · nx, np · N · nu), the coupling G = Cᵀ Σ E per stage
    /// (N · nx · np), the Schur complement (np × np) and its factor.
    zx: Vec<f64>,
    zu: Vec<f64>,
    gcoup: Vec<f64>,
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
    /// The expressions with a finite bound (the others take no part), and
    /// those with a finite lower and a finite upper bound: the loops over
    /// one side run without a branch.
    live: Vec<usize>,
    side_lo: Vec<usize>,
    side_hi: Vec<usize>,
    /// The rows that take part, ascending, with their stage, and per stage
    /// `k` its rows at `rows[stage_rows[k]..stage_rows[k + 1]]` (an MPC
    /// reserves obstacle slots it does not fill: those rows cost nothing).
    rows: Vec<usize>,
    row_k: Vec<usize>,
    stage_rows: Vec<usize>,
    /// The linear terms of one LQ solve (∇f − Jeᵀν), the column of one
    /// homogeneous solve, zero inputs' terms.
    lx: Vec<f64>,
    lu: Vec<f64>,
    lp: Vec<f64>,
    colx: Vec<f64>,
    zero_u: Vec<f64>,
    /// Scratch of the rollout (nx).
    t1: Vec<f64>,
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
        for (field, v, lo) in [("horizon", n, 1), ("nx", nx, 1), ("nu", nu, 1)] {
            if v < lo || (field != "horizon" && v > MAX_STAGE) {
                return Err(SolverError::Dimension {
                    field,
                    expected: if v < lo { lo } else { MAX_STAGE },
                    got: v,
                });
            }
        }
        let ne = n * ng + n * nu + np;
        let z = |len: usize| vec![0.0; len];
        Ok(Self {
            dims,
            settings,
            e: z(ne),
            lo: z(ne),
            hi: z(ne),
            s_lo: z(ne),
            s_hi: z(ne),
            l_lo: z(ne),
            l_hi: z(ne),
            ds_lo: z(ne),
            ds_hi: z(ne),
            dl_lo: z(ne),
            dl_hi: z(ne),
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
            costate: z((n + 1) * nx),
            kernel: Kernel::new(n, nx, nu),
            zx: z(np * n * nx),
            zu: z(np * n * nu),
            gcoup: z(n * nx * np),
            schur: z(np * np),
            used: vec![false; np],
            used_list: Vec::with_capacity(np),
            enz_start: vec![0; n * ng + 1],
            enz_j: Vec::with_capacity(n * ng * np),
            enz_v: Vec::with_capacity(n * ng * np),
            pos: vec![0; np],
            rhs_q: vec![0.0; np],
            live: Vec::with_capacity(ne),
            side_lo: Vec::with_capacity(ne),
            side_hi: Vec::with_capacity(ne),
            rows: Vec::with_capacity(n * ng),
            row_k: Vec::with_capacity(n * ng),
            stage_rows: vec![0; n + 1],
            lx: z(n * nx),
            lu: z(n * nu),
            lp: z(np),
            colx: z(n * nx),
            zero_u: z(n * nu),
            t1: z(nx),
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

    /// Solves `qp` from the guess `(u, p)` (the states follow by rollout;
    /// `None`, or a part of the wrong length: zeros). An iteration or time limit returns the last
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
        let t0 = Instant::now();
        if qp.dims != self.dims {
            return Err(SolverError::Structure(format!(
                "dimensions {:?}, solver built for {:?}",
                qp.dims, self.dims
            )));
        }
        qp.check()?;
        let (status, iterations) = self.run(qp, guess, t0);
        let OcpDims {
            horizon: n, nu, ng, ..
        } = self.dims;
        let sol = &mut self.solution;
        sol.x.copy_from_slice(&self.x);
        sol.u.copy_from_slice(&self.u);
        sol.p.copy_from_slice(&self.p);
        let y = |i: usize| self.l_lo[i] - self.l_hi[i];
        for i in 0..n * ng {
            sol.y_g[i] = y(i);
        }
        for i in 0..n * nu {
            sol.y_u[i] = y(n * ng + i);
        }
        for j in 0..self.dims.np {
            sol.y_p[j] = y(n * ng + n * nu + j);
        }
        sol.objective = qp.objective(&self.x, &self.u, &self.p);
        sol.status = status;
        sol.iterations = iterations;
        sol.solve_time = t0.elapsed();
        Ok(&self.solution)
    }

    fn run(
        &mut self,
        qp: &OcpQp,
        guess: Option<(&[f64], &[f64])>,
        t0: Instant,
    ) -> (SolveStatus, u32) {
        let d = self.dims;
        let (n, nu, ng, np) = (d.horizon, d.nu, d.ng, d.np);
        // Start: the guess's inputs and globals, the states rolled out.
        match guess {
            Some((u, _)) if u.len() == n * nu => self.u.copy_from_slice(u),
            _ => self.u.iter_mut().for_each(|v| *v = 0.0),
        }
        match guess {
            Some((_, p)) if p.len() == np => self.p.copy_from_slice(p),
            _ => self.p.iter_mut().for_each(|v| *v = 0.0),
        }
        self.rollout(qp);
        self.kernel.load(qp);
        // Bounds of every expression, and a centred start of the slacks.
        for k in 0..n * ng {
            self.lo[k] = qp.g_lo[k];
            self.hi[k] = qp.g_hi[k];
        }
        for k in 0..n * nu {
            self.lo[n * ng + k] = qp.u_lo[k];
            self.hi[n * ng + k] = qp.u_hi[k];
        }
        for j in 0..np {
            self.lo[n * ng + n * nu + j] = qp.p_lo[j];
            self.hi[n * ng + n * nu + j] = qp.p_hi[j];
        }
        // E's non-zeros on the rows that take part, and the globals some
        // row uses (the others decouple).
        self.enz_j.clear();
        self.enz_v.clear();
        self.used.iter_mut().for_each(|u| *u = false);
        self.rows.clear();
        self.row_k.clear();
        for row in 0..n * ng {
            self.enz_start[row] = self.enz_j.len();
            if row % ng == 0 {
                self.stage_rows[row / ng] = self.rows.len();
            }
            if self.free_row(row) {
                continue;
            }
            self.rows.push(row);
            self.row_k.push(row / ng);
            for j in 0..np {
                let v = qp.eg[row * np + j];
                if v != 0.0 {
                    self.enz_j.push(j);
                    self.enz_v.push(v);
                    self.used[j] = true;
                }
            }
        }
        self.enz_start[n * ng] = self.enz_j.len();
        self.stage_rows[n] = self.rows.len();
        self.used_list.clear();
        self.used_list.extend((0..np).filter(|&j| self.used[j]));
        for (a, &j) in self.used_list.iter().enumerate() {
            self.pos[j] = a;
        }
        self.expressions(qp);
        let mut sides = 0usize;
        self.live.clear();
        self.side_lo.clear();
        self.side_hi.clear();
        self.sigma.iter_mut().for_each(|v| *v = 0.0);
        self.nu.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..self.e.len() {
            let (lo, hi) = (finite(self.lo[i]), finite(self.hi[i]));
            if lo || hi {
                self.live.push(i);
            }
            if lo {
                self.side_lo.push(i);
            }
            if hi {
                self.side_hi.push(i);
            }
            self.s_lo[i] = if lo {
                (self.e[i] - self.lo[i]).max(1.0)
            } else {
                1.0
            };
            self.s_hi[i] = if hi {
                (self.hi[i] - self.e[i]).max(1.0)
            } else {
                1.0
            };
            self.l_lo[i] = if lo { 1.0 } else { 0.0 };
            self.l_hi[i] = if hi { 1.0 } else { 0.0 };
            sides += usize::from(lo) + usize::from(hi);
        }
        let eps = self.settings.eps_abs;
        let mut iters = 0u32;
        loop {
            self.expressions(qp);
            self.gradients(qp);
            let mu = if sides == 0 {
                0.0
            } else {
                self.live
                    .iter()
                    .map(|&i| self.s_lo[i] * self.l_lo[i] + self.s_hi[i] * self.l_hi[i])
                    .sum::<f64>()
                    / sides as f64
            };
            let (primal, dual, scale) = self.residuals(qp);
            let eps_dual = eps + self.settings.eps_rel * scale;
            if primal <= eps && dual <= eps_dual && mu <= eps {
                return (SolveStatus::Solved, iters);
            }
            if iters >= self.settings.max_iter {
                return (SolveStatus::MaxIterations, iters);
            }
            if let Some(limit) = self.settings.time_limit {
                if t0.elapsed() >= limit {
                    return (SolveStatus::MaxTime, iters);
                }
            }
            iters += 1;
            // Σ per expression, then the Riccati factorisation of the
            // Hessian with the barrier terms, and the responses to the
            // global variables.
            for t in 0..self.live.len() {
                let i = self.live[t];
                self.sigma[i] = self.l_lo[i] / self.s_lo[i] + self.l_hi[i] / self.s_hi[i];
            }
            if !self.factor(qp) {
                // Barrier terms of 1e12 and more can break the factor
                // down near the end: close enough is AlmostSolved.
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
            self.direction(qp, 0.0, false);
            let alpha = self.step_length().min(1.0);
            let mut mu_aff = 0.0;
            for t in 0..self.live.len() {
                let i = self.live[t];
                mu_aff += (self.s_lo[i] + alpha * self.ds_lo[i])
                    * (self.l_lo[i] + alpha * self.dl_lo[i])
                    + (self.s_hi[i] + alpha * self.ds_hi[i])
                        * (self.l_hi[i] + alpha * self.dl_hi[i]);
            }
            let sigma = if sides == 0 {
                0.0
            } else {
                (mu_aff / sides as f64 / mu.max(1e-300))
                    .clamp(0.0, 1.0)
                    .powi(3)
            };
            self.direction(qp, sigma * mu, true);
            let alpha = (0.995 * self.step_length()).min(1.0);
            for (v, dv) in self.x.iter_mut().zip(&self.dx) {
                *v += alpha * dv;
            }
            for (v, dv) in self.u.iter_mut().zip(&self.du) {
                *v += alpha * dv;
            }
            for (v, dv) in self.p.iter_mut().zip(&self.dp) {
                *v += alpha * dv;
            }
            let Self {
                s_lo,
                s_hi,
                l_lo,
                l_hi,
                ds_lo,
                ds_hi,
                dl_lo,
                dl_hi,
                side_lo,
                side_hi,
                ..
            } = self;
            for (side, s, l, ds, dl) in [
                (side_lo, s_lo, l_lo, ds_lo, dl_lo),
                (side_hi, s_hi, l_hi, ds_hi, dl_hi),
            ] {
                for &i in side.iter() {
                    s[i] = (s[i] + alpha * ds[i]).max(1e-300);
                    l[i] = (l[i] + alpha * dl[i]).max(1e-300);
                }
            }
        }
    }

    /// A row with no finite bound takes no part.
    fn free_row(&self, i: usize) -> bool {
        !finite(self.lo[i]) && !finite(self.hi[i])
    }

    /// States from the inputs by the dynamics.
    fn rollout(&mut self, qp: &OcpQp) {
        let OcpDims {
            horizon: n, nx, nu, ..
        } = self.dims;
        for k in 0..n {
            for i in 0..nx {
                let prev = if k == 0 {
                    &qp.x0[..]
                } else {
                    &self.x[(k - 1) * nx..k * nx]
                };
                let mut v =
                    qp.c[k * nx + i] + dot(&qp.a[(k * nx + i) * nx..(k * nx + i + 1) * nx], prev);
                v += dot(
                    &qp.b[(k * nx + i) * nu..(k * nx + i + 1) * nu],
                    &self.u[k * nu..(k + 1) * nu],
                );
                self.t1[i] = v;
            }
            self.x[k * nx..(k + 1) * nx].copy_from_slice(&self.t1[..nx]);
        }
    }

    /// e = (rows, inputs, globals) at the iterate.
    fn expressions(&mut self, qp: &OcpQp) {
        let OcpDims {
            horizon: n,
            nx,
            nu,
            ng,
            ..
        } = self.dims;
        for (&row, &k) in self.rows.iter().zip(&self.row_k) {
            let xk = &self.x[k * nx..(k + 1) * nx];
            let mut v = dot(&qp.cg[row * nx..(row + 1) * nx], xk);
            for t in self.enz_start[row]..self.enz_start[row + 1] {
                v += self.enz_v[t] * self.p[self.enz_j[t]];
            }
            self.e[row] = v;
        }
        self.e[n * ng..n * ng + n * nu].copy_from_slice(&self.u);
        self.e[n * ng + n * nu..].copy_from_slice(&self.p);
    }

    /// ∇f at the iterate, in gx, gu, gp.
    fn gradients(&mut self, qp: &OcpQp) {
        let OcpDims {
            horizon: n, nx, nu, ..
        } = self.dims;
        for k in 0..n {
            let xk = &self.x[k * nx..(k + 1) * nx];
            for i in 0..nx {
                let mut g =
                    qp.qv[k * nx + i] + dot(&qp.q[(k * nx + i) * nx..(k * nx + i + 1) * nx], xk);
                // S_{k+1}ᵀ u_{k+1}: x_{k+1} (block k) meets u_{k+1}.
                if k + 1 < n {
                    for j in 0..nu {
                        g += qp.s[((k + 1) * nu + j) * nx + i] * self.u[(k + 1) * nu + j];
                    }
                }
                self.gx[k * nx + i] = g;
            }
            for j in 0..nu {
                let mut g = qp.rv[k * nu + j]
                    + dot(
                        &qp.r[(k * nu + j) * nu..(k * nu + j + 1) * nu],
                        &self.u[k * nu..(k + 1) * nu],
                    );
                if k >= 1 {
                    g += dot(
                        &qp.s[(k * nu + j) * nx..(k * nu + j + 1) * nx],
                        &self.x[(k - 1) * nx..k * nx],
                    );
                }
                self.gu[k * nu + j] = g;
            }
        }
        for j in 0..self.dims.np {
            self.gp[j] = qp.w[j] * self.p[j] + qp.pv[j];
        }
    }

    /// The largest primal (dynamics, bounds) and dual (stationarity)
    /// residuals, with the costate from the states' stationarity, and the
    /// scale the dual one is relative to (gradients and multipliers).
    fn residuals(&mut self, qp: &OcpQp) -> (f64, f64, f64) {
        let OcpDims {
            horizon: n, nx, nu, ..
        } = self.dims;
        let mut primal = 0.0f64;
        for k in 0..n {
            for i in 0..nx {
                let prev = if k == 0 {
                    &qp.x0[..]
                } else {
                    &self.x[(k - 1) * nx..k * nx]
                };
                let r = qp.c[k * nx + i]
                    + dot(&qp.a[(k * nx + i) * nx..(k * nx + i + 1) * nx], prev)
                    + dot(
                        &qp.b[(k * nx + i) * nu..(k * nx + i + 1) * nu],
                        &self.u[k * nu..(k + 1) * nu],
                    )
                    - self.x[k * nx + i];
                self.rdyn[k * nx + i] = r;
                primal = primal.max(r.abs());
            }
        }
        for t in 0..self.live.len() {
            let i = self.live[t];
            if finite(self.lo[i]) {
                primal = primal.max((self.e[i] - self.lo[i] - self.s_lo[i]).abs());
            }
            if finite(self.hi[i]) {
                primal = primal.max((self.hi[i] - self.e[i] - self.s_hi[i]).abs());
            }
        }
        // Stationarity: ∇f − Jeᵀ(λ_lo − λ_hi) + the dynamics' terms. With
        // the costate π_N = ∂/∂x_N, π_k = ∂/∂x_k + A_kᵀ π_{k+1} the states'
        // rows hold exactly; the inputs' and the globals' are the residual.
        let mut scale = 1.0f64;
        for t in 0..self.live.len() {
            let i = self.live[t];
            self.nu[i] = self.l_lo[i] - self.l_hi[i];
            scale = scale.max(self.nu[i].abs());
        }
        for v in self.gu.iter().chain(&self.gp) {
            scale = scale.max(v.abs());
        }
        self.lagrangian_gradient(qp);
        let cs = &mut self.costate;
        cs[n * nx..(n + 1) * nx].copy_from_slice(&self.lx[(n - 1) * nx..n * nx]);
        for k in (1..n).rev() {
            for i in 0..nx {
                let mut v = self.lx[(k - 1) * nx + i];
                for r in 0..nx {
                    v += qp.a[(k * nx + r) * nx + i] * cs[(k + 1) * nx + r];
                }
                cs[k * nx + i] = v;
            }
        }
        let mut dual = 0.0f64;
        for k in 0..n {
            for j in 0..nu {
                let mut v = self.lu[k * nu + j];
                for r in 0..nx {
                    v += qp.b[(k * nx + r) * nu + j] * cs[(k + 1) * nx + r];
                }
                dual = dual.max(v.abs());
            }
        }
        for &v in &self.lp {
            dual = dual.max(v.abs());
        }
        (primal, dual, scale)
    }

    /// (lx, lu, lp) = ∇f − Jeᵀ ν.
    fn lagrangian_gradient(&mut self, qp: &OcpQp) {
        let (n, nx, nu, ng, np) = self.dims.sizes();
        self.lx.copy_from_slice(&self.gx);
        self.lu.copy_from_slice(&self.gu);
        self.lp.copy_from_slice(&self.gp);
        for (&row, &k) in self.rows.iter().zip(&self.row_k) {
            let v = self.nu[row];
            if v == 0.0 {
                continue;
            }
            for i in 0..nx {
                self.lx[k * nx + i] -= v * qp.cg[row * nx + i];
            }
            for t in self.enz_start[row]..self.enz_start[row + 1] {
                self.lp[self.enz_j[t]] -= v * self.enz_v[t];
            }
        }
        for i in 0..n * nu {
            self.lu[i] -= self.nu[n * ng + i];
        }
        for j in 0..np {
            self.lp[j] -= self.nu[n * ng + n * nu + j];
        }
    }

    /// Riccati factorisation with the barrier Hessian, and the coupling
    /// of the states to the global variables; false on a breakdown.
    fn factor(&mut self, qp: &OcpQp) -> bool {
        let (n, nx, nu, ng, np) = self.dims.sizes();
        let barrier = Barrier {
            rows: &self.rows,
            stage_rows: &self.stage_rows,
            sigma: &self.sigma,
            cg: &qp.cg,
            sigma_u: &self.sigma[n * ng..n * ng + n * nu],
        };
        if !self.kernel.factor(&barrier) {
            return false;
        }
        // The coupling G = Cᵀ Σ E of the states and the used globals, from
        // E's non-zeros (rows of block k are on the state at block k).
        self.gcoup.iter_mut().for_each(|v| *v = 0.0);
        for (&row, &k) in self.rows.iter().zip(&self.row_k) {
            let sg = self.sigma[row];
            if sg == 0.0 {
                continue;
            }
            for t in self.enz_start[row]..self.enz_start[row + 1] {
                let (j, v) = (self.enz_j[t], self.enz_v[t]);
                for i in 0..nx {
                    self.gcoup[(k * nx + i) * np + j] += qp.cg[row * nx + i] * sg * v;
                }
            }
        }
        true
    }

    /// The Newton direction for complementarity target `target` (σμ), with
    /// the second-order term of the last predictor when `corrector`.
    fn direction(&mut self, qp: &OcpQp, target: f64, corrector: bool) {
        let (n, nx, nu, ng, np) = self.dims.sizes();
        // ν per expression: (τ/s − Σ r) of the lower side minus the upper's.
        {
            let Self {
                e,
                lo,
                hi,
                s_lo,
                s_hi,
                l_lo,
                l_hi,
                ds_lo,
                ds_hi,
                dl_lo,
                dl_hi,
                nu,
                live,
                side_lo,
                side_hi,
                ..
            } = self;
            let second = if corrector { 1.0 } else { 0.0 };
            for &i in live.iter() {
                nu[i] = 0.0;
            }
            for &i in side_lo.iter() {
                let r = e[i] - lo[i] - s_lo[i];
                let tau = target - second * (ds_lo[i] * dl_lo[i]);
                nu[i] += (tau - l_lo[i] * r) / s_lo[i];
            }
            for &i in side_hi.iter() {
                let r = hi[i] - e[i] - s_hi[i];
                let tau = target - second * (ds_hi[i] * dl_hi[i]);
                nu[i] -= (tau - l_hi[i] * r) / s_hi[i];
            }
        }
        // The LQ problem's linear terms ∇f − Jeᵀν; the base solve with the
        // dynamics residuals as offsets.
        self.lagrangian_gradient(qp);
        let (lx, lu, rdyn) = (
            std::mem::take(&mut self.lx),
            std::mem::take(&mut self.lu),
            std::mem::take(&mut self.rdyn),
        );
        let (mut dx, mut du) = (std::mem::take(&mut self.dx), std::mem::take(&mut self.du));
        let rhs = Rhs {
            gx: &lx,
            gu: &lu,
            off: Some(&rdyn),
        };
        self.kernel.solve(&rhs, &mut dx, &mut du);
        (self.lx, self.lu, self.rdyn) = (lx, lu, rdyn);
        // The responses Z_j to a unit change of each used global variable
        // (the predictor computes them; the corrector's Σ is the same).
        if !corrector {
            let (mut colx, zero_u) = (
                std::mem::take(&mut self.colx),
                std::mem::take(&mut self.zero_u),
            );
            let (mut zx, mut zu) = (std::mem::take(&mut self.zx), std::mem::take(&mut self.zu));
            for j in 0..np {
                if !self.used[j] {
                    continue;
                }
                for r in 0..n * nx {
                    colx[r] = self.gcoup[r * np + j];
                }
                let rhs = Rhs {
                    gx: &colx,
                    gu: &zero_u,
                    off: None,
                };
                self.kernel.solve(
                    &rhs,
                    &mut zx[j * n * nx..(j + 1) * n * nx],
                    &mut zu[j * n * nu..(j + 1) * n * nu],
                );
            }
            (self.colx, self.zero_u, self.zx, self.zu) = (colx, zero_u, zx, zu);
        }
        // The Schur system over the used globals,
        // (W + Σ_p + Σ EᵀΣE + Gᵀ Z) dp = −l_p − Gᵀ dx₀; the unused ones
        // decouple: dp_j = −l_j / (w_j + Σ_j).
        let ne0 = self.e.len() - np;
        let nq = self.used_list.len();
        for j in 0..np {
            if !self.used[j] {
                self.dp[j] = -self.lp[j] / (qp.w[j] + self.sigma[ne0 + j]);
            }
        }
        for a in 0..nq {
            let ja = self.used_list[a];
            for b in 0..nq {
                let jb = self.used_list[b];
                let mut v: f64 = (0..n * nx)
                    .map(|r| self.gcoup[r * np + ja] * self.zx[jb * n * nx + r])
                    .sum();
                if a == b {
                    v += qp.w[ja] + self.sigma[ne0 + ja];
                }
                self.schur[a * nq + b] = v;
            }
            self.rhs_q[a] = -self.lp[ja]
                - (0..n * nx)
                    .map(|r| self.gcoup[r * np + ja] * dx[r])
                    .sum::<f64>();
        }
        // Σ EᵀΣE from the rows' non-zeros.
        for &row in &self.rows {
            let sg = self.sigma[row];
            if sg == 0.0 {
                continue;
            }
            let (t0, t1) = (self.enz_start[row], self.enz_start[row + 1]);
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
        for a in 0..nq {
            let j = self.used_list[a];
            let dpj = self.dp[j];
            for r in 0..n * nx {
                dx[r] += dpj * self.zx[j * n * nx + r];
            }
            for r in 0..n * nu {
                du[r] += dpj * self.zu[j * n * nu + r];
            }
        }
        // de = Je (dx, du, dp); then ds and dλ per side.
        for (&row, &k) in self.rows.iter().zip(&self.row_k) {
            let mut v = dot(&qp.cg[row * nx..(row + 1) * nx], &dx[k * nx..(k + 1) * nx]);
            for t in self.enz_start[row]..self.enz_start[row + 1] {
                v += self.enz_v[t] * self.dp[self.enz_j[t]];
            }
            self.de[row] = v;
        }
        self.de[n * ng..n * ng + n * nu].copy_from_slice(&du);
        self.de[n * ng + n * nu..].copy_from_slice(&self.dp);
        (self.dx, self.du) = (dx, du);
        let Self {
            e,
            lo,
            hi,
            s_lo,
            s_hi,
            l_lo,
            l_hi,
            ds_lo,
            ds_hi,
            dl_lo,
            dl_hi,
            de,
            side_lo,
            side_hi,
            ..
        } = self;
        let second = if corrector { 1.0 } else { 0.0 };
        for &i in side_lo.iter() {
            let r = e[i] - lo[i] - s_lo[i];
            let tau = target - second * (ds_lo[i] * dl_lo[i]);
            let ds = de[i] + r;
            dl_lo[i] = (tau - l_lo[i] * ds) / s_lo[i] - l_lo[i];
            ds_lo[i] = ds;
        }
        for &i in side_hi.iter() {
            let r = hi[i] - e[i] - s_hi[i];
            let tau = target - second * (ds_hi[i] * dl_hi[i]);
            let ds = -de[i] + r;
            dl_hi[i] = (tau - l_hi[i] * ds) / s_hi[i] - l_hi[i];
            ds_hi[i] = ds;
        }
    }

    /// The largest step keeping every slack and multiplier positive (∞
    /// when nothing limits it).
    fn step_length(&self) -> f64 {
        let mut alpha = f64::INFINITY;
        let mut limit = |v: f64, dv: f64| {
            if dv < 0.0 {
                alpha = alpha.min(-v / dv);
            }
        };
        for &i in &self.side_lo {
            limit(self.s_lo[i], self.ds_lo[i]);
            limit(self.l_lo[i], self.dl_lo[i]);
        }
        for &i in &self.side_hi {
            limit(self.s_hi[i], self.ds_hi[i]);
            limit(self.l_hi[i], self.dl_hi[i]);
        }
        alpha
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
