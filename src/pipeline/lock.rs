//! `checkpoints/<curriculum>/curriculum.lock`: what each stage was built from and how it
//! ended. JSON, written atomically.
//!
//! Several processes may finish stages of one curriculum folder at the same time (Slurm
//! jobs of parallel branches, on several machines that share the folder). Each change
//! is therefore read-modify-write under an exclusive `flock` on `.curriculum.lock.flock`
//! beside the lock: the entry is merged into the lock as it is on disk now, never into a
//! copy read when the process started. Readers need no lock (the file is replaced by an
//! atomic rename).
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Finished: `until` held, or no `until` and the budget is spent.
    Done,
    /// The budget was spent without `until` holding: downstream stages are blocked.
    UntilNotMet,
    /// Interrupted: resume from `latest.safetensors`.
    Incomplete,
}

impl Outcome {
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Done => "done",
            Outcome::UntilNotMet => "until not met",
            Outcome::Incomplete => "incomplete",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    pub fingerprint: String,
    /// Hash of the stage's own resolved spec (tells "changed" from "parent changed").
    pub spec_hash: String,
    pub outcome: Outcome,
    /// SHA-256 of final.safetensors (None while incomplete).
    pub checkpoint_hash: Option<String>,
    /// SHA-256 of the parent's checkpoint this stage started from.
    pub parent_checkpoint_hash: Option<String>,
    /// Which of the parent's checkpoints that was (`best` or `final`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent_checkpoint: Option<String>,
    /// The best greedy evaluation (`train.eval`): its success rate, the episodes trained
    /// when it was taken, and the SHA-256 of best.safetensors. A stage without `eval`
    /// has the closing evaluation of its final network here, and no best checkpoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub greedy_success: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_episode: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_checkpoint_hash: Option<String>,
    pub episodes: u64,
    pub steps: u64,
    pub success_rate: Option<f64>,
    /// Episodes until `until` first held (the training rate, or a greedy evaluation).
    pub reached_at: Option<u64>,
    pub seconds: f64,
    pub updated_at: String,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Lock {
    pub curriculum: String,
    pub format_version: u32,
    pub stages: BTreeMap<String, Entry>,
}

impl Lock {
    pub fn load(path: &Path) -> anyhow::Result<Lock> {
        if !path.exists() {
            return Ok(Lock::default());
        }
        let bad = |e: &dyn std::fmt::Display| {
            crate::error::bad_input(format!(
                "{}: unreadable lock file ({e}); move it away to rebuild every stage",
                path.display()
            ))
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(&e))?;
        serde_json::from_str(&text).map_err(|e| bad(&e))
    }

    /// Record one stage's entry: under the file lock, re-read the lock, insert the entry,
    /// write it back atomically. Returns the lock as written.
    pub fn record(
        path: &Path,
        curriculum: &str,
        format_version: u32,
        stage: &str,
        entry: Entry,
    ) -> anyhow::Result<Lock> {
        Lock::update(path, |lock| {
            lock.curriculum = curriculum.to_string();
            lock.format_version = format_version;
            lock.stages.insert(stage.to_string(), entry);
        })
    }

    /// Change the lock on disk under the file lock: re-read it, apply `f`, write it back
    /// atomically (a job may be recording its stage at the same time). Returns the lock
    /// as written.
    pub fn update(path: &Path, f: impl FnOnce(&mut Lock)) -> anyhow::Result<Lock> {
        let _held = FileLock::exclusive(path)?;
        let mut lock = Lock::load(path)?;
        f(&mut lock);
        lock.save(path)?;
        Ok(lock)
    }

    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        let text = serde_json::to_string_pretty(self)?;
        crate::checkpoint::write_atomic(path, text.as_bytes(), true)?;
        Ok(())
    }
}

/// An exclusive `flock` on `.<lock name>.flock` beside a lock file, released on drop.
/// (`flock` also holds on NFS, where Linux maps it to a byte-range lock.)
struct FileLock {
    file: std::fs::File,
}

impl FileLock {
    fn exclusive(lock_path: &Path) -> anyhow::Result<FileLock> {
        use fs2::FileExt;
        let name = lock_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dir = lock_path.parent().unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("{}: cannot create it: {e}", dir.display()))?;
        let path = dir.join(format!(".{name}.flock"));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| anyhow::anyhow!("{}: cannot open the lock's lock: {e}", path.display()))?;
        file.lock_exclusive()
            .map_err(|e| anyhow::anyhow!("{}: flock failed: {e}", path.display()))?;
        Ok(FileLock { file })
    }
}

impl Drop for FileLock {
    fn drop(&mut self) {
        let _ = fs2::FileExt::unlock(&self.file);
    }
}
