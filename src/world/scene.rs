//! Scene files (`models/scenes/*.toml`): the arms' places, the tissue, pieces, bowl, wound, throws,
//! needles and camera of one task, loaded strictly (unknown fields rejected) and checked field by field.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::files::FileError;

/// Which subtask the scene is for.
pub use super::task::Task;

/// The `[scene]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneInfo {
    pub name: String,
    pub task: Task,
    pub timeout_s: f64,
}

/// One `[arms.NAME]` table: which dVRK arm file, and where its RCM sits in the world.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// dVRK arm file, relative to the scene file's folder.
    pub arm_file: PathBuf,
    /// RCM origin in the world (m).
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub rcm_position_m: [f64; 3],
    /// RCM frame orientation: roll, pitch, yaw (deg) about world x, y, z, applied in that order.
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub rcm_rpy_deg: [f64; 3],
    /// Optional: the tool tip's home in the world (m), tool pointing down: where an arm holding
    /// nothing starts and where `move to=home` takes it. Absent: the sim's default start joints.
    #[serde(default, deserialize_with = "crate::exact_array::exact_opt")]
    pub home_tip_m: Option<[f64; 3]>,
}

/// `[tissue]`: the surface everything lies on, a box whose top face is the surface.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TissueConfig {
    pub surface_height_m: f64,
    /// Centre of the top face, x and y (m).
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub centre_m: [f64; 2],
    /// Size along x and y (m).
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub extent_m: [f64; 2],
    pub thickness_m: f64,
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub color_rgb: [u8; 3],
    /// Each layout turns the tissue (and wound, throws) about the vertical by U(−this, this).
    pub random_rotation_deg: f64,
}

/// One entry of `pieces.colors`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PieceColor {
    pub name: String,
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub rgb: [u8; 3],
}

/// `[pieces]`: damaged-tissue pieces scattered at random for debridement.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PiecesConfig {
    pub count: usize,
    /// Box size x, y, z (m).
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub size_m: [f64; 3],
    /// Colours given to pieces in turn.
    pub colors: Vec<PieceColor>,
    /// Randomisation area on the tissue (tissue frame): centre and half extents (m).
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub area_centre_m: [f64; 2],
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub area_half_extent_m: [f64; 2],
    /// Smallest centre-to-centre distance between two pieces (m).
    pub min_spacing_m: f64,
}

/// `[bowl]`: the open-top bowl pieces are dropped into.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BowlConfig {
    /// Centre of the bowl's bottom, x and y (m); it stands on the surface.
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub position_m: [f64; 2],
    pub bottom_radius_m: f64,
    pub top_radius_m: f64,
    pub height_m: f64,
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub color_rgb: [u8; 3],
}

/// `[wound]`: a straight wound along the tissue frame's x axis.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WoundConfig {
    /// Wound midpoint in the tissue frame (m).
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub centre_m: [f64; 2],
    pub length_m: f64,
    pub width_m: f64,
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub color_rgb: [u8; 3],
}

/// `[throws]`: entry/exit pairs across the wound.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrowsConfig {
    pub count: usize,
    /// Distance between neighbouring throws along the wound (m).
    pub spacing_m: f64,
    /// Entry-to-exit distance across the wound (m); must be below the needle's diameter.
    pub bite_m: f64,
    /// Which end of the wound throw 1 is at: +1 the tissue frame's +x end, −1 the −x end.
    pub first_at_x_sign: f64,
    /// Radius of the marks drawn at entry and exit points (m).
    pub mark_radius_m: f64,
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub mark_color_rgb: [u8; 3],
}

/// `[suturing]`: the kinematic tissue model's tolerances.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuturingConfig {
    pub entry_tolerance_m: f64,
    pub circle_tolerance_m: f64,
    pub grasp_tolerance_m: f64,
    pub jaw_length_m: f64,
}

/// One `[[needles]]` entry: a semicircular needle and its start pose in an arm's jaws.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeedleConfig {
    pub radius_m: f64,
    pub wire_radius_m: f64,
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub color_rgb: [u8; 3],
    /// Start pose: circle centre (m), circle normal, and the direction from the centre to the tail.
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub centre_m: [f64; 3],
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub axis: [f64; 3],
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub tail_direction: [f64; 3],
    /// The arm whose jaws hold it at the start (a key of `[arms]`).
    pub held_by: String,
    /// Where the jaws hold it: angle from the tail along the needle (deg) and depth along the jaws (m).
    pub grasp_angle_deg: f64,
    pub grasp_depth_m: f64,
    /// Needle axis = this sign × jaw z (+1 or −1).
    pub axis_sign: f64,
}

/// `[reach]`: tool-tip heights above the surface at which every target must be reachable.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachConfig {
    pub grasp_height_m: f64,
    pub clearance_height_m: f64,
}

/// `[camera]`: the left eye's pose (OpenCV convention: z forward, x right, y down in the image).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub position_m: [f64; 3],
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub look_at_m: [f64; 3],
    /// World direction that appears up in the image.
    #[serde(deserialize_with = "crate::exact_array::exact")]
    pub image_up: [f64; 3],
}

/// A whole scene file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    /// The file it came from (set by [`SceneConfig::load`]).
    #[serde(skip)]
    pub source: PathBuf,
    pub scene: SceneInfo,
    pub arms: BTreeMap<String, ArmConfig>,
    pub tissue: TissueConfig,
    pub pieces: Option<PiecesConfig>,
    pub bowl: Option<BowlConfig>,
    pub wound: Option<WoundConfig>,
    pub throws: Option<ThrowsConfig>,
    pub suturing: Option<SuturingConfig>,
    #[serde(default)]
    pub needles: Vec<NeedleConfig>,
    pub reach: ReachConfig,
    pub camera: CameraConfig,
}

impl SceneConfig {
    /// Reads, parses and checks a scene file.
    pub fn load(path: &Path) -> Result<Self, FileError> {
        let text = crate::files::read_text(path)?;
        Self::parse(&text, path)
    }

    /// Parses and checks scene text; `path` is used in errors and to resolve arm files.
    pub fn parse(text: &str, path: &Path) -> Result<Self, FileError> {
        let de = toml::Deserializer::new(text);
        let mut config: SceneConfig =
            serde_path_to_error::deserialize(de).map_err(|e| FileError::toml(path, text, e))?;
        config.source = path.to_owned();
        super::scene_check::check(&config)?;
        Ok(config)
    }

    /// An arm's file: the first of [`Self::arm_file_candidates`] that exists (else the first).
    pub fn arm_file(&self, arm: &ArmConfig) -> PathBuf {
        let candidates = self.arm_file_candidates(arm);
        candidates
            .iter()
            .find(|p| p.is_file())
            .unwrap_or(&candidates[0])
            .clone()
    }

    /// Where a relative `arm_file` is looked for, in order: beside the scene file; in the models
    /// folder's `scenes/` (where the shipped scenes are, so a copy of one elsewhere keeps its
    /// `../dvrk/arm/PSM1.json`); in the models folder itself (`dvrk/arm/PSM1.json`). An absolute one is
    /// only itself.
    pub fn arm_file_candidates(&self, arm: &ArmConfig) -> Vec<PathBuf> {
        if arm.arm_file.is_absolute() {
            return vec![arm.arm_file.clone()];
        }
        let models = crate::models::models_dir(None);
        let scene_dir = self.source.parent().unwrap_or_else(|| Path::new(""));
        let mut candidates = Vec::new();
        for dir in [scene_dir, &models.join("scenes"), &models] {
            let candidate = dir.join(&arm.arm_file);
            if !candidates.contains(&candidate) {
                candidates.push(candidate);
            }
        }
        candidates
    }

    /// An error about `field` of this file.
    pub(crate) fn invalid(
        &self,
        field: &str,
        value: impl std::fmt::Debug,
        message: impl Into<String>,
    ) -> FileError {
        FileError::invalid(&self.source, field, format!("{value:?}"), message)
    }
}
