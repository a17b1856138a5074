//! LMPC: the QP of SPEC §5 with a sparsity pattern fixed at construction.

use crate::obstacles::ABSENT;
use crate::qp_buffers::QpBuffers;
use crate::{Layout, MpcError, MpcSettings, MpcSolution, Reference, TickInputs, finish_tick};
use sidestep_geometry::Obstacle;
use sidestep_robot::RobotModel;
use sidestep_solvers::{CscMatrix, QpProblem, QpSettings, QpSolver, csc_from_pattern};
use std::sync::Arc;
use std::time::Instant;

/// Linear cf-MPC on a QP backend `S` (SPEC §5 "LMPC").
///
/// Dynamics are linearised about the reference, obstacle discs become
/// tangent half-planes `n·(p_k − c_j(k)) ≥ R_j − δ_j` with `n` the unit
/// normal of SPEC §5 (the SPEC's `V·(p − c) ≥ |V|(R − δ)` divided by `|V|`:
/// the same feasible set, better scaled). Rows for `max_obstacles` obstacles
/// are reserved; absent ones are zero with bounds ±1e30.
pub struct LinearMpc<S: QpSolver> {
    asm: Assembly,
    solver: S,
    active: Vec<f64>,
    inputs: TickInputs,
    solution: MpcSolution,
}

/// The QP's data and its assembly: everything but the solver, so that the
/// structure exists before the solver is set up (once) on it.
struct Assembly {
    model: Arc<dyn RobotModel>,
    settings: MpcSettings,
    layout: Layout,
    qp: QpBuffers,
}

impl<S: QpSolver> LinearMpc<S> {
    /// Builds the QP structure for `model` and `settings` with the default
    /// QP settings (tolerance 1e-8).
    ///
    /// # Errors
    /// Invalid settings or a backend setup failure.
    pub fn new(model: Arc<dyn RobotModel>, settings: MpcSettings) -> Result<Self, MpcError> {
        Self::with_qp_settings(model, settings, QpSettings::default())
    }

    /// As [`LinearMpc::new`] with explicit QP settings.
    ///
    /// # Errors
    /// Invalid settings or a backend setup failure.
    pub fn with_qp_settings(
        model: Arc<dyn RobotModel>,
        settings: MpcSettings,
        qp: QpSettings,
    ) -> Result<Self, MpcError> {
        settings.validate(model.as_ref())?;
        let m = model.input_dim();
        let layout = Layout::new(&settings, m);
        let mut asm = Assembly {
            model,
            layout,
            qp: QpBuffers::new(layout.vars(), layout.rows()),
            settings,
        };
        // The structure, from a neutral tick: zero state and reference.
        let reference = Reference {
            x: vec![[0.0; 3]; layout.n + 1],
            u: vec![0.0; layout.n * m],
            input_dim: m,
        };
        let mut triplets = Vec::new();
        let empty = TickInputs::default();
        asm.assemble(&[0.0; 3], &reference, &empty, &mut |r, c, v| {
            triplets.push((r, c, v))
        });
        let pattern: Vec<(usize, usize)> = triplets.iter().map(|&(r, c, _)| (r, c)).collect();
        let (mut a, perm) = csc_from_pattern(layout.rows(), layout.vars(), &pattern);
        for (t, &(_, _, v)) in triplets.iter().enumerate() {
            a.nzval[perm[t]] = v;
        }
        asm.qp.perm = perm;
        asm.qp.emitted = vec![0.0; triplets.len()];
        asm.qp.a_values = a.nzval.clone();
        // Obstacle rows are one-sided (finite lower bound) in the structure.
        for r in layout.row_obstacle(1, 0)..layout.rows() {
            asm.qp.l[r] = 0.0;
            asm.qp.u[r] = f64::INFINITY;
        }
        let (q, l, u) = (asm.qp.q.clone(), asm.qp.l.clone(), asm.qp.u.clone());
        let problem = QpProblem::new(asm.hessian(), q, a, l, u)?;
        let solver = S::setup(&problem, &qp)?;
        Ok(Self {
            asm,
            solver,
            active: Vec::new(),
            inputs: TickInputs::default(),
            solution: MpcSolution::empty(),
        })
    }

    /// The settings.
    #[must_use]
    pub fn settings(&self) -> &MpcSettings {
        &self.asm.settings
    }

    /// Drops the warm start: the next solve starts from the reference.
    pub fn forget_warm_start(&mut self) {
        self.asm.qp.forget_warm_start();
    }

    /// The robot model.
    #[must_use]
    pub fn model(&self) -> &dyn RobotModel {
        self.asm.model.as_ref()
    }

    /// The QP backend.
    #[must_use]
    pub fn backend(&self) -> &S {
        &self.solver
    }

    /// The QP that [`LinearMpc::solve`] hands its backend for this tick, as
    /// data (rows of absent obstacle slots included, with bounds ±1e30):
    /// for exporting the LMPC's problems and for solving them with another
    /// interface. Allocates; not for the control loop.
    ///
    /// # Errors
    /// As [`LinearMpc::solve`].
    pub fn qp_problem(
        &mut self,
        x0: &[f64; 3],
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<QpProblem, MpcError> {
        let radius = self.asm.model.radius();
        let m = self.asm.layout.m;
        self.inputs
            .begin(&self.asm.settings, m, radius, x0, reference, obstacles)?;
        let inputs = std::mem::take(&mut self.inputs);
        let mut triplets = Vec::new();
        self.asm
            .assemble(x0, &inputs.reference, &inputs, &mut |r, c, v| {
                triplets.push((r, c, v))
            });
        self.inputs = inputs;
        let pattern: Vec<(usize, usize)> = triplets.iter().map(|&(r, c, _)| (r, c)).collect();
        let lay = self.asm.layout;
        let (mut a, perm) = csc_from_pattern(lay.rows(), lay.vars(), &pattern);
        for (t, &(_, _, v)) in triplets.iter().enumerate() {
            a.nzval[perm[t]] = v;
        }
        let qp = &self.asm.qp;
        Ok(QpProblem::new(
            self.asm.hessian(),
            qp.q.clone(),
            a,
            qp.l.clone(),
            qp.u.clone(),
        )?)
    }

    /// Solves one tick from state `x0` along `reference` among `obstacles`
    /// (radii not inflated; the model's radius is added).
    ///
    /// # Errors
    /// Wrong dimensions or non-finite input; solver statuses are data.
    pub fn solve(
        &mut self,
        x0: &[f64; 3],
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<&MpcSolution, MpcError> {
        let t0 = Instant::now();
        let l = self.asm.layout;
        let radius = self.asm.model.radius();
        self.inputs
            .begin(&self.asm.settings, l.m, radius, x0, reference, obstacles)?;
        let mut inputs = std::mem::take(&mut self.inputs);
        let reference = &inputs.reference;
        let mut emitted = std::mem::take(&mut self.asm.qp.emitted);
        let mut t = 0;
        self.asm.assemble(x0, reference, &inputs, &mut |_, _, v| {
            emitted[t] = v;
            t += 1;
        });
        self.asm.qp.emitted = emitted;
        let qp = self.asm.qp.solve(&mut self.solver)?;
        let sol = &mut self.solution;
        sol.status = qp.status;
        sol.iterations = qp.iterations;
        sol.x.clear();
        sol.x.extend((1..=l.n).map(|k| {
            let i = l.x(k);
            [qp.x[i], qp.x[i + 1], qp.x[i + 2]]
        }));
        sol.u.clear();
        sol.u.extend_from_slice(&qp.x[l.u(0)..l.u(0) + l.m * l.n]);
        inputs.lmpc_need(x0, &sol.x);
        finish_tick(
            &self.asm.settings,
            &inputs,
            obstacles.len(),
            |slot| inputs.need[slot],
            &mut self.active,
            sol,
        );
        // Warm start for the next solve: the primal, moved forward as the
        // settings say (`MpcSettings::warm_start`).
        let warm = self.asm.settings.warm_start;
        let steps = warm.steps(self.asm.settings.dt);
        self.asm.qp.keep_warm(
            &qp.x,
            &qp.y,
            sol.status.is_success() && steps.is_some(),
            |x, _| l.advance(x, steps.unwrap_or(0.0)),
        );
        self.inputs = inputs;
        sol.solve_time = t0.elapsed();
        Ok(&self.solution)
    }
}

impl Assembly {
    /// Diagonal Hessian `2·diag(Q…, R…, ρ…)`, upper triangular CSC.
    fn hessian(&self) -> CscMatrix<f64> {
        let l = self.layout;
        let mut diag = Vec::with_capacity(l.vars());
        for _ in 0..l.n {
            diag.extend(self.settings.q.iter().map(|w| 2.0 * w));
        }
        for _ in 0..l.n {
            diag.extend(self.settings.r.iter().map(|w| 2.0 * w));
        }
        diag.extend(std::iter::repeat_n(2.0 * self.settings.rho, l.k));
        let n = diag.len();
        CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), diag)
    }

    /// Emits every entry of A in a fixed order with its value for this tick,
    /// and writes `q`, `l`, `u`. The order never depends on the data, so
    /// the same call serves for the pattern and for the values (`inputs`
    /// with no rows: every slot empty).
    fn assemble(
        &mut self,
        x0: &[f64; 3],
        reference: &Reference,
        inputs: &TickInputs,
        sink: &mut dyn FnMut(usize, usize, f64),
    ) {
        let lay = self.layout;
        let (n, m, dt) = (lay.n, lay.m, self.settings.dt);
        // Dynamics: X_{k+1} − A_k X_k − B_k u_k = f_d(r_k) − A_k X_r,k − B_k u_r,k
        // (for k = 0 the known X_0 moves to the right-hand side).
        for k in 0..n {
            let (xr, ur) = (&reference.x[k], reference.u_at(k));
            let (a, b) = self.model.jacobians(xr, ur, dt);
            let f = self.model.step(xr, ur, dt);
            for i in 0..3 {
                sink(3 * k + i, lay.x(k + 1) + i, 1.0);
                if k >= 1 {
                    for c in 0..3 {
                        sink(3 * k + i, lay.x(k) + c, -a[(i, c)]);
                    }
                }
                for c in 0..m {
                    sink(3 * k + i, lay.u(k) + c, -b[(i, c)]);
                }
                let mut rhs = f[i];
                for c in 0..m {
                    rhs -= b[(i, c)] * ur[c];
                }
                for c in 0..3 {
                    let base = if k == 0 { x0[c] - xr[c] } else { -xr[c] };
                    rhs += a[(i, c)] * base;
                }
                self.qp.l[3 * k + i] = rhs;
                self.qp.u[3 * k + i] = rhs;
            }
        }
        // Input bounds.
        for k in 0..n {
            for i in 0..m {
                let row = lay.row_bound(k, i);
                sink(row, lay.u(k) + i, 1.0);
                self.qp.l[row] = self.settings.bounds.min()[i];
                self.qp.u[row] = self.settings.bounds.max()[i];
            }
        }
        // Slacks are non-negative.
        for j in 0..lay.k {
            let row = lay.row_slack(j);
            sink(row, lay.d(j), 1.0);
            self.qp.l[row] = 0.0;
            self.qp.u[row] = f64::INFINITY;
        }
        // Obstacle half-planes n·p_k + δ_j ≥ R_j + n·c_j(k), and the rows
        // of F and the zones, k = 1..N.
        for k in 1..=n {
            for slot in 0..lay.k {
                let row = lay.row_obstacle(k, slot);
                match inputs.row(k, slot) {
                    Some(r) => {
                        let (nrm, bound) = r.half_plane(reference.x[k], x0);
                        sink(row, lay.x(k), nrm.x);
                        sink(row, lay.x(k) + 1, nrm.y);
                        sink(row, lay.d(slot), 1.0);
                        self.qp.l[row] = bound;
                        self.qp.u[row] = f64::INFINITY;
                    }
                    None => {
                        sink(row, lay.x(k), 0.0);
                        sink(row, lay.x(k) + 1, 0.0);
                        sink(row, lay.d(slot), 0.0);
                        self.qp.l[row] = -ABSENT;
                        self.qp.u[row] = ABSENT;
                    }
                }
            }
        }
        // Linear cost: −2·Q·X_r for the states.
        for k in 1..=n {
            for i in 0..3 {
                self.qp.q[lay.x(k) + i] = -2.0 * self.settings.q[i] * reference.x[k][i];
            }
        }
    }
}
