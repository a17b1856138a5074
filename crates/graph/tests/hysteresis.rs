//! The planners' optional hysteresis (`PlannerSettings::hysteresis`).

#![allow(clippy::unwrap_used)]

use sidestep_geometry::{Obstacle, Point2, Pose};
use sidestep_graph::{PlanError, PlannerKind, PlannerSettings, Query, Shape};

fn query() -> Query {
    Query::new(
        Pose::new(-3.0, 0.0, 0.0).unwrap(),
        Point2::new(3.0, 0.0),
        None,
    )
    .unwrap()
}

/// One disc just off the start–goal line: below it when `dy > 0`.
fn scene(dy: f64) -> Vec<Obstacle> {
    vec![Obstacle::new(Point2::new(0.0, dy), 0.5).unwrap()]
}

/// Which side the first bend is on (+1 above the line).
fn side(p: &sidestep_geometry::Path) -> f64 {
    p.points[1].y.signum()
}

#[test]
fn a_small_advantage_does_not_flip_the_plan_a_large_one_does() {
    for (kind, shape) in PlannerKind::ALL
        .into_iter()
        .flat_map(|k| [(k, Shape::Polygon), (k, Shape::Disc)])
    {
        let settings = PlannerSettings {
            shape,
            sides: 16,
            turn_weight: 0.3,
            robot_radius: 0.3,
            hysteresis: 0.3,
            prediction: None,
        };
        let mut held = kind.build(settings).unwrap();
        let mut plain = kind
            .build(PlannerSettings {
                hysteresis: 0.0,
                ..settings
            })
            .unwrap();
        // The disc slightly above the line: both pass below.
        let first = held.plan(&scene(0.05), &query()).unwrap();
        assert_eq!(side(&first), -1.0, "{kind}");
        assert_eq!(side(&plain.plan(&scene(0.05), &query()).unwrap()), -1.0);
        // Now slightly below: above is shorter by a few centimetres, less
        // than the 0.3 m hysteresis. The plain planner flips, ours holds,
        // and reports the geometric cost of the path it keeps.
        let moved = scene(-0.05);
        let p = plain.plan(&moved, &query()).unwrap();
        let h = held.plan(&moved, &query()).unwrap();
        assert_eq!(side(&p), 1.0, "{kind}");
        assert_eq!(side(&h), -1.0, "{kind}");
        assert!(
            h.cost > p.cost && h.cost < p.cost + 0.3,
            "{kind}: {} vs {}",
            h.cost,
            p.cost
        );
        assert!((h.cost - (h.length + 0.3 * h.turn)).abs() < 1e-9 || kind == PlannerKind::Vg);
        // Far below: the other side wins by more than the hysteresis.
        let far = scene(-0.6);
        assert_eq!(side(&held.plan(&far, &query()).unwrap()), 1.0, "{kind}");
        // Forgetting makes it stateless again.
        held.plan(&scene(0.05), &query()).unwrap();
        held.forget_previous();
        assert_eq!(side(&held.plan(&moved, &query()).unwrap()), 1.0, "{kind}");
    }
}

#[test]
fn negative_or_nan_hysteresis_is_refused_by_name() {
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let settings = PlannerSettings {
            hysteresis: bad,
            ..PlannerSettings::default()
        };
        assert!(matches!(
            settings.validate(),
            Err(PlanError::BadSetting {
                field: "hysteresis",
                ..
            })
        ));
    }
}
