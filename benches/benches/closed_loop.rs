//! One full tick of the stack as the simulator runs it: DAVG re-plan from the
//! perceived obstacles, the SPEC §3 reference, and the solve (LMPC on the
//! dense solver or Clarabel, SQP-RTI on the condensed or the sparse form), at
//! states along a recorded match.

use criterion::{Criterion, criterion_group, criterion_main};
use sidestep_geometry::{Obstacle, Path, Point2, Pose};
use sidestep_graph::{PlannerKind, PlannerSettings, Query};
use sidestep_mpc::{Backend, MpcSettings, Reference, Sampling};
use sidestep_robot::{Humanoid, RobotModel};
use sidestep_sim::{Perception, Recorder, Stack, random_match, run_episode};
use std::hint::black_box;
use std::sync::Arc;

fn tick(c: &mut Criterion) {
    // States and opponents along one recorded random match.
    let scenario = random_match(3, 4);
    let mut rec = Recorder::new(0);
    let _ = run_episode(
        &scenario,
        &Stack::default(),
        &Perception::perfect(),
        3,
        &mut rec,
    );
    let frames: Vec<([f64; 3], Vec<Obstacle>)> = rec
        .states
        .iter()
        .zip(&rec.opponents)
        .step_by(10)
        .map(|(x, ops)| {
            let obs = ops
                .iter()
                .flatten()
                .filter_map(|(p, r)| Obstacle::new(*p, r + 0.1).ok())
                .collect();
            (*x, obs)
        })
        .collect();
    let robot = Humanoid::new();
    let settings = PlannerSettings {
        turn_weight: 0.3,
        robot_radius: robot.radius(),
        ..PlannerSettings::default()
    };
    for backend in [
        Backend::DENSE,
        Backend::CLARABEL,
        Backend::SQP_RTI_DENSE,
        Backend::SQP_RTI,
    ] {
        let mut planner = PlannerKind::Davg.build(settings).expect("valid");
        let mut tracker = backend
            .build(Arc::new(Humanoid::new()), MpcSettings::defaults_for(&robot))
            .expect("valid");
        let mut path = Path::default();
        let mut reference = Reference::default();
        let mut i = 0;
        c.bench_function(&format!("closed_loop/davg+{backend}"), |b| {
            b.iter(|| {
                i = (i + 1) % frames.len();
                let (x, obs) = &frames[i];
                let start = Pose {
                    position: Point2::new(x[0], x[1]),
                    theta: sidestep_geometry::wrap_angle(x[2]),
                };
                if let Ok(q) = Query::new(start, scenario.goal, None) {
                    if planner.plan_into(obs, &q, &mut path).is_err() {
                        path.set_points([start.position, scenario.goal], start.theta, None, 0.0);
                    }
                }
                reference.fill_along_path(
                    &path,
                    None,
                    x[2],
                    &Sampling {
                        v_nom: 1.0,
                        dt: 0.25,
                        horizon: 10,
                        input_dim: 3,
                    },
                    0.0,
                );
                black_box(tracker.solve(x, &reference, obs).ok().map(|s| s.objective));
            });
        });
    }
}

criterion_group!(benches, tick);
criterion_main!(benches);
