//! `sidestep plan`.

use crate::CliError;
use crate::svg::Svg;
use sidestep::files::{self, PlanReport, Scenario};
use sidestep::geometry::{Path, Point2};
use sidestep::graph::{PlanError, Planner, PlannerKind, Shape};

pub fn run(
    file: &std::path::Path,
    planner: Option<&str>,
    json: bool,
    svg: Option<&std::path::Path>,
    edges: bool,
) -> Result<(), CliError> {
    let sc = Scenario::from_json(&files::read(file)?)?;
    let kind = planner
        .map(|k| k.parse())
        .transpose()
        .map_err(|e| CliError::input(format!("--planner: {e}")))?;
    let report = sc.plan(kind).map_err(|e| match e {
        PlanError::NoPath | PlanError::NoEscape { .. } => CliError {
            code: 3,
            message: e.to_string(),
        },
        e => files::InputError::from_plan(&e).into(),
    })?;
    let PlanReport {
        planner: p, path, ..
    } = &report;
    if let Some(out) = svg {
        let doc = draw(&sc, p.as_ref(), path, edges);
        std::fs::write(out, doc)
            .map_err(|e| CliError::input(format!("{}: cannot write: {e}", out.display())))?;
    }
    if json {
        println!("{}", report.to_json());
    } else {
        let shape = match sc.settings.shape {
            Shape::Disc => "exact discs".to_owned(),
            Shape::Polygon => format!("{} sides", sc.settings.sides),
        };
        println!(
            "planner  {}  ({shape}, turn weight {}, {} radius {} m)",
            p.kind(),
            sc.settings.turn_weight,
            sc.model.name(),
            sc.settings.robot_radius
        );
        println!("cost     {:.6}", path.cost);
        println!("length   {:.6} m", path.length);
        println!("turn     {:.6} rad", path.turn);
        if let Some(active) = p.active_obstacles() {
            println!("active   {active:?} of {} obstacles", sc.obstacles.len());
        }
        if let (Some(active), false) = (p.active_zones(), sc.zones.is_empty()) {
            println!("zones    {active:?} of {} active", sc.zones.len());
        }
        println!(
            "graph    {} nodes, {} edges built",
            report.stats.nodes, report.stats.edges
        );
        println!("time     {:.1} µs (warm re-plan)", report.solve_time_us);
        println!("path     {} points:", path.points.len());
        for (i, q) in path.points.iter().enumerate() {
            match path.arc_of(i) {
                Some(a) => println!(
                    "         ({:8.4}, {:8.4})  then along the circle round ({:.4}, {:.4}), r {:.4}, {}",
                    q.x,
                    q.y,
                    a.center.x,
                    a.center.y,
                    a.radius,
                    if a.ccw {
                        "counter-clockwise"
                    } else {
                        "clockwise"
                    }
                ),
                None => println!("         ({:8.4}, {:8.4})", q.x, q.y),
            }
        }
    }
    Ok(())
}

/// The scene picture: field, discs and polygons, active region, edges, path.
fn draw(sc: &Scenario, p: &(dyn Planner + Send), path: &Path, edges: bool) -> String {
    // Without a field ("field": null) the picture keeps the default extent.
    let f = sc.field.unwrap_or_default();
    let mut svg = Svg::new(f.x_min, f.x_max, f.y_min, f.y_max, 60.0, 70.0);
    let field = [
        Point2::new(f.x_min, f.y_min),
        Point2::new(f.x_max, f.y_min),
        Point2::new(f.x_max, f.y_max),
        Point2::new(f.x_min, f.y_max),
    ];
    let (fill, stroke) = if sc.field.is_some() {
        ("#e8f4e8", "#6a6")
    } else {
        ("#f4f4f4", "#ccc")
    };
    svg.poly(
        &field,
        true,
        &format!("fill=\"{fill}\" stroke=\"{stroke}\" stroke-width=\"2\""),
    );
    // The playable area F: where the robot's centre may go (SPEC §2.5).
    if let Some(area) = sc.query.area {
        svg.poly(
            &area.corners(),
            true,
            "fill=\"none\" stroke=\"#6a6\" stroke-width=\"1\" stroke-dasharray=\"8 4\"",
        );
    }
    let field_px = svg.field_height() - 70.0;
    if let Some(region) = p.active_region() {
        svg.poly(
            &region,
            true,
            "fill=\"#fff3c4\" fill-opacity=\"0.6\" stroke=\"#c90\" stroke-dasharray=\"6 4\"",
        );
    }
    if edges {
        for (a, b) in p.visible_edges() {
            svg.line(
                a,
                b,
                "stroke=\"#88a\" stroke-width=\"0.7\" stroke-opacity=\"0.7\"",
            );
        }
    }
    // No-go zones (SPEC §2.5): hatched red, the active ones darker.
    let active_zones = p.active_zones().unwrap_or(&[]);
    for (i, z) in sc.zones.iter().enumerate() {
        let opacity = if active_zones.contains(&i) {
            0.45
        } else {
            0.25
        };
        svg.poly(
            z.vertices(),
            true,
            &format!("fill=\"#e57373\" fill-opacity=\"{opacity}\" stroke=\"#b71c1c\" stroke-width=\"1.5\""),
        );
    }
    let active = p.active_obstacles().unwrap_or(&[]);
    // Exact discs (SPEC §2.6): the inflated discs are what the planner sees.
    if p.settings().shape == Shape::Disc {
        for (i, o) in sc.obstacles.iter().enumerate() {
            let stroke = if active.contains(&i) { "#d33" } else { "#777" };
            svg.circle(
                o.center(),
                o.radius() + sc.settings.robot_radius,
                &format!("fill=\"none\" stroke=\"{stroke}\" stroke-width=\"1.5\""),
            );
            svg.circle(o.center(), o.radius(), "fill=\"#555\" fill-opacity=\"0.8\"");
            let (x, y) = svg.px(o.center());
            svg.text_px(x - 4.0, y + 4.0, &i.to_string(), "fill=\"white\"");
        }
    }
    for (i, (o, poly)) in sc.obstacles.iter().zip(p.polygons()).enumerate() {
        let verts: Vec<_> = poly.vertices().collect();
        let stroke = if active.contains(&i) { "#d33" } else { "#777" };
        svg.poly(
            &verts,
            true,
            &format!("fill=\"none\" stroke=\"{stroke}\" stroke-width=\"1.5\""),
        );
        svg.circle(
            o.center(),
            poly.apothem(),
            "fill=\"none\" stroke=\"#aaa\" stroke-dasharray=\"3 3\"",
        );
        svg.circle(o.center(), o.radius(), "fill=\"#555\" fill-opacity=\"0.8\"");
        let (x, y) = svg.px(o.center());
        svg.text_px(x - 4.0, y + 4.0, &i.to_string(), "fill=\"white\"");
    }
    svg.path(path, "fill=\"none\" stroke=\"#1565c0\" stroke-width=\"3\"");
    for q in &path.points {
        svg.circle(*q, 0.05, "fill=\"#1565c0\"");
    }
    let s = sc.query.start;
    svg.circle(
        s.position,
        sc.settings.robot_radius,
        "fill=\"#2e7d32\" fill-opacity=\"0.5\" stroke=\"#2e7d32\"",
    );
    let tip = s.position + nalgebra::Vector2::new(s.theta.cos(), s.theta.sin()) * 0.6;
    svg.line(s.position, tip, "stroke=\"#2e7d32\" stroke-width=\"3\"");
    svg.circle(sc.query.goal, 0.12, "fill=\"#f9a825\" stroke=\"#333\"");
    if let Some(tg) = sc.query.goal_heading {
        let tip = sc.query.goal + nalgebra::Vector2::new(tg.cos(), tg.sin()) * 0.6;
        svg.line(sc.query.goal, tip, "stroke=\"#f9a825\" stroke-width=\"3\"");
    }
    let kind: PlannerKind = p.kind();
    svg.legend(
        0,
        field_px,
        "#1565c0",
        "",
        &format!("{kind} path, cost {:.3}", path.cost),
    );
    let what = if p.settings().shape == Shape::Disc {
        "disc"
    } else {
        "polygon"
    };
    svg.legend(1, field_px, "#d33", "", &format!("active obstacle {what}"));
    svg.legend(2, field_px, "#777", "", &format!("other obstacle {what}"));
    if p.settings().shape == Shape::Polygon {
        svg.legend(3, field_px, "#aaa", "3 3", "inflated disc");
    }
    svg.legend(4, field_px, "#c90", "6 4", "active region");
    if edges {
        svg.legend(5, field_px, "#88a", "", "visibility edges built");
    }
    svg.legend(6, field_px, "#2e7d32", "", "start pose");
    svg.legend(7, field_px, "#f9a825", "", "goal");
    if sc.query.area.is_some() {
        svg.legend(8, field_px, "#6a6", "8 4", "playable area F");
    }
    if !sc.zones.is_empty() {
        svg.legend(9, field_px, "#b71c1c", "", "no-go zone");
    }
    svg.finish()
}
