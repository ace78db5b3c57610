//! An open-loop scripted executive: JSON lines of timed arm commands (`move_cp`, `move_jp`, `jaw`), each
//! sent once its time has come and its arm is not busy; the run's summary as plain values.

use std::collections::{BTreeMap, VecDeque};
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use super::arm::{ArmCommand, OperatingState};
use super::sim::{Sim, SimError};
use crate::files::FileError;
use crate::kinematics::tool_down_rotation;

/// One timed command.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptLine {
    /// 1-based line in the file.
    pub line: usize,
    pub at_s: f64,
    pub arm: String,
    pub command: ArmCommand,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MoveCpJson {
    position: [f64; 3],
    rotation: Option<[f64; 9]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LineJson {
    at_s: f64,
    arm: String,
    move_cp: Option<MoveCpJson>,
    move_jp: Option<[f64; 6]>,
    jaw: Option<f64>,
}

/// What is wrong with a line's command (the parser puts it at the line).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum CommandError {
    #[error("`move_cp.position` is not finite: {0:?}")]
    PositionNotFinite([f64; 3]),
    #[error("`move_cp.rotation` is not a rotation matrix (row-major, orthonormal, det +1): {0:?}")]
    NotARotation([f64; 9]),
    #[error("a line needs exactly one of `move_cp`, `move_jp`, `jaw`")]
    NotOneCommand,
}

/// A row-major rotation matrix, checked to be a rotation.
fn rotation(m: &[f64; 9]) -> Result<UnitQuaternion<f64>, CommandError> {
    let r = Matrix3::from_row_slice(m);
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    if !m.iter().all(|v| v.is_finite()) || err > 1e-6 || r.determinant() < 0.0 {
        return Err(CommandError::NotARotation(*m));
    }
    Ok(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(r),
    ))
}

fn command(l: LineJson) -> Result<ArmCommand, CommandError> {
    match (l.move_cp, l.move_jp, l.jaw) {
        (Some(cp), None, None) => {
            if !cp.position.iter().all(|v| v.is_finite()) {
                return Err(CommandError::PositionNotFinite(cp.position));
            }
            // Default orientation: the tool pointing down (world −z).
            let rotation = match &cp.rotation {
                Some(m) => rotation(m)?,
                None => tool_down_rotation(),
            };
            let [x, y, z] = cp.position;
            Ok(ArmCommand::MoveCp(Isometry3::from_parts(
                Translation3::new(x, y, z),
                rotation,
            )))
        }
        (None, Some(q), None) => Ok(ArmCommand::MoveJp(q)),
        (None, None, Some(jaw)) => Ok(ArmCommand::JawMoveJp(jaw)),
        _ => Err(CommandError::NotOneCommand),
    }
}

/// Parses a JSON-lines script (blank lines skipped) against the sim's arm names.
pub fn parse_script(
    text: &str,
    path: &Path,
    arm_names: &[&str],
) -> Result<Vec<ScriptLine>, FileError> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let fail = |message: String| FileError::Line {
            path: path.to_owned(),
            line,
            message,
        };
        if raw.trim().is_empty() {
            continue;
        }
        let json: LineJson = serde_json::from_str(raw).map_err(|e| fail(e.to_string()))?;
        if !json.at_s.is_finite() || json.at_s < 0.0 {
            return Err(fail(format!("`at_s` must be >= 0, got {}", json.at_s)));
        }
        if !arm_names.contains(&json.arm.as_str()) {
            return Err(fail(format!(
                "`arm` is `{}`; this scene has {}",
                json.arm,
                arm_names.join(", ")
            )));
        }
        let (at_s, arm) = (json.at_s, json.arm.clone());
        let command = command(json).map_err(|e| fail(e.to_string()))?;
        out.push(ScriptLine {
            line,
            at_s,
            arm,
            command,
        });
    }
    Ok(out)
}

/// Reads and parses a script file.
pub fn load_script(path: &Path, arm_names: &[&str]) -> Result<Vec<ScriptLine>, FileError> {
    let text = crate::files::read_text(path)?;
    parse_script(&text, path, arm_names)
}

/// How one arm ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmSummary {
    /// Tool tip, world frame (m).
    pub position: [f64; 3],
    /// Every fault reason, in order.
    pub faults: Vec<String>,
}

/// What a scripted run printed (`parsurg sim --json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub sim_time_s: f64,
    pub collisions: usize,
    pub pieces_in_bowl: usize,
    pub throws_completed: usize,
    pub arms: BTreeMap<String, ArmSummary>,
}

/// The summary of `sim` as it stands.
pub fn summary(sim: &Sim) -> Summary {
    let arms = (0..sim.arm_names().len())
        .map(|i| {
            let p = sim.arm_state(i).measured_cp.translation.vector;
            let summary = ArmSummary {
                position: [p.x, p.y, p.z],
                faults: sim.arm(i).faults().to_vec(),
            };
            (sim.arm(i).name.clone(), summary)
        })
        .collect();
    Summary {
        sim_time_s: sim.time_s(),
        collisions: sim.collisions().len(),
        pieces_in_bowl: sim.pieces_in_bowl(),
        throws_completed: sim.throws_completed(),
        arms,
    }
}

/// Runs `script` on `sim`: each arm's lines in file order, a line sent at the first control period at
/// or after its `at_s` in which its arm is not busy. Ends when every line was sent and no arm is busy,
/// or at `duration_s`.
pub fn run_script(
    sim: &mut Sim,
    script: &[ScriptLine],
    duration_s: f64,
) -> Result<Summary, SimError> {
    let names: Vec<String> = sim.arm_names().iter().map(|s| s.to_string()).collect();
    let mut queues: Vec<VecDeque<&ScriptLine>> = vec![VecDeque::new(); names.len()];
    for l in script {
        queues[sim.arm_index(&l.arm)?].push_back(l);
    }
    let end_utime = (duration_s * 1e6).round() as i64;
    loop {
        let busy = |sim: &Sim, i: usize| sim.arm_state(i).operating_state == OperatingState::Busy;
        let done = queues.iter().all(VecDeque::is_empty) && (0..names.len()).all(|i| !busy(sim, i));
        if done || sim.utime() >= end_utime {
            break;
        }
        for (i, queue) in queues.iter_mut().enumerate() {
            let due = queue
                .front()
                .is_some_and(|l| (l.at_s * 1e6).round() as i64 <= sim.utime());
            if due && !busy(sim, i) {
                let l = queue.pop_front().expect("front exists");
                sim.command(&names[i], l.command.clone())?;
            }
        }
        sim.step()?;
    }
    Ok(summary(sim))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each bad command names the file, its line and what is wrong, word for word (JSON has no
    /// non-finite numbers, so the finiteness checks cannot be reached from a file).
    #[test]
    fn a_bad_command_names_the_line_and_the_problem() {
        let path = Path::new("s.jsonl");
        for (line, message) in [
            (
                r#"{"at_s": 0, "arm": "PSM1", "move_cp": {"position": [0, 0, 0], "rotation": [1, 0, 0, 0, 1, 0, 0, 0, -1]}}"#,
                "s.jsonl:2: `move_cp.rotation` is not a rotation matrix (row-major, orthonormal, \
                 det +1): [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0]",
            ),
            (
                r#"{"at_s": 0, "arm": "PSM1", "jaw": 0.5, "move_jp": [0, 0, 0.1, 0, 0, 0]}"#,
                "s.jsonl:2: a line needs exactly one of `move_cp`, `move_jp`, `jaw`",
            ),
        ] {
            let text = format!("\n{line}\n");
            let err = parse_script(&text, path, &["PSM1"]).unwrap_err();
            assert_eq!(err.to_string(), message);
        }
        let good = r#"{"at_s": 1.5, "arm": "PSM1", "jaw": 0.5}"#;
        let lines = parse_script(good, path, &["PSM1"]).unwrap();
        assert_eq!(lines[0].command, ArmCommand::JawMoveJp(0.5));
    }
}
