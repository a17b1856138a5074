//! The timed reference trajectory of SPEC §3.

use sidestep_geometry::{Path, Point2, segment_heading};
use std::f64::consts::PI;

/// A reference over a horizon: states `X_r,0..N` and inputs `u_r,0..N−1`
/// (row-major, `input_dim` per step).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reference {
    /// `N + 1` states `(x, y, θ)`.
    pub x: Vec<[f64; 3]>,
    /// `N · input_dim` inputs, step-major.
    pub u: Vec<f64>,
    /// Inputs per step.
    pub input_dim: usize,
}

impl Reference {
    /// Copies `other` into this reference, reusing its buffers.
    pub fn copy_from(&mut self, other: &Reference) {
        self.x.clear();
        self.x.extend_from_slice(&other.x);
        self.u.clear();
        self.u.extend_from_slice(&other.u);
        self.input_dim = other.input_dim;
    }

    /// Horizon `N`.
    #[must_use]
    pub fn horizon(&self) -> usize {
        self.x.len().saturating_sub(1)
    }

    /// Input of step `k`.
    #[must_use]
    pub fn u_at(&self, k: usize) -> &[f64] {
        &self.u[k * self.input_dim..(k + 1) * self.input_dim]
    }

    /// Shifts θ_r,0 by a multiple of 2π to lie within π of `theta`, and each
    /// later θ_r,k within π of θ_r,k−1 (SPEC §3).
    pub fn unwrap_headings(&mut self, theta: f64) {
        let mut prev = theta;
        for s in &mut self.x {
            s[2] = nearest_branch(s[2], prev);
            prev = s[2];
        }
    }

    /// The reference of SPEC §3 along `path`, sampled as `sampling` says,
    /// from the path's start, with headings unwrapped against the robot's
    /// `theta`. The forward input (the first) is `v_nom` while moving; the
    /// others are 0. At the end it holds the goal with the last segment's
    /// heading (`goal_heading` when given) and zero input. A single-point
    /// path holds the point with `goal_heading` or `theta`.
    #[must_use]
    pub fn along_path(
        path: &Path,
        goal_heading: Option<f64>,
        theta: f64,
        sampling: &Sampling,
    ) -> Self {
        let mut r = Self::default();
        r.fill_along_path(path, goal_heading, theta, sampling, 0.0);
        r
    }

    /// As [`Reference::along_path`] from `elapsed` seconds along the path
    /// (`t_k = elapsed + k·dt`: a loop that keeps one plan passes the time
    /// since it was made), reusing this reference's buffers.
    pub fn fill_along_path(
        &mut self,
        path: &Path,
        goal_heading: Option<f64>,
        theta: f64,
        sampling: &Sampling,
        elapsed: f64,
    ) {
        let Sampling {
            v_nom,
            dt,
            horizon,
            input_dim,
        } = *sampling;
        self.x.clear();
        self.u.clear();
        self.input_dim = input_dim;
        let pts = &path.points;
        let goal = pts.last().copied().unwrap_or_else(Point2::origin);
        let end_heading = goal_heading
            .or_else(|| path.final_heading())
            .unwrap_or(theta);
        let mut seg = 0;
        let mut seg_start_t = 0.0;
        for k in 0..=horizon {
            let t = elapsed + k as f64 * dt;
            // Advance to the segment containing t (at a vertex: the one starting there).
            while seg + 1 < pts.len() {
                let len = path.stretch_length(seg) / v_nom;
                if t < seg_start_t + len {
                    break;
                }
                seg_start_t += len;
                seg += 1;
            }
            let moving = seg + 1 < pts.len();
            if moving {
                let (a, b) = (pts[seg], pts[seg + 1]);
                if let Some(arc) = path.arc_of(seg) {
                    // Along an arc (SPEC §2.6): the point `v·t` on, the
                    // tangent heading.
                    let p = arc.advance(a, (t - seg_start_t) * v_nom / arc.radius);
                    self.x.push([p.x, p.y, arc.heading_at(p)]);
                } else {
                    let frac = (t - seg_start_t) * v_nom / (b - a).norm();
                    let p = a + (b - a) * frac;
                    self.x.push([p.x, p.y, segment_heading(a, b)]);
                }
            } else {
                self.x.push([goal.x, goal.y, end_heading]);
            }
            if k < horizon {
                self.u
                    .extend((0..input_dim).map(|i| if i == 0 && moving { v_nom } else { 0.0 }));
            }
        }
        self.unwrap_headings(theta);
    }
}

/// How a reference samples its path (SPEC §3): speed, sample time, steps
/// and the robot's input dimension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    /// Nominal speed along the path (m/s).
    pub v_nom: f64,
    /// Sample time (s).
    pub dt: f64,
    /// Steps N (N + 1 states).
    pub horizon: usize,
    /// Inputs per step.
    pub input_dim: usize,
}

/// `a + 2πm` closest to `reference` (within π of it).
#[must_use]
pub fn nearest_branch(a: f64, reference: f64) -> f64 {
    a - 2.0 * PI * ((a - reference) / (2.0 * PI)).round()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_then_hold() {
        let path = Path::from_points(
            [Point2::new(0.0, 0.0), Point2::new(1.0, 0.0)],
            0.0,
            None,
            0.0,
        );
        let r = Reference::along_path(
            &path,
            None,
            0.0,
            &Sampling {
                v_nom: 1.0,
                dt: 0.25,
                horizon: 6,
                input_dim: 3,
            },
        );
        assert_eq!(r.x.len(), 7);
        assert_eq!(r.x[2], [0.5, 0.0, 0.0]);
        // t = 1.0 is the end: hold the goal with zero input from there on.
        assert_eq!(r.x[4], [1.0, 0.0, 0.0]);
        assert_eq!(r.u_at(3), &[1.0, 0.0, 0.0]);
        assert_eq!(r.u_at(4), &[0.0, 0.0, 0.0]);
    }

    #[test]
    fn corner_takes_the_next_segment_and_headings_unwrap() {
        // An L: 1 m east then 1 m north; at t = 1.0 the vertex takes the north segment.
        let path = Path::from_points(
            [
                Point2::new(0.0, 0.0),
                Point2::new(1.0, 0.0),
                Point2::new(1.0, 1.0),
            ],
            0.0,
            None,
            0.0,
        );
        let r = Reference::along_path(
            &path,
            Some(PI),
            2.5 * PI,
            &Sampling {
                v_nom: 1.0,
                dt: 0.5,
                horizon: 6,
                input_dim: 2,
            },
        );
        // Robot heading 2.5π: the first reference heading 0 becomes 2π.
        assert!((r.x[0][2] - 2.0 * PI).abs() < 1e-12);
        assert!((r.x[2][2] - 2.5 * PI).abs() < 1e-12);
        assert_eq!((r.x[3][0], r.x[3][1]), (1.0, 0.5));
        // End: goal heading π, unwrapped next to 2.5π → 3π.
        assert!((r.x[6][2] - 3.0 * PI).abs() < 1e-12);
        assert_eq!(r.u_at(5), &[0.0, 0.0]);
    }

    #[test]
    fn along_an_arc_at_nominal_speed_with_the_tangent_heading() {
        // A quarter circle of radius 2 counter-clockwise about the origin,
        // from (2, 0) to (0, 2): at v = 1 it takes π s.
        let mut path = Path::default();
        let arc = sidestep_geometry::PathArc {
            from: 0,
            center: Point2::origin(),
            radius: 2.0,
            ccw: true,
        };
        path.set_pieces(
            &[Point2::new(2.0, 0.0), Point2::new(0.0, 2.0)],
            &[arc],
            PI / 2.0,
            None,
            0.0,
        );
        let r = Reference::along_path(
            &path,
            None,
            PI / 2.0,
            &Sampling {
                v_nom: 1.0,
                dt: 0.5,
                horizon: 8,
                input_dim: 3,
            },
        );
        for k in 0..=6 {
            // t = 0.5 k, angle t / 2 on the circle, heading angle + π/2.
            let phi = 0.25 * k as f64;
            assert!((r.x[k][0] - 2.0 * phi.cos()).abs() < 1e-12, "{k}");
            assert!((r.x[k][1] - 2.0 * phi.sin()).abs() < 1e-12, "{k}");
            assert!((r.x[k][2] - (phi + PI / 2.0)).abs() < 1e-12, "{k}");
            assert_eq!(r.u_at(k)[0], 1.0);
        }
        // t = 3.5 > π: hold the goal with the arc's final heading, π.
        assert!((r.x[7][0]).abs() < 1e-12 && (r.x[7][1] - 2.0).abs() < 1e-12);
        assert!((r.x[7][2] - PI).abs() < 1e-12);
        assert_eq!(r.u_at(7), &[0.0, 0.0, 0.0]);
    }

    #[test]
    fn single_point_holds() {
        let path = Path::from_points([Point2::new(2.0, 1.0)], 0.3, None, 0.0);
        let r = Reference::along_path(
            &path,
            None,
            0.3,
            &Sampling {
                v_nom: 1.0,
                dt: 0.25,
                horizon: 3,
                input_dim: 3,
            },
        );
        assert!(r.x.iter().all(|s| *s == [2.0, 1.0, 0.3]));
        assert!(r.u.iter().all(|&u| u == 0.0));
    }

    #[test]
    fn elapsed_time_starts_the_reference_further_along() {
        // A 4 m straight path at 1 m/s: 1.5 s in, the reference starts at
        // x = 1.5 and reaches the goal after 2.5 s more.
        let path = Path::from_points(
            [Point2::new(0.0, 0.0), Point2::new(4.0, 0.0)],
            0.0,
            None,
            0.0,
        );
        let sampling = Sampling {
            v_nom: 1.0,
            dt: 0.5,
            horizon: 6,
            input_dim: 3,
        };
        let mut r = Reference::default();
        r.fill_along_path(&path, None, 0.0, &sampling, 1.5);
        let xs: Vec<f64> = r.x.iter().map(|s| s[0]).collect();
        assert_eq!(xs, vec![1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.0]);
        assert_eq!(r.u_at(4), &[1.0, 0.0, 0.0]);
        assert_eq!(r.u_at(5), &[0.0, 0.0, 0.0]);
        // Elapsed 0 is along_path.
        r.fill_along_path(&path, None, 0.0, &sampling, 0.0);
        assert_eq!(r, Reference::along_path(&path, None, 0.0, &sampling));
    }
}
