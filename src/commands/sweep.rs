//! `curriculum sweep FILE`: a sweep's trials through the scheduler, here or as jobs;
//! `--report` prints the trials' table.
use crate::cli::SweepArgs;
use crate::console::Console;
use crate::error::{bad_input, code, exit};
use crate::pipeline::executor::{jobs, local::Processes, threads::Threads, Executor, ExecutorKind};
use crate::pipeline::scheduler::{self, Options};
use crate::sweep::{output, proposals::Proposals, Sweep, SweepSource};

pub fn sweep(a: &SweepArgs, out: &Console) -> anyhow::Result<i32> {
    let sw = Sweep::load(&a.file).map_err(bad_input)?;
    let files = format!(
        "{}/{{trials.csv, best.yaml, sweep.svg}}",
        sw.dir(&a.checkpoints).display()
    );
    if a.report {
        let props = Proposals::load(&sw, &a.checkpoints)?;
        let results = output::collect(&sw, &a.checkpoints, &props)?;
        if results.is_empty() {
            return Err(bad_input(format!(
                "{}: no trial has been proposed yet under {}",
                a.file.display(),
                sw.dir(&a.checkpoints).display()
            )));
        }
        output::write_all(&sw, &a.checkpoints, &results)?;
        out.text(output::report_text(&sw, &results))?;
        out.line(format!("\nfiles: {files}"))?;
        return Ok(0);
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = sw
        .derive(
            &sw.space.decode(&vec![0.5; sw.space.dims()]),
            sw.seeds.first().copied(),
        )
        .map(|c| c.max_threads())
        .unwrap_or(1);
    let slots = a.jobs.unwrap_or((cores / threads).max(1));
    if slots == 0 {
        return Err(bad_input("--jobs 0: run at least one trial at a time"));
    }
    scheduler::limit_pool_threads(threads.min(cores));
    let mut exec: Box<dyn Executor> = match a.executor {
        ExecutorKind::Local => {
            if let Some(flag) = a.slurm.given() {
                return Err(bad_input(format!(
                    "{flag} is for --executor slurm; this sweep trains here (--executor local)"
                )));
            }
            if !a.dry_run {
                refuse_live_slurm_jobs(&sw, a)?;
            }
            Box::new(Threads::new(slots, out.clone()))
        }
        ExecutorKind::Slurm => Box::new(super::args::slurm_executor(
            &a.slurm,
            &sw.base.executor.slurm,
        )?),
        ExecutorKind::Processes => Box::new(Processes::new(slots)),
    };
    let mut source = SweepSource::new(&sw, &a.checkpoints, slots, a.dry_run)?;
    let opts = Options {
        root: a.checkpoints.clone(),
        dry_run: a.dry_run,
        wait: a.slurm.wait,
        binary: jobs::job_binary()?,
        ..Default::default()
    };
    let report = scheduler::run(&mut source, exec.as_mut(), &opts, out)?;
    if a.dry_run {
        return Ok(0);
    }
    let written = match source.output_error.take() {
        Some(e) => Err(e),
        // Every trial up to date: the outputs as the trials have them now.
        None => output::write_all(&sw, &a.checkpoints, source.results()).map_err(Into::into),
    };
    written.map_err(|e| bad_input(format!("the sweep's outputs: {e:#}")))?;
    if !source.ancestors_until_not_met.is_empty() || !report.blocked().is_empty() {
        let names = if source.ancestors_until_not_met.is_empty() {
            report.blocked()
        } else {
            source.ancestors_until_not_met.clone()
        };
        return Err(exit(
            code::TARGET_NOT_MET,
            format!(
                "the tuned stage's ancestor(s) {} did not reach their `until`; the trials cannot start",
                names.join(", ")
            ),
        ));
    }
    if !report.waited {
        return detached(&sw, a, &report, &source, &files, out);
    }
    if let Some(s) = report.interrupted().filter(|_| report.failed().is_empty()) {
        return Err(exit(
            code::INTERRUPTED,
            format!(
                "interrupted during `{s}`; finished trials are kept and the running ones saved latest.safetensors. Resume with the same command: curriculum sweep {}",
                a.file.display()
            ),
        ));
    }
    out.text(output::report_text(&sw, source.results()))?;
    let failed = report.failed();
    if !failed.is_empty() {
        return Err(anyhow::anyhow!(
            "{} stage run(s) did not finish:\n  {}\nfix the cause and run the same command again: only those trials (and the trials not yet proposed) run",
            failed.len(),
            failed.join("\n  ")
        ));
    }
    if !report.jobs {
        out.line(format!(
            "\n{} trial(s) trained now; files: {files}",
            source.trained.len()
        ))?;
    } else if report.submitted + report.already_queued == 0 {
        out.line(format!(
            "\nevery trial was up to date; nothing was submitted; files: {files}"
        ))?;
    } else {
        out.line(format!(
            "\n{} trial job(s) ran now; files: {files}",
            report.submitted + report.already_queued
        ))?;
    }
    Ok(0)
}

/// Slurm without `--wait`: what was submitted, and what to do next.
fn detached(
    sw: &Sweep,
    a: &SweepArgs,
    report: &scheduler::Report,
    source: &SweepSource,
    files: &str,
    out: &Console,
) -> anyhow::Result<i32> {
    if report.submitted + report.already_queued == 0 && source.left() == 0 {
        out.line("every trial is up to date; nothing to submit")?;
        out.text(output::report_text(sw, source.results()))?;
        out.line(format!("\nfiles: {files}"))?;
        return Ok(0);
    }
    out.line(format!(
        "{} job(s) submitted, {} already queued or running; follow them with `curriculum status {}`, and once they end `curriculum sweep {} --report`",
        report.submitted,
        report.already_queued,
        a.file.display(),
        a.file.display()
    ))?;
    if source.left() > 0 {
        out.line(format!(
            "{} more trial(s) are proposed by the GP from the finished ones: run `curriculum sweep {} --executor slurm` again once trials have finished (or pass --wait)",
            source.left(),
            a.file.display()
        ))?;
    }
    Ok(0)
}

/// Never train here what Slurm jobs are training now: the trials, or the shared
/// ancestors (the base curriculum's jobs).
fn refuse_live_slurm_jobs(sw: &Sweep, a: &SweepArgs) -> anyhow::Result<()> {
    let mut live = jobs::live_slurm_jobs(&jobs::jobs_dir(&sw.base, &a.checkpoints));
    live.extend(jobs::live_slurm_jobs(&sw.jobs_dir(&a.checkpoints)));
    if live.is_empty() {
        return Ok(());
    }
    Err(bad_input(format!(
        "Slurm jobs are queued or running for this sweep or its base curriculum: {}; wait for them (`curriculum status {}`) or scancel them",
        live.join(", "),
        a.file.display()
    )))
}
