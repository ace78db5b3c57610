//! Perception parameters (`models/perception.toml`): per-class HSV bounds and minimum areas, mask
//! morphology, and the stereo association limits; loaded with errors that name the file and field.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::CameraError;
use crate::files::FileError;
use crate::world::Task;

/// One HSV box in OpenCV's 8-bit convention (H 0–179, S and V 0–255), bounds inclusive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HsvRange {
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub lower: [u8; 3],
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub upper: [u8; 3],
}

/// What makes a blob of one class.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassBounds {
    pub label: String,
    /// Blobs with a smaller contour area (pixels) are dropped.
    pub min_area_px: f64,
    /// A pixel is of this class if it lies in any of these ranges.
    pub ranges: Vec<HsvRange>,
    /// The tasks whose scenes hold this class (`debridement`, `mts`); absent: every task. Classes of
    /// different tasks may share a colour (debridement's green pieces and the suturing needle).
    #[serde(default)]
    pub tasks: Option<Vec<Task>>,
}

/// Morphology applied to each class mask.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaskParams {
    pub open_kernel_px: i32,
    pub close_kernel_px: i32,
}

/// Limits on which left/right blobs may be the same object.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StereoParams {
    pub max_row_diff_px: f64,
    pub min_depth_m: f64,
    pub max_depth_m: f64,
    /// Largest ratio of the larger to the smaller contour area of a left/right pair (≥ 1).
    pub max_area_ratio: f64,
}

/// The whole perception file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionConfig {
    pub mask: MaskParams,
    pub stereo: StereoParams,
    #[serde(rename = "class")]
    pub classes: Vec<ClassBounds>,
}

impl PerceptionConfig {
    /// The perception file of a models folder.
    pub fn default_path(models: &Path) -> PathBuf {
        models.join("perception.toml")
    }

    /// Loads and checks a perception file.
    pub fn load(path: &Path) -> Result<Self, CameraError> {
        let text = crate::files::read_text(path)?;
        Self::from_toml(&text, path)
    }

    /// Parses and checks perception-file text; `path` is only used in error messages.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, CameraError> {
        let config: PerceptionConfig =
            serde_path_to_error::deserialize(toml::Deserializer::new(text))
                .map_err(|e| FileError::toml(path, text, e))?;
        config.check(path)?;
        Ok(config)
    }

    fn check(&self, path: &Path) -> Result<(), CameraError> {
        let invalid = |field: String, value: String, message: &str| {
            CameraError::from(FileError::invalid(path, field, value, message))
        };
        for (field, k) in [
            ("mask.open_kernel_px", self.mask.open_kernel_px),
            ("mask.close_kernel_px", self.mask.close_kernel_px),
        ] {
            if k < 1 || k % 2 == 0 || k > 31 {
                return Err(invalid(
                    field.to_owned(),
                    k.to_string(),
                    "must be odd, 1..=31",
                ));
            }
        }
        let s = &self.stereo;
        if !(s.max_row_diff_px.is_finite() && s.max_row_diff_px >= 0.0) {
            return Err(invalid(
                "stereo.max_row_diff_px".into(),
                s.max_row_diff_px.to_string(),
                "must be ≥ 0",
            ));
        }
        if !(s.min_depth_m.is_finite() && s.min_depth_m > 0.0) {
            return Err(invalid(
                "stereo.min_depth_m".into(),
                s.min_depth_m.to_string(),
                "must be > 0",
            ));
        }
        if !(s.max_depth_m.is_finite() && s.max_depth_m > s.min_depth_m) {
            return Err(invalid(
                "stereo.max_depth_m".into(),
                s.max_depth_m.to_string(),
                "must exceed min_depth_m",
            ));
        }
        if !(s.max_area_ratio.is_finite() && s.max_area_ratio >= 1.0) {
            return Err(invalid(
                "stereo.max_area_ratio".into(),
                s.max_area_ratio.to_string(),
                "must be ≥ 1",
            ));
        }
        if self.classes.is_empty() {
            return Err(invalid(
                "class".into(),
                "[]".into(),
                "needs at least one [[class]]",
            ));
        }
        for (i, class) in self.classes.iter().enumerate() {
            let at = |f: &str| format!("class[{i}].{f}");
            if class.label.is_empty() || self.classes[..i].iter().any(|c| c.label == class.label) {
                return Err(invalid(
                    at("label"),
                    format!("{:?}", class.label),
                    "must be non-empty and unique",
                ));
            }
            if !(class.min_area_px.is_finite() && class.min_area_px >= 0.0) {
                return Err(invalid(
                    at("min_area_px"),
                    class.min_area_px.to_string(),
                    "must be ≥ 0",
                ));
            }
            if class.ranges.is_empty() {
                return Err(invalid(
                    at("ranges"),
                    "[]".into(),
                    "needs at least one range",
                ));
            }
            for (j, r) in class.ranges.iter().enumerate() {
                let value = format!("{{ lower = {:?}, upper = {:?} }}", r.lower, r.upper);
                if r.lower[0] > 179 || r.upper[0] > 179 {
                    return Err(invalid(
                        at(&format!("ranges[{j}]")),
                        value,
                        "hue is 0..=179 (degrees / 2)",
                    ));
                }
                if (0..3).any(|c| r.lower[c] > r.upper[c]) {
                    return Err(invalid(at(&format!("ranges[{j}]")), value, "lower exceeds upper (a red hue range that wraps around 0 is written as two ranges)"));
                }
            }
        }
        Ok(())
    }

    /// The classes a scene of `task` can hold (the others are dropped).
    pub fn for_task(mut self, task: Task) -> Self {
        self.classes
            .retain(|c| c.tasks.as_ref().is_none_or(|tasks| tasks.contains(&task)));
        self
    }

    /// The bounds of a class by label.
    pub fn class(&self, label: &str) -> Option<&ClassBounds> {
        self.classes.iter().find(|c| c.label == label)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_text() -> String {
        std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("models/perception.toml"),
        )
        .unwrap()
    }

    #[test]
    fn default_file_loads_with_red_split_around_zero() {
        let config =
            PerceptionConfig::from_toml(&default_text(), Path::new("perception.toml")).unwrap();
        let bowl = config.class("bowl").unwrap();
        assert_eq!(bowl.ranges.len(), 2);
        assert_eq!(bowl.ranges[0].lower[0], 0);
        assert_eq!(bowl.ranges[1].upper[0], 179);
        // Debridement's green pieces and the needle share a hue: each task keeps only its own classes.
        let mts = config.clone().for_task(Task::Mts);
        assert!(
            mts.class("needle").is_some()
                && mts.class("piece_green").is_none()
                && mts.class("bowl").is_none()
        );
        let debridement = config.for_task(Task::Debridement);
        assert!(
            debridement.class("needle").is_none() && debridement.class("piece_green").is_some()
        );
    }

    #[test]
    fn an_hsv_bound_of_the_wrong_length_is_refused() {
        let text = default_text().replacen("lower = [0, 140, 40]", "lower = [0, 140, 40, 7]", 1);
        let err = PerceptionConfig::from_toml(&text, Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("p.toml") && err.contains("lower") && err.contains("invalid length 4"),
            "{err}"
        );
    }

    #[test]
    fn errors_name_file_and_field() {
        let text: String = default_text()
            .lines()
            .filter(|l| !l.starts_with("max_row_diff_px"))
            .map(|l| format!("{l}\n"))
            .collect();
        let err = PerceptionConfig::from_toml(&text, Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("p.toml") && err.contains("max_row_diff_px"),
            "{err}"
        );
        let text = default_text().replacen("upper = [80, 255, 255]", "upper = [40, 255, 255]", 1);
        let err = PerceptionConfig::from_toml(&text, Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("class[1].ranges[0]") && err.contains("lower exceeds upper"),
            "{err}"
        );
        let text = default_text().replace("upper = [80, 255, 255]", "upper = [80, 256, 255]");
        let err = PerceptionConfig::from_toml(&text, Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("p.toml") && err.contains("class"), "{err}");
    }
}
