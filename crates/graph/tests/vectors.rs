//! The reference answers of `tests/data/vectors/plan` (computed by a separate
//! implementation of the SPEC) against all three planners and the brute-force
//! reference planner.

#![allow(clippy::unwrap_used)]

use serde_json::Value;
use sidestep_geometry::{Obstacle, Path, Point2, Pose, Rect, RegularPolygon, Vector2, Zone};
use sidestep_graph::{PlanError, PlannerKind, PlannerSettings, Query, Shape, reference};

fn dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/vectors/plan")
}

struct Case {
    name: String,
    obstacles: Vec<Obstacle>,
    zones: Vec<Zone>,
    query: Query,
    settings: PlannerSettings,
    expected: Value,
}

fn num(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn cases() -> Vec<Case> {
    let mut names: Vec<_> = std::fs::read_dir(dir())
        .expect("vectors")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json") && !n.ends_with(".expected.json"))
        .collect();
    names.sort();
    assert!(names.len() >= 30, "vectors missing");
    names
        .into_iter()
        .map(|name| {
            let read = |n: &str| -> Value {
                serde_json::from_str(&std::fs::read_to_string(dir().join(n)).expect("read"))
                    .expect("json")
            };
            let input = read(&name);
            let expected = read(&name.replace(".json", ".expected.json"));
            let obstacles = input["obstacles"]
                .as_array()
                .expect("obstacles")
                .iter()
                .map(|o| {
                    Obstacle::new(Point2::new(num(&o["x"]), num(&o["y"])), num(&o["radius"]))
                        .and_then(|d| d.with_velocity(Vector2::new(num(&o["vx"]), num(&o["vy"]))))
                        .expect("obstacle")
                })
                .collect();
            let zones = input
                .get("zones")
                .and_then(Value::as_array)
                .map(|zs| {
                    zs.iter()
                        .map(|z| {
                            let vs: Vec<Point2<f64>> = z["vertices"]
                                .as_array()
                                .expect("vertices")
                                .iter()
                                .map(|v| Point2::new(num(&v[0]), num(&v[1])))
                                .collect();
                            Zone::new(&vs).expect("zone")
                        })
                        .collect()
                })
                .unwrap_or_default();
            let st = &input["start"];
            let gl = &input["goal"];
            let mut query = Query::new(
                Pose::new(num(&st["x"]), num(&st["y"]), num(&st["theta"])).expect("start"),
                Point2::new(num(&gl["x"]), num(&gl["y"])),
                gl["theta"].as_f64(),
            )
            .expect("query");
            // SPEC §2.5: the default field when the file has none, no field
            // for `"field": null`; the playable area is the field shrunk by
            // the robot's radius and the margin.
            let default =
                serde_json::json!({"x_min": -7.0, "x_max": 7.0, "y_min": -4.5, "y_max": 4.5});
            let field = input.get("field").unwrap_or(&default);
            if !field.is_null() {
                let rect = Rect::new(
                    Point2::new(num(&field["x_min"]), num(&field["y_min"])),
                    Point2::new(num(&field["x_max"]), num(&field["y_max"])),
                )
                .expect("field");
                let margin = field.get("margin").map_or(0.0, num);
                query.area = Some(
                    rect.shrunk(num(&input["robot"]["radius"]) + margin)
                        .expect("area"),
                );
            }
            let settings = PlannerSettings {
                shape: input["planner"]["shape"]
                    .as_str()
                    .map_or(Shape::Polygon, |s| s.parse().expect("shape")),
                sides: input["planner"]["sides"].as_u64().expect("sides") as usize,
                turn_weight: num(&input["planner"]["turn_weight"]),
                robot_radius: num(&input["robot"]["radius"]),
                hysteresis: 0.0,
                prediction: None,
            };
            Case {
                name,
                obstacles,
                zones,
                query,
                settings,
                expected,
            }
        })
        .collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * b.abs().max(1.0)
}

#[test]
fn planners_match_reference_vectors() {
    let mut failures = vec![];
    let cases = cases();
    assert!(
        cases.iter().filter(|c| !c.zones.is_empty()).count() >= 10,
        "zone vectors missing"
    );
    for case in cases {
        for kind in PlannerKind::ALL {
            let mut planner = kind.build(case.settings).expect("settings");
            planner.set_zones(&case.zones);
            let exp = &case.expected[kind.name()];
            let result = planner.plan(&case.obstacles, &case.query);
            if let Some(error) = exp["error"].as_str() {
                let want = if error == "bad_input" {
                    PlanError::GoalOutside
                } else {
                    PlanError::NoPath
                };
                if result.as_ref().err() != Some(&want) {
                    failures.push(format!("{} {kind}: {result:?}, expected {want}", case.name));
                }
                continue;
            }
            let path: Path = result.expect("path");
            let exact = case.settings.shape == Shape::Disc;
            // SPEC §2.6: with exact discs length and turn are compared too
            // (the path is unique up to mirror images).
            let measures = !exact
                || (close(path.length, num(&exp["length"])) && close(path.turn, num(&exp["turn"])));
            let chords: f64 = path.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            let length_ok = if exact {
                path.length >= chords - 1e-9
            } else {
                close(path.length, chords)
            };
            if !close(path.cost, num(&exp["cost"])) || !length_ok || !measures {
                failures.push(format!(
                    "{} {kind}: cost {} length {} turn {} expected {} {} {} (path {:?} arcs {:?})",
                    case.name,
                    path.cost,
                    path.length,
                    path.turn,
                    num(&exp["cost"]),
                    exp["length"],
                    exp["turn"],
                    path.points,
                    path.arcs
                ));
            }
            if kind == PlannerKind::Davg {
                let want: Vec<usize> = exp["active_obstacles"]
                    .as_array()
                    .expect("active")
                    .iter()
                    .map(|v| v.as_u64().expect("index") as usize)
                    .collect();
                if planner.active_obstacles() != Some(&want[..]) {
                    failures.push(format!(
                        "{} davg: active {:?} expected {want:?}",
                        case.name,
                        planner.active_obstacles()
                    ));
                }
                if let Some(zones) = exp.get("active_zones").and_then(Value::as_array) {
                    let want: Vec<usize> = zones
                        .iter()
                        .map(|v| v.as_u64().expect("index") as usize)
                        .collect();
                    if planner.active_zones() != Some(&want[..]) {
                        failures.push(format!(
                            "{} davg: active zones {:?} expected {want:?}",
                            case.name,
                            planner.active_zones()
                        ));
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn brute_force_reference_matches_vectors() {
    let mut failures = vec![];
    for case in cases() {
        if case.settings.shape == Shape::Disc {
            continue;
        }
        let polys: Vec<RegularPolygon> = case
            .obstacles
            .iter()
            .map(|o| {
                RegularPolygon::circumscribing(o, case.settings.robot_radius, case.settings.sides)
                    .expect("polygon")
            })
            .collect();
        for (kind, w) in [("vg", 0.0), ("avg", case.settings.turn_weight)] {
            if case.expected[kind]["error"].is_string() {
                continue;
            }
            let (path, _) =
                reference::plan_with_zones(&polys, &case.zones, &case.query, w).expect("path");
            let want = num(&case.expected[kind]["cost"]);
            if !close(path.cost, want) {
                failures.push(format!(
                    "{} {kind}: {} expected {want}",
                    case.name, path.cost
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
