//! Rust code generation from `.lcm` files, byte-identical to lcm-gen 1.3.1; run by `build.rs` (which
//! includes this module by path) and unit-tested as part of the library.

pub mod emit_struct;
pub mod error;
pub mod fingerprint;
pub mod generate;
pub mod model;
pub mod naming;
pub mod parse;
pub mod schema;

pub use error::CodegenError;
pub use generate::{generate, lcm_files, load, rust_source};
