//! The files of SPEC §6: the planning scenario and the MPC problem, parsed
//! with serde (unknown fields rejected) and validated once into library
//! types. Every error is an [`InputError`] that names the field — also for a
//! wrong JSON type (`planner.sides: invalid type: string "1.5", expected
//! usize at line 3 column 16`), whose path comes from
//! [`serde_path_to_error`]. The CLI and the Python package use these types
//! and add no validation of their own.
//!
//! ```
//! use sidestep::files::Scenario;
//!
//! let sc = Scenario::from_json(r#"{
//!     "start": {"x": -5.0, "y": 0.2}, "goal": {"x": 5.0, "y": -0.4},
//!     "obstacles": [{"x": 0.0, "y": 0.0, "radius": 0.4}],
//!     "planner": {"kind": "davg", "sides": 10, "turn_weight": 0.3}
//! }"#)?;
//! let report = sc.plan(None)?;
//! assert_eq!(report.to_json()["active_obstacles"], serde_json::json!([0]));
//!
//! let err = Scenario::from_json(r#"{"start": {"x": -5, "y": 0}, "goal": {"x": 5, "y": 0},
//!     "obstacles": [], "planner": {"sides": "ten"}}"#).unwrap_err();
//! assert_eq!(err.field(), Some("planner.sides"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use serde::Deserialize;
use serde::de::DeserializeOwned;
use serde_json::{Value, json};
use sidestep_geometry::{GeometryError, Obstacle, Path, Point2, Pose, Rect, Vector2, Zone};
use sidestep_graph::{GraphStats, PlanError, Planner, PlannerKind, PlannerSettings, Query, Shape};
use sidestep_mpc::{
    Backend, Boundary, Form, MpcError, MpcSettings, MpcSolution, Reference, Tracker,
};
use sidestep_robot::{Bounds, RobotError, RobotModel, model_by_name};
use std::sync::Arc;
use std::time::Instant;

/// Bad input, with the field it is about (SPEC §6: `obstacles[2].radius`,
/// `planner.sides`, `reference.x[3]`; `None` for malformed JSON, where the
/// message gives line and column instead).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct InputError {
    field: Option<String>,
    message: String,
}

impl InputError {
    /// An error about `field`; `message` is the whole line and names it.
    #[must_use]
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: Some(field.into()),
            message: message.into(),
        }
    }

    /// An error about `field` whose message is `field: detail`.
    #[must_use]
    pub fn at(field: &str, detail: impl std::fmt::Display) -> Self {
        Self::new(field, format!("{field}: {detail}"))
    }

    /// An error about the document as a whole (malformed JSON, an unreadable
    /// file).
    #[must_use]
    pub fn document(message: impl Into<String>) -> Self {
        Self {
            field: None,
            message: message.into(),
        }
    }

    /// The field this error is about, as in the message.
    #[must_use]
    pub fn field(&self) -> Option<&str> {
        self.field.as_deref()
    }

    /// The one-line message.
    #[must_use]
    pub fn message(&self) -> &str {
        &self.message
    }

    /// The planners' own validation errors, with their fields.
    #[must_use]
    pub fn from_plan(e: &PlanError) -> Self {
        let field = match e {
            PlanError::BadSetting { field, .. } => format!("planner.{field}"),
            PlanError::Obstacle { index, .. } => format!("obstacles[{index}]"),
            PlanError::Query(g) => geometry_field(g).unwrap_or("start").to_owned(),
            PlanError::NoEscape { which } => (*which).to_owned(),
            PlanError::GoalOutside => "goal".to_owned(),
            _ => "planner".to_owned(),
        };
        Self::new(field, e.to_string())
    }

    /// The MPC's own validation errors, with their fields.
    #[must_use]
    pub fn from_mpc(e: &MpcError) -> Self {
        match e {
            MpcError::BadSetting { field, .. } => Self::new(field.clone(), e.to_string()),
            MpcError::Dimension { field, .. } => Self::new(*field, e.to_string()),
            MpcError::NotFinite(field) => Self::new(*field, e.to_string()),
            MpcError::Solver(sidestep_solvers::SolverError::Setting(field)) => {
                Self::new(*field, format!("solver setting {field} is out of range"))
            }
            _ => Self::at("solver", e),
        }
    }

    /// The robot models' validation errors, with their fields.
    #[must_use]
    pub fn from_robot(e: &RobotError) -> Self {
        let field = match e {
            RobotError::BoundsLength { .. } => "u_max".to_owned(),
            RobotError::BoundsOrder { index, .. } => format!("u_min[{index}]"),
            RobotError::Radius(_) => "robot.radius".to_owned(),
            _ => "robot.model".to_owned(),
        };
        Self::new(field, e.to_string())
    }
}

fn geometry_field(e: &GeometryError) -> Option<&'static str> {
    match e {
        GeometryError::NotFinite { field, .. } | GeometryError::BadRadius { field, .. } => {
            Some(field)
        }
        _ => None,
    }
}

/// Reads a file; an I/O failure names the path.
///
/// # Errors
/// [`InputError`] without a field, naming the path.
pub fn read(path: &std::path::Path) -> Result<String, InputError> {
    std::fs::read_to_string(path)
        .map_err(|e| InputError::document(format!("{}: cannot read: {e}", path.display())))
}

/// Parses JSON into `T`: a syntax error gives line and column, a type
/// error, a missing or an unknown field names the field's path.
///
/// # Errors
/// [`InputError`] as above.
pub fn parse_json<T: DeserializeOwned>(text: &str) -> Result<T, InputError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut de).map_err(path_error)?;
    de.end()
        .map_err(|e| InputError::document(format!("invalid JSON: {e}")))?;
    Ok(value)
}

/// Deserialises `T` from a JSON value already in memory (the Python
/// package's dicts), with the same field-named errors as [`parse_json`].
///
/// # Errors
/// [`InputError`] naming the field.
pub fn parse_value<T: DeserializeOwned>(value: Value) -> Result<T, InputError> {
    serde_path_to_error::deserialize(value).map_err(path_error)
}

fn path_error(e: serde_path_to_error::Error<serde_json::Error>) -> InputError {
    let path = e.path().to_string();
    let inner = e.into_inner();
    if inner.is_syntax() || inner.is_eof() || inner.is_io() {
        return InputError::document(format!("invalid JSON: {inner}"));
    }
    let text = inner.to_string();
    // `unknown field `extra`` and `missing field `y``: the field is the
    // named one inside the path serde reports.
    let named = ["unknown field `", "missing field `"]
        .iter()
        .find_map(|p| text.strip_prefix(p))
        .and_then(|rest| rest.split('`').next());
    let field = match (path.as_str(), named) {
        (".", Some(n)) => n.to_owned(),
        (p, Some(n)) if text.starts_with("missing") => format!("{p}.{n}"),
        (p, Some(n)) if !p.ends_with(n) => format!("{p}.{n}"),
        (p, _) => p.to_owned(),
    };
    InputError::new(field.clone(), format!("{field}: {text}"))
}

/// `v` if finite, else an error naming `field`.
pub(crate) fn finite(field: &str, v: f64) -> Result<f64, InputError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(InputError::new(
            field,
            format!("{field} must be finite, got {v}"),
        ))
    }
}

fn all_finite(field: &str, v: &[f64]) -> Result<(), InputError> {
    for (i, &x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), x)?;
    }
    Ok(())
}

fn dim(field: &str, expected: usize, got: usize) -> Result<(), InputError> {
    if expected == got {
        Ok(())
    } else {
        Err(InputError::at(
            field,
            format!("expected {expected} entries, got {got}"),
        ))
    }
}

/// The field of a scenario (SPEC §2.5): its rectangle and the margin; the
/// robot's centre must stay in the playable area, the rectangle shrunk by
/// `robot.radius + margin` on every side.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Field {
    /// Left edge (m).
    pub x_min: f64,
    /// Right edge (m).
    pub x_max: f64,
    /// Bottom edge (m).
    pub y_min: f64,
    /// Top edge (m).
    pub y_max: f64,
    /// Extra distance (m) the robot's disc keeps from the lines (negative:
    /// it may cross them by that much).
    #[serde(default)]
    pub margin: f64,
}

impl Default for Field {
    /// The 14 m × 9 m field of SPEC §6, margin 0.
    fn default() -> Self {
        Self {
            x_min: -7.0,
            x_max: 7.0,
            y_min: -4.5,
            y_max: 4.5,
            margin: 0.0,
        }
    }
}

impl Field {
    /// The field's rectangle.
    ///
    /// # Errors
    /// [`InputError`] naming `field` (or the bad coordinate).
    pub fn rect(&self) -> Result<Rect, InputError> {
        for (name, v) in [
            ("field.x_min", self.x_min),
            ("field.x_max", self.x_max),
            ("field.y_min", self.y_min),
            ("field.y_max", self.y_max),
            ("field.margin", self.margin),
        ] {
            finite(name, v)?;
        }
        Rect::new(
            Point2::new(self.x_min, self.y_min),
            Point2::new(self.x_max, self.y_max),
        )
        .map_err(|_| InputError::at("field", "x_min < x_max and y_min < y_max required"))
    }

    /// The playable area for a robot of `robot_radius` (SPEC §2.5).
    ///
    /// # Errors
    /// [`InputError`] naming `field.margin` when nothing is left.
    pub fn playable(&self, robot_radius: f64) -> Result<Rect, InputError> {
        self.rect()?
            .shrunk(robot_radius + self.margin)
            .map_err(|_| {
                InputError::at(
                    "field.margin",
                    "the field shrunk by robot.radius + margin leaves no playable area",
                )
            })
    }
}

/// `field` absent: the default field; `null`: none.
fn default_field() -> Option<Field> {
    Some(Field::default())
}

/// The robot models of SPEC §4, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Model {
    /// ARTEMIS, `u = (v_x, v_y, ω)`.
    #[default]
    Humanoid,
    /// `u = (v, ω)`.
    Unicycle,
}

impl Model {
    /// `humanoid` or `unicycle`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Humanoid => "humanoid",
            Self::Unicycle => "unicycle",
        }
    }

    /// The model with `radius` (m).
    ///
    /// # Errors
    /// [`InputError`] naming `robot.radius`.
    pub fn build(self, radius: f64) -> Result<Arc<dyn RobotModel>, InputError> {
        model_by_name(self.name(), Some(radius)).map_err(|e| InputError::from_robot(&e))
    }
}

/// `robot` of a file: model name and optional radius.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RobotSpec {
    model: Option<String>,
    radius: Option<f64>,
}

impl RobotSpec {
    /// The model and its radius, validated by the robot crate.
    fn resolve(&self) -> Result<(Model, f64), InputError> {
        let name = self.model.as_deref().unwrap_or("humanoid");
        let model = model_by_name(name, self.radius).map_err(|e| InputError::from_robot(&e))?;
        let kind = if name == "unicycle" {
            Model::Unicycle
        } else {
            Model::Humanoid
        };
        Ok((kind, model.radius()))
    }
}

/// `start` or `goal` of a file: position and optional heading.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PoseSpec {
    x: f64,
    y: f64,
    #[serde(default)]
    pub(crate) theta: Option<f64>,
}

impl PoseSpec {
    /// The pose (heading 0 when absent), errors naming `name.x` etc.
    pub(crate) fn pose(&self, name: &str) -> Result<Pose, InputError> {
        Pose::new(
            finite(&format!("{name}.x"), self.x)?,
            finite(&format!("{name}.y"), self.y)?,
            finite(&format!("{name}.theta"), self.theta.unwrap_or(0.0))?,
        )
        .map_err(|e| InputError::at(name, e))
    }

    /// The position, errors naming `name.x`, `name.y`.
    pub(crate) fn point(&self, name: &str) -> Result<Point2<f64>, InputError> {
        Ok(Point2::new(
            finite(&format!("{name}.x"), self.x)?,
            finite(&format!("{name}.y"), self.y)?,
        ))
    }
}

/// An obstacle entry of a file (radius not inflated).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleSpec {
    x: f64,
    y: f64,
    radius: f64,
    #[serde(default)]
    vx: Option<f64>,
    #[serde(default)]
    vy: Option<f64>,
}

/// Validates an obstacle list, naming `obstacles[i].field` on error.
fn obstacles(specs: &[ObstacleSpec], robot_radius: f64) -> Result<Vec<Obstacle>, InputError> {
    specs
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let f = |name: &str, v: f64| finite(&format!("obstacles[{i}].{name}"), v);
            let (x, y, r) = (f("x", o.x)?, f("y", o.y)?, f("radius", o.radius)?);
            let (vx, vy) = (f("vx", o.vx.unwrap_or(0.0))?, f("vy", o.vy.unwrap_or(0.0))?);
            let field = format!("obstacles[{i}].radius");
            if r < 0.0 {
                return Err(InputError::new(
                    &*field,
                    format!("{field} must be >= 0, got {r}"),
                ));
            }
            if r + robot_radius <= 0.0 {
                return Err(InputError::at(
                    &field,
                    "inflated radius (radius + robot.radius) must be > 0",
                ));
            }
            Obstacle::new(Point2::new(x, y), r)
                .and_then(|o| o.with_velocity(Vector2::new(vx, vy)))
                .map_err(|e| InputError::at(&format!("obstacles[{i}]"), e))
        })
        .collect()
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct PlannerSpec {
    #[serde(default)]
    kind: Option<String>,
    #[serde(default)]
    sides: Option<usize>,
    #[serde(default)]
    turn_weight: Option<f64>,
    #[serde(default)]
    shape: Option<String>,
}

/// A no-go zone as written in a scenario: `{"vertices": [[x, y], …]}`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ZoneSpec {
    vertices: Vec<[f64; 2]>,
}

pub(crate) fn zones(specs: &[ZoneSpec]) -> Result<Vec<Zone>, InputError> {
    specs
        .iter()
        .enumerate()
        .map(|(i, z)| zone(i, &z.vertices))
        .collect()
}

/// Zone `index` of a scenario from its `vertices` (SPEC §2.5), validated
/// as the scenario loader does: bad input names `zones[index]`.
///
/// # Errors
/// [`InputError`] naming `zones[index]`.
pub fn zone(index: usize, vertices: &[[f64; 2]]) -> Result<Zone, InputError> {
    let vs: Vec<Point2<f64>> = vertices.iter().map(|&[x, y]| Point2::new(x, y)).collect();
    Zone::new(&vs).map_err(|e| InputError::at(&format!("zones[{index}]"), e))
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    #[serde(default = "default_field")]
    field: Option<Field>,
    #[serde(default)]
    robot: Option<RobotSpec>,
    start: PoseSpec,
    goal: PoseSpec,
    obstacles: Vec<ObstacleSpec>,
    #[serde(default)]
    zones: Option<Vec<ZoneSpec>>,
    #[serde(default)]
    planner: Option<PlannerSpec>,
}

/// A validated planning scenario (SPEC §6).
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The field (`None`: `"field": null`, no field); `query.area` holds
    /// its playable area.
    pub field: Option<Field>,
    /// Robot model.
    pub model: Model,
    /// Obstacles in input order.
    pub obstacles: Vec<Obstacle>,
    /// No-go zones in input order (SPEC §2.5).
    pub zones: Vec<Zone>,
    /// Start, goal and goal heading.
    pub query: Query,
    /// Planner named in the file (`davg` when absent).
    pub planner: PlannerKind,
    /// Planner settings; `robot_radius` is the robot's.
    pub settings: PlannerSettings,
}

impl Scenario {
    /// Parses and validates a scenario document.
    ///
    /// # Errors
    /// [`InputError`] naming the field.
    pub fn from_json(text: &str) -> Result<Self, InputError> {
        Self::from_file(parse_json(text)?)
    }

    /// As [`Scenario::from_json`] for a parsed document.
    ///
    /// # Errors
    /// [`InputError`] naming the field.
    pub fn from_value(value: Value) -> Result<Self, InputError> {
        Self::from_file(parse_value(value)?)
    }

    fn from_file(file: ScenarioFile) -> Result<Self, InputError> {
        let field = file.field;
        let (model, radius) = file.robot.unwrap_or_default().resolve()?;
        let area = field.map(|f| f.playable(radius)).transpose()?;
        let start = file.start.pose("start")?;
        let goal = file.goal.point("goal")?;
        let goal_heading = file
            .goal
            .theta
            .map(|t| finite("goal.theta", t))
            .transpose()?;
        let mut query =
            Query::new(start, goal, goal_heading).map_err(|e| InputError::from_plan(&e))?;
        if let Some(area) = area {
            query = query.within(area).map_err(|e| InputError::from_plan(&e))?;
        }
        let obstacles = obstacles(&file.obstacles, radius)?;
        let zones = zones(file.zones.as_deref().unwrap_or_default())?;
        let spec = file.planner.unwrap_or_default();
        let planner = match spec.kind.as_deref() {
            None => PlannerKind::Davg,
            Some(k) => k.parse().map_err(|e| InputError::at("planner.kind", e))?,
        };
        let shape: Shape = match spec.shape.as_deref() {
            None => Shape::Polygon,
            Some(name) => name
                .parse()
                .map_err(|e| InputError::at("planner.shape", e))?,
        };
        let settings = PlannerSettings {
            shape,
            sides: spec.sides.unwrap_or(10),
            turn_weight: spec.turn_weight.unwrap_or(0.0),
            robot_radius: radius,
            hysteresis: 0.0,
            prediction: None,
        };
        settings.validate().map_err(|e| InputError::from_plan(&e))?;
        Ok(Self {
            field,
            model,
            obstacles,
            zones,
            query,
            planner,
            settings,
        })
    }

    /// Plans with the file's planner, or `kind` in its place; the reported
    /// time is that of a warm re-plan (one call first).
    ///
    /// # Errors
    /// [`PlanError::NoPath`] or [`PlanError::NoEscape`] (the CLI's exit 3).
    pub fn plan(&self, kind: Option<PlannerKind>) -> Result<PlanReport, PlanError> {
        let kind = kind.unwrap_or(self.planner);
        let mut planner = kind.build(self.settings)?;
        planner.set_zones(&self.zones);
        let _ = planner.plan(&self.obstacles, &self.query);
        let mut path = Path::default();
        let t0 = Instant::now();
        let stats = planner.plan_into(&self.obstacles, &self.query, &mut path)?;
        let solve_time_us = t0.elapsed().as_secs_f64() * 1e6;
        Ok(PlanReport {
            planner,
            path,
            stats,
            solve_time_us,
        })
    }
}

/// A plan of a [`Scenario`] with the planner that made it (for its
/// polygons, active set and region).
pub struct PlanReport {
    /// The planner, holding the last query's polygons and active set.
    pub planner: Box<dyn Planner + Send>,
    /// The path.
    pub path: Path,
    /// Graph size.
    pub stats: GraphStats,
    /// Warm re-planning time (µs).
    pub solve_time_us: f64,
}

impl PlanReport {
    /// The object of `sidestep plan --json` (SPEC §6).
    #[must_use]
    pub fn to_json(&self) -> Value {
        let path = &self.path;
        let mut obj = json!({
            "planner": self.planner.kind().name(),
            "cost": path.cost,
            "length": path.length,
            "turn": path.turn,
            "path": path.points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
            "nodes": self.stats.nodes,
            "edges": self.stats.edges,
            "solve_time_us": self.solve_time_us,
        });
        if let Some(active) = self.planner.active_obstacles() {
            obj["active_obstacles"] = json!(active);
        }
        if self.planner.settings().shape == Shape::Disc {
            obj["arcs"] = json!(
                path.arcs
                    .iter()
                    .map(|a| json!({
                        "from": a.from,
                        "center": [a.center.x, a.center.y],
                        "radius": a.radius,
                        "ccw": a.ccw,
                    }))
                    .collect::<Vec<_>>()
            );
        }
        match self.planner.active_zones() {
            Some(active) if !self.planner.zones().is_empty() => obj["active_zones"] = json!(active),
            _ => {}
        }
        obj
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReferenceSpec {
    x: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProblemFile {
    #[serde(default)]
    robot: Option<RobotSpec>,
    form: String,
    #[serde(default)]
    solver: Option<String>,
    dt: f64,
    x0: Vec<f64>,
    reference: ReferenceSpec,
    #[serde(default)]
    obstacles: Option<Vec<ObstacleSpec>>,
    q: Vec<f64>,
    r: Vec<f64>,
    rho: f64,
    #[serde(default)]
    u_min: Option<Vec<f64>>,
    #[serde(default)]
    u_max: Option<Vec<f64>>,
    #[serde(default)]
    obstacle_range: Option<f64>,
    /// SPEC §5.1: absent or `null`, no field (unlike a scenario's).
    #[serde(default)]
    field: Option<Field>,
    #[serde(default)]
    zones: Option<Vec<ZoneSpec>>,
}

/// A validated MPC problem file (SPEC §6).
#[derive(Debug, Clone, PartialEq)]
pub struct MpcProblem {
    /// Robot model.
    pub model: Model,
    /// Robot radius (m).
    pub radius: f64,
    /// `linear` or `nonlinear`.
    pub form: Form,
    /// The file's backend (the form's default when absent).
    pub backend: Backend,
    /// Settings (horizon, dt, weights, bounds, range, and the field's
    /// playable area and the zones, SPEC §5.1).
    pub settings: MpcSettings,
    /// Initial state.
    pub x0: [f64; 3],
    /// Reference, as in the file (unwrapped by the MPC).
    pub reference: Reference,
    /// Obstacles in input order, radius not inflated.
    pub obstacles: Vec<Obstacle>,
}

impl MpcProblem {
    /// Parses and validates a problem document.
    ///
    /// # Errors
    /// [`InputError`] naming the field.
    pub fn from_json(text: &str) -> Result<Self, InputError> {
        Self::from_file(parse_json(text)?)
    }

    /// As [`MpcProblem::from_json`] for a parsed document.
    ///
    /// # Errors
    /// [`InputError`] naming the field.
    pub fn from_value(value: Value) -> Result<Self, InputError> {
        Self::from_file(parse_value(value)?)
    }

    fn from_file(f: ProblemFile) -> Result<Self, InputError> {
        let (model, radius) = f.robot.unwrap_or_default().resolve()?;
        let robot = model.build(radius)?;
        let m = robot.input_dim();
        let form = match f.form.as_str() {
            "linear" => Form::Linear,
            "nonlinear" => Form::Nonlinear,
            other => {
                return Err(InputError::at(
                    "form",
                    format!("unknown form {other:?} (expected linear or nonlinear)"),
                ));
            }
        };
        let backend = backend_for(form, "solver", f.solver.as_deref())?;
        dim("x0", 3, f.x0.len())?;
        all_finite("x0", &f.x0)?;
        let n = f.reference.u.len();
        if n == 0 {
            return Err(InputError::at("reference.u", "the horizon N must be >= 1"));
        }
        if f.reference.x.len() != n + 1 {
            return Err(InputError::at(
                "reference.x",
                format!(
                    "expected N + 1 = {} states, got {}",
                    n + 1,
                    f.reference.x.len()
                ),
            ));
        }
        let mut xs = Vec::with_capacity(n + 1);
        for (k, s) in f.reference.x.iter().enumerate() {
            let field = format!("reference.x[{k}]");
            dim(&field, 3, s.len())?;
            all_finite(&field, s)?;
            xs.push([s[0], s[1], s[2]]);
        }
        let mut us = Vec::with_capacity(n * m);
        for (k, u) in f.reference.u.iter().enumerate() {
            let field = format!("reference.u[{k}]");
            dim(&field, m, u.len())?;
            all_finite(&field, u)?;
            us.extend_from_slice(u);
        }
        dim("q", 3, f.q.len())?;
        let defaults = robot.default_bounds();
        let u_min = f.u_min.unwrap_or_else(|| defaults.min().to_vec());
        let u_max = f.u_max.unwrap_or_else(|| defaults.max().to_vec());
        dim("u_min", m, u_min.len())?;
        dim("u_max", m, u_max.len())?;
        let bounds = Bounds::new(u_min, u_max).map_err(|e| InputError::from_robot(&e))?;
        let obstacles = obstacles(&f.obstacles.unwrap_or_default(), radius)?;
        let boundary = Boundary {
            field: f.field.map(|field| field.playable(radius)).transpose()?,
            zones: zones(f.zones.as_deref().unwrap_or_default())?,
        };
        let settings = MpcSettings {
            horizon: n,
            dt: f.dt,
            q: [f.q[0], f.q[1], f.q[2]],
            r: f.r,
            rho: f.rho,
            bounds,
            obstacle_range: f.obstacle_range.unwrap_or(3.0),
            // One row slot per obstacle of the file (at least one): a file
            // is one problem, and unused slots are rows every solver pays
            // for (IPOPT: 240 against 140 inequality rows on an N = 20 tick
            // with three opponents and a field).
            max_obstacles: obstacles.len().max(1),
            warm_start: sidestep_mpc::WarmStart::Shift,
            boundary,
        };
        settings
            .validate(robot.as_ref())
            .map_err(|e| InputError::from_mpc(&e))?;
        Ok(Self {
            model,
            radius,
            form,
            backend,
            settings,
            x0: [f.x0[0], f.x0[1], f.x0[2]],
            reference: Reference {
                x: xs,
                u: us,
                input_dim: m,
            },
            obstacles,
        })
    }

    /// The problem as a SPEC §6 file (`form`, `solver`, `dt`, `x0`, the
    /// reference, obstacles, weights, bounds, range, and the field and
    /// zones of SPEC §5.1): [`MpcProblem::from_value`] reads it back to the
    /// same problem (the field's rectangle up to rounding: the file holds
    /// the field, the problem its playable area).
    #[must_use]
    pub fn to_json(&self) -> Value {
        let s = &self.settings;
        let m = self.reference.input_dim;
        let mut v = json!({
            "robot": {"model": self.model.name(), "radius": self.radius},
            "form": self.form.name(),
            "solver": self.backend.name(),
            "dt": s.dt,
            "x0": self.x0,
            "reference": {
                "x": self.reference.x,
                "u": self.reference.u.chunks(m).collect::<Vec<_>>(),
            },
            "obstacles": self.obstacles.iter().map(|o| json!({
                "x": o.center().x, "y": o.center().y, "radius": o.radius(),
                "vx": o.velocity().x, "vy": o.velocity().y,
            })).collect::<Vec<_>>(),
            "q": s.q,
            "r": s.r,
            "rho": s.rho,
            "u_min": s.bounds.min(),
            "u_max": s.bounds.max(),
            "obstacle_range": s.obstacle_range,
        });
        if let Some(f) = &s.boundary.field {
            let (lo, hi, r) = (f.min(), f.max(), self.radius);
            v["field"] = json!({
                "x_min": lo.x - r, "x_max": hi.x + r, "y_min": lo.y - r, "y_max": hi.y + r,
            });
        }
        if !s.boundary.zones.is_empty() {
            v["zones"] = json!(
                s.boundary
                    .zones
                    .iter()
                    .map(|z| json!({
                        "vertices": z.vertices().iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()
                    }))
                    .collect::<Vec<_>>()
            );
        }
        v
    }

    /// A tracker of `backend` (the file's when `None`) for this problem.
    ///
    /// # Errors
    /// [`InputError`] naming `solver` for a backend of the other form or one
    /// not compiled in (with the cargo feature).
    pub fn tracker(&self, backend: Option<Backend>) -> Result<Box<dyn Tracker>, InputError> {
        let backend = backend.unwrap_or(self.backend);
        check_form(backend, self.form, "solver")?;
        let robot = self.model.build(self.radius)?;
        backend
            .build(robot, self.settings.clone())
            .map_err(|e| InputError::at("solver", e))
    }

    /// Solves the problem with `backend` (the file's when `None`).
    ///
    /// # Errors
    /// As [`MpcProblem::tracker`], or bad input found by the MPC.
    pub fn solve(&self, backend: Option<Backend>) -> Result<MpcReport, InputError> {
        let mut tracker = self.tracker(backend)?;
        let solution = tracker
            .solve(&self.x0, &self.reference, &self.obstacles)
            .map_err(|e| InputError::from_mpc(&e))?
            .clone();
        Ok(MpcReport {
            form: tracker.form(),
            backend: backend.unwrap_or(self.backend),
            solution,
        })
    }
}

/// The backend named `name` (`None` or `default`: the form's default),
/// checked against the form; errors name `field` (`solver`, `--solver`).
///
/// # Errors
/// [`InputError`] for an unknown name or one of the other form.
pub fn backend_for(form: Form, field: &str, name: Option<&str>) -> Result<Backend, InputError> {
    let backend = match name {
        None | Some("default") => form.default_backend(),
        Some(s) => s.parse::<Backend>().map_err(|e| InputError::at(field, e))?,
    };
    check_form(backend, form, field)?;
    Ok(backend)
}

fn check_form(backend: Backend, form: Form, field: &str) -> Result<(), InputError> {
    if backend.form() == form {
        Ok(())
    } else {
        Err(InputError::at(
            field,
            format!(
                "{backend} solves the {} form, but the problem is {}",
                backend.form().name(),
                form.name()
            ),
        ))
    }
}

/// A solved [`MpcProblem`].
#[derive(Debug, Clone, PartialEq)]
pub struct MpcReport {
    /// The form solved.
    pub form: Form,
    /// The backend used.
    pub backend: Backend,
    /// The solution with its status.
    pub solution: MpcSolution,
}

impl MpcReport {
    /// The object of `sidestep mpc --json` (SPEC §6), with `field_slack`
    /// and `zone_slack` always (zeros and `[]` without a field or zones,
    /// as SPEC §5.1 allows).
    #[must_use]
    pub fn to_json(&self) -> Value {
        let sol = &self.solution;
        json!({
            "form": self.form.name(),
            "solver": self.backend.name(),
            "status": sol.status.name(),
            "objective": sol.objective,
            "u": sol.inputs().collect::<Vec<_>>(),
            "x": sol.x,
            "slack": sol.slack,
            "field_slack": sol.field_slack,
            "zone_slack": sol.zone_slack,
            "iterations": sol.iterations,
            "solve_time_us": sol.solve_time.as_secs_f64() * 1e6,
        })
    }
}

/// One flat record of an episode of the simulator (`sidestep sim --json`,
/// Python's `monte_carlo`): scalars only, so that a table (a pandas
/// DataFrame) takes a list of them as rows. Times in µs.
#[must_use]
pub fn episode_record(seed: u64, r: &sidestep_sim::EpisodeReport) -> Value {
    let us = |d: std::time::Duration| d.as_secs_f64() * 1e6;
    json!({
        "seed": seed, "reached": r.reached, "time": r.time,
        "path_length": r.path_length, "min_clearance": r.min_clearance,
        "collisions": r.collisions, "solver_failures": r.solver_failures,
        "contacts_robot": r.contacts.robot, "contacts_opponent": r.contacts.opponent,
        "contacts_flasher": r.contacts.flasher, "contacts_unseen": r.contacts.unseen,
        "fallbacks": r.fallbacks, "flips": r.flips, "left_field": r.left_field,
        "entered_zone": r.entered_zone,
        "plan_p50_us": us(r.plan_time.p50), "plan_p99_us": us(r.plan_time.p99),
        "plan_max_us": us(r.plan_time.max),
        "solve_p50_us": us(r.solve_time.p50), "solve_p99_us": us(r.solve_time.p99),
        "solve_max_us": us(r.solve_time.max),
        "tick_p50_us": us(r.tick_time.p50), "tick_p99_us": us(r.tick_time.p99),
        "tick_max_us": us(r.tick_time.max),
        "tick_cpu_max_us": (r.cpu_ticks.count() > 0).then(|| us(r.cpu_ticks.max())),
        "max_iterations": r.max_iterations,
        "final_x": r.final_state[0], "final_y": r.final_state[1],
        "final_theta": r.final_state[2],
    })
}
