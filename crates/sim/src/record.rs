//! A ready-made [`Observer`] that keeps what pictures need.

use crate::{Observer, TickRecord};
use sidestep_geometry::Point2;

/// An opponent seen in a frame: centre and radius, `None` while absent.
pub type OpponentFrame = Option<(Point2<f64>, f64)>;

/// Records the robot's trace, the opponents' traces, a plan every
/// `plan_every` ticks, and per-tick tracking error, slack and compute time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recorder {
    /// Keep one plan in this many ticks (0: none).
    pub plan_every: usize,
    /// Time of each tick (s).
    pub t: Vec<f64>,
    /// True state per tick.
    pub states: Vec<[f64; 3]>,
    /// Opponent positions per tick (present or not: `None` when absent).
    pub opponents: Vec<Vec<OpponentFrame>>,
    /// Kept plans with their tick time.
    pub plans: Vec<(f64, Vec<Point2<f64>>)>,
    /// Distance from the reference's current point (m).
    pub tracking_error: Vec<f64>,
    /// Largest slack per tick.
    pub slack: Vec<f64>,
    /// Plan + solve time per tick (µs).
    pub compute_us: Vec<f64>,
    /// Whether the fallback was used per tick.
    pub fallback: Vec<bool>,
}

impl Recorder {
    /// A recorder keeping a plan every `plan_every` ticks.
    #[must_use]
    pub fn new(plan_every: usize) -> Self {
        Self {
            plan_every,
            ..Self::default()
        }
    }
}

impl Observer for Recorder {
    fn tick(&mut self, r: &TickRecord<'_>) {
        let n = self.t.len();
        self.t.push(r.t);
        self.states.push(*r.state);
        self.opponents.push(
            r.opponents
                .iter()
                .map(|o| o.present(r.t).then_some((o.position, o.radius)))
                .collect(),
        );
        if self.plan_every > 0 && n % self.plan_every == 0 {
            self.plans.push((r.t, r.plan.points.clone()));
        }
        let p = r.reference.x.first().copied().unwrap_or(*r.state);
        self.tracking_error
            .push(((r.state[0] - p[0]).powi(2) + (r.state[1] - p[1]).powi(2)).sqrt());
        self.slack.push(r.slack);
        self.compute_us
            .push((r.plan_time + r.solve_time).as_secs_f64() * 1e6);
        self.fallback.push(r.fallback);
    }
}
