//! Command-line types (clap derive) only; `commands` turns them into actions.
pub use crate::pipeline::executor::ExecutorKind;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "curriculum",
    version,
    about = "Teach simulated robot hands to grasp from touch: DQN, curricula as a YAML DAG, network surgery"
)]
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
    /// Run every stage of a curriculum that is not up to date.
    Run(RunArgs),
    /// Where each stage run of a curriculum (or each trial of a sweep file) is: done,
    /// queued, running, failed (with its job id and log), from the lock files and, for
    /// Slurm jobs, squeue (then scontrol/sacct for the ended ones).
    Status {
        /// A curriculum file, or a sweep file (its ancestors and trials).
        file: PathBuf,
        /// The seeds to show (default: the file's `seeds:`): `1-5`, `1,4,9`.
        #[arg(long)]
        seeds: Option<String>,
        #[arg(long, default_value = "checkpoints")]
        checkpoints: PathBuf,
    },
    /// One stage run, as a job of `run --executor slurm|processes` submits it (the task
    /// index comes from SLURM_ARRAY_TASK_ID or CURRICULUM_TASK_INDEX).
    #[command(hide = true)]
    Job(JobArgs),
    /// One seed of one sweep trial, as a job of `sweep --executor slurm` submits it (the
    /// task index, trial x seeds + the seed's position, comes from SLURM_ARRAY_TASK_ID or
    /// CURRICULUM_TASK_INDEX).
    #[command(hide = true)]
    SweepTrial(SweepTrialArgs),
    /// Validate a curriculum file (nothing runs, nothing is written).
    Validate { file: PathBuf },
    /// The stage graph with each stage's status.
    Dag {
        file: PathBuf,
        /// Graphviz output.
        #[arg(long)]
        dot: bool,
        /// Mermaid output.
        #[arg(long)]
        mermaid: bool,
        /// Where checkpoints live.
        #[arg(long, default_value = "checkpoints")]
        checkpoints: PathBuf,
    },
    /// Greedy success rate of a checkpoint on its own task (or an overridden one).
    Eval(EvalArgs),
    /// Render greedy episodes of a checkpoint (GIF, PNG contact sheet, MP4), or a hand
    /// model alone from three views (--model); offscreen through OSMesa.
    Render(RenderArgs),
    /// Write a copy of a checkpoint for sharing: online weights and metadata only
    /// (no target, Adam or RNG state). Never overwrites without --force.
    Export {
        from: PathBuf,
        out: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// Network surgery: add/remove fingers or widen layers; writes a new checkpoint.
    Graft(GraftArgs),
    /// Show a checkpoint (layout, lineage, tensors) or a curriculum folder (stages).
    Inspect(InspectArgs),
    /// Results across seeds: episodes to target, greedy success, time, with IQM and 95%
    /// bootstrap CIs; writes an IQM learning curve with a CI band per stage.
    Report {
        /// A curriculum file.
        file: PathBuf,
        /// The seeds to report (default: the file's `seeds:`): `1-5`, `1,4,9`.
        #[arg(long)]
        seeds: Option<String>,
        #[arg(long, default_value = "checkpoints")]
        checkpoints: PathBuf,
        /// JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
    /// Compare two stages over seeds: probability of improvement and IQM difference with
    /// 95% CIs, a verdict, and an overlaid curve plot. A and B are FILE:STAGE.
    Compare {
        a: String,
        b: String,
        /// episodes (to target, lower is better), total (episodes to target plus every
        /// episode of the stages its weights descend from: the curriculum's whole cost),
        /// greedy (best greedy success) or final (training success rate at the end).
        #[arg(long, default_value = "episodes")]
        metric: String,
        /// Seeds for both sides (default: each file's `seeds:`).
        #[arg(long)]
        seeds: Option<String>,
        #[arg(long, default_value = "checkpoints")]
        checkpoints: PathBuf,
        /// Where to write the overlaid curves (SVG).
        #[arg(long)]
        plot: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Hyperparameter search over one stage of a curriculum: grid, random or bayes
    /// (a sweep file, see docs/sweeps.md). Trials are ordinary stage runs; a rerun skips
    /// finished trials and resumes an interrupted one.
    Sweep(SweepArgs),
    /// Measure speed (physics, env, agent) for docs/performance.md.
    Bench(BenchArgs),
}

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// What to measure: env, agent, e2e (training on E8), stage (what a stage run costs
    /// beyond training; a chain of 500 one-episode stages, 50 with --quick) or all.
    #[arg(value_enum, default_value = "all")]
    pub what: crate::bench::Target,
    /// Seconds per measurement, exactly (default: 2 for env, 20 for e2e; 5 with --quick).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Threads for batched env stepping.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Fewer repetitions (rough figures, fast).
    #[arg(long)]
    pub quick: bool,
    /// e2e: hidden sizes to measure, e.g. `--hidden 256,256` (repeatable; default
    /// 1024,1024 and 256,256).
    #[arg(long)]
    pub hidden: Vec<String>,
    /// e2e: envs stepped together.
    #[arg(long, default_value_t = 2)]
    pub envs: usize,
    /// e2e: action mode, single or simultaneous.
    #[arg(long, default_value = "single")]
    pub mode: String,
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The curriculum file.
    pub file: PathBuf,
    /// Show what would run and why; train nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Rerun this stage (and so everything downstream); repeatable.
    #[arg(long)]
    pub force: Vec<String>,
    /// Run only this stage; repeatable (`--only e13_add_middle --only e14_three_finger`).
    /// A stage's parents must be up to date or selected too.
    #[arg(long)]
    pub only: Vec<String>,
    /// Run this stage and everything downstream of it.
    #[arg(long = "from")]
    pub from_stage: Option<String>,
    /// Stage runs at once: independent branches, or seeds with --seeds. Default: as many
    /// as keep jobs x the stages' `threads` within this machine's cores (at least 1).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run downstream stages even when a parent's `until` was not met.
    #[arg(long)]
    pub keep_going: bool,
    /// Override the curriculum's seed.
    #[arg(long, conflicts_with = "seeds")]
    pub seed: Option<u64>,
    /// Run every stage once per seed, under `<checkpoints>/<name>/seed-<n>/`:
    /// `1-5`, `1,4,9` (overrides the file's `seeds:`).
    #[arg(long)]
    pub seeds: Option<String>,
    /// Where checkpoints are written.
    #[arg(long, default_value = "checkpoints")]
    pub checkpoints: PathBuf,
    /// Where stage runs execute: `local` (in this process), `slurm` (one sbatch job per
    /// stage run, arrays over seeds, dependencies along the DAG) or `processes` (the same
    /// jobs as child processes on this machine).
    #[arg(long, value_enum, default_value = "local")]
    pub executor: ExecutorKind,
    #[command(flatten)]
    pub slurm: SlurmArgs,
}

/// The options of `--executor slurm` (`run` and `sweep`).
#[derive(Debug, clap::Args)]
pub struct SlurmArgs {
    /// With --executor slurm: wait for the jobs and exit as a local run would (default:
    /// return once they are submitted).
    #[arg(long)]
    pub wait: bool,
    /// sbatch --partition (default: the file's `executor.slurm.partition`).
    #[arg(long)]
    pub partition: Option<String>,
    /// sbatch --time, e.g. 2:00:00.
    #[arg(long)]
    pub time: Option<String>,
    /// sbatch --cpus-per-task (default: each stage's `threads`).
    #[arg(long)]
    pub cpus_per_task: Option<usize>,
    /// sbatch --mem, e.g. 4G.
    #[arg(long)]
    pub mem: Option<String>,
    /// Another sbatch argument, passed as it is (repeatable): --sbatch-arg=--qos=short.
    #[arg(long = "sbatch-arg", allow_hyphen_values = true)]
    pub sbatch_arg: Vec<String>,
}

impl SlurmArgs {
    /// The first Slurm-only flag given, for the error of a local run.
    pub fn given(&self) -> Option<&'static str> {
        [
            ("--wait", self.wait),
            ("--partition", self.partition.is_some()),
            ("--time", self.time.is_some()),
            ("--cpus-per-task", self.cpus_per_task.is_some()),
            ("--mem", self.mem.is_some()),
            ("--sbatch-arg", !self.sbatch_arg.is_empty()),
        ]
        .into_iter()
        .find(|(_, g)| *g)
        .map(|(f, _)| f)
    }
}

#[derive(Debug, clap::Args)]
pub struct JobArgs {
    pub file: PathBuf,
    #[arg(long)]
    pub stage: String,
    #[arg(long)]
    pub checkpoints: PathBuf,
    /// The seed list the task index points into.
    #[arg(long)]
    pub seeds: Option<String>,
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long)]
    pub keep_going: bool,
    /// Rerun the stage even when it is up to date.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep file (sweeps/*.yaml).
    pub file: PathBuf,
    /// Trials at once. Default: as many as keep jobs x the stage's `threads` within
    /// this machine's cores (at least 1).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Validate, show the ancestors' plan and the trials that would run; train nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Print the trials' table and the best trial (with its CI over seeds); run nothing.
    #[arg(long, conflicts_with = "dry_run")]
    pub report: bool,
    /// Where checkpoints are written.
    #[arg(long, default_value = "checkpoints")]
    pub checkpoints: PathBuf,
    /// Where trials run: `local` (threads in this process, --jobs at a time), `slurm`
    /// (one sbatch job per trial and seed, arrays of trials, after the shared
    /// ancestors' jobs; bayes submits its GP proposals in batches of --jobs) or
    /// `processes` (the same jobs as child processes on this machine).
    #[arg(long, value_enum, default_value = "local")]
    pub executor: ExecutorKind,
    #[command(flatten)]
    pub slurm: SlurmArgs,
}

#[derive(Debug, clap::Args)]
pub struct SweepTrialArgs {
    /// The sweep file.
    pub file: PathBuf,
    #[arg(long)]
    pub checkpoints: PathBuf,
}

/// The task and acting flags `eval` and `render` share (each overrides the
/// checkpoint's own task).
#[derive(Debug, clap::Args)]
pub struct TaskArgs {
    /// Override the object: a shape, or several separated by commas; a size (m) follows a
    /// colon, its values joined by `x` (`sphere:0.032`, `ellipsoid:0.036x0.03x0.028`).
    #[arg(long)]
    pub object: Option<String>,
    /// Override the start height: a value or LO,HI.
    #[arg(long)]
    pub start_height: Option<String>,
    #[arg(long)]
    pub goal_height: Option<f64>,
    /// Override the episode's step limit.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Shake the arm: x/y target noise of ±AMPLITUDE m per step once the object is above
    /// 0.1 m; success = 50 steps held above the goal.
    #[arg(long)]
    pub shaking: Option<f64>,
    /// Place the object uniformly within this radius (m) of its spot.
    #[arg(long)]
    pub placement_radius: Option<f64>,
    /// Override the reward: lift_delta, height or all_distal_touch (success then needs
    /// every enabled finger's fingertip sensor touching at the goal).
    #[arg(long)]
    pub reward: Option<String>,
    /// Override the action mode: single (one argmax over all outputs) or simultaneous
    /// (one argmax per actuator, all applied at once).
    #[arg(long)]
    pub mode: Option<String>,
    /// Act ε-greedily with this ε on every actuator instead of greedily (the DQN
    /// literature evaluates with 0.05); shows whether a greedy failure is a loop.
    #[arg(long, default_value_t = 0.0)]
    pub epsilon: f64,
}

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    pub checkpoint: PathBuf,
    #[arg(long, default_value_t = 100)]
    pub episodes: u64,
    #[arg(long, default_value_t = 12345)]
    pub seed: u64,
    #[command(flatten)]
    pub task: TaskArgs,
    /// Envs evaluated together.
    #[arg(long, default_value_t = 2)]
    pub envs: usize,
    #[arg(long)]
    pub json: bool,
    /// Also render the first greedy episodes (up to 3) as GIFs into this folder.
    #[arg(long)]
    pub record: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// The checkpoint whose greedy episodes are rendered (on its own task).
    #[arg(required_unless_present = "model", conflicts_with = "model")]
    pub checkpoint: Option<PathBuf>,
    /// Render a hand model alone, front, side and top views side by side in one PNG:
    /// `mpl`, `gripper`, a `*.hand.yaml` or an MJCF `*.xml`. No network.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output file: .gif (animation), .apng (lossless animation, at most 1000 frames),
    /// .png (contact sheet of frames) or .mp4 (ffmpeg).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub episodes: u64,
    #[arg(long, default_value_t = 12345)]
    pub seed: u64,
    #[command(flatten)]
    pub task: TaskArgs,
    /// Frames per second of the animation.
    #[arg(long, default_value_t = 25.0)]
    pub fps: f64,
    /// Frame size WxH in pixels.
    #[arg(long, default_value = "480x360")]
    pub size: String,
    /// Render every K-th agent step (the first and last are always rendered).
    #[arg(long, default_value_t = 2)]
    pub every: usize,
    /// Camera preset: front, side or top.
    #[arg(long, default_value = "front")]
    pub camera: String,
}

#[derive(Debug, clap::Args)]
pub struct GraftArgs {
    /// The checkpoint to graft (never modified).
    #[arg(long = "from")]
    pub from: PathBuf,
    /// Finger to add (`middle_finger` = `middle`); repeatable.
    #[arg(long)]
    pub add: Vec<String>,
    /// Finger to remove; repeatable.
    #[arg(long)]
    pub remove: Vec<String>,
    /// How new weights start: copy (the study's), zero (function-preserving), split (Net2Net).
    #[arg(long, default_value = "copy")]
    pub init: String,
    /// Widen a hidden layer: LAYER=SIZE (0-based hidden layer index); repeatable.
    #[arg(long)]
    pub widen: Vec<String>,
    /// Output path (default: next to the input, with the graft in its name).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite an existing output file (never the input).
    #[arg(long)]
    pub force: bool,
    /// Seed for Net2WiderNet's unit choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// A checkpoint file, or a curriculum's checkpoint folder.
    pub target: PathBuf,
    /// Compare with another checkpoint.
    #[arg(long)]
    pub diff: Option<PathBuf>,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// Load a hand or model, print its joints/actuators/sensors, run a scripted lift.
    Check {
        /// `mpl`, `gripper`, a `*.hand.yaml` or an MJCF `*.xml`.
        target: PathBuf,
    },
}
