//! The worst tick in work (issue 12): runs `sidestep sim` matches with a
//! tracker that records, per tick, the solver's iterations and keeps the
//! inputs (estimate, reference, obstacles) of the tick with the most; then
//! solves that tick again `REPEAT` times from the same warm state (a
//! tracker replayed through the same episode up to it) inside
//! `solve_worst`, so that `valgrind --tool=callgrind
//! --toggle-collect='*solve_worst*'` counts its instructions.
//! `worst_tick EPISODES SEED [BACKEND] [REPEAT]`.
use sidestep_geometry::Obstacle;
use sidestep_mpc::{Backend, Form, MpcError, MpcSettings, MpcSolution, Reference, Tracker};
use sidestep_robot::Humanoid;
use sidestep_sim::{MatchFamily, Perception, Stack, random_match_in, run_with_tracker};
use std::sync::{Arc, Mutex};
use std::time::Instant;

type Problem = ([f64; 3], Reference, Vec<Obstacle>);

/// The tracker of the closed loop, recording every tick's inputs and
/// iterations of the current episode.
struct Recording {
    inner: Box<dyn Tracker>,
    log: Arc<Mutex<Vec<(Problem, u32)>>>,
}

impl Tracker for Recording {
    fn form(&self) -> Form {
        self.inner.form()
    }
    fn backend_name(&self) -> &'static str {
        self.inner.backend_name()
    }
    fn settings(&self) -> &MpcSettings {
        self.inner.settings()
    }
    fn forget_warm_start(&mut self) {
        self.inner.forget_warm_start();
    }
    fn solve(
        &mut self,
        x0: &[f64; 3],
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<&MpcSolution, MpcError> {
        let sol = self.inner.solve(x0, reference, obstacles)?;
        let problem = (*x0, reference.clone(), obstacles.to_vec());
        self.log
            .lock()
            .expect("one thread")
            .push((problem, sol.iterations));
        Ok(sol)
    }
}

/// Solves `problem` `repeat` times on a tracker warmed by `before`.
#[inline(never)]
fn solve_worst(t: &mut dyn Tracker, problem: &Problem, repeat: usize) -> (u32, f64, String) {
    let mut it = 0;
    let mut status = String::new();
    let t0 = Instant::now();
    for _ in 0..repeat {
        if let Ok(s) = t.solve(&problem.0, &problem.1, &problem.2) {
            it = s.iterations;
            status = format!("{:?}, J {:.6}, slack {:?}", s.status, s.objective, s.slack);
        }
    }
    (it, t0.elapsed().as_secs_f64() * 1e6 / repeat as f64, status)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let episodes: u64 = args.first().and_then(|a| a.parse().ok()).unwrap_or(200);
    let seed: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(60000);
    let backend: Backend = args
        .get(2)
        .map_or("dense", String::as_str)
        .parse()
        .expect("backend");
    let repeat: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(10);
    let stack = Stack {
        tracker: backend,
        ..Stack::default()
    };
    let robot = Arc::new(Humanoid::new());
    let family = MatchFamily::new(4);
    let mut worst: Option<(u32, u64, usize, Vec<Problem>)> = None;
    let mut all = Vec::new();
    for s in seed..seed + episodes {
        let log = Arc::new(Mutex::new(Vec::new()));
        let tracker = Recording {
            inner: backend
                .build(robot.clone(), stack.mpc.clone())
                .expect("builds"),
            log: log.clone(),
        };
        let scenario = random_match_in(s, &family);
        run_with_tracker(
            &scenario,
            &stack,
            &Perception::default(),
            s,
            robot.as_ref(),
            Box::new(tracker),
            &mut (),
        )
        .expect("runs");
        let log = std::mem::take(&mut *log.lock().expect("one thread"));
        all.extend(log.iter().map(|e| e.1));
        if let Some((k, &(_, it))) = log.iter().enumerate().max_by_key(|(_, e)| e.1) {
            if worst.as_ref().is_none_or(|w| it > w.0) {
                worst = Some((it, s, k, log.into_iter().map(|e| e.0).collect()));
            }
        }
    }
    all.sort_unstable();
    let q = |p: f64| all[((all.len() - 1) as f64 * p) as usize];
    let mean = all.iter().map(|&v| f64::from(v)).sum::<f64>() / all.len() as f64;
    println!(
        "{} ticks of {episodes} episodes from seed {seed} on {backend}: iterations mean {mean:.2} p50 {} p99 {} p99.99 {} max {}",
        all.len(),
        q(0.5),
        q(0.99),
        q(0.9999),
        all[all.len() - 1]
    );
    let Some((it, s, k, ticks)) = worst else {
        return;
    };
    // Replay the episode's ticks up to the worst one on a fresh tracker,
    // then solve the worst tick again from that warm state.
    let mut t = backend.build(robot, stack.mpc.clone()).expect("builds");
    for p in &ticks[..k] {
        let _ = t.solve(&p.0, &p.1, &p.2);
    }
    let (again, us, status) = solve_worst(t.as_mut(), &ticks[k], repeat);
    println!(
        "worst: seed {s} tick {k}, {it} iterations ({again} when solved again after the replay: {status}), {us:.1} µs a solve ({repeat} solves)"
    );
}
