//! `sidestep demo`: the built-in match, pictures and a summary.

use crate::CliError;
use crate::svg::Svg;
use sidestep::geometry::{Point2, Pose, Vector2};
use sidestep::sim::{
    Behaviour, EpisodeReport, Opponent, Perception, Recorder, Scenario, Stack, run_episode,
};
use std::fmt::Write as _;
use std::path::Path as FsPath;

/// ARTEMIS crossing the field to the ball past four opponents, two of them
/// interceptors.
pub fn match_scenario() -> Scenario {
    let mut s = Scenario::crossing(vec![
        Opponent::new(0.5, 3.2, 0.3, Behaviour::Interceptor { max_speed: 0.3 }),
        Opponent::new(3.5, -3.2, 0.3, Behaviour::Interceptor { max_speed: 0.25 }),
        Opponent::fixed(-2.2, -0.7, 0.3),
        Opponent::new(
            1.0,
            0.2,
            0.25,
            Behaviour::RandomWalk {
                speed: 0.3,
                turn_sigma: 0.8,
            },
        ),
    ]);
    s.start = Pose {
        position: Point2::new(-5.5, -1.0),
        theta: 0.0,
    };
    s.goal = Point2::new(5.5, 0.8);
    s
}

pub fn run(out: &FsPath, mcap: Option<&FsPath>) -> Result<(), CliError> {
    let scenario = match_scenario();
    let mut rec = Recorder::new(75);
    let report = run_episode(
        &scenario,
        &Stack::default(),
        &Perception::default(),
        2024,
        &mut rec,
    )
    .map_err(|e| CliError::input(e.to_string()))?;
    std::fs::create_dir_all(out).map_err(|e| CliError::input(format!("{}: {e}", out.display())))?;
    let write = |name: &str, text: String| {
        let p = out.join(name);
        std::fs::write(&p, text)
            .map_err(|e| CliError::input(format!("{}: cannot write: {e}", p.display())))
    };
    write("demo.svg", svg(&scenario, &rec, &report))?;
    write("demo.html", html(&scenario, &rec))?;
    if let Some(path) = mcap {
        crate::write_mcap(
            path,
            &scenario,
            &Stack::default(),
            &Perception::default(),
            2024,
        )?;
        println!("wrote {} (open it in Foxglove)", path.display());
    }
    print_summary(&report);
    println!(
        "wrote {} and {}",
        out.join("demo.svg").display(),
        out.join("demo.html").display()
    );
    Ok(())
}

fn print_summary(r: &EpisodeReport) {
    let us = |d: std::time::Duration| d.as_secs_f64() * 1e6;
    println!(
        "ARTEMIS vs four opponents (two interceptors), DAVG + LMPC ({}), σ = 5 cm, FOV 120°",
        Stack::default().tracker
    );
    // The closed-loop table decides the shape (docs/DESIGN.md, "Exact
    // discs in the loop"): tuned on seeds 1, 1000, 2000, reported on
    // 20000 and 30000.
    let settings = Stack::default().planner_settings;
    println!(
        "{:<22} {} (exact discs collide more in closed loop: 0.5 % against 0.3 % of held-out matches)",
        "planner shape",
        match settings.shape {
            sidestep::graph::Shape::Polygon => format!("{}-gons", settings.sides),
            sidestep::graph::Shape::Disc => "exact discs".to_owned(),
        }
    );
    println!(
        "{:<22} {}",
        "reached goal",
        if r.reached { "yes" } else { "no" }
    );
    println!("{:<22} {:.2} s", "time to goal", r.time);
    println!("{:<22} {:.2} m", "path length", r.path_length);
    println!("{:<22} {:.3} m", "min true clearance", r.min_clearance);
    println!("{:<22} {}", "collisions", r.collisions);
    println!(
        "{:<22} {} / {}",
        "solver failures / fallbacks", r.solver_failures, r.fallbacks
    );
    println!("{:<22} {}", "plan side flips", r.flips);
    println!(
        "{:<22} p50 {:.1} / p99 {:.1} / max {:.1} µs",
        "plan time",
        us(r.plan_time.p50),
        us(r.plan_time.p99),
        us(r.plan_time.max)
    );
    println!(
        "{:<22} p50 {:.1} / p99 {:.1} / max {:.1} µs",
        "solve time",
        us(r.solve_time.p50),
        us(r.solve_time.p99),
        us(r.solve_time.max)
    );
}

const PANEL: f64 = 330.0;

fn svg(s: &Scenario, rec: &Recorder, report: &EpisodeReport) -> String {
    let f = s.field;
    let mut svg = Svg::new(f.min.x, f.max.x, f.min.y, f.max.y, 60.0, PANEL + 40.0);
    let field = [
        f.min,
        Point2::new(f.max.x, f.min.y),
        f.max,
        Point2::new(f.min.x, f.max.y),
    ];
    svg.poly(
        &field,
        true,
        "fill=\"#e8f4e8\" stroke=\"#6a6\" stroke-width=\"2\"",
    );
    let field_px = svg.field_height() - PANEL - 40.0;
    // Plans at a few moments.
    for (_, plan) in &rec.plans {
        svg.poly(
            plan,
            false,
            "fill=\"none\" stroke=\"#7e57c2\" stroke-width=\"1\" stroke-opacity=\"0.5\"",
        );
    }
    // Opponent traces and final discs.
    let colors = [
        "#d32f2f", "#f57c00", "#616161", "#00897b", "#5d4037", "#c2185b",
    ];
    let n_opp = s.opponents.len();
    for j in 0..n_opp {
        let c = colors[j % colors.len()];
        let trace: Vec<Point2<f64>> = rec
            .opponents
            .iter()
            .filter_map(|o| o[j].map(|p| p.0))
            .collect();
        if trace.len() > 1 {
            svg.poly(
                &trace,
                false,
                &format!(
                    "fill=\"none\" stroke=\"{c}\" stroke-width=\"1.5\" stroke-dasharray=\"4 3\""
                ),
            );
        }
        if let Some(Some((p, r))) = rec.opponents.last().map(|o| o[j]) {
            svg.circle(p, r, &format!("fill=\"{c}\" fill-opacity=\"0.7\""));
        }
    }
    // Robot trace with heading ticks every 0.5 s.
    let trace: Vec<Point2<f64>> = rec.states.iter().map(|x| Point2::new(x[0], x[1])).collect();
    svg.poly(
        &trace,
        false,
        "fill=\"none\" stroke=\"#1565c0\" stroke-width=\"2.5\"",
    );
    let every = ((0.5 / s.tick).round() as usize).max(1);
    for x in rec.states.iter().step_by(every) {
        let p = Point2::new(x[0], x[1]);
        svg.circle(p, 0.05, "fill=\"#0d47a1\"");
        svg.line(
            p,
            p + Vector2::new(x[2].cos(), x[2].sin()) * 0.4,
            "stroke=\"#000\" stroke-width=\"1.2\"",
        );
    }
    svg.circle(
        s.start.position,
        0.3,
        "fill=\"#2e7d32\" fill-opacity=\"0.5\" stroke=\"#2e7d32\"",
    );
    svg.circle(
        s.goal,
        0.11,
        "fill=\"#fff\" stroke=\"#333\" stroke-width=\"2\"",
    );
    svg.text_px(
        10.0,
        20.0,
        &format!(
            "DAVG + LMPC ({}): {} in {:.1} s, {} collisions, min clearance {:.2} m",
            Stack::default().tracker,
            if report.reached {
                "reached the ball"
            } else {
                "did not reach the ball"
            },
            report.time,
            report.collisions,
            report.min_clearance
        ),
        "",
    );
    // Legend, top right of the field.
    let (lx, ly) = (svg.width_px() - 250.0, 46.0);
    let mut entries: Vec<(String, String)> = vec![
        ("robot trace".into(), "#1565c0".into()),
        ("heading every 0.5 s".into(), "#000".into()),
        ("plans at a few moments".into(), "#7e57c2".into()),
    ];
    for (j, o) in s.opponents.iter().enumerate() {
        let kind = match o.behaviour {
            Behaviour::Static => "static",
            Behaviour::ConstantVelocity => "constant velocity",
            Behaviour::Interceptor { .. } => "interceptor",
            Behaviour::RandomWalk { .. } => "random walker",
            Behaviour::Flasher { .. } => "flasher",
        };
        entries.push((
            format!("opponent {}: {kind}", j + 1),
            colors[j % colors.len()].into(),
        ));
    }
    svg.raw(&format!(
        "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"236\" height=\"{:.1}\" fill=\"#fff\" fill-opacity=\"0.85\" stroke=\"#999\"/>",
        lx - 8.0,
        ly - 14.0,
        entries.len() as f64 * 16.0 + 8.0
    ));
    for (i, (label, color)) in entries.iter().enumerate() {
        let y = ly + i as f64 * 16.0;
        svg.raw(&format!(
            "<line x1=\"{lx:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{color}\" stroke-width=\"3\"/>",
            y - 4.0,
            lx + 22.0,
            y - 4.0
        ));
        svg.text_px(lx + 30.0, y, label, "");
    }
    // Time series panel.
    let top = field_px + 10.0;
    let w = svg.width_px() - 80.0;
    let series: [(&str, &[f64], &str); 3] = [
        ("tracking error (m)", &rec.tracking_error, "#1565c0"),
        ("max slack", &rec.slack, "#d32f2f"),
        ("plan + solve (µs)", &rec.compute_us, "#2e7d32"),
    ];
    let h = PANEL / 3.0 - 14.0;
    let t_end = rec.t.last().copied().unwrap_or(1.0).max(1e-9);
    for (i, (label, ys, color)) in series.iter().enumerate() {
        let y0 = top + i as f64 * (h + 14.0);
        let ymax = ys.iter().fold(0.0f64, |a, &b| a.max(b)).max(1e-9);
        svg.raw(&format!(
            "<rect x=\"60\" y=\"{y0:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" fill=\"#fafafa\" stroke=\"#ccc\"/>"
        ));
        let mut pts = String::new();
        for (t, y) in rec.t.iter().zip(ys.iter()) {
            let px = 60.0 + t / t_end * w;
            let py = y0 + h - y / ymax * h;
            let _ = write!(pts, "{px:.1},{py:.1} ");
        }
        svg.raw(&format!(
            "<polyline points=\"{pts}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"1.2\"/>"
        ));
        svg.text_px(64.0, y0 + 13.0, &format!("{label}, max {ymax:.3}"), "");
    }
    svg.text_px(
        60.0,
        top + PANEL + 12.0,
        &format!("time 0 … {t_end:.1} s"),
        "",
    );
    svg.finish()
}

fn html(s: &Scenario, rec: &Recorder) -> String {
    let f = s.field;
    let every = 5;
    let mut robot = String::new();
    let mut opp = String::new();
    for (k, x) in rec.states.iter().enumerate().step_by(every) {
        let _ = write!(robot, "[{:.3},{:.3},{:.3}],", x[0], x[1], x[2]);
        opp.push('[');
        for o in &rec.opponents[k] {
            match o {
                Some((p, r)) => {
                    let _ = write!(opp, "[{:.3},{:.3},{:.3}],", p.x, p.y, r);
                }
                None => opp.push_str("null,"),
            }
        }
        opp.push_str("],");
    }
    let (w, h) = (f.max.x - f.min.x, f.max.y - f.min.y);
    format!(
        r##"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"/><title>sidestep demo</title>
<style>body{{font-family:sans-serif;margin:16px}} svg{{background:#e8f4e8;border:1px solid #6a6}}</style></head>
<body>
<h3>sidestep demo: ARTEMIS vs four opponents (DAVG + LMPC)</h3>
<svg id="field" width="840" height="540" viewBox="{x0} {ny1} {w} {h}">
<g transform="scale(1,-1)">
<polyline id="trace" fill="none" stroke="#1565c0" stroke-width="0.04" points=""/>
<g id="opps"></g>
<circle id="robot" r="0.3" fill="#1565c0" fill-opacity="0.6"/>
<line id="heading" stroke="#0d47a1" stroke-width="0.05"/>
<circle cx="{gx}" cy="{gy}" r="0.11" fill="#fff" stroke="#333" stroke-width="0.03"/>
</g></svg>
<div><button id="play" type="button">pause</button>
<input id="slider" type="range" min="0" max="0" value="0" style="width:700px"/>
<span id="time"></span></div>
<script>//<![CDATA[
const R = [{robot}];
const O = [{opp}];
const dt = {dt};
const ns = "http://www.w3.org/2000/svg";
const slider = document.getElementById("slider");
slider.max = R.length - 1;
const opps = document.getElementById("opps");
const colors = ["#d32f2f", "#f57c00", "#616161", "#00897b", "#5d4037", "#c2185b"];
const discs = (O[0] || []).map((_, j) => {{
  const c = document.createElementNS(ns, "circle");
  c.setAttribute("fill", colors[j % colors.length]);
  c.setAttribute("fill-opacity", "0.7");
  opps.appendChild(c);
  return c;
}});
function show(k) {{
  const [x, y, th] = R[k];
  const robot = document.getElementById("robot");
  robot.setAttribute("cx", x); robot.setAttribute("cy", y);
  const hd = document.getElementById("heading");
  hd.setAttribute("x1", x); hd.setAttribute("y1", y);
  hd.setAttribute("x2", x + 0.5 * Math.cos(th)); hd.setAttribute("y2", y + 0.5 * Math.sin(th));
  document.getElementById("trace").setAttribute("points", R.slice(0, k + 1).map(p => p[0] + "," + p[1]).join(" "));
  O[k].forEach((o, j) => {{
    if (o) {{ discs[j].setAttribute("cx", o[0]); discs[j].setAttribute("cy", o[1]); discs[j].setAttribute("r", o[2]); discs[j].style.display = ""; }}
    else {{ discs[j].style.display = "none"; }}
  }});
  document.getElementById("time").textContent = "t = " + (k * dt).toFixed(2) + " s";
}}
let playing = true;
document.getElementById("play").onclick = () => {{
  playing = !playing;
  document.getElementById("play").textContent = playing ? "pause" : "play";
}};
slider.oninput = () => show(+slider.value);
setInterval(() => {{
  if (!playing) return;
  slider.value = (+slider.value + 1) % R.length;
  show(+slider.value);
}}, 1000 * dt);
show(0);
//]]></script>
</body></html>
"##,
        x0 = f.min.x,
        ny1 = -f.max.y,
        w = w,
        h = h,
        gx = s.goal.x,
        gy = s.goal.y,
        robot = robot,
        opp = opp,
        dt = s.tick * every as f64,
    )
}
