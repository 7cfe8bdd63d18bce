//! Configurations given as JSON text, parsed so that an error names the key path, the value
//! and what the key allows.
//!
//! serde's own messages point into the text ("invalid value: integer `-1`, expected u8 at
//! line 1 column 16"), and Python's `json.dumps` writes `NaN` and `Infinity`, which are not
//! JSON at all ("expected value at line 1 column 32"). [`parse`] reads the text into a JSON
//! value first, then into the configuration structure, tracking the key path of both steps
//! (`serde_path_to_error`), and reports the first bad value as
//! `grasp.force = -1: expected an integer in 0..=255`. Every user-facing configuration that
//! arrives as JSON text (the task, the physics, the V-HACD parameters) goes through it.

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;
use serde_path_to_error::Segment;
use thiserror::Error;

/// Longest value shown in an error, in characters; longer ones are cut with an ellipsis.
const SHOWN_VALUE_CHARS: usize = 80;

/// A configuration text that does not parse into its structure: where, what and what is
/// allowed instead.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub struct ConfigJsonError {
    /// Key path of the bad value (`grasp.force`, `scene.home[2]`); empty for the whole text.
    pub path: String,
    /// The value found there, as JSON (or the text near a syntax error), shortened.
    pub value: String,
    /// What the key allows (`an integer in 0..=255`, `a finite number`, `a JSON object`).
    pub allowed: String,
}

impl ConfigJsonError {
    /// The key path, or `root` when the error concerns the whole text: the field name the
    /// callers' own `InvalidParameter` errors carry.
    pub fn field_or(&self, root: &str) -> String {
        if self.path.is_empty() {
            root.to_string()
        } else {
            self.path.clone()
        }
    }
}

impl std::fmt::Display for ConfigJsonError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let field = self.field_or("the configuration");
        write!(f, "{field} = {}: expected {}", self.value, self.allowed)
    }
}

/// Parses `text` as a JSON configuration of type `T` (its `#[serde(default)]` fields filled,
/// unknown keys refused when `T` denies them). Errors name the key path of the bad value.
pub fn parse<T>(text: &str) -> Result<T, ConfigJsonError>
where
    T: DeserializeOwned + Serialize + Default,
{
    from_value(&parse_value(text)?)
}

/// Reads `text` as one JSON value. `NaN`, `Infinity` and numbers beyond the `f64` range are
/// refused as not finite, naming their key path; other syntax errors keep serde's position.
pub fn parse_value(text: &str) -> Result<Value, ConfigJsonError> {
    let mut deserializer = serde_json::Deserializer::from_str(text);
    let value: Value = serde_path_to_error::deserialize(&mut deserializer)
        .map_err(|e| syntax_error(text, &path_text(e.path()), e.inner()))?;
    deserializer.end().map_err(|e| syntax_error(text, "", &e))?;
    Ok(value)
}

/// Deserialises a configuration of type `T` from a JSON value; errors name the key path, the
/// value found there and what the key allows.
///
/// Every table of `T` (a key whose default is a JSON object) must be given as an object:
/// serde would otherwise read a list into a structure field by field, in order.
pub fn from_value<T>(value: &Value) -> Result<T, ConfigJsonError>
where
    T: DeserializeOwned + Serialize + Default,
{
    if let Ok(defaults) = serde_json::to_value(T::default()) {
        check_tables(value, &defaults, "")?;
    }
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = path_text(e.path());
        let found = lookup(value, e.path());
        let message = e.inner().to_string();
        let (problem, expected) = split_serde_message(&message);
        let allowed = describe_expected(problem, expected, found);
        ConfigJsonError {
            value: found.map_or_else(|| "?".to_string(), show_value),
            path,
            allowed,
        }
    })
}

/// Refuses a non-object where `defaults` holds an object (a table), at any depth; keys that
/// `defaults` lacks are left to serde, which names them.
fn check_tables(given: &Value, defaults: &Value, path: &str) -> Result<(), ConfigJsonError> {
    let Value::Object(table) = defaults else {
        return Ok(());
    };
    let Value::Object(entries) = given else {
        return Err(ConfigJsonError {
            path: path.to_string(),
            value: show_value(given),
            allowed: format!("a JSON object, got {}", kind(given)),
        });
    };
    for (key, value) in entries {
        if let Some(default) = table.get(key) {
            let inner = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            check_tables(value, default, &inner)?;
        }
    }
    Ok(())
}

/// The dotted key path with `[i]` for list elements.
fn path_text(path: &serde_path_to_error::Path) -> String {
    let mut text = String::new();
    for segment in path {
        match segment {
            Segment::Seq { index } => text.push_str(&format!("[{index}]")),
            Segment::Map { key } | Segment::Enum { variant: key } => {
                if !text.is_empty() {
                    text.push('.');
                }
                text.push_str(key);
            }
            Segment::Unknown => {
                if !text.is_empty() {
                    text.push('.');
                }
                text.push('?');
            }
        }
    }
    text
}

/// The value at `path` inside `value`, when the path leads to one.
fn lookup<'a>(value: &'a Value, path: &serde_path_to_error::Path) -> Option<&'a Value> {
    let mut node = value;
    for segment in path {
        node = match segment {
            Segment::Seq { index } => node.get(*index)?,
            Segment::Map { key } => node.get(key.as_str())?,
            Segment::Enum { .. } | Segment::Unknown => return Some(node),
        };
    }
    Some(node)
}

/// A JSON value as shown in an error, cut to [`SHOWN_VALUE_CHARS`].
fn show_value(value: &Value) -> String {
    shorten(&value.to_string())
}

fn shorten(text: &str) -> String {
    if text.chars().count() <= SHOWN_VALUE_CHARS {
        text.to_string()
    } else {
        let cut: String = text.chars().take(SHOWN_VALUE_CHARS).collect();
        format!("{cut}...")
    }
}

/// What kind of JSON value `value` is, in words.
fn kind(value: &Value) -> &'static str {
    match value {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "an object",
    }
}

/// serde's message split into the problem and what it expected: `("invalid value: integer
/// `-1`", "u8")`; the expectation is empty when the message has none.
fn split_serde_message(message: &str) -> (&str, &str) {
    message.split_once(", expected ").unwrap_or((message, ""))
}

/// What a key allows, in words, from serde's problem and expectation and the value found.
fn describe_expected(problem: &str, expected: &str, found: Option<&Value>) -> String {
    if problem.starts_with("unknown field") {
        return format!("a known key: {}", list_names(expected));
    }
    if problem.starts_with("unknown variant") {
        return list_names(expected);
    }
    let got = found.map(kind).unwrap_or("nothing");
    match expected {
        "u8" => "an integer in 0..=255".into(),
        "u16" => "an integer in 0..=65535".into(),
        "u32" => "an integer in 0..=4294967295".into(),
        "u64" | "usize" => "a non-negative integer".into(),
        "i8" | "i16" | "i32" | "i64" | "isize" => "an integer".into(),
        "f32" | "f64" => "a number".into(),
        "a boolean" => "true or false".into(),
        "a string" => "a string".into(),
        "a sequence" => format!("a list, got {got}"),
        "" => problem.to_string(),
        e if e.starts_with("struct ") || e.starts_with("a map") => {
            format!("a JSON object, got {got}")
        }
        e if e.starts_with("an array of length ") || e.starts_with("a tuple of size ") => {
            let n = e.rsplit(' ').next().unwrap_or("?");
            let len = match found {
                Some(Value::Array(items)) => format!("{} items", items.len()),
                _ => got.to_string(),
            };
            format!("a list of {n} items, got {len}")
        }
        e => e.to_string(),
    }
}

/// serde's "one of `a`, `b`" as "one of a, b" (variant names quoted as JSON strings).
fn list_names(expected: &str) -> String {
    let names: Vec<&str> = expected
        .split('`')
        .enumerate()
        .filter_map(|(i, part)| (i % 2 == 1).then_some(part))
        .collect();
    if names.is_empty() {
        expected.to_string()
    } else {
        format!("one of {}", names.join(", "))
    }
}

/// A JSON syntax error at `path`: a non-finite number named as such, anything else with
/// serde's message and position.
fn syntax_error(text: &str, path: &str, error: &serde_json::Error) -> ConfigJsonError {
    let word = word_at(text, error.line(), error.column());
    let bare = word.trim_start_matches(['-', '+']).to_ascii_lowercase();
    let message = error.to_string();
    if matches!(bare.as_str(), "nan" | "inf" | "infinity")
        || message.starts_with("number out of range")
    {
        return ConfigJsonError {
            path: path.to_string(),
            value: shorten(&word),
            allowed: "a finite number".into(),
        };
    }
    ConfigJsonError {
        path: path.to_string(),
        value: if word.is_empty() || path.is_empty() {
            shorten(text.trim())
        } else {
            shorten(&word)
        },
        allowed: format!("JSON text ({message})"),
    }
}

/// The word (letters, digits, signs, dots) at or just before serde's 1-based `line` and
/// `column` in `text`.
fn word_at(text: &str, line: usize, column: usize) -> String {
    let Some(row) = text.lines().nth(line.saturating_sub(1)) else {
        return String::new();
    };
    let chars: Vec<char> = row.chars().collect();
    let is_word = |c: &char| c.is_ascii_alphanumeric() || matches!(c, '-' | '+' | '.');
    let mut at = column.saturating_sub(1).min(chars.len());
    if (at >= chars.len() || !is_word(&chars[at])) && at > 0 && is_word(&chars[at - 1]) {
        at -= 1;
    }
    if at >= chars.len() || !is_word(&chars[at]) {
        return String::new();
    }
    let start = chars[..at]
        .iter()
        .rposition(|c| !is_word(c))
        .map_or(0, |i| i + 1);
    let end = chars[at..]
        .iter()
        .position(|c| !is_word(c))
        .map_or(chars.len(), |i| at + i);
    chars[start..end].iter().collect()
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    use super::*;

    #[derive(Debug, Deserialize, Serialize, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Grasp {
        force: u8,
        hold_time: f64,
        mode: Mode,
        home: [f64; 3],
        seed: Option<u64>,
    }

    impl Default for Grasp {
        fn default() -> Self {
            Grasp {
                force: 128,
                hold_time: 2.0,
                mode: Mode::Basic,
                home: [0.0; 3],
                seed: None,
            }
        }
    }

    #[derive(Debug, Deserialize, Serialize, PartialEq)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        Basic,
        Pinch,
    }

    #[derive(Debug, Default, Deserialize, Serialize, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Task {
        grasp: Grasp,
        objects: Vec<String>,
    }

    fn message(text: &str) -> String {
        parse::<Task>(text).unwrap_err().to_string()
    }

    #[test]
    fn good_text_parses_with_defaults() {
        let task: Task = parse(r#"{"grasp": {"force": 200}, "objects": ["mug"]}"#).unwrap();
        assert_eq!(task.grasp.force, 200);
        assert_eq!(task.grasp.hold_time, 2.0);
        assert_eq!(task.objects, ["mug"]);
    }

    #[test]
    fn non_finite_numbers_name_their_key() {
        for (text, value) in [
            (r#"{"grasp": {"hold_time": NaN}}"#, "NaN"),
            (r#"{"grasp": {"hold_time": Infinity}}"#, "Infinity"),
            (r#"{"grasp": {"hold_time": -Infinity}}"#, "-Infinity"),
            (r#"{"grasp": {"hold_time": 1e999}}"#, "1e999"),
        ] {
            assert_eq!(
                message(text),
                format!("grasp.hold_time = {value}: expected a finite number"),
                "{text}"
            );
        }
        assert_eq!(
            message("{\"grasp\": {\"home\": [0.5,\n NaN, 0]}}"),
            "grasp.home[1] = NaN: expected a finite number"
        );
    }

    #[test]
    fn wrong_types_and_ranges_name_key_value_and_allowed() {
        assert_eq!(
            message(r#"{"grasp": {"force": -1}}"#),
            "grasp.force = -1: expected an integer in 0..=255"
        );
        assert_eq!(
            message(r#"{"grasp": {"force": 300}}"#),
            "grasp.force = 300: expected an integer in 0..=255"
        );
        assert_eq!(
            message(r#"{"grasp": {"hold_time": "long"}}"#),
            "grasp.hold_time = \"long\": expected a number"
        );
        assert_eq!(
            message(r#"{"grasp": {"seed": -3}}"#),
            "grasp.seed = -3: expected a non-negative integer"
        );
        assert_eq!(
            message(r#"{"grasp": {"home": [1, 2]}}"#),
            "grasp.home = [1,2]: expected a list of 3 items, got 2 items"
        );
        assert_eq!(
            message(r#"{"grasp": {"mode": "claw"}}"#),
            "grasp.mode = \"claw\": expected one of basic, pinch"
        );
        assert_eq!(
            message(r#"{"objects": [1]}"#),
            "objects[0] = 1: expected a string"
        );
        assert_eq!(
            message(r#"{"grasp": 5}"#),
            "grasp = 5: expected a JSON object, got a number"
        );
        // serde alone would read the list into the fields in order.
        assert_eq!(
            message(r#"{"grasp": [200, 0.5]}"#),
            "grasp = [200,0.5]: expected a JSON object, got a list"
        );
    }

    #[test]
    fn unknown_keys_are_named_with_the_known_ones() {
        assert_eq!(
            message(r#"{"grasp": {"forse": 200}}"#),
            "grasp.forse = 200: expected a known key: one of force, hold_time, mode, home, seed"
        );
    }

    #[test]
    fn text_that_is_not_an_object_or_not_json() {
        assert_eq!(
            message("[1,2]"),
            "the configuration = [1,2]: expected a JSON object, got a list"
        );
        assert_eq!(
            message("NaN"),
            "the configuration = NaN: expected a finite number"
        );
        let e = message(r#"{"grasp": {"force": 1,}}"#);
        assert!(e.starts_with("grasp") && e.contains("JSON text"), "{e}");
        let e = message("substeps=4");
        assert!(e.contains("substeps=4") && e.contains("JSON text"), "{e}");
        let e = message(r#"{"grasp": {}} extra"#);
        assert!(e.contains("extra") && e.contains("trailing"), "{e}");
    }

    #[test]
    fn long_values_are_shortened() {
        let long = format!(r#"{{"objects": "{}"}}"#, "x".repeat(500));
        let e = message(&long);
        assert!(e.starts_with("objects = \"xxx") && e.len() < 200, "{e}");
    }
}
