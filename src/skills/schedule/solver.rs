//! Exact branch-and-bound for the debridement schedule: which arm takes which piece, in which order,
//! and which arm goes first where two arms' motions would meet, minimising the makespan.
//!
//! # The problem
//! Parallel machines (the arms) with unrelated, sequence-dependent durations (each arm has its own;
//! the travel to a piece starts where the arm's previous drop left it) that share space: the bowl
//! and the tissue between the arms. One piece cycle of arm `a` on piece `j`, as its `k`-th piece
//! (`k` from 0), in four phases:
//!
//! ```text
//! [hold: wait at drop spot (k−1) mod S, or go home and wait there] → approach (from its start,
//!   that spot or home) → work (descend, grasp, lift; then wait above the piece) → bowl (carry to
//!   drop spot k mod S, drop, look)
//! ```
//!
//! Two arms may do anything at once — carry and drop at their own sides of the bowl together —
//! except where their predicted swept volumes meet at the same time. Each phase is cut into
//! segments (`super::model`: 0.05 s of a motion, or a stretch of standing still), and
//! [`Instance::segment_conflicts`] says, for each pair of segments of different arms, whether any
//! of their volumes come within the motion gate's margin ([`Instance::conflicts`] the same for whole
//! phases, a quick first test). Two conflicting segments never overlap in time. That is the motion
//! gate's own test, on segments instead of single control periods, so the model is a little
//! stricter than the gate and the arms carry to the bowl at once wherever the gate lets them.
//!
//! # Timing a schedule
//! A schedule is a sequence of (piece, arm) cycles: each arm's order is its subsequence, and an
//! earlier cycle has the way over a later one where they conflict (the priority of prioritized
//! planning). Each cycle is placed as early as its arm is free and the cycles before it allow
//! ([`place`]): its approach, and the work after it, at the earliest start from the arm's free time
//! at which none of their segments meets a segment of an earlier cycle at the same time (the arm
//! holds at its drop spot meanwhile); its bowl phase likewise from the lift on (the arm waits above
//! the piece), the work's standing above the piece kept clear too. The hold at the drop spot is
//! kept clear of by the cycles after it and must itself keep clear of those before: where it would
//! meet one, the arm goes home to wait (`Retreat`: leaving the spot as soon as the way home is
//! clear, and approaching from home), and where that is not clear either, the cycle cannot follow
//! those before it in that order. So every phase of a schedule, waits included, keeps clear of
//! every other arm's, and the executive, which starts each approach and carry at the
//! schedule's time (never sooner), finds the motion gate letting them go as the model did. Where a
//! bowl use follows an earlier one that conflicts with it, it also waits for that drop or that
//! carry's start (`bowl_turn`, from [`bowl_waits`]), so the two keep the schedule's order when an
//! arm runs late.
//!
//! # The search
//! The search appends one (piece, arm) cycle at a time, depth first, children tried in order of
//! their drop's end (the first dive is the greedy list schedule), and prunes a node whose lower bound
//! reaches the best makespan found. Two adjacent cycles of different arms with no conflict between
//! their phases give the same times in either order, so only one order is searched (the one that
//! starts first, then the lower arm; partial-order reduction: every schedule keeps a
//! representative). Where the budget ends the search unproven and more than
//! [`IMPROVE_FROM_GAP`] above its bound, a local search goes on from its best schedule
//! ([`iterated`]): one cycle moved elsewhere in the sequence (and possibly to another
//! arm) at a time while that shortens the makespan, then a few random moves from the best so far
//! and again, for a fixed number of timed sequences. With three arms most sequences cannot be
//! timed (an arm would wait in another's way), and depth first from the greedy dive finds few good
//! ones; the local search does.
//!
//! # The bound
//! At a node with arm `a` free at `fₐ` and pieces `R` left, each piece costs at least
//! `cⱼ = minₐ` (its shortest cycle on arm `a` over every place it can start from). Then the makespan
//! is at least
//! - every arm's `fₐ`;
//! - the water level `L` with `Σₐ max(0, L − fₐ) = Σ_{j∈R} cⱼ` (the pieces' least work poured over
//!   the arms, split at will: the anchors' load bound, with release times);
//! - for every remaining piece, `minₐ (fₐ + its shortest cycle on a)`: it must be done by someone;
//! - the conflict-free problem solved exactly ([`Sets`], up to [`SET_BOUND_MAX_PIECES`] pieces):
//!   the least, over the ways to share `R` among the arms, of the latest `fₐ` plus the least time
//!   arm `a` alone takes for its share from where it stands (at every node where the ways to share
//!   are few enough, else the root's value).
//!
//! None of them depends on the conflicts: the root's bound is below every schedule of these piece
//! cycles, however the arms share space (`coordinated`'s included, up to the prediction's error).
//! An arm whose last look ends while another arm still has a piece to take goes home (`park`), as
//! the plans do; one that ends after every piece is taken stays: a
//! finished schedule's makespan counts it, the bounds do not (they stay below).
//!
//! # Determinism
//! The search stops after a node budget and the local search after a count of timed sequences, its
//! random moves drawn from a generator of fixed seed, not a timer: the same instance gives the
//! same schedule and bound on any machine. When the budget ends the search, the bound is the least bound of the
//! nodes left unexplored (and at most the best makespan): the gap to the optimum is known.

/// The durations (s) the solver schedules, all predicted by [`super::model`], and the conflicts
/// between the arms' phases.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// Number of drop spots each arm takes in turn (its `k`-th drop at spot `k mod spots`).
    pub spots: usize,
    /// Per arm: when it is free at its start (after opening its jaw), from the schedule's time 0.
    pub ready_s: Vec<f64>,
    /// Per arm, per piece: from the arm's start to above the piece.
    pub from_start_s: Vec<Vec<f64>>,
    /// Per arm, per spot, per piece: from above drop spot `p` to above the piece.
    pub from_spot_s: Vec<Vec<Vec<f64>>>,
    /// Per arm, per piece: descend, grasp and lift.
    pub work_s: Vec<Vec<f64>>,
    /// Per arm, per spot, per piece: from above the piece to above drop spot `p`.
    pub carry_s: Vec<Vec<Vec<f64>>>,
    /// Per arm: the jaw opening over the bowl.
    pub drop_s: Vec<f64>,
    /// Per arm: the look after the drop.
    pub look_s: Vec<f64>,
    /// Per arm, per spot: from above drop spot `p` home (an arm that finishes before the last,
    /// or that waits there for its next approach).
    pub park_s: Vec<Vec<f64>>,
    /// Per arm, per piece: from home to above the piece (empty: no arm waits at home between
    /// pieces).
    pub from_home_s: Vec<Vec<f64>>,
    /// Per arm, per piece: whether the arm may take the piece (empty: every arm every piece).
    pub allowed: Vec<Vec<bool>>,
    /// Per phase ([`Instance::phase`]): the phases of other arms it conflicts with, as bits of
    /// phase ids (`conflicts[x][y / 64] >> (y % 64) & 1`; symmetric). Empty: no conflicts.
    pub conflicts: Vec<Vec<u64>>,
    /// Per phase id: its segments, in time order (empty, or no entry: the phase is one segment,
    /// and two conflicting phases may not overlap at all).
    pub segments: Vec<Vec<Segment>>,
    /// Per segment id: the segments of other arms' phases it conflicts with (bits, as
    /// `conflicts`).
    pub segment_conflicts: Vec<Vec<u64>>,
}

/// A stretch of a phase with its own volumes: from `from_s` to `to_s` after the phase's start
/// (`to_s` infinite: to the phase's end, which may come later by a wait).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub id: usize,
    pub from_s: f64,
    pub to_s: f64,
}

/// Where an arm's approach to a piece starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// Where the arm stood when the schedule was solved.
    Start,
    /// Above one of its drop spots.
    Spot(usize),
    /// Home, where it went from a drop spot to wait out of the other arms' way.
    Home,
}

impl Place {
    /// Where an arm is free after `drops` drops (each at the next of `spots` spots in turn).
    fn after(drops: usize, spots: usize) -> Self {
        match drops {
            0 => Self::Start,
            k => Self::Spot((k - 1) % spots),
        }
    }

    /// Its index among an arm's places: the start 0, spot `p` `1 + p`, home `1 + spots`.
    fn index(self, spots: usize) -> usize {
        match self {
            Self::Start => 0,
            Self::Spot(p) => 1 + p,
            Self::Home => 1 + spots,
        }
    }
}

/// A phase of a piece cycle (module docs), as the conflict table names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Standing above drop spot `spot` (after a drop, waiting to leave).
    Hold { arm: usize, spot: usize },
    /// From `from` to above the piece.
    Approach {
        arm: usize,
        from: Place,
        piece: usize,
    },
    /// Descend, grasp, lift, and standing above the piece until the carry.
    Work { arm: usize, piece: usize },
    /// From above drop spot `spot` home, and standing there until the next approach.
    Retreat { arm: usize, spot: usize },
    /// Carry to drop spot `spot`, drop, look.
    Bowl {
        arm: usize,
        spot: usize,
        piece: usize,
    },
}

impl Instance {
    pub fn arms(&self) -> usize {
        self.ready_s.len()
    }

    pub fn pieces(&self) -> usize {
        self.work_s.first().map_or(0, Vec::len)
    }

    fn phases_per_arm(&self) -> usize {
        let (n, s) = (self.pieces(), self.spots);
        s + (s + 2) * n + n + s * n + s
    }

    /// Number of phase ids.
    pub fn phase_count(&self) -> usize {
        self.arms() * self.phases_per_arm()
    }

    /// The id of `phase` in [`Instance::conflicts`].
    pub fn phase(&self, phase: Phase) -> usize {
        let (n, s) = (self.pieces(), self.spots);
        let base = |arm: usize| arm * self.phases_per_arm();
        match phase {
            Phase::Hold { arm, spot } => base(arm) + spot,
            Phase::Approach { arm, from, piece } => base(arm) + s + from.index(s) * n + piece,
            Phase::Work { arm, piece } => base(arm) + s + (s + 2) * n + piece,
            Phase::Bowl { arm, spot, piece } => base(arm) + s + (s + 3) * n + spot * n + piece,
            Phase::Retreat { arm, spot } => base(arm) + s + (s + 4) * n + spot,
        }
    }

    /// Whether phases `x` and `y` (ids) conflict.
    pub fn conflict(&self, x: usize, y: usize) -> bool {
        bit(&self.conflicts, x, y)
    }

    /// An empty conflict table of the right shape.
    pub fn no_conflicts(&self) -> Vec<Vec<u64>> {
        vec![vec![0u64; self.phase_count().div_ceil(64)]; self.phase_count()]
    }

    /// Marks phases `x` and `y` (ids) as conflicting, both ways.
    pub fn set_conflict(&mut self, x: usize, y: usize) {
        if self.conflicts.is_empty() {
            self.conflicts = self.no_conflicts();
        }
        self.conflicts[x][y / 64] |= 1 << (y % 64);
        self.conflicts[y][x / 64] |= 1 << (x % 64);
    }

    /// Arm `a`'s travel from `from` to above piece `j`.
    fn travel_s(&self, a: usize, from: Place, j: usize) -> f64 {
        match from {
            Place::Start => self.from_start_s[a][j],
            Place::Spot(p) => self.from_spot_s[a][p][j],
            Place::Home => self.from_home_s[a][j],
        }
    }

    /// Whether an arm may wait at home between pieces.
    fn retreats(&self) -> bool {
        !self.from_home_s.is_empty()
    }

    /// The least of arm `a`'s ways from `from` to above piece `j`: straight, or (from a drop
    /// spot) by way of home.
    fn least_travel_s(&self, a: usize, from: Place, j: usize) -> f64 {
        let direct = self.travel_s(a, from, j);
        match from {
            Place::Spot(p) if self.retreats() => {
                direct.min(self.park_s[a][p] + self.from_home_s[a][j])
            }
            _ => direct,
        }
    }

    /// Whether arm `a` may take piece `j`.
    pub fn allows(&self, a: usize, j: usize) -> bool {
        self.allowed
            .get(a)
            .is_none_or(|r| r.get(j).copied().unwrap_or(true))
    }

    /// Checks the tables' shapes and that every duration is finite and not negative.
    pub fn check(&self) -> Result<(), String> {
        let (m, n, s) = (self.arms(), self.pieces(), self.spots);
        if m == 0 {
            return Err("no arm".into());
        }
        if s == 0 {
            return Err("no drop spot".into());
        }
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        let flat = |t: &Vec<Vec<f64>>, what: &str| -> Result<(), String> {
            if t.len() != m || t.iter().any(|r| r.len() != n || !r.iter().all(|&v| ok(v))) {
                return Err(format!(
                    "`{what}` is not {m} arms x {n} pieces of durations"
                ));
            }
            Ok(())
        };
        flat(&self.from_start_s, "from_start_s")?;
        flat(&self.work_s, "work_s")?;
        if self.retreats() {
            flat(&self.from_home_s, "from_home_s")?;
        }
        for (t, what) in [
            (&self.from_spot_s, "from_spot_s"),
            (&self.carry_s, "carry_s"),
        ] {
            if t.len() != m || t.iter().any(|per_arm| per_arm.len() != s) {
                return Err(format!("`{what}` is not {m} arms x {s} spots"));
            }
            for per_arm in t {
                if per_arm
                    .iter()
                    .any(|r| r.len() != n || !r.iter().all(|&v| ok(v)))
                {
                    return Err(format!("`{what}` is not {n} pieces of durations per spot"));
                }
            }
        }
        for (v, what) in [
            (&self.ready_s, "ready_s"),
            (&self.drop_s, "drop_s"),
            (&self.look_s, "look_s"),
        ] {
            if v.len() != m || !v.iter().all(|&x| ok(x)) {
                return Err(format!("`{what}` is not {m} durations"));
            }
        }
        if !self.allowed.is_empty()
            && (self.allowed.len() != m || self.allowed.iter().any(|r| r.len() != n))
        {
            return Err(format!("`allowed` is not {m} arms x {n} pieces"));
        }
        if let Some(j) = (0..n).find(|&j| (0..m).all(|a| !self.allows(a, j))) {
            return Err(format!("`allowed`: no arm may take piece {j}"));
        }
        if self.park_s.len() != m
            || self
                .park_s
                .iter()
                .any(|r| r.len() != s || !r.iter().all(|&v| ok(v)))
        {
            return Err(format!("`park_s` is not {m} arms x {s} spots of durations"));
        }
        let phases = self.phase_count();
        if !self.conflicts.is_empty()
            && (self.conflicts.len() != phases
                || self
                    .conflicts
                    .iter()
                    .any(|r| r.len() != phases.div_ceil(64)))
        {
            return Err(format!(
                "`conflicts` is not {phases} phases x {} words",
                phases.div_ceil(64)
            ));
        }
        Ok(())
    }
}

/// One use of the bowl: arm `arm` drops piece `piece`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BowlUse {
    pub arm: usize,
    pub piece: usize,
}

/// The predicted times (s, from the schedule's time 0) of one piece cycle, and its phases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleTimes {
    pub arm: usize,
    pub piece: usize,
    /// When the arm was free for it (its previous look ended; it holds at its drop spot until
    /// `start_s`, or until it leaves for home at `retreat_s`).
    pub free_s: f64,
    /// When it leaves its drop spot for home to wait there, if it does, and that `Retreat` phase's
    /// id.
    pub retreat_s: Option<f64>,
    pub retreat: Option<usize>,
    /// When the arm starts moving to the piece.
    pub start_s: f64,
    /// When it is above the piece.
    pub arrived_s: f64,
    /// When it is back above the piece with it, ready for the bowl.
    pub lifted_s: f64,
    /// When its carry to the bowl starts (it may wait above the piece after the lift).
    pub carry_start_s: f64,
    /// When its jaw has opened over the bowl.
    pub dropped_s: f64,
    /// When its look after the drop ends.
    pub end_s: f64,
    /// Phase ids: the hold before the approach (none for the arm's first piece), the approach,
    /// the work, the bowl.
    pub hold: Option<usize>,
    pub approach: usize,
    pub work: usize,
    pub bowl: usize,
}

impl CycleTimes {
    /// The phases with their spans, the hold at the drop spot first (it may be empty): what later
    /// cycles keep clear of.
    fn spans(&self) -> impl Iterator<Item = (usize, f64, f64)> + '_ {
        self.hold
            .map(|h| (h, self.free_s, self.retreat_s.unwrap_or(self.start_s)))
            .into_iter()
            .chain(self.moving())
    }

    /// The phases the cycle places clear of earlier cycles at their earliest start: all but the
    /// hold at the drop spot (the way home and the wait there where it has one). The hold is only
    /// checked against them ([`place`]): it starts when the arm is free, whatever comes.
    fn moving(&self) -> impl Iterator<Item = (usize, f64, f64)> + '_ {
        let retreat = match (self.retreat, self.retreat_s) {
            (Some(r), Some(t)) => Some((r, t, self.start_s)),
            _ => None,
        };
        retreat.into_iter().chain([
            (self.approach, self.start_s, self.arrived_s),
            (self.work, self.arrived_s, self.carry_start_s),
            (self.bowl, self.carry_start_s, self.end_s),
        ])
    }

    fn ids(&self) -> impl Iterator<Item = usize> + '_ {
        self.hold
            .into_iter()
            .chain(self.retreat)
            .chain([self.approach, self.work, self.bowl])
    }
}

/// A timed schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    pub cycles: Vec<CycleTimes>,
    /// When each arm finishes (parked, unless it is the last).
    pub finish_s: Vec<f64>,
    pub makespan_s: f64,
}

/// Whether two spans overlap by more than [`EPS_S`].
fn overlap(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0 < b.1 - EPS_S && b.0 < a.1 - EPS_S
}

impl Instance {
    fn segments_of(&self, phase: usize) -> &[Segment] {
        self.segments.get(phase).map_or(&[], Vec::as_slice)
    }

    fn segment_conflict(&self, x: usize, y: usize) -> bool {
        bit(&self.segment_conflicts, x, y)
    }
}

/// Bit `y` of row `x` of a conflict table (rows of 64-bit words; false outside it).
fn bit(table: &[Vec<u64>], x: usize, y: usize) -> bool {
    table
        .get(x)
        .and_then(|r| r.get(y / 64))
        .is_some_and(|w| w >> (y % 64) & 1 == 1)
}

/// A run of [`Pairs`]: `[from_s, to_s]` of the first phase's segment, the run's first `from_s`
/// and last `to_s`, and its members' place in the pair's entries. `b_from_min` is the least
/// `from_s` of its members: `[b_from_min, span[3]]` holds every member's segment (what
/// [`Pairs::clash`] skips a run by).
#[derive(Debug, Clone, Copy)]
struct Run {
    span: [f64; 4],
    b_from_min: f64,
    members: (u32, u32),
}

/// The pairs of segments that conflict, for each ordered pair of phases (of different arms): what
/// [`Pairs::earliest`] and [`Pairs::clash`] test, found once per instance so that timing a cycle
/// looks at no pair of segments that cannot meet (of two phases that come near each other, most
/// segments stay apart). Each entry is `[from_s, to_s]` of the first phase's segment and of the
/// second's; a phase with no segments counts as one from 0 to its end.
struct Pairs {
    phases: usize,
    /// Per pair `x · phases + y`: its entries, `entries[offsets[i]..offsets[i + 1]]`.
    offsets: Vec<u32>,
    entries: Vec<[f64; 4]>,
    /// The same with each run of consecutive segments of the second phase that conflict with
    /// one segment of the first, and overlap each other, as one entry (`[from_s, to_s]` of the
    /// first's segment, the run's first `from_s` and last `to_s`): the start times a run forbids
    /// are one interval, the union of its members' (what [`Pairs::earliest`] needs).
    run_offsets: Vec<u32>,
    runs: Vec<Run>,
    /// Whether either phase of a pair has no segments (one volume for the whole phase).
    whole: Vec<bool>,
    /// [`Pairs::earliest`]'s forbidden start times, kept from call to call (no allocation per
    /// cycle timed).
    forbidden: std::cell::RefCell<Vec<(f64, f64)>>,
}

impl Pairs {
    fn new(inst: &Instance) -> Self {
        let phases = if inst.conflicts.is_empty() {
            0
        } else {
            inst.phase_count()
        };
        let whole_phase = [Segment {
            id: usize::MAX,
            from_s: 0.0,
            to_s: f64::INFINITY,
        }];
        let mut offsets = Vec::with_capacity(phases * phases + 1);
        let mut entries = Vec::new();
        let mut run_offsets = Vec::with_capacity(phases * phases + 1);
        let mut runs = Vec::new();
        let mut whole = vec![false; phases * phases];
        offsets.push(0);
        run_offsets.push(0);
        for x in 0..phases {
            for y in 0..phases {
                if x != y && inst.conflict(x, y) {
                    let (sx, sy) = (inst.segments_of(x), inst.segments_of(y));
                    whole[x * phases + y] = sx.is_empty() || sy.is_empty();
                    let sx = if sx.is_empty() { &whole_phase[..] } else { sx };
                    let sy = if sy.is_empty() { &whole_phase[..] } else { sy };
                    for a in sx {
                        let mut run: Option<Run> = None;
                        for b in sy {
                            let conflict = a.id == usize::MAX
                                || b.id == usize::MAX
                                || inst.segment_conflict(a.id, b.id);
                            if !conflict {
                                runs.extend(run.take());
                                continue;
                            }
                            let at = entries.len() as u32;
                            entries.push([a.from_s, a.to_s, b.from_s, b.to_s]);
                            let single = Run {
                                span: [a.from_s, a.to_s, b.from_s, b.to_s],
                                b_from_min: b.from_s,
                                members: (at, at + 1),
                            };
                            run = match run {
                                // Touching or overlapping the run's last segment: one interval.
                                Some(mut r) if b.from_s <= r.span[3] && b.to_s >= r.span[3] => {
                                    r.span[3] = b.to_s;
                                    r.b_from_min = r.b_from_min.min(b.from_s);
                                    r.members.1 = at + 1;
                                    Some(r)
                                }
                                Some(r) => {
                                    runs.push(r);
                                    Some(single)
                                }
                                None => Some(single),
                            };
                        }
                        runs.extend(run);
                    }
                }
                offsets.push(entries.len() as u32);
                run_offsets.push(runs.len() as u32);
            }
        }
        Self {
            phases,
            offsets,
            entries,
            run_offsets,
            runs,
            whole,
            forbidden: std::cell::RefCell::new(Vec::new()),
        }
    }

    /// The stretch of `offsets` that holds pair (`x`, `y`) (empty outside the table).
    fn range(&self, offsets: &[u32], x: usize, y: usize) -> std::ops::Range<usize> {
        if x >= self.phases || y >= self.phases {
            return 0..0;
        }
        let i = x * self.phases + y;
        offsets[i] as usize..offsets[i + 1] as usize
    }

    fn of(&self, x: usize, y: usize) -> &[[f64; 4]] {
        &self.entries[self.range(&self.offsets, x, y)]
    }

    fn runs_of(&self, x: usize, y: usize) -> &[Run] {
        &self.runs[self.range(&self.run_offsets, x, y)]
    }

    /// Where phase `x` run over `xs` meets phase `y` run over `ys` (other arms): of the segments of
    /// `x` that meet a segment of `y` at the same time, the start (s after `x`'s start) of the one
    /// that must move farthest to clear it, and when that segment of `y` ends. None if they never
    /// meet.
    fn clash(&self, x: usize, xs: (f64, f64), y: usize, ys: (f64, f64)) -> Option<(f64, f64)> {
        if self.of(x, y).is_empty() || xs.1 <= xs.0 || ys.1 <= ys.0 || !overlap(xs, ys) {
            return None;
        }
        if self.whole[x * self.phases + y] {
            return Some((0.0, ys.1));
        }
        let mut worst: Option<(f64, f64)> = None;
        // Run by run (the runs hold every entry, in their order): a run none of whose members can
        // meet the segment of `x` (it misses the interval that holds them all) is skipped whole.
        for run in self.runs_of(x, y) {
            let [a_from, a_to, _, b_to_max] = run.span;
            let sa = (xs.0 + a_from, (xs.0 + a_to).min(xs.1));
            let all = (ys.0 + run.b_from_min, (ys.0 + b_to_max).min(ys.1));
            if sa.1 <= sa.0 || all.1 <= all.0 || !overlap(sa, all) {
                continue;
            }
            let (first, last) = run.members;
            for &[_, _, b_from, b_to] in &self.entries[first as usize..last as usize] {
                let sb = (ys.0 + b_from, (ys.0 + b_to).min(ys.1));
                if sb.1 > sb.0 && overlap(sa, sb) {
                    // The latest start that clears this pair: the most any pair asks.
                    let push = sb.1 - a_from;
                    if worst.is_none_or(|(f, e)| push > e - f) {
                        worst = Some((a_from, sb.1));
                    }
                }
            }
        }
        worst
    }

    /// The earliest start from `t0` on of phase `x` (`len` long; a last segment to the phase's
    /// end ends there) at which none of its segments meets an earlier segment of `placed` that
    /// runs at the same time: the start times each conflicting pair of segments forbids, swept.
    fn earliest(&self, x: usize, len: f64, t0: f64, placed: &[&CycleTimes]) -> f64 {
        let mut forbidden = self.forbidden.borrow_mut();
        forbidden.clear();
        // The start times at which segment `[a0, a1]` of `x` overlaps segment `[b_from, b_to]` of
        // a phase run over `[y0, y1]`: started at t, when t + a0 < b1 and b0 < t + a1.
        let push = |out: &mut Vec<(f64, f64)>,
                    a0: f64,
                    a1: f64,
                    b_from: f64,
                    b_to: f64,
                    y0: f64,
                    y1: f64| {
            let (b0, b1) = (y0 + b_from, (y0 + b_to).min(y1));
            if b1 > b0 && b1 - a0 > t0 {
                out.push((b0 - a1 + EPS_S, b1 - a0 - EPS_S));
            }
        };
        for e in placed {
            for (y, y0, y1) in e.spans() {
                if y1 <= y0 || y1 <= t0 + EPS_S {
                    continue;
                }
                // A run forbids the union of what its members do: one interval from its first
                // member's start to its last's end (members that start after `y` ends forbid
                // nothing, and the last that does not ends where the run's last would, at `y`'s
                // end), unless the segment of `x` is so short (under `len`) that the members'
                // open intervals would leave gaps between them: then member by member.
                for run in self.runs_of(x, y) {
                    let [a0, a_to, b_from, b_to] = run.span;
                    let a1 = a_to.min(len);
                    if a1 <= a0 {
                        continue;
                    }
                    if a1 - a0 > RUN_MIN_SEGMENT_S {
                        push(&mut forbidden, a0, a1, b_from, b_to, y0, y1);
                    } else {
                        let (first, last) = run.members;
                        for &[_, _, b_from, b_to] in &self.entries[first as usize..last as usize] {
                            push(&mut forbidden, a0, a1, b_from, b_to, y0, y1);
                        }
                    }
                }
            }
        }
        least_clear_start(t0, &mut forbidden)
    }
}

/// The least start from `t0` on inside none of the `forbidden` (open) intervals: each interval
/// that holds `t` moves it to its end (every start it passes is forbidden by that interval), until
/// none holds it. There is one least such start, so the order of the intervals does not matter (a
/// sort costs more than the few passes). `t` only grows, so an interval that ends at or before it,
/// or has just moved it, can never hold it again: each pass keeps only the intervals still ahead
/// of `t` (`forbidden` is left with some of them).
fn least_clear_start(t0: f64, forbidden: &mut Vec<(f64, f64)>) -> f64 {
    let mut t = t0;
    loop {
        let mut moved = false;
        let mut kept = 0;
        for i in 0..forbidden.len() {
            let (lo, hi) = forbidden[i];
            if hi <= t {
                continue;
            }
            if lo < t {
                t = hi;
                moved = true;
                continue;
            }
            forbidden[kept] = (lo, hi);
            kept += 1;
        }
        forbidden.truncate(kept);
        if !moved {
            return t;
        }
    }
}

/// Whether two cycles of different arms have conflicting segments that overlap in time.
fn crossing(pairs: &Pairs, x: &CycleTimes, y: &CycleTimes) -> bool {
    x.arm != y.arm
        && x.spans().any(|(p, a0, a1)| {
            y.moving()
                .any(|(q, b0, b1)| pairs.clash(p, (a0, a1), q, (b0, b1)).is_some())
        })
}

/// Whether no two cycles of a timed schedule have conflicting phases at once ([`crossing`]).
pub fn keeps_apart(inst: &Instance, timed: &Timed) -> bool {
    let c = &timed.cycles;
    let pairs = Pairs::new(inst);
    (0..c.len()).all(|i| (i + 1..c.len()).all(|k| !crossing(&pairs, &c[i], &c[k])))
}

/// Whether two cycles' phases conflict at all (whenever they run): if not, their order in a
/// sequence changes neither's times.
fn commute(inst: &Instance, x: &CycleTimes, y: &CycleTimes) -> bool {
    inst.conflicts.is_empty() || !x.ids().any(|p| y.ids().any(|q| inst.conflict(p, q)))
}

/// Times a sequence of cycles: each placed as early as its arm and the cycles before it allow
/// ([`place`]). None if a cycle cannot be placed.
pub fn time_sequence(inst: &Instance, sequence: &[BowlUse]) -> Option<Timed> {
    time_with(inst, &Pairs::new(inst), sequence)
}

fn time_with(inst: &Instance, pairs: &Pairs, sequence: &[BowlUse]) -> Option<Timed> {
    let mut state = State::new(inst);
    let mut cycles: Vec<CycleTimes> = Vec::with_capacity(sequence.len());
    for u in sequence {
        let c = place(inst, pairs, &state, &cycles, *u)?;
        state.commit(&c);
        cycles.push(c);
    }
    let finish_s = state.finish(inst);
    let makespan_s = finish_s.iter().copied().fold(0.0, f64::max);
    Some(Timed {
        cycles,
        finish_s,
        makespan_s,
    })
}

/// What a bowl use waits for of an earlier one ([`bowl_waits`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// Its carry to the bowl has started (the earlier arm has the way; the motion gate lets this
    /// one follow as soon as it is clear).
    Carrying,
    /// Its piece is dropped.
    Dropped,
}

/// For each cycle of a timed sequence, the earlier cycles (indices) of other arms whose bowl
/// phases conflict with its own and whose carry starts no later than its own: it waits
/// (`bowl_turn`) for their drops where they have dropped when it starts its carry, else for their
/// carries to start, so the executive keeps the schedule's order where it matters (left to the
/// motion gate, the arm that asks first goes first).
pub fn bowl_waits(inst: &Instance, cycles: &[CycleTimes]) -> Vec<Vec<(usize, Turn)>> {
    (0..cycles.len())
        .map(|i| {
            let c = &cycles[i];
            (0..i)
                .filter_map(|e| {
                    let d = &cycles[e];
                    let before = d.arm != c.arm
                        && inst.conflict(d.bowl, c.bowl)
                        && d.carry_start_s <= c.carry_start_s + EPS_S;
                    match (before, d.dropped_s <= c.carry_start_s + EPS_S) {
                        (false, _) => None,
                        (true, true) => Some((e, Turn::Dropped)),
                        (true, false) => Some((e, Turn::Carrying)),
                    }
                })
                .collect()
        })
        .collect()
}

/// The most arms a schedule can have (PSM1 … PSM9).
pub const MAX_ARMS: usize = 9;

/// Each arm's place in the search (fixed-size, so a child costs no allocation).
#[derive(Debug, Clone, Copy)]
struct State {
    arms: usize,
    free_s: [f64; MAX_ARMS],
    count: [usize; MAX_ARMS],
    /// When each arm took its latest piece (`pick`: when it was free for that cycle; −∞ before
    /// its first).
    took_s: [f64; MAX_ARMS],
}

impl State {
    fn new(inst: &Instance) -> Self {
        let mut free_s = [0.0; MAX_ARMS];
        free_s[..inst.arms()].copy_from_slice(&inst.ready_s);
        Self {
            arms: inst.arms(),
            free_s,
            count: [0; MAX_ARMS],
            took_s: [f64::NEG_INFINITY; MAX_ARMS],
        }
    }

    fn free(&self) -> &[f64] {
        &self.free_s[..self.arms]
    }

    fn commit(&mut self, c: &CycleTimes) {
        self.took_s[c.arm] = c.free_s;
        self.free_s[c.arm] = c.end_s;
        self.count[c.arm] += 1;
    }

    /// Each arm's finish: an arm whose last look ends while another arm has a piece still to take
    /// goes home out of its way (`park`, as the plans do: `pieces_left` of the others); one that
    /// ends after every piece is taken stays where it is (an arm with no piece is home).
    fn finish(&self, inst: &Instance) -> Vec<f64> {
        (0..inst.arms())
            .map(|a| match self.count[a] {
                0 => inst.ready_s[a],
                k => {
                    let end = self.free_s[a];
                    let others_take_later =
                        (0..inst.arms()).any(|b| b != a && self.took_s[b] > end + EPS_S);
                    match others_take_later {
                        true => end + inst.park_s[a][(k - 1) % inst.spots],
                        false => end,
                    }
                }
            })
            .collect()
    }
}

/// The phase ids of arm `a`'s next cycle on piece `j` after `k` pieces: hold, approach, work, bowl.
fn phase_ids(
    inst: &Instance,
    a: usize,
    j: usize,
    k: usize,
) -> (Option<usize>, usize, usize, usize) {
    let from = Place::after(k, inst.spots);
    // (`Place::after` is never home: an arm is free at its start or above a drop spot.)
    let hold = match from {
        Place::Start | Place::Home => None,
        Place::Spot(spot) => Some(inst.phase(Phase::Hold { arm: a, spot })),
    };
    (
        hold,
        inst.phase(Phase::Approach {
            arm: a,
            from,
            piece: j,
        }),
        inst.phase(Phase::Work { arm: a, piece: j }),
        inst.phase(Phase::Bowl {
            arm: a,
            spot: k % inst.spots,
            piece: j,
        }),
    )
}

/// Places cycle `u` after `placed` (the cycles before it in the sequence), its arm's state in
/// `state` (module docs, *Timing a schedule*). None if it cannot be placed.
fn place(
    inst: &Instance,
    pairs: &Pairs,
    state: &State,
    placed: &[CycleTimes],
    u: BowlUse,
) -> Option<CycleTimes> {
    let (a, j) = (u.arm, u.piece);
    let k = state.count[a];
    let free_s = state.free_s[a];
    let travel = inst.travel_s(a, Place::after(k, inst.spots), j);
    let spot = k % inst.spots;
    let carry = inst.carry_s[a][spot][j];
    let (hold, approach, work, bowl) = phase_ids(inst, a, j, k);
    let mut c = CycleTimes {
        arm: a,
        piece: j,
        free_s,
        retreat_s: None,
        retreat: None,
        start_s: free_s,
        arrived_s: 0.0,
        lifted_s: 0.0,
        carry_start_s: 0.0,
        dropped_s: 0.0,
        end_s: 0.0,
        hold,
        approach,
        work,
        bowl,
    };
    let work_s = inst.work_s[a][j];
    if inst.conflicts.is_empty() {
        c.arrived_s = c.start_s + travel;
        c.lifted_s = c.arrived_s + work_s;
        c.carry_start_s = c.lifted_s;
    } else {
        let bowl_len = carry + inst.drop_s[a] + inst.look_s[a];
        // (A cycle that ended before this one's arm was free cannot meet it.)
        let live: Vec<&CycleTimes> = placed
            .iter()
            .filter(|e| e.arm != a && e.end_s > free_s + EPS_S)
            .collect();
        // The latest start a phase run over `span` must move to, to clear every earlier phase it
        // meets.
        let later = |x: usize, span: (f64, f64)| {
            live.iter()
                .flat_map(|e| e.spans())
                .filter_map(|(y, b0, b1)| pairs.clash(x, span, y, (b0, b1)))
                .map(|(from, end)| end - from)
                .reduce(f64::max)
        };
        let earliest = |x: usize, len: f64, t0: f64| pairs.earliest(x, len, t0, &live);
        // Approach phase `approach` (`travel` long) from `c.start_s` on, the work after it and the
        // bowl phase after that, each at its earliest clear start.
        let fit = |c: &mut CycleTimes, approach: usize, travel: f64| -> Option<()> {
            // Each pass moves the approach past an earlier segment: a bounded number.
            for _ in 0..1_000 {
                // The approach, then the work's fixed part (descend, grasp, lift) after it.
                let t = earliest(approach, travel, c.start_s);
                let arrive = earliest(work, work_s, t + travel);
                if arrive > t + travel + EPS_S {
                    c.start_s = arrive - travel;
                    continue;
                }
                c.start_s = t;
                c.arrived_s = t + travel;
                c.lifted_s = c.arrived_s + work_s;
                c.carry_start_s = earliest(bowl, bowl_len, c.lifted_s);
                // Standing above the piece until the carry, clear too, else arrive later.
                match later(work, (c.arrived_s, c.carry_start_s)) {
                    Some(t) if t - travel > c.start_s + EPS_S => c.start_s = t - travel,
                    Some(_) => return None,
                    None => return Some(()),
                }
            }
            None
        };
        fit(&mut c, approach, travel)?;
        // Waiting at the drop spot would stand in the way of an earlier cycle (which has the
        // way): the arm waits at home instead, if the way there, the wait and the way back are
        // clear of the cycles before; else the cycle cannot follow them.
        if let Some(h) = hold.filter(|&h| later(h, (free_s, c.start_s)).is_some()) {
            let Place::Spot(p) = Place::after(k, inst.spots) else {
                return None;
            };
            if !inst.retreats() {
                return None;
            }
            let retreat = inst.phase(Phase::Retreat { arm: a, spot: p });
            let park = inst.park_s[a][p];
            let leave = earliest(retreat, park, free_s);
            if later(h, (free_s, leave)).is_some() {
                return None;
            }
            c.retreat_s = Some(leave);
            c.retreat = Some(retreat);
            let from_home = inst.phase(Phase::Approach {
                arm: a,
                from: Place::Home,
                piece: j,
            });
            c.approach = from_home;
            c.start_s = leave + park;
            fit(&mut c, from_home, inst.from_home_s[a][j])?;
            // Standing at home until the approach (the retreat's last segment), clear too.
            if later(retreat, (leave, c.start_s)).is_some() {
                return None;
            }
        }
    }
    c.dropped_s = c.carry_start_s + carry + inst.drop_s[a];
    c.end_s = c.dropped_s + inst.look_s[a];
    Some(c)
}

/// Most pieces for which [`Sets`] is built (2^n sums per arm and place).
pub const SET_BOUND_MAX_PIECES: usize = 16;

/// Most partitions of the remaining pieces over the arms a node's bound enumerates
/// ([`Sets::bound`]); above it, a node uses the root's.
const SET_BOUND_MAX_PARTITIONS: u64 = 20_000;

/// The conflict-free relaxation by sets of pieces: for each arm, each place it can stand free at
/// (its start, or above a drop spot after some drops) and each set of pieces, the least time the
/// arm alone takes to do them all, waiting for nothing. An arm's place after a cycle is always
/// the drop spot its count of drops gives, so the order within a set changes only which travel
/// and carry each piece gets, and one pass over the sets in order of size gives every least time
/// (`2^n · n` sums per arm and place).
///
/// Waits only delay a cycle (`place`: a cycle starts no earlier than its arm is free, and every
/// phase after that no earlier than the one before it ends), so the least over the ways to share
/// the remaining pieces among the arms of the latest arm's free time plus its set's least time is
/// below every schedule that goes on from a node: the problem with no conflicts at all, solved
/// exactly.
#[derive(Debug, Clone)]
struct Sets {
    /// Per arm, per place ([`Place::index`]), per set of pieces (bits).
    least_s: Vec<Vec<Vec<f64>>>,
    /// The drop spots each arm takes in turn.
    spots: usize,
}

impl Sets {
    fn new(inst: &Instance) -> Option<Self> {
        let (m, n, s) = (inst.arms(), inst.pieces(), inst.spots);
        if n > SET_BOUND_MAX_PIECES {
            return None;
        }
        let full = 1usize << n;
        let places: Vec<Place> = std::iter::once(Place::Start)
            .chain((0..s).map(Place::Spot))
            .collect();
        let least_s = (0..m)
            .map(|a| {
                places
                    .iter()
                    .map(|&place| {
                        // The count of drops before the first of the set (mod spots): none at the
                        // start, else the one after the spot it stands above.
                        let k0 = match place {
                            Place::Start | Place::Home => 0,
                            Place::Spot(p) => (p + 1) % s,
                        };
                        let mut t = vec![f64::INFINITY; full];
                        t[0] = 0.0;
                        for set in 1..full {
                            // The set's last piece `j` is its `i`-th cycle, from where the one
                            // before left the arm.
                            let i = set.count_ones() as usize - 1;
                            let spot = (k0 + i) % s;
                            let from = match i {
                                0 => place,
                                _ => Place::Spot((k0 + i - 1) % s),
                            };
                            let mut best = f64::INFINITY;
                            for j in (0..n).filter(|j| set & (1 << j) != 0) {
                                if !inst.allows(a, j) {
                                    continue;
                                }
                                let cycle = inst.least_travel_s(a, from, j)
                                    + inst.work_s[a][j]
                                    + inst.carry_s[a][spot][j]
                                    + inst.drop_s[a]
                                    + inst.look_s[a];
                                best = best.min(t[set & !(1 << j)] + cycle);
                            }
                            t[set] = best;
                        }
                        t
                    })
                    .collect()
            })
            .collect();
        Some(Self { least_s, spots: s })
    }

    /// The relaxation's least makespan from `state` with pieces `left`, where the ways to share
    /// them are few enough for a node (else None).
    fn bound(&self, state: &State, left: u64) -> Option<f64> {
        let partitions = (state.arms as u64).checked_pow(left.count_ones())?;
        (partitions <= SET_BOUND_MAX_PARTITIONS).then(|| self.least(state, left))
    }

    /// The relaxation's least makespan from `state` with pieces `left`.
    fn least(&self, state: &State, left: u64) -> f64 {
        let table: Vec<&[f64]> =
            (0..state.arms)
                .map(|a| {
                    &self.least_s[a][Place::after(state.count[a], self.spots).index(self.spots)][..]
                })
                .collect();
        let mut best = f64::INFINITY;
        self.share(&table, state.free(), 0, left as usize, 0.0, &mut best);
        best
    }

    fn all(&self, inst: &Instance) -> u64 {
        (1u64 << inst.pieces()) - 1
    }

    /// The least, over the ways to share `left` among arms `a..`, of the latest finish, given the
    /// latest so far `sofar` (the search stops a branch that cannot beat `best`).
    fn share(
        &self,
        table: &[&[f64]],
        free: &[f64],
        a: usize,
        left: usize,
        sofar: f64,
        best: &mut f64,
    ) {
        if sofar >= *best {
            return;
        }
        if a + 1 == table.len() {
            *best = best.min(sofar.max(free[a] + table[a][left]));
            return;
        }
        // Every subset of `left` for arm `a`, the rest for the arms after it.
        let mut sub = left;
        loop {
            let finish = free[a] + table[a][sub];
            if finish < *best {
                self.share(table, free, a + 1, left & !sub, sofar.max(finish), best);
            }
            if sub == 0 {
                break;
            }
            sub = (sub - 1) & left;
        }
    }
}

/// Per-piece least costs, over arms and places, for the bounds.
#[derive(Debug, Clone)]
struct Least {
    /// Least whole cycle of each piece over the arms (travel + work + carry + drop + look).
    cycle_s: Vec<f64>,
    /// Per arm, per piece: its least whole cycle on that arm (∞ if the arm may not take it).
    arm_cycle_s: Vec<Vec<f64>>,
    /// The relaxation by sets (few enough pieces), and its value at the root.
    sets: Option<Sets>,
    root_s: f64,
}

impl Least {
    fn new(inst: &Instance) -> Self {
        let (m, n) = (inst.arms(), inst.pieces());
        let min_of = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::INFINITY, f64::min);
        let travel = |a: usize, j: usize| {
            min_of(
                &mut std::iter::once(Place::Start)
                    .chain((0..inst.spots).map(Place::Spot))
                    .map(|from| inst.least_travel_s(a, from, j)),
            )
        };
        let carry = |a: usize, j: usize| min_of(&mut inst.carry_s[a].iter().map(|r| r[j]));
        // A piece an arm may not take costs that arm an infinite time.
        let arm_cycle_s: Vec<Vec<f64>> = (0..m)
            .map(|a| {
                (0..n)
                    .map(|j| match inst.allows(a, j) {
                        true => {
                            travel(a, j)
                                + inst.work_s[a][j]
                                + carry(a, j)
                                + inst.drop_s[a]
                                + inst.look_s[a]
                        }
                        false => f64::INFINITY,
                    })
                    .collect()
            })
            .collect();
        let cycle_s = (0..n)
            .map(|j| min_of(&mut (0..m).map(|a| arm_cycle_s[a][j])))
            .collect();
        let sets = Sets::new(inst);
        let mut least = Self {
            cycle_s,
            arm_cycle_s,
            sets: None,
            root_s: 0.0,
        };
        if let Some(sets) = sets {
            least.root_s = sets.least(&State::new(inst), sets.all(inst));
            least.sets = Some(sets);
        }
        least
    }
}

/// The lower bound (module docs) of every completion of `state` with pieces `left` (a bit set).
fn bound(inst: &Instance, least: &Least, state: &State, left: u64) -> f64 {
    let free = state.free();
    let arms_free = free.iter().copied().fold(0.0, f64::max);
    if left == 0 {
        return arms_free;
    }
    let pieces = || (0..64).filter(move |j| left & (1 << j) != 0);
    let work: f64 = pieces().map(|j| least.cycle_s[j]).sum();
    let level = water_level(free, work);
    let single = pieces()
        .map(|j| {
            (0..free.len())
                .map(|a| free[a] + least.arm_cycle_s[a][j])
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    let simple = arms_free.max(level).max(single).max(least.root_s);
    // At the root it is `root_s` already.
    match &least.sets {
        Some(sets) if left != sets.all(inst) => match sets.bound(state, left) {
            Some(b) => simple.max(b),
            None => simple,
        },
        _ => simple,
    }
}

/// The level `L` at which `Σ max(0, L − fᵢ)` equals `work` (work poured over arms free at `fᵢ`).
fn water_level(free_s: &[f64], work: f64) -> f64 {
    let mut sorted = [0.0; MAX_ARMS];
    let f = &mut sorted[..free_s.len()];
    f.copy_from_slice(free_s);
    f.sort_by(f64::total_cmp);
    let mut poured = 0.0;
    for k in 0..f.len() {
        // The first k+1 arms are under water up to f[k]; the next step lifts them to f[k+1].
        let width = (k + 1) as f64;
        let next = f.get(k + 1).copied().unwrap_or(f64::INFINITY);
        let room = (next - f[k]) * width;
        if poured + room >= work {
            return f[k] + (work - poured) / width;
        }
        poured += room;
    }
    f64::INFINITY
}

/// The solver's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The sequence of the best schedule found (earlier cycles have the way where they conflict).
    pub sequence: Vec<BowlUse>,
    pub timed: Timed,
    /// For each cycle of the sequence, the earlier ones whose bowl phases conflict with its own, and
    /// what of them it waits for ([`bowl_waits`]).
    pub bowl_waits: Vec<Vec<(usize, Turn)>>,
    /// A lower bound on every schedule's makespan in the model (equal to it when `optimal`).
    pub lower_bound_s: f64,
    /// Whether the search finished within its budget (the schedule is then optimal).
    pub optimal: bool,
    /// Search nodes generated (each bounded once).
    pub nodes: u64,
    /// The root's bound, which uses no conflict: below every schedule of these piece cycles,
    /// whatever the arms' order where they meet.
    pub relaxed_bound_s: f64,
    /// Whether the schedule keeps the conflicts (false: none could be placed, so they were dropped).
    pub conflicts_kept: bool,
}

/// Nodes the solver may generate by default. A count, not a clock, so a seed gives the same
/// schedule on every machine. With two arms and eight pieces the search proved each of 120 layouts
/// optimal within 164,000 nodes (scene seeds 0–39 and 100–139 with the layout's own pieces, and 40
/// trials' perceived ones); the budget leaves room above that. Timing a cycle against the
/// conflicting segments of the cycles before it costs some 3.3–5 µs of CPU per node (two arms,
/// budgets of 100,000 spent: 0.33–0.50 s), so a spent budget takes about 0.7–1.0 s with two arms
/// (`cargo bench --bench schedule`: 8 pieces and 2 arms 0.42 s, proven at 116,000 nodes; 12 pieces
/// and 3 arms 2.3 s, its budget spent, with the local search after it).
pub const DEFAULT_NODE_BUDGET: u64 = 200_000;

/// The shortest stretch of a segment for which [`Pairs::earliest`] takes a run of segments as
/// one interval: the members' intervals overlap when the segment is longer than `2 EPS_S`.
const RUN_MIN_SEGMENT_S: f64 = 1e-5;

/// Two makespans closer than this are equal (1 µs, far below the control period).
const EPS_S: f64 = 1e-6;

/// The schedule of least makespan, or the best within `node_budget` expanded nodes with its bound.
pub fn solve(inst: &Instance, node_budget: u64) -> Result<Solution, String> {
    inst.check()?;
    if inst.arms() > MAX_ARMS {
        return Err(format!(
            "{} arms: at most {MAX_ARMS} can be scheduled",
            inst.arms()
        ));
    }
    let n = inst.pieces();
    if n > 63 {
        return Err(format!("{n} pieces: at most 63 can be scheduled"));
    }
    let least = Least::new(inst);
    let state = State::new(inst);
    let all: u64 = if n == 0 { 0 } else { (1u64 << n) - 1 };
    let root_bound = bound(inst, &least, &state, all);
    let pairs = Pairs::new(inst);
    let mut search = Search {
        inst,
        pairs: &pairs,
        least: &least,
        best: None,
        best_s: f64::INFINITY,
        path: Vec::with_capacity(n),
        nodes: 0,
        budget: node_budget.max(1),
        open_bound_s: f64::INFINITY,
        aborted: false,
        cycles: Vec::with_capacity(n),
    };
    search.dfs(&state, all);
    let nodes = search.nodes;
    let Some(sequence) = search.best.clone() else {
        // The conflicts leave no schedule (or none found soon): schedule without them.
        if !inst.conflicts.is_empty() {
            let relaxed = Instance {
                conflicts: Vec::new(),
                ..inst.clone()
            };
            let mut sol = solve(&relaxed, node_budget)?;
            sol.nodes += nodes;
            sol.conflicts_kept = false;
            return Ok(sol);
        }
        return Err("no schedule found within the node budget".to_owned());
    };
    let optimal = search.open_bound_s == f64::INFINITY;
    let open = root_bound.max(search.open_bound_s);
    let sequence = if !optimal && search.best_s - open > IMPROVE_FROM_GAP * search.best_s {
        iterated(inst, &pairs, sequence, IMPROVE_TIMINGS)
    } else {
        sequence
    };
    let timed = time_with(inst, &pairs, &sequence)
        .ok_or_else(|| "the best schedule cannot be timed again".to_owned())?;
    let lower_bound_s = if optimal {
        timed.makespan_s
    } else {
        root_bound.max(search.open_bound_s.min(timed.makespan_s))
    };
    Ok(Solution {
        bowl_waits: bowl_waits(inst, &timed.cycles),
        sequence,
        lower_bound_s: lower_bound_s.min(timed.makespan_s),
        relaxed_bound_s: root_bound.min(timed.makespan_s),
        timed,
        optimal,
        nodes,
        conflicts_kept: true,
    })
}

/// Sequences the local search after the branch-and-bound may time in all ([`iterated`]; each
/// some 12 cycles placed, 50-100 µs with three arms).
pub const IMPROVE_TIMINGS: usize = 20_000;

/// Sequences one descent of [`improve`] may time.
const IMPROVE_ROUND_TIMINGS: usize = 2_000;

/// The local search runs where the branch-and-bound ends more than this far above its bound
/// ((best − bound) / best). Chosen: two-arm layouts end within 4.1 % (where the local search found
/// no shorter schedule on any of 20 layouts, and would take the solve past its 1 s), three-arm
/// layouts 11-24 % above it.
pub const IMPROVE_FROM_GAP: f64 = 0.05;

/// Local search from `best` (of makespan `best_s`): moves one cycle to another place in the
/// sequence (and possibly to another arm), keeping any move that shortens the makespan, until no
/// move does or `timings` sequences were timed. Returns the best sequence, its makespan and the
/// sequences timed. Deterministic: the moves are tried in a fixed order.
fn improve(
    inst: &Instance,
    pairs: &Pairs,
    mut best: Vec<BowlUse>,
    mut best_s: f64,
    timings: usize,
) -> (Vec<BowlUse>, f64, usize) {
    let n = best.len();
    let mut timed = 0;
    let mut improved = true;
    while improved {
        improved = false;
        'moves: for i in 0..n {
            for to in 0..n {
                for arm in 0..inst.arms() {
                    if (to == i && arm == best[i].arm) || !inst.allows(arm, best[i].piece) {
                        continue;
                    }
                    if timed >= timings {
                        return (best, best_s, timed);
                    }
                    timed += 1;
                    let seq = moved(&best, i, to, arm);
                    if let Some(m) = makespan(inst, pairs, &seq) {
                        if m < best_s - EPS_S {
                            best_s = m;
                            best = seq;
                            improved = true;
                            break 'moves;
                        }
                    }
                }
            }
        }
    }
    (best, best_s, timed)
}

/// `seq` with its cycle at `i` moved to place `to` (in the sequence without it) and to `arm`.
fn moved(seq: &[BowlUse], i: usize, to: usize, arm: usize) -> Vec<BowlUse> {
    let mut seq = seq.to_vec();
    let mut u = seq.remove(i);
    u.arm = arm;
    seq.insert(to, u);
    seq
}

/// The makespan of `seq`, if it can be timed.
fn makespan(inst: &Instance, pairs: &Pairs, seq: &[BowlUse]) -> Option<f64> {
    time_with(inst, pairs, seq).map(|t| t.makespan_s)
}

/// Iterated local search: [`improve`], then from the best so far a few random moves (a seeded
/// generator: the same answer every run) and [`improve`] again, until `timings` sequences were
/// timed in all.
fn iterated(inst: &Instance, pairs: &Pairs, start: Vec<BowlUse>, timings: usize) -> Vec<BowlUse> {
    use rand::{Rng, SeedableRng};
    let (per_round, total) = (IMPROVE_ROUND_TIMINGS, timings);
    let Some(start_s) = makespan(inst, pairs, &start) else {
        return start;
    };
    let (mut best, mut best_s, mut spent) = improve(inst, pairs, start, start_s, per_round);
    let n = best.len();
    if n < 2 {
        return best;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
    while spent < total {
        let mut seq = best.clone();
        let kicks = rng.gen_range(2..=4);
        for _ in 0..kicks {
            let i = rng.gen_range(0..n);
            let to = rng.gen_range(0..n);
            let arm = rng.gen_range(0..inst.arms());
            let arm = if inst.allows(arm, seq[i].piece) {
                arm
            } else {
                seq[i].arm
            };
            seq = moved(&seq, i, to, arm);
        }
        spent += 1;
        let Some(kicked_s) = makespan(inst, pairs, &seq) else {
            continue;
        };
        let (seq, m, used) = improve(inst, pairs, seq, kicked_s, per_round);
        spent += used;
        if m < best_s - EPS_S {
            best_s = m;
            best = seq;
        }
    }
    best
}

struct Search<'a> {
    inst: &'a Instance,
    pairs: &'a Pairs,
    least: &'a Least,
    best: Option<Vec<BowlUse>>,
    best_s: f64,
    path: Vec<BowlUse>,
    nodes: u64,
    budget: u64,
    /// The least bound of the nodes the budget left unexplored (∞ if none).
    open_bound_s: f64,
    /// Four budgets spent without a schedule.
    aborted: bool,
    /// The cycles of `path`.
    cycles: Vec<CycleTimes>,
}

impl Search<'_> {
    fn dfs(&mut self, state: &State, left: u64) {
        if left == 0 {
            let makespan = state.finish(self.inst).into_iter().fold(0.0, f64::max);
            if makespan < self.best_s - EPS_S {
                self.best_s = makespan;
                self.best = Some(self.path.clone());
            }
            return;
        }
        // Children: every (piece, arm), by the end of its drop, then arm, then piece; each one
        // bounded counts as a node.
        let mut children: Vec<(f64, f64, BowlUse, State, CycleTimes)> = Vec::new();
        for j in (0..64).filter(|j| left & (1 << j) != 0) {
            for a in (0..self.inst.arms()).filter(|&a| self.inst.allows(a, j)) {
                let u = BowlUse { arm: a, piece: j };
                let Some(t) = place(self.inst, self.pairs, state, &self.cycles, u) else {
                    continue;
                };
                // The same schedule with the two cycles the other way round is searched instead.
                if let Some(last) = self.cycles.last() {
                    let before = (t.start_s, t.arm) < (last.start_s, last.arm);
                    if last.arm != a && before && commute(self.inst, last, &t) {
                        continue;
                    }
                }
                let mut next = *state;
                next.commit(&t);
                let lb = bound(self.inst, self.least, &next, left & !(1 << j));
                self.nodes += 1;
                children.push((t.dropped_s, lb, u, next, t));
            }
        }
        children.sort_by(|x, y| {
            x.0.total_cmp(&y.0)
                .then(x.2.arm.cmp(&y.2.arm))
                .then(x.2.piece.cmp(&y.2.piece))
        });
        for (_, lb, u, next, t) in children {
            if lb >= self.best_s - EPS_S {
                continue;
            }
            // Out of budget (but go on to a first schedule, up to four budgets: conflicts can
            // leave none).
            if self.nodes >= self.budget {
                if self.best.is_some() {
                    self.open_bound_s = self.open_bound_s.min(lb);
                    continue;
                }
                if self.nodes >= 4 * self.budget {
                    self.aborted = true;
                }
            }
            if self.aborted {
                return;
            }
            self.path.push(u);
            self.cycles.push(t);
            self.dfs(&next, left & !(1 << u.piece));
            self.cycles.pop();
            self.path.pop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};

    /// A random instance: pieces scattered, durations from distances, arms from either side.
    fn instance(seed: u64, m: usize, n: usize) -> Instance {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let s = 2;
        let mut r = |lo: f64, hi: f64| rng.gen_range(lo..hi);
        let ready_s = (0..m).map(|_| r(0.0, 0.3)).collect();
        let from_start_s = (0..m)
            .map(|_| (0..n).map(|_| r(0.3, 1.5)).collect())
            .collect();
        let from_spot_s = (0..m)
            .map(|_| {
                (0..s)
                    .map(|_| (0..n).map(|_| r(0.3, 1.5)).collect())
                    .collect()
            })
            .collect();
        let work_s = (0..m)
            .map(|_| (0..n).map(|_| r(0.8, 1.2)).collect())
            .collect();
        let carry_s = (0..m)
            .map(|_| {
                (0..s)
                    .map(|_| (0..n).map(|_| r(0.3, 1.5)).collect())
                    .collect()
            })
            .collect();
        let drop_s = (0..m).map(|_| r(0.2, 0.4)).collect();
        let look_s = (0..m).map(|_| r(0.0, 0.05)).collect();
        let park_s = (0..m)
            .map(|_| (0..s).map(|_| r(0.2, 0.8)).collect())
            .collect();
        Instance {
            spots: s,
            ready_s,
            from_start_s,
            from_spot_s,
            work_s,
            carry_s,
            drop_s,
            look_s,
            park_s,
            from_home_s: Vec::new(),
            allowed: Vec::new(),
            conflicts: Vec::new(),
            segments: Vec::new(),
            segment_conflicts: Vec::new(),
        }
    }

    /// The makespan of a schedule without conflicts given as each arm's order and an interleaving,
    /// timed here from the cycle's definition (independently of the search's `place`).
    fn makespan_by_hand(inst: &Instance, order: &[Vec<usize>], interleave: &[usize]) -> f64 {
        let m = inst.arms();
        let mut free: Vec<f64> = inst.ready_s.clone();
        let mut k = vec![0usize; m];
        let mut took = vec![f64::NEG_INFINITY; m];
        for &a in interleave {
            let j = order[a][k[a]];
            took[a] = free[a];
            let travel = if k[a] == 0 {
                inst.from_start_s[a][j]
            } else {
                inst.from_spot_s[a][(k[a] - 1) % inst.spots][j]
            };
            // Nothing shared: the carry follows the lift at once.
            let ready = free[a] + travel + inst.work_s[a][j];
            free[a] =
                ready + inst.carry_s[a][k[a] % inst.spots][j] + inst.drop_s[a] + inst.look_s[a];
            k[a] += 1;
        }
        (0..m)
            .map(|a| {
                let later = (0..m).any(|b| b != a && took[b] > free[a] + 1e-6);
                if k[a] == 0 {
                    inst.ready_s[a]
                } else if later {
                    free[a] + inst.park_s[a][(k[a] - 1) % inst.spots]
                } else {
                    free[a]
                }
            })
            .fold(0.0, f64::max)
    }

    fn permutations(items: &[usize]) -> Vec<Vec<usize>> {
        if items.is_empty() {
            return vec![Vec::new()];
        }
        let mut out = Vec::new();
        for i in 0..items.len() {
            let mut rest = items.to_vec();
            let x = rest.remove(i);
            for mut p in permutations(&rest) {
                p.insert(0, x);
                out.push(p);
            }
        }
        out
    }

    /// Every interleaving of arm uses with `counts[a]` uses of arm `a`.
    fn interleavings(counts: &mut [usize], prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if counts.iter().all(|&c| c == 0) {
            out.push(prefix.clone());
            return;
        }
        for a in 0..counts.len() {
            if counts[a] > 0 {
                counts[a] -= 1;
                prefix.push(a);
                interleavings(counts, prefix, out);
                prefix.pop();
                counts[a] += 1;
            }
        }
    }

    /// The least makespan over every assignment, every order of each arm and every bowl
    /// interleaving.
    fn exhaustive(inst: &Instance) -> f64 {
        let (m, n) = (inst.arms(), inst.pieces());
        let mut best = f64::INFINITY;
        'assignments: for code in 0..m.pow(n as u32) {
            let mut groups = vec![Vec::new(); m];
            let mut c = code;
            for j in 0..n {
                if !inst.allows(c % m, j) {
                    continue 'assignments;
                }
                groups[c % m].push(j);
                c /= m;
            }
            let perms: Vec<Vec<Vec<usize>>> = groups.iter().map(|g| permutations(g)).collect();
            let mut counts: Vec<usize> = groups.iter().map(Vec::len).collect();
            let mut inter = Vec::new();
            interleavings(&mut counts, &mut Vec::new(), &mut inter);
            let combos: usize = perms.iter().map(Vec::len).product();
            for mut code2 in 0..combos {
                let order: Vec<Vec<usize>> = (0..m)
                    .map(|a| {
                        let i = code2 % perms[a].len();
                        code2 /= perms[a].len();
                        perms[a][i].clone()
                    })
                    .collect();
                for il in &inter {
                    if inst.conflicts.is_empty() {
                        best = best.min(makespan_by_hand(inst, &order, il));
                        continue;
                    }
                    let mut k = vec![0usize; m];
                    let sequence: Vec<BowlUse> = il
                        .iter()
                        .map(|&a| {
                            k[a] += 1;
                            BowlUse {
                                arm: a,
                                piece: order[a][k[a] - 1],
                            }
                        })
                        .collect();
                    if let Some(timed) = time_sequence(inst, &sequence) {
                        assert!(keeps_apart(inst, &timed), "{sequence:?}");
                        best = best.min(timed.makespan_s);
                    }
                }
            }
        }
        best
    }

    /// Random conflicts between phases of different arms: each pair with probability `p`.
    fn with_conflicts(mut inst: Instance, seed: u64, p: f64) -> Instance {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let per_arm = inst.phase_count() / inst.arms();
        inst.conflicts = inst.no_conflicts();
        for x in 0..inst.phase_count() {
            for y in x + 1..inst.phase_count() {
                if x / per_arm != y / per_arm && rng.gen_bool(p) {
                    inst.set_conflict(x, y);
                }
            }
        }
        inst
    }

    #[test]
    fn the_solver_equals_an_exhaustive_search_on_small_instances() {
        for seed in 0..12 {
            let (m, n) = if seed % 3 == 2 { (3, 4) } else { (2, 5) };
            let mut inst = instance(seed, m, n);
            if seed % 4 == 0 {
                // Some phases two arms may not run at once.
                inst = with_conflicts(inst, seed, 0.15);
            }
            if seed % 2 == 1 {
                // Some pieces only some arms may take.
                inst.allowed = (0..m)
                    .map(|a| {
                        (0..n)
                            .map(|j| (a + j + seed as usize) % 3 != 0 || a == j % m)
                            .collect()
                    })
                    .collect();
            }
            let sol = solve(&inst, u64::MAX).unwrap();
            let brute = exhaustive(&inst);
            assert!(sol.optimal, "seed {seed}");
            assert!(
                (sol.timed.makespan_s - brute).abs() < 1e-9,
                "seed {seed}: solver {} exhaustive {brute}",
                sol.timed.makespan_s
            );
            assert!((sol.lower_bound_s - brute).abs() < 1e-9);
            // The returned schedule is timed as the exhaustive search times it.
            let mut order = vec![Vec::new(); m];
            let il: Vec<usize> = sol.sequence.iter().map(|u| u.arm).collect();
            for u in &sol.sequence {
                order[u.arm].push(u.piece);
            }
            if inst.conflicts.is_empty() {
                assert!((makespan_by_hand(&inst, &order, &il) - brute).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn the_local_search_mends_a_poor_schedule_and_never_lengthens_one() {
        for seed in 0..8 {
            let inst = with_conflicts(instance(seed, 3, 6), seed, 0.1);
            let pairs = Pairs::new(&inst);
            // A poor start: every piece on arm 0.
            let poor: Vec<BowlUse> = (0..6).map(|piece| BowlUse { arm: 0, piece }).collect();
            let before = time_with(&inst, &pairs, &poor).unwrap().makespan_s;
            let (mended, _, _) = improve(&inst, &pairs, poor, before, IMPROVE_TIMINGS);
            let after = time_with(&inst, &pairs, &mended).unwrap().makespan_s;
            assert!(after < before - 1e-9, "seed {seed}: {after} from {before}");
            let mut pieces: Vec<usize> = mended.iter().map(|u| u.piece).collect();
            pieces.sort_unstable();
            assert_eq!(pieces, (0..6).collect::<Vec<_>>());
            let exact = solve(&inst, u64::MAX).unwrap();
            assert!(after >= exact.timed.makespan_s - 1e-9);
            // From the optimum it finds nothing shorter, and keeps it.
            let (kept, _, _) = improve(
                &inst,
                &pairs,
                exact.sequence.clone(),
                exact.timed.makespan_s,
                IMPROVE_TIMINGS,
            );
            assert_eq!(kept, exact.sequence);
        }
    }

    #[test]
    fn a_small_budget_still_gives_a_schedule_and_a_valid_bound() {
        let inst = instance(7, 3, 6);
        let exact = solve(&inst, u64::MAX).unwrap();
        let cut = solve(&inst, 50).unwrap();
        assert!(!cut.optimal);
        assert!(cut.timed.makespan_s >= exact.timed.makespan_s - 1e-9);
        assert!(cut.lower_bound_s <= exact.timed.makespan_s + 1e-9);
        assert!(cut.lower_bound_s <= cut.timed.makespan_s);
        assert_eq!(cut.sequence.len(), 6);
        // Deterministic: the same budget gives the same answer.
        assert_eq!(solve(&inst, 50).unwrap(), cut);
    }

    #[test]
    fn the_water_level_pours_work_over_the_lowest_arms_first() {
        assert!((water_level(&[0.0, 0.0], 4.0) - 2.0).abs() < 1e-12);
        assert!((water_level(&[0.0, 3.0], 2.0) - 2.0).abs() < 1e-12);
        assert!((water_level(&[0.0, 1.0], 3.0) - 2.0).abs() < 1e-12);
        assert!((water_level(&[1.0, 1.0, 4.0], 0.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_tables_are_refused_with_the_field_named() {
        let mut inst = instance(1, 2, 3);
        inst.work_s[1].pop();
        assert!(solve(&inst, 10).unwrap_err().contains("work_s"));
        let mut inst = instance(1, 2, 3);
        inst.drop_s[0] = f64::NAN;
        assert!(solve(&inst, 10).unwrap_err().contains("drop_s"));
    }

    /// `value` within 10 µs of `want` (times placed by hand).
    #[track_caller]
    fn assert_near(value: f64, want: f64) {
        assert!((value - want).abs() < 1e-5, "{value}, not {want}");
    }

    /// Two arms, one piece each, everything 1 s unless set: a two-arm instance to place by hand.
    fn two_pieces() -> Instance {
        pieces_of_one_second(2)
    }

    /// Two arms and `n` pieces, every motion 1 s, the drop 0.5 s, no look, parking 1 s.
    fn pieces_of_one_second(n: usize) -> Instance {
        let one = || vec![vec![1.0; n]; 2];
        Instance {
            spots: 2,
            ready_s: vec![0.0, 0.0],
            from_start_s: one(),
            from_spot_s: vec![one(), one()],
            work_s: one(),
            carry_s: vec![one(), one()],
            drop_s: vec![0.5, 0.5],
            look_s: vec![0.0, 0.0],
            park_s: vec![vec![1.0, 1.0]; 2],
            from_home_s: Vec::new(),
            allowed: Vec::new(),
            conflicts: Vec::new(),
            segments: Vec::new(),
            segment_conflicts: Vec::new(),
        }
    }

    #[test]
    fn arms_use_the_bowl_at_once_unless_their_bowl_phases_conflict() {
        let mut inst = two_pieces();
        let seq = [BowlUse { arm: 0, piece: 0 }, BowlUse { arm: 1, piece: 1 }];
        // No conflict: both carry at 2 s and drop together.
        let t = time_sequence(&inst, &seq).unwrap();
        assert_near(t.cycles[1].carry_start_s, 2.0);
        // Both took their pieces at 0 s: neither goes home when it is done.
        assert!((t.makespan_s - 3.5).abs() < 1e-12);
        // Their carries to the bowl meet: the second waits above its piece for the first's look.
        let bowl = |arm, piece| {
            inst.phase(Phase::Bowl {
                arm,
                spot: 0,
                piece,
            })
        };
        let (b0, b1) = (bowl(0, 0), bowl(1, 1));
        inst.set_conflict(b0, b1);
        let t = time_sequence(&inst, &seq).unwrap();
        assert_near(t.cycles[1].start_s, 0.0);
        assert_near(t.cycles[1].carry_start_s, 3.5);
        assert_eq!(
            bowl_waits(&inst, &t.cycles),
            vec![vec![], vec![(0, Turn::Dropped)]]
        );
        assert!(keeps_apart(&inst, &t));
        // The second arm (free at 1.5 s) would work at its piece where the first carries (2-3.5 s):
        // it waits at its start until the first's bowl phase is over, then works.
        let mut inst = two_pieces();
        inst.ready_s[1] = 1.5;
        let w1 = inst.phase(Phase::Work { arm: 1, piece: 1 });
        let b0 = inst.phase(Phase::Bowl {
            arm: 0,
            spot: 0,
            piece: 0,
        });
        inst.set_conflict(b0, w1);
        let t = time_sequence(&inst, &seq).unwrap();
        assert_near(t.cycles[1].arrived_s, 3.5);
        assert!(keeps_apart(&inst, &t));
        assert!(bowl_waits(&inst, &t.cycles)[1].is_empty());
    }

    #[test]
    fn an_arm_goes_home_only_while_another_still_has_a_piece_to_take() {
        let inst = Instance {
            ready_s: vec![0.0, 0.5],
            ..pieces_of_one_second(3)
        };
        // Arm 0 ends at 3.5 s; arm 1 takes its second piece at 4 s, after that: arm 0 goes home
        // (1 s), arm 1 ends at 7.5 s and stays.
        let seq = [
            BowlUse { arm: 0, piece: 0 },
            BowlUse { arm: 1, piece: 1 },
            BowlUse { arm: 1, piece: 2 },
        ];
        let t = time_sequence(&inst, &seq).unwrap();
        assert_eq!(t.finish_s, vec![4.5, 7.5]);
        // Arm 0 takes the third piece instead, at 3.5 s, before arm 1 ends (4 s): nothing is left
        // to take when either ends, so neither goes home.
        let seq = [seq[0], seq[1], BowlUse { arm: 0, piece: 2 }];
        let t = time_sequence(&inst, &seq).unwrap();
        assert_eq!(t.finish_s, vec![7.0, 4.0]);
        assert!((t.makespan_s - 7.0).abs() < 1e-12);
    }

    #[test]
    fn an_approach_that_would_meet_an_earlier_carry_waits_at_the_spot() {
        // Three pieces: arm 1 takes piece 1 (slow from its start: carries 4 s to 5.5 s), arm 0
        // takes piece 0 (ends at 3.5 s at spot 0), then piece 2 from spot 0.
        let mut inst = Instance {
            from_start_s: vec![vec![1.0; 3], vec![3.0; 3]],
            ..pieces_of_one_second(3)
        };
        let seq = [
            BowlUse { arm: 1, piece: 1 },
            BowlUse { arm: 0, piece: 0 },
            BowlUse { arm: 0, piece: 2 },
        ];
        let b1 = inst.phase(Phase::Bowl {
            arm: 1,
            spot: 0,
            piece: 1,
        });
        let a0 = inst.phase(Phase::Approach {
            arm: 0,
            from: Place::Spot(0),
            piece: 2,
        });
        inst.set_conflict(a0, b1);
        // The approach to piece 2 would meet arm 1's carry: arm 0 holds at spot 0 until 5.5 s.
        let t = time_sequence(&inst, &seq).unwrap();
        assert_near(t.cycles[2].free_s, 3.5);
        assert_near(t.cycles[2].start_s, 5.5);
        assert!(keeps_apart(&inst, &t));
        // Where holding at spot 0 would meet the earlier carry too, the arm waits at home instead
        // (the way there and back clear): it leaves at once, 1 s home, 1 s back to piece 2.
        let hold = inst.phase(Phase::Hold { arm: 0, spot: 0 });
        inst.set_conflict(hold, b1);
        assert!(time_sequence(&inst, &seq).is_none(), "no way from home");
        inst.from_home_s = vec![vec![1.0; 3]; 2];
        let home = time_sequence(&inst, &seq).unwrap();
        assert_eq!(home.cycles[2].retreat_s, Some(3.5));
        assert_near(home.cycles[2].start_s, 4.5);
        assert!(keeps_apart(&inst, &home));
        // Unless the way home meets the carry as well: then the cycle cannot follow it.
        let retreat = inst.phase(Phase::Retreat { arm: 0, spot: 0 });
        inst.set_conflict(retreat, b1);
        assert!(time_sequence(&inst, &seq).is_none());
        inst.from_home_s.clear();
        // The other order gives arm 0 the way: arm 1 waits instead.
        let other = [seq[1], seq[2], seq[0]];
        let t = time_sequence(&inst, &other).unwrap();
        assert!(keeps_apart(&inst, &t));
        assert!(t.cycles[2].carry_start_s >= t.cycles[1].arrived_s - 1e-5);
    }

    /// Random segments for every phase of `inst` (each a few, in time order, touching, now and
    /// then overlapping, some far shorter than [`RUN_MIN_SEGMENT_S`]; some phases none) and
    /// random conflicts between segments of different arms, with probability `p`.
    fn with_segments(mut inst: Instance, seed: u64, p: f64) -> Instance {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5e9);
        let per_arm = inst.phase_count() / inst.arms();
        let mut arm_of = Vec::new();
        inst.segments = (0..inst.phase_count())
            .map(|x| {
                let mut t = 0.0;
                (0..rng.gen_range(0..6usize))
                    .map(|_| {
                        let len = [1e-6, 0.05, 0.1, 0.3][rng.gen_range(0..4usize)];
                        let from_s = if rng.gen_bool(0.2) { t * 0.9 } else { t };
                        t = from_s + len;
                        arm_of.push(x / per_arm);
                        Segment {
                            id: arm_of.len() - 1,
                            from_s,
                            to_s: t,
                        }
                    })
                    .collect()
            })
            .collect();
        let total = arm_of.len();
        inst.segment_conflicts = vec![vec![0u64; total.div_ceil(64)]; total];
        for a in 0..total {
            for b in a + 1..total {
                if arm_of[a] != arm_of[b] && rng.gen_bool(p) {
                    inst.segment_conflicts[a][b / 64] |= 1 << (b % 64);
                    inst.segment_conflicts[b][a / 64] |= 1 << (a % 64);
                }
            }
        }
        inst
    }

    /// [`Pairs::clash`] as a scan of every conflicting pair of segments, no run skipped.
    fn clash_by_scan(
        pairs: &Pairs,
        x: usize,
        xs: (f64, f64),
        y: usize,
        ys: (f64, f64),
    ) -> Option<(f64, f64)> {
        let entries = pairs.of(x, y);
        if entries.is_empty() || xs.1 <= xs.0 || ys.1 <= ys.0 || !overlap(xs, ys) {
            return None;
        }
        if pairs.whole[x * pairs.phases + y] {
            return Some((0.0, ys.1));
        }
        let mut worst: Option<(f64, f64)> = None;
        for &[a_from, a_to, b_from, b_to] in entries {
            let sa = (xs.0 + a_from, (xs.0 + a_to).min(xs.1));
            let sb = (ys.0 + b_from, (ys.0 + b_to).min(ys.1));
            if sa.1 > sa.0 && sb.1 > sb.0 && overlap(sa, sb) {
                let push = sb.1 - a_from;
                if worst.is_none_or(|(f, e)| push > e - f) {
                    worst = Some((a_from, sb.1));
                }
            }
        }
        worst
    }

    #[test]
    fn a_clash_found_run_by_run_is_the_one_a_scan_of_every_pair_finds() {
        let mut met = 0;
        for seed in 0..40 {
            let inst = with_segments(with_conflicts(instance(seed, 2, 3), seed, 0.5), seed, 0.4);
            let pairs = Pairs::new(&inst);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let per_arm = inst.phase_count() / inst.arms();
            for _ in 0..400 {
                let x = rng.gen_range(0..inst.phase_count());
                let y = rng.gen_range(0..inst.phase_count());
                if x / per_arm == y / per_arm {
                    continue;
                }
                let mut span = || {
                    let from = rng.gen_range(0.0..1.5);
                    (from, from + rng.gen_range(0.0..1.5))
                };
                let (xs, ys) = (span(), span());
                let found = pairs.clash(x, xs, y, ys);
                assert_eq!(found, clash_by_scan(&pairs, x, xs, y, ys), "seed {seed}");
                met += usize::from(found.is_some() && !pairs.whole[x * pairs.phases + y]);
            }
        }
        // The segment-by-segment cases, not only whole phases, were met.
        assert!(met > 100, "{met}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        /// The passes find the start a sweep of the intervals in order of their start finds: the
        /// least from `t0` on that no interval holds. Ends on a coarse grid, so that many meet.
        #[test]
        fn the_least_clear_start_is_the_one_a_sorted_sweep_finds(
            t0 in 0u32..8,
            ends in proptest::collection::vec((0u32..16, 0u32..16), 0..24),
        ) {
            let t0 = f64::from(t0) * 0.25;
            let mut forbidden: Vec<(f64, f64)> = ends
                .iter()
                .map(|&(lo, hi)| (f64::from(lo) * 0.25, f64::from(hi) * 0.25))
                .collect();
            let mut sorted = forbidden.clone();
            sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut swept = t0;
            for &(lo, hi) in &sorted {
                if lo < swept && hi > swept {
                    swept = hi;
                }
            }
            let t = least_clear_start(t0, &mut forbidden);
            prop_assert_eq!(t, swept);
            prop_assert!(sorted.iter().all(|&(lo, hi)| !(lo < t && hi > t)));
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The root bound and every node's bound on the way are never above a schedule's makespan:
        /// random instances (with random conflicts half the time), random schedules.
        #[test]
        fn the_bound_is_never_above_any_schedule(
            seed in 0u64..10_000,
            m in 1usize..4,
            n in 1usize..9,
            picks in proptest::collection::vec((0usize..64, 0usize..8), 8),
            conflicting in proptest::bool::ANY,
        ) {
            let mut inst = instance(seed, m, n);
            if conflicting {
                inst = with_conflicts(inst, seed, 0.1);
            }
            let least = Least::new(&inst);
            // A random schedule: the k-th cycle takes a remaining piece and an arm from `picks`.
            let mut left: Vec<usize> = (0..n).collect();
            let mut sequence = Vec::new();
            for (p, a) in picks.iter().take(n) {
                let j = left.remove(p % left.len());
                sequence.push(BowlUse { arm: a % m, piece: j });
            }
            let sol = solve(&inst, 200).unwrap();
            prop_assert!(sol.lower_bound_s <= sol.timed.makespan_s + 1e-9);
            prop_assert!(sol.relaxed_bound_s <= sol.timed.makespan_s + 1e-9);
            let Some(timed) = time_sequence(&inst, &sequence) else {
                return Ok(());
            };
            prop_assert!(keeps_apart(&inst, &timed));
            let mut state = State::new(&inst);
            let mut rest: u64 = (1u64 << n) - 1;
            prop_assert!(bound(&inst, &least, &state, rest) <= timed.makespan_s + 1e-9);
            for c in &timed.cycles {
                state.commit(c);
                rest &= !(1 << c.piece);
                prop_assert!(bound(&inst, &least, &state, rest) <= timed.makespan_s + 1e-9);
            }
            if sol.conflicts_kept {
                prop_assert!(sol.lower_bound_s <= timed.makespan_s + 1e-9);
            }
            prop_assert!(sol.relaxed_bound_s <= timed.makespan_s + 1e-9);
        }
    }
}
