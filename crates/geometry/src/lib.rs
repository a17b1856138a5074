//! Shared geometry vocabulary of sidestep (SPEC §1).
//!
//! Obstacles are discs ([`Obstacle`]) with an optional constant velocity. The
//! planners and the MPC see them *inflated* by the robot radius, and the
//! planners replace each inflated disc by the regular polygon that
//! circumscribes it ([`RegularPolygon`]). Every classification (covered,
//! visible, touching) uses one tolerance, [`EPS`]: a point within `EPS` of a
//! boundary is on it. All polygon queries exploit the regular shape and run in
//! O(1), independent of the number of sides.
//!
//! ```
//! use sidestep_geometry::{Obstacle, RegularPolygon, Point2};
//!
//! // A disc of radius 0.4 at the origin, inflated by a 0.3 m robot, as a square.
//! let disc = Obstacle::new(Point2::new(0.0, 0.0), 0.4)?;
//! let square = RegularPolygon::circumscribing(&disc, 0.3, 4)?;
//! assert!((square.apothem() - 0.7).abs() < 1e-12);
//! // Vertex 0 lies at angle 0, so the square is a diamond |x| + |y| < 0.7·√2.
//! assert!(square.covers(Point2::new(0.4, 0.4)));
//! assert!(!square.covers(square.vertex(0))); // a vertex is free of its own polygon
//! // Running along an edge is free; crossing the middle is not.
//! assert!(!square.blocks(square.vertex(0), square.vertex(1)));
//! assert!(square.blocks(Point2::new(-2.0, 0.0), Point2::new(2.0, 0.0)));
//! # Ok::<(), sidestep_geometry::GeometryError>(())
//! ```
#![deny(missing_docs)]

mod parry;
mod path;
mod polygon;
mod zone;

pub use nalgebra::{Point2, Vector2};
/// The parry2d crate this crate's conversions speak (see the `From` and
/// `TryFrom` impls on [`Obstacle`] and [`Zone`]).
pub use parry2d_f64;
pub use path::{Path, PathArc, Pose, path_turn, segment_heading};
pub use polygon::{RegularPolygon, SideTable, tangent_at, unit_normal, unit_vertex};
pub use zone::{Zone, ZoneError};

use std::f64::consts::PI;

/// The one geometric tolerance of SPEC §1, in metres: a point within `EPS` of
/// a boundary is on it, and nodes closer than `EPS` are one node.
pub const EPS: f64 = 1e-9;

/// Largest number of polygon sides accepted (SPEC §6).
pub const MAX_SIDES: usize = 4096;

/// Errors of the geometry constructors. Each names the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// A coordinate, radius, velocity or angle is NaN or infinite.
    #[error("{field} must be finite, got {value}")]
    NotFinite {
        /// The field that holds the bad value.
        field: &'static str,
        /// The bad value.
        value: f64,
    },
    /// A radius is negative, or an inflated radius is not positive.
    #[error("{field} must be {requirement}, got {value}")]
    BadRadius {
        /// The field that holds the bad value.
        field: &'static str,
        /// What the value must satisfy.
        requirement: &'static str,
        /// The bad value.
        value: f64,
    },
    /// A polygon has fewer than 3 or more than [`MAX_SIDES`] sides.
    #[error("sides must be between 3 and {MAX_SIDES}, got {0}")]
    BadSides(usize),
    /// A rectangle with no area (its minimum not below its maximum).
    #[error("the rectangle is empty: its minimum must be below its maximum in x and y")]
    EmptyRect,
}

/// Checks that `value` is finite, naming `field` otherwise.
///
/// # Errors
/// [`GeometryError::NotFinite`] when `value` is NaN or infinite.
pub fn finite(field: &'static str, value: f64) -> Result<f64, GeometryError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(GeometryError::NotFinite { field, value })
    }
}

/// Wraps an angle to (-π, π].
#[must_use]
pub fn wrap_angle(a: f64) -> f64 {
    // Fast paths for the common case, a difference of two wrapped angles;
    // within (−3π, 3π) one exact subtraction (Sterbenz) gives the same value
    // as the remainder below (up to the sign of a zero).
    if a > -PI && a <= PI {
        return a;
    }
    if a > PI && a < 3.0 * PI {
        let w = a - 2.0 * PI;
        return if w > -PI { w } else { w + 2.0 * PI };
    }
    if a <= -PI && a > -3.0 * PI {
        let w = a + 2.0 * PI;
        return if w <= PI { w } else { w - 2.0 * PI };
    }
    let mut w = a % (2.0 * PI);
    if w > PI {
        w -= 2.0 * PI;
    } else if w <= -PI {
        w += 2.0 * PI;
    }
    w
}

/// A disc obstacle: centre, radius (not yet inflated) and a constant velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    center: Point2<f64>,
    radius: f64,
    velocity: Vector2<f64>,
}

impl Obstacle {
    /// A static disc.
    ///
    /// # Errors
    /// [`GeometryError::NotFinite`] for a NaN or infinite coordinate or radius,
    /// [`GeometryError::BadRadius`] for a negative radius.
    pub fn new(center: Point2<f64>, radius: f64) -> Result<Self, GeometryError> {
        finite("obstacle.x", center.x)?;
        finite("obstacle.y", center.y)?;
        finite("obstacle.radius", radius)?;
        if radius < 0.0 {
            return Err(GeometryError::BadRadius {
                field: "obstacle.radius",
                requirement: ">= 0",
                value: radius,
            });
        }
        Ok(Self {
            center,
            radius,
            velocity: Vector2::zeros(),
        })
    }

    /// The same disc moving at constant `velocity` (m/s).
    ///
    /// # Errors
    /// [`GeometryError::NotFinite`] for a NaN or infinite component.
    pub fn with_velocity(mut self, velocity: Vector2<f64>) -> Result<Self, GeometryError> {
        finite("obstacle.vx", velocity.x)?;
        finite("obstacle.vy", velocity.y)?;
        self.velocity = velocity;
        Ok(self)
    }

    /// Centre at time 0.
    #[must_use]
    pub fn center(&self) -> Point2<f64> {
        self.center
    }

    /// Radius, not inflated.
    #[must_use]
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Constant velocity (zero for a static obstacle).
    #[must_use]
    pub fn velocity(&self) -> Vector2<f64> {
        self.velocity
    }

    /// Centre predicted at time `t` (s) at constant velocity.
    #[must_use]
    pub fn center_at(&self, t: f64) -> Point2<f64> {
        self.center + self.velocity * t
    }

    /// The same obstacle moved to `center` (velocity and radius kept).
    ///
    /// # Errors
    /// [`GeometryError::NotFinite`] for a NaN or infinite coordinate.
    pub fn moved_to(mut self, center: Point2<f64>) -> Result<Self, GeometryError> {
        finite("obstacle.x", center.x)?;
        finite("obstacle.y", center.y)?;
        self.center = center;
        Ok(self)
    }

    /// Inflated radius `ρ = r + robot_radius`.
    ///
    /// # Errors
    /// [`GeometryError::BadRadius`] when the inflated radius is not positive,
    /// [`GeometryError::NotFinite`] for a NaN or infinite robot radius.
    pub fn inflated_radius(&self, robot_radius: f64) -> Result<f64, GeometryError> {
        finite("robot.radius", robot_radius)?;
        let rho = self.radius + robot_radius;
        if rho > 0.0 {
            Ok(rho)
        } else {
            Err(GeometryError::BadRadius {
                field: "obstacle.radius + robot.radius",
                requirement: "> 0",
                value: rho,
            })
        }
    }
}

/// An axis-aligned rectangle: the playable area `F` of SPEC §2.5 (the field
/// shrunk by the robot's radius and the margin), which the robot's centre
/// must not leave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    min: Point2<f64>,
    max: Point2<f64>,
}

impl Rect {
    /// The rectangle `[min.x, max.x] × [min.y, max.y]`.
    ///
    /// # Errors
    /// [`GeometryError::NotFinite`] for a NaN or infinite corner,
    /// [`GeometryError::EmptyRect`] unless `min < max` in both coordinates.
    pub fn new(min: Point2<f64>, max: Point2<f64>) -> Result<Self, GeometryError> {
        for (field, value) in [
            ("min.x", min.x),
            ("min.y", min.y),
            ("max.x", max.x),
            ("max.y", max.y),
        ] {
            if !value.is_finite() {
                return Err(GeometryError::NotFinite { field, value });
            }
        }
        if !(min.x < max.x && min.y < max.y) {
            return Err(GeometryError::EmptyRect);
        }
        Ok(Self { min, max })
    }

    /// Lower-left corner.
    #[must_use]
    pub fn min(&self) -> Point2<f64> {
        self.min
    }

    /// Upper-right corner.
    #[must_use]
    pub fn max(&self) -> Point2<f64> {
        self.max
    }

    /// This rectangle shrunk by `by` on every side (grown when negative).
    ///
    /// # Errors
    /// [`GeometryError::EmptyRect`] when nothing (or no area) is left.
    pub fn shrunk(&self, by: f64) -> Result<Self, GeometryError> {
        let d = Vector2::new(by, by);
        Self::new(self.min + d, self.max - d)
    }

    /// Whether `p` lies in the closed rectangle, up to [`EPS`] (SPEC §2.5: a
    /// node outside by more than EPS is not a node).
    #[must_use]
    pub fn contains(&self, p: Point2<f64>) -> bool {
        p.x >= self.min.x - EPS
            && p.x <= self.max.x + EPS
            && p.y >= self.min.y - EPS
            && p.y <= self.max.y + EPS
    }

    /// The four corners, counter-clockwise from the lower left.
    #[must_use]
    pub fn corners(&self) -> [Point2<f64>; 4] {
        [
            self.min,
            Point2::new(self.max.x, self.min.y),
            self.max,
            Point2::new(self.min.x, self.max.y),
        ]
    }
}

/// The side of `v` seen from `s` relative to the line from `s` towards
/// `center`: `1` left, `-1` right, `0` within a relative [`EPS`] of it.
/// The planners' hysteresis and the simulator's flip count use this one
/// rule ("passes the obstacle on the other side").
#[must_use]
pub fn side_of(center: Point2<f64>, s: Point2<f64>, v: Point2<f64>) -> f64 {
    let x = (center - s).perp(&(v - s));
    if x.abs() <= EPS * (center - s).norm() * (v - s).norm() {
        0.0
    } else {
        x.signum()
    }
}

/// Signed area test: positive when `c` is left of the directed line `a → b`,
/// scaled to a distance (metres) so that it compares directly with [`EPS`].
/// Returns 0 when `a` and `b` coincide.
#[must_use]
pub fn side_distance(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>) -> f64 {
    let d = b - a;
    let len = d.norm();
    if len < EPS {
        return 0.0;
    }
    d.perp(&(c - a)) / len
}

/// Orientation of `c` relative to the directed line `a → b` with the [`EPS`]
/// tolerance: `1` left, `-1` right, `0` within `EPS` of the line.
#[must_use]
pub fn orientation(a: Point2<f64>, b: Point2<f64>, c: Point2<f64>) -> i8 {
    let s = side_distance(a, b, c);
    if s > EPS {
        1
    } else if s < -EPS {
        -1
    } else {
        0
    }
}

/// Euclidean distance from `p` to the closed segment `a b`.
#[must_use]
pub fn distance_to_segment(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    let d = b - a;
    let l2 = d.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).norm()
}

/// Euclidean distance from `p` to the polyline through `points` (to the
/// point itself for one point, 0 for none): a robot's cross-track error.
#[must_use]
pub fn distance_to_polyline(p: Point2<f64>, points: &[Point2<f64>]) -> f64 {
    match points {
        [] => 0.0,
        [a] => (p - a).norm(),
        _ => points
            .windows(2)
            .map(|w| distance_to_segment(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrap_angle(7.0) - (7.0 - 2.0 * PI)).abs() < 1e-15);
        assert_eq!(wrap_angle(0.0), 0.0);
    }

    /// The remainder formula the fast paths of `wrap_angle` must match.
    fn wrap_by_remainder(a: f64) -> f64 {
        let mut w = a % (2.0 * PI);
        if w > PI {
            w -= 2.0 * PI;
        } else if w <= -PI {
            w += 2.0 * PI;
        }
        w
    }

    proptest::proptest! {
        #[test]
        fn wrap_fast_paths_match_the_remainder(a in -40.0f64..40.0) {
            proptest::prop_assert_eq!(wrap_angle(a), wrap_by_remainder(a));
        }
    }

    #[test]
    fn wrap_edges_match_the_remainder() {
        for k in -6..=6 {
            for d in [-1e-12, 0.0, 1e-12] {
                let a = f64::from(k) * PI + d;
                // `==`: −2π gives +0 here and −0 by the remainder.
                assert_eq!(wrap_angle(a), wrap_by_remainder(a), "{a}");
            }
        }
    }

    #[test]
    fn obstacle_validation_names_fields() {
        let nan = Obstacle::new(Point2::new(f64::NAN, 0.0), 1.0).unwrap_err();
        assert!(matches!(
            nan,
            GeometryError::NotFinite {
                field: "obstacle.x",
                ..
            }
        ));
        assert!(nan.to_string().starts_with("obstacle.x"));
        let neg = Obstacle::new(Point2::origin(), -0.1).unwrap_err();
        assert!(matches!(
            neg,
            GeometryError::BadRadius {
                field: "obstacle.radius",
                ..
            }
        ));
        let inf = Obstacle::new(Point2::origin(), 0.1)
            .unwrap()
            .with_velocity(Vector2::new(0.0, f64::INFINITY))
            .unwrap_err();
        assert!(matches!(
            inf,
            GeometryError::NotFinite {
                field: "obstacle.vy",
                ..
            }
        ));
        let zero = Obstacle::new(Point2::origin(), 0.0).unwrap();
        assert!(zero.inflated_radius(0.0).is_err());
        assert_eq!(zero.inflated_radius(0.3).unwrap(), 0.3);
    }

    #[test]
    fn orientation_and_distance() {
        let a = Point2::new(0.0, 0.0);
        let b = Point2::new(2.0, 0.0);
        assert_eq!(orientation(a, b, Point2::new(1.0, 1.0)), 1);
        assert_eq!(orientation(a, b, Point2::new(1.0, -1.0)), -1);
        assert_eq!(orientation(a, b, Point2::new(5.0, 1e-12)), 0);
        assert!((distance_to_segment(Point2::new(3.0, 4.0), a, b) - 17f64.sqrt()).abs() < 1e-12);
        assert!((distance_to_segment(Point2::new(1.0, 4.0), a, b) - 4.0).abs() < 1e-12);
        let l = [
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 2.0),
        ];
        assert_eq!(distance_to_polyline(Point2::new(1.0, 0.5), &l), 0.5);
        assert_eq!(distance_to_polyline(Point2::new(3.0, 1.0), &l), 1.0);
        assert_eq!(distance_to_polyline(Point2::new(-3.0, 4.0), &l), 5.0);
        assert_eq!(distance_to_polyline(Point2::new(-3.0, 4.0), &l[..1]), 5.0);
        assert_eq!(distance_to_polyline(Point2::new(1.0, 1.0), &[]), 0.0);
    }
}
