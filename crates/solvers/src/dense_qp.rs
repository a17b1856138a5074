//! A dense dual active-set QP solver (Goldfarb–Idnani), for small, dense
//! problems such as a condensed MPC (inputs and slacks only, tens of
//! variables), where the general sparse backends spend most of their time on
//! bookkeeping.
//!
//! The method needs `P` positive definite: it starts from the unconstrained
//! minimum `−P⁻¹q` and adds the most violated constraint until none is, each
//! step keeping the active constraints satisfied and the multipliers
//! non-negative (a dual-feasible path). The factors are kept as
//! `J = L⁻ᵀQ` and `R` (the QR factors of `L⁻¹N`, `N` the active normals),
//! updated by Givens rotations as constraints enter and leave, so an
//! iteration costs O(n²). Buffers are sized at setup; a solve allocates
//! nothing.

use crate::{
    QpProblem, QpSettings, QpSolution, QpSolver, SolveStatus, SolverError, check_bounds,
    check_update, is_finite_bound,
};
use std::time::Instant;

/// The outcome of [`DenseQp::solve_active`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Guess {
    /// The KKT conditions hold.
    Optimal,
    /// Some inequality multiplier is below the threshold.
    NegativeDual(f64),
    /// A constraint outside the set is violated.
    Violated,
    /// The set is degenerate (dependent normals, or more than `n`).
    Degenerate,
}

/// Attempts of [`DenseQp::solve_guess`] before the dual method starts cold
/// (profile ticks N = 20: every tick settles within 16; 4 rounds left four
/// of 24 to the cold start).
const GUESS_ROUNDS: u32 = 16;

/// One inequality `s·a_rowᵀx ≥ s·bound` (or an equality when `eq`).
#[derive(Clone, Copy)]
struct Con {
    row: usize,
    sign: f64,
    eq: bool,
}

/// Goldfarb–Idnani dual active set behind [`QpSolver`]; needs `P ≻ 0`
/// (a Cholesky failure returns [`SolveStatus::NumericalError`]). Dense
/// storage: meant for up to a few hundred variables. A solve first tries
/// the guessed active set (the last solution's, from
/// [`QpSolver::warm_start`]; none: the unconstrained minimum) by direct
/// solves, repairing it in rounds, and runs the dual method from scratch
/// only when that does not settle.
pub struct DenseQp {
    n: usize,
    m: usize,
    settings: QpSettings,
    /// Upper-triangle pattern of P: (row, column) per non-zero.
    p_pattern: Vec<(usize, usize)>,
    /// Each non-zero of A: its place in `a_rows` (`row·n + column`) and
    /// its row.
    a_pattern: Vec<(usize, usize)>,
    /// P, dense column-major n × n (both triangles).
    h: Vec<f64>,
    q: Vec<f64>,
    /// Rows of A, each contiguous: `a_rows[i·n..(i+1)·n]`.
    a_rows: Vec<f64>,
    /// Per row: its one column when the pattern has a single entry (a
    /// bound on one variable, evaluated in O(1)), else `usize::MAX`.
    single: Vec<usize>,
    /// Per row: all its coefficients are zero (a reserved, absent row).
    zero: Vec<bool>,
    /// Per row: the indices in `cons` of its lower (or equality) and upper
    /// side, `usize::MAX` where it has none.
    row_cons: Vec<[usize; 2]>,
    /// `cons` must be rebuilt before the next solve.
    dirty: bool,
    /// The Cholesky factor in `r` belongs to the current P (no update_p
    /// since, and the dual method has not overwritten `r`).
    factored: bool,
    /// Active rows guessed by `warm_start`: (row, sign), sign +1 for the
    /// lower bound or an equality, −1 for the upper.
    guess: Vec<(usize, f64)>,
    /// Scratch of the guessed solve: `M = Jᵀ N` (n × q, column-major), the
    /// Cholesky factor of `MᵀM` (lower, row-major with stride n), right-hand
    /// side and multipliers.
    g_m: Vec<f64>,
    g_s: Vec<f64>,
    /// The Gram matrix `MᵀM` (lower triangle, row-major with stride n),
    /// kept between rounds, and where a round's kept rows were.
    g_gram: Vec<f64>,
    g_map: Vec<usize>,
    g_rhs: Vec<f64>,
    /// The unconstrained minimum `−H⁻¹q` of the guessed solve.
    g_x0: Vec<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
    setup_l: Vec<f64>,
    setup_u: Vec<f64>,
    /// The constraints in the order they are scanned.
    cons: Vec<Con>,
    /// Work: factor J (n × n, column-major), R (n × n, column-major, upper).
    j: Vec<f64>,
    r: Vec<f64>,
    /// Active constraints (indices into `cons`) and their multipliers.
    active: Vec<usize>,
    mult: Vec<f64>,
    is_active: Vec<bool>,
    d: Vec<f64>,
    z: Vec<f64>,
    /// Per row of H: its first non-zero column.
    first: Vec<usize>,
    rstep: Vec<f64>,
    normal: Vec<f64>,
    solution: QpSolution,
}

impl DenseQp {
    /// Fills `cons` from the bounds' structure (fixed at setup).
    fn constraints(&mut self) {
        self.cons.clear();
        self.row_cons.fill([usize::MAX; 2]);
        // Equalities first: they enter before any inequality.
        for pass_eq in [true, false] {
            for i in 0..self.m {
                let (lo, hi) = (self.l[i], self.u[i]);
                let eq = lo == hi;
                if eq != pass_eq {
                    continue;
                }
                // An all-zero row holds or fails whatever x is: skip it
                // when it holds (its value 0 is within the bounds).
                if self.zero[i] && lo <= 0.0 && hi >= 0.0 {
                    continue;
                }
                let con = |sign| Con { row: i, sign, eq };
                if eq || is_finite_bound(lo) {
                    self.row_cons[i][0] = self.cons.len();
                    self.cons.push(con(1.0));
                }
                if !eq && is_finite_bound(hi) {
                    self.row_cons[i][1] = self.cons.len();
                    self.cons.push(con(-1.0));
                }
            }
        }
        self.is_active.resize(self.cons.len(), false);
    }

    fn bound(&self, c: Con) -> f64 {
        if c.sign > 0.0 {
            self.l[c.row]
        } else {
            -self.u[c.row]
        }
    }

    /// `s·a_rowᵀx − s·bound`, the constraint's value (≥ 0 when met).
    fn slack(&self, c: Con, x: &[f64]) -> f64 {
        let n = self.n;
        let col = self.single[c.row];
        let ax = if col == usize::MAX {
            dot(&self.a_rows[c.row * n..(c.row + 1) * n], x)
        } else {
            self.a_rows[c.row * n + col] * x[col]
        };
        c.sign * ax - self.bound(c)
    }

    /// Cholesky `H = LLᵀ` (L row-major in `r`). Returns false unless P is
    /// positive definite.
    ///
    /// Left-looking, in 4 × 4 tiles: a tile of L is its block of H less the
    /// product of the two strips of L to its left, summed in sixteen
    /// registers (each loaded entry used four times), then finished by the
    /// triangular solve within the tile. Each row of L starts where the row
    /// of H does (the envelope is kept, and zero-filled before it), so a
    /// block-diagonal part costs nothing: a tile left of every one of its
    /// rows' envelopes is skipped. Rows past the last whole tile go one by
    /// one.
    fn factor(&mut self) -> bool {
        let n = self.n;
        let (h, l) = (&self.h, &mut self.r);
        let first = &mut self.first;
        for i in 0..n {
            first[i] = (0..i).find(|&c| h[i * n + c] != 0.0).unwrap_or(i);
            l[i * n..i * n + first[i]].fill(0.0);
        }
        // Entry (i, c) of L from its Schur complement `v`: the pivot's root
        // on the diagonal (false when it is not positive), else divided by
        // the pivot. H is symmetric: `h[i·n + c]` is its (i, c) entry.
        let set = |l: &mut [f64], i: usize, c: usize, v: f64| {
            if c < i {
                l[i * n + c] = v / l[c * n + c];
                true
            } else if !v.is_nan() && v > 1e-14 * (1.0 + h[i * n + i].abs()) {
                l[i * n + i] = v.sqrt();
                true
            } else {
                false
            }
        };
        let tiled = n / 4 * 4;
        for i0 in (0..tiled).step_by(4) {
            let row_lo = first[i0..i0 + 4].iter().copied().min().unwrap_or(i0);
            for c0 in (0..=i0).step_by(4) {
                if row_lo >= c0 + 4 {
                    continue;
                }
                let col_lo = first[c0..c0 + 4].iter().copied().min().unwrap_or(c0);
                let acc = tile_products(l, n, i0, c0, row_lo.max(col_lo), c0);
                for b in 0..4 {
                    let c = c0 + b;
                    for a in 0..4 {
                        let i = i0 + a;
                        if c > i {
                            continue;
                        }
                        let mut v = h[i * n + c] - acc[a][b];
                        for k in c0..c {
                            v -= l[i * n + k] * l[c * n + k];
                        }
                        if !set(l, i, c, v) {
                            return false;
                        }
                    }
                }
            }
        }
        for i in tiled..n {
            for c in first[i]..=i {
                let lo = first[i].max(first[c]);
                let v = h[i * n + c] - dot(&l[i * n + lo..i * n + c], &l[c * n + lo..c * n + c]);
                if !set(l, i, c, v) {
                    return false;
                }
            }
        }
        true
    }

    /// `J = L⁻ᵀ` from the factor of [`DenseQp::factor`] (row-major `M = L⁻¹`
    /// in `j`, which read column-major is `J`).
    fn invert(&mut self) {
        let n = self.n;
        let (l, first) = (&self.r, &self.first);
        let m = &mut self.j;
        for i in 0..n {
            let (done, row) = m.split_at_mut(i * n);
            let row = &mut row[..n];
            row.fill(0.0);
            row[i] = 1.0;
            for k in first[i]..i {
                let f = l[i * n + k];
                if f != 0.0 {
                    axpy(-f, &done[k * n..k * n + k + 1], &mut row[..=k]);
                }
            }
            let inv = 1.0 / l[i * n + i];
            row[..=i].iter_mut().for_each(|v| *v *= inv);
        }
    }

    /// `v ← L⁻¹ v` (forward substitution with the row-major factor).
    fn forward(&self, v: &mut [f64]) {
        self.forward_from(v, 0);
    }

    /// As [`DenseQp::forward`] for a `v` that is zero before `start` (a
    /// bound's normal): the result is too, so those rows are skipped.
    fn forward_from(&self, v: &mut [f64], start: usize) {
        let (n, l) = (self.n, &self.r);
        for i in start..n {
            let lo = self.first[i].max(start);
            let s = v[i] - dot(&l[i * n + lo..i * n + i], &v[lo..i]);
            v[i] = s / l[i * n + i];
        }
    }

    /// [`DenseQp::forward_from`] on the four columns of `cols` (column-major,
    /// `n` rows) at once: each row of L is read once for all four. Entries
    /// above a column's first non-zero stay zero.
    fn forward4(&self, cols: &mut [f64]) {
        let (n, l) = (self.n, &self.r);
        let start = cols
            .chunks_exact(n)
            .map(|c| c.iter().position(|&v| v != 0.0).unwrap_or(n))
            .min()
            .unwrap_or(n);
        let (v0, rest) = cols.split_at_mut(n);
        let (v1, rest) = rest.split_at_mut(n);
        let (v2, v3) = rest.split_at_mut(n);
        for i in start..n {
            let lo = self.first[i].max(start);
            let row = &l[i * n + lo..i * n + i];
            let (c0, c1, c2, c3) = (&v0[lo..i], &v1[lo..i], &v2[lo..i], &v3[lo..i]);
            let mut acc = [0.0; 4];
            for k in 0..row.len() {
                let f = row[k];
                acc[0] += f * c0[k];
                acc[1] += f * c1[k];
                acc[2] += f * c2[k];
                acc[3] += f * c3[k];
            }
            let d = l[i * n + i];
            v0[i] = (v0[i] - acc[0]) / d;
            v1[i] = (v1[i] - acc[1]) / d;
            v2[i] = (v2[i] - acc[2]) / d;
            v3[i] = (v3[i] - acc[3]) / d;
        }
    }

    /// `v ← L⁻ᵀ v` (back substitution, row by row of L).
    fn backward(&self, v: &mut [f64]) {
        let (n, l) = (self.n, &self.r);
        for i in (0..n).rev() {
            let xi = v[i] / l[i * n + i];
            v[i] = xi;
            let lo = self.first[i];
            axpy(-xi, &l[i * n + lo..i * n + i], &mut v[lo..i]);
        }
    }

    /// `d = Jᵀ normal`, then the primal step `z = J₂ d₂` (columns q..n) and
    /// the dual step `r = R⁻¹ d₁` (first q entries).
    fn directions(&mut self, con: Con) {
        let (n, q) = (self.n, self.active.len());
        let col = self.single[con.row];
        if col == usize::MAX {
            for c in 0..n {
                self.d[c] = dot(&self.j[c * n..(c + 1) * n], &self.normal);
            }
        } else {
            // A bound on one variable: Jᵀ(s·a·e_col) is a scaled row of J.
            let f = con.sign * self.a_rows[con.row * n + col];
            for c in 0..n {
                self.d[c] = f * self.j[c * n + col];
            }
        }
        self.z.iter_mut().for_each(|v| *v = 0.0);
        for c in q..n {
            let dc = self.d[c];
            if dc != 0.0 {
                axpy(dc, &self.j[c * n..(c + 1) * n], &mut self.z);
            }
        }
        for i in (0..q).rev() {
            let mut v = self.d[i];
            for k in i + 1..q {
                v -= self.r[k * n + i] * self.rstep[k];
            }
            self.rstep[i] = v / self.r[i * n + i];
        }
    }

    /// Adds the constraint whose normal is in `normal` (with `d = Jᵀ normal`
    /// current): rotate `d[q..]` onto `d[q]`, apply the same to J's columns,
    /// append the column to R.
    fn add(&mut self, con: usize, multiplier: f64) {
        let (n, q) = (self.n, self.active.len());
        for c in (q + 1..n).rev() {
            let (a, b) = (self.d[c - 1], self.d[c]);
            if b == 0.0 {
                continue;
            }
            let h = a.hypot(b);
            let (cs, sn) = (a / h, b / h);
            self.d[c - 1] = h;
            self.d[c] = 0.0;
            rotate_columns(&mut self.j, n, c - 1, c, cs, sn);
        }
        for i in 0..=q {
            self.r[q * n + i] = self.d[i];
        }
        self.active.push(con);
        self.mult.push(multiplier);
        self.is_active[con] = true;
    }

    /// Drops active position `k`: delete R's column, restore the triangle by
    /// rotations applied to R's rows and J's columns.
    fn drop(&mut self, k: usize) {
        let (n, q) = (self.n, self.active.len());
        for c in k..q - 1 {
            for i in 0..=c + 1 {
                self.r[c * n + i] = self.r[(c + 1) * n + i];
            }
        }
        for c in k..q - 1 {
            let (a, b) = (self.r[c * n + c], self.r[c * n + c + 1]);
            if b == 0.0 {
                continue;
            }
            let h = a.hypot(b);
            let (cs, sn) = (a / h, b / h);
            for col in c..q - 1 {
                let (x, y) = (self.r[col * n + c], self.r[col * n + c + 1]);
                self.r[col * n + c] = cs * x + sn * y;
                self.r[col * n + c + 1] = -sn * x + cs * y;
            }
            rotate_columns(&mut self.j, n, c, c + 1, cs, sn);
        }
        let con = self.active.remove(k);
        self.mult.remove(k);
        self.is_active[con] = false;
    }

    /// The guessed active set, tried directly ([`DenseQp::solve_active`]),
    /// and repaired up to [`GUESS_ROUNDS`] times: rows whose multipliers
    /// come out negative — the guess held a row that is no longer active,
    /// as a shifted guess often does — are dropped, and constraints the
    /// solution violates are added (a primal active-set step on many rows
    /// at once). Each round is one direct solve; only a KKT point is
    /// accepted, so a guess that does not settle costs the rounds and then
    /// the cold start. Returns the rounds it took, or the rounds spent when
    /// it did not settle.
    fn solve_guess(&mut self, x: &mut [f64], tol: f64) -> Result<u32, u32> {
        // Map the guessed rows onto constraints.
        self.active.clear();
        for gi in 0..self.guess.len() {
            let (row, sign) = self.guess[gi];
            // Lower side (or the equality) first, then the upper side.
            let [lower, upper] = self.row_cons[row];
            let ci = if sign > 0.0 || self.cons.get(lower).is_some_and(|c| c.eq) {
                lower
            } else {
                upper
            };
            if ci == usize::MAX {
                return Err(0);
            }
            if self.is_active[ci] {
                continue;
            }
            self.is_active[ci] = true;
            self.active.push(ci);
        }
        // x₀ = −H⁻¹q = −L⁻ᵀL⁻¹q, the same in every round.
        for (xi, &qi) in self.g_x0.iter_mut().zip(&self.q) {
            *xi = -qi;
        }
        let mut x0 = std::mem::take(&mut self.g_x0);
        self.forward(&mut x0);
        self.backward(&mut x0);
        self.g_x0 = x0;
        // Columns of M = L⁻¹N and rows of the Gram matrix MᵀM already
        // computed, for `active[..known]`; rows of its factor still valid
        // (its leading block is unchanged), for `active[..fixed]`.
        let (mut known, mut fixed) = (0, 0);
        // Each round counts as an iteration of the budget.
        let rounds = GUESS_ROUNDS.min(self.settings.max_iter);
        for round in 1..=rounds {
            match self.solve_active(x, tol, known, fixed) {
                Guess::Optimal => return Ok(round),
                Guess::Degenerate => return Err(round),
                Guess::NegativeDual(threshold) => {
                    // Drop those rows, their columns of M and their rows and
                    // columns of the Gram matrix (in place: every entry
                    // moves to a place at or before its own).
                    let n = self.n;
                    let mut kept = 0;
                    fixed = usize::MAX;
                    self.g_map.clear();
                    for a in 0..self.active.len() {
                        let ci = self.active[a];
                        if self.cons[ci].eq || self.g_rhs[a] >= threshold {
                            self.active[kept] = ci;
                            self.g_m.copy_within(a * n..(a + 1) * n, kept * n);
                            self.g_map.push(a);
                            for (b, &old) in self.g_map.iter().enumerate() {
                                self.g_gram[kept * n + b] = self.g_gram[a * n + old];
                            }
                            kept += 1;
                        } else {
                            self.is_active[ci] = false;
                            fixed = fixed.min(kept);
                        }
                    }
                    self.active.truncate(kept);
                    known = kept;
                    fixed = fixed.min(kept);
                }
                Guess::Violated => {
                    known = self.active.len();
                    fixed = known;
                    for ci in 0..self.cons.len() {
                        if !self.is_active[ci] && self.violated(self.cons[ci], x, tol) {
                            self.is_active[ci] = true;
                            self.active.push(ci);
                        }
                    }
                }
            }
        }
        Err(rounds)
    }

    /// The constraint fails at `x` by more than the tolerance (an equality
    /// on either side).
    fn violated(&self, con: Con, x: &[f64], tol: f64) -> bool {
        let (s, scale) = (self.slack(con, x), tol * (1.0 + self.bound(con).abs()));
        s < -scale || (con.eq && s > scale)
    }

    /// One direct solve with the active set as equalities, from the
    /// Cholesky factor alone: `x₀ = −H⁻¹q` (in `g_x0`), `M = L⁻¹N` (its
    /// first `known` columns already in `g_m`),
    /// `(MᵀM) λ = b − Nᵀx₀`, `x = x₀ + L⁻ᵀMλ`. Optimal, and left as the
    /// active set with its multipliers, when every inequality multiplier is
    /// non-negative and every other constraint holds (KKT).
    fn solve_active(&mut self, x: &mut [f64], tol: f64, known: usize, fixed: usize) -> Guess {
        let (n, q) = (self.n, self.active.len());
        if q > n {
            return Guess::Degenerate;
        }
        x.copy_from_slice(&self.g_x0);
        // M = L⁻¹ N (= JᵀN), column by column; the first `known` are kept
        // from the last round.
        let mut m_buf = std::mem::take(&mut self.g_m);
        // Every new entry is written below.
        m_buf.resize(n * q, 0.0);
        for (a, &ci) in self.active.iter().enumerate().skip(known) {
            let con = self.cons[ci];
            let col = &mut m_buf[a * n..(a + 1) * n];
            for (dst, &v) in col
                .iter_mut()
                .zip(&self.a_rows[con.row * n..(con.row + 1) * n])
            {
                *dst = con.sign * v;
            }
        }
        // Four columns at a time share the passes over L.
        let mut a = known;
        while a + 4 <= q {
            self.forward4(&mut m_buf[a * n..(a + 4) * n]);
            a += 4;
        }
        for col in m_buf[a * n..q * n].chunks_exact_mut(n) {
            let start = col.iter().position(|&v| v != 0.0).unwrap_or(n);
            self.forward_from(col, start);
        }
        self.g_m = m_buf;
        // The Gram matrix MᵀM's new rows (lower triangle, row-major with
        // stride n), then its factor S from row `fixed` on, in `g_s`.
        for a in known..q {
            for b in 0..=a {
                self.g_gram[a * n + b] =
                    dot(&self.g_m[a * n..(a + 1) * n], &self.g_m[b * n..(b + 1) * n]);
            }
        }
        let s = &mut self.g_s;
        for i in fixed.min(q)..q {
            for c in 0..=i {
                let v = self.g_gram[i * n + c] - dot(&s[i * n..i * n + c], &s[c * n..c * n + c]);
                if c == i {
                    if v.is_nan() || v <= 1e-12 * (1.0 + self.g_gram[i * n + i].abs()) {
                        return Guess::Degenerate;
                    }
                    s[i * n + i] = v.sqrt();
                } else {
                    s[i * n + c] = v / s[c * n + c];
                }
            }
        }
        // rhs = b − Nᵀx₀ (the negated slacks at x₀), then λ by two solves.
        self.g_rhs.clear();
        for &ci in &self.active {
            let con = self.cons[ci];
            self.g_rhs.push(-self.slack(con, x));
        }
        let s = &self.g_s;
        for i in 0..q {
            let v = self.g_rhs[i] - dot(&s[i * n..i * n + i], &self.g_rhs[..i]);
            self.g_rhs[i] = v / s[i * n + i];
        }
        for i in (0..q).rev() {
            let mut v = self.g_rhs[i];
            for k in i + 1..q {
                v -= s[k * n + i] * self.g_rhs[k];
            }
            self.g_rhs[i] = v / s[i * n + i];
        }
        // x = x₀ + L⁻ᵀ (M λ).
        let mut w = std::mem::take(&mut self.z);
        w.fill(0.0);
        for (a, &lambda) in self.g_rhs.iter().enumerate() {
            axpy(lambda, &self.g_m[a * n..(a + 1) * n], &mut w);
        }
        self.backward(&mut w);
        for (xi, wi) in x.iter_mut().zip(&w) {
            *xi += wi;
        }
        self.z = w;
        // KKT: dual feasibility of the inequalities, primal feasibility of
        // the rest.
        let lmax = self.g_rhs.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let threshold = -1e-10 * (1.0 + lmax);
        let negative = self
            .active
            .iter()
            .zip(&self.g_rhs)
            .any(|(&ci, &l)| !self.cons[ci].eq && l < threshold);
        if negative {
            return Guess::NegativeDual(threshold);
        }
        for ci in 0..self.cons.len() {
            if !self.is_active[ci] && self.violated(self.cons[ci], x, tol) {
                return Guess::Violated;
            }
        }
        self.mult.clear();
        self.mult.extend_from_slice(&self.g_rhs);
        Guess::Optimal
    }

    fn run(&mut self, x: &mut [f64], t0: Instant) -> (SolveStatus, u32) {
        let n = self.n;
        if !self.factored {
            if !self.factor() {
                return (SolveStatus::NumericalError, 0);
            }
            self.factored = true;
        }
        self.active.clear();
        self.mult.clear();
        self.is_active.iter_mut().for_each(|a| *a = false);
        let tol = self.settings.eps_abs;
        // An empty guess is tried too: the unconstrained minimum, when
        // feasible, needs no inverse.
        let guessed = self.solve_guess(x, tol);
        self.guess.clear();
        let spent = match guessed {
            Ok(rounds) => return (SolveStatus::Solved, rounds),
            Err(rounds) => rounds,
        };
        self.active.clear();
        self.mult.clear();
        self.is_active.iter_mut().for_each(|a| *a = false);
        self.invert();
        // The dual method keeps R in `r`, over the factor.
        self.factored = false;
        // Unconstrained minimum x = −J Jᵀ q.
        for c in 0..n {
            self.d[c] = dot(&self.j[c * n..(c + 1) * n], &self.q);
        }
        x.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..n {
            axpy(-self.d[c], &self.j[c * n..(c + 1) * n], x);
        }
        let mut iters = spent;
        loop {
            // Most violated constraint (relative to its size); equalities
            // are taken in order until all are active.
            let mut pick: Option<(usize, f64)> = None;
            for ci in 0..self.cons.len() {
                if self.is_active[ci] {
                    continue;
                }
                let con = self.cons[ci];
                let s = self.slack(con, x);
                let scale = 1.0 + self.bound(con).abs();
                if con.eq {
                    pick = Some((ci, s));
                    break;
                }
                if s < -tol * scale && pick.is_none_or(|(_, best)| s / scale < best) {
                    pick = Some((ci, s / scale));
                }
            }
            let Some((p, _)) = pick else {
                return (SolveStatus::Solved, iters);
            };
            if self.cons[p].eq {
                // Approach an equality from its violated side.
                let c = self.cons[p];
                if self.slack(c, x) > 0.0 {
                    self.cons[p].sign = -c.sign;
                }
            }
            let con = self.cons[p];
            let row = con.row;
            for (dst, &a) in self
                .normal
                .iter_mut()
                .zip(&self.a_rows[row * n..(row + 1) * n])
            {
                *dst = con.sign * a;
            }
            let mut u_new = 0.0;
            // Step until constraint p is active (possibly dropping others).
            loop {
                iters += 1;
                if iters > self.settings.max_iter {
                    return (SolveStatus::MaxIterations, iters - 1);
                }
                if let Some(limit) = self.settings.time_limit {
                    if iters % 16 == 0 && t0.elapsed() >= limit {
                        return (SolveStatus::MaxTime, iters);
                    }
                }
                self.directions(con);
                let q = self.active.len();
                // Partial step: the first active inequality whose multiplier
                // would turn negative.
                let mut t1 = f64::INFINITY;
                let mut k_drop = usize::MAX;
                for k in 0..q {
                    if self.cons[self.active[k]].eq || self.rstep[k] <= 0.0 {
                        continue;
                    }
                    let t = self.mult[k] / self.rstep[k];
                    if t < t1 {
                        t1 = t;
                        k_drop = k;
                    }
                }
                let zn = dot(&self.z, &self.normal);
                let s = self.slack(con, x);
                let full = zn > 1e-14 * (1.0 + dot(&self.normal, &self.normal));
                let t2 = if full { -s / zn } else { f64::INFINITY };
                let t = t1.min(t2);
                if !t.is_finite() {
                    return (SolveStatus::PrimalInfeasible, iters);
                }
                for k in 0..q {
                    self.mult[k] -= t * self.rstep[k];
                }
                u_new += t;
                if full {
                    axpy(t, &self.z, x);
                }
                if full && t == t2 {
                    self.add(p, u_new);
                    break;
                }
                self.drop(k_drop);
            }
        }
    }
}

/// Dot product in four independent lanes (vectorises; the order of the
/// additions is fixed, so results are deterministic).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// `acc[a][b] = Σ_{lo ≤ k < hi} m[(i0 + a)·n + k] · m[(c0 + b)·n + k]`: the
/// products of rows `i0..i0 + 4` and `c0..c0 + 4` of the row-major `m`
/// over columns `lo..hi`, in sixteen accumulators.
fn tile_products(m: &[f64], n: usize, i0: usize, c0: usize, lo: usize, hi: usize) -> [[f64; 4]; 4] {
    let mut acc = [[0.0; 4]; 4];
    if lo >= hi {
        return acc;
    }
    let row = |r: usize| &m[r * n + lo..r * n + hi];
    let (r0, r1, r2, r3) = (row(i0), row(i0 + 1), row(i0 + 2), row(i0 + 3));
    let (s0, s1, s2, s3) = (row(c0), row(c0 + 1), row(c0 + 2), row(c0 + 3));
    for k in 0..hi - lo {
        let a = [r0[k], r1[k], r2[k], r3[k]];
        let b = [s0[k], s1[k], s2[k], s3[k]];
        for (acc_a, &a) in acc.iter_mut().zip(&a) {
            for (v, &b) in acc_a.iter_mut().zip(&b) {
                *v += a * b;
            }
        }
    }
    acc
}

fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

/// Columns `a`, `b` of the column-major `n`-row matrix `m` become
/// `cs·a + sn·b` and `−sn·a + cs·b`.
fn rotate_columns(m: &mut [f64], n: usize, a: usize, b: usize, cs: f64, sn: f64) {
    let (lo, hi) = m.split_at_mut(b * n);
    let ca = &mut lo[a * n..(a + 1) * n];
    let cb = &mut hi[..n];
    for (x, y) in ca.iter_mut().zip(cb.iter_mut()) {
        let (u, v) = (*x, *y);
        *x = cs * u + sn * v;
        *y = -sn * u + cs * v;
    }
}

impl QpSolver for DenseQp {
    fn name(&self) -> &'static str {
        "dense"
    }

    fn setup(problem: &QpProblem, settings: &QpSettings) -> Result<Self, SolverError> {
        settings.validate()?;
        let (n, m) = (problem.n(), problem.m());
        let mut p_pattern = Vec::with_capacity(problem.p.nzval.len());
        for c in 0..problem.p.n {
            for k in problem.p.colptr[c]..problem.p.colptr[c + 1] {
                let r = problem.p.rowval[k];
                if r > c {
                    return Err(SolverError::Structure("P must be upper triangular".into()));
                }
                p_pattern.push((r, c));
            }
        }
        let mut a_pattern = Vec::with_capacity(problem.a.nzval.len());
        for c in 0..problem.a.n {
            for k in problem.a.colptr[c]..problem.a.colptr[c + 1] {
                a_pattern.push((problem.a.rowval[k], c));
            }
        }
        let mut count = vec![0usize; m];
        let mut single = vec![usize::MAX; m];
        for &(r, c) in &a_pattern {
            count[r] += 1;
            single[r] = c;
        }
        let a_pattern = a_pattern.into_iter().map(|(r, c)| (r * n + c, r)).collect();
        for (s, &k) in single.iter_mut().zip(&count) {
            if k != 1 {
                *s = usize::MAX;
            }
        }
        let mut me = Self {
            n,
            m,
            single,
            zero: vec![false; m],
            row_cons: vec![[usize::MAX; 2]; m],
            dirty: true,
            factored: false,
            guess: Vec::with_capacity(n),
            g_m: Vec::with_capacity(n * n),
            g_s: vec![0.0; n * n],
            g_gram: vec![0.0; n * n],
            g_map: Vec::with_capacity(n),
            g_rhs: Vec::with_capacity(n),
            g_x0: vec![0.0; n],
            settings: *settings,
            p_pattern,
            a_pattern,
            h: vec![0.0; n * n],
            q: problem.q.clone(),
            a_rows: vec![0.0; m * n],
            l: problem.l.clone(),
            u: problem.u.clone(),
            setup_l: problem.l.clone(),
            setup_u: problem.u.clone(),
            cons: Vec::with_capacity(2 * m),
            j: vec![0.0; n * n],
            r: vec![0.0; n * n],
            active: Vec::with_capacity(n),
            mult: Vec::with_capacity(n),
            is_active: Vec::new(),
            d: vec![0.0; n],
            z: vec![0.0; n],
            first: vec![0; n],
            rstep: vec![0.0; n],
            normal: vec![0.0; n],
            solution: QpSolution::unsolved(n, m),
        };
        me.update_p(&problem.p.nzval)?;
        me.update_a(&problem.a.nzval)?;
        Ok(me)
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        check_update("q", q, self.n)?;
        self.q.copy_from_slice(q);
        Ok(())
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        check_bounds(l, u, &self.setup_l, &self.setup_u)?;
        self.l.copy_from_slice(l);
        self.u.copy_from_slice(u);
        // Which sides are finite may change (an obstacle row switched on).
        self.dirty = true;
        Ok(())
    }

    fn update_p(&mut self, values: &[f64]) -> Result<(), SolverError> {
        check_update("P values", values, self.p_pattern.len())?;
        self.factored = false;
        let n = self.n;
        // The entries outside the pattern are zero from setup on and never
        // written.
        for (&(r, c), &v) in self.p_pattern.iter().zip(values) {
            self.h[c * n + r] = v;
            self.h[r * n + c] = v;
        }
        Ok(())
    }

    fn update_a(&mut self, values: &[f64]) -> Result<(), SolverError> {
        check_update("A values", values, self.a_pattern.len())?;
        self.zero.fill(true);
        for (&(at, r), &v) in self.a_pattern.iter().zip(values) {
            self.a_rows[at] = v;
            if v != 0.0 {
                self.zero[r] = false;
            }
        }
        self.dirty = true;
        Ok(())
    }

    fn set_time_limit(&mut self, limit: Option<std::time::Duration>) {
        self.settings.time_limit = limit;
    }

    /// Takes the rows with non-zero duals in `y` as a guess of the active
    /// set: the next solve first tries them directly (one factorisation of
    /// their q × q Schur complement), repairs the guess in rounds and keeps
    /// the result once it satisfies the KKT conditions, else runs the dual
    /// active-set method from scratch. `x` is not needed.
    fn warm_start(&mut self, _x: &[f64], y: &[f64]) {
        self.guess.clear();
        for (row, &v) in y.iter().enumerate().take(self.m) {
            if v != 0.0 {
                let eq = self.l[row] == self.u[row];
                self.guess
                    .push((row, if eq || v < 0.0 { 1.0 } else { -1.0 }));
            }
        }
    }

    fn solve(&mut self) -> Result<&QpSolution, SolverError> {
        let t0 = Instant::now();
        if self.dirty {
            self.constraints();
            self.is_active.clear();
            self.is_active.resize(self.cons.len(), false);
            self.dirty = false;
        }
        let mut x = std::mem::take(&mut self.solution.x);
        x.resize(self.n, 0.0);
        let (status, iterations) = self.run(&mut x, t0);
        let sol = &mut self.solution;
        sol.y.iter_mut().for_each(|v| *v = 0.0);
        for (k, &ci) in self.active.iter().enumerate() {
            let c = self.cons[ci];
            sol.y[c.row] -= c.sign * self.mult[k];
        }
        sol.x = x;
        sol.status = status;
        sol.iterations = iterations;
        sol.objective = {
            let n = self.n;
            let hx: f64 = (0..n)
                .map(|c| sol.x[c] * dot(&self.h[c * n..(c + 1) * n], &sol.x))
                .sum();
            0.5 * hx + dot(&self.q, &sol.x)
        };
        sol.solve_time = t0.elapsed();
        Ok(&self.solution)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CscMatrix;

    /// A solver over `H = MᵀM + I` (n × n) whose rows `split..` couple only
    /// with their neighbour (an envelope), and one dense constraint row.
    fn solver(n: usize, split: usize, seed: u64) -> DenseQp {
        let mut state = seed;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let m: Vec<f64> = (0..n * n).map(|_| next()).collect();
        let h = |r: usize, c: usize| {
            let coupled = (r < split && c < split) || r.abs_diff(c) <= 1;
            let v: f64 = (0..n).map(|k| m[k * n + r] * m[k * n + c]).sum();
            if r == c {
                v + 1.0
            } else if coupled {
                v
            } else {
                0.0
            }
        };
        let (mut colptr, mut rowval, mut nz) = (vec![0], Vec::new(), Vec::new());
        for c in 0..n {
            for r in 0..=c {
                rowval.push(r);
                nz.push(h(r, c));
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, nz);
        let a = CscMatrix::new(1, n, (0..=n).collect(), vec![0; n], vec![1.0; n]);
        let qp = QpProblem::new(p, vec![0.0; n], a, vec![-1.0], vec![1.0]).expect("valid");
        DenseQp::setup(&qp, &QpSettings::default()).expect("valid")
    }

    #[test]
    fn the_tiled_factor_reproduces_the_matrix() {
        for (n, split) in [(4, 4), (7, 5), (13, 9), (20, 20), (22, 12)] {
            let mut s = solver(n, split, n as u64);
            assert!(s.factor());
            let l = &s.r;
            for i in 0..n {
                for c in 0..n {
                    let llt: f64 = (0..n).map(|k| l[i * n + k] * l[c * n + k]).sum();
                    let want = s.h[i * n + c];
                    assert!(
                        (llt - want).abs() < 1e-12,
                        "n {n} ({i}, {c}): {llt} vs {want}"
                    );
                    if c > i {
                        assert_eq!(l[i * n + c], 0.0, "upper part not zero");
                    }
                }
            }
        }
    }

    #[test]
    fn four_columns_at_once_match_one_at_a_time() {
        let n = 14;
        let mut s = solver(n, 10, 7);
        assert!(s.factor());
        // Columns starting at rows 0, 3, 9 and 13.
        let mut cols = vec![0.0; 4 * n];
        for (j, start) in [0, 3, 9, 13].into_iter().enumerate() {
            for i in start..n {
                cols[j * n + i] = 1.0 + (i * (j + 1)) as f64 * 0.1;
            }
        }
        let mut one = cols.clone();
        for (j, start) in [0, 3, 9, 13].into_iter().enumerate() {
            s.forward_from(&mut one[j * n..(j + 1) * n], start);
        }
        s.forward4(&mut cols);
        for (a, b) in cols.iter().zip(&one) {
            assert!((a - b).abs() < 1e-13, "{a} vs {b}");
        }
        // And L · (L⁻¹v) = v for the first.
        let l = &s.r;
        for i in 0..n {
            let lv: f64 = (0..=i).map(|k| l[i * n + k] * cols[k]).sum();
            assert!((lv - (1.0 + i as f64 * 0.1)).abs() < 1e-12);
        }
    }
}
