//! A trial's scene, layout, plan and skills, loaded and checked against each other: what the in-process
//! run, `parsurg sim` and the peer processes all start from.

use std::path::Path;
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::error::TrialError;
use crate::exec::Document;
use crate::skills::sim_skills::{SimSkills, SkillParams};
use crate::world::collision::CollisionResponse;
use crate::world::scene::SceneConfig;
use crate::world::sim::{Sim, SimOptions};
use crate::world::Layout;

/// ChaCha stream of the executive skills' RNG within a trial's seed.
const SKILLS_RNG_STREAM: u64 = 7;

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
                // A template is expanded for the scene's arms.
                let scene_arms = config
                    .arms
                    .keys()
                    .map(|a| a.parse::<crate::exec::Arm>())
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| TrialError::Plan(format!("the scene's arms: {e}")))?;
                let document = crate::exec::load_plan_for(path, &scene_arms)
                    .map_err(|e| TrialError::Plan(e.to_string()))?;
                let name = plan_name(path);
                let scene_task = layout.task.as_str();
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
        SimSkills::new(SkillParams::from_scene(&self.scene, &self.layout), rng)
            .map_err(|e| TrialError::Setup(e.to_string()))
    }

    /// The scene's sim-time limit, µs.
    pub fn timeout_utime(&self) -> i64 {
        (self.layout.timeout_s * 1e6) as i64
    }
}

/// A plan's name: its file stem (`models/plans/hcsm.scxml` → `hcsm`).
pub fn plan_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}
