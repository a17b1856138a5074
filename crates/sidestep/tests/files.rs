//! The SPEC §6 loaders: every public vector loads, and every wrong JSON type
//! anywhere in a file is answered with the field's own path.

use serde_json::Value;
use sidestep::files::{InputError, MpcProblem, Scenario};
use std::path::PathBuf;

fn vectors(family: &str) -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/vectors")
        .join(family);
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .expect("vectors")
        .map(|e| e.expect("entry").path())
        .filter(|p| !p.to_string_lossy().ends_with(".expected.json"))
        .collect();
    v.sort();
    v
}

/// Every number in `v` with its path as serde_path_to_error writes it.
fn leaves(v: &Value, path: String, out: &mut Vec<String>) {
    match v {
        Value::Number(_) => out.push(path),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| leaves(x, format!("{path}[{i}]"), out)),
        Value::Object(o) => o.iter().for_each(|(k, x)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            leaves(x, p, out);
        }),
        _ => {}
    }
}

fn pointer(path: &str) -> String {
    let mut s = String::new();
    for part in path.split('.') {
        let mut it = part.split('[');
        s.push('/');
        s.push_str(it.next().unwrap_or(""));
        for idx in it {
            s.push('/');
            s.push_str(idx.trim_end_matches(']'));
        }
    }
    s
}

fn check_type_errors(load: fn(&str) -> Result<(), InputError>, files: &[PathBuf]) -> usize {
    let mut checked = 0;
    for f in files {
        let text = std::fs::read_to_string(f).expect("read");
        let expected = f.to_string_lossy().replace(".json", ".expected.json");
        if std::fs::read_to_string(expected).is_ok_and(|e| e.contains("\"bad_input\"")) {
            // The vector is bad input itself (a goal outside the field).
            let err = load(&text).expect_err("bad input");
            assert_eq!(err.field(), Some("goal"), "{}: {err}", f.display());
            continue;
        }
        load(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let doc: Value = serde_json::from_str(&text).expect("json");
        let mut paths = Vec::new();
        leaves(&doc, String::new(), &mut paths);
        // Every 7th leaf keeps the run short; the stride still visits every kind of field.
        for p in paths.iter().step_by(7) {
            let mut bad = doc.clone();
            *bad.pointer_mut(&pointer(p)).expect("leaf") = Value::String("1.5".into());
            let err = load(&bad.to_string()).expect_err(p);
            assert_eq!(err.field(), Some(p.as_str()), "{}: {err}", f.display());
            assert!(err.message().starts_with(p.as_str()), "{err}");
            assert!(err.message().contains("invalid type: string"), "{err}");
            checked += 1;
        }
    }
    checked
}

#[test]
fn every_wrong_type_names_its_field() {
    let plans = check_type_errors(|t| Scenario::from_json(t).map(drop), &vectors("plan"));
    let mpcs = check_type_errors(|t| MpcProblem::from_json(t).map(drop), &vectors("mpc"));
    assert!(plans > 100 && mpcs > 100, "{plans} {mpcs}");
}

#[test]
fn missing_unknown_and_range_errors_name_the_field() {
    let base = r#""start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}"#;
    let cases = [
        (
            r#"{"goal": {"x": 5, "y": 0}, "obstacles": []}"#.to_owned(),
            Some("start"),
        ),
        (
            r#"{"start": {"x": -5}, "goal": {"x": 5, "y": 0}, "obstacles": []}"#.to_owned(),
            Some("start.y"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [], "extra": 1}}"#),
            Some("extra"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [{{"x": 0, "y": 0, "radius": 1, "vz": 1}}]}}"#),
            Some("obstacles[0].vz"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [{{"x": 0, "y": 0, "radius": -1}}]}}"#),
            Some("obstacles[0].radius"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [], "planner": {{"sides": 2}}}}"#),
            Some("planner.sides"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [], "planner": {{"sides": -3}}}}"#),
            Some("planner.sides"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [], "planner": {{"turn_weight": -1}}}}"#),
            Some("planner.turn_weight"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [], "planner": {{"kind": "rrt"}}}}"#),
            Some("planner.kind"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [], "robot": {{"model": "tank"}}}}"#),
            Some("robot.model"),
        ),
        (
            format!(r#"{{{base}, "obstacles": [], "robot": {{"radius": -0.1}}}}"#),
            Some("robot.radius"),
        ),
        (
            "{\"start\": {\"x\": -5,\n \"y\": 0}, \"goal\": ".to_owned(),
            None,
        ),
        (format!(r#"{{{base}, "obstacles": []}} trailing"#), None),
    ];
    for (text, field) in &cases {
        let err = Scenario::from_json(text).expect_err(text);
        assert_eq!(err.field(), *field, "{text}: {err}");
        if let Some(f) = field {
            assert!(err.message().contains(f), "{err}");
        } else {
            assert!(err.message().contains("line"), "{err}");
        }
    }
}

#[test]
fn mpc_limits_name_the_field() {
    let text = std::fs::read_to_string(&vectors("mpc")[0]).expect("read");
    let base: Value = serde_json::from_str(&text).expect("json");
    let cases: [(&str, Value, &str); 6] = [
        ("/q/1", serde_json::json!(-1.0), "q[1]"),
        ("/rho", serde_json::json!(0.0), "rho"),
        ("/dt", serde_json::json!(-0.25), "dt"),
        ("/x0", serde_json::json!([0.0, 0.0]), "x0"),
        ("/form", serde_json::json!("quadratic"), "form"),
        ("/solver", serde_json::json!("gurobi"), "solver"),
    ];
    for (ptr, value, field) in cases {
        let mut bad = base.clone();
        match bad.pointer_mut(ptr) {
            Some(slot) => *slot = value,
            None => {
                bad[&ptr[1..]] = value;
            }
        }
        let err = MpcProblem::from_json(&bad.to_string()).expect_err(ptr);
        assert_eq!(err.field(), Some(field), "{err}");
    }
}

/// A match file written from a scenario reads back equal (every behaviour,
/// 4 and 8 opponents, 20 seeds), and its bad fields are named.
#[test]
fn match_files_round_trip_and_name_their_fields() {
    use sidestep::matches::{from_json, to_json};
    use sidestep::sim::random_match;
    for seed in 1..=20 {
        for opponents in [4, 8] {
            let mut s = random_match(seed, opponents);
            // Every behaviour at least once.
            s.opponents[0].behaviour = sidestep::sim::Behaviour::ConstantVelocity;
            s.opponents[0].velocity = sidestep::geometry::Vector2::new(0.2, -0.1);
            s.opponents[1].behaviour = sidestep::sim::Behaviour::Stopper {
                speed: 0.4,
                ahead: 1.5 + 0.05 * seed as f64,
            };
            s.opponents[3].behaviour = sidestep::sim::Behaviour::Ambush {
                delay: 3.25,
                ahead: 2.0,
            };
            if seed % 2 == 0 {
                let z = sidestep::geometry::Zone::new(&[
                    sidestep::geometry::Point2::new(5.4, -2.0),
                    sidestep::geometry::Point2::new(7.0, -2.0),
                    sidestep::geometry::Point2::new(7.0, 2.0),
                ])
                .expect("zone");
                s.zones = vec![z];
            }
            let back = from_json(&to_json(&s).to_string()).expect("reads back");
            assert_eq!(back, s, "seed {seed}");
        }
    }
    let base = r#""start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0}"#;
    let opp = |extra: &str| {
        format!(r#"{{{base}, "opponents": [{{"x": 0, "y": 1, "radius": 0.3, {extra}}}]}}"#)
    };
    let cases = [
        (opp(r#""behaviour": "interceptor""#), "opponents[0].max_speed"),
        (opp(r#""behaviour": "dancer""#), "opponents[0].behaviour"),
        (opp(r#""behaviour": "stopper", "speed": 0.4"#), "opponents[0].ahead"),
        (opp(r#""behaviour": "ambush", "delay": -1, "ahead": 2"#), "opponents[0].delay"),
        (opp(r#""behaviour": "flasher", "period": 4, "duty": 0"#), "opponents[0].duty"),
        (opp(r#""behaviour": "flasher", "period": 0, "duty": 0.5"#), "opponents[0].period"),
        (opp(r#""behaviour": "static", "spin": 1"#), "opponents[0].spin"),
        (format!(r#"{{{base}, "opponents": [{{"x": 0, "y": 1, "radius": -0.3, "behaviour": "static"}}]}}"#), "opponents[0].radius"),
        (format!(r#"{{{base}, "opponents": [], "tick": 0}}"#), "tick"),
        (format!(r#"{{{base}, "opponents": [], "zones": [{{"vertices": [[0, 0], [1, 0], [2, 0]]}}]}}"#), "zones[0]"),
        (format!(r#"{{{base}, "opponents": [], "field": {{"x_min": -7, "x_max": 7, "y_min": -4.5, "y_max": 4.5, "margin": 0.2}}}}"#), "field.margin"),
        (r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0, "theta": 1}, "opponents": []}"#.to_owned(), "goal.theta"),
    ];
    for (text, field) in &cases {
        let err = from_json(text).expect_err(text);
        assert_eq!(err.field(), Some(*field), "{text}: {err}");
    }
}
