//! `run --executor slurm` against a real single-node Slurm: the cluster is
//! started by tests/slurm/start.sh in a temp folder on free ports and stopped by
//! tests/slurm/stop.sh (its own daemons only, by PID). Skipped, saying so, only where
//! Slurm is not installed and cannot be (not root, or no apt-get).
mod common;
use common::run_deadline;
use curriculum::checkpoint::{file_hash, Checkpoint};
use curriculum::pipeline::executor::jobs::Registry;
use curriculum::pipeline::lock::{Lock, Outcome};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Two seeds; `a`, then `b` and `c` from it (one branch point).
const TINY: &str = r#"name: tiny
hand: gripper
seeds: [1, 2]
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
executor:
  slurm: {time: "10:00"}
stages:
  a:
    fingers: [claw_left]
    train: {episodes: 4, checkpoint_every: 2, threads: 1}
  b:
    from: a
    train: {episodes: 3, threads: 1}
  c:
    from: a
    train: {episodes: 3, threads: 1}
"#;

/// One seed; `bad` fails on purpose (CURRICULUM_FAULT), `after_bad` depends on it,
/// `fine` is a sibling that must still finish.
const FAILING: &str = r#"name: failing
hand: gripper
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  a:
    fingers: [claw_left]
    train: {episodes: 2, threads: 1}
  bad:
    from: a
    train: {episodes: 3, threads: 1}
  after_bad:
    from: bad
    train: {episodes: 2, threads: 1}
  fine:
    from: a
    train: {episodes: 2, threads: 1}
"#;

fn have(bin: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {bin}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Slurm's daemons are here, or installed now; Err(why not) otherwise.
fn ensure_slurm() -> Result<(), String> {
    let all = || {
        ["slurmctld", "slurmd", "munged", "sbatch"]
            .iter()
            .all(|b| have(b))
    };
    if all() {
        return Ok(());
    }
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root || !have("apt-get") {
        return Err("slurm-wlm/munge are not installed and this is not root with apt-get".into());
    }
    let mut c = Command::new("apt-get");
    c.args(["install", "-y", "slurm-wlm", "munge"])
        .env("DEBIAN_FRONTEND", "noninteractive");
    let (code, out) = run_deadline(c, 600);
    if code != Some(0) || !all() {
        return Err(format!(
            "apt-get install slurm-wlm munge failed: {}",
            out.lines().rev().take(5).collect::<Vec<_>>().join(" / ")
        ));
    }
    Ok(())
}

/// A running cluster; stopped on drop (also when an assertion fails).
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    _tmp: tempfile::TempDir,
}

impl Cluster {
    fn start() -> Cluster {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("slurm");
        // Two free ports (held together so that they differ).
        let l1 = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let l2 = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let (p1, p2) = (
            l1.local_addr().unwrap().port(),
            l2.local_addr().unwrap().port(),
        );
        drop((l1, l2));
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/slurm/start.sh");
        let mut c = Command::new("bash");
        c.arg(&script)
            .arg(&dir)
            .env("SLURM_CTLD_PORT", p1.to_string())
            .env("SLURM_D_PORT", p2.to_string());
        let t0 = std::time::Instant::now();
        let (code, out) = run_deadline(c, 120);
        let cluster = Cluster {
            conf: dir.join("slurm.conf"),
            dir,
            _tmp: tmp,
        };
        assert_eq!(code, Some(0), "start.sh failed: {out}");
        eprintln!(
            "slurm cold start: {:.1} s (ports {p1}, {p2})",
            t0.elapsed().as_secs_f64()
        );
        cluster
    }

    /// The binary with `args`, SLURM_CONF pointing at this cluster; (exit code, output).
    fn cli(&self, args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
        let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
        c.args(args).env("SLURM_CONF", &self.conf);
        for (k, v) in env {
            c.env(k, v);
        }
        let (code, out) = run_deadline(c, 300);
        (code.unwrap_or(-1), out)
    }

    fn tool(&self, bin: &str, args: &[&str]) -> String {
        let o = Command::new(bin)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/slurm/stop.sh");
        let _ = Command::new("bash").arg(script).arg(&self.dir).status();
    }
}

/// One cluster at a time (the tests run in parallel threads; two clusters would compete
/// for the same two cores).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn lock(ck: &Path, name: &str, seed: Option<&str>) -> Lock {
    let dir = match seed {
        Some(s) => ck.join(name).join(s),
        None => ck.join(name),
    };
    Lock::load(&dir.join("curriculum.lock")).unwrap()
}

fn groups(ck: &Path, name: &str) -> usize {
    Registry::load(&ck.join(name).join("jobs"))
        .unwrap()
        .groups
        .len()
}

#[test]
fn slurm_runs_the_dag_as_jobs_like_a_local_run() {
    if let Err(why) = ensure_slurm() {
        eprintln!("SKIPPED slurm_runs_the_dag_as_jobs_like_a_local_run: {why}");
        return;
    }
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let cluster = Cluster::start();
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("tiny.yaml");
    std::fs::write(&file, TINY).unwrap();
    let f = file.to_str().unwrap();
    let (local, slurm) = (tmp.path().join("local"), tmp.path().join("slurm"));
    let (lc, sc) = (local.to_str().unwrap(), slurm.to_str().unwrap());

    // The reference: a local run.
    let (code, out) = cluster.cli(&["run", f, "--checkpoints", lc, "--jobs", "2"], &[]);
    assert_eq!(code, 0, "{out}");

    // Submitted on hold: `run` returns at once, status shows them queued with job ids,
    // and a rerun submits nothing new.
    let (code, out) = cluster.cli(
        &[
            "run",
            f,
            "--checkpoints",
            sc,
            "--executor",
            "slurm",
            "--sbatch-arg=--hold",
        ],
        &[],
    );
    assert_eq!(code, 0, "{out}");
    assert_eq!(
        out.matches("submitted ").count(),
        3,
        "one array per stage: {out}"
    );
    assert!(out.contains("after "), "dependencies: {out}");
    assert_eq!(groups(&slurm, "tiny"), 3);
    let (code, st) = cluster.cli(&["status", f, "--checkpoints", sc], &[]);
    assert_eq!(code, 0, "{st}");
    assert!(st.contains("6 queued"), "{st}");
    let (code, out) = cluster.cli(&["run", f, "--checkpoints", sc, "--executor", "slurm"], &[]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(out.matches("already queued as job").count(), 6, "{out}");
    assert!(!out.contains("submitted "), "{out}");
    assert_eq!(groups(&slurm, "tiny"), 3, "no duplicates: {out}");
    // A local run refuses to train what Slurm jobs hold.
    let (code, out) = cluster.cli(&["run", f, "--checkpoints", sc], &[]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("Slurm jobs are queued or running"), "{out}");

    // Release them; `--wait` follows the queued jobs to the end.
    let reg = Registry::load(&slurm.join("tiny/jobs")).unwrap();
    let ids: Vec<&str> = reg.groups.iter().map(|g| g.id.as_str()).collect();
    let joined = ids.join(",");
    let rel = cluster.tool("scontrol", &["release", &joined]);
    let (code, out) = cluster.cli(
        &[
            "run",
            f,
            "--checkpoints",
            sc,
            "--executor",
            "slurm",
            "--wait",
        ],
        &[],
    );
    assert_eq!(code, 0, "{rel}\n{out}");
    assert!(out.contains("completed"), "{out}");

    // Same fingerprints, same training, checkpoints as recorded.
    for seed in ["seed-1", "seed-2"] {
        let (l, s) = (
            lock(&local, "tiny", Some(seed)),
            lock(&slurm, "tiny", Some(seed)),
        );
        for stage in ["a", "b", "c"] {
            let (le, se) = (&l.stages[stage], &s.stages[stage]);
            assert_eq!(se.outcome, Outcome::Done, "{seed}/{stage}");
            assert_eq!(le.fingerprint, se.fingerprint, "{seed}/{stage}");
            assert_eq!(le.episodes, se.episodes, "{seed}/{stage}");
            let dir = slurm.join("tiny").join(seed).join(stage);
            assert_eq!(
                Some(file_hash(&dir.join("final.safetensors")).unwrap()),
                se.checkpoint_hash,
                "{seed}/{stage}"
            );
            let m = |root: &Path| {
                std::fs::read_to_string(
                    root.join("tiny").join(seed).join(stage).join("metrics.csv"),
                )
                .unwrap()
            };
            assert_eq!(m(&local), m(&slurm), "{seed}/{stage}: the same episodes");
            // The same network, weights, target and Adam state (the files differ only in
            // their creation time).
            let ck = |root: &Path| {
                Checkpoint::load(
                    &root
                        .join("tiny")
                        .join(seed)
                        .join(stage)
                        .join("final.safetensors"),
                )
                .unwrap()
                .tensors
            };
            assert!(ck(&local) == ck(&slurm), "{seed}/{stage}: the same tensors");
        }
    }
    let (code, st) = cluster.cli(&["status", f, "--checkpoints", sc], &[]);
    assert_eq!(code, 0, "{st}");
    assert!(st.contains("6 done"), "{st}");

    // A second run submits nothing.
    let (code, out) = cluster.cli(
        &[
            "run",
            f,
            "--checkpoints",
            sc,
            "--executor",
            "slurm",
            "--wait",
        ],
        &[],
    );
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("nothing to submit"), "{out}");
    assert_eq!(groups(&slurm, "tiny"), 3);

    // A rejected submission gives sbatch's stderr (exit 2).
    let (code, out) = cluster.cli(
        &[
            "run",
            f,
            "--checkpoints",
            tmp.path().join("rejected").to_str().unwrap(),
            "--executor",
            "slurm",
            "--partition",
            "nosuch",
        ],
        &[],
    );
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("sbatch rejected") && out.contains("nosuch"),
        "{out}"
    );
}

#[test]
fn slurm_failed_stage_cancels_its_dependants_and_is_reported() {
    if let Err(why) = ensure_slurm() {
        eprintln!("SKIPPED slurm_failed_stage_cancels_its_dependants_and_is_reported: {why}");
        return;
    }
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let cluster = Cluster::start();
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("failing.yaml");
    std::fs::write(&file, FAILING).unwrap();
    let f = file.to_str().unwrap();
    let ck = tmp.path().join("ck");
    let c = ck.to_str().unwrap();
    let (code, out) = cluster.cli(
        &[
            "run",
            f,
            "--checkpoints",
            c,
            "--executor",
            "slurm",
            "--wait",
        ],
        &[("CURRICULUM_FAULT", "panic:bad:1")],
    );
    assert_eq!(code, 1, "{out}");
    let log = common::assert_failed_with_log_and_cancelled(&out, "bad", "after_bad");
    let l = lock(&ck, "failing", None);
    assert_eq!(l.stages["a"].outcome, Outcome::Done);
    assert_eq!(
        l.stages["fine"].outcome,
        Outcome::Done,
        "the sibling finished: {out}"
    );
    assert!(!l.stages.contains_key("after_bad"), "{out}");
    // status: the failure with its log, the cancelled dependant.
    let (code, st) = cluster.cli(&["status", f, "--checkpoints", c], &[]);
    assert_eq!(code, 0, "{st}");
    let row = |s: &str| {
        st.lines()
            .find(|l| l.trim_start().starts_with(&format!("{s} ")))
            .unwrap_or_else(|| panic!("no row {s}: {st}"))
            .to_string()
    };
    assert!(
        row("bad").contains("failed") && row("bad").contains(&log),
        "{st}"
    );
    assert!(row("after_bad").contains("cancelled"), "{st}");
    assert!(row("fine").contains("done"), "{st}");
    // Fixed: the rerun submits `bad` and `after_bad` only, and they finish.
    let (code, out) = cluster.cli(
        &[
            "run",
            f,
            "--checkpoints",
            c,
            "--executor",
            "slurm",
            "--wait",
        ],
        &[],
    );
    assert_eq!(code, 0, "{out}");
    let submitted: Vec<&str> = out
        .lines()
        .filter_map(|l| l.trim().strip_prefix("submitted "))
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert_eq!(submitted, ["bad", "after_bad"], "{out}");
    assert_eq!(lock(&ck, "failing", None).stages.len(), 4);
}

/// tests/sweep.rs's tiny curriculum: `warmup`, then `tuned`, the stage a sweep tunes.
const SWEEP_BASE: &str = r#"name: tinysweep
hand: gripper
seed: 3
defaults:
  agent: {hidden: [32, 32], batch: 16, learning_starts: 50, replay: {capacity: 5000}, target_update: 50,
          epsilon: {over_episodes: 10}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 25}
executor:
  slurm: {time: "10:00"}
stages:
  warmup:
    fingers: [claw_left, claw_right]
    train: {episodes: 4, threads: 1}
  tuned:
    from: warmup
    train: {episodes: 6, until: {success_rate: 0.9, window: 5}, checkpoint_every: 3, threads: 1}
"#;

/// The rows of a trials.csv without the wall-clock column.
fn trial_rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_seconds").unwrap();
    lines
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != wall)
                .map(|(_, f)| f.to_string())
                .collect()
        })
        .collect()
}

#[test]
fn slurm_sweep_runs_trials_as_jobs_like_a_local_sweep() {
    if let Err(why) = ensure_slurm() {
        eprintln!("SKIPPED slurm_sweep_runs_trials_as_jobs_like_a_local_sweep: {why}");
        return;
    }
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let cluster = Cluster::start();
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("tiny.yaml"), SWEEP_BASE).unwrap();
    // Bayes: the initial design is one array; then GP proposals one at a time (--jobs 1),
    // each from every trial before it, as a local sweep with --jobs 1 proposes them.
    let (trials, initial, batch): (usize, usize, usize) = (3, 2, 1);
    let sweep = format!(
        "name: lr\nbase: tiny.yaml\nstage: tuned\nmethod: bayes\ntrials: {trials}\ninitial: {initial}\nseed: 4\nobjective: episodes\n\
         space:\n  agent.lr: {{log_uniform: [0.0001, 0.01]}}\n  agent.epsilon.over_episodes: {{int_uniform: [2, 8]}}\n"
    );
    let file = tmp.path().join("lr.yaml");
    std::fs::write(&file, sweep).unwrap();
    let f = file.to_str().unwrap();
    let (local, slurm) = (tmp.path().join("local"), tmp.path().join("slurm"));
    let (lc, sc) = (local.to_str().unwrap(), slurm.to_str().unwrap());
    let jobs = batch.to_string();
    let t0 = std::time::Instant::now();
    let (code, out) = cluster.cli(&["sweep", f, "--checkpoints", lc, "--jobs", &jobs], &[]);
    assert_eq!(code, 0, "{out}");
    let slurm_sweep = [
        "sweep",
        f,
        "--checkpoints",
        sc,
        "--jobs",
        &jobs,
        "--executor",
        "slurm",
    ];
    let submitted = |out: &str| -> Vec<String> {
        out.lines()
            .filter_map(|l| l.trim().strip_prefix("submitted "))
            .map(String::from)
            .collect()
    };
    // Without --wait, on hold: the ancestor once, then the initial design as one array
    // after it; the GP's trials wait for a later call.
    let (code, out) = cluster.cli(&[&slurm_sweep[..], &["--sbatch-arg=--hold"]].concat(), &[]);
    assert_eq!(code, 0, "{out}");
    let sub = submitted(&out);
    assert_eq!(sub.len(), 2, "{out}");
    assert!(sub[0].starts_with("warmup "), "{out}");
    let design: Vec<String> = (0..initial).map(|k| format!("{k}=trial-{k}")).collect();
    assert!(
        sub[1].starts_with("tuned ")
            && sub[1].contains(&format!("tasks [{}]", design.join(", ")))
            && sub[1].contains(" after "),
        "the initial design is one array after the ancestor's job: {out}"
    );
    assert!(
        out.contains(&format!(
            "{} more trial(s) are proposed by the GP",
            trials - initial
        )),
        "{out}"
    );
    // A rerun while they are queued submits nothing.
    let (code, out) = cluster.cli(&slurm_sweep, &[]);
    assert_eq!(code, 0, "{out}");
    assert!(submitted(&out).is_empty(), "{out}");
    assert_eq!(
        out.matches("already queued as job").count(),
        1 + initial,
        "{out}"
    );
    let (code, st) = cluster.cli(&["status", f, "--checkpoints", sc], &[]);
    assert_eq!(code, 0, "{st}");
    assert!(st.contains(&format!("{} queued", 1 + initial)), "{st}");
    // Released, `--wait` follows them and submits the GP's batches as results come in.
    let held: Vec<String> = [
        Registry::load(&slurm.join("tinysweep/jobs")).unwrap(),
        Registry::load(&slurm.join("tinysweep/sweeps/lr/jobs")).unwrap(),
    ]
    .iter()
    .flat_map(|r| r.groups.iter().map(|g| g.id.clone()))
    .collect();
    let rel = cluster.tool("scontrol", &["release", &held.join(",")]);
    let slurm_wait = [&slurm_sweep[..], &["--wait"]].concat();
    let (code, out) = cluster.cli(&slurm_wait, &[]);
    assert_eq!(code, 0, "{rel}\n{out}");
    eprintln!("local + slurm sweep: {:.1} s", t0.elapsed().as_secs_f64());
    let gp_batches = (trials - initial).div_ceil(batch);
    assert_eq!(submitted(&out).len(), gp_batches, "{out}");
    let sdir = |root: &Path| root.join("tinysweep/sweeps/lr");
    // The same proposals (the GP's too), the same trials, trained the same.
    let props = |root: &Path| {
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(sdir(root).join("proposals.json")).unwrap(),
        )
        .unwrap();
        v["trials"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["point"].clone(), t["values"].clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(props(&local), props(&slurm));
    assert_eq!(props(&slurm).len(), trials);
    for k in 0..trials {
        let trial = |root: &Path| sdir(root).join(format!("trial-{k}"));
        let (l, s) = (
            Lock::load(&trial(&local).join("curriculum.lock")).unwrap(),
            Lock::load(&trial(&slurm).join("curriculum.lock")).unwrap(),
        );
        let (le, se) = (&l.stages["tuned"], &s.stages["tuned"]);
        assert_eq!(le.fingerprint, se.fingerprint, "trial-{k}");
        assert_eq!(le.outcome, se.outcome, "trial-{k}");
        assert_eq!(
            Some(file_hash(&trial(&slurm).join("tuned/final.safetensors")).unwrap()),
            se.checkpoint_hash,
            "trial-{k}"
        );
        let m =
            |root: &Path| std::fs::read_to_string(trial(root).join("tuned/metrics.csv")).unwrap();
        assert_eq!(m(&local), m(&slurm), "trial-{k}: the same episodes");
    }
    let rows = trial_rows(&sdir(&slurm).join("trials.csv"));
    assert_eq!(rows.len(), trials, "one row per trial: {rows:?}");
    assert_eq!(
        rows,
        trial_rows(&sdir(&local).join("trials.csv")),
        "the same objectives"
    );
    assert!(sdir(&slurm).join("best.yaml").exists());
    assert!(sdir(&slurm).join("sweep.svg").exists());
    let groups_now = (
        groups(&slurm, "tinysweep"),
        Registry::load(&sdir(&slurm).join("jobs"))
            .unwrap()
            .groups
            .len(),
    );
    assert_eq!(groups_now, (1, 1 + gp_batches), "{out}");

    // status: the ancestor and every trial, with their jobs.
    let (code, st) = cluster.cli(&["status", f, "--checkpoints", sc], &[]);
    assert_eq!(code, 0, "{st}");
    for k in 0..trials {
        assert!(st.contains(&format!("trial-{k}/tuned")), "{st}");
    }
    assert!(
        st.lines()
            .any(|l| l.trim_start().starts_with("warmup ") && l.contains("done")),
        "{st}"
    );
    // --report from the trials' outputs.
    let (code, rep) = cluster.cli(&["sweep", f, "--checkpoints", sc, "--report"], &[]);
    assert_eq!(code, 0, "{rep}");
    assert!(
        rep.contains(&format!("{trials} of {trials} trials finished")),
        "{rep}"
    );

    // A second call submits nothing.
    let (code, out) = cluster.cli(&slurm_wait, &[]);
    assert_eq!(code, 0, "{out}");
    assert!(!out.contains("submitted "), "{out}");
    assert!(out.contains("nothing was submitted"), "{out}");
    assert_eq!(
        (
            groups(&slurm, "tinysweep"),
            Registry::load(&sdir(&slurm).join("jobs"))
                .unwrap()
                .groups
                .len()
        ),
        groups_now
    );
    assert_eq!(trial_rows(&sdir(&slurm).join("trials.csv")), rows);
}
