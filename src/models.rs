//! Where parsurg finds its data folder (`models/`): `--models DIR`, else `$PARSURG_MODELS`, else the
//! `models/` folder of the source tree it was built from.

use std::path::PathBuf;

/// The models folder in effect.
pub fn models_dir(explicit: Option<&std::path::Path>) -> PathBuf {
    if let Some(dir) = explicit {
        return dir.to_owned();
    }
    if let Some(dir) = std::env::var_os("PARSURG_MODELS") {
        return PathBuf::from(dir);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}

/// The arm file of a named arm (`PSM1` → `models/dvrk/arm/PSM1.json`).
pub fn arm_file(models: &std::path::Path, arm: &str) -> PathBuf {
    models.join("dvrk").join("arm").join(format!("{arm}.json"))
}
