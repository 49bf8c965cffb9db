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

/// Creates the missing directories above `path`; a path above it that exists but is not a
/// directory is [`Error::NotADirectory`] naming it.
fn create_parents(path: &Path) -> Result<()> {
    let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) else {
        return Ok(());
    };
    if let Some(blocker) = dir
        .ancestors()
        .filter(|a| !a.as_os_str().is_empty())
        .find(|a| a.symlink_metadata().is_ok())
        .filter(|a| !a.is_dir())
    {
        return Err(Error::NotADirectory {
            path: blocker.to_path_buf(),
            file: path.to_path_buf(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })
}

/// Writes a file atomically: `write` fills a temporary file in the same directory
/// (`.<name>.<pid>.<n>.tmp`), which is flushed, fsynced and then renamed over `path`, so the
/// file at `path` is either the old one, whole, or the new one, whole: a write that fails
/// midway (disk full, a file-size limit, an error of `write`, a crash) leaves the previous file
/// intact, and the temporary file is removed (unless the process dies). Missing parent
/// directories are created. The new file has the default permissions of a new file (the old
/// file's mode is not kept).
///
/// This is the one writer of the crate: results (`to_csv`, `to_json`), scenarios and models
/// (`save`), and the examples' outputs all go through it.
///
/// # Errors
/// [`Error::NotADirectory`] when a path above `path` is a file; [`Error::Io`] (with `path`)
/// for an error of `write`, of the temporary file or of the rename.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    use std::io::Write;
    use std::sync::atomic::{AtomicUsize, Ordering};
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    create_parents(path)?;
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let name = path
        .file_name()
        .ok_or_else(|| io(std::io::Error::from(std::io::ErrorKind::InvalidInput)))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(name);
    temp_name.push(format!(".{}.{n}.tmp", std::process::id()));
    let temp = path.with_file_name(temp_name);
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&temp)
        .map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    let written = write(&mut w)
        .and_then(|()| w.flush())
        .and_then(|()| w.get_ref().sync_all())
        .and_then(|()| std::fs::rename(&temp, path));
    if let Err(e) = written {
        drop(w);
        let _ = std::fs::remove_file(&temp);
        return Err(io(e));
    }
    // Makes the rename itself durable (best effort: not every platform can open a directory).
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        let _ = std::fs::File::open(dir).and_then(|d| d.sync_all());
    }
    Ok(())
}

/// Writes a string to a file atomically ([`write_atomic`]), creating parent directories.
///
/// # Errors
/// As [`write_atomic`].
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))
}

/// Finds the position of a field path like `links[2].inertial.mass` in a TOML document.
pub(crate) fn toml_position(text: &str, field: &str) -> Option<(usize, usize)> {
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

    /// Reads a model file; the format follows the extension (`.toml` or `.json`; `.urdf` is read
    /// by [`Model::from_urdf`] and `.overlay.toml` by [`Model::from_urdf_overlay`]).
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::UnsupportedFormat`], and the errors of [`Model::from_toml_str`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Model> {
        let path = path.as_ref();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.to_ascii_lowercase().ends_with(".urdf") {
            return Model::from_urdf(path);
        }
        if name.to_ascii_lowercase().ends_with(".overlay.toml") {
            return Model::from_urdf_overlay(path);
        }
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

    /// The files in `dir`, sorted.
    fn listing(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_write_that_fails_midway_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("bracing-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("sub").join("out.csv");
        write_text(&path, "old, good\n").unwrap();
        let e = write_atomic(&path, |w| {
            std::io::Write::write_all(w, &[b'x'; 100_000])?;
            Err(std::io::Error::other("the disk is full (simulated)"))
        })
        .unwrap_err();
        assert!(
            matches!(&e, Error::Io { path: p, .. } if *p == path),
            "{e:?}"
        );
        assert!(e.to_string().contains("simulated"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old, good\n");
        assert_eq!(listing(path.parent().unwrap()), ["out.csv"]);
        write_text(&path, "new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new\n");
        assert_eq!(listing(path.parent().unwrap()), ["out.csv"]);
        // A rename that fails (onto a directory) leaves no temporary either.
        let e = write_text(&dir.join("sub"), "x").unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e:?}");
        assert_eq!(listing(&dir), ["sub"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_parent_that_is_a_file_is_named() {
        let dir = std::env::temp_dir().join(format!("bracing-notdir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let file = dir.join("plain.txt");
        write_text(&file, "x").unwrap();
        let target = file.join("deeper").join("out.json");
        let e = write_text(&target, "{}").unwrap_err();
        match &e {
            Error::NotADirectory { path, file: f } => {
                assert_eq!((path, f), (&file, &target));
            }
            other => panic!("expected NotADirectory, got {other:?}"),
        }
        assert!(
            e.to_string().contains("plain.txt is not a directory"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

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
