//! Brute-force reference planner: the whole visibility graph, built eagerly
//! with every pair of nodes tested, searched with petgraph's A* (zero
//! heuristic, so plain Dijkstra).
//!
//! It shares no code with the fast planners beyond the geometric predicates
//! and exists to check them: no pruning, no lazy evaluation, no O(1) tangent
//! search. It is O(V²·M) to build and is timed by the `planners` bench beside
//! the fast planners.
//!
//! ```
//! use sidestep_geometry::{Obstacle, Point2, Pose, RegularPolygon};
//! use sidestep_graph::{Query, reference};
//!
//! let poly = RegularPolygon::circumscribing(&Obstacle::new(Point2::origin(), 0.7)?, 0.0, 4)?;
//! let q = Query::new(Pose::new(-2.0, 0.0, 0.0)?, Point2::new(2.0, 0.0), None)?;
//! let (path, _) = reference::plan(&[poly], &q, 0.0)?;
//! // Around a diamond of circumradius 0.7·√2 ≈ 0.99: two legs to its top vertex.
//! let r = 0.7 * 2f64.sqrt();
//! assert!((path.length - 2.0 * (4.0 + r * r).sqrt()).abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::{GraphStats, PlanError, Query};
use petgraph::algo::astar;
use petgraph::graph::{DiGraph, NodeIndex, UnGraph};
use sidestep_geometry::{EPS, Path, Point2, RegularPolygon, Zone, segment_heading, wrap_angle};

/// Plans over `polys` with the full graph: VG when `turn_weight` is 0, AVG
/// (directed-edge states) otherwise. Returns the path and the full graph's
/// node and undirected edge counts.
///
/// # Errors
/// [`PlanError::NoEscape`] or [`PlanError::NoPath`].
pub fn plan(
    polys: &[RegularPolygon],
    query: &Query,
    turn_weight: f64,
) -> Result<(Path, GraphStats), PlanError> {
    plan_with_zones(polys, &[], query, turn_weight)
}

/// As [`plan`], also avoiding the no-go `zones` (SPEC §2.5): their free
/// vertices are nodes, no edge passes through one, and a start or goal
/// inside one escapes to a vertex of it (pooled with covering polygons).
///
/// # Errors
/// As [`plan`].
pub fn plan_with_zones(
    polys: &[RegularPolygon],
    zones: &[Zone],
    query: &Query,
    turn_weight: f64,
) -> Result<(Path, GraphStats), PlanError> {
    let (s, g) = (query.start.position, query.goal);
    if query.area.is_some_and(|a| !a.contains(g)) {
        return Err(PlanError::GoalOutside);
    }
    if (g - s).norm() < EPS {
        let path = Path::from_points([s], query.start.theta, query.goal_heading, turn_weight);
        return Ok((path, GraphStats { nodes: 1, edges: 0 }));
    }
    let covered =
        |p: Point2<f64>| polys.iter().any(|q| q.covers(p)) || zones.iter().any(|z| z.covers(p));
    // Every corner: polygon vertices, then zone vertices.
    let corners = || {
        polys
            .iter()
            .flat_map(|q| q.vertices())
            .chain(zones.iter().flat_map(|z| z.vertices().iter().copied()))
    };
    // Nodes: S, G, then free vertices not within EPS of an earlier node.
    let mut pos = vec![s, g];
    for v in corners() {
        if !covered(v) && query.allows(v) && pos.iter().all(|&p| (p - v).norm() >= EPS) {
            pos.push(v);
        }
    }
    let node_of = |v: Point2<f64>| pos.iter().position(|&p| (p - v).norm() < EPS);
    let escape = |p: Point2<f64>, ahead: &dyn Fn(Point2<f64>) -> bool| {
        let poly_corners = polys
            .iter()
            .filter(|q| q.covers(p))
            .flat_map(|q| q.vertices());
        let zone_corners = zones
            .iter()
            .filter(|z| z.covers(p))
            .flat_map(|z| z.vertices().iter().copied());
        let mut cands: Vec<(bool, f64, usize)> = poly_corners
            .chain(zone_corners)
            .filter_map(|v| node_of(v).map(|id| (!ahead(v), (v - p).norm(), id)))
            .collect();
        cands.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
        cands.first().map(|c| c.2)
    };
    let (s_in, g_in) = (covered(s), covered(g));
    let dir = nalgebra::Vector2::new(query.start.theta.cos(), query.start.theta.sin());
    let esc_s = if s_in {
        Some(
            escape(s, &|v| (v - s).dot(&dir) >= -EPS)
                .ok_or(PlanError::NoEscape { which: "start" })?,
        )
    } else {
        None
    };
    let sg = (s - g) / (s - g).norm();
    let esc_g = if g_in {
        Some(
            escape(g, &|v| (v - g).dot(&sg) >= -EPS)
                .ok_or(PlanError::NoEscape { which: "goal" })?,
        )
    } else {
        None
    };
    let mut graph = UnGraph::<(), f64>::new_undirected();
    let idx: Vec<NodeIndex> = pos.iter().map(|_| graph.add_node(())).collect();
    for a in 0..pos.len() {
        for b in (a + 1)..pos.len() {
            let endpoint_rule = |id: usize, inside: bool| !(inside && (a == id || b == id));
            if !endpoint_rule(0, s_in) || !endpoint_rule(1, g_in) {
                continue;
            }
            let (pa, pb) = (pos[a], pos[b]);
            if !polys.iter().any(|q| q.blocks(pa, pb)) && !zones.iter().any(|z| z.blocks(pa, pb)) {
                let _ = graph.add_edge(idx[a], idx[b], (pos[a] - pos[b]).norm());
            }
        }
    }
    if let Some(v) = esc_s {
        let _ = graph.add_edge(idx[0], idx[v], (pos[v] - s).norm());
    }
    if let Some(v) = esc_g {
        let _ = graph.add_edge(idx[v], idx[1], (pos[v] - g).norm());
    }
    let stats = GraphStats {
        nodes: pos.len(),
        edges: graph.edge_count(),
    };
    let ids: Vec<usize> = if turn_weight == 0.0 {
        let (_, route) = astar(&graph, idx[0], |n| n == idx[1], |e| *e.weight(), |_| 0.0)
            .ok_or(PlanError::NoPath)?;
        route.into_iter().map(NodeIndex::index).collect()
    } else {
        avg_route(&graph, &pos, query, turn_weight)?
    };
    let path = Path::from_points(
        ids.into_iter().map(|i| pos[i]),
        query.start.theta,
        query.goal_heading,
        turn_weight,
    );
    Ok((path, stats))
}

/// AVG over the full graph: one state per directed edge plus a source and a sink.
fn avg_route(
    graph: &UnGraph<(), f64>,
    pos: &[Point2<f64>],
    query: &Query,
    w: f64,
) -> Result<Vec<usize>, PlanError> {
    let mut aug = DiGraph::<(usize, usize), f64>::new();
    let source = aug.add_node((0, 0));
    let sink = aug.add_node((1, 1));
    let mut state = std::collections::HashMap::new();
    for e in graph.edge_indices() {
        let Some((a, b)) = graph.edge_endpoints(e) else {
            continue;
        };
        for (i, j) in [(a.index(), b.index()), (b.index(), a.index())] {
            let _ = state.insert((i, j), aug.add_node((i, j)));
        }
    }
    let head = |i: usize, j: usize| segment_heading(pos[i], pos[j]);
    let terminal = |i: usize, j: usize| {
        query
            .goal_heading
            .map_or(0.0, |tg| w * wrap_angle(tg - head(i, j)).abs())
    };
    for (&(i, j), &n) in &state {
        let len = (pos[j] - pos[i]).norm();
        if i == 0 {
            let c = len + w * wrap_angle(head(0, j) - query.start.theta).abs();
            let _ = aug.add_edge(source, n, c);
        }
        if j == 1 {
            let _ = aug.add_edge(n, sink, terminal(i, j));
            continue;
        }
        for nb in graph.neighbors(NodeIndex::new(j)) {
            let k = nb.index();
            if let Some(&m) = state.get(&(j, k)) {
                let c = (pos[k] - pos[j]).norm() + w * wrap_angle(head(j, k) - head(i, j)).abs();
                let _ = aug.add_edge(n, m, c);
            }
        }
    }
    let (_, route) =
        astar(&aug, source, |n| n == sink, |e| *e.weight(), |_| 0.0).ok_or(PlanError::NoPath)?;
    let mut ids = vec![0];
    ids.extend(route[1..route.len() - 1].iter().map(|&n| aug[n].1));
    Ok(ids)
}
