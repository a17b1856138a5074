//! LMPC on the Riccati interior point: the QP of SPEC §5 kept in its stage
//! structure ([`OcpQp`]), solved in time linear in the horizon.

use crate::obstacles::Disc;
use crate::{MpcError, MpcSettings, MpcSolution, Reference, TickInputs, WarmStart, finish_tick};
use sidestep_geometry::Obstacle;
use sidestep_robot::RobotModel;
use sidestep_solvers::{OcpDims, OcpQp, QpSettings, RiccatiQp};
use std::sync::Arc;
use std::time::Instant;

/// Linear cf-MPC (SPEC §5 "LMPC", the same QP as [`crate::LinearMpc`]) on
/// [`RiccatiQp`]: states `X_1…X_N` and inputs per stage, the dynamics
/// linearised about the reference, one obstacle row per stage and slot
/// `n·p_k + δ_j ≥ R_j + n·c_j(k)` on the stage's state and the slot's slack
/// `δ_j` — the slacks are the problem's global variables. Slots with no
/// obstacle are free rows and cost nothing.
pub struct StagewiseLinearMpc {
    model: Arc<dyn RobotModel>,
    settings: MpcSettings,
    qp: OcpQp,
    solver: RiccatiQp,
    inputs: TickInputs,
    active: Vec<f64>,
    /// The last solution's inputs and slacks, the next solve's guess.
    guess_u: Vec<f64>,
    guess_p: Vec<f64>,
    warm: bool,
    solution: MpcSolution,
}

impl StagewiseLinearMpc {
    /// The structure for `model` and `settings`, tolerances 1e-8.
    ///
    /// # Errors
    /// Invalid settings.
    pub fn new(model: Arc<dyn RobotModel>, settings: MpcSettings) -> Result<Self, MpcError> {
        Self::with_qp_settings(model, settings, QpSettings::default())
    }

    /// As [`StagewiseLinearMpc::new`] with explicit solver settings.
    ///
    /// # Errors
    /// Invalid settings.
    pub fn with_qp_settings(
        model: Arc<dyn RobotModel>,
        settings: MpcSettings,
        qp_settings: QpSettings,
    ) -> Result<Self, MpcError> {
        settings.validate(model.as_ref())?;
        let (n, m, k) = (settings.horizon, model.input_dim(), settings.max_obstacles);
        let dims = OcpDims {
            horizon: n,
            nx: 3,
            nu: m,
            ng: k,
            np: k,
        };
        let mut qp = OcpQp::new(dims);
        // The fixed part: weights (the cost is Σ (X−X_r)ᵀQ(X−X_r) + uᵀRu +
        // ρ Σ δ², so the Hessian is 2·diag), input bounds, slacks ≥ 0, and
        // each row's slack.
        for s in 0..n {
            for i in 0..3 {
                qp.q[(s * 3 + i) * 3 + i] = 2.0 * settings.q[i];
            }
            for i in 0..m {
                qp.r[(s * m + i) * m + i] = 2.0 * settings.r[i];
                qp.u_lo[s * m + i] = settings.bounds.min()[i];
                qp.u_hi[s * m + i] = settings.bounds.max()[i];
            }
            for slot in 0..k {
                qp.eg[(s * k + slot) * k + slot] = 1.0;
            }
        }
        for slot in 0..k {
            qp.w[slot] = 2.0 * settings.rho;
            qp.p_lo[slot] = 0.0;
        }
        let solver = RiccatiQp::new(dims, qp_settings)?;
        Ok(Self {
            model,
            settings,
            qp,
            solver,
            inputs: TickInputs::default(),
            active: Vec::new(),
            guess_u: vec![0.0; n * m],
            guess_p: vec![0.0; k],
            warm: false,
            solution: MpcSolution::empty(),
        })
    }

    /// The settings.
    #[must_use]
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// The solver.
    #[must_use]
    pub fn backend(&self) -> &RiccatiQp {
        &self.solver
    }

    /// Drops the warm start: the next solve starts from the reference's
    /// inputs.
    pub fn forget_warm_start(&mut self) {
        self.warm = false;
    }

    /// The solver's time budget per solve (`None`: none).
    pub fn set_time_limit(&mut self, limit: Option<std::time::Duration>) {
        self.solver.set_time_limit(limit);
    }

    /// Solves one tick (as [`crate::LinearMpc::solve`]).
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
        let (n, m, k, dt) = (
            self.settings.horizon,
            self.model.input_dim(),
            self.settings.max_obstacles,
            self.settings.dt,
        );
        let radius = self.model.radius();
        self.inputs
            .begin(&self.settings, m, radius, x0, reference, obstacles)?;
        let inputs = std::mem::take(&mut self.inputs);
        let (reference, selected) = (&inputs.reference, &inputs.selected);
        let qp = &mut self.qp;
        qp.x0.copy_from_slice(x0);
        for s in 0..n {
            // X_{s+1} = A X_s + B u_s + f(r_s) − A X_r,s − B u_r,s.
            let (xr, ur) = (&reference.x[s], reference.u_at(s));
            let (a, b) = self.model.jacobians(xr, ur, dt);
            let f = self.model.step(xr, ur, dt);
            for i in 0..3 {
                let mut c = f[i];
                for j in 0..3 {
                    qp.a[(s * 3 + i) * 3 + j] = a[(i, j)];
                    c -= a[(i, j)] * xr[j];
                }
                for j in 0..m {
                    qp.b[(s * 3 + i) * m + j] = b[(i, j)];
                    c -= b[(i, j)] * ur[j];
                }
                qp.c[s * 3 + i] = c;
                // −2 Q X_r for X_{s+1} (block s).
                qp.qv[s * 3 + i] = -2.0 * self.settings.q[i] * reference.x[s + 1][i];
            }
            // Obstacle rows on X_{s+1}: n·p + δ ≥ bound, or free.
            for slot in 0..k {
                let row = s * k + slot;
                match Disc::of_slot(obstacles, selected, slot, radius, s + 1, dt) {
                    Some(disc) => {
                        let (nrm, bound) = disc.half_plane(reference.x[s + 1], x0);
                        qp.cg[row * 3] = nrm.x;
                        qp.cg[row * 3 + 1] = nrm.y;
                        qp.g_lo[row] = bound;
                    }
                    None => {
                        qp.cg[row * 3] = 0.0;
                        qp.cg[row * 3 + 1] = 0.0;
                        qp.g_lo[row] = f64::NEG_INFINITY;
                    }
                }
            }
        }
        let guess = if self.warm {
            (&self.guess_u[..], &self.guess_p[..])
        } else {
            (&reference.u[..], &self.guess_p[..0])
        };
        let result = self.solver.solve(&self.qp, Some(guess));
        let ocp = match result {
            Ok(s) => s,
            Err(e) => {
                self.inputs = inputs;
                return Err(MpcError::Solver(e));
            }
        };
        let sol = &mut self.solution;
        sol.status = ocp.status;
        sol.iterations = ocp.iterations;
        sol.x.clear();
        sol.x
            .extend((0..n).map(|s| [ocp.x[3 * s], ocp.x[3 * s + 1], ocp.x[3 * s + 2]]));
        sol.u.clear();
        sol.u.extend_from_slice(&ocp.u);
        finish_tick(
            &self.settings,
            reference,
            selected,
            obstacles.len(),
            |slot| ocp.p[slot],
            &mut self.active,
            sol,
        );
        // The next guess: these inputs (shifted by a step unless the
        // settings keep them) and slacks.
        let warm = self.settings.warm_start;
        self.warm = sol.status.is_success() && warm != WarmStart::Off;
        if self.warm {
            self.guess_u.copy_from_slice(&ocp.u);
            if warm == WarmStart::Shift && n > 1 {
                self.guess_u.copy_within(m.., 0);
            }
            self.guess_p.copy_from_slice(&ocp.p);
        }
        self.inputs = inputs;
        sol.solve_time = t0.elapsed();
        Ok(&self.solution)
    }
}
