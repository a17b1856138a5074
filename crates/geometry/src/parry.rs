//! Conversions from and to [`parry2d_f64`] shapes, for teams that already
//! hold their world in parry: a [`Ball`] at a position is an [`Obstacle`],
//! a [`ConvexPolygon`] is a [`Zone`] (validated as every zone is), and back.
//!
//! The planners keep their own predicates on the hot paths: they classify
//! with the one tolerance of SPEC §1 (`EPS`) and are faster for these two
//! shapes (the `geometry` bench measures both; numbers in `docs/DESIGN.md`).
//!
//! ```
//! use parry2d_f64::shape::{Ball, ConvexPolygon};
//! use sidestep_geometry::{Obstacle, Point2, Zone};
//!
//! let opponent = Obstacle::try_from((Point2::new(1.0, 2.0), Ball::new(0.3)))?;
//! assert_eq!(opponent.radius(), 0.3);
//! let square = ConvexPolygon::from_convex_polyline(vec![
//!     Point2::new(0.0, 0.0), Point2::new(1.0, 0.0), Point2::new(1.0, 1.0), Point2::new(0.0, 1.0),
//! ]).expect("a square");
//! let zone = Zone::try_from(&square)?;
//! assert!((zone.area() - 1.0).abs() < 1e-15);
//! let back = ConvexPolygon::try_from(&zone)?;
//! assert_eq!(back.points().len(), 4);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::{GeometryError, Obstacle, Point2, Zone, ZoneError};
use parry2d_f64::shape::{Ball, ConvexPolygon};

impl TryFrom<(Point2<f64>, Ball)> for Obstacle {
    type Error = GeometryError;

    /// A static obstacle: the ball at `center` (radius not yet inflated).
    fn try_from((center, ball): (Point2<f64>, Ball)) -> Result<Self, Self::Error> {
        Obstacle::new(center, ball.radius)
    }
}

impl From<&Obstacle> for Ball {
    /// The obstacle's disc (its centre is [`Obstacle::center`]).
    fn from(o: &Obstacle) -> Self {
        Ball::new(o.radius())
    }
}

impl TryFrom<&ConvexPolygon> for Zone {
    type Error = ZoneError;

    /// The polygon's vertices, validated as [`Zone::new`] does.
    fn try_from(p: &ConvexPolygon) -> Result<Self, Self::Error> {
        Zone::new(p.points())
    }
}

impl TryFrom<&Zone> for ConvexPolygon {
    type Error = ZoneError;

    /// The zone as a parry polygon, counter-clockwise, vertex for vertex.
    /// Fails only for an edge too short for parry to take its normal
    /// (shorter than about 1e-15 m).
    fn try_from(z: &Zone) -> Result<Self, Self::Error> {
        ConvexPolygon::from_convex_polyline_unmodified(z.vertices().to_vec())
            .ok_or(ZoneError::Collinear(0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry2d_f64::math::Isometry;
    use parry2d_f64::query::PointQuery;
    use proptest::prelude::*;

    proptest! {
        /// Two independent implementations agree: inside a zone its
        /// `point_gap` is minus parry's distance to the boundary; outside
        /// it is positive and at most parry's distance (edge lines are
        /// nearer than corners), equal when the nearest feature is an edge.
        #[test]
        fn point_gap_agrees_with_parry(
            k in 3usize..8, seed in any::<u64>(), x in -3.0..3.0f64, y in -3.0..3.0f64,
        ) {
            let mut state = seed;
            let mut next = || {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let mut angles: Vec<f64> = (0..k).map(|_| next() * std::f64::consts::TAU).collect();
            angles.sort_by(f64::total_cmp);
            let pts: Vec<Point2<f64>> = angles.iter().map(|a| Point2::new(2.0 * a.cos(), 1.5 * a.sin())).collect();
            let Ok(zone) = Zone::new(&pts) else { return Ok(()) };
            let poly = ConvexPolygon::try_from(&zone).unwrap();
            let back = Zone::try_from(&poly).unwrap();
            prop_assert_eq!(&back, &zone);
            let p = Point2::new(x, y);
            let proj = poly.project_point(&Isometry::identity(), &p, false);
            let dist = (proj.point - p).norm();
            let gap = zone.point_gap(p);
            if proj.is_inside {
                prop_assert!((gap + dist).abs() < 1e-12, "inside: gap {} dist {}", gap, dist);
            } else {
                prop_assert!(gap > -1e-12 && gap <= dist + 1e-12, "outside: gap {} dist {}", gap, dist);
            }
            prop_assert_eq!(zone.covers(p), proj.is_inside && dist > crate::EPS);
        }
    }
}
