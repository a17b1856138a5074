//! Benchmarks to cite: the MPC backends and the planners on test sets,
//! written as a report folder (`sidestep bench`, Python's
//! `sidestep.bench`).
//!
//! * **MPC test sets**: the public vectors' problems (cold, at their own
//!   horizon) and problems harvested from the closed loop — every
//!   `stride`-th tick of seeded matches of the default family, at each
//!   horizon N of the run — solved **cold** (a fresh tracker per problem)
//!   and **warm** (a match's ticks in order, each warm from the last, the
//!   way the loop calls its tracker).
//! * **Metrics** after qpbenchmark: success (the status *and* the primal
//!   residual, [`PRIMAL_TOLERANCE`], computed here from the returned inputs
//!   and states, not taken from the solver), the shifted geometric mean of
//!   the time ([`SHIFT_US`], failures counted at the time limit) normalised
//!   so that the best backend is 1, the objective relative to the best
//!   found; and what a control loop needs: p99 and maximum time, the most
//!   iterations, allocations per warm call.
//! * **Planners**: VG / AVG / DAVG × polygon sides × exact discs × free or
//!   within the field and round zones, on seeded scenes: time, cost, length
//!   excess over exact discs, graph size; also in OMPL's benchmark log
//!   format.
//! * **Fair wrappers**: each third-party backend against the library's
//!   own interface on the same problems ([`fair`]; IPOPT through CasADi is
//!   `benches/fair/ipopt_casadi.py`).
//! * **For others to re-run**: the harvested ticks as SPEC §6 MPC files
//!   (`problems/`) and the LMPC's QPs as data for other suites (`qps/`,
//!   [`qps`]).
//!
//! [`report::write`] writes the folder.
//!
//! ```
//! use sidestep::bench::{BenchSpec, run};
//! let spec = BenchSpec::from_value(serde_json::json!({
//!     "quick": true, "backends": ["dense"], "planners": ["davg"],
//!     "horizons": [10], "matches": 1, "scenes": 1, "vectors": null,
//! }))?;
//! let results = run(&spec, None, &mut |_| {})?;
//! assert!(results.mpc.iter().all(|r| r.backend == "dense"));
//! assert!(results.planners.iter().all(|r| r.planner == "davg"));
//! # Ok::<(), sidestep::files::InputError>(())
//! ```

pub mod fair;
mod mpc;
pub mod ompl;
mod plan;
pub mod qps;
pub mod report;

pub use mpc::{MpcRun, MpcSummary, summarise};
pub use plan::PlanRun;

use crate::files::{InputError, parse_value};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sidestep_graph::PlannerKind;
use sidestep_mpc::Backend;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A solve counts as a success when its status is and the primal residual
/// of what it returns is at most this: input bounds, the form's dynamics
/// (the model for the NMPC, its linearisation about the reference for the
/// LMPC; headings compared modulo 2π) and non-negative slacks.
pub const PRIMAL_TOLERANCE: f64 = 1e-6;

/// The shift of the shifted geometric mean, in microseconds. qpbenchmark
/// shifts by 10 on times in seconds; the MPC's solves take microseconds to
/// milliseconds, where a shift of 10 s would make every ratio 1.00, so the
/// shift is 10 in the unit of the times, µs.
pub const SHIFT_US: f64 = 10.0;

/// Two objectives within this (relative to `max(1, |J_best|)`) are the
/// same: the "reaches the best J" rate.
pub const SAME_J: f64 = 1e-6;

/// What a benchmark runs.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchSpec {
    /// The one-minute run: fewer problems, scenes, horizons and repeats.
    pub quick: bool,
    /// MPC backends (default: every preset this build has).
    pub backends: Vec<Backend>,
    /// Planners (default: VG, AVG, DAVG).
    pub planners: Vec<PlannerKind>,
    /// Horizons of the harvested problems (default: 10, 20 quick; 10, 20,
    /// 50, 100 full). The look-ahead stays 2.5 s: dt = 2.5 s / N.
    pub horizons: Vec<usize>,
    /// Folder of the public vectors' MPC problems (`*.json` with a
    /// `reference`); `None` skips them.
    pub vectors: Option<PathBuf>,
    /// Seeded matches harvested (seeds 1, 2, …).
    pub matches: u64,
    /// Every this many ticks of a match is a problem.
    pub stride: usize,
    /// Seeded scenes per planner scene set.
    pub scenes: u64,
    /// Timed re-plans per scene and configuration (the median is kept).
    pub repeats: usize,
    /// Limit of each solve; a failure counts at it in the means.
    pub time_limit: Duration,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    #[serde(default)]
    quick: bool,
    #[serde(default)]
    backends: Option<Vec<String>>,
    #[serde(default)]
    planners: Option<Vec<String>>,
    #[serde(default)]
    horizons: Option<Vec<usize>>,
    #[serde(default = "default_vectors")]
    vectors: Option<String>,
    #[serde(default)]
    matches: Option<u64>,
    #[serde(default)]
    scenes: Option<u64>,
}

#[allow(clippy::unnecessary_wraps)]
fn default_vectors() -> Option<String> {
    Some("tests/data/vectors/mpc".into())
}

impl BenchSpec {
    /// A spec from JSON: `quick`, `backends` and `planners` (names),
    /// `horizons`, `vectors` (a folder, `null` for none; default
    /// `tests/data/vectors/mpc`, skipped when absent), `matches`, `scenes`.
    ///
    /// # Errors
    /// [`InputError`] naming the field: an unknown backend or planner
    /// (`backends[1]`), a backend not in this build, an empty selection,
    /// a horizon of 0, `matches` or `scenes` of 0.
    pub fn from_value(value: Value) -> Result<Self, InputError> {
        let f: SpecFile = parse_value(value)?;
        let backends = match &f.backends {
            None => Backend::ALL.into_iter().filter(|b| b.available()).collect(),
            Some(names) => names
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    let field = format!("backends[{i}]");
                    let b = n
                        .parse::<Backend>()
                        .map_err(|e| InputError::at(&field, e))?;
                    if b.available() {
                        Ok(b)
                    } else {
                        Err(InputError::at(
                            &field,
                            format!("{n} is not in this build (its cargo feature)"),
                        ))
                    }
                })
                .collect::<Result<Vec<_>, _>>()?,
        };
        let planners = match &f.planners {
            None => PlannerKind::ALL.to_vec(),
            Some(names) => names
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    n.parse::<PlannerKind>()
                        .map_err(|e| InputError::at(&format!("planners[{i}]"), e))
                })
                .collect::<Result<Vec<_>, _>>()?,
        };
        if backends.is_empty() {
            return Err(InputError::at("backends", "empty selection"));
        }
        if planners.is_empty() {
            return Err(InputError::at("planners", "empty selection"));
        }
        let horizons = f.horizons.unwrap_or_else(|| {
            if f.quick {
                vec![10, 20]
            } else {
                vec![10, 20, 50, 100]
            }
        });
        if horizons.is_empty() {
            return Err(InputError::at("horizons", "empty selection"));
        }
        if let Some(i) = horizons.iter().position(|&n| n == 0 || n > 200) {
            return Err(InputError::at(
                &format!("horizons[{i}]"),
                "a horizon is 1 to 200 steps",
            ));
        }
        let matches = f.matches.unwrap_or(if f.quick { 1 } else { 3 });
        let scenes = f.scenes.unwrap_or(if f.quick { 6 } else { 24 });
        for (field, v) in [("matches", matches), ("scenes", scenes)] {
            if v == 0 || v > 1000 {
                return Err(InputError::at(field, "1 to 1000"));
            }
        }
        Ok(Self {
            quick: f.quick,
            backends,
            planners,
            horizons,
            vectors: f.vectors.map(PathBuf::from),
            matches,
            stride: if f.quick { 25 } else { 10 },
            scenes,
            repeats: if f.quick { 3 } else { 15 },
            time_limit: Duration::from_millis(if f.quick { 500 } else { 1000 }),
        })
    }

    /// The spec as JSON (what `results.json` records).
    #[must_use]
    pub fn to_json(&self) -> Value {
        serde_json::json!({
            "quick": self.quick,
            "backends": self.backends.iter().map(|b| b.name()).collect::<Vec<_>>(),
            "planners": self.planners.iter().map(|p| p.name()).collect::<Vec<_>>(),
            "horizons": self.horizons,
            "vectors": self.vectors.as_ref().map(|p| p.display().to_string()),
            "matches": self.matches,
            "stride": self.stride,
            "scenes": self.scenes,
            "repeats": self.repeats,
            "time_limit_ms": self.time_limit.as_secs_f64() * 1e3,
            "primal_tolerance": PRIMAL_TOLERANCE,
            "shift_us": SHIFT_US,
            "same_j": SAME_J,
        })
    }
}

/// Where a run is: a stage name and how much of it is done.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    /// `harvest`, `cold`, `warm`, `planners` or `fair`.
    pub stage: &'a str,
    /// Steps done.
    pub done: u64,
    /// Steps in all.
    pub total: u64,
}

/// The machine a run was made on.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Machine {
    /// CPU model (`/proc/cpuinfo`'s `model name`, else `unknown`).
    pub cpu: String,
    /// Logical cores available to the process.
    pub cores: usize,
    /// `linux-x86_64` etc.
    pub os: String,
    /// Host name (`/proc/sys/kernel/hostname`).
    pub host: String,
}

impl Machine {
    /// This machine.
    #[must_use]
    pub fn this() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|s| s.trim().to_owned())
            })
            .unwrap_or_else(|| "unknown".into());
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_owned())
            .unwrap_or_else(|_| "unknown".into());
        Self {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, usize::from),
            os: format!("{}-{}", std::env::consts::OS, std::env::consts::ARCH),
            host,
        }
    }
}

/// Everything a run measured, as `results.json` holds it.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResults {
    /// The command (or call) that made it.
    pub command: String,
    /// When it started (UTC, ISO 8601).
    pub date: String,
    /// The machine.
    pub machine: Machine,
    /// sidestep's and the solvers' versions.
    pub versions: BTreeMap<&'static str, &'static str>,
    /// The spec and the metrics' constants.
    pub settings: Value,
    /// Every MPC solve.
    pub mpc: Vec<MpcRun>,
    /// Every planner run (one per scene and configuration).
    pub planners: Vec<PlanRun>,
    /// The fair-wrapper comparison.
    pub fair: Vec<fair::FairRow>,
    /// Wall time of the run (s).
    pub seconds: f64,
    /// The harvested LMPC QPs as data ([`qps`]), written to `qps/`.
    #[serde(skip)]
    pub qps: Vec<(String, Value)>,
    /// Harvested ticks as SPEC §6 MPC files, written to `problems/`.
    #[serde(skip)]
    pub problems: Vec<(String, Value)>,
}

/// The versions of sidestep and of the third-party solvers it links.
#[must_use]
pub fn versions() -> BTreeMap<&'static str, &'static str> {
    let mut v = BTreeMap::new();
    v.insert("sidestep", env!("CARGO_PKG_VERSION"));
    for (name, version) in sidestep_solvers::VERSIONS {
        v.insert(*name, *version);
    }
    v
}

/// Runs `spec`; `allocations` (the calling thread's allocation count, from
/// a counting global allocator such as the CLI's) fills the allocations
/// per warm call, `None` leaves them out; `progress` hears each step.
///
/// # Errors
/// [`InputError`] naming `vectors` for a problem file that does not load.
pub fn run(
    spec: &BenchSpec,
    allocations: Option<fn() -> usize>,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<BenchResults, InputError> {
    let t0 = Instant::now();
    let date = utc_now();
    let sets = mpc::harvest(spec, progress)?;
    let vectors = match &spec.vectors {
        Some(dir) if dir.is_dir() => mpc::vector_problems(dir)?,
        _ => Vec::new(),
    };
    let mut runs = mpc::cold(spec, &vectors, &sets, progress);
    runs.extend(mpc::warm(spec, &sets, allocations, progress));
    mpc::rate_objectives(&mut runs);
    let planners = plan::run(spec, progress);
    let fair = fair::compare(spec, &sets, progress);
    let qps = qps::export(&sets);
    let problems = qps::problem_files(&sets);
    Ok(BenchResults {
        command: String::new(),
        date,
        machine: Machine::this(),
        versions: versions(),
        settings: spec.to_json(),
        mpc: runs,
        planners,
        fair,
        seconds: t0.elapsed().as_secs_f64(),
        qps,
        problems,
    })
}

/// The current time in UTC as `YYYY-MM-DDTHH:MM:SSZ`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Shifted geometric mean `exp(mean(ln(v + s))) − s` (qpbenchmark's).
#[must_use]
pub fn shifted_geometric_mean(values: &[f64], shift: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mean = values.iter().map(|v| (v + shift).ln()).sum::<f64>() / values.len() as f64;
    mean.exp() - shift
}

/// The `q`-quantile (nearest rank) of `v`, sorted here.
#[must_use]
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[i]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shifted_geometric_mean_by_hand() {
        // (1 + 10)(100 + 10) = 1210 → √1210 − 10.
        let g = shifted_geometric_mean(&[1.0, 100.0], 10.0);
        assert!((g - (1210f64.sqrt() - 10.0)).abs() < 1e-12);
        // Equal values are their own mean, whatever the shift.
        assert!((shifted_geometric_mean(&[7.0; 5], 10.0) - 7.0).abs() < 1e-12);
    }

    #[test]
    fn quantiles_by_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(quantile(&mut v, 0.5), 50.0);
        assert_eq!(quantile(&mut v, 0.99), 99.0);
        assert_eq!(quantile(&mut v, 1.0), 100.0);
    }

    #[test]
    fn the_date_is_iso() {
        let d = utc_now();
        assert_eq!((d.len(), &d[4..5], &d[10..11]), (20, "-", "T"), "{d}");
        assert!(d.as_str() > "2024");
    }

    #[test]
    fn bad_specs_name_the_field() {
        let err = |v: Value| BenchSpec::from_value(v).unwrap_err();
        let e = err(serde_json::json!({"backends": ["dense", "fastest"]}));
        assert_eq!(e.field(), Some("backends[1]"));
        let e = err(serde_json::json!({"planners": ["rrt"]}));
        assert_eq!(e.field(), Some("planners[0]"));
        assert_eq!(
            err(serde_json::json!({"backends": []})).field(),
            Some("backends")
        );
        assert_eq!(
            err(serde_json::json!({"planners": []})).field(),
            Some("planners")
        );
        assert_eq!(
            err(serde_json::json!({"horizons": [10, 0]})).field(),
            Some("horizons[1]")
        );
        assert_eq!(
            err(serde_json::json!({"scenes": 0})).field(),
            Some("scenes")
        );
        assert_eq!(err(serde_json::json!({"speed": 1})).field(), Some("speed"));
        let ok = BenchSpec::from_value(serde_json::json!({"quick": true})).unwrap();
        assert_eq!((ok.horizons.clone(), ok.planners.len()), (vec![10, 20], 3));
        assert!(ok.backends.iter().all(|b| b.available()) && !ok.backends.is_empty());
    }
}
