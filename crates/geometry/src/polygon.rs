//! The regular polygon circumscribing an inflated disc, with O(1) queries.

use crate::{
    EPS, GeometryError, MAX_SIDES, Obstacle, Point2, Vector2, distance_to_segment, finite,
};
use std::f64::consts::PI;

/// The regular `n`-gon circumscribing a disc of radius `apothem` (SPEC §1).
///
/// Vertex `k` is `c + R (cos 2πk/n, sin 2πk/n)` with `R = apothem / cos(π/n)`,
/// counter-clockwise; edge `k` joins vertices `k` and `k + 1` and has the
/// outward normal at angle `(k + ½)·2π/n`.
///
/// The point and tangent queries are O(1) in the number of sides: the edge
/// nearest a direction is found from its angle. The segment and rectangle
/// tests clip against the edges instead (O(n) with a [`SideTable`], no
/// trigonometry), which measured faster than an O(1) separating-axis form
/// (three `atan2` and a dozen `cos`) at 10 and 16 sides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegularPolygon {
    center: Point2<f64>,
    apothem: f64,
    circumradius: f64,
    sides: usize,
    step: f64,
}

impl RegularPolygon {
    /// The polygon with `sides` sides circumscribing `obstacle` inflated by
    /// `robot_radius`.
    ///
    /// # Errors
    /// As [`Obstacle::inflated_radius`] and [`RegularPolygon::new`].
    pub fn circumscribing(
        obstacle: &Obstacle,
        robot_radius: f64,
        sides: usize,
    ) -> Result<Self, GeometryError> {
        Self::new(
            obstacle.center(),
            obstacle.inflated_radius(robot_radius)?,
            sides,
        )
    }

    /// The regular polygon with `sides` sides circumscribing the disc of
    /// radius `apothem` about `center`.
    ///
    /// # Errors
    /// [`GeometryError::BadSides`] unless `3 ≤ sides ≤ 4096`;
    /// [`GeometryError::NotFinite`] / [`GeometryError::BadRadius`] for a bad
    /// centre or a non-positive apothem.
    pub fn new(center: Point2<f64>, apothem: f64, sides: usize) -> Result<Self, GeometryError> {
        if !(3..=MAX_SIDES).contains(&sides) {
            return Err(GeometryError::BadSides(sides));
        }
        finite("obstacle.x", center.x)?;
        finite("obstacle.y", center.y)?;
        finite("inflated radius", apothem)?;
        if apothem <= 0.0 {
            return Err(GeometryError::BadRadius {
                field: "inflated radius",
                requirement: "> 0",
                value: apothem,
            });
        }
        let n = sides as f64;
        Ok(Self {
            center,
            apothem,
            circumradius: apothem / (PI / n).cos(),
            sides,
            step: 2.0 * PI / n,
        })
    }

    /// Centre.
    #[must_use]
    pub fn center(&self) -> Point2<f64> {
        self.center
    }

    /// Apothem: the inflated disc radius `ρ`.
    #[must_use]
    pub fn apothem(&self) -> f64 {
        self.apothem
    }

    /// Circumradius `R = ρ / cos(π/n)`.
    #[must_use]
    pub fn circumradius(&self) -> f64 {
        self.circumradius
    }

    /// Number of sides.
    #[must_use]
    pub fn sides(&self) -> usize {
        self.sides
    }

    /// Vertex `k` (taken modulo the number of sides).
    #[must_use]
    pub fn vertex(&self, k: usize) -> Point2<f64> {
        self.center + unit_vertex(k % self.sides, self.sides) * self.circumradius
    }

    /// All vertices, counter-clockwise from vertex 0.
    pub fn vertices(&self) -> impl ExactSizeIterator<Item = Point2<f64>> + '_ {
        (0..self.sides).map(|k| self.vertex(k))
    }

    /// The outward unit edge normals, computed on the fly.
    fn normals(&self) -> impl Iterator<Item = Vector2<f64>> + '_ {
        (0..self.sides).map(|k| unit_normal(k, self.sides))
    }

    /// Index modulo `n` of a possibly negative or overflowing vertex index.
    fn wrap_index(&self, k: i64) -> usize {
        k.rem_euclid(self.sides as i64) as usize
    }

    /// `max_k (p − c)·u_k − ρ` over the edges near angle `theta` of `p − c`
    /// (the signed distance of `p` beyond the best edge line).
    fn edge_gap_near(&self, theta: f64, gap: impl Fn(f64) -> f64) -> f64 {
        // Normals sit at (k + ½)·step; the two bracketing theta.
        let k = (theta / self.step - 0.5).floor() as i64;
        let phi = |k: i64| (self.wrap_index(k) as f64 + 0.5) * self.step;
        gap(phi(k)).max(gap(phi(k + 1)))
    }

    /// Signed distance of `p` beyond the polygon boundary along the best edge
    /// normal: positive outside, negative inside, zero on an edge line.
    #[must_use]
    pub fn point_gap(&self, p: Point2<f64>) -> f64 {
        let v = p - self.center;
        let d = v.norm();
        // cos(π/n) = ρ/R.
        let cos_half = self.apothem / self.circumradius;
        if d < self.apothem - EPS || d * cos_half > self.apothem + EPS {
            // Inside the inscribed disc, or far enough out: cheap and exact in sign.
            return d * if d < self.apothem { 1.0 } else { cos_half } - self.apothem;
        }
        let theta = v.y.atan2(v.x);
        self.edge_gap_near(theta, |phi| d * (theta - phi).cos() - self.apothem)
    }

    /// [`RegularPolygon::covers`] with a precomputed [`SideTable`] of this
    /// polygon's number of sides: no trigonometry (the nearest edge normals
    /// are bracketed with a fast arctangent and the exact test runs on the
    /// four around it, which contain the best one).
    #[must_use]
    pub fn covers_in(&self, p: Point2<f64>, table: &SideTable) -> bool {
        debug_assert_eq!(table.sides(), self.sides);
        let v = p - self.center;
        let d2 = v.norm_squared();
        let inner = self.apothem - EPS;
        if d2 < inner * inner && inner > 0.0 {
            return true;
        }
        if d2 >= self.circumradius * self.circumradius {
            return false;
        }
        let k = (fast_atan2(v.y, v.x) / self.step - 0.5).floor() as i64;
        let gap = (k - 1..=k + 2)
            .map(|k| v.dot(&table.normals[self.wrap_index(k)]))
            .fold(f64::NEG_INFINITY, f64::max)
            - self.apothem;
        gap < -EPS
    }

    /// `p` lies strictly inside, by more than [`EPS`] (SPEC §1 "covered").
    #[must_use]
    pub fn covers(&self, p: Point2<f64>) -> bool {
        self.point_gap(p) < -EPS
    }

    /// The open segment `a b` passes through the interior deeper than
    /// [`EPS`]: some stretch of it of positive length lies more than `EPS`
    /// inside every edge line. Touching a vertex or running along an edge
    /// does not block.
    #[must_use]
    pub fn blocks(&self, a: Point2<f64>, b: Point2<f64>) -> bool {
        self.clip(a, b, -EPS, true, self.normals())
    }

    /// [`RegularPolygon::blocks`] with a precomputed [`SideTable`] of this
    /// polygon's number of sides: no trigonometry at all.
    #[must_use]
    pub fn blocks_in(&self, a: Point2<f64>, b: Point2<f64>, table: &SideTable) -> bool {
        debug_assert_eq!(table.sides(), self.sides);
        self.clip(a, b, -EPS, true, table.normals.iter().copied())
    }

    /// Cyrus–Beck clipping of `a b` against the polygon grown by `grow` (a
    /// negative value shrinks it): whether they meet, in a stretch of positive
    /// length when `strict`.
    fn clip(
        &self,
        a: Point2<f64>,
        b: Point2<f64>,
        grow: f64,
        strict: bool,
        normals: impl Iterator<Item = Vector2<f64>>,
    ) -> bool {
        let c = self.center;
        let lim = self.apothem + grow;
        let dist = distance_to_segment(c, a, b);
        if dist > self.circumradius + grow.abs() + EPS {
            return false;
        }
        if dist < lim && (a - b).norm() > 0.0 {
            return true;
        }
        clip_planes(a - c, b - a, normals.map(|u| (u, lim)), strict)
    }

    /// Largest projection `max_k (V_k − c)·d` of a vertex onto the unit
    /// direction `d`, from a [`SideTable`] (O(n), no trigonometry).
    #[must_use]
    pub fn support_in(&self, d: Vector2<f64>, table: &SideTable) -> f64 {
        table.support(d) * self.circumradius
    }

    /// The closed polygon meets the closed segment `a b` (touching counts).
    #[must_use]
    pub fn meets_segment(&self, a: Point2<f64>, b: Point2<f64>) -> bool {
        self.clip(a, b, EPS, false, self.normals())
    }

    /// [`RegularPolygon::meets_segment`] with a precomputed [`SideTable`].
    #[must_use]
    pub fn meets_segment_in(&self, a: Point2<f64>, b: Point2<f64>, table: &SideTable) -> bool {
        debug_assert_eq!(table.sides(), self.sides);
        self.clip(a, b, EPS, false, table.normals.iter().copied())
    }

    /// The closed polygon meets the closed rectangle `{origin + s·u + t·v :
    /// s ∈ s_range, t ∈ t_range}` for orthonormal `u`, `v` (touching counts).
    #[must_use]
    pub fn meets_rectangle(
        &self,
        origin: Point2<f64>,
        (u, v): (Vector2<f64>, Vector2<f64>),
        s_range: (f64, f64),
        t_range: (f64, f64),
        table: &SideTable,
    ) -> bool {
        let rc = self.center - origin;
        let (cu, cv) = (rc.dot(&u), rc.dot(&v));
        let apart = |reach_lo: f64, reach_hi: f64| {
            cu - reach_lo > s_range.1 + EPS
                || cu + reach_hi < s_range.0 - EPS
                || cv - reach_lo > t_range.1 + EPS
                || cv + reach_hi < t_range.0 - EPS
        };
        // Broad phase with the circumcircle, then the rectangle's own axes.
        if apart(self.circumradius, self.circumradius) {
            return false;
        }
        // The inscribed disc lies inside the polygon: if it meets the
        // rectangle, so does the polygon (the common case among crowded
        // obstacles, and O(1) where the tests below are O(n)).
        let gap_u = (s_range.0 - cu).max(cu - s_range.1).max(0.0);
        let gap_v = (t_range.0 - cv).max(cv - t_range.1).max(0.0);
        if gap_u * gap_u + gap_v * gap_v <= self.apothem * self.apothem {
            return true;
        }
        if cu - self.support_in(-u, table) > s_range.1 + EPS
            || cu + self.support_in(u, table) < s_range.0 - EPS
            || cv - self.support_in(-v, table) > t_range.1 + EPS
            || cv + self.support_in(v, table) < t_range.0 - EPS
        {
            return false;
        }
        // Polygon edge normals: is every rectangle corner beyond one edge?
        let corners = [
            origin + u * s_range.0 + v * t_range.0,
            origin + u * s_range.1 + v * t_range.0,
            origin + u * s_range.1 + v * t_range.1,
            origin + u * s_range.0 + v * t_range.1,
        ];
        !table.normals.iter().any(|n| {
            corners
                .iter()
                .all(|q| (q - self.center).dot(n) > self.apothem + EPS)
        })
    }

    /// Vertex `k` is tangent as seen from `p`: the line through `p` and the
    /// vertex leaves both neighbours of the vertex on one side (or on it).
    #[must_use]
    pub fn is_tangent_at(&self, p: Point2<f64>, k: usize) -> bool {
        let n = self.sides;
        tangent_at(
            p,
            self.vertex(k),
            self.vertex(k + n - 1),
            self.vertex(k + 1),
        )
    }

    /// Calls `found(k)` once for every vertex `k` tangent from `p` (see
    /// [`RegularPolygon::is_tangent_at`]), in increasing `k`. Outside the
    /// circumcircle only the two vertices bracketing each tangent point of
    /// the circle are tested (O(1)); elsewhere all vertices are. A vertex
    /// tangent only because it is collinear with `p` and a tangent vertex
    /// may be left out: the path through that vertex costs the same. The vertex
    /// positions come from `vertex` so that a caller may cache them.
    pub fn tangent_vertices_with(
        &self,
        p: Point2<f64>,
        vertex: impl Fn(usize) -> Point2<f64>,
        found: impl FnMut(usize),
    ) {
        self.tangent_vertices_on(p, [true, true], vertex, found);
    }

    /// [`RegularPolygon::tangent_vertices_with`] for the sides asked for:
    /// `sides[0]` the tangent clockwise of the direction from `p` to the
    /// centre, `sides[1]` the counter-clockwise one. Where the O(1) path
    /// does not apply (inside the circumcircle, 8 sides or fewer) it reports
    /// the tangent vertices of both sides; so may a side for `p` so near
    /// that the circle's two tangent points bracket the same vertices (a
    /// superset: every vertex reported is tangent).
    pub fn tangent_vertices_on(
        &self,
        p: Point2<f64>,
        sides: [bool; 2],
        vertex: impl Fn(usize) -> Point2<f64>,
        mut found: impl FnMut(usize),
    ) {
        let n = self.sides;
        let test = |k: usize| {
            let v = vertex(k);
            ((v - p).norm() > EPS) & tangent_at(p, v, vertex((k + n - 1) % n), vertex((k + 1) % n))
        };
        let rel = p - self.center;
        let d = rel.norm();
        if d > self.circumradius * (1.0 + 1e-6) && n > 8 {
            // The tangent points of the circle, at ±β from the direction of
            // p, cos β = R/d; their angles need only bracket a vertex (the
            // outer ring below absorbs an off-by-one), so a fast arctangent
            // does.
            let (q, c) = (rel / d, self.circumradius / d);
            let s = (1.0 - c * c).max(0.0).sqrt();
            let angle = |sign: f64| {
                let (x, y) = (q.x * c - sign * q.y * s, sign * q.x * s + q.y * c);
                fast_atan2(y, x)
            };
            let mut seen = [usize::MAX; 8];
            let mut count = 0;
            let mut sides_found = 0;
            let wanted = usize::from(sides[0]) + usize::from(sides[1]);
            // Seen from p, the angle of a circle point is monotone on the
            // near and on the far arc between the two tangent points, so the
            // tangent vertex on each side is one of the two bracketing that
            // side's tangent point; the outer two are a guard against rounding.
            for (sign, _) in [(1.0, sides[0]), (-1.0, sides[1])]
                .into_iter()
                .filter(|s| s.1)
            {
                let theta = angle(sign);
                let k0 = (theta / self.step).floor() as i64;
                let before = count;
                for ring in [[k0, k0 + 1], [k0 - 1, k0 + 2]] {
                    for k in ring {
                        let k = self.wrap_index(k);
                        if !seen[..count].contains(&k) && test(k) {
                            seen[count] = k;
                            count += 1;
                        }
                    }
                    if count > before {
                        break;
                    }
                }
                if count > before {
                    sides_found += 1;
                }
            }
            if sides_found == wanted {
                seen[..count].sort_unstable();
                seen[..count].iter().for_each(|&k| found(k));
                return;
            }
        }
        (0..n).filter(|&k| test(k)).for_each(found);
    }
}

/// `atan2(y, x)` to about 1e-5 rad, several times faster than the libm one:
/// for bracketing, not for costs.
fn fast_atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    if hi == 0.0 {
        return 0.0;
    }
    let t = lo / hi;
    let t2 = t * t;
    // Minimax polynomial for atan on [0, 1].
    let mut a = t
        * (0.999_977_26
            + t2 * (-0.332_623_47
                + t2 * (0.193_543_46
                    + t2 * (-0.116_432_87 + t2 * (0.052_653_32 - 0.011_721_20 * t2)))));
    if ay > ax {
        a = std::f64::consts::FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    if y < 0.0 { -a } else { a }
}

/// Unit vertex directions and edge normals of a regular `n`-gon, computed
/// once and shared by every polygon with `n` sides, so that the hot queries
/// ([`RegularPolygon::blocks_in`] and friends) need no trigonometry.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SideTable {
    vertices: Vec<Vector2<f64>>,
    normals: Vec<Vector2<f64>>,
}

impl SideTable {
    /// The table for `sides` sides (any number ≥ 1; polygons need ≥ 3).
    #[must_use]
    pub fn new(sides: usize) -> Self {
        Self {
            vertices: (0..sides).map(|k| unit_vertex(k, sides)).collect(),
            normals: (0..sides).map(|k| unit_normal(k, sides)).collect(),
        }
    }

    /// Number of sides.
    #[must_use]
    pub fn sides(&self) -> usize {
        self.vertices.len()
    }

    /// Unit direction of vertex `k`, as [`unit_vertex`].
    #[must_use]
    pub fn vertex(&self, k: usize) -> Vector2<f64> {
        self.vertices[k]
    }

    /// Largest projection `max_k u_k·d` of a unit vertex direction onto
    /// `d`: the support of the polygon with circumradius 1 about the origin
    /// (every polygon with these sides is that one scaled and moved, so
    /// [`RegularPolygon::support_in`] is this times its circumradius).
    #[must_use]
    pub fn support(&self, d: Vector2<f64>) -> f64 {
        self.vertices
            .iter()
            .map(|v| v.dot(&d))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Cyrus–Beck: whether the segment `a + t·dd`, `t ∈ [0, 1]`, meets the
/// intersection of the half-planes `n · x ≤ offset` (`a` given relative to
/// the planes' origin), in a stretch of positive length when `strict`.
/// Shared by [`RegularPolygon`] and [`Zone`](crate::Zone).
#[inline]
pub(crate) fn clip_planes(
    a: Vector2<f64>,
    dd: Vector2<f64>,
    planes: impl Iterator<Item = (Vector2<f64>, f64)>,
    strict: bool,
) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (n, offset) in planes {
        let num = offset - a.dot(&n);
        let den = dd.dot(&n);
        if den == 0.0 {
            if num < 0.0 || (strict && num == 0.0) {
                return false;
            }
            continue;
        }
        let t = num / den;
        if den > 0.0 {
            t1 = t1.min(t);
        } else {
            t0 = t0.max(t);
        }
        if t0 > t1 || (strict && t0 == t1) {
            return false;
        }
    }
    true
}

/// The line through `p` and `v` leaves `prev` and `next` (the neighbours of
/// vertex `v`) on one side or on it, with the [`EPS`] tolerance.
#[must_use]
pub fn tangent_at(p: Point2<f64>, v: Point2<f64>, prev: Point2<f64>, next: Point2<f64>) -> bool {
    // crate::orientation twice, with the one square root shared.
    let d = v - p;
    let tol = EPS * d.norm();
    let (s1, s2) = (d.perp(&(prev - p)), d.perp(&(next - p)));
    // Non-short-circuit operators: the outcome is data a branch predictor
    // cannot learn, and this runs for every candidate edge.
    !(((s1 > tol) & (s2 < -tol)) | ((s1 < -tol) & (s2 > tol)))
}

/// Unit vector towards vertex `k` of an `n`-gon, `(cos 2πk/n, sin 2πk/n)`:
/// [`RegularPolygon::vertex`] is `c + R · unit_vertex(k, n)`, bit for bit.
#[must_use]
pub fn unit_vertex(k: usize, n: usize) -> Vector2<f64> {
    let (s, c) = (2.0 * PI * k as f64 / n as f64).sin_cos();
    Vector2::new(c, s)
}

/// Outward unit normal of edge `k` of an `n`-gon, at angle `(2k + 1)π/n`.
#[must_use]
pub fn unit_normal(k: usize, n: usize) -> Vector2<f64> {
    let (s, c) = ((2 * k + 1) as f64 * PI / n as f64).sin_cos();
    Vector2::new(c, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan2_is_within_its_tolerance() {
        let mut worst = 0.0f64;
        for i in 0..20_000 {
            let a = -PI + 2.0 * PI * f64::from(i) / 20_000.0;
            let r = 0.1 + f64::from(i % 7);
            let (y, x) = (r * a.sin(), r * a.cos());
            worst = worst.max(crate::wrap_angle(fast_atan2(y, x) - y.atan2(x)).abs());
        }
        assert!(worst < 2e-5, "{worst}");
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
    }
    use proptest::prelude::*;

    fn square() -> RegularPolygon {
        RegularPolygon::new(Point2::origin(), 1.0, 4).unwrap()
    }

    /// Brute-force reference: `p` strictly inside all edge half-planes.
    fn covers_brute(poly: &RegularPolygon, p: Point2<f64>) -> bool {
        (0..poly.sides())
            .all(|k| (p - poly.center()).dot(&unit_normal(k, poly.sides())) < poly.apothem() - EPS)
    }

    /// Brute-force reference: sample the open segment densely.
    fn blocks_sampled(poly: &RegularPolygon, a: Point2<f64>, b: Point2<f64>) -> Option<bool> {
        let n = 4000;
        let mut deepest = f64::INFINITY;
        for i in 1..n {
            let t = i as f64 / n as f64;
            let q = a + (b - a) * t;
            let g = (0..poly.sides())
                .map(|k| (q - poly.center()).dot(&unit_normal(k, poly.sides())) - poly.apothem())
                .fold(f64::NEG_INFINITY, f64::max);
            deepest = deepest.min(g);
        }
        // Ambiguous when the sampled depth is too close to zero to decide.
        if deepest < -1e-4 {
            Some(true)
        } else if deepest > 1e-4 {
            Some(false)
        } else {
            None
        }
    }

    #[test]
    fn square_geometry_by_hand() {
        let sq = square();
        let r = 2f64.sqrt();
        assert!((sq.circumradius() - r).abs() < 1e-15);
        assert!((sq.vertex(1) - Point2::new(0.0, r)).norm() < 1e-15);
        // Diamond: |x| + |y| < sqrt(2) inside.
        assert!(sq.covers(Point2::new(0.7, 0.7)));
        assert!(!sq.covers(Point2::new(0.71, 0.71)));
        assert!(!sq.covers(Point2::new(r, 0.0)));
        assert!(!sq.covers(Point2::new(r / 2.0, r / 2.0))); // on the edge
        // Along the edge from vertex 0 to vertex 1: free.
        assert!(!sq.blocks(sq.vertex(0), sq.vertex(1)));
        // Vertex 0 to vertex 2 crosses the interior.
        assert!(sq.blocks(sq.vertex(0), sq.vertex(2)));
        // Touching vertex 1 from above.
        assert!(!sq.blocks(Point2::new(-3.0, r), Point2::new(3.0, r)));
        assert!(sq.meets_segment(Point2::new(-3.0, r), Point2::new(3.0, r)));
        assert!(!sq.meets_segment(Point2::new(-3.0, r + 1e-6), Point2::new(3.0, r + 1e-6)));
        // A segment that stops short of the square on a line that crosses it.
        assert!(!sq.blocks(Point2::new(3.0, 0.0), Point2::new(2.0, 0.0)));
    }

    #[test]
    fn tangents_by_hand() {
        let sq = square();
        let mut got = vec![];
        sq.tangent_vertices_with(Point2::new(5.0, 0.0), |k| sq.vertex(k), |k| got.push(k));
        assert_eq!(got, vec![1, 3]);
        let mut got = vec![];
        // On the extension of edge 0 (through vertices 0 and 1): both are tangent.
        let p = sq.vertex(0) + (sq.vertex(0) - sq.vertex(1));
        sq.tangent_vertices_with(p, |k| sq.vertex(k), |k| got.push(k));
        assert_eq!(got, vec![0, 1, 3]);
    }

    #[test]
    fn bad_sides_and_radius() {
        assert_eq!(
            RegularPolygon::new(Point2::origin(), 1.0, 2),
            Err(GeometryError::BadSides(2))
        );
        assert!(RegularPolygon::new(Point2::origin(), 1.0, 4097).is_err());
        assert!(RegularPolygon::new(Point2::origin(), 0.0, 4).is_err());
        assert!(RegularPolygon::new(Point2::new(f64::NAN, 0.0), 1.0, 4).is_err());
    }

    proptest! {
        #[test]
        fn covers_matches_brute_force(n in 3usize..40, x in -2.0..2.0f64, y in -2.0..2.0f64) {
            let table = SideTable::new(n);
            let poly = RegularPolygon::new(Point2::new(0.1, -0.2), 1.0, n).unwrap();
            let p = Point2::new(x, y);
            prop_assert_eq!(poly.covers(p), covers_brute(&poly, p));
            prop_assert_eq!(poly.covers_in(p, &table), covers_brute(&poly, p));
        }

        #[test]
        fn covers_in_matches_brute_force_in_the_ring(n in 3usize..40, a in -4.0..4.0f64, t in 0.0..1.0f64, on_vertex in 0usize..3) {
            // Between the inscribed and the circumscribed circle, where the
            // edge test decides; sometimes exactly on a vertex.
            let table = SideTable::new(n);
            let poly = RegularPolygon::new(Point2::new(0.3, -0.2), 1.1, n).unwrap();
            let p = if on_vertex == 0 {
                poly.vertex((a.abs() * 10.0) as usize % n)
            } else {
                let r = poly.apothem() + t * (poly.circumradius() - poly.apothem());
                poly.center() + Vector2::new(a.cos(), a.sin()) * r
            };
            prop_assert_eq!(poly.covers_in(p, &table), covers_brute(&poly, p));
            prop_assert_eq!(poly.covers(p), covers_brute(&poly, p));
        }

        #[test]
        fn blocks_matches_sampling(
            n in 3usize..24,
            ax in -3.0..3.0f64, ay in -3.0..3.0f64,
            bx in -3.0..3.0f64, by in -3.0..3.0f64,
        ) {
            let poly = RegularPolygon::new(Point2::origin(), 1.0, n).unwrap();
            let (a, b) = (Point2::new(ax, ay), Point2::new(bx, by));
            prop_assume!(!covers_brute(&poly, a) && !covers_brute(&poly, b));
            if let Some(expected) = blocks_sampled(&poly, a, b) {
                prop_assert_eq!(poly.blocks(a, b), expected);
            }
        }

        #[test]
        fn meets_rectangle_matches_brute_force(
            n in 3usize..24,
            cx in -3.0..3.0f64, cy in -3.0..3.0f64, r in 0.2..1.5f64,
            angle in -3.2..3.2f64,
            s0 in -2.0..2.0f64, ds in 0.0..3.0f64, t0 in -2.0..2.0f64, dt in 0.0..3.0f64,
        ) {
            let table = SideTable::new(n);
            let poly = RegularPolygon::new(Point2::new(cx, cy), r, n).unwrap();
            let origin = Point2::new(0.2, -0.1);
            let (u, v) = (Vector2::new(angle.cos(), angle.sin()), Vector2::new(-angle.sin(), angle.cos()));
            let corners: Vec<Point2<f64>> = [(s0, t0), (s0 + ds, t0), (s0 + ds, t0 + dt), (s0, t0 + dt)]
                .iter()
                .map(|&(a, b)| origin + u * a + v * b)
                .collect();
            // Two convex polygons meet iff an edge of one crosses or touches
            // an edge of the other, or one holds a vertex of the other.
            let verts: Vec<Point2<f64>> = poly.vertices().collect();
            let edges = |p: &[Point2<f64>]| {
                (0..p.len()).map(|k| (p[k], p[(k + 1) % p.len()])).collect::<Vec<_>>()
            };
            let mut gap = f64::INFINITY;
            for &(a, b) in &edges(&verts) {
                for &(c, d) in &edges(&corners) {
                    gap = gap.min(crate::distance_to_segment(a, c, d)).min(crate::distance_to_segment(c, a, b));
                    gap = gap.min(crate::distance_to_segment(b, c, d)).min(crate::distance_to_segment(d, a, b));
                    let side = |p: Point2<f64>, q: Point2<f64>, x: Point2<f64>| (q - p).perp(&(x - p));
                    if side(a, b, c) * side(a, b, d) < 0.0 && side(c, d, a) * side(c, d, b) < 0.0 {
                        gap = 0.0;
                    }
                }
            }
            let inside_rect = |p: Point2<f64>| {
                let (a, b) = ((p - origin).dot(&u), (p - origin).dot(&v));
                a >= s0 && a <= s0 + ds && b >= t0 && b <= t0 + dt
            };
            if verts.iter().any(|&p| inside_rect(p)) || corners.iter().any(|&p| covers_brute(&poly, p)) {
                gap = 0.0;
            }
            let meets = poly.meets_rectangle(origin, (u, v), (s0, s0 + ds), (t0, t0 + dt), &table);
            if gap > 1e-6 {
                prop_assert!(!meets, "apart by {gap} but reported meeting");
            }
            if gap == 0.0 {
                prop_assert!(meets, "overlapping but reported apart");
            }
        }

        #[test]
        fn fast_tangents_match_full_scan(n in 3usize..64, r in 1.05..20.0f64, phi in -4.0..4.0f64) {
            let poly = RegularPolygon::new(Point2::new(1.0, 2.0), 1.0, n).unwrap();
            let p = poly.center() + Vector2::new(phi.cos(), phi.sin()) * r * poly.circumradius();
            let mut fast = vec![];
            poly.tangent_vertices_with(p, |k| poly.vertex(k), |k| fast.push(k));
            let full: Vec<usize> = (0..n).filter(|&k| poly.is_tangent_at(p, k)).collect();
            prop_assert_eq!(&fast, &full);
            // One side: the tangent vertices on that side of the line from p
            // through the centre (clockwise first), which together are all.
            let to_c = poly.center() - p;
            let mut halves = vec![];
            for (side, sign) in [([true, false], -1.0), ([false, true], 1.0)] {
                let mut one = vec![];
                poly.tangent_vertices_on(p, side, |k| poly.vertex(k), |k| one.push(k));
                // Sides are exact once the circle's two tangent points are a
                // side apart (d·cos(2π/n) > R); nearer, both may bracket the
                // same vertices and a side also reports the other's (a
                // superset of tangent vertices, which callers accept).
                let apart = r * (std::f64::consts::TAU / n as f64).cos() > 1.0;
                if n > 8 && apart {
                    for &k in &one {
                        prop_assert!(to_c.perp(&(poly.vertex(k) - p)) * sign > 0.0, "vertex {k} on the wrong side");
                    }
                }
                halves.extend(one);
            }
            halves.sort_unstable();
            halves.dedup();
            prop_assert_eq!(halves, full);
        }
    }
}
