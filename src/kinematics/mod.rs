//! PSM kinematics: the dVRK JSON model loader and FK/IK/Jacobian over orocos KDL (through a cxx bridge),
//! with a closed-form IK that seeds KDL's solver.

mod closed_form;
mod kdl_ffi;
pub mod model;
pub mod psm;

pub use model::{DhRow, JawLimits, JointType, MoveLimits, PsmModel};
pub use psm::{
    isometry_from_matrix, tool_down_rotation, JointPositions, KinematicsError, LinkFrames, Psm,
    NUM_JOINTS, NUM_LINK_FRAMES,
};
