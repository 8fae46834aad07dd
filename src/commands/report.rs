//! `curriculum report FILE` (every stage over its seeds: IQM and medians with CIs, band
//! plots) and `curriculum compare A B` (two stages over seeds: probability of
//! improvement with its CI, a verdict, overlaid curves).
use super::args::{load_curriculum, seeds_flag};
use crate::console::Console;
use crate::error::bad_input;
use crate::report::StageReport;
use std::path::Path;

pub fn report(
    file: &Path,
    seeds: Option<&str>,
    root: &Path,
    json: bool,
    out: &Console,
) -> anyhow::Result<i32> {
    let cur = load_curriculum(file, None)?;
    let seeds = seeds_flag(seeds)?.unwrap_or_default();
    let (reports, dir) = crate::report::report(&cur, root, &seeds)?;
    if reports.is_empty() {
        return Err(bad_input(format!(
            "{}: no stage has run yet under {}",
            file.display(),
            root.display()
        )));
    }
    crate::report::write_plots(&cur, &reports, &dir).map_err(bad_input)?;
    if json {
        out.line(serde_json::to_string_pretty(&reports)?)?;
        return Ok(0);
    }
    out.text(crate::report::markdown(&cur, &reports))?;
    out.line("\nPer seed (episodes to target, best greedy success, wall time):\n")?;
    out.text(crate::report::per_seed_table(&reports))?;
    out.line(format!("\ncurves: {}/<stage>.svg", dir.display()))?;
    Ok(0)
}

/// `compare`'s two sides, each `FILE:STAGE`.
pub struct Sides<'a> {
    pub a: &'a str,
    pub b: &'a str,
}

pub fn compare(
    sides: &Sides,
    metric: &str,
    seeds: Option<&str>,
    root: &Path,
    plot: Option<&Path>,
    json: bool,
    out: &Console,
) -> anyhow::Result<i32> {
    let metric = crate::report::Metric::parse(metric).map_err(bad_input)?;
    let seeds = seeds_flag(seeds)?.unwrap_or_default();
    let (la, ra) = side(sides.a, &seeds, root)?;
    let (lb, rb) = side(sides.b, &seeds, root)?;
    let c = crate::report::compare(&la, &ra, &lb, &rb, metric, root).map_err(bad_input)?;
    if let Some(p) = plot {
        crate::report::plot_comparison(&c, &ra, &rb, p).map_err(bad_input)?;
    }
    if json {
        out.line(serde_json::to_string_pretty(&c)?)?;
    } else {
        out.text(crate::report::render_comparison(&c))?;
    }
    Ok(0)
}

/// One side of a comparison: `FILE:STAGE` over the seeds.
fn side(spec: &str, seeds: &[u64], root: &Path) -> anyhow::Result<(String, StageReport)> {
    let (file, stage) = spec.rsplit_once(':').ok_or_else(|| {
        bad_input(format!(
            "`{spec}`: give FILE:STAGE, e.g. curricula/x.yaml:e9"
        ))
    })?;
    let cur = load_curriculum(Path::new(file), None)?;
    if cur.stage(stage).is_none() {
        return Err(bad_input(format!(
            "{file}: no stage `{stage}` (stages: {})",
            cur.stage_names()
        )));
    }
    let curs = crate::report::seed_curricula(&cur, seeds)?;
    let r = crate::report::stage_report(&curs, root, stage)?;
    Ok((format!("{}:{stage}", cur.name), r))
}
