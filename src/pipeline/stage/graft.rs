//! A graft stage: the parent's checkpoint through surgery into the stage's
//! `final.safetensors`, in one step.
use super::record::{Progress, Recorder};
use super::{hash_of, parent_file, StageResult, StageRun};
use crate::checkpoint::{Checkpoint, Expect};
use crate::console::Console;
use crate::pipeline::lock::Outcome;
use crate::pipeline::spec::GraftSpec;
use std::path::Path;

pub fn run(
    sr: &StageRun,
    g: &GraftSpec,
    dir: &Path,
    console: &Console,
) -> anyhow::Result<StageResult> {
    let t0 = std::time::Instant::now();
    let s = sr.stage();
    let hand = &sr.cur.hand;
    let src = parent_file(sr).expect("graft has a parent");
    let parent = Checkpoint::load_expect(
        &src,
        &Expect {
            hand: Some(hand.name()),
            ..Default::default()
        },
    )?;
    let parent_hash = hash_of(&src)?;
    let record = Recorder::new(sr, Some(parent_hash.clone()), 0.0, t0);
    let plan = crate::surgery::Plan {
        add: g.add.clone(),
        remove: g.remove.clone(),
        init: g.init,
        widen: g.widen.iter().map(|(a, b)| (*a, *b)).collect(),
        seed: s.seed,
        by: format!("stage {}", s.name),
        parent_hash: Some(parent_hash),
    };
    let mut ck = crate::surgery::apply(&parent, hand, &plan)?;
    ck.meta.stage = Some(s.name.clone());
    ck.meta.curriculum = Some(sr.cur.name.clone());
    ck.meta.stage_fingerprint = Some(sr.planned.fingerprint.clone());
    ck.meta.created_at = crate::checkpoint::now_rfc3339();
    let fin = dir.join("final.safetensors");
    ck.save(&fin, true)?;
    let added: Vec<String> = ck.meta.lineage[parent.meta.lineage.len()..]
        .iter()
        .map(|e| {
            format!(
                "{} {}",
                e.op,
                e.finger
                    .clone()
                    .unwrap_or_else(|| format!("layer {}", e.layer.unwrap_or(0)))
            )
        })
        .collect();
    sr.log(
        console,
        &format!(
            "graft {} ({} -> {} inputs, {} -> {} outputs)",
            added.join(", "),
            parent.meta.layout.n_inputs(),
            ck.meta.layout.n_inputs(),
            parent.meta.layout.n_outputs(),
            ck.meta.layout.n_outputs()
        ),
    );
    let progress = Progress {
        episodes: ck.meta.episodes,
        steps: ck.meta.steps,
        success_rate: ck.meta.success_rate,
        checkpoint_hash: Some(hash_of(&fin)?),
        ..Default::default()
    };
    record.write(Outcome::Done, &progress)?;
    Ok(StageResult::Finished(Outcome::Done))
}
