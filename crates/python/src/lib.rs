//! Python bindings of sidestep: the extension module `sidestep._sidestep`,
//! re-exported by the pure-Python package `sidestep` (see
//! `python/sidestep/__init__.pyi` for the typed interface).
//!
//! Everything is validated by the Rust library (`sidestep::files` for the
//! SPEC §6 objects, the crates' constructors for the object API); errors
//! arrive as `sidestep.InputError` (a `ValueError`) whose `field` names the
//! field as the CLI's message does, and `sidestep.NoPathError`. Long calls
//! (planning, solving, simulating) release the GIL. Arrays are returned as
//! NumPy `float64` arrays, built when an attribute is first read.
//!
//! Built with maturin (`maturin build --release` in `crates/python`); the
//! Rust crate has no tests of its own — `crates/python/tests` runs the
//! package with pytest.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyByteArray, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::Value;
use sidestep::files::{self, InputError as RustInputError, MpcProblem, Scenario};
use sidestep::geometry::{Obstacle, Point2, Pose, Vector2};
use sidestep::graph::{PlanError, PlannerKind, PlannerSettings, Query, Shape};
use sidestep::mpc::{Backend, MpcSettings, Reference as RustReference, Sampling, WarmStart};
use sidestep::robot::{Bounds, RobotModel};
use sidestep::runs::{self, RunSpec};
use sidestep::sim::{Perception, Summary, TickHistogram, monte_carlo_in};
use std::sync::Arc;
use std::sync::Mutex;
use std::time::Duration;

create_exception!(
    sidestep,
    InputError,
    PyValueError,
    "Bad input; `field` names the field (None for malformed JSON)."
);
create_exception!(
    sidestep,
    NoPathError,
    PyRuntimeError,
    "No collision-free path joins start and goal."
);

/// Stands for NaN and infinities in the JSON handed to the loaders (JSON
/// has no such numbers): the loader refuses the string with the field's
/// name, and [`input_error`] words it as the CLI words a non-finite value.
const NON_FINITE: &str = "non-finite number";

/// `InputError` with its `field` attribute.
fn input_error(py: Python<'_>, e: &RustInputError) -> PyErr {
    let quoted = format!("invalid type: string \"{NON_FINITE}\", expected f64");
    let message = match e.field() {
        Some(field) if e.message().contains(&quoted) => format!("{field} must be finite"),
        _ => e.message().to_owned(),
    };
    let err = InputError::new_err(message);
    if let Err(set) = err.value(py).setattr("field", e.field()) {
        return set;
    }
    err
}

fn bad(py: Python<'_>, field: &str, detail: impl std::fmt::Display) -> PyErr {
    input_error(py, &RustInputError::at(field, detail))
}

fn plan_error(py: Python<'_>, e: &PlanError) -> PyErr {
    match e {
        PlanError::NoPath | PlanError::NoEscape { .. } => NoPathError::new_err(e.to_string()),
        other => input_error(py, &RustInputError::from_plan(other)),
    }
}

/// A writable float64 NumPy array of `shape` holding `data` (row-major).
fn array<'py>(py: Python<'py>, data: &[f64], shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_ne_bytes()).collect();
    let buffer = PyByteArray::new(py, &bytes);
    py.import("numpy")?
        .call_method1("frombuffer", (buffer, "float64"))?
        .call_method1("reshape", (PyTuple::new(py, shape)?,))
}

/// A Python object (dicts, lists, numbers, NumPy arrays) as JSON; NaN and
/// infinities become [`NON_FINITE`].
fn to_json(obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
    }
    if obj.is_instance_of::<PyFloat>() {
        let x: f64 = obj.extract()?;
        return Ok(
            serde_json::Number::from_f64(x).map_or_else(|| Value::from(NON_FINITE), Value::Number)
        );
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.extract::<String>()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (k, v) in d.iter() {
            map.insert(k.str()?.extract::<String>()?, to_json(&v)?);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        return obj.try_iter()?.map(|x| to_json(&x?)).collect();
    }
    if obj.hasattr("tolist")? {
        // NumPy arrays and scalars.
        return to_json(&obj.call_method0("tolist")?);
    }
    // Anything else (a set, an object) is a type error for the loader.
    Ok(Value::String(obj.repr()?.extract::<String>()?))
}

/// A JSON value as Python objects (through the `json` module: the same
/// numbers the CLI prints).
fn from_json<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

/// `sidestep.plan(scenario, planner=None)` (SPEC §7).
#[pyfunction]
#[pyo3(signature = (scenario, planner = None))]
fn plan<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    planner: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let sc = Scenario::from_value(to_json(scenario)?).map_err(|e| input_error(py, &e))?;
    let kind = planner
        .map(str::parse::<PlannerKind>)
        .transpose()
        .map_err(|e| bad(py, "planner", e))?;
    let report = py
        .detach(|| sc.plan(kind))
        .map_err(|e| plan_error(py, &e))?;
    from_json(py, &report.to_json())
}

/// `sidestep.mpc(problem, solver=None)` (SPEC §7).
#[pyfunction]
#[pyo3(signature = (problem, solver = None))]
fn mpc<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    solver: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let p = MpcProblem::from_value(to_json(problem)?).map_err(|e| input_error(py, &e))?;
    let backend = solver
        .map(|s| files::backend_for(p.form, "solver", Some(s)))
        .transpose()
        .map_err(|e| input_error(py, &e))?;
    let report = py
        .detach(|| p.solve(backend))
        .map_err(|e| input_error(py, &e))?;
    from_json(py, &report.to_json())
}

/// Obstacles from a sequence of `(x, y, radius)` or `(x, y, radius, vx,
/// vy)` rows (tuples, lists or an N × 3 / N × 5 array).
fn obstacles(py: Python<'_>, rows: &Bound<'_, PyAny>) -> PyResult<Vec<Obstacle>> {
    let mut out = Vec::new();
    for (i, row) in rows.try_iter()?.enumerate() {
        let field = format!("obstacles[{i}]");
        let v: Vec<f64> = row?
            .extract()
            .map_err(|_| bad(py, &field, "expected (x, y, radius[, vx, vy]) numbers"))?;
        let o = match v.as_slice() {
            [x, y, r] => Obstacle::new(Point2::new(*x, *y), *r),
            [x, y, r, vx, vy] => Obstacle::new(Point2::new(*x, *y), *r)
                .and_then(|o| o.with_velocity(Vector2::new(*vx, *vy))),
            _ => {
                return Err(bad(
                    py,
                    &field,
                    format!("expected 3 or 5 numbers, got {}", v.len()),
                ));
            }
        };
        out.push(o.map_err(|e| bad(py, &field, e))?);
    }
    Ok(out)
}

fn planner_settings(
    py: Python<'_>,
    shape: Shape,
    sides: usize,
    turn_weight: f64,
    robot_radius: f64,
    hysteresis: f64,
) -> PyResult<PlannerSettings> {
    let s = PlannerSettings {
        shape,
        sides,
        turn_weight,
        robot_radius,
        hysteresis,
        prediction: None,
    };
    s.validate().map_err(|e| plan_error(py, &e))?;
    Ok(s)
}

/// A planned path: points (m × 2 array), length, turn, cost, graph size.
#[pyclass(module = "sidestep", frozen)]
struct Path {
    inner: sidestep::geometry::Path,
    goal_heading: Option<f64>,
    start_heading: f64,
    #[pyo3(get)]
    nodes: usize,
    #[pyo3(get)]
    edges: usize,
}

#[pymethods]
impl Path {
    /// Points from start to goal, an m × 2 array.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self.inner.points.iter().flat_map(|p| [p.x, p.y]).collect();
        array(py, &flat, &[self.inner.points.len(), 2])
    }
    /// The stretches that run along circles (exact discs, SPEC §2.6): a
    /// list of dicts `{"from", "center", "radius", "ccw"}`; the stretch
    /// `points[from]` → `points[from + 1]` follows that circle.
    #[getter]
    fn arcs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for a in &self.inner.arcs {
            let d = PyDict::new(py);
            d.set_item("from", a.from)?;
            d.set_item("center", (a.center.x, a.center.y))?;
            d.set_item("radius", a.radius)?;
            d.set_item("ccw", a.ccw)?;
            list.append(d)?;
        }
        Ok(list)
    }
    /// The point `s` metres along the path (arcs followed; clamped).
    fn point_at(&self, s: f64) -> (f64, f64) {
        let p = self.inner.point_at(s);
        (p.x, p.y)
    }
    /// The direction of travel `s` metres along the path (None for a
    /// single point).
    fn heading_at(&self, s: f64) -> Option<f64> {
        self.inner.heading_at(s)
    }
    /// Points every `step` metres along the path, start and goal included
    /// (an n × 2 array).
    fn sample<'py>(&self, py: Python<'py>, step: f64) -> PyResult<Bound<'py, PyAny>> {
        if !(step.is_finite() && step > 0.0) {
            return Err(bad(
                py,
                "step",
                format!("must be finite and > 0, got {step}"),
            ));
        }
        let pts = self.inner.sample(step);
        let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y]).collect();
        array(py, &flat, &[pts.len(), 2])
    }
    /// Length (m), arcs counted along their circles.
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length
    }
    /// Total absolute turning (rad).
    #[getter]
    fn turn(&self) -> f64 {
        self.inner.turn
    }
    /// Planner cost (length + w · turn).
    #[getter]
    fn cost(&self) -> f64 {
        self.inner.cost
    }
    fn __len__(&self) -> usize {
        self.inner.points.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "Path(points={}, length={:.6}, turn={:.6}, cost={:.6})",
            self.inner.points.len(),
            self.inner.length,
            self.inner.turn,
            self.inner.cost
        )
    }
}

/// A planner (VG, AVG or DAVG) that keeps its buffers between calls.
#[pyclass(module = "sidestep", frozen)]
struct Planner {
    inner: Mutex<Box<dyn sidestep::graph::Planner + Send>>,
    buffer: Mutex<sidestep::geometry::Path>,
}

#[pymethods]
impl Planner {
    #[new]
    #[pyo3(signature = (kind = "davg", *, sides = 10, turn_weight = 0.0, robot_radius = 0.3, hysteresis = 0.0, shape = "polygon"))]
    fn new(
        py: Python<'_>,
        kind: &str,
        sides: usize,
        turn_weight: f64,
        robot_radius: f64,
        hysteresis: f64,
        shape: &str,
    ) -> PyResult<Self> {
        let kind: PlannerKind = kind.parse().map_err(|e| bad(py, "kind", e))?;
        let shape: Shape = shape.parse().map_err(|e| bad(py, "shape", e))?;
        let settings = planner_settings(py, shape, sides, turn_weight, robot_radius, hysteresis)?;
        let inner = kind.build(settings).map_err(|e| plan_error(py, &e))?;
        Ok(Self {
            inner: Mutex::new(inner),
            buffer: Mutex::new(sidestep::geometry::Path::default()),
        })
    }

    /// Plans from `start` (x, y[, theta]) to `goal` (x, y) among
    /// `obstacles`; `goal_theta` asks for an arrival heading; `field`
    /// `(x_min, x_max, y_min, y_max)` keeps the robot's centre in the field
    /// shrunk by the robot's radius and `margin` (SPEC §2.5; `None`:
    /// unbounded).
    #[pyo3(signature = (obstacles, start, goal, goal_theta = None, field = None, margin = 0.0))]
    #[allow(clippy::too_many_arguments)]
    fn plan(
        &self,
        py: Python<'_>,
        obstacles: &Bound<'_, PyAny>,
        start: Vec<f64>,
        goal: (f64, f64),
        goal_theta: Option<f64>,
        field: Option<(f64, f64, f64, f64)>,
        margin: f64,
    ) -> PyResult<Path> {
        let obstacles = self::obstacles(py, obstacles)?;
        let pose = match start.as_slice() {
            [x, y] => Pose::new(*x, *y, 0.0),
            [x, y, t] => Pose::new(*x, *y, *t),
            _ => return Err(bad(py, "start", "expected (x, y) or (x, y, theta)")),
        }
        .map_err(|e| bad(py, "start", e))?;
        let mut query = Query::new(pose, Point2::new(goal.0, goal.1), goal_theta)
            .map_err(|e| plan_error(py, &e))?;
        if let Some((x_min, x_max, y_min, y_max)) = field {
            let field = files::Field {
                x_min,
                x_max,
                y_min,
                y_max,
                margin,
            };
            let radius = self
                .inner
                .lock()
                .map_err(|_| poisoned())?
                .settings()
                .robot_radius;
            let area = field.playable(radius).map_err(|e| input_error(py, &e))?;
            query = query.within(area).map_err(|e| plan_error(py, &e))?;
        }
        let mut planner_guard = self.inner.lock().map_err(|_| poisoned())?;
        let mut path_guard = self.buffer.lock().map_err(|_| poisoned())?;
        let (planner, path) = (&mut *planner_guard, &mut *path_guard);
        let stats = py
            .detach(|| planner.plan_into(&obstacles, &query, path))
            .map_err(|e| plan_error(py, &e))?;
        Ok(Path {
            inner: path.clone(),
            goal_heading: query.goal_heading,
            start_heading: query.start.theta,
            nodes: stats.nodes,
            edges: stats.edges,
        })
    }

    /// The no-go zones (SPEC §2.5) every later plan avoids: a list of
    /// convex polygons, each a list of `(x, y)` vertices (either
    /// orientation); `[]` removes them. Bad zones raise `InputError`
    /// naming `zones[i]`.
    #[setter]
    fn set_zones(&self, py: Python<'_>, zones: Vec<Vec<[f64; 2]>>) -> PyResult<()> {
        let zones = zones
            .iter()
            .enumerate()
            .map(|(i, z)| files::zone(i, z))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| input_error(py, &e))?;
        self.inner.lock().map_err(|_| poisoned())?.set_zones(&zones);
        Ok(())
    }

    /// The zones set, as lists of `(x, y)` vertices (counter-clockwise).
    #[getter]
    fn zones(&self) -> PyResult<Vec<Vec<(f64, f64)>>> {
        let inner = self.inner.lock().map_err(|_| poisoned())?;
        Ok(inner
            .zones()
            .iter()
            .map(|z| z.vertices().iter().map(|p| (p.x, p.y)).collect())
            .collect())
    }

    /// DAVG's active zones of the last plan (0-based), else None.
    #[getter]
    fn active_zones(&self) -> PyResult<Option<Vec<usize>>> {
        Ok(self
            .inner
            .lock()
            .map_err(|_| poisoned())?
            .active_zones()
            .map(<[usize]>::to_vec))
    }

    /// `vg`, `avg` or `davg`.
    #[getter]
    fn kind(&self) -> PyResult<&'static str> {
        Ok(self.inner.lock().map_err(|_| poisoned())?.kind().name())
    }

    /// DAVG's active obstacles of the last plan (0-based), else None.
    #[getter]
    fn active_obstacles(&self) -> PyResult<Option<Vec<usize>>> {
        Ok(self
            .inner
            .lock()
            .map_err(|_| poisoned())?
            .active_obstacles()
            .map(<[usize]>::to_vec))
    }

    /// Forgets the previous plan (its hysteresis).
    fn forget_previous(&self) -> PyResult<()> {
        self.inner.lock().map_err(|_| poisoned())?.forget_previous();
        Ok(())
    }
}

fn poisoned() -> PyErr {
    PyRuntimeError::new_err("a previous call panicked while holding this object")
}

fn model(py: Python<'_>, name: &str, radius: Option<f64>) -> PyResult<Arc<dyn RobotModel>> {
    sidestep::robot::model_by_name(name, radius)
        .map_err(|e| input_error(py, &RustInputError::from_robot(&e)))
}

/// A timed reference (SPEC §3): states `x` ((N + 1) × 3) and inputs `u`
/// (N × input dimension).
#[pyclass(module = "sidestep", frozen)]
struct Reference {
    inner: RustReference,
}

#[pymethods]
impl Reference {
    /// A reference from its arrays.
    #[new]
    fn new(py: Python<'_>, x: Vec<Vec<f64>>, u: Vec<Vec<f64>>) -> PyResult<Self> {
        let n = u.len();
        if n == 0 {
            return Err(bad(py, "u", "the horizon N must be >= 1"));
        }
        if x.len() != n + 1 {
            return Err(bad(
                py,
                "x",
                format!("expected N + 1 = {} states, got {}", n + 1, x.len()),
            ));
        }
        let m = u[0].len();
        let mut xs = Vec::with_capacity(n + 1);
        for (k, s) in x.iter().enumerate() {
            match s.as_slice() {
                [a, b, c] => xs.push([*a, *b, *c]),
                _ => return Err(bad(py, &format!("x[{k}]"), "expected 3 entries")),
            }
        }
        let mut us = Vec::with_capacity(n * m);
        for (k, v) in u.iter().enumerate() {
            if v.len() != m {
                return Err(bad(py, &format!("u[{k}]"), format!("expected {m} entries")));
            }
            us.extend_from_slice(v);
        }
        Ok(Self {
            inner: RustReference {
                x: xs,
                u: us,
                input_dim: m,
            },
        })
    }

    /// States, (N + 1) × 3.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self.inner.x.iter().flatten().copied().collect();
        array(py, &flat, &[self.inner.x.len(), 3])
    }
    /// Inputs, N × input dimension.
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(
            py,
            &self.inner.u,
            &[self.inner.horizon(), self.inner.input_dim],
        )
    }
    /// Horizon N.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.horizon()
    }
}

/// The reference of SPEC §3 along `path` at `v_nom` (m/s), sampled every
/// `dt` (s) over `horizon` steps, for `model`'s inputs.
#[pyfunction]
#[pyo3(signature = (path, *, v_nom = 1.0, dt = 0.25, horizon = 10, model = "humanoid", theta = None))]
fn reference(
    py: Python<'_>,
    path: &Path,
    v_nom: f64,
    dt: f64,
    horizon: usize,
    model: &str,
    theta: Option<f64>,
) -> PyResult<Reference> {
    let m = self::model(py, model, None)?.input_dim();
    for (field, v) in [("v_nom", v_nom), ("dt", dt)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(py, field, format!("must be finite and > 0, got {v}")));
        }
    }
    if horizon == 0 {
        return Err(bad(py, "horizon", "must be >= 1"));
    }
    let theta = theta.unwrap_or(path.start_heading);
    Ok(Reference {
        inner: RustReference::along_path(
            &path.inner,
            path.goal_heading,
            theta,
            &Sampling {
                v_nom,
                dt,
                horizon,
                input_dim: m,
            },
        ),
    })
}

/// An MPC solution: status, J, inputs, predicted states, slacks.
#[pyclass(module = "sidestep", frozen)]
struct Solution {
    inner: sidestep::mpc::MpcSolution,
}

#[pymethods]
impl Solution {
    /// `solved`, `almost_solved`, `max_iterations`, ….
    #[getter]
    fn status(&self) -> &'static str {
        self.inner.status.name()
    }
    /// Whether the status counts as a success (solved or almost solved).
    #[getter]
    fn success(&self) -> bool {
        self.inner.status.is_success()
    }
    /// J of SPEC §5 at the returned point.
    #[getter]
    fn objective(&self) -> f64 {
        self.inner.objective
    }
    /// Solver iterations.
    #[getter]
    fn iterations(&self) -> u32 {
        self.inner.iterations
    }
    /// Solve time (s).
    #[getter]
    fn solve_time(&self) -> f64 {
        self.inner.solve_time.as_secs_f64()
    }
    /// Inputs u_0..u_{N−1}, N × input dimension.
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(
            py,
            &self.inner.u,
            &[self.inner.x.len(), self.inner.input_dim()],
        )
    }
    /// Predicted states X_1..X_N, N × 3.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self.inner.x.iter().flatten().copied().collect();
        array(py, &flat, &[self.inner.x.len(), 3])
    }
    /// One slack per input obstacle.
    #[getter]
    fn slack<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(py, &self.inner.slack, &[self.inner.slack.len()])
    }
    /// The slacks of F's sides `[δ_W, δ_E, δ_S, δ_N]` (m; zeros without a
    /// field).
    #[getter]
    fn field_slack<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(py, &self.inner.field_slack, &[4])
    }
    /// One slack per zone (m; 0 for zones out of range).
    #[getter]
    fn zone_slack<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(py, &self.inner.zone_slack, &[self.inner.zone_slack.len()])
    }
    fn __repr__(&self) -> String {
        format!(
            "Solution(status={:?}, objective={:.6}, iterations={})",
            self.status(),
            self.inner.objective,
            self.inner.iterations
        )
    }
}

/// `warm_start`: a name, or the seconds between two solves
/// (`WarmStart::Advance`).
#[derive(FromPyObject)]
enum WarmArg {
    Seconds(f64),
    Name(String),
}

/// A cf-MPC tracker (either form, any backend), warm-started between
/// solves.
#[pyclass(module = "sidestep", frozen)]
struct Tracker {
    inner: Mutex<Box<dyn sidestep::mpc::Tracker>>,
}

#[pymethods]
impl Tracker {
    #[new]
    #[pyo3(signature = (backend = "dense", *, model = "humanoid", radius = None, horizon = 10, dt = 0.25,
                        q = (10.0, 10.0, 1.0), r = None, rho = 1000.0, u_min = None, u_max = None,
                        obstacle_range = 3.0, max_obstacles = 8, warm_start = None,
                        tolerance = None, max_iter = None, time_limit = None,
                        field = None, margin = 0.0, zones = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        backend: &str,
        model: &str,
        radius: Option<f64>,
        horizon: usize,
        dt: f64,
        q: (f64, f64, f64),
        r: Option<Vec<f64>>,
        rho: f64,
        u_min: Option<Vec<f64>>,
        u_max: Option<Vec<f64>>,
        obstacle_range: f64,
        max_obstacles: usize,
        warm_start: Option<WarmArg>,
        tolerance: Option<f64>,
        max_iter: Option<u32>,
        time_limit: Option<f64>,
        field: Option<(f64, f64, f64, f64)>,
        margin: f64,
        zones: Option<Vec<Vec<[f64; 2]>>>,
    ) -> PyResult<Self> {
        if let Some(t) = tolerance.filter(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(bad(
                py,
                "tolerance",
                format!("must be finite and > 0, got {t}"),
            ));
        }
        if max_iter == Some(0) {
            return Err(bad(py, "max_iter", "must be >= 1"));
        }
        let time_limit = time_limit
            .map(|s| {
                std::time::Duration::try_from_secs_f64(s).map_err(|_| {
                    bad(
                        py,
                        "time_limit",
                        format!("must be finite and >= 0, got {s}"),
                    )
                })
            })
            .transpose()?;
        let backend: Backend = backend
            .parse::<Backend>()
            .map_err(|e| bad(py, "backend", e))?
            .with_limits(tolerance, max_iter, time_limit);
        let robot = self::model(py, model, radius)?;
        // SPEC §5.1, as an MPC file has them: F is the field shrunk by the
        // robot's radius and `margin`; the zones are validated as a
        // scenario's.
        let boundary = sidestep::mpc::Boundary {
            field: field
                .map(|(x_min, x_max, y_min, y_max)| {
                    let f = files::Field {
                        x_min,
                        x_max,
                        y_min,
                        y_max,
                        margin,
                    };
                    f.playable(robot.radius())
                })
                .transpose()
                .map_err(|e| input_error(py, &e))?,
            zones: zones
                .unwrap_or_default()
                .iter()
                .enumerate()
                .map(|(i, z)| files::zone(i, z))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| input_error(py, &e))?,
        };
        let m = robot.input_dim();
        let defaults = robot.default_bounds();
        let bounds = Bounds::new(
            u_min.unwrap_or_else(|| defaults.min().to_vec()),
            u_max.unwrap_or_else(|| defaults.max().to_vec()),
        )
        .map_err(|e| input_error(py, &RustInputError::from_robot(&e)))?;
        let settings = MpcSettings {
            horizon,
            dt,
            q: [q.0, q.1, q.2],
            r: r.unwrap_or_else(|| vec![0.1; m]),
            rho,
            bounds,
            obstacle_range,
            max_obstacles,
            boundary,
            warm_start: match warm_start.unwrap_or(WarmArg::Name("shift".into())) {
                WarmArg::Seconds(t) => WarmStart::Advance(t),
                WarmArg::Name(name) => match name.as_str() {
                    "shift" => WarmStart::Shift,
                    "keep" => WarmStart::Keep,
                    "off" => WarmStart::Off,
                    other => {
                        return Err(bad(
                            py,
                            "warm_start",
                            format!(
                                "unknown {other:?} (expected shift, keep, off or the seconds \
                                 between solves)"
                            ),
                        ));
                    }
                },
            },
        };
        let mpc_error = |e: &sidestep::mpc::MpcError| input_error(py, &RustInputError::from_mpc(e));
        settings
            .validate(robot.as_ref())
            .map_err(|e| mpc_error(&e))?;
        let inner = backend.build(robot, settings).map_err(|e| mpc_error(&e))?;
        Ok(Self {
            inner: Mutex::new(inner),
        })
    }

    /// One tick from state `x0` (x, y, theta) along `reference` among
    /// `obstacles` (rows as for `Planner.plan`).
    fn solve(
        &self,
        py: Python<'_>,
        x0: [f64; 3],
        reference: &Reference,
        obstacles: &Bound<'_, PyAny>,
    ) -> PyResult<Solution> {
        let obstacles = self::obstacles(py, obstacles)?;
        let mut guard = self.inner.lock().map_err(|_| poisoned())?;
        let tracker = &mut *guard;
        let solution = py
            .detach(|| tracker.solve(&x0, &reference.inner, &obstacles).cloned())
            .map_err(|e| input_error(py, &RustInputError::from_mpc(&e)))?;
        Ok(Solution { inner: solution })
    }

    /// Forgets the previous solution: the next solve starts cold.
    fn forget_warm_start(&self) -> PyResult<()> {
        self.inner
            .lock()
            .map_err(|_| poisoned())?
            .forget_warm_start();
        Ok(())
    }

    /// `linear` or `nonlinear`.
    #[getter]
    fn form(&self) -> PyResult<&'static str> {
        Ok(self.inner.lock().map_err(|_| poisoned())?.form().name())
    }

    /// The backend's name.
    #[getter]
    fn backend(&self) -> PyResult<&'static str> {
        Ok(self.inner.lock().map_err(|_| poisoned())?.backend_name())
    }
}

/// A histogram's counts and exact maximum (ns), as plain Python data that
/// pickles and travels between processes.
type Ticks = (Vec<u32>, u64);

fn ticks_of(h: &TickHistogram) -> Ticks {
    let ns = u64::try_from(h.max().as_nanos()).unwrap_or(u64::MAX);
    (h.counts().to_vec(), ns)
}

fn histogram(py: Python<'_>, at: &str, t: &Ticks) -> PyResult<TickHistogram> {
    TickHistogram::from_counts(&t.0, Duration::from_nanos(t.1)).ok_or_else(|| {
        bad(
            py,
            at,
            "not a tick histogram (counts per bin and the maximum)",
        )
    })
}

/// One stack's episodes: its label, the records in seed order, and its
/// ticks pooled on the wall and on the thread's CPU clock.
type Group<'py> = (String, Bound<'py, PyAny>, Ticks, Ticks);

/// A stack's records brought back from blocks run elsewhere: its label,
/// the records, and each block's wall and CPU ticks.
type Pooled<'py> = (String, Bound<'py, PyAny>, Vec<(Ticks, Ticks)>);

/// `sidestep bench` from Python: runs the benchmark `spec` (a dict as
/// [`sidestep::bench::BenchSpec::from_value`] reads it) and writes the
/// report folder `out`; returns the paths written. Bad input raises
/// `InputError` naming the field (`backends[1]`). The GIL is released while
/// it runs; allocations are not counted (a Python process's allocator is
/// its own).
#[pyfunction]
#[pyo3(signature = (spec, out, command))]
fn _bench(
    py: Python<'_>,
    spec: &Bound<'_, PyAny>,
    out: &str,
    command: &str,
) -> PyResult<Vec<String>> {
    let spec =
        sidestep::bench::BenchSpec::from_value(to_json(spec)?).map_err(|e| input_error(py, &e))?;
    let out = std::path::PathBuf::from(out);
    let result = py.detach(|| {
        let mut results = sidestep::bench::run(&spec, None, &mut |_| {})?;
        results.command = command.to_owned();
        sidestep::bench::report::write(&results, &out)
            .map_err(|e| RustInputError::at("out", format!("{}: {e}", out.display())))
    });
    let files = result.map_err(|e| input_error(py, &e))?;
    Ok(files.iter().map(|f| f.display().to_string()).collect())
}

/// Validates a run (`sidestep.runs.RunSpec`: family and stack settings);
/// bad input raises `InputError` naming the field.
#[pyfunction]
fn _validate(py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<()> {
    RunSpec::from_value(to_json(spec)?).map_err(|e| input_error(py, &e))?;
    Ok(())
}

/// Episodes `seed .. seed + episodes` of the run `spec` (a dict, as
/// [`RunSpec::from_value`] reads it): with `compare` for every stack of
/// `sidestep sim --compare`, on `threads` threads (all cores when `None`).
/// One group per stack.
#[pyfunction]
#[pyo3(signature = (spec, seed, episodes, *, compare = false, threads = None))]
fn _simulate<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    seed: u64,
    episodes: u64,
    compare: bool,
    threads: Option<usize>,
) -> PyResult<Vec<Group<'py>>> {
    let run = RunSpec::from_value(to_json(spec)?).map_err(|e| input_error(py, &e))?;
    if seed.checked_add(episodes).is_none() {
        return Err(bad(py, "episodes", "seed + episodes must fit in 64 bits"));
    }
    let stacks = if compare {
        runs::ablations(&run.stack)
    } else {
        vec![(run.label(), run.stack.clone())]
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("no thread pool: {e}")))?;
    let results = py.detach(|| {
        pool.install(|| {
            stacks
                .iter()
                .map(|(_, stack)| {
                    monte_carlo_in(
                        stack,
                        &Perception::default(),
                        episodes,
                        seed,
                        &run.family,
                        &|| {},
                    )
                })
                .collect::<Result<Vec<_>, _>>()
        })
    });
    let results = results.map_err(|e| sim_error(py, &e))?;
    let mut groups = Vec::with_capacity(stacks.len());
    for ((label, _), reports) in stacks.into_iter().zip(results) {
        let records: Vec<Value> = reports
            .iter()
            .zip(seed..)
            .map(|(r, s)| files::episode_record(s, r))
            .collect();
        let summary = Summary::of(&reports);
        groups.push((
            label,
            from_json(py, &Value::Array(records))?,
            ticks_of(&summary.ticks),
            ticks_of(&summary.cpu_ticks),
        ));
    }
    Ok(groups)
}

/// The summary table `sidestep sim` prints for `groups` (label, records,
/// and for each block of them the wall and CPU ticks): the same numbers,
/// the histograms of the blocks merged; with `compare`, the column of
/// records that are the first group's run bit for bit.
#[pyfunction]
#[pyo3(signature = (groups, *, compare = false))]
fn _table(py: Python<'_>, groups: Vec<Pooled<'_>>, compare: bool) -> PyResult<String> {
    let mut rows = Vec::with_capacity(groups.len());
    let mut all_records: Vec<Vec<Value>> = Vec::with_capacity(groups.len());
    for (g, (label, records, blocks)) in groups.iter().enumerate() {
        let records: Vec<Value> = match to_json(records)? {
            Value::Array(v) => v,
            _ => {
                return Err(bad(
                    py,
                    &format!("groups[{g}].records"),
                    "must be a list of records",
                ));
            }
        };
        let outcomes = records
            .iter()
            .enumerate()
            .map(|(i, r)| runs::outcome_of_record(r, &format!("groups[{g}].records[{i}]")))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| input_error(py, &e))?;
        let (mut wall, mut cpu) = <(TickHistogram, TickHistogram)>::default();
        for (b, (w, c)) in blocks.iter().enumerate() {
            wall.merge(&histogram(py, &format!("groups[{g}].ticks[{b}]"), w)?);
            cpu.merge(&histogram(py, &format!("groups[{g}].ticks[{b}]"), c)?);
        }
        rows.push((label.clone(), Summary::pool(&outcomes, wall, cpu)));
        all_records.push(records);
    }
    let same: Vec<usize> = all_records
        .iter()
        .map(|records| {
            records
                .iter()
                .zip(all_records.first().into_iter().flatten())
                .filter(|(r, o)| runs::same_run(r, o))
                .count()
        })
        .collect();
    Ok(runs::table(&rows, compare.then_some(same.as_slice())))
}

fn sim_error(py: Python<'_>, e: &sidestep::sim::SimError) -> PyErr {
    bad(py, "backend", e)
}

/// The extension module.
#[pymodule]
fn _sidestep(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("NoPathError", py.get_type::<NoPathError>())?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(mpc, m)?)?;
    m.add_function(wrap_pyfunction!(reference, m)?)?;
    m.add_function(wrap_pyfunction!(_validate, m)?)?;
    m.add_function(wrap_pyfunction!(_bench, m)?)?;
    m.add_function(wrap_pyfunction!(_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(_table, m)?)?;
    m.add_class::<Planner>()?;
    m.add_class::<Path>()?;
    m.add_class::<Reference>()?;
    m.add_class::<Tracker>()?;
    m.add_class::<Solution>()?;
    Ok(())
}
