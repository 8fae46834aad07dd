//! `curriculum dag` and `curriculum inspect DIR`: the stage graph with each stage's
//! status, and a checkpoint folder's stages, as text.
use super::lock::{Lock, Outcome};
use super::paths::{curriculum_dir, run_active};
use super::plan::{plan_from_lock, Planned, Status};
use super::spec::{Curriculum, StageKind};
use super::stage::loader_graft_note;
use crate::inspect::Table;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

fn status_of(planned: &[Planned], name: &str) -> String {
    planned
        .iter()
        .find(|p| p.name == name)
        .map(|p| p.status.to_string())
        .unwrap_or_default()
}

fn kind(s: &super::spec::Stage) -> String {
    match &s.kind {
        StageKind::Graft(g) => {
            let mut parts: Vec<String> = g.add.iter().map(|f| format!("+{f}")).collect();
            parts.extend(g.remove.iter().map(|f| format!("-{f}")));
            parts.extend(g.widen.iter().map(|(l, z)| format!("widen {l}->{z}")));
            format!("graft {} (init {})", parts.join(" "), g.init.name())
        }
        StageKind::Train { train, .. } => {
            let mut k = format!("train {} ep", train.episodes);
            if let Some(u) = &train.until {
                if let Some(r) = u.success_rate {
                    let _ = write!(k, " until {:.0}%/{}", 100.0 * r, u.window);
                }
                if let Some(g) = u.greedy_success {
                    let _ = write!(k, " until greedy {:.0}%", 100.0 * g);
                }
            }
            if let Some(ev) = &train.eval {
                let _ = write!(k, "; eval {} ep every {}", ev.episodes, ev.every);
                if ev.per_object {
                    k.push_str(", per object");
                }
                if let Some(r) = ev.placement_radius {
                    let _ = write!(k, ", moved <= {r} m");
                }
            }
            if let Some(n) = loader_graft_note(s) {
                let _ = write!(k, "; {n}");
            }
            k
        }
    }
}

/// The stage graph as an indented tree (children under their weights parent; `after`
/// edges are listed on the stage).
pub fn tree(cur: &Curriculum, planned: &[Planned]) -> String {
    let mut s = format!(
        "{} (hand {}, {} stages)\n",
        cur.name,
        cur.hand.name(),
        cur.stages.len()
    );
    fn walk(cur: &Curriculum, planned: &[Planned], name: &str, depth: usize, s: &mut String) {
        let st = cur.stage(name).expect("stage");
        let status = status_of(planned, name);
        let after = if st.after.is_empty() {
            String::new()
        } else {
            format!(" (after {})", st.after.join(", "))
        };
        let from = match &st.parent {
            Some(p) => format!(" (from {p}/{})", st.parent_checkpoint.name()),
            None => String::new(),
        };
        let _ = writeln!(
            s,
            "{}{}{name}  [{}] [{}]  {status}{from}{after}",
            "  ".repeat(depth),
            if depth > 0 { "└─ " } else { "" },
            st.fingers.join(", "),
            kind(st)
        );
        for c in cur
            .stages
            .iter()
            .filter(|c| c.parent.as_deref() == Some(name))
        {
            walk(cur, planned, &c.name, depth + 1, s);
        }
    }
    for root in cur.stages.iter().filter(|st| st.parent.is_none()) {
        walk(cur, planned, &root.name, 0, &mut s);
    }
    s
}

pub fn dot(cur: &Curriculum, planned: &[Planned]) -> String {
    let mut s = format!(
        "digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box, fontname=\"sans-serif\"];\n",
        cur.name
    );
    for st in &cur.stages {
        let status = status_of(planned, &st.name);
        let shape = if matches!(st.kind, StageKind::Graft(_)) {
            ", shape=hexagon"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "  \"{}\" [label=\"{}\\n{}\\n{}\"{shape}];",
            st.name,
            st.name,
            kind(st).replace('"', "'"),
            status.replace('"', "'")
        );
    }
    for st in &cur.stages {
        if let Some(p) = &st.parent {
            let _ = writeln!(
                s,
                "  \"{p}\" -> \"{}\" [label=\"{}\"];",
                st.name,
                st.parent_checkpoint.name()
            );
        }
        for a in &st.after {
            let _ = writeln!(s, "  \"{a}\" -> \"{}\" [style=dashed];", st.name);
        }
    }
    s.push_str("}\n");
    s
}

pub fn mermaid(cur: &Curriculum, planned: &[Planned]) -> String {
    let id = |n: &str| n.replace(|c: char| !c.is_ascii_alphanumeric(), "_");
    let mut s = String::from("flowchart LR\n");
    for st in &cur.stages {
        let status = status_of(planned, &st.name);
        let (l, r) = if matches!(st.kind, StageKind::Graft(_)) {
            ("{{", "}}")
        } else {
            ("[", "]")
        };
        let _ = writeln!(
            s,
            "  {}{l}\"{}<br/>{}<br/>{}\"{r}",
            id(&st.name),
            st.name,
            kind(st).replace('"', "'"),
            status.replace('"', "'")
        );
    }
    for st in &cur.stages {
        for d in st.deps() {
            let arrow = if st.parent.as_deref() == Some(d.as_str()) {
                "-->"
            } else {
                "-.->"
            };
            let _ = writeln!(s, "  {} {arrow} {}", id(d), id(&st.name));
        }
    }
    s
}

/// `inspect DIR`: DIR is `checkpoints/<curriculum>` (or one seed's folder in it); its
/// lock says which stages exist. A folder of seeds shows each seed's in turn.
pub fn inspect_dir(dir: &Path, json: bool) -> anyhow::Result<String> {
    let lock_path = dir.join("curriculum.lock");
    // A multi-seed folder: each seed-<n>/ in turn.
    let mut seeds: Vec<std::path::PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.is_dir()
                        && p.file_name()
                            .is_some_and(|n| n.to_string_lossy().starts_with("seed-"))
                        && p.join("curriculum.lock").exists()
                })
                .collect()
        })
        .unwrap_or_default();
    if !lock_path.exists() && !seeds.is_empty() {
        seeds.sort();
        let mut out = String::new();
        for sd in seeds {
            out.push_str(&inspect_dir(&sd, json)?);
        }
        return Ok(out);
    }
    if !lock_path.exists() {
        return Err(crate::error::bad_input(format!(
            "{}: no curriculum.lock here; is this a curriculum's checkpoint folder?",
            dir.display()
        )));
    }
    let lock = Lock::load(&lock_path)?;
    if json {
        return Ok(format!("{}\n", serde_json::to_string_pretty(&lock)?));
    }
    let mut out = format!("curriculum {} ({})\n", lock.curriculum, dir.display());
    let mut t = Table::new(&[
        "stage",
        "status",
        "episodes",
        "success",
        "best greedy",
        "reached",
        "steps",
        "time",
        "fingers",
        "parent",
        "checkpoint",
    ]);
    for (name, e) in &lock.stages {
        let sdir = dir.join(name);
        let fin = sdir.join("final.safetensors");
        let meta = crate::checkpoint::Checkpoint::load(&fin)
            .ok()
            .map(|c| c.meta);
        let yaml: Option<super::spec::Stage> = std::fs::read_to_string(sdir.join("stage.yaml"))
            .ok()
            .and_then(|t| serde_yaml::from_str(&t).ok());
        let parent = yaml
            .as_ref()
            .and_then(|s| {
                s.parent
                    .clone()
                    .map(|p| format!("{p}/{}", s.parent_checkpoint.name()))
            })
            .unwrap_or_else(|| "-".into());
        let fingers = meta
            .as_ref()
            .map(|m| m.fingers.join("+"))
            .or_else(|| yaml.as_ref().map(|s| s.fingers.join("+")))
            .unwrap_or_default();
        let ck_state = match (&e.checkpoint_hash, fin.exists()) {
            (Some(h), true) if crate::checkpoint::file_hash(&fin).ok().as_ref() == Some(h) => {
                "final ok".to_string()
            }
            (Some(_), true) => "final MODIFIED".to_string(),
            (Some(_), false) => "final MISSING".to_string(),
            (None, _) if sdir.join("latest.safetensors").exists() => "latest".to_string(),
            _ => "-".to_string(),
        };
        t.row(vec![
            name.clone(),
            e.outcome.name().to_string(),
            e.episodes.to_string(),
            e.success_rate
                .map(|r| format!("{:.1}%", 100.0 * r))
                .unwrap_or_else(|| "-".into()),
            match (e.greedy_success, e.best_episode) {
                (Some(g), Some(at)) => format!("{:.0}% @{at}", 100.0 * g),
                _ => "-".into(),
            },
            e.reached_at
                .map(|r| r.to_string())
                .unwrap_or_else(|| "-".into()),
            e.steps.to_string(),
            format!("{:.0}s", e.seconds),
            fingers,
            parent,
            ck_state,
        ]);
    }
    out.push_str(&t.render("  "));
    out.push('\n');
    Ok(out)
}

/// `dag`: load, plan against the lock, print.
pub fn dag(
    cur: &Curriculum,
    root: &Path,
    as_dot: bool,
    as_mermaid: bool,
) -> anyhow::Result<String> {
    let planned = if cur.seeds.is_empty() {
        plan_from_lock(cur, root)?.1
    } else {
        seed_summary(&super::source::runs(cur, &cur.seeds)?, root)?
    };
    Ok(if as_dot {
        dot(cur, &planned)
    } else if as_mermaid {
        mermaid(cur, &planned)
    } else {
        tree(cur, &planned)
    })
}

/// Every stage's status over the seeds of a multi-seed curriculum, compactly
/// (`4/5 done, 1 running`).
fn seed_summary(curs: &[Curriculum], root: &Path) -> anyhow::Result<Vec<Planned>> {
    let mut per_seed = Vec::new();
    for c in curs {
        let active = run_active(&curriculum_dir(c, root));
        per_seed.push((plan_from_lock(c, root)?.1, active));
    }
    let Some((first, _)) = per_seed.first() else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for p in first {
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        for (planned, active) in &per_seed {
            let st = planned.iter().find(|q| q.name == p.name).map(|q| &q.status);
            let k = match st {
                Some(Status::UpToDate(Outcome::Done)) => "done",
                Some(Status::UpToDate(Outcome::UntilNotMet)) => "until not met",
                Some(Status::WouldRun(r)) if r.is_incomplete() && *active => "running",
                Some(Status::WouldRun(r)) if r.is_incomplete() => "incomplete",
                Some(Status::WouldRun(_)) => "to run",
                Some(Status::Blocked(_)) => "blocked",
                _ => "other",
            };
            *counts.entry(k).or_default() += 1;
        }
        let n = per_seed.len();
        let done = counts.remove("done").unwrap_or(0);
        let mut parts = vec![format!("{done}/{n} done")];
        parts.extend(counts.iter().map(|(k, v)| format!("{v} {k}")));
        out.push(Planned {
            name: p.name.clone(),
            fingerprint: String::new(),
            spec_hash: String::new(),
            status: Status::Summary(parts.join(", ")),
        });
    }
    Ok(out)
}
