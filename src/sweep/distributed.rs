//! `curriculum sweep --executor slurm`: every seed of every trial is a job of this same
//! binary (`curriculum sweep-trial SWEEP`, which calls [`run::run_trial_seed`], the code
//! the local driver runs in a thread), submitted through the pipeline's executor driver
//! ([`executor::submit`]).
//!
//! - The tuned stage's ancestors are submitted once, as `run --executor slurm` submits
//!   them (`curriculum job BASE --stage S`, the base's registry): a rerun, or a `run` of
//!   the base, finds them there.
//! - The trials' task index is `trial x seeds + the seed's position`; tasks that wait for
//!   the same ancestor jobs (one seed's) form one array, `afterok` on those jobs, with
//!   `--kill-on-invalid-dep=yes`. Their registry and logs are in
//!   `<checkpoints>/<curriculum>/sweeps/<sweep>/jobs/`.
//! - grid and random know every point: all are proposed, recorded and submitted at once.
//!   bayes submits its initial random design at once; its GP proposals need results, so
//!   they come in batches that keep `--jobs` trials in flight (the local driver's
//!   constant liar), each batch submitted as it is proposed: as results come in with
//!   `--wait`, else one batch per `sweep` call.
//! - Proposals are recorded in proposals.json before they are submitted, and a rerun
//!   replays them; the runner's fingerprints skip finished trials; the registry skips
//!   trials whose job is still queued or running.
use super::output::{self, TrialResult};
use super::run::{self, Proposal, Proposals};
use super::sampler::{self, Method};
use super::spec::Sweep;
use crate::commands::{bad_input, Exit};
use crate::pipeline::executor::{
    self, Ended, Executor, Follow, Handles, JobCommand, JobOptions, StatusRow, Target, Watched,
};
use crate::pipeline::lock::{Lock, Outcome};
use crate::pipeline::runner::{self, curriculum_dir, RunOptions, Status};
use crate::pipeline::spec::Curriculum;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct DistOptions {
    pub root: PathBuf,
    /// bayes: trials in flight (queued, running or about to be submitted) before the
    /// next GP proposal; the initial design is submitted whole.
    pub jobs: usize,
    pub wait: bool,
    pub dry_run: bool,
    /// The binary the jobs run.
    pub binary: PathBuf,
}

/// How a distributed sweep call ended.
#[derive(Debug, Default)]
pub struct DistReport {
    pub results: Vec<TrialResult>,
    /// Trial tasks (trial x seed) submitted by this call, and found queued or running.
    pub submitted: usize,
    pub already_queued: usize,
    pub waited: bool,
    /// `trial-2/tuned: job 14_2 failed (FAILED, exit 1:0); log ...`
    pub failed: Vec<String>,
    /// Ancestor stage runs that ended without reaching their `until`.
    pub ancestors_until_not_met: Vec<String>,
    /// Trials not proposed yet (bayes without `--wait`): a later call proposes them.
    pub left: usize,
}

/// The shared ancestors' curricula, one per seed (empty: the stage has no ancestors).
fn ancestor_curricula(sw: &Sweep) -> anyhow::Result<Vec<Curriculum>> {
    let mut v = Vec::new();
    for seed in sw.seed_list() {
        if let Some(c) = sw.ancestors_curriculum(seed).map_err(bad_input)? {
            v.push(c);
        }
    }
    Ok(v)
}

/// Every seed's curriculum of these trials, with its task index and seed.
fn trial_curricula(
    sw: &Sweep,
    trials: &[&Proposal],
) -> anyhow::Result<Vec<(Curriculum, u32, Option<u64>)>> {
    let seeds = sw.seed_list();
    let mut v = Vec::new();
    for p in trials {
        for (j, &seed) in seeds.iter().enumerate() {
            let tc = sw
                .trial_curriculum(p.trial, &p.values, seed)
                .map_err(bad_input)?;
            v.push((tc, (p.trial * seeds.len() + j) as u32, seed));
        }
    }
    Ok(v)
}

/// The registry of a sweep's trial jobs: `<sweep folder>/jobs/`.
pub fn jobs_dir(sw: &Sweep, root: &Path) -> PathBuf {
    sw.dir(root).join("jobs")
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).map_err(|e| bad_input(format!("{}: {e}", p.display())))
}

/// Submit the sweep's ancestors and trials; with `wait`, follow them (proposing bayes
/// batches as results come in) until every trial has ended.
pub fn run(sw: &Sweep, o: &DistOptions, exec: &mut dyn Executor) -> anyhow::Result<DistReport> {
    let dir = sw.dir(&o.root);
    let nseeds = sw.seed_list().len();
    println!("{}, executor {}", sw.summary(), exec.name());
    println!("  trials in {}/trial-<k>/", dir.display());
    let ropts = RunOptions {
        root: o.root.clone(),
        dry_run: o.dry_run,
        ..Default::default()
    };
    let mut report = DistReport::default();
    // One sweep call at a time (it proposes, and records proposals), waiting included.
    let _guard = if o.dry_run {
        None
    } else {
        std::fs::create_dir_all(&dir)?;
        Some(runner::RunGuard::acquire_file(
            &dir.join(".sweep.pid"),
            |pid| {
                format!(
                    "{}: another `curriculum sweep` (pid {pid}) is running this sweep",
                    dir.display()
                )
            },
        )?)
    };
    // 1. The shared ancestors, as `run --executor slurm` submits them.
    let ancs = ancestor_curricula(sw)?;
    // A trial seed's ancestors' folder: `seed-<n>` (None: the base's own).
    let mut anc_dir: BTreeMap<Option<u64>, Option<String>> = BTreeMap::new();
    for seed in sw.seed_list() {
        if let Some(c) = sw.ancestors_curriculum(seed).map_err(bad_input)? {
            anc_dir.insert(seed, c.seed_dir);
        }
    }
    let mut anc_jobs = Handles::new();
    let mut anc_watched: Vec<Watched> = Vec::new();
    let mut anc_submitted: Vec<String> = Vec::new();
    if !ancs.is_empty() {
        for c in &ancs {
            let lock = Lock::load(&curriculum_dir(c, &o.root).join("curriculum.lock"))?;
            let bad: Vec<String> = runner::plan(c, &lock, &ropts)?
                .into_iter()
                .filter(|p| {
                    matches!(
                        p.status,
                        Status::UpToDate(Outcome::UntilNotMet) | Status::Blocked(_)
                    )
                })
                .map(|p| executor::tag(&c.seed_dir, &p.name))
                .collect();
            if !bad.is_empty() {
                return Err(until_not_met(&bad));
            }
        }
        println!("ancestors of `{}` ({}):", sw.stage, sw.ancestors.join(", "));
        let targets = Target::list(&ancs);
        let jo = JobOptions::for_curriculum(
            &ancs[0],
            &o.root,
            JobCommand::Stage {
                file: absolute(&sw.base_path)?,
                seeds: sw.seeds.clone(),
                seed: None,
            },
            o.binary.clone(),
            false,
        );
        let s = executor::submit(&targets, &ropts, &jo, exec)?;
        // The watched jobs' target indices point into `ancs`.
        anc_watched = s.watched;
        anc_jobs = s.jobs;
        anc_submitted = s.submitted_ids;
    }
    let mut props = Proposals::load(sw, &o.root)?;
    if o.dry_run {
        run::list_trials(sw, &props)?;
        return Ok(report);
    }
    let trial_jo = JobOptions {
        command: JobCommand::SweepTrial {
            file: absolute(&sw.file)?,
        },
        binary: o.binary.clone(),
        wait: false,
        jobs_dir: jobs_dir(sw, &o.root),
        label: format!("{}/{}", sw.base.name, sw.name),
        stage: Some(sw.stage.clone()),
        upstream: Handles::new(),
    };
    let mut sampler = sampler::make(sw.method, &sw.space, sw.seed, sw.initial);
    let mut follow = Follow::new();
    // Trials with a task queued or running (by the last poll), and trials that failed in
    // this call (not submitted again by it, nor counted as in flight).
    let mut live: Vec<Watched> = anc_watched.clone();
    let mut failed: BTreeSet<usize> = BTreeSet::new();
    let mut ancestors_failed = false;
    let mut exhausted = false;
    let mut first = true;
    let mut results = output::collect(sw, &o.root, &props)?;
    loop {
        // 2. Propose what can be proposed now.
        let done: BTreeMap<usize, f64> = results
            .iter()
            .filter_map(|t| Some((t.trial, t.objective?)))
            .collect();
        let mut new: Vec<usize> = Vec::new();
        if failed.is_empty() && !ancestors_failed {
            while !exhausted && props.trials.len() < sw.trials {
                let k = props.trials.len();
                let (done_points, in_flight) = if sw.method == Method::Bayes && k >= sw.initial {
                    // As the local driver: fixed by k and --jobs, not by which job ended first.
                    match run::fixed_lag_history(sw, &props, k, o.jobs, |j| {
                        done.get(&j).map(|y| Some(*y))
                    }) {
                        Some(h) => h,
                        None => break,
                    }
                } else {
                    let done_points = done
                        .iter()
                        .map(|(t, y)| (props.trials[*t].point.clone(), sw.objective.to_loss(*y)))
                        .collect();
                    let in_flight = props
                        .trials
                        .iter()
                        .filter(|p| !done.contains_key(&p.trial) && !failed.contains(&p.trial))
                        .map(|p| p.point.clone())
                        .collect();
                    (done_points, in_flight)
                };
                let p = match run::propose_trial(
                    sampler.as_mut(),
                    sw,
                    &props,
                    k,
                    done_points,
                    in_flight,
                ) {
                    Ok(p) => p,
                    Err(why) => {
                        exhausted = true;
                        println!("{why}");
                        break;
                    }
                };
                println!("{}", p.line(sw));
                props.trials.push(p);
                // Recorded before it is submitted: a rerun replays it.
                props.save(sw, &o.root)?;
                new.push(k);
            }
        }
        // 3. Submit: on the first pass every recorded trial (the driver skips finished
        // ones and those still queued or running), then each new batch.
        let batch: Vec<&Proposal> = props
            .trials
            .iter()
            .filter(|p| {
                if first {
                    // (Trials recorded beyond a lowered `trials:` are not run.)
                    p.trial < sw.trials
                } else {
                    new.contains(&p.trial)
                }
            })
            .collect();
        if !batch.is_empty() {
            let curs = trial_curricula(sw, &batch)?;
            let mut upstream = Handles::new();
            for (tc, _, seed) in &curs {
                // Up-to-date ancestors are up to date in the trial's lock too.
                run::link_ancestors(sw, tc, *seed, &o.root)?;
                for a in &sw.ancestors {
                    let key = (a.clone(), anc_dir.get(seed).cloned().flatten());
                    if let Some(j) = anc_jobs.get(&key) {
                        upstream.insert((a.clone(), tc.seed_dir.clone()), j.clone());
                    }
                }
            }
            let targets: Vec<Target> = curs
                .iter()
                .map(|(cur, index, _)| Target { cur, index: *index })
                .collect();
            println!("trials:");
            let jo = JobOptions {
                upstream,
                ..trial_jo.clone()
            };
            let s = match executor::submit(&targets, &ropts, &jo, exec) {
                Ok(s) => s,
                Err(e) => {
                    // Nothing half-submitted stays queued: the ancestors submitted now
                    // would train for trials that never come.
                    if first && !anc_submitted.is_empty() {
                        let _ = exec.cancel(&anc_submitted);
                        return Err(e.context(format!(
                            "cancelled the ancestors' job(s) this call had submitted: {}",
                            anc_submitted.join(", ")
                        )));
                    }
                    return Err(e);
                }
            };
            report.submitted += s.submitted;
            report.already_queued += s.already_queued;
            // Target indices of trial jobs are unused below: the trial is index / seeds.
            live.extend(s.watched);
        }
        first = false;
        let trial_of = |w: &Watched| (w.index as usize) / nseeds;
        if !o.wait {
            report.left = sw.trials.saturating_sub(props.trials.len());
            if exhausted {
                report.left = 0;
            }
            break;
        }
        report.waited = true;
        if live.is_empty() {
            // Nothing queued or running: done, unless bayes can propose more now.
            let more = !exhausted
                && props.trials.len() < sw.trials
                && failed.is_empty()
                && !ancestors_failed
                && !new.is_empty();
            if more {
                results = output::collect(sw, &o.root, &props)?;
                continue;
            }
            break;
        }
        // 4. Wait until a job ends, then see how it ended.
        let states = follow.wait(exec, &live, true)?;
        let (ended, still): (Vec<Watched>, Vec<Watched>) = live
            .into_iter()
            .partition(|w| !states.get(&w.task()).is_some_and(|s| s.live()));
        live = still;
        for w in &ended {
            // (An ancestor is never the tuned stage.)
            let is_trial = w.stage == sw.stage;
            let cur = if is_trial {
                let k = trial_of(w);
                let seed = sw.seed_list()[(w.index as usize) % nseeds];
                sw.trial_curriculum(k, &props.trials[k].values, seed)
                    .map_err(bad_input)?
            } else {
                ancs[w.target].clone()
            };
            let t = Target {
                cur: &cur,
                index: w.index,
            };
            match executor::ended(&t, w, &states, &ropts)? {
                Ended::Done if !is_trial => {
                    // Later batches need not wait for it (and Slurm forgets ended jobs:
                    // a dependency on one it forgot is refused).
                    anc_jobs.retain(|_, j| *j != w.task());
                }
                Ended::Done => {}
                Ended::UntilNotMet if is_trial => {}
                Ended::UntilNotMet => {
                    ancestors_failed = true;
                    report.ancestors_until_not_met.push(w.name());
                }
                Ended::Failed(why) => {
                    println!("  {why}");
                    if is_trial {
                        failed.insert(trial_of(w));
                    } else {
                        ancestors_failed = true;
                    }
                    report.failed.push(why);
                }
            }
        }
        results = output::collect(sw, &o.root, &props)?;
        if let Err(e) = output::write_all(sw, &o.root, &results) {
            println!("could not write the sweep's outputs: {e:#}");
        }
        let in_flight = props
            .trials
            .iter()
            .filter(|p| {
                !failed.contains(&p.trial)
                    && !results
                        .iter()
                        .any(|t| t.trial == p.trial && t.objective.is_some())
            })
            .count();
        let finished: BTreeSet<usize> = ended
            .iter()
            .filter(|w| w.stage == sw.stage)
            .map(trial_of)
            .collect();
        for k in finished {
            // (A trial with another seed still to come has no objective yet.)
            if let Some(t) = results
                .iter()
                .find(|t| t.trial == k && t.objective.is_some())
            {
                let best = output::best(sw, &results);
                println!(
                    "trial-{k} finished: {} = {}  [{} done, {in_flight} in flight{}]",
                    sw.objective.name(),
                    output::show_objective(sw, t.objective),
                    results.iter().filter(|t| t.objective.is_some()).count(),
                    best.map(|b| format!(
                        "; best so far trial-{} {} = {}",
                        b.trial,
                        sw.objective.name(),
                        output::show_objective(sw, b.objective)
                    ))
                    .unwrap_or_default()
                );
            }
        }
    }
    report.results = output::collect(sw, &o.root, &props)?;
    output::write_all(sw, &o.root, &report.results)?;
    Ok(report)
}

fn until_not_met(names: &[String]) -> anyhow::Error {
    anyhow::Error::new(Exit {
        code: 3,
        message: format!(
            "the tuned stage's ancestor(s) {} did not reach their `until`; the trials cannot start",
            names.join(", ")
        ),
    })
}

/// `sweep --executor slurm`: run, then the exit code and what to do next.
pub fn command(sw: &Sweep, o: &DistOptions, exec: &mut dyn Executor) -> anyhow::Result<i32> {
    let r = run(sw, o, exec)?;
    if o.dry_run {
        return Ok(0);
    }
    let files = format!(
        "{}/{{trials.csv, best.yaml, sweep.svg}}",
        sw.dir(&o.root).display()
    );
    if !r.ancestors_until_not_met.is_empty() {
        return Err(until_not_met(&r.ancestors_until_not_met));
    }
    if !r.waited {
        if r.submitted + r.already_queued == 0 && r.left == 0 {
            println!("every trial is up to date; nothing to submit");
            print!("{}", output::report_text(sw, &r.results));
            println!("\nfiles: {files}");
            return Ok(0);
        }
        println!(
            "{} trial job(s) submitted, {} already queued or running; follow them with `curriculum status {}`, and once they end `curriculum sweep {} --report`",
            r.submitted,
            r.already_queued,
            sw.file.display(),
            sw.file.display()
        );
        if r.left > 0 {
            println!(
                "{} more trial(s) are proposed by the GP from the finished ones: run `curriculum sweep {} --executor slurm` again once trials have finished (or pass --wait)",
                r.left,
                sw.file.display()
            );
        }
        return Ok(0);
    }
    print!("{}", output::report_text(sw, &r.results));
    if !r.failed.is_empty() {
        return Err(anyhow::anyhow!(
            "{} job(s) did not finish:\n  {}\nfix the cause and run the same command again: only those trials (and the trials not yet proposed) are submitted",
            r.failed.len(),
            r.failed.join("\n  ")
        ));
    }
    if r.submitted + r.already_queued == 0 {
        println!("\nevery trial was up to date; nothing was submitted; files: {files}");
    } else {
        println!(
            "\n{} trial job(s) ran now; files: {files}",
            r.submitted + r.already_queued
        );
    }
    Ok(0)
}

/// `curriculum sweep-trial SWEEP --checkpoints DIR`: one seed of one trial, as the local
/// driver runs it (the trial's recorded values, the shared ancestors linked, the
/// runner with `--only <stage>`).
pub fn trial_command(a: &crate::cli::SweepTrialArgs) -> anyhow::Result<i32> {
    let sw = Sweep::load(&a.file).map_err(bad_input)?;
    let seeds = sw.seed_list();
    let index = crate::commands::task_index()?;
    let (k, j) = (index / seeds.len(), index % seeds.len());
    let props = Proposals::load(&sw, &a.checkpoints)?;
    let Some(p) = props.trials.iter().find(|p| p.trial == k) else {
        return Err(bad_input(format!(
            "task {index}: trial-{k} is not in {}/proposals.json (did the sweep file's space, method or seed change since it was submitted?)",
            sw.dir(&a.checkpoints).display()
        )));
    };
    let seed = seeds[j];
    let tc = sw.trial_curriculum(k, &p.values, seed).map_err(bad_input)?;
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", tc.max_threads().to_string());
    }
    println!(
        "sweep-trial: sweep {} trial-{k}{} ({}) on {}",
        sw.name,
        seed.map(|s| format!(" seed {s}")).unwrap_or_default(),
        output::show_params(&sw, &p.values),
        crate::commands::job_host()
    );
    let r = run::run_trial_seed(
        &sw,
        p,
        seed,
        &RunOptions {
            only: vec![sw.stage.clone()],
            jobs: 1,
            root: a.checkpoints.clone(),
            job: true,
            ..Default::default()
        },
    )?;
    if let Some(s) = r.interrupted {
        return Err(anyhow::Error::new(Exit {
            code: 130,
            message: format!("interrupted during stage `{s}`; its latest.safetensors is saved; the next `sweep` call resumes it"),
        }));
    }
    if !r.blocked.is_empty() {
        return Err(until_not_met(&r.blocked));
    }
    // A trial that did not reach the stage's `until` is a result (censored), not a
    // failure: the job succeeds.
    let res = output::collect_one(&sw, &a.checkpoints, p)?;
    let row = res.seeds.get(j);
    println!(
        "trial-{k}{}: {} = {}{}",
        seed.map(|s| format!(" seed {s}")).unwrap_or_default(),
        sw.objective.name(),
        output::show_objective(&sw, row.and_then(|r| r.value)),
        row.map(|r| format!(" ({})", r.status)).unwrap_or_default()
    );
    Ok(0)
}

/// `curriculum status SWEEP`: the ancestors' stage runs (the base's registry), then
/// every seed of every proposed trial (the sweep's).
pub fn status(
    sw: &Sweep,
    root: &Path,
    mut slurm: Option<&mut dyn Executor>,
) -> anyhow::Result<(Vec<StatusRow>, Option<String>)> {
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    let ancs = ancestor_curricula(sw)?;
    if !ancs.is_empty() {
        let targets = Target::list(&ancs);
        let (r, n) = executor::status(
            &targets,
            root,
            &executor::jobs_dir(&ancs[0], root),
            None,
            match slurm {
                Some(ref mut e) => Some(&mut **e as &mut dyn Executor),
                None => None,
            },
        )?;
        rows.extend(r);
        notes.extend(n);
    }
    let props = Proposals::load(sw, root)?;
    let all: Vec<&Proposal> = props.trials.iter().collect();
    let curs = trial_curricula(sw, &all)?;
    if !curs.is_empty() {
        let targets: Vec<Target> = curs
            .iter()
            .map(|(cur, index, _)| Target { cur, index: *index })
            .collect();
        let (r, n) = executor::status(&targets, root, &jobs_dir(sw, root), Some(&sw.stage), slurm)?;
        rows.extend(r);
        notes.extend(n);
    }
    let left = sw.trials.saturating_sub(props.trials.len());
    if left > 0 {
        notes.push(format!("{left} trial(s) not proposed yet"));
    }
    notes.dedup();
    Ok((rows, (!notes.is_empty()).then(|| notes.join("; "))))
}
