//! Shared set-ups of the sidestep benches.

use sidestep_geometry::{Obstacle, Path, Point2};
use sidestep_mpc::{Backend, MpcSettings, Reference, Sampling};
use sidestep_robot::{Humanoid, RobotModel};
use std::sync::Arc;

/// One MPC tick: the robot's state and the reference from there.
pub type Tick = ([f64; 3], Reference);

/// The paper's MPC bench scene: ARTEMIS along a straight 8 m path with two
/// obstacles on it, dt = 0.25 s, horizon `n`.
#[must_use]
pub fn mpc_scene(n: usize) -> (MpcSettings, Vec<Obstacle>, Path) {
    let robot = Humanoid::new();
    let mut s = MpcSettings::defaults_for(&robot);
    s.horizon = n;
    // Rows reserved for four obstacles (two are on the path).
    s.max_obstacles = 4;
    let obstacles = vec![
        Obstacle::new(Point2::new(2.0, 0.1), 0.3).expect("valid"),
        Obstacle::new(Point2::new(4.0, -0.15), 0.3).expect("valid"),
    ];
    let path = Path::from_points(
        [Point2::new(0.0, 0.0), Point2::new(8.0, 0.3)],
        0.0,
        None,
        0.0,
    );
    (s, obstacles, path)
}

/// The horizon bench's scene (`benches/horizon.rs`): settings, obstacles and path: `count` obstacles alternating 0.1 m
/// either side of a straight 16 m path, 2 m apart from x = 2.
pub fn horizon_scene(
    model: &dyn RobotModel,
    n: usize,
    count: usize,
) -> (MpcSettings, Vec<Obstacle>, Path) {
    let mut s = MpcSettings::defaults_for(model);
    s.horizon = n;
    s.dt = 5.0 / n as f64;
    let obstacles = (0..count)
        .map(|j| {
            let side = if j % 2 == 0 { 0.1 } else { -0.15 };
            Obstacle::new(Point2::new(2.0 + 2.0 * j as f64, side), 0.3).expect("valid")
        })
        .collect();
    let path = Path::from_points(
        [Point2::new(0.0, 0.0), Point2::new(16.0, 0.0)],
        0.0,
        None,
        0.0,
    );
    (s, obstacles, path)
}

/// `count` consecutive ticks of a closed loop with a perfect model (run
/// once on `riccati`, linear in N): each tick starts at the previous
/// prediction's first state, the reference from its projection on the path.
pub fn horizon_ticks(
    model: &Arc<dyn RobotModel>,
    s: &MpcSettings,
    obstacles: &[Obstacle],
    path: &Path,
    count: usize,
) -> Vec<Tick> {
    let mut t = Backend::RICCATI
        .build(model.clone(), s.clone())
        .expect("valid settings");
    let mut x = [0.0f64; 3];
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let start = Point2::new(x[0].max(0.0), 0.0);
        let rest = Path::from_points([start, path.points[1]], x[2], None, 0.0);
        let reference =
            Reference::along_path(&rest, None, x[2], &s.sampling(1.0, model.input_dim()));
        let next = match t.solve(&x, &reference, obstacles) {
            Ok(sol) if sol.status.is_success() => sol.x[0],
            _ => x,
        };
        out.push((x, reference));
        x = next;
    }
    out
}

/// `count` consecutive ticks of a closed loop with a perfect model, run once
/// with Clarabel's LMPC: each tick starts at the previous prediction's first
/// state, on the path's reference from the nearest point on.
#[must_use]
pub fn mpc_ticks(n: usize, count: usize) -> Vec<Tick> {
    let (s, obstacles, path) = mpc_scene(n);
    let mut tracker = Backend::CLARABEL
        .build(Arc::new(Humanoid::new()), s.clone())
        .expect("valid settings");
    let mut x = [0.0, 0.0, 0.0];
    let mut ticks = Vec::with_capacity(count);
    for _ in 0..count {
        // Reference from the robot's projection on the straight path.
        let (a, b) = (path.points[0], path.points[1]);
        let d = (b - a) / (b - a).norm();
        let t = (Point2::new(x[0], x[1]) - a).dot(&d).max(0.0);
        let start = a + d * t;
        let rest = Path::from_points([start, b], x[2], None, 0.0);
        let reference = Reference::along_path(
            &rest,
            None,
            x[2],
            &Sampling {
                v_nom: 1.0,
                dt: s.dt,
                horizon: n,
                input_dim: 3,
            },
        );
        let next = match tracker.solve(&x, &reference, &obstacles) {
            Ok(sol) if sol.status.is_success() => sol.x[0],
            _ => x,
        };
        ticks.push((x, reference));
        x = next;
    }
    ticks
}

/// The perception an example runs with, from the `PERCEPTION` environment
/// variable: `perfect` (no noise, all-seeing), `nonoise` (no noise, the
/// default field of view and dropouts), else the default.
#[must_use]
pub fn perception_from_env() -> sidestep_sim::Perception {
    use sidestep_sim::Perception;
    match std::env::var("PERCEPTION").as_deref() {
        Ok("perfect") => Perception::perfect(),
        Ok("nonoise") => Perception {
            pose_sigma: 0.0,
            heading_sigma: 0.0,
            obstacle_sigma: 0.0,
            ..Perception::default()
        },
        _ => Perception::default(),
    }
}

/// The example's command-line arguments that parse as numbers, in order
/// (the others skipped).
#[must_use]
pub fn numeric_args() -> Vec<u64> {
    std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect()
}

/// `EPISODES SEED...` from the command line: the episodes of each block
/// and the blocks' first seeds, `episodes` and `seeds` when not given.
#[must_use]
pub fn episodes_and_seeds(episodes: u64, seeds: &[u64]) -> (u64, Vec<u64>) {
    let args = numeric_args();
    let episodes = args.first().copied().unwrap_or(episodes);
    let seeds = if args.len() > 1 {
        args[1..].to_vec()
    } else {
        seeds.to_vec()
    };
    (episodes, seeds)
}

/// Keeps the labelled variants whose labels start with one of the
/// comma-separated prefixes in the `ONLY` environment variable (all when
/// it is unset).
pub fn keep_only<T>(variants: &mut Vec<(String, T)>) {
    keep_labelled("ONLY", variants);
}

/// Keeps the labelled entries whose labels start with one of the
/// comma-separated prefixes in the environment variable `var` (all when it
/// is unset).
pub fn keep_labelled<T>(var: &str, entries: &mut Vec<(String, T)>) {
    if let Ok(only) = std::env::var(var) {
        entries.retain(|(l, _)| only.split(',').any(|o| l.starts_with(o)));
    }
}
