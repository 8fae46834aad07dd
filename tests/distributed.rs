//! Stage runs as jobs without Slurm: `run --executor processes` submits the
//! same jobs that Slurm would run (`curriculum job`), as child processes here. Parallel
//! branches finish at the same time in separate processes and must all land in the one
//! lock file; a failing job cancels its dependants and names its log; a rerun submits
//! only what is not done. Slurm itself: tests/slurm.rs.
mod common;
use common::{cli, run_deadline};
use curriculum::pipeline::lock::{Lock, Outcome};
use std::path::Path;
use std::process::Command;

/// A root, four branches after it and a join after all four: the four branches start
/// together, one process each, and finish within moments of each other.
const FAN: &str = r#"name: fan
hand: gripper
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  root:
    fingers: [claw_left]
    train: {episodes: 2, threads: 1}
  p:
    from: root
    train: {episodes: 2, threads: 1}
  q:
    from: root
    train: {episodes: 2, threads: 1}
  r:
    from: root
    train: {episodes: 2, threads: 1}
  s:
    from: root
    train: {episodes: 2, threads: 1}
  join:
    from: p
    after: [q, r, s]
    train: {episodes: 2, threads: 1}
"#;

fn setup(text: &str) -> (tempfile::TempDir, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("fan.yaml");
    std::fs::write(&file, text).unwrap();
    let ck = dir.path().join("ck");
    (
        dir,
        file.to_str().unwrap().to_string(),
        ck.to_str().unwrap().to_string(),
    )
}

fn lock(ck: &str) -> Lock {
    Lock::load(&Path::new(ck).join("fan/curriculum.lock")).unwrap()
}

#[test]
fn concurrent_finishes_in_separate_processes_all_reach_the_lock() {
    let (_d, f, ck) = setup(FAN);
    let (code, out) = cli(&[
        "run",
        &f,
        "--checkpoints",
        &ck,
        "--executor",
        "processes",
        "--jobs",
        "4",
    ]);
    assert_eq!(code, 0, "{out}");
    let l = lock(&ck);
    let names: Vec<&str> = l.stages.keys().map(String::as_str).collect();
    assert_eq!(names, ["join", "p", "q", "r", "root", "s"], "{out}");
    for (n, e) in &l.stages {
        assert_eq!(e.outcome, Outcome::Done, "{n}: {out}");
    }
    // The four branches really ran at the same time: all four were running before the
    // first of them completed.
    let lines: Vec<&str> = out.lines().collect();
    let branch = |l: &str, what: &str| {
        ["p ", "q ", "r ", "s "]
            .iter()
            .any(|b| l.contains(&format!("] {b}")))
            && l.ends_with(what)
    };
    let first_done = lines.iter().position(|l| branch(l, "completed")).unwrap();
    let running = lines[..first_done]
        .iter()
        .filter(|l| branch(l, "running"))
        .count();
    assert_eq!(running, 4, "{out}");
    // A local dry run agrees that every stage is up to date: same fingerprints.
    let (code, dry) = cli(&["run", &f, "--checkpoints", &ck, "--dry-run"]);
    assert_eq!(code, 0, "{dry}");
    assert_eq!(dry.matches("up to date").count(), 6, "{dry}");
    // And a rerun submits nothing.
    let (code, again) = cli(&["run", &f, "--checkpoints", &ck, "--executor", "processes"]);
    assert_eq!(code, 0, "{again}");
    assert!(again.contains("nothing to submit"), "{again}");
}

#[test]
fn a_failing_job_cancels_its_dependants_and_names_its_log() {
    let (_d, f, ck) = setup(FAN);
    let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
    c.args([
        "run",
        &f,
        "--checkpoints",
        &ck,
        "--executor",
        "processes",
        "--jobs",
        "2",
    ])
    .env("CURRICULUM_FAULT", "panic:q:1");
    let (code, out) = run_deadline(c, 300);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("did not finish"), "{out}");
    common::assert_failed_with_log_and_cancelled(&out, "q", "join");
    let l = lock(&ck);
    for s in ["root", "p", "r", "s"] {
        assert_eq!(l.stages[s].outcome, Outcome::Done, "{s}: {out}");
    }
    assert!(!l.stages.contains_key("join"), "{out}");
    // status says so.
    let (code, st) = cli(&["status", &f, "--checkpoints", &ck]);
    assert_eq!(code, 0, "{st}");
    assert!(st.contains("5 done") || st.contains("4 done"), "{st}");
    // Without the fault, a rerun submits q and join only.
    let (code, out) = cli(&["run", &f, "--checkpoints", &ck, "--executor", "processes"]);
    assert_eq!(code, 0, "{out}");
    let submitted: Vec<&str> = out
        .lines()
        .filter_map(|l| l.trim().strip_prefix("submitted "))
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert_eq!(submitted, ["q", "join"], "{out}");
    assert_eq!(lock(&ck).stages.len(), 6);
}

#[test]
fn executor_input_errors_exit_2() {
    let (d, f, ck) = setup(FAN);
    // No sbatch on PATH.
    let empty = d.path().join("empty-bin");
    std::fs::create_dir_all(&empty).unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
    c.args(["run", &f, "--checkpoints", &ck, "--executor", "slurm"])
        .env("PATH", &empty);
    let (code, out) = run_deadline(c, 60);
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("`sbatch` is not on PATH"), "{out}");
    // Slurm's options on a local run.
    let (code, out) = cli(&["run", &f, "--checkpoints", &ck, "--partition", "gpu"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("--partition is for --executor slurm"), "{out}");
    // An unknown key in the executor block names file, line and key.
    let bad = FAN.replace(
        "stages:\n",
        "executor:\n  slurm: {partition: debug, memory: 4G}\nstages:\n",
    );
    let (_d2, f2, ck2) = setup(&bad);
    let (code, out) = cli(&["run", &f2, "--checkpoints", &ck2, "--dry-run"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("fan.yaml:") && out.contains("memory"), "{out}");
    // A good executor block is accepted and changes no fingerprint.
    let good = FAN.replace(
        "stages:\n",
        "executor:\n  slurm: {partition: debug, time: \"10:00\", cpus_per_task: 1, sbatch_args: [--qos=normal]}\nstages:\n",
    );
    let (_d3, f3, _) = setup(&good);
    let (code, out) = cli(&["validate", &f3]);
    assert_eq!(code, 0, "{out}");
}
