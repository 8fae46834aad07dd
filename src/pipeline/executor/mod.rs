//! Where stage runs execute. `plan` says what must run; an executor says where.
//!
//! - `run --executor local` (the default) trains in this process: `runner::run`, stages
//!   in threads, `--jobs` at a time.
//! - Every other executor implements [`Executor`]: each stage run (stage x seed) becomes
//!   a job that runs this same binary on one stage, `curriculum job FILE --stage S`
//!   (which calls `runner::run` with `--only S`: one code path for training). Jobs are
//!   submitted in dependency order, each after its parents' jobs, and a failed parent
//!   cancels its dependants. Implementations: [`slurm::Slurm`] (sbatch job arrays,
//!   `aftercorr`/`afterok`) and [`local::Processes`] (child processes on this machine:
//!   what a Slurm node would run, without Slurm).
//!
//! Submitted jobs are listed in `<checkpoints>/<name>/jobs/registry.json` (with their
//! logs beside it), so that a rerun does not submit a stage run that is still queued or
//! running, and `curriculum status` can show job ids and states. A sweep's trials are
//! stage runs of the same kind (`curriculum sweep-trial SWEEP`, one seed of one trial):
//! `sweep --executor slurm` submits them through [`submit`] too, with their registry
//! in `<checkpoints>/<name>/sweeps/<sweep>/jobs/`, after the shared ancestors' jobs.
pub mod local;
pub mod slurm;

use super::lock::{Lock, Outcome};
use super::runner::{curriculum_dir, deps, plan, Planned, Reason, RunGuard, RunOptions, Status};
use super::spec::{Curriculum, StageKind};
use crate::commands::bad_input;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The runs of one stage submitted together (a Slurm job array). A task's index is its
/// seed's position in the curriculum's seed list (0 without `seeds:`).
#[derive(Debug, Clone)]
pub struct Group {
    pub stage: String,
    /// Job name: `<curriculum>/<stage>`.
    pub name: String,
    pub indices: Vec<u32>,
    /// The command every task runs; a task learns its index from `SLURM_ARRAY_TASK_ID`
    /// or `CURRICULUM_TASK_INDEX`.
    pub argv: Vec<String>,
    /// CPUs per task (the stage's `threads` unless an option says otherwise).
    pub cpus: usize,
    /// Where the tasks' logs go.
    pub log_dir: PathBuf,
}

/// A dependency of a group on an earlier group.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dep {
    /// Task i waits for task i of that group (Slurm `aftercorr`).
    Corr(String),
    /// Every task waits for this one task (Slurm `afterok:ID_INDEX`).
    Task(String, u32),
}

/// One task's state as the executor sees it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum TaskState {
    Queued,
    Running,
    Completed,
    /// Ended badly: the executor's words for how (`FAILED exit 1:0`, `TIMEOUT`).
    Failed(String),
    /// Cancelled: by a failed dependency, or by hand.
    Cancelled(String),
    /// The executor no longer knows the job (purged from Slurm's memory, or another
    /// process's local job): the lock file tells what happened.
    Unknown,
}

impl TaskState {
    pub fn live(&self) -> bool {
        matches!(self, TaskState::Queued | TaskState::Running)
    }
    pub fn describe(&self) -> String {
        match self {
            TaskState::Queued => "queued".into(),
            TaskState::Running => "running".into(),
            TaskState::Completed => "completed".into(),
            TaskState::Failed(w) => format!("failed ({w})"),
            TaskState::Cancelled(w) => format!("cancelled ({w})"),
            TaskState::Unknown => "unknown to the executor".into(),
        }
    }
}

/// What `submit` returns: the group's id and each task's log file.
#[derive(Debug, Clone)]
pub struct Submitted {
    pub id: String,
    pub logs: BTreeMap<u32, PathBuf>,
}

/// A place that runs jobs: submit a group after its dependencies, poll, cancel.
pub trait Executor {
    /// `slurm`, `processes`: recorded with every job.
    fn name(&self) -> &'static str;
    /// Submit a group; its tasks start once their dependencies completed, and are
    /// cancelled when one fails.
    fn submit(&mut self, group: &Group, deps: &[Dep]) -> anyhow::Result<Submitted>;
    /// The state of these tasks (group id, index), and maybe of other tasks of their
    /// groups. A task missing from the answer is unknown to the executor.
    fn poll(
        &mut self,
        tasks: &[(String, u32)],
    ) -> anyhow::Result<BTreeMap<(String, u32), TaskState>>;
    /// Cancel these groups' tasks that have not ended.
    fn cancel(&mut self, ids: &[String]) -> anyhow::Result<()>;
    /// Jobs go on without this process (Slurm): `run` may return after submitting.
    /// False when this process runs them (child processes): `run` always waits.
    fn detached(&self) -> bool;
}

/// `<checkpoints>/<name>/jobs/registry.json`: every group submitted for a curriculum.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Registry {
    pub groups: Vec<Record>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Record {
    pub executor: String,
    pub id: String,
    pub stage: String,
    pub submitted_at: String,
    pub tasks: Vec<TaskRecord>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TaskRecord {
    pub index: u32,
    /// `seed-<n>` in a multi-seed run.
    pub seed_dir: Option<String>,
    pub fingerprint: String,
    pub log: PathBuf,
}

/// The folder of a curriculum's jobs: `<checkpoints>/<name>/jobs/`.
pub fn jobs_dir(cur: &Curriculum, root: &Path) -> PathBuf {
    root.join(&cur.name).join("jobs")
}

impl Registry {
    pub fn load(dir: &Path) -> anyhow::Result<Registry> {
        let path = dir.join("registry.json");
        if !path.exists() {
            return Ok(Registry::default());
        }
        let text = std::fs::read_to_string(&path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{}: unreadable job registry ({e}); move it away (jobs it lists are then forgotten)",
                path.display()
            )
        })
    }
    fn save(&self, dir: &Path) -> anyhow::Result<()> {
        let text = serde_json::to_string_pretty(self)?;
        crate::checkpoint::write_atomic(&dir.join("registry.json"), text.as_bytes(), true)?;
        Ok(())
    }
    /// The latest job of each stage run: (stage, seed_dir) -> (record, task).
    pub fn latest(&self) -> BTreeMap<(String, Option<String>), (&Record, &TaskRecord)> {
        let mut out = BTreeMap::new();
        for r in &self.groups {
            for t in &r.tasks {
                out.insert((r.stage.clone(), t.seed_dir.clone()), (r, t));
            }
        }
        out
    }
}

/// One curriculum of the run (a seed of it, one seed of a sweep trial, or the only one)
/// and its task index.
pub struct Target<'a> {
    pub cur: &'a Curriculum,
    pub index: u32,
}

impl Target<'_> {
    /// One target per curriculum, the task index being its position in the list.
    pub fn list(curs: &[Curriculum]) -> Vec<Target<'_>> {
        curs.iter()
            .enumerate()
            .map(|(i, cur)| Target {
                cur,
                index: i as u32,
            })
            .collect()
    }
}

/// Stage runs and a job of each: (stage, seed_dir) -> (group id, task index).
pub type Handles = BTreeMap<(String, Option<String>), (String, u32)>;

/// What a task runs (this binary, on one stage run).
#[derive(Debug, Clone)]
pub enum JobCommand {
    /// `curriculum job FILE --stage S --checkpoints DIR [--seeds LIST] [--seed N]`: the
    /// task index is the seed's position in `seeds` (0 without seeds).
    Stage {
        /// The curriculum file (absolute: jobs may start elsewhere).
        file: PathBuf,
        seeds: Vec<u64>,
        /// `--seed` override, passed on.
        seed: Option<u64>,
    },
    /// `curriculum sweep-trial SWEEP --checkpoints DIR`: one seed of one trial of a
    /// sweep; the task index is `trial x seeds + the seed's position`.
    SweepTrial {
        /// The sweep file (absolute).
        file: PathBuf,
    },
}

/// How the jobs are to be called.
#[derive(Debug, Clone)]
pub struct JobOptions {
    pub command: JobCommand,
    /// The binary the jobs run (this one unless `CURRICULUM_BIN` says otherwise).
    pub binary: PathBuf,
    /// Wait for the jobs to end (always, for an executor that is not detached).
    pub wait: bool,
    /// The registry and the logs: `<checkpoints>/<name>/jobs/` for a curriculum,
    /// `<checkpoints>/<name>/sweeps/<sweep>/jobs/` for a sweep's trials. Its parent's
    /// `.run.pid` is held while submitting.
    pub jobs_dir: PathBuf,
    /// Job names are `<label>/<stage>`.
    pub label: String,
    /// Submit only this stage of every target (a sweep trial's tuned stage); the
    /// targets' other stages must be up to date or have a job in `upstream`. None: every
    /// stage.
    pub stage: Option<String>,
    /// Jobs recorded elsewhere that these targets' stage runs wait for (a sweep's shared
    /// ancestors, submitted by the base curriculum's own `submit`), keyed by the stage
    /// and the TARGET's seed_dir.
    pub upstream: Handles,
}

impl JobOptions {
    /// The jobs of `run --executor`: every stage of the curriculum `cur`.
    pub fn for_curriculum(
        cur: &Curriculum,
        root: &Path,
        command: JobCommand,
        binary: PathBuf,
        wait: bool,
    ) -> JobOptions {
        JobOptions {
            command,
            binary,
            wait,
            jobs_dir: jobs_dir(cur, root),
            label: cur.name.clone(),
            stage: None,
            upstream: Handles::new(),
        }
    }
}

/// A job followed to its end: one stage run of one target.
#[derive(Debug, Clone)]
pub struct Watched {
    /// The target's position in the list given to [`submit`].
    pub target: usize,
    pub stage: String,
    pub seed_dir: Option<String>,
    pub id: String,
    pub index: u32,
    pub log: PathBuf,
}

impl Watched {
    pub fn task(&self) -> (String, u32) {
        (self.id.clone(), self.index)
    }
    /// `seed-1/b`, `trial-3/tuned`.
    pub fn name(&self) -> String {
        tag(&self.seed_dir, &self.stage)
    }
    /// `13_1`.
    pub fn job(&self) -> String {
        task_id(&self.id, self.index)
    }
}

/// What a submission did and, after waiting, how its stage runs ended.
#[derive(Debug, Default)]
pub struct Summary {
    pub submitted: usize,
    pub already_queued: usize,
    pub waited: bool,
    pub trained: Vec<String>,
    pub until_not_met: Vec<String>,
    pub blocked: Vec<String>,
    /// `seed-1/b: job 13_1 failed (FAILED exit 1:0); log ...`
    pub failed: Vec<String>,
    /// The jobs submitted now or found queued or running: what `--wait` follows.
    pub watched: Vec<Watched>,
    /// Every stage run with a job queued, running or submitted now (with `upstream`).
    pub jobs: Handles,
    /// The groups submitted now (cancelled if a later submission of the same command
    /// fails).
    pub submitted_ids: Vec<String>,
}

/// A stage run's name as shown: `seed-1/b`, and `trial-3/tuned` for a sweep trial
/// (whose folder is `sweeps/<sweep>/trial-3`).
pub fn tag(seed_dir: &Option<String>, stage: &str) -> String {
    match seed_dir {
        Some(d) => format!("{}/{stage}", shown_dir(d)),
        None => stage.to_string(),
    }
}

/// `seed-1`; `trial-3` for `sweeps/<sweep>/trial-3`.
fn shown_dir(d: &str) -> &str {
    match d.strip_prefix("sweeps/") {
        Some(rest) => rest.split_once('/').map_or(rest, |(_, r)| r),
        None => d,
    }
}

fn task_id(id: &str, index: u32) -> String {
    format!("{id}_{index}")
}

/// The argv of a stage's job.
fn job_argv(
    jo: &JobOptions,
    opts: &RunOptions,
    stage: &str,
    forced: bool,
) -> anyhow::Result<Vec<String>> {
    let root = std::path::absolute(&opts.root)
        .map_err(|e| anyhow::anyhow!("{}: {e}", opts.root.display()))?;
    let mut v = vec![jo.binary.display().to_string()];
    match &jo.command {
        JobCommand::Stage { file, seeds, seed } => {
            v.extend([
                "job".into(),
                file.display().to_string(),
                "--stage".into(),
                stage.into(),
                "--checkpoints".into(),
                root.display().to_string(),
            ]);
            if !seeds.is_empty() {
                v.push("--seeds".into());
                v.push(
                    seeds
                        .iter()
                        .map(|s| s.to_string())
                        .collect::<Vec<_>>()
                        .join(","),
                );
            }
            if let Some(s) = seed {
                v.push("--seed".into());
                v.push(s.to_string());
            }
            if opts.keep_going {
                v.push("--keep-going".into());
            }
            if forced {
                v.push("--force".into());
            }
        }
        JobCommand::SweepTrial { file } => v.extend([
            "sweep-trial".into(),
            file.display().to_string(),
            "--checkpoints".into(),
            root.display().to_string(),
        ]),
    }
    Ok(v)
}

fn cpus_of(cur: &Curriculum, stage: &str) -> usize {
    match cur.stage(stage).map(|s| &s.kind) {
        Some(StageKind::Train { train, .. }) => train.threads,
        _ => 1,
    }
}

/// Plan every target, submit what must run (skipping stage runs whose job is still
/// queued or running), and with `wait` follow the jobs until they end.
pub fn run_distributed(
    targets: &[Target],
    opts: &RunOptions,
    jo: &JobOptions,
    exec: &mut dyn Executor,
) -> anyhow::Result<Summary> {
    let mut summary = submit(targets, opts, jo, exec)?;
    if opts.dry_run {
        return Ok(summary);
    }
    if summary.watched.is_empty() {
        println!("every stage run is up to date or blocked; nothing to submit");
    }
    if !jo.wait && exec.detached() {
        if !summary.watched.is_empty() {
            let file = match &jo.command {
                JobCommand::Stage { file, .. } | JobCommand::SweepTrial { file } => file,
            };
            println!(
                "{} stage run(s) submitted, {} already queued or running; follow them with `curriculum status {}`",
                summary.submitted,
                summary.already_queued,
                file.display()
            );
        }
        return Ok(summary);
    }
    summary.waited = true;
    let watched = summary.watched.clone();
    let states = Follow::new().wait(exec, &watched, false)?;
    for w in &watched {
        let name = w.name();
        match ended(&targets[w.target], w, &states, opts)? {
            Ended::Done => summary.trained.push(name),
            Ended::UntilNotMet => {
                summary.trained.push(name.clone());
                summary.until_not_met.push(name);
            }
            Ended::Failed(why) => summary.failed.push(why),
        }
    }
    Ok(summary)
}

/// Plan every target and submit what must run, in dependency order: stage runs that
/// are up to date are skipped, and so are those whose latest job (in the registry) is
/// still queued or running; their children wait for that job. Returns at once.
pub fn submit(
    targets: &[Target],
    opts: &RunOptions,
    jo: &JobOptions,
    exec: &mut dyn Executor,
) -> anyhow::Result<Summary> {
    let first = targets.first().expect("at least one target").cur;
    let jdir = &jo.jobs_dir;
    let mut summary = Summary::default();
    let in_scope = |stage: &str| jo.stage.as_deref().is_none_or(|s| s == stage);
    // Plans, per target (reads files only).
    let mut plans: Vec<Vec<Planned>> = Vec::new();
    for t in targets {
        let lock = Lock::load(&curriculum_dir(t.cur, &opts.root).join("curriculum.lock"))?;
        let p = plan(t.cur, &lock, opts)?;
        for q in p.iter().filter(|q| in_scope(&q.name)) {
            println!("  {:<24} {}", tag(&t.cur.seed_dir, &q.name), q.status);
            if matches!(q.status, Status::Blocked(_)) {
                summary.blocked.push(tag(&t.cur.seed_dir, &q.name));
            }
        }
        plans.push(p);
    }
    if opts.dry_run {
        return Ok(summary);
    }
    std::fs::create_dir_all(jdir).map_err(|e| {
        bad_input(format!(
            "{}: cannot create the jobs folder: {e}",
            jdir.display()
        ))
    })?;
    // One submitter at a time (two would both see a stage run as not yet submitted).
    let guard = RunGuard::acquire(jdir.parent().unwrap_or(jdir))?;
    let mut registry = Registry::load(jdir)?;
    // Stage runs whose latest job is still queued or running (this executor's jobs).
    let latest: Vec<(String, Option<String>, String, u32, PathBuf)> = registry
        .latest()
        .into_iter()
        .filter(|(_, (r, _))| r.executor == exec.name())
        .map(|((stage, sd), (r, t))| (stage, sd, r.id.clone(), t.index, t.log.clone()))
        .collect();
    let tasks: Vec<(String, u32)> = latest.iter().map(|l| (l.2.clone(), l.3)).collect();
    let states = if tasks.is_empty() {
        BTreeMap::new()
    } else {
        exec.poll(&tasks)?
    };
    // (stage, seed_dir) -> the job that this stage run's children wait for.
    let mut handle: Handles = jo.upstream.clone();
    let mut logs: BTreeMap<(String, Option<String>), PathBuf> = BTreeMap::new();
    for (stage, sd, id, index, log) in latest {
        if states
            .get(&(id.clone(), index))
            .is_some_and(TaskState::live)
        {
            logs.insert((stage.clone(), sd.clone()), log);
            handle.insert((stage, sd), (id, index));
        }
    }
    let order: Vec<String> = match &jo.stage {
        Some(s) => vec![s.clone()],
        None => plans[0].iter().map(|p| p.name.clone()).collect(),
    };
    // With one stage selected, its dependencies are done or have a job to wait for.
    if let Some(st) = &jo.stage {
        for (ti, t) in targets.iter().enumerate() {
            for p in plans[ti].iter().filter(|p| &p.name != st) {
                let key = (p.name.clone(), t.cur.seed_dir.clone());
                if matches!(p.status, Status::WouldRun(_)) && !handle.contains_key(&key) {
                    anyhow::bail!(
                        "{}: stage `{}` is neither up to date nor queued, so `{st}` cannot be submitted",
                        tag(&t.cur.seed_dir, st),
                        p.name
                    );
                }
            }
        }
    }
    let result = (|| -> anyhow::Result<()> {
        for stage in &order {
            let s = first.stage(stage).expect("stage");
            let mut tasks: Vec<usize> = Vec::new();
            let mut forced = false;
            for (ti, t) in targets.iter().enumerate() {
                let p = plans[ti]
                    .iter()
                    .find(|p| &p.name == stage)
                    .expect("planned");
                if !matches!(p.status, Status::WouldRun(_)) {
                    continue;
                }
                forced |= p.status == Status::WouldRun(Reason::Forced);
                let key = (stage.clone(), t.cur.seed_dir.clone());
                if let Some((id, index)) = handle.get(&key) {
                    println!(
                        "  {:<24} already {} as job {}",
                        tag(&t.cur.seed_dir, stage),
                        states
                            .get(&(id.clone(), *index))
                            .map(TaskState::describe)
                            .unwrap_or_default(),
                        task_id(id, *index)
                    );
                    summary.already_queued += 1;
                    summary.watched.push(Watched {
                        target: ti,
                        stage: stage.clone(),
                        seed_dir: t.cur.seed_dir.clone(),
                        id: id.clone(),
                        index: *index,
                        log: logs.get(&key).cloned().unwrap_or_default(),
                    });
                    continue;
                }
                tasks.push(ti);
            }
            if tasks.is_empty() {
                continue;
            }
            // Dependencies: per task, the job of each parent's run for the same target.
            let parent_jobs = |ti: usize, d: &String| {
                handle
                    .get(&(d.clone(), targets[ti].cur.seed_dir.clone()))
                    .cloned()
            };
            let mut corr: Option<Vec<Dep>> = Some(Vec::new());
            for d in deps(s) {
                let js: Vec<Option<(String, u32)>> =
                    tasks.iter().map(|&ti| parent_jobs(ti, &d)).collect();
                if js.iter().all(Option::is_none) {
                    continue;
                }
                let same_group = js.iter().all(|j| {
                    j.as_ref()
                        .is_some_and(|(id, _)| Some(id) == js[0].as_ref().map(|x| &x.0))
                });
                let same_index = js
                    .iter()
                    .zip(&tasks)
                    .all(|(j, &ti)| j.as_ref().is_some_and(|(_, i)| *i == targets[ti].index));
                match (&mut corr, same_group && same_index) {
                    (Some(c), true) => {
                        let dep = Dep::Corr(js[0].as_ref().expect("some").0.clone());
                        if !c.contains(&dep) {
                            c.push(dep);
                        }
                    }
                    _ => corr = None,
                }
            }
            let cpus = |ti: usize| cpus_of(targets[ti].cur, stage);
            let same_cpus = tasks.iter().all(|&ti| cpus(ti) == cpus(tasks[0]));
            // One array when each task waits for the same task index of its parents'
            // arrays; otherwise one array per set of tasks that wait for the same jobs
            // (a sweep's trials of one seed all wait for that seed's ancestor jobs).
            let batches: Vec<(Vec<usize>, Vec<Dep>)> = match corr {
                Some(c) if same_cpus => vec![(tasks.clone(), c)],
                _ => {
                    // ((dependencies, CPUs), the targets' positions)
                    type Batch = ((Vec<Dep>, usize), Vec<usize>);
                    let mut by: Vec<Batch> = Vec::new();
                    for &ti in &tasks {
                        let ds: Vec<Dep> = deps(s)
                            .iter()
                            .filter_map(|d| parent_jobs(ti, d))
                            .map(|(id, i)| Dep::Task(id, i))
                            .collect();
                        let key = (ds, cpus(ti));
                        match by.iter_mut().find(|(k, _)| *k == key) {
                            Some((_, v)) => v.push(ti),
                            None => by.push((key, vec![ti])),
                        }
                    }
                    by.into_iter().map(|((ds, _), tis)| (tis, ds)).collect()
                }
            };
            for (tis, ds) in batches {
                let group = Group {
                    stage: stage.clone(),
                    name: format!("{}/{stage}", jo.label),
                    indices: tis.iter().map(|&ti| targets[ti].index).collect(),
                    argv: job_argv(jo, opts, stage, forced)?,
                    cpus: cpus(tis[0]),
                    log_dir: std::path::absolute(jdir)?,
                };
                let sub = exec.submit(&group, &ds)?;
                summary.submitted_ids.push(sub.id.clone());
                let mut rec = Record {
                    executor: exec.name().into(),
                    id: sub.id.clone(),
                    stage: stage.clone(),
                    submitted_at: crate::checkpoint::now_rfc3339(),
                    tasks: Vec::new(),
                };
                for &ti in &tis {
                    let t = &targets[ti];
                    let p = plans[ti].iter().find(|p| &p.name == stage).expect("p");
                    let log = sub.logs.get(&t.index).cloned().unwrap_or_default();
                    rec.tasks.push(TaskRecord {
                        index: t.index,
                        seed_dir: t.cur.seed_dir.clone(),
                        fingerprint: p.fingerprint.clone(),
                        log: log.clone(),
                    });
                    handle.insert(
                        (stage.clone(), t.cur.seed_dir.clone()),
                        (sub.id.clone(), t.index),
                    );
                    summary.watched.push(Watched {
                        target: ti,
                        stage: stage.clone(),
                        seed_dir: t.cur.seed_dir.clone(),
                        id: sub.id.clone(),
                        index: t.index,
                        log,
                    });
                }
                let after = ds
                    .iter()
                    .map(|d| match d {
                        Dep::Corr(id) => format!("{id} (same task)"),
                        Dep::Task(id, i) => task_id(id, *i),
                    })
                    .collect::<Vec<_>>();
                println!(
                    "  submitted {:<14} job {} tasks [{}]{}",
                    stage,
                    sub.id,
                    tis.iter()
                        .map(|&ti| match &targets[ti].cur.seed_dir {
                            Some(d) => format!("{}={}", targets[ti].index, shown_dir(d)),
                            None => targets[ti].index.to_string(),
                        })
                        .collect::<Vec<_>>()
                        .join(", "),
                    if after.is_empty() {
                        String::new()
                    } else {
                        format!(" after {}", after.join(", "))
                    }
                );
                summary.submitted += rec.tasks.len();
                registry.groups.push(rec);
                registry.save(jdir)?;
            }
        }
        Ok(())
    })();
    if let Err(e) = result {
        if !summary.submitted_ids.is_empty() {
            let _ = exec.cancel(&summary.submitted_ids);
            return Err(e.context(format!(
                "cancelled the job(s) this run had submitted: {}",
                summary.submitted_ids.join(", ")
            )));
        }
        return Err(e);
    }
    drop(guard);
    summary.jobs = handle;
    Ok(summary)
}

/// How a watched stage run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ended {
    Done,
    UntilNotMet,
    /// `seed-1/b: job 13_1 failed (FAILED, exit 1:0); log ...`
    Failed(String),
}

/// Once its job has ended: the lock says whether the stage run trained; the executor
/// says why it did not.
pub fn ended(
    t: &Target,
    w: &Watched,
    states: &BTreeMap<(String, u32), TaskState>,
    opts: &RunOptions,
) -> anyhow::Result<Ended> {
    let lock = Lock::load(&curriculum_dir(t.cur, &opts.root).join("curriculum.lock"))?;
    let opts = RunOptions {
        root: opts.root.clone(),
        keep_going: opts.keep_going,
        ..Default::default()
    };
    let p = plan(t.cur, &lock, &opts)?;
    Ok(
        match p.iter().find(|q| q.name == w.stage).map(|q| &q.status) {
            Some(Status::UpToDate(Outcome::Done)) => Ended::Done,
            Some(Status::UpToDate(Outcome::UntilNotMet)) => Ended::UntilNotMet,
            _ => {
                let state = states.get(&w.task()).cloned().unwrap_or(TaskState::Unknown);
                Ended::Failed(format!(
                    "{}: job {} {}; log {}",
                    w.name(),
                    w.job(),
                    state.describe(),
                    w.log.display()
                ))
            }
        },
    )
}

/// Follows jobs: polls, prints each change of state with the time since it started.
pub struct Follow {
    t0: Instant,
    last: BTreeMap<(String, u32), TaskState>,
}

impl Default for Follow {
    fn default() -> Self {
        Self::new()
    }
}

impl Follow {
    pub fn new() -> Follow {
        Follow {
            t0: Instant::now(),
            last: BTreeMap::new(),
        }
    }

    /// Poll until no watched task is queued or running; with `any`, until one of them
    /// is not (has ended). Returns the last states.
    pub fn wait(
        &mut self,
        exec: &mut dyn Executor,
        watched: &[Watched],
        any: bool,
    ) -> anyhow::Result<BTreeMap<(String, u32), TaskState>> {
        let tasks: Vec<(String, u32)> = watched
            .iter()
            .map(Watched::task)
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        let mut failures = 0;
        loop {
            // A controller that does not answer for a while is waited out, not taken for
            // jobs that ended.
            let states = match exec.poll(&tasks) {
                Ok(s) => {
                    failures = 0;
                    s
                }
                Err(e) if failures < 20 => {
                    failures += 1;
                    eprintln!("  could not poll the jobs ({e:#}); trying again");
                    std::thread::sleep(Duration::from_secs(5));
                    continue;
                }
                Err(e) => return Err(e.context("polling the jobs failed 20 times in a row")),
            };
            for w in watched {
                let k = w.task();
                let s = states.get(&k).cloned().unwrap_or(TaskState::Unknown);
                if self.last.get(&k) != Some(&s) {
                    println!(
                        "  [{:>5.0} s] {:<24} job {} {}",
                        self.t0.elapsed().as_secs_f64(),
                        w.name(),
                        w.job(),
                        s.describe()
                    );
                    self.last.insert(k, s);
                }
            }
            let live = tasks
                .iter()
                .filter(|k| states.get(*k).is_some_and(TaskState::live))
                .count();
            if live == 0 || (any && live < tasks.len()) {
                return Ok(states);
            }
            // Every second at first, then less often (a cluster's controller is shared).
            let secs = (1 + self.t0.elapsed().as_secs() / 60).min(15);
            std::thread::sleep(Duration::from_secs(secs));
        }
    }
}

/// One row of `curriculum status`.
#[derive(Debug, Clone)]
pub struct StatusRow {
    pub name: String,
    /// done, until not met, queued, running, failed, cancelled, incomplete, to run, blocked
    pub state: String,
    pub job: Option<String>,
    pub log: Option<PathBuf>,
    pub detail: String,
}

/// `curriculum status`: every stage run's state from the lock files, with the job id and
/// the executor's word for the latest job of each (Slurm's, through `slurm`), from the
/// registry in `jobs_dir`. With `stage`, only that stage of each target (a sweep's
/// trials).
pub fn status(
    targets: &[Target],
    root: &Path,
    jobs_dir: &Path,
    stage: Option<&str>,
    slurm: Option<&mut dyn Executor>,
) -> anyhow::Result<(Vec<StatusRow>, Option<String>)> {
    let registry = Registry::load(jobs_dir)?;
    let latest = registry.latest();
    let mut note = None;
    let states: BTreeMap<(String, u32), TaskState> = match slurm {
        Some(ex) => {
            let tasks: Vec<(String, u32)> = latest
                .values()
                .filter(|(r, _)| r.executor == ex.name())
                .map(|(r, t)| (r.id.clone(), t.index))
                .collect();
            if tasks.is_empty() {
                BTreeMap::new()
            } else {
                match ex.poll(&tasks) {
                    Ok(s) => s,
                    Err(e) => {
                        note = Some(format!("could not ask Slurm: {e:#}"));
                        BTreeMap::new()
                    }
                }
            }
        }
        None => {
            if latest.values().any(|(r, _)| r.executor == "slurm") {
                note = Some("Slurm's tools are not on PATH: job states are not shown".into());
            }
            BTreeMap::new()
        }
    };
    let mut rows = Vec::new();
    for t in targets {
        let cdir = curriculum_dir(t.cur, root);
        let lock = Lock::load(&cdir.join("curriculum.lock"))?;
        let planned = plan(
            t.cur,
            &lock,
            &RunOptions {
                root: root.to_path_buf(),
                ..Default::default()
            },
        )?;
        let active = super::runner::run_active(&cdir);
        for p in planned
            .into_iter()
            .filter(|p| stage.is_none_or(|s| s == p.name))
        {
            let key = (p.name.clone(), t.cur.seed_dir.clone());
            let job = latest
                .get(&key)
                .filter(|(_, tr)| tr.fingerprint == p.fingerprint);
            let js = job.and_then(|(r, tr)| states.get(&(r.id.clone(), tr.index)).cloned());
            let entry = lock.stages.get(&p.name);
            let state = match (&p.status, &js) {
                (Status::UpToDate(Outcome::Done), _) => "done".to_string(),
                (Status::UpToDate(Outcome::UntilNotMet), _) => "until not met".into(),
                (_, Some(TaskState::Queued)) => "queued".into(),
                (_, Some(TaskState::Running)) => "running".into(),
                (_, Some(TaskState::Failed(_))) => "failed".into(),
                (_, Some(TaskState::Cancelled(_))) => "cancelled".into(),
                (Status::WouldRun(r), _) if r.is_incomplete() && active => "running".into(),
                (Status::WouldRun(r), _) if r.is_incomplete() => "incomplete".into(),
                (Status::Blocked(_), _) => "blocked".into(),
                _ => "to run".into(),
            };
            let detail = match (&js, entry) {
                (Some(s @ (TaskState::Failed(_) | TaskState::Cancelled(_))), _) => s.describe(),
                // The lock's counts are those at the last checkpoint: shown for runs
                // that have ended or stopped, not for live ones.
                (_, Some(e))
                    if ["done", "until not met", "incomplete"].contains(&state.as_str()) =>
                {
                    format!(
                        "{} episodes{}",
                        e.episodes,
                        e.success_rate
                            .map(|r| format!(", success {:.0}%", 100.0 * r))
                            .unwrap_or_default()
                    )
                }
                _ => String::new(),
            };
            rows.push(StatusRow {
                name: tag(&t.cur.seed_dir, &p.name),
                state,
                job: job.map(|(r, tr)| task_id(&r.id, tr.index)),
                log: job.map(|(_, tr)| tr.log.clone()),
                detail,
            });
        }
    }
    Ok((rows, note))
}

/// Stage runs recorded in the registry in `jobs_dir` whose Slurm jobs are queued or
/// running (for a local `run` or `sweep`, which must not train them at the same time).
/// Empty when Slurm cannot be asked.
pub fn live_slurm_jobs(jobs_dir: &Path) -> Vec<String> {
    let Ok(registry) = Registry::load(jobs_dir) else {
        return Vec::new();
    };
    let latest = registry.latest();
    let tasks: Vec<(String, u32)> = latest
        .values()
        .filter(|(r, _)| r.executor == "slurm")
        .map(|(r, t)| (r.id.clone(), t.index))
        .collect();
    if tasks.is_empty() {
        return Vec::new();
    }
    let Ok(mut ex) = slurm::Slurm::new(Default::default()) else {
        return Vec::new();
    };
    let Ok(states) = ex.poll(&tasks) else {
        return Vec::new();
    };
    latest
        .iter()
        .filter(|(_, (r, t))| {
            r.executor == "slurm"
                && states
                    .get(&(r.id.clone(), t.index))
                    .is_some_and(TaskState::live)
        })
        .map(|((stage, sd), (r, t))| {
            format!("{} (job {})", tag(sd, stage), task_id(&r.id, t.index))
        })
        .collect()
}
