//! The one error of every model-file loader (scenes, dVRK arm/kinematic/tool JSON, camera and
//! perception TOML, sim scripts): it names the file and, where the file has them, line, column and
//! the field path (`DH.joints[2].qmax`). Every layer may use it; it uses no other parsurg module.

use std::path::{Path, PathBuf};

/// A model file that cannot be used. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The text does not parse into the file's shape (syntax, unknown or missing field, wrong type).
    #[error("{path}:{line}:{column}: field `{field}`: {message}")]
    Parse {
        path: PathBuf,
        field: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// A field parses but its value cannot be used; `value` as the file holds it, when it helps.
    #[error("{path}: field `{field}`{}: {message}", shown(.value))]
    Invalid {
        path: PathBuf,
        field: String,
        value: Option<String>,
        message: String,
    },
    /// A field names another file, and none of the places it is looked for holds it.
    #[error("{path}: `{field}` names `{name}`, but none of these exist: {tried}")]
    NotFound {
        path: PathBuf,
        field: &'static str,
        name: String,
        tried: String,
    },
    /// A line of a line-oriented file (JSON lines) that cannot be used.
    #[error("{path}:{line}: {message}")]
    Line {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

impl FileError {
    /// An unusable value of `field`, shown as `value`.
    pub fn invalid(
        path: &Path,
        field: impl Into<String>,
        value: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        FileError::Invalid {
            path: path.to_owned(),
            field: field.into(),
            value: Some(value.into()),
            message: message.into(),
        }
    }

    /// An unusable `field`, whose value the message describes.
    pub fn invalid_field(
        path: &Path,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        FileError::Invalid {
            path: path.to_owned(),
            field: field.into(),
            value: None,
            message: message.into(),
        }
    }

    /// A TOML parse error (`toml` under `serde_path_to_error`) of `text`, read from `path`: the
    /// deepest field reached, and the line and column where the parser stopped (0:0 if it did not say).
    pub fn toml(path: &Path, text: &str, err: serde_path_to_error::Error<toml::de::Error>) -> Self {
        let field = field_path(err.path());
        let inner = err.into_inner();
        let (line, column) = inner
            .span()
            .map(|s| line_column(text, s.start))
            .unwrap_or((0, 0));
        FileError::Parse {
            path: path.to_owned(),
            field,
            line,
            column,
            message: inner.message().trim().to_owned(),
        }
    }

    /// A JSON parse error (`serde_json` under `serde_path_to_error`) of the file at `path`.
    pub fn json(path: &Path, err: serde_path_to_error::Error<serde_json::Error>) -> Self {
        let field = field_path(err.path());
        let inner = err.into_inner();
        FileError::Parse {
            path: path.to_owned(),
            field,
            line: inner.line(),
            column: inner.column(),
            message: inner.to_string(),
        }
    }
}

/// The field path as the errors show it (`DH.joints[2].qmax`; the file's top level as `(top level)`).
fn field_path(path: &serde_path_to_error::Path) -> String {
    let field = path.to_string();
    if field == "." {
        "(top level)".to_owned()
    } else {
        field
    }
}

/// ` = VALUE`, or nothing.
fn shown(value: &Option<String>) -> String {
    value
        .as_ref()
        .map(|v| format!(" = {v}"))
        .unwrap_or_default()
}

/// Reads a whole text file.
pub fn read_text(path: &Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(|source| FileError::Io {
        path: path.to_owned(),
        source,
    })
}

/// 1-based line and column (in bytes) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        fx: f64,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        left: Inner,
    }

    #[test]
    fn toml_errors_name_line_column_and_field() {
        let text = "[left]\nfx = \"wide\"\n";
        let err = serde_path_to_error::deserialize::<_, Outer>(toml::Deserializer::new(text))
            .unwrap_err();
        let e = FileError::toml(Path::new("ecm.toml"), text, err).to_string();
        assert!(e.starts_with("ecm.toml:2:6: field `left.fx`: "), "{e}");
    }

    #[test]
    fn json_errors_name_line_column_and_field() {
        let text = "{\n  \"left\": {\"fx\": true}\n}";
        let mut de = serde_json::Deserializer::from_str(text);
        let err = serde_path_to_error::deserialize::<_, Outer>(&mut de).unwrap_err();
        let e = FileError::json(Path::new("PSM.json"), err).to_string();
        assert!(e.starts_with("PSM.json:2:"), "{e}");
        assert!(e.contains("field `left.fx`"), "{e}");
    }

    #[test]
    fn invalid_shows_the_value_only_when_there_is_one() {
        let p = Path::new("f.toml");
        assert_eq!(
            FileError::invalid(p, "width", "0", "must be 1..=8192 pixels").to_string(),
            "f.toml: field `width` = 0: must be 1..=8192 pixels"
        );
        assert_eq!(
            FileError::invalid_field(p, "jaw", "qmin 1 is not below qmax 0").to_string(),
            "f.toml: field `jaw`: qmin 1 is not below qmax 0"
        );
    }

    #[test]
    fn line_and_column_are_one_based() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
    }
}
