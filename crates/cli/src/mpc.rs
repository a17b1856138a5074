//! `sidestep mpc`: one cf-MPC solve of a problem file (SPEC §6).

use crate::CliError;
use crate::svg::Svg;
use sidestep::files::{self, MpcProblem};
use sidestep::geometry::{Obstacle, Point2, Vector2};
use sidestep::mpc::{Form, MpcSettings, MpcSolution, Reference};

pub fn run(
    file: &std::path::Path,
    json: bool,
    solver: Option<&str>,
    svg: Option<&std::path::Path>,
    repeat: usize,
) -> Result<(), CliError> {
    let p = MpcProblem::from_json(&files::read(file)?)?;
    let backend = match solver {
        Some(name) => Some(files::backend_for(p.form, "--solver", Some(name))?),
        None => None,
    };
    if repeat == 0 {
        return Err(CliError::input("--repeat: at least 1"));
    }
    // Each repeat a fresh tracker (a cold solve); the reported time is the
    // median, the answer the last (every repeat gives the same).
    let mut times = Vec::with_capacity(repeat);
    let mut report = p.solve(backend)?;
    times.push(report.solution.solve_time);
    for _ in 1..repeat {
        report = p.solve(backend)?;
        times.push(report.solution.solve_time);
    }
    times.sort();
    report.solution.solve_time = times[(times.len() - 1) / 2];
    let sol = &report.solution;
    if let Some(out) = svg {
        let doc = draw(
            &p.x0,
            &p.reference,
            &p.obstacles,
            p.radius,
            &p.settings,
            sol,
            report.form,
        );
        std::fs::write(out, doc)
            .map_err(|e| CliError::input(format!("{}: cannot write: {e}", out.display())))?;
    }
    if json {
        println!("{}", report.to_json());
    } else {
        let micros = sol.solve_time.as_secs_f64() * 1e6;
        println!("form     {} ({})", report.form.name(), report.backend);
        println!("status   {}", sol.status.name());
        println!("J        {:.9}", sol.objective);
        println!("slack    {:?}", sol.slack);
        if p.settings.boundary.field.is_some() {
            println!("field    {:?} (W, E, S, N)", sol.field_slack);
        }
        if !p.settings.boundary.zones.is_empty() {
            println!("zones    {:?}", sol.zone_slack);
        }
        println!("iters    {}", sol.iterations);
        println!("time     {micros:.1} µs (setup excluded)");
        println!("u0       {:?}", sol.u_at(0));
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
    // SPEC §5.1: the playable area F (dashed) and the no-go zones (red).
    if let Some(f) = &settings.boundary.field {
        svg.poly(
            &f.corners(),
            true,
            "fill=\"none\" stroke=\"#2e7d32\" stroke-width=\"1.5\" stroke-dasharray=\"8 4\"",
        );
    }
    for z in &settings.boundary.zones {
        svg.poly(
            z.vertices(),
            true,
            "fill=\"#d33\" fill-opacity=\"0.18\" stroke=\"#d33\" stroke-width=\"1.5\"",
        );
    }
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
