//! MCAP logs read back with the same crate: channels, schemas, counts and
//! a sample of values.

#![allow(clippy::unwrap_used)]

use sidestep::log::{McapLog, mcap};
use sidestep::sim::{Opponent, Perception, Recorder, Scenario, Stack, run_episode};
use std::collections::BTreeMap;

#[test]
fn an_episode_reads_back_tick_for_tick() {
    let mut scenario = Scenario::crossing(vec![Opponent::fixed(0.0, 0.1, 0.3)]);
    scenario.zones = vec![
        sidestep::geometry::Zone::new(&[
            sidestep::geometry::Point2::new(5.6, -2.0),
            sidestep::geometry::Point2::new(7.0, -2.0),
            sidestep::geometry::Point2::new(7.0, -1.0),
        ])
        .unwrap(),
    ];
    let stack = Stack::default();
    let mut log = McapLog::new(std::io::Cursor::new(Vec::new()), &scenario).unwrap();
    run_episode(&scenario, &stack, &Perception::perfect(), 1, &mut log).unwrap();
    let bytes = log.finish().unwrap().into_inner();
    // The same episode recorded in memory, to compare values.
    let mut rec = Recorder::new(1);
    run_episode(&scenario, &stack, &Perception::perfect(), 1, &mut rec).unwrap();
    let ticks = rec.t.len();

    let mut per_topic: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        let want = match m.channel.topic.as_str() {
            "/scene" => "foxglove.SceneUpdate",
            "/robot" => "foxglove.PoseInFrame",
            "/metrics" => "sidestep.Metrics",
            other => panic!("unexpected topic {other}"),
        };
        assert_eq!(schema.name, want);
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        per_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push(v);
    }
    for topic in ["/scene", "/robot", "/metrics"] {
        assert_eq!(per_topic[topic].len(), ticks, "{topic}");
    }
    // Poses: the recorded states, heading as a quaternion about z.
    for (k, pose) in per_topic["/robot"].iter().enumerate().step_by(37) {
        let s = rec.states[k];
        let p = &pose["pose"];
        assert!((p["position"]["x"].as_f64().unwrap() - s[0]).abs() < 1e-12);
        assert!((p["position"]["y"].as_f64().unwrap() - s[1]).abs() < 1e-12);
        let (z, w) = (
            p["orientation"]["z"].as_f64().unwrap(),
            p["orientation"]["w"].as_f64().unwrap(),
        );
        assert!((2.0 * z.atan2(w) - s[2]).abs() < 1e-9, "tick {k}");
    }
    // Scenes: field, the zone, the opponent, the plan and the horizon.
    let ids: Vec<&str> = per_topic["/scene"][10]["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["field", "zone0", "opponent0", "plan", "horizon"]);
    let horizon = &per_topic["/scene"][10]["entities"][4]["lines"][0]["points"];
    assert_eq!(horizon.as_array().unwrap().len(), 1 + stack.mpc.horizon);
    // Metrics: the recorded slack and tracking error, tick for tick.
    for (k, m) in per_topic["/metrics"].iter().enumerate() {
        assert_eq!(m["slack"].as_f64().unwrap(), rec.slack[k], "tick {k}");
        assert_eq!(
            m["tracking_error"].as_f64().unwrap(),
            rec.tracking_error[k],
            "tick {k}"
        );
    }
}
