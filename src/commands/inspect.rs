//! `curriculum inspect`: a checkpoint (layout, lineage, tensors; `--diff` against
//! another) or a curriculum's checkpoint folder (its stages).
use crate::checkpoint::{file_hash, Checkpoint};
use crate::cli::InspectArgs;
use crate::console::Console;
use crate::error::bad_input;

pub fn inspect(a: &InspectArgs, out: &Console) -> anyhow::Result<i32> {
    if a.target.is_dir() {
        out.text(crate::pipeline::show::inspect_dir(&a.target, a.json)?)?;
        return Ok(0);
    }
    let ck = Checkpoint::load_allowing_non_finite(&a.target).map_err(bad_input)?;
    let hash = file_hash(&a.target).map_err(bad_input)?;
    let name = a.target.display().to_string();
    if let Some(b) = &a.diff {
        let other = Checkpoint::load_allowing_non_finite(b).map_err(bad_input)?;
        let d = crate::inspect::diff(&ck, &other);
        if a.json {
            out.line(crate::inspect::diff_json(&d).to_string())?;
        } else {
            out.text(crate::inspect::render_diff(
                &d,
                &name,
                &b.display().to_string(),
            ))?;
        }
        return Ok(0);
    }
    if a.json {
        out.line(serde_json::to_string_pretty(&crate::inspect::json(
            &ck, &name, &hash,
        ))?)?;
    } else {
        out.text(crate::inspect::render(&ck, &name, &hash))?;
    }
    Ok(0)
}
