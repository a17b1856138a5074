//! A ready-made [`Observer`] that keeps what pictures need.

use crate::{Observer, TickRecord};
use sidestep_geometry::{Obstacle, Path, Point2, Vector2, distance_to_polyline};

/// An opponent seen in a frame: centre and radius, `None` while absent.
pub type OpponentFrame = Option<(Point2<f64>, f64)>;

/// What the stack saw and decided at one tick (kept by a [`Recorder`]
/// every [`Recorder::frame_every`] ticks): for pictures that replay the
/// plan and the MPC's horizon.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frame {
    /// Time (s).
    pub t: f64,
    /// The plan as a polyline (arcs sampled every 10 cm).
    pub plan: Vec<Point2<f64>>,
    /// The MPC's predicted states `X_1..N` (empty after a failed solve).
    pub horizon: Vec<[f64; 3]>,
    /// The obstacles handed to the planner and the MPC: centre, radius.
    pub obstacles: Vec<(Point2<f64>, f64)>,
    /// Their velocities (remembered from the last sighting): the MPC
    /// predicts each at constant velocity, `centre + velocity · k·dt` at its
    /// step k ([`Frame::predicted`]).
    pub velocities: Vec<Vector2<f64>>,
    /// The planner's active set (indices into `obstacles`; `None`: all).
    pub active: Option<Vec<usize>>,
    /// Slack per obstacle (empty after a failed solve).
    pub slacks: Vec<f64>,
}

impl Frame {
    /// Where the MPC predicts obstacle `i` of the frame at its steps
    /// `k = 1..=n`, `dt` apart (constant velocity from the handed centre;
    /// empty for an unknown index).
    #[must_use]
    pub fn predicted(&self, i: usize, n: usize, dt: f64) -> Vec<Point2<f64>> {
        match (self.obstacles.get(i), self.velocities.get(i)) {
            (Some(&(c, _)), Some(&v)) => (1..=n).map(|k| c + v * (k as f64 * dt)).collect(),
            _ => Vec::new(),
        }
    }
}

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
    /// Keep a [`Frame`] every this many ticks (0: none, the default).
    pub frame_every: usize,
    /// Kept frames.
    pub frames: Vec<Frame>,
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

    /// Also keeps a [`Frame`] every `every` ticks (0: none).
    #[must_use]
    pub fn with_frames(self, every: usize) -> Self {
        Self {
            frame_every: every,
            ..self
        }
    }
}

/// `path` as a polyline: its points, or samples every 10 cm along its arcs.
fn polyline(path: &Path) -> Vec<Point2<f64>> {
    if path.arcs.is_empty() {
        path.points.clone()
    } else {
        path.sample(0.1)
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
        if self.frame_every > 0 && n % self.frame_every == 0 {
            self.frames.push(Frame {
                t: r.t,
                plan: polyline(r.plan),
                horizon: r.prediction.to_vec(),
                obstacles: r
                    .obstacles
                    .iter()
                    .map(|o| (o.center(), o.radius()))
                    .collect(),
                velocities: r.obstacles.iter().map(Obstacle::velocity).collect(),
                active: r.active.map(<[usize]>::to_vec),
                slacks: r.slacks.to_vec(),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_hold_the_plan_the_horizon_and_the_slack_of_their_tick() {
        use crate::{Opponent, Perception, Scenario, Stack, run_episode};
        let scenario = Scenario::crossing(vec![
            Opponent::fixed(0.0, 0.1, 0.3),
            Opponent::fixed(2.5, -1.5, 0.3),
        ]);
        let stack = Stack::default();
        let mut rec = Recorder::new(0).with_frames(10);
        let report =
            run_episode(&scenario, &stack, &Perception::perfect(), 3, &mut rec).expect("runs");
        assert!(report.reached);
        let ticks = rec.t.len();
        assert_eq!(rec.frames.len(), ticks.div_ceil(10));
        for (k, f) in rec.frames.iter().enumerate() {
            assert_eq!(f.t, rec.t[10 * k]);
            assert_eq!(f.horizon.len(), stack.mpc.horizon);
            assert_eq!(f.slacks.len(), f.obstacles.len());
            // Perfect perception: the obstacles are the opponents grown by
            // the margin.
            for (c, r) in &f.obstacles {
                assert!(
                    scenario
                        .opponents
                        .iter()
                        .any(|o| (o.position - c).norm() < 1e-12
                            && (o.radius + stack.margin - r).abs() < 1e-12)
                );
            }
            let active = f.active.as_deref().expect("DAVG has an active set");
            assert!(active.iter().all(|&i| i < f.obstacles.len()));
            // The plan starts at the robot and ends at the ball.
            let x = rec.states[10 * k];
            assert!((f.plan[0] - Point2::new(x[0], x[1])).norm() < 1e-9);
            assert_eq!(f.plan.last(), Some(&scenario.goal));
            // The horizon's first state is one MPC step (dt) of travel
            // away, below 2 m/s.
            let h = f.horizon[0];
            assert!((Point2::new(h[0], h[1]) - f.plan[0]).norm() < 2.0 * stack.mpc.dt);
        }
        // The disc at (0, 0.1) lies on the straight line: the first frame
        // plans round it, so it is active.
        assert!(
            rec.frames[0]
                .active
                .as_deref()
                .is_some_and(|a| !a.is_empty())
        );
    }

    #[test]
    fn frames_predict_a_walking_opponent_where_it_will_be() {
        use crate::{Behaviour, Opponent, Perception, Scenario, Stack, run_episode};
        use sidestep_geometry::Vector2;
        // One opponent walking straight down at 0.3 m/s, far from the edges
        // for the first seconds: the MPC's constant-velocity prediction is
        // where it really is k steps later.
        let mut walker = Opponent::new(2.0, 2.0, 0.3, Behaviour::ConstantVelocity);
        walker.velocity = Vector2::new(0.0, -0.3);
        let scenario = Scenario::crossing(vec![walker]);
        let stack = Stack::default();
        let mut rec = Recorder::new(0).with_frames(10);
        run_episode(&scenario, &stack, &Perception::perfect(), 5, &mut rec).expect("runs");
        let (n, dt) = (stack.mpc.horizon, stack.mpc.dt);
        let f = &rec.frames[1];
        assert_eq!(f.velocities, vec![Vector2::new(0.0, -0.3)]);
        let predicted = f.predicted(0, n, dt);
        assert_eq!(predicted.len(), n);
        // The steps that fall on a tick (k·dt a whole number of ticks),
        // against the recorded true position then (the frame is tick 10).
        let mut checked = 0;
        for (k, p) in (1..=n).zip(&predicted) {
            let ticks = k as f64 * dt / scenario.tick;
            if (ticks - ticks.round()).abs() > 1e-9 || ticks > 100.0 {
                continue;
            }
            let later = rec.opponents[10 + ticks.round() as usize][0]
                .expect("present")
                .0;
            assert!((p - later).norm() < 1e-9, "step {k}: {p} against {later}");
            checked += 1;
        }
        assert!(checked >= 2, "{checked} steps checked");
        assert!(f.predicted(1, n, dt).is_empty());
    }
}
