//! Closed forms and invariants of both MPC forms.

#![allow(clippy::unwrap_used)]

use sidestep_geometry::{Obstacle, Path, Point2};
use sidestep_mpc::{
    Backend, Fallback, FirstGuess, Formulation, LinearMpc, MpcSettings, NonlinearMpc, Reference,
    Sampling,
};
use sidestep_robot::{Humanoid, RobotModel, Unicycle};
use sidestep_solvers::{ClarabelQp, Sqp, SqpSettings};
use std::sync::Arc;

#[test]
fn lmpc_one_step_closed_form() {
    // N = 1, x0 = X_r,0 = 0, u_r = (1, 0, 0), dt = 0.25: X_1 − X_r,1 = dt(u − u_r),
    // so u_0 = q c / (q c + r) with c = dt², and J = q c r / (q c + r).
    let robot = Humanoid::new();
    let mut s = MpcSettings::defaults_for(&robot);
    s.horizon = 1;
    let reference = Reference {
        x: vec![[0.0, 0.0, 0.0], [0.25, 0.0, 0.0]],
        u: vec![1.0, 0.0, 0.0],
        input_dim: 3,
    };
    let mut mpc = LinearMpc::<ClarabelQp>::new(Arc::new(robot), s).unwrap();
    let sol = mpc.solve(&[0.0; 3], &reference, &[]).unwrap();
    let (q, c, r) = (10.0, 0.0625, 0.1);
    assert!((sol.u[0] - q * c / (q * c + r)).abs() < 1e-7, "{:?}", sol.u);
    assert!(sol.u[1].abs() < 1e-7 && sol.u[2].abs() < 1e-7);
    assert!(
        (sol.objective - q * c * r / (q * c + r)).abs() < 1e-7,
        "{}",
        sol.objective
    );
}

/// A reference the model follows exactly: rolled out from x0 with inputs u.
fn feasible_reference(
    model: &dyn RobotModel,
    x0: [f64; 3],
    u: &[f64],
    n: usize,
    dt: f64,
) -> Reference {
    let m = model.input_dim();
    let mut x = vec![x0];
    for k in 0..n {
        let next = model.step(&x[k], &u[k * m..(k + 1) * m], dt);
        x.push(next);
    }
    Reference {
        x,
        u: u.to_vec(),
        input_dim: m,
    }
}

#[test]
fn exactly_feasible_reference_is_tracked_at_zero_cost() {
    for (model, u) in [
        (
            Arc::new(Humanoid::new()) as Arc<dyn RobotModel>,
            [0.8, 0.1, 0.3],
        ),
        (Arc::new(Unicycle::new()), [0.8, 0.3, 0.0]),
    ] {
        let m = model.input_dim();
        let n = 8;
        let us: Vec<f64> = (0..n)
            .flat_map(|k| u[..m].iter().map(move |v| v * (1.0 + 0.05 * k as f64)))
            .collect();
        let x0 = [1.0, -0.5, 0.4];
        let reference = feasible_reference(model.as_ref(), x0, &us, n, 0.25);
        let mut s = MpcSettings::defaults_for(model.as_ref());
        s.horizon = n;
        s.r = vec![0.0; m];
        for backend in [Backend::CLARABEL, Backend::SQP] {
            let model = if m == 3 {
                Arc::new(Humanoid::new()) as Arc<dyn RobotModel>
            } else {
                Arc::new(Unicycle::new())
            };
            let mut t = backend.build(model, s.clone()).unwrap();
            let sol = t.solve(&x0, &reference, &[]).unwrap();
            assert!(sol.status.is_success());
            assert!(sol.objective < 1e-9, "{backend}: J = {}", sol.objective);
            let du = sol
                .u
                .iter()
                .zip(&us)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            assert!(du < 1e-4, "{backend}: du = {du}");
        }
    }
}

#[test]
fn reference_through_an_obstacle_is_pushed_out() {
    let robot = Humanoid::new();
    let s = MpcSettings::defaults_for(&robot);
    let path = Path::from_points(
        [Point2::new(0.0, 0.0), Point2::new(6.0, 0.0)],
        0.0,
        None,
        0.0,
    );
    let reference = Reference::along_path(&path, None, 0.0, &s.sampling(1.0, 3));
    let obstacles = [Obstacle::new(Point2::new(1.5, 0.05), 0.3).unwrap()];
    let rr = 0.3 + robot.radius();
    for backend in [Backend::CLARABEL, Backend::SQP, Backend::PANOC] {
        let mut t = backend.build(Arc::new(Humanoid::new()), s.clone()).unwrap();
        let sol = t
            .solve(&[0.0, 0.0, 0.0], &reference, &obstacles)
            .unwrap()
            .clone();
        assert!(sol.status.is_success(), "{backend}");
        let delta = sol.slack[0];
        for (k, p) in sol.x.iter().enumerate() {
            let d = ((p[0] - 1.5).powi(2) + (p[1] - 0.05).powi(2)).sqrt();
            // LMPC: δ in m; NMPC: δ in m² (|p − c|² + δ ≥ R²). PANOC is
            // built at tolerance 1e-5: its constraints hold to that.
            let tol = if backend == Backend::PANOC {
                1e-4
            } else {
                1e-6
            };
            let ok = if backend == Backend::CLARABEL {
                d >= rr - delta - tol
            } else {
                d * d >= rr * rr - delta - tol
            };
            assert!(ok, "{backend} step {k}: distance {d}, slack {delta}");
        }
        // The prediction left the straight line, and the slack is paid for in J.
        assert!(
            sol.x.iter().any(|p| p[1].abs() > 0.2),
            "{backend}: {:?}",
            sol.x
        );
        assert!(sol.objective >= s.rho * delta * delta);
    }
}

#[test]
fn nmpc_states_satisfy_the_dynamics() {
    let robot = Unicycle::new();
    let s = MpcSettings::defaults_for(&robot);
    let path = Path::from_points(
        [Point2::new(0.0, 0.0), Point2::new(2.0, 2.0)],
        0.0,
        None,
        0.0,
    );
    let reference = Reference::along_path(&path, None, 0.0, &s.sampling(1.0, 2));
    let obstacles = [Obstacle::new(Point2::new(1.0, 1.1), 0.2).unwrap()];
    let sqp = Sqp::<ClarabelQp>::new(SqpSettings::default()).unwrap();
    let mut mpc = NonlinearMpc::new(
        Arc::new(Unicycle::new()),
        s,
        sqp,
        Formulation::Sparse,
        FirstGuess::WarmStart,
    )
    .unwrap();
    let sol = mpc.solve(&[0.0, 0.0, 0.3], &reference, &obstacles).unwrap();
    let mut x = [0.0, 0.0, 0.3];
    for (k, p) in sol.x.iter().enumerate() {
        let next = robot.step(&x, &sol.u[2 * k..2 * k + 2], 0.25);
        for i in 0..3 {
            assert!((next[i] - p[i]).abs() < 1e-9);
        }
        x = next;
    }
}

#[cfg(feature = "osqp")]
#[test]
fn clarabel_and_osqp_agree_on_lmpc() {
    use sidestep_solvers::OsqpQp;
    let robot = Humanoid::new();
    let s = MpcSettings::defaults_for(&robot);
    let path = Path::from_points(
        [
            Point2::new(0.0, 0.0),
            Point2::new(3.0, 1.0),
            Point2::new(6.0, 0.0),
        ],
        0.0,
        None,
        0.0,
    );
    let reference = Reference::along_path(&path, None, 0.0, &s.sampling(1.0, 3));
    let obstacles = [
        Obstacle::new(Point2::new(1.5, 0.6), 0.3).unwrap(),
        Obstacle::new(Point2::new(2.5, 0.7), 0.2).unwrap(),
    ];
    let mut a = LinearMpc::<ClarabelQp>::new(Arc::new(Humanoid::new()), s.clone()).unwrap();
    let mut b = LinearMpc::<OsqpQp>::new(Arc::new(Humanoid::new()), s).unwrap();
    let sa = a
        .solve(&[0.1, -0.1, 0.2], &reference, &obstacles)
        .unwrap()
        .clone();
    let sb = b
        .solve(&[0.1, -0.1, 0.2], &reference, &obstacles)
        .unwrap()
        .clone();
    assert!(
        (sa.objective - sb.objective).abs() < 1e-6,
        "{} vs {}",
        sa.objective,
        sb.objective
    );
    for (p, q) in sa.x.iter().zip(&sb.x) {
        for i in 0..3 {
            assert!((p[i] - q[i]).abs() < 1e-6, "{p:?} vs {q:?}");
        }
    }
}

#[test]
fn fallback_replays_then_stops() {
    let bounds = Humanoid::new().default_bounds();
    let mut fb = Fallback::new(&bounds, 0.25);
    assert_eq!(fb.input(0.0), &[0.0, 0.0, 0.0]);
    fb.remember(&[1.0, 0.1, 0.0, 0.5, 0.0, 0.0], 3);
    assert_eq!(fb.input(0.1), &[1.0, 0.1, 0.0]);
    assert_eq!(fb.input(0.25), &[0.5, 0.0, 0.0]);
    assert_eq!(fb.input(0.5), &[0.0, 0.0, 0.0]);
    assert_eq!(fb.input(f64::NAN), &[0.0, 0.0, 0.0]);
    assert_eq!(fb.count(), 5);
}

#[test]
fn moving_obstacles_are_predicted_at_constant_velocity() {
    // An opponent crossing the path: static, it would be 1 m off the line at
    // its closest; moving at −1 m/s in y it sits on the line at t = 1.0 s
    // (k = 4), where the robot will be. The prediction must avoid c(k) = c + v·k·dt.
    let robot = Humanoid::new();
    let s = MpcSettings::defaults_for(&robot);
    let path = Path::from_points(
        [Point2::new(0.0, 0.0), Point2::new(6.0, 0.0)],
        0.0,
        None,
        0.0,
    );
    let reference = Reference::along_path(&path, None, 0.0, &s.sampling(1.0, 3));
    let crossing = Obstacle::new(Point2::new(1.0, 1.0), 0.2)
        .unwrap()
        .with_velocity(sidestep_geometry::Vector2::new(0.0, -1.0))
        .unwrap();
    let rr = 0.2 + robot.radius();
    let mut t = Backend::CLARABEL
        .build(Arc::new(Humanoid::new()), s.clone())
        .unwrap();
    let sol = t.solve(&[0.0, 0.0, 0.0], &reference, &[crossing]).unwrap();
    assert!(sol.status.is_success());
    let delta = sol.slack[0];
    let mut closest = f64::INFINITY;
    for (k, p) in sol.x.iter().enumerate() {
        let c = crossing.center_at((k + 1) as f64 * s.dt);
        let d = ((p[0] - c.x).powi(2) + (p[1] - c.y).powi(2)).sqrt();
        assert!(
            d >= rr - delta - 1e-6,
            "step {}: {d} < {rr} − {delta}",
            k + 1
        );
        closest = closest.min(d);
    }
    // Without prediction the robot would drive straight through c(4) = (1, 0).
    assert!(closest < 1.0, "the obstacle was never near: {closest}");
    assert!(
        sol.x.iter().any(|p| p[1].abs() > 0.05 || p[0] < 0.9),
        "{:?}",
        sol.x
    );
}

#[test]
fn public_types_are_send() {
    fn send<T: Send>() {}
    send::<LinearMpc<ClarabelQp>>();
    send::<NonlinearMpc<Sqp<ClarabelQp>>>();
    send::<NonlinearMpc<sidestep_solvers::Panoc>>();
    send::<Box<dyn sidestep_mpc::Tracker>>();
    send::<Fallback>();
    send::<sidestep_mpc::MpcSolution>();
}

/// The condensed real-time iteration from the shifted last solution
/// (`FirstGuess::WarmStart`; the `sqp-rti-dense` preset starts from the
/// LMPC's instead): the warm start's semantics.
fn warm_rti(robot: Arc<dyn RobotModel>, settings: MpcSettings) -> Box<dyn sidestep_mpc::Tracker> {
    Box::new(
        NonlinearMpc::new(
            robot,
            settings,
            Sqp::<sidestep_solvers::DenseQp>::new(sidestep_mpc::SQP_RTI).unwrap(),
            sidestep_mpc::Formulation::Condensed,
            sidestep_mpc::FirstGuess::WarmStart,
        )
        .unwrap(),
    )
}

/// `WarmStart::Keep`: real-time iterations repeated on one tick are the SQP
/// without a line search, so they settle on a KKT point (here one at least
/// as good as the full SQP's, which stops at J 8.1709 while the repeated
/// iterations reach 8.1546), while with the loop's `Shift` each iteration
/// starts from a guess one step ahead and the same repetition wanders
/// (8.3–9.9 over 300 iterations). Re-solving one LMPC tick with `Keep`
/// gives the same optimum again.
#[test]
fn a_kept_warm_start_converges_on_one_tick() {
    use sidestep_mpc::WarmStart;
    let robot = Arc::new(Humanoid::new());
    let obstacles = [Obstacle::new(Point2::new(2.0, 0.1), 0.3).unwrap()];
    let keep = MpcSettings {
        warm_start: WarmStart::Keep,
        ..MpcSettings::defaults_for(robot.as_ref())
    };
    let reference = straight_reference(5.0, &keep, 3);
    let x0 = [0.0, 0.0, 0.0];
    let full = Backend::SQP_DENSE
        .build(robot.clone(), keep.clone())
        .unwrap()
        .solve(&x0, &reference, &obstacles)
        .unwrap()
        .objective;
    // The last 50 of 300 repeated real-time iterations.
    let repeat = |settings: MpcSettings| {
        let mut rti = warm_rti(robot.clone(), settings);
        (0..300)
            .map(|_| rti.solve(&x0, &reference, &obstacles).unwrap().objective)
            .skip(250)
            .collect::<Vec<f64>>()
    };
    let spread = |j: &[f64]| {
        let (lo, hi) = j
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        hi - lo
    };
    let kept = repeat(keep.clone());
    assert!(spread(&kept) < 1e-10 * full, "{kept:?}");
    assert!(kept[49] <= full + 1e-9, "{} vs {full}", kept[49]);
    let shifted = repeat(MpcSettings {
        warm_start: WarmStart::Shift,
        ..keep.clone()
    });
    assert!(spread(&shifted) > 1e-2 * full, "{shifted:?}");

    let mut lmpc = Backend::DENSE.build(robot.clone(), keep).unwrap();
    let first = lmpc.solve(&x0, &reference, &obstacles).unwrap().clone();
    let again = lmpc.solve(&x0, &reference, &obstacles).unwrap().clone();
    assert!((again.objective - first.objective).abs() <= 1e-9 * first.objective);
    assert!(again.iterations <= first.iterations);
}

/// The solution's inputs per step match its flat vector and its states.
#[test]
fn solution_inputs_come_per_step() {
    let robot = Arc::new(Unicycle::new());
    let s = MpcSettings::defaults_for(robot.as_ref());
    let reference = straight_reference(3.0, &s, 2);
    let mut t = Backend::DENSE.build(robot, s).unwrap();
    let sol = t.solve(&[0.0, 0.0, 0.0], &reference, &[]).unwrap();
    assert_eq!(sol.input_dim(), 2);
    assert_eq!(sol.inputs().len(), sol.x.len());
    for (k, u) in sol.inputs().enumerate() {
        assert_eq!(u, &sol.u[2 * k..2 * k + 2]);
        assert_eq!(u, sol.u_at(k));
    }
}

/// A backend's limits replace its preset's: one outer iteration is a
/// `MaxIterations` status with the iterate (data, not an error), and an
/// out-of-range tolerance is refused when the tracker is built.
#[test]
fn backend_limits_are_statuses_and_validated() {
    let robot = Arc::new(Humanoid::new());
    let s = MpcSettings::defaults_for(robot.as_ref());
    let reference = straight_reference(5.0, &s, 3);
    let obstacles = [Obstacle::new(Point2::new(2.0, 0.1), 0.3).unwrap()];
    let one = Backend::SQP.with_limits(None, Some(1), None);
    assert_eq!(one.name(), "sqp");
    let mut one = one.build(robot.clone(), s.clone()).unwrap();
    let sol = one.solve(&[0.0, 0.0, 0.0], &reference, &obstacles).unwrap();
    assert_eq!(sol.status, sidestep_solvers::SolveStatus::MaxIterations);
    assert_eq!(sol.x.len(), s.horizon);
    let bad = Backend::DENSE.with_limits(Some(0.0), None, None);
    assert!(matches!(
        bad.build(robot, s),
        Err(sidestep_mpc::MpcError::Solver(
            sidestep_solvers::SolverError::Setting("eps_abs")
        ))
    ));
}

/// The reference along the straight path from the origin to `(to, 0)` at
/// 1 m/s, sampled as `s` says, for `input_dim` inputs.
fn straight_reference(to: f64, s: &MpcSettings, input_dim: usize) -> Reference {
    let path = Path::from_points(
        [Point2::new(0.0, 0.0), Point2::new(to, 0.0)],
        0.0,
        None,
        0.0,
    );
    let sampling = Sampling {
        v_nom: 1.0,
        dt: s.dt,
        horizon: s.horizon,
        input_dim,
    };
    Reference::along_path(&path, None, 0.0, &sampling)
}

/// SPEC §3 along arcs: both forms track a curved path in closed loop. The
/// path runs 2 m east, half a circle of radius 1.0 counter-clockwise round
/// an obstacle whose inflated radius is 0.9, and 2 m west; the robot
/// starts on it, and every tick applies the first input through the model.
/// It stays within 1.5 cm of the path (7 mm measured), 2 cm of the arc's
/// radius, and ends within 3 cm of the goal (the input penalty makes it
/// lag, SPEC §5).
#[test]
fn both_forms_track_a_path_with_an_arc() {
    let robot = Humanoid::new();
    let s = MpcSettings {
        dt: 0.1,
        horizon: 20,
        ..MpcSettings::defaults_for(&robot)
    };
    let pts = [
        Point2::new(-2.0, -1.0),
        Point2::new(0.0, -1.0),
        Point2::new(0.0, 1.0),
        Point2::new(-2.0, 1.0),
    ];
    let arc = sidestep_geometry::PathArc {
        from: 1,
        center: Point2::origin(),
        radius: 1.0,
        ccw: true,
    };
    let mut path = Path::default();
    path.set_pieces(&pts, &[arc], 0.0, None, 0.0);
    assert!((path.length - (4.0 + std::f64::consts::PI)).abs() < 1e-12);
    let obstacles = [Obstacle::new(Point2::origin(), 0.9 - robot.radius()).unwrap()];
    let samples = path.sample(0.005);
    for backend in [Backend::DENSE, Backend::SQP_RTI_DENSE] {
        let mut t = backend.build(Arc::new(Humanoid::new()), s.clone()).unwrap();
        let mut x = [-2.0, -1.0, 0.0];
        let mut reference = Reference::default();
        let (mut worst, mut closest) = (0.0f64, f64::INFINITY);
        for tick in 0..90 {
            let elapsed = tick as f64 * s.dt;
            reference.fill_along_path(&path, None, x[2], &s.sampling(0.8, 3), elapsed);
            let sol = t.solve(&x, &reference, &obstacles).unwrap();
            assert!(sol.status.is_success(), "{backend} tick {tick}");
            let u = sol.u_at(0).to_vec();
            x = robot.step(&x, &u, s.dt);
            let p = Point2::new(x[0], x[1]);
            let off = samples
                .iter()
                .map(|q| (q - p).norm())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(off);
            closest = closest.min(p.coords.norm());
        }
        assert!(worst < 0.015, "{backend}: {worst} m off the path");
        assert!(closest > 0.98, "{backend}: {closest} m from the centre");
        let end = (Point2::new(x[0], x[1]) - pts[3]).norm();
        assert!(end < 0.03, "{backend}: {end} m from the goal");
    }
}

/// A 50 Hz loop (tick 0.02 s, dt 0.25 s) past an obstacle: each tick the
/// robot applies the first input for the tick and the reference runs on
/// with the clock. `WarmStart::Advance(tick)` starts the real-time
/// iteration where the last solution says the robot now is; `Shift` starts
/// it 12.5 ticks ahead. Measured: the RTI's J exceeds the converged SQP's
/// by 3.1 % on average with `Advance(0.02)`, 4.5 % with `Keep`, 24.7 % with
/// `Shift`, with 536 / 505 / 1164 QP iterations over the 150 ticks. The
/// LMPC's optimum does not depend on the guess. `Advance(dt)` is `Shift`
/// and `Advance(0)` is `Keep`, bit for bit.
#[test]
fn the_warm_start_advances_with_the_loop() {
    use sidestep_mpc::WarmStart;
    let robot = Arc::new(Humanoid::new());
    let obstacles = [Obstacle::new(Point2::new(2.0, 0.1), 0.3).unwrap()];
    let base = MpcSettings::defaults_for(robot.as_ref());
    let path = Path::from_points(
        [Point2::new(0.0, 0.0), Point2::new(5.0, 0.0)],
        0.0,
        None,
        0.0,
    );
    let sampling = base.sampling(1.0, 3);
    // (mean relative J excess of `backend` over the converged SQP, its
    // iterations, its objectives), 150 ticks.
    let run = |backend: Option<Backend>, warm: WarmStart| {
        let s = MpcSettings {
            warm_start: warm,
            ..base.clone()
        };
        let mut tracker = match backend {
            Some(b) => b.build(robot.clone(), s.clone()).unwrap(),
            None => warm_rti(robot.clone(), s.clone()),
        };
        let mut full = Backend::SQP_DENSE.build(robot.clone(), s).unwrap();
        let (mut x, mut reference) = ([0.0, 0.0, 0.0], Reference::default());
        let (mut excess, mut iterations, mut objectives) = (0.0, 0, Vec::new());
        for tick in 0..150 {
            reference.fill_along_path(&path, None, x[2], &sampling, 0.02 * f64::from(tick));
            let sol = tracker.solve(&x, &reference, &obstacles).unwrap().clone();
            let best = full.solve(&x, &reference, &obstacles).unwrap().objective;
            excess += (sol.objective - best) / best / 150.0;
            iterations += sol.iterations;
            objectives.push(sol.objective);
            x = robot.step(&x, &sol.u[..3], 0.02);
        }
        (excess, iterations, objectives)
    };
    let rti = None;
    let (advanced, it_advanced, j_advanced) = run(rti, WarmStart::Advance(0.02));
    let (shifted, it_shifted, j_shifted) = run(rti, WarmStart::Shift);
    let (kept, _, j_kept) = run(rti, WarmStart::Keep);
    assert!(
        advanced < 0.04 && kept > advanced && shifted > 0.2,
        "{advanced} {kept} {shifted}"
    );
    assert!(2 * it_advanced < it_shifted, "{it_advanced} {it_shifted}");
    assert_eq!(run(rti, WarmStart::Advance(base.dt)).2, j_shifted);
    assert_eq!(run(rti, WarmStart::Advance(0.0)).2, j_kept);
    assert_ne!(j_advanced, j_kept);
    let lmpc = |warm| run(Some(Backend::DENSE), warm).2;
    // The preset starts each tick from the LMPC, whose optimum does not
    // depend on the guess: the warm start leaves its answers alone (to the
    // last digits of the LMPC's solve).
    let preset = |warm| run(Some(Backend::SQP_RTI_DENSE), warm).2;
    for (a, b) in preset(WarmStart::Advance(0.02))
        .iter()
        .zip(preset(WarmStart::Off))
    {
        assert!((a - b).abs() <= 1e-9 * b, "{a} {b}");
    }
    for (a, b) in lmpc(WarmStart::Advance(0.02))
        .iter()
        .zip(lmpc(WarmStart::Off))
    {
        assert!((a - b).abs() <= 1e-9 * b, "{a} {b}");
    }
}

/// A bad `Advance` is named.
#[test]
fn a_negative_advance_is_refused() {
    use sidestep_mpc::{MpcError, WarmStart};
    let robot = Humanoid::new();
    for t in [-0.01, f64::NAN, f64::INFINITY] {
        let s = MpcSettings {
            warm_start: WarmStart::Advance(t),
            ..MpcSettings::defaults_for(&robot)
        };
        assert!(
            matches!(s.validate(&robot), Err(MpcError::BadSetting { ref field, .. }) if field == "warm_start"),
            "{t}"
        );
    }
}

/// The real-time iteration's budget (`SQP_RTI_DENSE`): a step whose QP
/// runs out answers with the seeding LMPC's inputs and `MaxIterations` (a
/// usable iterate); an LMPC that runs out too leaves the step to start from
/// the reference's inputs. The reported work never exceeds the two QPs'
/// budgets.
#[test]
fn an_exhausted_budget_answers_with_the_lmpc_or_the_reference() {
    use sidestep_mpc::{
        Backend, CondensedLinearMpc, FirstGuess, Formulation, RTI_QP_BUDGET, SQP_RTI_DENSE,
    };
    use sidestep_solvers::{DenseQp, QpSettings, SolveStatus};
    let robot: Arc<dyn RobotModel> = Arc::new(Humanoid::new());
    let s = MpcSettings::defaults_for(robot.as_ref());
    let obstacles = [Obstacle::new(Point2::new(1.5, 0.05), 0.3).unwrap()];
    let reference = straight_reference(4.0, &s, 3);
    let x0 = [0.0, 0.0, 0.0];
    // The preset within its budget: solved, at most two QPs' worth.
    let mut preset = Backend::SQP_RTI_DENSE
        .build(robot.clone(), s.clone())
        .unwrap();
    let sol = preset.solve(&x0, &reference, &obstacles).unwrap();
    assert_eq!(sol.status, SolveStatus::Solved);
    assert!(sol.iterations <= 2 * RTI_QP_BUDGET && sol.iterations > 1);
    let lmpc = CondensedLinearMpc::<DenseQp>::new(robot.clone(), s.clone())
        .unwrap()
        .solve(&x0, &reference, &obstacles)
        .unwrap()
        .clone();
    // The step's QP gets one iteration, the LMPC its usual budget.
    let starved = |seed: u32| {
        let mut settings = SQP_RTI_DENSE;
        settings.qp.max_iter = 1;
        NonlinearMpc::new(
            robot.clone(),
            s.clone(),
            Sqp::<DenseQp>::new(settings).unwrap(),
            Formulation::Condensed,
            FirstGuess::Lmpc,
        )
        .unwrap()
        .with_seed_qp(QpSettings {
            max_iter: seed,
            ..settings.qp
        })
        .unwrap()
    };
    let mut t = starved(RTI_QP_BUDGET);
    let sol = t.solve(&x0, &reference, &obstacles).unwrap();
    assert_eq!(sol.status, SolveStatus::MaxIterations);
    for (a, b) in sol.u.iter().zip(&lmpc.u) {
        assert!((a - b).abs() < 1e-12, "the LMPC's inputs: {a} {b}");
    }
    // Both starved: the reference's inputs, within the bounds.
    let mut t = starved(1);
    let sol = t.solve(&x0, &reference, &obstacles).unwrap();
    assert_eq!(sol.status, SolveStatus::MaxIterations);
    assert!(sol.iterations <= 2);
    for (a, b) in sol.u.iter().zip(&reference.u) {
        assert!((a - b).abs() < 1e-12, "the reference's inputs: {a} {b}");
    }
}

#[test]
fn the_lmpc_qp_as_data_is_the_qp_it_solves() {
    // The exported QP, solved by Clarabel set up afresh on it, gives the
    // LMPC's own inputs (and the LMPC's J is the QP's objective plus the
    // constant ‖X_r‖²_Q dropped from it).
    use sidestep_solvers::{QpSettings, QpSolver};
    let robot = Arc::new(Humanoid::new());
    let mut s = MpcSettings::defaults_for(robot.as_ref());
    s.horizon = 8;
    let path = Path::from_points(
        [Point2::new(0.0, 0.0), Point2::new(4.0, 0.0)],
        0.0,
        None,
        0.0,
    );
    let reference = Reference::along_path(&path, None, 0.0, &s.sampling(1.0, 3));
    let obstacles = [Obstacle::new(Point2::new(1.2, 0.05), 0.3).unwrap()];
    let mut mpc = LinearMpc::<ClarabelQp>::new(robot, s.clone()).unwrap();
    let qp = mpc.qp_problem(&[0.0; 3], &reference, &obstacles).unwrap();
    assert_eq!((qp.n(), qp.m()), (8 * 3 + 8 * 3 + s.slots(), mpc_rows(&s)));
    let sol = mpc
        .solve(&[0.0; 3], &reference, &obstacles)
        .unwrap()
        .clone();
    let mut direct = ClarabelQp::setup(&qp, &QpSettings::default()).unwrap();
    let d = direct.solve().unwrap();
    assert!(d.status.is_success());
    let u0 = &d.x[8 * 3..8 * 3 + 3];
    for (a, b) in u0.iter().zip(sol.u_at(0)) {
        assert!((a - b).abs() < 1e-6, "{u0:?} against {:?}", sol.u_at(0));
    }
    // The obstacle pushes the path off the line: the QP is not the free one.
    let off = sol.x.iter().map(|x| x[1].abs()).fold(0.0, f64::max);
    assert!(off > 0.05, "{off} {:?}", sol.slack);
}

/// Rows of the sparse LMPC: dynamics, input bounds, slacks, then one per
/// slot and step.
fn mpc_rows(s: &MpcSettings) -> usize {
    3 * s.horizon + 3 * s.horizon + s.slots() + s.slots() * s.horizon
}
