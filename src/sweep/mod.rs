//! Hyperparameter sweeps over one stage of a curriculum: a search space over the stage's
//! `agent.*`, `task.*` and `train.*` key paths, grid / random / Bayesian (Gaussian
//! process + expected improvement) samplers behind one trait, and trials that are
//! ordinary runs of the pipeline's runner. See docs/sweeps.md.
pub mod bayes;
pub mod distributed;
pub mod output;
pub mod run;
pub mod sampler;
pub mod space;
pub mod spec;

pub use distributed::trial_command;
pub use run::{run, SweepOptions};
pub use spec::Sweep;

/// A sweep file rather than a curriculum: a top-level `space:` and no `stages:`.
pub fn is_sweep_file(path: &std::path::Path) -> bool {
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    let Ok(serde_yaml::Value::Mapping(m)) = serde_yaml::from_str::<serde_yaml::Value>(&text) else {
        return false;
    };
    m.contains_key("space") && !m.contains_key("stages")
}

/// `curriculum sweep FILE [--jobs N] [--dry-run | --report] [--executor slurm ...]`.
pub fn command(a: &crate::cli::SweepArgs) -> anyhow::Result<i32> {
    use crate::commands::{bad_input, Exit};
    let sw = Sweep::load(&a.file).map_err(bad_input)?;
    if a.report {
        let props = run::Proposals::load(&sw, &a.checkpoints)?;
        let results = output::collect(&sw, &a.checkpoints, &props)?;
        if results.is_empty() {
            return Err(bad_input(format!(
                "{}: no trial has been proposed yet under {}",
                a.file.display(),
                sw.dir(&a.checkpoints).display()
            )));
        }
        output::write_all(&sw, &a.checkpoints, &results)?;
        print!("{}", output::report_text(&sw, &results));
        println!(
            "\nfiles: {}/{{trials.csv, best.yaml, sweep.svg}}",
            sw.dir(&a.checkpoints).display()
        );
        return Ok(0);
    }
    if a.executor == "local" {
        if let Some(flag) = a.slurm.given() {
            return Err(bad_input(format!(
                "{flag} is for --executor slurm; this sweep trains here (--executor local)"
            )));
        }
        if !a.dry_run {
            // Never train here what Slurm jobs are training now: the trials, or the
            // shared ancestors (the base curriculum's jobs).
            let mut live = crate::pipeline::executor::live_slurm_jobs(
                &crate::pipeline::executor::jobs_dir(&sw.base, &a.checkpoints),
            );
            live.extend(crate::pipeline::executor::live_slurm_jobs(
                &distributed::jobs_dir(&sw, &a.checkpoints),
            ));
            if !live.is_empty() {
                return Err(bad_input(format!(
                    "Slurm jobs are queued or running for this sweep or its base curriculum: {}; wait for them (`curriculum status {}`) or scancel them",
                    live.join(", "),
                    a.file.display()
                )));
            }
        }
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = sw
        .derive(
            &sw.space.decode(&vec![0.5; sw.space.dims()]),
            sw.seeds.first().copied(),
        )
        .map(|c| c.max_threads())
        .unwrap_or(1);
    let jobs = a.jobs.unwrap_or((cores / threads).max(1));
    if jobs == 0 {
        return Err(bad_input("--jobs 0: run at least one trial at a time"));
    }
    // As `run`: the matmul pool follows the stages' `threads`; RAYON_NUM_THREADS wins.
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", threads.min(cores).to_string());
    }
    if a.executor == "slurm" {
        let mut exec = crate::commands::slurm_executor(&a.slurm, &sw.base.executor.slurm)?;
        return distributed::command(
            &sw,
            &distributed::DistOptions {
                root: a.checkpoints.clone(),
                jobs,
                wait: a.slurm.wait,
                dry_run: a.dry_run,
                binary: crate::commands::job_binary()?,
            },
            &mut exec,
        );
    }
    let r = run(
        &sw,
        &SweepOptions {
            root: a.checkpoints.clone(),
            jobs,
            dry_run: a.dry_run,
        },
    )?;
    if a.dry_run {
        return Ok(0);
    }
    if r.interrupted {
        return Err(anyhow::Error::new(Exit {
            code: 130,
            message: format!(
                "interrupted; finished trials are kept and the running ones saved latest.safetensors. Resume with the same command: curriculum sweep {}",
                a.file.display()
            ),
        }));
    }
    print!("{}", output::report_text(&sw, &r.results));
    println!(
        "\n{} trial(s) trained now; files: {}/{{trials.csv, best.yaml, sweep.svg}}",
        r.trained,
        sw.dir(&a.checkpoints).display()
    );
    Ok(0)
}
