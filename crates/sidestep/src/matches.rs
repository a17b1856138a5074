//! Match files for the simulator (`sidestep sim --scenario FILE`): a
//! closed-loop scenario as JSON — field, start, goal, opponents with their
//! behaviours, timing — parsed and validated like the SPEC §6 files, with
//! errors that name the field.
//!
//! ```
//! use sidestep::matches::{from_json, to_json};
//!
//! let text = r#"{
//!     "start": {"x": -5.5, "y": 0.0},
//!     "goal": {"x": 5.5, "y": 0.0},
//!     "opponents": [
//!         {"x": 0.0, "y": 0.1, "radius": 0.3, "behaviour": "static"},
//!         {"x": 1.0, "y": 3.0, "radius": 0.3, "behaviour": "interceptor", "max_speed": 0.3}
//!     ]
//! }"#;
//! let scenario = from_json(text)?;
//! assert_eq!(scenario.opponents.len(), 2);
//! // Written back, it reads the same.
//! assert_eq!(from_json(&to_json(&scenario).to_string())?, scenario);
//! # Ok::<(), sidestep::files::InputError>(())
//! ```

use crate::files::{Field, InputError, PoseSpec, finite, parse_json};
use serde::Deserialize;
use serde_json::{Value, json};
use sidestep_geometry::Vector2;
use sidestep_sim::{Behaviour, Opponent, Scenario};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct OpponentSpec {
    x: f64,
    y: f64,
    radius: f64,
    behaviour: String,
    #[serde(default)]
    vx: Option<f64>,
    #[serde(default)]
    vy: Option<f64>,
    #[serde(default)]
    max_speed: Option<f64>,
    #[serde(default)]
    speed: Option<f64>,
    #[serde(default)]
    turn_sigma: Option<f64>,
    #[serde(default)]
    period: Option<f64>,
    #[serde(default)]
    duty: Option<f64>,
    #[serde(default)]
    ahead: Option<f64>,
    #[serde(default)]
    delay: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MatchFile {
    #[serde(default)]
    field: Option<Field>,
    start: PoseSpec,
    goal: PoseSpec,
    opponents: Vec<OpponentSpec>,
    #[serde(default)]
    tick: Option<f64>,
    #[serde(default)]
    max_time: Option<f64>,
    #[serde(default)]
    goal_tolerance: Option<f64>,
    #[serde(default)]
    zones: Option<Vec<crate::files::ZoneSpec>>,
}

/// `field` finite and `> 0` (or `>= 0` when `zero_ok`).
fn positive(field: &str, v: f64, zero_ok: bool) -> Result<f64, InputError> {
    if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
        Ok(v)
    } else {
        let rule = if zero_ok { ">= 0" } else { "> 0" };
        Err(InputError::new(
            field,
            format!("{field} must be finite and {rule}, got {v}"),
        ))
    }
}

fn opponent(i: usize, o: &OpponentSpec) -> Result<Opponent, InputError> {
    let at = |name: &str| format!("opponents[{i}].{name}");
    let need = |name: &str, v: Option<f64>| {
        v.ok_or_else(|| {
            InputError::new(
                at(name),
                format!("{}: required for the behaviour {}", at(name), o.behaviour),
            )
        })
    };
    let behaviour = match o.behaviour.as_str() {
        "static" => Behaviour::Static,
        "constant_velocity" => Behaviour::ConstantVelocity,
        "interceptor" => Behaviour::Interceptor {
            max_speed: positive(&at("max_speed"), need("max_speed", o.max_speed)?, true)?,
        },
        "random_walk" => Behaviour::RandomWalk {
            speed: positive(&at("speed"), need("speed", o.speed)?, true)?,
            turn_sigma: positive(&at("turn_sigma"), need("turn_sigma", o.turn_sigma)?, true)?,
        },
        "flasher" => {
            let duty = need("duty", o.duty)?;
            if !(duty > 0.0 && duty <= 1.0) {
                return Err(InputError::new(
                    at("duty"),
                    format!("{} must be in (0, 1], got {duty}", at("duty")),
                ));
            }
            Behaviour::Flasher {
                period: positive(&at("period"), need("period", o.period)?, false)?,
                duty,
            }
        }
        "stopper" => Behaviour::Stopper {
            speed: positive(&at("speed"), need("speed", o.speed)?, true)?,
            ahead: positive(&at("ahead"), need("ahead", o.ahead)?, true)?,
        },
        "ambush" => Behaviour::Ambush {
            delay: positive(&at("delay"), need("delay", o.delay)?, true)?,
            ahead: positive(&at("ahead"), need("ahead", o.ahead)?, true)?,
        },
        other => {
            return Err(InputError::at(
                &at("behaviour"),
                format!(
                    "unknown behaviour {other:?} (expected static, constant_velocity, interceptor, random_walk, flasher, stopper or ambush)"
                ),
            ));
        }
    };
    let mut opp = Opponent::new(
        finite(&at("x"), o.x)?,
        finite(&at("y"), o.y)?,
        positive(&at("radius"), o.radius, false)?,
        behaviour,
    );
    opp.velocity = Vector2::new(
        finite(&at("vx"), o.vx.unwrap_or(0.0))?,
        finite(&at("vy"), o.vy.unwrap_or(0.0))?,
    );
    Ok(opp)
}

/// Parses and validates a match file.
///
/// # Errors
/// [`InputError`] naming the field.
pub fn from_json(text: &str) -> Result<Scenario, InputError> {
    let f: MatchFile = parse_json(text)?;
    let defaults = Scenario::crossing(Vec::new());
    let field = f.field.unwrap_or_default();
    let rect = field.rect()?;
    if field.margin != 0.0 {
        return Err(InputError::at(
            "field.margin",
            "the simulator keeps the robot's disc on the field (margin 0)",
        ));
    }
    let start = f.start.pose("start")?;
    let goal = f.goal.point("goal")?;
    if f.goal.theta.is_some() {
        return Err(InputError::at(
            "goal.theta",
            "a match's goal is the ball: it has no heading",
        ));
    }
    let opponents = f
        .opponents
        .iter()
        .enumerate()
        .map(|(i, o)| opponent(i, o))
        .collect::<Result<_, _>>()?;
    Ok(Scenario {
        field: sidestep_sim::Field {
            min: rect.min(),
            max: rect.max(),
        },
        start,
        goal,
        opponents,
        tick: positive("tick", f.tick.unwrap_or(defaults.tick), false)?,
        max_time: positive("max_time", f.max_time.unwrap_or(defaults.max_time), false)?,
        goal_tolerance: positive(
            "goal_tolerance",
            f.goal_tolerance.unwrap_or(defaults.goal_tolerance),
            false,
        )?,
        zones: crate::files::zones(f.zones.as_deref().unwrap_or_default())?,
    })
}

/// A scenario as a match file ([`from_json`] reads it back equal).
#[must_use]
pub fn to_json(s: &Scenario) -> Value {
    let opponents: Vec<Value> = s
        .opponents
        .iter()
        .map(|o| {
            let mut v = json!({
                "x": o.position.x, "y": o.position.y, "radius": o.radius,
                "vx": o.velocity.x, "vy": o.velocity.y,
            });
            let (name, extra) = match o.behaviour {
                Behaviour::Static => ("static", json!({})),
                Behaviour::ConstantVelocity => ("constant_velocity", json!({})),
                Behaviour::Interceptor { max_speed } => {
                    ("interceptor", json!({ "max_speed": max_speed }))
                }
                Behaviour::RandomWalk { speed, turn_sigma } => (
                    "random_walk",
                    json!({ "speed": speed, "turn_sigma": turn_sigma }),
                ),
                Behaviour::Flasher { period, duty } => {
                    ("flasher", json!({ "period": period, "duty": duty }))
                }
                Behaviour::Stopper { speed, ahead } => {
                    ("stopper", json!({ "speed": speed, "ahead": ahead }))
                }
                Behaviour::Ambush { delay, ahead } => {
                    ("ambush", json!({ "delay": delay, "ahead": ahead }))
                }
            };
            v["behaviour"] = json!(name);
            if let (Some(v), Value::Object(extra)) = (v.as_object_mut(), extra) {
                v.extend(extra);
            }
            v
        })
        .collect();
    json!({
        "field": {
            "x_min": s.field.min.x, "x_max": s.field.max.x,
            "y_min": s.field.min.y, "y_max": s.field.max.y,
        },
        "start": {"x": s.start.position.x, "y": s.start.position.y, "theta": s.start.theta},
        "goal": {"x": s.goal.x, "y": s.goal.y},
        "opponents": opponents,
        "tick": s.tick,
        "max_time": s.max_time,
        "goal_tolerance": s.goal_tolerance,
        "zones": s.zones.iter().map(|z| {
            json!({"vertices": z.vertices().iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()})
        }).collect::<Vec<_>>(),
    })
}
