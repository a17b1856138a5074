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

use super::mpc::Sequence;
use super::{BenchSpec, Progress, quantile};
use serde::Serialize;
use sidestep_mpc::{Backend, Form, LinearMpc, QP_MPC};
use sidestep_solvers::ClarabelQp;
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

pub(crate) fn compare(
    spec: &BenchSpec,
    sets: &[Sequence],
    progress: &mut dyn FnMut(Progress<'_>),
) -> Vec<FairRow> {
    let mut candidates: Vec<(Backend, &'static str)> = Vec::new();
    if spec.backends.contains(&Backend::CLARABEL) {
        candidates.push((Backend::CLARABEL, "Clarabel's DefaultSolver::solve"));
    }
    #[cfg(feature = "osqp")]
    if spec.backends.contains(&Backend::OSQP) {
        candidates.push((Backend::OSQP, "OSQP's update_A, q, bounds + solve"));
    }
    if spec.backends.contains(&Backend::PANOC) {
        candidates.push((Backend::PANOC, "optimization_engine's AlmFactory"));
    }
    let mut rows = Vec::new();
    let total = (candidates.len() * spec.horizons.len()) as u64;
    let mut done = 0;
    for &(backend, reference) in &candidates {
        for &n in &spec.horizons {
            if let Some(row) = one(backend, reference, n, sets) {
                rows.push(row);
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

fn one(backend: Backend, reference: &'static str, n: usize, sets: &[Sequence]) -> Option<FairRow> {
    let settings = match backend {
        Backend::Linear { settings, .. } => settings,
        Backend::Nonlinear { .. } => return panoc(reference, n, sets),
    };
    let mut ours_all = Vec::new();
    let mut ref_all = Vec::new();
    let mut ratios = Vec::new();
    let mut max_du = 0.0f64;
    let ticks = sets
        .iter()
        .filter(|s| s.horizon == n)
        .flat_map(|s| s.ticks.iter().map(move |t| (s, t)))
        .take(PROBLEMS);
    for (s, t) in ticks {
        let p = s.problem(t, Form::Linear);
        let robot = p.model.build(p.radius).ok()?;
        let mut exporter =
            LinearMpc::<ClarabelQp>::with_qp_settings(robot, p.settings.clone(), QP_MPC).ok()?;
        let qp = exporter
            .qp_problem(&p.x0, &p.reference, &p.obstacles)
            .ok()?;
        let mut ours = Vec::with_capacity(REPEATS);
        let mut theirs = Vec::with_capacity(REPEATS);
        let mut u = Vec::new();
        let mut x = Vec::new();
        for _ in 0..REPEATS {
            let mut tracker = p.tracker(Some(backend)).ok()?;
            let t0 = Instant::now();
            let sol = tracker.solve(&p.x0, &p.reference, &p.obstacles).ok()?;
            ours.push(t0.elapsed().as_secs_f64() * 1e6);
            u = sol.u.clone();
            let r = match backend.name() {
                #[cfg(feature = "osqp")]
                "osqp" => sidestep_solvers::reference::osqp(&qp, &settings),
                _ => sidestep_solvers::reference::clarabel(&qp, &settings),
            };
            theirs.push(r.time.as_secs_f64() * 1e6);
            x = r.x;
        }
        // The sparse LMPC's variables: states X_1..N, then the inputs.
        let at = 3 * p.settings.horizon;
        for (a, b) in u.iter().zip(x.get(at..).unwrap_or_default()) {
            max_du = max_du.max((a - b).abs());
        }
        let (o, r) = (quantile(&mut ours, 0.5), quantile(&mut theirs, 0.5));
        ours_all.push(o);
        ref_all.push(r);
        ratios.push(o / r);
    }
    if ratios.is_empty() {
        return None;
    }
    Some(FairRow {
        backend: backend.name(),
        reference,
        horizon: n,
        problems: ratios.len(),
        ours_us: quantile(&mut ours_all, 0.5),
        reference_us: quantile(&mut ref_all, 0.5),
        ratio: quantile(&mut ratios, 0.5),
        max_input_difference: max_du,
    })
}

/// PANOC with our ψ and ∇ψ against optimization_engine's `AlmFactory`:
/// the same NMPC, NLP and first guess around either.
fn panoc(reference: &'static str, n: usize, sets: &[Sequence]) -> Option<FairRow> {
    use sidestep_mpc::{FirstGuess, Formulation, NonlinearMpc, PANOC_MPC};
    use sidestep_solvers::Panoc;
    let mut ours_all = Vec::new();
    let mut ref_all = Vec::new();
    let mut ratios = Vec::new();
    let mut max_du = 0.0f64;
    let ticks = sets
        .iter()
        .filter(|s| s.horizon == n)
        .flat_map(|s| s.ticks.iter().map(move |t| (s, t)))
        .take(PROBLEMS / 2);
    for (s, t) in ticks {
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
        for (a, b) in inputs[0].iter().zip(&inputs[1]) {
            max_du = max_du.max((a - b).abs());
        }
        let [mut ours, mut theirs] = times;
        let (o, r) = (quantile(&mut ours, 0.5), quantile(&mut theirs, 0.5));
        ours_all.push(o);
        ref_all.push(r);
        ratios.push(o / r);
    }
    if ratios.is_empty() {
        return None;
    }
    Some(FairRow {
        backend: "panoc",
        reference,
        horizon: n,
        problems: ratios.len(),
        ours_us: quantile(&mut ours_all, 0.5),
        reference_us: quantile(&mut ref_all, 0.5),
        ratio: quantile(&mut ratios, 0.5),
        max_input_difference: max_du,
    })
}
