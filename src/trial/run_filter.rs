//! Which traffic belongs to this trial. LCM has no authentication: whatever reaches the bus reaches
//! every component. Each trial therefore has a run id, a random number drawn from the OS (never from
//! the seed, so the trial's results stay the seed's), carried by its `sim/clock` ticks, the peers'
//! `sim/ack`s and its `sim/trial` summary. A component follows one run: ticks of other runs or out
//! of order, acks and summaries of other runs are counted and ignored, never fatal; a count is
//! warned about as it grows and once more when the component ends.

use std::collections::BTreeMap;

use rand::RngCore;

use super::channels::Message;
use crate::bus::msg;

/// The tick index of the join handshake: the sim publishes it until every peer has acknowledged it,
/// so no peer misses tick 0.
pub const JOIN_TICK: i64 = -1;

/// Warnings given for each reason before only every power of two is (a flood must not flood stderr).
const WARN_FIRST: u64 = 10;

/// A fresh run id from the OS's random source; never 0 (the value of a message that does not set it).
pub fn new_run_id() -> i64 {
    loop {
        let id = rand::rngs::OsRng.next_u64() as i64;
        if id != 0 {
            return id;
        }
    }
}

/// A run id as written on a command line (`--run-id`) and in warnings: up to 16 hex digits, with or
/// without `0x`; not 0.
pub fn parse_run_id(text: &str) -> Result<i64, RunIdError> {
    let digits = text.strip_prefix("0x").unwrap_or(text);
    let bad = || RunIdError(text.to_owned());
    if digits.is_empty() || digits.len() > 16 {
        return Err(bad());
    }
    match u64::from_str_radix(digits, 16) {
        Ok(0) | Err(_) => Err(bad()),
        Ok(id) => Ok(id as i64),
    }
}

/// A `--run-id` that is not one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not a run id: expected 1 to 16 hex digits (e.g. 3f2a9c0d1b7e4405), not 0")]
pub struct RunIdError(pub String);

/// A run id as [`parse_run_id`] reads it and warnings print it.
pub fn format_run_id(run_id: i64) -> String {
    format!("{run_id:016x}")
}

/// Messages a component ignored, by reason.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Ignored {
    counts: BTreeMap<&'static str, u64>,
}

impl Ignored {
    /// Counts one ignored message and warns about it (the first few of each reason, then every
    /// power of two).
    pub fn count(&mut self, who: &str, channel: &str, reason: &'static str, detail: &str) {
        let n = self.counts.entry(reason).or_default();
        *n += 1;
        if *n <= WARN_FIRST || n.is_power_of_two() {
            tracing::warn!(
                who,
                channel,
                reason,
                detail,
                count = *n,
                "ignored a message"
            );
        }
    }

    /// How many messages were ignored for `reason`.
    pub fn of(&self, reason: &str) -> u64 {
        self.counts.get(reason).copied().unwrap_or(0)
    }

    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }

    /// One warning with every count, if anything was ignored or did not decode (`undecodable`, the
    /// inbox's count).
    pub fn report(&self, who: &str, undecodable: u64) {
        if self.total() + undecodable == 0 {
            return;
        }
        let mut parts: Vec<String> = self
            .counts
            .iter()
            .map(|(reason, n)| format!("{n} {reason}"))
            .collect();
        if undecodable > 0 {
            parts.insert(0, format!("{undecodable} that did not decode"));
        }
        tracing::warn!(
            who,
            "messages ignored during the trial: {}",
            parts.join(", ")
        );
    }
}

/// Reasons a message is ignored.
pub mod reason {
    pub const OTHER_RUN: &str = "of another run";
    pub const BEFORE_JOIN: &str = "ticks before a join tick";
    pub const OUT_OF_ORDER: &str = "ticks out of order";
    pub const CAPTURE_NOT_A_PEER: &str = "captures from a requester that is not a peer";
    pub const CAPTURE_STALE: &str = "captures not for the current tick";
    pub const CAPTURE_OVER_LIMIT: &str = "captures past one per peer per tick";
    pub const UNUSABLE: &str = "that the sim could not apply";
    pub const UNKNOWN_WAKE: &str = "acks with a wake the sim does not know (woken every tick)";
}

/// A peer's view of which run it follows and which tick it is at.
#[derive(Debug, Clone)]
pub struct RunFilter {
    who: &'static str,
    run_id: Option<i64>,
    last_tick: Option<i64>,
    pub ignored: Ignored,
}

impl RunFilter {
    /// Follows the run `run_id`, or (`None`) the run of the first join tick heard.
    pub fn new(who: &'static str, run_id: Option<i64>) -> Self {
        Self {
            who,
            run_id,
            last_tick: None,
            ignored: Ignored::default(),
        }
    }

    /// The run followed, once known.
    pub fn run_id(&self) -> Option<i64> {
        self.run_id
    }

    /// Whether the component should take `message` (heard on `channel`): ticks of its run in order
    /// (the join, then 0, 1, …; the latest again when the sim repeats it), acks and summaries of its
    /// run, and every other message.
    pub fn admit(&mut self, channel: &str, message: &Message) -> bool {
        match message {
            Message::Clock(tick) => self.admit_tick(channel, tick),
            Message::Trial(summary) => self.admit_summary(channel, summary),
            Message::Ack(ack) => self.own_run(channel, ack.run_id),
            _ => true,
        }
    }

    /// Whether a tick is of this run and in order; adopts the run of the first join tick heard.
    pub fn admit_tick(&mut self, channel: &str, tick: &msg::ClockTick) -> bool {
        if self.run_id.is_none() {
            if tick.tick != JOIN_TICK {
                let detail = format!("tick {} of run {}", tick.tick, format_run_id(tick.run_id));
                self.ignored
                    .count(self.who, channel, reason::BEFORE_JOIN, &detail);
                return false;
            }
            tracing::info!(who = self.who, run_id = %format_run_id(tick.run_id), "following run");
            self.run_id = Some(tick.run_id);
        }
        if !self.own_run(channel, tick.run_id) {
            return false;
        }
        let in_order = match (tick.tick, self.last_tick) {
            (JOIN_TICK, last) => last.is_none(),
            (0, None) => true,
            (t, Some(last)) => t == last || t == last + 1,
            _ => false,
        };
        if !in_order {
            let detail = match self.last_tick {
                Some(last) => format!("tick {} after tick {last}", tick.tick),
                None => format!("tick {} before tick 0", tick.tick),
            };
            self.ignored
                .count(self.who, channel, reason::OUT_OF_ORDER, &detail);
            return false;
        }
        if tick.tick >= 0 {
            self.last_tick = Some(tick.tick);
        }
        true
    }

    /// Whether a summary ends this run (not another's).
    pub fn admit_summary(&mut self, channel: &str, summary: &msg::TrialSummary) -> bool {
        self.run_id.is_some() && self.own_run(channel, summary.run_id)
    }

    fn own_run(&mut self, channel: &str, run_id: i64) -> bool {
        if self.run_id == Some(run_id) {
            return true;
        }
        let detail = format!("run {}", format_run_id(run_id));
        self.ignored
            .count(self.who, channel, reason::OTHER_RUN, &detail);
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(run_id: i64, tick: i64) -> msg::ClockTick {
        msg::ClockTick {
            utime: tick.max(0) * 10_000,
            tick,
            period_us: 10_000,
            real_time: false,
            run_id,
        }
    }

    #[test]
    fn run_ids_read_back_as_printed_and_bad_ones_are_named() {
        for id in [1_i64, -1, 0x3f2a_9c0d_1b7e_4405, i64::MIN] {
            assert_eq!(parse_run_id(&format_run_id(id)), Ok(id));
            assert_eq!(parse_run_id(&format!("0x{}", format_run_id(id))), Ok(id));
        }
        assert_eq!(parse_run_id("ff"), Ok(255));
        for bad in ["", "0x", "0", "00000000", "xyz", "12345678901234567", "-5"] {
            let e = parse_run_id(bad).unwrap_err();
            assert!(e.to_string().contains(&format!("`{bad}`")), "{e}");
        }
    }

    #[test]
    fn run_ids_come_from_the_os_not_the_seed() {
        let ids: std::collections::BTreeSet<i64> = (0..8).map(|_| new_run_id()).collect();
        assert_eq!(ids.len(), 8);
        assert!(!ids.contains(&0));
    }

    #[test]
    fn a_peer_follows_the_run_it_joined_in_order() {
        let mut f = RunFilter::new("test", None);
        assert!(!f.admit_tick("sim/clock", &tick(7, 3)), "no run joined yet");
        assert!(f.admit_tick("sim/clock", &tick(5, JOIN_TICK)));
        assert_eq!(f.run_id(), Some(5));
        assert!(
            f.admit_tick("sim/clock", &tick(5, JOIN_TICK)),
            "join repeated"
        );
        assert!(
            !f.admit_tick("sim/clock", &tick(7, JOIN_TICK)),
            "another run"
        );
        assert!(!f.admit_tick("sim/clock", &tick(5, 1)), "tick 1 before 0");
        assert!(f.admit_tick("sim/clock", &tick(5, 0)));
        assert!(f.admit_tick("sim/clock", &tick(5, 1)));
        assert!(f.admit_tick("sim/clock", &tick(5, 1)), "repeated");
        assert!(!f.admit_tick("sim/clock", &tick(5, 0)), "old");
        assert!(!f.admit_tick("sim/clock", &tick(5, 9)), "a jump");
        assert!(
            !f.admit_tick("sim/clock", &tick(5, JOIN_TICK)),
            "join after the start"
        );
        assert!(!f.admit_tick("sim/clock", &tick(7, 2)), "another run");
        assert!(f.admit_tick("sim/clock", &tick(5, 2)));
        assert_eq!(f.ignored.of(reason::OTHER_RUN), 2);
        assert_eq!(f.ignored.of(reason::OUT_OF_ORDER), 4);
        assert_eq!(f.ignored.of(reason::BEFORE_JOIN), 1);
        let own = msg::TrialSummary {
            run_id: 5,
            ..Default::default()
        };
        let other = msg::TrialSummary {
            run_id: 6,
            ..Default::default()
        };
        assert!(f.admit("sim/trial", &Message::Trial(own)));
        assert!(!f.admit("sim/trial", &Message::Trial(other)));
    }

    #[test]
    fn a_component_of_a_known_run_starts_at_tick_0() {
        let mut f = RunFilter::new("test", Some(9));
        assert!(!f.admit_tick("sim/clock", &tick(8, 0)));
        assert!(f.admit_tick("sim/clock", &tick(9, 0)));
        assert!(f.admit_tick("sim/clock", &tick(9, 1)));
        assert_eq!(f.ignored.total(), 1);
    }
}
