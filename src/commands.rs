//! What each CLI command does (kept out of main.rs so it stays a few lines).
use crate::checkpoint::{file_hash, Checkpoint};
use crate::cli::{
    Cli, Command, EnvCommand, EvalArgs, GraftArgs, InspectArgs, JobArgs, RenderArgs, RunArgs,
};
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
        Command::Job(a) => job(&a),
        Command::SweepTrial(a) => crate::sweep::trial_command(&a),
        Command::Status {
            file,
            seeds,
            checkpoints,
        } => status(&file, seeds.as_deref(), &checkpoints),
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
        Command::Sweep(a) => crate::sweep::command(&a),
        Command::Render(a) => render(&a),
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
            let seeds = seeds_flag(seeds.as_deref())?.unwrap_or_default();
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
            hidden,
            envs,
            mode,
        } => bench(&what, seconds, threads, quick, &hidden, envs, &mode),
    }
}

/// A `--seeds` flag (`1-5`, `1,4,9`), if given; a bad list is exit 2.
fn seeds_flag(spec: Option<&str>) -> anyhow::Result<Option<Vec<u64>>> {
    spec.map(crate::pipeline::spec::parse_seeds)
        .transpose()
        .map_err(bad_input)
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
    let seeds = seeds_flag(seeds)?.unwrap_or_default();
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
            &format!("{la} vs {lb} (IQM, 95% CI)"),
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
    let reports = crate::env::scripted::hand_checks(&hand, model, 0).context("scripted check")?;
    for r in &reports {
        println!("\n{r}");
    }
    Ok(if reports.iter().all(|r| r.success) {
        0
    } else {
        1
    })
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

fn bench(
    what: &str,
    seconds: Option<f64>,
    threads: usize,
    quick: bool,
    hidden: &[String],
    envs: usize,
    mode: &str,
) -> anyhow::Result<i32> {
    if let Some(s) = seconds {
        if !(s > 0.0 && s <= 3600.0) {
            return Err(bad_input(format!("--seconds {s}: must be in (0, 3600]")));
        }
    }
    if !(1..=64).contains(&envs) {
        return Err(bad_input(format!("--envs {envs}: must be in 1..=64")));
    }
    let mode: crate::agent::config::ActionMode =
        parse_choice("--mode", "mode", mode, "single, simultaneous")?;
    let hiddens: Vec<Vec<usize>> = if hidden.is_empty() {
        vec![vec![1024, 1024], vec![256, 256]]
    } else {
        hidden
            .iter()
            .map(|h| {
                h.split(',')
                    .map(|x| {
                        x.trim()
                            .parse::<usize>()
                            .ok()
                            .filter(|&v| (1..=crate::agent::config::MAX_HIDDEN).contains(&v))
                    })
                    .collect::<Option<Vec<usize>>>()
                    .filter(|v| !v.is_empty())
                    .ok_or_else(|| {
                        bad_input(format!(
                            "--hidden {h}: sizes separated by commas, each 1..={}",
                            crate::agent::config::MAX_HIDDEN
                        ))
                    })
            })
            .collect::<anyhow::Result<_>>()?
    };
    println!(
        "curriculum bench {what}: {} cores available, MuJoCo {}",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        crate::mujoco::version_string()
    );
    if what == "env" || what == "all" {
        for f in crate::bench::bench_env(seconds.unwrap_or(2.0), threads)? {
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
        // `--seconds` is exactly the time per network.
        let secs = seconds.unwrap_or(if quick { 5.0 } else { 20.0 });
        for f in crate::bench::bench_e2e(secs, &hiddens, envs, mode)? {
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
    let seeds = seeds_flag(a.seeds.as_deref())?.unwrap_or_else(|| cur.seeds.clone());
    // Default jobs: jobs x threads <= cores.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = cur.max_threads();
    let jobs = a.jobs.unwrap_or((cores / threads).max(1));
    if jobs == 0 {
        return Err(bad_input("--jobs 0: run at least one stage at a time"));
    }
    // The matmul pool (rayon's, under dfdx/gemm) follows the stages' `threads` rather than
    // every core of a larger machine; RAYON_NUM_THREADS, if set, wins.
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", threads.min(cores).to_string());
    }
    let opts = RunOptions {
        dry_run: a.dry_run,
        force: a.force.clone(),
        only: a.only.clone(),
        from: a.from_stage.clone(),
        jobs,
        keep_going: a.keep_going,
        root: a.checkpoints.clone(),
        multi: None,
        job: false,
        slots: None,
    };
    if a.executor != "local" {
        return run_with_executor(a, &cur, &seeds, &opts);
    }
    if let Some(flag) = a.slurm.given() {
        return Err(bad_input(format!(
            "{flag} is for --executor slurm; this run trains here (--executor local)"
        )));
    }
    if !a.dry_run {
        // Never train here what Slurm jobs are training now.
        let live = crate::pipeline::executor::live_slurm_jobs(
            &crate::pipeline::executor::jobs_dir(&cur, &a.checkpoints),
        );
        if !live.is_empty() {
            return Err(bad_input(format!(
                "Slurm jobs are queued or running for this curriculum: {}; wait for them (`curriculum status {}`) or scancel them",
                live.join(", "),
                a.file.display()
            )));
        }
    }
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
    // and fingerprints), all at once, sharing `--jobs` slots: any seed's ready stages (its
    // DAG's branches too) fill them, the first seeds' first when they compete.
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
        let slots = crate::pipeline::runner::Slots::new(jobs);
        if !a.dry_run {
            slots.expect(0..curs.len());
        }
        let per_seed = RunOptions {
            jobs,
            multi: Some(multi),
            ..opts.clone()
        };
        // A dry run prints the seeds' plans one after another.
        let workers = if a.dry_run { 1 } else { curs.len() };
        let queue = std::sync::Mutex::new(curs.iter().enumerate().rev().collect::<Vec<_>>());
        let results = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            for _ in 0..workers {
                scope.spawn(|| loop {
                    let Some((rank, c)) = queue.lock().expect("queue").pop() else {
                        break;
                    };
                    if crate::pipeline::runner::STOP.load(std::sync::atomic::Ordering::SeqCst) {
                        slots.leave(rank);
                        break;
                    }
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run(
                            c,
                            &RunOptions {
                                slots: Some((slots.clone(), rank)),
                                ..per_seed.clone()
                            },
                        )
                    }))
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("the run panicked")));
                    // However the run ended (an error before it asked for a slot too).
                    slots.leave(rank);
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
    exit_of(&report, a.keep_going, a.dry_run)
}

/// The exit code of a finished run: 130 interrupted, 3 an `until` not met (without
/// --keep-going), 0 otherwise.
fn exit_of(
    report: &crate::pipeline::runner::RunReport,
    keep_going: bool,
    dry_run: bool,
) -> anyhow::Result<i32> {
    if let Some(s) = &report.interrupted {
        return Err(anyhow::Error::new(Exit {
            code: 130,
            message: format!(
                "interrupted during stage `{s}`; its latest.safetensors is saved. Resume with the same command: curriculum {}",
                std::env::args()
                    .skip(1)
                    .map(|x| if x.contains(' ') { format!("'{x}'") } else { x })
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
        }));
    }
    if dry_run {
        return Ok(0);
    }
    if !report.until_not_met.is_empty() && !keep_going {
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

/// `run --executor slurm|processes`: every stage run a job of this binary.
fn run_with_executor(
    a: &RunArgs,
    cur: &crate::pipeline::spec::Curriculum,
    seeds: &[u64],
    opts: &crate::pipeline::runner::RunOptions,
) -> anyhow::Result<i32> {
    use crate::pipeline::executor::{
        self, local::Processes, Executor, JobCommand, JobOptions, Target,
    };
    let curs = seed_curricula(cur, seeds)?;
    let targets = Target::list(&curs);
    let file = std::path::absolute(&a.file)
        .map_err(|e| bad_input(format!("{}: {e}", a.file.display())))?;
    let binary = job_binary()?;
    let mut exec: Box<dyn Executor> = if a.executor == "slurm" {
        Box::new(slurm_executor(&a.slurm, &cur.executor.slurm)?)
    } else {
        Box::new(Processes::new(opts.jobs))
    };
    println!(
        "curriculum {} ({}), checkpoints in {}, executor {}{}",
        cur.name,
        a.file.display(),
        crate::pipeline::runner::curriculum_dir(cur, &a.checkpoints).display(),
        a.executor,
        if seeds.is_empty() {
            String::new()
        } else {
            format!(", seeds {seeds:?}")
        }
    );
    let jo = JobOptions::for_curriculum(
        cur,
        &a.checkpoints,
        JobCommand::Stage {
            file,
            seeds: seeds.to_vec(),
            seed: a.seed,
        },
        binary,
        a.slurm.wait,
    );
    let sum = executor::run_distributed(&targets, opts, &jo, exec.as_mut())?;
    if a.dry_run || !sum.waited {
        return Ok(0);
    }
    if !sum.failed.is_empty() {
        return Err(anyhow::anyhow!(
            "{} stage run(s) did not finish:\n  {}{}",
            sum.failed.len(),
            sum.failed.join("\n  "),
            if sum.trained.is_empty() {
                String::new()
            } else {
                format!("\nfinished: {}", sum.trained.join(", "))
            }
        ));
    }
    if !sum.until_not_met.is_empty() && !a.keep_going {
        return Err(anyhow::Error::new(Exit {
            code: 3,
            message: format!(
                "stage run(s) {} did not reach their `until` success rate; their dependants were not run. Raise the budget, or pass --keep-going",
                sum.until_not_met.join(", ")
            ),
        }));
    }
    println!("done: {} stage run(s) trained as jobs", sum.trained.len());
    Ok(0)
}

/// The binary jobs run: this one, or `CURRICULUM_BIN`.
pub fn job_binary() -> anyhow::Result<std::path::PathBuf> {
    Ok(match std::env::var_os("CURRICULUM_BIN") {
        Some(b) => std::path::PathBuf::from(b),
        None => std::env::current_exe()?,
    })
}

/// The Slurm executor with the flags, else the curriculum file's `executor.slurm`
/// (exit 2 without `sbatch`).
pub fn slurm_executor(
    a: &crate::cli::SlurmArgs,
    f: &crate::pipeline::spec::SlurmSpec,
) -> anyhow::Result<crate::pipeline::executor::slurm::Slurm> {
    use crate::pipeline::executor::slurm::{Slurm, SlurmOptions};
    if a.cpus_per_task == Some(0) {
        return Err(bad_input("--cpus-per-task 0: give at least 1"));
    }
    Slurm::new(SlurmOptions {
        partition: a.partition.clone().or(f.partition.clone()),
        time: a.time.clone().or(f.time.clone()),
        cpus_per_task: a.cpus_per_task.or(f.cpus_per_task),
        mem: a.mem.clone().or(f.mem.clone()),
        sbatch_args: f.sbatch_args.iter().chain(&a.sbatch_arg).cloned().collect(),
    })
}

/// A job's task index: `SLURM_ARRAY_TASK_ID`, else `CURRICULUM_TASK_INDEX` (the
/// `processes` executor's), else 0.
pub fn task_index() -> anyhow::Result<usize> {
    let index_var = ["SLURM_ARRAY_TASK_ID", "CURRICULUM_TASK_INDEX"]
        .iter()
        .find_map(|v| std::env::var(v).ok().map(|x| (*v, x)));
    match &index_var {
        Some((v, x)) => x
            .trim()
            .parse()
            .map_err(|_| bad_input(format!("{v}={x}: not a task index"))),
        None => Ok(0),
    }
}

/// The node a job runs on, and its Slurm job, for the job's first line.
pub fn job_host() -> String {
    let host = std::env::var("SLURMD_NODENAME").unwrap_or_else(|_| {
        std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_string())
            .unwrap_or_default()
    });
    format!(
        "{host}{}",
        std::env::var("SLURM_JOB_ID")
            .map(|j| format!(" (slurm job {j})"))
            .unwrap_or_default()
    )
}

/// `curriculum job`: one stage run of a distributed run, through the same `runner::run`
/// as a local run (`--only STAGE`).
fn job(a: &JobArgs) -> anyhow::Result<i32> {
    use crate::pipeline::runner::{run, RunOptions};
    let cur = load_curriculum(&a.file, a.seed)?;
    let index = task_index()?;
    let cur = match seeds_flag(a.seeds.as_deref())? {
        Some(list) => {
            let seed = list.get(index).ok_or_else(|| {
                bad_input(format!(
                    "task index {index} is past the seed list {list:?} (--seeds)"
                ))
            })?;
            cur.for_seed(*seed).map_err(bad_input)?
        }
        None => cur,
    };
    let Some(stage) = cur.stage(&a.stage) else {
        return Err(bad_input(format!(
            "{}: no stage `{}` (stages: {})",
            a.file.display(),
            a.stage,
            cur.stage_names()
        )));
    };
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        let threads = match &stage.kind {
            crate::pipeline::spec::StageKind::Train { train, .. } => train.threads,
            crate::pipeline::spec::StageKind::Graft(_) => 1,
        };
        std::env::set_var("RAYON_NUM_THREADS", threads.to_string());
    }
    println!(
        "job: curriculum {} stage {}{} on {}",
        cur.name,
        a.stage,
        cur.seed_dir
            .as_ref()
            .map(|d| format!(" ({d})"))
            .unwrap_or_default(),
        job_host()
    );
    let opts = RunOptions {
        only: vec![a.stage.clone()],
        force: if a.force {
            vec![a.stage.clone()]
        } else {
            Vec::new()
        },
        jobs: 1,
        keep_going: a.keep_going,
        root: a.checkpoints.clone(),
        job: true,
        ..Default::default()
    };
    let report = run(&cur, &opts)?;
    if report.blocked.contains(&a.stage) {
        return Err(anyhow::Error::new(Exit {
            code: 3,
            message: format!(
                "stage `{}` is blocked: a parent did not reach its `until`",
                a.stage
            ),
        }));
    }
    exit_of(&report, a.keep_going, false)
}

/// One curriculum per seed (the file itself without seeds); a job array's task index is
/// the position in this list.
fn seed_curricula(
    cur: &crate::pipeline::spec::Curriculum,
    seeds: &[u64],
) -> anyhow::Result<Vec<crate::pipeline::spec::Curriculum>> {
    if seeds.is_empty() {
        return Ok(vec![cur.clone()]);
    }
    seeds
        .iter()
        .map(|&s| cur.for_seed(s).map_err(bad_input))
        .collect()
}

/// `curriculum status FILE`: a curriculum's stage runs, or a sweep's ancestors and trials.
fn status(file: &Path, seeds: Option<&str>, root: &Path) -> anyhow::Result<i32> {
    use crate::pipeline::executor::{self, slurm::Slurm, Executor, Target};
    let mut slurm = Slurm::new(Default::default()).ok();
    let (rows, note) = if crate::sweep::is_sweep_file(file) {
        if seeds.is_some() {
            return Err(bad_input(
                "--seeds: a sweep's trials run the seeds its file names (`seeds:`)",
            ));
        }
        let sw = crate::sweep::Sweep::load(file).map_err(bad_input)?;
        println!(
            "sweep {} ({}): {} trials of stage `{}` of {}, in {}",
            sw.name,
            file.display(),
            sw.trials,
            sw.stage,
            sw.base_path.display(),
            sw.dir(root).display()
        );
        crate::sweep::distributed::status(
            &sw,
            root,
            slurm.as_mut().map(|s| s as &mut dyn Executor),
        )?
    } else {
        let cur = load_curriculum(file, None)?;
        let seeds = seeds_flag(seeds)?.unwrap_or_else(|| cur.seeds.clone());
        let curs = seed_curricula(&cur, &seeds)?;
        let targets = Target::list(&curs);
        println!(
            "curriculum {} ({}), checkpoints in {}",
            cur.name,
            file.display(),
            root.join(&cur.name).display()
        );
        executor::status(
            &targets,
            root,
            &executor::jobs_dir(&cur, root),
            None,
            slurm.as_mut().map(|s| s as &mut dyn Executor),
        )?
    };
    let mut t = crate::inspect::Table::new(&["stage run", "state", "job", "", "log"]);
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    for r in &rows {
        *counts.entry(r.state.clone()).or_default() += 1;
        let show_log = !matches!(r.state.as_str(), "done" | "until not met");
        t.row(vec![
            r.name.clone(),
            r.state.clone(),
            r.job.clone().unwrap_or_else(|| "-".into()),
            r.detail.clone(),
            match (&r.log, show_log) {
                (Some(l), true) => l.display().to_string(),
                _ => String::new(),
            },
        ]);
    }
    println!("{}", t.render("  "));
    println!(
        "{}",
        counts
            .iter()
            .map(|(k, v)| format!("{v} {k}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(n) = note {
        println!("note: {n}");
    }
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

/// The task flags `eval` and `render` share, parsed.
#[derive(Debug, Clone, Default)]
struct TaskFlags {
    object: Option<crate::env::task::ObjectChoice>,
    start: Option<crate::env::task::ValueOrRange>,
    reward: Option<crate::env::task::RewardKind>,
    mode: Option<crate::agent::config::ActionMode>,
    goal_height: Option<f64>,
    steps: Option<usize>,
    placement_radius: Option<f64>,
    shaking: Option<f64>,
    /// ε on every actuator when acting (0 = greedy).
    epsilon: f64,
}

impl TaskFlags {
    /// Parse and check `eval`'s and `render`'s task and acting flags.
    fn parse(a: &crate::cli::TaskArgs) -> anyhow::Result<TaskFlags> {
        if !(0.0..=1.0).contains(&a.epsilon) {
            return Err(bad_input(format!(
                "--epsilon {}: must be in [0, 1]",
                a.epsilon
            )));
        }
        use crate::env::task::{ObjectChoice, ObjectSpec, Shape, ValueOrRange};
        let object = match &a.object {
            None => None,
            Some(s) => {
                let mut v = Vec::new();
                for part in s.split(',') {
                    let (name, size) = match part.split_once(':') {
                        None => (part, None),
                        Some((name, size)) => (name, Some(size)),
                    };
                    let shape: Shape = parse_choice(
                        "--object",
                        "shape",
                        name,
                        "sphere, cube, ellipsoid, cuboid, cylinder",
                    )?;
                    match size {
                        None => v.push(ObjectSpec::Shape(shape)),
                        Some(size) => {
                            let size = size
                                .split('x')
                                .map(|p| p.trim().parse::<f64>())
                                .collect::<Result<Vec<f64>, _>>()
                                .map_err(|_| {
                                    bad_input(format!(
                                        "--object `{part}`: a size is metres joined by `x`, e.g. `sphere:0.032`"
                                    ))
                                })?;
                            v.push(ObjectSpec::Sized {
                                shape,
                                size: Some(size),
                                density: None,
                            });
                        }
                    }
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
        let reward = a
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
        let mode = a
            .mode
            .as_deref()
            .map(|s| parse_choice("--mode", "mode", s, "single, simultaneous"))
            .transpose()?;
        Ok(TaskFlags {
            object,
            start,
            reward,
            mode,
            goal_height: a.goal_height,
            steps: a.steps,
            placement_radius: a.placement_radius,
            shaking: a.shaking,
            epsilon: a.epsilon,
        })
    }

    fn apply(&self, t: &mut crate::env::Task) {
        if let Some(r) = self.reward {
            t.reward = r;
        }
        if let Some(o) = &self.object {
            t.object = o.clone();
        }
        if let Some(s) = self.start {
            t.start_height = s;
        }
        if let Some(g) = self.goal_height {
            t.goal_height = g;
        }
        if let Some(n) = self.steps {
            t.steps = n;
        }
        if let Some(r) = self.placement_radius {
            t.placement_radius = r;
        }
        if let Some(amplitude) = self.shaking {
            t.shaking = Some(crate::env::task::Shaking {
                amplitude,
                ..Default::default()
            });
        }
    }
}

fn eval(a: &EvalArgs) -> anyhow::Result<i32> {
    let flags = TaskFlags::parse(&a.task)?;
    if a.episodes == 0 {
        return Err(bad_input("--episodes 0: evaluate at least one episode"));
    }
    if a.episodes > 1_000_000 {
        return Err(bad_input(format!(
            "--episodes {}: at most 1000000",
            a.episodes
        )));
    }
    let r = crate::pipeline::eval::evaluate(
        &a.checkpoint,
        None,
        |t| flags.apply(t),
        crate::pipeline::eval::Acting {
            mode: flags.mode,
            epsilon: flags.epsilon,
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
    if let Some(dir) = &a.record {
        record_eval(a, &flags, dir)?;
    }
    Ok(0)
}

/// Episodes `eval --record` renders.
pub const RECORD_EPISODES: u64 = 3;

/// `eval --record DIR`: the first greedy episodes (up to RECORD_EPISODES) of one env seeded
/// as eval's first env, as DIR/episode_N.gif. With one eval env these are exactly the first
/// evaluated episodes; with more they are that env's share of them.
fn record_eval(a: &EvalArgs, flags: &TaskFlags, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| bad_input(format!("--record {}: cannot create it: {e}", dir.display())))?;
    let p = crate::pipeline::eval::prepare(
        &a.checkpoint,
        None,
        |t| flags.apply(t),
        flags.mode,
        a.seed,
        1,
    )?;
    let opts = crate::render::RecordOptions {
        size: (480, 360),
        fps: 25.0,
        every: 2,
        camera: crate::render::CameraPreset::Front,
        epsilon: flags.epsilon,
    };
    let n = a.episodes.min(RECORD_EPISODES);
    record_episodes(p, opts, n, |i| dir.join(format!("episode_{i}.gif")), true)?;
    Ok(())
}

/// Map rendering errors to exit codes: what the user can fix (no GL library, an
/// unwritable or unknown --out, a bad --size, no ffmpeg) is exit 2.
fn render_error(e: crate::render::RenderError) -> anyhow::Error {
    use crate::mujoco::RenderError as Gl;
    use crate::render::RenderError as R;
    match e {
        R::Gl(Gl::NoGl(_) | Gl::BadSize { .. })
        | R::Output { .. }
        | R::NoFfmpeg
        | R::BadSize(_)
        | R::BadCamera(_) => bad_input(e),
        e => anyhow::Error::new(e),
    }
}

/// Render `n` greedy episodes of a prepared checkpoint: into one file (`out(0)`) or, with
/// `one_file_each`, into `out(1)`, `out(2)`, ...
fn record_episodes(
    p: crate::pipeline::eval::Prepared,
    opts: crate::render::RecordOptions,
    n: u64,
    out: impl Fn(u64) -> std::path::PathBuf,
    one_file_each: bool,
) -> anyhow::Result<()> {
    use crate::render::{encode::Sink, Recorder};
    let crate::pipeline::eval::Prepared {
        mut agent,
        mut envs,
        ..
    } = p;
    let env = &mut envs[0];
    let mut rec = Recorder::new(env.data().model(), opts).map_err(render_error)?;
    let t0 = std::time::Instant::now();
    let open = |path: &Path| Sink::open(path, opts.size.0, opts.size.1, opts.fps);
    let mut sink = if one_file_each {
        None
    } else {
        Some(open(&out(0)).map_err(render_error)?)
    };
    for ep in 1..=n {
        let r = if one_file_each {
            let path = out(ep);
            let mut s = open(&path).map_err(render_error)?;
            let r = rec
                .episode(&mut agent, env, &mut s, ep, n)
                .map_err(render_error)?;
            s.finish().map_err(render_error)?;
            println!("wrote {}", path.display());
            r
        } else {
            rec.episode(&mut agent, env, sink.as_mut().expect("open"), ep, n)
                .map_err(render_error)?
        };
        println!(
            "  episode {ep}/{n}: {} after {} steps, reward {:.2}, {} frames",
            if r.success { "SUCCESS" } else { "no success" },
            r.steps,
            r.reward,
            r.frames
        );
    }
    if let Some(s) = sink {
        s.finish().map_err(render_error)?;
        println!("wrote {}", out(0).display());
    }
    println!(
        "rendered {} frames at {}x{} in {:.2} s: {:.1} frames/s rendering ({:.1} frames/s overall)",
        rec.rendered,
        opts.size.0,
        opts.size.1,
        rec.render_seconds,
        rec.rendered as f64 / rec.render_seconds.max(1e-9),
        rec.rendered as f64 / t0.elapsed().as_secs_f64().max(1e-9)
    );
    Ok(())
}

fn render(a: &RenderArgs) -> anyhow::Result<i32> {
    use crate::render::{parse_size, CameraPreset, RecordOptions};
    let size = parse_size(&a.size).map_err(render_error)?;
    let camera: CameraPreset = a.camera.parse().map_err(render_error)?;
    if !(a.fps > 0.0 && a.fps <= 100.0) {
        return Err(bad_input(format!("--fps {}: must be in (0, 100]", a.fps)));
    }
    if a.every == 0 {
        return Err(bad_input("--every 0: render every K-th step, K >= 1"));
    }
    if a.episodes == 0 || a.episodes > 100 {
        return Err(bad_input(format!(
            "--episodes {}: render 1 to 100 episodes",
            a.episodes
        )));
    }
    let format = crate::render::encode::Format::from_path(&a.out).map_err(render_error)?;
    if let Some(target) = &a.model {
        if format != crate::render::encode::Format::Png {
            return Err(bad_input(format!(
                "--out {}: --model renders three still views into one .png",
                a.out.display()
            )));
        }
        return render_model(target, size, &a.out);
    }
    let ckpt = a
        .checkpoint
        .as_ref()
        .expect("clap requires CHECKPOINT or --model");
    let flags = TaskFlags::parse(&a.task)?;
    let p = crate::pipeline::eval::prepare(ckpt, None, |t| flags.apply(t), flags.mode, a.seed, 1)?;
    let opts = RecordOptions {
        size,
        fps: a.fps,
        every: a.every,
        camera,
        epsilon: flags.epsilon,
    };
    println!(
        "rendering {} {} episode(s) of {} (camera {}, every {} step(s))",
        a.episodes,
        if flags.epsilon > 0.0 {
            format!("ε={}", flags.epsilon)
        } else {
            "greedy".into()
        },
        ckpt.display(),
        camera.name(),
        a.every
    );
    record_episodes(p, opts, a.episodes, |_| a.out.clone(), false)?;
    Ok(0)
}

/// `render --model`: the hand in its episode-start pose (the hand's own check task:
/// preshape, start height, object placed and settled), or an MJCF file at qpos0.
fn render_model(target: &Path, size: (u32, u32), out: &Path) -> anyhow::Result<i32> {
    let t0 = std::time::Instant::now();
    let img = match resolve_hand(target).map_err(bad_input)? {
        Some(hand) => {
            let c = &hand.spec.check;
            let mut envs =
                crate::pipeline::runner::build_envs(&hand, &c.fingers, &c.task, 1, 0, 0)?;
            let env = &mut envs[0];
            let mut obs = vec![0f32; crate::env::Env::layout(env).n_inputs()];
            crate::env::Env::reset(env, &mut obs)?;
            let object = env.object_pos();
            crate::render::three_views(env.data_mut(), object, size, hand.name())
        }
        None => {
            let m = Model::from_xml_path(target).map_err(bad_input)?;
            let mut d = Data::new(Arc::new(m))?;
            d.forward()?;
            let object = crate::render::object_or_origin(&d);
            let name = target.display().to_string();
            crate::render::three_views(&mut d, object, size, &name)
        }
    }
    .map_err(render_error)?;
    crate::render::encode::save_png(out, &img).map_err(render_error)?;
    println!(
        "wrote {} ({}x{}, front/side/top, {:.2} s)",
        out.display(),
        img.width,
        img.height,
        t0.elapsed().as_secs_f64()
    );
    Ok(0)
}
