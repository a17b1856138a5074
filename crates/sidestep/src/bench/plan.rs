//! The planner half of the benchmark: VG / AVG / DAVG × polygon sides ×
//! exact discs × free or bounded, on seeded scenes.

use super::{BenchSpec, Progress, quantile};
use serde::Serialize;
use sidestep_geometry::Path;
use sidestep_graph::scenes::{Layout, area, corner_zones, scene};
use sidestep_graph::{PlannerKind, PlannerSettings, Shape};
use std::time::Instant;

/// One planner configuration on one scene.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PlanRun {
    /// Scene set: `paper8` (the paper's layout, 8 obstacles), `random16`,
    /// `random32`.
    pub scenes: &'static str,
    /// Scene seed.
    pub seed: u64,
    /// `vg`, `avg` or `davg`.
    pub planner: &'static str,
    /// `polygon` or `disc`.
    pub shape: &'static str,
    /// Polygon sides (0 for exact discs).
    pub sides: usize,
    /// `free`, or `bounded`: within the field's playable area and round
    /// four corner zones (SPEC §2.5).
    pub bounds: &'static str,
    /// Whether a path was found.
    pub solved: bool,
    /// Median time of the warm re-plans (µs).
    pub time_us: f64,
    /// Path cost (length + turn weight × turn).
    pub cost: f64,
    /// Path length (m).
    pub length: f64,
    /// Length over the same planner's with exact discs, minus 1.
    pub length_excess: Option<f64>,
    /// Graph nodes.
    pub nodes: usize,
    /// Visibility edges built.
    pub edges: usize,
}

impl PlanRun {
    /// The configuration's name: `davg-polygon16-bounded`.
    #[must_use]
    pub fn config(&self) -> String {
        match self.shape {
            "disc" => format!("{}-disc-{}", self.planner, self.bounds),
            _ => format!("{}-polygon{}-{}", self.planner, self.sides, self.bounds),
        }
    }
}

/// The turn weight and robot radius of the planner benchmark (the
/// planners bench's, `benches/examples/profile_plan`).
const TURN_WEIGHT: f64 = 0.3;
const ROBOT_RADIUS: f64 = 0.3;

pub(crate) fn run(spec: &BenchSpec, progress: &mut dyn FnMut(Progress<'_>)) -> Vec<PlanRun> {
    let sets: &[(&'static str, Layout, usize)] = if spec.quick {
        &[
            ("paper8", Layout::Paper, 8),
            ("random16", Layout::Random, 16),
        ]
    } else {
        &[
            ("paper8", Layout::Paper, 8),
            ("random16", Layout::Random, 16),
            ("random32", Layout::Random, 32),
        ]
    };
    let shapes = [(Shape::Polygon, 8), (Shape::Polygon, 16), (Shape::Disc, 0)];
    let total = (sets.len() * spec.planners.len() * shapes.len() * 2) as u64;
    let mut done = 0;
    let mut runs = Vec::new();
    for &(name, layout, n) in sets {
        for &kind in &spec.planners {
            for bounds in ["free", "bounded"] {
                let first = runs.len();
                for &(shape, sides) in &shapes {
                    runs.extend(config(spec, name, layout, n, kind, shape, sides, bounds));
                    done += 1;
                    progress(Progress {
                        stage: "planners",
                        done,
                        total,
                    });
                }
                excess(&mut runs[first..]);
            }
        }
    }
    runs
}

#[allow(clippy::too_many_arguments)]
fn config(
    spec: &BenchSpec,
    scenes: &'static str,
    layout: Layout,
    n: usize,
    kind: PlannerKind,
    shape: Shape,
    sides: usize,
    bounds: &'static str,
) -> Vec<PlanRun> {
    let settings = PlannerSettings {
        shape,
        sides: sides.max(3),
        turn_weight: TURN_WEIGHT,
        robot_radius: ROBOT_RADIUS,
        hysteresis: 0.0,
        prediction: None,
    };
    let Ok(mut planner) = kind.build(settings) else {
        return Vec::new();
    };
    if bounds == "bounded" {
        planner.set_zones(&corner_zones(0.0));
    }
    let mut path = Path::default();
    let mut out = Vec::new();
    for seed in 0..spec.scenes {
        let (obstacles, query) = scene(layout, n, seed);
        let query = if bounds == "bounded" {
            query.within(area()).unwrap_or(query)
        } else {
            query
        };
        planner.forget_previous();
        let first = planner.plan_into(&obstacles, &query, &mut path);
        let mut times = Vec::with_capacity(spec.repeats);
        for _ in 0..spec.repeats {
            let t0 = Instant::now();
            let _ = planner.plan_into(&obstacles, &query, &mut path);
            times.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        let stats = first.ok();
        out.push(PlanRun {
            scenes,
            seed,
            planner: kind.name(),
            shape: shape.name(),
            sides,
            bounds,
            solved: stats.is_some(),
            time_us: quantile(&mut times, 0.5),
            cost: if stats.is_some() { path.cost } else { f64::NAN },
            length: if stats.is_some() {
                path.length
            } else {
                f64::NAN
            },
            length_excess: None,
            nodes: stats.map_or(0, |s| s.nodes),
            edges: stats.map_or(0, |s| s.edges),
        });
    }
    out
}

/// Each run's length over the exact-disc run of the same scene, minus 1.
fn excess(runs: &mut [PlanRun]) {
    let exact: Vec<(u64, f64)> = runs
        .iter()
        .filter(|r| r.shape == "disc" && r.solved)
        .map(|r| (r.seed, r.length))
        .collect();
    for r in runs.iter_mut().filter(|r| r.solved) {
        if let Some(&(_, l)) = exact.iter().find(|(s, _)| *s == r.seed) {
            r.length_excess = Some(r.length / l - 1.0);
        }
    }
}
