//! Command-line types (clap derive) only; `main.rs` turns them into actions.
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(name = "curriculum", version, about = "Teach simulated robot hands to grasp from touch: DQN, curricula as a YAML DAG, network surgery")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check a hand (name, hand yaml or MJCF file): load it, list its parts, step it.
    Env {
        #[command(subcommand)]
        command: EnvCommand,
    },
    /// Measure speed (physics, env, agent) for docs/performance.md.
    Bench {
        /// What to measure: env, agent or all.
        #[arg(default_value = "all")]
        what: String,
        /// Seconds per measurement.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
        /// Threads for batched env stepping.
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
}

#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// Load a hand or model, print its joints/actuators/sensors, run a scripted lift.
    Check {
        /// `mpl`, `gripper`, a `*.hand.yaml` or an MJCF `*.xml`.
        target: PathBuf,
    },
}
