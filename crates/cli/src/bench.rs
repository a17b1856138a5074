//! `sidestep bench`: the MPC backends and the planners on test sets,
//! written as a report folder ([`sidestep::bench`]).

use crate::CliError;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::Path;

/// The arguments of `sidestep bench`.
pub struct BenchArgs<'a> {
    pub quick: bool,
    pub out: &'a Path,
    pub backends: Option<&'a str>,
    pub planners: Option<&'a str>,
    pub horizons: Option<&'a str>,
    pub vectors: Option<&'a Path>,
}

fn list(s: Option<&str>) -> Option<Vec<String>> {
    s.map(|s| {
        s.split(',')
            .map(str::trim)
            .filter(|t| !t.is_empty())
            .map(String::from)
            .collect()
    })
}

pub fn run(a: &BenchArgs<'_>) -> Result<(), CliError> {
    let horizons = match list(a.horizons) {
        None => None,
        Some(hs) => Some(
            hs.iter()
                .enumerate()
                .map(|(i, h)| {
                    h.parse::<usize>().map_err(|_| {
                        CliError::input(format!("--horizons[{i}]: {h:?} is not a number of steps"))
                    })
                })
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let mut spec = json!({ "quick": a.quick });
    if let Some(b) = list(a.backends) {
        spec["backends"] = json!(b);
    }
    if let Some(p) = list(a.planners) {
        spec["planners"] = json!(p);
    }
    if let Some(h) = horizons {
        spec["horizons"] = json!(h);
    }
    if let Some(v) = a.vectors {
        spec["vectors"] = json!(v.display().to_string());
    }
    let spec = sidestep::bench::BenchSpec::from_value(spec)
        .map_err(|e| CliError::input(format!("--{e}")))?;
    let bar = ProgressBar::new(1);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>9} [{bar:30}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let mut results =
        sidestep::bench::run(&spec, Some(sidestep_test_support::allocations), &mut |p| {
            bar.set_prefix(p.stage.to_owned());
            bar.set_length(p.total);
            bar.set_position(p.done);
        })?;
    bar.finish_and_clear();
    results.command = std::iter::once("sidestep".to_owned())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let files = sidestep::bench::report::write(&results, a.out)
        .map_err(|e| CliError::input(format!("--out {}: {e}", a.out.display())))?;
    println!(
        "{} MPC solves, {} plans in {:.0} s; wrote {} files to {}",
        results.mpc.len(),
        results.planners.len(),
        results.seconds,
        files.len(),
        a.out.display()
    );
    for f in &results.fair {
        println!(
            "fair: {} at N = {}: ours / {} = {:.2}",
            f.backend, f.horizon, f.reference, f.ratio
        );
    }
    Ok(())
}
