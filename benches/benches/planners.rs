//! Planner benches: VG, AVG and DAVG re-planning from the raw obstacle list to
//! the finished path (turning cost 0.3 m/rad), on the paper's grid and on
//! larger random and corridor scenes, plus the brute-force petgraph reference.
//!
//! Exact discs (SPEC §2.6) get their own cells (`exact/…`).
//!
//! After the criterion groups it prints, per cell, the median and p99 of
//! single calls over 32 seeded scenes, and how often DAVG's cost exceeds
//! full-graph AVG's (the price of the active region); then the shape
//! ablation: polygons of 4–64 sides against exact discs, DAVG time and the
//! VG length's excess over the exact length.

use criterion::{Criterion, criterion_group};
use sidestep_geometry::{Obstacle, Path, RegularPolygon};
use sidestep_graph::scenes::{Layout, area, corner_zones, scene};
use sidestep_graph::{Planner, PlannerKind, PlannerSettings, Query, Shape, reference};
use std::hint::black_box;
use std::time::{Duration, Instant};

const SCENES: u64 = 32;
const W: f64 = 0.3;

type Scene = (Vec<Obstacle>, Query);

fn scenes(layout: Layout, n: usize) -> Vec<Scene> {
    (0..SCENES).map(|seed| scene(layout, n, seed)).collect()
}

fn settings(sides: usize) -> PlannerSettings {
    PlannerSettings {
        sides,
        turn_weight: W,
        robot_radius: 0.3,
        ..PlannerSettings::default()
    }
}

/// `sides == 0` means exact discs.
fn planner(kind: PlannerKind, sides: usize) -> Box<dyn Planner + Send> {
    let s = if sides == 0 {
        PlannerSettings {
            shape: Shape::Disc,
            ..settings(10)
        }
    } else {
        settings(sides)
    };
    kind.build(s).expect("valid settings")
}

fn sides_name(sides: usize) -> String {
    if sides == 0 {
        "disc".into()
    } else {
        sides.to_string()
    }
}

fn bench_cell(c: &mut Criterion, group: &str, layout: Layout, n: usize, sides: usize) {
    let sc = scenes(layout, n);
    let mut g = c.benchmark_group(group);
    for kind in PlannerKind::ALL {
        let mut p = planner(kind, sides);
        let mut path = Path::default();
        for (o, q) in &sc {
            let _ = p.plan_into(o, q, &mut path);
        }
        let mut i = 0;
        let cell = if sides == 0 {
            format!("{kind}/n{n}/exact")
        } else {
            format!("{kind}/n{n}/s{sides}")
        };
        g.bench_function(cell, |b| {
            b.iter(|| {
                i = (i + 1) % sc.len();
                let (o, q) = &sc[i];
                black_box(p.plan_into(black_box(o), q, &mut path).ok());
            });
        });
    }
    g.finish();
}

fn paper_grid(c: &mut Criterion) {
    for n in [2, 4, 6, 8] {
        for sides in [4, 10] {
            bench_cell(c, "paper", Layout::Paper, n, sides);
        }
    }
}

fn large(c: &mut Criterion) {
    for layout in [Layout::Random, Layout::Corridor] {
        let name = if layout == Layout::Random {
            "random"
        } else {
            "corridor"
        };
        for (n, sides) in [(16, 10), (16, 16), (32, 16), (64, 4), (64, 10), (64, 16)] {
            bench_cell(c, name, layout, n, sides);
        }
    }
}

fn exact(c: &mut Criterion) {
    for n in [2, 4, 6, 8] {
        bench_cell(c, "exact", Layout::Paper, n, 0);
    }
    for n in [16, 32, 64] {
        bench_cell(c, "exact", Layout::Random, n, 0);
    }
}

fn brute_force(c: &mut Criterion) {
    let mut g = c.benchmark_group("reference");
    for (n, sides) in [(4, 10), (8, 10)] {
        let sc = scenes(Layout::Paper, n);
        let polys: Vec<Vec<RegularPolygon>> = sc
            .iter()
            .map(|(o, _)| {
                o.iter()
                    .map(|d| RegularPolygon::circumscribing(d, 0.3, sides).expect("polygon"))
                    .collect()
            })
            .collect();
        let mut i = 0;
        g.bench_function(format!("petgraph-full-avg/n{n}/s{sides}"), |b| {
            b.iter(|| {
                i = (i + 1) % sc.len();
                black_box(reference::plan(&polys[i], &sc[i].1, W).ok());
            });
        });
    }
    g.finish();
}

/// Median and p99 of single calls, in microseconds, per planner kind. The
/// kinds take turns on every scene of every round, so that a burst of noise
/// on the host falls on all of them alike.
fn percentiles(sc: &[Scene], sides: usize) -> Vec<(f64, f64)> {
    let mut planners: Vec<_> = PlannerKind::ALL
        .iter()
        .map(|&k| planner(k, sides))
        .collect();
    let mut path = Path::default();
    let mut times = vec![Vec::new(); planners.len()];
    for round in 0..40 {
        for (o, q) in sc {
            for (p, t) in planners.iter_mut().zip(&mut times) {
                let t0 = Instant::now();
                let _ = black_box(p.plan_into(o, q, &mut path));
                if round > 0 {
                    t.push(t0.elapsed());
                }
            }
        }
    }
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    times
        .iter_mut()
        .map(|t| {
            t.sort_unstable();
            (us(t[t.len() / 2]), us(t[t.len() * 99 / 100]))
        })
        .collect()
}

fn report() {
    println!("\nsingle-call percentiles over {SCENES} seeded scenes (µs), turn weight {W}");
    println!(
        "{:<10} {:>4} {:>5} | {:>16} {:>16} {:>16} | DAVG > AVG",
        "layout", "obs", "sides", "VG p50/p99", "AVG p50/p99", "DAVG p50/p99"
    );
    let cells: Vec<(Layout, usize, usize)> = [2, 4, 6, 8]
        .into_iter()
        .flat_map(|n| [4, 10, 0].map(|s| (Layout::Paper, n, s)))
        .chain(
            [16, 32, 64]
                .into_iter()
                .flat_map(|n| [4, 10, 16, 0].map(|s| (Layout::Random, n, s))),
        )
        .chain(
            [16, 32, 64]
                .into_iter()
                .flat_map(|n| [4, 10, 16, 0].map(|s| (Layout::Corridor, n, s))),
        )
        .collect();
    for (layout, n, sides) in cells {
        let sc = scenes(layout, n);
        let cols: Vec<String> = percentiles(&sc, sides)
            .into_iter()
            .map(|(a, b)| format!("{a:7.2} / {b:7.2}"))
            .collect();
        let (mut avg, mut davg) = (
            planner(PlannerKind::Avg, sides),
            planner(PlannerKind::Davg, sides),
        );
        let worse = sc
            .iter()
            .filter(|(o, q)| match (avg.plan(o, q), davg.plan(o, q)) {
                (Ok(a), Ok(d)) => d.cost > a.cost * (1.0 + 1e-9),
                _ => false,
            })
            .count();
        println!(
            "{:<10} {n:>4} {:>5} | {} | {worse}/{SCENES}",
            format!("{layout:?}").to_lowercase(),
            sides_name(sides),
            cols.join(" ")
        );
    }
    ablation();
    zones_report();
}

/// What the field and zones (SPEC §2.5) cost DAVG: per cell, the same
/// scenes without a field, within [`area`], and within it with the
/// four [`corner_zones`] (one node each, out of the way) or the
/// same moved 1 m in (four nodes each, sometimes in the way: a different
/// problem, whose paths are longer). Median and p99 of single calls, the
/// variants taking turns on every scene; and the sum of path costs.
fn zones_report() {
    println!("\nfield and zones: DAVG p50 / p99 (µs) and sum of costs");
    println!(
        "{:<10} {:>4} {:>5} | {:>24} | {:>24} | {:>24} | {:>24}",
        "layout", "obs", "sides", "none", "field", "field + corner zones", "field + zones 1 m in"
    );
    for (layout, n, sides) in [
        (Layout::Paper, 8, 10),
        (Layout::Random, 32, 10),
        (Layout::Random, 64, 16),
    ] {
        let sc = scenes(layout, n);
        let area = area();
        let zones = [None, None, Some(0.0), Some(1.0)];
        let mut planners: Vec<_> = zones
            .iter()
            .map(|inset| {
                let mut p = planner(PlannerKind::Davg, sides);
                if let Some(inset) = inset {
                    p.set_zones(&corner_zones(*inset));
                }
                p
            })
            .collect();
        let mut path = Path::default();
        let mut times = vec![Vec::new(); planners.len()];
        let mut costs = vec![0.0; planners.len()];
        for round in 0..40 {
            for (o, q) in &sc {
                for (v, p) in planners.iter_mut().enumerate() {
                    let q = if v == 0 {
                        *q
                    } else {
                        q.within(area).unwrap_or(*q)
                    };
                    let t0 = Instant::now();
                    let ok = black_box(p.plan_into(o, &q, &mut path)).is_ok();
                    if round > 0 {
                        times[v].push(t0.elapsed());
                    } else if ok {
                        costs[v] += path.cost;
                    }
                }
            }
        }
        let cols: Vec<String> = times
            .iter_mut()
            .zip(&costs)
            .map(|(t, c)| {
                t.sort_unstable();
                let us = |d: Duration| d.as_secs_f64() * 1e6;
                let (p50, p99) = (us(t[t.len() / 2]), us(t[t.len() * 99 / 100]));
                format!("{p50:6.1} / {p99:6.1} ({c:8.2})")
            })
            .collect();
        println!(
            "{:<10} {n:>4} {sides:>5} | {}",
            format!("{layout:?}").to_lowercase(),
            cols.join(" | ")
        );
    }
}

/// The shape ablation: per number of sides (and exact), DAVG's median and
/// p99 time and the VG length's excess over the exact VG length (mean and
/// max over the scenes where neither start nor goal lies in a polygon, so
/// that no escape rule differs).
fn ablation() {
    println!("\nshape ablation: DAVG time (µs) and VG length excess over exact discs");
    println!(
        "{:<10} {:>4} {:>5} | {:>17} | {:>10} {:>10}",
        "layout", "obs", "sides", "DAVG p50/p99", "mean exc.", "max exc."
    );
    for (layout, n) in [
        (Layout::Paper, 8),
        (Layout::Random, 16),
        (Layout::Random, 64),
    ] {
        let sc = scenes(layout, n);
        let mut exact = planner(PlannerKind::Vg, 0);
        let exact_len: Vec<Option<f64>> = sc
            .iter()
            .map(|(o, q)| exact.plan(o, q).ok().map(|p| p.length))
            .collect();
        let clean: Vec<bool> = sc
            .iter()
            .map(|(o, q)| {
                !o.iter().any(|d| {
                    let poly = RegularPolygon::circumscribing(d, 0.3, 4).expect("polygon");
                    poly.covers(q.start.position) || poly.covers(q.goal)
                })
            })
            .collect();
        for sides in [4, 8, 10, 16, 32, 64, 0] {
            let (p50, p99) = percentiles(&sc, sides)[2];
            let mut vg = planner(PlannerKind::Vg, sides);
            let excess: Vec<f64> = sc
                .iter()
                .zip(&exact_len)
                .zip(&clean)
                .filter_map(|(((o, q), e), &ok)| {
                    let e = (*e)?;
                    let l = vg.plan(o, q).ok()?.length;
                    (ok && e > 0.0).then(|| 100.0 * (l - e) / e)
                })
                .collect();
            let mean = excess.iter().sum::<f64>() / excess.len().max(1) as f64;
            let max = excess.iter().copied().fold(0.0f64, f64::max);
            println!(
                "{:<10} {n:>4} {:>5} | {p50:7.2} / {p99:7.2} | {mean:9.3}% {max:9.3}%",
                format!("{layout:?}").to_lowercase(),
                sides_name(sides),
            );
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(900));
    targets = paper_grid, large, exact, brute_force
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    let wanted = std::env::var("SIDESTEP_BENCH_REPORT").map_or(true, |v| v != "0");
    if wanted && std::env::args().all(|a| a != "--list") {
        report();
    }
}
