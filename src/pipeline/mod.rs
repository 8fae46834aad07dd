//! The curriculum pipeline: spec (YAML), DAG, runner, lock file.
pub mod dag;
pub mod eval;
pub mod executor;
pub mod lock;
pub mod nets;
pub mod runner;
pub mod show;
pub mod spec;

pub use show::inspect_dir;
