//! Runs one planner cell in a loop, for profilers: `profile_plan N SIDES
//! [field] [zones] [disc]` (`field`: within the default field's playable
//! area, SPEC §2.5; `zones`: the two penalty areas, x beyond ±5.4, |y| ≤ 2,
//! as no-go zones; `corners`: four zones over the corners of F, one node
//! each (`scenes::corner_zones`); `islands`: the same moved 1 m in, four
//! nodes each;
//! `disc`: exact discs, SPEC §2.6, `SIDES` ignored).
//! Prints the total cost (a checksum: a change that keeps the answers keeps
//! it) and the median / p99 of the single calls in microseconds.
use sidestep_geometry::Path;
use sidestep_graph::scenes::{Layout, scene};
use sidestep_graph::{PlannerKind, PlannerSettings, Shape};
use std::time::Instant;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (n, sides) = (
        args.first().copied().unwrap_or(64),
        args.get(1).copied().unwrap_or(16),
    );
    let field = std::env::args().any(|a| a == "field");
    let shape = if std::env::args().any(|a| a == "disc") {
        Shape::Disc
    } else {
        Shape::Polygon
    };
    let area = sidestep_graph::scenes::area();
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
        .map(|(o, q)| {
            let q = if field {
                q.within(area).unwrap_or(q)
            } else {
                q
            };
            (o, q)
        })
        .collect();
    let settings = PlannerSettings {
        shape,
        sides,
        turn_weight: 0.3,
        robot_radius: 0.3,
        hysteresis: 0.0,
        prediction: None,
    };
    let mut p = PlannerKind::Davg.build(settings).expect("settings");
    if std::env::args().any(|a| a == "zones") {
        let area = |x0: f64, x1: f64| {
            let v = [(x0, -2.0), (x1, -2.0), (x1, 2.0), (x0, 2.0)];
            sidestep_geometry::Zone::new(&v.map(|(x, y)| sidestep_geometry::Point2::new(x, y)))
                .expect("zone")
        };
        p.set_zones(&[area(5.4, 7.0), area(-7.0, -5.4)]);
    }
    let corners = std::env::args().any(|a| a == "corners");
    if corners || std::env::args().any(|a| a == "islands") {
        p.set_zones(&sidestep_graph::scenes::corner_zones(if corners {
            0.0
        } else {
            1.0
        }));
    }
    let mut path = Path::default();
    let mut total = 0.0;
    let mut times = Vec::with_capacity(20 * sc.len());
    for _ in 0..20 {
        for (o, q) in &sc {
            let t0 = Instant::now();
            let ok = p.plan_into(o, q, &mut path).is_ok();
            times.push(t0.elapsed().as_secs_f64() * 1e6);
            if ok {
                total += path.cost;
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let (p50, p99) = (times[times.len() / 2], times[times.len() * 99 / 100]);
    println!("{total}\nmedian {p50:.1} µs, p99 {p99:.1} µs");
}
