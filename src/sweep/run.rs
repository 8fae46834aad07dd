//! `curriculum sweep`: the trials of a sweep, each an ordinary run of the runner.
//!
//! Trial k, seed n is the curriculum `Sweep::trial_curriculum` derives, rooted at
//! `<checkpoints>/<curriculum>/sweeps/<sweep>/trial-<k>[/seed-<n>]/`. The tuned stage's
//! ancestors run once, where `curriculum run` keeps them (`<checkpoints>/<curriculum>/
//! [seed-<n>/]`); each trial folder links to them and its lock carries their entries,
//! so the runner sees them as up to date and starts the tuned stage from their
//! checkpoint. The runner's fingerprints then skip finished trials on a rerun and resume
//! an interrupted one from `latest.safetensors`.
//!
//! Every proposal is recorded in `proposals.json` before its trial starts: a resumed
//! sweep replays the same points instead of asking the sampler again.
use super::output::{self, TrialResult};
use super::sampler::{self, History};
use super::spec::Sweep;
use crate::pipeline::lock::Lock;
use crate::pipeline::runner::{self, curriculum_dir, RunOptions, STOP};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

#[derive(Debug, Clone)]
pub struct SweepOptions {
    pub root: PathBuf,
    pub jobs: usize,
    pub dry_run: bool,
}

/// One recorded proposal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    pub trial: usize,
    /// In the unit cube, one coordinate per parameter.
    pub point: Vec<f64>,
    pub values: Vec<serde_yaml::Value>,
    #[serde(default)]
    pub how: String,
}

impl Proposal {
    /// `trial-k: params  (how it was proposed)`, as the drivers print it.
    pub fn line(&self, sw: &Sweep) -> String {
        let how = if self.how.is_empty() {
            String::new()
        } else {
            format!("  ({})", self.how)
        };
        format!(
            "trial-{}: {}{how}",
            self.trial,
            output::show_params(sw, &self.values)
        )
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Proposals {
    /// `Sweep::proposal_hash` when they were made.
    pub hash: String,
    pub trials: Vec<Proposal>,
}

impl Proposals {
    fn path(sw: &Sweep, root: &Path) -> PathBuf {
        sw.dir(root).join("proposals.json")
    }
    /// The recorded proposals if they were made for this space, method and seed.
    pub fn load(sw: &Sweep, root: &Path) -> anyhow::Result<Proposals> {
        let path = Self::path(sw, root);
        if !path.exists() {
            return Ok(Proposals {
                hash: sw.proposal_hash(),
                trials: Vec::new(),
            });
        }
        let text = std::fs::read_to_string(&path)?;
        let p: Proposals = serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{}: unreadable ({e}); move it away to start the sweep's proposals afresh",
                path.display()
            )
        })?;
        if p.hash != sw.proposal_hash() {
            println!(
                "{}: the space, method or seed changed since these proposals were made; proposing afresh",
                path.display()
            );
            return Ok(Proposals {
                hash: sw.proposal_hash(),
                trials: Vec::new(),
            });
        }
        Ok(p)
    }
    pub fn save(&self, sw: &Sweep, root: &Path) -> anyhow::Result<()> {
        let path = Self::path(sw, root);
        crate::checkpoint::write_atomic(
            &path,
            serde_json::to_string_pretty(self)?.as_bytes(),
            true,
        )?;
        Ok(())
    }
}

/// How a sweep run ended.
#[derive(Debug, Default)]
pub struct SweepReport {
    pub results: Vec<TrialResult>,
    pub interrupted: bool,
    /// Trials whose stage ran now (not already up to date).
    pub trained: usize,
}

/// Make a trial folder see the shared ancestors: a relative symlink per ancestor stage
/// folder, and their lock entries copied from the ancestors' lock (refreshed every time,
/// so a rerun ancestor makes the trial rerun as "parent checkpoint changed").
pub fn link_ancestors(
    sw: &Sweep,
    trial: &crate::pipeline::spec::Curriculum,
    seed: Option<u64>,
    root: &Path,
) -> anyhow::Result<()> {
    let Some(anc) = sw
        .ancestors_curriculum(seed)
        .map_err(crate::commands::bad_input)?
    else {
        return Ok(());
    };
    let tdir = curriculum_dir(trial, root);
    std::fs::create_dir_all(&tdir)?;
    // From the trial folder up to `<root>/<curriculum>/`, then down to the ancestors'.
    let ups = trial
        .seed_dir
        .as_deref()
        .map(|d| d.split('/').count())
        .unwrap_or(0);
    let mut rel = PathBuf::new();
    for _ in 0..ups {
        rel.push("..");
    }
    if let Some(d) = &anc.seed_dir {
        rel.push(d);
    }
    let alock = Lock::load(&curriculum_dir(&anc, root).join("curriculum.lock"))?;
    let tlock_path = tdir.join("curriculum.lock");
    for a in &sw.ancestors {
        let link = tdir.join(a);
        let target = rel.join(a);
        match std::fs::symlink_metadata(&link) {
            Ok(m) if m.file_type().is_symlink() => {
                if std::fs::read_link(&link)? != target {
                    std::fs::remove_file(&link)?;
                    std::os::unix::fs::symlink(&target, &link)?;
                }
            }
            Ok(_) => anyhow::bail!(
                "{}: a folder where the sweep links to the shared ancestor `{a}`; move it away",
                link.display()
            ),
            Err(_) => std::os::unix::fs::symlink(&target, &link)?,
        }
    }
    // Under the lock's file lock: the trial's own job may be recording its stage.
    Lock::update(&tlock_path, |tlock| {
        for a in &sw.ancestors {
            match alock.stages.get(a) {
                Some(e) => {
                    tlock.stages.insert(a.clone(), e.clone());
                }
                None => {
                    tlock.stages.remove(a);
                }
            }
        }
        tlock.curriculum = trial.name.clone();
        tlock.format_version = crate::checkpoint::FORMAT_VERSION;
    })?;
    Ok(())
}

/// Run one trial over its seeds through the runner; returns whether its stage trained
/// now and whether it was interrupted.
fn run_trial(
    sw: &Sweep,
    p: &Proposal,
    opts: &SweepOptions,
    multi: &MultiProgress,
) -> anyhow::Result<(bool, bool)> {
    let mut trained = false;
    for seed in sw.seed_list() {
        let r = run_trial_seed(
            sw,
            p,
            seed,
            &RunOptions {
                jobs: 1,
                root: opts.root.clone(),
                multi: Some(multi.clone()),
                ..Default::default()
            },
        )?;
        trained |= !r.trained.is_empty();
        if r.interrupted.is_some() {
            return Ok((trained, true));
        }
    }
    Ok((trained, false))
}

/// The finished trials (point, loss) and the running trials' points a proposal sees.
pub type GpView = (Vec<(Vec<f64>, f64)>, Vec<Vec<f64>>);

/// What the GP sees when it proposes trial `k` of a bayes sweep with `jobs` trials in
/// flight, fixed by `k` and `jobs` alone so that a sweep proposes the same trials on every
/// run, whichever trial happens to end first: the trials before `k + 1 - jobs` as finished
/// (every one of them must have ended: `None` until then), and the `jobs - 1` before `k`
/// as running (constant liar), even if some have ended by now. With `--jobs 1` that is
/// every earlier trial, finished. `ended(j)` is `None` while trial `j` runs, else its
/// objective (`Some(None)`: ended without one, left out of the fit).
pub fn fixed_lag_history(
    sw: &Sweep,
    props: &Proposals,
    k: usize,
    jobs: usize,
    ended: impl Fn(usize) -> Option<Option<f64>>,
) -> Option<GpView> {
    let cut = (k + 1).saturating_sub(jobs.max(1));
    let mut done = Vec::with_capacity(cut);
    for j in 0..cut {
        if let Some(y) = ended(j)? {
            done.push((props.trials[j].point.clone(), sw.objective.to_loss(y)));
        }
    }
    let running = props.trials[cut..k]
        .iter()
        .map(|p| p.point.clone())
        .collect();
    Some((done, running))
}

/// Trial `k`'s proposal, given the finished trials (point, loss) and the running ones'
/// points (every recorded proposal counts as tried); `Err(message)` once the sampler has
/// nothing left to propose.
pub fn propose_trial(
    sampler: &mut dyn sampler::Sampler,
    sw: &Sweep,
    props: &Proposals,
    k: usize,
    done: Vec<(Vec<f64>, f64)>,
    running: Vec<Vec<f64>>,
) -> Result<Proposal, String> {
    let history = History {
        done,
        running,
        tried: props.trials.iter().map(|p| p.point.clone()).collect(),
    };
    match sampler.propose(k, &history) {
        Some(point) => Ok(Proposal {
            trial: k,
            values: sw.space.decode(&point),
            point,
            how: sampler.note(),
        }),
        None => {
            let why = match sampler.note() {
                n if n.is_empty() => "nothing is left to propose".to_string(),
                n => n,
            };
            Err(format!(
                "no trial-{k}: {why}; the sweep ends after {k} trials"
            ))
        }
    }
}

/// One seed of one trial: link the shared ancestors into the trial's folder, then the
/// runner on the trial's curriculum. The local driver calls it in a thread, a
/// `sweep-trial` job (`sweep --executor slurm`) on a node: one code path for training.
pub fn run_trial_seed(
    sw: &Sweep,
    p: &Proposal,
    seed: Option<u64>,
    opts: &RunOptions,
) -> anyhow::Result<runner::RunReport> {
    let tc = sw
        .trial_curriculum(p.trial, &p.values, seed)
        .map_err(crate::commands::bad_input)?;
    link_ancestors(sw, &tc, seed, &opts.root)?;
    runner::run(&tc, opts)
}

/// `--dry-run`: every trial's values (recorded, or as the sampler would propose them),
/// each trial's curriculum derived (so validated); nothing is written.
pub fn list_trials(sw: &Sweep, props: &Proposals) -> anyhow::Result<()> {
    let mut s = sampler::make(sw.method, &sw.space, sw.seed, sw.initial);
    println!("trials:");
    for k in 0..sw.trials {
        let p = match props.trials.get(k) {
            Some(p) => p.clone(),
            None if sw.method == sampler::Method::Bayes && k >= sw.initial => {
                println!(
                    "  trial-{k:<4} (proposed by the GP once {} trials are done)",
                    sw.initial
                );
                continue;
            }
            None => {
                let point = s.propose(k, &History::default()).expect("a point");
                Proposal {
                    trial: k,
                    values: sw.space.decode(&point),
                    point,
                    how: String::new(),
                }
            }
        };
        // Each trial's curriculum is derived (and so validated) here.
        for seed in sw.seed_list() {
            sw.trial_curriculum(k, &p.values, seed)
                .map_err(crate::commands::bad_input)?;
        }
        println!("  trial-{k:<4} {}", output::show_params(sw, &p.values));
    }
    Ok(())
}

/// Run the sweep: ancestors, then trials `jobs` at a time, writing trials.csv, best.yaml
/// and sweep.svg after every trial.
pub fn run(sw: &Sweep, opts: &SweepOptions) -> anyhow::Result<SweepReport> {
    let dir = sw.dir(&opts.root);
    println!("{}", sw.summary());
    println!("  trials in {}/trial-<k>/", dir.display());
    runner::install_interrupt_handler();
    // The shared ancestors first.
    for seed in sw.seed_list() {
        if let Some(anc) = sw
            .ancestors_curriculum(seed)
            .map_err(crate::commands::bad_input)?
        {
            println!("ancestors of `{}` ({}):", sw.stage, sw.ancestors.join(", "));
            let r = runner::run(
                &anc,
                &RunOptions {
                    jobs: opts.jobs.max(1),
                    root: opts.root.clone(),
                    dry_run: opts.dry_run,
                    ..Default::default()
                },
            )?;
            if r.interrupted.is_some() {
                return Ok(SweepReport {
                    interrupted: true,
                    ..Default::default()
                });
            }
            if !r.until_not_met.is_empty() || !r.blocked.is_empty() {
                return Err(anyhow::Error::new(crate::commands::Exit {
                    code: 3,
                    message: format!(
                        "the tuned stage's ancestor(s) {} did not reach their `until`; the trials cannot start",
                        r.until_not_met.iter().chain(&r.blocked).cloned().collect::<Vec<_>>().join(", ")
                    ),
                }));
            }
        }
    }
    let mut props = Proposals::load(sw, &opts.root)?;
    if opts.dry_run {
        list_trials(sw, &props)?;
        return Ok(SweepReport::default());
    }
    std::fs::create_dir_all(&dir)?;
    // One sweep at a time per sweep folder: `<sweep>/.sweep.pid`, taken over from a dead
    // process.
    let _guard = runner::RunGuard::acquire_file(&dir.join(".sweep.pid"), |pid| {
        format!(
            "{}: another `curriculum sweep` (pid {pid}) is running this sweep",
            dir.display()
        )
    })?;
    let tty = std::io::stderr().is_terminal();
    let multi = MultiProgress::with_draw_target(if tty {
        indicatif::ProgressDrawTarget::stderr()
    } else {
        indicatif::ProgressDrawTarget::hidden()
    });
    let bar = multi.add(ProgressBar::new(sw.trials as u64));
    bar.set_style(
        ProgressStyle::with_template("{prefix:.bold} [{bar:30}] {pos}/{len} trials {msg}")
            .expect("template")
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("sweep {}", sw.name));
    let say = |m: &str| {
        if tty {
            multi.println(m).ok();
        } else {
            println!("{m}");
        }
    };
    let mut sampler = sampler::make(sw.method, &sw.space, sw.seed, sw.initial);
    let jobs = opts.jobs.max(1);
    let mut report = SweepReport::default();
    let mut running: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    let mut done: BTreeMap<usize, Option<f64>> = BTreeMap::new();
    let mut error: Option<anyhow::Error> = None;
    let mut next = 0usize;
    let mut exhausted = false;
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::channel::<(usize, anyhow::Result<(bool, bool)>)>();
        loop {
            while error.is_none()
                && !report.interrupted
                && !STOP.load(Ordering::SeqCst)
                && running.len() < jobs
                && next < sw.trials
                && !exhausted
            {
                let k = next;
                let p = match props.trials.get(k) {
                    Some(p) => p.clone(),
                    None => {
                        let ended = |j| done.get(&j).copied();
                        let (done_points, running) =
                            if sw.method == sampler::Method::Bayes && k >= sw.initial {
                                let Some(h) = fixed_lag_history(sw, &props, k, jobs, ended) else {
                                    // An earlier trial the proposal must see has not ended yet.
                                    break;
                                };
                                h
                            } else {
                                // Grid, random and bayes's first points ignore the history.
                                let done_points = done
                                    .iter()
                                    .filter_map(|(j, y)| {
                                        Some((
                                            props.trials[*j].point.clone(),
                                            sw.objective.to_loss((*y)?),
                                        ))
                                    })
                                    .collect();
                                (done_points, running.values().cloned().collect())
                            };
                        let p = match propose_trial(
                            sampler.as_mut(),
                            sw,
                            &props,
                            k,
                            done_points,
                            running,
                        ) {
                            Ok(p) => p,
                            Err(why) => {
                                exhausted = true;
                                say(&why);
                                break;
                            }
                        };
                        props.trials.push(p.clone());
                        if let Err(e) = props.save(sw, &opts.root) {
                            error = Some(e);
                            break;
                        }
                        p
                    }
                };
                next += 1;
                running.insert(k, p.point.clone());
                say(&p.line(sw));
                let tx = tx.clone();
                let multi = &multi;
                scope.spawn(move || {
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run_trial(sw, &p, opts, multi)
                    }))
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("trial-{} panicked", p.trial)));
                    let _ = tx.send((p.trial, r));
                });
            }
            if running.is_empty() {
                break;
            }
            let Ok((k, r)) = rx.recv() else { break };
            running.remove(&k);
            match r {
                Ok((trained, interrupted)) => {
                    report.trained += trained as usize;
                    if interrupted {
                        report.interrupted = true;
                        continue;
                    }
                    let res = output::collect_one(sw, &opts.root, &props.trials[k]);
                    match res {
                        Ok(t) => {
                            done.insert(k, t.objective);
                            bar.inc(1);
                        }
                        Err(e) => {
                            error.get_or_insert(e);
                        }
                    }
                }
                Err(e) => {
                    say(&format!("trial-{k}: failed: {e:#}"));
                    error.get_or_insert(e.context(format!("trial-{k} failed")));
                    STOP.store(true, Ordering::SeqCst);
                }
            }
            // The outputs after every trial, and the best so far.
            match output::collect(sw, &opts.root, &props) {
                Ok(results) => {
                    if let Err(e) = output::write_all(sw, &opts.root, &results) {
                        say(&format!("could not write the sweep's outputs: {e:#}"));
                    }
                    let best = output::best(sw, &results);
                    let line = format!(
                        "{} done, running: {}{}",
                        done.len(),
                        if running.is_empty() {
                            "none".to_string()
                        } else {
                            running
                                .keys()
                                .map(|k| format!("trial-{k}"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        },
                        best.map(|b| format!(
                            "; best so far trial-{} {} = {} ({})",
                            b.trial,
                            sw.objective.name(),
                            output::show_objective(sw, b.objective),
                            output::show_params(sw, &b.values)
                        ))
                        .unwrap_or_default()
                    );
                    bar.set_message(line.clone());
                    if let Some(t) = results.iter().find(|t| t.trial == k) {
                        say(&format!(
                            "trial-{k} finished: {} = {}  [{line}]",
                            sw.objective.name(),
                            output::show_objective(sw, t.objective)
                        ));
                    }
                    report.results = results;
                }
                Err(e) => say(&format!("could not read the trials' results: {e:#}")),
            }
        }
    });
    bar.finish_and_clear();
    if STOP.load(Ordering::SeqCst) && error.is_none() {
        report.interrupted = true;
    }
    if let Some(e) = error {
        return Err(e);
    }
    if report.results.is_empty() {
        report.results = output::collect(sw, &opts.root, &props)?;
        output::write_all(sw, &opts.root, &report.results)?;
    }
    Ok(report)
}
