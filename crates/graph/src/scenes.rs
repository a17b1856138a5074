//! Seeded scene generators shared by the tests and the benches.
//!
//! The generator is SplitMix64, so a seed gives the same scene on every
//! platform. Scenes live on the 14 m × 9 m field with the start on the left
//! and the goal on the right.
//!
//! ```
//! use sidestep_graph::scenes::{Layout, scene};
//! let (obstacles, query) = scene(Layout::Paper, 8, 42);
//! assert_eq!(obstacles.len(), 8);
//! assert_eq!(scene(Layout::Paper, 8, 42), (obstacles, query));
//! ```

use crate::Query;
use sidestep_geometry::{Obstacle, Point2, Pose, Rect, Zone};

/// SplitMix64: a tiny, well-mixed, seedable generator.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// How obstacles are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// The paper's grid: half the obstacles across the start–goal line, the
    /// rest anywhere on the field; radii 0.2–0.6 m.
    Paper,
    /// Uniform over the field.
    Random,
    /// Adversarial: packed in a corridor along the start–goal line, so that
    /// the active region takes almost all of them.
    Corridor,
}

/// A seeded scene with `n` obstacles: the obstacles and the query.
#[must_use]
pub fn scene(layout: Layout, n: usize, seed: u64) -> (Vec<Obstacle>, Query) {
    let mut rng = SplitMix64::new(seed ^ (n as u64).wrapping_mul(0x2545_F491_4F6C_DD1D));
    let s = Point2::new(rng.uniform(-6.5, -5.5), rng.uniform(-3.5, 3.5));
    let g = Point2::new(rng.uniform(5.5, 6.5), rng.uniform(-3.5, 3.5));
    let theta = rng.uniform(-0.8, 0.8);
    let obstacles = (0..n)
        .map(|i| {
            let r = rng.uniform(0.2, 0.6);
            let c = match layout {
                Layout::Paper if i % 2 == 0 => {
                    let t = rng.uniform(0.15, 0.85);
                    s + (g - s) * t + nalgebra::Vector2::new(0.0, rng.uniform(-0.8, 0.8))
                }
                Layout::Paper | Layout::Random => {
                    Point2::new(rng.uniform(-5.0, 5.0), rng.uniform(-4.0, 4.0))
                }
                Layout::Corridor => {
                    let t = (i as f64 + rng.uniform(0.2, 0.8)) / n as f64;
                    let across = rng.uniform(-1.2, 1.2);
                    s + (g - s) * (0.1 + 0.8 * t) + nalgebra::Vector2::new(0.0, across)
                }
            };
            Obstacle::new(c, r).expect("finite centre and positive radius by construction")
        })
        .collect();
    let start = Pose { position: s, theta };
    let query = Query {
        start,
        goal: g,
        goal_heading: None,
        area: None,
    };
    (obstacles, query)
}

/// The playable area the benches give a scene (SPEC §2.5): the field
/// `[-6.7, 6.7] × [-4.2, 4.2]`, which holds every start and goal.
#[must_use]
pub fn area() -> Rect {
    Rect::new(Point2::new(-6.7, -4.2), Point2::new(6.7, 4.2)).expect("a valid rectangle")
}

/// Four no-go zones over the corners of [`area`]: 1 m squares reaching
/// 0.5 m into it and 0.5 m past its border, as zones drawn on a field's
/// lines reach past the playable area (the field shrunk by the robot's
/// radius and margin), so one vertex of each is a node. `inset` moves them
/// in along both axes: at `inset = 1` all four vertices of each are nodes.
#[must_use]
pub fn corner_zones(inset: f64) -> [Zone; 4] {
    [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)].map(|(sx, sy)| {
        let v = [(6.2, 3.7), (7.2, 3.7), (7.2, 4.7), (6.2, 4.7)]
            .map(|(x, y)| Point2::new(sx * (x - inset), sy * (y - inset)));
        Zone::new(&v).expect("a square is a valid zone")
    })
}
