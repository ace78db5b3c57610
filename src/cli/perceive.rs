//! `parsurg perceive --left L.png --right R.png [--camera FILE] [--frame world|camera] --json`: HSV
//! perception on a recorded or rendered stereo pair; prints the detections as one JSON array (metres).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use parsurg::camera::{read_bgr, Perception, PerceptionConfig, StereoCamera};
use parsurg::world::Task;
use serde::Serialize;

#[derive(Clone, Copy, ValueEnum)]
enum FrameArg {
    World,
    Camera,
}

#[derive(Clone, Copy, ValueEnum)]
enum TaskArg {
    Debridement,
    Mts,
}

#[derive(Args)]
pub struct PerceiveArgs {
    /// Left image (any format OpenCV reads; 8-bit colour)
    #[arg(long, value_name = "L.png")]
    left: PathBuf,
    /// Right image, the same size
    #[arg(long, value_name = "R.png")]
    right: PathBuf,
    /// Camera model file (default: models/ecm.toml; `parsurg render` writes DIR/camera.toml)
    #[arg(long, value_name = "FILE")]
    camera: Option<PathBuf>,
    /// Perception file (default: models/perception.toml)
    #[arg(long, value_name = "FILE")]
    perception: Option<PathBuf>,
    /// Look only for the classes of this task's scenes (default: every class in the file)
    #[arg(long, value_enum)]
    task: Option<TaskArg>,
    /// Frame of the reported positions
    #[arg(long, value_enum, default_value = "world")]
    frame: FrameArg,
    /// Print JSON (the only output format)
    #[arg(long)]
    json: bool,
}

/// One detection as printed: this shape is a contract.
#[derive(Serialize)]
struct DetectionJson<'a> {
    label: &'a str,
    position: [f64; 3],
    left_px: [f64; 2],
    right_px: [f64; 2],
    area_px: f64,
}

pub fn run(ctx: &super::Context, args: PerceiveArgs) -> anyhow::Result<ExitCode> {
    let camera = StereoCamera::load(&args.camera.unwrap_or_else(|| ctx.models.join("ecm.toml")))?;
    let perception_file = args
        .perception
        .unwrap_or_else(|| PerceptionConfig::default_path(&ctx.models));
    let mut config = PerceptionConfig::load(&perception_file)?;
    if let Some(task) = args.task {
        config = config.for_task(match task {
            TaskArg::Debridement => Task::Debridement,
            TaskArg::Mts => Task::Mts,
        });
    }
    let left = read_bgr(&args.left)?;
    let right = read_bgr(&args.right)?;
    let detections = Perception::new(camera, config)?.detect(&left, &right)?;
    let json: Vec<DetectionJson> = detections
        .iter()
        .map(|d| {
            let p = match args.frame {
                FrameArg::World => d.position_world_m,
                FrameArg::Camera => d.position_camera_m,
            };
            DetectionJson {
                label: &d.label,
                position: [p.x, p.y, p.z],
                left_px: [d.left_px.x, d.left_px.y],
                right_px: [d.right_px.x, d.right_px.y],
                area_px: d.area_px,
            }
        })
        .collect();
    // JSON is the only format; --json is accepted for the command line the issue spells out.
    let _ = args.json;
    println!("{}", serde_json::to_string(&json)?);
    Ok(ExitCode::SUCCESS)
}
