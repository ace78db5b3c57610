//! One trial in one process: sim, perception, executive and logger wired over one LCM handle
//! (`memq://` by default) in lockstep — the sim publishes a tick, every peer acknowledges it, then the
//! sim advances. Same seed, same messages, same summary.

use std::path::PathBuf;

use super::channels::{Component, Message};
pub use super::endoscope::rendered_endoscope;
use super::error::TrialError;
use super::exec_node::{self, ExecNode};
use super::finish::finish_trial;
use super::lockstep::{run_lockstep, LocalComponents, Lockstep, RemotePeers};
use super::logger::TrialLog;
pub use super::perception_cv::opencv_perception;
use super::perception_node::{self, Perceive, PerceptionNode};
use super::run_filter::RunFilter;
use super::setup::TrialSetup;
use super::sim_node::{Endoscope, SimNode};
use super::summary::SummaryInputs;
use super::wake::LockstepMode;
use super::wiring::Wiring;
use crate::bus::{Inbox, Queueing};
use crate::experiment::TrialResult;
use crate::world::collision::CollisionResponse;
use crate::world::Layout;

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
    /// Whether the executive and perception sleep between the ticks they need, or ack every tick
    /// (the same results either way).
    pub lockstep: LockstepMode,
}

impl TrialConfig {
    /// One trial of `plan` in `scene` on `seed` as `parsurg run` gives it by default: in one process
    /// over `memq://`, no log, no collision response, as fast as the machine goes, sleeping peers.
    pub fn in_process(scene: PathBuf, plan: PathBuf, seed: u64, models: PathBuf) -> Self {
        Self {
            scene,
            plan,
            seed,
            collision_response: CollisionResponse::None,
            url: "memq://".into(),
            log: None,
            realtime: false,
            models,
            frame_rate_hz: None,
            lockstep: LockstepMode::default(),
        }
    }
}

/// Perception, the executive and the log beside the sim, in one process.
struct InProcess<'a, P: Perceive> {
    log: Option<&'a mut TrialLog>,
    perception_inbox: Inbox<Message>,
    perception: PerceptionNode<P>,
    exec_inbox: Inbox<Message>,
    exec: ExecNode,
    /// The run each component follows (the sim's; memq:// has no other, a network transport may).
    filters: [RunFilter; 2],
}

impl<P: Perceive> LocalComponents for InProcess<'_, P> {
    fn poll(
        &mut self,
        _utime: i64,
        publish: &mut dyn FnMut(&str, Vec<u8>),
    ) -> Result<bool, TrialError> {
        if let Some(log) = self.log.as_mut() {
            log.drain()?;
        }
        let [perception_filter, exec_filter] = &mut self.filters;
        for d in self.perception_inbox.drain() {
            if perception_filter.admit(&d.channel, &d.message) {
                self.perception.handle(&d.message, publish);
            }
        }
        for d in self.exec_inbox.drain() {
            if exec_filter.admit(&d.channel, &d.message) {
                self.exec.handle(&d.message);
            }
        }
        Ok(self.exec.step(publish))
    }
}

/// Runs one trial with the given endoscope and perception, every component in this process.
pub fn run_trial<E: Endoscope, P: Perceive>(
    config: &TrialConfig,
    make_endoscope: impl FnOnce(&Layout) -> Result<E, TrialError>,
    perception: impl FnOnce(&Layout) -> Result<P, TrialError>,
) -> Result<TrialResult, TrialError> {
    let setup = TrialSetup::load(&config.scene, config.seed, Some(&config.plan))?;
    let (plan_name, document) = setup.plan.clone().expect("a plan was given");
    let sim = setup.sim(config.collision_response)?;
    let endoscope = make_endoscope(&setup.layout)?;
    let perceive = perception(&setup.layout)?;
    let skills = setup.skills(config.seed)?;

    let wiring = Wiring::new(&config.url, Queueing::Bounded)?;
    let sim_inbox = wiring.inbox(Component::Sim)?;
    let exec_inbox = wiring.inbox(Component::Executive)?;
    let perception_inbox = wiring.inbox(Component::Perception)?;
    let mut log = wiring.log(config.log.as_deref())?;

    let mut sim_node = SimNode::new(sim, endoscope);
    if let Some(log) = log.as_mut() {
        log.follow_run(sim_node.run_id);
    }
    if let Some(hz) = config.frame_rate_hz {
        sim_node.set_frame_rate_hz(hz)?;
    }
    let mut perception = PerceptionNode::new(perceive);
    perception.set_lockstep(config.lockstep);
    let mut exec = ExecNode::new(plan_name.clone(), document, skills);
    exec.set_lockstep(config.lockstep);
    let mut local = InProcess {
        log: log.as_mut(),
        perception_inbox,
        perception,
        exec_inbox,
        exec,
        filters: [
            RunFilter::new(perception_node::PEER, Some(sim_node.run_id)),
            RunFilter::new(exec_node::PEER, Some(sim_node.run_id)),
        ],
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
    let lcm = &wiring.lcm;
    let ending = run_lockstep(lcm, &mut sim_node, &sim_inbox, &mut local, &lockstep)?;
    let [perception_filter, exec_filter] = &local.filters;
    perception_filter.ignored.report(
        perception_node::PEER,
        local.perception_inbox.counts().dropped(),
    );
    exec_filter
        .ignored
        .report(exec_node::PEER, local.exec_inbox.counts().dropped());
    sim_node.ignored.report("sim", sim_inbox.counts().dropped());
    let active_states = local.exec.active_states();
    let schedule = local.exec.schedule_report();
    let throw_split = local.exec.throw_split_report();
    finish_trial(
        lcm,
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
            schedule,
            throw_split,
        },
    )
}

/// One trial with parsurg's own endoscope (the software renderer) and OpenCV perception, configured by
/// `models/ecm.toml` and `models/perception.toml`.
pub fn run_in_process(config: &TrialConfig) -> Result<TrialResult, TrialError> {
    run_trial(
        config,
        |layout| Ok(rendered_endoscope(&config.models, layout)?),
        |layout| Ok(opencv_perception(&config.models, layout)?),
    )
}
