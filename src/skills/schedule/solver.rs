//! Exact branch-and-bound for the debridement schedule: which arm takes which piece, in which order,
//! and in which order the arms use the bowl, minimising the makespan.
//!
//! # The problem
//! Parallel machines (the arms) with a single server (the bowl; P‖S1‖Cmax, Hall, Potts &
//! Sriskandarajah 2000), unrelated machines (each arm has its own durations) and sequence-dependent
//! set-up (the travel to a piece starts where the arm's previous drop left it). One piece cycle of
//! arm `a` on piece `j`, as its `k`-th piece (`k` from 0):
//!
//! ```text
//! travel (from its start, or from drop spot (k−1) mod S) → work (descend, grasp, lift)
//!   → [wait for the bowl] → carry (to drop spot k mod S) → drop (jaw open) → look
//! ```
//!
//! The bowl is used in the order of the bowl sequence, one carry at a time: the next arm in the
//! sequence starts its carry when the previous one has arrived over the bowl (by then that one's
//! drop is under way, and the next arrives a carry later). That is the rule the executive follows
//! (`bowl_turn`), so the model is the plan's, not an idealisation. Arms also keep out of each
//! other's way: a cycle may not be on its way to or from its piece while another arm stands where
//! that way passes ([`crossing`]; the motion gate would block it).
//!
//! # The search
//! A schedule is the bowl sequence with each use tagged by its arm: each arm's order is its
//! subsequence, and the times follow by starting everything as early as the order allows (for a
//! fixed order that is optimal: the makespan is regular). The search appends one (piece, arm) use
//! at a time, depth first, children tried in order of their drop's end (the first dive is the
//! greedy list schedule), and prunes a node whose lower bound reaches the best makespan found.
//!
//! # The bound
//! At a node with arm `a` free at `fₐ`, the bowl free at `b` and pieces `R` left, each piece costs
//! at least `cⱼ = minₐ` (its shortest cycle on arm `a` over every place it can start from), and
//! uses the bowl at least `sⱼ = minₐ carry`. Then the makespan is at least
//! - every arm's `fₐ`;
//! - the water level `L` with `Σₐ max(0, L − fₐ) = Σ_{j∈R} cⱼ` (the pieces' least work poured over
//!   the arms, split at will: the anchors' load bound, with release times);
//! - `b' + Σ_{j∈R} sⱼ + minₐ lookₐ`, `b'` the earliest any remaining piece can reach the bowl
//!   (the server bound).
//!
//! The last arm to finish does not park; the others go home (`park`) after their last look: a
//! finished schedule's makespan counts it, the bounds do not (they stay below).
//!
//! # Determinism
//! The search stops after a node budget, not a timer: the same instance gives the same schedule
//! and bound on any machine. When the budget ends the search, the bound is the least bound of the
//! nodes left unexplored (and at most the best makespan): the gap to the optimum is known.

/// The durations (s) the solver schedules, all predicted by [`super::model`].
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
    /// Per arm, per spot: from above drop spot `p` home (an arm that finishes before the last).
    pub park_s: Vec<Vec<f64>>,
    /// Per arm, per piece: whether the arm may take the piece (empty: every arm every piece).
    pub allowed: Vec<Vec<bool>>,
    /// Per arm `a`, piece `j`, other arm `b`: the pieces `j'` (bits) where `b` standing blocks
    /// `a`'s way to `j` or back (empty: none). A schedule may not have `a` on its way to or from
    /// `j` while `b` is at `j'` (from the start of its approach to the start of its carry).
    pub conflicts: Vec<Vec<Vec<u64>>>,
}

impl Instance {
    pub fn arms(&self) -> usize {
        self.ready_s.len()
    }

    pub fn pieces(&self) -> usize {
        self.work_s.first().map_or(0, Vec::len)
    }

    /// The pieces where arm `b` standing blocks arm `a`'s way to or from piece `j`.
    fn conflicts_with(&self, a: usize, j: usize, b: usize) -> u64 {
        self.conflicts
            .get(a)
            .and_then(|r| r.get(j))
            .and_then(|r| r.get(b))
            .copied()
            .unwrap_or(0)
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
        Ok(())
    }
}

/// One use of the bowl: arm `arm` drops piece `piece`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BowlUse {
    pub arm: usize,
    pub piece: usize,
}

/// The predicted times (s, from the schedule's time 0) of one piece cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleTimes {
    pub arm: usize,
    pub piece: usize,
    /// When the arm starts moving to the piece.
    pub start_s: f64,
    /// When it is above the piece.
    pub arrived_s: f64,
    /// When it is back above the piece with it, ready for the bowl.
    pub lifted_s: f64,
    /// When its carry to the bowl starts (it may wait for the bowl after the lift).
    pub carry_start_s: f64,
    /// When its jaw has opened over the bowl (the bowl is then free).
    pub dropped_s: f64,
    /// When its look after the drop ends.
    pub end_s: f64,
}

/// A timed schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    pub cycles: Vec<CycleTimes>,
    /// When each arm finishes (parked, unless it is the last).
    pub finish_s: Vec<f64>,
    pub makespan_s: f64,
}

/// Whether two cycles of different arms cross: one is on its way to or from its piece (approach,
/// carry) while the other stands where that way passes (from the start of its approach to the
/// start of its carry).
pub fn crossing(inst: &Instance, x: &CycleTimes, y: &CycleTimes) -> bool {
    if x.arm == y.arm {
        return false;
    }
    let overlap = |a: (f64, f64), b: (f64, f64)| a.0 < b.1 - EPS_S && b.0 < a.1 - EPS_S;
    let blocks = |p: &CycleTimes, q: &CycleTimes| {
        inst.conflicts_with(p.arm, p.piece, q.arm) & (1 << q.piece) != 0 && {
            let standing = (q.start_s, q.carry_start_s);
            overlap((p.start_s, p.arrived_s), standing)
                || overlap((p.carry_start_s, p.dropped_s), standing)
        }
    };
    blocks(x, y) || blocks(y, x)
}

/// Whether no two cycles of a timed schedule cross ([`crossing`]).
pub fn keeps_apart(inst: &Instance, timed: &Timed) -> bool {
    let c = &timed.cycles;
    (0..c.len()).all(|i| (i + 1..c.len()).all(|k| !crossing(inst, &c[i], &c[k])))
}

/// Times a bowl sequence: everything as early as its order allows.
pub fn time_sequence(inst: &Instance, sequence: &[BowlUse]) -> Timed {
    let m = inst.arms();
    let mut state = State::new(inst);
    let mut cycles = Vec::with_capacity(sequence.len());
    for u in sequence {
        cycles.push(state.append(inst, *u));
    }
    let finish_s = state.finish(inst);
    let makespan_s = finish_s.iter().copied().fold(0.0, f64::max);
    debug_assert_eq!(finish_s.len(), m);
    Timed {
        cycles,
        finish_s,
        makespan_s,
    }
}

/// The most arms a schedule can have (PSM1 … PSM9).
pub const MAX_ARMS: usize = 9;

/// The search's state after some bowl uses (fixed-size, so a child costs no allocation).
#[derive(Debug, Clone, Copy)]
struct State {
    arms: usize,
    free_s: [f64; MAX_ARMS],
    count: [usize; MAX_ARMS],
    bowl_free_s: f64,
}

impl State {
    fn new(inst: &Instance) -> Self {
        let mut free_s = [0.0; MAX_ARMS];
        free_s[..inst.arms()].copy_from_slice(&inst.ready_s);
        Self {
            arms: inst.arms(),
            free_s,
            count: [0; MAX_ARMS],
            bowl_free_s: 0.0,
        }
    }

    fn free(&self) -> &[f64] {
        &self.free_s[..self.arms]
    }

    fn travel(&self, inst: &Instance, a: usize, j: usize) -> f64 {
        match self.count[a] {
            0 => inst.from_start_s[a][j],
            k => inst.from_spot_s[a][(k - 1) % inst.spots][j],
        }
    }

    fn append(&mut self, inst: &Instance, u: BowlUse) -> CycleTimes {
        let (a, j) = (u.arm, u.piece);
        let start_s = self.free_s[a];
        let arrived_s = start_s + self.travel(inst, a, j);
        let lifted_s = arrived_s + inst.work_s[a][j];
        let carry_start_s = lifted_s.max(self.bowl_free_s);
        let spot = self.count[a] % inst.spots;
        let dropped_s = carry_start_s + inst.carry_s[a][spot][j] + inst.drop_s[a];
        let end_s = dropped_s + inst.look_s[a];
        // The next carry may start once this one has arrived (`bowl_turn`).
        self.bowl_free_s = carry_start_s + inst.carry_s[a][spot][j];
        self.free_s[a] = end_s;
        self.count[a] += 1;
        CycleTimes {
            arm: a,
            piece: j,
            start_s,
            arrived_s,
            lifted_s,
            carry_start_s,
            dropped_s,
            end_s,
        }
    }

    /// Each arm's finish: the last to end stays, the others park (an arm with no piece is home).
    fn finish(&self, inst: &Instance) -> Vec<f64> {
        let last = (0..inst.arms())
            .filter(|&a| self.count[a] > 0)
            .max_by(|&a, &b| self.free_s[a].total_cmp(&self.free_s[b]).then(b.cmp(&a)));
        (0..inst.arms())
            .map(|a| match self.count[a] {
                0 => inst.ready_s[a],
                k if Some(a) != last => self.free_s[a] + inst.park_s[a][(k - 1) % inst.spots],
                _ => self.free_s[a],
            })
            .collect()
    }
}

/// Per-piece least costs, over arms and places, for the bounds.
#[derive(Debug, Clone)]
struct Least {
    /// Least whole cycle of each piece (travel + work + carry + drop + look).
    cycle_s: Vec<f64>,
    /// Least bowl use of each piece (its carry).
    bowl_s: Vec<f64>,
    /// Per arm, per piece: least travel + work (to reach the bowl's queue).
    reach_s: Vec<Vec<f64>>,
    /// Least drop and look (after the last carry).
    look_s: f64,
}

impl Least {
    fn new(inst: &Instance) -> Self {
        let (m, n) = (inst.arms(), inst.pieces());
        let min_of = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::INFINITY, f64::min);
        let travel = |a: usize, j: usize| {
            min_of(
                &mut std::iter::once(inst.from_start_s[a][j])
                    .chain(inst.from_spot_s[a].iter().map(|r| r[j])),
            )
        };
        let carry = |a: usize, j: usize| min_of(&mut inst.carry_s[a].iter().map(|r| r[j]));
        // A piece an arm may not take costs that arm an infinite time.
        let reach_s: Vec<Vec<f64>> = (0..m)
            .map(|a| {
                (0..n)
                    .map(|j| match inst.allows(a, j) {
                        true => travel(a, j) + inst.work_s[a][j],
                        false => f64::INFINITY,
                    })
                    .collect()
            })
            .collect();
        let cycle_s = (0..n)
            .map(|j| {
                min_of(
                    &mut (0..m)
                        .map(|a| reach_s[a][j] + carry(a, j) + inst.drop_s[a] + inst.look_s[a]),
                )
            })
            .collect();
        let bowl_s = (0..n)
            .map(|j| min_of(&mut (0..m).filter(|&a| inst.allows(a, j)).map(|a| carry(a, j))))
            .collect();
        Self {
            cycle_s,
            bowl_s,
            reach_s,
            look_s: min_of(&mut (0..m).map(|a| inst.drop_s[a] + inst.look_s[a])),
        }
    }
}

/// The lower bound (module docs) of every completion of `state` with pieces `left` (a bit set).
fn bound(least: &Least, state: &State, left: u64) -> f64 {
    let free = state.free();
    let arms_free = free.iter().copied().fold(0.0, f64::max);
    if left == 0 {
        return arms_free;
    }
    let pieces = || (0..64).filter(move |j| left & (1 << j) != 0);
    let work: f64 = pieces().map(|j| least.cycle_s[j]).sum();
    let level = water_level(free, work);
    let earliest = pieces()
        .flat_map(|j| (0..free.len()).map(move |a| free[a] + least.reach_s[a][j]))
        .fold(f64::INFINITY, f64::min);
    let server = earliest.max(state.bowl_free_s)
        + pieces().map(|j| least.bowl_s[j]).sum::<f64>()
        + least.look_s;
    arms_free.max(level).max(server)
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
    /// The bowl sequence of the best schedule found.
    pub sequence: Vec<BowlUse>,
    pub timed: Timed,
    /// A lower bound on every schedule's makespan (equal to it when `optimal`).
    pub lower_bound_s: f64,
    /// Whether the search finished within its budget (the schedule is then optimal).
    pub optimal: bool,
    /// Search nodes generated (each bounded once).
    pub nodes: u64,
    /// The root's bound, which ignores the crossing conflicts: below every schedule of the model, with
    /// or without them (it keeps the one-carry-at-a-time bowl).
    pub relaxed_bound_s: f64,
    /// Whether the schedule keeps the conflicts (false: none kept them, so they were dropped).
    pub conflicts_kept: bool,
}

/// Nodes the solver may generate by default. Chosen from the solve-time bench (`cargo bench --bench
/// schedule`, one core's CPU time): 8 pieces and 2 arms are solved to optimality far inside it
/// (about 11 ms), 12 pieces and 3 arms reach it in about 0.7 s, inside the 1 s and 10 s limits.
pub const DEFAULT_NODE_BUDGET: u64 = 2_000_000;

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
    let root_bound = bound(&least, &state, all);
    let mut search = Search {
        inst,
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
    let timed = time_sequence(inst, &sequence);
    let optimal = search.open_bound_s == f64::INFINITY;
    let lower_bound_s = if optimal {
        timed.makespan_s
    } else {
        root_bound.max(search.open_bound_s.min(timed.makespan_s))
    };
    Ok(Solution {
        sequence,
        lower_bound_s: lower_bound_s.min(timed.makespan_s),
        relaxed_bound_s: root_bound.min(timed.makespan_s),
        timed,
        optimal,
        nodes,
        conflicts_kept: true,
    })
}

struct Search<'a> {
    inst: &'a Instance,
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
                let mut next = *state;
                let u = BowlUse { arm: a, piece: j };
                let t = next.append(self.inst, u);
                if self.cycles.iter().any(|c| crossing(self.inst, c, &t)) {
                    continue;
                }
                let lb = bound(self.least, &next, left & !(1 << j));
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
            allowed: Vec::new(),
            conflicts: Vec::new(),
        }
    }

    /// The makespan of a schedule given as each arm's order and a bowl interleaving, timed here
    /// from the cycle's definition (independently of the search's `State`).
    fn makespan_by_hand(inst: &Instance, order: &[Vec<usize>], interleave: &[usize]) -> f64 {
        let m = inst.arms();
        let mut free: Vec<f64> = inst.ready_s.clone();
        let mut k = vec![0usize; m];
        let mut bowl = 0.0_f64;
        for &a in interleave {
            let j = order[a][k[a]];
            let travel = if k[a] == 0 {
                inst.from_start_s[a][j]
            } else {
                inst.from_spot_s[a][(k[a] - 1) % inst.spots][j]
            };
            let ready = free[a] + travel + inst.work_s[a][j];
            let carry = ready.max(bowl);
            bowl = carry + inst.carry_s[a][k[a] % inst.spots][j];
            free[a] = bowl + inst.drop_s[a] + inst.look_s[a];
            k[a] += 1;
        }
        let used: Vec<usize> = (0..m).filter(|&a| k[a] > 0).collect();
        let last = used
            .iter()
            .copied()
            .max_by(|&a, &b| free[a].total_cmp(&free[b]).then(b.cmp(&a)));
        (0..m)
            .map(|a| {
                if k[a] == 0 {
                    inst.ready_s[a]
                } else if Some(a) == last {
                    free[a]
                } else {
                    free[a] + inst.park_s[a][(k[a] - 1) % inst.spots]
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
                    if !inst.conflicts.is_empty() {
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
                        if !keeps_apart(inst, &time_sequence(inst, &sequence)) {
                            continue;
                        }
                    }
                    best = best.min(makespan_by_hand(inst, &order, il));
                }
            }
        }
        best
    }

    #[test]
    fn the_solver_equals_an_exhaustive_search_on_small_instances() {
        for seed in 0..12 {
            let (m, n) = if seed % 3 == 2 { (3, 4) } else { (2, 5) };
            let mut inst = instance(seed, m, n);
            if seed % 4 == 0 {
                // Some pairs of pieces two arms may not take at once.
                inst.conflicts = vec![vec![vec![0u64; m]; n]; m];
                for (a, j, b, jj) in [(0, 0, 1, 1), (1, 2, 0, 3), (0, 4 % n, 1, 2)] {
                    inst.conflicts[a][j][b] |= 1 << jj;
                    inst.conflicts[b][jj][a] |= 1 << j;
                }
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
            assert!((makespan_by_hand(&inst, &order, &il) - brute).abs() < 1e-9);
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

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The root bound and every node's bound on the way are never above a schedule's makespan:
        /// random instances, random schedules.
        #[test]
        fn the_bound_is_never_above_any_schedule(
            seed in 0u64..10_000,
            m in 1usize..4,
            n in 1usize..9,
            picks in proptest::collection::vec((0usize..64, 0usize..8), 8),
        ) {
            let inst = instance(seed, m, n);
            let least = Least::new(&inst);
            // A random schedule: the k-th use takes a remaining piece and an arm from `picks`.
            let mut left: Vec<usize> = (0..n).collect();
            let mut sequence = Vec::new();
            for (p, a) in picks.iter().take(n) {
                let j = left.remove(p % left.len());
                sequence.push(BowlUse { arm: a % m, piece: j });
            }
            let timed = time_sequence(&inst, &sequence);
            let mut state = State::new(&inst);
            let mut rest: u64 = (1u64 << n) - 1;
            prop_assert!(bound(&least, &state, rest) <= timed.makespan_s + 1e-9);
            for u in &sequence {
                state.append(&inst, *u);
                rest &= !(1 << u.piece);
                prop_assert!(bound(&least, &state, rest) <= timed.makespan_s + 1e-9);
            }
            let sol = solve(&inst, 200).unwrap();
            prop_assert!(sol.lower_bound_s <= timed.makespan_s + 1e-9);
            prop_assert!(sol.lower_bound_s <= sol.timed.makespan_s + 1e-9);
        }
    }
}
