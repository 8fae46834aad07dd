//! `curriculum run FILE`: bring every stage (of every seed) up to date, here or as jobs.
use super::args::{command_line, load_curriculum, seeds_flag};
use crate::cli::RunArgs;
use crate::console::Console;
use crate::error::bad_input;
use crate::pipeline::executor::{jobs, local::Processes, threads::Threads, Executor, ExecutorKind};
use crate::pipeline::paths::curriculum_dir;
use crate::pipeline::plan::Selection;
use crate::pipeline::scheduler::{self, Options, Targets};

pub fn run(a: &RunArgs, out: &Console) -> anyhow::Result<i32> {
    let cur = load_curriculum(&a.file, a.seed)?;
    let seeds = seeds_flag(a.seeds.as_deref())?.unwrap_or_else(|| cur.seeds.clone());
    // Default jobs: jobs x threads <= cores.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = cur.max_threads();
    let slots = a.jobs.unwrap_or((cores / threads).max(1));
    if slots == 0 {
        return Err(bad_input("--jobs 0: run at least one stage at a time"));
    }
    scheduler::limit_pool_threads(threads.min(cores));
    let select = Selection {
        force: a.force.clone(),
        only: a.only.clone(),
        from: a.from_stage.clone(),
        keep_going: a.keep_going,
    };
    let targets = crate::pipeline::source::targets(&cur, &seeds, a.seed, &select, &a.checkpoints)?;
    let dir = curriculum_dir(&cur, &a.checkpoints);
    let shown_seeds = |sep: &str| {
        if seeds.is_empty() {
            String::new()
        } else {
            format!("{sep}{seeds:?}")
        }
    };
    let mut exec: Box<dyn Executor> = match a.executor {
        ExecutorKind::Local => {
            if let Some(flag) = a.slurm.given() {
                return Err(bad_input(format!(
                    "{flag} is for --executor slurm; this run trains here (--executor local)"
                )));
            }
            if !a.dry_run {
                refuse_live_slurm_jobs(&jobs::jobs_dir(&cur, &a.checkpoints), a)?;
            }
            out.line(format!(
                "curriculum {} ({}), checkpoints in {}{}",
                cur.name,
                a.file.display(),
                dir.display(),
                shown_seeds("/seed-N for seeds ")
            ))?;
            Box::new(Threads::new(slots, out.clone()))
        }
        kind => {
            out.line(format!(
                "curriculum {} ({}), checkpoints in {}, executor {}{}",
                cur.name,
                a.file.display(),
                dir.display(),
                kind.name(),
                shown_seeds(", seeds ")
            ))?;
            match kind {
                ExecutorKind::Slurm => {
                    Box::new(super::args::slurm_executor(&a.slurm, &cur.executor.slurm)?)
                }
                _ => Box::new(Processes::new(slots)),
            }
        }
    };
    let opts = Options {
        root: a.checkpoints.clone(),
        dry_run: a.dry_run,
        keep_going: a.keep_going,
        wait: a.slurm.wait,
        binary: jobs::job_binary()?,
        job: false,
    };
    let report = scheduler::run(&mut Targets(Some(targets)), exec.as_mut(), &opts, out)?;
    if a.dry_run {
        return Ok(0);
    }
    if !report.waited {
        if report.submitted + report.already_queued > 0 {
            out.line(format!(
                "{} stage run(s) submitted, {} already queued or running; follow them with `curriculum status {}`",
                report.submitted,
                report.already_queued,
                a.file.display()
            ))?;
        }
        return Ok(0);
    }
    let resume = format!(
        "Resume with the same command: curriculum {}",
        command_line()
    );
    if let Some(e) = report.error(a.keep_going, &resume) {
        return Err(e);
    }
    if report.jobs {
        out.line(format!(
            "done: {} stage run(s) trained as jobs",
            report.trained().len()
        ))?;
    } else {
        out.line(format!(
            "done: {} stage(s) trained, {} already up to date",
            report.trained().len(),
            report.up_to_date().len()
        ))?;
    }
    Ok(0)
}

/// Never train here what Slurm jobs are training now.
fn refuse_live_slurm_jobs(jobs_dir: &std::path::Path, a: &RunArgs) -> anyhow::Result<()> {
    let live = jobs::live_slurm_jobs(jobs_dir);
    if live.is_empty() {
        return Ok(());
    }
    Err(bad_input(format!(
        "Slurm jobs are queued or running for this curriculum: {}; wait for them (`curriculum status {}`) or scancel them",
        live.join(", "),
        a.file.display()
    )))
}
