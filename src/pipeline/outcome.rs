//! What a scheduled command did: every stage run's outcome, and the exit code it makes.
use super::lock::Outcome;
use super::run_id::RunKey;
use crate::error::{code, exit};

/// How a stage run ended, or why it did not run.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// Up to date before the run (with the outcome it had).
    UpToDate(Outcome),
    Trained(Outcome),
    /// A parent (this stage) did not reach its `until`.
    Blocked(String),
    /// Why, with the job and its log for a job.
    Failed(String),
    /// The stage run found an input the user can fix (a damaged state file): why.
    Refused(String),
    Interrupted,
    /// Submitted, or found queued or running, and not followed (a detached run).
    Submitted(String),
}

/// What a scheduled command did: every stage run it planned, in the order they ended.
#[derive(Debug, Default)]
pub struct Report {
    /// (stage run, outcome, whether it counts for the exit code: selected by
    /// `--only`/`--from`, or every stage without them).
    pub runs: Vec<(RunKey, RunOutcome, bool)>,
    pub submitted: usize,
    pub already_queued: usize,
    /// The runs were followed to their end (always, in this process).
    pub waited: bool,
    /// The stage runs were jobs.
    pub jobs: bool,
}

impl Report {
    fn names(&self, f: impl Fn(&RunOutcome, bool) -> bool) -> Vec<String> {
        self.runs
            .iter()
            .filter(|(_, o, sel)| f(o, *sel))
            .map(|(k, ..)| k.to_string())
            .collect()
    }
    pub fn trained(&self) -> Vec<String> {
        self.names(|o, _| matches!(o, RunOutcome::Trained(_)))
    }
    pub fn up_to_date(&self) -> Vec<String> {
        self.names(|o, _| matches!(o, RunOutcome::UpToDate(_)))
    }
    pub fn until_not_met(&self) -> Vec<String> {
        self.names(|o, sel| {
            sel && matches!(
                o,
                RunOutcome::UpToDate(Outcome::UntilNotMet)
                    | RunOutcome::Trained(Outcome::UntilNotMet)
            )
        })
    }
    pub fn blocked(&self) -> Vec<String> {
        self.names(|o, _| matches!(o, RunOutcome::Blocked(_)))
    }
    pub fn failed(&self) -> Vec<String> {
        self.runs
            .iter()
            .filter_map(|(_, o, _)| match o {
                RunOutcome::Failed(why) | RunOutcome::Refused(why) => Some(why.clone()),
                _ => None,
            })
            .collect()
    }
    pub fn interrupted(&self) -> Option<String> {
        self.runs
            .iter()
            .find(|(_, o, _)| *o == RunOutcome::Interrupted)
            .map(|(k, ..)| k.to_string())
    }

    /// The error a command ends with, if any: 130 interrupted (`resume` says how to go
    /// on), 1 a stage run failed, 3 an `until` not met (without `--keep-going`).
    pub fn error(&self, keep_going: bool, resume: &str) -> Option<anyhow::Error> {
        // A failure first: it stops the runs beside it, which end interrupted.
        let failed = self.failed();
        let refused_only = self
            .runs
            .iter()
            .all(|(_, o, _)| !matches!(o, RunOutcome::Failed(_)));
        if !failed.is_empty() && refused_only {
            return Some(exit(code::BAD_INPUT, failed.join("\n")));
        }
        if !failed.is_empty() {
            let finished = self.trained();
            return Some(match (failed.len(), self.jobs) {
                (1, false) => anyhow::anyhow!("{}", failed[0]),
                _ => anyhow::anyhow!(
                    "{} stage run(s) did not finish:\n  {}{}",
                    failed.len(),
                    failed.join("\n  "),
                    if finished.is_empty() {
                        String::new()
                    } else {
                        format!("\nfinished: {}", finished.join(", "))
                    }
                ),
            });
        }
        if let Some(s) = self.interrupted() {
            return Some(exit(
                code::INTERRUPTED,
                format!(
                    "interrupted during stage `{s}`; its latest.safetensors is saved. {resume}"
                ),
            ));
        }
        let unmet = self.until_not_met();
        if !unmet.is_empty() && !keep_going {
            let blocked = self.blocked();
            return Some(exit(
                code::TARGET_NOT_MET,
                format!(
                    "stage(s) {} did not reach their `until` success rate{}. Raise the budget, or pass --keep-going to train downstream stages anyway",
                    unmet.join(", "),
                    if blocked.is_empty() {
                        String::new()
                    } else {
                        format!("; not started: {}", blocked.join(", "))
                    }
                ),
            ));
        }
        None
    }
}
