//! Test binary `camera`: the endoscope: renderer and OpenCV perception.
//! Generated layout: one binary per area, each file in `tests/` one module of it, so a build
//! links OpenCV, Bullet and KDL once per area instead of once per file (see tests/suite_layout.rs).

#[path = "../camera_cli.rs"]
mod camera_cli;
#[path = "../camera_opencv_drawn.rs"]
mod camera_opencv_drawn;
#[path = "../camera_scenes.rs"]
mod camera_scenes;
