//! `curriculum run`: bring every stage up to date, the way a build tool would.
//!
//! Each stage has a fingerprint (hash of its resolved spec, its parents' fingerprints,
//! its seed, the format version and the hand's files). The lock file records per stage
//! the fingerprint, the checkpoint hash and the outcome; a stage whose fingerprint and
//! checkpoint match is skipped, a change reruns it and everything downstream.
use super::lock::{Entry, Lock, Outcome};
use super::nets;
use super::spec::{Curriculum, EvalSpec, Stage, StageKind};
use crate::checkpoint::{file_hash, hex, Checkpoint, Expect, Metadata, FORMAT_VERSION};
use crate::env::GraspEnv;
use crate::metrics::{CsvWriter, MovingRate, Row};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Greedy episodes of the closing evaluation of a stage without `eval` (issue 12).
pub const CLOSING_EVAL_EPISODES: u64 = 50;

/// Set by Ctrl-C / SIGTERM, or by a failing stage; training loops stop at the next step
/// and write `latest`.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// The message of a panic payload (`&str` or `String`), for the error that replaces it.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

/// Install the Ctrl-C / SIGTERM handler once.
pub fn install_interrupt_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                eprintln!("\nsecond interrupt: exiting now (the last checkpoint is intact)");
                std::process::exit(130);
            }
            eprintln!("\ninterrupt: stopping after the current step; each running stage resumes from its latest.safetensors, written at its last checkpoint or evaluation boundary ...");
        });
    });
}

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub dry_run: bool,
    pub force: Vec<String>,
    /// `--only` (repeatable); empty selects every stage.
    pub only: Vec<String>,
    pub from: Option<String>,
    pub jobs: usize,
    pub keep_going: bool,
    /// Where curricula write: `<root>/<curriculum>/<stage>/`.
    pub root: PathBuf,
    /// A progress display shared by concurrent runs (seeds); None: the run makes its own.
    pub multi: Option<MultiProgress>,
    /// This process is one job of a distributed run (`curriculum job`, e.g. under Slurm):
    /// other jobs train other stages of the same folder at the same time, maybe on other
    /// machines. So no `.run.pid` guard over the folder, and only the selected stage's
    /// own stale temp files are removed (a PID from another machine means nothing here).
    pub job: bool,
    /// Stage runs at once, shared with concurrent runs (the seeds of `run --seeds`), and
    /// this run's rank among them (its seed's place in the list): a stage starts only
    /// when it gets one of these slots as well as one of `jobs`. The caller `leave`s the
    /// rank when the run returns, however it ends (see `Slots::expect`).
    pub slots: Option<(Arc<Slots>, usize)>,
}

/// A counting semaphore over stage runs, shared by the concurrent `run` calls of a
/// multi-seed run, so that every seed's independent stages (DAG branches) fill the
/// `--jobs` slots, not only one stage per seed. A free slot goes to the waiting run of
/// the lowest rank (the first seed) first, so the seeds' chains finish in order.
#[derive(Debug)]
pub struct Slots {
    /// Free slots, and the ranks of the runs that found none.
    state: Mutex<(usize, BTreeSet<usize>)>,
    freed: std::sync::Condvar,
}

impl Slots {
    pub fn new(n: usize) -> Arc<Slots> {
        Arc::new(Slots {
            state: Mutex::new((n.max(1), BTreeSet::new())),
            freed: std::sync::Condvar::new(),
        })
    }

    /// Take a slot for the run of `rank`, unless none is free or a lower rank waits.
    fn try_take(&self, rank: usize) -> bool {
        let mut st = self.state.lock().expect("slots");
        let (free, waiting) = &mut *st;
        if *free > 0 && waiting.iter().next().is_none_or(|&w| w >= rank) {
            *free -= 1;
            waiting.remove(&rank);
            true
        } else {
            waiting.insert(rank);
            false
        }
    }

    /// Count `ranks` as waiting before their runs start, so the first slots go to the
    /// lowest ranks and not to whichever run finished planning first. Every such rank must
    /// `leave` once its run ends, whether or not it took a slot.
    pub fn expect(&self, ranks: impl IntoIterator<Item = usize>) {
        self.state.lock().expect("slots").1.extend(ranks);
    }

    /// The run of `rank` waits for no slot (it looks again, or it ended).
    pub fn leave(&self, rank: usize) {
        if self.state.lock().expect("slots").1.remove(&rank) {
            self.freed.notify_all();
        }
    }

    fn give(&self) {
        self.state.lock().expect("slots").0 += 1;
        self.freed.notify_all();
    }

    /// Wait until a slot is free for `rank`, at most `d` (the caller re-checks STOP and
    /// tries).
    fn wait(&self, rank: usize, d: std::time::Duration) {
        let st = self.state.lock().expect("slots");
        let _ = self.freed.wait_timeout_while(st, d, |(free, waiting)| {
            *free == 0 || waiting.iter().next().is_some_and(|&w| w < rank)
        });
    }
}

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

#[derive(Debug, Clone)]
pub struct Planned {
    pub name: String,
    pub fingerprint: String,
    pub spec_hash: String,
    pub status: Status,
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

/// `<root>/<name>/`, or `<root>/<name>/seed-<n>/` for one seed of a multi-seed run.
pub fn curriculum_dir(cur: &Curriculum, root: &Path) -> PathBuf {
    match &cur.seed_dir {
        Some(d) => root.join(&cur.name).join(d),
        None => root.join(&cur.name),
    }
}

pub fn stage_dir(cur: &Curriculum, root: &Path, stage: &str) -> PathBuf {
    curriculum_dir(cur, root).join(stage)
}

/// All dependencies of a stage (weights parent + ordering).
pub fn deps(s: &Stage) -> Vec<String> {
    s.parent.iter().chain(&s.after).cloned().collect()
}

fn topo(cur: &Curriculum) -> Vec<String> {
    let g = super::dag::Graph::from_deps(
        &cur.stages
            .iter()
            .map(|s| (s.name.clone(), deps(s)))
            .collect::<Vec<_>>(),
    );
    g.topo_order()
}

/// The stages `--only` (each given) or `--from` (it and everything downstream) select;
/// `None` when neither is given, i.e. every stage. `--only` wins over `--from`.
fn selection(cur: &Curriculum, opts: &RunOptions) -> Option<BTreeSet<String>> {
    if !opts.only.is_empty() {
        return Some(opts.only.iter().cloned().collect());
    }
    opts.from.as_ref().map(|f| {
        let mut s = descendants(cur, f);
        s.insert(f.clone());
        s
    })
}

fn descendants(cur: &Curriculum, name: &str) -> BTreeSet<String> {
    let g = super::dag::Graph::from_deps(
        &cur.stages
            .iter()
            .map(|s| (s.name.clone(), deps(s)))
            .collect::<Vec<_>>(),
    );
    g.descendants(name).into_iter().collect()
}

/// Every stage's (name, spec hash, fingerprint), in dependency order: what the lock
/// compares to decide whether a stage is up to date. Reads the hand files only.
pub fn fingerprints(cur: &Curriculum) -> Vec<(String, String, String)> {
    let hh = hand_hash(cur);
    let mut fps: BTreeMap<String, String> = BTreeMap::new();
    let mut out = Vec::new();
    for name in topo(cur) {
        let s = cur.stage(&name).expect("stage");
        let spec_hash = sha(&serde_json::json!({"stage": s, "hand": cur.hand.name()}));
        let dep_fps: Vec<&String> = deps(s).iter().map(|d| &fps[d]).collect();
        let mut fp = serde_json::json!({
            "format_version": FORMAT_VERSION,
            "spec": spec_hash,
            "seed": s.seed,
            "deps": dep_fps,
            "hand_files": hh,
        });
        // Session 6: a `per_object` evaluation takes the objects in turn (it drew them at
        // random before), so its stages ran another evaluation and their best differs.
        // Session 7: each evaluation env plays a fixed share of the episodes, so every
        // object gets exactly its share (`"equal_shares"`; `true` was session 6's split).
        if matches!(&s.kind, StageKind::Train { train, .. } if train.eval.as_ref().is_some_and(|e| e.per_object))
        {
            fp["per_object_in_turn"] = "equal_shares".into();
        }
        let fingerprint = sha(&fp);
        fps.insert(name.clone(), fingerprint.clone());
        out.push((name, spec_hash, fingerprint));
    }
    out
}

/// Fingerprints and statuses of every stage, in dependency order. Reads files only.
pub fn plan(cur: &Curriculum, lock: &Lock, opts: &RunOptions) -> anyhow::Result<Vec<Planned>> {
    for s in opts.force.iter().chain(&opts.only).chain(&opts.from) {
        if cur.stage(s).is_none() {
            return Err(crate::commands::bad_input(format!(
                "{}: no stage `{s}` (stages: {})",
                cur.path.display(),
                cur.stage_names()
            )));
        }
    }
    let mut out: Vec<Planned> = Vec::new();
    let selected = selection(cur, opts);
    let mut forced: BTreeSet<String> = opts.force.iter().cloned().collect();
    if let Some(f) = &opts.from {
        forced.insert(f.clone());
    }
    for (name, spec_hash, fingerprint) in fingerprints(cur) {
        let name = &name;
        let s = cur.stage(name).expect("stage");
        let dir = stage_dir(cur, &opts.root, name);
        let entry = lock.stages.get(name);
        let status_of = |n: &str| out.iter().find(|p| p.name == n).map(|p| p.status.clone());
        let mut reason: Option<Reason> = None;
        let mut blocked: Option<String> = None;
        for d in deps(s) {
            match status_of(&d) {
                Some(Status::WouldRun(_)) => reason = Some(Reason::ParentRerun(d.clone())),
                Some(Status::Blocked(p)) => blocked = Some(p),
                Some(Status::UpToDate(Outcome::UntilNotMet)) if !opts.keep_going => {
                    blocked = Some(d.clone())
                }
                _ => {}
            }
        }
        if forced.contains(name) {
            reason = Some(Reason::Forced);
        }
        if reason.is_none() {
            reason = match entry {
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
                    } else if parent_checkpoint_path(cur, &opts.root, s)
                        .is_some_and(|pf| file_hash(&pf).ok() != e.parent_checkpoint_hash)
                    {
                        Some(Reason::ParentCheckpointChanged)
                    } else {
                        None
                    }
                }
            };
        }
        let in_selection = selected.as_ref().is_none_or(|sel| sel.contains(name));
        let status = match (reason, blocked) {
            (_, Some(p)) if in_selection => Status::Blocked(p),
            (Some(r), None) if in_selection => Status::WouldRun(r),
            (Some(r), _) => {
                // Not selected but out of date: fine unless a selected stage needs it.
                let needed = selected.as_ref().is_some_and(|sel| {
                    sel.iter()
                        .any(|x| cur.stage(x).is_some_and(|st| deps(st).contains(name)))
                });
                if needed {
                    return Err(crate::commands::bad_input(format!(
                        "stage `{name}` is not up to date ({r}) but a selected stage needs it; run it first or drop --only/--from"
                    )));
                }
                Status::Skipped
            }
            (None, _) => Status::UpToDate(entry.map(|e| e.outcome).unwrap_or(Outcome::Done)),
        };
        out.push(Planned {
            name: name.clone(),
            fingerprint,
            spec_hash,
            status,
        });
    }
    Ok(out)
}

/// What a finished run reports.
#[derive(Debug, Default)]
pub struct RunReport {
    pub trained: Vec<String>,
    pub up_to_date: Vec<String>,
    pub until_not_met: Vec<String>,
    pub blocked: Vec<String>,
    pub interrupted: Option<String>,
}

struct Shared<'a> {
    cur: &'a Curriculum,
    opts: &'a RunOptions,
    lock: Mutex<Lock>,
    lock_path: PathBuf,
    multi: MultiProgress,
    tty: bool,
}

impl Shared<'_> {
    fn log(&self, msg: &str) {
        let msg = match &self.cur.seed_dir {
            Some(d) => format!("[{d}] {msg}"),
            None => msg.to_string(),
        };
        if self.tty {
            self.multi.println(&msg).ok();
        } else {
            println!("{msg}");
        }
    }
    /// A stage's name as shown in progress lines (`seed-3/e8` in a multi-seed run).
    fn tag(&self, stage: &str) -> String {
        sh_tag(self.cur, stage)
    }
    /// Merge a stage's entry into the lock file on disk (under its file lock: other
    /// processes may be recording other stages), and into this run's copy.
    fn record(&self, name: &str, e: Entry) -> anyhow::Result<()> {
        let mut l = self.lock.lock().expect("lock mutex");
        let written = Lock::record(&self.lock_path, &self.cur.name, FORMAT_VERSION, name, e)?;
        *l = written;
        Ok(())
    }
}

enum StageResult {
    Finished(Outcome),
    Interrupted,
}

/// Run the curriculum. Returns the report; errors are fatal problems (bad input,
/// simulation failure) with nothing half-written under a final name.
pub fn run(cur: &Curriculum, opts: &RunOptions) -> anyhow::Result<RunReport> {
    let cdir = curriculum_dir(cur, &opts.root);
    let lock_path = cdir.join("curriculum.lock");
    let lock = Lock::load(&lock_path)?;
    let planned = plan(cur, &lock, opts)?;
    let selected = selection(cur, opts);
    let tty = std::io::stdout().is_terminal();
    let mut report = RunReport::default();
    for p in &planned {
        match &p.status {
            Status::UpToDate(o) => {
                report.up_to_date.push(p.name.clone());
                // With --only/--from, only the selected stages decide the exit code.
                if *o == Outcome::UntilNotMet
                    && selected.as_ref().is_none_or(|sel| sel.contains(&p.name))
                {
                    report.until_not_met.push(p.name.clone());
                }
            }
            Status::Blocked(_) => report.blocked.push(p.name.clone()),
            _ => {}
        }
    }
    let to_run: Vec<&Planned> = planned
        .iter()
        .filter(|p| matches!(p.status, Status::WouldRun(_)))
        .collect();
    for p in &planned {
        println!("  {:<24} {}", sh_tag(cur, &p.name), p.status);
    }
    if opts.dry_run {
        return Ok(report);
    }
    if to_run.is_empty() {
        println!("every stage is up to date; nothing to train");
        return Ok(report);
    }
    std::fs::create_dir_all(&cdir).map_err(|e| {
        crate::commands::bad_input(format!(
            "{}: cannot create the checkpoint folder: {e}",
            cdir.display()
        ))
    })?;
    let _guard = if opts.job {
        for p in &to_run {
            remove_stale_temp_files(&stage_dir(cur, &opts.root, &p.name));
        }
        None
    } else {
        let g = RunGuard::acquire(&cdir)?;
        remove_stale_temp_files(&cdir);
        Some(g)
    };
    install_interrupt_handler();
    let shared = Shared {
        cur,
        opts,
        lock: Mutex::new(lock),
        lock_path,
        multi: opts.multi.clone().unwrap_or_else(|| {
            MultiProgress::with_draw_target(if tty {
                indicatif::ProgressDrawTarget::stderr()
            } else {
                indicatif::ProgressDrawTarget::hidden()
            })
        }),
        tty,
    };
    let overall = shared.multi.add(ProgressBar::new(to_run.len() as u64));
    overall.set_style(
        ProgressStyle::with_template("{prefix:.bold} [{bar:30}] {pos}/{len} stages {msg}")
            .expect("template")
            .progress_chars("=> "),
    );
    overall.set_prefix(match &cur.seed_dir {
        Some(d) => format!("{} {d}", cur.name),
        None => cur.name.clone(),
    });
    let jobs = opts.jobs.max(1);
    let mut pending: Vec<&Planned> = to_run.clone();
    let mut finished: BTreeMap<String, Outcome> = BTreeMap::new();
    let mut blocked: BTreeSet<String> = BTreeSet::new();
    let mut error: Option<anyhow::Error> = None;
    let running_names: Mutex<BTreeSet<String>> = Mutex::new(BTreeSet::new());
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::channel::<(String, anyhow::Result<StageResult>)>();
        let mut running = 0usize;
        loop {
            // Start every ready stage, up to `jobs` (and the shared slots).
            let mut starved = false;
            if error.is_none() && report.interrupted.is_none() && !STOP.load(Ordering::SeqCst) {
                let mut i = 0;
                while i < pending.len() && running < jobs {
                    let p = pending[i];
                    let s = cur.stage(&p.name).expect("stage");
                    let deps_ready = deps(s).iter().all(|d| {
                        finished.contains_key(d)
                            || !pending.iter().any(|q| &q.name == d)
                                && !running_names.lock().expect("m").contains(d)
                    });
                    let dep_failed = deps(s).iter().any(|d| {
                        blocked.contains(d)
                            || (finished.get(d) == Some(&Outcome::UntilNotMet) && !opts.keep_going)
                    });
                    if dep_failed {
                        blocked.insert(p.name.clone());
                        report.blocked.push(p.name.clone());
                        shared.log(&format!(
                            "{}: blocked (a parent did not reach its `until`)",
                            p.name
                        ));
                        pending.remove(i);
                        continue;
                    }
                    if deps_ready {
                        if opts
                            .slots
                            .as_ref()
                            .is_some_and(|(sl, rank)| !sl.try_take(*rank))
                        {
                            starved = true;
                            break;
                        }
                        pending.remove(i);
                        running += 1;
                        running_names.lock().expect("m").insert(p.name.clone());
                        let tx = tx.clone();
                        let sh = &shared;
                        scope.spawn(move || {
                            // A panic inside a stage must end the run with an error, never
                            // leave the loop below waiting for a report that cannot come.
                            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                                run_stage(sh, s, p)
                            }))
                            .unwrap_or_else(|payload| {
                                Err(anyhow::anyhow!("panicked: {}", panic_message(&*payload)))
                            });
                            if let Some((sl, _)) = &opts.slots {
                                sl.give();
                            }
                            let _ = tx.send((p.name.clone(), r));
                        });
                    } else {
                        i += 1;
                    }
                }
            }
            // This run waits for a slot only while a ready stage of it found none (it stays
            // counted from its failed `try_take` until it takes one, so no higher rank can
            // slip in between).
            if let Some((sl, rank)) = &opts.slots {
                if !starved {
                    sl.leave(*rank);
                }
            }
            // A ready stage waiting for a slot another seed's run holds: wait for one,
            // and look again (while this run's own stages go on).
            let slot_wait = std::time::Duration::from_millis(200);
            if running == 0 {
                match &opts.slots {
                    Some((sl, rank)) if starved && !STOP.load(Ordering::SeqCst) => {
                        sl.wait(*rank, slot_wait);
                        continue;
                    }
                    _ => break,
                }
            }
            // Every spawned stage sends exactly once (panics included, see above).
            let got = if starved {
                rx.recv_timeout(slot_wait)
            } else {
                rx.recv()
                    .map_err(|_| std::sync::mpsc::RecvTimeoutError::Disconnected)
            };
            let (name, r) = match got {
                Ok(x) => x,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    error.get_or_insert_with(|| {
                        anyhow::anyhow!("a stage thread ended without a report")
                    });
                    break;
                }
            };
            running -= 1;
            running_names.lock().expect("m").remove(&name);
            overall.inc(1);
            match r {
                Ok(StageResult::Finished(o)) => {
                    if o == Outcome::UntilNotMet {
                        report.until_not_met.push(name.clone());
                    }
                    report.trained.push(name.clone());
                    finished.insert(name, o);
                }
                Ok(StageResult::Interrupted) => report.interrupted = Some(name),
                Err(e) => {
                    if error.is_none() {
                        shared.log(&format!("{name}: failed: {e:#}"));
                        error = Some(e.context(format!("stage `{name}` failed")));
                        // Stop the stages still running: each writes latest.safetensors and
                        // stays resumable, as after Ctrl-C (the process ends after `run`).
                        STOP.store(true, Ordering::SeqCst);
                    }
                }
            }
        }
    });
    overall.finish_and_clear();
    if let Some(e) = error {
        return Err(e);
    }
    Ok(report)
}

fn sh_tag(cur: &Curriculum, stage: &str) -> String {
    match &cur.seed_dir {
        Some(d) => format!("{d}/{stage}"),
        None => stage.to_string(),
    }
}

/// One `run` per curriculum folder at a time: `<dir>/.run.pid` is created exclusively and
/// removed when the run ends. A file left by a process that no longer exists is taken over.
pub struct RunGuard {
    path: PathBuf,
}

impl RunGuard {
    pub fn acquire(dir: &Path) -> anyhow::Result<RunGuard> {
        RunGuard::acquire_file(&dir.join(".run.pid"), |pid| {
            format!(
                "{}: another `curriculum run` (pid {pid}) is training this curriculum; wait for it or stop it",
                dir.display()
            )
        })
    }

    /// Create `path` exclusively, holding this process's PID and start time; a file left
    /// by a process that no longer lives is taken over. `busy(pid)` is the exit-2 message
    /// when a live process holds it.
    pub fn acquire_file(path: &Path, busy: impl Fn(&str) -> String) -> anyhow::Result<RunGuard> {
        let path = path.to_path_buf();
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    let me = std::process::id().to_string();
                    writeln!(f, "{me} {}", process_start(&me).unwrap_or_default())?;
                    return Ok(RunGuard { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if let Some(pid) = live_holder(&path) {
                        return Err(crate::commands::bad_input(busy(&pid)));
                    }
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(anyhow::anyhow!("{}: {e}", path.display())),
            }
        }
        Err(anyhow::anyhow!(
            "{}: could not take the lock",
            path.display()
        ))
    }
}

/// The PID in a `.run.pid` file if that process is alive and, where the file recorded
/// it, started at the same time (a reused PID after a SIGKILL is another process).
fn live_holder(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut it = text.split_whitespace();
    let pid = it.next()?.to_string();
    let started = it.next();
    let alive = Path::new(&format!("/proc/{pid}")).exists()
        && started.is_none_or(|s| process_start(&pid).as_deref() == Some(s));
    alive.then_some(pid)
}

/// A process's start time (clock ticks since boot, field 22 of /proc/PID/stat).
fn process_start(pid: &str) -> Option<String> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) may hold spaces: count fields after its closing paren.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(19).map(String::from)
}

impl Drop for RunGuard {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

fn bar(sh: &Shared, name: &str, len: u64) -> ProgressBar {
    let b = sh.multi.add(ProgressBar::new(len));
    b.set_style(
        ProgressStyle::with_template("  {prefix:<20} [{bar:25}] {pos}/{len} ep {msg}")
            .expect("template")
            .progress_chars("=> "),
    );
    b.set_prefix(sh.tag(name));
    b
}

/// Temp files (`.NAME.tmp-PID`) that a killed process left in the curriculum folder and
/// its stage folders: removed when their PID is not a live process.
fn remove_stale_temp_files(cdir: &Path) {
    let mut dirs = vec![cdir.to_path_buf()];
    if let Ok(rd) = std::fs::read_dir(cdir) {
        dirs.extend(rd.flatten().map(|e| e.path()).filter(|p| p.is_dir()));
    }
    for d in dirs {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(pid) = name
                .strip_prefix('.')
                .and_then(|n| n.rsplit_once(".tmp-"))
                .map(|(_, pid)| pid.to_string())
            else {
                continue;
            };
            let dead = pid.parse::<u32>().is_ok_and(|p| {
                p != std::process::id() && !Path::new(&format!("/proc/{p}")).exists()
            });
            if dead {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

fn run_stage(sh: &Shared, s: &Stage, p: &Planned) -> anyhow::Result<StageResult> {
    let dir = stage_dir(sh.cur, &sh.opts.root, &s.name);
    std::fs::create_dir_all(&dir)?;
    crate::checkpoint::write_atomic(
        &dir.join("stage.yaml"),
        serde_yaml::to_string(s)?.as_bytes(),
        true,
    )?;
    match &s.kind {
        StageKind::Graft(g) => run_graft(sh, s, p, g, &dir),
        StageKind::Train { .. } => run_train(sh, s, p, &dir),
    }
}

/// The parent checkpoint a stage starts from: the parent's `best.safetensors` or
/// `final.safetensors`, as the stage's `parent_checkpoint` says.
pub fn parent_checkpoint_path(cur: &Curriculum, root: &Path, s: &Stage) -> Option<PathBuf> {
    s.parent
        .as_ref()
        .map(|p| stage_dir(cur, root, p).join(s.parent_checkpoint.file()))
}

fn parent_file(sh: &Shared, s: &Stage) -> Option<PathBuf> {
    parent_checkpoint_path(sh.cur, &sh.opts.root, s)
}

fn run_graft(
    sh: &Shared,
    s: &Stage,
    p: &Planned,
    g: &super::spec::GraftSpec,
    dir: &Path,
) -> anyhow::Result<StageResult> {
    let t0 = Instant::now();
    let src = parent_file(sh, s).expect("graft has a parent");
    let parent = Checkpoint::load_expect(
        &src,
        &Expect {
            hand: Some(sh.cur.hand.name()),
            ..Default::default()
        },
    )?;
    let parent_hash = file_hash(&src)?;
    let plan = crate::surgery::Plan {
        add: g.add.clone(),
        remove: g.remove.clone(),
        init: g.init,
        widen: g.widen.iter().map(|(a, b)| (*a, *b)).collect(),
        seed: s.seed,
        by: format!("stage {}", s.name),
        parent_hash: Some(parent_hash.clone()),
    };
    let mut ck = crate::surgery::apply(&parent, &sh.cur.hand, &plan)?;
    ck.meta.stage = Some(s.name.clone());
    ck.meta.curriculum = Some(sh.cur.name.clone());
    ck.meta.stage_fingerprint = Some(p.fingerprint.clone());
    ck.meta.created_at = crate::checkpoint::now_rfc3339();
    let fin = dir.join("final.safetensors");
    ck.save(&fin, true)?;
    let added: Vec<String> = ck.meta.lineage[parent.meta.lineage.len()..]
        .iter()
        .map(|e| {
            format!(
                "{} {}",
                e.op,
                e.finger
                    .clone()
                    .unwrap_or_else(|| format!("layer {}", e.layer.unwrap_or(0)))
            )
        })
        .collect();
    sh.log(&format!(
        "{}: graft {} ({} -> {} inputs, {} -> {} outputs)",
        s.name,
        added.join(", "),
        parent.meta.layout.n_inputs(),
        ck.meta.layout.n_inputs(),
        parent.meta.layout.n_outputs(),
        ck.meta.layout.n_outputs()
    ));
    sh.record(
        &s.name,
        Entry {
            fingerprint: p.fingerprint.clone(),
            spec_hash: p.spec_hash.clone(),
            outcome: Outcome::Done,
            checkpoint_hash: Some(file_hash(&fin)?),
            parent_checkpoint_hash: Some(parent_hash),
            parent_checkpoint: Some(s.parent_checkpoint.name().to_string()),
            greedy_success: None,
            best_episode: None,
            best_checkpoint_hash: None,
            episodes: ck.meta.episodes,
            steps: ck.meta.steps,
            success_rate: ck.meta.success_rate,
            reached_at: None,
            seconds: t0.elapsed().as_secs_f64(),
            updated_at: crate::checkpoint::now_rfc3339(),
        },
    )?;
    Ok(StageResult::Finished(Outcome::Done))
}

/// Build the stage's envs (each seeded from the stage seed, its index and the first
/// episode, so a resumed run draws fresh episodes).
pub fn build_envs(
    hand: &crate::hand::Hand,
    fingers: &[String],
    task: &crate::env::Task,
    n: usize,
    seed: u64,
    first_episode: u64,
) -> anyhow::Result<Vec<GraspEnv>> {
    let model = Arc::new(hand.load_model()?);
    (0..n)
        .map(|i| {
            let env_seed = seed
                ^ (0x9e37_79b9_7f4a_7c15u64.wrapping_mul(i as u64 + 1))
                ^ first_episode.rotate_left(32);
            GraspEnv::new(hand, model.clone(), fingers, task, env_seed).map_err(anyhow::Error::from)
        })
        .collect()
}

fn run_train(sh: &Shared, s: &Stage, p: &Planned, dir: &Path) -> anyhow::Result<StageResult> {
    let StageKind::Train {
        task,
        agent: cfg,
        train,
        ..
    } = &s.kind
    else {
        unreachable!()
    };
    let t0 = Instant::now();
    let hand = &sh.cur.hand;
    let layout = hand.layout(
        &s.fingers,
        &crate::hand::ObsOptions {
            touch_only: task.touch_only,
        },
        task.ops,
    )?;
    let latest = dir.join("latest.safetensors");
    let fin = dir.join("final.safetensors");
    let metrics_path = dir.join("metrics.csv");
    let entry = sh.lock.lock().expect("m").stages.get(&s.name).cloned();
    let want = Expect {
        layout: Some(&layout),
        hidden: Some(&s.hidden),
        hand: Some(hand.name()),
    };
    // Resume an interrupted run of the same stage, or start from the parent / scratch.
    let resume = matches!(
        &p.status,
        Status::WouldRun(super::runner::Reason::Incomplete)
    ) && entry
        .as_ref()
        .is_some_and(|e| e.fingerprint == p.fingerprint)
        && latest.exists();
    let replay_path = dir.join("latest.replay");
    let mut resumed_state: Option<nets::ResumeState> = None;
    let (mut agent, mut meta, first_episode, parent_hash) = if resume {
        let ck = Checkpoint::load_expect(&latest, &want)?;
        let first = nets::next_episode(&ck);
        let mut agent = nets::agent_from(&ck, cfg.clone(), layout.clone(), s.seed, true)?;
        resumed_state = nets::resume_state(&ck);
        // The replay memory saved with latest (same hash): the resume is then exact.
        let want_hash = resumed_state.as_ref().and_then(|r| r.replay_sha256.clone());
        let restored = match (&want_hash, std::fs::read(&replay_path)) {
            (Some(h), Ok(bytes)) if &hex(&Sha256::digest(&bytes)) == h => agent
                .replay_mut()
                .restore(&bytes)
                .map(|_| true)
                .unwrap_or(false),
            _ => false,
        };
        sh.log(&format!(
            "{}: resuming from latest.safetensors at episode {first}{}",
            s.name,
            if restored {
                " (replay memory restored)"
            } else {
                " (no matching replay memory: it starts empty, so the resume is not exact)"
            }
        ));
        let ph = entry.and_then(|e| e.parent_checkpoint_hash);
        (agent, ck.meta, first, ph)
    } else if let Some(src) = parent_file(sh, s) {
        let parent = Checkpoint::load_expect(
            &src,
            &Expect {
                hand: Some(hand.name()),
                ..Default::default()
            },
        )?;
        let ph = file_hash(&src)?;
        let grafted = crate::surgery::graft_to_fingers(
            &parent,
            hand,
            &s.fingers,
            crate::surgery::Init::Copy,
            &format!("loader {}", s.name),
            Some(ph.clone()),
        )?;
        if grafted.is_some() {
            sh.log(&format!(
                "{}: the loader grafted the parent's [{}] to [{}] (init copy)",
                s.name,
                parent.meta.fingers.join(", "),
                s.fingers.join(", ")
            ));
        }
        let ck = grafted.unwrap_or(parent);
        let diffs = want.diff(&ck.meta);
        if !diffs.is_empty() {
            anyhow::bail!(
                "{}: parent checkpoint does not fit this stage:\n  {}",
                src.display(),
                diffs.join("\n  ")
            );
        }
        let agent = nets::agent_from(&ck, cfg.clone(), layout.clone(), s.seed, false)?;
        let mut meta = ck.meta.clone();
        meta.parent_hash = Some(ph.clone());
        meta.episodes = 0;
        meta.steps = 0;
        meta.updates = 0;
        (agent, meta, 0, Some(ph))
    } else {
        let agent = crate::agent::Agent::new(cfg.clone(), layout.clone(), s.seed)?;
        let meta = Metadata::new(
            layout.clone(),
            s.hidden.clone(),
            hand.name(),
            s.fingers.clone(),
        );
        (agent, meta, 0, None)
    };
    meta.stage = Some(s.name.clone());
    meta.curriculum = Some(sh.cur.name.clone());
    meta.stage_fingerprint = Some(p.fingerprint.clone());
    meta.task = serde_json::to_value(task).ok();
    meta.fingers = s.fingers.clone();
    meta.layout = layout.clone();
    // Metrics continue from the resume point (rows after it were never checkpointed).
    let rows = crate::metrics::truncate_csv(&metrics_path, first_episode)?;
    let best_path = dir.join("best.safetensors");
    if !resume && best_path.exists() {
        // A best checkpoint of an earlier (different) run of this stage is not ours.
        std::fs::remove_file(&best_path)?;
    }
    if !resume {
        // Nor is an earlier run's `latest`: a fresh start interrupted before its first
        // checkpoint would otherwise be resumed from it (seen in a sweep: a changed
        // trial, stopped at episode 0, then "resumed" at the old run's episode 557).
        for stale in [&latest, &replay_path] {
            if stale.exists() {
                std::fs::remove_file(stale)?;
            }
        }
    }
    let until = train.until.clone();
    let window = until.as_ref().map(|u| u.window).unwrap_or(100);
    let mut rate = MovingRate::new(window);
    // The training-rate half of `until`: a full window at or above the target rate.
    let rate_met = |rate: &MovingRate| {
        until
            .as_ref()
            .and_then(|u| u.success_rate)
            .is_some_and(|t| rate.full() && rate.rate() >= t)
    };
    // The greedy half: the latest periodic evaluation at or above the target.
    let greedy_met = |g: Option<f64>| {
        until
            .as_ref()
            .and_then(|u| u.greedy_success)
            .is_some_and(|t| g.is_some_and(|g| g >= t))
    };
    // `reached_at` counts finished episodes (in the order they finished) until `until`
    // first held, the same count `metrics.csv`'s rows give.
    let mut reached_at = None;
    let mut finished_count = 0u64;
    let mut last_greedy: Option<f64> = None;
    for r in &rows {
        rate.push(r.metrics.success);
        finished_count += 1;
        if r.greedy_success.is_some() {
            last_greedy = r.greedy_success;
        }
        if reached_at.is_none() && (rate_met(&rate) || greedy_met(r.greedy_success)) {
            reached_at = Some(finished_count);
        }
    }
    // The best greedy evaluation so far: (success rate, episodes trained), from the best
    // checkpoint a resumed run left.
    let mut best: Option<(f64, u64)> = if resume && best_path.exists() {
        Checkpoint::load(&best_path)
            .ok()
            .filter(|b| b.meta.stage_fingerprint.as_ref() == Some(&p.fingerprint))
            .and_then(|b| b.meta.greedy_success.map(|g| (g, b.meta.episodes)))
    } else {
        None
    };
    let mut csv = CsvWriter::append(&metrics_path)?;
    let mut envs = build_envs(hand, &s.fingers, task, train.envs, s.seed, first_episode)?;
    if let Some(r) = &resumed_state {
        if r.env_rngs.len() == envs.len() {
            for (e, rng) in envs.iter_mut().zip(&r.env_rngs) {
                e.set_rng_state(rng.clone());
            }
        }
    }
    // Evaluation envs: their own seeds, reset to the same seeds before every evaluation,
    // so every evaluation of the stage plays the same episodes (a fair comparison).
    let eval_seed = s.seed ^ 0x5eed_e7a1_0000_0001;
    // Without `eval`, the stage is still evaluated greedily once, when it ends
    // (CLOSING_EVAL_EPISODES episodes on its own task): its greedy success for the lock
    // and `report`. That evaluation keeps no best network.
    let closing_eval = EvalSpec {
        every: u64::MAX,
        episodes: CLOSING_EVAL_EPISODES,
        per_object: false,
        placement_radius: None,
    };
    let eval_spec = train.eval.as_ref().unwrap_or(&closing_eval);
    let mut eval_envs = {
        // The stage's task, with the object moved up to `placement_radius` where the
        // evaluation asks for it (a fixed task would give one trajectory 20 times).
        let mut t = task.clone();
        if let Some(r) = eval_spec.placement_radius {
            t.placement_radius = r;
        }
        build_envs(hand, &s.fingers, &t, train.envs, eval_seed, 0)?
    };
    let pb = bar(sh, &s.name, train.episodes);
    pb.set_position(first_episode);
    let record = |outcome: Outcome,
                  episodes: u64,
                  steps: u64,
                  success: Option<f64>,
                  ck_hash: Option<String>,
                  reached: Option<u64>,
                  best: Option<(f64, u64)>,
                  best_hash: Option<String>| {
        sh.record(
            &s.name,
            Entry {
                fingerprint: p.fingerprint.clone(),
                spec_hash: p.spec_hash.clone(),
                outcome,
                checkpoint_hash: ck_hash,
                parent_checkpoint_hash: parent_hash.clone(),
                parent_checkpoint: s
                    .parent
                    .as_ref()
                    .map(|_| s.parent_checkpoint.name().to_string()),
                greedy_success: best.map(|b| b.0),
                best_episode: best.map(|b| b.1),
                best_checkpoint_hash: best_hash,
                episodes,
                steps,
                success_rate: success,
                reached_at: reached,
                seconds: t0.elapsed().as_secs_f64() + entry_seconds(sh, &s.name, resume),
                updated_at: crate::checkpoint::now_rfc3339(),
            },
        )
    };
    // A killed process leaves the lock saying `incomplete`, so the next run resumes.
    record(
        Outcome::Incomplete,
        first_episode,
        agent.counters().steps,
        None,
        None,
        reached_at,
        best,
        None,
    )?;
    let mut next = first_episode;
    let mut until_met = rate_met(&rate) || greedy_met(last_greedy);
    let mut interrupted = false;
    let steps_at_start = agent.counters().steps;
    let mut last_log = Instant::now();
    let log_every = (train.episodes / 20).max(1);
    let mut last_eval_at: Option<u64> = None;
    // Greedy evaluation of the current network; a new best is written atomically.
    let mut per_object = String::new();
    let mut evaluate = |agent: &mut crate::agent::Agent,
                        meta: &Metadata,
                        at: u64,
                        best: &mut Option<(f64, u64)>,
                        last_per_object: &mut String,
                        stoppable: bool|
     -> anyhow::Result<Option<f64>> {
        let ev = eval_spec;
        let k = eval_envs.len();
        for (i, e) in eval_envs.iter_mut().enumerate() {
            crate::env::Env::seed(e, eval_seed.wrapping_add(i as u64));
            // Scored by the worst object: every object gets the same share of episodes.
            if ev.per_object {
                crate::env::Env::take_variants_in_turn(e, i, k);
            }
        }
        // Ctrl-C during a chunk's evaluation abandons it (`None`, as without `eval`): the
        // caller goes back to the last checkpoint, so a resume evaluates there again,
        // exactly as an uninterrupted run. The stage's closing evaluation always runs to its end.
        let never = AtomicBool::new(false);
        let stop = if stoppable { &STOP } else { &never };
        // With `policy_tau` the average is the policy that is scored (and kept as best).
        agent.swap_policy();
        let scored = crate::agent::train::evaluate_or_stop(
            agent,
            &mut eval_envs,
            ev.episodes,
            train.threads,
            stop,
        );
        agent.swap_policy();
        let Some(sum) = scored? else {
            return Ok(None);
        };
        // The score: the success rate, or with `per_object` the worst object's.
        *last_per_object = sum
            .per_label
            .iter()
            .map(|(k, l)| format!("{k} {}/{}", l.successes, l.episodes))
            .collect::<Vec<_>>()
            .join(", ");
        let g = if ev.per_object {
            sum.per_label
                .values()
                .map(|l| l.successes as f64 / l.episodes.max(1) as f64)
                .fold(1.0, f64::min)
        } else {
            sum.success_rate
        };
        if train.eval.is_some() && best.is_none_or(|(b, _)| g >= b) {
            *best = Some((g, at));
            let mut m = meta.clone();
            m.episodes = at;
            m.greedy_success = Some(g);
            nets::to_checkpoint(agent, m, at).save(&best_path, true)?;
        }
        Ok(Some(g))
    };
    while next < train.episodes && !until_met && !interrupted {
        // Chunks end where a checkpoint or an evaluation is due.
        let mut chunk_end =
            (next + train.checkpoint_every - next % train.checkpoint_every).min(train.episodes);
        if let Some(ev) = &train.eval {
            chunk_end = chunk_end.min(next + ev.every - next % ev.every);
        }
        let opts = crate::agent::train::TrainOptions {
            first_episode: next,
            end_episode: chunk_end,
            threads: train.threads,
        };
        let panic_at = fault("panic", &s.name);
        // The chunk's rows are written when it ends, so that the last one can carry the
        // greedy evaluation taken after it.
        let mut chunk_rows: Vec<Row> = Vec::new();
        let summary = crate::agent::train::train_with_stop(
            &mut agent,
            &mut envs,
            &opts,
            train.episodes,
            Some(&STOP),
            |m| {
                if panic_at == Some(m.episode) {
                    panic!("injected fault (CURRICULUM_FAULT) at episode {}", m.episode);
                }
                rate.push(m.success);
                chunk_rows.push(Row {
                    metrics: m.clone(),
                    success_rate: rate.rate(),
                    greedy_success: None,
                });
                finished_count += 1;
                if reached_at.is_none() && rate_met(&rate) {
                    reached_at = Some(finished_count);
                }
                pb.inc(1);
                let sps = (m.steps - steps_at_start) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
                pb.set_message(format!(
                    "success {:>5.1}%  eps {:.3}  {:.0} steps/s{}",
                    100.0 * rate.rate(),
                    m.epsilon,
                    sps,
                    best.map(|b| format!("  best greedy {:.0}%", 100.0 * b.0))
                        .unwrap_or_default()
                ));
                if !sh.tty && (m.episode % log_every == 0 || last_log.elapsed().as_secs() >= 30) {
                    last_log = Instant::now();
                    println!(
                        "{}: episode {}/{}  success {:.1}%  eps {:.3}  {:.0} steps/s",
                        sh.tag(&s.name),
                        m.episode + 1,
                        train.episodes,
                        100.0 * rate.rate(),
                        m.epsilon,
                        sps
                    );
                }
                let budget_spent = train.steps.is_some_and(|b| m.steps >= b);
                if rate_met(&rate) || budget_spent {
                    crate::agent::train::Control::Stop
                } else {
                    crate::agent::train::Control::Continue
                }
            },
        )?;
        interrupted = STOP.load(Ordering::SeqCst);
        let budget_spent = train.steps.is_some_and(|b| summary.steps >= b);
        // A full chunk that ends on an evaluation point: evaluate, and attach the result
        // to the chunk's last row.
        // The stage's last chunk (budget spent, or `until` held mid-chunk) is evaluated too:
        // the policy the stage ends with is a candidate for the best.
        let ends = summary.stopped || budget_spent || chunk_end == train.episodes;
        let eval_due = !interrupted
            && train
                .eval
                .as_ref()
                .is_some_and(|ev| ends || chunk_end % ev.every == 0);
        if eval_due {
            let at = if summary.stopped {
                finished_count
            } else {
                chunk_end
            };
            if fault("interrupt_eval", &s.name) == Some(at) {
                STOP.store(true, Ordering::SeqCst);
            }
            // `eval` is set here, so no score means the evaluation was abandoned.
            let Some(score) = evaluate(&mut agent, &meta, at, &mut best, &mut per_object, true)?
            else {
                interrupted = true;
                crate::metrics::truncate_csv(&metrics_path, next)?;
                break;
            };
            let g = Some(score);
            last_eval_at = Some(at);
            last_greedy = g;
            if let Some(last) = chunk_rows.iter_mut().max_by_key(|r| r.metrics.episode) {
                last.greedy_success = g;
            }
            if reached_at.is_none() && greedy_met(g) {
                reached_at = Some(finished_count);
            }
            if let Some(g) = g {
                sh.log(&format!(
                    "{}: greedy evaluation after {at} episodes: {:.1}% (best {:.1}% at {}){}",
                    s.name,
                    100.0 * g,
                    100.0 * best.map(|b| b.0).unwrap_or(0.0),
                    best.map(|b| b.1).unwrap_or(0),
                    if per_object.contains(',') {
                        format!("  [{per_object}]")
                    } else {
                        String::new()
                    }
                ));
            }
        }
        for r in &chunk_rows {
            csv.write(r)
                .map_err(|e| anyhow::anyhow!("{}: {e}", metrics_path.display()))?;
        }
        until_met = rate_met(&rate) || greedy_met(last_greedy);
        // A chunk that ran out finished every episode below chunk_end. An interrupt drops
        // the episodes still running: resume from the first one without a metrics row
        // (several envs finish out of order) and forget the rows after it, which the
        // resumed run redoes. A stop because `until` held or the step budget ran out
        // keeps every finished episode: the stage's count is the number of rows.
        if interrupted {
            // Back to the chunk's start, where latest.safetensors and latest.replay were
            // written: a resume from there replays exactly what an uninterrupted run does
            // (at most `checkpoint_every` episodes are redone).
            crate::metrics::truncate_csv(&metrics_path, next)?;
            break;
        }
        next = if summary.stopped {
            crate::metrics::read_csv(&metrics_path)?.len() as u64
        } else {
            chunk_end
        };
        meta.episodes = next;
        meta.success_rate = Some(rate.rate());
        // The replay memory first, then the checkpoint naming its hash: a crash between
        // the two leaves the old checkpoint, whose hash no longer matches (inexact resume,
        // said so), never a wrong pairing.
        let replay_bytes = agent.replay().to_bytes();
        let replay_hash = hex(&Sha256::digest(&replay_bytes));
        crate::checkpoint::write_atomic(&replay_path, &replay_bytes, true)?;
        drop(replay_bytes);
        let env_rngs = envs.iter().map(|e| e.rng_state().clone()).collect();
        let ck = nets::to_resume_checkpoint(&agent, meta.clone(), next, env_rngs, replay_hash);
        ck.save(&latest, true)?;
        if budget_spent {
            break;
        }
    }
    pb.finish_and_clear();
    if !interrupted && last_eval_at != Some(next) {
        // The policy the stage ends with is a candidate for the best too.
        let g = evaluate(&mut agent, &meta, next, &mut best, &mut per_object, false)?;
        last_greedy = g;
        if reached_at.is_none() && greedy_met(g) {
            reached_at = Some(finished_count);
        }
        until_met = rate_met(&rate) || greedy_met(last_greedy);
        if let Some(g) = g {
            sh.log(&format!(
                "{}: greedy evaluation at the end ({next} episodes): {:.1}%",
                s.name,
                100.0 * g
            ));
        }
    }
    let rows = crate::metrics::read_csv(&metrics_path)?;
    let title = format!("{} / {}  ({} episodes)", sh.cur.name, s.name, rows.len());
    if let Err(e) = crate::metrics::plot_curve_atomic(&rows, &title, &dir.join("curve.svg")) {
        sh.log(&format!("{}: could not draw curve.svg: {e}", s.name));
    }
    let best_hash = if best_path.exists() && best.is_some() {
        Some(file_hash(&best_path)?)
    } else {
        None
    };
    if interrupted {
        record(
            Outcome::Incomplete,
            next,
            agent.counters().steps,
            Some(rate.rate()),
            None,
            reached_at,
            best,
            best_hash,
        )?;
        sh.log(&format!("{}: interrupted; latest.safetensors (episode {next}) is kept and the episodes after it are dropped. Run the same command again to resume from there.", s.name));
        return Ok(StageResult::Interrupted);
    }
    let outcome = if train.until.is_some() && !until_met {
        Outcome::UntilNotMet
    } else {
        Outcome::Done
    };
    meta.episodes = next;
    meta.success_rate = Some(rate.rate());
    meta.greedy_success = last_greedy;
    nets::to_checkpoint(&agent, meta, next).save(&fin, true)?;
    record(
        outcome,
        next,
        agent.counters().steps,
        Some(rate.rate()),
        Some(file_hash(&fin)?),
        reached_at,
        // Without `eval`, the closing evaluation of the final network is the stage's
        // greedy success (no best.safetensors).
        match (&train.eval, best) {
            (None, _) => last_greedy.map(|g| (g, next)),
            (Some(_), b) => b,
        },
        best_hash,
    )?;
    let secs = t0.elapsed().as_secs_f64();
    sh.log(&format!(
        "{}: {} after {next} episodes, success rate {:.1}% over the last {}{}{}, {:.0} s, {:.0} steps/s",
        s.name,
        match outcome {
            Outcome::Done => "done",
            _ => "UNTIL NOT MET",
        },
        100.0 * rate.rate(),
        window,
        reached_at.map(|e| format!(", first reached the target at episode {e}")).unwrap_or_default(),
        best.map(|b| format!(", best greedy {:.1}% after {} episodes (best.safetensors)", 100.0 * b.0, b.1)).unwrap_or_default(),
        secs,
        (agent.counters().steps - steps_at_start) as f64 / secs.max(1e-9)
    ));
    Ok(StageResult::Finished(outcome))
}

/// Fault injection for the reliability tests: `CURRICULUM_FAULT=panic:STAGE:EPISODE`
/// makes stage STAGE panic when episode EPISODE finishes (a stand-in for a bug deep in a
/// stage, to prove that a panicking stage ends the run instead of hanging it).
/// Test hook: `CURRICULUM_FAULT=KIND:STAGE:EPISODE`. Kinds: `panic` (the stage panics at
/// that episode), `interrupt_eval` (a Ctrl-C arrives as the evaluation after that many
/// episodes starts).
fn fault(kind: &str, stage: &str) -> Option<u64> {
    let v = std::env::var("CURRICULUM_FAULT").ok()?;
    let mut it = v.splitn(3, ':');
    match (it.next(), it.next(), it.next()) {
        (Some(k), Some(s), Some(e)) if k == kind && s == stage => e.parse().ok(),
        _ => None,
    }
}

fn entry_seconds(sh: &Shared, name: &str, resume: bool) -> f64 {
    if !resume {
        return 0.0;
    }
    sh.lock
        .lock()
        .expect("m")
        .stages
        .get(name)
        .map(|e| e.seconds)
        .unwrap_or(0.0)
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

/// A run holds this curriculum folder now (its `.run.pid` names a live process).
pub fn run_active(dir: &Path) -> bool {
    live_holder(&dir.join(".run.pid")).is_some()
}

/// Every stage's status over the seeds of a multi-seed curriculum, compactly
/// (`4/5 done, 1 running`).
pub fn seed_summary(curs: &[Curriculum], root: &Path) -> anyhow::Result<Vec<Planned>> {
    let mut per_seed = Vec::new();
    for c in curs {
        let active = run_active(&curriculum_dir(c, root));
        per_seed.push((lock_rows(c, root)?.1, active));
    }
    let Some((first, _)) = per_seed.first() else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for p in first {
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        for (planned, active) in &per_seed {
            let st = planned.iter().find(|q| q.name == p.name).map(|q| &q.status);
            let k = match st {
                Some(Status::UpToDate(Outcome::Done)) => "done",
                Some(Status::UpToDate(Outcome::UntilNotMet)) => "until not met",
                Some(Status::WouldRun(r)) if r.is_incomplete() && *active => "running",
                Some(Status::WouldRun(r)) if r.is_incomplete() => "incomplete",
                Some(Status::WouldRun(_)) => "to run",
                Some(Status::Blocked(_)) => "blocked",
                _ => "other",
            };
            *counts.entry(k).or_default() += 1;
        }
        let n = per_seed.len();
        let done = counts.remove("done").unwrap_or(0);
        let mut parts = vec![format!("{done}/{n} done")];
        parts.extend(counts.iter().map(|(k, v)| format!("{v} {k}")));
        out.push(Planned {
            name: p.name.clone(),
            fingerprint: String::new(),
            spec_hash: String::new(),
            status: Status::Summary(parts.join(", ")),
        });
    }
    Ok(out)
}

/// Rows for `inspect DIR` and `dag`: the lock's view of each stage.
pub fn lock_rows(cur: &Curriculum, root: &Path) -> anyhow::Result<(Lock, Vec<Planned>)> {
    let lock = Lock::load(&curriculum_dir(cur, root).join("curriculum.lock"))?;
    let planned = plan(
        cur,
        &lock,
        &RunOptions {
            root: root.to_path_buf(),
            ..Default::default()
        },
    )?;
    Ok((lock, planned))
}

#[cfg(test)]
mod tests {
    use super::Slots;

    #[test]
    fn a_free_slot_goes_to_the_lowest_waiting_rank() {
        let sl = Slots::new(1);
        assert!(sl.try_take(1), "a free slot and no one waiting");
        assert!(!sl.try_take(0), "none free: rank 0 waits");
        sl.give();
        assert!(!sl.try_take(2), "rank 0 waits and comes first");
        assert!(sl.try_take(0));
        sl.give();
        // Rank 2 still waits; rank 1 comes before it.
        assert!(sl.try_take(1));
        sl.give();
        sl.leave(2);
        assert!(sl.try_take(3), "no one waits any more");
        assert!(!sl.try_take(3), "one slot only");
    }

    #[test]
    fn expected_ranks_come_first_even_before_they_ask() {
        let sl = Slots::new(2);
        sl.expect(0..4);
        assert!(
            !sl.try_take(3),
            "ranks 0-2 have not asked yet but come first"
        );
        assert!(!sl.try_take(1), "rank 0 comes first");
        sl.leave(0); // rank 0 ended with nothing to run
        assert!(sl.try_take(1));
        assert!(!sl.try_take(3), "rank 2 still comes first");
        assert!(sl.try_take(2));
        assert!(!sl.try_take(3), "both slots taken");
        sl.give();
        assert!(sl.try_take(3));
    }

    #[test]
    fn a_rank_that_found_no_slot_keeps_its_place_until_it_takes_one() {
        let sl = Slots::new(1);
        sl.expect(0..3);
        assert!(!sl.try_take(1), "rank 0 comes first");
        assert!(sl.try_take(0));
        sl.give();
        assert!(!sl.try_take(2), "rank 1 asked before and still waits");
        assert!(sl.try_take(1));
    }
}
