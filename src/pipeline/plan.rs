//! What must run, and why: every stage's fingerprint, its status against the lock file,
//! and the selection (`--only`, `--from`, `--force`).
//!
//! A stage's fingerprint hashes its resolved spec, its dependencies' fingerprints, its
//! seed, the checkpoint format version and the hand's files. The lock records per stage
//! the fingerprint, the checkpoint hash and the outcome; a stage whose fingerprint and
//! checkpoint match is up to date, a change reruns it and everything downstream.
use super::lock::{Lock, Outcome};
use super::paths::{curriculum_dir, stage_dir};
use super::spec::{Curriculum, Stage, StageKind};
use crate::checkpoint::{file_hash, hex, FORMAT_VERSION};
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Why a stage would run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reason {
    New,
    Changed,
    ParentChanged,
    ParentRerun(String),
    Incomplete,
    /// Stopped before it finished, and its `latest.safetensors` is gone: it starts afresh.
    IncompleteNoLatest,
    CheckpointMissing,
    CheckpointModified,
    ParentCheckpointChanged,
    Forced,
}

impl Reason {
    /// A stage stopped before it finished (with or without its `latest.safetensors`).
    pub fn is_incomplete(&self) -> bool {
        matches!(self, Reason::Incomplete | Reason::IncompleteNoLatest)
    }
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reason::New => write!(f, "new"),
            Reason::Changed => write!(f, "changed"),
            Reason::ParentChanged => write!(f, "parent changed"),
            Reason::ParentRerun(p) => write!(f, "parent `{p}` will rerun"),
            Reason::Incomplete => write!(f, "incomplete: resumes from latest.safetensors"),
            Reason::IncompleteNoLatest => {
                write!(
                    f,
                    "incomplete, but latest.safetensors is missing: starts afresh"
                )
            }
            Reason::CheckpointMissing => write!(f, "checkpoint missing"),
            Reason::CheckpointModified => write!(f, "checkpoint modified since it was written"),
            Reason::ParentCheckpointChanged => write!(f, "parent checkpoint changed"),
            Reason::Forced => write!(f, "forced"),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    UpToDate(Outcome),
    WouldRun(Reason),
    /// Not selected by --only/--from (and not needed).
    Skipped,
    /// A parent's `until` was not met (no --keep-going).
    Blocked(String),
    /// Several seeds' statuses in one line (`dag` of a multi-seed curriculum).
    Summary(String),
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Status::UpToDate(Outcome::Done) => write!(f, "up to date"),
            Status::UpToDate(o) => write!(f, "up to date ({})", o.name()),
            Status::WouldRun(r) => write!(f, "would run: {r}"),
            Status::Skipped => write!(f, "not selected"),
            Status::Blocked(p) => write!(f, "blocked: `{p}` did not reach its `until`"),
            Status::Summary(t) => write!(f, "{t}"),
        }
    }
}

/// One stage's line of a plan.
#[derive(Debug, Clone)]
pub struct Planned {
    pub name: String,
    pub fingerprint: String,
    pub spec_hash: String,
    pub status: Status,
}

/// Which stages to run (`--only`, `--from`, `--force`) and whether an unmet `until`
/// blocks the stages after it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Selection {
    pub force: Vec<String>,
    /// `--only` (repeatable); empty selects every stage.
    pub only: Vec<String>,
    pub from: Option<String>,
    pub keep_going: bool,
}

impl Selection {
    /// Exactly one stage (a job's).
    pub fn only(stage: &str) -> Selection {
        Selection {
            only: vec![stage.to_string()],
            ..Default::default()
        }
    }

    /// Every stage named exists in `cur` (exit 2 otherwise).
    pub fn check(&self, cur: &Curriculum) -> anyhow::Result<()> {
        for s in self.force.iter().chain(&self.only).chain(&self.from) {
            if cur.stage(s).is_none() {
                return Err(crate::error::bad_input(format!(
                    "{}: no stage `{s}` (stages: {})",
                    cur.path.display(),
                    cur.stage_names()
                )));
            }
        }
        Ok(())
    }

    /// The stages selected: `--only`'s, or `--from`'s stage and everything downstream;
    /// `None` when neither is given, i.e. every stage. `--only` wins over `--from`.
    pub fn stages(&self, cur: &Curriculum) -> Option<BTreeSet<String>> {
        if !self.only.is_empty() {
            return Some(self.only.iter().cloned().collect());
        }
        self.from.as_ref().map(|f| {
            let mut s = cur.descendants(f);
            s.insert(f.clone());
            s
        })
    }
}

fn sha(v: &impl serde::Serialize) -> String {
    hex(&Sha256::digest(
        serde_json::to_vec(v).expect("serialisable"),
    ))
}

fn hand_hash(cur: &Curriculum) -> String {
    let a = std::fs::read(&cur.hand.path).unwrap_or_default();
    let b = std::fs::read(&cur.hand.model_path).unwrap_or_default();
    hex(&Sha256::digest([a, b].concat()))
}

/// Every stage's (name, spec hash, fingerprint), in dependency order. Reads the hand
/// files only.
pub fn fingerprints(cur: &Curriculum) -> Vec<(String, String, String)> {
    let hh = hand_hash(cur);
    let mut fps: BTreeMap<&str, String> = BTreeMap::new();
    let mut out = Vec::new();
    for s in cur.in_order() {
        let spec_hash = sha(&serde_json::json!({"stage": s, "hand": cur.hand.name()}));
        let dep_fps: Vec<&String> = s.deps().map(|d| &fps[d.as_str()]).collect();
        let mut fp = serde_json::json!({
            "format_version": FORMAT_VERSION,
            "spec": spec_hash,
            "seed": s.seed,
            "deps": dep_fps,
            "hand_files": hh,
        });
        // A `per_object` evaluation gives every evaluation env a fixed share of the
        // episodes, taking the objects in turn (`equal_shares`); the fingerprint names the
        // scheme, so a result evaluated another way is not taken for this stage's.
        if matches!(&s.kind, StageKind::Train { train, .. } if train.eval.as_ref().is_some_and(|e| e.per_object))
        {
            fp["per_object_in_turn"] = "equal_shares".into();
        }
        let fingerprint = sha(&fp);
        fps.insert(&s.name, fingerprint.clone());
        out.push((s.name.clone(), spec_hash, fingerprint));
    }
    out
}

/// The parent checkpoint a stage starts from: the parent's `best.safetensors` or
/// `final.safetensors`, as the stage's `parent_checkpoint` says.
pub fn parent_checkpoint_path(cur: &Curriculum, root: &Path, s: &Stage) -> Option<PathBuf> {
    s.parent
        .as_ref()
        .map(|p| stage_dir(cur, root, p).join(s.parent_checkpoint.file()))
}

/// Why a stage whose dependencies are up to date must run, from its lock entry and
/// files; None: it is up to date.
fn reason_from_lock(
    cur: &Curriculum,
    root: &Path,
    s: &Stage,
    entry: Option<&super::lock::Entry>,
    spec_hash: &str,
    fingerprint: &str,
) -> Option<Reason> {
    let dir = stage_dir(cur, root, &s.name);
    match entry {
        None => Some(Reason::New),
        Some(e) if e.spec_hash != spec_hash => Some(Reason::Changed),
        Some(e) if e.fingerprint != fingerprint => Some(Reason::ParentChanged),
        Some(e) if e.outcome == Outcome::Incomplete => {
            if dir.join("latest.safetensors").exists() {
                Some(Reason::Incomplete)
            } else {
                Some(Reason::IncompleteNoLatest)
            }
        }
        Some(e) => {
            let fin = dir.join("final.safetensors");
            if !fin.exists() {
                Some(Reason::CheckpointMissing)
            } else if file_hash(&fin).ok() != e.checkpoint_hash {
                Some(Reason::CheckpointModified)
            } else if parent_checkpoint_path(cur, root, s)
                .is_some_and(|pf| file_hash(&pf).ok() != e.parent_checkpoint_hash)
            {
                Some(Reason::ParentCheckpointChanged)
            } else {
                None
            }
        }
    }
}

/// Fingerprints and statuses of every stage, in dependency order. Reads files only.
/// `provided`: statuses of stages that another run trains (a sweep trial's ancestors),
/// taken as they are instead of from this lock.
pub fn plan(
    cur: &Curriculum,
    lock: &Lock,
    sel: &Selection,
    root: &Path,
    provided: &BTreeMap<String, Status>,
) -> anyhow::Result<Vec<Planned>> {
    sel.check(cur)?;
    let selected = sel.stages(cur);
    // The stages a selected stage depends on.
    let needed: BTreeSet<&str> = selected
        .iter()
        .flatten()
        .filter_map(|x| cur.stage(x))
        .flat_map(|st| st.deps().map(String::as_str))
        .collect();
    let mut forced: BTreeSet<&str> = sel.force.iter().map(String::as_str).collect();
    if let Some(f) = &sel.from {
        forced.insert(f);
    }
    let mut statuses: BTreeMap<String, Status> = BTreeMap::new();
    let mut out: Vec<Planned> = Vec::new();
    for (name, spec_hash, fingerprint) in fingerprints(cur) {
        let s = cur.stage(&name).expect("stage");
        if let Some(st) = provided.get(&name) {
            statuses.insert(name.clone(), st.clone());
            out.push(Planned {
                name,
                fingerprint,
                spec_hash,
                status: st.clone(),
            });
            continue;
        }
        let entry = lock.stages.get(&name);
        let mut reason: Option<Reason> = None;
        let mut blocked: Option<String> = None;
        for d in s.deps() {
            match statuses.get(d) {
                Some(Status::WouldRun(_)) => reason = Some(Reason::ParentRerun(d.clone())),
                Some(Status::Blocked(p)) => blocked = Some(p.clone()),
                Some(Status::UpToDate(Outcome::UntilNotMet)) if !sel.keep_going => {
                    blocked = Some(d.clone())
                }
                _ => {}
            }
        }
        if forced.contains(name.as_str()) {
            reason = Some(Reason::Forced);
        }
        if reason.is_none() {
            reason = reason_from_lock(cur, root, s, entry, &spec_hash, &fingerprint);
        }
        let in_selection = selected.as_ref().is_none_or(|sel| sel.contains(&name));
        let status = match (reason, blocked) {
            (_, Some(p)) if in_selection => Status::Blocked(p),
            (Some(r), None) if in_selection => Status::WouldRun(r),
            (Some(r), _) => {
                // Not selected but out of date: fine unless a selected stage needs it.
                if needed.contains(name.as_str()) {
                    return Err(crate::error::bad_input(format!(
                        "stage `{name}` is not up to date ({r}) but a selected stage needs it; run it first or drop --only/--from"
                    )));
                }
                Status::Skipped
            }
            (None, _) => Status::UpToDate(entry.map(|e| e.outcome).unwrap_or(Outcome::Done)),
        };
        statuses.insert(name.clone(), status.clone());
        out.push(Planned {
            name,
            fingerprint,
            spec_hash,
            status,
        });
    }
    Ok(out)
}

/// The plan of every stage of `cur` against its lock, nothing selected or forced (for
/// `dag`, `inspect`, `status`).
pub fn plan_from_lock(cur: &Curriculum, root: &Path) -> anyhow::Result<(Lock, Vec<Planned>)> {
    let lock = Lock::load(&curriculum_dir(cur, root).join("curriculum.lock"))?;
    let planned = plan(cur, &lock, &Selection::default(), root, &BTreeMap::new())?;
    Ok((lock, planned))
}
