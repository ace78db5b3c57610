//! `parsurg kin fk|ik`: batch PSM kinematics over stdin, one JSON line out per line in.
//! A bad line gets `{"error":..}` and processing goes on; the exit status is 1 if any line failed.

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, Subcommand};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use parsurg::kinematics::{JointPositions, Psm, NUM_JOINTS};
use serde_json::json;

#[derive(Subcommand)]
pub enum KinCommand {
    /// Reads lines of 6 joint values (rad, rad, m, rad, rad, rad); writes the tool tip in the RCM frame
    Fk(ArmArgs),
    /// Reads lines of 12 values (position m, then row-major rotation); writes {"q":[6 joints]}
    Ik {
        #[command(flatten)]
        arm: ArmArgs,
        /// Joints to start the first line from (later lines start from the previous answer)
        #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
        seed: Option<Vec<f64>>,
    },
}

#[derive(Args)]
pub struct ArmArgs {
    /// Arm name: models/dvrk/arm/NAME.json
    #[arg(long, default_value = "PSM1")]
    arm: String,
    /// Another dVRK arm file (e.g. a lab's own PSM*.json); overrides --arm
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
}

impl ArmArgs {
    fn load(&self, ctx: &super::Context) -> anyhow::Result<Psm> {
        let file = match &self.model {
            Some(f) => f.clone(),
            None => parsurg::models::arm_file(&ctx.models, &self.arm),
        };
        Psm::load(&file).with_context(|| format!("loading arm `{}`", file.display()))
    }
}

pub fn run(ctx: &super::Context, cmd: KinCommand) -> anyhow::Result<ExitCode> {
    let stdin = std::io::stdin().lock();
    let stdout = std::io::stdout().lock();
    let failed = match cmd {
        KinCommand::Fk(arm) => {
            let psm = arm.load(ctx)?;
            batch(stdin, stdout, |line| fk_line(&psm, line))?
        }
        KinCommand::Ik { arm, seed } => {
            let psm = arm.load(ctx)?;
            let mut current: JointPositions = match seed {
                Some(s) => checked_seed(&s)?,
                None => [0.0, 0.0, 0.12, 0.0, 0.0, 0.0],
            };
            batch(stdin, stdout, |line| {
                let q = ik_line(&psm, line, &current)?;
                current = q;
                Ok(json!({ "q": q }))
            })?
        }
    };
    Ok(if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// `--seed`'s joints: six finite values, each one named when it is not.
fn checked_seed(values: &[f64]) -> anyhow::Result<JointPositions> {
    if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        anyhow::bail!(
            "--seed value {} is `{v}`: joints must be finite numbers",
            i + 1
        );
    }
    values.try_into().map_err(|_| {
        anyhow::anyhow!(
            "--seed takes {NUM_JOINTS} comma-separated joint values, got {}",
            values.len()
        )
    })
}

/// Runs `f` on every non-blank line; returns whether any line failed.
fn batch(
    input: impl BufRead,
    mut output: impl Write,
    mut f: impl FnMut(&str) -> anyhow::Result<serde_json::Value>,
) -> anyhow::Result<bool> {
    let mut failed = false;
    for (n, line) in input.lines().enumerate() {
        let line = line.context("reading stdin")?;
        if line.trim().is_empty() {
            continue;
        }
        let value = f(&line).unwrap_or_else(|e| {
            failed = true;
            json!({ "error": format!("line {}: {e}", n + 1) })
        });
        writeln!(output, "{value}").map_err(super::output::stdout_error)?;
    }
    output.flush().map_err(super::output::stdout_error)?;
    Ok(failed)
}

fn parse_values(line: &str, expected: usize) -> anyhow::Result<Vec<f64>> {
    let values: Vec<f64> = line
        .split(',')
        .enumerate()
        .map(|(i, s)| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    // "0 0 0.12 …" is one unparsable value: say how values are separated.
                    let hint = if s.split_whitespace().count() > 1 {
                        " (separate the values with commas)"
                    } else {
                        ""
                    };
                    anyhow::anyhow!("value {} `{s}` is not a finite number{hint}", i + 1)
                })
        })
        .collect::<anyhow::Result<_>>()?;
    if values.len() != expected {
        anyhow::bail!(
            "expected {expected} comma-separated values, got {}",
            values.len()
        );
    }
    Ok(values)
}

fn fk_line(psm: &Psm, line: &str) -> anyhow::Result<serde_json::Value> {
    let v = parse_values(line, NUM_JOINTS)?;
    let q: JointPositions = v.try_into().expect("length checked");
    let (lo, hi) = psm.limits();
    for i in 0..NUM_JOINTS {
        if q[i] < lo[i] || q[i] > hi[i] {
            anyhow::bail!(
                "joint {} ({}) = {} is outside its limits [{}, {}]",
                i + 1,
                psm.model().joints[i].name,
                q[i],
                lo[i],
                hi[i]
            );
        }
    }
    let tip = psm.fk(&q);
    let r = tip.rotation.to_rotation_matrix();
    let m = r.matrix();
    let rotation: Vec<f64> = (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| m[(i, j)])
        .collect();
    Ok(json!({
        "position": [tip.translation.x, tip.translation.y, tip.translation.z],
        "rotation": rotation,
    }))
}

fn ik_line(psm: &Psm, line: &str, seed: &JointPositions) -> anyhow::Result<JointPositions> {
    let v = parse_values(line, 12)?;
    let r = Matrix3::from_row_slice(&v[3..12]);
    if (r.transpose() * r - Matrix3::identity()).norm() > 1e-6 || r.determinant() < 0.0 {
        anyhow::bail!("rotation (values 4-12) is not orthonormal with determinant +1");
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let goal = Isometry3::from_parts(Translation3::new(v[0], v[1], v[2]), rotation);
    Ok(psm.ik(&goal, seed)?)
}

#[cfg(test)]
mod tests {
    use super::parse_values;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    /// The stdin parser, over arbitrary lines and lines of numbers, NaN, inf and junk (fixed seed):
    /// never a panic; what it accepts is exactly `expected` finite values.
    #[test]
    fn the_stdin_parser_takes_any_line_without_a_panic() {
        let token = prop_oneof![
            any::<f64>().prop_map(|v| v.to_string()),
            Just("nan".to_owned()),
            Just("inf".to_owned()),
            Just("-inf".to_owned()),
            Just(String::new()),
            "[ 0-9eE.+-]{0,8}",
            "\\PC{0,6}",
        ];
        let line = prop_oneof![
            proptest::collection::vec(token, 0..16).prop_map(|t| t.join(",")),
            "\\PC{0,80}",
        ];
        let config = Config {
            cases: 5000,
            failure_persistence: None,
            ..Config::default()
        };
        let mut runner =
            TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]));
        runner
            .run(
                &(line, prop_oneof![Just(6_usize), Just(12_usize)]),
                |(line, expected)| {
                    if let Ok(values) = parse_values(&line, expected) {
                        prop_assert_eq!(values.len(), expected);
                        prop_assert!(values.iter().all(|v| v.is_finite()));
                    }
                    Ok(())
                },
            )
            .unwrap();
    }

    #[test]
    fn space_separated_values_are_told_to_use_commas() {
        let err = super::parse_values("0 0 0.12 0 0 0", 6)
            .unwrap_err()
            .to_string();
        assert!(err.contains("separate the values with commas"), "{err}");
        let err = super::parse_values("0,x,0.12,0,0,0", 6)
            .unwrap_err()
            .to_string();
        assert_eq!(err, "value 2 `x` is not a finite number");
    }
}
