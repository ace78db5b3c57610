//! Space-time reservations: every arm's granted motions on one clock of control periods, and the
//! earliest start at which a new motion keeps its predicted volume `margin_m` from every other arm's
//! at every common instant (the arm holds at its start until then).

use super::predict::{InstrumentVolume, PredictedMotion};
use crate::arm_api::CONTROL_PERIOD_UTIME;

/// A granted motion on an arm's timeline.
#[derive(Debug, Clone)]
struct Reserved {
    label: String,
    start_utime: i64,
    /// Time of the last sample (at the goal); the end hold applies from then on.
    end_utime: i64,
    samples: Vec<InstrumentVolume>,
    end_hold: InstrumentVolume,
}

/// What an arm occupies: its granted motions in time order, between and after them the hold where
/// the previous one ended (before the first, `base_hold`).
#[derive(Debug, Clone)]
struct ArmTimeline {
    name: String,
    base_hold: InstrumentVolume,
    /// What the base hold is: `holding at <label>` or `holding after <forgotten motion>`.
    base_what: String,
    motions: Vec<Reserved>,
    pending: Option<PredictedMotion>,
    pending_blockers: Vec<Blocker>,
    finished: bool,
}

impl ArmTimeline {
    /// The volume at grid time `t` (a multiple of the control period).
    fn at(&self, t: i64) -> &InstrumentVolume {
        let i = self.motions.partition_point(|m| m.start_utime <= t);
        if i == 0 {
            return &self.base_hold;
        }
        let m = &self.motions[i - 1];
        if t <= m.end_utime {
            &m.samples[((t - m.start_utime) / CONTROL_PERIOD_UTIME) as usize]
        } else {
            &m.end_hold
        }
    }

    /// From when on the arm only holds (the end of its last granted motion).
    fn settled_utime(&self) -> i64 {
        self.motions.last().map_or(i64::MIN, |m| m.end_utime)
    }

    /// What occupies grid time `t`: a motion's label, or `holding after <label>`.
    fn what_at(&self, t: i64) -> String {
        let i = self.motions.partition_point(|m| m.start_utime <= t);
        match i.checked_sub(1).map(|i| &self.motions[i]) {
            Some(m) if t <= m.end_utime => m.label.clone(),
            Some(m) => format!("holding after `{}`", m.label),
            None => self.base_what.clone(),
        }
    }
}

/// A granted motion: send the command so that the arm applies it at `start_utime`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grant {
    pub arm: String,
    pub label: String,
    pub start_utime: i64,
    /// How long the arm holds at its start first (from the earliest start asked for).
    pub delay_utime: i64,
    pub end_utime: i64,
}

/// Another arm whose standing volume (after everything it was granted) the motion cannot get past.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Blocker {
    pub arm: String,
    /// `holding after <its last granted motion>`, or what it does where the waiting arm would stand.
    pub what: String,
}

/// A motion no start delay makes safe until another arm moves: it waits (and is kept as pending).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Blocked {
    pub arm: String,
    pub label: String,
    pub by: Vec<Blocker>,
}

/// The outcome of a request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decision {
    Granted(Grant),
    Blocked(Blocked),
}

/// Why a request is refused outright (the caller's mistake, not a conflict).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReservationError {
    #[error("no arm named `{0}` in the reservations")]
    UnknownArm(String),
    #[error("arm `{0}` is already in the reservations")]
    DuplicateArm(String),
    #[error("arm `{arm}` was declared finished and cannot be granted `{label}`")]
    Finished { arm: String, label: String },
}

/// Every arm's reserved volumes over time, and the waiting requests.
#[derive(Debug, Clone)]
pub struct Reservations {
    margin_m: f64,
    arms: Vec<ArmTimeline>,
}

/// Where the first conflict of a candidate start was found (checked first at the next candidate:
/// conflicts come in runs, so a failing candidate is usually rejected by one test).
#[derive(Debug, Clone, Copy)]
enum Probe {
    Sample { k: usize, other: usize },
    EndHold { t: i64, other: usize },
}

impl Reservations {
    /// Empty reservations whose bodies must stay `margin_m` apart.
    pub fn new(margin_m: f64) -> Self {
        Self {
            margin_m,
            arms: Vec::new(),
        }
    }

    pub fn margin_m(&self) -> f64 {
        self.margin_m
    }

    /// Adds an arm standing at `hold` (what `label` names, e.g. `home`) until its first motion.
    pub fn add_arm(
        &mut self,
        name: &str,
        hold: InstrumentVolume,
        label: &str,
    ) -> Result<(), ReservationError> {
        if self.arms.iter().any(|a| a.name == name) {
            return Err(ReservationError::DuplicateArm(name.to_owned()));
        }
        self.arms.push(ArmTimeline {
            name: name.to_owned(),
            base_hold: hold,
            base_what: format!("holding at `{label}`"),
            motions: Vec::new(),
            pending: None,
            pending_blockers: Vec::new(),
            finished: false,
        });
        Ok(())
    }

    fn index(&self, name: &str) -> Result<usize, ReservationError> {
        self.arms
            .iter()
            .position(|a| a.name == name)
            .ok_or_else(|| ReservationError::UnknownArm(name.to_owned()))
    }

    /// The arm will ask for nothing more: its standing volume is held forever.
    pub fn finish(&mut self, arm: &str) -> Result<(), ReservationError> {
        let i = self.index(arm)?;
        self.arms[i].finished = true;
        self.arms[i].pending = None;
        self.arms[i].pending_blockers.clear();
        Ok(())
    }

    /// Takes back [`Self::finish`]: the arm may be granted motions again (a finished arm that
    /// makes way for another).
    pub fn reopen(&mut self, arm: &str) -> Result<(), ReservationError> {
        let i = self.index(arm)?;
        self.arms[i].finished = false;
        Ok(())
    }

    /// Drops what ended before `utime` (the last granted motion stays: its end hold is still held).
    pub fn forget_before(&mut self, utime: i64) {
        for arm in &mut self.arms {
            let ended = arm.motions.partition_point(|m| m.end_utime < utime);
            if ended > 0 {
                let last = &arm.motions[ended - 1];
                arm.base_hold = last.end_hold;
                arm.base_what = format!("holding after `{}`", last.label);
                arm.motions.drain(..ended);
            }
        }
    }

    /// When arm `name`'s granted motions end (its next motion can start no earlier).
    pub fn free_from_utime(&self, name: &str) -> Result<i64, ReservationError> {
        Ok(self.arms[self.index(name)?].settled_utime())
    }

    /// Asks to run `motion` on its arm at `earliest_utime` or later (rounded up to a control period
    /// and to the end of the arm's granted motions). Granted: recorded, and the arm holds at its start
    /// for `delay_utime`. Blocked: kept as the arm's pending request (see [`Self::retry_pending`],
    /// [`Self::deadlock`]).
    pub fn request(
        &mut self,
        motion: &PredictedMotion,
        earliest_utime: i64,
    ) -> Result<Decision, ReservationError> {
        let me = self.index(&motion.arm)?;
        if self.arms[me].finished {
            return Err(ReservationError::Finished {
                arm: motion.arm.clone(),
                label: motion.label.clone(),
            });
        }
        let earliest = align_up(earliest_utime.max(self.arms[me].settled_utime()));
        let decision = self.decide(me, motion, earliest);
        let arm = &mut self.arms[me];
        match &decision {
            Decision::Granted(g) => {
                arm.motions.push(Reserved {
                    label: motion.label.clone(),
                    start_utime: g.start_utime,
                    end_utime: g.end_utime,
                    samples: motion.samples.clone(),
                    end_hold: motion.end_hold,
                });
                arm.pending = None;
                arm.pending_blockers.clear();
            }
            Decision::Blocked(b) => {
                arm.pending = Some(motion.clone());
                arm.pending_blockers = b.by.clone();
            }
        }
        Ok(decision)
    }

    /// Asks again for every pending request (in arm order), from `now_utime` on; returns the grants.
    pub fn retry_pending(&mut self, now_utime: i64) -> Vec<Grant> {
        let mut grants = Vec::new();
        for i in 0..self.arms.len() {
            if let Some(motion) = self.arms[i].pending.clone() {
                if let Ok(Decision::Granted(g)) = self.request(&motion, now_utime) {
                    grants.push(g);
                }
            }
        }
        grants
    }

    /// The earliest safe start of `motion` on arm `me` from `earliest`, or who blocks it.
    fn decide(&self, me: usize, motion: &PredictedMotion, earliest: i64) -> Decision {
        let others: Vec<usize> = (0..self.arms.len()).filter(|&i| i != me).collect();
        // Past this start every other arm only holds during the whole motion: nothing changes.
        let horizon = others
            .iter()
            .map(|&o| self.arms[o].settled_utime())
            .max()
            .unwrap_or(i64::MIN)
            .max(earliest);
        let window = motion.window_utime();
        let mut hint: Option<Probe> = None;
        let mut start = earliest;
        loop {
            // Holding at the start during the delay (the grid time just before `start`).
            if start > earliest {
                let t = start - CONTROL_PERIOD_UTIME;
                if let Some(o) = self.first_clash(&motion.start_hold, &others, t) {
                    return self.blocked(motion, vec![self.blocker(o, t)]);
                }
            }
            match self.conflict(motion, &others, start, hint) {
                None => {
                    return Decision::Granted(Grant {
                        arm: motion.arm.clone(),
                        label: motion.label.clone(),
                        start_utime: start,
                        delay_utime: start - earliest,
                        end_utime: start + window,
                    })
                }
                Some(probe) => hint = Some(probe),
            }
            if start > horizon {
                return self.blocked(motion, self.tail_blockers(motion, &others));
            }
            start += CONTROL_PERIOD_UTIME;
        }
    }

    fn blocked(&self, motion: &PredictedMotion, by: Vec<Blocker>) -> Decision {
        Decision::Blocked(Blocked {
            arm: motion.arm.clone(),
            label: motion.label.clone(),
            by,
        })
    }

    fn blocker(&self, other: usize, t: i64) -> Blocker {
        Blocker {
            arm: self.arms[other].name.clone(),
            what: self.arms[other].what_at(t),
        }
    }

    /// The other arms whose standing volumes the motion (or its end hold) meets.
    fn tail_blockers(&self, motion: &PredictedMotion, others: &[usize]) -> Vec<Blocker> {
        others
            .iter()
            .filter(|&&o| {
                let tail = self.arms[o].at(i64::MAX);
                motion
                    .samples
                    .iter()
                    .chain([&motion.end_hold])
                    .any(|v| !v.clear_of(tail, self.margin_m))
            })
            .map(|&o| self.blocker(o, i64::MAX))
            .collect()
    }

    fn first_clash(&self, v: &InstrumentVolume, others: &[usize], t: i64) -> Option<usize> {
        others
            .iter()
            .copied()
            .find(|&o| !v.clear_of(self.arms[o].at(t), self.margin_m))
    }

    fn clash(&self, probe: Probe, motion: &PredictedMotion, start: i64) -> bool {
        match probe {
            Probe::Sample { k, other } => match motion.samples.get(k) {
                Some(v) => {
                    let t = start + k as i64 * CONTROL_PERIOD_UTIME;
                    !v.clear_of(self.arms[other].at(t), self.margin_m)
                }
                None => false,
            },
            Probe::EndHold { t, other } => {
                t >= start + motion.window_utime()
                    && !motion
                        .end_hold
                        .clear_of(self.arms[other].at(t), self.margin_m)
            }
        }
    }

    /// The first conflict of `motion` started at `start`: a sample against the others at the same
    /// instant, or its end hold against what the others do afterwards (and then hold forever).
    fn conflict(
        &self,
        motion: &PredictedMotion,
        others: &[usize],
        start: i64,
        hint: Option<Probe>,
    ) -> Option<Probe> {
        if let Some(h) = hint {
            let shifted = match h {
                Probe::Sample { k, other } => Probe::Sample {
                    k: k.saturating_sub(1),
                    other,
                },
                e => e,
            };
            for p in [shifted, h] {
                if self.clash(p, motion, start) {
                    return Some(p);
                }
            }
        }
        for k in 0..motion.samples.len() {
            for &other in others {
                let p = Probe::Sample { k, other };
                if self.clash(p, motion, start) {
                    return Some(p);
                }
            }
        }
        let end = start + motion.window_utime();
        for &other in others {
            let settled = self.arms[other].settled_utime().max(end);
            let mut t = end;
            while t <= settled {
                let p = Probe::EndHold { t, other };
                if self.clash(p, motion, start) {
                    return Some(p);
                }
                t += CONTROL_PERIOD_UTIME;
            }
        }
        None
    }

    /// Pending requests that can never be granted: an arm waiting for an arm that will never move
    /// again — one that is finished, or waiting itself on such an arm, or in a waits-for cycle.
    pub fn deadlock(&self) -> Option<Deadlock> {
        let waiting = |i: usize| self.arms[i].pending.is_some();
        // Greatest fixpoint: start from every waiting arm as stuck, drop those with a blocker that
        // can still move (neither finished nor stuck); what is left never moves.
        let mut stuck: Vec<bool> = (0..self.arms.len()).map(waiting).collect();
        loop {
            let mut changed = false;
            for i in 0..self.arms.len() {
                if !stuck[i] {
                    continue;
                }
                let never_moves = |b: &Blocker| {
                    self.index(&b.arm)
                        .is_ok_and(|j| self.arms[j].finished || stuck[j])
                };
                if !self.arms[i].pending_blockers.iter().any(never_moves) {
                    stuck[i] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let waits: Vec<Wait> = (0..self.arms.len())
            .filter(|&i| stuck[i])
            .map(|i| Wait {
                arm: self.arms[i].name.clone(),
                motion: self.arms[i]
                    .pending
                    .as_ref()
                    .map_or(String::new(), |m| m.label.clone()),
                blocked_by: self.arms[i].pending_blockers.clone(),
            })
            .collect();
        (!waits.is_empty()).then_some(Deadlock { waits })
    }
}

/// One arm's part of a deadlock.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Wait {
    pub arm: String,
    pub motion: String,
    pub blocked_by: Vec<Blocker>,
}

/// Reservations that can never be granted, naming the arms and their motions.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("deadlock: {}", self.waits.iter().map(|w| format!("{}'s `{}` waits for {}", w.arm, w.motion, w.blocked_by.iter().map(|b| format!("{} ({})", b.arm, b.what)).collect::<Vec<_>>().join(" and "))).collect::<Vec<_>>().join("; "))]
pub struct Deadlock {
    pub waits: Vec<Wait>,
}

/// Rounds up to the next control period boundary (the sim applies commands at a period's start).
fn align_up(utime: i64) -> i64 {
    let p = CONTROL_PERIOD_UTIME;
    utime.div_euclid(p) * p + if utime.rem_euclid(p) > 0 { p } else { 0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skills::coordination::predict::{ArmStart, CAPSULES};
    use crate::skills::coordination::Capsule;
    use nalgebra::Point3;

    const R: f64 = 0.004;
    const MARGIN: f64 = 0.001;

    fn ball(x: f64, y: f64) -> InstrumentVolume {
        let c = Capsule::new(Point3::new(x, y, 0.0), Point3::new(x, y, 0.0), R);
        InstrumentVolume::from_capsules([c; CAPSULES])
    }

    /// A ball moving in a straight line, 5 mm per control period, from `from` to `to`.
    fn line(arm: &str, label: &str, from: (f64, f64), to: (f64, f64)) -> PredictedMotion {
        let n = 40;
        let at = |k: usize| {
            let s = k as f64 / n as f64;
            ball(from.0 + (to.0 - from.0) * s, from.1 + (to.1 - from.1) * s)
        };
        PredictedMotion {
            arm: arm.into(),
            label: label.into(),
            samples: (0..=n).map(at).collect(),
            start_hold: at(0),
            end_hold: at(n),
            end: ArmStart {
                joints: [0.0; 6],
                jaw_setpoint_rad: 0.0,
                jaw_measured_rad: 0.0,
            },
            duration_s: n as f64 * 0.01,
        }
    }

    fn two_arms() -> Reservations {
        let mut r = Reservations::new(MARGIN);
        r.add_arm("PSM1", ball(-0.1, 0.0), "home").unwrap();
        r.add_arm("PSM2", ball(0.0, -0.1), "home").unwrap();
        r
    }

    /// Whether `m` started at `start` stays clear of arm `other`'s timeline at every common instant
    /// and afterwards (end hold against everything the other arm then does), by brute force.
    fn safe(r: &Reservations, other: usize, m: &PredictedMotion, start: i64) -> bool {
        let tl = &r.arms[other];
        let end = start + m.window_utime();
        let last = tl.settled_utime().max(end) + CONTROL_PERIOD_UTIME;
        let mut t = start;
        while t <= last {
            let mine = if t <= end {
                &m.samples[((t - start) / CONTROL_PERIOD_UTIME) as usize]
            } else {
                &m.end_hold
            };
            if !mine.clear_of(tl.at(t), MARGIN) {
                return false;
            }
            t += CONTROL_PERIOD_UTIME;
        }
        true
    }

    #[test]
    fn a_crossing_motion_gets_the_least_safe_delay() {
        let mut r = two_arms();
        let a = line("PSM1", "cross x", (-0.1, 0.0), (0.1, 0.0));
        let Decision::Granted(ga) = r.request(&a, 0).unwrap() else {
            panic!("the first motion is free")
        };
        assert_eq!((ga.start_utime, ga.delay_utime), (0, 0));
        let b = line("PSM2", "cross y", (0.0, -0.1), (0.0, 0.1));
        // Started together they meet in the middle.
        assert!(!safe(&r, 0, &b, 0));
        let Decision::Granted(gb) = r.request(&b, 0).unwrap() else {
            panic!("a delay separates them")
        };
        assert!(gb.delay_utime > 0);
        assert!(safe(&r, 0, &b, gb.start_utime));
        assert!(!safe(&r, 0, &b, gb.start_utime - CONTROL_PERIOD_UTIME));
        assert_eq!(gb.end_utime, gb.start_utime + b.window_utime());
        assert_eq!(r.free_from_utime("PSM2").unwrap(), gb.end_utime);
    }

    #[test]
    fn a_goal_inside_a_standing_arm_is_blocked_and_waiting_on_a_finished_arm_is_a_deadlock() {
        let mut r = two_arms();
        // PSM1 goes to the middle and stays: PSM2 cannot end there.
        let a = line("PSM1", "to middle", (-0.1, 0.0), (0.0, 0.0));
        assert!(matches!(r.request(&a, 0).unwrap(), Decision::Granted(_)));
        let b = line("PSM2", "to middle too", (0.0, -0.1), (0.0, 0.0));
        let Decision::Blocked(blocked) = r.request(&b, 0).unwrap() else {
            panic!("no delay helps")
        };
        assert_eq!(blocked.by[0].arm, "PSM1");
        assert_eq!(blocked.by[0].what, "holding after `to middle`");
        // PSM1 may still move away: not a deadlock yet.
        assert_eq!(r.deadlock(), None);
        r.finish("PSM1").unwrap();
        let d = r.deadlock().expect("PSM1 will never move again");
        assert_eq!(d.waits.len(), 1);
        assert_eq!(
            d.to_string(),
            "deadlock: PSM2's `to middle too` waits for PSM1 (holding after `to middle`)"
        );
    }

    #[test]
    fn two_arms_waiting_on_each_other_are_a_deadlock() {
        let mut r = two_arms();
        // Each wants to end where the other stands.
        let a = line("PSM1", "to PSM2", (-0.1, 0.0), (0.0, -0.1));
        let b = line("PSM2", "to PSM1", (0.0, -0.1), (-0.1, 0.0));
        assert!(matches!(r.request(&a, 0).unwrap(), Decision::Blocked(_)));
        assert!(matches!(r.request(&b, 0).unwrap(), Decision::Blocked(_)));
        let d = r.deadlock().expect("a waits-for cycle");
        let arms: Vec<&str> = d.waits.iter().map(|w| w.arm.as_str()).collect();
        assert_eq!(arms, ["PSM1", "PSM2"]);
        assert!(d
            .to_string()
            .contains("PSM1's `to PSM2` waits for PSM2 (holding at `home`)"));
        assert!(d
            .to_string()
            .contains("PSM2's `to PSM1` waits for PSM1 (holding at `home`)"));
    }

    #[test]
    fn a_pending_request_is_granted_once_the_blocker_moves_away() {
        let mut r = two_arms();
        let a = line("PSM1", "to middle", (-0.1, 0.0), (0.0, 0.0));
        let Decision::Granted(ga) = r.request(&a, 0).unwrap() else {
            panic!()
        };
        let b = line("PSM2", "to middle too", (0.0, -0.1), (0.0, 0.0));
        assert!(matches!(r.request(&b, 0).unwrap(), Decision::Blocked(_)));
        assert!(r.retry_pending(0).is_empty());
        let away = line("PSM1", "away", (0.0, 0.0), (0.1, 0.0));
        assert!(matches!(
            r.request(&away, ga.end_utime).unwrap(),
            Decision::Granted(_)
        ));
        let grants = r.retry_pending(0);
        assert_eq!(grants.len(), 1, "{grants:?}");
        assert_eq!(grants[0].arm, "PSM2");
        assert!(safe(&r, 0, &b, grants[0].start_utime));
        assert_eq!(r.deadlock(), None);
        // Forgetting the past keeps what is still held.
        let before = r.arms[0].at(i64::MAX).capsules[0];
        r.forget_before(i64::MAX / 2);
        assert_eq!(r.arms[0].at(0).capsules[0], before);
        assert_eq!(r.arms[0].what_at(0), "holding after `away`");
    }

    #[test]
    fn bad_requests_are_refused() {
        let mut r = two_arms();
        assert_eq!(
            r.add_arm("PSM1", ball(0.0, 0.0), "x"),
            Err(ReservationError::DuplicateArm("PSM1".into()))
        );
        let m = line("PSM3", "m", (0.0, 0.0), (0.1, 0.0));
        assert_eq!(
            r.request(&m, 0),
            Err(ReservationError::UnknownArm("PSM3".into()))
        );
        r.finish("PSM2").unwrap();
        let m = line("PSM2", "late", (0.0, -0.1), (0.1, -0.1));
        assert!(matches!(
            r.request(&m, 0),
            Err(ReservationError::Finished { .. })
        ));
        assert_eq!(align_up(1), CONTROL_PERIOD_UTIME);
        assert_eq!(align_up(-1), 0);
        assert_eq!(align_up(2 * CONTROL_PERIOD_UTIME), 2 * CONTROL_PERIOD_UTIME);
    }
}
