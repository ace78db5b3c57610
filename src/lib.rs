//! parsurg: a co-simulation harness in which simulated dVRK PSMs carry out autonomous surgical
//! subtasks under interchangeable execution models (sequential FSMs, parallel FSMs, HCSMs).
//!
//! Layers, bottom up (see `ARCHITECTURE.md`): [`files`] (the loaders' one error), [`kinematics`] (KDL), [`bus`] (LCM), [`arm_api`] (what the
//! skills and the sim agree on), [`world`] (the sim, Bullet), [`camera`] (renderer and OpenCV
//! perception), [`exec`] (statecharts), [`skills`] (the executive's robot skills), [`experiment`],
//! [`trial`] (the wiring).

pub mod arm_api;
pub mod bus;
pub mod camera;
pub mod exact_array;
pub mod exec;
pub mod experiment;
pub mod files;
pub mod kinematics;
pub mod models;
#[cfg(test)]
mod module_graph;
pub mod skills;
pub mod trial;
pub mod world;
