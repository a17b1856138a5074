//! Obstacles as constraint rows, once for every form (SPEC §5): which
//! obstacles enter a tick, each one's inflated disc at step k, the LMPC's
//! tangent half-plane of it, and the bounds of an empty slot.

use crate::{MpcSettings, Reference};
use nalgebra::Vector2;
use sidestep_geometry::{EPS, Obstacle};

/// Bound of an empty obstacle slot's all-zero row: ±1e30 (SPEC §5).
pub(crate) const ABSENT: f64 = 1e30;

/// One obstacle at one step: its centre `c_j(k)`, its centre at time 0 and
/// its inflated radius `R_j = r_j + robot radius`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Disc {
    pub(crate) center: Vector2<f64>,
    pub(crate) center0: Vector2<f64>,
    pub(crate) radius: f64,
}

impl Disc {
    /// Obstacle `o` at step `k` for a robot of `robot_radius`.
    pub(crate) fn at(o: &Obstacle, robot_radius: f64, k: usize, dt: f64) -> Self {
        Self {
            center: o.center_at(k as f64 * dt).coords,
            center0: o.center().coords,
            radius: o.radius() + robot_radius,
        }
    }

    /// The disc of slot `slot` at step `k` (`None` for an empty slot):
    /// `selected` lists the tick's obstacles as `(clearance, input index)`.
    pub(crate) fn of_slot(
        obstacles: &[Obstacle],
        selected: &[(f64, usize)],
        slot: usize,
        robot_radius: f64,
        k: usize,
        dt: f64,
    ) -> Option<Self> {
        selected
            .get(slot)
            .map(|&(_, j)| Self::at(&obstacles[j], robot_radius, k, dt))
    }

    /// The LMPC's tangent half-plane `n·p_k + δ ≥ R + n·c` at reference
    /// state `p_ref` (SPEC §5, written with the unit normal): `(n, R + n·c)`.
    /// The normal points from the centre to the reference point, else to
    /// the robot `x0`, else it is the left normal of the reference heading.
    pub(crate) fn half_plane(&self, p_ref: [f64; 3], x0: &[f64; 3]) -> (Vector2<f64>, f64) {
        let n = half_plane_normal(p_ref, x0, self.center, self.center0);
        (n, self.radius + n.dot(&self.center))
    }
}

fn half_plane_normal(
    p_ref: [f64; 3],
    p0: &[f64; 3],
    c: Vector2<f64>,
    c0: Vector2<f64>,
) -> Vector2<f64> {
    let v = Vector2::new(p_ref[0], p_ref[1]) - c;
    if v.norm() >= EPS {
        return v / v.norm();
    }
    let v = Vector2::new(p0[0], p0[1]) - c0;
    if v.norm() >= EPS {
        return v / v.norm();
    }
    Vector2::new(-p_ref[2].sin(), p_ref[2].cos())
}

/// Obstacles that enter the problem (SPEC §5): clearance from the reference
/// at most `obstacle_range` at some step `k = 0..N`. Beyond `max_obstacles`
/// the closest are kept. Writes `(clearance, input index)`, ascending by
/// index.
pub(crate) fn select(
    settings: &MpcSettings,
    robot_radius: f64,
    reference: &Reference,
    obstacles: &[Obstacle],
    out: &mut Vec<(f64, usize)>,
) {
    out.clear();
    for (j, o) in obstacles.iter().enumerate() {
        let clearance = reference
            .x
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let d = Disc::at(o, robot_radius, k, settings.dt);
                (Vector2::new(s[0], s[1]) - d.center).norm() - d.radius
            })
            .fold(f64::INFINITY, f64::min);
        if clearance <= settings.obstacle_range {
            out.push((clearance, j));
        }
    }
    if out.len() > settings.max_obstacles {
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out.truncate(settings.max_obstacles);
    }
    out.sort_by_key(|e| e.1);
}

/// Per (step k = 1..N, slot): the slot's disc at step k as (centre x,
/// centre y, R²), or `None` for an empty slot — the NMPC forms' rows
/// `|p_k − c|² + δ ≥ R²`. `table` holds `n · slots` entries.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fill_disc_table(
    table: &mut [Option<(f64, f64, f64)>],
    obstacles: &[Obstacle],
    selected: &[(f64, usize)],
    n: usize,
    slots: usize,
    radius: f64,
    dt: f64,
) {
    for k in 1..=n {
        for slot in 0..slots {
            table[(k - 1) * slots + slot] = Disc::of_slot(obstacles, selected, slot, radius, k, dt)
                .map(|d| (d.center.x, d.center.y, d.radius * d.radius));
        }
    }
}

/// The slack (m²) that makes the states `states` (X_1..N) feasible for
/// slot `slot` of a [`fill_disc_table`] table.
pub(crate) fn slack_need(
    table: &[Option<(f64, f64, f64)>],
    slots: usize,
    slot: usize,
    states: &[[f64; 3]],
) -> f64 {
    states
        .iter()
        .enumerate()
        .filter_map(|(i, s)| {
            table[i * slots + slot]
                .map(|(cx, cy, r2)| r2 - (s[0] - cx).powi(2) - (s[1] - cy).powi(2))
        })
        .fold(0.0f64, f64::max)
}
