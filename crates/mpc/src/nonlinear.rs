//! NMPC: the NLP of SPEC §5 over any [`NlpSolver`].

use crate::{
    Layout, MpcError, MpcSettings, MpcSolution, Reference, check_inputs, objective,
    select_obstacles,
};
use nalgebra::DMatrix;
use sidestep_geometry::Obstacle;
use sidestep_robot::RobotModel;
use sidestep_solvers::{NlpProblem, NlpSolver};
use std::cell::RefCell;
use std::time::Instant;

/// Nonlinear cf-MPC on an NLP backend `B` (SPEC §5 "NMPC"): the nonlinear
/// dynamics as equality constraints and `|p_k − c_j(k)|² + δ_j ≥ R_j²` for
/// k = 1..N (δ in m²). The returned states are rolled out from `x0` with the
/// model and the returned inputs, so they satisfy the dynamics exactly; `J`
/// is evaluated there.
pub struct NonlinearMpc<B: NlpSolver> {
    model: Box<dyn RobotModel>,
    settings: MpcSettings,
    layout: Layout,
    backend: B,
    selected: Vec<(f64, usize)>,
    /// Per (step, slot): centre and R², or None when the slot is empty.
    table: Vec<Option<(f64, f64, f64)>>,
    scratch: RefCell<(DMatrix<f64>, DMatrix<f64>)>,
    z0: Vec<f64>,
    warm: Option<(Vec<f64>, Vec<usize>)>,
    solution: MpcSolution,
}

impl<B: NlpSolver> NonlinearMpc<B> {
    /// An NMPC for `model` and `settings` solved by `backend`.
    ///
    /// # Errors
    /// Invalid settings.
    pub fn new(
        model: Box<dyn RobotModel>,
        settings: MpcSettings,
        backend: B,
    ) -> Result<Self, MpcError> {
        settings.validate(model.as_ref())?;
        let m = model.input_dim();
        let layout = Layout::new(&settings, m);
        Ok(Self {
            scratch: RefCell::new((DMatrix::zeros(3, 3), DMatrix::zeros(3, m))),
            model,
            layout,
            backend,
            selected: Vec::new(),
            table: vec![None; layout.n * layout.k],
            z0: vec![0.0; layout.vars()],
            warm: None,
            solution: MpcSolution::empty(),
            settings,
        })
    }

    /// The settings.
    #[must_use]
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// Drops the warm start: the next solve starts from the reference.
    pub fn forget_warm_start(&mut self) {
        self.warm = None;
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
        x0: &[f64],
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<&MpcSolution, MpcError> {
        let t0 = Instant::now();
        let lay = self.layout;
        check_inputs(&self.settings, lay.m, x0, reference)?;
        let mut reference = reference.clone();
        reference.unwrap_headings(x0[2]);
        let radius = self.model.radius();
        select_obstacles(
            &self.settings,
            radius,
            &reference,
            obstacles,
            &mut self.selected,
        );
        for k in 1..=lay.n {
            for slot in 0..lay.k {
                self.table[(k - 1) * lay.k + slot] = self.selected.get(slot).map(|&(_, j)| {
                    let o = &obstacles[j];
                    let c = o.center_at(k as f64 * self.settings.dt);
                    let r = o.radius() + radius;
                    (c.x, c.y, r * r)
                });
            }
        }
        // First guess.
        let ids: Vec<usize> = self.selected.iter().map(|e| e.1).collect();
        match &self.warm {
            Some((z, prev)) if *prev == ids => self.z0.copy_from_slice(z),
            _ => {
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
                // Slacks that make the reference feasible for the discs.
                for slot in 0..lay.k {
                    let need = (1..=lay.n)
                        .filter_map(|k| {
                            self.table[(k - 1) * lay.k + slot].map(|(cx, cy, r2)| {
                                let s = reference.x[k];
                                r2 - (s[0] - cx).powi(2) - (s[1] - cy).powi(2)
                            })
                        })
                        .fold(0.0f64, f64::max);
                    self.z0[lay.d(slot)] = need;
                }
            }
        }
        let problem = Nmpc {
            model: self.model.as_ref(),
            settings: &self.settings,
            lay,
            x0,
            reference: &reference,
            table: &self.table,
            scratch: &self.scratch,
        };
        // Inputs and slacks are the tail of z: the condensed form's variables.
        let tail = lay.u(0);
        let condensed = self.backend.prefers_condensed();
        let nlp = if condensed {
            let single = Condensed {
                full: &problem,
                sens: RefCell::new(vec![0.0; 3 * lay.m * lay.n * lay.n]),
            };
            self.backend.solve(&single, &self.z0[tail..])?
        } else {
            self.backend.solve(&problem, &self.z0)?
        };
        let offset = if condensed { 0 } else { tail };
        let sol = &mut self.solution;
        sol.status = nlp.status;
        sol.iterations = nlp.qp_iterations;
        sol.u.clear();
        sol.u
            .extend_from_slice(&nlp.z[offset..offset + lay.m * lay.n]);
        let slacks = &nlp.z[offset + lay.m * lay.n..];
        // Roll the inputs out through the model: exact dynamics.
        sol.x.clear();
        let mut state = [x0[0], x0[1], x0[2]];
        let mut next = [0.0; 3];
        for k in 0..lay.n {
            self.model.step(
                &state,
                &sol.u[k * lay.m..(k + 1) * lay.m],
                self.settings.dt,
                &mut next,
            );
            sol.x.push(next);
            state = next;
        }
        sol.slack.clear();
        sol.slack.resize(obstacles.len(), 0.0);
        for (slot, &(_, j)) in self.selected.iter().enumerate() {
            sol.slack[j] = slacks[slot].max(0.0);
        }
        let active: Vec<f64> = self.selected.iter().map(|&(_, j)| sol.slack[j]).collect();
        sol.objective = objective(&self.settings, &reference, &sol.x, &sol.u, &active);
        // Warm start: shifted by one step.
        let mut w = self.z0.clone();
        for k in 1..=lay.n {
            w[lay.x(k)..lay.x(k) + 3].copy_from_slice(&sol.x[k - 1]);
        }
        w[tail..tail + lay.m * lay.n].copy_from_slice(&sol.u);
        w[tail + lay.m * lay.n..].copy_from_slice(slacks);
        lay.shift(&mut w);
        self.warm = sol.status.is_success().then_some((w, ids));
        sol.solve_time = t0.elapsed();
        Ok(&self.solution)
    }
}

/// The NLP of one tick.
struct Nmpc<'a> {
    model: &'a dyn RobotModel,
    settings: &'a MpcSettings,
    lay: Layout,
    x0: &'a [f64],
    reference: &'a Reference,
    table: &'a [Option<(f64, f64, f64)>],
    scratch: &'a RefCell<(DMatrix<f64>, DMatrix<f64>)>,
}

impl Nmpc<'_> {
    fn state<'z>(&'z self, z: &'z [f64], k: usize) -> &'z [f64] {
        if k == 0 {
            self.x0
        } else {
            &z[self.lay.x(k)..self.lay.x(k) + 3]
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
        let mut next = [0.0; 3];
        for k in 0..lay.n {
            let u = &z[lay.u(k)..lay.u(k) + lay.m];
            self.model
                .step(self.state(z, k), u, self.settings.dt, &mut next);
            for i in 0..3 {
                c[3 * k + i] = z[lay.x(k + 1) + i] - next[i];
            }
        }
        let n3 = 3 * lay.n;
        for k in 1..=lay.n {
            for slot in 0..lay.k {
                let r = (k - 1) * lay.k + slot;
                c[n3 + r] = match self.table[r] {
                    Some((cx, cy, r2)) => {
                        let (dx, dy) = (z[lay.x(k)] - cx, z[lay.x(k) + 1] - cy);
                        dx * dx + dy * dy + z[lay.d(slot)] - r2
                    }
                    None => 0.0,
                };
            }
        }
    }

    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        let lay = self.lay;
        let mut p = Vec::new();
        for k in 0..lay.n {
            for i in 0..3 {
                p.push((3 * k + i, lay.x(k + 1) + i));
                if k >= 1 {
                    p.extend((0..3).map(|c| (3 * k + i, lay.x(k) + c)));
                }
                p.extend((0..lay.m).map(|c| (3 * k + i, lay.u(k) + c)));
            }
        }
        let n3 = 3 * lay.n;
        for k in 1..=lay.n {
            for slot in 0..lay.k {
                let row = n3 + (k - 1) * lay.k + slot;
                p.extend([(row, lay.x(k)), (row, lay.x(k) + 1), (row, lay.d(slot))]);
            }
        }
        p
    }

    fn jacobian_values(&self, z: &[f64], v: &mut [f64]) {
        let lay = self.lay;
        let mut t = 0;
        let mut put = |x: f64| {
            v[t] = x;
            t += 1;
        };
        let mut guard = self.scratch.borrow_mut();
        let (a, b) = &mut *guard;
        for k in 0..lay.n {
            let u = &z[lay.u(k)..lay.u(k) + lay.m];
            self.model
                .jacobians(self.state(z, k), u, self.settings.dt, a, b);
            for i in 0..3 {
                put(1.0);
                if k >= 1 {
                    for c in 0..3 {
                        put(-a[(i, c)]);
                    }
                }
                for c in 0..lay.m {
                    put(-b[(i, c)]);
                }
            }
        }
        for k in 1..=lay.n {
            for slot in 0..lay.k {
                match self.table[(k - 1) * lay.k + slot] {
                    Some((cx, cy, _)) => {
                        put(2.0 * (z[lay.x(k)] - cx));
                        put(2.0 * (z[lay.x(k) + 1] - cy));
                        put(1.0);
                    }
                    None => {
                        put(0.0);
                        put(0.0);
                        put(0.0);
                    }
                }
            }
        }
    }

    fn hessian_pattern(&self) -> Vec<(usize, usize)> {
        let lay = self.lay;
        let mut p = Vec::new();
        for k in 0..=lay.n {
            let vars = stage_vars(lay, k);
            for a in 0..vars.len() {
                for b in a..vars.len() {
                    p.push((vars[a].min(vars[b]), vars[a].max(vars[b])));
                }
            }
        }
        p.extend((0..lay.k).map(|s| (lay.d(s), lay.d(s))));
        p
    }

    fn hessian_values(&self, z: &[f64], y: &[f64], v: &mut [f64]) {
        let lay = self.lay;
        let (m, dt) = (lay.m, self.settings.dt);
        let n3 = 3 * lay.n;
        let mut t = 0;
        let mut block = DMatrix::zeros(3 + m, 3 + m);
        let mut curv = DMatrix::zeros(3 + m, 3 + m);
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
                    if self.table[(k - 1) * lay.k + slot].is_some() {
                        let yk = y[n3 + (k - 1) * lay.k + slot];
                        block[(0, 0)] += 2.0 * yk;
                        block[(1, 1)] += 2.0 * yk;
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
                self.model
                    .weighted_hessian(self.state(z, k), u, dt, &w, &mut curv);
                for a in 0..3 + m {
                    for b in 0..3 + m {
                        if !has_x && (a < 3 || b < 3) {
                            continue;
                        }
                        block[(a, b)] += curv[(a, b)];
                    }
                }
            }
            let local: Vec<usize> = (0..3)
                .filter(|_| has_x)
                .chain((3..3 + m).filter(|_| has_u))
                .collect();
            let sub = block.select_rows(&local).select_columns(&local);
            let psd = project_psd(sub);
            for a in 0..local.len() {
                for b in a..local.len() {
                    v[t] = psd[(a, b)];
                    t += 1;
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
fn stage_vars(lay: Layout, k: usize) -> Vec<usize> {
    let mut v = Vec::new();
    if k >= 1 {
        v.extend(lay.x(k)..lay.x(k) + 3);
    }
    if k < lay.n {
        v.extend(lay.u(k)..lay.u(k) + lay.m);
    }
    v
}

/// The nearest positive semi-definite matrix (eigenvalues clipped at a small
/// floor); an already PSD block is returned unchanged.
fn project_psd(h: DMatrix<f64>) -> DMatrix<f64> {
    let floor = 1e-9;
    let eig = h.clone().symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= floor) {
        return h;
    }
    let clipped = eig.eigenvalues.map(|l| l.max(floor));
    &eig.eigenvectors * DMatrix::from_diagonal(&clipped) * eig.eigenvectors.transpose()
}

/// The condensed (single-shooting) form of [`Nmpc`]: variables `u` and `δ`,
/// states rolled out from `x0`, only the obstacle rows as constraints.
/// Derivatives come from forward sensitivities `S_k = ∂X_k/∂u`.
struct Condensed<'a, 'b> {
    full: &'b Nmpc<'a>,
    /// `S_k` for k = 1..N, each 3 × (m·N), row-major.
    sens: RefCell<Vec<f64>>,
}

impl Condensed<'_, '_> {
    /// The full variable vector `(X(u), u, δ)` for condensed variables `w`.
    fn expand(&self, w: &[f64]) -> Vec<f64> {
        let lay = self.full.lay;
        let mut z = vec![0.0; lay.vars()];
        z[lay.u(0)..].copy_from_slice(w);
        let mut state = [self.full.x0[0], self.full.x0[1], self.full.x0[2]];
        let mut next = [0.0; 3];
        for k in 0..lay.n {
            let u = &w[k * lay.m..(k + 1) * lay.m];
            self.full
                .model
                .step(&state, u, self.full.settings.dt, &mut next);
            z[lay.x(k + 1)..lay.x(k + 1) + 3].copy_from_slice(&next);
            state = next;
        }
        z
    }

    /// Fills the sensitivities along the rollout `z`.
    fn sensitivities(&self, z: &[f64]) {
        let lay = self.full.lay;
        let nu = lay.m * lay.n;
        let mut s = self.sens.borrow_mut();
        s.iter_mut().for_each(|v| *v = 0.0);
        let mut guard = self.full.scratch.borrow_mut();
        let (a, b) = &mut *guard;
        for k in 0..lay.n {
            let u = &z[lay.u(k)..lay.u(k) + lay.m];
            self.full
                .model
                .jacobians(self.full.state(z, k), u, self.full.settings.dt, a, b);
            // S_{k+1} = A_k S_k + B_k E_k (S_0 = 0).
            let (prev, cur) = s.split_at_mut(3 * nu * k);
            let cur = &mut cur[..3 * nu];
            if k >= 1 {
                let sp = &prev[3 * nu * (k - 1)..];
                for i in 0..3 {
                    for col in 0..nu {
                        cur[i * nu + col] = (0..3).map(|c| a[(i, c)] * sp[c * nu + col]).sum();
                    }
                }
            }
            for i in 0..3 {
                for c in 0..lay.m {
                    cur[i * nu + k * lay.m + c] += b[(i, c)];
                }
            }
        }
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
        let (mut lo, mut hi) = (vec![0.0; lay.vars()], vec![0.0; lay.vars()]);
        self.full.variable_bounds(&mut lo, &mut hi);
        lower.copy_from_slice(&lo[lay.u(0)..]);
        upper.copy_from_slice(&hi[lay.u(0)..]);
    }

    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        let lay = self.full.lay;
        let rows = self.full.m();
        let (mut lo, mut hi) = (vec![0.0; rows], vec![0.0; rows]);
        self.full.constraint_bounds(&mut lo, &mut hi);
        lower.copy_from_slice(&lo[3 * lay.n..]);
        upper.copy_from_slice(&hi[3 * lay.n..]);
    }

    fn cost(&self, w: &[f64]) -> f64 {
        self.full.cost(&self.expand(w))
    }

    fn gradient(&self, w: &[f64], g: &mut [f64]) {
        let lay = self.full.lay;
        let nu = lay.m * lay.n;
        let z = self.expand(w);
        let mut gz = vec![0.0; lay.vars()];
        self.full.gradient(&z, &mut gz);
        self.sensitivities(&z);
        let s = self.sens.borrow();
        g.copy_from_slice(&gz[lay.u(0)..]);
        for k in 1..=lay.n {
            let sk = &s[3 * nu * (k - 1)..3 * nu * k];
            for i in 0..3 {
                let gx = gz[lay.x(k) + i];
                for col in 0..nu {
                    g[col] += gx * sk[i * nu + col];
                }
            }
        }
    }

    fn constraints(&self, w: &[f64], c: &mut [f64]) {
        let lay = self.full.lay;
        let z = self.expand(w);
        let mut all = vec![0.0; self.full.m()];
        self.full.constraints(&z, &mut all);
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

    fn jacobian_values(&self, w: &[f64], v: &mut [f64]) {
        let lay = self.full.lay;
        let nu = lay.m * lay.n;
        let z = self.expand(w);
        self.sensitivities(&z);
        let s = self.sens.borrow();
        let mut t = 0;
        for k in 1..=lay.n {
            let sk = &s[3 * nu * (k - 1)..3 * nu * k];
            for slot in 0..lay.k {
                let entry = self.full.table[(k - 1) * lay.k + slot];
                let (gx, gy, gd) = match entry {
                    Some((cx, cy, _)) => {
                        (2.0 * (z[lay.x(k)] - cx), 2.0 * (z[lay.x(k) + 1] - cy), 1.0)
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
        (0..self.n()).map(|i| (i, i)).collect()
    }

    fn hessian_values(&self, _w: &[f64], _y: &[f64], v: &mut [f64]) {
        // First-order backends do not use it; a diagonal bound for the others.
        let lay = self.full.lay;
        for (i, x) in v.iter_mut().enumerate() {
            *x = if i < lay.m * lay.n {
                2.0 * self.full.settings.r[i % lay.m] + 1.0
            } else {
                2.0 * self.full.settings.rho
            };
        }
    }
}
