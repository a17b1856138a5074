//! The lazy visibility-graph search shared by VG, AVG and DAVG.
//!
//! Nodes are the start `S` (id 0), the goal `G` (id 1), every polygon
//! vertex (id `2 + i·n + k`) and every zone vertex (from `2 + m·n` on, zone
//! after zone; zones are few, so their vertices get direct edges from every
//! node and are free of the tangency rule). Setup per query is linear in the number of
//! vertices plus the pairs of obstacles whose circumcircles meet (coverage and
//! merging of coincident vertices are decided there).
//!
//! The search is A* with the Euclidean heuristic over *directed edges* (the
//! AVG state `(previous, current)` of SPEC §2.2), or over nodes when the turn
//! weight is zero. Edges are generated lazily, per node, the first time the
//! search leaves it, and pruned to those tangent at both ends; visibility is
//! checked only when an edge is popped (lazy A*), which is exact because an
//! edge's cost does not depend on its visibility.

use crate::{PlanError, Query};
use sidestep_geometry::{EPS, Path, Point2, RegularPolygon, SideTable, Vector2, Zone, wrap_angle};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

pub(crate) const START: u32 = 0;
pub(crate) const GOAL: u32 = 1;
const NONE: u32 = u32::MAX;

/// Counts the search reports (SPEC §6 `nodes`, `edges`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GraphStats {
    /// Graph nodes: start, goal and the free, distinct polygon vertices.
    pub nodes: usize,
    /// Undirected visibility edges the search built and confirmed visible
    /// (the graph is built lazily, so this is what the search needed).
    pub edges: usize,
}

#[derive(Clone, Copy)]
struct Entry {
    f: f64,
    g: f64,
    edge: u32,
    parent: u32,
    /// NONE for an edge entry, [`ZONES`] for a node's zone block;
    /// otherwise the bundle slot to open next.
    slot: u32,
}

/// The `slot` of a queued zone block (see `Engine::z_range`).
const ZONES: u32 = NONE - 1;

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    /// Min-heap on `f`, ties to the larger `g` (deeper first), then to the
    /// edge found first: the documented deterministic tie rule.
    ///
    /// `f` and `g` are sums of lengths, turns and heuristics, so finite and
    /// `+0.0` or more: their bit patterns order like the values, and an
    /// integer comparison keeps the heap's sift loops free of the branches a
    /// float comparison chain compiles to.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .to_bits()
            .cmp(&self.f.to_bits())
            .then_with(|| self.g.to_bits().cmp(&other.g.to_bits()))
            .then_with(|| other.edge.cmp(&self.edge))
            .then_with(|| other.slot.cmp(&self.slot))
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Vis {
    Unknown,
    Visible,
    Blocked,
}

/// An allowed wedge at a vertex: the normals `(la, lb)` of its two lines,
/// non-negative inside it, and its two bounding unit rays.
type Wedge = ((Vector2<f64>, Vector2<f64>), [Vector2<f64>; 2]);

/// A node where the tangency rule applies, a polygon vertex or a zone
/// vertex: its neighbours on its polygon or zone, a point inside that
/// polygon or zone, and the polygon (NONE for a zone).
#[derive(Clone, Copy)]
struct Corner {
    prev: Point2<f64>,
    next: Point2<f64>,
    inside: Point2<f64>,
    poly: u32,
}

/// The tautness rule at a state's head: the head's position, the unit
/// incoming direction and the side (±1) its polygon lies on.
type Taut = (Point2<f64>, nalgebra::Vector2<f64>, f64);

/// What one search charges: turn weight, goal heading, node or edge states,
/// and the hysteresis penalty on first legs.
#[derive(Clone, Copy, Default)]
struct Params {
    turn_weight: f64,
    goal_heading: Option<f64>,
    node_level: bool,
    hysteresis: Option<Side>,
}

/// The side on which a path's first leg passes an obstacle: the obstacle's
/// centre and the sign of `(c − s) × (v − s)` for the first bend `v` seen
/// from the start `s` (+1: the bend is left of the line to the centre).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Side {
    pub(crate) center: Point2<f64>,
    pub(crate) sign: f64,
    /// Penalty (m) for a first leg on the other side.
    pub(crate) penalty: f64,
}

/// Reusable workspace: every buffer is cleared, never freed, between calls.
#[derive(Default)]
pub(crate) struct Engine {
    params: Params,
    polys: Vec<RegularPolygon>,
    sides: usize,
    /// The no-go zones of this query (SPEC §2.5), copied in place.
    zones: Vec<Zone>,
    /// Node id of the first zone vertex (`2 + m·n`).
    zbase: usize,
    /// Per zone vertex node: its zone neighbours' node ids, where the
    /// tangency rule applies (NONE for a merged or escape vertex, or when
    /// the start lies outside F).
    zone_nb: Vec<(u32, u32)>,
    /// The zone vertex nodes that are candidates (canonical, free, not the
    /// goal's escape).
    zone_free: Vec<u32>,
    /// Per zone vertex node: the mean of its zone's vertices (inside).
    zone_mid: Vec<Point2<f64>>,
    /// Node positions, indexed by node id.
    pos: Vec<Point2<f64>>,
    /// Canonical node of each node id (itself unless merged), NONE if covered.
    canon: Vec<u32>,
    /// How many polygons a canonical vertex node belongs to (merges add up).
    members: Vec<u8>,
    /// Per node: the polygon and vertex index where the tangency rule
    /// applies, polygon NONE for nodes free of it (start, goal, escape,
    /// merged).
    owner: Vec<(u32, u32)>,
    escape_start: u32,
    escape_goal: u32,
    /// The start lies outside the playable area (and in no polygon): its
    /// first leg may cross the border, so the first bend may be any node
    /// (see [`Engine::setup`]).
    start_outside: bool,
    /// Direct candidate edges per node: a range into the flat arrays below.
    range: Vec<(u32, u32)>,
    /// Per node: its candidate edges to zone vertices (a range into the
    /// flat arrays) and a lower bound on `|j − v| + |v − G|` over them. They
    /// are pushed only when a queued zone block (slot [`ZONES`]) with that
    /// bound is popped: zones far from the way are never touched (−22 %
    /// instructions with four corner zones at 64 × 16).
    z_range: Vec<(u32, u32)>,
    z_lb: Vec<f64>,
    /// Per node and wedge (`2 j + w`, see [`Engine::sides_of`]): first
    /// bundle slot and number of bundles, NONE until built.
    block: Vec<(u32, u32)>,
    /// Per bundle slot: polygon, lower bound, edge range once opened.
    b_order: Vec<u32>,
    b_lb: Vec<f64>,
    /// Per bundle slot: which of the polygon's two tangents can leave
    /// within the wedge (see [`tangents_may_leave`]).
    b_sides: Vec<[bool; 2]>,
    b_range: Vec<(u32, u32)>,
    e_src: Vec<u32>,
    e_dst: Vec<u32>,
    e_len: Vec<f64>,
    e_head: Vec<f64>,
    e_vis: Vec<Vis>,
    /// Closing parent per edge (edge search) or per node (node search).
    closed: Vec<u32>,
    heap: BinaryHeap<Entry>,
    /// The next entry to pop, when it is held out of `heap` (see `queue`).
    pending: Option<Entry>,
    /// Unit vertex directions and edge normals for the current sides.
    table: SideTable,
    /// Per edge: polygons it is known not to enter (tangent at an end).
    e_skip: Vec<(u32, u32)>,
    visible_edges: usize,
    scratch: Vec<u32>,
    /// The last path's first bend: its polygon's centre and side.
    first_bend: Option<Side>,
    /// Per node: heading to the goal, NaN until first needed.
    goal_head: Vec<f64>,
    /// The polygons with a free vertex (the others have no edge to give).
    live: Live,
    /// Per polygon: the box of its circumcircle, `[min x, min y, max x, max y]`.
    boxes: Vec<[f64; 4]>,
    /// Per live polygon, scratch of `bundles`: how it lies to the wedge.
    wedge_code: Vec<u8>,
    /// Scratch of `bundles`: the live polygons that meet the wedge.
    picked: Vec<u32>,
}

/// The polygons with a free vertex, as columns (the per-wedge scan of
/// `bundles` reads them all).
#[derive(Default)]
struct Live {
    id: Vec<u32>,
    cx: Vec<f64>,
    cy: Vec<f64>,
    /// Circumradius + EPS.
    r: Vec<f64>,
    /// `|G − c| − R`: no vertex is nearer the goal (the bundle bound adds
    /// [`tangent_length_bound`] for the near side).
    to_goal: Vec<f64>,
}

impl Live {
    fn clear(&mut self) {
        self.id.clear();
        self.cx.clear();
        self.cy.clear();
        self.r.clear();
        self.to_goal.clear();
    }

    fn push(&mut self, id: u32, p: &RegularPolygon, goal: Point2<f64>) {
        let c = p.center();
        self.id.push(id);
        self.cx.push(c.x);
        self.cy.push(c.y);
        self.r.push(p.circumradius() + EPS);
        self.to_goal.push((goal - c).norm() - p.circumradius());
    }
}

impl Engine {
    /// The first bend of the last path: its polygon's centre and the side
    /// it passes (with zero penalty), if the path bends at all.
    pub(crate) fn first_bend(&self) -> Option<Side> {
        self.first_bend
    }

    /// Confirmed visible edges of the last search, as segments.
    pub(crate) fn visible_segments(&self) -> Vec<(Point2<f64>, Point2<f64>)> {
        (0..self.e_src.len())
            .filter(|&e| self.e_vis[e] == Vis::Visible)
            .map(|e| {
                (
                    self.pos[self.e_src[e] as usize],
                    self.pos[self.e_dst[e] as usize],
                )
            })
            .collect()
    }

    /// Plans over `polys` (all with the same number of sides).
    ///
    /// `hysteresis`: the previous plan's first side and the penalty for a
    /// first leg on the other side of that obstacle.
    pub(crate) fn plan<'z>(
        &mut self,
        polys: impl IntoIterator<Item = RegularPolygon>,
        zones: impl IntoIterator<Item = &'z Zone>,
        query: &Query,
        turn_weight: f64,
        hysteresis: Option<Side>,
        out: &mut Path,
    ) -> Result<GraphStats, PlanError> {
        self.params.hysteresis = hysteresis;
        self.polys.clear();
        self.polys.extend(polys);
        self.boxes.clear();
        self.boxes.extend(self.polys.iter().map(|p| {
            let (c, r) = (p.center(), p.circumradius());
            [c.x - r, c.y - r, c.x + r, c.y + r]
        }));
        self.sides = self.polys.first().map_or(3, RegularPolygon::sides);
        crate::copy_zones(&mut self.zones, zones);
        let nodes = self.setup(query)?;
        let node_level = turn_weight == 0.0;
        self.search(query, turn_weight, node_level, out)?;
        Ok(GraphStats {
            nodes,
            edges: self.visible_edges,
        })
    }

    /// The side table for `n` sides, rebuilt only when `n` changes.
    pub(crate) fn table_for(&mut self, n: usize) -> &SideTable {
        if self.table.sides() != n {
            self.table = SideTable::new(n);
        }
        &self.table
    }

    /// Positions, coverage, merged vertices, escapes and the live polygons;
    /// returns the number of graph nodes.
    fn setup(&mut self, query: &Query) -> Result<usize, PlanError> {
        let n = self.sides;
        let m = self.polys.len();
        self.zbase = 2 + m * n;
        let count = self.zbase + self.zones.iter().map(|z| z.vertices().len()).sum::<usize>();
        let (s, g) = (query.start.position, query.goal);
        self.pos.clear();
        self.pos.push(s);
        self.pos.push(g);
        self.table_for(n);
        for p in &self.polys {
            let (c, r) = (p.center(), p.circumradius());
            let table = &self.table;
            self.pos.extend((0..n).map(|k| c + table.vertex(k) * r));
        }
        for z in &self.zones {
            self.pos.extend_from_slice(z.vertices());
        }
        self.canon.clear();
        self.canon.extend(0..count as u32);
        self.members.clear();
        self.members.resize(count, 1);
        self.owner.clear();
        self.owner.extend([(NONE, 0); 2]);
        for i in 0..m as u32 {
            self.owner.extend((0..n as u32).map(|k| (i, k)));
        }
        self.owner.resize(count, (NONE, 0));

        // Vertices outside the playable area are not nodes (SPEC §2.5).
        if query.area.is_some() {
            for id in 2..count {
                if !query.allows(self.pos[id]) {
                    self.canon[id] = NONE;
                }
            }
        }
        // Coverage and coincidence between polygons whose circumcircles meet.
        for i in 0..m {
            for j in (i + 1)..m {
                let (pi, pj) = (self.polys[i], self.polys[j]);
                let reach = pi.circumradius() + pj.circumradius() + EPS;
                if (pi.center() - pj.center()).norm_squared() > reach * reach {
                    continue;
                }
                self.cover_and_merge(i, j);
                self.cover_and_merge(j, i);
            }
        }
        if !self.zones.is_empty() {
            self.cover_and_merge_zones();
        }
        // Start and goal: coverage and coincidence with vertices.
        let start_cover = self.mark_endpoint(START, s);
        let goal_cover = self.mark_endpoint(GOAL, g);
        // One pass over the vertices: compress so that every id points
        // straight at its canonical node, free merged vertices of the
        // tangency rule, count the nodes and list the live polygons.
        let mut nodes = 2;
        self.live.clear();
        for (i, p) in self.polys.iter().enumerate() {
            let mut live = false;
            for v in 2 + i * n..2 + (i + 1) * n {
                let c = self.find(v as u32);
                self.canon[v] = c;
                live |= c != NONE;
                nodes += usize::from(c == v as u32);
                if self.members[v] > 1 {
                    self.owner[v].0 = NONE;
                }
            }
            if live {
                self.live.push(i as u32, p, g);
            }
        }
        for v in self.zbase..count {
            let c = self.find(v as u32);
            self.canon[v] = c;
            nodes += usize::from(c == v as u32);
        }
        self.escape_start = NONE;
        self.escape_goal = NONE;
        if start_cover {
            let dir = nalgebra::Vector2::new(query.start.theta.cos(), query.start.theta.sin());
            self.escape_start = self
                .escape_vertex(s, |v| (v - s).dot(&dir) >= -EPS)
                .ok_or(PlanError::NoEscape { which: "start" })?;
            self.owner[self.escape_start as usize].0 = NONE;
        }
        // A start outside F (SPEC §2.5) walks in: its first leg may cross the
        // border, so the best first bend can be a vertex where the path is
        // neither tangent nor taut (the taut bend would be a vertex outside
        // F). The first leg may then go to any node, and every node is free
        // of the tangency rule; from the first bend on the path stays in the
        // convex F, where the target-side tangency still holds.
        self.start_outside = !start_cover && !query.allows(s);
        if self.start_outside {
            for id in 2..count {
                if self.canon[id] == id as u32 {
                    self.owner[id].0 = NONE;
                }
            }
        }
        // Zone vertices obey the tangency rule too (a shortest path bends at
        // a convex corner only with both legs tangent there), unless merged
        // or an escape (set after the escapes below).
        self.zone_nb.clear();
        self.zone_mid.clear();
        let mut first = self.zbase;
        for z in &self.zones {
            let k = z.vertices().len();
            let mid = z
                .vertices()
                .iter()
                .fold(Vector2::zeros(), |m, v| m + v.coords)
                / k as f64;
            self.zone_mid
                .extend(std::iter::repeat_n(Point2::from(mid), k));
            for i in 0..k {
                let v = first + i;
                let free = self.canon[v] == v as u32 && self.members[v] == 1 && !self.start_outside;
                self.zone_nb.push(if free {
                    (
                        (first + (i + k - 1) % k) as u32,
                        (first + (i + 1) % k) as u32,
                    )
                } else {
                    (NONE, NONE)
                });
            }
            first += k;
        }
        if goal_cover {
            let sg = s - g;
            let len = sg.norm();
            self.escape_goal = self
                .escape_vertex(g, |v| len < EPS || (v - g).dot(&sg) / len >= -EPS)
                .ok_or(PlanError::NoEscape { which: "goal" })?;
            self.owner[self.escape_goal as usize].0 = NONE;
        }
        for e in [self.escape_start, self.escape_goal] {
            if e != NONE && e as usize >= self.zbase {
                self.zone_nb[e as usize - self.zbase] = (NONE, NONE);
            }
        }
        self.zone_free.clear();
        let escape_goal = self.escape_goal;
        self.zone_free.extend(
            (self.zbase as u32..self.canon.len() as u32)
                .filter(|&t| self.canon[t as usize] == t && t != escape_goal),
        );
        Ok(nodes)
    }

    /// Vertices of polygon `i` covered by polygon `j` are removed; vertices
    /// of `i` within EPS of a vertex of `j` are merged into the smaller id.
    fn cover_and_merge(&mut self, i: usize, j: usize) {
        let n = self.sides;
        let pj = self.polys[j];
        let (outer, inner) = (pj.circumradius() + EPS, pj.circumradius() - EPS);
        for k in 0..n {
            let id = 2 + i * n + k;
            let v = self.pos[id];
            let d2 = (v - pj.center()).norm_squared();
            if d2 > outer * outer {
                continue;
            }
            if pj.covers_in(v, &self.table) {
                self.canon[id] = NONE;
                continue;
            }
            if d2 < inner * inner {
                continue;
            }
            // Near the circumcircle: may coincide with a vertex of j.
            if let Some(kj) = (0..n).find(|&kj| (self.pos[2 + j * n + kj] - v).norm() < EPS) {
                self.merge(id as u32, (2 + j * n + kj) as u32);
            }
        }
    }

    /// Zones against everything: polygon vertices inside a zone and zone
    /// vertices inside a polygon or another zone are removed; a zone vertex
    /// within EPS of a polygon vertex or of an earlier zone's vertex is
    /// merged into it.
    fn cover_and_merge_zones(&mut self) {
        let n = self.sides;
        let in_zone = |zones: &[Zone], skip: usize, p: Point2<f64>| {
            zones
                .iter()
                .enumerate()
                .any(|(zi, z)| zi != skip && z.covers(p))
        };
        for id in 2..self.zbase {
            if self.canon[id] != NONE && in_zone(&self.zones, usize::MAX, self.pos[id]) {
                self.canon[id] = NONE;
            }
        }
        let mut id = self.zbase;
        for zi in 0..self.zones.len() {
            for _ in 0..self.zones[zi].vertices().len() {
                let v = self.pos[id];
                let mut twin = None;
                let mut covered = in_zone(&self.zones, zi, v);
                for (i, p) in self.polys.iter().enumerate() {
                    let d = (v - p.center()).norm();
                    if covered || d > p.circumradius() + EPS {
                        continue;
                    }
                    covered = p.covers_in(v, &self.table);
                    if twin.is_none() && d >= p.circumradius() - EPS {
                        let first = 2 + i * n;
                        twin = (first..first + n).find(|&o| (self.pos[o] - v).norm() < EPS);
                    }
                }
                if twin.is_none() {
                    twin = (self.zbase..id).find(|&o| (self.pos[o] - v).norm() < EPS);
                }
                if covered {
                    self.canon[id] = NONE;
                } else if let Some(other) = twin {
                    self.merge(id as u32, other as u32);
                }
                id += 1;
            }
        }
    }

    /// Canonical node of `id`, NONE when it (or what it merged into) is covered.
    fn find(&self, mut id: u32) -> u32 {
        loop {
            let c = self.canon[id as usize];
            if c == NONE || c == id {
                return c;
            }
            id = c;
        }
    }

    fn merge(&mut self, a: u32, b: u32) {
        if self.canon[a as usize] == NONE || self.canon[b as usize] == NONE {
            return;
        }
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb && ra != NONE && rb != NONE {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.canon[hi as usize] = lo;
            self.members[lo as usize] += self.members[hi as usize];
        }
    }

    /// Marks vertices coinciding with endpoint `id` as merged into it;
    /// returns whether the endpoint is covered.
    fn mark_endpoint(&mut self, id: u32, p: Point2<f64>) -> bool {
        let n = self.sides;
        let mut covered = false;
        for i in 0..self.polys.len() {
            let poly = self.polys[i];
            let d = (p - poly.center()).norm();
            if d > poly.circumradius() + EPS {
                continue;
            }
            covered |= poly.covers_in(p, &self.table);
            if d >= poly.circumradius() - EPS {
                for k in 0..n {
                    let v = 2 + i * n + k;
                    if (self.pos[v] - p).norm() < EPS && self.canon[v] != NONE {
                        let root = self.find(v as u32);
                        self.canon[root as usize] = id;
                        self.canon[v] = id;
                    }
                }
            }
        }
        for (zi, z) in self.zones.iter().enumerate() {
            covered |= z.covers(p);
            for (k, &v) in z.vertices().iter().enumerate() {
                let vid = self.zone_vertex(zi, k);
                if (v - p).norm() < EPS && self.canon[vid] != NONE {
                    let root = self.find(vid as u32);
                    self.canon[root as usize] = id;
                    self.canon[vid] = id;
                }
            }
        }
        covered
    }

    /// Node id of vertex `k` of zone `zi`.
    fn zone_vertex(&self, zi: usize, k: usize) -> usize {
        self.zbase
            + self.zones[..zi]
                .iter()
                .map(|z| z.vertices().len())
                .sum::<usize>()
            + k
    }

    /// The free vertex closest to `p` among the vertices of the polygons
    /// covering `p`, preferring those passing `ahead`; ties to the lower id.
    fn escape_vertex(&self, p: Point2<f64>, ahead: impl Fn(Point2<f64>) -> bool) -> Option<u32> {
        let n = self.sides;
        let mut best: [Option<(f64, u32)>; 2] = [None, None];
        let mut offer = |id: usize| {
            let c = self.canon[id];
            if c == NONE {
                return;
            }
            let v = self.pos[id];
            let d = (v - p).norm();
            let slot = usize::from(!ahead(v));
            if best[slot].is_none_or(|(bd, bid)| d < bd || (d == bd && c < bid)) {
                best[slot] = Some((d, c));
            }
        };
        for (i, poly) in self.polys.iter().enumerate() {
            if poly.covers_in(p, &self.table) {
                (2 + i * n..2 + (i + 1) * n).for_each(&mut offer);
            }
        }
        let mut first = self.zbase;
        for z in &self.zones {
            let k = z.vertices().len();
            if z.covers(p) {
                (first..first + k).for_each(&mut offer);
            }
            first += k;
        }
        best[0].or(best[1]).map(|(_, id)| id)
    }

    /// The polygon and vertex of a vertex node that must be tangent, if any.
    fn tangent_owner(&self, id: u32) -> Option<(usize, usize)> {
        let (i, k) = self.owner[id as usize];
        (i != NONE).then_some((i as usize, k as usize))
    }

    /// The tangency rule's corner at node `id`, if the rule applies there.
    #[inline]
    fn corner(&self, id: u32) -> Option<Corner> {
        if let Some((oi, k)) = self.tangent_owner(id) {
            let n = self.sides;
            return Some(Corner {
                prev: self.vertex_pos(oi, (k + n - 1) % n),
                next: self.vertex_pos(oi, (k + 1) % n),
                inside: self.polys[oi].center(),
                poly: oi as u32,
            });
        }
        self.zone_corner(id)
    }

    /// [`Engine::corner`] at a zone vertex.
    fn zone_corner(&self, id: u32) -> Option<Corner> {
        let z = (id as usize).checked_sub(self.zbase)?;
        let &(prev, next) = self.zone_nb.get(z)?;
        (prev != NONE).then(|| Corner {
            prev: self.pos[prev as usize],
            next: self.pos[next as usize],
            inside: self.zone_mid[z],
            poly: NONE,
        })
    }

    /// [`Corner::inside`] of [`Engine::corner`], without the rest.
    fn corner_inside(&self, id: u32) -> Option<Point2<f64>> {
        if let Some((oi, _)) = self.tangent_owner(id) {
            return Some(self.polys[oi].center());
        }
        let z = (id as usize).checked_sub(self.zbase)?;
        (self.zone_nb.get(z)?.0 != NONE).then(|| self.zone_mid[z])
    }

    fn vertex_pos(&self, i: usize, k: usize) -> Point2<f64> {
        self.pos[2 + i * self.sides + k]
    }

    /// First visit of node `j`: its direct edges (goal, escape, the
    /// neighbours on its own polygon). Its polygon bundles come per side,
    /// from [`Engine::bundles`], when a state first needs them.
    fn expand(&mut self, j: u32) {
        let begin = self.e_src.len() as u32;
        let n = self.sides;
        if j == START && self.escape_start != NONE {
            self.push_edge(j, self.escape_start, Vis::Visible);
            self.range[j as usize] = (begin, self.e_src.len() as u32);
            self.block[2 * j as usize] = (0, 0);
            return;
        }
        if j == START && self.start_outside {
            for t in 2..self.canon.len() as u32 {
                if self.canon[t as usize] == t {
                    self.push_direct(j, t, NONE);
                }
            }
        }
        if j == self.escape_goal {
            self.push_edge(j, GOAL, Vis::Visible);
        } else if self.escape_goal == NONE {
            self.push_direct(j, GOAL, NONE);
        } else {
            self.push_direct(j, self.escape_goal, NONE);
        }
        if let Some((oi, k)) = self.tangent_owner(j) {
            for kk in [(k + 1) % n, (k + n - 1) % n] {
                let t = self.canon[2 + oi * n + kk];
                self.push_direct(j, t, oi as u32);
            }
        }
        let mid = self.e_src.len() as u32;
        self.range[j as usize] = (begin, mid);
        if (j == START && self.start_outside) || self.zone_free.is_empty() {
            return;
        }
        // Zone vertices: candidates from every node (the start outside F
        // already has every node), kept when tangent at both ends (see
        // `push_direct`, here with the corner at j looked up once), in a
        // block of their own queued by a lower bound.
        let pj = self.pos[j as usize];
        let corner = self.corner(j);
        let j_poly = self.tangent_owner(j).map_or(NONE, |(oi, _)| oi as u32);
        for q in 0..self.zone_free.len() {
            let t = self.zone_free[q];
            let pt = self.pos[t as usize];
            if t != j
                && self.zone_tangent(t, pj)
                && corner.is_none_or(|c| sidestep_geometry::tangent_at(pt, pj, c.prev, c.next))
            {
                self.push_edge_skipping(j, t, Vis::Unknown, (j_poly, NONE));
            }
        }
        let end = self.e_src.len() as u32;
        let goal = self.pos[GOAL as usize];
        let lb = (mid..end)
            .map(|e| {
                self.e_len[e as usize] + (goal - self.pos[self.e_dst[e as usize] as usize]).norm()
            })
            .fold(f64::INFINITY, f64::min);
        self.z_range[j as usize] = (mid, end);
        self.z_lb[j as usize] = lb;
    }

    /// The unit normals of the lines `j → a` and `j → b` (the neighbours of
    /// vertex `j` on polygon `oi`, `j` being vertex `k`), signed so that
    /// wedge `w` of the two allowed at `j` is where both are non-negative,
    /// and the wedge's two bounding unit rays. Wedge 0 holds the direction
    /// `j − a` (the edge `a → j` continued), wedge 1 its mirror image
    /// through `j`.
    fn wedge(&self, j: u32, c: Corner, w: usize) -> Wedge {
        let pj = self.pos[j as usize];
        let (a, b) = (c.prev, c.next);
        let na = (a - pj).normalize();
        let nb = (b - pj).normalize();
        // Towards b for line j→a and away from a for line j→b: both
        // non-negative between the rays along j − a and b − j.
        let mut la = Vector2::new(-na.y, na.x);
        let mut lb = Vector2::new(-nb.y, nb.x);
        if la.dot(&(b - pj)) < 0.0 {
            la = -la;
        }
        if lb.dot(&(a - pj)) > 0.0 {
            lb = -lb;
        }
        let rays = [-na, nb];
        if w == 0 {
            ((la, lb), rays)
        } else {
            ((-la, -lb), rays.map(|r| -r))
        }
    }

    /// Which bundle blocks a state at node `j` with tautness rule `taut`
    /// uses: a vertex that must be tangent leaves within one of two thin
    /// wedges (2π/n each), and a state bending towards its polygon on side
    /// `σ` only within the wedge whose directions have the polygon on side
    /// `σ` — in the other, the only directions on the polygon's side of the
    /// incoming line turn back by more than π − 2π/n with nothing of the
    /// polygon inside the turn, and such a spike is never on a shortest path
    /// (pulling it tight shortens it and sweeps the same angle). Returns the
    /// range of wedges: `0..1` for nodes free of the rule.
    fn sides_of(&self, j: u32, taut: Option<Taut>) -> std::ops::Range<usize> {
        // The corner's previous vertex and inside (a polygon's looked up
        // without the rest: this runs for every state).
        let (a, inside) = match self.tangent_owner(j) {
            Some((oi, k)) => (
                self.vertex_pos(oi, (k + self.sides - 1) % self.sides),
                self.polys[oi].center(),
            ),
            None => match self.zone_corner(j) {
                Some(c) => (c.prev, c.inside),
                None => return 0..1,
            },
        };
        let Some((pj, _, side)) = taut else {
            return 0..2;
        };
        // The side of the polygon seen along j − a: that of wedge 0.
        let w0 = (pj - a).perp(&(inside - pj)).signum();
        let w = usize::from(w0 != side);
        w..w + 1
    }

    /// Builds the bundle block of node `j`, wedge `w` (see
    /// [`Engine::sides_of`]) on first use: one bundle per other polygon
    /// that meets the wedge, sorted by a lower bound on `|p − v| + |v − G|`
    /// over its tangent vertices `v` (and `|p − G|`).
    fn bundles(&mut self, j: u32, w: usize) {
        if self.block[2 * j as usize + w].0 != NONE {
            return;
        }
        let corner = self.corner(j);
        let pj = self.pos[j as usize];
        let goal = self.pos[GOAL as usize];
        let hj = (goal - pj).norm();
        let start = self.b_order.len();
        // Angular slack of the exact tangency test at j (EPS over the
        // shorter side).
        let pad = corner.map_or(0.0, |c| {
            let side = (c.prev - pj).norm().min((c.next - pj).norm());
            1e-7 + 16.0 * EPS / side.max(EPS)
        });
        let (wedge, rays) = corner.map(|c| self.wedge(j, c, w)).unzip();
        let own = corner.map_or(NONE, |c| c.poly);
        // The circumcircle against the wedge, for all live polygons at once
        // (branch-free, so it vectorises): 0 outside, 1 wholly inside, 2 in
        // between (the finer test decides).
        let live = &self.live;
        self.wedge_code.clear();
        match wedge {
            Some((la, lb)) => {
                self.wedge_code
                    .extend(
                        live.cx
                            .iter()
                            .zip(&live.cy)
                            .zip(&live.r)
                            .map(|((&cx, &cy), &r)| {
                                let (dx, dy) = (cx - pj.x, cy - pj.y);
                                let da = la.x * dx + la.y * dy;
                                let db = lb.x * dx + lb.y * dy;
                                let out = (da <= -r) | (db <= -r);
                                let inside = (da >= r) & (db >= r);
                                u8::from(!out) + u8::from(!out & !inside)
                            }),
                    )
            }
            None => self.wedge_code.resize(live.id.len(), 1),
        }
        // The polygons to bundle, compacted without branches (which
        // polygons meet a wedge is data the branch predictor cannot learn).
        self.picked.clear();
        self.picked.resize(live.id.len(), 0);
        let mut picked = 0;
        for (q, (&code, &i)) in self.wedge_code.iter().zip(&live.id).enumerate() {
            self.picked[picked] = q as u32;
            picked += usize::from((code != 0) & (i != own));
        }
        // Occlusion: when every ray of the wedge crosses some polygon's
        // inscribed disc, every edge of the wedge to a vertex wholly beyond
        // that disc passes through the polygon, and would be found blocked.
        let depth = rays.map_or(f64::INFINITY, |rays| {
            self.picked[..picked]
                .iter()
                .map(|&q| occlusion_depth(pj, rays, pad, &self.polys[live.id[q as usize] as usize]))
                .fold(f64::INFINITY, f64::min)
        });
        for &q in &self.picked[..picked] {
            let q = q as usize;
            let (code, i) = (self.wedge_code[q], live.id[q]);
            let poly = &self.polys[i as usize];
            if (poly.center() - pj).norm() - poly.circumradius() > depth + 1e-6 {
                continue;
            }
            let sides = match wedge {
                Some(wedge) if code == 2 => tangents_may_leave(pj, poly, wedge, pad),
                _ => [true, true],
            };
            if sides == [false, false] {
                continue;
            }
            let lb = (tangent_length_bound(pj, poly) + live.to_goal[q]).max(hj);
            self.b_order.push(i);
            self.b_lb.push(lb);
            self.b_sides.push(sides);
        }
        let count = self.b_order.len() - start;
        // Sort the block by bound, ties to the lower polygon index: an
        // insertion sort in place (blocks hold about five bundles; the
        // bounds are finite).
        let (lbs, order) = (&mut self.b_lb[start..], &mut self.b_order[start..]);
        let sides = &mut self.b_sides[start..];
        for q in 1..count {
            let (key, id, side) = (lbs[q], order[q], sides[q]);
            let mut p = q;
            while p > 0 && (lbs[p - 1] > key || (lbs[p - 1] == key && order[p - 1] > id)) {
                lbs[p] = lbs[p - 1];
                order[p] = order[p - 1];
                sides[p] = sides[p - 1];
                p -= 1;
            }
            lbs[p] = key;
            order[p] = id;
            sides[p] = side;
        }
        self.b_range.resize(self.b_order.len(), (NONE, NONE));
        self.block[2 * j as usize + w] = (start as u32, count as u32);
    }

    /// The end of the bundle block of node `j` that holds `slot`.
    fn block_end(&self, j: u32, slot: u32) -> u32 {
        let blocks = &self.block[2 * j as usize..2 * j as usize + 2];
        blocks
            .iter()
            .find(|&&(b, c)| b != NONE && (b..b + c).contains(&slot))
            .map_or(slot, |&(b, c)| b + c)
    }
}

/// The heading of `b − a`, as [`sidestep_geometry::segment_heading`] to
/// within 1e-15 rad (tested) but without the libm call: the search takes
/// one per edge and per node and only compares sums of them (the path's
/// reported turn comes from `Path`, with libm). Cephes' rational
/// approximation of `atan` on `[0, 0.66]` (relative error 2.6e-18), after
/// the octant reduction to `[0, 1]` and, above 0.66,
/// `atan t = π/4 + atan((t − 1)/(t + 1))`.
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
fn heading(a: Point2<f64>, b: Point2<f64>) -> f64 {
    atan2(b.y - a.y, b.x - a.x)
}

/// `y.atan2(x)` to within 1e-15 rad without the libm call (see
/// [`heading`]); 0 for the origin.
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    const P: [f64; 5] = [
        -8.750608600031904122785e-1,
        -1.615753718733365076637e1,
        -7.500855792314704667340e1,
        -1.228866684490136173410e2,
        -6.485021904942025371773e1,
    ];
    const Q: [f64; 5] = [
        2.485846490142306297962e1,
        1.650270098316988542046e2,
        4.328810604912902668951e2,
        4.853903996359136964868e2,
        1.945506571482613964425e2,
    ];
    const MOREBITS: f64 = 6.123233995736765886130e-17;
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    if hi == 0.0 {
        return 0.0;
    }
    // Selects, not branches: the octant is data no predictor learns.
    let t = lo / hi;
    let k = f64::from(u8::from(t > 0.66));
    let u = (t - k) / (1.0 + k * t);
    let z = u * u;
    let p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    let q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    let h = k * FRAC_PI_4 + (u + u * z * p / q);
    let steep = FRAC_PI_2 - h + MOREBITS;
    let h = if ay > ax { steep } else { h };
    let back = PI - h + 2.0 * MOREBITS;
    let h = if x < 0.0 { back } else { h };
    if y < 0.0 { -h } else { h }
}

/// A lower bound on `|p − v|` over the tangent vertices `v` of `poly` seen
/// from `p`. Outside the circumcircle (radius `R`, centre `c`, `d = |p − c|`)
/// a tangent line stays at least the apothem `ρ` from `c`, and along such a
/// line the points at distance `R` from `c` are at least
/// `√(d² − ρ²) − √(R² − ρ²)` from `p` (the least at distance exactly `ρ`):
/// tighter than `d − R` by up to the half side. 1e-7 m absorbs the tangency
/// test's EPS.
fn tangent_length_bound(p: Point2<f64>, poly: &RegularPolygon) -> f64 {
    let (r_out, r_in) = (poly.circumradius(), poly.apothem());
    let d2 = (p - poly.center()).norm_squared();
    let d = d2.sqrt();
    if d <= r_out {
        return d - r_out;
    }
    let half_side = (r_out * r_out - r_in * r_in).max(0.0).sqrt();
    ((d2 - r_in * r_in).sqrt() - half_side - 1e-7).max(d - r_out)
}

/// How far the wedge from `p` between the unit rays `rays` (less than π
/// apart) is hidden by `poly`: when both rays — so every ray between them —
/// cross the polygon's inscribed disc with `pad` radians to spare, every
/// segment from `p` within the wedge longer than the returned distance
/// passes through the polygon; `∞` otherwise.
fn occlusion_depth(
    p: Point2<f64>,
    rays: [Vector2<f64>; 2],
    pad: f64,
    poly: &RegularPolygon,
) -> f64 {
    let rel = poly.center() - p;
    let d = rel.norm();
    // Room for the tangency test's tolerance on directions.
    let rho = poly.apothem() - 1e-6 - d * pad;
    let crossed = rays
        .iter()
        .all(|u| (rel.dot(u) > 0.0) & (u.perp(&rel).abs() < rho));
    if crossed {
        d + poly.apothem()
    } else {
        f64::INFINITY
    }
}

/// Whether a line from `p` tangent to `poly` can leave within the wedge
/// `{d : la·d ≥ 0, lb·d ≥ 0}` at `p` (unit normals, as [`Engine::wedge`]),
/// per side as [`RegularPolygon::tangent_vertices_on`] takes them: the
/// tangent clockwise of the centre's direction, then the other.
/// Seen from `p`, each tangent direction lies between the tangents to the
/// inscribed and to the circumscribed circle; a side whose whole arc lies
/// strictly (by `pad` radians) outside one of the wedge's half-planes has no
/// edge in the wedge. Conservative: `true` when in doubt.
fn tangents_may_leave(
    p: Point2<f64>,
    poly: &RegularPolygon,
    (la, lb): (Vector2<f64>, Vector2<f64>),
    pad: f64,
) -> [bool; 2] {
    let rel = poly.center() - p;
    let d = rel.norm();
    let (r_out, r_in) = (poly.circumradius(), poly.apothem());
    if d <= r_out * (1.0 + 1e-6) + 1e-6 {
        return [true, true];
    }
    let q = rel / d;
    let rot = |s: f64, sign: f64| {
        let c = (1.0 - s * s).max(0.0).sqrt();
        let s = sign * s;
        Vector2::new(q.x * c - q.y * s, q.x * s + q.y * c)
    };
    let (so, si) = (r_out / d, r_in / d);
    [-1.0, 1.0].map(|side| {
        let (e1, e2) = (rot(si, side), rot(so, side));
        let beyond = |l: Vector2<f64>| (l.dot(&e1) < -pad) & (l.dot(&e2) < -pad);
        !(beyond(la) | beyond(lb))
    })
}

impl Engine {
    /// A candidate edge `j → t`, subject to tangency at `j`; `t_poly` is a
    /// polygon the edge is known to be tangent to at `t` (or NONE). Polygons
    /// tangent at an end cannot be entered and are skipped by the visibility
    /// test.
    fn push_direct(&mut self, j: u32, t: u32, t_poly: u32) {
        if t == NONE
            || t == j
            || t == START
            || !self.zone_tangent(t, self.pos[j as usize])
            || !self.tangent_at_node(j, self.pos[t as usize])
        {
            return;
        }
        let j_poly = self.tangent_owner(j).map_or(NONE, |(oi, _)| oi as u32);
        self.push_edge_skipping(j, t, Vis::Unknown, (j_poly, t_poly));
    }

    /// The line from zone vertex `v` towards `p` is tangent to its zone at
    /// `v` (true for other nodes and for zone vertices free of the rule).
    fn zone_tangent(&self, v: u32, p: Point2<f64>) -> bool {
        let Some(&(prev, next)) = (v as usize)
            .checked_sub(self.zbase)
            .and_then(|k| self.zone_nb.get(k))
        else {
            return true;
        };
        prev == NONE
            || sidestep_geometry::tangent_at(
                p,
                self.pos[v as usize],
                self.pos[prev as usize],
                self.pos[next as usize],
            )
    }

    /// The line from node `j` towards `target` is tangent at `j` (always true
    /// for nodes free of the tangency rule).
    fn tangent_at_node(&self, j: u32, target: Point2<f64>) -> bool {
        if !self.zone_tangent(j, target) {
            return false;
        }
        match self.tangent_owner(j) {
            None => true,
            Some((oi, k)) => {
                let n = self.sides;
                sidestep_geometry::tangent_at(
                    target,
                    self.pos[j as usize],
                    self.vertex_pos(oi, (k + n - 1) % n),
                    self.vertex_pos(oi, (k + 1) % n),
                )
            }
        }
    }

    /// Opens bundle slot `slot` of node `j`: the edges from `j` to the
    /// tangent vertices of that polygon.
    fn open_bundle(&mut self, j: u32, slot: usize) -> (u32, u32) {
        if self.b_range[slot].0 != NONE {
            return self.b_range[slot];
        }
        let begin = self.e_src.len() as u32;
        let i = self.b_order[slot] as usize;
        let n = self.sides;
        let pj = self.pos[j as usize];
        let poly = self.polys[i];
        let mut targets = std::mem::take(&mut self.scratch);
        targets.clear();
        poly.tangent_vertices_on(
            pj,
            self.b_sides[slot],
            |k| self.pos[2 + i * n + k],
            |k| targets.push((2 + i * n + k) as u32),
        );
        for &t in &targets {
            let t = self.canon[t as usize];
            self.push_direct(j, t, i as u32);
        }
        self.scratch = targets;
        self.b_range[slot] = (begin, self.e_src.len() as u32);
        self.b_range[slot]
    }

    fn push_edge(&mut self, src: u32, dst: u32, vis: Vis) {
        self.push_edge_skipping(src, dst, vis, (NONE, NONE));
    }

    fn push_edge_skipping(&mut self, src: u32, dst: u32, vis: Vis, skip: (u32, u32)) {
        self.e_skip.push(skip);
        let (a, b) = (self.pos[src as usize], self.pos[dst as usize]);
        self.e_src.push(src);
        self.e_dst.push(dst);
        self.e_len.push((b - a).norm());
        // Headings only matter when turning costs something.
        let head = if self.params.turn_weight == 0.0 {
            0.0
        } else {
            heading(a, b)
        };
        self.e_head.push(head);
        self.e_vis.push(vis);
    }

    fn visible(&mut self, e: usize) -> bool {
        if self.e_vis[e] == Vis::Unknown {
            let (a, b) = (
                self.pos[self.e_src[e] as usize],
                self.pos[self.e_dst[e] as usize],
            );
            let (lo, hi) = (a.inf(&b), a.sup(&b));
            let skip = self.e_skip[e];
            let table = &self.table;
            // Broad phase on the circumcircles' boxes, 64 at a time into a
            // bit mask without branches (whether a box meets the segment's
            // box is data a branch predictor cannot learn: the short-circuit
            // form cost 6 % more time), then the exact test on the set bits.
            let mut blocked = false;
            for (chunk, boxes) in self.boxes.chunks(64).enumerate() {
                let mut mask = 0u64;
                for (bit, bx) in boxes.iter().enumerate() {
                    let meets = (bx[2] > lo.x) & (bx[0] < hi.x) & (bx[3] > lo.y) & (bx[1] < hi.y);
                    mask |= u64::from(meets) << bit;
                }
                while mask != 0 {
                    let i = (chunk * 64 + mask.trailing_zeros() as usize) as u32;
                    mask &= mask - 1;
                    if i != skip.0 && i != skip.1 && self.polys[i as usize].blocks_in(a, b, table) {
                        blocked = true;
                        break;
                    }
                }
                if blocked {
                    break;
                }
            }
            blocked = blocked || self.zones.iter().any(|z| z.blocks(a, b));
            self.e_vis[e] = if blocked { Vis::Blocked } else { Vis::Visible };
            if !blocked {
                self.visible_edges += 1;
            }
        }
        self.e_vis[e] == Vis::Visible
    }

    fn search(
        &mut self,
        query: &Query,
        w: f64,
        node_level: bool,
        out: &mut Path,
    ) -> Result<(), PlanError> {
        let count = self.pos.len();
        self.range.clear();
        self.range.resize(count, (NONE, NONE));
        self.z_range.clear();
        self.z_lb.clear();
        if !self.zone_free.is_empty() {
            self.z_range.resize(count, (0, 0));
            self.z_lb.resize(count, f64::INFINITY);
        }
        self.block.clear();
        self.block.resize(2 * count, (NONE, 0));
        self.b_order.clear();
        self.b_lb.clear();
        self.b_sides.clear();
        self.b_range.clear();
        self.e_src.clear();
        self.e_dst.clear();
        self.e_len.clear();
        self.e_head.clear();
        self.e_vis.clear();
        self.e_skip.clear();
        self.closed.clear();
        self.heap.clear();
        self.visible_edges = 0;
        self.goal_head.clear();
        self.goal_head.resize(count, f64::NAN);
        if node_level {
            self.closed.resize(count, NONE);
        }
        let theta_s = query.start.theta;
        self.params = Params {
            turn_weight: w,
            goal_heading: query.goal_heading,
            node_level,
            hysteresis: self.params.hysteresis,
        };
        self.first_bend = None;

        self.expand(START);
        self.pending = None;
        self.leave(START, NONE, 0.0, theta_s);
        let mut found = NONE;
        while let Some(Entry {
            g,
            edge,
            parent,
            slot,
            ..
        }) = self.pop()
        {
            if slot == ZONES {
                // A zone block: push its edges.
                let (j, head) = if parent == NONE {
                    (START, theta_s)
                } else {
                    (self.e_dst[parent as usize], self.e_head[parent as usize])
                };
                let taut = self.taut_side(parent);
                let (b, e) = self.z_range[j as usize];
                self.push_range(b, e, parent, g, head, taut);
                continue;
            }
            if slot != NONE {
                // A bundle: open it, push its edges, queue the next bundle.
                let j = if parent == NONE {
                    START
                } else {
                    self.e_dst[parent as usize]
                };
                let head = if parent == NONE {
                    theta_s
                } else {
                    self.e_head[parent as usize]
                };
                // A polygon wholly on the far side of the incoming line has
                // no edge the tautness rule keeps.
                let taut = self.taut_side(parent);
                let far = taut.is_some_and(|(pj, d, side)| {
                    let p = &self.polys[self.b_order[slot as usize] as usize];
                    side * d.perp(&(p.center() - pj)) < -p.circumradius()
                });
                if !far {
                    let (b, e) = self.open_bundle(j, slot as usize);
                    self.push_range(b, e, parent, g, head, taut);
                }
                let next = slot + 1;
                if next < self.block_end(j, slot) {
                    let f = g + self.b_lb[next as usize] + self.turn_bound(j, head);
                    let entry = Entry {
                        f,
                        g,
                        edge: NONE,
                        parent,
                        slot: next,
                    };
                    self.queue(entry);
                }
                continue;
            }
            let ed = edge as usize;
            let dst = self.e_dst[ed];
            if node_level {
                if self.closed[dst as usize] != NONE {
                    continue;
                }
            } else {
                if self.closed.len() < self.e_src.len() {
                    self.closed.resize(self.e_src.len(), NONE);
                }
                if self.closed[ed] != NONE {
                    continue;
                }
            }
            if !self.visible(ed) {
                continue;
            }
            // The first edge of a path has no parent: mark it with NONE - 1.
            let mark = if parent == NONE { NONE - 1 } else { parent };
            if node_level {
                self.closed[dst as usize] = edge;
            } else {
                self.closed[ed] = mark;
            }
            if dst == GOAL {
                found = edge;
                break;
            }
            if self.range[dst as usize].0 == NONE {
                self.expand(dst);
            }
            let head = self.e_head[ed];
            self.leave(dst, edge, g, head);
        }
        if found == NONE {
            return Err(PlanError::NoPath);
        }
        // Walk back from the goal edge to the start.
        let mut nodes = std::mem::take(&mut self.scratch);
        nodes.clear();
        nodes.push(GOAL);
        let mut edge = found;
        loop {
            let ed = edge as usize;
            let src = self.e_src[ed];
            nodes.push(src);
            if src == START {
                break;
            }
            edge = if node_level {
                self.closed[src as usize]
            } else {
                self.closed[ed]
            };
            if edge == NONE - 1 || edge == NONE {
                break;
            }
        }
        // nodes = [G, …, first bend, S]: remember the first bend's polygon.
        if nodes.len() >= 3 {
            let id = nodes[nodes.len() - 2];
            if id >= 2 && (id as usize) < self.zbase {
                let poly = &self.polys[(id as usize - 2) / self.sides];
                let (s, v) = (self.pos[START as usize], self.pos[id as usize]);
                self.first_bend = Some(Side {
                    center: poly.center(),
                    sign: sidestep_geometry::side_of(poly.center(), s, v),
                    penalty: 0.0,
                });
            }
        }
        let pos = &self.pos;
        out.set_points(
            nodes.iter().rev().map(|&id| pos[id as usize]),
            theta_s,
            query.goal_heading,
            w,
        );
        self.scratch = nodes;
        Ok(())
    }

    /// The search leaves node `j` by state `parent` (NONE at the start) with
    /// cost `g` and heading `head`: push the direct edges and the first bundle.
    fn leave(&mut self, j: u32, parent: u32, g: f64, head: f64) {
        let (b, e) = self.range[j as usize];
        let taut = self.taut_side(parent);
        self.push_range(b, e, parent, g, head, taut);
        let (zb, ze) = self.z_range.get(j as usize).copied().unwrap_or((0, 0));
        if zb < ze {
            let f = g + self.z_lb[j as usize] + self.turn_bound(j, head);
            self.queue(Entry {
                f,
                g,
                edge: NONE,
                parent,
                slot: ZONES,
            });
        }
        for w in self.sides_of(j, taut) {
            self.bundles(j, w);
            let (block, count) = self.block[2 * j as usize + w];
            if count > 0 {
                let f = g + self.b_lb[block as usize] + self.turn_bound(j, head);
                self.queue(Entry {
                    f,
                    g,
                    edge: NONE,
                    parent,
                    slot: block,
                });
            }
        }
    }

    /// Queues `entry`. The largest queued entry (the next to pop) is held
    /// out of the heap in `pending`: an entry that would be popped at once
    /// — a state's best edge or next bundle, most of the time — never
    /// enters the heap (−10 % instructions at 64 × 16).
    fn queue(&mut self, entry: Entry) {
        match &mut self.pending {
            Some(p) if entry > *p => {
                let old = std::mem::replace(p, entry);
                self.heap.push(old);
            }
            Some(_) => self.heap.push(entry),
            None if self.heap.peek().is_none_or(|top| entry > *top) => {
                self.pending = Some(entry);
            }
            None => self.heap.push(entry),
        }
    }

    /// Pops the largest queued entry.
    fn pop(&mut self) -> Option<Entry> {
        self.pending.take().or_else(|| self.heap.pop())
    }

    /// A lower bound on the turning cost still to come for a state at node
    /// `t` heading `head`: any polyline from `t` to the goal turns at least
    /// as far as the direction to the goal (its headings span a cone that
    /// contains it) and, with a goal heading, as far as that heading. Both
    /// bounds are consistent (triangle inequality on the circle), so A*
    /// stays exact.
    fn turn_bound(&mut self, t: u32, head: f64) -> f64 {
        let Params {
            turn_weight: w,
            goal_heading,
            ..
        } = self.params;
        if w == 0.0 || t == GOAL {
            return 0.0;
        }
        let mut a = self.goal_head[t as usize];
        if a.is_nan() {
            a = heading(self.pos[t as usize], self.pos[GOAL as usize]);
            self.goal_head[t as usize] = a;
        }
        let mut turn = wrap_angle(a - head).abs();
        if let Some(tg) = goal_heading {
            turn = turn.max(wrap_angle(tg - head).abs());
        }
        w * turn
    }

    /// The tautness rule at the head `j` of state `parent`: when `j` is a
    /// polygon vertex that must be tangent, a shortest path (also with
    /// turning cost) bends there only towards the polygon — a bend away from
    /// it can be cut by moving the bend into the free inside of the turn,
    /// which shortens the path to first order and does not add turning. So
    /// the edge `j → t` is kept only when `t` lies on the polygon's side of
    /// the incoming line (or on it). Returns `j`, the unit incoming
    /// direction and the polygon's side (±1), or `None` when there is no rule.
    fn taut_side(&self, parent: u32) -> Option<Taut> {
        if parent == NONE {
            return None;
        }
        let p = parent as usize;
        let (u, j) = (self.e_src[p], self.e_dst[p]);
        let inside = self.corner_inside(j)?;
        let (pu, pj) = (self.pos[u as usize], self.pos[j as usize]);
        let len = self.e_len[p];
        if len <= EPS {
            return None;
        }
        let d = (pj - pu) / len;
        let x = d.perp(&(inside - pj));
        (x.abs() > EPS).then(|| (pj, d, x.signum()))
    }

    /// Pushes edges `b..e` leaving the head of state `parent`; `taut` is
    /// [`Engine::taut_side`] of `parent`, which the caller has at hand.
    fn push_range(&mut self, b: u32, e: u32, parent: u32, g: f64, head: f64, taut: Option<Taut>) {
        let Params {
            turn_weight: w,
            goal_heading,
            node_level,
            hysteresis,
        } = self.params;
        // First legs on the other side of the previous first obstacle.
        let flip = if parent == NONE { hysteresis } else { None };
        let src = if parent == NONE {
            NONE
        } else {
            self.e_src[parent as usize]
        };
        let goal = self.pos[GOAL as usize];
        for next in b..e {
            let nx = next as usize;
            let t = self.e_dst[nx];
            if t == src || (node_level && self.closed[t as usize] != NONE) {
                continue;
            }
            if let Some((j, d_in, side)) = taut {
                let out = self.pos[t as usize] - j;
                let turn = d_in.perp(&out);
                if turn * side < -EPS * out.norm() {
                    continue;
                }
            }
            let mut g2 = g + self.e_len[nx] + w * wrap_angle(self.e_head[nx] - head).abs();
            if let Some(side) = flip {
                let (s, v) = (self.pos[START as usize], self.pos[t as usize]);
                let now = sidestep_geometry::side_of(side.center, s, v);
                if now != 0.0 && now != side.sign {
                    g2 += side.penalty;
                }
            }
            if t == GOAL {
                if let Some(tg) = goal_heading {
                    g2 += w * wrap_angle(tg - self.e_head[nx]).abs();
                }
            }
            let h = (goal - self.pos[t as usize]).norm() + self.turn_bound(t, self.e_head[nx]);
            self.queue(Entry {
                f: g2 + h,
                g: g2,
                edge: next,
                parent,
                slot: NONE,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn heading_matches_libm() {
        let mut worst = 0.0f64;
        let mut rng = crate::scenes::SplitMix64::new(7);
        for i in 0..200_000 {
            // Uniform angles, and near the octant and reduction boundaries.
            let angle = if i % 2 == 0 {
                rng.uniform(-4.0, 4.0)
            } else {
                let k = (rng.uniform(0.0, 16.0)).floor() * std::f64::consts::FRAC_PI_8;
                k + rng.uniform(-1e-6, 1e-6) + if i % 4 == 1 { 0.5829 } else { 0.0 }
            };
            let r = rng.uniform(1e-3, 50.0);
            let a = Point2::new(rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0));
            let b = a + Vector2::new(angle.cos(), angle.sin()) * r;
            let want = sidestep_geometry::segment_heading(a, b);
            worst = worst.max(wrap_angle(heading(a, b) - want).abs());
        }
        assert!(worst <= 1e-15, "worst {worst:e}");
        assert_eq!(heading(Point2::origin(), Point2::origin()), 0.0);
        let o = Point2::origin();
        assert_eq!(heading(o, Point2::new(-1.0, 0.0)), std::f64::consts::PI);
        assert_eq!(
            heading(o, Point2::new(0.0, -2.0)),
            -std::f64::consts::FRAC_PI_2
        );
    }

    proptest! {
        /// Occlusion: past the returned depth, every segment within the
        /// wedge passes through the polygon (checked by the polygon's own
        /// segment test, itself checked against sampling in geometry).
        #[test]
        fn occlusion_depth_hides_only_blocked_segments(
            n in 3usize..40,
            dist in 1.05..6.0f64, phi in -3.2..3.2f64, r in 0.2..1.5f64,
            width in 0.001..1.0f64, s in 0.0..1.0f64,
            t in 0.0..1.0f64, beyond in 1e-6..3.0f64,
        ) {
            let ray = |a: f64| Vector2::new(a.cos(), a.sin());
            let p = Point2::new(0.3, -0.2);
            let poly = RegularPolygon::new(p + ray(phi) * dist * r, r, n).unwrap();
            prop_assume!(!poly.covers(p));
            let a = phi - s * width;
            let depth = occlusion_depth(p, [ray(a), ray(a + width)], 1e-7, &poly);
            prop_assume!(depth.is_finite());
            let q = p + ray(a + t * width) * (depth + beyond);
            prop_assert!(poly.blocks(p, q), "depth {depth}, segment to {q:?} not blocked");
        }

        /// Tight where it matters: a wedge ray running along an edge line
        /// (or a hair outside it) misses the polygon, so the wedge must not
        /// count as hidden however close the ray comes to the inscribed disc.
        #[test]
        fn occlusion_depth_spares_rays_along_an_edge(
            n in 3usize..40, r in 0.2..1.5f64, edge in 0usize..40,
            off in 0.0..2e-3f64, back in 0.5..6.0f64,
        ) {
            let poly = RegularPolygon::new(Point2::new(0.3, -0.2), r, n).unwrap();
            let phi = (2 * (edge % n) + 1) as f64 * std::f64::consts::PI / n as f64;
            let normal = Vector2::new(phi.cos(), phi.sin());
            let along = Vector2::new(-normal.y, normal.x);
            // On the edge line pushed out by `off`, well before the polygon.
            let p = poly.center() + normal * (r + off) - along * (poly.circumradius() + back);
            let to_centre = (poly.center() - p).normalize();
            let depth = occlusion_depth(p, [along, to_centre], 1e-7, &poly);
            prop_assert!(depth.is_infinite(), "ray {off} m outside the edge line counted as hidden");
        }

        /// The bundle bound's near side: every tangent vertex of a polygon
        /// seen from `p` is at least `tangent_length_bound` away, and the
        /// bound is tight to within a side on a polygon far away.
        #[test]
        fn tangent_length_bound_holds(
            n in 3usize..40,
            r in 0.1..2.0f64,
            d in 0.0..8.0f64,
            a in -3.2..3.2f64,
        ) {
            let poly = RegularPolygon::new(Point2::new(0.4, -0.3), r, n).unwrap();
            let p = poly.center() + nalgebra::Vector2::new(a.cos(), a.sin()) * d;
            prop_assume!(!poly.covers(p));
            let bound = tangent_length_bound(p, &poly);
            let mut nearest = f64::INFINITY;
            poly.tangent_vertices_with(p, |k| poly.vertex(k), |k| {
                nearest = nearest.min((poly.vertex(k) - p).norm());
            });
            prop_assert!(nearest >= bound, "nearest {nearest} < bound {bound}");
            if d > 2.0 * poly.circumradius() {
                let side = 2.0 * poly.circumradius() * (std::f64::consts::PI / n as f64).sin();
                prop_assert!(nearest - bound <= side + 1e-6, "{nearest} vs {bound}");
            }
        }
    }
}
