//! The curriculum pipeline, top to bottom: the file ([`spec`]), what must run ([`plan`]),
//! the one queue of stage runs ([`scheduler`]), where they run ([`executor`]), a stage
//! run's life ([`stage`]), and what each left ([`lock`]). See docs/architecture.md.
pub mod dag;
pub mod eval;
pub mod executor;
pub mod interrupt;
pub mod lock;
pub mod nets;
pub mod outcome;
pub mod paths;
pub mod plan;
pub mod run_id;
pub mod scheduler;
pub mod show;
pub mod source;
pub mod spec;
pub mod stage;
