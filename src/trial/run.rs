//! One trial in one process: sim, perception, executive and logger wired over one LCM handle
//! (`memq://` by default) in lockstep — the sim publishes a tick, every peer acknowledges it, then the
//! sim advances. Same seed, same messages, same summary.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::drop_spots::DropSpots;
use super::endoscope::RenderedEndoscope;
use super::exec_node::{self, ExecNode, EXEC_INPUTS};
use super::inbox::Inbox;
use super::lockstep::{run_lockstep, Ending, LocalComponents, Lockstep, RemotePeers};
use super::perception_cv::OpenCvPerception;
use super::perception_node::{self, Perceive, PerceptionNode, PERCEPTION_INPUTS};
use super::sim_node::{Endoscope, SimNode, SIM_INPUTS, TRIAL};
use super::skills::{SimSkills, SkillParams};
use super::summary::{summarize, SummaryInputs};
pub use super::summary::{task_name, TrialSummary};
use crate::bus::{EventLogWriter, Lcm, LcmMessage};
use crate::exec::Document;
use crate::world::collision::CollisionResponse;
use crate::world::scene::SceneConfig;
use crate::world::sim::{Sim, SimOptions, CONTROL_PERIOD_UTIME};
use crate::world::Layout;

/// ChaCha stream of the executive skills' RNG within a trial's seed.
const SKILLS_RNG_STREAM: u64 = 7;

/// Sim time after the plan ends during which dropped pieces may come to rest. Chosen: 2 s, several
/// times the ~0.1 s a piece takes to fall from the clearance height and settle.
pub const SETTLE_S: f64 = 2.0;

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
    /// Also stream stereo pairs at this rate (Hz), besides those the executive asks for (for watching
    /// `ECM/stereo` live or logging video); `None`: only when asked.
    pub frame_rate_hz: Option<f64>,
}

/// Skill parameters from the scene file: heights and the bowl area, no object positions.
pub fn skill_params(scene: &SceneConfig, layout: &Layout) -> SkillParams {
    let bowl_area_radius_m = scene
        .bowl
        .as_ref()
        // Chosen: the rim plus 14 mm, room for an 8 mm instrument beside it.
        .map(|b| b.top_radius_m + 0.014)
        .unwrap_or(0.0);
    // A piece's footprint at any yaw: the circle through the corners of its x-y face.
    let piece_radius_m = scene
        .pieces
        .as_ref()
        .map(|p| p.size_m[0].hypot(p.size_m[1]) / 2.0)
        .unwrap_or(0.0);
    let floor_radius_m = scene
        .bowl
        .as_ref()
        .map(|b| b.bottom_radius_m)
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
        drop_spots: DropSpots::new(floor_radius_m, piece_radius_m),
        home_poses: layout
            .arms
            .iter()
            .filter_map(|a| a.world_from_home.map(|home| (a.name.clone(), home)))
            .collect(),
    }
}

/// A trial's scene, layout and (when given) plan, loaded and checked against each other.
pub struct TrialSetup {
    pub scene: SceneConfig,
    pub layout: Layout,
    /// The plan's name (file stem) and document.
    pub plan: Option<(String, Arc<Document>)>,
}

impl TrialSetup {
    pub fn load(scene: &Path, seed: u64, plan: Option<&Path>) -> Result<Self, TrialError> {
        let config = SceneConfig::load(scene)?;
        let layout = config.layout(seed)?;
        let plan = match plan {
            Some(path) => {
                let document =
                    crate::exec::load_plan(path).map_err(|e| TrialError::Plan(e.to_string()))?;
                let name = plan_name(path);
                let scene_task = task_name(layout.task);
                if let Some(plan_task) = document.task.as_deref() {
                    if plan_task != scene_task {
                        return Err(TrialError::TaskMismatch {
                            plan: name,
                            plan_task: plan_task.to_owned(),
                            scene_task: scene_task.to_owned(),
                        });
                    }
                }
                // A plan naming an arm the scene lacks is refused here, before the first tick.
                let scene_name = scene.file_stem().unwrap_or_default().to_string_lossy();
                let arms: Vec<&String> = config.arms.keys().collect();
                crate::exec::check_arms(&document, &scene_name, &arms)
                    .map_err(|e| TrialError::Plan(e.to_string()))?;
                Some((name, Arc::new(document)))
            }
            None => None,
        };
        Ok(Self {
            scene: config,
            layout,
            plan,
        })
    }

    pub fn sim(&self, collision_response: CollisionResponse) -> Result<Sim, TrialError> {
        Ok(Sim::new(
            &self.layout,
            SimOptions {
                collision_response,
                ..SimOptions::default()
            },
        )?)
    }

    /// The executive's skills, with the trial's RNG on its own stream so it never repeats the
    /// layout's draws.
    pub fn skills(&self, seed: u64) -> Result<SimSkills, TrialError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(SKILLS_RNG_STREAM);
        SimSkills::new(skill_params(&self.scene, &self.layout), rng)
            .map_err(|e| TrialError::Setup(e.to_string()))
    }

    /// The scene's sim-time limit, µs.
    pub fn timeout_utime(&self) -> i64 {
        (self.layout.timeout_s * 1e6) as i64
    }
}

/// The sim's own log of the bus: every message, stamped with the sim time it was heard at.
pub struct TrialLog {
    inbox: Inbox,
    writer: EventLogWriter,
}

impl TrialLog {
    pub fn create(lcm: &Lcm, path: &Path) -> Result<Self, TrialError> {
        let inbox = Inbox::subscribe_unbounded(lcm, &[".*"])?;
        Ok(Self {
            inbox,
            writer: EventLogWriter::create(path)?,
        })
    }

    /// Writes what arrived; returns whether it held the trial's end (`sim/trial`).
    pub fn drain(&mut self, utime: i64) -> Result<bool, TrialError> {
        let mut trial_end = false;
        for (channel, data) in self.inbox.drain() {
            trial_end |= channel == TRIAL;
            self.writer.write(utime, &channel, &data)?;
        }
        Ok(trial_end)
    }
}

/// This process's own log as the only local component (the sim process).
pub struct LogOnly<'a>(pub Option<&'a mut TrialLog>);

impl LocalComponents for LogOnly<'_> {
    fn poll(&mut self, utime: i64, _: &mut dyn FnMut(&str, Vec<u8>)) -> Result<bool, TrialError> {
        if let Some(log) = self.0.as_mut() {
            log.drain(utime)?;
        }
        Ok(false)
    }
}

/// Perception, the executive and the log beside the sim, in one process.
struct InProcess<'a, P: Perceive> {
    log: Option<&'a mut TrialLog>,
    perception_inbox: Inbox,
    perception: PerceptionNode<P>,
    exec_inbox: Inbox,
    exec: ExecNode,
}

impl<P: Perceive> LocalComponents for InProcess<'_, P> {
    fn poll(
        &mut self,
        utime: i64,
        publish: &mut dyn FnMut(&str, Vec<u8>),
    ) -> Result<bool, TrialError> {
        if let Some(log) = self.log.as_mut() {
            log.drain(utime)?;
        }
        for (channel, data) in self.perception_inbox.drain() {
            self.perception.handle(&channel, &data, publish);
        }
        for (channel, data) in self.exec_inbox.drain() {
            self.exec.handle(&channel, &data);
        }
        Ok(self.exec.step(publish))
    }
}

/// Runs one trial with the given endoscope and perception, every component in this process.
pub fn run_trial<E: Endoscope, P: Perceive>(
    config: &TrialConfig,
    make_endoscope: impl FnOnce(&Layout) -> Result<E, String>,
    perception: impl FnOnce(&Layout) -> Result<P, String>,
) -> Result<TrialSummary, TrialError> {
    let setup = TrialSetup::load(&config.scene, config.seed, Some(&config.plan))?;
    let (plan_name, document) = setup.plan.clone().expect("a plan was given");
    let sim = setup.sim(config.collision_response)?;
    let endoscope = make_endoscope(&setup.layout).map_err(TrialError::Setup)?;
    let perceive = perception(&setup.layout).map_err(TrialError::Setup)?;
    let skills = setup.skills(config.seed)?;

    let lcm = Lcm::new(&config.url)?;
    let sim_inbox = Inbox::subscribe(&lcm, SIM_INPUTS)?;
    let exec_inbox = Inbox::subscribe(&lcm, EXEC_INPUTS)?;
    let perception_inbox = Inbox::subscribe(&lcm, PERCEPTION_INPUTS)?;
    let mut log = match &config.log {
        Some(path) => Some(TrialLog::create(&lcm, path)?),
        None => None,
    };

    let mut sim_node = SimNode::new(sim, endoscope);
    if let Some(hz) = config.frame_rate_hz {
        sim_node.set_frame_rate_hz(hz).map_err(TrialError::Setup)?;
    }
    let mut local = InProcess {
        log: log.as_mut(),
        perception_inbox,
        perception: PerceptionNode::new(perceive),
        exec_inbox,
        exec: ExecNode::new(plan_name.clone(), document, skills),
    };
    let lockstep = Lockstep {
        peers: [exec_node::PEER, perception_node::PEER]
            .into_iter()
            .map(String::from)
            .collect(),
        // Over memq:// every message is here at once, so a quiet bus is a stall; over a network
        // transport (say udpm://, to watch in lcm-spy) the components' own messages come back later.
        remote: (!config.url.starts_with("memq://")).then(RemotePeers::default),
        realtime: config.realtime,
        timeout_utime: setup.timeout_utime(),
    };
    let ending = run_lockstep(&lcm, &mut sim_node, &sim_inbox, &mut local, &lockstep)?;
    let active_states = local.exec.active_states();
    finish_trial(
        &lcm,
        &mut sim_node,
        log,
        &ending,
        SummaryInputs {
            layout: &setup.layout,
            plan: plan_name,
            seed: config.seed,
            ending: &ending,
            active_states,
            max_concurrent_moving_arms: 0,
        },
    )
}

/// After the lockstep loop: logs what is left, lets the world settle if the plan ended, publishes the
/// summary on `sim/trial` and closes the log.
pub fn finish_trial<E: Endoscope>(
    lcm: &Lcm,
    sim_node: &mut SimNode<E>,
    mut log: Option<TrialLog>,
    ending: &Ending,
    inputs: SummaryInputs<'_>,
) -> Result<TrialSummary, TrialError> {
    if let Some(log) = log.as_mut() {
        lcm.handle_pending()?;
        log.drain(sim_node.sim.utime())?;
    }
    // The plan is over; what it dropped is still falling. Pieces count once they rest in the bowl, so
    // let the world settle (no commands) before counting.
    if matches!(ending, Ending::Plan { .. }) {
        for _ in 0..(SETTLE_S * 1e6 / CONTROL_PERIOD_UTIME as f64).round() as usize {
            sim_node.sim.step()?;
        }
    }
    let summary = summarize(
        &sim_node.sim,
        SummaryInputs {
            max_concurrent_moving_arms: sim_node.max_concurrent_moving_arms,
            ..inputs
        },
    );
    let utime = sim_node.sim.utime();
    lcm.publish(TRIAL, &summary.to_msg(utime).encode())?;
    if let Some(mut log) = log {
        // Over udpm the summary comes back through the network: wait for it (a second at most).
        let until = std::time::Instant::now() + std::time::Duration::from_secs(1);
        lcm.handle_pending()?;
        while !log.drain(utime)? && std::time::Instant::now() < until {
            lcm.handle_timeout(std::time::Duration::from_millis(10))?;
        }
        log.writer.close()?;
    }
    Ok(summary)
}

/// One trial with parsurg's own endoscope (the software renderer) and OpenCV perception, configured by
/// `models/ecm.toml` and `models/perception.toml`.
pub fn run_in_process(config: &TrialConfig) -> Result<TrialSummary, TrialError> {
    run_trial(
        config,
        |layout| rendered_endoscope(&config.models, layout),
        |layout| opencv_perception(&config.models, layout),
    )
}

/// The sim's endoscope: `models/ecm.toml` where the layout puts the camera.
pub fn rendered_endoscope(models: &Path, layout: &Layout) -> Result<RenderedEndoscope, String> {
    RenderedEndoscope::new(&models.join("ecm.toml"), layout)
}

/// OpenCV perception with `models/ecm.toml`'s camera (placed by the layout) and `models/perception.toml`.
pub fn opencv_perception(models: &Path, layout: &Layout) -> Result<OpenCvPerception, String> {
    let camera = crate::camera::StereoCamera::load(&models.join("ecm.toml"))
        .map_err(|e| e.to_string())?
        .with_world_from_camera(layout.world_from_camera);
    let cfg = crate::camera::PerceptionConfig::load(
        &crate::camera::PerceptionConfig::default_path(models),
    )
    .map_err(|e| e.to_string())?;
    OpenCvPerception::new(camera, cfg, layout.task)
}

/// A plan's name: its file stem (`models/plans/hcsm.scxml` → `hcsm`).
pub fn plan_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}
