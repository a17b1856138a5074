//! The planning scenario file of SPEC §6, parsed with serde (unknown fields
//! rejected) and validated into library types with field-named errors.

use crate::CliError;
use serde::Deserialize;
use sidestep_geometry::{Obstacle, Point2, Pose, Vector2};
use sidestep_graph::{PlannerKind, PlannerSettings, Query};

/// The field rectangle (for pictures and the simulator).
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
}

impl Default for Field {
    fn default() -> Self {
        Self {
            x_min: -7.0,
            x_max: 7.0,
            y_min: -4.5,
            y_max: 4.5,
        }
    }
}

/// `robot`: model name and optional radius.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// `humanoid` or `unicycle`.
    pub model: Option<String>,
    /// Radius (m); the model's default when absent.
    pub radius: Option<f64>,
}

impl RobotSpec {
    /// Validated model name and radius.
    pub fn resolve(&self) -> Result<(String, f64), CliError> {
        let model = self.model.clone().unwrap_or_else(|| "humanoid".into());
        if model != "humanoid" && model != "unicycle" {
            return Err(CliError::input(format!(
                "robot.model: unknown model {model:?} (expected humanoid or unicycle)"
            )));
        }
        let radius = self.radius.unwrap_or(0.3);
        if !radius.is_finite() || radius < 0.0 {
            return Err(CliError::input(format!(
                "robot.radius must be finite and >= 0, got {radius}"
            )));
        }
        Ok((model, radius))
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseSpec {
    x: f64,
    y: f64,
    #[serde(default)]
    theta: Option<f64>,
}

/// An obstacle entry (radius not inflated).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    x: f64,
    y: f64,
    radius: f64,
    #[serde(default)]
    vx: Option<f64>,
    #[serde(default)]
    vy: Option<f64>,
}

/// Validates an obstacle list, naming `obstacles[i].field` on error.
pub fn obstacles(specs: &[ObstacleSpec], robot_radius: f64) -> Result<Vec<Obstacle>, CliError> {
    specs
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let f = |name: &str, v: f64| finite(&format!("obstacles[{i}].{name}"), v);
            let (x, y, r) = (f("x", o.x)?, f("y", o.y)?, f("radius", o.radius)?);
            let (vx, vy) = (f("vx", o.vx.unwrap_or(0.0))?, f("vy", o.vy.unwrap_or(0.0))?);
            if r < 0.0 {
                return Err(CliError::input(format!(
                    "obstacles[{i}].radius must be >= 0, got {r}"
                )));
            }
            if r + robot_radius <= 0.0 {
                return Err(CliError::input(format!(
                    "obstacles[{i}].radius: inflated radius (radius + robot.radius) must be > 0"
                )));
            }
            Obstacle::new(Point2::new(x, y), r)
                .and_then(|o| o.with_velocity(Vector2::new(vx, vy)))
                .map_err(|e| CliError::input(format!("obstacles[{i}]: {e}")))
        })
        .collect()
}

/// `field must be finite` check with a field path.
pub fn finite(field: &str, v: f64) -> Result<f64, CliError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CliError::input(format!("{field} must be finite, got {v}")))
    }
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct PlannerSpec {
    #[serde(default)]
    kind: Option<String>,
    #[serde(default)]
    sides: Option<i64>,
    #[serde(default)]
    turn_weight: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    #[serde(default)]
    field: Option<Field>,
    #[serde(default)]
    robot: Option<RobotSpec>,
    start: PoseSpec,
    goal: PoseSpec,
    obstacles: Vec<ObstacleSpec>,
    #[serde(default)]
    planner: Option<PlannerSpec>,
}

/// A validated planning scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Field rectangle.
    pub field: Field,
    /// Robot model name.
    pub model: String,
    /// Obstacles in input order.
    pub obstacles: Vec<Obstacle>,
    /// Start, goal and goal heading.
    pub query: Query,
    /// Planner named in the file.
    pub planner: PlannerKind,
    /// Planner settings (robot radius included).
    pub settings: PlannerSettings,
}

/// Reads a file, mapping I/O failures to exit code 2 with the path named.
pub fn read(path: &std::path::Path) -> Result<String, CliError> {
    std::fs::read_to_string(path)
        .map_err(|e| CliError::input(format!("{}: cannot read: {e}", path.display())))
}

/// Parses JSON with line and column in the message.
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, CliError> {
    serde_json::from_str(text).map_err(|e| CliError::input(format!("invalid JSON: {e}")))
}

impl Scenario {
    /// Parses and validates a scenario document.
    pub fn from_json(text: &str) -> Result<Self, CliError> {
        let file: ScenarioFile = parse_json(text)?;
        let field = file.field.unwrap_or_default();
        for (name, v) in [
            ("field.x_min", field.x_min),
            ("field.x_max", field.x_max),
            ("field.y_min", field.y_min),
            ("field.y_max", field.y_max),
        ] {
            finite(name, v)?;
        }
        if field.x_min >= field.x_max || field.y_min >= field.y_max {
            return Err(CliError::input(
                "field: x_min < x_max and y_min < y_max required",
            ));
        }
        let (model, radius) = file.robot.unwrap_or_default().resolve()?;
        let start = Pose::new(
            finite("start.x", file.start.x)?,
            finite("start.y", file.start.y)?,
            finite("start.theta", file.start.theta.unwrap_or(0.0))?,
        )
        .map_err(|e| CliError::input(format!("start: {e}")))?;
        let goal = Point2::new(
            finite("goal.x", file.goal.x)?,
            finite("goal.y", file.goal.y)?,
        );
        let goal_heading = file
            .goal
            .theta
            .map(|t| finite("goal.theta", t))
            .transpose()?;
        let query = Query::new(start, goal, goal_heading)
            .map_err(|e| CliError::input(format!("goal: {e}")))?;
        let obstacles = obstacles(&file.obstacles, radius)?;
        let spec = file.planner.unwrap_or_default();
        let planner = match spec.kind.as_deref() {
            None => PlannerKind::Davg,
            Some(k) => k
                .parse()
                .map_err(|e| CliError::input(format!("planner.kind: {e}")))?,
        };
        let sides = spec.sides.unwrap_or(10);
        if !(3..=4096).contains(&sides) {
            return Err(CliError::input(format!(
                "planner.sides must be between 3 and 4096, got {sides}"
            )));
        }
        let turn_weight = spec.turn_weight.unwrap_or(0.0);
        if !turn_weight.is_finite() || turn_weight < 0.0 {
            return Err(CliError::input(format!(
                "planner.turn_weight must be finite and >= 0, got {turn_weight}"
            )));
        }
        Ok(Self {
            field,
            model,
            obstacles,
            query,
            planner,
            settings: PlannerSettings {
                sides: sides as usize,
                turn_weight,
                robot_radius: radius,
                hysteresis: 0.0,
            },
        })
    }
}
