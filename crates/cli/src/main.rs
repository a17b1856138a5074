//! `sidestep`: the command line of the sidestep planner and tracker (SPEC §6).
//!
//! Exit codes: 0 success, 2 bad input or usage, 3 no path, 4 solver failure.
#![deny(missing_docs)]

mod bench;
mod demo;
mod mpc;
mod plan;
#[cfg(feature = "ros2")]
mod ros2;
mod sim;
mod svg;
mod view;
mod web;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// A failure with its exit code and one-line message.
#[derive(Debug)]
pub struct CliError {
    /// Process exit code (SPEC §6).
    pub code: u8,
    /// One line for stderr.
    pub message: String,
}

impl From<sidestep::files::InputError> for CliError {
    fn from(e: sidestep::files::InputError) -> Self {
        Self::input(e.to_string())
    }
}

impl CliError {
    /// Bad input: exit code 2.
    pub fn input(message: impl Into<String>) -> Self {
        Self {
            code: 2,
            message: message.into(),
        }
    }
}

#[derive(Parser)]
#[command(
    name = "sidestep",
    version,
    about = "Real-time path planning and cf-MPC tracking among moving opponents"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan a path for a scenario file (SPEC §6) and print it.
    Plan {
        /// Scenario JSON file.
        file: PathBuf,
        /// Planner, overriding the file's `planner.kind`.
        #[arg(long)]
        planner: Option<String>,
        /// Print one JSON object instead of the summary.
        #[arg(long)]
        json: bool,
        /// Draw the scene and the path to this SVG file.
        #[arg(long, value_name = "OUT")]
        svg: Option<PathBuf>,
        /// Also draw the visibility edges the planner built.
        #[arg(long)]
        edges: bool,
    },
    /// Run the built-in match (ARTEMIS past four opponents) and write
    /// DIR/demo.svg and DIR/demo.html.
    Demo {
        /// Output folder.
        #[arg(long, value_name = "DIR", default_value = "demo-out")]
        out: PathBuf,
        /// Also write the episode as an MCAP log (Foxglove) to this file.
        #[arg(long, value_name = "FILE")]
        mcap: Option<PathBuf>,
        /// Also write the episode as a ROS 2 bag (MCAP with ros2msg schemas
        /// and CDR messages: odom, opponents, cmd_vel, plan, horizon,
        /// diagnostics) to this file.
        #[arg(long, value_name = "FILE")]
        ros2_bag: Option<PathBuf>,
    },
    /// Monte-Carlo over seeded random matches, in parallel, with a summary table.
    Sim {
        /// Number of episodes.
        #[arg(long, default_value_t = 100)]
        episodes: u64,
        /// First seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Planner: vg, avg or davg (default davg).
        #[arg(long)]
        planner: Option<String>,
        /// What the planner goes round: polygon (10 sides) or disc (exact).
        #[arg(long)]
        shape: Option<String>,
        /// Tracker form: nmpc (the stack's default) or lmpc.
        #[arg(long)]
        tracker: Option<String>,
        /// Backend (the names: `sidestep sim --help`, filled in by [`command`]).
        #[arg(long)]
        solver: Option<String>,
        /// Opponents per match (the first two are interceptors).
        #[arg(long, default_value_t = 4)]
        opponents: usize,
        /// Fast interceptors: 0.5–0.8 m/s instead of 0.2–0.35.
        #[arg(long)]
        fast: bool,
        /// The third opponent steps into the robot's way and stands
        /// (0.3–0.5 m/s, 1.5–2.5 m ahead on its plan).
        #[arg(long)]
        stopper: bool,
        /// The fourth opponent appears 1.5–2.5 m ahead on the robot's plan
        /// after 2–7 s.
        #[arg(long)]
        ambush: bool,
        /// Print the per-episode records as JSON.
        #[arg(long)]
        json: bool,
        /// Also run the ablations on the same episodes.
        #[arg(long)]
        compare: bool,
        /// Run this match file (JSON: field, start, goal, opponents with
        /// behaviours, timing) instead of random matches.
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
        /// Write the first episode (seed `--seed`, the first stack) as an
        /// MCAP log (Foxglove) to this file.
        #[arg(long, value_name = "FILE")]
        mcap: Option<PathBuf>,
        /// Write the same episode as a ROS 2 bag (MCAP, ros2msg + CDR) to
        /// this file.
        #[arg(long, value_name = "FILE")]
        ros2_bag: Option<PathBuf>,
        /// Also print the histogram of tick times (plan + solve) over all
        /// episodes of the first stack.
        #[arg(long)]
        histogram: bool,
        /// Run every episode with a tick of at least 0.5 ms this many times
        /// more and report its ticks at their quietest (the work of a tick
        /// on a quiet machine: the host only adds time); 0, the default,
        /// replays nothing. Use with `RAYON_NUM_THREADS=1`.
        #[arg(long, value_name = "RUNS", default_value_t = 0)]
        replay: usize,
    },
    /// Benchmark the MPC backends and the planners on test sets and write
    /// a report folder (results.json, report.md, report.html, SVG plots,
    /// OMPL benchmark logs).
    Bench {
        /// The one-minute run (fewer problems, scenes and horizons).
        #[arg(long)]
        quick: bool,
        /// Report folder.
        #[arg(long, value_name = "DIR", default_value = "bench-out")]
        out: PathBuf,
        /// Backends, comma-separated (default: every preset in this build).
        #[arg(long)]
        backends: Option<String>,
        /// Planners, comma-separated: vg, avg, davg (default: all three).
        #[arg(long)]
        planners: Option<String>,
        /// Horizons of the closed-loop problems, comma-separated (default
        /// 10,20 with --quick, else 10,20,50,100).
        #[arg(long)]
        horizons: Option<String>,
        /// Folder of the public vectors' MPC problems (default
        /// tests/data/vectors/mpc, skipped when missing).
        #[arg(long, value_name = "DIR")]
        vectors: Option<PathBuf>,
    },
    /// Solve one cf-MPC problem file (SPEC §6) and print the solution.
    Mpc {
        /// MPC problem JSON file.
        file: PathBuf,
        /// Print one JSON object instead of the summary.
        #[arg(long)]
        json: bool,
        /// Backend, overriding the file's `solver` (the names filled in by
        /// [`command`]).
        #[arg(long)]
        solver: Option<String>,
        /// Draw the reference, the prediction and the obstacles to this SVG file.
        #[arg(long, value_name = "OUT")]
        svg: Option<PathBuf>,
        /// Solve this many times, each with a fresh tracker, and report the
        /// median time (the first solve of a process also pays for loading
        /// the solver's code).
        #[arg(long, value_name = "K", default_value_t = 1)]
        repeat: usize,
    },
    /// Run the ROS 2 node (DDS domain 0): odometry, goal and opponents in;
    /// cmd_vel, plan, horizon and diagnostics out, at the control rate;
    /// stops on SIGTERM or Ctrl-C.
    #[cfg(feature = "ros2")]
    Ros2 {
        /// Parameters: a ROS 2 parameter file (`.yaml`, `sidestep:
        /// ros__parameters: …`) or JSON (rate, stale_after, goal_tolerance,
        /// frame_id, sync_to_odometry, model, planner, backend, horizon, dt,
        /// stack, field, zones); absent: the defaults.
        #[arg(long, value_name = "FILE")]
        params: Option<PathBuf>,
        /// Check the parameters, print them and exit without starting.
        #[arg(long)]
        check: bool,
    },
    /// Serve the live page on 127.0.0.1: drag obstacles, start and goal,
    /// change the planner and the MPC, watch them re-plan; play a match.
    View {
        /// Port (0: any free one; the address is printed).
        #[arg(long, default_value_t = 8080)]
        port: u16,
        /// Open this scenario file (SPEC §6) instead of the built-in scene.
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
    },
}

/// `println!` panics when stdout is a closed pipe (`sidestep … | head`):
/// end quietly instead, as command-line tools do.
fn quiet_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

/// Runs one episode again with an MCAP log (episodes are deterministic
/// in their seed, so it is the episode the summary reports) and writes it.
pub(crate) fn write_mcap(
    path: &std::path::Path,
    scenario: &sidestep::sim::Scenario,
    stack: &sidestep::sim::Stack,
    perception: &sidestep::sim::Perception,
    seed: u64,
) -> Result<(), CliError> {
    let fail = |e: &dyn std::fmt::Display| CliError::input(format!("{}: {e}", path.display()));
    let file = std::fs::File::create(path).map_err(|e| fail(&e))?;
    let mut log = sidestep::log::McapLog::new(std::io::BufWriter::new(file), scenario)
        .map_err(|e| fail(&e))?;
    sidestep::sim::run_episode(scenario, stack, perception, seed, &mut log)
        .map_err(|e| CliError::input(e.to_string()))?;
    log.finish().map_err(|e| fail(&e))?;
    Ok(())
}

/// Runs one episode again and writes it as a ROS 2 bag (`sidestep-ros2`).
pub(crate) fn write_bag(
    path: &std::path::Path,
    scenario: &sidestep::sim::Scenario,
    stack: &sidestep::sim::Stack,
    perception: &sidestep::sim::Perception,
    seed: u64,
) -> Result<(), CliError> {
    #[cfg(feature = "ros2")]
    {
        let fail = |e: &dyn std::fmt::Display| CliError::input(format!("{}: {e}", path.display()));
        let file = std::fs::File::create(path).map_err(|e| fail(&e))?;
        let mut bag = sidestep_ros2::bag::Ros2Bag::new(std::io::BufWriter::new(file))
            .map_err(|e| fail(&e))?;
        sidestep::sim::run_episode(scenario, stack, perception, seed, &mut bag)
            .map_err(|e| CliError::input(e.to_string()))?;
        bag.finish().map_err(|e| fail(&e))?;
        Ok(())
    }
    #[cfg(not(feature = "ros2"))]
    {
        let _ = (scenario, stack, perception, seed);
        Err(CliError::input(format!(
            "--ros2-bag {}: this build has no ROS 2 support (cargo feature ros2)",
            path.display()
        )))
    }
}

/// The command line, with the backend names of the `--solver` help taken
/// from the one list, `Backend::ALL` (and the defaults from the library).
fn command() -> clap::Command {
    use sidestep::mpc::{Backend, Form};
    let names = Backend::names();
    let sim = format!(
        "Backend: {names}; default the stack's, {} (with --tracker lmpc: {})",
        sidestep::sim::Stack::default().tracker,
        Form::Linear.default_backend()
    );
    let mpc = format!(
        "Backend, overriding the file's `solver`: {names}; default {} (linear) or {} (nonlinear)",
        Form::Linear.default_backend(),
        Form::Nonlinear.default_backend()
    );
    Cli::command()
        .mut_subcommand("sim", |c| c.mut_arg("solver", |a| a.help(sim)))
        .mut_subcommand("mpc", |c| c.mut_arg("solver", |a| a.help(mpc)))
}

/// Counts each thread's allocations (a thread-local add per allocation),
/// so that `sidestep bench` reports the allocations of a warm solve.
#[global_allocator]
static ALLOCATOR: sidestep_test_support::Counting = sidestep_test_support::Counting;

fn main() -> ExitCode {
    quiet_broken_pipe();
    let cli = Cli::from_arg_matches(&command().get_matches()).unwrap_or_else(|e| e.exit());
    let result = match cli.command {
        Command::Plan {
            file,
            planner,
            json,
            svg,
            edges,
        } => plan::run(&file, planner.as_deref(), json, svg.as_deref(), edges),
        Command::Mpc {
            file,
            json,
            solver,
            svg,
            repeat,
        } => mpc::run(&file, json, solver.as_deref(), svg.as_deref(), repeat),
        Command::Demo {
            out,
            mcap,
            ros2_bag,
        } => demo::run(&out, mcap.as_deref(), ros2_bag.as_deref()),
        Command::Bench {
            quick,
            out,
            backends,
            planners,
            horizons,
            vectors,
        } => bench::run(&bench::BenchArgs {
            quick,
            out: &out,
            backends: backends.as_deref(),
            planners: planners.as_deref(),
            horizons: horizons.as_deref(),
            vectors: vectors.as_deref(),
        }),
        Command::View { port, scenario } => view::run(port, scenario.as_deref()),
        #[cfg(feature = "ros2")]
        Command::Ros2 { params, check } => ros2::run(params.as_deref(), check),
        Command::Sim {
            episodes,
            seed,
            planner,
            shape,
            tracker,
            solver,
            opponents,
            fast,
            stopper,
            ambush,
            json,
            compare,
            scenario,
            mcap,
            ros2_bag,
            histogram,
            replay,
        } => sim::run(&sim::SimArgs {
            mcap: mcap.as_deref(),
            ros2_bag: ros2_bag.as_deref(),
            histogram,
            replay,
            fast,
            stopper,
            ambush,
            episodes,
            seed,
            planner: planner.as_deref(),
            shape: shape.as_deref(),
            tracker: tracker.as_deref(),
            solver: solver.as_deref(),
            opponents,
            json,
            compare,
            scenario: scenario.as_deref(),
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sidestep: {}", e.message.replace('\n', " "));
            ExitCode::from(e.code)
        }
    }
}
