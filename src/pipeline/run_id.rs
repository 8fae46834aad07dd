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
