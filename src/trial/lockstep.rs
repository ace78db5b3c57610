//! The sim's lockstep loop, one code path for the in-process trial and `parsurg sim`: publish a tick,
//! wait for the ack of every peer the tick wakes (re-publishing it when the bus goes quiet), then
//! step the sim. A peer's ack says what it waits for next (`wake.rs`); until that is due the sim
//! runs control periods without waiting for it.

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicI64, Ordering};
use std::time::{Duration, Instant};

use super::channels::{Message, CLOCK};
use super::convert;
use super::error::TrialError;
use super::interrupt;
use super::sim_node::{Endoscope, Input, SimNode};
pub use super::summary::Ending;
use crate::bus::{Inbox, Lcm, LcmMessage};

pub use super::run_filter::JOIN_TICK;

/// Sim time of the tick a wall-clock-paced (`realtime`) trial is at, µs (−1 before one starts): what
/// the command line shows as progress while the trial runs at human speed.
pub static REALTIME_UTIME: AtomicI64 = AtomicI64::new(-1);

/// Deadlines for peers in other processes (the bus may lose a message; a peer may die).
#[derive(Debug, Clone, Copy)]
pub struct RemotePeers {
    /// How long the peers have to join before the trial is refused.
    pub join_timeout: Duration,
    /// Silence after which the sim publishes the tick again (acks are idempotent).
    pub retry: Duration,
    /// How long a peer has to acknowledge a tick before the trial ends without it.
    pub peer_timeout: Duration,
}

impl Default for RemotePeers {
    fn default() -> Self {
        // Chosen: a trial tick takes milliseconds (rendering and perceiving a stereo pair take a few ms, benches/camera.rs), so a
        // second of silence means a lost message, and ten a dead peer, even on a loaded machine.
        Self {
            join_timeout: Duration::from_secs(30),
            retry: Duration::from_secs(1),
            peer_timeout: Duration::from_secs(10),
        }
    }
}

/// How the sim keeps step with its peers.
#[derive(Debug, Clone)]
pub struct Lockstep {
    /// The peers whose ack each tick that wakes them needs (their names in `clock_ack_t.peer`).
    pub peers: BTreeSet<String>,
    /// `Some`: the peers are in other processes (join handshake, waiting, re-publishing, deadlines);
    /// `None`: they are [`LocalComponents`] of this process, so a quiet bus is a stall.
    pub remote: Option<RemotePeers>,
    /// Pace ticks to the wall clock.
    pub realtime: bool,
    /// The trial's sim-time limit, µs.
    pub timeout_utime: i64,
}

/// Components that run inside the sim's process, driven by its loop after each batch of messages.
pub trait LocalComponents {
    /// Takes what arrived for them and runs them; returns whether the executive stepped.
    fn poll(
        &mut self,
        utime: i64,
        publish: &mut dyn FnMut(&str, Vec<u8>),
    ) -> Result<bool, TrialError>;
}

/// Runs the sim until the plan ends, the sim-time limit, a lost peer or Ctrl-C. Messages for the sim
/// arrive in `sim_inbox`; `local` runs this process's other components.
pub fn run_lockstep<E: Endoscope>(
    lcm: &Lcm,
    sim_node: &mut SimNode<E>,
    sim_inbox: &Inbox<Message>,
    local: &mut dyn LocalComponents,
    lockstep: &Lockstep,
) -> Result<Ending, TrialError> {
    let mut publish_error = None;
    sim_node.set_capture_peers(&lockstep.peers);
    if let Some(remote) = &lockstep.remote {
        join(lcm, sim_node, sim_inbox, local, lockstep, remote)?;
    }
    let mut end = None;
    let wall_start = Instant::now();
    loop {
        let utime = sim_node.sim.utime();
        if lockstep.realtime {
            let due = Duration::from_micros(utime.max(0) as u64);
            if let Some(wait) = due.checked_sub(wall_start.elapsed()) {
                std::thread::sleep(wait);
            }
            REALTIME_UTIME.store(utime, Ordering::Relaxed);
        }
        let mut tick_messages = Vec::new();
        sim_node
            .publish_tick(&mut |channel, bytes| tick_messages.push((channel.to_owned(), bytes)));
        publish_all(lcm, &tick_messages, &mut publish_error);
        let channels = tick_messages.iter().map(|(c, _)| c.as_str()).collect();
        let due = sim_node.peers_due(&lockstep.peers, &sim_node.tick_facts(channels));
        let out = TickOut {
            utime,
            messages: &tick_messages,
            due,
        };
        if let Some(over) = await_acks(
            lcm,
            sim_node,
            sim_inbox,
            local,
            lockstep,
            &out,
            &mut end,
            &mut publish_error,
        )? {
            return Ok(over);
        }
        if let Some(e) = publish_error.take() {
            return Err(TrialError::Setup(format!("publishing failed: {e}")));
        }
        if let Some(end) = end {
            return Ok(end);
        }
        if utime >= lockstep.timeout_utime {
            return Ok(Ending::Timeout);
        }
        sim_node.sim.step()?;
        sim_node.tick += 1;
    }
}

/// One published tick: its sim time and messages (published again on silence), and the peers it
/// wakes.
struct TickOut<'a> {
    utime: i64,
    messages: &'a [(String, Vec<u8>)],
    due: BTreeSet<String>,
}

/// Waits until every peer the tick `out` wakes has acknowledged it, running the local components and
/// taking the sim's messages (a run's end goes into `end`) at least once, so that what arrived
/// during the tick is taken even when it wakes no peer. `Some`: the trial is over now (Ctrl-C, a
/// lost peer).
#[allow(clippy::too_many_arguments)]
fn await_acks<E: Endoscope>(
    lcm: &Lcm,
    sim_node: &mut SimNode<E>,
    sim_inbox: &Inbox<Message>,
    local: &mut dyn LocalComponents,
    lockstep: &Lockstep,
    out: &TickOut<'_>,
    end: &mut Option<Ending>,
    publish_error: &mut Option<String>,
) -> Result<Option<Ending>, TrialError> {
    let utime = out.utime;
    let (first_sent, mut last_sent) = (Instant::now(), Instant::now());
    if !out.due.is_empty() {
        sim_node.ticks_waited += 1;
    }
    let mut acked = BTreeSet::new();
    let mut first_pass = true;
    while std::mem::take(&mut first_pass) || acked != out.due {
        let handled = lcm.handle_pending()?;
        let mut publish = |channel: &str, bytes: Vec<u8>| {
            if let Err(e) = lcm.publish(channel, &bytes) {
                publish_error.get_or_insert(e.to_string());
            }
        };
        let stepped = local.poll(utime, &mut publish)?;
        let mut heard = false;
        for d in sim_inbox.drain() {
            heard = true;
            match sim_node.handle(&d.message) {
                Input::Ack { tick, peer, wake }
                    if tick == sim_node.tick && out.due.contains(&peer) =>
                {
                    sim_node.set_wake(&peer, wake);
                    acked.insert(peer);
                }
                Input::RunEnded {
                    end: run_end,
                    reason,
                } => {
                    end.get_or_insert(Ending::Plan {
                        end: run_end,
                        reason,
                        utime,
                    });
                }
                _ => {}
            }
        }
        if interrupt::requested() {
            return Ok(Some(Ending::Interrupted {
                tick: sim_node.tick,
                utime,
            }));
        }
        if handled > 0 || heard || stepped || acked == out.due {
            continue;
        }
        let missing = || out.due.difference(&acked).cloned().collect::<Vec<_>>();
        let Some(remote) = &lockstep.remote else {
            return Err(TrialError::Setup(format!(
                "lockstep stalled at tick {}: no ack from {}",
                sim_node.tick,
                missing().join(", ")
            )));
        };
        if first_sent.elapsed() >= remote.peer_timeout {
            return Ok(Some(Ending::PeerLost {
                peers: missing(),
                tick: sim_node.tick,
                utime,
                waited: remote.peer_timeout,
            }));
        }
        if last_sent.elapsed() >= remote.retry {
            tracing::warn!(tick = sim_node.tick, missing = ?missing(), "no ack: publishing the tick again");
            publish_all(lcm, out.messages, publish_error);
            sim_node.republished_ticks += 1;
            last_sent = Instant::now();
        }
        lcm.handle_timeout(Duration::from_millis(20))?;
    }
    sim_node.ack_wait += first_sent.elapsed();
    Ok(None)
}

/// Publishes the join tick until every peer has acknowledged it.
fn join<E: Endoscope>(
    lcm: &Lcm,
    sim_node: &mut SimNode<E>,
    sim_inbox: &Inbox<Message>,
    local: &mut dyn LocalComponents,
    lockstep: &Lockstep,
    remote: &RemotePeers,
) -> Result<(), TrialError> {
    let clock = convert::clock_tick(
        sim_node.sim.utime(),
        JOIN_TICK,
        lockstep.realtime,
        sim_node.run_id,
    )
    .encode();
    let start = Instant::now();
    // Chosen: 100 join ticks a second (a few hundred bytes each); joining takes one round trip once
    // a peer is up, so a peer that is up waits at most 10 ms for the next.
    let every = remote.retry.min(Duration::from_millis(10));
    let mut joined = BTreeSet::new();
    let mut last_sent: Option<Instant> = None;
    while joined != lockstep.peers {
        if last_sent.is_none_or(|t| t.elapsed() >= every) {
            lcm.publish(CLOCK, &clock)?;
            last_sent = Some(Instant::now());
        }
        lcm.handle_timeout(every)?;
        lcm.handle_pending()?;
        local.poll(sim_node.sim.utime(), &mut |channel, bytes| {
            let _ = lcm.publish(channel, &bytes);
        })?;
        for d in sim_inbox.drain() {
            if let Input::Ack { tick, peer, .. } = sim_node.handle(&d.message) {
                if tick == JOIN_TICK && lockstep.peers.contains(&peer) {
                    joined.insert(peer);
                }
            }
        }
        if interrupt::requested() {
            return Err(TrialError::Setup(format!(
                "interrupted ({}) while peers joined",
                interrupt::signal_name().unwrap_or("SIGINT")
            )));
        }
        if start.elapsed() >= remote.join_timeout {
            let missing: Vec<_> = lockstep.peers.difference(&joined).cloned().collect();
            return Err(TrialError::Setup(format!(
                "peers did not join within {} s: {} (start them with the same --url {})",
                remote.join_timeout.as_secs_f64(),
                missing.join(", "),
                lcm.url()
            )));
        }
    }
    tracing::info!(peers = ?joined, "every peer joined");
    Ok(())
}

fn publish_all(lcm: &Lcm, messages: &[(String, Vec<u8>)], error: &mut Option<String>) {
    for (channel, bytes) in messages {
        if let Err(e) = lcm.publish(channel, bytes) {
            error.get_or_insert(e.to_string());
        }
    }
}
