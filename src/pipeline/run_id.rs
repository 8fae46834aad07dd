//! What a stage run is called: [`RunId`] (which run of a curriculum: a seed, a sweep
//! trial) and [`RunKey`] (a stage of one run), with the folder and the display name each
//! gives.
use std::fmt;

/// A sweep trial a run belongs to.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Trial {
    /// The sweep's name (its folder under `sweeps/`).
    pub sweep: String,
    pub index: usize,
}

/// Which run of a curriculum: a seed of a multi-seed run, a sweep trial, both, or
/// neither (the file run as it is).
#[derive(Debug, Clone, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RunId {
    pub seed: Option<u64>,
    pub trial: Option<Trial>,
}

impl RunId {
    pub fn seed(seed: u64) -> RunId {
        RunId {
            seed: Some(seed),
            trial: None,
        }
    }

    /// The run's folder below `<checkpoints>/<curriculum>/` (None: that folder itself).
    pub fn dir(&self) -> Option<String> {
        let seed = self.seed.map(|s| format!("seed-{s}"));
        match (&self.trial, seed) {
            (None, s) => s,
            (Some(t), None) => Some(format!("sweeps/{}/trial-{}", t.sweep, t.index)),
            (Some(t), Some(s)) => Some(format!("sweeps/{}/trial-{}/{s}", t.sweep, t.index)),
        }
    }

    /// The run whose folder is `dir` (what `dir()` gives; None for anything else).
    pub fn from_dir(dir: Option<&str>) -> Option<RunId> {
        let Some(d) = dir else {
            return Some(RunId::default());
        };
        let seed = |s: &str| s.strip_prefix("seed-").and_then(|n| n.parse().ok());
        let parts: Vec<&str> = d.split('/').collect();
        match parts.as_slice() {
            [s] => Some(RunId::seed(seed(s)?)),
            ["sweeps", sweep, t, rest @ ..] if rest.len() <= 1 => Some(RunId {
                seed: match rest {
                    [s] => Some(seed(s)?),
                    _ => None,
                },
                trial: Some(Trial {
                    sweep: sweep.to_string(),
                    index: t.strip_prefix("trial-")?.parse().ok()?,
                }),
            }),
            _ => None,
        }
    }

    /// How the run is shown: `seed-3`, `trial-2`, `trial-2/seed-3` (None: the only run).
    pub fn label(&self) -> Option<String> {
        let seed = self.seed.map(|s| format!("seed-{s}"));
        match (&self.trial, seed) {
            (None, s) => s,
            (Some(t), None) => Some(format!("trial-{}", t.index)),
            (Some(t), Some(s)) => Some(format!("trial-{}/{s}", t.index)),
        }
    }

    /// A stage run's display name: `seed-3/e8`, `trial-2/seed-3/tuned`, `e8`.
    pub fn name(&self, stage: &str) -> String {
        match self.label() {
            Some(l) => format!("{l}/{stage}"),
            None => stage.to_string(),
        }
    }
}

/// One stage run: a stage of one run of a curriculum.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RunKey {
    pub run: RunId,
    pub stage: String,
}

impl fmt::Display for RunKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.run.name(&self.stage))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_is_found_again_from_its_folder() {
        let t = Trial {
            sweep: "lr".into(),
            index: 3,
        };
        for run in [
            RunId::default(),
            RunId::seed(7),
            RunId {
                seed: None,
                trial: Some(t.clone()),
            },
            RunId {
                seed: Some(2),
                trial: Some(t),
            },
        ] {
            assert_eq!(RunId::from_dir(run.dir().as_deref()), Some(run.clone()));
        }
        assert_eq!(
            RunId {
                seed: Some(2),
                trial: Some(Trial {
                    sweep: "lr".into(),
                    index: 3
                })
            }
            .name("tuned"),
            "trial-3/seed-2/tuned"
        );
        assert_eq!(RunId::from_dir(Some("elsewhere")), None);
    }
}
