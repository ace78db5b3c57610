//! The executive's robot skills on the simulated dVRK, as plain-value code: each plan action becomes
//! arm commands or a capture request and ends when the arm states or the detections say so. No bus, no
//! message types, no sim internals: what they share with the sim is in [`crate::arm_api`]; the wiring (`trial`)
//! turns their values into messages.

pub mod arc_stream;
pub mod coordination;
pub mod drop_spots;
pub mod piece_split;
pub mod schedule;
pub mod sim_skills;
pub mod suture_params;
pub mod suturing;
pub mod throw_marks;
pub mod view;
