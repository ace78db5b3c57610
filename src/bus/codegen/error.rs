//! What can be wrong with a set of `.lcm` files, each error naming the file, line and token at fault.
//! The build script prints these, so a bad type definition stops the build with a clear message.

use std::path::PathBuf;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CodegenError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}:{column}: {message} (at `{token}`)")]
    Parse {
        path: PathBuf,
        line: usize,
        column: usize,
        token: String,
        message: String,
    },
    #[error("{path}: struct {type_name}: {message}")]
    Semantic {
        path: PathBuf,
        type_name: String,
        message: String,
    },
}
