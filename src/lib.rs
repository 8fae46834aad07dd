//! `curriculum`: teach simulated robot hands to grasp from touch with deep Q-learning,
//! with curricula as a YAML DAG of stages and network surgery as a first-class stage.
//!
//! Module map: see ../shared/DESIGN.md and docs/architecture.md.
#![forbid(unsafe_op_in_unsafe_fn)]

pub mod agent;
pub mod env;
pub mod hand;
pub mod layout;
pub mod mujoco;
pub mod nn;
pub mod replay;
