//! One stage run's whole life, the same wherever it executes (a thread of a local run, a
//! `curriculum job` under Slurm): link what it shares, write its resolved spec, then
//! graft or train, recording each step in the lock file.
//!
//! A train stage's life is a sequence of one-screen steps: [`resume`] (where it starts:
//! its own `latest`, its parent's checkpoint, or scratch), [`train`] (the chunk loop),
//! [`evaluate`] (greedy evaluations and the best network) and [`record`] (its lock
//! entries).
mod evaluate;
mod graft;
pub mod record;
mod resume;
mod train;

use super::lock::Outcome;
use super::paths::{link_shared, stage_dir, Shared};
use super::plan::Planned;
use super::run_id::RunKey;
use super::spec::{Curriculum, Stage, StageKind};
use crate::console::Console;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Greedy episodes of the closing evaluation of a stage without `eval`: its greedy
/// success for the lock and `report`.
pub const CLOSING_EVAL_EPISODES: u64 = 50;

/// A stage run: a stage of one run of a curriculum (a seed, a sweep trial), as planned.
#[derive(Debug, Clone)]
pub struct StageRun {
    /// The curriculum of this run (its `run` says which seed or trial).
    pub cur: Arc<Curriculum>,
    pub planned: Planned,
    /// `<checkpoints>`.
    pub root: PathBuf,
    /// Stages of this run trained by another run (a sweep trial's ancestors): linked into
    /// this run's folder before it starts.
    pub shared: Option<Shared>,
}

impl StageRun {
    pub fn key(&self) -> RunKey {
        RunKey {
            run: self.cur.run.clone(),
            stage: self.planned.name.clone(),
        }
    }

    /// `seed-3/e8`, `trial-2/tuned`, `e8`.
    pub fn name(&self) -> String {
        self.cur.run.name(&self.planned.name)
    }

    pub fn stage(&self) -> &Stage {
        self.cur.stage(&self.planned.name).expect("planned stage")
    }

    pub fn dir(&self) -> PathBuf {
        stage_dir(&self.cur, &self.root, &self.planned.name)
    }

    pub fn lock_path(&self) -> PathBuf {
        super::paths::lock_path(&self.cur, &self.root)
    }

    /// One line of this stage run's progress.
    pub fn log(&self, console: &Console, msg: &str) {
        // A reader that went away is noticed by the training loop (`Console::is_closed`).
        let _ = console.line(format!("{}: {msg}", self.name()));
    }
}

/// How a stage run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageResult {
    Finished(Outcome),
    Interrupted,
}

/// Run one stage run to its end. Errors are fatal problems (bad input, a simulation
/// failure), with nothing half-written under a final name.
pub fn run(sr: &StageRun, console: &Console) -> anyhow::Result<StageResult> {
    if let Some(sh) = &sr.shared {
        link_shared(&sr.cur, sh, &sr.root)?;
    }
    let dir = sr.dir();
    std::fs::create_dir_all(&dir)
        .map_err(|e| anyhow::anyhow!("{}: cannot create it: {e}", dir.display()))?;
    crate::checkpoint::write_atomic(
        &dir.join("stage.yaml"),
        serde_yaml::to_string(sr.stage())?.as_bytes(),
        true,
    )?;
    match &sr.stage().kind {
        StageKind::Graft(g) => graft::run(sr, g, &dir, console),
        StageKind::Train { .. } => train::run(sr, &dir, console),
    }
}

/// The parent checkpoint the stage run starts from, if it has a parent.
fn parent_file(sr: &StageRun) -> Option<PathBuf> {
    super::plan::parent_checkpoint_path(&sr.cur, &sr.root, sr.stage())
}

/// Describe the loader's graft for a stage, if any (for `dag` and `--dry-run`).
pub fn loader_graft_note(s: &Stage) -> Option<String> {
    match &s.kind {
        StageKind::Train {
            loader_graft: Some(g),
            ..
        } => {
            let mut parts = Vec::new();
            if !g.add.is_empty() {
                parts.push(format!("+{}", g.add.join(" +")));
            }
            if !g.remove.is_empty() {
                parts.push(format!("-{}", g.remove.join(" -")));
            }
            Some(format!("loader grafts {} (init copy)", parts.join(" ")))
        }
        _ => None,
    }
}

/// `path`'s SHA-256, with the path in the error.
fn hash_of(path: &Path) -> anyhow::Result<String> {
    crate::checkpoint::file_hash(path).map_err(anyhow::Error::from)
}
