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
    let ck = Checkpoint::load(&a.target).map_err(bad_input)?;
    let hash = file_hash(&a.target).map_err(bad_input)?;
    let name = a.target.display().to_string();
    if let Some(b) = &a.diff {
        let other = Checkpoint::load(b).map_err(bad_input)?;
        let d = crate::inspect::diff(&ck, &other);
        if a.json {
            out.line(
                serde_json::json!({
                    "inputs_added": d.inputs_added, "inputs_removed": d.inputs_removed,
                    "outputs_added": d.outputs_added, "outputs_removed": d.outputs_removed,
                    "layers": d.layers.iter().map(|(i, n, w, bb)| serde_json::json!({"layer": i, "shared": n, "max_dw": w, "max_db": bb})).collect::<Vec<_>>(),
                })
                .to_string(),
            )?;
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
