//! End-to-end tests of `sidestep mpc`: answers, pictures and bad input.

#![allow(clippy::unwrap_used)]

mod common;

use common::{root, run};

fn vector(name: &str) -> String {
    root()
        .join("tests/data/vectors/mpc")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

#[test]
fn linear_json_matches_the_vector() {
    let (code, out, err) = run(&[
        "mpc",
        &vector("mpc_unicycle_lin_N10_dt025_00.json"),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["status"], "Solved");
    assert!((v["objective"].as_f64().unwrap() - 49.751978974802476).abs() < 1e-4);
    assert_eq!(v["solver"], "dense", "the LMPC's default backend");
    for key in ["u", "x", "slack", "iterations", "solve_time_us"] {
        assert!(v.get(key).is_some(), "{key}");
    }
    assert_eq!(v["u"].as_array().unwrap().len(), 10);
    assert_eq!(v["u"][0].as_array().unwrap().len(), 2);
}

/// SPEC §5.1 through the command line: the field and zone slacks of the
/// reference answer (1e-5 absolute + 1e-4 relative), the summary's lines,
/// and F and the zones drawn.
#[test]
fn field_and_zones_reach_the_json_the_summary_and_the_picture() {
    let name = "mpc_field_humanoid_lin_N10_02";
    let f = vector(&format!("{name}.json"));
    let want: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(vector(&format!("{name}.expected.json"))).unwrap(),
    )
    .unwrap();
    let (code, out, err) = run(&["mpc", &f, "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for key in ["field_slack", "zone_slack"] {
        let (got, exp) = (v[key].as_array().unwrap(), want[key].as_array().unwrap());
        assert_eq!(got.len(), exp.len(), "{key}");
        for (g, e) in got.iter().zip(exp) {
            let (g, e) = (g.as_f64().unwrap(), e.as_f64().unwrap());
            assert!(
                (g - e).abs() <= 1e-5 + 1e-4 * e.abs(),
                "{key}: {g} against {e}"
            );
        }
    }
    // The zone the reference runs into needs a slack of 0.136 m.
    assert!(v["zone_slack"][0].as_f64().unwrap() > 0.1);
    let (code, out, _) = run(&["mpc", &f]);
    assert_eq!(code, 0);
    assert!(
        out.contains("field    [") && out.contains("zones    ["),
        "{out}"
    );
    // Without a field or zones the keys hold zeros and [].
    let (_, out, _) = run(&[
        "mpc",
        &vector("mpc_unicycle_lin_N10_dt025_00.json"),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["field_slack"], serde_json::json!([0.0, 0.0, 0.0, 0.0]));
    assert_eq!(v["zone_slack"], serde_json::json!([]));
    let svg = std::env::temp_dir().join(format!("sidestep-mpc-field-{}.svg", std::process::id()));
    let (code, _, err) = run(&["mpc", &f, "--svg", svg.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let doc = std::fs::read_to_string(&svg).unwrap();
    assert!(doc.contains("stroke-dasharray=\"8 4\"") && doc.contains("fill-opacity=\"0.18\""));
}

#[test]
fn nonlinear_with_each_backend_and_svg() {
    let f = vector("mpc_humanoid_non_N5_dt025_00.json");
    for solver in ["sqp", "sqp-rti", "sqp-dense", "sqp-rti-dense", "panoc"] {
        let (code, out, err) = run(&["mpc", &f, "--json", "--solver", solver]);
        assert_eq!(code, 0, "{solver}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["solver"], solver);
    }
    let svg = std::env::temp_dir().join(format!("sidestep-mpc-{}.svg", std::process::id()));
    let lin = vector("mpc_humanoid_lin_N5_dt025_00.json");
    let (code, _, err) = run(&["mpc", &lin, "--svg", svg.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let doc = std::fs::read_to_string(&svg).unwrap();
    assert!(doc.starts_with("<svg") && doc.contains("linearised half-planes"));
}

#[test]
fn bad_input_is_exit_2_naming_the_field() {
    let base: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(vector("mpc_humanoid_lin_N5_dt025_00.json")).unwrap(),
    )
    .unwrap();
    let mut cases: Vec<(serde_json::Value, &str)> = Vec::new();
    let mut with = |f: &dyn Fn(&mut serde_json::Value), needle: &'static str| {
        let mut v = base.clone();
        f(&mut v);
        cases.push((v, needle));
    };
    with(&|v| v["x0"] = serde_json::json!([0.0, 0.0]), "x0");
    with(&|v| v["q"] = serde_json::json!([1.0, -1.0, 1.0]), "q[1]");
    with(&|v| v["r"] = serde_json::json!([0.1, 0.1]), "r");
    with(&|v| v["rho"] = serde_json::json!(0.0), "rho");
    with(&|v| v["dt"] = serde_json::json!(-0.25), "dt");
    with(
        &|v| v["u_min"] = serde_json::json!([3.0, -0.3, -1.5]),
        "u_min[0]",
    );
    with(&|v| v["solver"] = serde_json::json!("gurobi"), "solver");
    with(&|v| v["solver"] = serde_json::json!("panoc"), "solver");
    with(&|v| v["form"] = serde_json::json!("quadratic"), "form");
    with(
        &|v| v["reference"]["x"][2] = serde_json::json!([0.0, 1.0]),
        "reference.x[2]",
    );
    with(
        &|v| v["reference"]["u"][1] = serde_json::json!([1.0, 0.0]),
        "reference.u[1]",
    );
    with(
        &|v| v["robot"]["model"] = serde_json::json!("tank"),
        "robot.model",
    );
    with(&|v| v["extra"] = serde_json::json!(1), "extra");
    // SPEC §5.1: F with no area names field.margin; a bad zone zones[i].
    with(
        &|v| v["field"] = serde_json::json!({"x_min": -1.0, "x_max": 1.0, "y_min": -1.0, "y_max": 1.0, "margin": 0.8}),
        "field.margin",
    );
    with(
        &|v| {
            v["field"] =
                serde_json::json!({"x_min": 1.0, "x_max": -1.0, "y_min": -1.0, "y_max": 1.0})
        },
        "field",
    );
    with(
        &|v| v["zones"] = serde_json::json!([{"vertices": [[0.0, 0.0], [1.0, 0.0]]}]),
        "zones[0]",
    );
    let dir = std::env::temp_dir().join(format!("sidestep-mpc-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, (v, needle)) in cases.iter().enumerate() {
        let p = dir.join(format!("bad{i}.json"));
        std::fs::write(&p, v.to_string()).unwrap();
        let (code, _, err) = run(&["mpc", p.to_str().unwrap()]);
        assert_eq!(code, 2, "case {i} ({needle}): {err}");
        assert!(err.contains(needle), "case {i}: {err:?} lacks {needle:?}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err:?}");
    }
    // NaN cannot be written in JSON; a string there is a type error with line/column.
    let p = dir.join("nan.json");
    std::fs::write(
        &p,
        base.to_string().replace("\"dt\":0.25", "\"dt\":\"NaN\""),
    )
    .unwrap();
    let (code, _, err) = run(&["mpc", p.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("line 1 column"), "{err}");
    let (code, out, err) = run(&[
        "mpc",
        &vector("mpc_humanoid_non_N5_dt025_00.json"),
        "--solver",
        "ipopt",
    ]);
    if cfg!(feature = "ipopt") {
        assert_eq!(code, 0, "{err}");
        assert!(out.contains("Solved"), "{out}");
    } else {
        assert_eq!(code, 2);
        assert!(err.contains("feature"), "{err}");
    }
    if !cfg!(feature = "osqp") {
        let (code, _, err) = run(&[
            "mpc",
            &vector("mpc_humanoid_lin_N5_dt025_00.json"),
            "--solver",
            "osqp",
        ]);
        assert_eq!(code, 2);
        assert!(err.contains("feature osqp"), "{err}");
    }
}

/// `--repeat K` solves K times with a fresh tracker each: the same answer,
/// one median time; 0 repeats is bad input naming the option.
#[test]
fn repeated_solves_give_the_same_answer_and_one_time() {
    let file = vector("mpc_unicycle_lin_N10_dt025_00.json");
    let (code, out, err) = run(&["mpc", &file, "--json", "--repeat", "5"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((v["objective"].as_f64().unwrap() - 49.751978974802476).abs() < 1e-4);
    assert!(v["solve_time_us"].as_f64().unwrap() > 0.0);
    let (code, _, err) = run(&["mpc", &file, "--repeat", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("--repeat"), "{err}");
}
