//! `checkpoints/<curriculum>/curriculum.lock`: what each stage was built from and how it
//! ended. JSON, written atomically.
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
    /// when it was taken, and the SHA-256 of best.safetensors.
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
        let text = std::fs::read_to_string(path).map_err(|e| {
            anyhow::anyhow!(
                "{}: unreadable lock file ({e}); move it away to rebuild every stage",
                path.display()
            )
        })?;
        serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{}: unreadable lock file ({e}); move it away to rebuild every stage",
                path.display()
            )
        })
    }

    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        let text = serde_json::to_string_pretty(self)?;
        crate::checkpoint::write_atomic(path, text.as_bytes(), true)?;
        Ok(())
    }
}
