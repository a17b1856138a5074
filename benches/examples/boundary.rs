//! The Rust side of the Python boundary bench (`crates/python/bench/boundary.py`):
//! `boundary plan SCENARIO` or `boundary mpc PROBLEM` prints the median, over
//! 30 batches of 1000 calls, of the mean time of one warm call in ns —
//! the same calls, in the same order, as the Python side makes.
use sidestep::files::{MpcProblem, Scenario, read};
use sidestep::geometry::Path;
use std::time::Instant;

fn median_batch(mut call: impl FnMut()) -> f64 {
    for _ in 0..1000 {
        call();
    }
    let mut means: Vec<f64> = (0..30)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..1000 {
                call();
            }
            t0.elapsed().as_nanos() as f64 / 1000.0
        })
        .collect();
    means.sort_by(f64::total_cmp);
    means[means.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (what, file) = match args.as_slice() {
        [w, f] => (w.as_str(), std::path::Path::new(f)),
        _ => return Err("usage: boundary plan|mpc FILE".into()),
    };
    let text = read(file)?;
    let ns = match what {
        "plan" => {
            let sc = Scenario::from_json(&text)?;
            let mut planner = sc.planner.build(sc.settings)?;
            let mut path = Path::default();
            median_batch(|| {
                let _ = planner.plan_into(&sc.obstacles, &sc.query, &mut path);
            })
        }
        _ => {
            let p = MpcProblem::from_json(&text)?;
            let mut tracker = p.tracker(None)?;
            median_batch(|| {
                let _ = tracker.solve(&p.x0, &p.reference, &p.obstacles);
            })
        }
    };
    println!("{ns:.1}");
    Ok(())
}
