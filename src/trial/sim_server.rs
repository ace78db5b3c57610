//! `parsurg sim` as a lockstep server: the sim alone in its process, waiting for the peers it names to
//! join over the bus, then running the trial with them exactly as the in-process run does.

use std::collections::BTreeSet;
use std::path::PathBuf;

use super::channels::Component;
use super::endoscope::rendered_endoscope;
use super::error::TrialError;
use super::exec_node;
use super::finish::finish_trial;
use super::lockstep::{run_lockstep, Lockstep, RemotePeers};
use super::logger::LogOnly;
use super::setup::TrialSetup;
use super::sim_node::SimNode;
use super::summary::SummaryInputs;
use super::wiring::Wiring;
use crate::bus::Queueing;
use crate::experiment::TrialResult;
use crate::world::collision::CollisionResponse;

/// How to serve one trial.
#[derive(Debug, Clone)]
pub struct SimServerConfig {
    pub scene: PathBuf,
    pub seed: u64,
    /// The plan the executive runs, if known (its name goes in the summary; else the name the
    /// executive's `exec/event`s carry).
    pub plan: Option<PathBuf>,
    pub url: String,
    /// The peers whose ack each tick needs (`clock_ack_t.peer`).
    pub peers: BTreeSet<String>,
    pub collision_response: CollisionResponse,
    pub log: Option<PathBuf>,
    pub realtime: bool,
    pub models: PathBuf,
    pub remote: RemotePeers,
    /// Also stream stereo pairs at this rate (Hz), besides those asked for.
    pub frame_rate_hz: Option<f64>,
    /// The trial's run id (else a fresh one): peers started with the same `--run-id` follow only it.
    pub run_id: Option<i64>,
}

/// The name a peer acknowledges with, for a name given on the command line (`exec` is the executive).
pub fn peer_name(name: &str) -> String {
    match name {
        "exec" => exec_node::PEER.to_owned(),
        other => other.to_owned(),
    }
}

/// Runs one trial with the sim in this process and its peers elsewhere on the bus.
pub fn serve(config: &SimServerConfig) -> Result<TrialResult, TrialError> {
    if config.peers.is_empty() {
        return Err(TrialError::Setup(
            "a lockstep sim needs at least one peer (e.g. --peers exec,perception)".into(),
        ));
    }
    let setup = TrialSetup::load(&config.scene, config.seed, config.plan.as_deref())?;
    let sim = setup.sim(config.collision_response)?;
    let endoscope = rendered_endoscope(&config.models, &setup.layout)?;
    let wiring = Wiring::new(&config.url, Queueing::Unbounded)?;
    let lcm = &wiring.lcm;
    let sim_inbox = wiring.inbox(Component::Sim)?;
    let mut log = wiring.log(config.log.as_deref())?;
    let mut sim_node = SimNode::new(sim, endoscope);
    if let Some(run_id) = config.run_id {
        sim_node.run_id = run_id;
    }
    if let Some(log) = log.as_mut() {
        log.follow_run(sim_node.run_id);
    }
    if let Some(hz) = config.frame_rate_hz {
        sim_node.set_frame_rate_hz(hz)?;
    }
    let lockstep = Lockstep {
        peers: config.peers.clone(),
        remote: Some(config.remote),
        realtime: config.realtime,
        timeout_utime: setup.timeout_utime(),
    };
    eprintln!(
        "parsurg sim: waiting on {} for {}",
        config.url,
        config.peers.iter().cloned().collect::<Vec<_>>().join(", ")
    );
    let ending = run_lockstep(
        lcm,
        &mut sim_node,
        &sim_inbox,
        &mut LogOnly(log.as_mut()),
        &lockstep,
    )?;
    sim_node.ignored.report("sim", sim_inbox.counts().dropped());
    tracing::info!(
        ticks = sim_node.tick,
        ticks_waited = sim_node.ticks_waited,
        ack_wait_s = sim_node.ack_wait.as_secs_f64(),
        "lockstep: ticks run, ticks that waited for a peer, wall time in those waits"
    );
    if sim_node.republished_ticks > 0 {
        tracing::warn!(
            ticks = sim_node.republished_ticks,
            "ticks published again for want of an ack"
        );
    }
    // The executive's active states, in document order when the plan is known (as it reports them).
    let mut active_states = sim_node.exec_active_states.clone();
    let plan = match &setup.plan {
        Some((name, document)) => {
            active_states.sort_by_key(|s| document.find(s));
            name.clone()
        }
        None => sim_node
            .plan_heard
            .clone()
            .unwrap_or_else(|| "unknown".into()),
    };
    finish_trial(
        lcm,
        &mut sim_node,
        log,
        &ending,
        SummaryInputs {
            layout: &setup.layout,
            plan,
            seed: config.seed,
            ending: &ending,
            active_states,
            max_concurrent_moving_arms: 0,
            // The executive is another process: its schedule or split is not heard here.
            schedule: None,
            throw_split: None,
        },
    )
}
