//! Runs one planner cell in a loop, for profilers: `profile_plan N SIDES`.
use sidestep_geometry::Path;
use sidestep_graph::scenes::{Layout, scene};
use sidestep_graph::{PlannerKind, PlannerSettings};

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (n, sides) = (
        args.first().copied().unwrap_or(64),
        args.get(1).copied().unwrap_or(16),
    );
    let sc: Vec<_> = (0..32)
        .map(|s| {
            scene(
                if n <= 8 {
                    Layout::Paper
                } else {
                    Layout::Random
                },
                n,
                s,
            )
        })
        .collect();
    let settings = PlannerSettings {
        sides,
        turn_weight: 0.3,
        robot_radius: 0.3,
        hysteresis: 0.0,
    };
    let mut p = PlannerKind::Davg.build(settings).expect("settings");
    let mut path = Path::default();
    let mut total = 0.0;
    for _ in 0..20 {
        for (o, q) in &sc {
            if p.plan_into(o, q, &mut path).is_ok() {
                total += path.cost;
            }
        }
    }
    println!("{total}");
}
