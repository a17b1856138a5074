//! Hand-computed answers and property tests of the planners.

#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use sidestep_geometry::{EPS, Obstacle, Path, Point2, Pose, RegularPolygon};
use sidestep_graph::scenes::{Layout, SplitMix64, scene};
use sidestep_graph::{
    Avg, Davg, PlanError, Planner, PlannerKind, PlannerSettings, Query, Vg, reference,
};
use std::f64::consts::PI;

fn settings(sides: usize, w: f64) -> PlannerSettings {
    PlannerSettings {
        shape: sidestep_graph::Shape::Polygon,
        sides,
        turn_weight: w,
        robot_radius: 0.3,
        hysteresis: 0.0,
        prediction: None,
    }
}

fn query(sx: f64, sy: f64, th: f64, gx: f64, gy: f64, tg: Option<f64>) -> Query {
    Query::new(Pose::new(sx, sy, th).unwrap(), Point2::new(gx, gy), tg).unwrap()
}

fn disc(x: f64, y: f64, r: f64) -> Obstacle {
    Obstacle::new(Point2::new(x, y), r).unwrap()
}

fn polys(obs: &[Obstacle], s: &PlannerSettings) -> Vec<RegularPolygon> {
    obs.iter()
        .map(|o| RegularPolygon::circumscribing(o, s.robot_radius, s.sides).unwrap())
        .collect()
}

/// Independent check: sample every segment and test each sample against the
/// half-planes of every polygon (no code under test involved).
fn enters_interior(
    path: &Path,
    polys: &[RegularPolygon],
    skip_first: bool,
    skip_last: bool,
) -> bool {
    let segs = path.points.len().saturating_sub(1);
    (0..segs).any(|i| {
        if (skip_first && i == 0) || (skip_last && i + 1 == segs) {
            return false;
        }
        let (a, b) = (path.points[i], path.points[i + 1]);
        (1..200).any(|t| {
            let q = a + (b - a) * (t as f64 / 200.0);
            polys.iter().any(|p| {
                let n = p.sides();
                (0..n).all(|k| {
                    let phi = (2 * k + 1) as f64 * PI / n as f64;
                    let u = nalgebra::Vector2::new(phi.cos(), phi.sin());
                    (q - p.center()).dot(&u) < p.apothem() - 1e-7
                })
            })
        })
    })
}

#[test]
fn no_obstacles_is_the_straight_line() {
    let q = query(-5.0, 0.2, 0.0, 5.0, -0.4, None);
    for kind in PlannerKind::ALL {
        let mut p = kind.build(settings(10, 0.3)).unwrap();
        let path = p.plan(&[], &q).unwrap();
        assert_eq!(path.points.len(), 2);
        let len = (10.0f64 * 10.0 + 0.36).sqrt();
        assert!((path.length - len).abs() < 1e-12);
        let turn = (0.6f64 / 10.0).atan();
        assert!((path.turn - turn).abs() < 1e-12);
        let w = if kind == PlannerKind::Vg { 0.0 } else { 0.3 };
        assert!((path.cost - (len + w * turn)).abs() < 1e-12);
    }
}

#[test]
fn square_on_the_line_by_hand() {
    // A 4-gon about the origin: ρ = 0.4 + 0.3 = 0.7, vertices at distance
    // R = 0.7·√2 on the axes. From (−3, 0) to (3, 0) the path goes over the
    // top vertex (0, R): length 2·√(9 + R²).
    let obs = [disc(0.0, 0.0, 0.4)];
    let q = query(-3.0, 0.0, 0.0, 3.0, 0.0, None);
    let r = 0.7 * 2f64.sqrt();
    let want = 2.0 * (9.0 + r * r).sqrt();
    let path = Vg::new(settings(4, 0.0)).unwrap().plan(&obs, &q).unwrap();
    assert!((path.length - want).abs() < 1e-12, "{}", path.length);
    assert_eq!(path.points.len(), 3);
    assert!((path.points[1].x).abs() < 1e-12 && (path.points[1].y.abs() - r).abs() < 1e-12);
    // Heading 0 → up atan(R/3) → down atan(R/3): turn 3·atan(R/3).
    let turn = 3.0 * (r / 3.0).atan();
    let mut avg = Avg::new(settings(4, 0.5)).unwrap();
    let path = avg.plan(&obs, &q).unwrap();
    assert!((path.turn - turn).abs() < 1e-12, "{}", path.turn);
    assert!((path.cost - (want + 0.5 * path.turn)).abs() < 1e-12);
}

#[test]
fn start_on_a_vertex_and_goal_equal_to_start() {
    let obs = [disc(0.0, 0.0, 0.4)];
    let r = 0.7 * 2f64.sqrt();
    // Start on the left vertex (−R, 0) of the diamond, goal on the right one.
    let q = query(-r, 0.0, 0.0, r, 0.0, None);
    let path = Vg::new(settings(4, 0.0)).unwrap().plan(&obs, &q).unwrap();
    assert!(
        (path.length - 2.0 * r * 2f64.sqrt()).abs() < 1e-12,
        "{:?}",
        path
    );
    // Goal equal to start: a single point, turn to the goal heading.
    let q = query(1.0, 1.0, 0.2, 1.0, 1.0 + EPS / 10.0, Some(-0.3));
    for kind in PlannerKind::ALL {
        let mut p = kind.build(settings(10, 1.0)).unwrap();
        let path = p.plan(&obs, &q).unwrap();
        assert_eq!(path.points.len(), 1);
        assert_eq!(path.length, 0.0);
        assert!((path.turn - 0.5).abs() < 1e-12);
    }
}

#[test]
fn touching_obstacles_leave_the_shared_vertex_free() {
    // Two squares (ρ = 0.7, R = 0.7√2) whose side vertices coincide at (0, 0):
    // the path may pass through the touching point but never between them.
    let r = 0.7 * 2f64.sqrt();
    let obs = [disc(-r, 0.0, 0.4), disc(r, 0.0, 0.4)];
    let q = query(0.0, -3.0, PI / 2.0, 0.0, 3.0, None);
    let path = Vg::new(settings(4, 0.0)).unwrap().plan(&obs, &q).unwrap();
    // Straight up through the touching vertex: length 6.
    assert!((path.length - 6.0).abs() < 1e-9, "{path:?}");
    // Shift one square a hair to overlap: now the way between is shut.
    let obs = [disc(-r + 1e-6, 0.0, 0.4), disc(r, 0.0, 0.4)];
    let path = Vg::new(settings(4, 0.0)).unwrap().plan(&obs, &q).unwrap();
    assert!(path.length > 6.5, "{path:?}");
}

#[test]
fn start_inside_one_and_two_obstacles() {
    // Inside one octagon, facing +x: escape to the closest vertex ahead.
    let s = settings(8, 0.3);
    let obs = [disc(0.0, 0.0, 0.5)];
    let q = query(0.1, 0.0, 0.0, 5.0, 0.0, None);
    let mut davg = Davg::new(s).unwrap();
    let path = davg.plan(&obs, &q).unwrap();
    let poly = polys(&obs, &s)[0];
    assert!((path.points[1] - poly.vertex(0)).norm() < 1e-12, "{path:?}");
    // Heading −x: the vertices ahead have x ≤ 0.1; the closest are vertex 2
    // (0, R) and vertex 6 (0, −R) at equal distance: the tie goes to the lower.
    let q = query(0.1, 0.0, PI, 5.0, 0.0, None);
    let path = davg.plan(&obs, &q).unwrap();
    assert!((path.points[1] - poly.vertex(2)).norm() < 1e-12, "{path:?}");
    // Inside two overlapping discs: candidates pooled over both.
    let obs = [disc(0.0, 0.0, 0.5), disc(0.4, 0.0, 0.5)];
    let q = query(0.2, 0.0, 0.0, 5.0, 0.0, None);
    let path = davg.plan(&obs, &q).unwrap();
    assert!(path.points.len() >= 3);
    let ps = polys(&obs, &s);
    let v = path.points[1];
    assert!(ps.iter().all(|p| !p.covers(v)));
    assert!(!enters_interior(&path, &ps, true, false), "{path:?}");
}

#[test]
fn goal_inside_arrives_from_the_start_side() {
    let s = settings(10, 0.0);
    let obs = [disc(4.0, 0.0, 0.5)];
    let q = query(-5.0, 0.0, 0.0, 4.1, 0.0, None);
    let path = Vg::new(s).unwrap().plan(&obs, &q).unwrap();
    let n = path.points.len();
    let last_vertex = path.points[n - 2];
    assert!(last_vertex.x < 4.1, "{path:?}");
    assert!((path.points[n - 1] - Point2::new(4.1, 0.0)).norm() < 1e-12);
}

#[test]
fn enclosed_goal_has_no_path() {
    // A ring of 12 overlapping discs around the goal: every way in is shut.
    let ring: Vec<Obstacle> = (0..12)
        .map(|k| {
            let a = k as f64 * PI / 6.0;
            disc(2.0 * a.cos(), 2.0 * a.sin(), 0.5)
        })
        .collect();
    let q = query(-6.0, 0.0, 0.0, 0.0, 0.0, None);
    for kind in PlannerKind::ALL {
        let mut p = kind.build(settings(10, 0.3)).unwrap();
        assert_eq!(p.plan(&ring, &q).unwrap_err(), PlanError::NoPath);
    }
}

#[test]
fn invalid_obstacle_is_a_typed_error() {
    let obs = [disc(0.0, 0.0, 0.0)];
    let mut p = Vg::new(PlannerSettings {
        robot_radius: 0.0,
        ..settings(4, 0.0)
    })
    .unwrap();
    let q = query(-1.0, 0.0, 0.0, 1.0, 0.0, None);
    assert!(matches!(
        p.plan(&obs, &q),
        Err(PlanError::Obstacle { index: 0, .. })
    ));
}

fn arb_case() -> impl Strategy<Value = (Vec<Obstacle>, Query, usize)> {
    (
        0u64..u64::MAX,
        1usize..12,
        prop_oneof![Just(4usize), Just(5), Just(8), Just(10), Just(16)],
        prop_oneof![
            Just(Layout::Paper),
            Just(Layout::Random),
            Just(Layout::Corridor)
        ],
    )
        .prop_map(|(seed, n, sides, layout)| {
            let (obs, mut q) = scene(layout, n, seed);
            // Any start heading, and a goal heading on every other scene.
            let mut rng = SplitMix64::new(seed);
            q.start.theta = rng.uniform(-PI, PI);
            q.goal_heading = (seed % 2 == 0).then(|| rng.uniform(-PI, PI));
            (obs, q, sides)
        })
}

fn solve(
    kind: PlannerKind,
    s: PlannerSettings,
    obs: &[Obstacle],
    q: &Query,
) -> Result<Path, PlanError> {
    kind.build(s).unwrap().plan(obs, q)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn planners_agree_with_each_other_and_the_full_graph((obs, q, sides) in arb_case(), w in prop_oneof![Just(0.3), Just(1.0)]) {
        let s0 = settings(sides, 0.0);
        let sw = settings(sides, w);
        let ps = polys(&obs, &s0);
        let vg = solve(PlannerKind::Vg, s0, &obs, &q);
        let full_vg = reference::plan(&ps, &q, 0.0).map(|r| r.0);
        prop_assert_eq!(vg.is_ok(), full_vg.is_ok());
        let (Ok(vg), Ok(full_vg)) = (vg, full_vg) else { return Ok(()) };
        prop_assert!((vg.cost - full_vg.cost).abs() < 1e-9, "vg {} full {}", vg.cost, full_vg.cost);
        // w = 0: AVG and DAVG give VG's length.
        for kind in [PlannerKind::Avg, PlannerKind::Davg] {
            let p = solve(kind, s0, &obs, &q).unwrap();
            prop_assert!((p.cost - vg.cost).abs() < 1e-9, "{kind} {} vg {}", p.cost, vg.cost);
        }
        // w > 0: pruned lazy AVG equals the full augmented graph; DAVG no cheaper.
        let avg = solve(PlannerKind::Avg, sw, &obs, &q).unwrap();
        let full_avg = reference::plan(&ps, &q, w).unwrap().0;
        prop_assert!((avg.cost - full_avg.cost).abs() < 1e-9, "avg {} full {}", avg.cost, full_avg.cost);
        let davg = solve(PlannerKind::Davg, sw, &obs, &q).unwrap();
        prop_assert!(davg.cost >= avg.cost - 1e-9);
        // Never shorter than the straight line; never through an interior.
        let straight = (q.goal - q.start.position).norm();
        let s_in = ps.iter().any(|p| p.covers(q.start.position));
        let g_in = ps.iter().any(|p| p.covers(q.goal));
        for p in [&vg, &avg, &davg] {
            prop_assert!(p.length >= straight - 1e-12);
            prop_assert!(!enters_interior(p, &ps, s_in, g_in), "{:?}", p.points);
            prop_assert!((p.points[0] - q.start.position).norm() < 1e-12);
            prop_assert!((p.points[p.points.len() - 1] - q.goal).norm() < 1e-12);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(std::env::var("AREA_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)))]

    /// SPEC §2.5: with a playable area narrow enough to bind, the lazy
    /// planners equal the brute-force full graph built on the same rule (no
    /// node outside F; the start may lie outside and walk in), every path
    /// vertex but the start lies in F, and the area never makes a path
    /// cheaper than the unbounded one (escapes aside).
    #[test]
    fn playable_area_binds_every_planner((obs, q, sides) in arb_case(), frac in 0.0..1.0f64, w in prop_oneof![Just(0.0), Just(0.3)]) {
        // Half-height between what holds the goal (and, on every other
        // case, the start) and the field's.
        let inside = frac < 0.5;
        let frac = 2.0 * (frac % 0.5);
        let lo = if inside { q.start.position.y.abs() } else { 0.0 }.max(q.goal.y.abs()) + 1e-6;
        prop_assume!(lo < 4.2);
        let half = lo + frac * (4.2 - lo);
        let area = sidestep_geometry::Rect::new(Point2::new(-6.7, -half), Point2::new(6.7, half)).unwrap();
        let fenced = q.within(area).unwrap();
        let s = settings(sides, w);
        let ps = polys(&obs, &s);
        for kind in [PlannerKind::Vg, PlannerKind::Avg, PlannerKind::Davg] {
            let weight = if kind == PlannerKind::Vg { 0.0 } else { w };
            let lazy = solve(kind, s, &obs, &fenced);
            let free = solve(kind, s, &obs, &q);
            if kind != PlannerKind::Davg {
                let full = reference::plan(&ps, &fenced, weight).map(|r| r.0);
                prop_assert_eq!(lazy.is_ok(), full.is_ok(), "{} {:?} {:?}", kind, lazy, full);
                if let (Ok(a), Ok(b)) = (&lazy, &full) {
                    prop_assert!((a.cost - b.cost).abs() < 1e-9, "{} lazy {} full {}", kind, a.cost, b.cost);
                }
            }
            let Ok(path) = lazy else { continue };
            for v in &path.points[1..] {
                prop_assert!(area.contains(*v), "{} vertex {:?} outside", kind, v);
            }
            // Fewer nodes never give a cheaper path, unless an escape
            // (SPEC §2.4: the nearest vertex, not the best) moved.
            let escapes = ps.iter().any(|p| p.covers(q.start.position) || p.covers(q.goal));
            if let (Ok(free), false) = (free, escapes) {
                prop_assert!(path.cost >= free.cost - 1e-9, "{} fenced {} free {}", kind, path.cost, free.cost);
            }
        }
    }
}

/// A goal outside the playable area is bad input, before anything else
/// (also when start and goal coincide); the start may lie outside.
#[test]
fn goal_outside_the_area_is_refused_and_the_start_may_walk_in() {
    let area =
        sidestep_geometry::Rect::new(Point2::new(-6.7, -4.2), Point2::new(6.7, 4.2)).unwrap();
    let q = query(6.9, 0.0, 0.0, 6.9, 0.0, None);
    assert_eq!(q.within(area).unwrap_err(), PlanError::GoalOutside);
    let mut bypass = q;
    bypass.area = Some(area);
    for kind in PlannerKind::ALL {
        let mut p = kind.build(settings(10, 0.3)).unwrap();
        assert_eq!(p.plan(&[], &bypass).unwrap_err(), PlanError::GoalOutside);
    }
    // The start outside F (beyond the right border): the path walks in,
    // and round an obstacle it stays inside F.
    let q = query(6.9, 4.4, PI, -5.0, 4.0, None).within(area).unwrap();
    let obs = [disc(0.0, 4.0, 0.4)];
    for kind in PlannerKind::ALL {
        let mut p = kind.build(settings(10, 0.3)).unwrap();
        let path = p.plan(&obs, &q).unwrap();
        assert!(
            path.points[1..].iter().all(|v| area.contains(*v)),
            "{kind}: {:?}",
            path.points
        );
        // It passes below the obstacle: above is outside F.
        assert!(
            path.points.iter().any(|v| v.y <= 4.0 - 0.7 + 1e-9),
            "{kind}: {:?}",
            path.points
        );
    }
}

/// The tautness rule and the bundle filters prune the lazy search; on 1000
/// seeded scenes (any headings, goal headings, turn weights up to 3) AVG
/// still finds the full augmented graph's optimum.
#[test]
fn pruned_avg_equals_the_full_graph_on_a_seeded_sweep() {
    let mut rng = SplitMix64::new(7);
    for seed in 0..1000u64 {
        let layout = [Layout::Paper, Layout::Random, Layout::Corridor][(seed % 3) as usize];
        let n = 1 + (seed as usize * 7) % 24;
        let sides = [3, 4, 5, 8, 10, 16][(seed as usize / 3) % 6];
        let (obs, mut q) = scene(layout, n, seed);
        q.start.theta = rng.uniform(-PI, PI);
        if seed % 2 == 0 {
            q.goal_heading = Some(rng.uniform(-PI, PI));
        }
        let w = [0.0, 0.3, 1.0, 3.0][(seed as usize / 5) % 4];
        let s = settings(sides, w);
        let full = reference::plan(&polys(&obs, &s), &q, w).map(|r| r.0.cost);
        let ours = solve(PlannerKind::Avg, s, &obs, &q).map(|p| p.cost);
        match (full, ours) {
            (Ok(a), Ok(b)) => assert!((a - b).abs() < 1e-9, "seed {seed}: full {a} ours {b}"),
            (a, b) => assert!(
                a.is_err() && b.is_err(),
                "seed {seed}: full {a:?} ours {b:?}"
            ),
        }
    }
}

/// Degenerate layouts, where collinear and touching cases are the norm:
/// equal polygons on a lattice spaced by twice the circumradius (so
/// neighbours share vertices), a hair more (slits) or less (overlaps), with
/// cells left out at random and the start or goal sometimes exactly on a
/// shared vertex. The pruned search must still find the full augmented
/// graph's optimum (or agree that there is no path).
#[test]
fn pruned_avg_equals_the_full_graph_on_touching_lattices() {
    let mut rng = SplitMix64::new(11);
    let mut compared = 0;
    for case in 0..600u64 {
        let sides = [4, 6, 8, 12, 16][(case % 5) as usize];
        let w = [0.0, 0.3, 1.0][(case / 5 % 3) as usize];
        let s = settings(sides, w);
        let r = 0.25;
        let big_r = (r + s.robot_radius) / (PI / sides as f64).cos();
        let gap = [0.0, 0.0, 1e-7, -1e-7, 1e-3][(case / 15 % 5) as usize];
        let pitch = 2.0 * big_r + gap;
        let k = 2 + (case % 3) as usize;
        let obs: Vec<Obstacle> = (0..k * k)
            .filter(|_| rng.uniform(0.0, 1.0) < 0.75)
            .map(|c| disc((c % k) as f64 * pitch, (c / k) as f64 * pitch, r))
            .collect();
        let span = k as f64 * pitch;
        let mut point = |on_vertex: bool| {
            if on_vertex {
                // The point two neighbours in a row share (or would).
                let (i, j) = (
                    (rng.uniform(0.0, (k - 1) as f64)) as usize,
                    (rng.uniform(0.0, k as f64)) as usize,
                );
                Point2::new(i as f64 * pitch + big_r, j as f64 * pitch)
            } else {
                Point2::new(
                    rng.uniform(-big_r - 1.0, span + 1.0),
                    rng.uniform(-big_r - 1.0, span + 1.0),
                )
            }
        };
        let start = point(case % 7 == 0);
        let goal = point(case % 11 == 0);
        if (goal - start).norm() < 1e-3 {
            continue;
        }
        let theta = rng.uniform(-PI, PI);
        let goal_heading = (case % 2 == 0).then(|| rng.uniform(-PI, PI));
        let q = Query::new(
            Pose::new(start.x, start.y, theta).unwrap(),
            goal,
            goal_heading,
        )
        .unwrap();
        let full = reference::plan(&polys(&obs, &s), &q, w).map(|r| r.0.cost);
        let ours = solve(PlannerKind::Avg, s, &obs, &q).map(|p| p.cost);
        match (full, ours) {
            (Ok(a), Ok(b)) => {
                assert!((a - b).abs() < 1e-9, "case {case}: full {a} ours {b}");
                compared += 1;
            }
            (a, b) => assert!(
                a.is_err() && b.is_err(),
                "case {case}: full {a:?} ours {b:?}"
            ),
        }
    }
    assert!(compared > 400, "only {compared} cases had a path");
}

/// Random convex zones: the convex hull of a few points round a centre
/// (a hull is convex by construction; lists the validation refuses, such
/// as near-collinear hulls, are skipped).
fn arb_zones() -> impl Strategy<Value = Vec<sidestep_geometry::Zone>> {
    prop::collection::vec(
        (
            -5.0..5.0f64,
            -3.5..3.5f64,
            0.2..1.5f64,
            3usize..7,
            0u64..u64::MAX,
        ),
        1..4,
    )
    .prop_map(|specs| {
        specs
            .into_iter()
            .filter_map(|(cx, cy, r, k, seed)| {
                let mut rng = SplitMix64::new(seed);
                let mut angles: Vec<f64> = (0..k).map(|_| rng.uniform(-PI, PI)).collect();
                angles.sort_by(f64::total_cmp);
                let pts: Vec<Point2<f64>> = angles
                    .iter()
                    .map(|a| Point2::new(cx + r * a.cos(), cy + r * a.sin()))
                    .collect();
                sidestep_geometry::Zone::new(&pts).ok()
            })
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(std::env::var("ZONE_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(96)))]

    /// SPEC §2.5 zones: every planner equals the brute-force full graph
    /// with the same zones (DAVG with w = 0 equals VG), and the path,
    /// sampled densely, never enters a zone's interior (the start's and
    /// goal's escape legs aside).
    #[test]
    fn zones_bind_every_planner((obs, q, sides) in arb_case(), zones in arb_zones(), w in prop_oneof![Just(0.0), Just(0.3)]) {
        let s = settings(sides, w);
        let ps = polys(&obs, &s);
        let inside = |p: Point2<f64>| zones.iter().any(|z| z.covers(p));
        let escapes = ps.iter().any(|p| p.covers(q.start.position) || p.covers(q.goal));
        let mut vg_cost = None;
        for kind in PlannerKind::ALL {
            let weight = if kind == PlannerKind::Vg { 0.0 } else { w };
            let mut planner = kind.build(settings(sides, weight)).unwrap();
            planner.set_zones(&zones);
            let lazy = planner.plan(&obs, &q);
            if kind != PlannerKind::Davg {
                let full = reference::plan_with_zones(&ps, &zones, &q, weight).map(|r| r.0);
                prop_assert_eq!(lazy.is_ok(), full.is_ok(), "{} {:?} {:?}", kind, lazy, full);
                if let (Ok(a), Ok(b)) = (&lazy, &full) {
                    prop_assert!((a.cost - b.cost).abs() < 1e-9, "{} lazy {} full {}", kind, a.cost, b.cost);
                }
            }
            let Ok(path) = lazy else { continue };
            if kind == PlannerKind::Vg {
                vg_cost = Some(path.cost);
            }
            if kind == PlannerKind::Davg && w == 0.0 {
                let vg = vg_cost.unwrap();
                prop_assert!((path.cost - vg).abs() < 1e-9, "davg {} vg {}", path.cost, vg);
            }
            let (skip_first, skip_last) = (inside(q.start.position) || escapes, inside(q.goal) || escapes);
            let segs = path.points.len().saturating_sub(1);
            for i in 0..segs {
                if (skip_first && i == 0) || (skip_last && i + 1 == segs) {
                    continue;
                }
                let (a, b) = (path.points[i], path.points[i + 1]);
                for t in 1..400 {
                    let p = a + (b - a) * (f64::from(t) / 400.0);
                    let deepest = zones.iter().map(|z| z.point_gap(p)).fold(f64::INFINITY, f64::min);
                    prop_assert!(deepest > -1e-7, "{} enters a zone at {:?}", kind, p);
                }
            }
        }
    }
}

fn exact(kind: PlannerKind, w: f64, zones: &[sidestep_geometry::Zone]) -> Box<dyn Planner + Send> {
    let mut p = kind
        .build(PlannerSettings {
            shape: sidestep_graph::Shape::Disc,
            ..settings(10, w)
        })
        .unwrap();
    p.set_zones(zones);
    p
}

/// The inflated radius of `o` as one exact query sees it (SPEC §2.6's
/// shrink rule, restated here): `None` when dropped.
fn shrunk(o: &Obstacle, q: &Query) -> Option<f64> {
    let rho = o.radius() + 0.3;
    let mut r = rho;
    for p in [q.start.position, q.goal] {
        let d = (p - o.center()).norm();
        if d < rho - EPS {
            r = r.min(d);
        }
    }
    (r >= EPS).then_some(r)
}

/// Points along `path` at most `step` apart, arcs sampled by angle about
/// their centres (independently of `Path`'s own sampler), with the index
/// of the stretch each lies on.
fn walk(path: &Path, step: f64) -> Vec<(usize, Point2<f64>)> {
    let mut out = vec![];
    for i in 0..path.points.len().saturating_sub(1) {
        let (a, b) = (path.points[i], path.points[i + 1]);
        match path.arcs.iter().find(|arc| arc.from == i) {
            Some(arc) => {
                let (pa, pb) = (a - arc.center, b - arc.center);
                let sense = if arc.ccw { 1.0 } else { -1.0 };
                let sweep = (sense * (pb.y.atan2(pb.x) - pa.y.atan2(pa.x))).rem_euclid(2.0 * PI);
                let k = ((arc.radius * sweep / step).ceil() as usize).max(1);
                let phi0 = pa.y.atan2(pa.x);
                for t in 0..=k {
                    let phi = phi0 + sense * sweep * t as f64 / k as f64;
                    out.push((
                        i,
                        arc.center + nalgebra::Vector2::new(phi.cos(), phi.sin()) * arc.radius,
                    ));
                }
            }
            None => {
                let k = (((b - a).norm() / step).ceil() as usize).max(1);
                out.extend((0..=k).map(|t| (i, a + (b - a) * (t as f64 / k as f64))));
            }
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(std::env::var("DISC_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)))]

    /// SPEC §2.6 invariants on random scenes, some with zones and a binding
    /// playable area: the exact path, sampled every centimetre, never
    /// enters an inflated (shrunk) disc or a zone and never leaves F (the
    /// start's first stretch aside); its arcs lie on the discs they name;
    /// AVG and DAVG with w = 0 give VG's length; and with no start or goal
    /// in a polygon, the exact VG is never longer than the polygon VG for
    /// any number of sides (a start inside F: see below).
    #[test]
    fn exact_paths_stay_clear_and_undercut_polygons(
        (obs, q, _) in arb_case(),
        zones in arb_zones(),
        with_zones in any::<bool>(),
        half in 3.0..4.2f64,
    ) {
        let zones = if with_zones { zones } else { vec![] };
        let area = sidestep_geometry::Rect::new(Point2::new(-6.7, -half), Point2::new(6.7, half)).unwrap();
        let q = q.within(area).unwrap_or(q);
        let in_zone = |p: Point2<f64>| zones.iter().any(|z| z.covers(p));
        prop_assume!(!in_zone(q.start.position) && !in_zone(q.goal));
        let vg = exact(PlannerKind::Vg, 0.0, &zones).plan(&obs, &q);
        let Ok(vg) = vg else { return Ok(()) };
        let radii: Vec<Option<f64>> = obs.iter().map(|o| shrunk(o, &q)).collect();
        let start_out = q.area.is_some_and(|a| !a.contains(q.start.position));
        for (i, p) in walk(&vg, 0.01) {
            for (o, r) in obs.iter().zip(&radii) {
                if let Some(r) = r {
                    prop_assert!((p - o.center()).norm() >= r - 1e-7, "enters a disc at {:?}", p);
                }
            }
            prop_assert!(zones.iter().all(|z| z.point_gap(p) >= -1e-7), "enters a zone at {:?}", p);
            if let (Some(a), false) = (q.area, start_out && i == 0) {
                let inside = p.x >= a.min().x - 1e-7 && p.x <= a.max().x + 1e-7
                    && p.y >= a.min().y - 1e-7 && p.y <= a.max().y + 1e-7;
                prop_assert!(inside, "leaves F at {:?}", p);
            }
        }
        for arc in &vg.arcs {
            let on = obs.iter().zip(&radii).any(|(o, r)| {
                r.is_some_and(|r| (o.center() - arc.center).norm() < 1e-12 && (r - arc.radius).abs() < 1e-12)
            });
            prop_assert!(on, "arc {:?} on no disc", arc);
        }
        // A start outside F walks in, and SPEC §2.6's graph has only
        // tangents: where the tangent points from S lie outside F the exact
        // path must go round by other nodes — which DAVG's active region
        // may not hold (found by this test: a disc wholly above F's top
        // line across S–G, VG going by a far zone corner, DAVG no path),
        // and which a polygon's free first leg does not need (13.036
        // against 12.968 at 8 sides). Both comparisons hold for starts
        // inside F.
        let walks_in = q.area.is_some_and(|a| !a.contains(q.start.position));
        if !walks_in {
            for kind in [PlannerKind::Avg, PlannerKind::Davg] {
                let p = exact(kind, 0.0, &zones).plan(&obs, &q).unwrap();
                prop_assert!((p.length - vg.length).abs() < 1e-9, "{} {} vg {}", kind, p.length, vg.length);
            }
        }
        let ps = polys(&obs, &settings(4, 0.0));
        let escapes = ps.iter().any(|p| p.covers(q.start.position) || p.covers(q.goal));
        if !escapes && !walks_in {
            for sides in [4, 8, 10, 16, 32, 64] {
                let mut poly = PlannerKind::Vg.build(settings(sides, 0.0)).unwrap();
                poly.set_zones(&zones);
                if let Ok(p) = poly.plan(&obs, &q) {
                    prop_assert!(vg.length <= p.length + 1e-9, "{} sides: polygon {} exact {}", sides, p.length, vg.length);
                }
            }
        }
    }
}

/// The polygon's excess over the exact length shrinks like 1/n²: over 200
/// seeded paper and random scenes (no start or goal in a polygon), the
/// median ratio of the excess at 32 and 64 sides to that at 16 is close to
/// (16/32)² and (16/64)². (The median, because a pair of discs a hair
/// apart is a gap the polygons close at every number of sides here: one
/// scene, seed 61, keeps a 0.135 m excess.)
#[test]
fn polygon_excess_shrinks_like_one_over_n_squared() {
    let mut ratios = [vec![], vec![]];
    for seed in 0..200u64 {
        let layout = if seed % 2 == 0 {
            Layout::Paper
        } else {
            Layout::Random
        };
        let (obs, q) = scene(layout, 2 + (seed % 12) as usize, seed);
        let ps = polys(&obs, &settings(4, 0.0));
        if ps
            .iter()
            .any(|p| p.covers(q.start.position) || p.covers(q.goal))
        {
            continue;
        }
        let Ok(e) = exact(PlannerKind::Vg, 0.0, &[]).plan(&obs, &q) else {
            continue;
        };
        let excess: Vec<_> = [16, 32, 64]
            .iter()
            .map(|&n| {
                solve(PlannerKind::Vg, settings(n, 0.0), &obs, &q).map(|p| p.length - e.length)
            })
            .collect();
        if let [Ok(a), Ok(b), Ok(c)] = excess[..] {
            assert!(a >= -1e-9 && b >= -1e-9 && c >= -1e-9);
            if a > 1e-9 {
                ratios[0].push(b / a);
                ratios[1].push(c / a);
            }
        }
    }
    assert!(ratios[0].len() > 100, "{}", ratios[0].len());
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (r32, r64) = (median(&mut ratios[0]), median(&mut ratios[1]));
    assert!((0.2..0.3).contains(&r32), "32 sides: {r32}");
    assert!((0.05..0.075).contains(&r64), "64 sides: {r64}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(std::env::var("ZONE_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)))]

    /// Zones on the playable area's border (boxes reaching from inside F to
    /// beyond it or exactly to the border line, where a path may run along
    /// a zone's edge on the border, one possibly over a corner): the lazy
    /// planners equal the brute-force full graph.
    #[test]
    fn zones_on_the_border_change_nothing(
        (obs, q, sides) in arb_case(),
        boxes in prop::collection::vec((-6.0..6.0f64, 0.2..1.2f64, 0.2..1.0f64, any::<bool>(), any::<bool>()), 1..4),
        corner in any::<bool>(),
        w in prop_oneof![Just(0.0), Just(0.3)],
    ) {
        let half = 4.0;
        let area = sidestep_geometry::Rect::new(Point2::new(-6.7, -half), Point2::new(6.7, half)).unwrap();
        prop_assume!(q.start.position.y.abs() < half && q.goal.y.abs() < half);
        let fenced = q.within(area).unwrap();
        let mut zones: Vec<sidestep_geometry::Zone> = boxes
            .iter()
            .map(|&(x, wide, deep, top, exact)| {
                // From `deep` inside F to the border (exact) or beyond it.
                let (inner, outer) = (half - deep, if exact { half } else { half + 0.3 });
                let (y0, y1) = if top { (inner, outer) } else { (-outer, -inner) };
                let v = [(x, y0), (x + wide, y0), (x + wide, y1), (x, y1)];
                sidestep_geometry::Zone::new(&v.map(|(x, y)| Point2::new(x, y))).unwrap()
            })
            .collect();
        if corner {
            let [first, ..] = sidestep_graph::scenes::corner_zones(0.0);
            zones.push(first);
        }
        let covered = |p: Point2<f64>| zones.iter().any(|z| z.covers(p));
        prop_assume!(!covered(q.start.position) && !covered(q.goal));
        let s = settings(sides, w);
        let ps = polys(&obs, &s);
        for kind in [PlannerKind::Vg, PlannerKind::Avg] {
            let weight = if kind == PlannerKind::Vg { 0.0 } else { w };
            let mut planner = kind.build(settings(sides, weight)).unwrap();
            planner.set_zones(&zones);
            let lazy = planner.plan(&obs, &fenced);
            let full = reference::plan_with_zones(&ps, &zones, &fenced, weight).map(|r| r.0);
            prop_assert_eq!(lazy.is_ok(), full.is_ok(), "{} {:?} {:?}", kind, lazy, full);
            if let (Ok(a), Ok(b)) = (&lazy, &full) {
                prop_assert!((a.cost - b.cost).abs() < 1e-9, "{} lazy {} full {}", kind, a.cost, b.cost);
            }
        }
    }
}
