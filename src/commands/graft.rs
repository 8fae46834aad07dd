//! `curriculum graft`: network surgery by hand (add or remove fingers, widen layers) into
//! a new checkpoint; `curriculum export`: a weights-only copy.
use super::args::same_file;
use crate::checkpoint::{file_hash, Checkpoint};
use crate::cli::GraftArgs;
use crate::console::Console;
use crate::error::bad_input;
use crate::hand::Hand;
use std::path::Path;

pub fn graft(a: &GraftArgs, out: &Console) -> anyhow::Result<i32> {
    use crate::surgery::{apply, Init, Plan};
    let init: Init = a.init.parse().map_err(bad_input)?;
    let mut widen = Vec::new();
    for w in &a.widen {
        let parsed = w.split_once('=').and_then(|(l, s)| {
            Some((
                l.trim().parse::<usize>().ok()?,
                s.trim().parse::<usize>().ok()?,
            ))
        });
        match parsed {
            Some(p) => widen.push(p),
            None => {
                return Err(bad_input(format!(
                    "--widen `{w}`: expected LAYER=SIZE, e.g. 0=2048"
                )))
            }
        }
    }
    if a.add.is_empty() && a.remove.is_empty() && widen.is_empty() {
        return Err(bad_input(
            "graft: nothing to do (give --add, --remove or --widen)",
        ));
    }
    let ck = Checkpoint::load(&a.from).map_err(bad_input)?;
    let hand = Hand::by_name(&ck.meta.hand).map_err(bad_input)?;
    let parent_hash = file_hash(&a.from).map_err(bad_input)?;
    let plan = Plan {
        add: a.add.clone(),
        remove: a.remove.clone(),
        init,
        widen: widen.clone(),
        seed: a.seed,
        by: "graft".into(),
        parent_hash: Some(parent_hash),
    };
    let out_ck =
        apply(&ck, &hand, &plan).map_err(|e| bad_input(format!("{}: {e}", a.from.display())))?;
    let to = match &a.out {
        Some(p) => p.clone(),
        None => {
            let stem = a
                .from
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let mut tag = String::new();
            for f in &a.add {
                tag.push_str(&format!("+{}", crate::hand::normalise_finger(f)));
            }
            for f in &a.remove {
                tag.push_str(&format!("-{}", crate::hand::normalise_finger(f)));
            }
            for (l, z) in &widen {
                tag.push_str(&format!("+w{l}x{z}"));
            }
            a.from.with_file_name(format!("{stem}{tag}.safetensors"))
        }
    };
    if same_file(&to, &a.from) {
        return Err(bad_input(format!(
            "{}: graft never overwrites its input; give another --out",
            to.display()
        )));
    }
    out_ck.save(&to, a.force).map_err(bad_input)?;
    out.text(describe_graft(&ck, &out_ck, &a.from, &to))?;
    Ok(0)
}

/// What a graft did: each step, the new neurons and where they came from, the shapes.
fn describe_graft(ck: &Checkpoint, out_ck: &Checkpoint, from: &Path, to: &Path) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let (lo, ln) = (&ck.meta.layout, &out_ck.meta.layout);
    let _ = writeln!(s, "grafted {} -> {}", from.display(), to.display());
    for e in &out_ck.meta.lineage[ck.meta.lineage.len()..] {
        match e.op.as_str() {
            "add" => {
                let _ = writeln!(
                    s,
                    "  add {} (init {}), copied from {}:",
                    e.finger.as_deref().unwrap_or("?"),
                    e.init.as_deref().unwrap_or("?"),
                    e.neighbour.as_deref().unwrap_or("?")
                );
                let mut t = crate::inspect::Table::new(&["new", "from"]);
                for n in ln.inputs.iter().chain(&ln.outputs) {
                    if let Some(o) = e.map.get(n) {
                        t.row(vec![n.clone(), o.clone()]);
                    }
                }
                let fresh: Vec<&String> = ln
                    .inputs
                    .iter()
                    .chain(&ln.outputs)
                    .filter(|n| {
                        lo.input_index(n).is_none()
                            && lo.output_index(n).is_none()
                            && !e.map.contains_key(*n)
                    })
                    .collect();
                for n in fresh {
                    t.row(vec![n.clone(), "(zeros: no counterpart)".into()]);
                }
                let _ = writeln!(s, "{}", t.render("    "));
            }
            "remove" => {
                let _ = writeln!(s, "  remove {}", e.finger.as_deref().unwrap_or("?"));
            }
            _ => {
                let _ = writeln!(
                    s,
                    "  widen hidden layer {} to {} units (Net2WiderNet)",
                    e.layer.unwrap_or(0),
                    e.size.unwrap_or(0)
                );
            }
        }
    }
    let _ = writeln!(
        s,
        "  layout {} -> {} inputs, {} -> {} outputs; hidden {:?} -> {:?}",
        lo.n_inputs(),
        ln.n_inputs(),
        lo.n_outputs(),
        ln.n_outputs(),
        ck.meta.hidden,
        out_ck.meta.hidden
    );
    s
}

/// `curriculum export FROM OUT`: a weights-only copy for sharing.
pub fn export(from: &Path, to: &Path, force: bool, out: &Console) -> anyhow::Result<i32> {
    if same_file(to, from) {
        return Err(bad_input(format!(
            "{}: export never overwrites its input (it would drop the target network, Adam and the RNG); give another OUT",
            to.display()
        )));
    }
    let ck = Checkpoint::load(from).map_err(bad_input)?;
    let mut small = ck.weights_only();
    small.meta.parent_hash = Some(file_hash(from).map_err(bad_input)?);
    small.save(to, force).map_err(bad_input)?;
    out.line(format!(
        "wrote {} (weights only, {} parameters)",
        to.display(),
        small.param_count()
    ))?;
    Ok(0)
}
