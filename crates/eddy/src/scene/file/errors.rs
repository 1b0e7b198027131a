//! Where an error is: the field's path, its span in the TOML text (line, column and the line
//! itself), and the message with what is allowed.

/// A scene file that cannot be used: where, which field, what is wrong and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.render())]
pub struct SceneError {
    /// The file's name (or `preset NAME`).
    pub file: String,
    /// 1-based line and column of the offending text, when it is in the file.
    pub location: Option<(u32, u32)>,
    /// The field, as a path (`solver.viscosity`, `fluid[1].max`); empty for syntax errors.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
    /// The line of the file, for display.
    pub line_text: Option<Box<str>>,
    /// Set on the command line by this override instead of in the file.
    pub from_override: Option<Box<str>>,
}

impl SceneError {
    fn render(&self) -> String {
        let mut out = format!("in {}", self.file);
        if let Some((line, column)) = self.location {
            out += &format!(", line {line}, column {column}");
        }
        if !self.field.is_empty() {
            out += &format!(", field `{}`", self.field);
        }
        if let Some(set) = &self.from_override {
            out += &format!(" (from --set {set})");
        }
        out += &format!(": {}", self.message);
        if let (Some(text), Some((line, column))) = (&self.line_text, self.location) {
            let gutter = line.to_string().len();
            let column = column as usize;
            out += &format!("\n {line} | {text}\n {:gutter$} | {:>column$}", "", "^");
        }
        out
    }
}

/// A field error before it is located in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Path of the field.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

pub(super) fn field_error(field: impl Into<String>, message: impl Into<String>) -> FieldError {
    FieldError { field: field.into(), message: message.into() }
}

/// One path segment of a field path.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Segment {
    Key(String),
    Index(usize),
}

/// Splits `fluid[1].max` or `fluid.1.max` into segments.
pub(super) fn parse_path(path: &str) -> Vec<Segment> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let mut rest = part;
        if let Some(open) = rest.find('[') {
            let (key, indices) = rest.split_at(open);
            if !key.is_empty() {
                out.push(Segment::Key(key.to_string()));
            }
            rest = indices;
            for index in rest.split('[').filter(|s| !s.is_empty()) {
                match index.trim_end_matches(']').parse() {
                    Ok(i) => out.push(Segment::Index(i)),
                    Err(_) => out.push(Segment::Key(index.to_string())),
                }
            }
        } else if let Ok(i) = rest.parse() {
            out.push(Segment::Index(i));
        } else {
            out.push(Segment::Key(rest.to_string()));
        }
    }
    out
}

/// Byte offset → 1-based (line, column), columns in characters.
pub(super) fn line_column(text: &str, offset: usize) -> (u32, u32) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line as u32, before[start..].chars().count() as u32 + 1)
}

/// The text of 1-based line `line`.
fn line_text(text: &str, location: Option<(u32, u32)>) -> Option<Box<str>> {
    location.and_then(|(line, _)| text.lines().nth(line as usize - 1)).map(Box::from)
}

/// The byte span of the value at `path` in the TOML `text` (or of the deepest part of the path
/// that exists).
fn span_of(text: &str, path: &[Segment]) -> Option<std::ops::Range<usize>> {
    use toml::de::{DeTable, DeValue};
    fn child<'a, 'i>(value: &'a DeValue<'i>, segment: &Segment) -> Option<&'a toml::Spanned<DeValue<'i>>> {
        match (segment, value) {
            (Segment::Key(key), DeValue::Table(table)) => {
                table.iter().find(|(k, _)| k.get_ref().as_ref() == key.as_str()).map(|(_, v)| v)
            }
            (Segment::Index(i), DeValue::Array(items)) => items.get(*i),
            _ => None,
        }
    }
    let document = DeTable::parse(text).ok()?;
    let root = DeValue::Table(document.into_inner());
    let (first, rest) = path.split_first()?;
    let mut current = child(&root, first)?;
    for segment in rest {
        match child(current.get_ref(), segment) {
            Some(next) => current = next,
            None => break,
        }
    }
    Some(current.span())
}

/// The path of the innermost field whose value (or key) spans byte `offset` of `text`.
fn path_at(text: &str, offset: usize) -> String {
    use toml::de::{DeTable, DeValue};
    // Table headers do not span their bodies, so every node is visited and the narrowest
    // span that holds the offset wins.
    fn walk(value: &DeValue<'_>, offset: usize, path: &str, best: &mut Option<(usize, String)>) {
        fn consider(best: &mut Option<(usize, String)>, span: std::ops::Range<usize>, offset: usize, name: &str) {
            if span.contains(&offset) && best.as_ref().is_none_or(|(width, _)| span.len() <= *width) {
                *best = Some((span.len(), name.to_string()));
            }
        }
        match value {
            DeValue::Table(table) => {
                for (k, v) in table.iter() {
                    let name =
                        if path.is_empty() { k.get_ref().to_string() } else { format!("{path}.{}", k.get_ref()) };
                    consider(best, k.span(), offset, &name);
                    consider(best, v.span(), offset, &name);
                    walk(v.get_ref(), offset, &name, best);
                }
            }
            DeValue::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    let name = format!("{path}[{i}]");
                    consider(best, v.span(), offset, &name);
                    walk(v.get_ref(), offset, &name, best);
                }
            }
            _ => {}
        }
    }
    let mut best = None;
    if let Ok(document) = DeTable::parse(text) {
        walk(&DeValue::Table(document.into_inner()), offset, "", &mut best);
    }
    best.map(|(_, path)| path).unwrap_or_default()
}

pub(super) fn locate(file: &str, text: &str, field: &str, message: String) -> SceneError {
    let span = span_of(text, &parse_path(field));
    let location = span.as_ref().map(|s| line_column(text, s.start));
    let line_text = line_text(text, location);
    SceneError { file: file.to_string(), location, field: field.to_string(), message, line_text, from_override: None }
}

/// serde's type names in words.
pub(super) fn plain_types(message: &str) -> String {
    message
        .trim()
        .replace("expected f32", "expected a number")
        .replace("expected f64", "expected a number")
        .replace("expected u64", "expected a whole number ≥ 0")
        .replace("expected u32", "expected a whole number ≥ 0")
        .replace("expected usize", "expected a whole number (2 or 3)")
}

/// Turns a TOML error (syntax, unknown key, wrong type) into a [`SceneError`].
pub(super) fn toml_error(file: &str, text: &str, error: &toml::de::Error) -> SceneError {
    let location = error.span().map(|s| line_column(text, s.start));
    let line_text = line_text(text, location);
    let field = error.span().map(|s| path_at(text, s.start)).unwrap_or_default();
    SceneError {
        file: file.to_string(),
        location,
        field,
        message: plain_types(error.message()),
        line_text,
        from_override: None,
    }
}
