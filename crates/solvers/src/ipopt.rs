//! IPOPT behind [`NlpSolver`] (cargo feature `ipopt`), through its C
//! interface (`IpStdCInterface.h`) against the system library (Debian:
//! `coinor-libipopt-dev`). The problem's Jacobian pattern and its Hessian
//! of the Lagrangian (made positive semi-definite by the problem, as the
//! SQP uses it) are handed over as they are; MUMPS is the linear solver.
#![allow(unsafe_code)]

use crate::{NlpProblem, NlpSettings, NlpSolution, NlpSolver, SolveStatus, SolverError};
use std::ffi::{CString, c_char, c_int, c_void};
use std::time::Instant;

type Index = c_int;
type Number = f64;
type Bool = c_int;

#[repr(C)]
struct IpoptProblemInfo {
    _private: [u8; 0],
}
type IpoptProblem = *mut IpoptProblemInfo;

type EvalF = extern "C" fn(Index, *mut Number, Bool, *mut Number, *mut c_void) -> Bool;
type EvalGradF = extern "C" fn(Index, *mut Number, Bool, *mut Number, *mut c_void) -> Bool;
type EvalG = extern "C" fn(Index, *mut Number, Bool, Index, *mut Number, *mut c_void) -> Bool;
type EvalJacG = extern "C" fn(
    Index,
    *mut Number,
    Bool,
    Index,
    Index,
    *mut Index,
    *mut Index,
    *mut Number,
    *mut c_void,
) -> Bool;
type EvalH = extern "C" fn(
    Index,
    *mut Number,
    Bool,
    Number,
    Index,
    *mut Number,
    Bool,
    Index,
    *mut Index,
    *mut Index,
    *mut Number,
    *mut c_void,
) -> Bool;

type Intermediate = extern "C" fn(
    Index,
    Index,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Index,
    *mut c_void,
) -> Bool;

#[link(name = "ipopt")]
unsafe extern "C" {
    fn SetIntermediateCallback(problem: IpoptProblem, cb: Intermediate) -> Bool;
    fn CreateIpoptProblem(
        n: Index,
        x_l: *mut Number,
        x_u: *mut Number,
        m: Index,
        g_l: *mut Number,
        g_u: *mut Number,
        nele_jac: Index,
        nele_hess: Index,
        index_style: Index,
        eval_f: EvalF,
        eval_g: EvalG,
        eval_grad_f: EvalGradF,
        eval_jac_g: EvalJacG,
        eval_h: EvalH,
    ) -> IpoptProblem;
    fn FreeIpoptProblem(problem: IpoptProblem);
    fn AddIpoptStrOption(problem: IpoptProblem, keyword: *mut c_char, val: *mut c_char) -> Bool;
    fn AddIpoptNumOption(problem: IpoptProblem, keyword: *mut c_char, val: Number) -> Bool;
    fn AddIpoptIntOption(problem: IpoptProblem, keyword: *mut c_char, val: Index) -> Bool;
    fn IpoptSolve(
        problem: IpoptProblem,
        x: *mut Number,
        g: *mut Number,
        obj_val: *mut Number,
        mult_g: *mut Number,
        mult_x_l: *mut Number,
        mult_x_u: *mut Number,
        user_data: *mut c_void,
    ) -> c_int;
}

/// What the callbacks see: the problem and its patterns.
struct Context<'a> {
    problem: &'a dyn NlpProblem,
    jac: Vec<(usize, usize)>,
    hess: Vec<(usize, usize)>,
    y: Vec<f64>,
    iterations: u32,
}

/// Counts IPOPT's iterations.
extern "C" fn intermediate(
    _mode: Index,
    iter: Index,
    _: Number,
    _: Number,
    _: Number,
    _: Number,
    _: Number,
    _: Number,
    _: Number,
    _: Number,
    _: Index,
    data: *mut c_void,
) -> Bool {
    // SAFETY: `data` is the live `Context` passed to IpoptSolve.
    unsafe {
        let c = &mut *data.cast::<Context<'_>>();
        c.iterations = u32::try_from(iter).unwrap_or(0);
    }
    1
}

/// The callbacks' view of IPOPT's arrays.
///
/// # Safety
/// `data` is the `Context` passed to `IpoptSolve`; `x` has `n` entries.
unsafe fn parts<'a>(
    data: *mut c_void,
    n: Index,
    x: *mut Number,
) -> (&'a mut Context<'a>, &'a [f64]) {
    // SAFETY: IPOPT hands back the user data given to IpoptSolve (a live
    // `Context`) and an array of the n variables.
    unsafe {
        (
            &mut *data.cast::<Context<'a>>(),
            std::slice::from_raw_parts(x, usize::try_from(n).unwrap_or(0)),
        )
    }
}

extern "C" fn eval_f(
    n: Index,
    x: *mut Number,
    _: Bool,
    obj: *mut Number,
    data: *mut c_void,
) -> Bool {
    // SAFETY: see `parts`; `obj` points to one number.
    unsafe {
        let (c, z) = parts(data, n, x);
        *obj = c.problem.cost(z);
    }
    1
}

extern "C" fn eval_grad_f(
    n: Index,
    x: *mut Number,
    _: Bool,
    g: *mut Number,
    data: *mut c_void,
) -> Bool {
    // SAFETY: see `parts`; `g` has n entries.
    unsafe {
        let (c, z) = parts(data, n, x);
        c.problem
            .gradient(z, std::slice::from_raw_parts_mut(g, z.len()));
    }
    1
}

extern "C" fn eval_g(
    n: Index,
    x: *mut Number,
    _: Bool,
    m: Index,
    g: *mut Number,
    data: *mut c_void,
) -> Bool {
    // SAFETY: see `parts`; `g` has m entries.
    unsafe {
        let (c, z) = parts(data, n, x);
        let m = usize::try_from(m).unwrap_or(0);
        c.problem
            .constraints(z, std::slice::from_raw_parts_mut(g, m));
    }
    1
}

/// Writes `pattern` (row, column; swapped when `swap`) into IPOPT's index
/// arrays of `nele` entries.
///
/// # Safety
/// `rows` and `cols` point to `nele` writable entries.
unsafe fn write_pattern(
    pattern: &[(usize, usize)],
    rows: *mut Index,
    cols: *mut Index,
    nele: usize,
    swap: bool,
) {
    // SAFETY: the caller's contract.
    let (r, k) = unsafe {
        (
            std::slice::from_raw_parts_mut(rows, nele),
            std::slice::from_raw_parts_mut(cols, nele),
        )
    };
    for (i, &(row, col)) in pattern.iter().enumerate().take(nele) {
        let (a, b) = if swap { (col, row) } else { (row, col) };
        r[i] = Index::try_from(a).unwrap_or(0);
        k[i] = Index::try_from(b).unwrap_or(0);
    }
}

extern "C" fn eval_jac_g(
    n: Index,
    x: *mut Number,
    _: Bool,
    _m: Index,
    nele: Index,
    rows: *mut Index,
    cols: *mut Index,
    values: *mut Number,
    data: *mut c_void,
) -> Bool {
    let nele = usize::try_from(nele).unwrap_or(0);
    // SAFETY: IPOPT asks for the structure (values null) or the values
    // (rows, cols null) of nele entries; `data` as in `parts`.
    unsafe {
        let c = &mut *data.cast::<Context<'_>>();
        if values.is_null() {
            write_pattern(&c.jac, rows, cols, nele, false);
        } else {
            let (c, z) = parts(data, n, x);
            c.problem
                .jacobian_values(z, std::slice::from_raw_parts_mut(values, nele));
        }
    }
    1
}

extern "C" fn eval_h(
    n: Index,
    x: *mut Number,
    _: Bool,
    obj_factor: Number,
    m: Index,
    lambda: *mut Number,
    _: Bool,
    nele: Index,
    rows: *mut Index,
    cols: *mut Index,
    values: *mut Number,
    data: *mut c_void,
) -> Bool {
    let nele = usize::try_from(nele).unwrap_or(0);
    // SAFETY: as `eval_jac_g`; `lambda` has m entries when values is set.
    unsafe {
        let c = &mut *data.cast::<Context<'_>>();
        if values.is_null() {
            // IPOPT wants the lower triangle; ours is the upper: swap.
            write_pattern(&c.hess, rows, cols, nele, true);
            return 1;
        }
        // Ours is the Hessian of f + yᵀc; IPOPT's of σ f + λᵀc: scale.
        if obj_factor <= 0.0 {
            return 0;
        }
        let m = usize::try_from(m).unwrap_or(0);
        let lam = std::slice::from_raw_parts(lambda, m);
        for (y, &l) in c.y.iter_mut().zip(lam) {
            *y = l / obj_factor;
        }
        let (c, z) = parts(data, n, x);
        let out = std::slice::from_raw_parts_mut(values, nele);
        c.problem.exact_hessian_values(z, &c.y, out);
        for v in out.iter_mut() {
            *v *= obj_factor;
        }
    }
    1
}

/// IPOPT (interior point, MUMPS) behind [`NlpSolver`].
pub struct Ipopt {
    settings: NlpSettings,
    solution: NlpSolution,
}

impl Ipopt {
    /// An IPOPT solver: `settings.tolerance` is IPOPT's `tol`, `max_iter`
    /// its `max_iter`, `time_limit` its `max_cpu_time`.
    ///
    /// # Errors
    /// Invalid settings.
    pub fn new(settings: NlpSettings) -> Result<Self, SolverError> {
        settings.validate()?;
        Ok(Self {
            settings,
            solution: NlpSolution::unsolved(),
        })
    }
}

fn option(p: IpoptProblem, key: &str, value: &str) {
    let (k, v) = (CString::new(key), CString::new(value));
    if let (Ok(k), Ok(v)) = (k, v) {
        // SAFETY: p is a live problem; IPOPT copies the strings.
        unsafe {
            AddIpoptStrOption(p, k.as_ptr().cast_mut(), v.as_ptr().cast_mut());
        }
    }
}

fn option_num(p: IpoptProblem, key: &str, value: f64) {
    if let Ok(k) = CString::new(key) {
        // SAFETY: as `option`.
        unsafe {
            AddIpoptNumOption(p, k.as_ptr().cast_mut(), value);
        }
    }
}

fn option_int(p: IpoptProblem, key: &str, value: i32) {
    if let Ok(k) = CString::new(key) {
        // SAFETY: as `option`.
        unsafe {
            AddIpoptIntOption(p, k.as_ptr().cast_mut(), value);
        }
    }
}

impl NlpSolver for Ipopt {
    fn name(&self) -> &'static str {
        "ipopt"
    }

    fn solve(&mut self, problem: &dyn NlpProblem, z0: &[f64]) -> Result<&NlpSolution, SolverError> {
        let t0 = Instant::now();
        let (n, m) = (problem.n(), problem.m());
        crate::check_update("z0", z0, n)?;
        let (mut zl, mut zu) = (vec![0.0; n], vec![0.0; n]);
        problem.variable_bounds(&mut zl, &mut zu);
        let (mut cl, mut cu) = (vec![0.0; m], vec![0.0; m]);
        problem.constraint_bounds(&mut cl, &mut cu);
        for b in zl.iter_mut().chain(cl.iter_mut()) {
            *b = b.max(-2e19);
        }
        for b in zu.iter_mut().chain(cu.iter_mut()) {
            *b = b.min(2e19);
        }
        let mut ctx = Context {
            problem,
            jac: problem.jacobian_pattern(),
            hess: problem.exact_hessian_pattern(),
            y: vec![0.0; m],
            iterations: 0,
        };
        let index = |v: usize, field| {
            Index::try_from(v).map_err(|_| SolverError::Setup {
                backend: "ipopt",
                message: format!("{field} does not fit IPOPT's int"),
            })
        };
        let (ni, mi) = (index(n, "n")?, index(m, "m")?);
        let (nj, nh) = (
            index(ctx.jac.len(), "Jacobian")?,
            index(ctx.hess.len(), "Hessian")?,
        );
        // SAFETY: the arrays are live for the call and copied by IPOPT.
        let p = unsafe {
            CreateIpoptProblem(
                ni,
                zl.as_mut_ptr(),
                zu.as_mut_ptr(),
                mi,
                cl.as_mut_ptr(),
                cu.as_mut_ptr(),
                nj,
                nh,
                0,
                eval_f,
                eval_g,
                eval_grad_f,
                eval_jac_g,
                eval_h,
            )
        };
        if p.is_null() {
            return Err(SolverError::Setup {
                backend: "ipopt",
                message: "CreateIpoptProblem failed".into(),
            });
        }
        // SAFETY: p is live.
        unsafe {
            SetIntermediateCallback(p, intermediate);
        }
        option_int(p, "print_level", 0);
        option(p, "sb", "yes");
        option_num(p, "tol", self.settings.tolerance);
        option_int(
            p,
            "max_iter",
            i32::try_from(self.settings.max_iter).unwrap_or(i32::MAX),
        );
        if let Some(limit) = self.settings.time_limit {
            option_num(p, "max_cpu_time", limit.as_secs_f64().max(1e-6));
        }
        let mut z = z0.to_vec();
        let mut g = vec![0.0; m];
        let (mut mult_g, mut mult_zl, mut mult_zu) = (vec![0.0; m], vec![0.0; n], vec![0.0; n]);
        let mut obj = 0.0;
        // SAFETY: p is live; the arrays have IPOPT's sizes; the context
        // outlives the call.
        let code = unsafe {
            let code = IpoptSolve(
                p,
                z.as_mut_ptr(),
                g.as_mut_ptr(),
                &raw mut obj,
                mult_g.as_mut_ptr(),
                mult_zl.as_mut_ptr(),
                mult_zu.as_mut_ptr(),
                (&raw mut ctx).cast::<c_void>(),
            );
            FreeIpoptProblem(p);
            code
        };
        let s = &mut self.solution;
        s.status = match code {
            0 => SolveStatus::Solved,
            1 => SolveStatus::AlmostSolved,
            2 => SolveStatus::PrimalInfeasible,
            -1 => SolveStatus::MaxIterations,
            -4 => SolveStatus::MaxTime,
            3 | -2 => SolveStatus::LineSearchFailed,
            4 => SolveStatus::DualInfeasible,
            _ => SolveStatus::NumericalError,
        };
        problem.constraints(&z, &mut g);
        s.violation = (0..m)
            .map(|i| (cl[i] - g[i]).max(0.0) + (g[i] - cu[i]).max(0.0))
            .sum();
        s.cost = problem.cost(&z);
        s.z = z;
        // Each interior-point iteration is one linear solve: counted as
        // both (the MPC reports the inner count).
        s.iterations = ctx.iterations;
        s.qp_iterations = ctx.iterations;
        s.solve_time = t0.elapsed();
        Ok(&self.solution)
    }
}
