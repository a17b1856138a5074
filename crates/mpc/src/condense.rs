//! Condensing: the states eliminated through the (linearised) dynamics, so
//! that an optimal-control problem is posed over the inputs and slacks only.
//!
//! Along a trajectory with Jacobians `A_k`, `B_k`, a perturbation of the
//! inputs moves the states by `ΔX_k = S_k Δu` with `S_0 = 0` and
//! `S_{k+1} = A_k S_k + B_k E_k` (`E_k` picks `u_k`). The Gauss–Newton
//! Hessian of the tracking cost is then `2 Σ_k S_kᵀ Q S_k + 2R`, dense in the
//! inputs and of size `m·N`: tens of variables, where a dense solver beats
//! a sparse one.

use nalgebra::{Matrix3, Matrix6};

/// Sensitivities `S_k`, k = 1..N, each 3 × (m·N) row-major; `S_k` is zero
/// beyond column `m·k`. The state Jacobians `A_k` are kept for the Hessian.
#[derive(Debug, Clone, Default)]
pub(crate) struct Sensitivities {
    n: usize,
    m: usize,
    s: Vec<f64>,
    a: Vec<Matrix3<f64>>,
}

impl Sensitivities {
    pub(crate) fn new(n: usize, m: usize) -> Self {
        Self {
            n,
            m,
            s: vec![0.0; 3 * m * n * n],
            a: vec![Matrix3::zeros(); n],
        }
    }

    /// Inputs in the horizon, `m·N`.
    pub(crate) fn inputs(&self) -> usize {
        self.m * self.n
    }

    /// `S_k` (k = 1..N), 3 rows of `m·N`.
    pub(crate) fn at(&self, k: usize) -> &[f64] {
        let nu = self.inputs();
        &self.s[3 * nu * (k - 1)..3 * nu * k]
    }

    /// Fills `S_1..S_N`; `jacobians(k)` gives the Jacobians `(A, B)` of
    /// step k.
    pub(crate) fn fill(
        &mut self,
        mut jacobians: impl FnMut(usize) -> (Matrix3<f64>, Matrix3<f64>),
    ) {
        let (n, m) = (self.n, self.m);
        let nu = m * n;
        for k in 0..n {
            let (a, b) = jacobians(k);
            self.a[k] = a;
            let (prev, cur) = self.s.split_at_mut(3 * nu * k);
            let cur = &mut cur[..3 * nu];
            cur.fill(0.0);
            if k >= 1 {
                let sp = &prev[3 * nu * (k - 1)..];
                let width = m * k;
                for i in 0..3 {
                    for c in 0..3 {
                        let aic = a[(i, c)];
                        if aic == 0.0 {
                            continue;
                        }
                        let (dst, src) = (
                            &mut cur[i * nu..i * nu + width],
                            &sp[c * nu..c * nu + width],
                        );
                        for (d, s) in dst.iter_mut().zip(src) {
                            *d += aic * s;
                        }
                    }
                }
            }
            for i in 0..3 {
                for c in 0..m {
                    cur[i * nu + k * m + c] = b[(i, c)];
                }
            }
        }
    }

    /// The upper triangle of `2 Σ_k S_kᵀ Q S_k + 2 diag(r…)`, column by column
    /// (`(row, col)` for `col` in `0..m·N`, `row` in `0..=col`), into `out`.
    ///
    /// [`Sensitivities::stage_hessian`] with the blocks `diag(2Q, 2R)`: in
    /// O(N²) rather than O(N³), since every later state's sensitivity to an
    /// earlier input passes through `X_{j+1}`.
    pub(crate) fn gauss_newton(&self, q: &[f64; 3], r: &[f64], out: &mut [f64]) {
        let m = self.m;
        let mut w = Matrix6::zeros();
        for i in 0..3 {
            w[(i, i)] = 2.0 * q[i];
        }
        for i in 0..m {
            w[(3 + i, 3 + i)] = 2.0 * r[i];
        }
        self.stage_hessian(|_| w, out);
    }

    /// The upper triangle of `Σ_k T_kᵀ W_k T_k`, column by column as in
    /// [`Sensitivities::gauss_newton`], where `W_k` (from `w(k)`, k = 0..N)
    /// is step k's symmetric Hessian block over its local variables
    /// `(X_k, u_k)` — states in rows and columns 0..3, inputs in 3..3 + m,
    /// the cross terms `C_k` (inputs × states) below the state block;
    /// `X_0`'s and `u_N`'s parts are ignored — and `T_k = (S_k, E_k)` maps
    /// the inputs to them.
    ///
    /// In O(N²) by the same cost-to-go: with `P_N = Q_N` and
    /// `P_j = Q_j + A_jᵀ P_{j+1} A_j`, input `u_j`'s columns are
    /// `S_{j+1}ᵀ P_{j+1} B_j` plus `R_j` on its own rows and `S_jᵀ C_jᵀ` on
    /// the earlier inputs' rows.
    pub(crate) fn stage_hessian(&self, mut w: impl FnMut(usize) -> Matrix6<f64>, out: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let nu = m * n;
        let mut p = w(n).fixed_view::<3, 3>(0, 0).into_owned();
        for j in (0..n).rev() {
            let wj = w(j);
            // p = P_{j+1}; S_{j+1}'s block j is B_j.
            let s = self.at(j + 1);
            let prev = (j >= 1).then(|| self.at(j));
            for c in 0..m {
                let col = j * m + c;
                let b = [s[col], s[nu + col], s[2 * nu + col]];
                let mut g = [0.0; 3];
                for (r, gr) in g.iter_mut().enumerate() {
                    *gr = p[(r, 0)] * b[0] + p[(r, 1)] * b[1] + p[(r, 2)] * b[2];
                }
                let base = col * (col + 1) / 2;
                let (s0, s1, s2) = (&s[..=col], &s[nu..=nu + col], &s[2 * nu..=2 * nu + col]);
                let column = &mut out[base..=base + col];
                for (row, o) in column.iter_mut().enumerate() {
                    *o = s0[row] * g[0] + s1[row] * g[1] + s2[row] * g[2];
                }
                for a in 0..=c {
                    column[j * m + a] += wj[(3 + a, 3 + c)];
                }
                let cross = [wj[(3 + c, 0)], wj[(3 + c, 1)], wj[(3 + c, 2)]];
                if let Some(sp) = prev.filter(|_| cross != [0.0; 3]) {
                    let (p0, p1, p2) = (
                        &sp[..j * m],
                        &sp[nu..nu + j * m],
                        &sp[2 * nu..2 * nu + j * m],
                    );
                    for (row, o) in column[..j * m].iter_mut().enumerate() {
                        *o += p0[row] * cross[0] + p1[row] * cross[1] + p2[row] * cross[2];
                    }
                }
            }
            if j >= 1 {
                let a = &self.a[j];
                p = wj.fixed_view::<3, 3>(0, 0) + a.transpose() * p * a;
            }
        }
    }

    /// `out += Σ_k S_kᵀ w_k` for per-step state weights `w_k` (k = 1..N).
    pub(crate) fn transpose_apply(&self, w: impl Fn(usize) -> [f64; 3], out: &mut [f64]) {
        let nu = self.inputs();
        for k in 1..=self.n {
            let (sk, wk) = (self.at(k), w(k));
            let width = self.m * k;
            for (i, &wi) in wk.iter().enumerate() {
                if wi == 0.0 {
                    continue;
                }
                for (o, s) in out[..width].iter_mut().zip(&sk[i * nu..i * nu + width]) {
                    *o += wi * s;
                }
            }
        }
    }

    /// `S_k v` for inputs `v` (k = 1..N).
    pub(crate) fn apply(&self, k: usize, v: &[f64]) -> [f64; 3] {
        let nu = self.inputs();
        let (sk, width) = (self.at(k), self.m * k);
        let mut out = [0.0; 3];
        for (i, o) in out.iter_mut().enumerate() {
            *o = sk[i * nu..i * nu + width]
                .iter()
                .zip(&v[..width])
                .map(|(a, b)| a * b)
                .sum();
        }
        out
    }
}

/// The upper-triangle pattern [`Sensitivities::gauss_newton`] fills, for
/// `nu` inputs, followed by the diagonal of `slacks` further variables.
pub(crate) fn dense_upper_pattern(nu: usize, slacks: usize) -> Vec<(usize, usize)> {
    let mut p: Vec<(usize, usize)> = (0..nu).flat_map(|c| (0..=c).map(move |r| (r, c))).collect();
    p.extend((nu..nu + slacks).map(|i| (i, i)));
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensitivities_match_the_recursion_by_hand() {
        // Scalar-like check: A = 2I, B = [1 0; 0 1; 0 0] (m = 2), N = 3:
        // S_1 = [B 0 0], S_2 = [2B B 0], S_3 = [4B 2B B].
        let mut s = Sensitivities::new(3, 2);
        s.fill(|_| {
            let mut b = Matrix3::zeros();
            b[(0, 0)] = 1.0;
            b[(1, 1)] = 1.0;
            (Matrix3::identity() * 2.0, b)
        });
        let s3 = s.at(3);
        assert_eq!(&s3[0..6], &[4.0, 0.0, 2.0, 0.0, 1.0, 0.0]);
        assert_eq!(&s3[6..12], &[0.0, 4.0, 0.0, 2.0, 0.0, 1.0]);
        assert!(s3[12..18].iter().all(|&v| v == 0.0));
        // H = 2 Σ SᵀQS + 2R with Q = (1, 1, 0), r = 0: entry (0, 0) is
        // 2·(1 + 4 + 16) = 42, entry (0, 2) (u_0x with u_1x) 2·(2 + 8) = 20.
        let mut h = vec![0.0; 21];
        s.gauss_newton(&[1.0, 1.0, 0.0], &[0.0, 0.0], &mut h);
        assert_eq!(h[0], 42.0);
        assert_eq!(h[3], 20.0);
        assert_eq!(h[1], 0.0);
        let mut g = vec![0.0; 6];
        s.transpose_apply(|k| [k as f64, 0.0, 0.0], &mut g);
        // Σ_k k·S_k[0,·] = 1·[1 0 0 0 0 0] + 2·[2 0 1 0 0 0] + 3·[4 0 2 0 1 0].
        assert_eq!(g, vec![17.0, 0.0, 8.0, 0.0, 3.0, 0.0]);
        assert_eq!(s.apply(2, &[1.0, 0.0, 1.0, 0.0, 5.0, 5.0]), [3.0, 0.0, 0.0]);
    }

    /// Sensitivities of Jacobians that vary by step, nothing zero: off the
    /// identity `A` grows with the step by `coupling`, `B` turns with it
    /// from `phase`.
    fn varying(n: usize, m: usize, coupling: f64, phase: f64) -> Sensitivities {
        let mut s = Sensitivities::new(n, m);
        s.fill(|k| {
            let f = k as f64;
            let a = Matrix3::from_fn(|i, j| {
                if i == j {
                    1.0
                } else {
                    coupling * (f + 1.0) / (1.0 + (2 * i + j) as f64)
                }
            });
            let b = Matrix3::from_fn(|i, j| {
                0.25 * (phase + 1.0 + 0.3 * f).cos() * (1.0 + i as f64 - 0.5 * j as f64)
            });
            (a, b)
        });
        s
    }
    #[test]
    fn the_stage_block_recursion_matches_the_sum_over_steps() {
        // Varying Jacobians and full, varying stage blocks with cross
        // terms: Σ_k T_kᵀ W_k T_k summed directly against the recursion.
        let (n, m) = (5, 3);
        let s = varying(n, m, 0.2, 0.7);
        let w = |k: usize| {
            let g =
                Matrix6::from_fn(|i, j| ((k + 1) as f64 * 0.37 + (i * 6 + j) as f64 * 0.11).sin());
            g * g.transpose() + Matrix6::identity()
        };
        let nu = n * m;
        let mut h = vec![0.0; nu * (nu + 1) / 2];
        s.stage_hessian(w, &mut h);
        // T_k as a (3 + m) × nu matrix: S_k on top (none for k = 0), E_k
        // below (none for k = N).
        let t = |k: usize, i: usize, col: usize| -> f64 {
            if i < 3 {
                if k == 0 { 0.0 } else { s.at(k)[i * nu + col] }
            } else {
                f64::from(u8::from(k < n && col == k * m + i - 3))
            }
        };
        for col in 0..nu {
            for row in 0..=col {
                let mut want = 0.0;
                for k in 0..=n {
                    let wk = w(k);
                    for a in 0..3 + m {
                        for b in 0..3 + m {
                            want += t(k, a, row) * wk[(a, b)] * t(k, b, col);
                        }
                    }
                }
                let got = h[col * (col + 1) / 2 + row];
                assert!(
                    (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                    "({row}, {col}): {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn the_hessian_recursion_matches_the_sum_over_steps() {
        // Jacobians that vary by step, nothing zero: the O(N²) recursion
        // against 2 Σ_k S_kᵀ Q S_k + 2R summed directly.
        let (n, m) = (6, 3);
        let s = varying(n, m, 0.1, 0.0);
        let (q, r) = ([10.0, 7.0, 1.5], [0.1, 0.2, 0.3]);
        let nu = n * m;
        let mut h = vec![0.0; nu * (nu + 1) / 2];
        s.gauss_newton(&q, &r, &mut h);
        for col in 0..nu {
            for row in 0..=col {
                let mut want = if row == col { 2.0 * r[col % m] } else { 0.0 };
                for k in 1..=n {
                    let sk = s.at(k);
                    want += (0..3)
                        .map(|i| 2.0 * q[i] * sk[i * nu + row] * sk[i * nu + col])
                        .sum::<f64>();
                }
                let got = h[col * (col + 1) / 2 + row];
                assert!(
                    (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                    "({row}, {col}): {got} vs {want}"
                );
            }
        }
    }
}
