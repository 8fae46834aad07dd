//! What each seed's run of a stage left: the lock's numbers and the learning curve from
//! metrics.csv, and a stage's report over its seeds (IQM, median, CIs).
use super::stats;
use crate::pipeline::lock::{Lock, Outcome};
use crate::pipeline::paths::curriculum_dir;
use crate::pipeline::spec::{Curriculum, StageKind};
use serde::Serialize;
use std::path::{Path, PathBuf};

pub const RESAMPLES: usize = 2000;
pub(super) const SEED: u64 = 20211206;

/// One stage run (stage x seed) as the report sees it.
#[derive(Debug, Clone, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    pub outcome: Option<String>,
    /// Episodes until `until` held; None if it never did.
    pub reached_at: Option<u64>,
    pub episodes: u64,
    pub budget: u64,
    /// The stage has an `until`.
    pub has_target: bool,
    pub greedy_success: Option<f64>,
    pub final_success_rate: Option<f64>,
    pub seconds: f64,
    pub steps: u64,
    /// Episodes trained by every stage this one's weights descend from (its lineage:
    /// parent, grandparent, ...), from this seed's lock; None when one of them has no
    /// finished entry there. Graft stages count 0.
    pub lineage_episodes: Option<u64>,
    /// The moving success rate after each episode (metrics.csv order).
    #[serde(skip)]
    pub curve: Vec<f64>,
    /// Why this seed's curve is left out of the plots (its metrics.csv is missing or
    /// does not agree with the lock), naming the file; None when it is drawn.
    pub curve_excluded: Option<String>,
}

/// A statistic with its 95% CI.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Estimate {
    pub value: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Estimate {
    pub(super) fn of(xs: &[f64], stat: fn(&[f64]) -> f64, seed: u64) -> Estimate {
        let (lo, hi) = stats::bootstrap_ci(xs, stat, RESAMPLES, 0.95, seed);
        Estimate {
            value: stat(xs),
            lo,
            hi,
        }
    }
    pub(super) fn show(&self, digits: usize) -> String {
        if self.value.is_nan() {
            return "-".into();
        }
        format!(
            "{:.d$} [{:.d$}, {:.d$}]",
            self.value,
            self.lo,
            self.hi,
            d = digits
        )
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct StageReport {
    pub stage: String,
    pub seeds: Vec<SeedResult>,
    /// Seeds whose run finished (any outcome).
    pub finished: usize,
    /// Seeds that reached the target.
    pub reached: usize,
    pub episodes_median: Estimate,
    pub episodes_iqm: Estimate,
    pub greedy_mean: Estimate,
    pub greedy_iqm: Estimate,
    pub seconds_mean: f64,
    pub steps_per_second: f64,
    /// Where the seeds came from when it is not simply what was asked for: seed folders
    /// found without `--seeds`, or seed folders next to the run that was reported.
    pub seed_source: Option<String>,
    /// Seeds left out of the curve, and why.
    pub notes: Vec<String>,
    /// The stages its weights descend from, nearest first (`compare --metric total`
    /// counts their episodes too).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub lineage: Vec<String>,
}

/// The seeds of a curriculum: its `seeds:` list or `--seeds`, else its one seed.
pub fn seed_curricula(cur: &Curriculum, seeds: &[u64]) -> anyhow::Result<Vec<Curriculum>> {
    let list = if seeds.is_empty() { &cur.seeds } else { seeds };
    crate::pipeline::source::runs(cur, list)
}

/// What one seed's run of `stage` left.
pub fn seed_result(c: &Curriculum, root: &Path, stage: &str) -> anyhow::Result<Option<SeedResult>> {
    let dir = curriculum_dir(c, root);
    let lock = Lock::load(&dir.join("curriculum.lock"))?;
    let Some(e) = lock.stages.get(stage) else {
        return Ok(None);
    };
    // A finished entry counts only while its checkpoint is the one the lock recorded: a
    // lock copied or kept from another run can name stages whose folders are gone or
    // were retrained, and their numbers are not this folder's results.
    if e.outcome != Outcome::Incomplete {
        let fin = dir.join(stage).join("final.safetensors");
        if !fin.exists() || crate::checkpoint::file_hash(&fin).ok() != e.checkpoint_hash {
            return Ok(None);
        }
        let current = crate::pipeline::plan::fingerprints(c)
            .into_iter()
            .find(|(name, ..)| name == stage)
            .map(|(.., fingerprint)| fingerprint);
        if current.as_deref() != Some(e.fingerprint.as_str()) {
            eprintln!(
                "note: {}: a result of an earlier version of {} (its fingerprint changed; `run` would train it again)",
                dir.join(stage).display(),
                c.path.display()
            );
        }
    }
    let st = c.stage(stage).expect("stage of this curriculum");
    let (budget, has_target) = match &st.kind {
        StageKind::Train { train, .. } => (train.episodes, train.until.is_some()),
        StageKind::Graft(_) => (0, false),
    };
    // The curve, from a metrics file that agrees with the lock: one row for each of the
    // episodes a finished run recorded (a running one may be ahead of its lock).
    let (curve, curve_excluded) = match &st.kind {
        StageKind::Graft(_) => (Vec::new(), None),
        StageKind::Train { train, .. } => {
            // A stage that stopped on `until` dropped the episodes its other envs ran.
            let expect = (e.outcome != Outcome::Incomplete).then_some(e.episodes);
            let dropped = train.envs.saturating_sub(1) as u64;
            let path = dir.join(stage).join("metrics.csv");
            match crate::metrics::read_checked(&path, expect, dropped) {
                Ok(rows) => (rows.iter().map(|r| r.success_rate).collect(), None),
                Err(err) => (Vec::new(), Some(err.to_string())),
            }
        }
    };
    let lineage_episodes = c
        .lineage(stage)
        .iter()
        .map(|s| match &s.kind {
            StageKind::Graft(_) => lock.stages.get(&s.name).map(|_| 0),
            StageKind::Train { .. } => lock
                .stages
                .get(&s.name)
                .filter(|e| e.outcome != Outcome::Incomplete)
                .map(|e| e.episodes),
        })
        .sum::<Option<u64>>();
    Ok(Some(SeedResult {
        seed: c.seed,
        outcome: Some(e.outcome.name().to_string()),
        reached_at: e.reached_at.filter(|_| e.outcome != Outcome::Incomplete),
        episodes: e.episodes,
        budget,
        has_target,
        greedy_success: e.greedy_success,
        final_success_rate: e.success_rate,
        seconds: e.seconds,
        steps: e.steps,
        lineage_episodes,
        curve,
        curve_excluded,
    }))
}

/// `seed-<n>/` folders holding a lock under the curriculum's folder, by seed.
pub fn seed_folders(cur: &Curriculum, root: &Path) -> Vec<u64> {
    let mut seeds: Vec<u64> = std::fs::read_dir(root.join(&cur.name))
        .map(|rd| {
            rd.flatten()
                .filter(|e| e.path().join("curriculum.lock").is_file())
                .filter_map(|e| {
                    e.file_name()
                        .to_str()?
                        .strip_prefix("seed-")?
                        .parse::<u64>()
                        .ok()
                })
                .collect()
        })
        .unwrap_or_default();
    seeds.sort();
    seeds
}

/// The curricula to report on, and a note when they are not simply the ones asked for.
/// A curriculum with no `seeds:` list, asked for without `--seeds`, whose own folder
/// holds no run, stands for the `seed-<n>/` folders a `--seeds` run left there (as
/// `inspect DIR` walks them). When its folder holds a run as well, that run is
/// reported and the note says which seed folders are there and which flag shows them.
fn with_seed_folders(
    curs: &[Curriculum],
    root: &Path,
) -> anyhow::Result<(Vec<Curriculum>, Option<String>)> {
    let [c] = curs else {
        return Ok((curs.to_vec(), None));
    };
    if c.run.dir().is_some() || !c.seeds.is_empty() {
        return Ok((curs.to_vec(), None));
    }
    let found = seed_folders(c, root);
    if found.is_empty() {
        return Ok((curs.to_vec(), None));
    }
    let dir = root.join(&c.name);
    let list = found
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(",");
    if dir.join("curriculum.lock").is_file() {
        return Ok((
            curs.to_vec(),
            Some(format!(
                "{} also holds seed folders (seeds {list}); pass --seeds {list} to report those instead",
                dir.display()
            )),
        ));
    }
    let seeded = seed_curricula(c, &found)?;
    Ok((
        seeded,
        Some(format!(
            "no --seeds given: reporting the seed folders found in {} (seeds {list})",
            dir.display()
        )),
    ))
}

/// Every seed's result for `stage` (see [`seed_result`]; seed folders are found as
/// `with_seed_folders` says), with the statistics over them.
pub fn stage_report(curs: &[Curriculum], root: &Path, stage: &str) -> anyhow::Result<StageReport> {
    let (curs, found) = with_seed_folders(curs, root)?;
    stage_report_over(&curs, root, stage, found)
}

/// [`stage_report`] over exactly `curs`, with `seed_source` as the note on where they
/// came from.
fn stage_report_over(
    curs: &[Curriculum],
    root: &Path,
    stage: &str,
    seed_source: Option<String>,
) -> anyhow::Result<StageReport> {
    let mut seeds = Vec::new();
    for c in curs {
        if let Some(r) = seed_result(c, root, stage)? {
            seeds.push(r);
        }
    }
    let mut r = StageReport::of(stage, seeds, seed_source);
    if let Some(c) = curs.first() {
        r.lineage = c.lineage(stage).iter().map(|s| s.name.clone()).collect();
    }
    Ok(r)
}

impl StageReport {
    /// The statistics over `seeds` (the finished ones) of `stage`.
    pub fn of(stage: &str, seeds: Vec<SeedResult>, seed_source: Option<String>) -> StageReport {
        let done: Vec<&SeedResult> = seeds
            .iter()
            .filter(|r| r.outcome.as_deref() != Some("incomplete"))
            .collect();
        let eps: Vec<f64> = done
            .iter()
            .map(|r| stats::censored(r.reached_at, r.budget))
            .collect();
        let greedy: Vec<f64> = done.iter().filter_map(|r| r.greedy_success).collect();
        let secs: Vec<f64> = done.iter().map(|r| r.seconds).collect();
        let steps: u64 = done.iter().map(|r| r.steps).sum();
        StageReport {
            stage: stage.to_string(),
            finished: done.len(),
            reached: done.iter().filter(|r| r.reached_at.is_some()).count(),
            episodes_median: Estimate::of(&eps, stats::median, SEED),
            episodes_iqm: Estimate::of(&eps, stats::iqm, SEED + 1),
            greedy_mean: Estimate::of(&greedy, stats::mean, SEED + 2),
            greedy_iqm: Estimate::of(&greedy, stats::iqm, SEED + 3),
            seconds_mean: stats::mean(&secs),
            steps_per_second: steps as f64 / secs.iter().sum::<f64>().max(1e-9),
            seed_source,
            lineage: Vec::new(),
            notes: seeds
                .iter()
                .filter_map(|r| {
                    r.curve_excluded.as_ref().map(|why| {
                        format!(
                            "seed {}: curve left out ({why}); its lock results still count",
                            r.seed
                        )
                    })
                })
                .collect(),
            seeds,
        }
    }
}

/// `seed 3, seed 5` for the seeds whose curves are left out, if any.
pub(super) fn excluded_seeds(seeds: &[SeedResult]) -> Option<String> {
    let v: Vec<String> = seeds
        .iter()
        .filter(|r| r.curve_excluded.is_some())
        .map(|r| format!("seed {}", r.seed))
        .collect();
    (!v.is_empty()).then(|| v.join(", "))
}

/// `report`: every train stage of the curriculum over its seeds that has a result.
/// Returns the reports and the folder their plots go to (see [`write_plots`]).
pub fn report(
    cur: &Curriculum,
    root: &Path,
    seeds: &[u64],
) -> anyhow::Result<(Vec<StageReport>, PathBuf)> {
    // The seed folders are looked for once, for every stage.
    let (curs, found) = with_seed_folders(&seed_curricula(cur, seeds)?, root)?;
    let out = root.join(&cur.name).join("report");
    let mut reports = Vec::new();
    for st in &cur.stages {
        if !matches!(st.kind, StageKind::Train { .. }) {
            continue;
        }
        let r = stage_report_over(&curs, root, &st.name, found.clone())?;
        if r.seeds.is_empty() {
            continue;
        }
        reports.push(r);
    }
    Ok((reports, out))
}
