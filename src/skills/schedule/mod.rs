//! Optimal schedules for debridement: who takes which piece, in which order, and in which order the
//! arms use the bowl, chosen to finish soonest by the arms' predicted motions ([`model`]) and an exact
//! branch-and-bound with a lower bound ([`solver`]), so the gap to the best possible is known. For
//! multi-throw suturing, where to split the throws into contiguous blocks ([`mts`]).

pub mod model;
pub mod mts;
pub mod solver;

use serde::Serialize;

pub use model::{build, ArmState, ModelError};
pub use solver::{solve, BowlUse, Instance, Solution, Turn, DEFAULT_NODE_BUDGET};

/// One piece in a schedule, as `parsurg plan schedule` prints it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScheduledPiece {
    /// The piece's index among the perceived pieces (the look's order).
    pub piece: usize,
    /// Its perceived position (world, m).
    pub position_m: [f64; 3],
    /// Predicted times (s from the schedule's start): the arm leaves for it, lifts it, starts
    /// carrying it to the bowl, has dropped it, has looked after the drop.
    pub start_s: f64,
    /// When it leaves its drop spot to wait at home before this piece (null: it waits at the
    /// spot, or does not wait).
    pub retreat_s: Option<f64>,
    pub lifted_s: f64,
    pub carry_start_s: f64,
    pub dropped_s: f64,
    pub end_s: f64,
    /// Its place in the bowl sequence (0 first).
    pub bowl_turn: usize,
}
