//! A sweep's proposals: where each trial goes, recorded in `proposals.json` before the
//! trial starts, so a resumed sweep replays the same points instead of asking the
//! sampler again.
use super::sampler::{self, History, Sampler};
use super::spec::Sweep;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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
    /// This trial's curriculum for one seed. Values no stage can take (a hand-edited
    /// proposals.json) are an error naming the file and the trial, not a line of the
    /// derived curriculum.
    pub fn curriculum(
        &self,
        sw: &Sweep,
        seed: Option<u64>,
        root: &Path,
    ) -> anyhow::Result<crate::pipeline::spec::Curriculum> {
        sw.trial_curriculum(self.trial, &self.values, seed)
            .map_err(|mut e| {
                e.line = None;
                crate::error::bad_input(format!(
                    "{}: trial-{}'s values ({}) do not make a valid stage: {e}",
                    Proposals::path(sw, root).display(),
                    self.trial,
                    sw.space.show(&self.values)
                ))
            })
    }

    /// `trial-k: params  (how it was proposed)`, as the drivers print it.
    pub fn line(&self, sw: &Sweep) -> String {
        let how = if self.how.is_empty() {
            String::new()
        } else {
            format!("  ({})", self.how)
        };
        format!("trial-{}: {}{how}", self.trial, sw.space.show(&self.values))
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Proposals {
    /// `Sweep::proposal_hash` when they were made.
    pub hash: String,
    pub trials: Vec<Proposal>,
    /// Set by `load` when the recorded proposals were made for another space, method or
    /// seed, and so were dropped.
    #[serde(skip)]
    pub dropped: bool,
}

impl Proposals {
    pub fn path(sw: &Sweep, root: &Path) -> PathBuf {
        sw.dir(root).join("proposals.json")
    }
    /// The recorded proposals if they were made for this space, method and seed.
    pub fn load(sw: &Sweep, root: &Path) -> anyhow::Result<Proposals> {
        let path = Self::path(sw, root);
        if !path.exists() {
            return Ok(Proposals {
                hash: sw.proposal_hash(),
                ..Default::default()
            });
        }
        let text = std::fs::read_to_string(&path).map_err(|e| {
            crate::error::bad_input(format!(
                "{}: cannot read the sweep's proposals ({e}); move it away to start them afresh",
                path.display()
            ))
        })?;
        let p: Proposals = serde_json::from_str(&text).map_err(|e| {
            crate::error::bad_input(format!(
                "{}: unreadable ({e}); move it away to start the sweep's proposals afresh",
                path.display()
            ))
        })?;
        if p.hash != sw.proposal_hash() {
            return Ok(Proposals {
                hash: sw.proposal_hash(),
                trials: Vec::new(),
                dropped: true,
            });
        }
        Ok(p)
    }
    /// The note to show when `load` dropped the recorded proposals.
    pub fn note(&self, sw: &Sweep, root: &Path) -> Option<String> {
        self.dropped.then(|| {
            format!(
                "{}: the space, method or seed changed since these proposals were made; proposing afresh",
                Self::path(sw, root).display()
            )
        })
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
    sampler: &mut dyn Sampler,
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

/// `--dry-run`: every trial's values (recorded, or as the sampler would propose them),
/// each trial's curriculum derived (so validated); nothing is written.
pub fn list_trials(sw: &Sweep, props: &Proposals, root: &Path) -> anyhow::Result<String> {
    let mut s = sw.sampler();
    let mut text = String::from("trials:\n");
    for k in 0..sw.trials {
        let p = match props.trials.get(k) {
            Some(p) => p.clone(),
            None if sw.method == sampler::Method::Bayes && k >= sw.initial => {
                text.push_str(&format!(
                    "  trial-{k:<4} (proposed by the GP once {} trials are done)\n",
                    sw.initial
                ));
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
            p.curriculum(sw, seed, root)?;
        }
        text.push_str(&format!("  trial-{k:<4} {}\n", sw.space.show(&p.values)));
    }
    Ok(text)
}
