//! `curriculum env check TARGET`: a hand (its name or hand file) loads, lists its
//! fingers, and lifts with its scripted check; or an MJCF file loads and steps.
use crate::console::Console;
use crate::hand::Hand;
use crate::mujoco::{Data, Model};
use anyhow::Context;
use std::path::Path;
use std::sync::Arc;

/// A hand by name or hand file; None for an MJCF file.
pub fn resolve_hand(target: &Path) -> anyhow::Result<Option<Hand>> {
    let s = target.to_string_lossy();
    if s.ends_with(".xml") {
        return Ok(None);
    }
    let hand = if s.ends_with(".yaml") || s.ends_with(".yml") {
        Hand::load(target)?
    } else {
        Hand::by_name(&s)?
    };
    Ok(Some(hand))
}

pub fn check(target: &Path, out: &Console) -> anyhow::Result<i32> {
    let Some(hand) = resolve_hand(target)? else {
        let m = Model::from_xml_path(target)?;
        out.line(format!(
            "{}: MuJoCo {}",
            target.display(),
            crate::mujoco::version_string()
        ))?;
        out.line(model_line(&m))?;
        let mut d = Data::new(Arc::new(m))?;
        let r = d.step_n(1000)?;
        out.line(format!(
            "1000 steps: {} warning(s){}",
            r.new_warnings,
            if r.unstable() { " - UNSTABLE" } else { "" }
        ))?;
        return Ok(if r.unstable() { 1 } else { 0 });
    };
    let model = Arc::new(hand.load_model()?);
    out.line(format!(
        "hand `{}` ({}), model {}: MuJoCo {}",
        hand.name(),
        hand.path.display(),
        hand.model_path.display(),
        crate::mujoco::version_string()
    ))?;
    out.line(model_line(&model))?;
    out.line(format!(
        "\n{:<10} {:<44} {:<28} touch",
        "finger", "joints", "actuators"
    ))?;
    for (name, f) in hand.spec.fingers.iter() {
        out.line(format!(
            "{:<10} {:<44} {:<28} {}",
            name,
            f.joints.join(" "),
            f.actuators.join(" "),
            f.touch.join(" ")
        ))?;
    }
    let reports = crate::env::scripted::hand_checks(&hand, model, 0).context("scripted check")?;
    for r in &reports {
        out.line(format!("\n{r}"))?;
    }
    Ok(if reports.iter().all(|r| r.success) {
        0
    } else {
        1
    })
}

fn model_line(m: &Model) -> String {
    format!(
        "  {} joints, {} actuators, {} sensors, {} bodies, {} geoms, nq {}, timestep {} s",
        m.njnt(),
        m.nu(),
        m.nsensor(),
        m.nbody(),
        m.ngeom(),
        m.nq(),
        m.timestep()
    )
}
