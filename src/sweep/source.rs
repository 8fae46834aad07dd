//! A sweep as a source of stage runs for the scheduler: the tuned stage's ancestors (one
//! run per seed, in the base curriculum's folders, trained once and shared), then every
//! trial's runs (one per seed, `sweeps/<sweep>/trial-<k>/[seed-<n>/]`), proposed as the
//! sampler can: grid and random at once, bayes's initial design at once and its GP
//! proposals as the trials they must see end. Each proposal is recorded before its
//! trial runs; after each trial the outputs (trials.csv, best.yaml, sweep.svg) are
//! written anew.
use super::output::{self, TrialResult};
use super::proposals::{self, Proposal, Proposals};
use super::sampler::{Method, Sampler};
use super::spec::Sweep;
use crate::console::Console;
use crate::pipeline::executor::jobs::{JobCommand, JobSpec};
use crate::pipeline::lock::Outcome;
use crate::pipeline::paths::{RunGuard, Shared};
use crate::pipeline::plan::Selection;
use crate::pipeline::run_id::{RunId, RunKey};
use crate::pipeline::scheduler::{RunOutcome, Source, Target};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub struct SweepSource<'a> {
    sw: &'a Sweep,
    root: PathBuf,
    /// bayes: trials in flight before the next GP proposal.
    jobs: usize,
    dry_run: bool,
    props: Proposals,
    sampler: Box<dyn Sampler>,
    results: Vec<TrialResult>,
    /// Stage runs of each trial not ended yet.
    running: BTreeMap<usize, usize>,
    /// Trials with a run that failed in this call: no more proposals after one.
    failed: BTreeSet<usize>,
    ancestors_failed: bool,
    /// Ancestor stage runs that ended without reaching their `until`.
    pub ancestors_until_not_met: Vec<String>,
    /// Trials whose stage ran now.
    pub trained: BTreeSet<usize>,
    /// The outputs (trials.csv, best.yaml, sweep.svg) could not be written: the runs
    /// still going were stopped, resumable, and the sweep ends with this error.
    pub output_error: Option<anyhow::Error>,
    started: bool,
    exhausted: bool,
    _guard: Option<RunGuard>,
}

impl<'a> SweepSource<'a> {
    pub fn new(sw: &'a Sweep, root: &Path, jobs: usize, dry_run: bool) -> anyhow::Result<Self> {
        let props = Proposals::load(sw, root)?;
        // One sweep call at a time per sweep folder (it proposes, and records proposals),
        // waiting included.
        let guard = if dry_run {
            None
        } else {
            let dir = sw.dir(root);
            std::fs::create_dir_all(&dir)
                .map_err(|e| anyhow::anyhow!("{}: cannot create it: {e}", dir.display()))?;
            Some(RunGuard::acquire_file(&dir.join(".sweep.pid"), |pid| {
                format!(
                    "{}: another `curriculum sweep` (pid {pid}) is running this sweep",
                    dir.display()
                )
            })?)
        };
        let results = output::collect(sw, root, &props)?;
        Ok(SweepSource {
            sw,
            root: root.to_path_buf(),
            jobs: jobs.max(1),
            dry_run,
            props,
            sampler: sw.sampler(),
            results,
            running: BTreeMap::new(),
            failed: BTreeSet::new(),
            ancestors_failed: false,
            ancestors_until_not_met: Vec::new(),
            trained: BTreeSet::new(),
            output_error: None,
            started: false,
            exhausted: false,
            _guard: guard,
        })
    }

    /// The trials' results as the trials' lock files have them now.
    pub fn results(&self) -> &[TrialResult] {
        &self.results
    }

    /// Trials not proposed yet (bayes, when its runs were not followed).
    pub fn left(&self) -> usize {
        if self.exhausted {
            0
        } else {
            self.sw.trials.saturating_sub(self.props.trials.len())
        }
    }

    /// The ancestors' runs, one per seed.
    fn ancestors(&self) -> anyhow::Result<Vec<Target>> {
        let sw = self.sw;
        let mut out = Vec::new();
        for seed in sw.seed_list() {
            let Some(c) = sw
                .ancestors_curriculum(seed)
                .map_err(crate::error::bad_input)?
            else {
                continue;
            };
            let index = sw.seed_list().iter().position(|s| *s == seed).unwrap_or(0) as u32;
            out.push(Target {
                cur: Arc::new(c),
                select: Selection::default(),
                shared: None,
                job: JobSpec {
                    command: JobCommand::Stage {
                        file: absolute(&sw.base_path)?,
                        seeds: sw.seeds.clone(),
                        seed: None,
                    },
                    index,
                    jobs_dir: crate::pipeline::executor::jobs::jobs_dir(&sw.base, &self.root),
                    label: sw.base.name.clone(),
                },
            });
        }
        Ok(out)
    }

    /// A trial's runs, one per seed.
    fn trial(&mut self, p: &Proposal) -> anyhow::Result<Vec<Target>> {
        let sw = self.sw;
        let seeds = sw.seed_list();
        let mut out = Vec::new();
        for (j, &seed) in seeds.iter().enumerate() {
            let cur = sw
                .trial_curriculum(p.trial, &p.values, seed)
                .map_err(|mut e| {
                    // The line is one of a derived file, not of any the user has.
                    e.line = None;
                    crate::error::bad_input(format!(
                        "{}: trial-{}'s values ({}) do not make a valid stage: {e}",
                        sw.dir(&self.root).join("proposals.json").display(),
                        p.trial,
                        sw.space.show(&p.values)
                    ))
                })?;
            let from = RunId {
                seed: cur.run.seed,
                trial: None,
            };
            out.push(Target {
                cur: Arc::new(cur),
                select: Selection::only(&sw.stage),
                shared: (!sw.ancestors.is_empty()).then(|| Shared {
                    from,
                    stages: sw.ancestors.clone(),
                }),
                job: JobSpec {
                    command: JobCommand::SweepTrial {
                        file: absolute(&sw.file)?,
                    },
                    index: (p.trial * seeds.len() + j) as u32,
                    jobs_dir: sw.jobs_dir(&self.root),
                    label: format!("{}/{}", sw.base.name, sw.name),
                },
            });
        }
        *self.running.entry(p.trial).or_default() += out.len();
        Ok(out)
    }

    /// Trial `j`'s objective once every seed of it ended (`Some(None)`: ended without
    /// one); None while one runs or has not run.
    fn trial_ended(&self, j: usize) -> Option<Option<f64>> {
        let t = self.results.iter().find(|t| t.trial == j)?;
        let over = t
            .seeds
            .iter()
            .all(|s| s.status == Outcome::Done.name() || s.status == Outcome::UntilNotMet.name());
        (over || self.failed.contains(&j)).then_some(t.objective)
    }

    /// Propose the trials that can be proposed now, recording each.
    fn propose(&mut self, console: &Console) -> anyhow::Result<Vec<Target>> {
        let sw = self.sw;
        let mut out = Vec::new();
        while !self.exhausted
            && self.props.trials.len() < sw.trials
            && self.failed.is_empty()
            && !self.ancestors_failed
        {
            let k = self.props.trials.len();
            let (done, running) = if sw.method == Method::Bayes && k >= sw.initial {
                // Fixed by k and the trials in flight, not by which run ended first.
                match proposals::fixed_lag_history(sw, &self.props, k, self.jobs, |j| {
                    self.trial_ended(j)
                }) {
                    Some(h) => h,
                    None => break,
                }
            } else {
                // Grid, random and bayes's first points ignore the history (it shows in
                // the proposal's note).
                let done = self
                    .results
                    .iter()
                    .filter_map(|t| Some((t.point.clone(), sw.objective.to_loss(t.objective?))))
                    .collect();
                let running = self
                    .props
                    .trials
                    .iter()
                    .filter(|p| self.trial_ended(p.trial).is_none())
                    .map(|p| p.point.clone())
                    .collect();
                (done, running)
            };
            let p = match proposals::propose_trial(
                self.sampler.as_mut(),
                sw,
                &self.props,
                k,
                done,
                running,
            ) {
                Ok(p) => p,
                Err(why) => {
                    self.exhausted = true;
                    console.line(&why)?;
                    break;
                }
            };
            console.line(p.line(sw))?;
            self.props.trials.push(p.clone());
            // Recorded before it runs: a rerun replays it.
            self.props.save(sw, &self.root)?;
            out.extend(self.trial(&p)?);
        }
        Ok(out)
    }
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).map_err(|e| crate::error::bad_input(format!("{}: {e}", p.display())))
}

impl Source for SweepSource<'_> {
    fn next(&mut self, console: &Console) -> anyhow::Result<Vec<Target>> {
        let sw = self.sw;
        if !self.started {
            self.started = true;
            console.line(sw.summary())?;
            console.line(format!(
                "  trials in {}/trial-<k>/",
                sw.dir(&self.root).display()
            ))?;
            if let Some(note) = self.props.note(sw, &self.root) {
                console.line(note)?;
            }
            let mut out = self.ancestors()?;
            if !out.is_empty() {
                console.line(format!(
                    "ancestors of `{}` ({}):",
                    sw.stage,
                    sw.ancestors.join(", ")
                ))?;
            }
            if self.dry_run {
                // The trials are listed after the ancestors' plan (which the scheduler
                // prints as it plans what this returns), or now if there is none.
                if out.is_empty() {
                    self.exhausted = true;
                    console.text(proposals::list_trials(sw, &self.props, &self.root)?)?;
                }
                return Ok(out);
            }
            // Every recorded trial (those up to date are planned as such), then what
            // can be proposed now.
            let recorded: Vec<Proposal> = self
                .props
                .trials
                .iter()
                .filter(|p| p.trial < sw.trials)
                .cloned()
                .collect();
            for p in &recorded {
                console.line(p.line(sw))?;
                out.extend(self.trial(p)?);
            }
            out.extend(self.propose(console)?);
            return Ok(out);
        }
        if self.dry_run {
            if !self.exhausted {
                self.exhausted = true;
                console.text(proposals::list_trials(sw, &self.props, &self.root)?)?;
            }
            return Ok(Vec::new());
        }
        self.propose(console)
    }

    fn ended(&mut self, key: &RunKey, how: &RunOutcome, console: &Console) -> anyhow::Result<()> {
        let Some(trial) = key.run.trial.as_ref().map(|t| t.index) else {
            // An ancestor.
            match how {
                RunOutcome::Trained(Outcome::UntilNotMet) | RunOutcome::Blocked(_) => {
                    self.ancestors_failed = true;
                    self.ancestors_until_not_met.push(key.to_string());
                }
                RunOutcome::Failed(_) | RunOutcome::Refused(_) => self.ancestors_failed = true,
                _ => {}
            }
            return Ok(());
        };
        match how {
            RunOutcome::Trained(_) => {
                self.trained.insert(trial);
            }
            RunOutcome::Failed(_) | RunOutcome::Refused(_) => {
                self.failed.insert(trial);
            }
            _ => {}
        }
        let left = self.running.entry(trial).or_default();
        *left = left.saturating_sub(1);
        if *left > 0 {
            return Ok(());
        }
        self.results = output::collect(self.sw, &self.root, &self.props)?;
        if let Err(e) = output::write_all(self.sw, &self.root, &self.results) {
            crate::pipeline::interrupt::stop();
            self.exhausted = true;
            self.output_error.get_or_insert(e.into());
        }
        self.report_trial(trial, console)
    }
}

impl SweepSource<'_> {
    /// `trial-k finished: episodes = 340  [3 done, running: trial-4; best so far ...]`.
    fn report_trial(&self, k: usize, console: &Console) -> anyhow::Result<()> {
        let sw = self.sw;
        let Some(t) = self.results.iter().find(|t| t.trial == k) else {
            return Ok(());
        };
        let done = self
            .results
            .iter()
            .filter(|t| t.objective.is_some())
            .count();
        let running: Vec<String> = self
            .running
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, _)| format!("trial-{k}"))
            .collect();
        let best = output::best(sw, &self.results);
        console.line(format!(
            "trial-{k} finished: {} = {}  [{done} done, running: {}{}]",
            sw.objective.name(),
            output::show_objective(sw, t.objective),
            if running.is_empty() {
                "none".to_string()
            } else {
                running.join(", ")
            },
            best.map(|b| format!(
                "; best so far trial-{} {} = {} ({})",
                b.trial,
                sw.objective.name(),
                output::show_objective(sw, b.objective),
                output::show_params(sw, &b.values)
            ))
            .unwrap_or_default()
        ))?;
        Ok(())
    }
}

/// `curriculum status SWEEP`: the ancestors' stage runs (the base's registry), then every
/// seed of every proposed trial (the sweep's).
pub fn status(
    sw: &Sweep,
    root: &Path,
    mut slurm: Option<&mut dyn crate::pipeline::executor::Executor>,
) -> anyhow::Result<(
    Vec<crate::pipeline::executor::jobs::StatusRow>,
    Option<String>,
)> {
    use crate::pipeline::executor::jobs;
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    let mut ancs = Vec::new();
    for seed in sw.seed_list() {
        if let Some(c) = sw
            .ancestors_curriculum(seed)
            .map_err(crate::error::bad_input)?
        {
            ancs.push(c);
        }
    }
    if !ancs.is_empty() {
        let curs: Vec<&crate::pipeline::spec::Curriculum> = ancs.iter().collect();
        let (r, n) = jobs::status(
            &curs,
            root,
            &jobs::jobs_dir(&sw.base, root),
            None,
            match slurm {
                Some(ref mut e) => Some(&mut **e as &mut dyn crate::pipeline::executor::Executor),
                None => None,
            },
        )?;
        rows.extend(r);
        notes.extend(n);
    }
    let props = Proposals::load(sw, root)?;
    let mut trials = Vec::new();
    for p in &props.trials {
        for seed in sw.seed_list() {
            trials.push(p.curriculum(sw, seed, root)?);
        }
    }
    if !trials.is_empty() {
        let curs: Vec<&crate::pipeline::spec::Curriculum> = trials.iter().collect();
        let (r, n) = jobs::status(&curs, root, &sw.jobs_dir(root), Some(&sw.stage), slurm)?;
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
