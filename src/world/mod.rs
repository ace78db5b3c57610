//! The sim: dVRK PSMs in a Bullet world — arm controllers, contacts, tissue and bowl, needle and wound.

pub mod visual;

pub use visual::{Shape, VisualShape};
