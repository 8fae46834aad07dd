//! `curriculum status FILE`: where each stage run of a curriculum (or each trial of a
//! sweep) is, from the lock files and, for Slurm jobs, Slurm itself.
use super::args::{load_curriculum, seeds_flag};
use crate::console::Console;
use crate::error::bad_input;
use crate::pipeline::executor::jobs::{self, StatusRow};
use crate::pipeline::executor::slurm::Slurm;
use crate::pipeline::executor::Executor;
use std::path::Path;

pub fn status(file: &Path, seeds: Option<&str>, root: &Path, out: &Console) -> anyhow::Result<i32> {
    let mut slurm = Slurm::new(Default::default()).ok();
    let ex = slurm.as_mut().map(|s| s as &mut dyn Executor);
    let (rows, note) = if crate::sweep::is_sweep_file(file) {
        if seeds.is_some() {
            return Err(bad_input(
                "--seeds: a sweep's trials run the seeds its file names (`seeds:`)",
            ));
        }
        let sw = crate::sweep::Sweep::load(file).map_err(bad_input)?;
        out.line(format!(
            "sweep {} ({}): {} trials of stage `{}` of {}, in {}",
            sw.name,
            file.display(),
            sw.trials,
            sw.stage,
            sw.base_path.display(),
            sw.dir(root).display()
        ))?;
        crate::sweep::source::status(&sw, root, ex)?
    } else {
        let cur = load_curriculum(file, None)?;
        let seeds = seeds_flag(seeds)?.unwrap_or_else(|| cur.seeds.clone());
        let curs = crate::pipeline::source::runs(&cur, &seeds)?;
        out.line(format!(
            "curriculum {} ({}), checkpoints in {}",
            cur.name,
            file.display(),
            root.join(&cur.name).display()
        ))?;
        let refs: Vec<_> = curs.iter().collect();
        jobs::status(&refs, root, &jobs::jobs_dir(&cur, root), None, ex)?
    };
    out.text(table(&rows))?;
    if let Some(n) = note {
        out.line(format!("note: {n}"))?;
    }
    Ok(0)
}

fn table(rows: &[StatusRow]) -> String {
    let mut t = crate::inspect::Table::new(&["stage run", "state", "job", "", "log"]);
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    for r in rows {
        *counts.entry(r.state.clone()).or_default() += 1;
        let show_log = !matches!(r.state.as_str(), "done" | "until not met");
        t.row(vec![
            r.name.clone(),
            r.state.clone(),
            r.job.clone().unwrap_or_else(|| "-".into()),
            r.detail.clone(),
            match (&r.log, show_log) {
                (Some(l), true) => l.display().to_string(),
                _ => String::new(),
            },
        ]);
    }
    format!(
        "{}\n{}\n",
        t.render("  "),
        counts
            .iter()
            .map(|(k, v)| format!("{v} {k}"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}
