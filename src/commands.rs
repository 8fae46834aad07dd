//! What each CLI command does (kept out of main.rs so it stays a few lines).
use crate::checkpoint::{file_hash, Checkpoint};
use crate::cli::{Cli, Command, EnvCommand, EvalArgs, GraftArgs, InspectArgs, RunArgs};
use crate::hand::Hand;
use crate::mujoco::{Data, Model};
use anyhow::Context;
use std::path::Path;
use std::sync::Arc;

/// Turn a user-input error into exit code 2 with its message.
pub fn bad_input(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(Exit {
        code: 2,
        message: e.to_string(),
    })
}

/// An error that carries its exit code (2 = bad input, 130 = interrupted).
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct Exit {
    pub code: i32,
    pub message: String,
}

pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Env {
            command: EnvCommand::Check { target },
        } => env_check(&target),
        Command::Run(a) => run_curriculum(&a),
        Command::Validate { file } => {
            let cur = load_curriculum(&file, None)?;
            println!(
                "{}: ok ({} stages: {})",
                file.display(),
                cur.stages.len(),
                cur.stage_names()
            );
            Ok(0)
        }
        Command::Dag {
            file,
            dot,
            mermaid,
            checkpoints,
        } => {
            let cur = load_curriculum(&file, None)?;
            print!(
                "{}",
                crate::pipeline::show::dag(&cur, &checkpoints, dot, mermaid)?
            );
            Ok(0)
        }
        Command::Eval(a) => eval(&a),
        Command::Graft(a) => graft(&a),
        Command::Export { from, out, force } => {
            if same_file(&out, &from) {
                return Err(bad_input(format!(
                    "{}: export never overwrites its input (it would drop the target network, Adam and the RNG); give another OUT",
                    out.display()
                )));
            }
            let ck = Checkpoint::load(&from).map_err(bad_input)?;
            let mut small = ck.weights_only();
            small.meta.parent_hash = Some(file_hash(&from).map_err(bad_input)?);
            small.save(&out, force).map_err(bad_input)?;
            println!(
                "wrote {} (weights only, {} parameters)",
                out.display(),
                small.param_count()
            );
            Ok(0)
        }
        Command::Inspect(a) => inspect(&a),
        Command::Report {
            file,
            seeds,
            checkpoints,
            json,
        } => {
            let cur = load_curriculum(&file, None)?;
            let seeds = seeds
                .as_deref()
                .map(crate::pipeline::spec::parse_seeds)
                .transpose()
                .map_err(bad_input)?
                .unwrap_or_default();
            let (reports, dir) = crate::report::report(&cur, &checkpoints, &seeds)?;
            if reports.is_empty() {
                return Err(bad_input(format!(
                    "{}: no stage has run yet under {}",
                    file.display(),
                    checkpoints.display()
                )));
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&reports)?);
            } else {
                print!("{}", crate::report::markdown(&cur, &reports));
                println!(
                    "
Per seed (episodes to target, best greedy success, wall time):
"
                );
                print!("{}", crate::report::per_seed_table(&reports));
                println!(
                    "
curves: {}/<stage>.svg",
                    dir.display()
                );
            }
            Ok(0)
        }
        Command::Compare {
            a,
            b,
            metric,
            seeds,
            checkpoints,
            plot,
            json,
        } => compare(
            &a,
            &b,
            &metric,
            seeds.as_deref(),
            &checkpoints,
            plot.as_deref(),
            json,
        ),
        Command::Bench {
            what,
            seconds,
            threads,
            quick,
        } => bench(&what, seconds, threads, quick),
    }
}

/// `compare A B`: A and B are `FILE:STAGE`.
fn compare(
    a: &str,
    b: &str,
    metric: &str,
    seeds: Option<&str>,
    root: &Path,
    plot: Option<&Path>,
    json: bool,
) -> anyhow::Result<i32> {
    let metric = crate::report::Metric::parse(metric).map_err(bad_input)?;
    let seeds = seeds
        .map(crate::pipeline::spec::parse_seeds)
        .transpose()
        .map_err(bad_input)?
        .unwrap_or_default();
    let side = |spec: &str| -> anyhow::Result<(String, Vec<crate::report::SeedResult>)> {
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
        let curs = crate::report::seed_curricula(&cur, &seeds)?;
        let r = crate::report::stage_report(&curs, root, stage)?;
        Ok((format!("{}:{stage}", cur.name), r.seeds))
    };
    let (la, ra) = side(a)?;
    let (lb, rb) = side(b)?;
    let c = crate::report::compare(&la, &ra, &lb, &rb, metric);
    if let Some(p) = plot {
        crate::report::plot_bands(
            &[
                (la.clone(), crate::report::curve_band(&ra, 5)),
                (lb.clone(), crate::report::curve_band(&rb, 5)),
            ],
            &format!("{la} vs {lb}: training success, IQM over seeds with 95% CI"),
            p,
        )?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        print!("{}", crate::report::render_comparison(&c));
    }
    Ok(0)
}

/// Both paths name the same existing file.
fn same_file(x: &Path, y: &Path) -> bool {
    match (x.canonicalize(), y.canonicalize()) {
        (Ok(p), Ok(q)) => p == q,
        _ => false,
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
        println!(
            "{}: MuJoCo {}",
            target.display(),
            crate::mujoco::version_string()
        );
        print_model(&m);
        let mut d = Data::new(Arc::new(m))?;
        let r = d.step_n(1000)?;
        println!(
            "1000 steps: {} warning(s){}",
            r.new_warnings,
            if r.unstable() { " - UNSTABLE" } else { "" }
        );
        return Ok(if r.unstable() { 1 } else { 0 });
    };
    let model = Arc::new(hand.load_model()?);
    println!(
        "hand `{}` ({}), model {}: MuJoCo {}",
        hand.name(),
        hand.path.display(),
        hand.model_path.display(),
        crate::mujoco::version_string()
    );
    print_model(&model);
    println!(
        "\n{:<10} {:<44} {:<28} touch",
        "finger", "joints", "actuators"
    );
    for (name, f) in hand.spec.fingers.iter() {
        println!(
            "{:<10} {:<44} {:<28} {}",
            name,
            f.joints.join(" "),
            f.actuators.join(" "),
            f.touch.join(" ")
        );
    }
    let c = &hand.spec.check;
    let layout = hand.layout(&c.fingers, &Default::default(), c.task.ops)?;
    println!(
        "\nscripted lift with fingers [{}]: layout {} inputs / {} outputs",
        c.fingers.join(", "),
        layout.n_inputs(),
        layout.n_outputs()
    );
    let (env, o, t) =
        crate::env::scripted::hand_check_with(&hand, model, 0).context("scripted check")?;
    let z = env.object_pos()[2];
    println!(
        "  {} after {t} steps: object at z = {z:.3} m (goal {:.3}){}",
        if o.success { "LIFTED" } else { "FAILED" },
        c.task.goal_height,
        if o.unstable {
            ", simulation unstable"
        } else {
            ""
        }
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

fn bench(what: &str, seconds: f64, threads: usize, quick: bool) -> anyhow::Result<i32> {
    println!(
        "curriculum bench {what}: {} cores available, MuJoCo {}",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        crate::mujoco::version_string()
    );
    if what == "env" || what == "all" {
        for f in crate::bench::bench_env(seconds, threads)? {
            println!("{f}");
        }
    }
    if what == "agent" || what == "all" {
        let mut opts = crate::agent::bench::BenchOptions::default();
        if quick {
            opts.updates = 20;
            opts.act_iters = 200;
            opts.tree_rounds = 2000;
        }
        for line in crate::agent::bench::bench_agent(opts) {
            println!("{line}");
        }
    }
    if what == "e2e" || what == "all" {
        let hiddens = vec![vec![1024, 1024], vec![256, 256]];
        for f in crate::bench::bench_e2e(
            seconds.max(5.0) * if quick { 1.0 } else { 4.0 },
            &hiddens,
            2,
        )? {
            println!("{f}");
        }
    }
    if !["env", "agent", "e2e", "all"].contains(&what) {
        anyhow::bail!("bench: unknown target `{what}` (env, agent, e2e, all)");
    }
    Ok(0)
}

fn graft(a: &GraftArgs) -> anyhow::Result<i32> {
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
    let out = match &a.out {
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
    if same_file(&out, &a.from) {
        return Err(bad_input(format!(
            "{}: graft never overwrites its input; give another --out",
            out.display()
        )));
    }
    out_ck.save(&out, a.force).map_err(bad_input)?;
    let (lo, ln) = (&ck.meta.layout, &out_ck.meta.layout);
    println!("grafted {} -> {}", a.from.display(), out.display());
    for e in &out_ck.meta.lineage[ck.meta.lineage.len()..] {
        match e.op.as_str() {
            "add" => {
                println!(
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
                println!("{}", t.render("    "));
            }
            "remove" => println!("  remove {}", e.finger.as_deref().unwrap_or("?")),
            _ => println!(
                "  widen hidden layer {} to {} units (Net2WiderNet)",
                e.layer.unwrap_or(0),
                e.size.unwrap_or(0)
            ),
        }
    }
    println!(
        "  layout {} -> {} inputs, {} -> {} outputs; hidden {:?} -> {:?}",
        lo.n_inputs(),
        ln.n_inputs(),
        lo.n_outputs(),
        ln.n_outputs(),
        ck.meta.hidden,
        out_ck.meta.hidden
    );
    Ok(0)
}

fn inspect(a: &InspectArgs) -> anyhow::Result<i32> {
    if a.target.is_dir() {
        return crate::pipeline::inspect_dir(&a.target, a.json);
    }
    let ck = Checkpoint::load(&a.target).map_err(bad_input)?;
    let hash = file_hash(&a.target).map_err(bad_input)?;
    let name = a.target.display().to_string();
    if let Some(b) = &a.diff {
        let other = Checkpoint::load(b).map_err(bad_input)?;
        let d = crate::inspect::diff(&ck, &other);
        if a.json {
            println!(
                "{}",
                serde_json::json!({
                    "inputs_added": d.inputs_added, "inputs_removed": d.inputs_removed,
                    "outputs_added": d.outputs_added, "outputs_removed": d.outputs_removed,
                    "layers": d.layers.iter().map(|(i, n, w, bb)| serde_json::json!({"layer": i, "shared": n, "max_dw": w, "max_db": bb})).collect::<Vec<_>>(),
                })
            );
        } else {
            print!(
                "{}",
                crate::inspect::render_diff(&d, &name, &b.display().to_string())
            );
        }
        return Ok(0);
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&crate::inspect::json(&ck, &name, &hash))?
        );
    } else {
        print!("{}", crate::inspect::render(&ck, &name, &hash));
    }
    Ok(0)
}

fn load_curriculum(
    file: &Path,
    seed: Option<u64>,
) -> anyhow::Result<crate::pipeline::spec::Curriculum> {
    crate::pipeline::spec::load_with_seed(file, seed).map_err(bad_input)
}

fn run_curriculum(a: &RunArgs) -> anyhow::Result<i32> {
    use crate::pipeline::runner::{run, RunOptions, RunReport};
    let cur = load_curriculum(&a.file, a.seed)?;
    let seeds: Vec<u64> = match &a.seeds {
        Some(spec) => crate::pipeline::spec::parse_seeds(spec).map_err(bad_input)?,
        None => cur.seeds.clone(),
    };
    let opts = RunOptions {
        dry_run: a.dry_run,
        force: a.force.clone(),
        only: a.only.clone(),
        from: a.from_stage.clone(),
        jobs: a.jobs,
        keep_going: a.keep_going,
        root: a.checkpoints.clone(),
        multi: None,
    };
    println!(
        "curriculum {} ({}), checkpoints in {}{}",
        cur.name,
        a.file.display(),
        crate::pipeline::runner::curriculum_dir(&cur, &a.checkpoints).display(),
        if seeds.is_empty() {
            String::new()
        } else {
            format!("/seed-N for seeds {seeds:?}")
        }
    );
    // One seed: the run as it always was. Several: one run per seed (its own folder, lock
    // and fingerprints), `--jobs` of them at a time; stages within a seed run in order.
    let report = if seeds.is_empty() {
        run(&cur, &opts)?
    } else {
        let curs = seeds
            .iter()
            .map(|&s| cur.for_seed(s).map_err(bad_input))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let multi = indicatif::MultiProgress::with_draw_target(
            if std::io::IsTerminal::is_terminal(&std::io::stderr()) && !a.dry_run {
                indicatif::ProgressDrawTarget::stderr()
            } else {
                indicatif::ProgressDrawTarget::hidden()
            },
        );
        let per_seed = RunOptions {
            jobs: 1,
            multi: Some(multi),
            ..opts.clone()
        };
        let jobs = if a.dry_run { 1 } else { a.jobs.max(1) };
        let queue = std::sync::Mutex::new(curs.iter().rev().collect::<Vec<_>>());
        let results = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            for _ in 0..jobs.min(curs.len()) {
                scope.spawn(|| loop {
                    let Some(c) = queue.lock().expect("queue").pop() else {
                        break;
                    };
                    if crate::pipeline::runner::STOP.load(std::sync::atomic::Ordering::SeqCst) {
                        break;
                    }
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run(c, &per_seed)
                    }))
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("the run panicked")));
                    results
                        .lock()
                        .expect("results")
                        .push((c.seed_dir.clone().unwrap_or_default(), r));
                });
            }
        });
        let mut all = RunReport::default();
        let mut errors = Vec::new();
        let mut results = results.into_inner().expect("results");
        results.sort_by(|x, y| x.0.cmp(&y.0));
        for (dir, r) in results {
            match r {
                Ok(r) => {
                    let tag = |v: Vec<String>| v.into_iter().map(|n| format!("{dir}/{n}"));
                    all.trained.extend(tag(r.trained));
                    all.up_to_date.extend(tag(r.up_to_date));
                    all.until_not_met.extend(tag(r.until_not_met));
                    all.blocked.extend(tag(r.blocked));
                    if let Some(s) = r.interrupted {
                        all.interrupted = Some(format!("{dir}/{s}"));
                    }
                }
                Err(e) => errors.push(e.context(dir)),
            }
        }
        if let Some(e) = errors.into_iter().next() {
            return Err(e);
        }
        all
    };
    if let Some(s) = &report.interrupted {
        return Err(anyhow::Error::new(Exit {
            code: 130,
            message: format!("interrupted during stage `{s}`; its latest.safetensors is saved. Resume with: curriculum run {}", a.file.display()),
        }));
    }
    if a.dry_run {
        return Ok(0);
    }
    if !report.until_not_met.is_empty() && !a.keep_going {
        let blocked = if report.blocked.is_empty() {
            String::new()
        } else {
            format!("; not started: {}", report.blocked.join(", "))
        };
        return Err(anyhow::Error::new(Exit {
            code: 3,
            message: format!(
                "stage(s) {} did not reach their `until` success rate{blocked}. Raise the budget, or pass --keep-going to train downstream stages anyway",
                report.until_not_met.join(", ")
            ),
        }));
    }
    println!(
        "done: {} stage(s) trained, {} already up to date",
        report.trained.len(),
        report.up_to_date.len()
    );
    Ok(0)
}

/// A flag's value as one of a serde enum's snake_case names; the error names the flag,
/// the value and the choices.
fn parse_choice<T: serde::de::DeserializeOwned>(
    flag: &str,
    what: &str,
    value: &str,
    choices: &str,
) -> anyhow::Result<T> {
    serde_yaml::from_str(value.trim())
        .map_err(|_| bad_input(format!("{flag}: unknown {what} `{value}` ({choices})")))
}

fn eval(a: &EvalArgs) -> anyhow::Result<i32> {
    use crate::env::task::{ObjectChoice, ObjectSpec, Shape, ValueOrRange};
    let object = match &a.object {
        None => None,
        Some(s) => {
            let mut v = Vec::new();
            for part in s.split(',') {
                let shape: Shape = parse_choice(
                    "--object",
                    "shape",
                    part,
                    "sphere, cube, ellipsoid, cuboid, cylinder",
                )?;
                v.push(ObjectSpec::Shape(shape));
            }
            Some(if v.len() == 1 {
                ObjectChoice::One(v.remove(0))
            } else {
                ObjectChoice::Many(v)
            })
        }
    };
    let start = match &a.start_height {
        None => None,
        Some(s) => {
            let parts: Vec<Result<f64, _>> =
                s.split(',').map(|p| p.trim().parse::<f64>()).collect();
            match parts.as_slice() {
                [Ok(v)] => Some(ValueOrRange::Value(*v)),
                [Ok(lo), Ok(hi)] => Some(ValueOrRange::Range([*lo, *hi])),
                _ => return Err(bad_input(format!("--start-height `{s}`: a value or LO,HI"))),
            }
        }
    };
    let reward: Option<crate::env::task::RewardKind> = a
        .reward
        .as_deref()
        .map(|s| {
            parse_choice(
                "--reward",
                "reward",
                s,
                "lift_delta, height, all_distal_touch",
            )
        })
        .transpose()?;
    if a.episodes == 0 {
        return Err(bad_input("--episodes 0: evaluate at least one episode"));
    }
    if a.episodes > 1_000_000 {
        return Err(bad_input(format!(
            "--episodes {}: at most 1000000",
            a.episodes
        )));
    }
    if !(0.0..=1.0).contains(&a.epsilon) {
        return Err(bad_input(format!(
            "--epsilon {}: must be in [0, 1]",
            a.epsilon
        )));
    }
    let mode: Option<crate::agent::config::ActionMode> = a
        .mode
        .as_deref()
        .map(|s| parse_choice("--mode", "mode", s, "single, simultaneous"))
        .transpose()?;
    let r = crate::pipeline::eval::evaluate(
        &a.checkpoint,
        None,
        |t| {
            if let Some(r) = reward {
                t.reward = r;
            }
            if let Some(o) = object {
                t.object = o;
            }
            if let Some(s) = start {
                t.start_height = s;
            }
            if let Some(g) = a.goal_height {
                t.goal_height = g;
            }
            if let Some(n) = a.steps {
                t.steps = n;
            }
            if let Some(r) = a.placement_radius {
                t.placement_radius = r;
            }
            if let Some(amplitude) = a.shaking {
                t.shaking = Some(crate::env::task::Shaking {
                    amplitude,
                    ..Default::default()
                });
            }
        },
        crate::pipeline::eval::Acting {
            mode,
            epsilon: a.epsilon,
        },
        a.episodes,
        a.seed,
        a.envs,
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", crate::pipeline::eval::render(&r));
    }
    Ok(0)
}
