//! Times one MPC backend over closed-loop ticks: `profile_mpc BACKEND N`.
//! The scene is the MPC bench's (`mpc_scene`), or with `HORIZON_SCENE=k`
//! the horizon bench's with `k` obstacles (5 s horizon, 8 rows reserved).
use sidestep_benches::{horizon_scene, horizon_ticks, mpc_scene, mpc_ticks};
use sidestep_mpc::Backend;
use sidestep_robot::Humanoid;
use sidestep_robot::RobotModel;
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let backend: Backend = args
        .first()
        .map_or("clarabel", String::as_str)
        .parse()
        .expect("backend");
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(20);
    let model: Arc<dyn RobotModel> = Arc::new(Humanoid::new());
    let (ticks, s, obstacles) = match std::env::var("HORIZON_SCENE") {
        Ok(k) => {
            let k = k.parse().expect("HORIZON_SCENE: an obstacle count");
            let (s, obstacles, path) = horizon_scene(model.as_ref(), n, k);
            (
                horizon_ticks(&model, &s, &obstacles, &path, 24),
                s,
                obstacles,
            )
        }
        Err(_) => {
            let (s, obstacles, _) = mpc_scene(n);
            (mpc_ticks(n, 24), s, obstacles)
        }
    };
    let mut t = backend.build(model, s).expect("available");
    let mut times = Vec::new();
    let mut j = 0.0;
    let mut iters = 0u64;
    for round in 0..10 {
        for (i, (x, r)) in ticks.iter().enumerate() {
            let t0 = Instant::now();
            // Each round is an episode, its first tick cold and not timed
            // (as in the benches).
            if i == 0 {
                t.forget_warm_start();
            }
            if let Ok(sol) = t.solve(x, r, &obstacles) {
                j += sol.objective;
                iters += u64::from(sol.iterations);
                if std::env::var("PROFILE_TRACE").is_ok() && round < 2 {
                    eprintln!(
                        "{round} {:?} {} {:.1} {:.9}",
                        sol.status,
                        sol.iterations,
                        t0.elapsed().as_secs_f64() * 1e6,
                        sol.objective
                    );
                }
            }
            if round > 0 && i > 0 {
                times.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{backend} N={n}: median {:.1} µs, p99 {:.1} µs (J sum {j:.6}, {:.1} iterations a tick)",
        times[times.len() / 2],
        times[times.len() * 99 / 100],
        iters as f64 / (10 * ticks.len()) as f64
    );
}
