//! Scripted control for headless rollouts: a JSON list of timed commands,
//! each holding until the next.
//!
//! ```json
//! {"duration_s": 30, "commands": [
//!   {"at_s": 0, "move": [0, 1], "turn": 0, "gait": "trot"},
//!   {"at_s": 6, "move": [0, 0], "action": "sit"}]}
//! ```
//!
//! A command is the complete control state: an absent `move` is `[0, 0]`,
//! `turn` 0, `gait` `pace` (no modifier key), `action` none.

use std::path::{Path, PathBuf};

use glam::Vec2;
use motion::Action;
use serde_json::{Map, Value};

use crate::input::{ControlSignal, Gait};

#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{origin}: not valid JSON: {message}")]
    Json { origin: String, message: String },
    #[error("{origin}: `{field}`: {message}")]
    Field { origin: String, field: String, message: String },
}

/// One timed command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub at_s: f32,
    pub signal: ControlSignal,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    duration_s: f32,
    commands: Vec<Command>,
}

const ORIGIN: &str = "script";

/// Longest script: one hour of simulated time (216 000 frames at 60 Hz; a
/// rollout CSV of about 100 MB). Longer runs are several scripts.
pub const MAX_SCRIPT_DURATION_S: f32 = 3600.0;

/// Largest script file read (bytes).
pub const MAX_SCRIPT_BYTES: u64 = 16 << 20;

impl Script {
    pub fn new(duration_s: f32, commands: Vec<Command>) -> Self {
        Self { duration_s, commands }
    }

    pub fn from_json_str(text: &str) -> Result<Script, ScriptError> {
        parse(text, ORIGIN)
    }

    pub fn read(path: impl AsRef<Path>) -> Result<Script, ScriptError> {
        use std::io::Read;
        let path = path.as_ref();
        let io = |source| ScriptError::Io { path: path.to_path_buf(), source };
        let mut bytes = Vec::new();
        std::fs::File::open(path).map_err(io)?.take(MAX_SCRIPT_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
        let origin = path.display().to_string();
        if bytes.len() as u64 > MAX_SCRIPT_BYTES {
            return Err(ScriptError::Field {
                origin,
                field: "(file)".into(),
                message: format!("larger than {MAX_SCRIPT_BYTES} bytes, the most a script may have"),
            });
        }
        let text = String::from_utf8(bytes)
            .map_err(|e| ScriptError::Json { origin: origin.clone(), message: format!("not UTF-8 ({e})") })?;
        parse(&text, &origin)
    }

    pub fn duration_s(&self) -> f32 {
        self.duration_s
    }

    pub fn commands(&self) -> &[Command] {
        &self.commands
    }

    /// The command in force at `t_s` (the last one with `at_s ≤ t_s`); idle
    /// before the first.
    pub fn signal_at(&self, t_s: f32) -> ControlSignal {
        // Commands are sorted (checked on parse), so the last match is the latest.
        let i = self.commands.partition_point(|c| c.at_s <= t_s);
        if i == 0 { ControlSignal::IDLE } else { self.commands[i - 1].signal }
    }
}

fn parse(text: &str, origin: &str) -> Result<Script, ScriptError> {
    let field_err = |field: &str, message: String| ScriptError::Field {
        origin: origin.to_string(),
        field: field.to_string(),
        message,
    };
    let root: Value = serde_json::from_str(text)
        .map_err(|e| ScriptError::Json { origin: origin.to_string(), message: e.to_string() })?;
    let obj = root
        .as_object()
        .ok_or_else(|| field_err("(top level)", format!("expected an object, found {}", kind(&root))))?;
    check_keys(obj, &["duration_s", "commands"], "", &field_err)?;
    let duration_s = number(obj.get("duration_s"), "duration_s", &field_err)?
        .ok_or_else(|| field_err("duration_s", "is required (seconds, > 0)".into()))?;
    if !(duration_s > 0.0 && duration_s <= MAX_SCRIPT_DURATION_S as f64) {
        return Err(field_err(
            "duration_s",
            format!("expected seconds > 0 and at most {MAX_SCRIPT_DURATION_S} (one hour), found {}", show(duration_s)),
        ));
    }
    let duration_s = duration_s as f32;
    let list = match obj.get("commands") {
        None => return Err(field_err("commands", "is required (a list of commands)".into())),
        Some(Value::Array(a)) => a,
        Some(other) => return Err(field_err("commands", format!("expected a list, found {}", kind(other)))),
    };
    let mut commands = Vec::with_capacity(list.len());
    let mut last_at = 0.0f32;
    for (i, c) in list.iter().enumerate() {
        let at = |f: &str| format!("commands[{i}].{f}");
        let obj = c
            .as_object()
            .ok_or_else(|| field_err(&format!("commands[{i}]"), format!("expected an object, found {}", kind(c))))?;
        check_keys(obj, &["at_s", "move", "turn", "gait", "action"], &format!("commands[{i}]."), &field_err)?;
        let at_s = number(obj.get("at_s"), &at("at_s"), &field_err)?
            .ok_or_else(|| field_err(&at("at_s"), "is required (seconds from the start)".into()))?;
        if !(at_s >= 0.0 && at_s <= MAX_SCRIPT_DURATION_S as f64) {
            return Err(field_err(
                &at("at_s"),
                format!("expected seconds from 0 to {MAX_SCRIPT_DURATION_S}, found {}", show(at_s)),
            ));
        }
        let at_s = at_s as f32;
        if at_s < last_at {
            return Err(field_err(
                &at("at_s"),
                format!("commands must be in time order: {at_s} comes after {last_at}"),
            ));
        }
        last_at = at_s;
        let move_dir = match obj.get("move") {
            None => Vec2::ZERO,
            Some(Value::Array(a)) if a.len() == 2 => {
                let x = in_unit(
                    number(Some(&a[0]), &at("move[0]"), &field_err)?.unwrap_or(0.0),
                    &at("move[0]"),
                    &field_err,
                )?;
                let y = in_unit(
                    number(Some(&a[1]), &at("move[1]"), &field_err)?.unwrap_or(0.0),
                    &at("move[1]"),
                    &field_err,
                )?;
                Vec2::new(x, y)
            }
            Some(other) => {
                return Err(field_err(&at("move"), format!("expected [x, y] with x, y in [-1, 1], found {other}")));
            }
        };
        let turn = match number(obj.get("turn"), &at("turn"), &field_err)? {
            None => 0.0,
            Some(t) => in_unit(t, &at("turn"), &field_err)?,
        };
        let gait = match obj.get("gait") {
            None => Gait::default(),
            Some(Value::String(s)) => Gait::from_name(s)
                .ok_or_else(|| field_err(&at("gait"), format!("expected walk, pace, trot or canter, found \"{s}\"")))?,
            Some(other) => {
                return Err(field_err(&at("gait"), format!("expected walk, pace, trot or canter, found {other}")));
            }
        };
        let action = match obj.get("action") {
            None | Some(Value::Null) => None,
            Some(Value::String(s)) => Some(match s.as_str() {
                "jump" => Action::Jump,
                "sit" => Action::Sit,
                "stand" => Action::Stand,
                "lie" => Action::Lie,
                _ => {
                    return Err(field_err(&at("action"), format!("expected jump, sit, stand or lie, found \"{s}\"")));
                }
            }),
            Some(other) => {
                return Err(field_err(&at("action"), format!("expected jump, sit, stand or lie, found {other}")));
            }
        };
        commands.push(Command { at_s, signal: ControlSignal { move_dir, turn, gait, action } });
    }
    Ok(Script { duration_s, commands })
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "an object",
    }
}

fn check_keys(
    obj: &Map<String, Value>,
    allowed: &[&str],
    prefix: &str,
    err: &impl Fn(&str, String) -> ScriptError,
) -> Result<(), ScriptError> {
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(err(&format!("{prefix}{k}"), format!("unknown field (expected one of {})", allowed.join(", ")))),
        None => Ok(()),
    }
}

fn number(
    v: Option<&Value>,
    field: &str,
    err: &impl Fn(&str, String) -> ScriptError,
) -> Result<Option<f64>, ScriptError> {
    match v {
        None => Ok(None),
        // Kept as f64 until range-checked: 1e308 is "too long", not "inf".
        Some(Value::Number(n)) => Ok(n.as_f64()),
        Some(other) => Err(err(field, format!("expected a number, found {}", kind(other)))),
    }
}

/// A number as a message shows it: `1e308`, not 309 digits.
fn show(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e7).contains(&x.abs()) { format!("{x:e}") } else { format!("{x}") }
}

fn in_unit(x: f64, field: &str, err: &impl Fn(&str, String) -> ScriptError) -> Result<f32, ScriptError> {
    if (-1.0..=1.0).contains(&x) {
        Ok(x as f32)
    } else {
        Err(err(field, format!("expected a value in [-1, 1], found {}", show(x))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_issue_example() {
        let s = Script::from_json_str(
            r#"{"duration_s": 30, "commands": [{"at_s": 0, "move": [0, 1], "turn": 0, "gait": "trot"},
                {"at_s": 6, "move": [0, 0], "action": "sit"}]}"#,
        )
        .unwrap();
        assert_eq!(s.duration_s(), 30.0);
        assert_eq!(s.signal_at(0.0).gait, Gait::Trot);
        assert_eq!(s.signal_at(5.99).move_dir, Vec2::new(0.0, 1.0));
        let sit = s.signal_at(6.0);
        assert_eq!((sit.action, sit.move_dir, sit.gait), (Some(Action::Sit), Vec2::ZERO, Gait::Pace));
        assert_eq!(s.signal_at(100.0).action, Some(Action::Sit));
    }

    #[test]
    fn idle_before_the_first_command() {
        let s = Script::from_json_str(r#"{"duration_s": 5, "commands": [{"at_s": 2, "move": [1, 0]}]}"#).unwrap();
        assert_eq!(s.signal_at(1.0), ControlSignal::IDLE);
        assert_eq!(s.signal_at(2.5).move_dir, Vec2::X);
    }

    fn error_of(text: &str) -> String {
        Script::from_json_str(text).unwrap_err().to_string()
    }

    #[test]
    fn malformed_scripts_name_the_field() {
        let cases = [
            (r#"{"commands": []}"#, "`duration_s`"),
            (r#"{"duration_s": -1, "commands": []}"#, "`duration_s`"),
            (r#"{"duration_s": 5}"#, "`commands`"),
            (r#"{"duration_s": 5, "commands": {}}"#, "`commands`"),
            (r#"{"duration_s": 5, "commands": [{"move": [0, 1]}]}"#, "`commands[0].at_s`"),
            (r#"{"duration_s": 5, "commands": [{"at_s": 0, "move": [0, 2]}]}"#, "`commands[0].move[1]`"),
            (r#"{"duration_s": 5, "commands": [{"at_s": 0, "move": [0]}]}"#, "`commands[0].move`"),
            (r#"{"duration_s": 5, "commands": [{"at_s": 0, "turn": "left"}]}"#, "`commands[0].turn`"),
            (r#"{"duration_s": 5, "commands": [{"at_s": 0}, {"at_s": 1, "gait": "gallop"}]}"#, "`commands[1].gait`"),
            (r#"{"duration_s": 5, "commands": [{"at_s": 0, "action": "fly"}]}"#, "`commands[0].action`"),
            (r#"{"duration_s": 5, "commands": [{"at_s": 0, "speed": 3}]}"#, "`commands[0].speed`"),
            (r#"{"duration_s": 5, "commands": [{"at_s": 2}, {"at_s": 1}]}"#, "`commands[1].at_s`"),
        ];
        for (text, field) in cases {
            let e = error_of(text);
            assert!(e.contains(field), "{text}: error `{e}` does not name {field}");
        }
        assert!(error_of("{not json").contains("not valid JSON"));
        assert!(
            error_of("{\"duration_s\": 5, \"commands\": [{\"at_s\": 0, \"gait\": \"gallop\"}]}").contains("gallop")
        );
    }

    #[test]
    fn reading_a_missing_file_names_it() {
        let e = Script::read("/nonexistent/tour.json").unwrap_err().to_string();
        assert!(e.contains("/nonexistent/tour.json"), "{e}");
    }
}
