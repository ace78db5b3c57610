//! The PSM description in the dVRK's own JSON format (arm file → kinematic file + tool file; JSON with
//! `//` and `/* */` comments; modified DH), loaded with errors that name the file, the field and the line.

use std::path::{Path, PathBuf};

use nalgebra::Matrix4;
use serde::Deserialize;

use crate::files::FileError;

/// Whether a joint turns or slides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointType {
    Revolute,
    Prismatic,
}

/// One modified-DH (Craig) row as the dVRK writes it: θ (or d) = joint value + `offset`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DhRow {
    pub name: String,
    pub alpha: f64,
    #[serde(rename = "A")]
    pub a: f64,
    pub theta: f64,
    #[serde(rename = "D")]
    pub d: f64,
    #[serde(rename = "type")]
    pub joint_type: JointType,
    #[serde(default)]
    pub offset: f64,
    pub qmin: f64,
    pub qmax: f64,
}

/// Jaw opening limits (rad).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct JawLimits {
    pub qmin: f64,
    pub qmax: f64,
}

/// Per-joint velocity and acceleration limits of `move_jp` / `move_cp` (rad/s, m/s, rad/s², m/s²).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct MoveLimits {
    pub velocity: [f64; 6],
    pub acceleration: [f64; 6],
    pub jaw_velocity: f64,
    pub jaw_acceleration: f64,
}

impl Default for MoveLimits {
    /// The dVRK's own trajectory limits for the PSM (sawIntuitiveResearchKit
    /// `mtsIntuitiveResearchKitPSM.cpp`): yaw/pitch 90°/s and 90°/s², insertion 0.2 m/s and
    /// 0.2 m/s², roll/wrist/jaw 1080°/s and 720°/s². Used when an arm file does not set them.
    fn default() -> Self {
        let deg = std::f64::consts::PI / 180.0;
        Self {
            velocity: [
                90.0 * deg,
                90.0 * deg,
                0.2,
                1080.0 * deg,
                1080.0 * deg,
                1080.0 * deg,
            ],
            acceleration: [
                90.0 * deg,
                90.0 * deg,
                0.2,
                720.0 * deg,
                720.0 * deg,
                720.0 * deg,
            ],
            jaw_velocity: 1080.0 * deg,
            jaw_acceleration: 720.0 * deg,
        }
    }
}

/// A whole PSM: the arm's three joints, the tool's three joints, the jaw and the tool-tip offset.
#[derive(Debug, Clone, PartialEq)]
pub struct PsmModel {
    /// The arm file this came from.
    pub source: PathBuf,
    /// Six rows: yaw, pitch, insertion (kinematic file), then roll, wrist pitch, wrist yaw (tool file).
    pub joints: Vec<DhRow>,
    pub jaw: JawLimits,
    /// last DH frame → tool tip (the dVRK's `tooltip_offset`).
    pub tooltip_offset: Matrix4<f64>,
    pub move_limits: MoveLimits,
}

#[derive(Deserialize)]
struct DhSection {
    convention: String,
    joints: Vec<DhRow>,
}

#[derive(Deserialize)]
struct KinematicFile {
    #[serde(rename = "DH")]
    dh: DhSection,
}

#[derive(Deserialize)]
struct ToolFile {
    #[serde(rename = "DH")]
    dh: DhSection,
    jaw: JawLimits,
    tooltip_offset: [[f64; 4]; 4],
}

#[derive(Deserialize)]
struct ArmFile {
    kinematic: String,
    tool: String,
    /// parsurg's addition; the dVRK keeps these in code.
    #[serde(default)]
    move_limits: Option<MoveLimits>,
}

/// Reads a JSON file with comments into `T`, naming the field and position of any error.
pub(crate) fn read_json_with_comments<T: serde::de::DeserializeOwned>(
    path: &Path,
) -> Result<T, FileError> {
    let text = crate::files::read_text(path)?;
    let stripped = json_comments::StripComments::new(text.as_bytes());
    let mut de = serde_json::Deserializer::from_reader(stripped);
    serde_path_to_error::deserialize(&mut de).map_err(|e| FileError::json(path, e))
}

/// Finds `relative` next to `base_file` or in one of its ancestor folders (the dVRK's share/ layout:
/// `arm/X.json` names `kinematic/PSM.json` relative to share/).
fn resolve(base_file: &Path, relative: &str) -> Result<PathBuf, Vec<PathBuf>> {
    let mut tried = Vec::new();
    let mut dir = base_file.parent();
    while let Some(d) = dir {
        let candidate = d.join(relative);
        if candidate.is_file() {
            return Ok(candidate);
        }
        tried.push(candidate);
        dir = d.parent();
    }
    Err(tried)
}

impl PsmModel {
    /// Loads an arm file (e.g. `models/dvrk/arm/PSM_LARGE_NEEDLE_DRIVER.json`, or a lab's own dVRK
    /// `PSM*.json`) and the kinematic and tool files it names.
    pub fn load(arm_file: &Path) -> Result<Self, FileError> {
        let arm: ArmFile = read_json_with_comments(arm_file)?;
        let not_found = |field, name: &str, tried: Vec<PathBuf>| FileError::NotFound {
            path: arm_file.to_owned(),
            field,
            name: name.to_owned(),
            tried: tried
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
        };
        let kinematic_path = resolve(arm_file, &arm.kinematic)
            .map_err(|tried| not_found("kinematic", &arm.kinematic, tried))?;
        // "LARGE_NEEDLE_DRIVER:400006" → tool/LARGE_NEEDLE_DRIVER_400006.json
        let tool_relative = format!("tool/{}.json", arm.tool.replace(':', "_"));
        let tool_path = resolve(arm_file, &tool_relative)
            .map_err(|tried| not_found("tool", &arm.tool, tried))?;

        let kinematic: KinematicFile = read_json_with_comments(&kinematic_path)?;
        let tool: ToolFile = read_json_with_comments(&tool_path)?;
        check_dh(&kinematic_path, &kinematic.dh, 3)?;
        check_dh(&tool_path, &tool.dh, 3)?;

        let m = tool.tooltip_offset;
        let tooltip_offset = Matrix4::from_fn(|r, c| m[r][c]);
        check_rigid(&tool_path, "tooltip_offset", &tooltip_offset)?;
        for (field, value) in [("jaw.qmin", tool.jaw.qmin), ("jaw.qmax", tool.jaw.qmax)] {
            if !value.is_finite() {
                let message = "must be a finite number";
                return Err(FileError::invalid(
                    &tool_path,
                    field,
                    value.to_string(),
                    message,
                ));
            }
        }
        if tool.jaw.qmin >= tool.jaw.qmax {
            return Err(FileError::invalid_field(
                &tool_path,
                "jaw",
                format!("qmin {} is not below qmax {}", tool.jaw.qmin, tool.jaw.qmax),
            ));
        }
        if let Some(limits) = &arm.move_limits {
            check_move_limits(arm_file, limits)?;
        }
        let mut joints = kinematic.dh.joints;
        joints.extend(tool.dh.joints);
        Ok(Self {
            source: arm_file.to_owned(),
            joints,
            jaw: tool.jaw,
            tooltip_offset,
            move_limits: arm.move_limits.unwrap_or_default(),
        })
    }
}

/// Every limit a positive, finite number (a zero or negative one would make every motion fail or
/// never end).
fn check_move_limits(path: &Path, limits: &MoveLimits) -> Result<(), FileError> {
    let joints = |name: &'static str, values: [f64; 6]| {
        (0..6).map(move |i| (format!("move_limits.{name}[{i}]"), values[i]))
    };
    let jaw = [
        ("move_limits.jaw_velocity".to_owned(), limits.jaw_velocity),
        (
            "move_limits.jaw_acceleration".to_owned(),
            limits.jaw_acceleration,
        ),
    ];
    for (field, value) in joints("velocity", limits.velocity)
        .chain(joints("acceleration", limits.acceleration))
        .chain(jaw)
    {
        if !(value.is_finite() && value > 0.0) {
            let message = "must be a positive, finite number";
            return Err(FileError::invalid(path, field, value.to_string(), message));
        }
    }
    Ok(())
}

fn check_dh(path: &Path, dh: &DhSection, expected: usize) -> Result<(), FileError> {
    let invalid = |field: String, message: String| FileError::invalid_field(path, field, message);
    if dh.convention != "modified" {
        return Err(invalid(
            "DH.convention".into(),
            format!(
                "`{}` is not supported; parsurg reads modified DH (Craig) only",
                dh.convention
            ),
        ));
    }
    if dh.joints.len() != expected {
        return Err(invalid(
            "DH.joints".into(),
            format!("expected {expected} joints, found {}", dh.joints.len()),
        ));
    }
    for (i, j) in dh.joints.iter().enumerate() {
        let values = [j.alpha, j.a, j.theta, j.d, j.offset, j.qmin, j.qmax];
        if values.iter().any(|v| !v.is_finite()) {
            return Err(invalid(
                format!("DH.joints[{i}]"),
                "non-finite value".into(),
            ));
        }
        if j.qmin > j.qmax {
            return Err(invalid(
                format!("DH.joints[{i}].qmin"),
                format!("qmin {} is above qmax {}", j.qmin, j.qmax),
            ));
        }
    }
    Ok(())
}

fn check_rigid(path: &Path, field: &str, m: &Matrix4<f64>) -> Result<(), FileError> {
    let r = m.fixed_view::<3, 3>(0, 0);
    let orthonormal = (r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-6;
    let bottom =
        (m.fixed_view::<1, 4>(3, 0) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).norm();
    if !orthonormal || bottom > 1e-12 || r.determinant() < 0.0 {
        return Err(FileError::invalid_field(
            path,
            field,
            "not a rigid transform (rotation must be orthonormal, last row 0 0 0 1)",
        ));
    }
    Ok(())
}
