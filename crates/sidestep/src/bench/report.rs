//! The report folder: `results.json`, `report.md`, `report.html`, the
//! plots as SVG and the OMPL logs.

use super::{BenchResults, MpcRun, MpcSummary, PlanRun, SHIFT_US, ompl, quantile, summarise};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The colours of the series, in order.
const COLOURS: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

/// Writes the report folder `dir` (created if missing) and returns the
/// files written.
///
/// # Errors
/// The I/O error of the file that could not be written.
pub fn write(results: &BenchResults, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut files = Vec::new();
    let mut put = |name: &str, text: &str| -> std::io::Result<()> {
        let path = dir.join(name);
        std::fs::write(&path, text)?;
        files.push(path);
        Ok(())
    };
    let json = serde_json::to_string_pretty(results).map_err(std::io::Error::other)?;
    put("results.json", &json)?;
    let plots = plots(results);
    for (name, _, svg) in &plots {
        put(&format!("{name}.svg"), svg)?;
    }
    for (set, log) in ompl::logs(results) {
        put(&format!("planners-{set}.log"), &log)?;
    }
    std::fs::create_dir_all(dir.join("qps"))?;
    for (name, qp) in &results.qps {
        put(&format!("qps/{name}.json"), &qp.to_string())?;
    }
    std::fs::create_dir_all(dir.join("problems"))?;
    for (name, file) in &results.problems {
        put(&format!("problems/{name}.json"), &file.to_string())?;
    }
    put("report.md", &markdown(results, &plots))?;
    put("report.html", &html(results, &plots))?;
    Ok(files)
}

/// A table: header and rows of cells.
struct Table {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn md(&self) -> String {
        let mut s = format!("| {} |\n|", self.head.join(" | "));
        for _ in &self.head {
            s.push_str("---|");
        }
        s.push('\n');
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }

    fn html(&self) -> String {
        let mut s = String::from("<table><thead><tr>");
        for h in &self.head {
            let _ = write!(s, "<th>{}</th>", esc(h));
        }
        s.push_str("</tr></thead><tbody>");
        for r in &self.rows {
            s.push_str("<tr>");
            for c in r {
                let _ = write!(s, "<td>{}</td>", esc(c));
            }
            s.push_str("</tr>");
        }
        s.push_str("</tbody></table>");
        s
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn us(v: f64) -> String {
    if !v.is_finite() {
        "–".into()
    } else if v >= 1000.0 {
        format!("{:.2} ms", v / 1000.0)
    } else {
        format!("{v:.1} µs")
    }
}

fn pct(v: f64) -> String {
    format!("{:.1} %", 100.0 * v)
}

/// The sections: a title and its tables, shared by both documents.
fn sections(results: &BenchResults) -> Vec<(String, String, Vec<Table>)> {
    let limit = std::time::Duration::from_secs_f64(
        results.settings["time_limit_ms"].as_f64().unwrap_or(1000.0) / 1e3,
    );
    let summary = summarise(&results.mpc, limit);
    let mut out = Vec::new();
    let m = &results.machine;
    let mut about = Table {
        head: vec!["".into(), "".into()],
        rows: vec![
            vec!["command".into(), format!("`{}`", results.command)],
            vec!["date".into(), results.date.clone()],
            vec![
                "machine".into(),
                format!("{} ({} cores, {})", m.cpu, m.cores, m.os),
            ],
            vec!["wall time".into(), format!("{:.0} s", results.seconds)],
        ],
    };
    for (k, v) in &results.versions {
        about.rows.push(vec![(*k).into(), (*v).into()]);
    }
    out.push((
        "Run".into(),
        "What made this report. `results.json` holds every solve and every plan.".into(),
        vec![about],
    ));
    let mut groups: BTreeMap<(&str, &str, &str, usize), Vec<&MpcSummary>> = BTreeMap::new();
    for s in &summary {
        groups
            .entry((s.test_set, s.form, s.profile, s.horizon))
            .or_default()
            .push(s);
    }
    let mut tables = Vec::new();
    for ((set, form, profile, n), rows) in groups {
        let title = if set == "vectors" {
            format!("public vectors, {form}, {profile}, their own N")
        } else {
            format!("closed-loop ticks, {form}, {profile}, N = {n}")
        };
        tables.push(Table {
            head: [
                &*title,
                "problems",
                "success",
                "shgeom",
                "time (shgeom)",
                "median",
                "p99",
                "max",
                "most iterations",
                "best J",
                "worst J excess",
                "allocations (median / max)",
            ]
            .map(String::from)
            .to_vec(),
            rows: rows
                .iter()
                .map(|s| {
                    vec![
                        s.backend.to_owned(),
                        s.problems.to_string(),
                        pct(s.success_rate),
                        format!("{:.2}", s.shgeom_ratio),
                        us(s.shgeom_us),
                        us(s.p50_us),
                        us(s.p99_us),
                        us(s.max_us),
                        s.max_iterations.to_string(),
                        pct(s.best_j_rate),
                        format!("{:.1e}", s.worst_j_rel),
                        match (s.median_allocations, s.max_allocations) {
                            (Some(m), Some(x)) => format!("{m:.0} / {x}"),
                            _ => "–".into(),
                        },
                    ]
                })
                .collect(),
        });
    }
    out.push((
        "MPC backends".into(),
        format!(
            "Success: the status and a primal residual ≤ {} (bounds, the form's dynamics, \
             slacks ≥ 0, computed from the returned trajectory). shgeom: the shifted geometric \
             mean of the time (shift {SHIFT_US} µs, a failure counted at the time limit of {} ms) \
             over the best backend's in the table. Best J: share of successes within {} of the \
             best J any backend found on the problem; worst J excess relative to max(1, |J|). \
             Cold: a fresh tracker per problem (setup not timed). Warm: each match's ticks in \
             order through one tracker, as the control loop calls it (the first tick not kept); \
             allocations per warm call with the CLI's counting allocator.",
            results.settings["primal_tolerance"],
            limit.as_millis(),
            results.settings["same_j"],
        ),
        tables,
    ));
    let fair = Table {
        head: [
            "backend",
            "reference",
            "N",
            "problems",
            "ours (median)",
            "reference (median)",
            "ours / reference",
            "largest input difference",
        ]
        .map(String::from)
        .to_vec(),
        rows: results
            .fair
            .iter()
            .map(|f| {
                vec![
                    f.backend.into(),
                    f.reference.into(),
                    f.horizon.to_string(),
                    f.problems.to_string(),
                    us(f.ours_us),
                    us(f.reference_us),
                    format!("{:.2}", f.ratio),
                    format!("{:.1e}", f.max_input_difference),
                ]
            })
            .collect(),
    };
    out.push((
        "Fair wrappers".into(),
        "Clarabel and OSQP: the backend's whole cold tick (assembly, the values handed over, \
         the solve, the answer read back) against the library's own `solve()` alone on the same \
         QP (stated without rows that have no finite side, the library's defaults with the \
         backend's tolerances). PANOC: the NMPC tick with our augmented Lagrangian ψ and ∇ψ \
         against the same tick with optimization_engine's own AlmFactory. Medians of 5 runs \
         each; a ratio below 1 is faster than the reference. IPOPT through CasADi: \
         `benches/fair/ipopt_casadi.py` adds its rows below."
            .into(),
        vec![fair],
    ));
    out.push((
        "Planners".into(),
        "Seeded scenes (`graph::scenes`): `paper8` is the paper's layout with 8 obstacles, \
         `randomN` N obstacles anywhere. Bounded: within the field's playable area and round \
         four corner zones. Time: the median of the warm re-plans of a scene, then the median \
         and p99 over the scenes. Length excess: over the same planner with exact discs. The \
         same runs are in OMPL's benchmark log format, `planners-<scenes>.log`."
            .into(),
        vec![planner_table(&results.planners)],
    ));
    out
}

fn planner_table(runs: &[PlanRun]) -> Table {
    let mut by: BTreeMap<(&str, String), Vec<&PlanRun>> = BTreeMap::new();
    for r in runs {
        by.entry((r.scenes, r.config())).or_default().push(r);
    }
    let rows = by
        .into_iter()
        .map(|((set, config), rs)| {
            let solved: Vec<&&PlanRun> = rs.iter().filter(|r| r.solved).collect();
            let mut t: Vec<f64> = rs.iter().map(|r| r.time_us).collect();
            let mut ex: Vec<f64> = solved.iter().filter_map(|r| r.length_excess).collect();
            let mut nodes: Vec<f64> = solved.iter().map(|r| r.nodes as f64).collect();
            let mut edges: Vec<f64> = solved.iter().map(|r| r.edges as f64).collect();
            let cost = solved.iter().map(|r| r.cost).sum::<f64>() / solved.len().max(1) as f64;
            vec![
                set.to_owned(),
                config,
                pct(solved.len() as f64 / rs.len() as f64),
                us(quantile(&mut t, 0.5)),
                us(quantile(&mut t, 0.99)),
                format!("{cost:.3}"),
                format!("{:.2} %", 100.0 * quantile(&mut ex, 0.5)),
                format!("{:.2} %", 100.0 * quantile(&mut ex, 1.0)),
                format!("{:.0}", quantile(&mut nodes, 0.5)),
                format!("{:.0}", quantile(&mut edges, 0.5)),
            ]
        })
        .collect();
    Table {
        head: [
            "scenes",
            "configuration",
            "solved",
            "median",
            "p99",
            "mean cost",
            "median excess",
            "max excess",
            "nodes",
            "edges",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }
}

fn markdown(results: &BenchResults, plots: &[(String, String, String)]) -> String {
    let mut s = String::from("# sidestep benchmark report\n\n");
    for (title, text, tables) in sections(results) {
        let _ = writeln!(s, "## {title}\n\n{text}\n");
        for t in tables {
            let _ = writeln!(s, "{}", t.md());
        }
    }
    s.push_str("## Plots\n\n");
    for (name, caption, _) in plots {
        let _ = writeln!(s, "![{caption}]({name}.svg)\n");
    }
    s
}

fn html(results: &BenchResults, plots: &[(String, String, String)]) -> String {
    let mut s = String::from(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>sidestep benchmark report</title><style>\
         body{font:14px system-ui,sans-serif;margin:2em;max-width:1200px}\
         table{border-collapse:collapse;margin:0.5em 0 1.5em}\
         td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}\
         td:first-child,th:first-child{text-align:left}\
         th{background:#f3f3f3}figure{display:inline-block;margin:0 1em 1em 0}\
         figcaption{font-size:12px;color:#444}</style></head><body>\
         <h1>sidestep benchmark report</h1>",
    );
    for (title, text, tables) in sections(results) {
        let _ = write!(s, "<h2>{}</h2><p>{}</p>", esc(&title), esc(&text));
        for t in tables {
            s.push_str(&t.html());
        }
    }
    s.push_str("<h2>Plots</h2>");
    for (_, caption, svg) in plots {
        let _ = write!(
            s,
            "<figure>{svg}<figcaption>{}</figcaption></figure>",
            esc(caption)
        );
    }
    s.push_str("</body></html>\n");
    s
}

/// The plots: `(file stem, caption, SVG)`.
fn plots(results: &BenchResults) -> Vec<(String, String, String)> {
    let mut out = Vec::new();
    let mut groups: BTreeMap<(&str, &str, &str), Vec<&MpcRun>> = BTreeMap::new();
    for r in &results.mpc {
        groups
            .entry((r.test_set, r.form, r.profile))
            .or_default()
            .push(r);
    }
    for ((set, form, profile), runs) in &groups {
        if let Some(svg) = performance_profile(runs) {
            out.push((
                format!("profile-{set}-{form}-{profile}"),
                format!(
                    "Performance profile (Dolan–Moré), {} {form} problems, {profile}: the share \
                     of problems a backend solves within τ times the fastest backend's time",
                    if *set == "vectors" {
                        "public vectors'"
                    } else {
                        "closed-loop"
                    }
                ),
                svg,
            ));
        }
    }
    let n = results.settings["horizons"]
        .as_array()
        .and_then(|h| {
            h.iter()
                .filter_map(serde_json::Value::as_u64)
                .find(|&h| h >= 20)
        })
        .unwrap_or(10) as usize;
    let loop_runs = |form: &str, profile: &str| -> Vec<&MpcRun> {
        results
            .mpc
            .iter()
            .filter(|r| r.test_set == "loop" && r.form == form && r.profile == profile)
            .filter(|r| r.horizon == n)
            .collect()
    };
    for form in ["linear", "nonlinear"] {
        if let Some(svg) = per_problem(&loop_runs(form, "cold")) {
            out.push((
                format!("time-{form}-cold-N{n}"),
                format!(
                    "Time per problem, closed-loop {form} problems at N = {n}, cold, problems \
                     sorted by the fastest backend's time"
                ),
                svg,
            ));
        }
        if let Some(svg) = tick_distribution(&loop_runs(form, "warm")) {
            out.push((
                format!("ticks-{form}-warm-N{n}"),
                format!(
                    "The closed loop's ticks, {form} at N = {n}, warm: share of ticks solved \
                     within a time"
                ),
                svg,
            ));
        }
    }
    out
}

fn by_backend<'a>(runs: &[&'a MpcRun]) -> BTreeMap<&'static str, Vec<&'a MpcRun>> {
    let mut m: BTreeMap<&'static str, Vec<&'a MpcRun>> = BTreeMap::new();
    for r in runs {
        m.entry(r.backend).or_default().push(r);
    }
    m
}

fn performance_profile(runs: &[&MpcRun]) -> Option<String> {
    let mut best: BTreeMap<(&str, usize), f64> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.success) {
        let e = best.entry((&r.problem, r.horizon)).or_insert(f64::INFINITY);
        *e = e.min(r.time_us);
    }
    let problems = runs
        .iter()
        .map(|r| (&*r.problem, r.horizon))
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    if problems == 0 {
        return None;
    }
    let top = 10.0f64; // log2 τ up to 2^10
    let mut series = Vec::new();
    for (backend, rs) in by_backend(runs) {
        let mut ratios: Vec<f64> = rs
            .iter()
            .filter(|r| r.success)
            .filter_map(|r| {
                best.get(&(&*r.problem, r.horizon))
                    .map(|b| (r.time_us / b).log2())
            })
            .collect();
        ratios.sort_by(f64::total_cmp);
        let mut pts = vec![(0.0, 0.0)];
        for (i, &t) in ratios.iter().enumerate() {
            let t = t.clamp(0.0, top);
            let y = i as f64 / problems as f64;
            pts.push((t, y));
            pts.push((t, (i + 1) as f64 / problems as f64));
        }
        let last = pts.last().map_or(0.0, |p| p.1);
        pts.push((top, last));
        series.push((backend.to_owned(), pts));
    }
    Some(chart(
        "log₂ τ (time over the fastest backend's)",
        "share of problems",
        (0.0, top, false),
        (0.0, 1.0, false),
        &series,
        true,
    ))
}

fn per_problem(runs: &[&MpcRun]) -> Option<String> {
    if runs.is_empty() {
        return None;
    }
    let mut best: BTreeMap<&str, f64> = BTreeMap::new();
    for r in runs {
        let e = best.entry(&r.problem).or_insert(f64::INFINITY);
        *e = e.min(r.time_us);
    }
    let mut order: Vec<(&str, f64)> = best.into_iter().collect();
    order.sort_by(|a, b| a.1.total_cmp(&b.1));
    let index: BTreeMap<&str, usize> = order.iter().enumerate().map(|(i, p)| (p.0, i)).collect();
    let series: Vec<(String, Vec<(f64, f64)>)> = by_backend(runs)
        .into_iter()
        .map(|(b, rs)| {
            let mut pts: Vec<(f64, f64)> = rs
                .iter()
                .map(|r| (index[&*r.problem] as f64, r.time_us.max(1.0).log10()))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (b.to_owned(), pts)
        })
        .collect();
    let (lo, hi) = y_range(&series);
    Some(chart(
        "problem (sorted by the fastest time)",
        "time",
        (0.0, order.len().max(2) as f64 - 1.0, false),
        (lo, hi, true),
        &series,
        false,
    ))
}

fn tick_distribution(runs: &[&MpcRun]) -> Option<String> {
    if runs.is_empty() {
        return None;
    }
    let series: Vec<(String, Vec<(f64, f64)>)> = by_backend(runs)
        .into_iter()
        .map(|(b, rs)| {
            let mut t: Vec<f64> = rs.iter().map(|r| r.time_us.max(1.0).log10()).collect();
            t.sort_by(f64::total_cmp);
            let n = t.len() as f64;
            let mut pts = Vec::with_capacity(2 * t.len());
            for (i, &x) in t.iter().enumerate() {
                pts.push((x, i as f64 / n));
                pts.push((x, (i + 1) as f64 / n));
            }
            (b.to_owned(), pts)
        })
        .collect();
    let lo = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.0))
        .fold(f64::INFINITY, f64::min)
        .floor();
    let hi = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.0))
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .max(lo + 1.0);
    Some(chart(
        "tick time",
        "share of ticks",
        (lo, hi, true),
        (0.0, 1.0, false),
        &series,
        true,
    ))
}

fn y_range(series: &[(String, Vec<(f64, f64)>)]) -> (f64, f64) {
    let ys = series.iter().flat_map(|s| s.1.iter().map(|p| p.1));
    let lo = ys.clone().fold(f64::INFINITY, f64::min).floor();
    let hi = ys.fold(f64::NEG_INFINITY, f64::max).ceil();
    (lo, hi.max(lo + 1.0))
}

/// A line chart (`lines`) or scatter of the series; an axis marked `log`
/// holds log10 of µs and is labelled in time.
fn chart(
    x_label: &str,
    y_label: &str,
    (x0, x1, x_log): (f64, f64, bool),
    (y0, y1, y_log): (f64, f64, bool),
    series: &[(String, Vec<(f64, f64)>)],
    lines: bool,
) -> String {
    let (w, h) = (560.0, 340.0);
    let (l, r, t, b) = (60.0, 150.0, 12.0, 44.0);
    let px = |x: f64| l + (x - x0) / (x1 - x0).max(1e-12) * (w - l - r);
    let py = |y: f64| h - b - (y - y0) / (y1 - y0).max(1e-12) * (h - t - b);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
         viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"11\">\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>"
    );
    let tick_label = |v: f64, log: bool| -> String {
        if log {
            us(10f64.powf(v))
        } else if (v - v.round()).abs() < 1e-9 {
            format!("{v:.0}")
        } else {
            format!("{v:.1}")
        }
    };
    let ticks = |a: f64, z: f64, log: bool| -> Vec<f64> {
        if log {
            (a.ceil() as i64..=z.floor() as i64)
                .map(|v| v as f64)
                .collect()
        } else {
            (0..=5).map(|i| a + (z - a) * f64::from(i) / 5.0).collect()
        }
    };
    for v in ticks(x0, x1, x_log) {
        let x = px(v);
        let _ = write!(
            s,
            "<line x1=\"{x:.1}\" y1=\"{t}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#eee\"/>\
             <text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            h - b,
            h - b + 14.0,
            tick_label(v, x_log)
        );
    }
    for v in ticks(y0, y1, y_log) {
        let y = py(v);
        let _ = write!(
            s,
            "<line x1=\"{l}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#eee\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            w - r,
            l - 4.0,
            y + 4.0,
            tick_label(v, y_log)
        );
    }
    let _ = write!(
        s,
        "<rect x=\"{l}\" y=\"{t}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"#333\"/>\
         <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\
         <text transform=\"translate(14 {:.1}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
        w - l - r,
        h - t - b,
        (l + w - r) / 2.0,
        h - 8.0,
        esc(x_label),
        (t + h - b) / 2.0,
        esc(y_label)
    );
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        if lines {
            let d: Vec<String> = pts
                .iter()
                .map(|&(x, y)| format!("{:.1},{:.1}", px(x), py(y)))
                .collect();
            let _ = write!(
                s,
                "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"1.8\" points=\"{}\"/>",
                d.join(" ")
            );
        } else {
            for &(x, y) in pts {
                let _ = write!(
                    s,
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.2\" fill=\"{c}\" fill-opacity=\"0.8\"/>",
                    px(x),
                    py(y)
                );
            }
        }
        let ly = t + 12.0 + 15.0 * i as f64;
        let _ = write!(
            s,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"12\" height=\"3\" fill=\"{c}\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
            w - r + 8.0,
            ly - 4.0,
            w - r + 24.0,
            ly,
            esc(name)
        );
    }
    s.push_str("</svg>");
    s
}
