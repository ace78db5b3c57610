//! `parsurg render --scene debridement|mts --seed N --out DIR`: the endoscope's view of a scene's start,
//! written as DIR/left.png, DIR/right.png (8-bit BGR), DIR/depth.png (left eye, 16-bit, millimetres, 0 =
//! nothing) and DIR/camera.toml (the camera model with the scene's placement, for `parsurg perceive`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use parsurg::camera::{write_bgr, write_depth_mm_png, Renderer, StereoCamera};
use parsurg::world::{SceneConfig, Sim, SimOptions};

#[derive(Args)]
pub struct RenderArgs {
    /// A scene name under models/scenes/ (debridement, mts) or a path to a .toml scene file
    #[arg(long)]
    scene: String,
    /// Trial seed: picks the random layout
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder (created if missing)
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Camera model file (default: models/ecm.toml); the scene's camera placement overrides its pose
    #[arg(long, value_name = "FILE")]
    camera: Option<PathBuf>,
}

pub fn run(ctx: &super::Context, args: RenderArgs) -> anyhow::Result<ExitCode> {
    let file = super::scene::scene_file(&ctx.models, &args.scene)?;
    let layout = SceneConfig::load(&file)?
        .layout(args.seed)
        .with_context(|| format!("laying out seed {}", args.seed))?;
    let sim = Sim::new(&layout, SimOptions::default()).context("building the sim")?;
    let camera_file = args.camera.unwrap_or_else(|| ctx.models.join("ecm.toml"));
    let camera = StereoCamera::load(&camera_file)?.with_world_from_camera(layout.world_from_camera);
    let frames = Renderer::new(camera.clone()).render(&sim.visual_shapes());
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create folder", args.out.display()))?;
    write_bgr(&args.out.join("left.png"), &frames.left)?;
    write_bgr(&args.out.join("right.png"), &frames.right)?;
    write_depth_mm_png(&args.out.join("depth.png"), &frames.left)?;
    let camera_out = args.out.join("camera.toml");
    std::fs::write(&camera_out, camera.to_toml())
        .with_context(|| format!("{}: cannot write", camera_out.display()))?;
    Ok(ExitCode::SUCCESS)
}
