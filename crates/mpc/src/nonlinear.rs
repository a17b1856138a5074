//! NMPC: the NLP of SPEC §5 over any [`NlpSolver`].

use crate::WarmStart;
use crate::condense::{Sensitivities, dense_upper_pattern};
use crate::condensed;
use crate::obstacles::{Row, slack_need};
use crate::{
    FirstGuess, Formulation, Layout, MpcError, MpcSettings, MpcSolution, Reference, TickInputs,
    finish_tick,
};
use nalgebra::Matrix6;
use sidestep_geometry::Obstacle;
use sidestep_robot::RobotModel;
use sidestep_solvers::{DenseQp, NlpProblem, NlpSolver, QpSettings};
use std::cell::RefCell;
use std::sync::Arc;
use std::time::Instant;

/// Nonlinear cf-MPC on an NLP backend `B` (SPEC §5 "NMPC"): the nonlinear
/// dynamics as equality constraints and `|p_k − c_j(k)|² + δ_j ≥ R_j²` for
/// k = 1..N (δ in m²), and the rows of the field and the zones (SPEC §5.1,
/// linear in the position, δ in m). The returned states are rolled out from
/// `x0` with the model and the returned inputs, so they satisfy the
/// dynamics exactly, each slack is the least that makes them feasible, and
/// `J` is evaluated there.
pub struct NonlinearMpc<B: NlpSolver> {
    model: Arc<dyn RobotModel>,
    settings: MpcSettings,
    layout: Layout,
    backend: B,
    formulation: Formulation,
    first_guess: FirstGuess,
    z0: Vec<f64>,
    /// The second start of [`FirstGuess::LmpcAndReference`] and the first
    /// solve's answer (inputs and slacks), kept while the second runs.
    z_alt: Vec<f64>,
    z_first: Vec<f64>,
    /// The warm start and the obstacles it was made for (valid when
    /// `has_warm`), and this tick's obstacles and first guess of the states:
    /// buffers kept between ticks.
    warm_z: Vec<f64>,
    warm_ids: Vec<usize>,
    has_warm: bool,
    ids: Vec<usize>,
    guess: Vec<[f64; 3]>,
    condensed: RefCell<CondensedWork>,
    /// The tick's unwrapped reference and selected obstacles, and the
    /// selected obstacles' slacks.
    inputs: TickInputs,
    active: Vec<f64>,
    /// The least feasible slack per slot at the returned states.
    need: Vec<f64>,
    /// LMPC for the first guess of the condensed form, and its QP settings.
    seed: Option<condensed::Core<DenseQp>>,
    seed_qp: QpSettings,
    solution: MpcSolution,
}

impl<B: NlpSolver> NonlinearMpc<B> {
    /// An NMPC for `model` and `settings` solved by `backend` on the
    /// problem written as `formulation`, each solve starting from
    /// `first_guess`.
    ///
    /// # Errors
    /// Invalid settings.
    pub fn new(
        model: Arc<dyn RobotModel>,
        settings: MpcSettings,
        backend: B,
        formulation: Formulation,
        first_guess: FirstGuess,
    ) -> Result<Self, MpcError> {
        settings.validate(model.as_ref())?;
        let m = model.input_dim();
        let layout = Layout::new(&settings, m);
        Ok(Self {
            model,
            layout,
            backend,
            formulation,
            first_guess,
            z0: vec![0.0; layout.vars()],
            z_alt: vec![0.0; layout.vars()],
            z_first: vec![0.0; layout.vars()],
            warm_z: vec![0.0; layout.vars()],
            warm_ids: Vec::new(),
            has_warm: false,
            ids: Vec::new(),
            guess: Vec::new(),
            condensed: RefCell::new(CondensedWork::default()),
            inputs: TickInputs::default(),
            active: Vec::new(),
            need: Vec::with_capacity(layout.k),
            seed: None,
            seed_qp: QpSettings::default(),
            solution: MpcSolution::empty(),
            settings,
        })
    }

    /// The LMPC that seeds the condensed form's first guess
    /// ([`FirstGuess::Lmpc`], [`FirstGuess::LmpcAndReference`]) solves on
    /// [`DenseQp`] with `qp` (default [`QpSettings::default`]): with a work
    /// budget on the NLP's QPs, give it the same.
    ///
    /// # Errors
    /// Settings [`QpSettings::validate`] refuses.
    pub fn with_seed_qp(mut self, qp: QpSettings) -> Result<Self, MpcError> {
        qp.validate()?;
        self.seed_qp = qp;
        self.seed = None;
        Ok(self)
    }

    /// Solves a neutral tick (the robot at the origin on a reference that
    /// stands there, no obstacles) and forgets it, so that the backend's
    /// QP structure and the seeding LMPC are set up before the first real
    /// tick, which then costs what any other cold tick costs (a control
    /// loop's slowest tick was the first, 1.1 ms on `sqp-rti-dense`).
    ///
    /// # Errors
    /// A setup failure of the backend.
    pub fn warmed_up(mut self) -> Result<Self, MpcError> {
        let (n, m) = (self.layout.n, self.layout.m);
        let reference = Reference {
            x: vec![[0.0; 3]; n + 1],
            u: vec![0.0; n * m],
            input_dim: m,
        };
        self.solve(&[0.0; 3], &reference, &[])?;
        self.forget_warm_start();
        if let Some(seed) = self.seed.as_mut() {
            seed.forget_warm_start();
        }
        Ok(self)
    }

    /// The settings.
    #[must_use]
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// Drops the warm start: the next solve starts from the reference (and
    /// the backend forgets its own, [`NlpSolver::forget_warm_start`]).
    pub fn forget_warm_start(&mut self) {
        self.has_warm = false;
        self.backend.forget_warm_start();
    }

    /// The NLP backend.
    #[must_use]
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// Solves one tick (see [`crate::LinearMpc::solve`]). The first guess is
    /// the previous solution shifted by one step when the same obstacles are
    /// in the problem, else the reference itself.
    ///
    /// # Errors
    /// Wrong dimensions, non-finite input, or an NLP setup failure.
    pub fn solve(
        &mut self,
        x0: &[f64; 3],
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<&MpcSolution, MpcError> {
        let t0 = Instant::now();
        let lay = self.layout;
        let radius = self.model.radius();
        self.inputs
            .begin(&self.settings, lay.m, radius, x0, reference, obstacles)?;
        let inputs = std::mem::take(&mut self.inputs);
        let reference = &inputs.reference;
        let table = &inputs.rows;
        // First guess. The warm start fits when the same obstacles and zones
        // are in the same slots.
        self.ids.clear();
        self.ids.extend(inputs.selected.iter().map(|e| e.1));
        self.ids.extend(
            inputs
                .zones_in
                .iter()
                .enumerate()
                .filter(|e| *e.1)
                .map(|(z, _)| usize::MAX - z),
        );
        let warm = self.has_warm && self.warm_ids == self.ids;
        // The seed LMPC's QP iterations count as the tick's work.
        let mut seed_iterations = 0;
        if warm && self.first_guess == FirstGuess::WarmStart {
            self.z0.copy_from_slice(&self.warm_z);
        } else {
            for k in 1..=lay.n {
                self.z0[lay.x(k)..lay.x(k) + 3].copy_from_slice(&reference.x[k]);
            }
            for k in 0..lay.n {
                let u = reference.u_at(k);
                let (lo, hi) = (self.settings.bounds.min(), self.settings.bounds.max());
                for i in 0..lay.m {
                    self.z0[lay.u(k) + i] = u[i].clamp(lo[i], hi[i]);
                }
            }
            self.guess.clear();
            self.guess.extend_from_slice(&reference.x[1..]);
            if self.first_guess == FirstGuess::LmpcAndReference {
                // The reference's inputs, with slacks for their rollout.
                self.z_alt.copy_from_slice(&self.z0);
                let roll = &mut self.guess;
                roll.clear();
                let tail = lay.u(0);
                rollout(
                    self.model.as_ref(),
                    x0,
                    &self.z_alt[tail..tail + lay.m * lay.n],
                    self.settings.dt,
                    roll,
                );
                for slot in 0..lay.k {
                    self.z_alt[lay.d(slot)] = slack_need(table, lay.k, slot, roll);
                }
                roll.clear();
                roll.extend_from_slice(&reference.x[1..]);
            }
            let guess = &mut self.guess;
            if self.formulation == Formulation::Condensed {
                // Single shooting starts from the LMPC's inputs: the
                // linearised problem picks the side of each obstacle
                // as the multiple-shooting iterates do.
                if self.seed.is_none() {
                    self.seed = Some(condensed::Core::new(
                        self.model.as_ref(),
                        self.settings.clone(),
                        self.seed_qp,
                    )?);
                }
                if let Some(seed) = self.seed.as_mut() {
                    let sol = seed.solve(self.model.as_ref(), x0, reference, obstacles)?;
                    seed_iterations = sol.iterations;
                    if sol.status.is_success() {
                        self.z0[lay.u(0)..lay.u(0) + lay.m * lay.n].copy_from_slice(&sol.u);
                        guess.clear();
                        rollout(self.model.as_ref(), x0, &sol.u, self.settings.dt, guess);
                    }
                }
            }
            // Slacks that make the guess feasible for the discs.
            for slot in 0..lay.k {
                self.z0[lay.d(slot)] = slack_need(table, lay.k, slot, guess);
            }
        }
        let problem = Nmpc {
            model: self.model.as_ref(),
            settings: &self.settings,
            lay,
            x0,
            reference,
            table,
        };
        // Inputs and slacks are the tail of z: the condensed form's variables.
        let tail = lay.u(0);
        let condensed = self.formulation == Formulation::Condensed;
        let both = condensed && self.first_guess == FirstGuess::LmpcAndReference;
        let single = Condensed {
            full: &problem,
            work: &self.condensed,
            same_rows: warm && self.settings.warm_start != WarmStart::Off,
        };
        let nlp = if condensed {
            // A new tick: the cached rollout belongs to the last one.
            self.condensed.borrow_mut().w.clear();
            self.backend.solve(&single, &self.z0[tail..])?
        } else {
            self.backend.solve(&problem, &self.z0)?
        };
        // Two starts: keep the first answer, solve from the reference, and
        // take the lower J of the successful ones.
        let mut first: Option<(sidestep_solvers::SolveStatus, u32, usize)> = None;
        let nlp = if both {
            let (status, cost, iters, len) = (nlp.status, nlp.cost, nlp.qp_iterations, nlp.z.len());
            self.z_first[..len].copy_from_slice(&nlp.z);
            self.condensed.borrow_mut().w.clear();
            let second = self.backend.solve(&single, &self.z_alt[tail..])?;
            let better = second.status.is_success()
                && (!status.is_success() || second.cost < cost - 1e-12 * cost.abs());
            if !better {
                first = Some((status, iters, len));
            }
            second
        } else {
            nlp
        };
        let (status, iterations, z): (sidestep_solvers::SolveStatus, u32, &[f64]) = match first {
            Some((status, iters, len)) => (status, iters + nlp.qp_iterations, &self.z_first[..len]),
            None => (nlp.status, nlp.qp_iterations, &nlp.z),
        };
        let offset = if condensed { 0 } else { tail };
        let sol = &mut self.solution;
        sol.status = status;
        sol.iterations = seed_iterations + iterations;
        sol.u.clear();
        sol.u.extend_from_slice(&z[offset..offset + lay.m * lay.n]);
        let slacks = &z[offset + lay.m * lay.n..];
        // Roll the inputs out through the model: exact dynamics.
        sol.x.clear();
        rollout(
            self.model.as_ref(),
            x0,
            &sol.u,
            self.settings.dt,
            &mut sol.x,
        );
        // The reported slacks are the least that make the rolled-out
        // states feasible: a real-time iterate's QP slacks belong to its
        // linearisation, not to the rollout (a converged solve's agree).
        self.need.clear();
        self.need
            .extend((0..lay.k).map(|slot| slack_need(table, lay.k, slot, &sol.x)));
        let need = &self.need;
        finish_tick(
            &self.settings,
            &inputs,
            obstacles.len(),
            |slot| need[slot],
            &mut self.active,
            sol,
        );
        // Warm start: shifted by one step, or kept, or none
        // (`MpcSettings::warm_start`).
        let w = &mut self.warm_z;
        for k in 1..=lay.n {
            w[lay.x(k)..lay.x(k) + 3].copy_from_slice(&sol.x[k - 1]);
        }
        w[tail..tail + lay.m * lay.n].copy_from_slice(&sol.u);
        w[tail + lay.m * lay.n..].copy_from_slice(slacks);
        let steps = self.settings.warm_start.steps(self.settings.dt);
        lay.advance(w, steps.unwrap_or(0.0));
        self.has_warm = sol.status.is_success() && steps.is_some();
        std::mem::swap(&mut self.warm_ids, &mut self.ids);
        self.inputs = inputs;
        sol.solve_time = t0.elapsed();
        Ok(&self.solution)
    }
}

/// The state stored at the front of `s`.
fn state3(s: &[f64]) -> [f64; 3] {
    [s[0], s[1], s[2]]
}

/// Appends the states `X_1..N` reached from `x0` under the inputs `u`
/// (`m` per step, `N = u.len() / m`) through the model.
fn rollout(model: &dyn RobotModel, x0: &[f64; 3], u: &[f64], dt: f64, out: &mut Vec<[f64; 3]>) {
    let m = model.input_dim();
    let mut state = *x0;
    for uk in u.chunks_exact(m) {
        state = model.step(&state, uk, dt);
        out.push(state);
    }
}

/// The NLP of one tick.
struct Nmpc<'a> {
    model: &'a dyn RobotModel,
    settings: &'a MpcSettings,
    lay: Layout,
    x0: &'a [f64; 3],
    reference: &'a Reference,
    /// Per (step, slot) the slot's row, `None` for an empty slot.
    table: &'a [Option<Row>],
}

impl Nmpc<'_> {
    fn state(&self, z: &[f64], k: usize) -> [f64; 3] {
        if k == 0 {
            *self.x0
        } else {
            state3(&z[self.lay.x(k)..])
        }
    }
}

impl NlpProblem for Nmpc<'_> {
    fn n(&self) -> usize {
        self.lay.vars()
    }

    fn m(&self) -> usize {
        3 * self.lay.n + self.lay.n * self.lay.k
    }

    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        let lay = self.lay;
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
        for k in 0..lay.n {
            for i in 0..lay.m {
                lower[lay.u(k) + i] = self.settings.bounds.min()[i];
                upper[lay.u(k) + i] = self.settings.bounds.max()[i];
            }
        }
        for slot in 0..lay.k {
            lower[lay.d(slot)] = 0.0;
        }
    }

    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        let n3 = 3 * self.lay.n;
        lower[..n3].fill(0.0);
        upper[..n3].fill(0.0);
        for (r, e) in self.table.iter().enumerate() {
            lower[n3 + r] = if e.is_some() { 0.0 } else { -1.0 };
            upper[n3 + r] = f64::INFINITY;
        }
    }

    fn cost(&self, z: &[f64]) -> f64 {
        let lay = self.lay;
        let mut j = 0.0;
        for k in 1..=lay.n {
            for i in 0..3 {
                j += self.settings.q[i] * (z[lay.x(k) + i] - self.reference.x[k][i]).powi(2);
            }
        }
        for k in 0..lay.n {
            for i in 0..lay.m {
                j += self.settings.r[i] * z[lay.u(k) + i].powi(2);
            }
        }
        j + (0..lay.k)
            .map(|s| self.settings.rho * z[lay.d(s)].powi(2))
            .sum::<f64>()
    }

    fn gradient(&self, z: &[f64], g: &mut [f64]) {
        let lay = self.lay;
        for k in 1..=lay.n {
            for i in 0..3 {
                g[lay.x(k) + i] =
                    2.0 * self.settings.q[i] * (z[lay.x(k) + i] - self.reference.x[k][i]);
            }
        }
        for k in 0..lay.n {
            for i in 0..lay.m {
                g[lay.u(k) + i] = 2.0 * self.settings.r[i] * z[lay.u(k) + i];
            }
        }
        for s in 0..lay.k {
            g[lay.d(s)] = 2.0 * self.settings.rho * z[lay.d(s)];
        }
    }

    fn constraints(&self, z: &[f64], c: &mut [f64]) {
        let lay = self.lay;
        for k in 0..lay.n {
            let u = &z[lay.u(k)..lay.u(k) + lay.m];
            let next = self.model.step(&self.state(z, k), u, self.settings.dt);
            for i in 0..3 {
                c[3 * k + i] = z[lay.x(k + 1) + i] - next[i];
            }
        }
        let n3 = 3 * lay.n;
        for k in 1..=lay.n {
            for slot in 0..lay.k {
                let r = (k - 1) * lay.k + slot;
                c[n3 + r] = match self.table[r] {
                    Some(row) => row.residual(z[lay.x(k)], z[lay.x(k) + 1], z[lay.d(slot)]),
                    None => 0.0,
                };
            }
        }
    }

    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        // Dynamics rows: X_{k+1}, then X_k (k ≥ 1) and u_k where the
        // model's structure has a non-zero; disc rows: p_k and δ.
        let lay = self.lay;
        let st = self.model.structure().jacobian;
        let mut p = Vec::new();
        for k in 0..lay.n {
            for i in 0..3 {
                p.push((3 * k + i, lay.x(k + 1) + i));
                if k >= 1 {
                    p.extend(
                        (0..3)
                            .filter(|&c| st[i][c])
                            .map(|c| (3 * k + i, lay.x(k) + c)),
                    );
                }
                p.extend(
                    (0..lay.m)
                        .filter(|&c| st[i][3 + c])
                        .map(|c| (3 * k + i, lay.u(k) + c)),
                );
            }
        }
        let n3 = 3 * lay.n;
        for k in 1..=lay.n {
            for slot in 0..lay.k {
                let row = n3 + (k - 1) * lay.k + slot;
                let (x, y) = self.slot_reads(slot);
                if x {
                    p.push((row, lay.x(k)));
                }
                if y {
                    p.push((row, lay.x(k) + 1));
                }
                p.push((row, lay.d(slot)));
            }
        }
        p
    }

    fn jacobian_len(&self) -> usize {
        let lay = self.lay;
        let st = self.model.structure().jacobian;
        let a: usize = (0..3).map(|i| (0..3).filter(|&c| st[i][c]).count()).sum();
        let b: usize = (0..3)
            .map(|i| (0..lay.m).filter(|&c| st[i][3 + c]).count())
            .sum();
        let rows: usize = (0..lay.k)
            .map(|slot| {
                let (x, y) = self.slot_reads(slot);
                1 + usize::from(x) + usize::from(y)
            })
            .sum();
        3 * lay.n + a * (lay.n - 1) + b * lay.n + lay.n * rows
    }

    fn jacobian_values(&self, z: &[f64], v: &mut [f64]) {
        let lay = self.lay;
        let st = self.model.structure().jacobian;
        let mut t = 0;
        let mut put = |x: f64| {
            v[t] = x;
            t += 1;
        };
        for k in 0..lay.n {
            let u = &z[lay.u(k)..lay.u(k) + lay.m];
            let (a, b) = self.model.jacobians(&self.state(z, k), u, self.settings.dt);
            for i in 0..3 {
                put(1.0);
                if k >= 1 {
                    for c in (0..3).filter(|&c| st[i][c]) {
                        put(-a[(i, c)]);
                    }
                }
                for c in (0..lay.m).filter(|&c| st[i][3 + c]) {
                    put(-b[(i, c)]);
                }
            }
        }
        for k in 1..=lay.n {
            for slot in 0..lay.k {
                let (x, y) = self.slot_reads(slot);
                let (gx, gy, gd) = match self.table[(k - 1) * lay.k + slot] {
                    Some(row) => {
                        let (gx, gy) = row.gradient(z[lay.x(k)], z[lay.x(k) + 1]);
                        (gx, gy, 1.0)
                    }
                    None => (0.0, 0.0, 0.0),
                };
                if x {
                    put(gx);
                }
                if y {
                    put(gy);
                }
                put(gd);
            }
        }
    }

    fn hessian_pattern(&self) -> Vec<(usize, usize)> {
        // Each stage's block, where the model's curvature couples two of
        // its variables (the cost and the discs add only diagonals, so the
        // block's positive semi-definite projection keeps that structure).
        self.hessian_pattern_of(&stage_coupling(self.model))
    }

    fn exact_hessian_pattern(&self) -> Vec<(usize, usize)> {
        // As it is, the block has the diagonal and the model's curvature.
        self.hessian_pattern_of(&stage_curvature(self.model))
    }

    fn hessian_values(&self, z: &[f64], y: &[f64], v: &mut [f64]) {
        self.hessian_into(z, y, v, true);
    }

    fn exact_hessian_values(&self, z: &[f64], y: &[f64], v: &mut [f64]) {
        self.hessian_into(z, y, v, false);
    }
}

impl Nmpc<'_> {
    /// Which of `p_k`'s coordinates a slot's rows read: both for discs and
    /// zones, `x` alone for F's west and east sides, `y` alone for its
    /// south and north ones (SPEC §5.1; the field's slots follow the
    /// obstacles', W, E, S, N).
    fn slot_reads(&self, slot: usize) -> (bool, bool) {
        let first = self.settings.max_obstacles;
        if self.settings.boundary.field.is_some() && (first..first + 4).contains(&slot) {
            (slot - first < 2, slot - first >= 2)
        } else {
            (true, true)
        }
    }

    /// The Hessian's upper triangle: each stage's pairs that `mask` (over
    /// the local variables `(X, u)`) keeps, then the slacks' diagonal.
    fn hessian_pattern_of(&self, mask: &[[bool; 6]; 6]) -> Vec<(usize, usize)> {
        let lay = self.lay;
        let mut p = Vec::new();
        for k in 0..=lay.n {
            let (vars, local) = stage_vars(lay, k);
            for a in 0..vars.len() {
                for b in a..vars.len() {
                    if mask[local[a]][local[b]] {
                        p.push((vars[a].min(vars[b]), vars[a].max(vars[b])));
                    }
                }
            }
        }
        p.extend((0..lay.k).map(|s| (lay.d(s), lay.d(s))));
        p
    }

    /// The Lagrangian's Hessian in the pattern's order, each stage's block
    /// made positive semi-definite when `convex` (an SQP's QP must be).
    fn hessian_into(&self, z: &[f64], y: &[f64], v: &mut [f64], convex: bool) {
        let lay = self.lay;
        let (m, dt) = (lay.m, self.settings.dt);
        let coupled = if convex {
            stage_coupling(self.model)
        } else {
            stage_curvature(self.model)
        };
        let n3 = 3 * lay.n;
        let mut t = 0;
        // A 6 × 6 block (3 + m ≤ 6): nothing allocates.
        let mut block = Matrix6::<f64>::zeros();
        for k in 0..=lay.n {
            // Local variables: X_k (k ≥ 1) then u_k (k < N).
            let has_x = k >= 1;
            let has_u = k < lay.n;
            block.fill(0.0);
            if has_x {
                for i in 0..3 {
                    block[(i, i)] = 2.0 * self.settings.q[i];
                }
                for slot in 0..lay.k {
                    if let Some(row) = self.table[(k - 1) * lay.k + slot] {
                        let yk = y[n3 + (k - 1) * lay.k + slot];
                        block[(0, 0)] += row.curvature() * yk;
                        block[(1, 1)] += row.curvature() * yk;
                    }
                }
            }
            if has_u {
                for i in 0..m {
                    block[(3 + i, 3 + i)] = 2.0 * self.settings.r[i];
                }
                // Dynamics rows 3k..3k+3: c = X_{k+1} − f_d(X_k, u_k).
                let w = [-y[3 * k], -y[3 * k + 1], -y[3 * k + 2]];
                let u = &z[lay.u(k)..lay.u(k) + m];
                let curv = self.model.weighted_hessian(&self.state(z, k), u, dt, &w);
                for a in 0..3 + m {
                    for b in 0..3 + m {
                        if !has_x && (a < 3 || b < 3) {
                            continue;
                        }
                        block[(a, b)] += curv[(a, b)];
                    }
                }
            }
            // The stage's variables are the contiguous block lo..lo + d.
            let (lo, d) = match (has_x, has_u) {
                (true, true) => (0, 3 + m),
                (true, false) => (0, 3),
                _ => (3, m),
            };
            let psd = if convex {
                project_psd6(&block, lo, d)
            } else {
                embed6(&block, lo, d, 0.0)
            };
            for a in 0..d {
                for b in a..d {
                    if coupled[lo + a][lo + b] {
                        v[t] = psd[(a, b)];
                        t += 1;
                    }
                }
            }
        }
        for _ in 0..lay.k {
            v[t] = 2.0 * self.settings.rho;
            t += 1;
        }
    }
}

/// Global indices of stage `k`'s variables: `X_k` (k ≥ 1), then `u_k` (k < N).
fn stage_vars(lay: Layout, k: usize) -> (Vec<usize>, Vec<usize>) {
    let (mut v, mut local) = (Vec::new(), Vec::new());
    if k >= 1 {
        v.extend(lay.x(k)..lay.x(k) + 3);
        local.extend(0..3);
    }
    if k < lay.n {
        v.extend(lay.u(k)..lay.u(k) + lay.m);
        local.extend(3..3 + lay.m);
    }
    (v, local)
}

/// The pairs of a stage's variables `(X, u)` whose second derivative can
/// be non-zero: the diagonal (the cost) and the model's curvature.
fn stage_curvature(model: &dyn RobotModel) -> [[bool; 6]; 6] {
    let c = model.structure().curvature;
    let mut out = c;
    for (a, row) in out.iter_mut().enumerate() {
        row[a] = true;
    }
    out
}

/// Which pairs of a stage's variables `(X, u)` (local indices, as in the
/// model's [`sidestep_robot::Structure`]) share a connected component of
/// the curvature's graph: the pairs a stage's Hessian block can couple.
fn stage_coupling(model: &dyn RobotModel) -> [[bool; 6]; 6] {
    let c = model.structure().curvature;
    let mut component: [usize; 6] = [0, 1, 2, 3, 4, 5];
    // Union of every coupled pair, by relabelling (six variables).
    for a in 0..6 {
        for b in 0..6 {
            if c[a][b] && component[a] != component[b] {
                let (from, to) = (component[b], component[a]);
                for x in &mut component {
                    if *x == from {
                        *x = to;
                    }
                }
            }
        }
    }
    let mut out = [[false; 6]; 6];
    for a in 0..6 {
        for b in 0..6 {
            out[a][b] = component[a] == component[b];
        }
    }
    out
}

/// The symmetric `d × d` block of `h` at `(lo, lo)` made positive
/// semi-definite (kept as it is when it is definite, else its eigenvalues
/// clipped at zero), in place in a 6 × 6 matrix that is zero elsewhere,
/// without allocating: the block is embedded in a 6 × 6 matrix
/// (`d ≤ 3 + MAX_INPUTS`) padded with the identity for the Cholesky test
/// (definite exactly when the block is) and with −I for the eigenvalues
/// (clipped to zero, so the padding contributes nothing).
fn psd_block6(h: &Matrix6<f64>, lo: usize, d: usize) -> Matrix6<f64> {
    let block = if embed6(h, lo, d, 1.0).cholesky().is_some() {
        embed6(h, lo, d, 0.0)
    } else {
        let eig = embed6(h, lo, d, -1.0).symmetric_eigen();
        let clipped = eig.eigenvalues.map(|l| l.max(0.0));
        eig.eigenvectors * Matrix6::from_diagonal(&clipped) * eig.eigenvectors.transpose()
    };
    let mut out = Matrix6::zeros();
    for i in 0..d {
        for j in 0..d {
            out[(lo + i, lo + j)] = block[(i, j)];
        }
    }
    out
}

/// The nearest positive semi-definite matrix to the symmetric `d × d`
/// block of `h` at `(lo, lo)` (eigenvalues clipped at a small floor; an
/// already PSD block is returned unchanged), in the top-left of a 6 × 6
/// matrix, without allocating: the block is embedded with the identity as
/// padding, whose eigenvalue 1 is above the floor and kept.
fn project_psd6(h: &Matrix6<f64>, lo: usize, d: usize) -> Matrix6<f64> {
    let floor = 1e-9;
    let a = embed6(h, lo, d, 1.0);
    let eig = a.symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= floor) {
        return a;
    }
    let clipped = eig.eigenvalues.map(|l| l.max(floor));
    eig.eigenvectors * Matrix6::from_diagonal(&clipped) * eig.eigenvectors.transpose()
}

/// The `d × d` block of `h` at `(lo, lo)` in the top-left of `pad · I₆`.
fn embed6(h: &Matrix6<f64>, lo: usize, d: usize, pad: f64) -> Matrix6<f64> {
    let mut a = Matrix6::<f64>::identity() * pad;
    for i in 0..d {
        for j in 0..d {
            a[(i, j)] = h[(lo + i, lo + j)];
        }
    }
    a
}

/// Buffers of the condensed form, kept between ticks: the rollout `z` of the
/// last condensed point `w` and its sensitivities.
#[derive(Default)]
struct CondensedWork {
    w: Vec<f64>,
    z: Vec<f64>,
    gz: Vec<f64>,
    all: Vec<f64>,
    sens: Sensitivities,
    /// Costates μ_k (3 per step) of the last Hessian.
    mu: Vec<f64>,
    /// `sens` belongs to the rollout in `z`.
    sens_valid: bool,
}

/// The condensed (single-shooting) form of [`Nmpc`]: variables `u` and `δ`,
/// states rolled out from `x0`, only the obstacle rows as constraints.
/// Derivatives come from forward sensitivities `S_k = ∂X_k/∂u`; the Hessian
/// is Gauss–Newton, `2 Σ S_kᵀQS_k + 2R ⊕ 2ρI` (dense, positive definite).
/// The rollout and the sensitivities are cached for the last point.
struct Condensed<'a, 'b> {
    full: &'b Nmpc<'a>,
    work: &'b RefCell<CondensedWork>,
    /// This tick's rows are the last tick's (the same obstacles in the
    /// slots, and the warm start in use).
    same_rows: bool,
}

impl Condensed<'_, '_> {
    /// Rolls `w` out into the work's full vector (unless it is the last).
    fn rollout(&self, w: &[f64]) -> std::cell::RefMut<'_, CondensedWork> {
        let mut work = self.work.borrow_mut();
        if work.w.as_slice() == w && !work.z.is_empty() {
            return work;
        }
        let lay = self.full.lay;
        work.w.clear();
        work.w.extend_from_slice(w);
        work.z.resize(lay.vars(), 0.0);
        work.z[lay.u(0)..].copy_from_slice(w);
        let mut state = *self.full.x0;
        for k in 0..lay.n {
            let u = &w[k * lay.m..(k + 1) * lay.m];
            state = self.full.model.step(&state, u, self.full.settings.dt);
            work.z[lay.x(k + 1)..lay.x(k + 1) + 3].copy_from_slice(&state);
        }
        work.sens_valid = false;
        work
    }

    /// As [`Condensed::rollout`], with the sensitivities filled.
    fn linearised(&self, w: &[f64]) -> std::cell::RefMut<'_, CondensedWork> {
        let mut work = self.rollout(w);
        if !work.sens_valid {
            let lay = self.full.lay;
            let (model, dt, x0) = (self.full.model, self.full.settings.dt, self.full.x0);
            let CondensedWork { z, sens, .. } = &mut *work;
            if sens.inputs() != lay.m * lay.n {
                *sens = Sensitivities::new(lay.n, lay.m);
            }
            sens.fill(|k| {
                let state = if k == 0 { *x0 } else { state3(&z[lay.x(k)..]) };
                model.jacobians(&state, &z[lay.u(k)..lay.u(k) + lay.m], dt)
            });
            work.sens_valid = true;
        }
        work
    }
}

impl NlpProblem for Condensed<'_, '_> {
    fn n(&self) -> usize {
        self.full.lay.m * self.full.lay.n + self.full.lay.k
    }

    fn m(&self) -> usize {
        self.full.lay.n * self.full.lay.k
    }

    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        let lay = self.full.lay;
        let nu = lay.m * lay.n;
        for i in 0..nu {
            lower[i] = self.full.settings.bounds.min()[i % lay.m];
            upper[i] = self.full.settings.bounds.max()[i % lay.m];
        }
        lower[nu..].fill(0.0);
        upper[nu..].fill(f64::INFINITY);
    }

    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        for (r, e) in self.full.table.iter().enumerate() {
            lower[r] = if e.is_some() { 0.0 } else { -1.0 };
            upper[r] = f64::INFINITY;
        }
    }

    fn same_rows_as_last(&self) -> bool {
        self.same_rows
    }

    fn cost(&self, w: &[f64]) -> f64 {
        let work = self.rollout(w);
        self.full.cost(&work.z)
    }

    fn gradient(&self, w: &[f64], g: &mut [f64]) {
        let lay = self.full.lay;
        let mut work = self.linearised(w);
        let CondensedWork { z, gz, sens, .. } = &mut *work;
        gz.resize(lay.vars(), 0.0);
        self.full.gradient(z, gz);
        g.copy_from_slice(&gz[lay.u(0)..]);
        let gz = &*gz;
        sens.transpose_apply(
            |k| {
                let i = lay.x(k);
                [gz[i], gz[i + 1], gz[i + 2]]
            },
            g,
        );
    }

    fn constraints(&self, w: &[f64], c: &mut [f64]) {
        let lay = self.full.lay;
        let mut work = self.rollout(w);
        let CondensedWork { z, all, .. } = &mut *work;
        all.resize(self.full.m(), 0.0);
        self.full.constraints(z, all);
        c.copy_from_slice(&all[3 * lay.n..]);
    }

    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        let lay = self.full.lay;
        let nu = lay.m * lay.n;
        let mut p = Vec::new();
        for k in 1..=lay.n {
            for slot in 0..lay.k {
                let row = (k - 1) * lay.k + slot;
                p.extend((0..lay.m * k).map(|col| (row, col)));
                p.push((row, nu + slot));
            }
        }
        p
    }

    fn jacobian_len(&self) -> usize {
        // Disc row (k, slot): the inputs u_0..u_{k−1} and its slack.
        let lay = self.full.lay;
        lay.k * (lay.m * lay.n * (lay.n + 1) / 2 + lay.n)
    }

    fn jacobian_values(&self, w: &[f64], v: &mut [f64]) {
        let lay = self.full.lay;
        let nu = lay.m * lay.n;
        let work = self.linearised(w);
        let z = &work.z;
        let mut t = 0;
        for k in 1..=lay.n {
            let sk = work.sens.at(k);
            for slot in 0..lay.k {
                let entry = self.full.table[(k - 1) * lay.k + slot];
                let (gx, gy, gd) = match entry {
                    Some(row) => {
                        let (gx, gy) = row.gradient(z[lay.x(k)], z[lay.x(k) + 1]);
                        (gx, gy, 1.0)
                    }
                    None => (0.0, 0.0, 0.0),
                };
                for col in 0..lay.m * k {
                    v[t] = gx * sk[col] + gy * sk[nu + col];
                    t += 1;
                }
                v[t] = gd;
                t += 1;
            }
        }
    }

    fn hessian_pattern(&self) -> Vec<(usize, usize)> {
        let lay = self.full.lay;
        dense_upper_pattern(lay.m * lay.n, lay.k)
    }

    /// The Hessian of the Lagrangian `f + yᵀc` in the condensed variables,
    /// with each stage's block made positive semi-definite first, as in the
    /// multiple-shooting form: per step k the block over `(X_k, u_k)` is
    /// `2Q ⊕ 2R`, plus the disc curvature `Σ_j y_kj · 2I` on the position,
    /// plus the dynamics curvature `Σ_i μ_{k+1,i} ∇²f_d,i` weighted by the
    /// costates of the adjoint recursion `μ_N = ∇_X_N L`,
    /// `μ_k = ∇_X_k L + A_kᵀ μ_{k+1}`; the projected block `F Fᵀ` enters as
    /// `Σ (T_kᵀ f)(T_kᵀ f)ᵀ` with `T_k = [S_k; E_k]`. Without the curvature
    /// terms (Gauss–Newton) SQP converges only linearly along an active disc.
    fn hessian_values(&self, w: &[f64], y: &[f64], v: &mut [f64]) {
        let lay = self.full.lay;
        let (n, m) = (lay.n, lay.m);
        let nu = m * n;
        let settings = self.full.settings;
        let (model, dt, x0, table) = (self.full.model, settings.dt, self.full.x0, self.full.table);
        let mut work = self.linearised(w);
        let CondensedWork { z, sens, mu, .. } = &mut *work;
        // ∇_X_k of f + yᵀc and the disc curvature Σ_j 2 y_kj, k = 1..N.
        let grad = |k: usize| -> ([f64; 3], f64) {
            let i = lay.x(k);
            let r = self.full.reference.x[k];
            let mut g = [0.0; 3];
            for d in 0..3 {
                g[d] = 2.0 * settings.q[d] * (z[i + d] - r[d]);
            }
            let mut curv = 0.0;
            for s in 0..lay.k {
                if let Some(row) = table[(k - 1) * lay.k + s] {
                    let ys = y[(k - 1) * lay.k + s];
                    let (gx, gy) = row.gradient(z[i], z[i + 1]);
                    g[0] += ys * gx;
                    g[1] += ys * gy;
                    curv += row.curvature() * ys;
                }
            }
            (g, curv)
        };
        mu.resize(3 * (n + 1), 0.0);
        let (g_n, _) = grad(n);
        mu[3 * n..3 * n + 3].copy_from_slice(&g_n);
        for k in (1..n).rev() {
            let (a, _) = model.jacobians(&state3(&z[lay.x(k)..]), &z[lay.u(k)..lay.u(k) + m], dt);
            let (g, _) = grad(k);
            for i in 0..3 {
                mu[3 * k + i] = g[i] + (0..3).map(|r| a[(r, i)] * mu[3 * (k + 1) + r]).sum::<f64>();
            }
        }
        let nv = 3 + m;
        // Step k's block of the Lagrangian's Hessian over (X_k, u_k),
        // projected onto the PSD cone, condensed by the cost-to-go.
        let block_at = |k: usize| {
            let mut block = Matrix6::<f64>::zeros();
            if k >= 1 {
                let (_, curv) = grad(k);
                for i in 0..3 {
                    block[(i, i)] = 2.0 * settings.q[i];
                }
                block[(0, 0)] += curv;
                block[(1, 1)] += curv;
            }
            if k < n {
                for i in 0..m {
                    block[(3 + i, 3 + i)] = 2.0 * settings.r[i];
                }
                let state = if k == 0 { *x0 } else { state3(&z[lay.x(k)..]) };
                let w = state3(&mu[3 * (k + 1)..]);
                let curv = model.weighted_hessian(&state, &z[lay.u(k)..lay.u(k) + m], dt, &w);
                for a in 0..nv {
                    for b in 0..nv {
                        block[(a, b)] += curv[(a, b)];
                    }
                }
            }
            // Rows of T_k that exist: X_k for k ≥ 1, u_k for k < N.
            let lo = if k == 0 { 3 } else { 0 };
            let hi = if k == n { 3 } else { nv };
            psd_block6(&block, lo, hi - lo)
        };
        sens.stage_hessian(block_at, &mut v[..nu * (nu + 1) / 2]);
        v[nu * (nu + 1) / 2..].fill(2.0 * self.full.settings.rho);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sidestep_robot::{Humanoid, Unicycle};

    /// The counts the SQP checks every solve equal the patterns' lengths,
    /// for both forms, both models and a few sizes.
    #[test]
    fn jacobian_len_counts_the_pattern() {
        let models: [Arc<dyn RobotModel>; 2] =
            [Arc::new(Humanoid::new()), Arc::new(Unicycle::new())];
        for model in models {
            for (n, k) in [(1, 1), (4, 2), (10, 8)] {
                let settings = MpcSettings {
                    horizon: n,
                    max_obstacles: k,
                    ..MpcSettings::defaults_for(model.as_ref())
                };
                let lay = Layout::new(&settings, model.input_dim());
                let reference = Reference {
                    x: vec![[0.0; 3]; n + 1],
                    u: vec![0.0; n * lay.m],
                    input_dim: lay.m,
                };
                let table = vec![None; n * k];
                let full = Nmpc {
                    model: model.as_ref(),
                    settings: &settings,
                    lay,
                    x0: &[0.0; 3],
                    reference: &reference,
                    table: &table,
                };
                assert_eq!(full.jacobian_len(), full.jacobian_pattern().len());
                let work = RefCell::new(CondensedWork::default());
                let single = Condensed {
                    full: &full,
                    work: &work,
                    same_rows: false,
                };
                assert_eq!(single.jacobian_len(), single.jacobian_pattern().len());
            }
        }
    }
}
