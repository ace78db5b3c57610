//! Scenes and plans given by name (a file under the models folder) or by path; an unknown name is an
//! error that lists the names there are.

use std::path::{Path, PathBuf};

/// `models/DIR/NAME.EXT` for a bare `name`, or `name` itself when it is a path (`as_path`). An unknown
/// name fails with the folder and every name in it.
pub fn named_file(
    models: &Path,
    dir: &str,
    ext: &str,
    what: &str,
    name: &str,
    as_path: bool,
) -> anyhow::Result<PathBuf> {
    if as_path {
        return Ok(PathBuf::from(name));
    }
    let folder = models.join(dir);
    let file = folder.join(format!("{name}.{ext}"));
    if file.is_file() {
        return Ok(file);
    }
    let known = names_in(&folder, ext);
    if known.is_empty() {
        anyhow::bail!(
            "unknown {what} `{name}`: no {} (and no .{ext} files in {})",
            file.display(),
            folder.display()
        );
    }
    anyhow::bail!(
        "unknown {what} `{name}`: the {what}s in {} are {} (or give a path to a .{ext} file)",
        folder.display(),
        known.join(", ")
    )
}

/// The stems of the `.EXT` files of `folder`, sorted.
fn names_in(folder: &Path, ext: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(folder)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_name_lists_the_known_ones_and_a_path_is_taken_as_is() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("plans")).unwrap();
        for f in ["b.scxml", "a.scxml", "README.md"] {
            std::fs::write(dir.path().join("plans").join(f), "").unwrap();
        }
        let found = named_file(dir.path(), "plans", "scxml", "plan", "a", false).unwrap();
        assert_eq!(found, dir.path().join("plans/a.scxml"));
        let err = named_file(dir.path(), "plans", "scxml", "plan", "nosuch", false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("unknown plan `nosuch`"), "{err}");
        assert!(
            err.ends_with("are a, b (or give a path to a .scxml file)"),
            "{err}"
        );
        let path = named_file(dir.path(), "plans", "scxml", "plan", "x/y.scxml", true).unwrap();
        assert_eq!(path, PathBuf::from("x/y.scxml"));
        let empty = named_file(dir.path(), "scenes", "toml", "scene", "s", false)
            .unwrap_err()
            .to_string();
        assert!(empty.contains("no .toml files in"), "{empty}");
    }
}
