//! The executive and perception as processes of their own: each joins the sim's lockstep over the
//! bus, answers every tick, and ends when the sim publishes `sim/trial` (or goes silent, or Ctrl-C).

use std::time::{Duration, Instant};

use super::exec_node::{ExecNode, EXEC_INPUTS};
use super::inbox::Inbox;
use super::interrupt;
use super::perception_node::{Perceive, PerceptionNode, PERCEPTION_INPUTS};
use super::run::{TrialError, TrialSetup};
use super::sim_node::TRIAL;
use crate::bus::{msg, Lcm, LcmMessage};

/// How a peer process ended.
#[derive(Debug, Clone, PartialEq)]
pub enum PeerEnd {
    /// The sim published the trial's summary.
    TrialOver(msg::TrialSummary),
    /// Ctrl-C.
    Interrupted,
}

/// Runs the executive for one trial on `url`. `sim_timeout` bounds the silence from the sim.
pub fn run_exec_peer(
    setup: &TrialSetup,
    seed: u64,
    url: &str,
    sim_timeout: Duration,
) -> Result<PeerEnd, TrialError> {
    let (plan, document) = setup
        .plan
        .clone()
        .ok_or_else(|| TrialError::Setup("the executive needs a plan".into()))?;
    let mut exec = ExecNode::new(plan, document, setup.skills(seed)?);
    let lcm = Lcm::new(url)?;
    let inbox = Inbox::subscribe_unbounded(&lcm, EXEC_INPUTS)?;
    peer_loop(
        &lcm,
        &inbox,
        sim_timeout,
        "executive",
        |channel, data, publish| {
            if let Some((channel, data)) = channel.zip(data) {
                exec.handle(channel, data);
            } else {
                exec.step(publish);
            }
        },
    )
}

/// Runs perception for one trial on `url`.
pub fn run_perception_peer<P: Perceive>(
    perceive: P,
    url: &str,
    sim_timeout: Duration,
) -> Result<PeerEnd, TrialError> {
    let mut node = PerceptionNode::new(perceive);
    let lcm = Lcm::new(url)?;
    let inbox = Inbox::subscribe_unbounded(&lcm, PERCEPTION_INPUTS)?;
    peer_loop(
        &lcm,
        &inbox,
        sim_timeout,
        "perception",
        |channel, data, publish| {
            if let Some((channel, data)) = channel.zip(data) {
                node.handle(channel, data, publish);
            }
        },
    )
}

/// Feeds `component` every message (`Some(channel), Some(data)`), then once per batch a step
/// (`None, None`), until `sim/trial`, Ctrl-C or `sim_timeout` of silence.
fn peer_loop(
    lcm: &Lcm,
    inbox: &Inbox,
    sim_timeout: Duration,
    who: &str,
    mut component: impl FnMut(Option<&str>, Option<&[u8]>, &mut dyn FnMut(&str, Vec<u8>)),
) -> Result<PeerEnd, TrialError> {
    let trial = Inbox::subscribe_unbounded(lcm, &[TRIAL])?;
    let mut publish_error = None;
    let mut last_heard = Instant::now();
    loop {
        if interrupt::requested() {
            return Ok(PeerEnd::Interrupted);
        }
        lcm.handle_timeout(Duration::from_millis(50))?;
        lcm.handle_pending()?;
        let mut publish = |channel: &str, bytes: Vec<u8>| {
            if let Err(e) = lcm.publish(channel, &bytes) {
                publish_error.get_or_insert(e.to_string());
            }
        };
        for (channel, data) in inbox.drain() {
            last_heard = Instant::now();
            component(Some(&channel), Some(&data), &mut publish);
        }
        component(None, None, &mut publish);
        if let Some(e) = publish_error.take() {
            return Err(TrialError::Setup(format!("{who}: publishing failed: {e}")));
        }
        if let Some((_, data)) = trial.drain().into_iter().next() {
            let summary = msg::TrialSummary::decode(&data)
                .map_err(|e| TrialError::Setup(format!("{who}: bad sim/trial message: {e}")))?;
            return Ok(PeerEnd::TrialOver(summary));
        }
        if last_heard.elapsed() >= sim_timeout {
            return Err(TrialError::Setup(format!(
                "{who}: nothing from the sim on {} for {} s (is `parsurg sim` running with the same \
                 --url? if it is, multicast may not be routed: see the error `parsurg sim` printed)",
                lcm.url(),
                sim_timeout.as_secs_f64()
            )));
        }
    }
}
