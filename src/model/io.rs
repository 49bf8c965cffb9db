//! Reading and writing model (and other) files as TOML or JSON.

use super::{Model, ModelSpec};
use crate::error::{Error, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;

/// File formats understood by the loaders.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Format {
    Toml,
    Json,
}

impl Format {
    pub(crate) fn from_path(path: &Path) -> Result<Format> {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("toml") => Ok(Format::Toml),
            Some(e) if e.eq_ignore_ascii_case("json") => Ok(Format::Json),
            _ => Err(Error::UnsupportedFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Parses `text` in `format` into `T`, turning parser errors into [`Error::Parse`].
pub(crate) fn parse<T: DeserializeOwned>(
    what: &'static str,
    source_name: &str,
    text: &str,
    format: Format,
) -> Result<T> {
    let fail = |path: String, line: Option<usize>, column: Option<usize>, message: String| {
        // serde_path_to_error renders the root as "." and an unknown position as "?".
        let message = if path.is_empty() || path == "." || path == "?" {
            message
        } else {
            format!("{path}: {message}")
        };
        Error::Parse {
            what,
            source_name: source_name.to_string(),
            line,
            column,
            message,
        }
    };
    match format {
        Format::Toml => {
            let mut doc = toml::de::DeTable::parse(text).map_err(|e| {
                let (l, c) = e.span().map(|s| line_col(text, s.start)).unzip();
                fail(String::new(), l, c, e.message().trim().to_string())
            })?;
            // TOML has `nan` and `inf`; no field takes them (JSON has neither).
            if let Some((path, offset)) = super::de::toml_non_finite(doc.get_ref()) {
                let (l, c) = line_col(text, offset);
                let value = text[offset..].split([',', ' ', ']', '}', '\n', '#']).next();
                let message = format!("must be finite, got {}", value.unwrap_or("?"));
                return Err(fail(path, Some(l), Some(c), message));
            }
            super::de::tags_first(doc.get_mut());
            let de = toml::de::Deserializer::from(doc);
            serde_path_to_error::deserialize(de).map_err(|e| {
                let path = e.path().to_string();
                let inner = e.into_inner();
                let (l, c) = inner.span().map(|s| line_col(text, s.start)).unzip();
                fail(path, l, c, inner.message().trim().to_string())
            })
        }
        Format::Json => {
            let json_fail = |path: String, e: serde_json::Error| {
                let line = (e.line() > 0).then_some(e.line());
                let column = (e.column() > 0).then_some(e.column());
                fail(path, line, column, strip_json_position(&e.to_string()))
            };
            let mut de = serde_json::Deserializer::from_str(text);
            let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
                let path = e.path().to_string();
                json_fail(path, e.into_inner())
            })?;
            de.end().map_err(|e| json_fail(String::new(), e))?;
            Ok(value)
        }
    }
}

fn strip_json_position(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}

/// Serializes `value` in `format`.
pub(crate) fn render<T: Serialize>(
    what: &'static str,
    value: &T,
    format: Format,
) -> Result<String> {
    match format {
        Format::Toml => toml::to_string_pretty(value)
            .map_err(|e| Error::invalid_parameter(what, format!("cannot be written as TOML: {e}"))),
        Format::Json => serde_json::to_string_pretty(value)
            .map_err(|e| Error::invalid_parameter(what, format!("cannot be written as JSON: {e}"))),
    }
}

/// Reads a file to a string.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a string to a file, creating parent directories.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<()> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    std::fs::write(path, text).map_err(io)
}

/// Finds the position of a field path like `links[2].inertial.mass` in a TOML document.
fn toml_position(text: &str, field: &str) -> Option<(usize, usize)> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut span = doc.span();
    let mut table = Some(doc.get_ref());
    let mut value: Option<&toml::de::DeValue<'_>> = None;
    for segment in field.split('.') {
        let (key, index) = match segment.split_once('[') {
            Some((k, rest)) => (k, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (segment, None),
        };
        let entry = match (table, value) {
            (Some(t), _) => t.get(key)?,
            (None, Some(v)) => v.get(key)?,
            _ => return None,
        };
        span = entry.span();
        let mut v = entry.get_ref();
        if let Some(i) = index {
            let item = v.get(i)?;
            span = item.span();
            v = item.get_ref();
        }
        table = None;
        value = Some(v);
    }
    Some(line_col(text, span.start))
}

impl Model {
    /// Reads a model from a TOML document.
    ///
    /// # Errors
    /// [`Error::Parse`] with line and column for syntax errors, wrong types, and bad joint or
    /// inertial values; [`Error::InvalidModel`] for inconsistent names (with the position in
    /// the message where it can be found).
    pub fn from_toml_str(text: &str) -> Result<Model> {
        Self::from_str_named(text, "<string>", Format::Toml)
    }

    /// Reads a model from a JSON document (same structure as the TOML format).
    ///
    /// # Errors
    /// As [`Model::from_toml_str`].
    pub fn from_json_str(text: &str) -> Result<Model> {
        Self::from_str_named(text, "<string>", Format::Json)
    }

    /// Reads a model file; the format follows the extension (`.toml` or `.json`).
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::UnsupportedFormat`], and the errors of [`Model::from_toml_str`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Model> {
        let path = path.as_ref();
        let format = Format::from_path(path)?;
        let text = read_text(path)?;
        Self::from_str_named(&text, &path.display().to_string(), format)
    }

    fn from_str_named(text: &str, source_name: &str, format: Format) -> Result<Model> {
        let spec: ModelSpec = parse("model", source_name, text, format)?;
        Model::new(spec).map_err(|e| match e {
            Error::InvalidModel { field, reason } if format == Format::Toml => {
                match toml_position(text, &field) {
                    Some((line, column)) => Error::Parse {
                        what: "model",
                        source_name: source_name.to_string(),
                        line: Some(line),
                        column: Some(column),
                        message: format!("{field}: {reason}"),
                    },
                    None => Error::InvalidModel { field, reason },
                }
            }
            other => other,
        })
    }

    /// The model as a TOML document.
    pub fn to_toml_string(&self) -> Result<String> {
        render("model", self.spec(), Format::Toml)
    }

    /// The model as a (pretty-printed) JSON document.
    pub fn to_json_string(&self) -> Result<String> {
        render("model", self.spec(), Format::Json)
    }

    /// Writes the model to a file; the format follows the extension (`.toml` or `.json`).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let text = render("model", self.spec(), Format::from_path(path)?)?;
        write_text(path, &text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
    }

    #[test]
    fn toml_position_walks_arrays_of_tables() {
        let text = "name = \"x\"\n[[links]]\nname = \"a\"\n[[links]]\nname = \"b\"\n";
        assert_eq!(toml_position(text, "links[1].name"), Some((5, 8)));
        assert_eq!(toml_position(text, "links[7].name"), None);
    }
}
