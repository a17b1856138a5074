//! The harvested LMPC QPs as data, for other suites (qpbenchmark's
//! `TestSet` in `benches/qpbenchmark/sidestep_mpc.py` loads them).
//!
//! One JSON file per QP, `min ½xᵀPx + qᵀx s.t. l ≤ Ax ≤ u`: `P` (its upper
//! triangle) and `A` in CSC (`m`, `n`, `colptr`, `rowval`, `nzval`), `q`,
//! `l`, `u` with `null` for an infinite bound (beyond ±1e20). Files are
//! named `lmpc-N<horizon>-s<seed>-t<tick>`: a match's files in tick order
//! are the warm sequence its loop solved.

use super::mpc::Sequence;
use serde_json::{Value, json};
use sidestep_mpc::{Form, LinearMpc, QP_MPC};
use sidestep_solvers::{ClarabelQp, CscMatrix, INFINITY_BOUND};

/// At most this many QPs per horizon and match.
pub const PER_MATCH: usize = 20;

fn csc(m: &CscMatrix<f64>) -> Value {
    json!({"m": m.m, "n": m.n, "colptr": m.colptr, "rowval": m.rowval, "nzval": m.nzval})
}

fn bounds(v: &[f64]) -> Vec<Option<f64>> {
    v.iter()
        .map(|&b| (b.abs() < INFINITY_BOUND).then_some(b))
        .collect()
}

/// At most this many MPC problem files per horizon, match and form.
pub const FILES_PER_MATCH: usize = 10;

/// `(file stem, SPEC §6 MPC file)` for the first [`FILES_PER_MATCH`]
/// ticks of each sequence, in both forms: `loop-N<horizon>-s<seed>-t<tick>-<form>`
/// (`sidestep mpc FILE` solves one again).
pub(crate) fn problem_files(sets: &[Sequence]) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    for s in sets {
        for t in s.ticks.iter().take(FILES_PER_MATCH) {
            for form in [Form::Linear, Form::Nonlinear] {
                let name = format!(
                    "loop-N{}-s{}-t{:05}-{}",
                    s.horizon,
                    s.seed,
                    t.index,
                    form.name()
                );
                out.push((name, s.problem(t, form).to_json()));
            }
        }
    }
    out
}

/// `(file stem, QP)` for the first [`PER_MATCH`] ticks of each sequence.
pub(crate) fn export(sets: &[Sequence]) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    for s in sets {
        for t in s.ticks.iter().take(PER_MATCH) {
            let p = s.problem(t, Form::Linear);
            let Ok(robot) = p.model.build(p.radius) else {
                continue;
            };
            let Ok(mut mpc) =
                LinearMpc::<ClarabelQp>::with_qp_settings(robot, p.settings.clone(), QP_MPC)
            else {
                continue;
            };
            let Ok(qp) = mpc.qp_problem(&p.x0, &p.reference, &p.obstacles) else {
                continue;
            };
            let name = format!("lmpc-N{}-s{}-t{:05}", s.horizon, s.seed, t.index);
            out.push((
                name.clone(),
                json!({
                    "name": name, "horizon": s.horizon, "seed": s.seed, "tick": t.index,
                    "P": csc(&qp.p), "q": qp.q, "A": csc(&qp.a),
                    "l": bounds(&qp.l), "u": bounds(&qp.u),
                }),
            ));
        }
    }
    out
}
