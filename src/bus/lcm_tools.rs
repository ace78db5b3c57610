//! Debian's LCM toolchain for other languages: lcm-gen 1.3.1's Java types jar (cached, for lcm-spy and the
//! Java side of the interop tests), its C++ headers (for lab code) and its Python modules.

use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Debian's lcm.jar (package `liblcm-java`).
pub const LCM_JAR: &str = "/usr/share/java/lcm.jar";
/// jchart2d, which lcm-spy needs (package `libjchart2d-java`).
pub const JCHART2D_JAR: &str = "/usr/share/java/jchart2d.jar";

/// Failures of the external tools, each with the command and how to get the tool.
#[derive(Debug, thiserror::Error)]
pub enum ToolError {
    #[error("`{tool}` is not installed ({fix})")]
    Missing { tool: String, fix: &'static str },
    #[error("`{command}` failed ({status}):\n{stderr}")]
    Failed {
        command: String,
        status: String,
        stderr: String,
    },
    #[error("{action} `{path}`: {error}")]
    Io {
        action: &'static str,
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("no .lcm files in `{dir}`")]
    NoTypes { dir: PathBuf },
}

const INSTALL: &str = "run `bash scripts/install-deps.sh`";

/// The folder of `.lcm` files: `$PARSURG_LCM_TYPES`, else the source tree's `lcm_types/`.
pub fn lcm_types_dir() -> PathBuf {
    std::env::var_os("PARSURG_LCM_TYPES")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("lcm_types"))
}

/// Where built artefacts (the lcm-spy types jar) are cached, never in the source tree:
/// `$XDG_CACHE_HOME/parsurg`, else `$HOME/.cache/parsurg`, else `parsurg-cache` in the temp folder.
pub fn cache_root() -> PathBuf {
    let non_empty = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
    non_empty("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| non_empty("HOME").map(|home| Path::new(&home).join(".cache")))
        .map(|cache| cache.join("parsurg"))
        .unwrap_or_else(|| std::env::temp_dir().join("parsurg-cache"))
}

/// Debian's lcm-gen 1.3.1. Named by its full path on purpose: PyPI's `lcm` package puts its own,
/// newer `lcm-gen` earlier on many PATHs, and parsurg's wire contract is 1.3.1's.
pub fn lcm_gen() -> Result<PathBuf, ToolError> {
    let debian = PathBuf::from("/usr/bin/lcm-gen");
    if debian.is_file() {
        Ok(debian)
    } else {
        Err(ToolError::Missing {
            tool: debian.display().to_string(),
            fix: "Debian package liblcm-bin; run `bash scripts/install-deps.sh`",
        })
    }
}

/// The `.lcm` files of `dir`, sorted.
pub fn lcm_files(dir: &Path) -> Result<Vec<PathBuf>, ToolError> {
    let entries = std::fs::read_dir(dir).map_err(|error| ToolError::Io {
        action: "cannot read",
        path: dir.to_owned(),
        error,
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(ToolError::NoTypes {
            dir: dir.to_owned(),
        });
    }
    Ok(files)
}

/// Runs `command`, turning a missing program or a failure into a [`ToolError`].
pub fn run(command: &mut Command) -> Result<(), ToolError> {
    let shown = format!("{command:?}").replace('"', "");
    let output = command.output().map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => ToolError::Missing {
            tool: command.get_program().to_string_lossy().into_owned(),
            fix: INSTALL,
        },
        _ => ToolError::Failed {
            command: shown.clone(),
            status: e.to_string(),
            stderr: String::new(),
        },
    })?;
    if !output.status.success() {
        return Err(ToolError::Failed {
            command: shown,
            status: output.status.to_string(),
            stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        });
    }
    Ok(())
}

fn io<'a>(action: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> ToolError + 'a {
    move |error| ToolError::Io {
        action,
        path: path.to_owned(),
        error,
    }
}

/// A key for the cache that changes whenever a `.lcm` file (name or content) changes.
fn types_key(files: &[PathBuf]) -> Result<String, ToolError> {
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    "lcm-gen 1.3.1".hash(&mut hasher);
    for file in files {
        file.file_name().hash(&mut hasher);
        std::fs::read(file)
            .map_err(io("cannot read", file))?
            .hash(&mut hasher);
    }
    Ok(format!("{:016x}", hasher.finish()))
}

/// Builds (or finds cached) the jar of lcm-gen's Java classes for every type in `types_dir`:
/// `lcm-gen -j`, `javac` against lcm.jar, `jar`. Cached as `cache_root/lcm-java/KEY/parsurg-types.jar`.
pub fn java_types_jar(types_dir: &Path, cache_root: &Path) -> Result<PathBuf, ToolError> {
    let files = lcm_files(types_dir)?;
    let dir = cache_root.join("lcm-java").join(types_key(&files)?);
    let jar = dir.join("parsurg-types.jar");
    if jar.is_file() {
        return Ok(jar);
    }
    // Built in a private folder then renamed, so concurrent builds (parallel tests) never see half a jar.
    let work = cache_root.join("lcm-java").join(format!(
        "build-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let (src, classes) = (work.join("src"), work.join("classes"));
    std::fs::create_dir_all(&classes).map_err(io("cannot create", &classes))?;
    run(Command::new(lcm_gen()?)
        .arg("--java")
        .arg("--jpath")
        .arg(&src)
        .args(&files))?;
    let mut sources = Vec::new();
    collect_files(&src, "java", &mut sources)?;
    run(Command::new("javac")
        .args(["-nowarn", "-encoding", "ascii", "-cp", LCM_JAR, "-d"])
        .arg(&classes)
        .args(&sources))?;
    run(Command::new("jar")
        .arg("cf")
        .arg(work.join("parsurg-types.jar"))
        .arg("-C")
        .arg(&classes)
        .arg("."))?;
    std::fs::remove_dir_all(&src).map_err(io("cannot remove", &src))?;
    std::fs::remove_dir_all(&classes).map_err(io("cannot remove", &classes))?;
    if std::fs::rename(&work, &dir).is_err() && !jar.is_file() {
        return Err(ToolError::Io {
            action: "cannot move the built jar to",
            path: dir,
            error: std::io::Error::last_os_error(),
        });
    }
    let _ = std::fs::remove_dir_all(&work); // another build won the race
    Ok(jar)
}

fn collect_files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) -> Result<(), ToolError> {
    for entry in std::fs::read_dir(dir).map_err(io("cannot read", dir))? {
        let path = entry.map_err(io("cannot read", dir))?.path();
        if path.is_dir() {
            collect_files(&path, ext, out)?;
        } else if path.extension().is_some_and(|x| x == ext) {
            out.push(path);
        }
    }
    out.sort();
    Ok(())
}

/// Writes lcm-gen's C++ headers (`-x`) for every type into `out_dir` (`out_dir/parsurg/*.hpp`);
/// returns them, sorted. Lab code includes `<parsurg/joint_state_t.hpp>` with `-I out_dir`.
pub fn cpp_headers(types_dir: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, ToolError> {
    let files = lcm_files(types_dir)?;
    std::fs::create_dir_all(out_dir).map_err(io("cannot create", out_dir))?;
    run(Command::new(lcm_gen()?)
        .arg("--cpp")
        .arg("--cpp-hpath")
        .arg(out_dir)
        .args(&files))?;
    let mut headers = Vec::new();
    collect_files(out_dir, "hpp", &mut headers)?;
    Ok(headers)
}

/// Writes lcm-gen's Python modules (`-p`) for every type into `out_dir` (`out_dir/parsurg/`).
pub fn python_modules(types_dir: &Path, out_dir: &Path) -> Result<(), ToolError> {
    let files = lcm_files(types_dir)?;
    std::fs::create_dir_all(out_dir).map_err(io("cannot create", out_dir))?;
    run(Command::new(lcm_gen()?)
        .arg("--python")
        .arg("--ppath")
        .arg(out_dir)
        .args(&files))
}

/// The `java` command that runs lcm-spy on `url` with the types jar on the class path. Debian's
/// `/usr/bin/lcm-spy` passes `-Xincgc`, which JDK 17 rejects, so `lcm.spy.Spy` is started directly.
pub fn spy_command(url: &str, types_jar: &Path) -> Command {
    let mut class_path = format!("{LCM_JAR}:{JCHART2D_JAR}:{}", types_jar.display());
    if let Some(extra) = std::env::var_os("CLASSPATH") {
        class_path.push(':');
        class_path.push_str(&extra.to_string_lossy());
    }
    let mut command = Command::new("java");
    command
        .arg("-cp")
        .arg(class_path)
        .arg("lcm.spy.Spy")
        .arg("-l")
        .arg(url);
    command
}
