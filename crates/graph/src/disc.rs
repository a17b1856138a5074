//! The exact-disc search of SPEC §2.6, shared by VG, AVG and DAVG with
//! `shape = Disc`.
//!
//! *Places* are the start `S` (0), the goal `G` (1), the zone vertices
//! (`2..2 + Z`) and each circle in each sense (`2 + Z + 2i` counter-
//! clockwise, `+ 1` clockwise). A *leg* is the straight piece from one place
//! to another: a common tangent of two circles (outer when the senses agree,
//! inner when they differ), a tangent from a point to a circle (or back), or
//! a segment between points. Its far end and heading are fixed by its two
//! places, so a leg is a search state that carries the direction of travel:
//! the sense of travel about a circle is kept at its tangent points, and
//! kinks (charged `w·|Δψ|`) happen only at S, G and zone vertices.
//!
//! Dijkstra with the Euclidean heuristic (A*) runs over legs. Leaving a
//! leg that ends on circle `i` in sense `σ` means running along circle `i`
//! in sense `σ` to the departure point of the next leg: that arc's length
//! `ρ·Δ` and turn `Δ` are charged with it. Legs are generated when the
//! search leaves a place, and both the leg's segment and the arc before it
//! are checked only when the search pops them (lazy A*, exact because the
//! costs do not depend on the checks). A segment is blocked when it passes
//! more than `EPS` inside a disc, through a zone, or has an end outside F;
//! an arc is split where it crosses a disc's, zone's or F's boundary and
//! each piece's midpoint is tested.

use crate::engine::{Side, atan2};
use crate::{GraphStats, PlanError, Query};
use sidestep_geometry::{EPS, Path, PathArc, Point2, Vector2, Zone, distance_to_segment};
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::TAU;

const START: u32 = 0;
const GOAL: u32 = 1;
const NONE: u32 = u32::MAX;

/// An inflated (and possibly shrunk) disc of one query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Circle {
    pub(crate) c: Point2<f64>,
    pub(crate) r: f64,
}

/// The straight piece between two places.
#[derive(Clone, Copy)]
struct Leg {
    from: u32,
    to: u32,
    a: Point2<f64>,
    b: Point2<f64>,
    len: f64,
    /// Unit direction of travel along the leg (for a zero-length leg, the
    /// tangent direction at its point).
    dir: Vector2<f64>,
}

/// The angle between unit directions `u` and `v`, `|wrap(ψ_v − ψ_u)|`,
/// with the search's fast arctangent.
fn turn(u: Vector2<f64>, v: Vector2<f64>) -> f64 {
    atan2(u.perp(&v).abs(), u.dot(&v))
}

/// `x` (within a few turns of 0) moved into `[0, 2π)` without `fmod`.
fn turn_positive(mut x: f64) -> f64 {
    while x < 0.0 {
        x += TAU;
    }
    while x >= TAU {
        x -= TAU;
    }
    x
}

fn unit(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Vis {
    Unknown,
    Visible,
    Blocked,
}

#[derive(Clone, Copy)]
struct Entry {
    f: f64,
    g: f64,
    leg: u32,
    parent: u32,
}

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
    /// Min-heap on `f`, ties to the larger `g`, then to the leg built first
    /// (the documented deterministic tie rule). Costs are finite and ≥ 0,
    /// so their bit patterns order like the values.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .to_bits()
            .cmp(&self.f.to_bits())
            .then_with(|| self.g.to_bits().cmp(&other.g.to_bits()))
            .then_with(|| other.leg.cmp(&self.leg))
            .then_with(|| other.parent.cmp(&self.parent))
    }
}

/// The inflated disc `(center, radius)` as one query sees it (SPEC §2.6):
/// a disc that holds the start or goal in its interior shrinks to pass
/// through it, `ρ' = min(ρ, |S − c|, |G − c|)` over the contained points;
/// `None` when that leaves less than EPS.
pub(crate) fn shrink(
    center: Point2<f64>,
    radius: f64,
    s: Point2<f64>,
    g: Point2<f64>,
) -> Option<Circle> {
    let mut r = radius;
    for p in [s, g] {
        let d = (p - center).norm();
        if d < radius - EPS {
            r = r.min(d);
        }
    }
    (r >= EPS).then_some(Circle { c: center, r })
}

/// Reusable workspace of the exact-disc search.
#[derive(Default)]
pub(crate) struct DiscEngine {
    circles: Vec<Circle>,
    zones: Vec<Zone>,
    /// Zone vertices, zone after zone.
    zv: Vec<Point2<f64>>,
    /// Per place pair (`from · P + to`): the leg's index + 1, 0 if unbuilt.
    leg_of: Vec<u32>,
    /// The query each `leg_of` entry belongs to: entries of older queries
    /// read as unbuilt, so the table is never cleared (it has P² slots).
    leg_stamp: Vec<u32>,
    stamp: u32,
    legs: Vec<Leg>,
    vis: Vec<Vis>,
    /// Per leg: the leg before it on the best path once closed (NONE - 1
    /// for a first leg), NONE while open.
    closed: Vec<u32>,
    /// Per leg: exempt from the checks (an escape leg, SPEC §2.4).
    exempt: Vec<bool>,
    heap: BinaryHeap<Entry>,
    cuts: Vec<f64>,
    chain: Vec<u32>,
    points: Vec<Point2<f64>>,
    arcs: Vec<PathArc>,
    area: Option<sidestep_geometry::Rect>,
    start_outside: bool,
    escape_start: u32,
    escape_goal: u32,
    arcs_checked: usize,
    /// Per circle: the angular intervals `(centre angle, half width)` of
    /// it that lie inside another disc (shrunk by EPS), a range into
    /// `cover_iv`; a circle inside another disc has the interval (0, π).
    cover_range: Vec<(u32, u32)>,
    cover_iv: Vec<(f64, f64)>,
    /// The disc behind each interval of `cover_iv`.
    cover_disc: Vec<u32>,
    /// Per circle: whether its intervals' angles are computed yet (they
    /// are needed only where the search runs along the circle).
    cover_done: Vec<bool>,
    w: f64,
    hysteresis: Option<Side>,
    first_bend: Option<Side>,
}

impl DiscEngine {
    /// The last path's first bend: the circle its first leg arrives at and
    /// the side the leg passes it on (hysteresis, as the polygon engine's).
    pub(crate) fn first_bend(&self) -> Option<Side> {
        self.first_bend
    }

    /// The legs of the last search found free, as segments (for pictures).
    pub(crate) fn visible_segments(&self) -> Vec<(Point2<f64>, Point2<f64>)> {
        self.legs
            .iter()
            .zip(&self.vis)
            .filter(|(l, v)| **v == Vis::Visible && l.len > 0.0)
            .map(|(l, _)| (l.a, l.b))
            .collect()
    }

    fn places(&self) -> u32 {
        (2 + self.zv.len() + 2 * self.circles.len()) as u32
    }

    /// The circle and sense (+1 counter-clockwise) of place `p`, if any.
    fn circle_of(&self, p: u32) -> Option<(usize, f64)> {
        let first = 2 + self.zv.len() as u32;
        (p >= first).then(|| {
            let k = (p - first) as usize;
            (k / 2, if k % 2 == 0 { 1.0 } else { -1.0 })
        })
    }

    /// The point of a point place (S, G, zone vertex).
    fn point_of(&self, p: u32, query: &Query) -> Point2<f64> {
        match p {
            START => query.start.position,
            GOAL => query.goal,
            v => self.zv[v as usize - 2],
        }
    }

    /// Plans over `circles` (inflated, shrunk radii; see
    /// [`crate::shrink_discs`]) and `zones`.
    pub(crate) fn plan<'z>(
        &mut self,
        circles: impl IntoIterator<Item = Circle>,
        zones: impl IntoIterator<Item = &'z Zone>,
        query: &Query,
        turn_weight: f64,
        hysteresis: Option<Side>,
        out: &mut Path,
    ) -> Result<GraphStats, PlanError> {
        self.hysteresis = hysteresis;
        self.first_bend = None;
        self.circles.clear();
        self.circles.extend(circles);
        crate::copy_zones(&mut self.zones, zones);
        self.zv.clear();
        for z in &self.zones {
            self.zv.extend_from_slice(z.vertices());
        }
        self.area = query.area;
        self.w = turn_weight;
        let (s, g) = (query.start.position, query.goal);
        self.start_outside = !query.allows(s);
        let p = self.places() as usize;
        if self.leg_of.len() < p * p {
            self.leg_of.resize(p * p, 0);
            self.leg_stamp.resize(p * p, 0);
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            // Wrapped: forget every entry once in 2³² queries.
            self.leg_stamp.fill(0);
            self.stamp = 1;
        }
        self.legs.clear();
        self.vis.clear();
        self.closed.clear();
        self.exempt.clear();
        self.heap.clear();
        self.arcs_checked = 0;
        self.covered_arcs();
        // SPEC §2.6: a start or goal inside a zone escapes by §2.4 through
        // the covering zones' vertices (the discs were shrunk already).
        self.escape_start = NONE;
        self.escape_goal = NONE;
        if self.zones.iter().any(|z| z.covers(s)) {
            let dir = Vector2::new(query.start.theta.cos(), query.start.theta.sin());
            self.escape_start = self
                .escape_vertex(s, |v| (v - s).dot(&dir) >= -EPS)
                .ok_or(PlanError::NoEscape { which: "start" })?;
        }
        if self.zones.iter().any(|z| z.covers(g)) {
            let sg = s - g;
            let len = sg.norm();
            self.escape_goal = self
                .escape_vertex(g, |v| len < EPS || (v - g).dot(&sg) / len >= -EPS)
                .ok_or(PlanError::NoEscape { which: "goal" })?;
        }

        self.leave(START, NONE, 0.0, unit(query.start.theta), s, query);
        let mut found = NONE;
        while let Some(Entry {
            g: cost,
            leg,
            parent,
            ..
        }) = self.heap.pop()
        {
            if self.closed[leg as usize] != NONE {
                continue;
            }
            if !self.leg_visible(leg as usize) {
                continue;
            }
            if parent != NONE && !self.arc_clear(parent as usize, leg as usize) {
                continue;
            }
            self.closed[leg as usize] = if parent == NONE { NONE - 1 } else { parent };
            let l = self.legs[leg as usize];
            if l.to == GOAL {
                found = leg;
                break;
            }
            self.leave(l.to, leg, cost, l.dir, l.b, query);
        }
        if found == NONE {
            return Err(PlanError::NoPath);
        }
        self.write_path(found, query, out);
        Ok(GraphStats {
            nodes: 2 + self.zv.len() + 2 * self.legs.len(),
            edges: self.legs.len() + self.arcs_checked,
        })
    }

    /// The parts of every circle inside another disc (see `cover_range`):
    /// an arc of the path can never run into one, so no departure lies
    /// beyond the first one ahead (a prune; `arc_clear` stays exact).
    fn covered_arcs(&mut self) {
        self.cover_range.clear();
        self.cover_iv.clear();
        self.cover_disc.clear();
        self.cover_done.clear();
        self.cover_done.resize(self.circles.len(), false);
        for (i, c) in self.circles.iter().enumerate() {
            let begin = self.cover_iv.len() as u32;
            for (k, o) in self.circles.iter().enumerate() {
                let big = o.r - EPS;
                let reach = c.r + big;
                let d2 = (o.c - c.c).norm_squared();
                if k == i || big <= 0.0 || d2 >= reach * reach {
                    continue;
                }
                let d = d2.sqrt();
                if d + c.r <= big {
                    // Wholly inside disc k.
                    self.cover_iv.push((0.0, std::f64::consts::PI));
                    self.cover_disc.push(k as u32);
                    continue;
                }
                if d <= (c.r - big).abs() {
                    // Disc k lies inside this circle: it does not reach it.
                    continue;
                }
                // Angles filled in by `free_sweep` when first needed.
                self.cover_iv.push((f64::NAN, f64::NAN));
                self.cover_disc.push(k as u32);
            }
            self.cover_range.push((begin, self.cover_iv.len() as u32));
        }
    }

    /// The point `q` of circle `i` lies more than EPS inside one of the
    /// discs that overlap circle `i` (the only ones that can hold it).
    fn on_covered_part(&self, i: usize, q: Point2<f64>) -> bool {
        let (b, e) = self.cover_range[i];
        self.cover_disc[b as usize..e as usize].iter().any(|&k| {
            let o = &self.circles[k as usize];
            let r = o.r - EPS;
            (q - o.c).norm_squared() < r * r
        })
    }

    /// How far (rad) the path may run along circle `i` in `sense` from
    /// `p` before it enters another disc (`TAU` when nothing covers it).
    fn free_sweep(&mut self, i: usize, sense: f64, p: Point2<f64>) -> f64 {
        let (b, e) = self.cover_range[i];
        if b == e {
            return TAU;
        }
        let Circle { c, r } = self.circles[i];
        if !self.cover_done[i] {
            self.cover_done[i] = true;
            for k in b as usize..e as usize {
                if self.cover_iv[k].1.is_nan() {
                    let o = self.circles[self.cover_disc[k] as usize];
                    let (big, d) = (o.r - EPS, (o.c - c).norm());
                    let base = atan2(o.c.y - c.y, o.c.x - c.x);
                    let half = ((r * r + d * d - big * big) / (2.0 * r * d))
                        .clamp(-1.0, 1.0)
                        .acos();
                    self.cover_iv[k] = (base, half);
                }
            }
        }
        let phi = atan2(p.y - c.y, p.x - c.x);
        let mut most = TAU;
        for &(base, half) in &self.cover_iv[b as usize..e as usize] {
            if half >= std::f64::consts::PI {
                return 0.0;
            }
            // The interval's edge met first when running in `sense`.
            let entry = base - sense * half;
            let d = turn_positive(sense * (entry - phi));
            // Starting inside the interval (within rounding of its edge)
            // is not a block: the arrival point is free.
            let inside = turn_positive(sense * (phi - base));
            let within = inside < half - 1e-9 || inside > TAU - half + 1e-9;
            if !within {
                most = most.min(d);
            }
        }
        most
    }

    /// The free zone vertex closest to `p` among those of the zones
    /// covering `p`, preferring those passing `ahead`; ties to the lower
    /// place.
    fn escape_vertex(&self, p: Point2<f64>, ahead: impl Fn(Point2<f64>) -> bool) -> Option<u32> {
        let mut best: [Option<(f64, u32)>; 2] = [None, None];
        let mut first = 0;
        for z in &self.zones {
            let k = z.vertices().len();
            if z.covers(p) {
                for (i, &v) in z.vertices().iter().enumerate() {
                    if !self.point_free(v) {
                        continue;
                    }
                    let id = (2 + first + i) as u32;
                    let d = (v - p).norm();
                    let slot = usize::from(!ahead(v));
                    if best[slot].is_none_or(|(bd, bid)| d < bd || (d == bd && id < bid)) {
                        best[slot] = Some((d, id));
                    }
                }
            }
            first += k;
        }
        best[0].or(best[1]).map(|(_, id)| id)
    }

    /// `p` may be a node: in F, in no disc (by more than EPS), in no zone.
    fn point_free(&self, p: Point2<f64>) -> bool {
        self.area.is_none_or(|a| a.contains(p))
            && !self.circles.iter().any(|c| (p - c.c).norm() < c.r - EPS)
            && !self.zones.iter().any(|z| z.covers(p))
    }

    /// The search leaves place `x` (reached by leg `via`, NONE at the
    /// start) at point `at`, heading `head`, with cost `g`: queue every leg
    /// out of `x`, each with the arc along `x`'s circle that leads to it.
    fn leave(
        &mut self,
        x: u32,
        via: u32,
        g: f64,
        head: Vector2<f64>,
        at: Point2<f64>,
        query: &Query,
    ) {
        if x == START && self.escape_start != NONE {
            if let Some(leg) = self.leg(START, self.escape_start, query, true) {
                self.push_swept(leg, via, g, head, None, query);
            }
            return;
        }
        let own = self.circle_of(x).map(|(i, _)| i);
        let circle = self.circle_of(x);
        let room = circle.map_or(TAU, |(i, sense)| self.free_sweep(i, sense, at));
        for y in 1..self.places() {
            if y == x || self.circle_of(y).is_some_and(|(j, _)| Some(j) == own) {
                continue;
            }
            if y == GOAL && self.escape_goal != NONE && x != self.escape_goal {
                continue;
            }
            let exempt = y == GOAL && x == self.escape_goal;
            if let Some(leg) = self.leg(x, y, query, exempt) {
                if self.closed[leg as usize] != NONE || self.vis[leg as usize] == Vis::Blocked {
                    continue;
                }
                // The arc to the leg's departure, in the sense of travel.
                let sweep =
                    circle.map(|(i, sense)| self.sweep(i, sense, at, self.legs[leg as usize].a));
                if sweep.is_none_or(|d| d <= room + 1e-9) {
                    self.push_swept(leg, via, g, head, sweep, query);
                }
            }
        }
    }

    /// Queues leg `leg` after `via` (cost `g` at its end, unit direction
    /// `head` there); `sweep`: the arc along the leg's source circle before
    /// it (`None` when the leg leaves a point).
    fn push_swept(
        &mut self,
        leg: u32,
        via: u32,
        g: f64,
        head: Vector2<f64>,
        sweep: Option<f64>,
        query: &Query,
    ) {
        let l = self.legs[leg as usize];
        let w = self.w;
        let mut g2 = g + l.len;
        match (sweep, self.circle_of(l.from)) {
            (Some(sweep), Some((i, _))) => g2 += (self.circles[i].r + w) * sweep,
            _ if w > 0.0 => g2 += w * turn(head, l.dir),
            _ => {}
        }
        if l.to == GOAL && w > 0.0 {
            if let Some(tg) = query.goal_heading {
                g2 += w * turn(l.dir, unit(tg));
            }
        }
        if let (Some(side), true) = (self.hysteresis, via == NONE) {
            let now = sidestep_geometry::side_of(side.center, l.a, l.b);
            if now != 0.0 && now != side.sign {
                g2 += side.penalty;
            }
        }
        let f = g2 + (query.goal - l.b).norm();
        self.heap.push(Entry {
            f,
            g: g2,
            leg,
            parent: via,
        });
    }

    /// The angle swept along circle `i` in `sense` from `p` to `q`.
    fn sweep(&self, i: usize, sense: f64, p: Point2<f64>, q: Point2<f64>) -> f64 {
        if (p - q).norm() < EPS {
            return 0.0;
        }
        let c = self.circles[i].c;
        let (a, b) = (p - c, q - c);
        let d = sense * atan2(a.perp(&b), a.dot(&b));
        if d < 0.0 { d + TAU } else { d }
    }

    /// The leg from place `x` to place `y`, built on first use; `None` when
    /// the two have no tangent of the senses asked.
    fn leg(&mut self, x: u32, y: u32, query: &Query, exempt: bool) -> Option<u32> {
        let slot = (x * self.places() + y) as usize;
        if self.leg_stamp[slot] != self.stamp {
            self.leg_stamp[slot] = self.stamp;
            self.leg_of[slot] = 0;
        }
        match self.leg_of[slot] {
            0 => {}
            NONE => return None,
            k => return Some(k - 1),
        }
        let end = |p: u32| match self.circle_of(p) {
            Some((i, sense)) => (self.circles[i].c, self.circles[i].r, sense),
            None => (self.point_of(p, query), 0.0, 1.0),
        };
        let Some((a, b, dir)) = tangent(end(x), end(y)) else {
            self.leg_of[slot] = NONE;
            return None;
        };
        let id = self.legs.len() as u32;
        let len = (b - a).norm();
        // A leg ending inside another disc is blocked, known without the
        // visibility test (its far end on a covered part of its circle; a
        // departure on one is never reached: see `free_sweep`).
        let covered = |p: u32, q: Point2<f64>| {
            self.circle_of(p)
                .is_some_and(|(i, _)| self.on_covered_part(i, q))
        };
        let vis = if !exempt && len > 0.0 && covered(y, b) {
            Vis::Blocked
        } else {
            Vis::Unknown
        };
        self.legs.push(Leg {
            from: x,
            to: y,
            a,
            b,
            len,
            dir,
        });
        self.vis.push(vis);
        self.closed.push(NONE);
        self.exempt.push(exempt);
        self.leg_of[slot] = id + 1;
        Some(id)
    }

    /// The leg's segment is free: no stretch more than EPS inside a disc or
    /// a zone, ends in F (the start exempt: it may walk in).
    fn leg_visible(&mut self, e: usize) -> bool {
        if self.vis[e] == Vis::Unknown {
            let l = self.legs[e];
            let blocked = !self.exempt[e] && {
                let in_f = |p: Point2<f64>| self.area.is_none_or(|a| a.contains(p));
                (!in_f(l.b) || (l.from != START && !in_f(l.a)))
                    || (l.len > 0.0
                        && (self
                            .circles
                            .iter()
                            .any(|c| distance_to_segment(c.c, l.a, l.b) < c.r - EPS)
                            || self.zones.iter().any(|z| z.blocks(l.a, l.b))))
            };
            self.vis[e] = if blocked { Vis::Blocked } else { Vis::Visible };
        }
        self.vis[e] == Vis::Visible
    }

    /// The arc from the end of leg `before` to the start of leg `after`
    /// (along the circle and sense they share) is free.
    fn arc_clear(&mut self, before: usize, after: usize) -> bool {
        let (lb, la) = (self.legs[before], self.legs[after]);
        let Some((i, sense)) = self.circle_of(lb.to) else {
            return true;
        };
        let sweep = self.sweep(i, sense, lb.b, la.a);
        if sweep == 0.0 {
            return true;
        }
        self.arcs_checked += 1;
        let Circle { c, r } = self.circles[i];
        let rel = lb.b - c;
        let phi0 = atan2(rel.y, rel.x);
        self.cuts.clear();
        let cuts = &mut self.cuts;
        let mut add = |phi: f64| {
            let t = (sense * (phi - phi0)).rem_euclid(TAU);
            if t > 0.0 && t < sweep {
                cuts.push(t);
            }
        };
        // Crossings with every other disc's circle (shrunk by EPS).
        for (k, o) in self.circles.iter().enumerate() {
            let big = o.r - EPS;
            let d = (o.c - c).norm();
            if k == i || big <= 0.0 || d >= r + big || d <= (r - big).abs() {
                continue;
            }
            let base = atan2(o.c.y - c.y, o.c.x - c.x);
            let half = ((r * r + d * d - big * big) / (2.0 * r * d))
                .clamp(-1.0, 1.0)
                .acos();
            add(base + half);
            add(base - half);
        }
        // Crossings with the lines of every zone edge and of F.
        let mut line = |n: Vector2<f64>, o: f64| {
            let e = n.dot(&c.coords) - o;
            if e.abs() < r {
                let foot = c - n * e;
                let h = (r * r - e * e).sqrt();
                let t = Vector2::new(-n.y, n.x);
                for q in [foot + t * h, foot - t * h] {
                    add(atan2(q.y - c.y, q.x - c.x));
                }
            }
        };
        for z in &self.zones {
            let vs = z.vertices();
            for k in 0..vs.len() {
                let (p, q) = (vs[k], vs[(k + 1) % vs.len()]);
                let d = (q - p).normalize();
                let n = Vector2::new(d.y, -d.x);
                line(n, n.dot(&p.coords) - EPS);
            }
        }
        if let Some(a) = self.area {
            let (lo, hi) = (a.min(), a.max());
            line(Vector2::x(), hi.x + EPS);
            line(-Vector2::x(), -lo.x + EPS);
            line(Vector2::y(), hi.y + EPS);
            line(-Vector2::y(), -lo.y + EPS);
        }
        self.cuts.push(sweep);
        self.cuts.sort_by(f64::total_cmp);
        let mut prev = 0.0;
        let mut clear = true;
        for &t in &self.cuts {
            if t > prev {
                let phi = phi0 + sense * 0.5 * (prev + t);
                let m = c + Vector2::new(phi.cos(), phi.sin()) * r;
                let outside = self.area.is_some_and(|a| {
                    let (lo, hi) = (a.min(), a.max());
                    m.x < lo.x - EPS || m.x > hi.x + EPS || m.y < lo.y - EPS || m.y > hi.y + EPS
                });
                if outside
                    || self
                        .circles
                        .iter()
                        .enumerate()
                        .any(|(k, o)| k != i && (m - o.c).norm() < o.r - EPS)
                    || self.zones.iter().any(|z| z.covers(m))
                {
                    clear = false;
                    break;
                }
            }
            prev = t;
        }
        clear
    }

    /// Walks back from the goal leg and writes points and arcs (SPEC §2.6:
    /// zero-length pieces dropped, collinear segments merged).
    fn write_path(&mut self, found: u32, query: &Query, out: &mut Path) {
        self.chain.clear();
        let mut leg = found;
        loop {
            self.chain.push(leg);
            let parent = self.closed[leg as usize];
            if parent == NONE - 1 {
                break;
            }
            leg = parent;
        }
        self.chain.reverse();
        let first = self.legs[self.chain[0] as usize];
        self.first_bend = self.circle_of(first.to).map(|(i, _)| {
            let c = self.circles[i].c;
            Side {
                center: c,
                sign: sidestep_geometry::side_of(c, first.a, first.b),
                penalty: 0.0,
            }
        });
        self.points.clear();
        self.arcs.clear();
        self.points.push(query.start.position);
        let mut prev: Option<Leg> = None;
        for k in 0..self.chain.len() {
            let l = self.legs[self.chain[k] as usize];
            if let Some(before) = prev {
                if let Some((i, sense)) = self.circle_of(before.to) {
                    if self.sweep(i, sense, before.b, l.a) > 0.0 {
                        let Circle { c, r } = self.circles[i];
                        self.arcs.push(PathArc {
                            from: self.points.len() - 1,
                            center: c,
                            radius: r,
                            ccw: sense > 0.0,
                        });
                        self.points.push(l.a);
                    }
                }
            }
            if l.len >= EPS {
                self.push_straight(l.b);
            }
            prev = Some(l);
        }
        if self.points.len() == 1 || (self.points[self.points.len() - 1] - query.goal).norm() >= EPS
        {
            self.points.push(query.goal);
        }
        let n = self.points.len();
        self.points[n - 1] = query.goal;
        out.set_pieces(
            &self.points,
            &self.arcs,
            query.start.theta,
            query.goal_heading,
            self.w,
        );
    }

    /// Appends a straight stretch to `b`, merging it with a collinear
    /// straight stretch before it.
    fn push_straight(&mut self, b: Point2<f64>) {
        let n = self.points.len();
        let last_is_straight = n >= 2 && self.arcs.last().is_none_or(|a| a.from != n - 2);
        if last_is_straight {
            let (p, q) = (self.points[n - 2], self.points[n - 1]);
            let (u, v) = (q - p, b - q);
            if u.perp(&v).abs() <= EPS * (u.norm() + v.norm()) && u.dot(&v) > 0.0 {
                self.points[n - 1] = b;
                return;
            }
        }
        self.points.push(b);
    }
}

/// The tangent segment from end `x` to end `y`, each `(centre, radius,
/// sense)` (radius 0: a point; sense +1: the path runs counter-clockwise
/// about it, the centre on its left): its two ends and unit direction. Two
/// circles have an outer tangent (equal senses) only when `d > |ρ1 − ρ2| +
/// EPS` and an inner one only when `d > ρ1 + ρ2 + EPS` (SPEC §2.6). A point
/// on a circle (within EPS) touches it: a zero-length leg heading along the
/// circle.
fn tangent(
    (c1, r1, s1): (Point2<f64>, f64, f64),
    (c2, r2, s2): (Point2<f64>, f64, f64),
) -> Option<(Point2<f64>, Point2<f64>, Vector2<f64>)> {
    let dv = c2 - c1;
    let d = dv.norm();
    // The direction whose left normal is `l`.
    let along = |l: Vector2<f64>| Vector2::new(l.y, -l.x);
    match (r1 > 0.0, r2 > 0.0) {
        (false, false) => {
            return (d >= EPS).then(|| (c1, c2, dv / d));
        }
        (false, true) => {
            if d < r2 - EPS {
                return None;
            }
            if d <= r2 + EPS {
                // The point lies on the circle: the path joins it there.
                let l = dv * (s2 / d);
                return Some((c1, c1, along(l)));
            }
        }
        (true, false) => {
            if d < r1 - EPS {
                return None;
            }
            if d <= r1 + EPS {
                let l = -dv * (s1 / d);
                return Some((c2, c2, along(l)));
            }
        }
        (true, true) => {
            let room = if s1 == s2 { (r1 - r2).abs() } else { r1 + r2 };
            if d <= room + EPS {
                return None;
            }
        }
    }
    let k = s2 * r2 - s1 * r1;
    let sin = k / d;
    if sin.abs() > 1.0 {
        return None;
    }
    let cos = (1.0 - sin * sin).sqrt();
    let n = dv / d;
    let u = Vector2::new(n.x * cos + n.y * sin, -n.x * sin + n.y * cos);
    let left = Vector2::new(-u.y, u.x);
    let a = c1 - left * (s1 * r1);
    let b = c2 - left * (s2 * r2);
    Some((a, b, u))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangents_of_two_unit_circles() {
        let (c1, c2) = (Point2::new(0.0, 0.0), Point2::new(10.0, 0.0));
        // Counter-clockwise about both: the centres on the left, the path below.
        let (a, b, u) = tangent((c1, 1.0, 1.0), (c2, 1.0, 1.0)).unwrap();
        assert!((a - Point2::new(0.0, -1.0)).norm() < 1e-15);
        assert!((b - Point2::new(10.0, -1.0)).norm() < 1e-15);
        assert!((u - Vector2::x()).norm() < 1e-15);
        // Inner: below the first, above the second, crossing at (5, 0).
        let (a, b, u) = tangent((c1, 1.0, 1.0), (c2, 1.0, -1.0)).unwrap();
        assert!((u.y.atan2(u.x) - (0.2f64).asin()).abs() < 1e-15);
        assert!(((a - c1).norm() - 1.0).abs() < 1e-15 && a.y < 0.0);
        assert!(((b - c2).norm() - 1.0).abs() < 1e-15 && b.y > 0.0);
        assert!(distance_to_segment(Point2::new(5.0, 0.0), a, b) < 1e-15);
        // Tangent at both ends: the radius is perpendicular to the leg.
        assert!((a - c1).dot(&u).abs() < 1e-14 && (b - c2).dot(&u).abs() < 1e-14);
        // Touching circles have no inner tangent; nested ones no outer.
        assert!(tangent((c1, 5.0, 1.0), (c2, 5.0, -1.0)).is_none());
        assert!(tangent((c1, 5.0, 1.0), (Point2::new(1.0, 0.0), 3.0, 1.0)).is_none());
        // From a point: tangent length √(d² − r²).
        let (a, b, _) = tangent((c1, 0.0, 1.0), (c2, 6.0, 1.0)).unwrap();
        assert_eq!(a, c1);
        assert!(((b - a).norm() - 8.0).abs() < 1e-12);
        // Counter-clockwise about the circle: the centre on the left.
        assert!((b - a).perp(&(c2 - b)) > 0.0);
        // A point on the circle: a zero-length leg along the circle.
        let (a, b, u) = tangent((Point2::new(4.0, 0.0), 0.0, 1.0), (c2, 6.0, 1.0)).unwrap();
        assert_eq!((a, b), (Point2::new(4.0, 0.0), Point2::new(4.0, 0.0)));
        assert!((u + Vector2::y()).norm() < 1e-15, "{u:?}");
    }
}
