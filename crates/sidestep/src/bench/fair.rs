//! Fair wrappers: each third-party QP backend against the library's own
//! interface on the same QPs.
//!
//! The problems are the harvested LMPC ticks as a file states them. Ours
//! is the backend's whole tick, cold (a fresh tracker, setup not timed):
//! assembling the QP, handing over its values, the solve and reading the
//! solution back. The reference is the library alone
//! ([`sidestep_solvers::reference`]): the same QP stated as its users
//! state it (rows with no finite side left out), the library's default
//! settings with the backend's tolerances, and only its `solve()` timed
//! (OSQP: the tick's update of A, q and bounds and `solve()`, since OSQP
//! factors at setup and again on a new A) —
//! a stricter reference than the library's Python package, which adds the
//! interpreter's overhead to the same Rust or C solve. PANOC's reference is
//! optimization_engine's own `AlmFactory` for the augmented Lagrangian's ψ
//! and ∇ψ (what the crate's users write), against ours on kept buffers,
//! each the whole NMPC tick on the same condensed NLP from the same start
//! ([`sidestep_solvers::Panoc::with_factory`]). Each side is the median of
//! [`REPEATS`] runs. IPOPT's comparison, through CasADi, is a Python
//! script (`benches/fair/ipopt_casadi.py`) that adds its rows to a report.

use super::mpc::{Sequence, Tick};
use super::{BenchSpec, Progress, quantile};
use serde::Serialize;
use sidestep_mpc::{Backend, Form, LinearMpc, QP_MPC};
use sidestep_solvers::reference::ReferenceSolve;
use sidestep_solvers::{ClarabelQp, QpProblem, QpSettings};
use std::time::Instant;

/// Runs of each side per problem.
pub const REPEATS: usize = 5;

/// At most this many problems per horizon.
const PROBLEMS: usize = 40;

/// One backend against its library on one horizon's problems.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FairRow {
    /// Backend (`clarabel`, `osqp`).
    pub backend: &'static str,
    /// The reference: the library and how it is called.
    pub reference: &'static str,
    /// N.
    pub horizon: usize,
    /// Problems compared.
    pub problems: usize,
    /// Median over the problems of the backend's median time (µs).
    pub ours_us: f64,
    /// The same for the reference (µs).
    pub reference_us: f64,
    /// Median over the problems of ours / reference (1.1: 10 % slower).
    pub ratio: f64,
    /// Largest difference of an input between the two answers.
    pub max_input_difference: f64,
}

/// How a backend's reference is run on one horizon's problems.
#[derive(Clone, Copy)]
enum Side {
    /// A QP backend against the library's own call on the same QP.
    Qp(fn(&QpProblem, &QpSettings) -> ReferenceSolve),
    /// PANOC against optimization_engine's own `AlmFactory`.
    Panoc,
}

pub(crate) fn compare(
    spec: &BenchSpec,
    sets: &[Sequence],
    progress: &mut dyn FnMut(Progress<'_>),
) -> Vec<FairRow> {
    let mut candidates: Vec<(Backend, &'static str, Side)> = Vec::new();
    if spec.backends.contains(&Backend::CLARABEL) {
        let clarabel = Side::Qp(sidestep_solvers::reference::clarabel);
        candidates.push((
            Backend::CLARABEL,
            "Clarabel's DefaultSolver::solve",
            clarabel,
        ));
    }
    #[cfg(feature = "osqp")]
    if spec.backends.contains(&Backend::OSQP) {
        let osqp = Side::Qp(sidestep_solvers::reference::osqp);
        candidates.push((Backend::OSQP, "OSQP's update_A, q, bounds + solve", osqp));
    }
    if spec.backends.contains(&Backend::PANOC) {
        candidates.push((
            Backend::PANOC,
            "optimization_engine's AlmFactory",
            Side::Panoc,
        ));
    }
    let mut rows = Vec::new();
    let total = (candidates.len() * spec.horizons.len()) as u64;
    let mut done = 0;
    for &(backend, reference, side) in &candidates {
        for &n in &spec.horizons {
            let mut tally = Tally::default();
            let measured = match side {
                Side::Qp(solve) => qp(backend, solve, n, sets, &mut tally),
                Side::Panoc => panoc(n, sets, &mut tally),
            };
            if measured.is_some() {
                rows.extend(tally.row(backend.name(), reference, n));
            }
            done += 1;
            progress(Progress {
                stage: "fair",
                done,
                total,
            });
        }
    }
    rows
}

/// Per problem, each side's median time and the largest input difference.
#[derive(Default)]
struct Tally {
    ours: Vec<f64>,
    reference: Vec<f64>,
    ratios: Vec<f64>,
    max_du: f64,
}

impl Tally {
    /// One problem: `REPEATS` times of each side (µs) and both answers.
    fn add(&mut self, mut ours: Vec<f64>, mut theirs: Vec<f64>, u: &[f64], v: &[f64]) {
        for (a, b) in u.iter().zip(v) {
            self.max_du = self.max_du.max((a - b).abs());
        }
        let (o, r) = (quantile(&mut ours, 0.5), quantile(&mut theirs, 0.5));
        self.ours.push(o);
        self.reference.push(r);
        self.ratios.push(o / r);
    }

    fn row(mut self, backend: &'static str, reference: &'static str, n: usize) -> Option<FairRow> {
        (!self.ratios.is_empty()).then(|| FairRow {
            backend,
            reference,
            horizon: n,
            problems: self.ratios.len(),
            ours_us: quantile(&mut self.ours, 0.5),
            reference_us: quantile(&mut self.reference, 0.5),
            ratio: quantile(&mut self.ratios, 0.5),
            max_input_difference: self.max_du,
        })
    }
}

/// The first `count` harvested ticks at horizon `n`.
fn ticks(sets: &[Sequence], n: usize, count: usize) -> impl Iterator<Item = (&Sequence, &Tick)> {
    sets.iter()
        .filter(move |s| s.horizon == n)
        .flat_map(|s| s.ticks.iter().map(move |t| (s, t)))
        .take(count)
}

/// A QP backend's whole cold tick against `solve`, the library's own call,
/// on the QP the tick hands it.
fn qp(
    backend: Backend,
    solve: fn(&QpProblem, &QpSettings) -> ReferenceSolve,
    n: usize,
    sets: &[Sequence],
    tally: &mut Tally,
) -> Option<()> {
    let Backend::Linear { settings, .. } = backend else {
        return None;
    };
    for (s, t) in ticks(sets, n, PROBLEMS) {
        let p = s.problem(t, Form::Linear);
        let robot = p.model.build(p.radius).ok()?;
        let mut exporter =
            LinearMpc::<ClarabelQp>::with_qp_settings(robot, p.settings.clone(), QP_MPC).ok()?;
        let qp = exporter
            .qp_problem(&p.x0, &p.reference, &p.obstacles)
            .ok()?;
        let mut ours = Vec::with_capacity(REPEATS);
        let mut theirs = Vec::with_capacity(REPEATS);
        let (mut u, mut x) = (Vec::new(), Vec::new());
        for _ in 0..REPEATS {
            let mut tracker = p.tracker(Some(backend)).ok()?;
            let t0 = Instant::now();
            let sol = tracker.solve(&p.x0, &p.reference, &p.obstacles).ok()?;
            ours.push(t0.elapsed().as_secs_f64() * 1e6);
            u = sol.u.clone();
            let r = solve(&qp, &settings);
            theirs.push(r.time.as_secs_f64() * 1e6);
            x = r.x;
        }
        // The sparse LMPC's variables: states X_1..N, then the inputs.
        let at = 3 * p.settings.horizon;
        tally.add(ours, theirs, &u, x.get(at..).unwrap_or_default());
    }
    Some(())
}

/// PANOC with our ψ and ∇ψ against optimization_engine's `AlmFactory`:
/// the same NMPC, NLP and first guess around either.
fn panoc(n: usize, sets: &[Sequence], tally: &mut Tally) -> Option<()> {
    use sidestep_mpc::{FirstGuess, Formulation, NonlinearMpc, PANOC_MPC};
    use sidestep_solvers::Panoc;
    for (s, t) in ticks(sets, n, PROBLEMS / 2) {
        let p = s.problem(t, Form::Nonlinear);
        let mut times = [Vec::new(), Vec::new()];
        let mut inputs = [Vec::new(), Vec::new()];
        for _ in 0..REPEATS {
            for (side, factory) in [false, true].into_iter().enumerate() {
                let robot = p.model.build(p.radius).ok()?;
                let solver = if factory {
                    Panoc::with_factory(PANOC_MPC)
                } else {
                    Panoc::new(PANOC_MPC)
                }
                .ok()?;
                let mut mpc = NonlinearMpc::new(
                    robot,
                    p.settings.clone(),
                    solver,
                    Formulation::Condensed,
                    FirstGuess::Lmpc,
                )
                .ok()?;
                let t0 = Instant::now();
                let sol = mpc.solve(&p.x0, &p.reference, &p.obstacles).ok()?;
                times[side].push(t0.elapsed().as_secs_f64() * 1e6);
                inputs[side] = sol.u.clone();
            }
        }
        let [ours, theirs] = times;
        tally.add(ours, theirs, &inputs[0], &inputs[1]);
    }
    Some(())
}
