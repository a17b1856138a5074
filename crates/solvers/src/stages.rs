//! The Riccati recursion of [`crate::RiccatiQp`] on fixed-size stage
//! blocks: `X` states and `U` inputs known at compile time, so every
//! product of a stage unrolls and needs no bounds checks. The solver keeps
//! one [`Stages`] instantiated for its sizes ([`Kernel`]): exact for
//! nx = 3 with nu = 2 or 3 (the MPC's models), padded to 4 × 4 or 8 × 8
//! otherwise (zero dynamics and cost on the padding, identity R, so the
//! padded states and inputs stay zero).

use crate::OcpQp;

/// Stage blocks `X` × `U` and the Riccati factors of one factorisation.
#[derive(Debug, Clone)]
pub(crate) struct Stages<const X: usize, const U: usize> {
    n: usize,
    nx: usize,
    nu: usize,
    /// A_k, B_k (row-major), per stage.
    a: Vec<[[f64; X]; X]>,
    b: Vec<[[f64; U]; X]>,
    /// Q of x_k at block k − 1, S_k (nu × nx; block 0 unused), R_k.
    q: Vec<[[f64; X]; X]>,
    s: Vec<[[f64; X]; U]>,
    r: Vec<[[f64; U]; U]>,
    /// P_k (k = 0 … N; P_0 unused), gains K_k (nu × nx), the Cholesky
    /// factor of H_uu per stage (see [`cholesky`]), and a solve's vectors:
    /// per column its running costate (backward) or state step (forward),
    /// and its feedforward terms, stage-major (`kff[k · columns + c]`).
    p: Vec<[[f64; X]; X]>,
    k: Vec<[[f64; X]; U]>,
    l: Vec<[[f64; U]; U]>,
    run: Vec<[f64; X]>,
    kff: Vec<[f64; U]>,
}

/// The recursion for the solver's stage sizes.
#[derive(Debug, Clone)]
pub(crate) enum Kernel {
    /// nx = 3, nu = 2.
    S32(Stages<3, 2>),
    /// nx = 3, nu = 3.
    S33(Stages<3, 3>),
    /// nx, nu ≤ 4, padded.
    S44(Stages<4, 4>),
    /// nx, nu ≤ 8, padded.
    S88(Stages<8, 8>),
}

/// Largest stage sizes the kernel takes.
pub(crate) const MAX_STAGE: usize = 8;

/// What the barrier adds to a stage: the rows that take part on the
/// state of each block (ascending; block `k`'s at
/// `stage_rows[k]..stage_rows[k + 1]`), their Σ (one per row that takes
/// part) and every row's `C` (flat, nx per row), and Σ of the inputs'
/// bounds (n · nu).
pub(crate) struct Barrier<'a> {
    pub rows: &'a [usize],
    pub stage_rows: &'a [usize],
    pub sigma: &'a [f64],
    pub cg: &'a [f64],
    pub sigma_u: &'a [f64],
}

/// The right-hand sides of LQ solves on one factor, `columns` of them:
/// linear terms of the states (x_1 … x_N) of column `c` at
/// `gx[c · N · nx ..]`; column 0 also has the inputs' linear terms `gu0`
/// and the dynamics offsets `off0` (None: zero), the other columns none
/// (the responses to the global variables). The solutions go to
/// `ox`, `ou` in the same layout (`ou` column `c` at `c · N · nu`).
pub(crate) struct Columns<'a> {
    pub columns: usize,
    pub gx: &'a [f64],
    pub gu0: &'a [f64],
    pub off0: Option<&'a [f64]>,
}

macro_rules! dispatch {
    ($self:ident, $s:ident => $e:expr) => {
        match $self {
            Kernel::S32($s) => $e,
            Kernel::S33($s) => $e,
            Kernel::S44($s) => $e,
            Kernel::S88($s) => $e,
        }
    };
}

impl Kernel {
    /// The kernel for horizon `n` and stage sizes `nx`, `nu` (at most
    /// [`MAX_STAGE`] each; the caller checks), solving up to `columns`
    /// right-hand sides at once.
    pub(crate) fn new(n: usize, nx: usize, nu: usize, columns: usize) -> Self {
        match (nx, nu) {
            (3, 2) => Self::S32(Stages::new(n, nx, nu, columns)),
            (3, 3) => Self::S33(Stages::new(n, nx, nu, columns)),
            _ if nx <= 4 && nu <= 4 => Self::S44(Stages::new(n, nx, nu, columns)),
            _ => Self::S88(Stages::new(n, nx, nu, columns)),
        }
    }

    /// Copies the stage blocks of `qp` (once per solve).
    pub(crate) fn load(&mut self, qp: &OcpQp) {
        dispatch!(self, s => s.load(qp));
    }

    /// Factors with the barrier terms; false on a breakdown of H_uu.
    /// Only the backward recursion's steps `from, from − 1, …, 0` are
    /// redone (`from ≥ N`: all of it, P_N too): the caller knows that the
    /// terms of the later steps (the inputs' Σ of stage k, the rows on the
    /// state x_k for step k) are those of the last factor, which they keep
    /// bit for bit.
    pub(crate) fn factor(&mut self, barrier: &Barrier<'_>, from: usize) -> bool {
        dispatch!(self, s => s.factor(barrier, from))
    }

    /// LQ solves on the factor, every column in one backward and one
    /// forward pass (their recursions are independent chains the
    /// processor overlaps): the steps of x_1 … x_N and of the inputs
    /// into `(ox, ou)`.
    pub(crate) fn solve(&mut self, rhs: &Columns<'_>, ox: &mut [f64], ou: &mut [f64]) {
        dispatch!(self, s => s.solve(rhs, ox, ou));
    }

    /// The states x_1 … x_N from `x0` and the inputs `u` by the dynamics
    /// (offsets `c`).
    pub(crate) fn rollout(&self, x0: &[f64], c: &[f64], u: &[f64], x: &mut [f64]) {
        dispatch!(self, s => s.rollout(x0, c, u, x));
    }

    /// The dynamics' residuals `A x_{k−1} + B u_k + c − x_k` into `r`, and
    /// the largest of them.
    pub(crate) fn dynamics_residual(&self, at: Iterate<'_>, c: &[f64], r: &mut [f64]) -> f64 {
        dispatch!(self, s => s.dynamics_residual(at, c, r))
    }

    /// ∇f of the states (`gx`) and the inputs (`gu`) with linear terms
    /// `qv`, `rv`.
    pub(crate) fn gradients(
        &self,
        at: Iterate<'_>,
        qv: &[f64],
        rv: &[f64],
        gx: &mut [f64],
        gu: &mut [f64],
    ) {
        dispatch!(self, s => s.gradients(at, qv, rv, gx, gu));
    }

    /// The stage costs `Σ ½xᵀQx + qᵀx + ½uᵀRu + rᵀu + uᵀS x_{k}` at the
    /// iterate with linear terms `qv`, `rv` (`OcpQp::objective` without
    /// the global variables, on the fixed-size blocks).
    pub(crate) fn objective(&self, at: Iterate<'_>, qv: &[f64], rv: &[f64]) -> f64 {
        dispatch!(self, s => s.objective(at, qv, rv))
    }

    /// The largest entry of the inputs' stationarity `lu_k + B_kᵀ π_{k+1}`
    /// with the costate from the states' (`π_N = lx_N`, `π_k = lx_k +
    /// A_kᵀ π_{k+1}`), for the Lagrangian's gradients `lx`, `lu`.
    pub(crate) fn dual_residual(&self, lx: &[f64], lu: &[f64]) -> f64 {
        dispatch!(self, s => s.dual_residual(lx, lu))
    }
}

/// An iterate: the fixed initial state, the states x_1 … x_N and the
/// inputs (flat).
#[derive(Clone, Copy)]
pub(crate) struct Iterate<'a> {
    pub x0: &'a [f64],
    pub x: &'a [f64],
    pub u: &'a [f64],
}

/// `v[..len]` from `src[at..at + len]`, the rest zero: a fixed-size copy
/// when the block is not padded (`len` = `N`; a slice copy of `len`
/// elements would be a call to `memcpy`).
#[inline(always)]
fn load<const N: usize>(src: &[f64], at: usize, len: usize) -> [f64; N] {
    if len == N {
        if let Ok(v) = <[f64; N]>::try_from(&src[at..at + N]) {
            return v;
        }
    }
    let mut v = [0.0; N];
    for (d, s) in v.iter_mut().zip(&src[at..at + len]) {
        *d = *s;
    }
    v
}

/// `dst[at..at + len]` from `v[..len]` (see [`load`]).
#[inline(always)]
fn store<const N: usize>(dst: &mut [f64], at: usize, len: usize, v: &[f64; N]) {
    if len == N {
        if let Ok(d) = <&mut [f64; N]>::try_from(&mut dst[at..at + N]) {
            *d = *v;
            return;
        }
    }
    for (d, s) in dst[at..at + len].iter_mut().zip(v) {
        *d = *s;
    }
}

/// aᵀb, summed from the first product (0.0 + x is not x for x = −0, so
/// a sum started at 0.0 keeps one more add on the chain).
#[inline(always)]
fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    let mut s = a[0] * b[0];
    for i in 1..N {
        s += a[i] * b[i];
    }
    s
}

/// M v.
#[inline(always)]
fn mul<const R: usize, const C: usize>(m: &[[f64; C]; R], v: &[f64; C]) -> [f64; R] {
    let mut out = [0.0; R];
    for i in 0..R {
        out[i] = dot(&m[i], v);
    }
    out
}

/// Mᵀ v.
#[inline(always)]
fn mul_t<const R: usize, const C: usize>(m: &[[f64; C]; R], v: &[f64; R]) -> [f64; C] {
    let mut out = [0.0; C];
    for j in 0..C {
        out[j] = m[0][j] * v[0];
    }
    for i in 1..R {
        for j in 0..C {
            out[j] += m[i][j] * v[i];
        }
    }
    out
}

/// In-place Cholesky (lower factor, its diagonal stored inverted: the
/// solves multiply); false when not positive definite.
#[inline(always)]
fn cholesky<const N: usize>(m: &mut [[f64; N]; N]) -> bool {
    for j in 0..N {
        let mut d = m[j][j];
        for k in 0..j {
            d -= m[j][k] * m[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let inv = 1.0 / d.sqrt();
        m[j][j] = inv;
        for i in j + 1..N {
            let mut v = m[i][j];
            for k in 0..j {
                v -= m[i][k] * m[j][k];
            }
            m[i][j] = v * inv;
        }
    }
    true
}

/// Solves L Lᵀ x = b in place with the factor of [`cholesky`].
#[inline(always)]
fn chol_solve<const N: usize>(l: &[[f64; N]; N], b: &mut [f64; N]) {
    for i in 0..N {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i][k] * b[k];
        }
        b[i] = v * l[i][i];
    }
    for i in (0..N).rev() {
        let mut v = b[i];
        for k in i + 1..N {
            v -= l[k][i] * b[k];
        }
        b[i] = v * l[i][i];
    }
}

impl<const X: usize, const U: usize> Stages<X, U> {
    fn new(n: usize, nx: usize, nu: usize, columns: usize) -> Self {
        let xx = [[0.0; X]; X];
        let uu = [[0.0; U]; U];
        let ux = [[0.0; X]; U];
        Self {
            n,
            nx,
            nu,
            a: vec![xx; n],
            b: vec![[[0.0; U]; X]; n],
            q: vec![xx; n],
            s: vec![ux; n],
            r: vec![uu; n],
            p: vec![xx; n + 1],
            k: vec![ux; n],
            l: vec![uu; n],
            run: vec![[0.0; X]; columns],
            kff: vec![[0.0; U]; n * columns],
        }
    }

    fn load(&mut self, qp: &OcpQp) {
        let (nx, nu) = (self.nx, self.nu);
        for k in 0..self.n {
            for i in 0..nx {
                let row = (k * nx + i) * nx;
                self.a[k][i][..nx].copy_from_slice(&qp.a[row..row + nx]);
                self.q[k][i][..nx].copy_from_slice(&qp.q[row..row + nx]);
                let row = (k * nx + i) * nu;
                self.b[k][i][..nu].copy_from_slice(&qp.b[row..row + nu]);
            }
            for i in 0..nu {
                let row = (k * nu + i) * nx;
                self.s[k][i][..nx].copy_from_slice(&qp.s[row..row + nx]);
                let row = (k * nu + i) * nu;
                self.r[k][i][..nu].copy_from_slice(&qp.r[row..row + nu]);
                // Padded inputs: identity, so H_uu stays positive definite.
                for j in nu..U {
                    self.r[k][j][j] = 1.0;
                }
            }
        }
    }

    /// Adds C_bᵀ Σ C_b (the rows of block `block`) to `p`.
    #[inline(always)]
    fn add_rows(&self, p: &mut [[f64; X]; X], barrier: &Barrier<'_>, block: usize) {
        let range = barrier.stage_rows[block]..barrier.stage_rows[block + 1];
        for (&row, &sg) in barrier.rows[range.clone()]
            .iter()
            .zip(&barrier.sigma[range])
        {
            if sg == 0.0 {
                continue;
            }
            let c: [f64; X] = load(barrier.cg, row * self.nx, self.nx);
            for i in 0..X {
                let ci = c[i] * sg;
                for j in 0..X {
                    p[i][j] += ci * c[j];
                }
            }
        }
    }

    fn factor(&mut self, barrier: &Barrier<'_>, from: usize) -> bool {
        let n = self.n;
        if from >= n {
            // P_N = Q_N + C_Nᵀ Σ C_N (x_N at block N − 1).
            let mut pk = self.q[n - 1];
            self.add_rows(&mut pk, barrier, n - 1);
            self.p[n] = pk;
        }
        for k in (0..=from.min(n - 1)).rev() {
            let p1 = &self.p[k + 1];
            let (a, b) = (&self.a[k], &self.b[k]);
            // PB = P B (X × U).
            let mut pb = [[0.0; U]; X];
            for i in 0..X {
                for j in 0..U {
                    let mut v = p1[i][0] * b[0][j];
                    for r in 1..X {
                        v += p1[i][r] * b[r][j];
                    }
                    pb[i][j] = v;
                }
            }
            // H_uu = R + Σ_u + Bᵀ P B.
            let mut h = self.r[k];
            for i in 0..U {
                for j in 0..U {
                    let mut v = b[0][i] * pb[0][j];
                    for r in 1..X {
                        v += b[r][i] * pb[r][j];
                    }
                    h[i][j] += v;
                }
                if i < self.nu {
                    h[i][i] += barrier.sigma_u[k * self.nu + i];
                }
            }
            if !cholesky(&mut h) {
                return false;
            }
            self.l[k] = h;
            if k == 0 {
                break;
            }
            // H_ux = S + Bᵀ P A = S + PBᵀ A (U × X).
            let mut hux = self.s[k];
            for i in 0..U {
                for j in 0..X {
                    let mut v = pb[0][i] * a[0][j];
                    for r in 1..X {
                        v += pb[r][i] * a[r][j];
                    }
                    hux[i][j] += v;
                }
            }
            // K = −H_uu⁻¹ H_ux, column by column.
            let mut gain = [[0.0; X]; U];
            for j in 0..X {
                let mut col = [0.0; U];
                for i in 0..U {
                    col[i] = hux[i][j];
                }
                chol_solve(&h, &mut col);
                for i in 0..U {
                    gain[i][j] = -col[i];
                }
            }
            // P_k = Q + Aᵀ P A + H_uxᵀ K (+ the rows of block k − 1).
            let mut pa = [[0.0; X]; X];
            for i in 0..X {
                for j in 0..X {
                    let mut v = p1[i][0] * a[0][j];
                    for r in 1..X {
                        v += p1[i][r] * a[r][j];
                    }
                    pa[i][j] = v;
                }
            }
            let mut pk = self.q[k - 1];
            for i in 0..X {
                for j in 0..X {
                    let mut v = a[0][i] * pa[0][j];
                    for r in 1..X {
                        v += a[r][i] * pa[r][j];
                    }
                    for r in 0..U {
                        v += hux[r][i] * gain[r][j];
                    }
                    pk[i][j] += v;
                }
            }
            self.add_rows(&mut pk, barrier, k - 1);
            for i in 0..X {
                for j in i + 1..X {
                    let v = 0.5 * (pk[i][j] + pk[j][i]);
                    pk[i][j] = v;
                    pk[j][i] = v;
                }
            }
            self.p[k] = pk;
            self.k[k] = gain;
        }
        true
    }

    fn solve(&mut self, rhs: &Columns<'_>, ox: &mut [f64], ou: &mut [f64]) {
        let (n, nx, nu) = (self.n, self.nx, self.nu);
        let cols = rhs.columns;
        let (mx, mu) = (n * nx, n * nu);
        // p_N = g_{x_N}.
        for c in 0..cols {
            self.run[c] = load(rhs.gx, c * mx + (n - 1) * nx, nx);
        }
        for k in (0..n).rev() {
            let c_k: [f64; X] = match rhs.off0 {
                Some(off) => load(off, k * nx, nx),
                None => [0.0; X],
            };
            let gu_k: [f64; U] = load(rhs.gu0, k * nu, nu);
            for c in 0..cols {
                // v = P c + p (column 0's offsets).
                let mut v = self.run[c];
                if c == 0 && rhs.off0.is_some() {
                    let pc = mul(&self.p[k + 1], &c_k);
                    for i in 0..X {
                        v[i] += pc[i];
                    }
                }
                // h_u = g_u + Bᵀ v; kff = −H_uu⁻¹ h_u.
                let mut hu = mul_t(&self.b[k], &v);
                if c == 0 {
                    for i in 0..U {
                        hu[i] += gu_k[i];
                    }
                }
                let mut kff = hu;
                chol_solve(&self.l[k], &mut kff);
                for x in &mut kff {
                    *x = -*x;
                }
                self.kff[k * cols + c] = kff;
                if k >= 1 {
                    // p_k = g_x + Aᵀ v + Kᵀ h_u.
                    let mut pk: [f64; X] = load(rhs.gx, c * mx + (k - 1) * nx, nx);
                    let av = mul_t(&self.a[k], &v);
                    let kh = mul_t(&self.k[k], &hu);
                    for i in 0..X {
                        pk[i] += av[i] + kh[i];
                    }
                    self.run[c] = pk;
                }
            }
        }
        // Forward from dx_0 = 0.
        for c in 0..cols {
            self.run[c] = [0.0; X];
        }
        for k in 0..n {
            let c_k: [f64; X] = match rhs.off0 {
                Some(off) => load(off, k * nx, nx),
                None => [0.0; X],
            };
            for c in 0..cols {
                let dx = self.run[c];
                let mut du = self.kff[k * cols + c];
                if k >= 1 {
                    let kd = mul(&self.k[k], &dx);
                    for i in 0..U {
                        du[i] += kd[i];
                    }
                }
                store(ou, c * mu + k * nu, nu, &du);
                let mut next = mul(&self.b[k], &du);
                if k >= 1 {
                    let ad = mul(&self.a[k], &dx);
                    for i in 0..X {
                        next[i] += ad[i];
                    }
                }
                if c == 0 {
                    for i in 0..X {
                        next[i] += c_k[i];
                    }
                }
                store(ox, c * mx + k * nx, nx, &next);
                self.run[c] = next;
            }
        }
    }

    /// x_{k} before stage k: `x0` for k = 0.
    #[inline(always)]
    fn state_before(&self, at: Iterate<'_>, k: usize) -> [f64; X] {
        if k == 0 {
            load(at.x0, 0, self.nx)
        } else {
            load(at.x, (k - 1) * self.nx, self.nx)
        }
    }

    /// A_k x + B_k u + c_k.
    #[inline(always)]
    fn step(&self, k: usize, x: &[f64; X], u: &[f64; U], c: &[f64]) -> [f64; X] {
        let mut next: [f64; X] = load(c, k * self.nx, self.nx);
        let (ax, bu) = (mul(&self.a[k], x), mul(&self.b[k], u));
        for i in 0..X {
            next[i] += ax[i] + bu[i];
        }
        next
    }

    fn rollout(&self, x0: &[f64], c: &[f64], u: &[f64], x: &mut [f64]) {
        let (nx, nu) = (self.nx, self.nu);
        let mut xk: [f64; X] = load(x0, 0, nx);
        for k in 0..self.n {
            let uk: [f64; U] = load(u, k * nu, nu);
            xk = self.step(k, &xk, &uk, c);
            store(x, k * nx, nx, &xk);
        }
    }

    fn dynamics_residual(&self, at: Iterate<'_>, c: &[f64], r: &mut [f64]) -> f64 {
        let (nx, nu) = (self.nx, self.nu);
        let mut worst = 0.0f64;
        for k in 0..self.n {
            let prev = self.state_before(at, k);
            let uk: [f64; U] = load(at.u, k * nu, nu);
            let mut rk = self.step(k, &prev, &uk, c);
            let xk: [f64; X] = load(at.x, k * nx, nx);
            for i in 0..X {
                rk[i] -= xk[i];
                worst = worst.max(rk[i].abs());
            }
            store(r, k * nx, nx, &rk);
        }
        worst
    }

    fn gradients(&self, at: Iterate<'_>, qv: &[f64], rv: &[f64], gx: &mut [f64], gu: &mut [f64]) {
        let (n, nx, nu) = (self.n, self.nx, self.nu);
        for k in 0..n {
            // x_{k+1} (block k): Q x + q + S_{k+1}ᵀ u_{k+1}.
            let xk: [f64; X] = load(at.x, k * nx, nx);
            let mut g: [f64; X] = load(qv, k * nx, nx);
            let qx = mul(&self.q[k], &xk);
            for i in 0..X {
                g[i] += qx[i];
            }
            if k + 1 < n {
                let u1: [f64; U] = load(at.u, (k + 1) * nu, nu);
                let su = mul_t(&self.s[k + 1], &u1);
                for i in 0..X {
                    g[i] += su[i];
                }
            }
            store(gx, k * nx, nx, &g);
            // u_k: R u + r + S_k x_k.
            let uk: [f64; U] = load(at.u, k * nu, nu);
            let mut h: [f64; U] = load(rv, k * nu, nu);
            let ru = mul(&self.r[k], &uk);
            for i in 0..U {
                h[i] += ru[i];
            }
            if k >= 1 {
                let xs = self.state_before(at, k);
                let sx = mul(&self.s[k], &xs);
                for i in 0..U {
                    h[i] += sx[i];
                }
            }
            store(gu, k * nu, nu, &h);
        }
    }

    fn objective(&self, at: Iterate<'_>, qv: &[f64], rv: &[f64]) -> f64 {
        let (n, nx, nu) = (self.n, self.nx, self.nu);
        let mut f = 0.0;
        for k in 0..n {
            // Padding is zero in x, u, q and r, so it adds nothing.
            let xk: [f64; X] = load(at.x, k * nx, nx);
            let uk: [f64; U] = load(at.u, k * nu, nu);
            let q: [f64; X] = load(qv, k * nx, nx);
            let r: [f64; U] = load(rv, k * nu, nu);
            f += 0.5 * dot(&xk, &mul(&self.q[k], &xk)) + dot(&q, &xk);
            f += 0.5 * dot(&uk, &mul(&self.r[k], &uk)) + dot(&r, &uk);
            if k >= 1 {
                // S_k couples u_k and x_k (x_k is at block k − 1).
                let xs: [f64; X] = load(at.x, (k - 1) * nx, nx);
                f += dot(&uk, &mul(&self.s[k], &xs));
            }
        }
        f
    }

    fn dual_residual(&self, lx: &[f64], lu: &[f64]) -> f64 {
        let (n, nx, nu) = (self.n, self.nx, self.nu);
        let mut pi: [f64; X] = load(lx, (n - 1) * nx, nx);
        let mut worst = 0.0f64;
        for k in (0..n).rev() {
            let mut h: [f64; U] = load(lu, k * nu, nu);
            let bp = mul_t(&self.b[k], &pi);
            for i in 0..nu.min(U) {
                h[i] += bp[i];
                worst = worst.max(h[i].abs());
            }
            if k >= 1 {
                let mut next: [f64; X] = load(lx, (k - 1) * nx, nx);
                let ap = mul_t(&self.a[k], &pi);
                for i in 0..X {
                    next[i] += ap[i];
                }
                pi = next;
            }
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{OcpDims, OcpQp};

    /// A QP with n stages, nx = 3, nu = 2, one row per stage, from a
    /// fixed pseudo-random sequence.
    fn qp(n: usize) -> OcpQp {
        let dims = OcpDims {
            horizon: n,
            nx: 3,
            nu: 2,
            ng: 1,
            np: 0,
        };
        let mut qp = OcpQp::new(dims);
        let mut state = 0x2545_f491_u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..n {
            for i in 0..3 {
                for j in 0..3 {
                    let eye = if i == j { 1.0 } else { 0.0 };
                    qp.a[(k * 3 + i) * 3 + j] = eye + 0.2 * next();
                    qp.q[(k * 3 + i) * 3 + j] = eye * (1.0 + next().abs());
                }
                for j in 0..2 {
                    qp.b[(k * 3 + i) * 2 + j] = next();
                }
                qp.cg[k * 3 + i] = next();
            }
            for i in 0..2 {
                qp.r[(k * 2 + i) * 2 + i] = 0.5 + next().abs();
            }
        }
        qp
    }

    /// P, K and the Cholesky factors of H_uu, per step.
    type Factors = (Vec<[[f64; 3]; 3]>, Vec<[[f64; 3]; 2]>, Vec<[[f64; 2]; 2]>);

    fn factors(kernel: &Kernel) -> Factors {
        match kernel {
            Kernel::S32(s) => (s.p.clone(), s.k.clone(), s.l.clone()),
            _ => unreachable!("nx = 3, nu = 2"),
        }
    }

    /// Factors `kernel` (loaded with `qp`, one row per stage) with the
    /// rows' Σ `sigma` and the inputs' `sigma_u`, redoing steps `from` … 0.
    fn factor(kernel: &mut Kernel, qp: &OcpQp, sigma: &[f64], sigma_u: &[f64], from: usize) {
        let n = qp.dims.horizon;
        let rows: Vec<usize> = (0..n).collect();
        let stage_rows: Vec<usize> = (0..=n).collect();
        let b = Barrier {
            rows: &rows,
            stage_rows: &stage_rows,
            sigma,
            cg: &qp.cg,
            sigma_u,
        };
        assert!(kernel.factor(&b, from));
    }

    #[test]
    fn a_partial_factor_is_the_full_one_bit_for_bit() {
        let n = 8;
        let qp = qp(n);
        let (s1, u1) = (vec![0.5; n], vec![0.0; 2 * n]);
        // Σ moves on the row of block 2 (a term of step 3) and on stage 1's
        // inputs: steps 3, 2, 1, 0 are redone.
        let (mut s2, mut u2) = (s1.clone(), u1.clone());
        s2[2] = 40.0;
        u2[3] = 7.0;
        let fresh = || {
            let mut k = Kernel::new(n, 3, 2, 1);
            k.load(&qp);
            k
        };
        let mut partial = fresh();
        factor(&mut partial, &qp, &s1, &u1, n);
        let before = factors(&partial);
        factor(&mut partial, &qp, &s2, &u2, 3);
        let mut full = fresh();
        factor(&mut full, &qp, &s2, &u2, n);
        assert_eq!(factors(&partial), factors(&full));
        // The change reached the redone steps and not the kept ones.
        assert_ne!(factors(&partial).0[3], before.0[3]);
        assert_eq!(factors(&partial).0[4], before.0[4]);
        // Redoing too few steps is not the full factor.
        let mut short = fresh();
        factor(&mut short, &qp, &s1, &u1, n);
        factor(&mut short, &qp, &s2, &u2, 2);
        assert_ne!(factors(&short), factors(&full));
    }
}
