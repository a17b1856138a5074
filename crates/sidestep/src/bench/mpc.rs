//! The MPC half of the benchmark: the test sets, the cold and warm runs,
//! the residuals and the summaries.

use super::{BenchSpec, PRIMAL_TOLERANCE, Progress, SAME_J, SHIFT_US, quantile};
use crate::files::{InputError, Model, MpcProblem};
use serde::Serialize;
use sidestep_geometry::Obstacle;
use sidestep_mpc::{Backend, Form, MpcSettings, MpcSolution, Reference, WarmStart};
use sidestep_robot::{Humanoid, RobotModel};
use sidestep_sim::{Observer, Perception, Stack, TickRecord};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One solve of one problem by one backend.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MpcRun {
    /// `vectors` (the public vectors' problems) or `loop` (harvested).
    pub test_set: &'static str,
    /// The problem: the vector's file stem, or `s<seed>-t<tick>`.
    pub problem: String,
    /// N.
    pub horizon: usize,
    /// `linear` or `nonlinear`.
    pub form: &'static str,
    /// Backend name.
    pub backend: &'static str,
    /// `cold` (a fresh tracker) or `warm` (the match's ticks in order).
    pub profile: &'static str,
    /// Solver status (`error` when the solve returned an error).
    pub status: &'static str,
    /// Status a success and the primal residual within
    /// [`PRIMAL_TOLERANCE`](super::PRIMAL_TOLERANCE).
    pub success: bool,
    /// Solver iterations.
    pub iterations: u32,
    /// Wall time of the solve call (µs).
    pub time_us: f64,
    /// The objective J reported.
    pub objective: f64,
    /// Primal residual of the returned inputs and states.
    pub residual: f64,
    /// `(J − J_best) / max(1, |J_best|)` against the best successful J of
    /// any backend on the same problem and profile.
    pub j_rel: Option<f64>,
    /// Allocations of the solve call (warm runs with a counting allocator).
    pub allocations: Option<usize>,
}

/// A match's harvested ticks at one horizon: the loop tracker's settings
/// and, in order, each problem.
pub(crate) struct Sequence {
    pub(crate) seed: u64,
    pub(crate) horizon: usize,
    /// The loop tracker's settings, the warm start advancing by the stride.
    pub(crate) settings: MpcSettings,
    pub(crate) ticks: Vec<Tick>,
}

/// One harvested tick.
pub(crate) struct Tick {
    pub(crate) index: usize,
    pub(crate) x0: [f64; 3],
    pub(crate) reference: Reference,
    pub(crate) obstacles: Vec<Obstacle>,
}

impl Sequence {
    /// The tick as an MPC problem file reads it: the file loader reserves
    /// one row slot per obstacle, not the loop's fixed eight.
    pub(crate) fn problem(&self, tick: &Tick, form: Form) -> MpcProblem {
        let mut settings = self.settings.clone();
        settings.warm_start = WarmStart::Shift;
        settings.max_obstacles = tick.obstacles.len().max(1);
        MpcProblem {
            model: Model::Humanoid,
            radius: Humanoid::new().radius(),
            form,
            backend: form.default_backend(),
            settings,
            x0: tick.x0,
            reference: tick.reference.clone(),
            obstacles: tick.obstacles.clone(),
        }
    }
}

struct Harvester {
    stride: usize,
    tick: usize,
    ticks: Vec<Tick>,
}

impl Observer for Harvester {
    fn tick(&mut self, r: &TickRecord<'_>) {
        if self.tick % self.stride == 0 && r.reference.horizon() > 0 {
            self.ticks.push(Tick {
                index: self.tick,
                x0: *r.estimate,
                reference: r.reference.clone(),
                obstacles: r.obstacles.to_vec(),
            });
        }
        self.tick += 1;
    }
}

/// The stack whose problems are harvested at horizon `n`: the default
/// stack with a 2.5 s look-ahead in `n` steps, tracked by `riccati-al`
/// (linear in N) so that the harvest at N = 100 takes seconds.
fn harvest_stack(n: usize) -> Stack {
    let mut stack = Stack::default();
    stack.mpc.horizon = n;
    stack.mpc.dt = 2.5 / n as f64;
    Stack {
        tracker: Backend::RICCATI_AL,
        accept_overruns: false,
        ..stack
    }
}

/// The closed-loop test set: every `stride`-th tick of matches 1..=matches
/// of the default family at each horizon.
pub(crate) fn harvest(
    spec: &BenchSpec,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Vec<Sequence>, InputError> {
    let mut out = Vec::new();
    let total = spec.matches * spec.horizons.len() as u64;
    for (hi, &n) in spec.horizons.iter().enumerate() {
        let stack = harvest_stack(n);
        for seed in 1..=spec.matches {
            let scenario = sidestep_sim::random_match(seed, 4);
            let robot: Arc<dyn RobotModel> = Arc::new(Humanoid::new());
            let mut settings = stack
                .build_tracker(&scenario, robot)
                .map_err(|e| InputError::at("horizons", e))?
                .settings()
                .clone();
            settings.warm_start = WarmStart::Advance(spec.stride as f64 * scenario.tick);
            let mut h = Harvester {
                stride: spec.stride,
                tick: 0,
                ticks: Vec::new(),
            };
            sidestep_sim::run_episode(&scenario, &stack, &Perception::default(), seed, &mut h)
                .map_err(|e| InputError::at("horizons", e))?;
            out.push(Sequence {
                seed,
                horizon: n,
                settings,
                ticks: h.ticks,
            });
            progress(Progress {
                stage: "harvest",
                done: hi as u64 * spec.matches + seed,
                total,
            });
        }
    }
    Ok(out)
}

/// The public vectors' MPC problems in `dir` (`*.json` files with a
/// `reference`, not the `.expected.json` answers), by file name.
pub(crate) fn vector_problems(dir: &Path) -> Result<Vec<(String, MpcProblem)>, InputError> {
    let read_dir = std::fs::read_dir(dir)
        .map_err(|e| InputError::at("vectors", format!("{}: {e}", dir.display())))?;
    let mut names: Vec<_> = read_dir
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "json")
                && !p.to_string_lossy().ends_with(".expected.json")
        })
        .collect();
    names.sort();
    let mut out = Vec::new();
    for path in names {
        let text = crate::files::read(&path)?;
        let value: serde_json::Value = crate::files::parse_json(&text)?;
        if value.get("reference").is_none() {
            continue;
        }
        let p = MpcProblem::from_value(value).map_err(|e| {
            InputError::at("vectors", format!("{}: {}", path.display(), e.message()))
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        out.push((stem, p));
    }
    Ok(out)
}

fn backends_of(spec: &BenchSpec, form: Form) -> impl Iterator<Item = Backend> + '_ {
    spec.backends
        .iter()
        .copied()
        .filter(move |b| b.form() == form)
}

/// Every problem solved once by a fresh tracker of each backend of its
/// form (setup not timed).
pub(crate) fn cold(
    spec: &BenchSpec,
    vectors: &[(String, MpcProblem)],
    sets: &[Sequence],
    progress: &mut dyn FnMut(Progress<'_>),
) -> Vec<MpcRun> {
    let mut problems: Vec<(&'static str, String, MpcProblem)> = vectors
        .iter()
        .map(|(name, p)| ("vectors", name.clone(), p.clone()))
        .collect();
    for s in sets {
        for t in &s.ticks {
            for form in [Form::Linear, Form::Nonlinear] {
                let name = format!("s{}-t{}", s.seed, t.index);
                problems.push(("loop", name, s.problem(t, form)));
            }
        }
    }
    let total = problems.len() as u64;
    let mut runs = Vec::new();
    for (i, (set, name, p)) in problems.iter().enumerate() {
        for backend in backends_of(spec, p.form) {
            let b = backend.with_limits(None, None, Some(spec.time_limit));
            let Ok(mut tracker) = p.tracker(Some(b)) else {
                continue;
            };
            let t0 = Instant::now();
            let result = tracker.solve(&p.x0, &p.reference, &p.obstacles);
            let time = t0.elapsed();
            runs.push(record(
                set,
                name.clone(),
                p,
                backend,
                "cold",
                result.ok(),
                time,
                None,
            ));
        }
        progress(Progress {
            stage: "cold",
            done: i as u64 + 1,
            total,
        });
    }
    runs
}

/// Each match's ticks in order through one tracker of each backend, warm
/// from the last tick; the first (cold) solve of each is not kept.
pub(crate) fn warm(
    spec: &BenchSpec,
    sets: &[Sequence],
    allocations: Option<fn() -> usize>,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Vec<MpcRun> {
    let mut runs = Vec::new();
    let total = sets.len() as u64;
    for (i, s) in sets.iter().enumerate() {
        for backend in &spec.backends {
            let form = backend.form();
            let b = backend.with_limits(None, None, Some(spec.time_limit));
            let robot: Arc<dyn RobotModel> = Arc::new(Humanoid::new());
            let Ok(mut tracker) = b.build(robot, s.settings.clone()) else {
                continue;
            };
            for (k, t) in s.ticks.iter().enumerate() {
                let before = allocations.map(|f| f());
                let t0 = Instant::now();
                let result = tracker.solve(&t.x0, &t.reference, &t.obstacles);
                let time = t0.elapsed();
                let allocs = allocations.zip(before).map(|(f, b)| f() - b);
                if k == 0 {
                    continue;
                }
                let p = s.problem(t, form);
                runs.push(record(
                    "loop",
                    format!("s{}-t{}", s.seed, t.index),
                    &p,
                    *backend,
                    "warm",
                    result.ok(),
                    time,
                    allocs,
                ));
            }
        }
        progress(Progress {
            stage: "warm",
            done: i as u64 + 1,
            total,
        });
    }
    runs
}

#[allow(clippy::too_many_arguments)]
fn record(
    test_set: &'static str,
    problem: String,
    p: &MpcProblem,
    backend: Backend,
    profile: &'static str,
    solution: Option<&MpcSolution>,
    time: Duration,
    allocations: Option<usize>,
) -> MpcRun {
    let (status, iterations, objective, residual) = match solution {
        Some(s) => (
            s.status.name(),
            s.iterations,
            s.objective,
            residual(p, s).unwrap_or(f64::INFINITY),
        ),
        None => ("error", 0, f64::NAN, f64::INFINITY),
    };
    let ok = solution.is_some_and(|s| s.status.is_success());
    MpcRun {
        test_set,
        problem,
        horizon: p.settings.horizon,
        form: p.form.name(),
        backend: backend.name(),
        profile,
        status,
        success: ok && residual <= PRIMAL_TOLERANCE,
        iterations,
        time_us: time.as_secs_f64() * 1e6,
        objective,
        residual,
        j_rel: None,
        allocations,
    }
}

/// The primal residual of `s` on `p`: the largest input-bound violation,
/// negative slack and dynamics defect (the model's step for the NMPC, its
/// linearisation about the reference for the LMPC, with the reference's
/// headings unwrapped from `x0` as the MPC does, headings compared modulo
/// 2π). `None` when the solution has the wrong size.
fn residual(p: &MpcProblem, s: &MpcSolution) -> Option<f64> {
    let model = p.model.build(p.radius).ok()?;
    let (n, m, dt) = (p.settings.horizon, model.input_dim(), p.settings.dt);
    if s.x.len() != n || s.u.len() != n * m {
        return None;
    }
    let mut reference = p.reference.clone();
    reference.unwrap_headings(p.x0[2]);
    let (lo, hi) = (p.settings.bounds.min(), p.settings.bounds.max());
    let mut worst = 0.0f64;
    for (k, u) in s.u.chunks(m).enumerate() {
        for i in 0..m {
            worst = worst.max(u[i] - hi[i]).max(lo[i] - u[i]);
        }
        let prev = if k == 0 { p.x0 } else { s.x[k - 1] };
        let predicted = match p.form {
            Form::Nonlinear => model.step(&prev, u, dt),
            Form::Linear => {
                let (xr, ur) = (&reference.x[k], reference.u_at(k));
                let (a, b) = model.jacobians(xr, ur, dt);
                let mut f = model.step(xr, ur, dt);
                for (i, fi) in f.iter_mut().enumerate() {
                    for c in 0..3 {
                        *fi += a[(i, c)] * (prev[c] - xr[c]);
                    }
                    for c in 0..m {
                        *fi += b[(i, c)] * (u[c] - ur[c]);
                    }
                }
                f
            }
        };
        for i in 0..3 {
            let mut d = s.x[k][i] - predicted[i];
            if i == 2 {
                d = (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
            }
            worst = worst.max(d.abs());
        }
    }
    for &d in s.slack.iter().chain(&s.field_slack).chain(&s.zone_slack) {
        worst = worst.max(-d);
    }
    Some(worst)
}

/// Fills each run's `j_rel` from the best successful J of its problem and
/// profile.
pub(crate) fn rate_objectives(runs: &mut [MpcRun]) {
    let key = |r: &MpcRun| (r.test_set, r.problem.clone(), r.horizon, r.form, r.profile);
    let mut best: BTreeMap<_, f64> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.success) {
        let e = best.entry(key(r)).or_insert(f64::INFINITY);
        *e = e.min(r.objective);
    }
    for r in runs.iter_mut() {
        if let Some(&b) = best.get(&key(r)) {
            if r.success && b.is_finite() {
                r.j_rel = Some((r.objective - b) / b.abs().max(1.0));
            }
        }
    }
}

/// One backend on one group of runs (test set, form, profile, horizon).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MpcSummary {
    /// Test set.
    pub test_set: &'static str,
    /// Form.
    pub form: &'static str,
    /// `cold` or `warm`.
    pub profile: &'static str,
    /// N (0: the vectors' own horizons, 10 to 20).
    pub horizon: usize,
    /// Backend.
    pub backend: &'static str,
    /// Problems.
    pub problems: usize,
    /// Share of successes.
    pub success_rate: f64,
    /// Shifted geometric mean of the time (µs), failures at the limit.
    pub shgeom_us: f64,
    /// That mean over the best backend's in the group (1 = the best).
    pub shgeom_ratio: f64,
    /// Median time (µs).
    pub p50_us: f64,
    /// p99 time (µs).
    pub p99_us: f64,
    /// Slowest solve (µs).
    pub max_us: f64,
    /// Most iterations.
    pub max_iterations: u32,
    /// Share of successes that reach the best J (within [`SAME_J`]).
    pub best_j_rate: f64,
    /// Largest relative J excess of a success.
    pub worst_j_rel: f64,
    /// Median allocations of a warm call (`None`: not counted).
    pub median_allocations: Option<f64>,
    /// Most allocations in a warm call (`None`: not counted): the first
    /// warm ticks grow buffers to the match's obstacle count.
    pub max_allocations: Option<usize>,
}

/// The summary rows of `runs`, grouped by test set, form, profile and
/// horizon (the vectors pooled over their horizons), failures counted at
/// `time_limit`.
#[must_use]
pub fn summarise(runs: &[MpcRun], time_limit: Duration) -> Vec<MpcSummary> {
    type Key = (&'static str, &'static str, &'static str, usize);
    let limit_us = time_limit.as_secs_f64() * 1e6;
    let mut groups: BTreeMap<Key, BTreeMap<&'static str, Vec<&MpcRun>>> = BTreeMap::new();
    for r in runs {
        let h = if r.test_set == "vectors" {
            0
        } else {
            r.horizon
        };
        groups
            .entry((r.test_set, r.form, r.profile, h))
            .or_default()
            .entry(r.backend)
            .or_default()
            .push(r);
    }
    let mut out = Vec::new();
    for ((test_set, form, profile, horizon), by_backend) in groups {
        let start = out.len();
        for (backend, rs) in by_backend {
            let times: Vec<f64> = rs
                .iter()
                .map(|r| if r.success { r.time_us } else { limit_us })
                .collect();
            let mut raw: Vec<f64> = rs.iter().map(|r| r.time_us).collect();
            let ok: Vec<&&MpcRun> = rs.iter().filter(|r| r.success).collect();
            let same = ok
                .iter()
                .filter(|r| r.j_rel.is_some_and(|j| j <= SAME_J))
                .count();
            out.push(MpcSummary {
                test_set,
                form,
                profile,
                horizon,
                backend,
                problems: rs.len(),
                success_rate: ok.len() as f64 / rs.len() as f64,
                shgeom_us: super::shifted_geometric_mean(&times, SHIFT_US),
                shgeom_ratio: f64::NAN,
                p50_us: quantile(&mut raw, 0.5),
                p99_us: quantile(&mut raw, 0.99),
                max_us: quantile(&mut raw, 1.0),
                max_iterations: rs.iter().map(|r| r.iterations).max().unwrap_or(0),
                best_j_rate: if ok.is_empty() {
                    0.0
                } else {
                    same as f64 / ok.len() as f64
                },
                worst_j_rel: ok.iter().filter_map(|r| r.j_rel).fold(0.0, f64::max),
                median_allocations: {
                    let mut a: Vec<f64> = rs
                        .iter()
                        .filter_map(|r| r.allocations)
                        .map(|a| a as f64)
                        .collect();
                    (!a.is_empty()).then(|| quantile(&mut a, 0.5))
                },
                max_allocations: rs.iter().filter_map(|r| r.allocations).max(),
            });
        }
        let best = out[start..]
            .iter()
            .map(|s| s.shgeom_us)
            .fold(f64::INFINITY, f64::min);
        for s in &mut out[start..] {
            s.shgeom_ratio = s.shgeom_us / best;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use sidestep_mpc::Backend;

    fn vector(name: &str) -> MpcProblem {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/vectors/mpc/");
        let text = std::fs::read_to_string(format!("{dir}{name}.json")).expect("vector");
        MpcProblem::from_json(&text).expect("valid")
    }

    #[test]
    fn a_converged_solution_has_no_residual_and_a_perturbed_one_has_its_size() {
        for (name, backend) in [
            ("mpc_humanoid_lin_N10_dt025_00", Backend::CLARABEL),
            ("mpc_field_humanoid_non_N10_03", Backend::SQP_DENSE),
        ] {
            let p = vector(name);
            let s = p.solve(Some(backend)).expect("solves").solution;
            let r = residual(&p, &s).expect("sizes");
            assert!(r < 1e-6, "{name}: {r}");
            // Moving one state by 1 cm breaks two steps of the dynamics by
            // about that much: the residual sees it.
            let mut bad = s.clone();
            bad.x[3][1] += 0.01;
            let r = residual(&p, &bad).expect("sizes");
            assert!((0.0099..0.02).contains(&r), "{name}: {r}");
            // An input beyond its bound by 0.1 is a residual of at least 0.1.
            let mut bad = s.clone();
            bad.u[0] = p.settings.bounds.max()[0] + 0.1;
            assert!(residual(&p, &bad).expect("sizes") >= 0.1 - 1e-12);
        }
    }

    #[test]
    fn a_harvested_tick_written_as_a_file_reads_back_to_the_same_answer() {
        let spec = crate::bench::BenchSpec::from_value(serde_json::json!({
            "quick": true, "horizons": [10], "matches": 1, "vectors": null,
        }))
        .expect("spec");
        let sets = harvest(&spec, &mut |_| {}).expect("harvest");
        let s = &sets[0];
        assert!(s.ticks.len() > 5 && s.settings.boundary.field.is_some());
        for form in [Form::Linear, Form::Nonlinear] {
            let p = s.problem(&s.ticks[3], form);
            let back = MpcProblem::from_value(p.to_json()).expect("reads back");
            assert_eq!((back.obstacles.len(), back.x0), (p.obstacles.len(), p.x0));
            let (a, b) = (p.solve(None).expect("a"), back.solve(None).expect("b"));
            let (ja, jb) = (a.solution.objective, b.solution.objective);
            assert!(
                (ja - jb).abs() <= 1e-9 * ja.abs().max(1.0),
                "{form:?}: {ja} {jb}"
            );
        }
    }

    #[test]
    fn objectives_are_rated_against_the_best_success() {
        let run = |backend, objective, success| MpcRun {
            test_set: "loop",
            problem: "p".into(),
            horizon: 10,
            form: "linear",
            backend,
            profile: "cold",
            status: "solved",
            success,
            iterations: 1,
            time_us: 1.0,
            objective,
            residual: 0.0,
            j_rel: None,
            allocations: None,
        };
        let mut runs = vec![
            run("a", 10.0, true),
            run("b", 12.0, true),
            run("c", 1.0, false),
        ];
        rate_objectives(&mut runs);
        assert_eq!(runs[0].j_rel, Some(0.0));
        assert!((runs[1].j_rel.unwrap() - 0.2).abs() < 1e-12);
        assert_eq!(runs[2].j_rel, None);
        let s = summarise(&runs, Duration::from_millis(1));
        assert_eq!(s.len(), 3);
        // c failed: counted at the limit (1000 µs) against 1 µs.
        let c = s.iter().find(|s| s.backend == "c").unwrap();
        assert_eq!(c.success_rate, 0.0);
        assert!(
            (c.shgeom_ratio - 1000.0 / 1.0).abs() < 1e-9,
            "{}",
            c.shgeom_ratio
        );
        assert_eq!(
            s.iter().find(|s| s.backend == "b").unwrap().best_j_rate,
            0.0
        );
    }
}
