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

/// A planned path: points from the start to the goal position, its Euclidean
/// `length`, its `turn` (SPEC §2) and the planner's `cost`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Path {
    /// The polyline, start first, goal last; consecutive points are distinct.
    pub points: Vec<Point2<f64>>,
    /// Euclidean length (m).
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
        for p in points {
            if self.points.last().is_none_or(|q| (p - q).norm() >= EPS) {
                self.points.push(p);
            }
        }
        self.length = self.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        self.turn = path_turn(&self.points, start_heading, goal_heading);
        self.cost = self.length + turn_weight * self.turn;
    }

    /// Heading of the last segment, or `None` for a single point.
    #[must_use]
    pub fn final_heading(&self) -> Option<f64> {
        let n = self.points.len();
        (n >= 2).then(|| segment_heading(self.points[n - 2], self.points[n - 1]))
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
