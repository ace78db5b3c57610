//! Sleeping peers (HLA's Next Event Request, FMI 3.0's event mode): with its ack a lockstep peer says
//! what it waits for before its next step, and one rule, the same for the sim and the peer, says
//! whether a tick wakes it. The sim waits for a peer's ack only at the ticks that wake it; the peer
//! runs and acknowledges only those (the join tick and tick 0 always), so the messages and results
//! are those of an ack every tick.

use std::fmt;
use std::str::FromStr;

use crate::bus::msg;

/// The longest a peer sleeps, µs of sim time (`clock_ack_t.WAKE_MAX_SLEEP_US`, 1 s): every peer
/// wakes at each whole multiple of it (1 s, 2 s, … of sim time) at the latest, so the sim hears from
/// each at least this often (one that died asleep is noticed) and the peers' latest wakes fall on
/// the same ticks (one round trip for all).
pub const MAX_SLEEP_UTIME: i64 = msg::ClockAck::WAKE_MAX_SLEEP_US;

/// How the lockstep peers keep step with the sim (`--lockstep`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LockstepMode {
    /// Each peer says with its ack what it waits for; the sim runs control periods without waiting
    /// for it until that is due.
    #[default]
    Sleep,
    /// Every peer runs and acknowledges every control period (the protocol before sleeping peers;
    /// the same messages but the acks, and the same results).
    EveryTick,
}

impl fmt::Display for LockstepMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LockstepMode::Sleep => "sleep",
            LockstepMode::EveryTick => "every-tick",
        })
    }
}

/// A `--lockstep` value that is neither `sleep` nor `every-tick`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown lockstep mode `{0}`: expected sleep or every-tick")]
pub struct LockstepModeError(pub String);

impl FromStr for LockstepMode {
    type Err = LockstepModeError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "sleep" => Ok(LockstepMode::Sleep),
            "every-tick" => Ok(LockstepMode::EveryTick),
            other => Err(LockstepModeError(other.to_owned())),
        }
    }
}

/// What a peer waits for before its next step.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Wake {
    /// It has work for the next tick (or does not say): it is waited for at every tick.
    #[default]
    NextTick,
    /// It sleeps until the first tick at which one of these holds.
    On(WakeOn),
}

/// The conditions of a sleeping peer; any one wakes it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct WakeOn {
    /// A tick at this sim time or later, µs (at most [`MAX_SLEEP_UTIME`] after the ack).
    pub at_utime: i64,
    /// `(arm, command_id)`: the arm's operating state echoes that command and is not busy (its
    /// motion ended, or it faulted).
    pub arms: Vec<(String, i64)>,
    /// A message of the sim on one of these channels (`ECM/stereo`: a frame to perceive).
    pub channels: Vec<String>,
}

/// What a tick shows that a wake can depend on, as both sides see it: the sim from what it
/// publishes, a peer from what it heard before the tick's `sim/clock`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TickFacts<'a> {
    /// The tick's sim time, µs.
    pub utime: i64,
    /// Each arm's operating state at the tick: (arm, command_id, busy).
    pub arms: Vec<(&'a str, i64, bool)>,
    /// The channels the sim published on at the tick (those a condition may name).
    pub channels: Vec<&'a str>,
}

impl Wake {
    /// Whether `tick` wakes a peer that waits for this.
    pub fn due(&self, tick: &TickFacts<'_>) -> bool {
        let Wake::On(on) = self else {
            return true;
        };
        tick.utime >= on.at_utime
            || on.arms.iter().any(|(arm, id)| {
                tick.arms
                    .iter()
                    .any(|(a, c, busy)| a == arm && c == id && !busy)
            })
            || on
                .channels
                .iter()
                .any(|c| tick.channels.contains(&c.as_str()))
    }

    /// The same, with its deadline no later than the first whole multiple of [`MAX_SLEEP_UTIME`]
    /// after `ack_utime` (the rule both sides apply, whatever a peer sent).
    pub fn capped(self, ack_utime: i64) -> Wake {
        match self {
            Wake::NextTick => Wake::NextTick,
            Wake::On(mut on) => {
                let latest = (ack_utime.div_euclid(MAX_SLEEP_UTIME) + 1) * MAX_SLEEP_UTIME;
                if on.at_utime < 0 || on.at_utime > latest {
                    on.at_utime = latest;
                }
                Wake::On(on)
            }
        }
    }

    /// Writes this wake into an ack's wake fields.
    pub fn write_to(&self, ack: &mut msg::ClockAck) {
        let none = WakeOn {
            at_utime: -1,
            ..WakeOn::default()
        };
        let (kind, on) = match self {
            Wake::NextTick => (msg::ClockAck::WAKE_NEXT_TICK, &none),
            Wake::On(on) => (msg::ClockAck::WAKE_ON_CONDITIONS, on),
        };
        ack.wake = kind;
        ack.wake_utime = on.at_utime;
        ack.num_wake_arms = on.arms.len() as i32;
        ack.wake_arms = on.arms.iter().map(|(a, _)| a.clone()).collect();
        ack.wake_command_ids = on.arms.iter().map(|(_, id)| *id).collect();
        ack.num_wake_channels = on.channels.len() as i32;
        ack.wake_channels = on.channels.clone();
    }

    /// The wake an ack asks for, capped; `Err` names an unknown `wake` kind (the sim then wakes the
    /// peer every tick: if in doubt, wake).
    pub fn from_ack(ack: &msg::ClockAck) -> Result<Wake, String> {
        let wake = match ack.wake {
            msg::ClockAck::WAKE_NEXT_TICK => Wake::NextTick,
            msg::ClockAck::WAKE_ON_CONDITIONS => Wake::On(WakeOn {
                at_utime: ack.wake_utime,
                arms: ack
                    .wake_arms
                    .iter()
                    .cloned()
                    .zip(ack.wake_command_ids.iter().copied())
                    .collect(),
                channels: ack.wake_channels.clone(),
            }),
            other => return Err(format!("wake kind {other} (expected 0 or 1)")),
        };
        Ok(wake.capped(ack.utime))
    }
}

/// The lockstep side of a peer that needs the sim only for its frames: perception (it answers each
/// `ECM/stereo`) and the logger (`log record --ack-as`: so the sim never runs more than a frame, or
/// a second of sim time, ahead of the log). It acknowledges the ticks that carry a frame, each
/// whole second of sim time, the join tick and any tick it acknowledged that is published again.
#[derive(Debug, Clone, Default)]
pub struct FrameSleeper {
    mode: LockstepMode,
    /// Also acknowledge a tick it slept through when it hears it again (see [`Self::acking_repeats`]).
    ack_repeats: bool,
    /// What the last ack said.
    wake: Wake,
    /// Whether a frame came since the last `sim/clock` (the sim sends a tick's frame before it).
    frame_this_tick: bool,
    /// The last tick heard, and the last acknowledged.
    last_heard: Option<i64>,
    last_acked: Option<i64>,
}

/// The channel whose frames wake a [`FrameSleeper`].
const FRAMES: &str = super::channels::STEREO;

impl FrameSleeper {
    pub fn new(mode: LockstepMode) -> Self {
        Self {
            mode,
            ..Self::default()
        }
    }

    /// Takes note of a message heard on `channel` (before the tick's `sim/clock`).
    pub fn heard(&mut self, channel: &str) {
        if channel == FRAMES {
            self.frame_this_tick = true;
        }
    }

    /// A recorder's rule besides the frames: a tick published again is acknowledged even if it
    /// slept through it. The sim publishes a tick again when a peer it waits for is silent, which
    /// may be this one if the tick's frame never reached it (a full receive buffer drops a frame
    /// before anything small): its log then lacks that frame, as it would acking every tick, but the
    /// trial goes on. (A sleeper acknowledging a tick the sim did not wait for changes nothing: the
    /// sim ignores that ack, and the wake it says is the one it said last, as every ack within one
    /// whole second of sim time says the same.) Perception has no such rule: it must answer the
    /// frame, which the tick published again carries again.
    pub fn acking_repeats(mut self) -> Self {
        self.ack_repeats = true;
        self
    }

    /// At `sim/clock` `tick` (of the run followed, in order): the wake to acknowledge it with, or
    /// `None` if it sleeps through it.
    pub fn at_clock(&mut self, tick: &msg::ClockTick) -> Option<Wake> {
        let frame = std::mem::take(&mut self.frame_this_tick);
        let repeat = self.last_heard.replace(tick.tick) == Some(tick.tick);
        let again = self.last_acked.is_some_and(|t| tick.tick <= t);
        if tick.tick < 0 || again {
            return (tick.tick < 0 || self.last_acked == Some(tick.tick))
                .then(|| self.wake.clone());
        }
        let facts = TickFacts {
            utime: tick.utime,
            arms: Vec::new(),
            channels: if frame { vec![FRAMES] } else { Vec::new() },
        };
        let wakes = self.wake.due(&facts) || (repeat && self.ack_repeats);
        if self.mode == LockstepMode::Sleep && !wakes {
            return None;
        }
        self.last_acked = Some(tick.tick);
        if self.mode == LockstepMode::Sleep {
            self.wake = Wake::On(WakeOn {
                at_utime: -1,
                arms: Vec::new(),
                channels: vec![FRAMES.to_owned()],
            })
            .capped(tick.utime);
        }
        Some(self.wake.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::LcmMessage;

    fn on(at_utime: i64, arms: &[(&str, i64)], channels: &[&str]) -> Wake {
        Wake::On(WakeOn {
            at_utime,
            arms: arms.iter().map(|(a, id)| (a.to_string(), *id)).collect(),
            channels: channels.iter().map(|c| c.to_string()).collect(),
        })
    }

    fn tick<'a>(utime: i64, arms: &[(&'a str, i64, bool)], channels: &[&'a str]) -> TickFacts<'a> {
        TickFacts {
            utime,
            arms: arms.to_vec(),
            channels: channels.to_vec(),
        }
    }

    #[test]
    fn the_next_tick_always_wakes() {
        assert!(Wake::NextTick.due(&TickFacts::default()));
    }

    #[test]
    fn an_arm_wakes_its_sleeper_only_once_its_command_is_no_longer_busy() {
        let w = on(1_000_000, &[("PSM1", 7)], &[]);
        // Still the command before, or busy with this one, or another arm done with the same id.
        assert!(!w.due(&tick(10_000, &[("PSM1", 6, false)], &[])));
        assert!(!w.due(&tick(20_000, &[("PSM1", 7, true)], &[])));
        assert!(!w.due(&tick(30_000, &[("PSM2", 7, false)], &[])));
        // Idle or faulted with it.
        assert!(w.due(&tick(40_000, &[("PSM2", 3, true), ("PSM1", 7, false)], &[])));
    }

    #[test]
    fn a_deadline_wakes_at_its_tick_and_after_it() {
        let w = on(50_000, &[], &[]);
        assert!(!w.due(&tick(40_000, &[], &[])));
        assert!(w.due(&tick(50_000, &[], &[])));
        assert!(w.due(&tick(60_000, &[], &[])));
    }

    #[test]
    fn a_channel_wakes_when_the_sim_publishes_on_it() {
        let w = on(1_000_000, &[], &["ECM/stereo"]);
        assert!(!w.due(&tick(10_000, &[], &["sim/clock", "PSM1/measured_js"])));
        assert!(w.due(&tick(20_000, &[], &["sim/clock", "ECM/stereo"])));
    }

    #[test]
    fn no_peer_sleeps_past_the_next_whole_second() {
        for asked in [-1, 5_000_000, i64::MAX] {
            let capped = on(asked, &[], &[]).capped(2_100_000);
            assert_eq!(capped, on(3_000_000, &[], &[]), "{asked}");
        }
        assert_eq!(on(-1, &[], &[]).capped(0), on(MAX_SLEEP_UTIME, &[], &[]));
        // Acked at a whole second: the next one.
        assert_eq!(on(-1, &[], &[]).capped(3_000_000), on(4_000_000, &[], &[]));
        assert_eq!(
            on(2_300_000, &[], &[]).capped(2_100_000),
            on(2_300_000, &[], &[])
        );
        assert_eq!(Wake::NextTick.capped(100_000), Wake::NextTick);
    }

    #[test]
    fn a_wake_goes_through_the_ack_and_back() {
        for wake in [
            Wake::NextTick,
            on(70_000, &[("PSM1", 4), ("PSM2", 9)], &["ECM/stereo"]),
        ] {
            let mut ack = msg::ClockAck {
                utime: 60_000,
                tick: 6,
                ..Default::default()
            };
            wake.write_to(&mut ack);
            let back = msg::ClockAck::decode(&ack.encode()).unwrap();
            assert_eq!(Wake::from_ack(&back), Ok(wake));
        }
    }

    #[test]
    fn an_ack_that_does_not_say_asks_for_the_next_tick_and_an_unknown_kind_is_refused() {
        // An older peer's ack: the new fields left zero.
        assert_eq!(
            Wake::from_ack(&msg::ClockAck::default()),
            Ok(Wake::NextTick)
        );
        let odd = msg::ClockAck {
            wake: 7,
            ..Default::default()
        };
        assert!(Wake::from_ack(&odd).unwrap_err().contains("wake kind 7"));
    }

    fn clock(tick: i64) -> msg::ClockTick {
        msg::ClockTick {
            utime: tick.max(0) * 10_000,
            tick,
            period_us: 10_000,
            ..Default::default()
        }
    }

    #[test]
    fn a_frame_sleeper_acks_the_join_tick_0_frames_and_whole_seconds_only() {
        let mut s = FrameSleeper::new(LockstepMode::Sleep);
        assert_eq!(s.at_clock(&clock(-1)), Some(Wake::NextTick));
        assert_eq!(s.at_clock(&clock(-1)), Some(Wake::NextTick), "join again");
        let asleep = on(MAX_SLEEP_UTIME, &[], &["ECM/stereo"]);
        assert_eq!(s.at_clock(&clock(0)), Some(asleep.clone()));
        assert_eq!(s.at_clock(&clock(0)), Some(asleep.clone()), "tick 0 again");
        assert_eq!(s.at_clock(&clock(1)), None);
        s.heard("PSM1/measured_js");
        assert_eq!(s.at_clock(&clock(2)), None);
        s.heard("ECM/stereo");
        assert_eq!(s.at_clock(&clock(3)), Some(asleep.clone()));
        // Tick 4 slept through, then published again: still asleep.
        assert_eq!(s.at_clock(&clock(4)), None);
        assert_eq!(s.at_clock(&clock(4)), None);
        assert_eq!(s.at_clock(&clock(99)), None);
        assert_eq!(
            s.at_clock(&clock(100)),
            Some(on(2 * MAX_SLEEP_UTIME, &[], &["ECM/stereo"])),
            "a whole second"
        );
        let mut logger = FrameSleeper::new(LockstepMode::Sleep).acking_repeats();
        logger.at_clock(&clock(0));
        assert_eq!(logger.at_clock(&clock(1)), None);
        assert_eq!(
            logger.at_clock(&clock(1)),
            Some(asleep.clone()),
            "heard again"
        );
        let mut every = FrameSleeper::new(LockstepMode::EveryTick);
        for t in -1..5 {
            assert_eq!(every.at_clock(&clock(t)), Some(Wake::NextTick), "tick {t}");
        }
    }

    #[test]
    fn modes_parse_and_print() {
        for mode in [LockstepMode::Sleep, LockstepMode::EveryTick] {
            assert_eq!(mode.to_string().parse::<LockstepMode>(), Ok(mode));
        }
        assert!("sometimes".parse::<LockstepMode>().is_err());
    }
}
