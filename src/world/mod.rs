//! The sim: dVRK PSMs in a Bullet world — arm controllers, contacts, tissue and bowl, needle and wound.

pub mod arm;
pub mod bullet;
mod bullet_ffi;
pub mod collision;
pub mod geometry;
pub mod layout;
pub mod layout_visual;
pub mod motion;
pub mod needle;
pub mod needles;
pub mod pieces;
pub mod scene;
mod scene_check;
pub mod script;
pub mod sim;
pub mod task;
pub mod throw;
pub mod trajectory;
pub mod visual;

pub use layout::{ArmPlacement, Bowl, Layout, NeedleLayout, Piece, Surface, Wound};
pub use needle::{Needle, NeedleRules, NeedleStatus, ThrowEvent};
pub use scene::SceneConfig;
pub use sim::{Sim, SimError, SimOptions, Stage};
pub use task::{Task, UnknownTask};
pub use throw::{Throw, ThrowArc, ThrowError};
pub use visual::{Shape, VisualShape};
