//! The closed loop as a pipeline of named stages — perception → memory →
//! planner → reference → tracker → world — holding their scratch memory
//! between ticks (rapier's `step` shape: settings and data in, a reusable
//! pipeline, hooks as `&mut dyn Observer`).

use crate::TickHistogram;
use crate::cpu_clock::CpuSpan;
use crate::world::Rng;
use crate::{
    Behaviour, Contacts, EpisodeReport, FLASH_WINDOW, Observer, Opponent, Perception, Scenario,
    SimError, Stack, TickRecord, Timing,
};
use sidestep_geometry::{Obstacle, Path, Point2, Pose, Rect, Vector2, side_of, wrap_angle};
use sidestep_graph::{Planner, PlannerSettings, Query};
use sidestep_mpc::{Fallback, Reference, Tracker};
use sidestep_robot::RobotModel;
use sidestep_solvers::SolveStatus;
use std::time::{Duration, Instant};

/// When and where an opponent was last seen: time, position, velocity.
type Sighting = (f64, Point2<f64>, Vector2<f64>);

/// `o` with its radius grown by `by` (m; negative shrinks), itself if that
/// is not a valid disc.
fn grow(o: &Obstacle, by: f64) -> Obstacle {
    Obstacle::new(o.center(), o.radius() + by)
        .and_then(|x| x.with_velocity(o.velocity()))
        .unwrap_or(*o)
}

/// The track's position after a sighting `z` at time `t`: a track seen
/// last tick (within 1.5 ticks) blends it into its prediction with weight
/// `gain` (in [0, 1], checked by [`Pipeline::new`]; a constant-gain filter:
/// on a still opponent the error's variance falls to `gain / (2 − gain)`
/// of the sighting's); a new or stale track starts from the sighting.
fn blend(track: Option<Sighting>, t: f64, z: Point2<f64>, gain: f64, tick: f64) -> Point2<f64> {
    match track {
        Some((t0, p0, v0)) if t - t0 <= 1.5 * tick => {
            let predicted = p0 + v0 * (t - t0);
            predicted + (z - predicted) * gain
        }
        _ => z,
    }
}

/// One episode's closed loop: the stack's planner and tracker, the robot
/// model that moves the true state, the world, and every buffer the stages
/// reuse from tick to tick.
pub struct Pipeline<'a> {
    scenario: &'a Scenario,
    stack: &'a Stack,
    perception: &'a Perception,
    model: &'a dyn RobotModel,
    planner: Option<Box<dyn Planner + Send>>,
    tracker: Box<dyn Tracker>,
    rng: Rng,
    /// True robot state and the opponents.
    x: [f64; 3],
    opponents: Vec<Opponent>,
    /// Perception: per opponent its last sighting (identities are known:
    /// perfect data association).
    tracks: Vec<Option<Sighting>>,
    /// Memory: the obstacles handed on this tick, and per entry which
    /// opponent it is and the margin (and memory growth) added to it.
    seen: Vec<Obstacle>,
    seen_of: Vec<(usize, f64)>,
    /// Planner: its obstacles, the plan, per opponent until when it is
    /// planned round wider (slack feedback), the last first bend's side.
    planned: Vec<Obstacle>,
    path: Path,
    squeezed: Vec<f64>,
    last_first: Option<(Point2<f64>, f64)>,
    /// Reference and tracker.
    reference: Reference,
    fallback: Fallback,
    since_good: f64,
    u: Vec<f64>,
    /// The playable area (the field shrunk by the robot's radius), the same
    /// grown by the 5 cm the report tolerates, and whether the robot is out.
    area: Option<Rect>,
    tolerated: Option<Rect>,
    outside: bool,
    /// The robot's centre is more than 5 cm inside a zone (an entry counts
    /// when this begins).
    in_zone: bool,
    /// Per opponent: when it last appeared (a flasher switching on).
    appeared: Vec<f64>,
    /// World: per opponent whether it touches the robot.
    in_contact: Vec<bool>,
    plan_times: Vec<Duration>,
    solve_times: Vec<Duration>,
    /// This tick's plan time on the thread's CPU clock.
    plan_cpu: Option<Duration>,
    report: EpisodeReport,
}

impl<'a> Pipeline<'a> {
    /// The loop of `scenario` with `stack`, `perception` and the robot
    /// `model` (which moves the true state; `tracker` should be built for
    /// the same model), random numbers from `seed`.
    ///
    /// # Errors
    /// A non-positive tick, invalid planner settings, or a tracker whose
    /// input dimension is not the model's.
    pub fn new(
        scenario: &'a Scenario,
        stack: &'a Stack,
        perception: &'a Perception,
        model: &'a dyn RobotModel,
        tracker: Box<dyn Tracker>,
        seed: u64,
    ) -> Result<Self, SimError> {
        if !(scenario.tick > 0.0 && scenario.tick.is_finite()) {
            return Err(SimError::Scenario("tick must be > 0"));
        }
        if !(0.0..=1.0).contains(&stack.track_gain) {
            return Err(SimError::Stack("track_gain must be in [0, 1]"));
        }
        if let Some(o) = stack.outrun {
            if !(o.factor > 0.0 && o.factor.is_finite()) {
                return Err(SimError::Stack("outrun.factor must be finite and > 0"));
            }
            if !(o.max_speed > 0.0 && o.max_speed.is_finite()) {
                return Err(SimError::Stack("outrun.max_speed must be finite and > 0"));
            }
        }
        if tracker.settings().r.len() != model.input_dim() {
            return Err(SimError::Scenario(
                "tracker: its input dimension is not the robot model's",
            ));
        }
        let mut planner = match stack.planner {
            Some(kind) => Some(kind.build(PlannerSettings {
                robot_radius: model.radius(),
                ..stack.planner_settings
            })?),
            None => None,
        };
        if let (Some(p), true) = (&mut planner, stack.field) {
            p.set_zones(&scenario.zones);
        }
        let mut rng = Rng::new(seed);
        let mut opponents = scenario.opponents.clone();
        for o in &mut opponents {
            if let Behaviour::Flasher { period, .. } = o.behaviour {
                o.phase = rng.uniform(0.0, period);
            }
            if let Behaviour::RandomWalk { speed, .. } = o.behaviour {
                let a = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
                o.velocity = Vector2::new(a.cos(), a.sin()) * speed;
            }
        }
        let x = [
            scenario.start.position.x,
            scenario.start.position.y,
            scenario.start.theta,
        ];
        let n = opponents.len();
        let field = Rect::new(scenario.field.min, scenario.field.max)
            .map_err(|_| SimError::Scenario("field: min < max required"))?;
        let area = field.shrunk(model.radius()).ok();
        let tolerated = area.and_then(|a| a.shrunk(-0.05).ok());
        Ok(Self {
            scenario,
            stack,
            perception,
            model,
            planner,
            tracker,
            rng,
            x,
            opponents,
            tracks: vec![None; n],
            seen: Vec::new(),
            seen_of: Vec::new(),
            planned: Vec::new(),
            path: Path::default(),
            squeezed: vec![f64::NEG_INFINITY; n],
            last_first: None,
            reference: Reference::default(),
            fallback: Fallback::new(&stack.mpc.bounds, stack.mpc.dt),
            since_good: f64::INFINITY,
            u: vec![0.0; model.input_dim()],
            area,
            tolerated,
            outside: false,
            in_zone: false,
            appeared: vec![f64::NEG_INFINITY; n],
            in_contact: vec![false; n],
            plan_times: Vec::new(),
            solve_times: Vec::new(),
            plan_cpu: None,
            report: EpisodeReport {
                reached: false,
                time: scenario.max_time,
                path_length: 0.0,
                min_clearance: f64::INFINITY,
                collisions: 0,
                contacts: Contacts::default(),
                solver_failures: 0,
                fallbacks: 0,
                flips: 0,
                left_field: 0,
                entered_zone: 0,
                plan_time: Timing::default(),
                solve_time: Timing::default(),
                tick_time: Timing::default(),
                ticks: TickHistogram::default(),
                cpu_ticks: TickHistogram::default(),
                max_iterations: 0,
                final_state: x,
            },
        })
    }

    /// Runs the episode to the goal or the time limit.
    pub fn run(mut self, observer: &mut dyn Observer) -> EpisodeReport {
        let steps = (self.scenario.max_time / self.scenario.tick).ceil() as usize;
        for step in 0..steps {
            let t = step as f64 * self.scenario.tick;
            let here = Point2::new(self.x[0], self.x[1]);
            if (here - self.scenario.goal).norm() <= self.scenario.goal_tolerance {
                self.report.reached = true;
                self.report.time = t;
                break;
            }
            let estimate = self.perceive(t);
            self.remember(t);
            let start = Pose {
                position: Point2::new(estimate[0], estimate[1]),
                theta: wrap_angle(estimate[2]),
            };
            let plan_time = self.plan(t, start);
            self.count_flip();
            self.make_reference(estimate[2]);
            self.track(t, &estimate, plan_time, observer);
            self.step_world(t);
        }
        self.report.final_state = self.x;
        let ticks: Vec<Duration> = self
            .plan_times
            .iter()
            .zip(&self.solve_times)
            .map(|(p, s)| *p + *s)
            .collect();
        for &t in &ticks {
            self.report.ticks.record(t);
        }
        self.report.tick_time = Timing::of(ticks);
        self.report.plan_time = Timing::of(self.plan_times);
        self.report.solve_time = Timing::of(self.solve_times);
        self.report
    }

    /// Perception: the noisy pose estimate, and this tick's sightings of
    /// the opponents in view (noise, dropouts, field of view).
    fn perceive(&mut self, t: f64) -> [f64; 3] {
        let (p, rng, x) = (self.perception, &mut self.rng, &self.x);
        let estimate = [
            x[0] + p.pose_sigma * rng.gaussian(),
            x[1] + p.pose_sigma * rng.gaussian(),
            x[2] + p.heading_sigma * rng.gaussian(),
        ];
        for (o, track) in self.opponents.iter().zip(self.tracks.iter_mut()) {
            let noise = Vector2::new(rng.gaussian(), rng.gaussian()) * p.obstacle_sigma;
            let dropped = rng.uniform(0.0, 1.0) < p.dropout;
            if o.present(t) && !dropped && p.in_view(x, o.position) {
                let z = o.position + noise;
                let at = blend(*track, t, z, self.stack.track_gain, self.scenario.tick);
                *track = Some((t, at, o.velocity));
            }
        }
        estimate
    }

    /// Memory: every opponent seen within [`Stack::memory`], predicted from
    /// its last sighting at its last velocity and grown by the margin and
    /// the memory growth; older sightings are forgotten.
    fn remember(&mut self, t: f64) {
        let stack = self.stack;
        self.seen.clear();
        self.seen_of.clear();
        for (id, (o, track)) in self
            .opponents
            .iter()
            .zip(self.tracks.iter_mut())
            .enumerate()
        {
            let Some((t_seen, p, v)) = *track else {
                continue;
            };
            let age = t - t_seen;
            if age > stack.memory.max(0.0) + 1e-9 {
                *track = None;
                continue;
            }
            let extra = stack.margin.max(0.0) + stack.memory_growth.max(0.0) * age;
            let mut grown = *o;
            grown.radius += extra;
            if let Some(obs) = grown.as_obstacle(p + v * age, v) {
                self.seen.push(obs);
                self.seen_of.push((id, extra));
            }
        }
    }

    /// Planner: plans from the estimate round the remembered opponents (the
    /// straight line when there is no planner or no path); returns the
    /// compute time.
    fn plan(&mut self, t: f64, start: Pose) -> Duration {
        let radius = self.model.radius();
        let cpu = CpuSpan::start();
        let t0 = Instant::now();
        let query = Query::new(start, self.scenario.goal, None).and_then(|q| {
            match self.area.filter(|_| self.stack.field) {
                Some(area) => q.within(area),
                None => Ok(q),
            }
        });
        let planned = match (&mut self.planner, query) {
            (Some(p), Ok(q)) => {
                let (stack, squeezed) = (self.stack, &self.squeezed);
                // The margin is the MPC's to enforce: an opponent whose
                // margin already holds the estimate is planned around
                // without that part of it (so the SPEC §2.4 escape is kept
                // for true overlaps, and the plan does not run along the
                // opponent to an escape vertex ahead).
                let inside =
                    |o: &Obstacle| (o.center() - start.position).norm() < o.radius() + radius;
                self.planned.clear();
                self.planned.extend(self.seen.iter().zip(&self.seen_of).map(
                    |(o, &(id, extra))| {
                        // An opponent that squeezed the robot is planned
                        // round wider, and the margin rule below keeps that
                        // extra: a robot within it escapes by SPEC §2.4
                        // (shrinking the extra too measured 0.33 % against
                        // 0.2 % collisions).
                        let o = &match stack.squeeze {
                            Some(sq) if t < squeezed[id] => grow(o, sq.extra.max(0.0)),
                            _ => *o,
                        };
                        if !inside(o) {
                            return *o;
                        }
                        let d = (o.center() - start.position).norm();
                        let r = (d - radius - 0.01).clamp(o.radius() - extra, o.radius());
                        grow(o, r - o.radius())
                    },
                ));
                p.plan_into(&self.planned, &q, &mut self.path).is_ok()
            }
            _ => false,
        };
        if !planned {
            self.path
                .set_points([start.position, self.scenario.goal], start.theta, None, 0.0);
        }
        let elapsed = t0.elapsed();
        self.plan_cpu = cpu.elapsed();
        self.plan_times.push(elapsed);
        elapsed
    }

    /// A flip: the first leg passes the previous plan's first obstacle on
    /// the other side (the rule the planner's hysteresis penalises).
    fn count_flip(&mut self) {
        let points = &self.path.points;
        if points.len() < 2 {
            return;
        }
        let (a, b) = (points[0], points[1]);
        if let Some((c, sign)) = self.last_first {
            let now = side_of(c, a, b);
            if now != 0.0 && now != sign {
                self.report.flips += 1;
            }
        }
        // The first bend's obstacle: the perceived disc it lies on.
        self.last_first = (points.len() >= 3)
            .then(|| {
                self.seen
                    .iter()
                    .map(|o| (((b - o.center()).norm() - o.radius()).abs(), o.center()))
                    .min_by(|x, y| x.0.total_cmp(&y.0))
            })
            .flatten()
            .map(|(_, c)| (c, side_of(c, a, b)));
    }

    /// Reference: SPEC §3 along the plan from the estimated heading.
    fn make_reference(&mut self, theta: f64) {
        let s = self.stack;
        let v = match s.outrun {
            Some(o) => {
                let fastest = self
                    .seen
                    .iter()
                    .map(|o| o.velocity().norm())
                    .fold(0.0, f64::max);
                s.v_nom.max((o.factor * fastest).min(o.max_speed))
            }
            None => s.v_nom,
        };
        let sampling = s.mpc.sampling(v, self.model.input_dim());
        self.reference
            .fill_along_path(&self.path, None, theta, &sampling, 0.0);
    }

    /// Tracker: one MPC solve; on success its first input (and slack
    /// feedback to the planner), on failure the SPEC §5 fallback.
    fn track(
        &mut self,
        t: f64,
        estimate: &[f64; 3],
        plan_time: Duration,
        observer: &mut dyn Observer,
    ) {
        let m = self.u.len();
        let obstacles: &[Obstacle] = if self.stack.constraints {
            &self.seen
        } else {
            &[]
        };
        let cpu = CpuSpan::start();
        let t0 = Instant::now();
        let result = self.tracker.solve(estimate, &self.reference, obstacles);
        let solve_time = t0.elapsed();
        if let (Some(plan), Some(solve)) = (self.plan_cpu.take(), cpu.elapsed()) {
            self.report.cpu_ticks.record(plan + solve);
        }
        self.solve_times.push(solve_time);
        let iterations = result.as_ref().map_or(0, |sol| sol.iterations);
        self.report.max_iterations = self.report.max_iterations.max(iterations);
        let mut record = TickRecord {
            t,
            state: &self.x,
            estimate,
            opponents: &self.opponents,
            plan: &self.path,
            reference: &self.reference,
            prediction: &[],
            obstacles: &self.seen,
            active: self.planner.as_ref().and_then(|p| p.active_obstacles()),
            slacks: &[],
            slack: 0.0,
            iterations,
            fallback: false,
            plan_time,
            solve_time,
        };
        let usable = |sol: &sidestep_mpc::MpcSolution| {
            sol.status.is_success()
                || (self.stack.accept_overruns
                    && matches!(
                        sol.status,
                        SolveStatus::MaxIterations | SolveStatus::MaxTime
                    )
                    && sol.u.len() >= m
                    && sol.u.iter().all(|v| v.is_finite()))
        };
        match result {
            Ok(sol) if usable(sol) => {
                if !sol.status.is_success() {
                    self.report.solver_failures += 1;
                }
                if let Some(sq) = self.stack.squeeze.filter(|_| self.stack.constraints) {
                    for (&d, &(id, _)) in sol.slack.iter().zip(&self.seen_of) {
                        if d > sq.threshold {
                            self.squeezed[id] = t + sq.hold;
                        }
                    }
                }
                self.u.copy_from_slice(&sol.u[..m]);
                self.fallback.remember(&sol.u, m);
                self.since_good = 0.0;
                record.prediction = &sol.x;
                record.slacks = &sol.slack;
                record.slack = sol.slack.iter().fold(0.0, |a: f64, &b| a.max(b));
                observer.tick(&record);
            }
            _ => {
                self.report.solver_failures += 1;
                self.report.fallbacks += 1;
                self.u.copy_from_slice(self.fallback.input(self.since_good));
                record.fallback = true;
                observer.tick(&record);
            }
        }
        self.since_good += self.scenario.tick;
    }

    /// World: the robot moves by the model, the opponents by their
    /// behaviours; contacts are counted when they begin.
    fn step_world(&mut self, t: f64) {
        let tick = self.scenario.tick;
        let next = self.model.step(&self.x, &self.u, tick);
        self.report.path_length +=
            ((next[0] - self.x[0]).powi(2) + (next[1] - self.x[1]).powi(2)).sqrt();
        let velocity = Vector2::new(next[0] - self.x[0], next[1] - self.x[1]) / tick;
        self.x = next;
        let p = Point2::new(self.x[0], self.x[1]);
        let out = self.tolerated.is_some_and(|a| !a.contains(p));
        if out && !self.outside {
            self.report.left_field += 1;
        }
        self.outside = out;
        let inside = self.scenario.zones.iter().any(|z| z.point_gap(p) < -0.05);
        if inside && !self.in_zone {
            self.report.entered_zone += 1;
        }
        self.in_zone = inside;
        let radius = self.model.radius();
        for (id, o) in self.opponents.iter_mut().enumerate() {
            o.step(
                tick,
                t + tick,
                p,
                self.scenario.goal,
                &self.path,
                &self.scenario.field,
                &mut self.rng,
            );
            if !o.present(t + tick) {
                self.in_contact[id] = false;
                continue;
            }
            if !o.present(t) {
                self.appeared[id] = t + tick;
            }
            let clearance = (o.position - p).norm() - o.radius - radius;
            self.report.min_clearance = self.report.min_clearance.min(clearance);
            let now = clearance < 0.0;
            if now && !self.in_contact[id] {
                self.report.collisions += 1;
                let c = &mut self.report.contacts;
                let handed = self.seen_of.iter().any(|&(i, _)| i == id);
                let away = velocity.norm() < 0.05 || velocity.dot(&(o.position - p)) <= 0.0;
                if t + tick - self.appeared[id] <= FLASH_WINDOW + 1e-9 {
                    c.flasher += 1;
                } else if !handed {
                    c.unseen += 1;
                } else if away {
                    c.opponent += 1;
                } else {
                    c.robot += 1;
                }
            }
            self.in_contact[id] = now;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Rng;

    /// On a still opponent sighted every tick with noise σ, the filter's
    /// error has the standard deviation `σ √(g / (2 − g))` (0.420 σ at
    /// g = 0.3), and gain 1 keeps the last sighting.
    #[test]
    fn the_track_filter_averages_the_noise_as_its_closed_form_says() {
        let (mut rng, sigma, tick) = (Rng::new(5), 0.05, 0.02);
        let truth = Point2::new(1.0, -2.0);
        for gain in [0.3, 0.5] {
            let mut track: Option<Sighting> = None;
            let (mut sq, mut n) = (0.0, 0);
            for k in 0..40_000 {
                let t = k as f64 * tick;
                let z = truth + Vector2::new(rng.gaussian(), rng.gaussian()) * sigma;
                let p = blend(track, t, z, gain, tick);
                track = Some((t, p, Vector2::zeros()));
                if k >= 100 {
                    sq += (p - truth).norm_squared() / 2.0;
                    n += 1;
                }
            }
            let rms = (sq / f64::from(n)).sqrt();
            let want = sigma * (gain / (2.0 - gain)).sqrt();
            assert!(
                (rms / want - 1.0).abs() < 0.03,
                "gain {gain}: {rms} against {want}"
            );
        }
        let z = Point2::new(3.0, 4.0);
        let last = Some((0.0, truth, Vector2::zeros()));
        assert_eq!(blend(last, tick, z, 1.0, tick), z);
        // A stale track (two ticks and more) restarts from the sighting.
        assert_eq!(blend(last, 2.0 * tick, z, 0.3, tick), z);
        // A moving one predicts before it blends: exact sightings stay exact.
        let v = Vector2::new(0.5, 0.0);
        let moving = Some((0.0, truth, v));
        assert!(
            (blend(moving, tick, truth + v * tick, 0.3, tick) - (truth + v * tick)).norm() < 1e-15
        );
    }
}
