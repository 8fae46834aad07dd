//! `curriculum validate FILE` and `curriculum dag FILE`.
use super::args::load_curriculum;
use crate::console::Console;
use std::path::Path;

pub fn validate(file: &Path, out: &Console) -> anyhow::Result<i32> {
    let cur = load_curriculum(file, None)?;
    out.line(format!(
        "{}: ok ({} stages: {})",
        file.display(),
        cur.stages.len(),
        cur.stage_names()
    ))?;
    Ok(0)
}

pub fn dag(
    file: &Path,
    root: &Path,
    dot: bool,
    mermaid: bool,
    out: &Console,
) -> anyhow::Result<i32> {
    let cur = load_curriculum(file, None)?;
    out.text(crate::pipeline::show::dag(&cur, root, dot, mermaid)?)?;
    Ok(0)
}
