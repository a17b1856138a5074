//! The Riccati interior point ([`RiccatiQp`]) against Clarabel and the dense
//! active-set method on random optimal-control QPs (the same problem as a
//! sparse QP), with its own KKT residuals, limits and statuses.

#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use sidestep_solvers::{
    ClarabelQp, CscMatrix, DenseQp, OcpDims, OcpGuess, OcpMethod, OcpQp, QpProblem, QpSettings,
    QpSolver, RiccatiQp, SolveStatus,
};

/// The augmented Lagrangian at its default penalty and prediction with no
/// hand-over to the interior point.
const PURE_AL: OcpMethod = OcpMethod::AugmentedLagrangian {
    rho: 1e6,
    budget: u32::MAX,
    far_guess: f64::INFINITY,
    prediction: 1.0,
};

/// [`PURE_AL`] without the active-set prediction: semismooth Newton alone.
const UNPREDICTED_AL: OcpMethod = OcpMethod::AugmentedLagrangian {
    rho: 1e6,
    budget: u32::MAX,
    far_guess: f64::INFINITY,
    prediction: 0.0,
};

/// The methods of [`RiccatiQp`]: the interior point, the augmented Lagrangian with and without the prediction.
const METHODS: [OcpMethod; 3] = [OcpMethod::InteriorPoint, PURE_AL, UNPREDICTED_AL];

fn solver(dims: OcpDims, method: OcpMethod) -> RiccatiQp {
    let mut s = RiccatiQp::new(dims, tight()).unwrap();
    s.set_method(method).unwrap();
    s
}

/// A small deterministic generator (xorshift64*).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// A random feasible OCP QP: stable-ish dynamics, positive definite stage
/// costs with cross terms, input boxes, rows on the states sharing the
/// global variables (slack-like: p ≥ 0 with a weight), some rows absent.
fn random(seed: u64, dims: OcpDims) -> OcpQp {
    let (n, nx, nu, ng, np) = dims.sizes();
    let mut g = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut qp = OcpQp::new(dims);
    for v in &mut qp.x0 {
        *v = g.sym();
    }
    for k in 0..n {
        for i in 0..nx {
            for j in 0..nx {
                qp.a[(k * nx + i) * nx + j] = f64::from(u8::from(i == j)) + 0.2 * g.sym();
            }
            for j in 0..nu {
                qp.b[(k * nx + i) * nu + j] = 0.5 * g.sym();
            }
            qp.c[k * nx + i] = 0.1 * g.sym();
        }
        // A positive definite (x, u) block: MᵀM + 0.1 I.
        let d = nx + nu;
        let m: Vec<f64> = (0..d * d).map(|_| g.sym()).collect();
        let h = |i: usize, j: usize| {
            (0..d).map(|r| m[r * d + i] * m[r * d + j]).sum::<f64>()
                + if i == j { 0.1 } else { 0.0 }
        };
        for i in 0..nu {
            for j in 0..nu {
                qp.r[(k * nu + i) * nu + j] = h(nx + i, nx + j);
            }
            for j in 0..nx {
                // S_k for k ≥ 1 (x_0 is fixed).
                qp.s[(k * nu + i) * nx + j] = if k >= 1 { h(nx + i, j) } else { 0.0 };
            }
            qp.rv[k * nu + i] = g.sym();
            qp.u_lo[k * nu + i] = -1.0;
            qp.u_hi[k * nu + i] = 1.0;
        }
        // Q of x_{k+1} (block k); blocks 0 … N−2 are redrawn below with
        // their S, x_N's stays.
        for i in 0..nx {
            for j in 0..nx {
                qp.q[(k * nx + i) * nx + j] = h(i, j);
            }
            qp.qv[k * nx + i] = g.sym();
        }
    }
    // Every stage k ≥ 1: [Q_k S_kᵀ; S_k R_k] from one positive definite
    // block (Q of x_k is block k − 1), so the whole Hessian is positive
    // definite.
    for k in 1..n {
        let d = nx + nu;
        let m: Vec<f64> = (0..d * d).map(|_| g.sym()).collect();
        let h = |i: usize, j: usize| {
            (0..d).map(|r| m[r * d + i] * m[r * d + j]).sum::<f64>()
                + if i == j { 0.1 } else { 0.0 }
        };
        for i in 0..nx {
            for j in 0..nx {
                qp.q[((k - 1) * nx + i) * nx + j] = h(i, j);
            }
        }
        for i in 0..nu {
            for j in 0..nu {
                qp.r[(k * nu + i) * nu + j] = h(nx + i, nx + j);
            }
            for j in 0..nx {
                qp.s[(k * nu + i) * nx + j] = h(nx + i, j);
            }
        }
    }
    // A feasible point: random inputs in the box rolled out, p = 0.
    let mut x = qp.x0.clone();
    let mut xs = Vec::new();
    for k in 0..n {
        let u: Vec<f64> = (0..nu).map(|_| 0.8 * g.sym()).collect();
        let next: Vec<f64> = (0..nx)
            .map(|i| {
                qp.c[k * nx + i]
                    + (0..nx)
                        .map(|j| qp.a[(k * nx + i) * nx + j] * x[j])
                        .sum::<f64>()
                    + (0..nu)
                        .map(|j| qp.b[(k * nx + i) * nu + j] * u[j])
                        .sum::<f64>()
            })
            .collect();
        xs.push(next.clone());
        x = next;
    }
    for k in 0..n {
        for r in 0..ng {
            let row = k * ng + r;
            for i in 0..nx {
                qp.cg[row * nx + i] = g.sym();
            }
            // Each row may lean on one global variable, as an obstacle row
            // on its slack.
            if np > 0 && g.next() < 0.7 {
                qp.eg[row * np + (row % np)] = 1.0;
            }
            let val: f64 = (0..nx).map(|i| qp.cg[row * nx + i] * xs[k][i]).sum();
            match (g.next() * 4.0) as u32 {
                0 => {} // absent
                1 => qp.g_lo[row] = val - 0.1 * g.next(),
                2 => qp.g_hi[row] = val + 0.1 * g.next(),
                _ => {
                    qp.g_lo[row] = val - 0.2 * g.next();
                    qp.g_hi[row] = val + 0.2 * g.next();
                }
            }
        }
    }
    for j in 0..np {
        qp.w[j] = 1.0 + 10.0 * g.next();
        qp.pv[j] = 5.0 * g.next();
        qp.p_lo[j] = 0.0;
    }
    qp
}

/// A sparse row: entries (column, value) and its bounds.
type Row = (Vec<(usize, f64)>, f64, f64);

/// The same problem as a sparse QP over (u_0…u_{N−1}, x_1…x_N, p).
fn sparse(qp: &OcpQp) -> QpProblem {
    let (n, nx, nu, ng, np) = qp.dims.sizes();
    let vars = n * nu + n * nx + np;
    let (iu, ix, ip) = (
        |k: usize| k * nu,
        |k: usize| n * nu + (k - 1) * nx,
        n * nu + n * nx,
    );
    let mut p = vec![0.0; vars * vars];
    let mut q = vec![0.0; vars];
    for k in 0..n {
        for i in 0..nu {
            for j in 0..nu {
                p[(iu(k) + i) * vars + iu(k) + j] = qp.r[(k * nu + i) * nu + j];
            }
            q[iu(k) + i] = qp.rv[k * nu + i];
            if k >= 1 {
                for j in 0..nx {
                    let v = qp.s[(k * nu + i) * nx + j];
                    p[(iu(k) + i) * vars + ix(k) + j] = v;
                    p[(ix(k) + j) * vars + iu(k) + i] = v;
                }
            }
        }
        for i in 0..nx {
            for j in 0..nx {
                p[(ix(k + 1) + i) * vars + ix(k + 1) + j] = qp.q[(k * nx + i) * nx + j];
            }
            q[ix(k + 1) + i] = qp.qv[k * nx + i];
        }
    }
    for j in 0..np {
        p[(ip + j) * vars + ip + j] = qp.w[j];
        q[ip + j] = qp.pv[j];
    }
    let mut rows: Vec<Row> = Vec::new();
    for k in 0..n {
        for i in 0..nx {
            let mut r = vec![(ix(k + 1) + i, 1.0)];
            let mut rhs = qp.c[k * nx + i];
            for j in 0..nx {
                let a = qp.a[(k * nx + i) * nx + j];
                if k == 0 {
                    rhs += a * qp.x0[j];
                } else {
                    r.push((ix(k) + j, -a));
                }
            }
            for j in 0..nu {
                r.push((iu(k) + j, -qp.b[(k * nx + i) * nu + j]));
            }
            rows.push((r, rhs, rhs));
        }
    }
    for k in 0..n {
        for g in 0..ng {
            let row = k * ng + g;
            let mut r: Vec<(usize, f64)> = (0..nx)
                .map(|i| (ix(k + 1) + i, qp.cg[row * nx + i]))
                .collect();
            r.extend((0..np).map(|j| (ip + j, qp.eg[row * np + j])));
            rows.push((r, qp.g_lo[row], qp.g_hi[row]));
        }
        for i in 0..nu {
            rows.push((
                vec![(iu(k) + i, 1.0)],
                qp.u_lo[k * nu + i],
                qp.u_hi[k * nu + i],
            ));
        }
    }
    for j in 0..np {
        rows.push((vec![(ip + j, 1.0)], qp.p_lo[j], qp.p_hi[j]));
    }
    let m = rows.len();
    let mut a = vec![0.0; m * vars];
    let (mut l, mut u) = (Vec::new(), Vec::new());
    for (i, (r, lo, hi)) in rows.iter().enumerate() {
        for &(c, v) in r {
            a[i * vars + c] += v;
        }
        l.push(*lo);
        u.push(*hi);
    }
    let csc = |d: &[f64], rows: usize, upper: bool| {
        let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
        for c in 0..vars {
            for r in 0..rows {
                let v = d[r * vars + c];
                if v != 0.0 && (!upper || r <= c) {
                    rowval.push(r);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
        CscMatrix::new(rows, vars, colptr, rowval, nzval)
    };
    QpProblem::new(csc(&p, vars, true), q, csc(&a, m, false), l, u).unwrap()
}

fn dims(horizon: usize, ng: usize, np: usize) -> OcpDims {
    OcpDims {
        horizon,
        nx: 3,
        nu: 2,
        ng,
        np,
    }
}

fn tight() -> QpSettings {
    QpSettings {
        eps_abs: 1e-9,
        eps_rel: 1e-9,
        max_iter: 100,
        ..QpSettings::default()
    }
}

/// Solves `qp` with the Riccati method and with Clarabel on its sparse
/// form; returns the two objectives and the largest difference of the
/// primal solutions.
fn agree(qp: &OcpQp) -> (f64, f64, f64, u32) {
    agree_with(qp, OcpMethod::InteriorPoint)
}

/// [`agree`] with either method.
fn agree_with(qp: &OcpQp, method: OcpMethod) -> (f64, f64, f64, u32) {
    let mut ric = solver(qp.dims, method);
    let sol = ric.solve(qp, None).unwrap().clone();
    assert_eq!(sol.status, SolveStatus::Solved, "{:?} {method:?}", qp.dims);
    // The solver's J (on the kernel's fixed-size blocks) is the QP's.
    let j = qp.objective(&sol.x, &sol.u, &sol.p);
    assert!(
        (sol.objective - j).abs() <= 1e-12 * (1.0 + j.abs()),
        "{} against {j}",
        sol.objective
    );
    let sp = sparse(qp);
    let mut cl = ClarabelQp::setup(&sp, &tight()).unwrap();
    let c = cl.solve().unwrap();
    assert_eq!(c.status, SolveStatus::Solved);
    let OcpDims {
        horizon: n, nx, nu, ..
    } = qp.dims;
    let ours: Vec<f64> = sol.u.iter().chain(&sol.x).chain(&sol.p).copied().collect();
    let diff = ours
        .iter()
        .zip(&c.x)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert_eq!(ours.len(), n * nu + n * nx + qp.dims.np);
    (sol.objective, sp.objective(&c.x), diff, sol.iterations)
}

#[test]
fn an_unconstrained_lq_is_solved_in_one_step_exactly() {
    // No bounds at all: one Newton step is the Riccati solution.
    let mut qp = random(1, dims(12, 0, 0));
    qp.u_lo.iter_mut().for_each(|v| *v = f64::NEG_INFINITY);
    qp.u_hi.iter_mut().for_each(|v| *v = f64::INFINITY);
    for method in METHODS {
        let (ours, clarabel, diff, iters) = agree_with(&qp, method);
        assert!(iters <= 2, "{method:?}: {iters} iterations");
        assert!(diff < 1e-7 && (ours - clarabel).abs() < 1e-7 * (1.0 + clarabel.abs()));
    }
}

#[test]
fn riccati_agrees_with_clarabel_on_random_ocp_qps() {
    for seed in 0..40 {
        let (n, ng, np) = [(5, 2, 1), (10, 4, 2), (20, 3, 3), (8, 0, 0)][seed as usize % 4];
        let qp = random(seed, dims(n, ng, np));
        for method in METHODS {
            let (ours, clarabel, diff, iters) = agree_with(&qp, method);
            assert!(
                (ours - clarabel).abs() <= 1e-6 * (1.0 + clarabel.abs()),
                "seed {seed} {method:?}: J {ours} against Clarabel's {clarabel}"
            );
            assert!(
                diff < 1e-4,
                "seed {seed} {method:?}: solutions differ by {diff}"
            );
            // Cold, semismooth Newton walks the active set in (83 steps
            // at most on these 40); warm is its use.
            let most = if method == OcpMethod::InteriorPoint {
                40
            } else {
                90
            };
            assert!(iters <= most, "seed {seed} {method:?}: {iters} iterations");
        }
    }
}

/// Stage sizes other than the MPC's (3, 2) and (3, 3) run on the padded
/// kernels (4 × 4, 8 × 8): the same optimum as Clarabel; larger stages
/// and an empty horizon are typed errors.
#[test]
fn padded_stage_sizes_agree_with_clarabel() {
    for (seed, (nx, nu)) in [(2, 1), (3, 1), (4, 4), (1, 3), (5, 3), (8, 8), (6, 2)]
        .into_iter()
        .enumerate()
    {
        let d = OcpDims {
            horizon: 9,
            nx,
            nu,
            ng: 2,
            np: 1,
        };
        let qp = random(seed as u64, d);
        for method in METHODS {
            let (ours, clarabel, diff, _) = agree_with(&qp, method);
            assert!(
                (ours - clarabel).abs() <= 1e-6 * (1.0 + clarabel.abs()) && diff < 1e-4,
                "nx {nx} nu {nu} {method:?}: J {ours} against Clarabel's {clarabel}, diff {diff}"
            );
        }
    }
    for (nx, nu, horizon, field) in [(9, 2, 5, "nx"), (3, 9, 5, "nu"), (3, 2, 0, "horizon")] {
        let d = OcpDims {
            horizon,
            nx,
            nu,
            ng: 1,
            np: 1,
        };
        match RiccatiQp::new(d, tight()) {
            Err(sidestep_solvers::SolverError::Dimension { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{d:?}: {other:?}"),
        }
    }
}

#[test]
fn riccati_agrees_with_the_dense_active_set_method() {
    // DenseQp needs a positive definite Hessian over all variables: the
    // random stage blocks and w > 0 give one.
    for seed in 100..110 {
        let qp = random(seed, dims(10, 3, 2));
        let sp = sparse(&qp);
        let mut dense = DenseQp::setup(&sp, &tight()).unwrap();
        let d = dense.solve().unwrap().clone();
        assert_eq!(d.status, SolveStatus::Solved, "seed {seed}");
        for method in METHODS {
            let mut ric = solver(qp.dims, method);
            let r = ric.solve(&qp, None).unwrap();
            let jd = sp.objective(&d.x);
            assert!(
                (r.objective - jd).abs() <= 1e-6 * (1.0 + jd.abs()),
                "seed {seed} {method:?}: {} against {jd}",
                r.objective
            );
        }
    }
}

#[test]
fn its_answers_satisfy_the_kkt_conditions() {
    for method in METHODS {
        kkt_holds(method);
    }
}

fn kkt_holds(method: OcpMethod) {
    let qp = random(7, dims(15, 4, 2));
    let mut ric = solver(qp.dims, method);
    let sol = ric.solve(&qp, None).unwrap().clone();
    assert_eq!(sol.status, SolveStatus::Solved);
    let sp = sparse(&qp);
    let (n, nx, nu, ng, np) = qp.dims.sizes();
    let z: Vec<f64> = sol.u.iter().chain(&sol.x).chain(&sol.p).copied().collect();
    // Primal: every row of the sparse form within its bounds.
    let m = sp.m();
    let mut az = vec![0.0; m];
    for c in 0..sp.n() {
        for k in sp.a.colptr[c]..sp.a.colptr[c + 1] {
            az[sp.a.rowval[k]] += sp.a.nzval[k] * z[c];
        }
    }
    for r in 0..m {
        assert!(
            az[r] >= sp.l[r] - 1e-7 && az[r] <= sp.u[r] + 1e-7,
            "row {r}"
        );
    }
    // Complementarity: a multiplier only on an active bound, with the sign
    // of its side.
    let check = |y: f64, v: f64, lo: f64, hi: f64| {
        if y > 1e-6 {
            assert!((v - lo).abs() < 1e-5, "lower multiplier {y} off its bound");
        }
        if y < -1e-6 {
            assert!((v - hi).abs() < 1e-5, "upper multiplier {y} off its bound");
        }
    };
    for k in 0..n {
        for g in 0..ng {
            let row = k * ng + g;
            let v: f64 = (0..nx)
                .map(|i| qp.cg[row * nx + i] * sol.x[k * nx + i])
                .sum::<f64>()
                + (0..np).map(|j| qp.eg[row * np + j] * sol.p[j]).sum::<f64>();
            check(sol.y_g[row], v, qp.g_lo[row], qp.g_hi[row]);
        }
        for i in 0..nu {
            check(
                sol.y_u[k * nu + i],
                sol.u[k * nu + i],
                qp.u_lo[k * nu + i],
                qp.u_hi[k * nu + i],
            );
        }
    }
    for j in 0..np {
        check(sol.y_p[j], sol.p[j], qp.p_lo[j], qp.p_hi[j]);
    }
}

#[test]
fn limits_return_the_iterate_with_a_status() {
    let qp = random(3, dims(20, 4, 2));
    let mut few = RiccatiQp::new(
        qp.dims,
        QpSettings {
            max_iter: 2,
            ..tight()
        },
    )
    .unwrap();
    let s = few.solve(&qp, None).unwrap();
    assert_eq!(s.status, SolveStatus::MaxIterations);
    assert_eq!(s.iterations, 2);
    assert!(s.x.iter().all(|v| v.is_finite()));
    let mut quick = RiccatiQp::new(qp.dims, tight()).unwrap();
    quick.set_time_limit(Some(std::time::Duration::ZERO));
    assert_eq!(quick.solve(&qp, None).unwrap().status, SolveStatus::MaxTime);
    // Wrong dimensions and bad data are errors, not panics.
    let other = random(3, dims(10, 4, 2));
    assert!(few.solve(&other, None).is_err());
    let mut bad = qp.clone();
    bad.b[4] = f64::NAN;
    assert!(few.solve(&bad, None).is_err());
    let mut short = qp.clone();
    short.x0.pop();
    assert!(few.solve(&short, None).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Any seed and size: the same optimum as Clarabel.
    #[test]
    fn riccati_matches_clarabel(seed in 0u64..1_000_000, n in 1usize..25, ng in 0usize..5, np in 0usize..4) {
        let qp = random(seed, dims(n, ng, np));
        let (ours, clarabel, _, _) = agree(&qp);
        prop_assert!((ours - clarabel).abs() <= 1e-6 * (1.0 + clarabel.abs()), "J {} vs {}", ours, clarabel);
    }

    /// The augmented Lagrangian too, cold.
    #[test]
    fn augmented_lagrangian_matches_clarabel(seed in 0u64..1_000_000, n in 1usize..25, ng in 0usize..5, np in 0usize..4) {
        let qp = random(seed, dims(n, ng, np));
        let (ours, clarabel, _, _) = agree_with(&qp, PURE_AL);
        prop_assert!((ours - clarabel).abs() <= 1e-6 * (1.0 + clarabel.abs()), "J {} vs {}", ours, clarabel);
    }
}

/// Warm from the last solve (primal and multipliers) after a small
/// change of x₀, the augmented Lagrangian reaches the cold solve's
/// optimum in fewer Newton steps, and fewer again with the active-set
/// prediction (rows the multipliers call active that the 1 mm moved
/// inside their bounds enter at once, not one short step at a time); the
/// interior point ignores the multipliers and takes as many as cold.
#[test]
fn a_warm_augmented_lagrangian_needs_few_newton_steps() {
    let (mut predicted, mut unpredicted, mut cold_steps) = (0, 0, 0);
    for seed in 0..20 {
        let qp = random(seed, dims(20, 3, 2));
        let mut al = solver(qp.dims, PURE_AL);
        let first = al.solve(&qp, None).unwrap().clone();
        assert_eq!(first.status, SolveStatus::Solved);
        let mut next = qp.clone();
        next.x0[0] += 1e-3;
        let guess = OcpGuess {
            u: &first.u,
            p: &first.p,
            y_g: &first.y_g,
            y_u: &first.y_u,
            y_p: &first.y_p,
        };
        let cold = al.solve(&next, None).unwrap().clone();
        for (method, steps) in [
            (PURE_AL, &mut predicted),
            (UNPREDICTED_AL, &mut unpredicted),
        ] {
            al.set_method(method).unwrap();
            let warm = al.solve_from(&next, &guess).unwrap().clone();
            assert_eq!(warm.status, SolveStatus::Solved, "seed {seed}");
            assert!(
                (warm.objective - cold.objective).abs() <= 1e-7 * (1.0 + cold.objective.abs()),
                "seed {seed} {method:?}: warm {} against cold {}",
                warm.objective,
                cold.objective
            );
            *steps += warm.iterations;
        }
        cold_steps += cold.iterations;
    }
    // 40 against 178 against 496 cold: two steps a solve.
    assert!(
        2 * unpredicted <= cold_steps,
        "warm {unpredicted} Newton steps against cold {cold_steps}"
    );
    assert!(
        predicted <= 2 * 20 && 4 * predicted <= unpredicted,
        "predicted {predicted} against {unpredicted}"
    );
}

/// Past its budget of Newton steps the augmented Lagrangian hands the
/// solve to the interior point, which reaches the same optimum; the
/// iterations count both. From a guess too far it hands over at once.
#[test]
fn past_its_budget_the_augmented_lagrangian_hands_over() {
    let qp = random(2, dims(20, 3, 3));
    let (pure, clarabel, _, steps) = agree_with(&qp, PURE_AL);
    assert!(steps > 4, "{steps} steps: not a case for a budget of 2");
    let short = OcpMethod::AugmentedLagrangian {
        rho: 1e6,
        budget: 2,
        far_guess: f64::INFINITY,
        prediction: 1.0,
    };
    let (handed, _, diff, total) = agree_with(&qp, short);
    let ipm = agree(&qp).3;
    assert!(
        total > 2 && total <= 2 + ipm + 3,
        "{total}: 2 steps, then about the interior point's {ipm}"
    );
    for j in [pure, handed] {
        assert!(
            (j - clarabel).abs() <= 1e-6 * (1.0 + clarabel.abs()),
            "J {j} against {clarabel}"
        );
    }
    assert!(diff < 1e-4);
    // A guess farther than `far_guess` goes to the interior point at once:
    // exactly its iterations.
    let near = OcpMethod::AugmentedLagrangian {
        rho: 1e6,
        budget: 15,
        far_guess: 1e-3,
        prediction: 1.0,
    };
    let (j, _, _, its) = agree_with(&qp, near);
    assert_eq!(its, ipm);
    assert!((j - clarabel).abs() <= 1e-6 * (1.0 + clarabel.abs()));
}

/// The penalty, the farthest guess and the prediction constant are
/// validated where they are set.
#[test]
fn a_bad_penalty_is_a_typed_error() {
    let mut s = RiccatiQp::new(dims(5, 1, 1), tight()).unwrap();
    for (rho, far_guess, prediction, field) in [
        (0.0, 1.0, 1.0, "rho"),
        (-1.0, 1.0, 1.0, "rho"),
        (f64::NAN, 1.0, 1.0, "rho"),
        (f64::INFINITY, 1.0, 1.0, "rho"),
        (1e6, 0.0, 1.0, "far_guess"),
        (1e6, f64::NAN, 1.0, "far_guess"),
        (1e6, 1.0, -1.0, "prediction"),
        (1e6, 1.0, f64::NAN, "prediction"),
        (1e6, 1.0, f64::INFINITY, "prediction"),
    ] {
        let method = OcpMethod::AugmentedLagrangian {
            rho,
            budget: 10,
            far_guess,
            prediction,
        };
        match s.set_method(method) {
            Err(sidestep_solvers::SolverError::Setting(f)) => assert_eq!(f, field),
            other => panic!("{method:?}: {other:?}"),
        }
    }
    assert_eq!(s.method(), OcpMethod::InteriorPoint);
    // No prediction (0) is a valid setting.
    let off = OcpMethod::AugmentedLagrangian {
        rho: 1e6,
        budget: 10,
        far_guess: 1.0,
        prediction: 0.0,
    };
    s.set_method(off).unwrap();
    assert_eq!(s.method(), off);
}

/// A case proptest found: at tolerance 1e-9 λ/s reaches 1e17 on the
/// active sides and H_uu's factor breaks down (a pivot of −7e3 beside
/// 1.5e17) on iteration 15. With the barrier terms capped on a breakdown
/// the solve reaches the tolerance and Clarabel's optimum.
#[test]
fn a_late_breakdown_of_the_factor_is_capped_and_solved() {
    let qp = random(677_545, dims(15, 4, 3));
    let (ours, clarabel, diff, iterations) = agree(&qp);
    assert!(
        (ours - clarabel).abs() <= 1e-8,
        "J {ours} against {clarabel}"
    );
    assert!(diff < 1e-4, "solutions differ by {diff}");
    assert!(iterations > 15, "{iterations}: the breakdown came on 15");
}

/// A robot passing a wall at 1 m/s: position (px, py) and lateral speed
/// vy, inputs (vx, ay) (dt = 0.1, |u| ≤ 3), the cost tracking px = t from
/// `start` and py = 0, one row per stage `py ≥ h` where px is in [a, b).
fn wall_qp(x0: [f64; 3], start: f64, (a, b, h): (f64, f64, f64)) -> OcpQp {
    let n = 20;
    let mut qp = OcpQp::new(dims(n, 1, 0));
    qp.x0.copy_from_slice(&x0);
    let dt = 0.1;
    for k in 0..n {
        let (at3, at2) = (
            |i: usize, j: usize| (k * 3 + i) * 3 + j,
            |i: usize, j: usize| (k * 3 + i) * 2 + j,
        );
        for (i, w) in [1.0, 1.0, 0.1].into_iter().enumerate() {
            qp.a[at3(i, i)] = 1.0;
            qp.q[at3(i, i)] = w;
        }
        qp.a[at3(1, 2)] = dt;
        qp.b[at2(0, 0)] = dt;
        qp.b[at2(2, 1)] = dt;
        for i in 0..2 {
            qp.r[(k * 2 + i) * 2 + i] = 0.01;
            qp.u_lo[k * 2 + i] = -3.0;
            qp.u_hi[k * 2 + i] = 3.0;
        }
        let px = start + (k + 1) as f64 * dt;
        qp.qv[k * 3] = -px;
        qp.cg[k * 3 + 1] = 1.0;
        if (a..b).contains(&px) {
            qp.g_lo[k] = h;
        }
    }
    qp
}

/// The wall grew between two ticks (the next tick 0.2 s on, warm from the
/// last answer moved forward two stages): its new rows are pushed into one
/// after another as the path swings wider. Semismooth Newton's searched
/// steps add them one short step at a time; the augmented Lagrangian's
/// first step from the predicted multipliers, taken in full, lands on
/// the new active set in one (7 Newton steps against 15 and 16; searched,
/// the predicted solve took 14 and 16 too).
#[test]
fn a_full_first_step_takes_a_grown_wall_at_once() {
    for (was, is) in [
        ((1.2, 1.5, 0.2), (0.9, 1.9, 0.4)),
        ((1.5, 1.8, 0.2), (1.0, 2.1, 0.5)),
    ] {
        let mut qp_solver = solver(dims(20, 1, 0), OcpMethod::InteriorPoint);
        let first = qp_solver
            .solve(&wall_qp([0.0; 3], 0.0, was), None)
            .unwrap()
            .clone();
        assert_eq!(first.status, SolveStatus::Solved);
        // Two stages on: the state at stage 2, the answer moved forward
        // (its last blocks repeated).
        let forward = |v: &[f64], width: usize| {
            let mut out = v[2 * width..].to_vec();
            out.extend_from_slice(&v[v.len() - 2 * width..]);
            out
        };
        let (u, y_g, y_u) = (
            forward(&first.u, 2),
            forward(&first.y_g, 1),
            forward(&first.y_u, 2),
        );
        let next = wall_qp([first.x[3], first.x[4], first.x[5]], 0.2, is);
        let cold = qp_solver.solve(&next, None).unwrap().clone();
        let guess = OcpGuess {
            u: &u,
            y_g: &y_g,
            y_u: &y_u,
            ..OcpGuess::default()
        };
        let mut steps = [0; 2];
        for (method, steps) in [PURE_AL, UNPREDICTED_AL].into_iter().zip(&mut steps) {
            qp_solver.set_method(method).unwrap();
            let warm = qp_solver.solve_from(&next, &guess).unwrap();
            assert_eq!(warm.status, SolveStatus::Solved);
            assert!(
                (warm.objective - cold.objective).abs() <= 1e-7 * (1.0 + cold.objective.abs()),
                "{method:?}: J {} against the interior point's {}",
                warm.objective,
                cold.objective
            );
            *steps = warm.iterations;
        }
        let [full, searched] = steps;
        assert!(
            full <= 8 && 2 * full <= searched,
            "{full} Newton steps against {searched}"
        );
    }
}
