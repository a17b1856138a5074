//! A ready-made [`Observer`] that keeps what pictures need.

use crate::{Observer, TickRecord};
use sidestep_geometry::{Point2, distance_to_segment};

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
    /// Cross-track error: distance of the true position from the plan the
    /// robot was following (the previous tick's; m).
    pub tracking_error: Vec<f64>,
    /// Largest slack per tick.
    pub slack: Vec<f64>,
    /// Plan + solve time per tick (µs).
    pub compute_us: Vec<f64>,
    /// Whether the fallback was used per tick.
    pub fallback: Vec<bool>,
    /// The last tick's plan.
    previous_plan: Vec<Point2<f64>>,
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
        let p = Point2::new(r.state[0], r.state[1]);
        self.tracking_error
            .push(distance_to_polyline(p, &self.previous_plan));
        self.previous_plan.clear();
        self.previous_plan.extend_from_slice(&r.plan.points);
        self.slack.push(r.slack);
        self.compute_us
            .push((r.plan_time + r.solve_time).as_secs_f64() * 1e6);
        self.fallback.push(r.fallback);
    }
}

/// Distance from `p` to the polyline `points` (0 for an empty one).
fn distance_to_polyline(p: Point2<f64>, points: &[Point2<f64>]) -> f64 {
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
    fn distance_to_a_polyline_by_hand() {
        let l = [
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 2.0),
        ];
        assert_eq!(distance_to_polyline(Point2::new(1.0, 0.5), &l), 0.5);
        assert_eq!(distance_to_polyline(Point2::new(3.0, 1.0), &l), 1.0);
        assert_eq!(distance_to_polyline(Point2::new(-3.0, 4.0), &l), 5.0);
        assert_eq!(distance_to_polyline(Point2::new(1.0, 1.0), &[]), 0.0);
    }
}
