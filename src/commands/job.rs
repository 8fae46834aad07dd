//! `curriculum job` and `curriculum sweep-trial`: one stage run, as a job of a
//! distributed run executes it (a Slurm task, a child process of `--executor
//! processes`), through the same scheduler and stage-run life as a local run.
use super::args::{command_line, load_curriculum, seeds_flag};
use crate::cli::{JobArgs, SweepTrialArgs};
use crate::console::Console;
use crate::error::{bad_input, code, exit};
use crate::pipeline::executor::jobs::{job_host, task_index};
use crate::pipeline::executor::threads::Threads;
use crate::pipeline::plan::Selection;
use crate::pipeline::scheduler::{self, Options, Report, Target, Targets};
use crate::pipeline::spec::{Curriculum, StageKind};
use crate::sweep::Sweep;
use std::path::Path;
use std::sync::Arc;

/// One stage run of a curriculum; the task index picks the seed of `--seeds`.
pub fn job(a: &JobArgs, out: &Console) -> anyhow::Result<i32> {
    let cur = load_curriculum(&a.file, a.seed)?;
    let cur = match seeds_flag(a.seeds.as_deref())? {
        Some(list) => {
            let index = task_index()?.ok_or_else(|| {
                bad_input(format!(
                    "--seeds {}: which seed is this job's? Its task index comes from SLURM_ARRAY_TASK_ID or CURRICULUM_TASK_INDEX, and neither is set",
                    a.seeds.as_deref().unwrap_or_default()
                ))
            })?;
            let seed = list.get(index).ok_or_else(|| {
                bad_input(format!(
                    "task index {index} is past the seed list {list:?} (--seeds)"
                ))
            })?;
            cur.for_seed(*seed).map_err(bad_input)?
        }
        None => cur,
    };
    if cur.stage(&a.stage).is_none() {
        return Err(bad_input(format!(
            "{}: no stage `{}` (stages: {})",
            a.file.display(),
            a.stage,
            cur.stage_names()
        )));
    }
    out.line(format!(
        "job: curriculum {} stage {}{} on {}",
        cur.name,
        a.stage,
        cur.run
            .label()
            .map(|d| format!(" ({d})"))
            .unwrap_or_default(),
        job_host()
    ))?;
    let select = Selection {
        only: vec![a.stage.clone()],
        force: if a.force {
            vec![a.stage.clone()]
        } else {
            Vec::new()
        },
        ..Default::default()
    };
    let report = run_one(cur, select, None, &a.checkpoints, a.keep_going, out)?;
    if !report.blocked().is_empty() {
        return Err(exit(
            code::TARGET_NOT_MET,
            format!(
                "stage `{}` is blocked: a parent did not reach its `until`",
                a.stage
            ),
        ));
    }
    let resume = format!(
        "Resume with the same command: curriculum {}",
        command_line()
    );
    match report.error(a.keep_going, &resume) {
        Some(e) => Err(e),
        None => Ok(0),
    }
}

/// One seed of one sweep trial; the task index is `trial x seeds + the seed's position`.
pub fn sweep_trial(a: &SweepTrialArgs, out: &Console) -> anyhow::Result<i32> {
    let sw = Sweep::load(&a.file).map_err(bad_input)?;
    let seeds = sw.seed_list();
    let index = task_index()?.unwrap_or(0);
    let (k, j) = (index / seeds.len(), index % seeds.len());
    let props = crate::sweep::proposals::Proposals::load(&sw, &a.checkpoints)?;
    let Some(p) = props.trials.iter().find(|p| p.trial == k) else {
        return Err(bad_input(format!(
            "task {index}: trial-{k} is not in {}/proposals.json (did the sweep file's space, method or seed change since it was submitted?)",
            sw.dir(&a.checkpoints).display()
        )));
    };
    let seed = seeds[j];
    let tc = p.curriculum(&sw, seed, &a.checkpoints)?;
    out.line(format!(
        "sweep-trial: sweep {} trial-{k}{} ({}) on {}",
        sw.name,
        seed.map(|s| format!(" seed {s}")).unwrap_or_default(),
        crate::sweep::output::show_params(&sw, &p.values),
        job_host()
    ))?;
    let shared = (!sw.ancestors.is_empty()).then(|| crate::pipeline::paths::Shared {
        from: crate::pipeline::run_id::RunId {
            seed: tc.run.seed,
            trial: None,
        },
        stages: sw.ancestors.clone(),
    });
    let report = run_one(
        tc,
        Selection::only(&sw.stage),
        shared,
        &a.checkpoints,
        false,
        out,
    )?;
    if let Some(s) = report.interrupted() {
        return Err(exit(
            code::INTERRUPTED,
            format!("interrupted during stage `{s}`; its latest.safetensors is saved; the next `sweep` call resumes it"),
        ));
    }
    if !report.failed().is_empty() {
        return Err(anyhow::anyhow!("{}", report.failed().join("\n")));
    }
    if !report.blocked().is_empty() {
        return Err(exit(
            code::TARGET_NOT_MET,
            format!(
                "the tuned stage's ancestor(s) {} did not reach their `until`; the trials cannot start",
                report.blocked().join(", ")
            ),
        ));
    }
    // A trial that did not reach the stage's `until` is a result (censored), not a
    // failure: the job succeeds.
    let res = crate::sweep::output::collect_one(&sw, &a.checkpoints, p)?;
    let row = res.seeds.get(j);
    out.line(format!(
        "trial-{k}{}: {} = {}{}",
        seed.map(|s| format!(" seed {s}")).unwrap_or_default(),
        sw.objective.name(),
        crate::sweep::output::show_objective(&sw, row.and_then(|r| r.value)),
        row.map(|r| format!(" ({})", r.status)).unwrap_or_default()
    ))?;
    Ok(0)
}

/// The stage run of `cur` that `select` picks, here, as one job.
fn run_one(
    cur: Curriculum,
    select: Selection,
    shared: Option<crate::pipeline::paths::Shared>,
    root: &Path,
    keep_going: bool,
    out: &Console,
) -> anyhow::Result<Report> {
    let threads = select
        .only
        .first()
        .and_then(|s| cur.stage(s))
        .map(|s| match &s.kind {
            StageKind::Train { train, .. } => train.threads,
            StageKind::Graft(_) => 1,
        })
        .unwrap_or(1);
    scheduler::limit_pool_threads(threads);
    let mut target: Target = crate::pipeline::source::targets(&cur, &[], None, &select, root)?
        .pop()
        .expect("one run");
    target.cur = Arc::new(cur);
    target.shared = shared;
    let opts = Options {
        root: root.to_path_buf(),
        keep_going,
        job: true,
        ..Default::default()
    };
    scheduler::run(
        &mut Targets(Some(vec![target])),
        &mut Threads::new(1, out.clone()),
        &opts,
        out,
    )
}
