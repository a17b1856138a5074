//! Anderson acceleration of a fixed-point iteration `u ← G(u)` (type II,
//! Walker and Ni 2011): with the residual `f = G(u) − u` and the last
//! `memory` differences of `f` and of `G` as columns ΔF, ΔG, the next
//! point is `G(u) − ΔG γ`, `γ = argmin |f − ΔF γ|`. The stage-wise SQP is
//! such an iteration (G: solve the QP linearised at `u`); without the
//! constraints' and the dynamics' curvature in its Hessian it converges
//! linearly (a step ratio of 0.6–0.75 on the MPC bench's ticks), and the
//! extrapolation takes most of that tail.

/// The largest memory.
pub const MAX_MEMORY: usize = 8;

/// Buffers of [`Anderson`] for points of `len` entries, kept between
/// solves (nothing allocates after [`Anderson::new`]).
#[derive(Debug, Clone)]
pub(crate) struct Anderson {
    memory: usize,
    /// Columns of ΔF and ΔG, `head` the next slot to write, `cols` filled.
    df: Vec<f64>,
    dg: Vec<f64>,
    head: usize,
    cols: usize,
    /// The last residual and G, and |f| (`None` before the first step).
    f: Vec<f64>,
    last_f: Vec<f64>,
    last_g: Vec<f64>,
    last_norm: Option<f64>,
}

impl Anderson {
    /// Acceleration with `memory` ≤ [`MAX_MEMORY`] columns (0: none) for
    /// points of `len` entries.
    pub(crate) fn new(memory: usize, len: usize) -> Self {
        let memory = memory.min(MAX_MEMORY);
        Self {
            memory,
            df: vec![0.0; memory * len],
            dg: vec![0.0; memory * len],
            head: 0,
            cols: 0,
            f: vec![0.0; len],
            last_f: vec![0.0; len],
            last_g: vec![0.0; len],
            last_norm: None,
        }
    }

    /// Forgets the history (a new solve).
    pub(crate) fn reset(&mut self) {
        self.head = 0;
        self.cols = 0;
        self.last_norm = None;
    }

    /// The next point from `u` and `g = G(u)`, into `u`. The history
    /// restarts when |f| did not fall (the iteration left the linear
    /// regime: an active set changed), and that step is plain.
    pub(crate) fn step(&mut self, u: &mut [f64], g: &[f64]) {
        if self.memory == 0 {
            u.copy_from_slice(g);
            return;
        }
        let len = self.f.len();
        for ((f, g), u) in self.f.iter_mut().zip(g).zip(u.iter()) {
            *f = g - u;
        }
        let norm = self.f.iter().map(|v| v * v).sum::<f64>().sqrt();
        match self.last_norm {
            Some(last) if norm < last => {
                let c = self.head;
                for i in 0..len {
                    self.df[c * len + i] = self.f[i] - self.last_f[i];
                    self.dg[c * len + i] = g[i] - self.last_g[i];
                }
                self.head = (self.head + 1) % self.memory;
                self.cols = (self.cols + 1).min(self.memory);
            }
            _ => {
                self.head = 0;
                self.cols = 0;
            }
        }
        self.last_norm = Some(norm);
        self.last_f.copy_from_slice(&self.f);
        self.last_g.copy_from_slice(g);
        // The normal equations ΔFᵀΔF γ = ΔFᵀ f.
        let q = self.cols;
        let mut gram = [[0.0f64; MAX_MEMORY]; MAX_MEMORY];
        let mut gamma = [0.0f64; MAX_MEMORY];
        for a in 0..q {
            let fa = &self.df[a * len..(a + 1) * len];
            for b in 0..=a {
                let fb = &self.df[b * len..(b + 1) * len];
                let v: f64 = fa.iter().zip(fb).map(|(x, y)| x * y).sum();
                gram[a][b] = v;
                gram[b][a] = v;
            }
            gamma[a] = fa.iter().zip(&self.f).map(|(x, y)| x * y).sum();
        }
        if !solve_spd(&mut gram, &mut gamma, q) {
            gamma = [0.0; MAX_MEMORY];
        }
        u.copy_from_slice(g);
        for (a, &ga) in gamma.iter().enumerate().take(q) {
            for (v, d) in u.iter_mut().zip(&self.dg[a * len..(a + 1) * len]) {
                *v -= ga * d;
            }
        }
    }
}

/// Solves the `q × q` symmetric system in place by Cholesky with a ridge
/// of 1e-10 of its trace; false when it is singular even so.
fn solve_spd(g: &mut [[f64; MAX_MEMORY]; MAX_MEMORY], b: &mut [f64; MAX_MEMORY], q: usize) -> bool {
    let ridge = 1e-10 * (0..q).map(|i| g[i][i]).sum::<f64>();
    for j in 0..q {
        let mut d = g[j][j] + ridge;
        for k in 0..j {
            d -= g[j][k] * g[j][k];
        }
        // (NaN fails too.)
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        g[j][j] = d;
        for i in j + 1..q {
            let mut v = g[i][j];
            for k in 0..j {
                v -= g[i][k] * g[j][k];
            }
            g[i][j] = v / d;
        }
    }
    for i in 0..q {
        for k in 0..i {
            b[i] -= g[i][k] * b[k];
        }
        b[i] /= g[i][i];
    }
    for i in (0..q).rev() {
        for k in i + 1..q {
            b[i] -= g[k][i] * b[k];
        }
        b[i] /= g[i][i];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// G(u) = A u + c with A diagonal, rates 0.9 and 0.5: the plain
    /// iteration needs ~130 steps to 1e-6; Anderson(2) solves a 2-D
    /// affine map exactly within memory + 2 steps.
    #[test]
    fn it_solves_an_affine_contraction_in_memory_plus_two_steps() {
        let g = |u: &[f64]| [0.9 * u[0] + 1.0, 0.5 * u[1] - 2.0];
        let fixed = [10.0f64, -4.0];
        let mut plain = [0.0f64, 0.0];
        let mut steps = 0;
        while (plain[0] - fixed[0]).abs().max((plain[1] - fixed[1]).abs()) > 1e-6 {
            plain = g(&plain);
            steps += 1;
        }
        assert!(steps > 100, "{steps}");
        let mut acc = Anderson::new(2, 2);
        let mut u = [0.0, 0.0];
        for _ in 0..4 {
            let gu = g(&u);
            acc.step(&mut u, &gu);
        }
        assert!(
            (u[0] - fixed[0]).abs() < 1e-9 && (u[1] - fixed[1]).abs() < 1e-9,
            "{u:?}"
        );
    }

    #[test]
    fn memory_zero_is_the_plain_iteration() {
        let mut acc = Anderson::new(0, 2);
        let mut u = [1.0, 2.0];
        acc.step(&mut u, &[3.0, 4.0]);
        assert_eq!(u, [3.0, 4.0]);
    }
}
