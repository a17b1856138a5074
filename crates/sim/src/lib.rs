//! Seeded, deterministic closed-loop simulation of sidestep's stack.
//!
//! Each tick the robot estimates its pose and the opponents it can see
//! ([`Perception`]), re-plans with a [`Planner`](sidestep_graph::Planner),
//! builds the SPEC §3 reference, tracks it with a
//! [`Tracker`], applies the first input (or the
//! [`Fallback`] after a failed solve) to its true
//! state, and the opponents move by their [`Behaviour`]. The stack remembers
//! opponents it has seen ([`Stack::memory`]) and feeds the MPC's slack back
//! to the planner ([`Squeeze`]: an opponent that squeezes the robot is
//! planned round wider). Everything goes
//! through the public traits of the other crates; the simulator adds no
//! planning or MPC logic of its own. The same seed gives the same episode,
//! bit for bit.
//!
//! ```
//! use sidestep_sim::{Opponent, Perception, Scenario, Stack, run_episode};
//!
//! let scenario = Scenario::crossing(vec![Opponent::fixed(0.0, 0.1, 0.3)]);
//! let report = run_episode(&scenario, &Stack::default(), &Perception::perfect(), 7, &mut ())?;
//! assert!(report.reached && report.collisions == 0);
//! # Ok::<(), sidestep_sim::SimError>(())
//! ```
#![deny(missing_docs)]

mod world;

pub use world::{Behaviour, Field, Opponent, Perception, Rng};

mod monte_carlo;
mod record;
pub use monte_carlo::{Summary, monte_carlo, random_match};
pub use record::{OpponentFrame, Recorder};

use sidestep_geometry::{Obstacle, Path, Point2, Pose, Vector2};
use sidestep_graph::{PlannerKind, PlannerSettings, Query};
use sidestep_mpc::{Backend, Fallback, MpcSettings, Reference, Tracker};
use sidestep_robot::{Humanoid, RobotModel};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Errors of the simulator: bad configuration, named.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The planner refused its settings.
    #[error("planner: {0}")]
    Planner(#[from] sidestep_graph::PlanError),
    /// The tracker refused its settings.
    #[error("tracker: {0}")]
    Tracker(#[from] sidestep_mpc::MpcError),
    /// A scenario field is out of range.
    #[error("scenario.{0}")]
    Scenario(&'static str),
}

/// An episode's world: start, goal (the ball), opponents, timing.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The field.
    pub field: Field,
    /// The robot's true start pose.
    pub start: Pose,
    /// The goal position.
    pub goal: Point2<f64>,
    /// Opponents at time 0.
    pub opponents: Vec<Opponent>,
    /// Control period (s).
    pub tick: f64,
    /// Episode time limit (s).
    pub max_time: f64,
    /// The goal is reached within this distance (m).
    pub goal_tolerance: f64,
}

impl Scenario {
    /// ARTEMIS crossing the field from (−5.5, 0) to the ball at (5.5, 0)
    /// among `opponents`, 50 Hz control, 30 s limit, 0.2 m tolerance.
    #[must_use]
    pub fn crossing(opponents: Vec<Opponent>) -> Self {
        Self {
            field: Field::default(),
            start: Pose {
                position: Point2::new(-5.5, 0.0),
                theta: 0.0,
            },
            goal: Point2::new(5.5, 0.0),
            opponents,
            tick: 0.02,
            max_time: 30.0,
            goal_tolerance: 0.2,
        }
    }
}

/// The stack under test and its ablations.
#[derive(Debug, Clone, PartialEq)]
pub struct Stack {
    /// Planner; `None` tracks the straight line to the goal (ablation).
    pub planner: Option<PlannerKind>,
    /// Planner settings (the robot radius is set from the model).
    pub planner_settings: PlannerSettings,
    /// MPC backend.
    pub tracker: Backend,
    /// MPC settings.
    pub mpc: MpcSettings,
    /// Hand the MPC the obstacles (false: the ablation without constraints).
    pub constraints: bool,
    /// Nominal speed of the reference (m/s).
    pub v_nom: f64,
    /// Safety margin added to every perceived opponent radius (m): the plan
    /// touches inflated discs and the MPC checks them only at its samples,
    /// so without a margin the robot grazes opponents.
    pub margin: f64,
    /// How long (s) an opponent that leaves the field of view (or drops out,
    /// or vanishes) is still handed to the planner and the MPC, predicted
    /// at its last seen velocity with its radius grown by
    /// [`Stack::memory_growth`] per second unseen; 0 hands over only what
    /// is seen this tick. Opponents never seen are never handed over.
    pub memory: f64,
    /// Radius growth (m/s) of a remembered, unseen opponent: its position
    /// grows uncertain.
    pub memory_growth: f64,
    /// Slack feedback from the MPC to the planner; `None` turns it off.
    pub squeeze: Option<Squeeze>,
}

/// Slack feedback: when the MPC has to relax an opponent's constraint by
/// more than `threshold` (its slack δ, in the form's units: m for the LMPC,
/// m² for the NMPC), the robot is being squeezed — typically through a gap
/// an interceptor is closing. For the next `hold` seconds the planner then
/// sees that opponent `extra` metres larger (the MPC keeps the true
/// margin), so the plan stops threading the closing gap and goes round.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Squeeze {
    /// Slack above which the opponent counts as squeezing the robot.
    pub threshold: f64,
    /// Extra radius (m) the planner gives a squeezing opponent.
    pub extra: f64,
    /// How long (s) the extra radius is kept after the last squeeze.
    pub hold: f64,
}

impl Default for Squeeze {
    /// 5 cm of LMPC slack, 0.4 m extra, held 1 s (chosen on seeds 1–500,
    /// 1000–1499, 2000–2499 and checked on 5000–5499, 6000–6499,
    /// 7000–7499: README, closed loop).
    fn default() -> Self {
        Self {
            threshold: 0.05,
            extra: 0.4,
            hold: 1.0,
        }
    }
}

impl Default for Stack {
    /// DAVG (10 sides, turn weight 0.3) + condensed LMPC on the dense
    /// solver (the LMPC default backend), paper defaults,
    /// a 0.1 m safety margin, a 3 s obstacle memory growing 0.1 m/s, and
    /// the default [`Squeeze`] feedback.
    fn default() -> Self {
        let robot = Humanoid::new();
        Self {
            planner: Some(PlannerKind::Davg),
            planner_settings: PlannerSettings {
                sides: 10,
                turn_weight: 0.3,
                robot_radius: robot.radius(),
                hysteresis: 0.3,
            },
            tracker: Backend::DENSE,
            mpc: MpcSettings::defaults_for(&robot),
            constraints: true,
            v_nom: 1.0,
            margin: 0.1,
            memory: 3.0,
            memory_growth: 0.1,
            squeeze: Some(Squeeze::default()),
        }
    }
}

/// What one tick saw and did, handed to an [`Observer`].
#[derive(Debug, Clone, Copy)]
pub struct TickRecord<'a> {
    /// Time (s).
    pub t: f64,
    /// True state before the tick's input is applied.
    pub state: &'a [f64; 3],
    /// Opponents (true state).
    pub opponents: &'a [Opponent],
    /// The tick's plan.
    pub plan: &'a Path,
    /// The tick's reference (step 0 is where the robot should be now).
    pub reference: &'a Reference,
    /// The MPC prediction `X_1..N` (empty after a failed solve).
    pub prediction: &'a [[f64; 3]],
    /// Largest slack of the tick's solution (0 after a failure).
    pub slack: f64,
    /// Whether the fallback input was applied.
    pub fallback: bool,
    /// Compute time of the plan.
    pub plan_time: Duration,
    /// Compute time of the MPC solve.
    pub solve_time: Duration,
}

/// Per-tick hook for pictures and logs; the default does nothing.
pub trait Observer {
    /// Called once per tick.
    fn tick(&mut self, _record: &TickRecord<'_>) {}
}

impl Observer for () {}

/// Median, p99 and maximum of per-tick compute times.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timing {
    /// Median.
    pub p50: Duration,
    /// 99th percentile.
    pub p99: Duration,
    /// Maximum.
    pub max: Duration,
}

impl Timing {
    fn of(mut v: Vec<Duration>) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        v.sort_unstable();
        Self {
            p50: v[v.len() / 2],
            p99: v[(v.len() * 99 / 100).min(v.len() - 1)],
            max: v[v.len() - 1],
        }
    }
}

/// What an episode measured.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeReport {
    /// The robot got within tolerance of the goal.
    pub reached: bool,
    /// Time to the goal, or the time limit.
    pub time: f64,
    /// Distance the robot travelled (m).
    pub path_length: f64,
    /// Smallest true clearance robot disc to opponent disc (m; negative: overlap).
    pub min_clearance: f64,
    /// Collisions: times a contact began.
    pub collisions: u32,
    /// Ticks whose solve did not succeed.
    pub solver_failures: u32,
    /// Ticks that applied the fallback input.
    pub fallbacks: u32,
    /// Flips: ticks whose plan's first leg passes the previous plan's first
    /// obstacle on the other side.
    pub flips: u32,
    /// Plan compute time per tick.
    pub plan_time: Timing,
    /// MPC compute time per tick.
    pub solve_time: Timing,
    /// The robot's true final state.
    pub final_state: [f64; 3],
}

impl EpisodeReport {
    /// Whether `other` is the same closed-loop run, bit for bit: the same
    /// outcome, path length, clearance, counts and final state (compute
    /// times aside). Ablations that plan exactly what the stack plans show
    /// up this way.
    #[must_use]
    pub fn same_run(&self, other: &Self) -> bool {
        self.reached == other.reached
            && self.time.to_bits() == other.time.to_bits()
            && self.path_length.to_bits() == other.path_length.to_bits()
            && self.min_clearance.to_bits() == other.min_clearance.to_bits()
            && self.collisions == other.collisions
            && self.flips == other.flips
            && self.fallbacks == other.fallbacks
            && self.final_state.map(f64::to_bits) == other.final_state.map(f64::to_bits)
    }
}

/// When and where an opponent was last seen: time, position, velocity.
type Sighting = (f64, Point2<f64>, Vector2<f64>);

/// `o` with its radius grown by `by` (m; negative shrinks), itself if that
/// is not a valid disc.
fn grow(o: &Obstacle, by: f64) -> Obstacle {
    Obstacle::new(o.center(), o.radius() + by)
        .and_then(|x| x.with_velocity(o.velocity()))
        .unwrap_or(*o)
}

/// The side of `v` seen from `s` relative to the line towards `c`: ±1, or
/// 0 on the line.
fn side_of(c: Point2<f64>, s: Point2<f64>, v: Point2<f64>) -> f64 {
    let x = (c - s).perp(&(v - s));
    if x.abs() <= 1e-9 * (c - s).norm() * (v - s).norm() {
        0.0
    } else {
        x.signum()
    }
}

/// Runs one episode of `scenario` with `stack` and `perception` from `seed`.
///
/// # Errors
/// Invalid planner or MPC settings.
pub fn run_episode(
    scenario: &Scenario,
    stack: &Stack,
    perception: &Perception,
    seed: u64,
    observer: &mut dyn Observer,
) -> Result<EpisodeReport, SimError> {
    let robot = Humanoid::new();
    let tracker = stack.tracker.build(Arc::new(robot), stack.mpc.clone())?;
    run_with_tracker(scenario, stack, perception, seed, tracker, observer)
}

/// As [`run_episode`] with a tracker of your own (a test double, a model of
/// your robot's), which must accept the humanoid's three inputs.
///
/// # Errors
/// Invalid planner settings.
pub fn run_with_tracker(
    scenario: &Scenario,
    stack: &Stack,
    perception: &Perception,
    seed: u64,
    mut tracker: Box<dyn Tracker>,
    observer: &mut dyn Observer,
) -> Result<EpisodeReport, SimError> {
    if !(scenario.tick > 0.0 && scenario.tick.is_finite()) {
        return Err(SimError::Scenario("tick must be > 0"));
    }
    let model = Humanoid::new();
    let m = model.input_dim();
    let mut planner = match stack.planner {
        Some(kind) => Some(kind.build(PlannerSettings {
            robot_radius: model.radius(),
            ..stack.planner_settings
        })?),
        None => None,
    };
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
    let mut fallback = Fallback::new(&stack.mpc.bounds, stack.mpc.dt);
    let mut since_good = f64::INFINITY;
    let mut x = [
        scenario.start.position.x,
        scenario.start.position.y,
        scenario.start.theta,
    ];
    let mut next = [0.0; 3];
    let (mut plan_times, mut solve_times) = (Vec::new(), Vec::new());
    let mut path = Path::default();
    let mut reference = Reference::default();
    let mut seen: Vec<Obstacle> = Vec::new();
    // Per perceived opponent: which opponent it is and the margin (and
    // memory growth) added to it; then the obstacles handed to the planner.
    let mut seen_of: Vec<(usize, f64)> = Vec::new();
    let mut planned_obstacles: Vec<Obstacle> = Vec::new();
    let radius = model.radius();
    let mut report = EpisodeReport {
        reached: false,
        time: scenario.max_time,
        path_length: 0.0,
        min_clearance: f64::INFINITY,
        collisions: 0,
        solver_failures: 0,
        fallbacks: 0,
        flips: 0,
        plan_time: Timing::default(),
        solve_time: Timing::default(),
        final_state: x,
    };
    let mut in_contact = vec![false; opponents.len()];
    // Per opponent: until when the planner sees it grown (slack feedback).
    let mut squeezed = vec![f64::NEG_INFINITY; opponents.len()];
    // Per opponent: its last sighting. Identities are known (perfect data
    // association).
    let mut tracks: Vec<Option<Sighting>> = vec![None; opponents.len()];
    let mut last_first: Option<(Point2<f64>, f64)> = None;
    let steps = (scenario.max_time / scenario.tick).ceil() as usize;
    let mut u = vec![0.0; m];
    for step in 0..steps {
        let t = step as f64 * scenario.tick;
        if (Point2::new(x[0], x[1]) - scenario.goal).norm() <= scenario.goal_tolerance {
            report.reached = true;
            report.time = t;
            break;
        }
        // Perception.
        let est = [
            x[0] + perception.pose_sigma * rng.gaussian(),
            x[1] + perception.pose_sigma * rng.gaussian(),
            x[2] + perception.heading_sigma * rng.gaussian(),
        ];
        seen.clear();
        seen_of.clear();
        for (id, (o, track)) in opponents.iter().zip(tracks.iter_mut()).enumerate() {
            let noise = Vector2::new(rng.gaussian(), rng.gaussian()) * perception.obstacle_sigma;
            let dropped = rng.uniform(0.0, 1.0) < perception.dropout;
            if o.present(t) && !dropped && perception.in_view(&x, o.position) {
                *track = Some((t, o.position + noise, o.velocity));
            }
            // Seen now, or remembered: predicted from the last sighting.
            if let Some((t_seen, p, v)) = *track {
                let age = t - t_seen;
                if age > stack.memory.max(0.0) + 1e-9 {
                    *track = None;
                    continue;
                }
                let extra = stack.margin.max(0.0) + stack.memory_growth.max(0.0) * age;
                let mut grown = *o;
                grown.radius += extra;
                if let Some(obs) = grown.as_obstacle(p + v * age, v) {
                    seen.push(obs);
                    seen_of.push((id, extra));
                }
            }
        }
        // Plan.
        let start = Pose {
            position: Point2::new(est[0], est[1]),
            theta: sidestep_geometry::wrap_angle(est[2]),
        };
        let t0 = Instant::now();
        let planned = match (&mut planner, Query::new(start, scenario.goal, None)) {
            (Some(p), Ok(q)) => {
                // The margin is the MPC's to enforce: an opponent whose
                // margin already holds the estimate is planned around
                // without that part of it (so the SPEC §2.4 escape is kept
                // for true overlaps, and the plan does not run along the
                // opponent to an escape vertex ahead).
                let inside =
                    |o: &Obstacle| (o.center() - start.position).norm() < o.radius() + radius;
                planned_obstacles.clear();
                planned_obstacles.extend(seen.iter().zip(&seen_of).map(|(o, &(id, extra))| {
                    // An opponent that squeezed the robot is planned round
                    // wider, and the margin rule below keeps that extra: a
                    // robot within it escapes by SPEC §2.4 (shrinking the
                    // extra too measured 0.33 % against 0.2 % collisions).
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
                }));
                p.plan_into(&planned_obstacles, &q, &mut path).is_ok()
            }
            _ => false,
        };
        if !planned {
            path.set_points([start.position, scenario.goal], start.theta, None, 0.0);
        }
        plan_times.push(t0.elapsed());
        // A flip: the first leg passes the previous plan's first obstacle
        // on the other side (the rule the planner's hysteresis penalises).
        if path.points.len() >= 2 {
            let (a, b) = (path.points[0], path.points[1]);
            if let Some((c, sign)) = last_first {
                let now = side_of(c, a, b);
                if now != 0.0 && now != sign {
                    report.flips += 1;
                }
            }
            // The first bend's obstacle: the perceived disc it lies on.
            last_first = (path.points.len() >= 3)
                .then(|| {
                    seen.iter()
                        .map(|o| (((b - o.center()).norm() - o.radius()).abs(), o.center()))
                        .min_by(|x, y| x.0.total_cmp(&y.0))
                })
                .flatten()
                .map(|(_, c)| (c, side_of(c, a, b)));
        }
        // Track.
        reference.fill_along_path(
            &path,
            None,
            est[2],
            stack.v_nom,
            stack.mpc.dt,
            stack.mpc.horizon,
            m,
        );
        let obstacles: &[Obstacle] = if stack.constraints { &seen } else { &[] };
        let plan_time = *plan_times.last().unwrap_or(&Duration::ZERO);
        let t0 = Instant::now();
        let result = tracker.solve(&est, &reference, obstacles);
        let solve_time = t0.elapsed();
        solve_times.push(solve_time);
        let mut record = TickRecord {
            t,
            state: &x,
            opponents: &opponents,
            plan: &path,
            reference: &reference,
            prediction: &[],
            slack: 0.0,
            fallback: false,
            plan_time,
            solve_time,
        };
        match result {
            Ok(sol) if sol.status.is_success() => {
                if let Some(sq) = stack.squeeze.filter(|_| stack.constraints) {
                    for (&d, &(id, _)) in sol.slack.iter().zip(&seen_of) {
                        if d > sq.threshold {
                            squeezed[id] = t + sq.hold;
                        }
                    }
                }
                u.copy_from_slice(&sol.u[..m]);
                fallback.remember(&sol.u, m);
                since_good = 0.0;
                record.prediction = &sol.x;
                record.slack = sol.slack.iter().fold(0.0, |a: f64, &b| a.max(b));
                observer.tick(&record);
            }
            _ => {
                report.solver_failures += 1;
                report.fallbacks += 1;
                u.copy_from_slice(fallback.input(since_good));
                record.fallback = true;
                observer.tick(&record);
            }
        }
        since_good += scenario.tick;
        // Advance the world.
        model.step(&x, &u, scenario.tick, &mut next);
        report.path_length += ((next[0] - x[0]).powi(2) + (next[1] - x[1]).powi(2)).sqrt();
        x = next;
        let p = Point2::new(x[0], x[1]);
        for (o, contact) in opponents.iter_mut().zip(in_contact.iter_mut()) {
            o.step(scenario.tick, p, scenario.goal, &scenario.field, &mut rng);
            if !o.present(t + scenario.tick) {
                *contact = false;
                continue;
            }
            let clearance = (o.position - p).norm() - o.radius - model.radius();
            report.min_clearance = report.min_clearance.min(clearance);
            let now = clearance < 0.0;
            if now && !*contact {
                report.collisions += 1;
            }
            *contact = now;
        }
    }
    report.final_state = x;
    report.plan_time = Timing::of(plan_times);
    report.solve_time = Timing::of(solve_times);
    Ok(report)
}
