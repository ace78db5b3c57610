//! The Python the tests run: the project venv's (`.venv/`, which `scripts/install-deps.sh --test` makes
//! with Debian's `/usr/bin/python3 -m venv` and fills from `scripts/requirements-test.txt`), never the
//! `python3` on PATH — Debian's own refuses `pip install` (PEP 668) and another may lack PyPI `lcm`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The venv's interpreter, `.venv/bin/python` in the checkout.
pub fn venv_python() -> PathBuf {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} is missing: run `bash scripts/install-deps.sh --test` (`make test` does)",
        python.display()
    );
    python
}

/// A command running the venv's interpreter.
pub fn python() -> Command {
    Command::new(venv_python())
}
