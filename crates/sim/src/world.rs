//! The world: opponents and their behaviours, perception, a seeded RNG.

use sidestep_geometry::{Obstacle, Point2, Vector2};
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
        }
    }

    /// Whether it is physically on the field at time `t`.
    #[must_use]
    pub fn present(&self, t: f64) -> bool {
        match self.behaviour {
            Behaviour::Flasher { period, duty } => ((t + self.phase) / period).fract() < duty,
            _ => true,
        }
    }

    /// Advances by `dt` given the robot's position and goal.
    pub fn step(
        &mut self,
        dt: f64,
        robot: Point2<f64>,
        goal: Point2<f64>,
        field: &Field,
        rng: &mut Rng,
    ) {
        match self.behaviour {
            Behaviour::Static | Behaviour::Flasher { .. } => {
                self.velocity = Vector2::zeros();
                return;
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
