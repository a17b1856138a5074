//! The world: opponents and their behaviours, perception, a seeded RNG.

use sidestep_geometry::{Obstacle, Path, Point2, Vector2};
use std::f64::consts::PI;

/// The field rectangle (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Field {
    /// Lower-left corner.
    pub min: Point2<f64>,
    /// Upper-right corner.
    pub max: Point2<f64>,
}

impl Default for Field {
    /// The 14 m × 9 m field centred on the origin.
    fn default() -> Self {
        Self {
            min: Point2::new(-7.0, -4.5),
            max: Point2::new(7.0, 4.5),
        }
    }
}

/// How an opponent moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Behaviour {
    /// Stands still.
    Static,
    /// Keeps its velocity, bouncing off the field's edges.
    ConstantVelocity,
    /// Heads for the point halfway between the robot and its goal at up to
    /// `max_speed` (m/s).
    Interceptor {
        /// Speed cap (m/s).
        max_speed: f64,
    },
    /// Walks at `speed` with a heading that diffuses at `turn_sigma`
    /// (rad/√s), bouncing off the edges.
    RandomWalk {
        /// Speed (m/s).
        speed: f64,
        /// Heading diffusion (rad/√s).
        turn_sigma: f64,
    },
    /// Stands still but is present only part of the time: for `duty` of
    /// every `period` seconds, from a seeded phase.
    Flasher {
        /// Cycle length (s).
        period: f64,
        /// Fraction of the cycle it is present, in (0, 1].
        duty: f64,
    },
    /// Heads at up to `speed` (m/s) for the point `ahead` metres along the
    /// robot's current plan and, once within 0.1 m of it, stops there for
    /// good: an opponent that steps into the robot's way and stands.
    Stopper {
        /// Speed cap (m/s).
        speed: f64,
        /// How far along the plan it makes for (m).
        ahead: f64,
    },
    /// Absent until `delay` seconds, then appears `ahead` metres along the
    /// robot's current plan and stands there: a flasher that switches on in
    /// the robot's way (its position at time 0 is never used).
    Ambush {
        /// When it appears (s).
        delay: f64,
        /// How far along the plan it appears (m).
        ahead: f64,
    },
}

/// An opponent: a disc with a behaviour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Opponent {
    /// Disc radius (m).
    pub radius: f64,
    /// Position (m).
    pub position: Point2<f64>,
    /// Velocity (m/s).
    pub velocity: Vector2<f64>,
    /// Behaviour.
    pub behaviour: Behaviour,
    /// Flasher phase (s), drawn at the start of an episode.
    pub phase: f64,
    /// A stopper has stopped, an ambush has appeared.
    pub settled: bool,
}

impl Opponent {
    /// A static opponent.
    #[must_use]
    pub fn fixed(x: f64, y: f64, radius: f64) -> Self {
        Self::new(x, y, radius, Behaviour::Static)
    }

    /// An opponent at rest with a behaviour.
    #[must_use]
    pub fn new(x: f64, y: f64, radius: f64, behaviour: Behaviour) -> Self {
        Self {
            radius,
            position: Point2::new(x, y),
            velocity: Vector2::zeros(),
            behaviour,
            phase: 0.0,
            settled: false,
        }
    }

    /// Whether it is physically on the field at time `t`.
    #[must_use]
    pub fn present(&self, t: f64) -> bool {
        match self.behaviour {
            Behaviour::Flasher { period, duty } => ((t + self.phase) / period).fract() < duty,
            Behaviour::Ambush { delay, .. } => self.settled && t >= delay - 1e-9,
            _ => true,
        }
    }

    /// Advances by `dt` to time `t` given the robot's position, goal and
    /// current plan.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        dt: f64,
        t: f64,
        robot: Point2<f64>,
        goal: Point2<f64>,
        plan: &Path,
        field: &Field,
        rng: &mut Rng,
    ) {
        // `point_at` clamps to the plan; an empty plan stands for the robot.
        let along = |ahead: f64| {
            if plan.points.is_empty() {
                robot
            } else {
                plan.point_at(ahead)
            }
        };
        match self.behaviour {
            Behaviour::Static | Behaviour::Flasher { .. } => {
                self.velocity = Vector2::zeros();
                return;
            }
            Behaviour::Ambush { delay, ahead } => {
                self.velocity = Vector2::zeros();
                if !self.settled && t >= delay - 1e-9 {
                    self.position = along(ahead);
                    self.settled = true;
                }
                return;
            }
            Behaviour::Stopper { speed, ahead } => {
                if self.settled {
                    self.velocity = Vector2::zeros();
                    return;
                }
                let d = along(ahead) - self.position;
                let dist = d.norm();
                if dist < 0.1 {
                    self.settled = true;
                    self.velocity = Vector2::zeros();
                    return;
                }
                self.velocity = d / dist * speed.min(dist / dt);
            }
            Behaviour::ConstantVelocity => {}
            Behaviour::Interceptor { max_speed } => {
                let target = robot + (goal - robot) * 0.5;
                let d = target - self.position;
                let dist = d.norm();
                // Arrive without overshooting: never faster than the gap allows.
                let speed = max_speed.min(dist / dt);
                self.velocity = if dist > 1e-9 {
                    d / dist * speed
                } else {
                    Vector2::zeros()
                };
            }
            Behaviour::RandomWalk { speed, turn_sigma } => {
                let heading = self.velocity.y.atan2(self.velocity.x)
                    + turn_sigma * dt.sqrt() * rng.gaussian();
                self.velocity = Vector2::new(heading.cos(), heading.sin()) * speed;
            }
        }
        self.position += self.velocity * dt;
        for i in 0..2 {
            let (lo, hi) = (field.min[i] + self.radius, field.max[i] - self.radius);
            if self.position[i] < lo || self.position[i] > hi {
                self.position[i] = self.position[i].clamp(lo, hi);
                self.velocity[i] = -self.velocity[i];
            }
        }
    }

    /// As an obstacle for the stack, at `position` with `velocity`.
    #[must_use]
    pub fn as_obstacle(&self, position: Point2<f64>, velocity: Vector2<f64>) -> Option<Obstacle> {
        Obstacle::new(position, self.radius)
            .and_then(|o| o.with_velocity(velocity))
            .ok()
    }
}

/// What the robot's perception gets wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perception {
    /// Standard deviation of the position estimate (m).
    pub pose_sigma: f64,
    /// Standard deviation of the heading estimate (rad).
    pub heading_sigma: f64,
    /// Standard deviation of each observed obstacle position (m).
    pub obstacle_sigma: f64,
    /// Full field-of-view angle (rad), centred on the heading.
    pub fov: f64,
    /// Sensing range (m).
    pub range: f64,
    /// Probability that a visible obstacle is missed in a tick.
    pub dropout: f64,
}

impl Default for Perception {
    /// σ = 5 cm and 2°, FOV 120°, range 6 m, 5 % dropouts.
    fn default() -> Self {
        Self {
            pose_sigma: 0.05,
            heading_sigma: 2f64.to_radians(),
            obstacle_sigma: 0.05,
            fov: 120f64.to_radians(),
            range: 6.0,
            dropout: 0.05,
        }
    }
}

impl Perception {
    /// Perfect, all-seeing perception.
    #[must_use]
    pub fn perfect() -> Self {
        Self {
            pose_sigma: 0.0,
            heading_sigma: 0.0,
            obstacle_sigma: 0.0,
            fov: 2.0 * PI,
            range: f64::INFINITY,
            dropout: 0.0,
        }
    }

    /// Whether a point is inside the field of view from `pose`.
    #[must_use]
    pub fn in_view(&self, x: &[f64; 3], p: Point2<f64>) -> bool {
        let d = p - Point2::new(x[0], x[1]);
        if d.norm() > self.range {
            return false;
        }
        let bearing = sidestep_geometry::wrap_angle(d.y.atan2(d.x) - x[2]);
        bearing.abs() <= self.fov / 2.0 || self.fov >= 2.0 * PI
    }
}

/// The simulator's own seeded random numbers: SplitMix64 (Steele, Lea and
/// Flood 2014; the same bits on every platform) with Box–Muller normals.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator from `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let z = self.state;
        let z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        let z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)` (53 random bits).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A standard normal sample.
    pub fn gaussian(&mut self) -> f64 {
        let u1 = self.uniform(f64::MIN_POSITIVE, 1.0);
        let u2 = self.uniform(0.0, 1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plan along the x axis from the origin, 10 m long.
    fn plan() -> Path {
        let mut p = Path::default();
        p.set_points(
            [Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)],
            0.0,
            None,
            0.0,
        );
        p
    }

    /// One 0.02 s step of `o` to time `t`, the robot at the origin going
    /// to (10, 0) along `plan`, on the default field.
    fn step(o: &mut Opponent, t: f64, plan: &Path, rng: &mut Rng) {
        let goal = Point2::new(10.0, 0.0);
        o.step(
            0.02,
            t,
            Point2::origin(),
            goal,
            plan,
            &Field::default(),
            rng,
        );
    }

    #[test]
    fn a_stopper_walks_into_the_way_and_stands() {
        let (mut rng, plan) = (Rng::new(1), plan());
        let mut o = Opponent::new(
            2.0,
            3.0,
            0.3,
            Behaviour::Stopper {
                speed: 0.5,
                ahead: 2.0,
            },
        );
        // The robot at the origin, 3 m from (2, 0) at 0.5 m/s: 5.8 s to come within 0.1 m.
        let mut t = 0.0;
        while !o.settled && t < 20.0 {
            t += 0.02;
            step(&mut o, t, &plan, &mut rng);
        }
        assert!((t - 5.8).abs() < 0.05, "settled at {t} s");
        assert!((o.position - Point2::new(2.0, 0.0)).norm() < 0.1 + 1e-9);
        let at = o.position;
        for _ in 0..100 {
            t += 0.02;
            step(&mut o, t, &plan, &mut rng);
        }
        assert_eq!((o.position, o.velocity), (at, Vector2::zeros()));
    }

    #[test]
    fn an_ambush_appears_on_the_plan_at_its_time() {
        let (mut rng, plan) = (Rng::new(1), plan());
        let mut o = Opponent::new(
            -6.0,
            -4.0,
            0.3,
            Behaviour::Ambush {
                delay: 1.0,
                ahead: 2.5,
            },
        );
        let mut t = 0.0;
        while t < 0.99 {
            assert!(!o.present(t), "present at {t}");
            t += 0.02;
            step(&mut o, t, &plan, &mut rng);
        }
        assert!(o.present(t) && o.settled, "absent at {t}");
        assert_eq!(o.position, Point2::new(2.5, 0.0));
    }
}
