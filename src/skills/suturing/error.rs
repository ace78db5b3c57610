//! Why a suturing skill cannot do what the plan asks: the action ends as a fault with this reason
//! (or, for a jaw, stops the run).

use super::super::arc_stream::ArcStreamError;
use super::super::coordination::PredictError;
use super::super::schedule::mts::SplitError;
use super::super::throw_marks::TooFewMarks;
use crate::exec::{Arm, MoveTarget};
use crate::kinematics::PsmLoadError;
use crate::world::ThrowError;

/// A suturing skill's refusal, naming the arm, throw or needle concerned.
#[derive(Debug, thiserror::Error)]
pub enum SutureError {
    /// The arm's dVRK files could not be loaded.
    #[error("{arm}: {source}")]
    ArmFile {
        arm: Arm,
        #[source]
        source: PsmLoadError,
    },
    #[error("the scene has no arm {0}")]
    NoSuchArm(Arm),
    #[error("assign names no arm")]
    AssignNoArm,
    /// Perception saw another number of throws than the scene has.
    #[error("perception found {found} throws (from {marks} marks); the scene has {expected}")]
    ThrowCount {
        found: usize,
        marks: usize,
        expected: usize,
    },
    #[error(transparent)]
    Marks(#[from] TooFewMarks),
    #[error("{0} has no throw left")]
    NoThrowLeft(Arm),
    /// `throw` counts from 1.
    #[error("throw {throw}: perception has not seen both its marks")]
    MarksUnseen { throw: usize },
    #[error(transparent)]
    Throw(#[from] ThrowError),
    #[error("{0} holds no needle")]
    NoNeedleHeld(Arm),
    #[error("no state from {0} yet")]
    NoState(Arm),
    #[error("no joint state yet")]
    NoJointState,
    #[error("{0} has no current throw: next_throw first")]
    NoCurrentThrow(Arm),
    #[error("move to `{0:?}` is not a suturing target")]
    NotATarget(MoveTarget),
    #[error("{0}: no needle waits in the tissue")]
    NoNeedleInTissue(Arm),
    /// Neither grasp nor its half turn can be drawn out; `tried` says why, for each.
    #[error("{arm}: no regrasp of the needle it can draw out ({tried})")]
    NoRegrasp { arm: Arm, tried: String },
    #[error("{arm} is {off_m:.4} m from its throw's approach pose: move to=entry first")]
    NotAtApproach { arm: Arm, off_m: f64 },
    #[error("{0}'s needle is not in the tissue")]
    NeedleNotInTissue(Arm),
    #[error(transparent)]
    Stream(#[from] ArcStreamError),
    /// A motion of a throw the balanced split predicts would be refused.
    #[error(transparent)]
    Predict(#[from] PredictError),
    /// `split="balanced"`: no split of the throws into blocks the arms can do.
    #[error("balanced split: {0}")]
    Split(#[from] SplitError),
}
