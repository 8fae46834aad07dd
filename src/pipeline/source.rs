//! A curriculum as a source of stage runs: one run per seed (the file itself without
//! seeds), each with its job command for job executors (`curriculum job FILE --stage S`,
//! the task index being the seed's position in the list).
use super::executor::jobs::{jobs_dir, JobCommand, JobSpec};
use super::plan::Selection;
use super::scheduler::Target;
use super::spec::Curriculum;
use std::path::Path;
use std::sync::Arc;

/// The curriculum's runs: one per seed of `seeds`, or the file as it is without seeds.
pub fn runs(cur: &Curriculum, seeds: &[u64]) -> anyhow::Result<Vec<Curriculum>> {
    if seeds.is_empty() {
        return Ok(vec![cur.clone()]);
    }
    seeds
        .iter()
        .map(|&s| cur.for_seed(s).map_err(crate::error::bad_input))
        .collect()
}

/// The runs of `cur` over `seeds` as scheduler targets. `seed`: the `--seed` override
/// the jobs pass on.
pub fn targets(
    cur: &Curriculum,
    seeds: &[u64],
    seed: Option<u64>,
    select: &Selection,
    root: &Path,
) -> anyhow::Result<Vec<Target>> {
    let file = std::path::absolute(&cur.path)
        .map_err(|e| crate::error::bad_input(format!("{}: {e}", cur.path.display())))?;
    Ok(runs(cur, seeds)?
        .into_iter()
        .enumerate()
        .map(|(i, c)| Target {
            cur: Arc::new(c),
            select: select.clone(),
            shared: None,
            job: JobSpec {
                command: JobCommand::Stage {
                    file: file.clone(),
                    seeds: seeds.to_vec(),
                    seed,
                },
                index: i as u32,
                jobs_dir: jobs_dir(cur, root),
                label: cur.name.clone(),
            },
        })
        .collect())
}
