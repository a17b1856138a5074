//! `sidestep mpc`: one cf-MPC solve of a problem file (SPEC §6).

use crate::CliError;
use crate::scenario::{self, ObstacleSpec, RobotSpec, finite};
use crate::svg::Svg;
use serde::Deserialize;
use serde_json::json;
use sidestep_geometry::{Obstacle, Point2, Vector2};
use sidestep_mpc::{Backend, Form, MpcSettings, MpcSolution, Reference};
use sidestep_robot::{Bounds, RobotModel, model_by_name};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReferenceSpec {
    x: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProblemFile {
    #[serde(default)]
    robot: Option<RobotSpec>,
    form: String,
    #[serde(default)]
    solver: Option<String>,
    dt: f64,
    x0: Vec<f64>,
    reference: ReferenceSpec,
    #[serde(default)]
    obstacles: Option<Vec<ObstacleSpec>>,
    q: Vec<f64>,
    r: Vec<f64>,
    rho: f64,
    #[serde(default)]
    u_min: Option<Vec<f64>>,
    #[serde(default)]
    u_max: Option<Vec<f64>>,
    #[serde(default)]
    obstacle_range: Option<f64>,
}

/// A validated MPC problem.
struct Problem {
    model: Box<dyn RobotModel>,
    backend: Backend,
    settings: MpcSettings,
    x0: Vec<f64>,
    reference: Reference,
    obstacles: Vec<Obstacle>,
}

fn dim(field: &str, expected: usize, got: usize) -> Result<(), CliError> {
    if expected == got {
        Ok(())
    } else {
        Err(CliError::input(format!(
            "{field}: expected {expected} entries, got {got}"
        )))
    }
}

fn all_finite(field: &str, v: &[f64]) -> Result<(), CliError> {
    for (i, &x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), x)?;
    }
    Ok(())
}

fn parse(text: &str, solver_flag: Option<&str>) -> Result<Problem, CliError> {
    let f: ProblemFile = scenario::parse_json(text)?;
    let (model_name, radius) = f.robot.unwrap_or_default().resolve()?;
    let model =
        model_by_name(&model_name, Some(radius)).map_err(|e| CliError::input(e.to_string()))?;
    let m = model.input_dim();
    let form = match f.form.as_str() {
        "linear" => Form::Linear,
        "nonlinear" => Form::Nonlinear,
        other => {
            return Err(CliError::input(format!(
                "form: unknown form {other:?} (expected linear or nonlinear)"
            )));
        }
    };
    let (field, name) = match solver_flag {
        Some(s) => ("--solver", Some(s.to_owned())),
        None => ("solver", f.solver.clone()),
    };
    let backend = match name.as_deref() {
        None | Some("default") => form.default_backend(),
        Some(s) => s
            .parse::<Backend>()
            .map_err(|e| CliError::input(format!("{field}: {e}")))?,
    };
    if backend.form() != form {
        return Err(CliError::input(format!(
            "{field}: {backend} solves the {} form, but the problem is {}",
            backend.form().name(),
            form.name()
        )));
    }
    let dt = finite("dt", f.dt)?;
    if dt <= 0.0 {
        return Err(CliError::input(format!("dt must be > 0, got {dt}")));
    }
    dim("x0", 3, f.x0.len())?;
    all_finite("x0", &f.x0)?;
    let n = f.reference.u.len();
    if n == 0 {
        return Err(CliError::input("reference.u: the horizon N must be >= 1"));
    }
    dim("reference.x (N + 1 states)", n + 1, f.reference.x.len())?;
    let mut xs = Vec::with_capacity(n + 1);
    for (k, s) in f.reference.x.iter().enumerate() {
        dim(&format!("reference.x[{k}]"), 3, s.len())?;
        all_finite(&format!("reference.x[{k}]"), s)?;
        xs.push([s[0], s[1], s[2]]);
    }
    let mut us = Vec::with_capacity(n * m);
    for (k, u) in f.reference.u.iter().enumerate() {
        dim(&format!("reference.u[{k}]"), m, u.len())?;
        all_finite(&format!("reference.u[{k}]"), u)?;
        us.extend_from_slice(u);
    }
    dim("q", 3, f.q.len())?;
    dim("r", m, f.r.len())?;
    for (name, v) in [("q", &f.q), ("r", &f.r)] {
        for (i, &w) in v.iter().enumerate() {
            if !(w.is_finite() && w >= 0.0) {
                return Err(CliError::input(format!(
                    "{name}[{i}] must be finite and >= 0, got {w}"
                )));
            }
        }
    }
    if !(f.rho.is_finite() && f.rho > 0.0) {
        return Err(CliError::input(format!(
            "rho must be finite and > 0, got {}",
            f.rho
        )));
    }
    let defaults = model.default_bounds();
    let u_min = f.u_min.unwrap_or_else(|| defaults.min().to_vec());
    let u_max = f.u_max.unwrap_or_else(|| defaults.max().to_vec());
    dim("u_min", m, u_min.len())?;
    dim("u_max", m, u_max.len())?;
    for i in 0..m {
        if u_min[i].is_nan() || u_max[i].is_nan() {
            return Err(CliError::input(format!(
                "u_min[{i}] / u_max[{i}] must not be NaN"
            )));
        }
        if u_min[i] > u_max[i] {
            return Err(CliError::input(format!(
                "u_min[{i}] = {} must be <= u_max[{i}] = {}",
                u_min[i], u_max[i]
            )));
        }
    }
    let bounds = Bounds::new(u_min, u_max).map_err(|e| CliError::input(e.to_string()))?;
    let obstacle_range = finite("obstacle_range", f.obstacle_range.unwrap_or(3.0))?;
    if obstacle_range < 0.0 {
        return Err(CliError::input("obstacle_range must be >= 0"));
    }
    let obstacles = scenario::obstacles(&f.obstacles.unwrap_or_default(), radius)?;
    let settings = MpcSettings {
        horizon: n,
        dt,
        q: [f.q[0], f.q[1], f.q[2]],
        r: f.r,
        rho: f.rho,
        bounds,
        obstacle_range,
        max_obstacles: obstacles.len().max(8),
    };
    Ok(Problem {
        model,
        backend,
        settings,
        x0: f.x0,
        reference: Reference {
            x: xs,
            u: us,
            input_dim: m,
        },
        obstacles,
    })
}

pub fn run(
    file: &std::path::Path,
    json: bool,
    solver: Option<&str>,
    svg: Option<&std::path::Path>,
) -> Result<(), CliError> {
    let p = parse(&scenario::read(file)?, solver)?;
    let m = p.model.input_dim();
    let radius = p.model.radius();
    let backend = p.backend;
    let mut tracker = backend
        .build(p.model, p.settings.clone())
        .map_err(|e| CliError::input(format!("solver: {e}")))?;
    let sol = tracker
        .solve(&p.x0, &p.reference, &p.obstacles)
        .map_err(|e| CliError::input(e.to_string()))?
        .clone();
    if let Some(out) = svg {
        let doc = draw(
            &p.x0,
            &p.reference,
            &p.obstacles,
            radius,
            &p.settings,
            &sol,
            tracker.form(),
        );
        std::fs::write(out, doc)
            .map_err(|e| CliError::input(format!("{}: cannot write: {e}", out.display())))?;
    }
    let micros = sol.solve_time.as_secs_f64() * 1e6;
    if json {
        let obj = json!({
            "form": tracker.form().name(),
            "solver": backend.name(),
            "status": sol.status.name(),
            "objective": sol.objective,
            "u": sol.u.chunks(m).collect::<Vec<_>>(),
            "x": sol.x,
            "slack": sol.slack,
            "iterations": sol.iterations,
            "solve_time_us": micros,
        });
        println!("{obj}");
    } else {
        println!("form     {} ({backend})", tracker.form().name());
        println!("status   {}", sol.status.name());
        println!("J        {:.9}", sol.objective);
        println!("slack    {:?}", sol.slack);
        println!("iters    {}", sol.iterations);
        println!("time     {micros:.1} µs (setup excluded)");
        println!("u0       {:?}", &sol.u[..m]);
    }
    if sol.status.is_success() {
        Ok(())
    } else {
        Err(CliError {
            code: 4,
            message: format!("solver failed: status {}", sol.status.name()),
        })
    }
}

fn draw(
    x0: &[f64],
    reference: &Reference,
    obstacles: &[Obstacle],
    radius: f64,
    settings: &MpcSettings,
    sol: &MpcSolution,
    form: Form,
) -> String {
    let mut pts: Vec<Point2<f64>> = reference
        .x
        .iter()
        .map(|s| Point2::new(s[0], s[1]))
        .collect();
    pts.extend(sol.x.iter().map(|s| Point2::new(s[0], s[1])));
    pts.push(Point2::new(x0[0], x0[1]));
    let (mut lo, mut hi) = (pts[0], pts[0]);
    for p in &pts {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let pad = 1.5;
    let span = (hi.x - lo.x + 2.0 * pad).max(hi.y - lo.y + 2.0 * pad);
    let scale = (900.0 / span).clamp(20.0, 400.0);
    let mut svg = Svg::new(lo.x - pad, hi.x + pad, lo.y - pad, hi.y + pad, scale, 50.0);
    let field_px = svg.field_height() - 50.0;
    for (j, o) in obstacles.iter().enumerate() {
        let r = o.radius() + radius;
        svg.circle(
            o.center(),
            r,
            "fill=\"none\" stroke=\"#aaa\" stroke-dasharray=\"3 3\"",
        );
        svg.circle(o.center(), o.radius(), "fill=\"#555\" fill-opacity=\"0.8\"");
        if form == Form::Linear {
            // The tangent half-plane boundary at every step, in faint red.
            for k in 1..reference.x.len() {
                let c = o.center_at(k as f64 * settings.dt).coords;
                let s = reference.x[k];
                let v = Vector2::new(s[0], s[1]) - c;
                if v.norm() < 1e-9 || v.norm() - r > settings.obstacle_range {
                    continue;
                }
                let n = v / v.norm();
                let t = Vector2::new(-n.y, n.x) * 0.6;
                let foot = Point2::from(c + n * r);
                svg.line(
                    foot - t,
                    foot + t,
                    "stroke=\"#d33\" stroke-opacity=\"0.35\" stroke-width=\"1\"",
                );
            }
        }
        let _ = j;
    }
    let refl: Vec<Point2<f64>> = reference
        .x
        .iter()
        .map(|s| Point2::new(s[0], s[1]))
        .collect();
    svg.poly(
        &refl,
        false,
        "fill=\"none\" stroke=\"#f9a825\" stroke-width=\"2\" stroke-dasharray=\"6 4\"",
    );
    let mut pred = vec![Point2::new(x0[0], x0[1])];
    pred.extend(sol.x.iter().map(|s| Point2::new(s[0], s[1])));
    svg.poly(
        &pred,
        false,
        "fill=\"none\" stroke=\"#1565c0\" stroke-width=\"2.5\"",
    );
    for s in &sol.x {
        let p = Point2::new(s[0], s[1]);
        svg.circle(p, 0.03, "fill=\"#1565c0\"");
        let tip = p + Vector2::new(s[2].cos(), s[2].sin()) * 0.15;
        svg.line(p, tip, "stroke=\"#1565c0\" stroke-width=\"1.5\"");
    }
    svg.circle(
        Point2::new(x0[0], x0[1]),
        radius,
        "fill=\"#2e7d32\" fill-opacity=\"0.4\" stroke=\"#2e7d32\"",
    );
    svg.legend(0, field_px, "#f9a825", "6 4", "reference");
    svg.legend(
        1,
        field_px,
        "#1565c0",
        "",
        &format!("predicted, J = {:.3}", sol.objective),
    );
    svg.legend(2, field_px, "#aaa", "3 3", "inflated obstacle");
    if form == Form::Linear {
        svg.legend(3, field_px, "#d33", "", "linearised half-planes");
    }
    svg.finish()
}
