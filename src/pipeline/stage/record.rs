//! A stage run's entries in the lock file: written when it starts (`incomplete`, so a
//! killed process leaves it resumable), when it is interrupted, and when it ends.
use super::StageRun;
use crate::checkpoint::FORMAT_VERSION;
use crate::pipeline::lock::{Entry, Lock, Outcome};
use std::path::PathBuf;
use std::time::Instant;

/// What a train stage has reached so far, as its lock entry reports it.
#[derive(Debug, Clone, Default)]
pub struct Progress {
    pub episodes: u64,
    pub steps: u64,
    /// The training success rate over the `until` window (None before any episode ends).
    pub success_rate: Option<f64>,
    /// Episodes until `until` first held.
    pub reached_at: Option<u64>,
    /// The best greedy evaluation: (success rate, episodes trained).
    pub best: Option<(f64, u64)>,
    pub best_hash: Option<String>,
    /// SHA-256 of final.safetensors (None while incomplete).
    pub checkpoint_hash: Option<String>,
}

/// Builds and writes a stage run's lock entries.
pub struct Recorder {
    lock_path: PathBuf,
    curriculum: String,
    stage: String,
    fingerprint: String,
    spec_hash: String,
    parent_checkpoint_hash: Option<String>,
    parent_checkpoint: Option<String>,
    t0: Instant,
    /// Seconds an interrupted earlier part of this run took (a resume adds to them).
    earlier_seconds: f64,
}

impl Recorder {
    /// `t0`: when this part of the stage run started.
    pub fn new(
        sr: &StageRun,
        parent_checkpoint_hash: Option<String>,
        earlier_seconds: f64,
        t0: Instant,
    ) -> Recorder {
        let s = sr.stage();
        Recorder {
            lock_path: sr.lock_path(),
            curriculum: sr.cur.name.clone(),
            stage: s.name.clone(),
            fingerprint: sr.planned.fingerprint.clone(),
            spec_hash: sr.planned.spec_hash.clone(),
            parent_checkpoint_hash,
            parent_checkpoint: s
                .parent
                .as_ref()
                .map(|_| s.parent_checkpoint.name().to_string()),
            t0,
            earlier_seconds,
        }
    }

    pub fn entry(&self, outcome: Outcome, p: &Progress) -> Entry {
        Entry {
            fingerprint: self.fingerprint.clone(),
            spec_hash: self.spec_hash.clone(),
            outcome,
            checkpoint_hash: p.checkpoint_hash.clone(),
            parent_checkpoint_hash: self.parent_checkpoint_hash.clone(),
            parent_checkpoint: self.parent_checkpoint.clone(),
            greedy_success: p.best.map(|b| b.0),
            best_episode: p.best.map(|b| b.1),
            best_checkpoint_hash: p.best_hash.clone(),
            episodes: p.episodes,
            steps: p.steps,
            success_rate: p.success_rate,
            reached_at: p.reached_at,
            seconds: self.seconds(),
            updated_at: crate::checkpoint::now_rfc3339(),
        }
    }

    /// The stage run's wall time so far, earlier interrupted parts included.
    pub fn seconds(&self) -> f64 {
        self.t0.elapsed().as_secs_f64() + self.earlier_seconds
    }

    /// Merge the entry into the lock file on disk, under its file lock (other processes
    /// may be recording other stages of the same folder).
    pub fn write(&self, outcome: Outcome, p: &Progress) -> anyhow::Result<()> {
        self.write_entry(self.entry(outcome, p))
    }

    pub fn write_entry(&self, e: Entry) -> anyhow::Result<()> {
        Lock::record(
            &self.lock_path,
            &self.curriculum,
            FORMAT_VERSION,
            &self.stage,
            e,
        )?;
        Ok(())
    }
}
