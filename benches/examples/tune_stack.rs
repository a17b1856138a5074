//! Stack settings against the default and eight-opponent families (issue
//! 13's session-8 search: track gain, MPC obstacle slots, margin, a forward
//! speed cap). `tune_stack EPISODES SEED...`; `ONLY=default,gain` keeps the
//! variants whose labels start so. Tune on one seed range, report on another.
use sidestep_sim::{MatchFamily, Stack, Summary, monte_carlo_in};

fn main() {
    let (episodes, seeds) = sidestep_benches::episodes_and_seeds(500, &[1, 1000, 2000]);
    let base = Stack::default();
    let mut variants: Vec<(String, Stack)> = vec![("default".into(), base.clone())];
    for k in [6, 8] {
        let mut s = base.clone();
        s.mpc.max_obstacles = k;
        variants.push((format!("max_obs {k}"), s));
    }
    for g in [0.5, 0.3, 0.2, 0.1] {
        variants.push((
            format!("gain {g}"),
            Stack {
                track_gain: g,
                ..base.clone()
            },
        ));
    }
    for growth in [0.2, 0.3] {
        variants.push((
            format!("growth {growth}"),
            Stack {
                memory_growth: growth,
                ..base.clone()
            },
        ));
    }
    for vmax in [1.2, 1.5] {
        let mut s = base.clone();
        let mut hi = s.mpc.bounds.max().to_vec();
        hi[0] = vmax;
        s.mpc.bounds =
            sidestep_robot::Bounds::new(s.mpc.bounds.min().to_vec(), hi).expect("ordered bounds");
        variants.push((format!("vx <= {vmax}"), s));
    }
    for m in [0.15, 0.2] {
        variants.push((
            format!("margin {m}"),
            Stack {
                margin: m,
                ..base.clone()
            },
        ));
    }
    // `ONLY=default,gain` keeps the variants whose labels start so.
    sidestep_benches::keep_only(&mut variants);
    for (name, family) in [
        ("default", MatchFamily::new(4)),
        ("8 opp.", MatchFamily::new(8)),
    ] {
        for (label, s) in &variants {
            let cols: Vec<String> = seeds
                .iter()
                .map(|&seed| {
                    let perception = sidestep_benches::perception_from_env();
                    let r = monte_carlo_in(s, &perception, episodes, seed, &family, &|| {})
                        .expect("valid");
                    let sum = Summary::of(&r);
                    format!(
                        "{:5.1}% ok {:4.1}% hit {:5.2} s",
                        100.0 * sum.success_rate,
                        100.0 * sum.collision_rate,
                        sum.mean_time
                    )
                })
                .collect();
            println!("{name:<8} {label:<12} | {}", cols.join(" | "));
        }
    }
}
