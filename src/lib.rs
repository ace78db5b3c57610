//! parsurg: a co-simulation harness in which simulated dVRK PSMs carry out autonomous surgical
//! subtasks under interchangeable execution models (sequential FSMs, parallel FSMs, HCSMs).
//!
//! Layers, bottom up (see `ARCHITECTURE.md`): [`kinematics`] (KDL), [`bus`] (LCM), [`world`] (the sim,
//! Bullet), [`camera`] (renderer and OpenCV perception), [`exec`] (statecharts), [`experiment`].

pub mod bus;
pub mod camera;
pub mod exec;
pub mod experiment;
pub mod kinematics;
pub mod models;
pub mod skills;
pub mod trial;
pub mod world;
