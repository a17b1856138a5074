//! The planner runs in OMPL's benchmark log format, which OMPL's
//! `ompl_benchmark_statistics.py` turns into the SQLite database that
//! Planner Arena plots (one log per scene set, one "planner" per
//! configuration, one run per scene).

use super::{BenchResults, PlanRun};
use std::collections::BTreeMap;
use std::fmt::Write;

/// The run properties, OMPL's names and types (`time` in seconds).
const PROPERTIES: [&str; 7] = [
    "time REAL",
    "solved BOOLEAN",
    "solution length REAL",
    "best cost REAL",
    "length excess REAL",
    "graph states INTEGER",
    "graph motions INTEGER",
];

/// One log per scene set: `(scene set, log text)`.
#[must_use]
pub fn logs(results: &BenchResults) -> Vec<(String, String)> {
    let mut sets: BTreeMap<&str, Vec<&PlanRun>> = BTreeMap::new();
    for r in &results.planners {
        sets.entry(r.scenes).or_default().push(r);
    }
    sets.into_iter()
        .map(|(name, runs)| (name.to_owned(), log(results, name, &runs)))
        .collect()
}

fn log(results: &BenchResults, set: &str, runs: &[&PlanRun]) -> String {
    let mut configs: BTreeMap<String, Vec<&PlanRun>> = BTreeMap::new();
    for r in runs {
        configs.entry(r.config()).or_default().push(r);
    }
    let per = configs.values().map(Vec::len).max().unwrap_or(0);
    let total: f64 = runs.iter().map(|r| r.time_us * 1e-6).sum();
    let m = &results.machine;
    let mut s = String::new();
    let _ = writeln!(s, "sidestep version {}", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "Experiment sidestep-{set}");
    let _ = writeln!(s, "Running on {}", m.host.replace(' ', "_"));
    let _ = writeln!(s, "Starting at {}", results.date);
    let _ = writeln!(
        s,
        "<<<|\nsidestep planners on the seeded scenes {set} (graph::scenes); {}\n|>>>",
        results.command
    );
    let _ = writeln!(s, "<<<|\n{} ({} cores, {})\n|>>>", m.cpu, m.cores, m.os);
    let _ = writeln!(s, "0 is the random seed");
    let _ = writeln!(s, "1 seconds per run");
    let _ = writeln!(s, "0 MB per run");
    let _ = writeln!(s, "{per} runs per planner");
    let _ = writeln!(s, "{total} seconds spent to collect the data");
    let _ = writeln!(s, "0 enum types");
    let _ = writeln!(s, "{} planners", configs.len());
    for (name, rs) in &configs {
        let first = rs[0];
        let _ = writeln!(s, "{}", name.replace('-', "_"));
        let _ = writeln!(s, "3 common properties");
        let _ = writeln!(s, "planner = {}", first.planner);
        let _ = writeln!(s, "shape = {}", first.shape);
        let _ = writeln!(s, "bounds = {}", first.bounds);
        let _ = writeln!(s, "{} properties for each run", PROPERTIES.len());
        for p in PROPERTIES {
            let _ = writeln!(s, "{p}");
        }
        let _ = writeln!(s, "{} runs", rs.len());
        for r in rs {
            let num = |v: f64| {
                if v.is_finite() {
                    format!("{v}")
                } else {
                    String::new()
                }
            };
            let _ = writeln!(
                s,
                "{}; {}; {}; {}; {}; {}; {}; ",
                r.time_us * 1e-6,
                u8::from(r.solved),
                num(r.length),
                num(r.cost),
                r.length_excess.map(num).unwrap_or_default(),
                r.nodes,
                r.edges
            );
        }
        let _ = writeln!(s, ".");
    }
    s
}
