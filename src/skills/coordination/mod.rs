//! Motion-level coordination of arms that share space: predict each commanded motion's swept
//! volume and keep the volumes of different arms apart in space *and time*.
//!
//! # What is predicted
//! An arm's motion is known before it starts: a `move_cp` or `move_jp` is solved and timed by the
//! arm's controller with the same functions [`predict::ArmKinematics::predict`] calls (the KDL IK
//! warm-started from the start joints, the dVRK's time-synchronised trapezoid under the arm file's
//! `move_limits`, sampled at the same tick counts), so the predicted joints at each control period
//! are the ones the sim will run. The instrument at each sample is five capsules that contain the
//! sim's collision bodies (`world::geometry`): the 8 mm shaft in two halves, the clevis, the two
//! jaw boxes. Each sample stands for the half control period on either side of it, so each capsule
//! is fattened by half the farthest its ends move to a neighbouring sample (exact for a rigid body
//! up to a second-order term below 0.02 mm). A jaw move's jaws cover the openings between the
//! setpoint and the measured start (a piece can stop them anywhere between). An arm standing still
//! is one volume over an interval that is open until its next motion.
//!
//! # The margin
//! [`MARGIN_M`] = 1 mm between any two predicted capsules of different arms: the sim's own
//! separation distance (`world::collision::SEPARATION_M`): a pair the check keeps 1 mm apart
//! never touches and is never inside the band in which the sim still counts an episode as going
//! on; it also absorbs the sampling's second-order term and Bullet's GJK tolerance. Everything else
//! that could make the prediction wrong is modelled, not absorbed: the sim's servo is ideal
//! (measured = setpoint), and the volumes come from what the executive commanded and measured.
//!
//! # The choice: prioritized planning over fixed paths, delay only
//! Of the anchors, this is prioritized planning (LaValle, *Planning Algorithms*, §7.2) in the form
//! of path–velocity decomposition (Kant & Zucker 1986): each arm's path is fixed by its command (the
//! controller's IK and trapezoid are not the executive's to change without giving up `move_cp`),
//! and the only timing the executive controls is *when* a command is sent. So a motion's timing
//! is one number, its start delay: the arm holds where it is until the delay ends. Requests are
//! served in the order they come (the priority), each against every motion already granted, which
//! is never re-planned; the first safe start on the control-period grid is granted
//! ([`reservations::Reservations::request`]). Searching the delay walks one diagonal line of the
//! two arms' coordination diagram (O'Donnell & Lozano-Pérez 1989) at a time, lazily, instead of
//! building the diagram (O(N·M) volume tests per pair of motions): a conflicting start is
//! usually rejected by re-testing the pair of samples that failed the previous candidate.
//! Slowing a segment would mean replacing the controller's trapezoid with streamed servo
//! setpoints; holding at a waypoint is a delay of the motion that starts there. Zone locks released
//! as the swept volume leaves the zone need the same volume test to know when it leaves, and a zone
//! big enough for a whole instrument (shaft included) keeps out motions that would pass.
//!
//! First-come priority can starve an arm: with three arms, one whose way to the bowl crosses where
//! a neighbour works is blocked by the neighbour's standing volume after every motion it is
//! granted. So a request blocked for [`gate::PATIENCE_UTIME`] is served first: the arm that blocks
//! it, when it next asks for a move, first steps aside (the plan's `yield` target, else `home`) if
//! from there the starved motion can be granted at once ([`gate::MotionGate::set_step_aside`]).
//!
//! # Deadlock
//! Prioritized planning is not complete: a motion that meets another arm's *standing* volume (after
//! everything that arm was granted) cannot be made safe by any delay; it is `Blocked` and waits
//! as the arm's pending request until the other arm moves ([`reservations::Reservations::retry_pending`]).
//! [`reservations::Reservations::deadlock`] reports the pending requests that can never be granted:
//! those that wait on a finished arm, or on an arm itself stuck, which includes every waits-for
//! cycle, naming the arms, their motions and what blocks each.

pub mod capsule;
pub mod predict;
pub mod reservations;

pub use capsule::Capsule;
pub use predict::{
    ArmKinematics, ArmStart, InstrumentVolume, JawRange, MotionGoal, MotionTiming, PredictError,
    PredictedMotion,
};
pub mod gate;
pub use reservations::{
    Blocked, Blocker, Deadlock, Decision, Grant, ReservationError, Reservations, Wait,
};

/// The least distance kept between the predicted bodies of different arms: the sim's separation
/// distance between episodes (see the module documentation).
pub const MARGIN_M: f64 = crate::world::collision::SEPARATION_M;
