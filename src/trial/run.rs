//! One trial in one process: sim, perception, executive and logger wired over one LCM handle
//! (`memq://` by default) in lockstep — the sim publishes a tick, every peer acknowledges it, then the
//! sim advances. Same seed, same messages, same summary.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::endoscope::RenderedEndoscope;
use super::exec_node::{self, ExecNode, EXEC_INPUTS};
use super::inbox::Inbox;
use super::perception_cv::OpenCvPerception;
use super::perception_node::{self, Perceive, PerceptionNode, PERCEPTION_INPUTS};
use super::sim_node::{Endoscope, Input, SimNode, SIM_INPUTS};
use super::skills::{SimSkills, SkillParams};
use crate::bus::{EventLogWriter, Lcm};
use crate::world::collision::CollisionResponse;
use crate::world::scene::{SceneConfig, Task};
use crate::world::sim::{Sim, SimOptions};

/// ChaCha stream of the executive skills' RNG within a trial's seed.
const SKILLS_RNG_STREAM: u64 = 7;

/// Sim time after the plan ends during which dropped pieces may come to rest. Chosen: 2 s, several
/// times the ~0.1 s a piece takes to fall from the clearance height and settle.
pub const SETTLE_S: f64 = 2.0;

/// What `parsurg run` prints (a contract: scripts read these fields).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialSummary {
    pub task: String,
    pub plan: String,
    pub seed: u64,
    pub success: bool,
    pub completion_time_s: f64,
    pub collisions: usize,
    pub pieces_in_bowl: usize,
    pub pieces_total: usize,
    pub throws_completed: usize,
    pub throws_total: usize,
    pub max_concurrent_moving_arms: usize,
    pub failure: Option<String>,
    /// Sim time simulated, s (the plan's time plus the settling after it).
    pub sim_time_s: f64,
}

/// Why a trial could not be set up (a trial that runs and fails is a summary with `success: false`).
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    #[error(transparent)]
    Scene(#[from] crate::world::scene::SceneError),
    #[error(transparent)]
    Sim(#[from] crate::world::sim::SimError),
    #[error("{0}")]
    Plan(String),
    #[error("plan `{plan}` is for {plan_task}, but the scene is {scene_task}")]
    TaskMismatch {
        plan: String,
        plan_task: String,
        scene_task: String,
    },
    #[error(transparent)]
    Transport(#[from] crate::bus::TransportError),
    #[error(transparent)]
    Log(#[from] crate::bus::EventLogError),
    #[error("{0}")]
    Setup(String),
}

/// How to run one trial.
#[derive(Debug, Clone)]
pub struct TrialConfig {
    pub scene: PathBuf,
    pub plan: PathBuf,
    pub seed: u64,
    pub collision_response: CollisionResponse,
    pub url: String,
    pub log: Option<PathBuf>,
    /// Pace ticks to the wall clock (for watching live); off: as fast as the machine goes.
    pub realtime: bool,
    /// The models folder (camera and perception files).
    pub models: PathBuf,
}

/// Skill parameters from the scene file: heights and the bowl area, no object positions.
pub fn skill_params(scene: &SceneConfig, layout: &crate::world::Layout) -> SkillParams {
    let bowl_area_radius_m = scene
        .bowl
        .as_ref()
        // Chosen: the rim plus 14 mm, room for an 8 mm instrument beside it.
        .map(|b| b.top_radius_m + 0.014)
        .unwrap_or(0.0);
    SkillParams {
        surface_height_m: scene.tissue.surface_height_m,
        grasp_height_m: scene.reach.grasp_height_m,
        clearance_height_m: scene.reach.clearance_height_m,
        bowl_area_radius_m,
        rcm_positions: layout
            .arms
            .iter()
            .map(|a| (a.name.clone(), a.world_from_rcm.translation.vector.into()))
            .collect(),
        // Arm names that are not PSMs already stop `SimSkills::new`.
        suturing: super::suture_params::SutureParams::from_scene(scene, layout)
            .ok()
            .flatten(),
    }
}

/// Runs one trial with the given endoscope and perception.
pub fn run_trial<E: Endoscope, P: Perceive>(
    config: &TrialConfig,
    make_endoscope: impl FnOnce(&crate::world::Layout) -> Result<E, String>,
    perception: impl FnOnce(&crate::world::Layout) -> Result<P, String>,
) -> Result<TrialSummary, TrialError> {
    let scene = SceneConfig::load(&config.scene)?;
    let layout = scene.layout(config.seed)?;
    let document =
        crate::exec::load_plan(&config.plan).map_err(|e| TrialError::Plan(e.to_string()))?;
    let plan_name = plan_name(&config.plan);
    let scene_task = task_name(layout.task);
    if let Some(plan_task) = document.task.as_deref() {
        if plan_task != scene_task {
            return Err(TrialError::TaskMismatch {
                plan: plan_name,
                plan_task: plan_task.to_owned(),
                scene_task: scene_task.to_owned(),
            });
        }
    }
    let sim = Sim::new(
        &layout,
        SimOptions {
            collision_response: config.collision_response,
            ..SimOptions::default()
        },
    )?;
    let endoscope = make_endoscope(&layout).map_err(TrialError::Setup)?;
    let perceive = perception(&layout).map_err(TrialError::Setup)?;
    // The skills' RNG (tie breaks) is the trial's, on its own stream so it never repeats the layout's draws.
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    rng.set_stream(SKILLS_RNG_STREAM);
    let skills = SimSkills::new(skill_params(&scene, &layout), rng)
        .map_err(|e| TrialError::Setup(e.to_string()))?;

    let lcm = Lcm::new(&config.url)?;
    let sim_inbox = Inbox::subscribe(&lcm, SIM_INPUTS)?;
    let exec_inbox = Inbox::subscribe(&lcm, EXEC_INPUTS)?;
    let perception_inbox = Inbox::subscribe(&lcm, PERCEPTION_INPUTS)?;
    let log_inbox = match &config.log {
        Some(_) => Some(Inbox::subscribe(&lcm, &[".*"])?),
        None => None,
    };
    let mut log = match &config.log {
        Some(path) => Some(EventLogWriter::create(path)?),
        None => None,
    };

    let mut sim_node = SimNode::new(sim, endoscope);
    let mut exec = ExecNode::new(plan_name.clone(), Arc::new(document), skills);
    let mut perception = PerceptionNode::new(perceive);
    let peers: BTreeSet<String> = [exec_node::PEER, perception_node::PEER]
        .into_iter()
        .map(String::from)
        .collect();
    let timeout_utime = (layout.timeout_s * 1e6) as i64;
    let mut publish_error = None;
    let mut end: Option<(String, String, i64)> = None;

    let wall_start = std::time::Instant::now();
    loop {
        let utime = sim_node.sim.utime();
        if config.realtime {
            let due = std::time::Duration::from_micros(utime.max(0) as u64);
            if let Some(wait) = due.checked_sub(wall_start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        {
            let mut publish = |channel: &str, bytes: Vec<u8>| {
                if let Err(e) = lcm.publish(channel, &bytes) {
                    publish_error.get_or_insert(e.to_string());
                }
            };
            sim_node.publish_tick(&mut publish);
        }
        let mut acked = BTreeSet::new();
        while acked != peers {
            let handled = lcm.handle_pending()?;
            let mut publish = |channel: &str, bytes: Vec<u8>| {
                if let Err(e) = lcm.publish(channel, &bytes) {
                    publish_error.get_or_insert(e.to_string());
                }
            };
            if let (Some(inbox), Some(writer)) = (&log_inbox, log.as_mut()) {
                for (channel, data) in inbox.drain() {
                    writer.write(utime, &channel, &data)?;
                }
            }
            for (channel, data) in perception_inbox.drain() {
                perception.handle(&channel, &data, &mut publish);
            }
            for (channel, data) in exec_inbox.drain() {
                exec.handle(&channel, &data);
            }
            let stepped = exec.step(&mut publish);
            let mut heard = false;
            for (channel, data) in sim_inbox.drain() {
                heard = true;
                match sim_node.handle(&channel, &data) {
                    Input::Ack { tick, peer } if tick == sim_node.tick => {
                        acked.insert(peer);
                    }
                    Input::RunEnded { event, reason } => {
                        end.get_or_insert((event, reason, utime));
                    }
                    _ => {}
                }
            }
            if handled == 0 && !heard && !stepped {
                let missing: Vec<_> = peers.difference(&acked).cloned().collect();
                return Err(TrialError::Setup(format!(
                    "lockstep stalled at tick {}: no ack from {}",
                    sim_node.tick,
                    missing.join(", ")
                )));
            }
        }
        if let Some(e) = publish_error.take() {
            return Err(TrialError::Setup(format!("publishing failed: {e}")));
        }
        if end.is_some() || utime >= timeout_utime {
            break;
        }
        sim_node.sim.step()?;
        sim_node.tick += 1;
    }
    if let (Some(inbox), Some(writer)) = (&log_inbox, log.as_mut()) {
        lcm.handle_pending()?;
        for (channel, data) in inbox.drain() {
            writer.write(sim_node.sim.utime(), &channel, &data)?;
        }
    }
    if let Some(writer) = log {
        writer.close()?;
    }

    // The plan is over; what it dropped is still falling. Pieces count once they rest in the bowl, so
    // let the world settle (no commands) before counting.
    if end.is_some() {
        for _ in 0..(SETTLE_S * 100.0) as usize {
            sim_node.sim.step()?;
        }
    }
    let sim = &sim_node.sim;
    let pieces_total = layout.pieces.len();
    let throws_total = layout.throws.len();
    let pieces_in_bowl = sim.pieces_in_bowl();
    let throws_completed = sim.throws_completed();
    let work_done = match layout.task {
        Task::Debridement => pieces_in_bowl == pieces_total,
        Task::Mts => throws_completed == throws_total,
    };
    let (completion_utime, failure) = match end {
        Some((event, _, at)) if event == "run.finished" && work_done => (at, None),
        Some((event, _, at)) if event == "run.finished" => (
            at,
            Some(match layout.task {
                Task::Debridement => format!(
                    "the plan finished with {pieces_in_bowl} of {pieces_total} pieces in the bowl"
                ),
                Task::Mts => format!(
                    "the plan finished with {throws_completed} of {throws_total} throws completed"
                ),
            }),
        ),
        Some((_, reason, at)) => (at, Some(reason)),
        None => (
            sim.utime(),
            Some(format!(
                "timeout after {} s of sim time; active states: {}",
                layout.timeout_s,
                exec.active_states().join(", ")
            )),
        ),
    };
    Ok(TrialSummary {
        task: scene_task.to_owned(),
        plan: plan_name,
        seed: config.seed,
        success: failure.is_none(),
        completion_time_s: completion_utime as f64 / 1e6,
        collisions: sim.collisions().len(),
        pieces_in_bowl,
        pieces_total,
        throws_completed,
        throws_total,
        max_concurrent_moving_arms: sim_node.max_concurrent_moving_arms,
        failure,
        sim_time_s: sim.time_s(),
    })
}

/// One trial with parsurg's own endoscope (the software renderer) and OpenCV perception, configured by
/// `models/ecm.toml` and `models/perception.toml`.
pub fn run_in_process(config: &TrialConfig) -> Result<TrialSummary, TrialError> {
    let ecm = config.models.join("ecm.toml");
    let perception_file = crate::camera::PerceptionConfig::default_path(&config.models);
    run_trial(
        config,
        |layout| RenderedEndoscope::new(&ecm, layout),
        |layout| {
            let camera = crate::camera::StereoCamera::load(&ecm)
                .map_err(|e| e.to_string())?
                .with_world_from_camera(layout.world_from_camera);
            let cfg = crate::camera::PerceptionConfig::load(&perception_file)
                .map_err(|e| e.to_string())?;
            OpenCvPerception::new(camera, cfg, layout.task)
        },
    )
}

pub fn task_name(task: Task) -> &'static str {
    match task {
        Task::Debridement => "debridement",
        Task::Mts => "mts",
    }
}

/// A plan's name: its file stem (`models/plans/hcsm.scxml` → `hcsm`).
pub fn plan_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}
