//! The closed loop's answer to a failed solve (SPEC §5).

use crate::MpcSolution;
use sidestep_robot::Bounds;

/// What to apply when a solve fails: the last good solution's input for the
/// time elapsed since it was computed, `u_prev[⌊elapsed / dt⌋]`, and once
/// that runs out the input within the bounds closest to zero.
///
/// ```
/// use sidestep_mpc::Fallback;
/// use sidestep_robot::{Bounds, Humanoid, RobotModel};
///
/// let mut fb = Fallback::new(&Humanoid::new().default_bounds(), 0.25);
/// fb.remember(&[1.0, 0.0, 0.1, 0.9, 0.0, 0.2], 3); // a good 2-step solution
/// assert_eq!(fb.input(0.3), &[0.9, 0.0, 0.2]);   // second step
/// assert_eq!(fb.input(0.6), &[0.0, 0.0, 0.0]);   // ran out: closest to zero
/// assert_eq!(fb.count(), 2);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Fallback {
    dt: f64,
    last: Vec<f64>,
    input_dim: usize,
    safe: Vec<f64>,
    count: u32,
}

impl Fallback {
    /// A fallback for input `bounds` and sample time `dt`.
    #[must_use]
    pub fn new(bounds: &Bounds, dt: f64) -> Self {
        Self {
            dt,
            last: Vec::new(),
            input_dim: bounds.len(),
            safe: bounds.closest_to_zero(),
            count: 0,
        }
    }

    /// Records the inputs of a successful solve (step-major, `input_dim` each).
    pub fn remember(&mut self, u: &[f64], input_dim: usize) {
        self.last.clear();
        self.last.extend_from_slice(u);
        self.input_dim = input_dim;
    }

    /// Records `solution` when it succeeded; returns whether it did.
    pub fn observe(&mut self, solution: &MpcSolution, input_dim: usize) -> bool {
        let ok = solution.status.is_success();
        if ok {
            self.remember(&solution.u, input_dim);
        }
        ok
    }

    /// The input to apply after a failure, `elapsed` seconds after the last
    /// good solution was computed; counts the fallback.
    pub fn input(&mut self, elapsed: f64) -> &[f64] {
        self.count += 1;
        let k = if elapsed.is_finite() && elapsed >= 0.0 {
            (elapsed / self.dt).floor() as usize
        } else {
            usize::MAX
        };
        let m = self.input_dim;
        if m > 0 && k < self.last.len() / m {
            &self.last[k * m..(k + 1) * m]
        } else {
            &self.safe
        }
    }

    /// Fallbacks used so far.
    #[must_use]
    pub fn count(&self) -> u32 {
        self.count
    }
}
