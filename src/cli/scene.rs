//! `parsurg scene --scene debridement|mts|FILE --seed N --json`: a scene's layout for one seed, as
//! ground truth in the world frame (metres); the same seed always prints the same bytes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use nalgebra::{Isometry3, Point3};
use parsurg::world::{Layout, SceneConfig};
use serde::Serialize;

#[derive(Args)]
pub struct SceneArgs {
    /// A scene name under models/scenes/ (debridement, mts) or a path to a .toml scene file
    #[arg(long)]
    scene: String,
    /// Trial seed: picks the random layout
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON (the only output format)
    #[arg(long)]
    json: bool,
}

/// A scene argument as a file: a path if it names one, else `models/scenes/NAME.toml`.
pub fn scene_file(models: &Path, scene: &str) -> anyhow::Result<PathBuf> {
    let as_path = scene.ends_with(".toml") || Path::new(scene).components().count() > 1;
    super::named::named_file(models, "scenes", "toml", "scene", scene, as_path)
}

/// A trial's scene: `--scene` (a name or a path) when given, else the scene named after the task.
pub fn trial_scene_file(
    models: &Path,
    task: &str,
    scene: Option<&Path>,
) -> anyhow::Result<PathBuf> {
    let name = scene.map_or(task.to_owned(), |s| s.to_string_lossy().into_owned());
    scene_file(models, &name)
}

fn matrix(iso: &Isometry3<f64>) -> [f64; 16] {
    let m = iso.to_homogeneous();
    std::array::from_fn(|i| m[(i / 4, i % 4)])
}

fn point(p: &Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

#[derive(Serialize)]
struct ArmJson {
    world_from_rcm: [f64; 16],
}

#[derive(Serialize)]
struct PieceJson {
    id: usize,
    color: String,
    rgb: [u8; 3],
    position: [f64; 3],
    size_m: [f64; 3],
    world_from_piece: [f64; 16],
}

#[derive(Serialize)]
struct BowlJson {
    position: [f64; 3],
    radius_m: f64,
    bottom_radius_m: f64,
    height_m: f64,
}

#[derive(Serialize)]
struct ThrowJson {
    id: usize,
    entry: [f64; 3],
    exit: [f64; 3],
}

#[derive(Serialize)]
struct NeedleJson {
    id: usize,
    position: [f64; 3],
    tip: [f64; 3],
    tail: [f64; 3],
    radius_m: f64,
    held_by: String,
    world_from_needle: [f64; 16],
    world_from_jaw: [f64; 16],
}

#[derive(Serialize)]
struct LayoutJson {
    scene: String,
    seed: u64,
    task: parsurg::world::Task,
    arms: BTreeMap<String, ArmJson>,
    tissue_rotation_rad: f64,
    pieces: Vec<PieceJson>,
    bowl: Option<BowlJson>,
    throws: Vec<ThrowJson>,
    needles: Vec<NeedleJson>,
    camera: BTreeMap<&'static str, [f64; 16]>,
}

fn to_json(layout: &Layout) -> LayoutJson {
    LayoutJson {
        scene: layout.scene.clone(),
        seed: layout.seed,
        task: layout.task,
        arms: layout
            .arms
            .iter()
            .map(|a| {
                let json = ArmJson {
                    world_from_rcm: matrix(&a.world_from_rcm),
                };
                (a.name.clone(), json)
            })
            .collect(),
        tissue_rotation_rad: layout.tissue_rotation_rad,
        pieces: layout
            .pieces
            .iter()
            .map(|p| PieceJson {
                id: p.id,
                color: p.color.clone(),
                rgb: p.rgb,
                position: point(&p.position()),
                size_m: [p.size_m.x, p.size_m.y, p.size_m.z],
                world_from_piece: matrix(&p.world_from_piece),
            })
            .collect(),
        bowl: layout.bowl.as_ref().map(|b| BowlJson {
            position: point(&b.position),
            radius_m: b.top_radius_m,
            bottom_radius_m: b.bottom_radius_m,
            height_m: b.height_m,
        }),
        throws: layout
            .throws
            .iter()
            .map(|t| ThrowJson {
                id: t.id,
                entry: point(&t.entry),
                exit: point(&t.exit),
            })
            .collect(),
        needles: layout
            .needles
            .iter()
            .map(|n| NeedleJson {
                id: n.id,
                position: point(&Point3::from(n.world_from_needle.translation.vector)),
                tip: point(&n.tip()),
                tail: point(&n.tail()),
                radius_m: n.radius_m,
                held_by: n.held_by.clone(),
                world_from_needle: matrix(&n.world_from_needle),
                world_from_jaw: matrix(&n.world_from_jaw()),
            })
            .collect(),
        camera: BTreeMap::from([("world_from_camera", matrix(&layout.world_from_camera))]),
    }
}

pub fn run(ctx: &super::Context, args: SceneArgs) -> anyhow::Result<ExitCode> {
    let file = scene_file(&ctx.models, &args.scene)?;
    let config = SceneConfig::load(&file)?;
    let layout = config
        .layout(args.seed)
        .with_context(|| format!("laying out seed {}", args.seed))?;
    // JSON is the only format; --json is accepted for the command line the issue spells out.
    let _ = args.json;
    outln!("{}", serde_json::to_string(&to_json(&layout))?)?;
    Ok(ExitCode::SUCCESS)
}
