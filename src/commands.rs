//! What each CLI command does (kept out of main.rs so it stays a few lines).
use crate::cli::{Cli, Command, EnvCommand};
use crate::hand::Hand;
use crate::mujoco::{Data, Model};
use anyhow::Context;
use std::path::Path;
use std::sync::Arc;

/// An error that carries its exit code (2 = bad input).
#[derive(Debug, thiserror::Error)]
#[error("exit {0}")]
pub struct Exit(pub i32);

pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Env { command: EnvCommand::Check { target } } => env_check(&target),
        Command::Bench { what, seconds, threads } => bench(&what, seconds, threads),
    }
}

fn resolve_hand(target: &Path) -> anyhow::Result<Option<Hand>> {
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

fn env_check(target: &Path) -> anyhow::Result<i32> {
    let Some(hand) = resolve_hand(target)? else {
        let m = Model::from_xml_path(target)?;
        println!("{}: MuJoCo {}", target.display(), crate::mujoco::version_string());
        print_model(&m);
        let mut d = Data::new(Arc::new(m))?;
        let r = d.step_n(1000)?;
        println!("1000 steps: {} warning(s){}", r.new_warnings, if r.unstable() { " - UNSTABLE" } else { "" });
        return Ok(if r.unstable() { 1 } else { 0 });
    };
    let model = Arc::new(hand.load_model()?);
    println!("hand `{}` ({}), model {}: MuJoCo {}", hand.name(), hand.path.display(), hand.model_path.display(), crate::mujoco::version_string());
    print_model(&model);
    println!("\n{:<10} {:<44} {:<28} touch", "finger", "joints", "actuators");
    for (name, f) in hand.spec.fingers.iter() {
        println!("{:<10} {:<44} {:<28} {}", name, f.joints.join(" "), f.actuators.join(" "), f.touch.join(" "));
    }
    let c = &hand.spec.check;
    let layout = hand.layout(&c.fingers, &Default::default(), c.task.ops)?;
    println!("\nscripted lift with fingers [{}]: layout {} inputs / {} outputs", c.fingers.join(", "), layout.n_inputs(), layout.n_outputs());
    let (env, o, t) = crate::env::scripted::hand_check_with(&hand, model, 0).context("scripted check")?;
    let z = env.object_pos()[2];
    println!(
        "  {} after {t} steps: object at z = {z:.3} m (goal {:.3}){}",
        if o.success { "LIFTED" } else { "FAILED" },
        c.task.goal_height,
        if o.unstable { ", simulation unstable" } else { "" }
    );
    Ok(if o.success { 0 } else { 1 })
}

fn print_model(m: &Model) {
    println!(
        "  {} joints, {} actuators, {} sensors, {} bodies, {} geoms, nq {}, timestep {} s",
        m.njnt(),
        m.nu(),
        m.nsensor(),
        m.nbody(),
        m.ngeom(),
        m.nq(),
        m.timestep()
    );
}

fn bench(what: &str, seconds: f64, threads: usize) -> anyhow::Result<i32> {
    println!("curriculum bench {what}: {} cores available, MuJoCo {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1), crate::mujoco::version_string());
    if what == "env" || what == "all" {
        for f in crate::bench::bench_env(seconds, threads)? {
            println!("{f}");
        }
    }
    if !["env", "agent", "all"].contains(&what) {
        anyhow::bail!("bench: unknown target `{what}` (env, agent, all)");
    }
    Ok(0)
}
