//! Poses and the planned [`Path`] shared by planners, MPC and simulator.

use crate::{EPS, GeometryError, Point2, finite, wrap_angle};

/// A planar pose: position and heading θ (counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position in the field frame (m).
    pub position: Point2<f64>,
    /// Heading (rad), in (-π, π] when built by [`Pose::new`].
    pub theta: f64,
}

impl Pose {
    /// A pose with its heading wrapped to (-π, π].
    ///
    /// # Errors
    /// [`GeometryError::NotFinite`] naming `x`, `y` or `theta`.
    pub fn new(x: f64, y: f64, theta: f64) -> Result<Self, GeometryError> {
        Ok(Self {
            position: Point2::new(finite("x", x)?, finite("y", y)?),
            theta: wrap_angle(finite("theta", theta)?),
        })
    }
}

/// Heading of the segment `a → b`.
#[must_use]
pub fn segment_heading(a: Point2<f64>, b: Point2<f64>) -> f64 {
    (b.y - a.y).atan2(b.x - a.x)
}

/// The turn of SPEC §2 of a polyline whose consecutive points are distinct:
/// `|wrap(ψ_1 − θ_s)| + Σ |wrap(ψ_{i+1} − ψ_i)| + |wrap(θ_g − ψ_last)|`
/// (the last term only with a goal heading). A single point turns
/// `|wrap(θ_g − θ_s)|`.
#[must_use]
pub fn path_turn(points: &[Point2<f64>], start_heading: f64, goal_heading: Option<f64>) -> f64 {
    let mut heading = start_heading;
    let mut turn = 0.0;
    for w in points.windows(2) {
        let psi = segment_heading(w[0], w[1]);
        turn += wrap_angle(psi - heading).abs();
        heading = psi;
    }
    if let Some(g) = goal_heading {
        turn += wrap_angle(g - heading).abs();
    }
    turn
}

/// A stretch of a [`Path`] that runs along a circle (SPEC §2.6): from
/// `points[from]` to `points[from + 1]` about `center`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathArc {
    /// Index of the stretch: it starts at `points[from]`.
    pub from: usize,
    /// Centre of the circle.
    pub center: Point2<f64>,
    /// Radius of the circle (m).
    pub radius: f64,
    /// Counter-clockwise (the centre on the left of the direction of travel).
    pub ccw: bool,
}

impl PathArc {
    /// The angle (rad, in `[0, 2π)`) swept from `a` to `b`, both on the
    /// circle, in the arc's sense.
    #[must_use]
    pub fn sweep(&self, a: Point2<f64>, b: Point2<f64>) -> f64 {
        let (pa, pb) = (a - self.center, b - self.center);
        let d = pb.y.atan2(pb.x) - pa.y.atan2(pa.x);
        let d = if self.ccw { d } else { -d };
        d.rem_euclid(std::f64::consts::TAU)
    }

    /// The point `angle` radians along the arc from `a`.
    #[must_use]
    pub fn advance(&self, a: Point2<f64>, angle: f64) -> Point2<f64> {
        let phi = if self.ccw { angle } else { -angle };
        let (s, c) = phi.sin_cos();
        let r = a - self.center;
        self.center + crate::Vector2::new(c * r.x - s * r.y, s * r.x + c * r.y)
    }

    /// Direction of travel (rad) at the point `p` of the circle.
    #[must_use]
    pub fn heading_at(&self, p: Point2<f64>) -> f64 {
        let r = p - self.center;
        let quarter = std::f64::consts::FRAC_PI_2;
        wrap_angle(r.y.atan2(r.x) + if self.ccw { quarter } else { -quarter })
    }
}

/// A planned path: points from the start to the goal position, its `length`,
/// its `turn` (SPEC §2) and the planner's `cost`. Every stretch between two
/// consecutive points is straight unless [`Path::arcs`] lists it (the exact
/// disc planners of SPEC §2.6).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Path {
    /// Start first, goal last; consecutive points are distinct.
    pub points: Vec<Point2<f64>>,
    /// The stretches that run along circles, in increasing `from`; empty
    /// for a polyline.
    pub arcs: Vec<PathArc>,
    /// Length (m), arcs counted along the circle.
    pub length: f64,
    /// Total absolute turning (rad), SPEC §2.
    pub turn: f64,
    /// Planner cost: `length` for VG, `length + w·turn` for AVG and DAVG.
    pub cost: f64,
}

impl Path {
    /// A path through `points` with length and turn computed from them and
    /// cost `length + turn_weight · turn`. Points closer than [`EPS`] to their
    /// predecessor are dropped first (SPEC §1).
    #[must_use]
    pub fn from_points(
        points: impl IntoIterator<Item = Point2<f64>>,
        start_heading: f64,
        goal_heading: Option<f64>,
        turn_weight: f64,
    ) -> Self {
        let mut path = Self::default();
        path.set_points(points, start_heading, goal_heading, turn_weight);
        path
    }

    /// As [`Path::from_points`], reusing this path's buffer.
    pub fn set_points(
        &mut self,
        points: impl IntoIterator<Item = Point2<f64>>,
        start_heading: f64,
        goal_heading: Option<f64>,
        turn_weight: f64,
    ) {
        self.points.clear();
        self.arcs.clear();
        for p in points {
            if self.points.last().is_none_or(|q| (p - q).norm() >= EPS) {
                self.points.push(p);
            }
        }
        self.length = self.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        self.turn = path_turn(&self.points, start_heading, goal_heading);
        self.cost = self.length + turn_weight * self.turn;
    }

    /// Heading of the last stretch at the goal, or `None` for a single point.
    #[must_use]
    pub fn final_heading(&self) -> Option<f64> {
        let n = self.points.len();
        (n >= 2).then(|| self.stretch_headings(n - 2).1)
    }

    /// The arc of stretch `i` (from `points[i]`), if it is one.
    #[must_use]
    pub fn arc_of(&self, i: usize) -> Option<&PathArc> {
        self.arcs
            .binary_search_by_key(&i, |a| a.from)
            .ok()
            .map(|k| &self.arcs[k])
    }

    /// Length of stretch `i` (from `points[i]` to `points[i + 1]`): the
    /// chord for a segment, `r·sweep` for an arc.
    #[must_use]
    pub fn stretch_length(&self, i: usize) -> f64 {
        let (a, b) = (self.points[i], self.points[i + 1]);
        match self.arc_of(i) {
            Some(arc) => arc.radius * arc.sweep(a, b),
            None => (b - a).norm(),
        }
    }

    /// Heading of stretch `i` where it starts and where it ends.
    #[must_use]
    pub fn stretch_headings(&self, i: usize) -> (f64, f64) {
        let (a, b) = (self.points[i], self.points[i + 1]);
        match self.arc_of(i) {
            Some(arc) => (arc.heading_at(a), arc.heading_at(b)),
            None => {
                let h = segment_heading(a, b);
                (h, h)
            }
        }
    }

    /// The point at arc length `s` from the start (clamped to the path).
    #[must_use]
    pub fn point_at(&self, s: f64) -> Point2<f64> {
        self.locate(s).0
    }

    /// The direction of travel at arc length `s` (at a vertex: the stretch
    /// that starts there; at or past the end: the last stretch's final
    /// heading; `None` for a single point).
    #[must_use]
    pub fn heading_at(&self, s: f64) -> Option<f64> {
        (self.points.len() >= 2).then(|| self.locate(s).1)
    }

    /// Points every `step` metres along the path (arcs followed), the start
    /// first and the goal last.
    #[must_use]
    pub fn sample(&self, step: f64) -> Vec<Point2<f64>> {
        let n = if step > 0.0 && self.length > 0.0 {
            (self.length / step).ceil() as usize
        } else {
            0
        };
        let mut out: Vec<Point2<f64>> = (0..n).map(|k| self.point_at(k as f64 * step)).collect();
        out.extend(self.points.last());
        out
    }

    /// Point and heading at arc length `s`.
    fn locate(&self, s: f64) -> (Point2<f64>, f64) {
        let n = self.points.len();
        let Some(&last) = self.points.last() else {
            return (Point2::origin(), 0.0);
        };
        let mut s = s.max(0.0);
        for i in 0..n.saturating_sub(1) {
            let len = self.stretch_length(i);
            if s < len {
                let (a, b) = (self.points[i], self.points[i + 1]);
                return match self.arc_of(i) {
                    Some(arc) => {
                        let p = arc.advance(a, s / arc.radius);
                        (p, arc.heading_at(p))
                    }
                    None => (a + (b - a) * (s / len), segment_heading(a, b)),
                };
            }
            s -= len;
        }
        (last, self.final_heading().unwrap_or(0.0))
    }

    /// Sets the points and arcs (consecutive points distinct, arcs in
    /// increasing `from`) and computes length, turn (SPEC §2.6: the start
    /// term, every arc's sweep, every kink, the goal term) and cost.
    pub fn set_pieces(
        &mut self,
        points: &[Point2<f64>],
        arcs: &[PathArc],
        start_heading: f64,
        goal_heading: Option<f64>,
        turn_weight: f64,
    ) {
        self.points.clear();
        self.points.extend_from_slice(points);
        self.arcs.clear();
        self.arcs.extend_from_slice(arcs);
        let n = self.points.len();
        self.length = (0..n.saturating_sub(1))
            .map(|i| self.stretch_length(i))
            .sum();
        let mut heading = start_heading;
        let mut turn = 0.0;
        for i in 0..n.saturating_sub(1) {
            let (h0, h1) = self.stretch_headings(i);
            turn += wrap_angle(h0 - heading).abs();
            if let Some(arc) = self.arc_of(i) {
                turn += arc.sweep(self.points[i], self.points[i + 1]);
            }
            heading = h1;
        }
        if let Some(g) = goal_heading {
            turn += wrap_angle(g - heading).abs();
        }
        self.turn = turn;
        self.cost = self.length + turn_weight * turn;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn turn_of_an_l_shape() {
        let pts = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 0.0 + 1e-12), // dropped: closer than EPS
            Point2::new(1.0, 2.0),
        ];
        let p = Path::from_points(pts, PI, Some(0.0), 0.5);
        assert_eq!(p.points.len(), 3);
        assert!((p.length - 3.0).abs() < 1e-12);
        // π (turn around) + π/2 (left) + π/2 (back to heading 0).
        assert!((p.turn - 2.0 * PI).abs() < 1e-12);
        assert!((p.cost - (3.0 + PI)).abs() < 1e-12);
        assert_eq!(p.final_heading(), Some(PI / 2.0));
    }

    #[test]
    fn a_half_circle_detour_measures_along_the_arc() {
        // East 1 m, half a circle of radius 1 counter-clockwise round (2, 1)
        // from (2, 0) to (2, 2)... as the two tangent points (1, 0)→(2, 0)
        // segment, then the arc, then west 1 m.
        let pts = [
            Point2::new(1.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 2.0),
            Point2::new(1.0, 2.0),
        ];
        let arc = PathArc {
            from: 1,
            center: Point2::new(2.0, 1.0),
            radius: 1.0,
            ccw: true,
        };
        let mut p = Path::default();
        p.set_pieces(&pts, &[arc], 0.0, Some(0.0), 0.5);
        assert!((p.length - (2.0 + PI)).abs() < 1e-12);
        // The arc turns π; arriving westwards, the goal heading 0 adds π.
        assert!((p.turn - 2.0 * PI).abs() < 1e-12);
        assert!((p.cost - (2.0 + PI + PI)).abs() < 1e-12);
        // Halfway along the arc: the point (3, 1), heading north.
        let q = p.point_at(1.0 + PI / 2.0);
        assert!((q - Point2::new(3.0, 1.0)).norm() < 1e-12, "{q:?}");
        assert!((p.heading_at(1.0 + PI / 2.0).unwrap() - PI / 2.0).abs() < 1e-12);
        assert!((p.final_heading().unwrap().abs() - PI).abs() < 1e-12);
        assert_eq!(p.point_at(100.0), Point2::new(1.0, 2.0));
        // Samples 1 cm apart stay 1 cm apart along the arc (chord ≤ step).
        let s = p.sample(0.01);
        assert_eq!(s.len(), ((2.0 + PI) / 0.01).ceil() as usize + 1);
        assert!(s.windows(2).all(|w| (w[1] - w[0]).norm() <= 0.01 + 1e-12));
        // A clockwise arc the other way round sweeps 2π − π = π as well.
        let cw = PathArc { ccw: false, ..arc };
        assert!((cw.sweep(pts[1], pts[2]) - PI).abs() < 1e-12);
        assert!((cw.sweep(pts[1], Point2::new(3.0, 1.0)) - 1.5 * PI).abs() < 1e-12);
    }

    #[test]
    fn single_point_turns_to_goal_heading() {
        let p = Path::from_points([Point2::new(1.0, 1.0)], 0.5, Some(-0.5), 1.0);
        assert_eq!(p.length, 0.0);
        assert!((p.turn - 1.0).abs() < 1e-15);
        assert_eq!(
            Path::from_points([Point2::origin()], 0.5, None, 1.0).turn,
            0.0
        );
    }

    #[test]
    fn pose_wraps_and_validates() {
        let p = Pose::new(1.0, 2.0, 3.0 * PI).unwrap();
        assert!((p.theta - PI).abs() < 1e-12);
        assert!(matches!(
            Pose::new(0.0, f64::NAN, 0.0),
            Err(GeometryError::NotFinite { field: "y", .. })
        ));
    }
}
