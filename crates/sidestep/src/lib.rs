//! **sidestep**: real-time path planning and trajectory tracking for a
//! humanoid robot among moving opponents — DAVG (a visibility-graph planner
//! with turning cost on an active region) and cf-MPC (slack-relaxed
//! obstacle constraints, linearised or nonlinear), after the RoboCup 2024
//! paper. This crate is the one dependency a user needs: it re-exports the
//! layers, offers a [`prelude`], and reads the files of SPEC §6
//! ([`files::Scenario`], [`files::MpcProblem`]) with errors that name the
//! field.
//!
//! | module | crate | what |
//! |---|---|---|
//! | [`geometry`] | `sidestep-geometry` | obstacles, polygons, poses, paths |
//! | [`graph`] | `sidestep-graph` | the planners VG, AVG, DAVG |
//! | [`robot`] | `sidestep-robot` | robot models (humanoid, unicycle, yours) |
//! | [`solvers`] | `sidestep-solvers` | QP and NLP backends |
//! | [`mpc`] | `sidestep-mpc` | the reference and the MPC forms |
//! | [`sim`] | `sidestep-sim` | the closed-loop simulator |
//! | [`bench`](mod@bench) | here | the benchmark report (`sidestep bench`) |
//!
//! Plan a path, then track it with the linear MPC:
//!
//! ```
//! use sidestep::prelude::*;
//! use std::sync::Arc;
//!
//! let obstacles = [Obstacle::new(Point2::new(0.0, 0.1), 0.4)?];
//! let query = Query::new(Pose::new(-3.0, 0.0, 0.0)?, Point2::new(3.0, 0.0), None)?;
//! let robot = Arc::new(Humanoid::new());
//! let settings = PlannerSettings { turn_weight: 0.3, ..Default::default() };
//! let mut planner = Davg::new(sidestep::planner_settings_for(robot.as_ref(), settings))?;
//! let path = planner.plan(&obstacles, &query)?;
//! assert!(path.length > 6.0 && path.points.len() > 2);
//!
//! let settings = MpcSettings::defaults_for(robot.as_ref());
//! let sampling = settings.sampling(1.0, 3);
//! let reference = Reference::along_path(&path, None, 0.0, &sampling);
//! // Form × formulation × solver: the `dense` preset, with a 1 ms budget.
//! let backend = Backend::DENSE.with_limits(None, None, Some(std::time::Duration::from_millis(1)));
//! let mut mpc = backend.build(robot.clone(), settings)?;
//! let solution = mpc.solve(&[-3.0, 0.0, 0.0], &reference, &obstacles)?;
//! assert!(solution.status.is_success());
//! assert_eq!(solution.inputs().len(), 10);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod bench;
pub mod files;
pub mod log;
pub mod matches;
pub mod runs;

/// The README's Rust example, compiled and run as a doctest.
#[doc = include_str!("../../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

use sidestep_graph::PlannerSettings;
use sidestep_robot::RobotModel;

/// `settings` for the robot `model`: the planner inflates obstacles by the
/// model's radius, the radius the MPC adds too. The planner crate does not
/// know robot models, so this is where the two radii are tied; the
/// simulator and the file loaders do the same.
///
/// ```
/// use sidestep::prelude::*;
/// let robot = Humanoid::with_radius(0.25)?;
/// let settings = sidestep::planner_settings_for(&robot, PlannerSettings::default());
/// assert_eq!(settings.robot_radius, 0.25);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[must_use]
pub fn planner_settings_for(model: &dyn RobotModel, settings: PlannerSettings) -> PlannerSettings {
    PlannerSettings {
        robot_radius: model.radius(),
        ..settings
    }
}

pub use sidestep_geometry as geometry;
pub use sidestep_graph as graph;
pub use sidestep_mpc as mpc;
pub use sidestep_robot as robot;
pub use sidestep_sim as sim;
pub use sidestep_solvers as solvers;

/// The types most programs need, in one `use`.
pub mod prelude {
    pub use crate::files::{InputError, MpcProblem, Scenario};
    pub use sidestep_geometry::{Obstacle, Path, Point2, Pose, Vector2};
    pub use sidestep_graph::{
        Avg, Davg, PlanError, Planner, PlannerKind, PlannerSettings, Query, Vg,
    };
    pub use sidestep_mpc::{
        Backend, Form, MpcError, MpcSettings, MpcSolution, Reference, Sampling, Tracker, WarmStart,
    };
    pub use sidestep_robot::{Humanoid, RobotModel, Unicycle};
    pub use sidestep_solvers::SolveStatus;
}
