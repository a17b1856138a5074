//! Robot models of sidestep (SPEC §4): the discrete kinematics
//! `X_{k+1} = f_d(X_k, u_k)` and their Jacobians, for the ARTEMIS
//! [`Humanoid`] (body-frame `v_x, v_y, ω`) and a [`Unicycle`] (`v, ω`).
//!
//! The MPC works through the [`RobotModel`] trait, so a team adds a model by
//! implementing it. Here a differential drive whose wheel speeds are inputs:
//!
//! ```
//! use nalgebra::Matrix3;
//! use sidestep_robot::{Bounds, RobotModel, State};
//!
//! /// Differential drive, inputs = left and right wheel speeds (m/s).
//! struct DiffDrive { track: f64 }
//!
//! impl RobotModel for DiffDrive {
//!     fn name(&self) -> &str { "diff-drive" }
//!     fn input_dim(&self) -> usize { 2 }
//!     fn radius(&self) -> f64 { 0.25 }
//!     fn default_bounds(&self) -> Bounds {
//!         Bounds::new(vec![-1.0, -1.0], vec![1.0, 1.0]).expect("ordered")
//!     }
//!     fn step(&self, x: &State, u: &[f64], dt: f64) -> State {
//!         let (v, w) = ((u[0] + u[1]) / 2.0, (u[1] - u[0]) / self.track);
//!         [x[0] + v * x[2].cos() * dt, x[1] + v * x[2].sin() * dt, x[2] + w * dt]
//!     }
//!     fn jacobians(&self, x: &State, u: &[f64], dt: f64) -> (Matrix3<f64>, Matrix3<f64>) {
//!         let v = (u[0] + u[1]) / 2.0;
//!         let (s, c) = x[2].sin_cos();
//!         let mut a = Matrix3::identity();
//!         a[(0, 2)] = -v * s * dt;
//!         a[(1, 2)] = v * c * dt;
//!         let mut b = Matrix3::zeros(); // third column unused: two inputs
//!         for j in 0..2 {
//!             b[(0, j)] = 0.5 * c * dt;
//!             b[(1, j)] = 0.5 * s * dt;
//!         }
//!         b[(2, 0)] = -dt / self.track;
//!         b[(2, 1)] = dt / self.track;
//!         (a, b)
//!     }
//! }
//!
//! let robot = DiffDrive { track: 0.4 };
//! assert_eq!(robot.step(&[0.0, 0.0, 0.0], &[1.0, 1.0], 0.5), [0.5, 0.0, 0.0]);
//! // The library checks any model's Jacobians against finite differences:
//! assert!(sidestep_robot::jacobian_error(&robot, &[0.1, 0.2, 0.3], &[0.4, 0.7], 0.25) < 1e-7);
//! ```
#![deny(missing_docs)]

use nalgebra::{Matrix3, Matrix6};
use std::sync::Arc;

/// Dimension of the state `X = (x, y, θ)` shared by every model.
pub const STATE_DIM: usize = 3;

/// The most inputs a model may have: a planar robot has three degrees of
/// freedom, so three velocity inputs span every motion it can make. The
/// Jacobian `B` is a 3 × 3 matrix whose columns past
/// [`RobotModel::input_dim`] are zero.
pub const MAX_INPUTS: usize = 3;

/// The state `X = (x, y, θ)`.
pub type State = [f64; STATE_DIM];

/// Errors of the model constructors, naming the bad field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// Bounds of different lengths.
    #[error("u_min has {min} entries but u_max has {max}")]
    BoundsLength {
        /// Length of `u_min`.
        min: usize,
        /// Length of `u_max`.
        max: usize,
    },
    /// A bound is NaN, or `u_min[i] > u_max[i]`.
    #[error("u_min[{index}] = {min} must be <= u_max[{index}] = {max} (and neither NaN)")]
    BoundsOrder {
        /// Input index.
        index: usize,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// A radius is negative or not finite.
    #[error("robot.radius must be finite and >= 0, got {0}")]
    Radius(f64),
    /// An unknown model name.
    #[error("robot.model: unknown model {0:?} (expected humanoid or unicycle)")]
    UnknownModel(String),
}

/// Box bounds on the input, `u_min ≤ u ≤ u_max` element-wise.
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    min: Vec<f64>,
    max: Vec<f64>,
}

impl Bounds {
    /// Validated bounds (infinite entries allowed, NaN not).
    ///
    /// # Errors
    /// [`RobotError::BoundsLength`] or [`RobotError::BoundsOrder`].
    pub fn new(min: Vec<f64>, max: Vec<f64>) -> Result<Self, RobotError> {
        if min.len() != max.len() {
            return Err(RobotError::BoundsLength {
                min: min.len(),
                max: max.len(),
            });
        }
        for (index, (&lo, &hi)) in min.iter().zip(&max).enumerate() {
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(RobotError::BoundsOrder {
                    index,
                    min: lo,
                    max: hi,
                });
            }
        }
        Ok(Self { min, max })
    }

    /// Lower bounds.
    #[must_use]
    pub fn min(&self) -> &[f64] {
        &self.min
    }

    /// Upper bounds.
    #[must_use]
    pub fn max(&self) -> &[f64] {
        &self.max
    }

    /// Number of inputs.
    #[must_use]
    pub fn len(&self) -> usize {
        self.min.len()
    }

    /// No inputs at all.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.min.is_empty()
    }

    /// The input within the bounds closest to zero (the closed loop's last
    /// resort, SPEC §5).
    #[must_use]
    pub fn closest_to_zero(&self) -> Vec<f64> {
        self.min
            .iter()
            .zip(&self.max)
            .map(|(&lo, &hi)| 0.0f64.clamp(lo, hi))
            .collect()
    }
}

/// Which derivatives of a model's `f_d` can be non-zero, over the
/// variables `v = (X, u)` (state first, then the inputs; `3 + MAX_INPUTS`
/// columns, those past `3 + input_dim` unused): `jacobian[i][j]` for
/// `∂f_d,i/∂v_j`, `curvature[a][b]` for `∂²f_d,i/∂v_a∂v_b` of any `i`. The
/// sparse NMPC leaves the others out of its Jacobian and Hessian. A
/// structure that says "maybe" everywhere ([`Structure::dense`], the
/// default) is right for any model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Structure {
    /// Structural non-zeros of `[A B]`.
    pub jacobian: [[bool; STATE_DIM + MAX_INPUTS]; STATE_DIM],
    /// Structural non-zeros of the curvature `∇²f_d,i`, symmetric.
    pub curvature: [[bool; STATE_DIM + MAX_INPUTS]; STATE_DIM + MAX_INPUTS],
}

impl Structure {
    /// Every derivative may be non-zero.
    #[must_use]
    pub fn dense() -> Self {
        Self {
            jacobian: [[true; STATE_DIM + MAX_INPUTS]; STATE_DIM],
            curvature: [[true; STATE_DIM + MAX_INPUTS]; STATE_DIM + MAX_INPUTS],
        }
    }

    /// `X⁺ = X + Rot(θ) B u dt`-type kinematics: each position row depends
    /// on itself, θ and `planar` inputs, θ on itself and `turn`; the
    /// curvature couples θ with θ and with the `planar` inputs.
    fn kinematic(planar: &[usize], turn: usize) -> Self {
        let mut s = Self {
            jacobian: [[false; STATE_DIM + MAX_INPUTS]; STATE_DIM],
            curvature: [[false; STATE_DIM + MAX_INPUTS]; STATE_DIM + MAX_INPUTS],
        };
        for i in 0..2 {
            s.jacobian[i][i] = true;
            s.jacobian[i][2] = true;
            for &u in planar {
                s.jacobian[i][STATE_DIM + u] = true;
            }
        }
        s.jacobian[2][2] = true;
        s.jacobian[2][STATE_DIM + turn] = true;
        s.curvature[2][2] = true;
        for &u in planar {
            s.curvature[2][STATE_DIM + u] = true;
            s.curvature[STATE_DIM + u][2] = true;
        }
        s
    }
}

/// A robot's discrete kinematics over the state `X = (x, y, θ)`.
///
/// Implementations must be cheap and allocation-free: the MPC calls them for
/// every stage of every solve.
pub trait RobotModel: Send + Sync {
    /// Short name, as in the files (`humanoid`, `unicycle`).
    fn name(&self) -> &str;

    /// Number of inputs.
    fn input_dim(&self) -> usize;

    /// Radius of the robot's disc (m), added to every obstacle radius.
    fn radius(&self) -> f64;

    /// Default input bounds.
    fn default_bounds(&self) -> Bounds;

    /// `f_d(x, u)` over one sample time `dt`.
    fn step(&self, x: &State, u: &[f64], dt: f64) -> State;

    /// `A = ∂f_d/∂X` (3 × 3) and `B = ∂f_d/∂u` (3 × [`MAX_INPUTS`], the
    /// columns past `input_dim` zero) at `(x, u)`.
    fn jacobians(&self, x: &State, u: &[f64], dt: f64) -> (Matrix3<f64>, Matrix3<f64>);

    /// Which derivatives of `f_d` can be non-zero ([`Structure`]); the
    /// default says all may be.
    fn structure(&self) -> Structure {
        Structure::dense()
    }

    /// `Σ_i w_i ∇²f_d,i(x, u)` over `v = (X, u)`, in the top-left
    /// `(3 + input_dim)` square of a 6 × 6 matrix (zero elsewhere): the
    /// curvature an exact-Hessian SQP needs. The default differentiates
    /// [`RobotModel::jacobians`] by central differences (error ~1e-8).
    fn weighted_hessian(&self, x: &State, u: &[f64], dt: f64, w: &[f64; 3]) -> Matrix6<f64> {
        let m = self.input_dim();
        let nv = STATE_DIM + m;
        let h = 1e-5;
        let mut out = Matrix6::zeros();
        let (mut xv, mut uv) = (*x, [0.0; MAX_INPUTS]);
        uv[..m].copy_from_slice(&u[..m]);
        for b in 0..nv {
            let bump = |xv: &mut State, uv: &mut [f64; MAX_INPUTS], d: f64| {
                if b < STATE_DIM {
                    xv[b] += d
                } else {
                    uv[b - STATE_DIM] += d
                }
            };
            bump(&mut xv, &mut uv, h);
            let (ap, bp) = self.jacobians(&xv, &uv[..m], dt);
            bump(&mut xv, &mut uv, -2.0 * h);
            let (am, bm) = self.jacobians(&xv, &uv[..m], dt);
            bump(&mut xv, &mut uv, h);
            for a in 0..nv {
                let mut acc = 0.0;
                for i in 0..STATE_DIM {
                    let (p, q) = if a < STATE_DIM {
                        (ap[(i, a)], am[(i, a)])
                    } else {
                        (bp[(i, a - STATE_DIM)], bm[(i, a - STATE_DIM)])
                    };
                    acc += w[i] * (p - q) / (2.0 * h);
                }
                out[(a, b)] = acc;
            }
        }
        // Symmetrise.
        for a in 0..nv {
            for b in (a + 1)..nv {
                let v = 0.5 * (out[(a, b)] + out[(b, a)]);
                out[(a, b)] = v;
                out[(b, a)] = v;
            }
        }
        out
    }
}

/// The ARTEMIS humanoid: body-frame velocities `u = (v_x, v_y, ω)`,
/// `X⁺ = X + Rot(θ) u dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Humanoid {
    radius: f64,
}

/// A unicycle: `u = (v, ω)`, no sideways motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unicycle {
    radius: f64,
}

macro_rules! with_radius {
    ($t:ident) => {
        impl $t {
            /// The model with the default radius 0.3 m.
            #[must_use]
            pub fn new() -> Self {
                Self { radius: 0.3 }
            }

            /// The model with another radius.
            ///
            /// # Errors
            /// [`RobotError::Radius`] for a negative or non-finite radius.
            pub fn with_radius(radius: f64) -> Result<Self, RobotError> {
                if radius.is_finite() && radius >= 0.0 {
                    Ok(Self { radius })
                } else {
                    Err(RobotError::Radius(radius))
                }
            }
        }

        impl Default for $t {
            fn default() -> Self {
                Self::new()
            }
        }
    };
}
with_radius!(Humanoid);
with_radius!(Unicycle);

impl RobotModel for Humanoid {
    fn name(&self) -> &str {
        "humanoid"
    }
    fn input_dim(&self) -> usize {
        3
    }
    fn radius(&self) -> f64 {
        self.radius
    }
    fn default_bounds(&self) -> Bounds {
        Bounds {
            min: vec![-0.5, -0.3, -1.5],
            max: vec![2.0, 0.3, 1.5],
        }
    }
    fn step(&self, x: &State, u: &[f64], dt: f64) -> State {
        let (s, c) = x[2].sin_cos();
        [
            x[0] + (c * u[0] - s * u[1]) * dt,
            x[1] + (s * u[0] + c * u[1]) * dt,
            x[2] + u[2] * dt,
        ]
    }
    fn jacobians(&self, x: &State, u: &[f64], dt: f64) -> (Matrix3<f64>, Matrix3<f64>) {
        let (s, c) = x[2].sin_cos();
        let mut a = Matrix3::identity();
        a[(0, 2)] = (-s * u[0] - c * u[1]) * dt;
        a[(1, 2)] = (c * u[0] - s * u[1]) * dt;
        let mut b = Matrix3::zeros();
        b[(0, 0)] = c * dt;
        b[(0, 1)] = -s * dt;
        b[(1, 0)] = s * dt;
        b[(1, 1)] = c * dt;
        b[(2, 2)] = dt;
        (a, b)
    }
    /// Analytic: only θ couples, with itself and with `v_x`, `v_y`.
    fn structure(&self) -> Structure {
        Structure::kinematic(&[0, 1], 2)
    }
    fn weighted_hessian(&self, x: &State, u: &[f64], dt: f64, w: &[f64; 3]) -> Matrix6<f64> {
        let (s, c) = x[2].sin_cos();
        let mut out = Matrix6::zeros();
        out[(2, 2)] = (w[0] * (-c * u[0] + s * u[1]) + w[1] * (-s * u[0] - c * u[1])) * dt;
        let tvx = (-w[0] * s + w[1] * c) * dt;
        let tvy = (-w[0] * c - w[1] * s) * dt;
        out[(2, 3)] = tvx;
        out[(3, 2)] = tvx;
        out[(2, 4)] = tvy;
        out[(4, 2)] = tvy;
        out
    }
}

impl RobotModel for Unicycle {
    fn name(&self) -> &str {
        "unicycle"
    }
    fn input_dim(&self) -> usize {
        2
    }
    fn radius(&self) -> f64 {
        self.radius
    }
    fn default_bounds(&self) -> Bounds {
        Bounds {
            min: vec![-0.5, -1.5],
            max: vec![2.0, 1.5],
        }
    }
    fn step(&self, x: &State, u: &[f64], dt: f64) -> State {
        let (s, c) = x[2].sin_cos();
        [x[0] + c * u[0] * dt, x[1] + s * u[0] * dt, x[2] + u[1] * dt]
    }
    fn jacobians(&self, x: &State, u: &[f64], dt: f64) -> (Matrix3<f64>, Matrix3<f64>) {
        let (s, c) = x[2].sin_cos();
        let mut a = Matrix3::identity();
        a[(0, 2)] = -s * u[0] * dt;
        a[(1, 2)] = c * u[0] * dt;
        let mut b = Matrix3::zeros();
        b[(0, 0)] = c * dt;
        b[(1, 0)] = s * dt;
        b[(2, 1)] = dt;
        (a, b)
    }
    /// Analytic: only θ couples, with itself and with `v`.
    fn structure(&self) -> Structure {
        Structure::kinematic(&[0], 1)
    }
    fn weighted_hessian(&self, x: &State, u: &[f64], dt: f64, w: &[f64; 3]) -> Matrix6<f64> {
        let (s, c) = x[2].sin_cos();
        let mut out = Matrix6::zeros();
        out[(2, 2)] = (-w[0] * c - w[1] * s) * u[0] * dt;
        let tv = (-w[0] * s + w[1] * c) * dt;
        out[(2, 3)] = tv;
        out[(3, 2)] = tv;
        out
    }
}

/// A model by name (`humanoid` or `unicycle`) with an optional radius.
///
/// # Errors
/// [`RobotError::UnknownModel`] or [`RobotError::Radius`].
pub fn model_by_name(name: &str, radius: Option<f64>) -> Result<Arc<dyn RobotModel>, RobotError> {
    match name {
        "humanoid" => Ok(Arc::new(match radius {
            Some(r) => Humanoid::with_radius(r)?,
            None => Humanoid::new(),
        })),
        "unicycle" => Ok(Arc::new(match radius {
            Some(r) => Unicycle::with_radius(r)?,
            None => Unicycle::new(),
        })),
        other => Err(RobotError::UnknownModel(other.to_owned())),
    }
}

/// Largest absolute difference between a model's analytic Jacobians and
/// central finite differences (step 1e-6) of its `step` at `(x, u)`: a check
/// for models written by users.
#[must_use]
pub fn jacobian_error(model: &dyn RobotModel, x: &State, u: &[f64], dt: f64) -> f64 {
    let m = model.input_dim();
    let (a, b) = model.jacobians(x, u, dt);
    let h = 1e-6;
    let mut worst = 0.0f64;
    for j in 0..STATE_DIM {
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += h;
        xm[j] -= h;
        let (plus, minus) = (model.step(&xp, u, dt), model.step(&xm, u, dt));
        for i in 0..STATE_DIM {
            worst = worst.max(((plus[i] - minus[i]) / (2.0 * h) - a[(i, j)]).abs());
        }
    }
    for j in 0..m {
        let (mut up, mut um) = (u.to_vec(), u.to_vec());
        up[j] += h;
        um[j] -= h;
        let (plus, minus) = (model.step(x, &up, dt), model.step(x, &um, dt));
        for i in 0..STATE_DIM {
            worst = worst.max(((plus[i] - minus[i]) / (2.0 * h) - b[(i, j)]).abs());
        }
    }
    // Columns past the inputs must be zero.
    for j in m..MAX_INPUTS {
        for i in 0..STATE_DIM {
            worst = worst.max(b[(i, j)].abs());
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    proptest! {
        #[test]
        fn jacobians_match_finite_differences(
            x in proptest::array::uniform3(-5.0..5.0f64),
            u in proptest::array::uniform3(-2.0..2.0f64),
            dt in 0.01..0.5f64,
        ) {
            prop_assert!(jacobian_error(&Humanoid::new(), &x, &u, dt) < 1e-7);
            prop_assert!(jacobian_error(&Unicycle::new(), &x, &u[..2], dt) < 1e-7);
        }

        #[test]
        fn unicycle_never_moves_sideways(
            x in proptest::array::uniform3(-5.0..5.0f64),
            u in proptest::array::uniform2(-2.0..2.0f64),
        ) {
            let next = Unicycle::new().step(&x, &u, 0.25);
            // Displacement is along the heading: its body-frame y component is zero.
            let (dx, dy) = (next[0] - x[0], next[1] - x[1]);
            prop_assert!((-x[2].sin() * dx + x[2].cos() * dy).abs() < 1e-12);
        }
    }

    #[test]
    fn weighted_hessian_by_hand() {
        // Humanoid: ∂²x⁺/∂θ² = (−cos θ v_x + sin θ v_y) dt, ∂²x⁺/∂θ∂v_x = −sin θ dt.
        let (x, u, dt) = ([0.0, 0.0, 0.7], [1.2, -0.4, 0.3], 0.25);
        let h = Humanoid::new().weighted_hessian(&x, &u, dt, &[1.0, 0.0, 0.0]);
        let (s, c) = 0.7f64.sin_cos();
        assert!((h[(2, 2)] - (-c * 1.2 + s * -0.4) * dt).abs() < 1e-7);
        assert!((h[(2, 3)] + s * dt).abs() < 1e-7 && (h[(3, 2)] + s * dt).abs() < 1e-7);
        assert!((h[(2, 4)] + c * dt).abs() < 1e-7);
        assert!(h[(0, 0)].abs() < 1e-9 && h[(3, 3)].abs() < 1e-9);
    }

    /// Every derivative a model's structure leaves out is zero, at random
    /// points (SplitMix-style seeds): the Jacobians and the curvature of
    /// each state row.
    #[test]
    fn the_structures_cover_every_non_zero_derivative() {
        let models: [&dyn RobotModel; 2] = [&Humanoid::new(), &Unicycle::new()];
        for model in models {
            let st = model.structure();
            let m = model.input_dim();
            let mut seed = 0x9E37_79B9_7F4A_7C15u64;
            let mut next = || {
                seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
            };
            let mut seen = Structure::dense();
            seen.jacobian = [[false; 6]; 3];
            seen.curvature = [[false; 6]; 6];
            for _ in 0..50 {
                let x = [next(), next(), next() * 3.0];
                let u: Vec<f64> = (0..m).map(|_| next()).collect();
                let (a, b) = model.jacobians(&x, &u, 0.25);
                for i in 0..3 {
                    for j in 0..3 + m {
                        let v = if j < 3 { a[(i, j)] } else { b[(i, j - 3)] };
                        seen.jacobian[i][j] |= v != 0.0;
                    }
                    let mut w = [0.0; 3];
                    w[i] = 1.0;
                    let h = model.weighted_hessian(&x, &u, 0.25, &w);
                    for a in 0..3 + m {
                        for b in 0..3 + m {
                            seen.curvature[a][b] |= h[(a, b)] != 0.0;
                        }
                    }
                }
            }
            // What is seen is in the structure, and the structure is tight.
            assert_eq!(seen, st, "{}", model.name());
        }
        let dense = FdOnly(Humanoid::new()).structure();
        assert_eq!(dense, Structure::dense());
    }

    /// A model that keeps the trait's finite-difference `weighted_hessian`.
    struct FdOnly<M: RobotModel>(M);
    impl<M: RobotModel> RobotModel for FdOnly<M> {
        fn name(&self) -> &str {
            "fd"
        }
        fn input_dim(&self) -> usize {
            self.0.input_dim()
        }
        fn radius(&self) -> f64 {
            self.0.radius()
        }
        fn default_bounds(&self) -> Bounds {
            self.0.default_bounds()
        }
        fn step(&self, x: &State, u: &[f64], dt: f64) -> State {
            self.0.step(x, u, dt)
        }
        fn jacobians(&self, x: &State, u: &[f64], dt: f64) -> (Matrix3<f64>, Matrix3<f64>) {
            self.0.jacobians(x, u, dt)
        }
    }

    #[test]
    fn analytic_weighted_hessians_match_finite_differences() {
        let (x, dt, w) = ([0.4, -1.0, 2.1], 0.25, [0.7, -1.3, 0.4]);
        type Case = (Arc<dyn RobotModel>, Arc<dyn RobotModel>, Vec<f64>);
        let cases: [Case; 2] = [
            (
                Arc::new(Humanoid::new()),
                Arc::new(FdOnly(Humanoid::new())),
                vec![1.1, -0.2, 0.6],
            ),
            (
                Arc::new(Unicycle::new()),
                Arc::new(FdOnly(Unicycle::new())),
                vec![0.9, -0.8],
            ),
        ];
        for (exact, fd, u) in cases {
            let h1 = exact.weighted_hessian(&x, &u, dt, &w);
            let h2 = fd.weighted_hessian(&x, &u, dt, &w);
            assert!((h1 - h2).amax() < 1e-7, "{h1} vs {h2}");
            assert!(h1.amax() > 0.1);
        }
    }

    #[test]
    fn full_turn_in_place_comes_back() {
        for (model, u) in [
            (
                Arc::new(Humanoid::new()) as Arc<dyn RobotModel>,
                vec![0.0, 0.0, 1.0],
            ),
            (Arc::new(Unicycle::new()), vec![0.0, 1.0]),
        ] {
            let mut x = [1.0, -2.0, 0.3];
            let steps = 100;
            let dt = 2.0 * PI / steps as f64;
            for _ in 0..steps {
                x = model.step(&x, &u, dt);
            }
            assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] + 2.0).abs() < 1e-12);
            assert!((x[2] - (0.3 + 2.0 * PI)).abs() < 1e-12);
        }
    }

    #[test]
    fn humanoid_moves_in_the_body_frame() {
        let next = Humanoid::new().step(&[0.0, 0.0, PI / 2.0], &[1.0, 0.5, 0.0], 2.0);
        // Facing +y: forward is +y, left is −x.
        assert!((next[0] + 1.0).abs() < 1e-12 && (next[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn bounds_and_names_are_validated() {
        assert!(matches!(
            Bounds::new(vec![1.0], vec![0.0]),
            Err(RobotError::BoundsOrder { index: 0, .. })
        ));
        assert!(Bounds::new(vec![1.0], vec![]).is_err());
        let b = Bounds::new(vec![0.2, -1.0], vec![1.0, 1.0]).unwrap();
        assert_eq!(b.closest_to_zero(), vec![0.2, 0.0]);
        assert!(model_by_name("tank", None).is_err());
        assert!(Humanoid::with_radius(-1.0).is_err());
        assert_eq!(model_by_name("unicycle", Some(0.2)).unwrap().radius(), 0.2);
        assert_eq!(Humanoid::new().default_bounds().max(), &[2.0, 0.3, 1.5]);
    }
}
