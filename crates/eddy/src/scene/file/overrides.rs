//! Command-line overrides (`--set key=value`): a path into the parsed TOML table and a value.

use serde::Deserialize;

use super::errors::{parse_path, plain_types, toml_error, SceneError, Segment};
use super::SceneFile;

/// Sets `path` to `value` in a TOML value, creating tables on the way.
pub(super) fn set_path(target: &mut toml::Value, path: &[Segment], value: toml::Value) -> Result<(), String> {
    let Some((first, rest)) = path.split_first() else {
        *target = value;
        return Ok(());
    };
    let slot = match (first, target) {
        (Segment::Key(key), toml::Value::Table(table)) => {
            table.entry(key.clone()).or_insert_with(|| toml::Table::new().into())
        }
        (Segment::Index(i), toml::Value::Array(items)) => {
            let len = items.len();
            items.get_mut(*i).ok_or(format!("index {i} is past the end of a list of {len}"))?
        }
        (Segment::Key(key), _) => return Err(format!("`{key}` is inside a value that is not a table")),
        (Segment::Index(i), _) => return Err(format!("[{i}] indexes a value that is not a list")),
    };
    set_path(slot, rest, value)
}

/// Parses the value of an override: TOML syntax (`0.01`, `true`, `[0, 1]`, `"tait"`), or a bare
/// word taken as a string (`solver.method=muller2003`).
pub(super) fn override_value(text: &str) -> toml::Value {
    let wrapped = format!("value = {text}");
    match wrapped.parse::<toml::Table>() {
        Ok(mut table) => table.remove("value").unwrap_or(toml::Value::String(text.to_string())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

/// Reads `text` and applies the `overrides`: the scene, and each override's key with its text.
pub(super) fn apply(
    file: &str,
    text: &str,
    overrides: &[String],
) -> Result<(SceneFile, Vec<(String, String)>), SceneError> {
    let plain: SceneFile = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    let mut scene = plain;
    let mut overridden: Vec<(String, String)> = Vec::new();
    if !overrides.is_empty() {
        let table: toml::Table = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        let mut table = toml::Value::Table(table);
        for item in overrides {
            let bad = |message: String| SceneError {
                file: file.to_string(),
                location: None,
                field: String::new(),
                message,
                line_text: None,
                from_override: Some(item.as_str().into()),
            };
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| bad("an override is written key=value, e.g. solver.viscosity=0.01".into()))?;
            let key = key.trim();
            set_path(&mut table, &parse_path(key), override_value(value.trim()))
                .map_err(|m| SceneError { field: key.to_string(), ..bad(format!("cannot set {key}: {m}")) })?;
            overridden.push((key.to_string(), item.clone()));
        }
        scene = SceneFile::deserialize(table).map_err(|e| SceneError {
            file: file.to_string(),
            location: None,
            field: String::new(),
            message: plain_types(e.message()),
            line_text: None,
            from_override: Some(overrides.join(" ").into()),
        })?;
    }
    Ok((scene, overridden))
}
