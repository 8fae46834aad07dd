//! Network surgery on checkpoints: add or remove fingers (input columns and output rows
//! placed where the Layout puts them) and widen hidden layers (Net2WiderNet).
//!
//! Every tensor group in the checkpoint is changed the same way: the online (`q`) and
//! target networks get the init below; Adam moments of new entries start at zero.
//!
//! Init modes when adding finger F with neighbour N (map from the hand yaml):
//! - `copy`  (the study's): F's input columns and output rows copy N's. With F's inputs at
//!   zero the old outputs are unchanged; F's outputs equal N's.
//! - `zero`: F's input columns are zero, output rows copy N's: exactly function-preserving.
//! - `split` (Net2Net): copy, then halve N's and F's input columns: the function is
//!   unchanged while F's inputs mirror N's.
//!
//! New names with no counterpart in the map start from zeros (columns and rows).
use crate::checkpoint::{Checkpoint, LineageEntry, Tensor, NETS};
use crate::hand::{Hand, HandError, ObsOptions};
use crate::layout::Layout;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    #[default]
    Copy,
    Zero,
    Split,
}

impl Init {
    pub fn name(&self) -> &'static str {
        match self {
            Init::Copy => "copy",
            Init::Zero => "zero",
            Init::Split => "split",
        }
    }
}

impl std::str::FromStr for Init {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "copy" => Ok(Init::Copy),
            "zero" => Ok(Init::Zero),
            "split" => Ok(Init::Split),
            _ => Err(format!("unknown init mode `{s}` (copy, zero, split)")),
        }
    }
}

/// What to do to a checkpoint.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plan {
    pub add: Vec<String>,
    pub remove: Vec<String>,
    pub init: Init,
    /// (hidden layer index, new size).
    pub widen: Vec<(usize, usize)>,
    /// Seed for Net2WiderNet's choice of units to replicate.
    pub seed: u64,
    /// Recorded in the lineage: who did it (`graft`, `stage <name>`, `loader <name>`).
    pub by: String,
    pub parent_hash: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum SurgeryError {
    #[error(transparent)]
    Hand(#[from] HandError),
    #[error("checkpoint is for hand `{found}`, not `{wanted}`")]
    OtherHand { found: String, wanted: String },
    #[error("finger `{0}` is already in the network")]
    AlreadyPresent(String),
    #[error("finger `{0}` is not in the network, nothing to remove")]
    NotPresent(String),
    #[error("finger `{finger}`: its graft neighbour `{neighbour}` is neither in the network nor being added")]
    NoNeighbour { finger: String, neighbour: String },
    #[error("finger `{0}` has no graft neighbour in the hand yaml")]
    NeighbourUndefined(String),
    #[error("the checkpoint's layout is not the hand's layout for fingers [{fingers}]: {detail}")]
    LayoutMismatch { fingers: String, detail: String },
    #[error("widen: hidden layer {layer} does not exist (network has {count} hidden layers)")]
    NoLayer { layer: usize, count: usize },
    #[error("widen: hidden layer {layer} has {current} units; the new size {size} must be larger")]
    NotWider {
        layer: usize,
        current: usize,
        size: usize,
    },
    #[error("cannot remove every finger")]
    NoFingersLeft,
    #[error("widen: {size} units for hidden layer {layer} is too wide (at most {max})")]
    TooWide {
        layer: usize,
        size: usize,
        max: usize,
    },
}

/// Where a new entry's weights come from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Source {
    /// Same entry in the old network.
    Old(usize),
    /// A new entry initialised from old entry `idx` scaled by `scale` (0 = zeros).
    New { from: Option<usize>, scale: f32 },
}

fn obs_options(layout: &Layout) -> ObsOptions {
    ObsOptions {
        touch_only: !layout.inputs.iter().any(|n| n == "arm:z"),
    }
}

/// Apply `plan` to `ck` (which is not modified). Returns the new checkpoint.
pub fn apply(ck: &Checkpoint, hand: &Hand, plan: &Plan) -> Result<Checkpoint, SurgeryError> {
    let mut fingers = checked_fingers(ck, hand)?;
    // Validate the whole plan first (the same check the pipeline runs before anything).
    plan_fingers(hand, &fingers, &plan.add, &plan.remove)?;
    let mut out = ck.clone();
    // Removals first (so a swap `remove ring, add middle` works), then additions in hand
    // order so a finger may take its neighbour from one added in the same plan.
    for name in &plan.remove {
        remove_finger(&mut out, hand, plan, &mut fingers, name)?;
    }
    let adds: Vec<String> = plan
        .add
        .iter()
        .map(|n| hand.finger(n).map(|(f, _)| f.to_string()))
        .collect::<Result<_, _>>()?;
    for f in hand.resolve_fingers(&adds)? {
        add_finger(&mut out, hand, plan, &mut fingers, &f)?;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(plan.seed);
    for &(layer, size) in &plan.widen {
        widen(&mut out, layer, size, &mut rng)?;
        out.meta.lineage.push(LineageEntry {
            op: "widen".into(),
            finger: None,
            neighbour: None,
            map: BTreeMap::new(),
            init: Some("net2wider".into()),
            layer: Some(layer),
            size: Some(size),
            parent_hash: plan.parent_hash.clone(),
            by: Some(plan.by.clone()),
        });
    }
    if plan.parent_hash.is_some() {
        out.meta.parent_hash = plan.parent_hash.clone();
    }
    out.meta.created_at = crate::checkpoint::now_rfc3339();
    out.validate("<grafted>")
        .expect("surgery keeps the checkpoint consistent");
    Ok(out)
}

/// The checkpoint's fingers, once its hand and layout are the ones `hand` gives them.
fn checked_fingers(ck: &Checkpoint, hand: &Hand) -> Result<Vec<String>, SurgeryError> {
    if ck.meta.hand != hand.name() {
        return Err(SurgeryError::OtherHand {
            found: ck.meta.hand.clone(),
            wanted: hand.name().to_string(),
        });
    }
    let opts = obs_options(&ck.meta.layout);
    let ops = ck.meta.layout.ops;
    let fingers = hand.resolve_fingers(&ck.meta.fingers)?;
    let expected = hand.layout(&fingers, &opts, ops)?;
    if expected != ck.meta.layout {
        let detail = Expected(&expected).diff(&ck.meta.layout);
        return Err(SurgeryError::LayoutMismatch {
            fingers: fingers.join(", "),
            detail,
        });
    }
    Ok(fingers)
}

/// Drop a finger's input columns and output rows.
fn remove_finger(
    out: &mut Checkpoint,
    hand: &Hand,
    plan: &Plan,
    fingers: &mut Vec<String>,
    name: &str,
) -> Result<(), SurgeryError> {
    let (opts, ops) = (obs_options(&out.meta.layout), out.meta.layout.ops);
    let f = hand.finger(name)?.0.to_string();
    fingers.retain(|x| *x != f);
    let new_layout = hand.layout(fingers, &opts, ops)?;
    let old = out.meta.layout.clone();
    let src_in: Vec<Source> = new_layout
        .inputs
        .iter()
        .map(|n| Source::Old(old.input_index(n).expect("subset")))
        .collect();
    let src_out: Vec<Source> = new_layout
        .outputs
        .iter()
        .map(|n| Source::Old(old.output_index(n).expect("subset")))
        .collect();
    remap(out, &src_in, &src_out, &[]);
    out.meta.layout = new_layout;
    out.meta.fingers = fingers.clone();
    out.meta.lineage.push(LineageEntry {
        op: "remove".into(),
        finger: Some(f),
        neighbour: None,
        map: BTreeMap::new(),
        init: None,
        layer: None,
        size: None,
        parent_hash: plan.parent_hash.clone(),
        by: Some(plan.by.clone()),
    });
    Ok(())
}

/// Add finger `f`: new input columns and output rows from its graft neighbour's, as
/// `plan.init` says.
fn add_finger(
    out: &mut Checkpoint,
    hand: &Hand,
    plan: &Plan,
    fingers: &mut Vec<String>,
    f: &str,
) -> Result<(), SurgeryError> {
    let (opts, ops) = (obs_options(&out.meta.layout), out.meta.layout.ops);
    let (neighbour, map) = hand.graft_map(f)?;
    let mut new_fingers = fingers.clone();
    new_fingers.push(f.to_string());
    let new_fingers = hand.resolve_fingers(&new_fingers)?;
    let new_layout = hand.layout(&new_fingers, &opts, ops)?;
    let old = out.meta.layout.clone();
    let in_scale: f32 = match plan.init {
        Init::Copy => 1.0,
        Init::Zero => 0.0,
        Init::Split => 0.5,
    };
    // Split halves the neighbour's own columns too.
    let mut halve = Vec::new();
    let src_in: Vec<Source> = new_layout
        .inputs
        .iter()
        .map(|n| match old.input_index(n) {
            Some(i) => Source::Old(i),
            None => {
                let from = map.get(n).and_then(|m| old.input_index(m));
                if let (Some(i), Init::Split) = (from, plan.init) {
                    halve.push(i);
                }
                Source::New {
                    from,
                    scale: in_scale,
                }
            }
        })
        .collect();
    let src_out: Vec<Source> = new_layout
        .outputs
        .iter()
        .map(|n| match old.output_index(n) {
            Some(i) => Source::Old(i),
            None => Source::New {
                from: map.get(n).and_then(|m| old.output_index(m)),
                scale: 1.0,
            },
        })
        .collect();
    let halve_new: Vec<usize> = src_in
        .iter()
        .enumerate()
        .filter_map(|(j, s)| match s {
            Source::Old(i) if halve.contains(i) => Some(j),
            _ => None,
        })
        .collect();
    remap(out, &src_in, &src_out, &halve_new);
    let used: BTreeMap<String, String> = map
        .iter()
        .filter(|(n, m)| {
            (new_layout.input_index(n).is_some() && old.input_index(m).is_some())
                || (new_layout.output_index(n).is_some() && old.output_index(m).is_some())
        })
        .map(|(a, b)| (a.clone(), b.clone()))
        .collect();
    out.meta.layout = new_layout;
    out.meta.fingers = new_fingers.clone();
    out.meta.lineage.push(LineageEntry {
        op: "add".into(),
        finger: Some(f.to_string()),
        neighbour: Some(neighbour),
        map: used,
        init: Some(plan.init.name().into()),
        layer: None,
        size: None,
        parent_hash: plan.parent_hash.clone(),
        by: Some(plan.by.clone()),
    });
    *fingers = new_fingers;
    Ok(())
}

struct Expected<'a>(&'a Layout);
impl Expected<'_> {
    fn diff(&self, found: &Layout) -> String {
        let want = crate::checkpoint::Expect {
            layout: Some(self.0),
            ..Default::default()
        };
        let m = crate::checkpoint::Metadata::new(found.clone(), vec![], "", vec![]);
        want.diff(&m).join("; ")
    }
}

/// Rebuild layer 0's columns and the last layer's rows of every tensor group.
/// `halve`: new input columns (existing entries) to multiply by 0.5 (split mode).
fn remap(ck: &mut Checkpoint, src_in: &[Source], src_out: &[Source], halve: &[usize]) {
    let last = ck.meta.hidden.len();
    for prefix in NETS {
        if !ck.has(prefix) {
            continue;
        }
        let is_moment = prefix.starts_with("adam.");
        // Inputs: columns of layer 0's weight.
        let wname = format!("{prefix}.0.weight");
        let w = ck.tensors[&wname].clone();
        let (rows, cols) = (w.shape[0], w.shape[1]);
        let n = src_in.len();
        let mut nw = vec![0.0f32; rows * n];
        for (j, s) in src_in.iter().enumerate() {
            let (from, scale) = match *s {
                Source::Old(i) => (
                    Some(i),
                    if !is_moment && halve.contains(&j) {
                        0.5
                    } else {
                        1.0
                    },
                ),
                Source::New { from, scale } => (if is_moment { None } else { from }, scale),
            };
            if let Some(i) = from {
                for r in 0..rows {
                    nw[r * n + j] = w.data[r * cols + i] * scale;
                }
            }
        }
        ck.tensors.insert(wname, Tensor::new(vec![rows, n], nw));
        // Outputs: rows of the last layer's weight and bias.
        let wname = format!("{prefix}.{last}.weight");
        let bname = format!("{prefix}.{last}.bias");
        let w = ck.tensors[&wname].clone();
        let b = ck.tensors[&bname].clone();
        let cols = w.shape[1];
        let mut nw = vec![0.0f32; src_out.len() * cols];
        let mut nb = vec![0.0f32; src_out.len()];
        for (r, s) in src_out.iter().enumerate() {
            let from = match *s {
                Source::Old(i) => Some(i),
                Source::New { from, .. } => (!is_moment).then_some(from).flatten(),
            };
            if let Some(i) = from {
                nw[r * cols..(r + 1) * cols].copy_from_slice(&w.data[i * cols..(i + 1) * cols]);
                nb[r] = b.data[i];
            }
        }
        ck.tensors
            .insert(wname, Tensor::new(vec![src_out.len(), cols], nw));
        ck.tensors
            .insert(bname, Tensor::new(vec![src_out.len()], nb));
    }
}

/// Net2WiderNet on hidden layer `layer`: new units replicate randomly chosen existing
/// ones; the outgoing weights of every replicated unit are divided by its copy count.
fn widen(
    ck: &mut Checkpoint,
    layer: usize,
    size: usize,
    rng: &mut impl Rng,
) -> Result<(), SurgeryError> {
    let count = ck.meta.hidden.len();
    if layer >= count {
        return Err(SurgeryError::NoLayer { layer, count });
    }
    let h = ck.meta.hidden[layer];
    if size > crate::agent::config::MAX_HIDDEN {
        return Err(SurgeryError::TooWide {
            layer,
            size,
            max: crate::agent::config::MAX_HIDDEN,
        });
    }
    if size <= h {
        return Err(SurgeryError::NotWider {
            layer,
            current: h,
            size,
        });
    }
    let g: Vec<usize> = (0..size)
        .map(|j| if j < h { j } else { rng.gen_range(0..h) })
        .collect();
    let mut copies = vec![0usize; h];
    for &u in &g {
        copies[u] += 1;
    }
    for prefix in NETS {
        if !ck.has(prefix) {
            continue;
        }
        let is_moment = prefix.starts_with("adam.");
        // Incoming: rows of W_layer and b_layer.
        let wname = format!("{prefix}.{layer}.weight");
        let bname = format!("{prefix}.{layer}.bias");
        let w = ck.tensors[&wname].clone();
        let b = ck.tensors[&bname].clone();
        let cols = w.shape[1];
        let mut nw = vec![0.0f32; size * cols];
        let mut nb = vec![0.0f32; size];
        for (j, &u) in g.iter().enumerate() {
            if j < h || !is_moment {
                nw[j * cols..(j + 1) * cols].copy_from_slice(&w.data[u * cols..(u + 1) * cols]);
                nb[j] = b.data[u];
            }
        }
        ck.tensors.insert(wname, Tensor::new(vec![size, cols], nw));
        ck.tensors.insert(bname, Tensor::new(vec![size], nb));
        // Outgoing: columns of W_{layer+1}, divided by the copy count.
        let wname = format!("{prefix}.{}.weight", layer + 1);
        let w = ck.tensors[&wname].clone();
        let rows = w.shape[0];
        let mut nw = vec![0.0f32; rows * size];
        for (j, &u) in g.iter().enumerate() {
            if j >= h && is_moment {
                continue;
            }
            let scale = if is_moment {
                1.0
            } else {
                1.0 / copies[u] as f32
            };
            for r in 0..rows {
                nw[r * size + j] = w.data[r * h + u] * scale;
            }
        }
        ck.tensors.insert(wname, Tensor::new(vec![rows, size], nw));
    }
    ck.meta.hidden[layer] = size;
    Ok(())
}

/// The loader's call: graft `ck` so it fits `fingers` (adding and removing what differs),
/// with `init`. Returns None when nothing differs.
pub fn graft_to_fingers(
    ck: &Checkpoint,
    hand: &Hand,
    fingers: &[String],
    init: Init,
    by: &str,
    parent_hash: Option<String>,
) -> Result<Option<Checkpoint>, SurgeryError> {
    let have = hand.resolve_fingers(&ck.meta.fingers)?;
    let want = hand.resolve_fingers(fingers)?;
    let add: Vec<String> = want.iter().filter(|f| !have.contains(f)).cloned().collect();
    let remove: Vec<String> = have.iter().filter(|f| !want.contains(f)).cloned().collect();
    if add.is_empty() && remove.is_empty() {
        return Ok(None);
    }
    let plan = Plan {
        add,
        remove,
        init,
        by: by.to_string(),
        parent_hash,
        ..Plan::default()
    };
    apply(ck, hand, &plan).map(Some)
}

/// The fingers a graft plan would end with, or why it cannot work (for validation
/// before anything runs).
pub fn plan_fingers(
    hand: &Hand,
    have: &[String],
    add: &[String],
    remove: &[String],
) -> Result<Vec<String>, SurgeryError> {
    let mut fingers = hand.resolve_fingers(have)?;
    for r in remove {
        let (f, _) = hand.finger(r)?;
        if !fingers.iter().any(|x| x == f) {
            return Err(SurgeryError::NotPresent(f.to_string()));
        }
        fingers.retain(|x| x != f);
    }
    let mut adds = Vec::new();
    for a in add {
        let (f, _) = hand.finger(a)?;
        if fingers.iter().any(|x| x == f) || adds.iter().any(|x| x == f) {
            return Err(SurgeryError::AlreadyPresent(f.to_string()));
        }
        adds.push(f.to_string());
    }
    for f in hand.resolve_fingers(&adds)? {
        let (neighbour, _) = hand
            .graft_map(&f)
            .map_err(|_| SurgeryError::NeighbourUndefined(f.clone()))?;
        if !fingers.contains(&neighbour) {
            return Err(SurgeryError::NoNeighbour {
                finger: f,
                neighbour,
            });
        }
        fingers.push(f);
        fingers = hand.resolve_fingers(&fingers)?;
    }
    if fingers.is_empty() {
        return Err(SurgeryError::NoFingersLeft);
    }
    Ok(fingers)
}
