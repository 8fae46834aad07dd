//! The curriculum file: its types, and validation before anything runs.
mod check;
mod parse;
mod resolve;
mod text;
mod types;

pub use parse::{load, load_with_seed, parse};
pub use text::merge;
pub use types::*;
