//! `sidestep bench`: a small run writes the report folder (every solve in
//! results.json, the tables, the plots, the OMPL logs, the QPs), and a bad
//! selection exits 2 naming the argument.

use std::process::Command;

fn bench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sidestep"))
        .arg("bench")
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .output()
        .expect("runs")
}

#[test]
fn bad_selections_exit_2_naming_the_argument() {
    for (args, named) in [
        (&["--backends", "dense,fastest"][..], "--backends[1]"),
        (&["--planners", "rrt"][..], "--planners[0]"),
        (&["--backends", ","][..], "--backends: empty selection"),
        (&["--horizons", "10,0"][..], "--horizons[1]"),
        (&["--horizons", "ten"][..], "--horizons[0]"),
    ] {
        let out = bench(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err}");
    }
}

#[test]
fn a_small_run_writes_the_report_folder() {
    let dir = std::env::temp_dir().join(format!("sidestep-bench-cli-{}", std::process::id()));
    let out = bench(&[
        "--quick",
        "--backends",
        "dense,clarabel,sqp-rti-dense",
        "--planners",
        "davg",
        "--horizons",
        "10",
        "--out",
        dir.to_str().expect("utf-8"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).expect("json"))
            .expect("parses");
    let mpc = results["mpc"].as_array().expect("runs");
    // The vectors (cold) and the loop's ticks (cold and warm), each solved
    // by every selected backend of its form.
    for (set, profile) in [("vectors", "cold"), ("loop", "cold"), ("loop", "warm")] {
        for backend in ["dense", "clarabel", "sqp-rti-dense"] {
            let n = mpc
                .iter()
                .filter(|r| r["test_set"] == set && r["profile"] == profile)
                .filter(|r| r["backend"] == backend)
                .count();
            assert!(n > 5, "{set} {profile} {backend}: {n}");
        }
    }
    assert!(
        mpc.iter()
            .all(|r| r["horizon"] == 10 || r["test_set"] == "vectors")
    );
    // Warm calls are counted by the CLI's allocator: the dense LMPC's
    // median warm call allocates nothing.
    let mut dense: Vec<u64> = mpc
        .iter()
        .filter(|r| r["profile"] == "warm" && r["backend"] == "dense")
        .map(|r| r["allocations"].as_u64().expect("counted"))
        .collect();
    dense.sort_unstable();
    assert_eq!(dense[dense.len() / 2], 0, "{dense:?}");
    assert!(
        results["planners"]
            .as_array()
            .expect("plans")
            .iter()
            .all(|p| p["planner"] == "davg")
    );
    assert_eq!(results["fair"][0]["backend"], "clarabel");
    assert!(results["machine"]["cores"].as_u64().expect("cores") >= 1);
    let html = std::fs::read_to_string(dir.join("report.html")).expect("html");
    assert!(html.contains("<svg") && html.contains("Fair wrappers") && html.contains("dense"));
    let md = std::fs::read_to_string(dir.join("report.md")).expect("md");
    assert!(md.contains("| dense |") && md.contains("profile-loop-linear-cold.svg"));
    let log = std::fs::read_to_string(dir.join("planners-paper8.log")).expect("log");
    assert!(
        log.starts_with("sidestep version ") && log.contains("\n6 planners\n"),
        "{log}"
    );
    assert!(std::fs::read_dir(dir.join("qps")).expect("qps").count() > 5);
    let _ = std::fs::remove_dir_all(&dir);
}
