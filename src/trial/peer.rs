//! The executive and perception as processes of their own: each joins the sim's lockstep over the
//! bus, answers the ticks that wake it (every tick with `LockstepMode::EveryTick`), and ends when the
//! sim publishes `sim/trial` (or goes silent, or Ctrl-C).
//! A peer follows the run it is given (`--run-id`), else the run of the first join tick it hears
//! (`run_filter`): traffic of other runs,
//! ticks out of order and messages that do not decode are counted and ignored, never fatal.

use std::time::{Duration, Instant};

use super::channels::{Component, Message};
use super::error::TrialError;
use super::exec_node::ExecNode;
use super::interrupt;
use super::perception_node::{Perceive, PerceptionNode};
use super::run_filter::RunFilter;
use super::setup::TrialSetup;
use super::wake::LockstepMode;
use super::wiring::Wiring;
use crate::bus::{msg, Inbox, Queueing};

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
    lockstep: LockstepMode,
    run_id: Option<i64>,
) -> Result<PeerEnd, TrialError> {
    let (plan, document) = setup
        .plan
        .clone()
        .ok_or_else(|| TrialError::Setup("the executive needs a plan".into()))?;
    let mut exec = ExecNode::new(plan, document, setup.skills(seed)?);
    exec.set_lockstep(lockstep);
    let wiring = Wiring::new(url, Queueing::Unbounded)?;
    let inbox = wiring.inbox(Component::Executive)?;
    peer_loop(
        &wiring,
        &inbox,
        sim_timeout,
        run_id,
        "executive",
        |message, publish| match message {
            // Each tick in turn, as soon as its clock is here (the tick's arm states came first):
            // a batch may hold ticks the executive sleeps through before the one that wakes it.
            Some(message @ Message::Clock(_)) => {
                exec.handle(message);
                exec.step(publish);
            }
            Some(message) => exec.handle(message),
            None => {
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
    lockstep: LockstepMode,
    run_id: Option<i64>,
) -> Result<PeerEnd, TrialError> {
    let mut node = PerceptionNode::new(perceive);
    node.set_lockstep(lockstep);
    let wiring = Wiring::new(url, Queueing::Unbounded)?;
    let inbox = wiring.inbox(Component::Perception)?;
    peer_loop(
        &wiring,
        &inbox,
        sim_timeout,
        run_id,
        "perception",
        |message, publish| {
            if let Some(message) = message {
                node.handle(message, publish);
            }
        },
    )
}

/// Feeds `component` every message (`Some`), then once per batch a step (`None`), until `sim/trial`,
/// Ctrl-C or `sim_timeout` of silence. `run_id`: the run to follow (else the first join tick's).
fn peer_loop(
    wiring: &Wiring,
    inbox: &Inbox<Message>,
    sim_timeout: Duration,
    run_id: Option<i64>,
    who: &'static str,
    mut component: impl FnMut(Option<&Message>, &mut dyn FnMut(&str, Vec<u8>)),
) -> Result<PeerEnd, TrialError> {
    let trial = wiring.peer_end()?;
    let mut filter = RunFilter::new(who, run_id);
    let end = peer_steps(
        wiring,
        inbox,
        &trial,
        &mut filter,
        sim_timeout,
        who,
        &mut component,
    );
    filter
        .ignored
        .report(who, inbox.counts().dropped() + trial.counts().dropped());
    end
}

/// [`peer_loop`]'s loop.
fn peer_steps(
    wiring: &Wiring,
    inbox: &Inbox<Message>,
    trial: &Inbox<msg::TrialSummary>,
    filter: &mut RunFilter,
    sim_timeout: Duration,
    who: &'static str,
    component: &mut impl FnMut(Option<&Message>, &mut dyn FnMut(&str, Vec<u8>)),
) -> Result<PeerEnd, TrialError> {
    let lcm = &wiring.lcm;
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
        for d in inbox.drain() {
            if filter.admit(&d.channel, &d.message) {
                // The sim is heard by its ticks (other programs' traffic does not count).
                if matches!(d.message, Message::Clock(_)) {
                    last_heard = Instant::now();
                }
                component(Some(&d.message), &mut publish);
            }
        }
        component(None, &mut publish);
        if let Some(e) = publish_error.take() {
            return Err(TrialError::Setup(format!("{who}: publishing failed: {e}")));
        }
        // A summary of another run, or bytes that are not one (counted by the inbox), end nothing.
        if let Some(d) = trial
            .drain()
            .into_iter()
            .find(|d| filter.admit_summary(&d.channel, &d.message))
        {
            return Ok(PeerEnd::TrialOver(d.message));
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
