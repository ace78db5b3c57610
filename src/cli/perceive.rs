//! `parsurg perceive --left L.png --right R.png [--camera FILE] [--frame world|camera] --json`: HSV
//! perception on a recorded or rendered stereo pair; prints the detections as one JSON array (metres).
//! Without `--camera` it uses the `camera.toml` beside the left image, else models/ecm.toml, and says so.
//! `parsurg perceive --live --url URL --scene S --seed N`: the same on every `ECM/stereo` frame of a
//! trial, as a lockstep peer of `parsurg sim` (its detections on `perception/detections`).

use std::path::{Path, PathBuf};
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

#[derive(Args)]
pub struct PerceiveArgs {
    /// Left image (any format OpenCV reads; 8-bit colour)
    #[arg(long, value_name = "L.png", required_unless_present = "live")]
    left: Option<PathBuf>,
    /// Right image, the same size
    #[arg(long, value_name = "R.png", required_unless_present = "live")]
    right: Option<PathBuf>,
    /// Camera model file (default: camera.toml beside the left image, as `parsurg render` writes it,
    /// else models/ecm.toml); the one used is said on stderr
    #[arg(long, value_name = "FILE", conflicts_with = "live")]
    camera: Option<PathBuf>,
    /// Perception file (default: models/perception.toml)
    #[arg(long, value_name = "FILE", conflicts_with = "live")]
    perception: Option<PathBuf>,
    /// Live: perceive every stereo frame of a trial on the bus (a lockstep peer of `parsurg sim`),
    /// with models/ecm.toml placed as the scene's layout puts it and models/perception.toml
    #[arg(long, conflicts_with_all = ["left", "right"], requires = "url")]
    pub(crate) live: bool,
    /// Live: the LCM URL of the sim's bus
    #[arg(long)]
    url: Option<String>,
    /// Live: the scene (a name under models/scenes/ or a .toml file)
    #[arg(long, default_value = "debridement")]
    scene: String,
    /// Live: the trial's seed (where the layout puts the camera)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Live: give up after this many seconds without a message from the sim
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    sim_timeout_s: f64,
    /// Live: the trial's run id (hex, as warnings print it): follow only this run's ticks, acks and summary,
    /// not the first join tick heard (`parsurg sim --run-id` gives the sim the same; `run --processes`
    /// sets both). Without it, traffic of another run heard before the sim's first tick can capture it
    #[arg(long, value_name = "HEX", value_parser = parsurg::trial::run_filter::parse_run_id, requires = "live")]
    run_id: Option<i64>,
    /// Look only for the classes of this task's scenes (default: every class in the file)
    #[arg(long, value_enum)]
    task: Option<Task>,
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
    if args.live {
        return live(ctx, &args);
    }
    let (Some(left), Some(right)) = (&args.left, &args.right) else {
        anyhow::bail!("--left and --right are required (or --live)");
    };
    let camera_file = camera_file(ctx, args.camera, left);
    eprintln!("parsurg perceive: camera {}", camera_file.display());
    let camera = StereoCamera::load(&camera_file)?;
    let perception_file = args
        .perception
        .unwrap_or_else(|| PerceptionConfig::default_path(&ctx.models));
    let mut config = PerceptionConfig::load(&perception_file)?;
    if let Some(task) = args.task {
        config = config.for_task(task);
    }
    let left = read_bgr(left)?;
    let right = read_bgr(right)?;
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
    outln!("{}", serde_json::to_string(&json)?)?;
    Ok(ExitCode::SUCCESS)
}

/// The camera model: `--camera`, else the `camera.toml` beside the left image (`parsurg render` writes
/// one with the scene's placement), else models/ecm.toml.
fn camera_file(ctx: &super::Context, camera: Option<PathBuf>, left: &Path) -> PathBuf {
    camera.unwrap_or_else(|| {
        let beside = left
            .parent()
            .unwrap_or_else(|| Path::new(""))
            .join("camera.toml");
        if beside.is_file() {
            beside
        } else {
            ctx.models.join("ecm.toml")
        }
    })
}

/// `perceive --live`: perception as a lockstep peer of `parsurg sim`.
pub(crate) fn live(ctx: &super::Context, args: &PerceiveArgs) -> anyhow::Result<ExitCode> {
    use anyhow::Context as _;
    use parsurg::trial::peer::{run_perception_peer, PeerEnd};
    parsurg::trial::interrupt::install().map_err(anyhow::Error::msg)?;
    let scene = super::scene::scene_file(&ctx.models, &args.scene)?;
    let layout = parsurg::world::SceneConfig::load(&scene)?
        .layout(args.seed)
        .with_context(|| format!("laying out seed {}", args.seed))?;
    let perception =
        parsurg::trial::run::opencv_perception(&ctx.models, &layout).map_err(anyhow::Error::msg)?;
    let url = args
        .url
        .as_deref()
        .context("--url is required with --live")?;
    let sim_timeout = super::sim::seconds("--sim-timeout-s", args.sim_timeout_s)?;
    match run_perception_peer(perception, url, sim_timeout, ctx.lockstep, args.run_id)
        .context("live perception")?
    {
        PeerEnd::TrialOver(_) => Ok(ExitCode::SUCCESS),
        PeerEnd::Interrupted => Ok(ExitCode::from(130)),
    }
}
