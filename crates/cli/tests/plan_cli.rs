//! End-to-end tests of `sidestep plan`: outputs, pictures and exit codes.

#![allow(clippy::unwrap_used)]

mod common;

use common::{root, run};
use std::path::PathBuf;

fn write_temp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sidestep-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

const GOOD: &str = r#"{"start": {"x": -5.0, "y": 0.0}, "goal": {"x": 5.0, "y": 0.0},
  "obstacles": [{"x": 0.0, "y": 0.0, "radius": 0.4}], "planner": {"sides": 4}}"#;

#[test]
fn json_output_matches_the_vector_answer() {
    let f = root().join("tests/data/vectors/plan/edge_start_inside_0.json");
    let (code, out, err) = run(&["plan", f.to_str().expect("utf8"), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["planner"], "davg");
    assert!((v["cost"].as_f64().expect("cost") - 11.382683561314348).abs() < 1e-9);
    assert_eq!(v["active_obstacles"], serde_json::json!([0, 1, 2]));
    for key in ["length", "turn", "path", "nodes", "edges", "solve_time_us"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    // --planner overrides the file; VG reports no active obstacles.
    let (code, out, _) = run(&[
        "plan",
        f.to_str().expect("utf8"),
        "--json",
        "--planner",
        "vg",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert!((v["cost"].as_f64().expect("cost") - 10.547322592636883).abs() < 1e-9);
    assert!(v.get("active_obstacles").is_none());
}

#[test]
fn defaults_and_hand_computed_square() {
    // Defaults: humanoid radius 0.3 → ρ = 0.7, square of circumradius 0.7·√2.
    let f = write_temp("good.json", GOOD);
    let (code, out, err) = run(&["plan", f.to_str().expect("utf8"), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    let r: f64 = 0.7 * 2f64.sqrt();
    assert!((v["length"].as_f64().expect("length") - 2.0 * (25.0 + r * r).sqrt()).abs() < 1e-9);
}

#[test]
fn svg_is_written_with_legend_and_edges() {
    let f = root().join("examples/scenarios/paper_six_18.json");
    let out = std::env::temp_dir().join(format!("sidestep-six-{}.svg", std::process::id()));
    let (code, stdout, err) = run(&[
        "plan",
        f.to_str().expect("utf8"),
        "--svg",
        out.to_str().expect("utf8"),
        "--edges",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("cost"));
    let svg = std::fs::read_to_string(&out).expect("svg");
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("active region") && svg.contains("visibility edges"));
    assert_eq!(svg.matches("<polyline").count(), 1);
}

#[test]
fn bad_input_is_exit_2_naming_the_field() {
    let cases: &[(&str, &str)] = &[
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [], "extra": 1}"#,
            "extra",
        ),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [{"x": 0, "y": 0, "radius": -1}]}"#,
            "obstacles[0].radius",
        ),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [], "planner": {"sides": 2}}"#,
            "planner.sides",
        ),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [], "planner": {"turn_weight": -1}}"#,
            "planner.turn_weight",
        ),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [], "planner": {"kind": "rrt"}}"#,
            "planner.kind",
        ),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [], "robot": {"model": "tank"}}"#,
            "robot.model",
        ),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [{"x": 0, "y": 0, "radius": 0}], "robot": {"radius": 0}}"#,
            "obstacles[0].radius",
        ),
        (
            r#"{"start": {"x": -5}, "goal": {"x": 5, "y": 0}, "obstacles": []}"#,
            "y",
        ),
        (r#"{"goal": {"x": 5, "y": 0}, "obstacles": []}"#, "start"),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [], "field": {"x_min": 1, "x_max": 0, "y_min": 0, "y_max": 1}}"#,
            "field",
        ),
        (
            "{\"start\": {\"x\": -5, \"y\": 0},\n \"goal\": ",
            "line 2 column",
        ),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 6.9, "y": 0}, "obstacles": []}"#,
            "goal: outside the playable area",
        ),
        (
            r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 0, "y": 0}, "obstacles": [], "field": {"x_min": -1, "x_max": 1, "y_min": -1, "y_max": 1, "margin": 0.7}}"#,
            "field.margin",
        ),
        (
            r#"{"start": {"x": 0, "y": 0}, "goal": {"x": 0, "y": 0}, "obstacles": [], "field": {"x_min": -1, "x_max": 1, "y_min": -1, "y_max": 1, "margin": 0.7}}"#,
            "field.margin",
        ),
    ];
    // Hostile zones (SPEC §2.5): each named as zones[i].
    let zone = |vertices: &str| {
        format!(
            r#"{{"start": {{"x": -5, "y": 0}}, "goal": {{"x": 5, "y": 0}}, "obstacles": [], "zones": [{{"vertices": [[0, 3], [1, 3], [1, 4]]}}, {{"vertices": {vertices}}}]}}"#
        )
    };
    let zone_cases: Vec<(String, &str)> = vec![
        (
            zone("[[0, 0], [2, 1], [4, 0], [2, 3]]"),
            "zones[1]: the vertices do not form a convex",
        ),
        (
            zone("[[0, 0], [1, 1], [1, 0], [0, 1]]"),
            "zones[1]: the vertices do not form a convex",
        ),
        (
            zone("[[0, 0], [1, 0], [2, 0], [1, 1]]"),
            "zones[1]: vertices[1] is collinear",
        ),
        (zone("[[0, 0], [1, 1], [2, 2]]"), "zones[1]"),
        (
            zone("[[0, 0], [1, 1]]"),
            "zones[1]: a zone needs at least 3 vertices",
        ),
        (zone("[[0, 0], [1, NaN], [0, 1]]"), "line 1 column"),
        (zone("[[0, 0], [1, 1e999], [0, 1]]"), "line 1 column"),
        (zone("[[0, 0], [1], [0, 1]]"), "zones[1].vertices[1]"),
    ];
    let cases: Vec<(&str, &str)> = cases
        .iter()
        .copied()
        .chain(zone_cases.iter().map(|(t, n)| (t.as_str(), *n)))
        .collect();
    for (i, (text, needle)) in cases.iter().enumerate() {
        let f = write_temp(&format!("bad{i}.json"), text);
        let (code, _, err) = run(&["plan", f.to_str().expect("utf8")]);
        assert_eq!(code, 2, "case {i}: {err}");
        assert!(err.contains(needle), "case {i}: {err:?} lacks {needle:?}");
        assert_eq!(err.trim_end().lines().count(), 1, "case {i}: {err:?}");
    }
    let (code, _, err) = run(&["plan", "/nonexistent/scenario.json"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/scenario.json"));
    let (code, _, _) = run(&["plan"]);
    assert_eq!(code, 2);
    let f = write_temp("usage.json", GOOD);
    let (code, _, _) = run(&["plan", f.to_str().expect("utf8"), "--planner", "rrt"]);
    assert_eq!(code, 2);
}

#[test]
fn zones_scenario_rounds_the_penalty_area() {
    let f = root().join("examples/scenarios/penalty_area.json");
    let out = std::env::temp_dir().join(format!("sidestep-pen-{}.svg", std::process::id()));
    let (code, stdout, err) = run(&[
        "plan",
        f.to_str().expect("utf8"),
        "--json",
        "--svg",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    assert_eq!(v["active_zones"], serde_json::json!([0, 1]));
    // The path bends at the penalty area's corner (5.4, 2.6).
    let corner = v["path"].as_array().expect("path").iter().any(|p| {
        (p[0].as_f64().unwrap() - 5.4).abs() < 1e-9 && (p[1].as_f64().unwrap() - 2.6).abs() < 1e-9
    });
    assert!(corner, "{}", v["path"]);
    let svg = std::fs::read_to_string(&out).expect("svg");
    assert!(svg.contains("no-go zone"));
    // VG reports no active zones; a scenario without zones has no key.
    let (_, stdout, _) = run(&[
        "plan",
        f.to_str().expect("utf8"),
        "--json",
        "--planner",
        "vg",
    ]);
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    assert!(v.get("active_zones").is_none());
}

#[test]
fn exact_disc_scenario_reports_its_arcs() {
    let f = root().join("examples/scenarios/exact_discs.json");
    let out = std::env::temp_dir().join(format!("sidestep-disc-{}.svg", std::process::id()));
    let (code, stdout, err) = run(&[
        "plan",
        f.to_str().expect("utf8"),
        "--json",
        "--svg",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    let arcs = v["arcs"].as_array().expect("arcs");
    assert_eq!(arcs.len(), 3, "{}", v["arcs"]);
    let path = v["path"].as_array().expect("path");
    for a in arcs {
        // The stretch from path[from] to path[from + 1] lies on the circle.
        let from = a["from"].as_u64().expect("from") as usize;
        let (c, r) = (&a["center"], a["radius"].as_f64().expect("radius"));
        for p in &path[from..from + 2] {
            let d = (p[0].as_f64().unwrap() - c[0].as_f64().unwrap())
                .hypot(p[1].as_f64().unwrap() - c[1].as_f64().unwrap());
            assert!((d - r).abs() < 1e-9, "{d} vs {r}");
        }
    }
    // Longer than the chords: the arcs are measured along the circles.
    let chords: f64 = path
        .windows(2)
        .map(|w| {
            (w[1][0].as_f64().unwrap() - w[0][0].as_f64().unwrap())
                .hypot(w[1][1].as_f64().unwrap() - w[0][1].as_f64().unwrap())
        })
        .sum();
    assert!(v["length"].as_f64().unwrap() > chords);
    let svg = std::fs::read_to_string(&out).expect("svg");
    assert_eq!(svg.matches(" A").count(), 3, "three SVG arcs");
    // An unknown shape is bad input naming planner.shape.
    let bad = write_temp(
        "shape.json",
        r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}, "obstacles": [], "planner": {"shape": "blob"}}"#,
    );
    let (code, _, err) = run(&["plan", bad.to_str().expect("utf8")]);
    assert_eq!(code, 2);
    assert!(err.contains("planner.shape"), "{err}");
}

#[test]
fn no_path_is_exit_3() {
    let ring: Vec<String> = (0..12)
        .map(|k| {
            let a = k as f64 * std::f64::consts::PI / 6.0;
            format!(
                r#"{{"x": {}, "y": {}, "radius": 0.5}}"#,
                2.0 * a.cos(),
                2.0 * a.sin()
            )
        })
        .collect();
    let text = format!(
        r#"{{"start": {{"x": -6, "y": 0}}, "goal": {{"x": 0, "y": 0}}, "obstacles": [{}]}}"#,
        ring.join(",")
    );
    let f = write_temp("ring.json", &text);
    let (code, _, err) = run(&["plan", f.to_str().expect("utf8")]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("no path"));
}
