//! End to end on a tiny curriculum: two short train stages, a graft, a train stage after
//! it, and a stage whose loader grafts. Then: a second run trains nothing; editing one
//! stage reruns exactly it and its descendants. And an interrupted run resumes.
mod common;
use curriculum::checkpoint::Checkpoint;
use curriculum::pipeline::lock::{Lock, Outcome};
use std::path::{Path, PathBuf};
use std::process::Command;

const TINY: &str = r#"name: tiny
hand: gripper
seed: 3
defaults:
  agent: {hidden: [32, 32], batch: 16, learning_starts: 50, replay: {capacity: 5000}, target_update: 50,
          epsilon: {over_episodes: 10}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 25}
stages:
  one_claw:
    fingers: [claw_left]
    train: {episodes: 6, checkpoint_every: 3}
  random_height:
    from: one_claw
    task: {start_height: [0.14, 0.16]}
    agent: {epsilon: {start: 0.3}}
    train: {episodes: 4}
  add_right:
    graft: {from: random_height, add: [claw_right], init: zero}
  two_claws:
    from: add_right
    fingers: [claw_left, claw_right]
    train: {episodes: 4}
  loader_grafts:
    from: one_claw
    fingers: [claw_left, claw_right]
    train: {episodes: 3}
"#;

fn run(file: &Path, ck: &Path, extra: &[&str]) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_curriculum"))
        .arg("run")
        .arg(file)
        .arg("--checkpoints")
        .arg(ck)
        .args(extra)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code().unwrap_or(-1), text)
}

/// A temporary folder holding TINY as `tiny.yaml`, and the checkpoint folder to use
/// (not created). Keep the folder alive for the test.
fn tiny_dir() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("tiny.yaml");
    std::fs::write(&file, TINY).unwrap();
    let ck = dir.path().join("ck");
    (dir, file, ck)
}

fn lock(ck: &Path) -> Lock {
    Lock::load(&ck.join("tiny/curriculum.lock")).unwrap()
}

#[test]
fn tiny_curriculum_end_to_end() {
    let (_dir, file, ck) = tiny_dir();
    let (code, out) = run(&file, &ck, &["--dry-run"]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("would run: new"), "{out}");
    assert!(
        !ck.join("tiny/curriculum.lock").exists(),
        "a dry run writes nothing"
    );

    // Independent branches (random_height..., loader_grafts) may run at once.
    let (code, out) = run(&file, &ck, &["--jobs", "2"]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("the loader grafted"), "{out}");
    let l = lock(&ck);
    assert_eq!(l.stages.len(), 5);
    for (name, e) in &l.stages {
        assert_eq!(e.outcome, Outcome::Done, "{name}");
        let d = ck.join("tiny").join(name);
        let fin = Checkpoint::load(&d.join("final.safetensors")).unwrap();
        assert_eq!(
            Some(curriculum::checkpoint::file_hash(&d.join("final.safetensors")).unwrap()),
            e.checkpoint_hash
        );
        assert!(d.join("stage.yaml").exists());
        if name != "add_right" {
            let rows = curriculum::metrics::read_csv(&d.join("metrics.csv")).unwrap();
            assert_eq!(
                rows.len() as u64,
                e.episodes,
                "{name}: one metrics row per episode"
            );
            assert!(d.join("curve.svg").exists(), "{name}");
            assert!(std::fs::read_to_string(d.join("curve.svg"))
                .unwrap()
                .contains("<svg"));
            assert_eq!(fin.meta.episodes, e.episodes);
        }
    }
    let two = Checkpoint::load(&ck.join("tiny/two_claws/final.safetensors")).unwrap();
    assert_eq!(two.meta.layout.n_inputs(), 11);
    assert_eq!(two.meta.lineage.len(), 1);
    assert_eq!(two.meta.lineage[0].init.as_deref(), Some("zero"));
    let lg = Checkpoint::load(&ck.join("tiny/loader_grafts/final.safetensors")).unwrap();
    assert_eq!(
        lg.meta.lineage[0].by.as_deref(),
        Some("loader loader_grafts")
    );
    assert_eq!(lg.meta.lineage[0].init.as_deref(), Some("copy"));

    // Second run: nothing to do.
    let before = lock(&ck);
    let (code, out) = run(&file, &ck, &[]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("every stage is up to date"), "{out}");
    assert_eq!(lock(&ck), before);

    // Edit one stage: exactly it and its descendants rerun.
    std::fs::write(
        &file,
        TINY.replace(
            "train: {episodes: 4}\n  add_right",
            "train: {episodes: 5}\n  add_right",
        ),
    )
    .unwrap();
    let (code, out) = run(&file, &ck, &["--dry-run"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("random_height") && out.contains("would run: changed"),
        "{out}"
    );
    assert!(
        out.contains("would run: parent `random_height` will rerun"),
        "{out}"
    );
    let (code, out) = run(&file, &ck, &[]);
    assert_eq!(code, 0, "{out}");
    let after = lock(&ck);
    for s in ["one_claw", "loader_grafts"] {
        assert_eq!(after.stages[s], before.stages[s], "{s} must not rerun");
    }
    for s in ["random_height", "add_right", "two_claws"] {
        assert_ne!(
            after.stages[s].fingerprint, before.stages[s].fingerprint,
            "{s} must rerun"
        );
        assert_ne!(
            after.stages[s].checkpoint_hash, before.stages[s].checkpoint_hash,
            "{s} wrote a new checkpoint"
        );
    }
    assert_eq!(after.stages["random_height"].episodes, 5);

    // inspect DIR reads like a table.
    let o = Command::new(env!("CARGO_BIN_EXE_curriculum"))
        .arg("inspect")
        .arg(ck.join("tiny"))
        .output()
        .unwrap();
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    for s in [
        "one_claw",
        "two_claws",
        "final ok",
        "add_right",
        "random_height",
    ] {
        assert!(t.contains(s), "{t}");
    }
    // dag shows the loader's graft.
    let o = Command::new(env!("CARGO_BIN_EXE_curriculum"))
        .arg("dag")
        .arg(&file)
        .arg("--checkpoints")
        .arg(&ck)
        .output()
        .unwrap();
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(
        t.contains("loader grafts +claw_right") && t.contains("up to date"),
        "{t}"
    );
    // eval on a final checkpoint.
    let o = Command::new(env!("CARGO_BIN_EXE_curriculum"))
        .args(["eval", "--episodes", "4"])
        .arg(ck.join("tiny/two_claws/final.safetensors"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("greedy success"));
}

#[test]
fn interrupted_run_resumes_with_continuous_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("long.yaml");
    let yaml = r#"name: tiny
hand: gripper
defaults:
  agent: {hidden: [32], batch: 16, learning_starts: 50, replay: {capacity: 5000}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 40}
stages:
  long:
    fingers: [claw_left, claw_right]
    train: {episodes: 400, checkpoint_every: 5}
"#;
    std::fs::write(&file, yaml).unwrap();
    let ck = dir.path().join("ck");
    let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
    c.arg("run").arg(&file).arg("--checkpoints").arg(&ck);
    // SIGINT, as Ctrl-C would send, once the first checkpoint is written.
    let latest = ck.join("tiny/long/latest.safetensors");
    let (code, text) = common::interrupt_once_written(c, &latest);
    assert_eq!(code, Some(130), "{text}");
    assert!(text.contains("resume") || text.contains("Resume"), "{text}");
    let l = Lock::load(&ck.join("tiny/curriculum.lock")).unwrap();
    let e = &l.stages["long"];
    assert_eq!(e.outcome, Outcome::Incomplete);
    let stopped_at = e.episodes;
    assert!(
        stopped_at > 0 && stopped_at < 400,
        "stopped at {stopped_at}"
    );
    let ckpt = Checkpoint::load(&latest).unwrap();
    assert_eq!(ckpt.meta.episodes, stopped_at);
    assert!(
        ckpt.has("adam.m") && ckpt.meta.resume.is_some(),
        "latest holds the full resume state"
    );

    let (code, text) = run(&file, &ck, &[]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains(&format!(
            "resuming from latest.safetensors at episode {stopped_at}"
        )),
        "{text}"
    );
    let rows = curriculum::metrics::read_csv(&ck.join("tiny/long/metrics.csv")).unwrap();
    let eps: Vec<u64> = rows.iter().map(|r| r.metrics.episode).collect();
    let mut sorted = eps.clone();
    sorted.sort();
    assert_eq!(
        sorted,
        (0..400).collect::<Vec<u64>>(),
        "every episode exactly once"
    );
    let l = Lock::load(&ck.join("tiny/curriculum.lock")).unwrap();
    assert_eq!(l.stages["long"].outcome, Outcome::Done);
    assert_eq!(
        Checkpoint::load(&ck.join("tiny/long/final.safetensors"))
            .unwrap()
            .meta
            .episodes,
        400
    );
}

#[test]
fn a_second_concurrent_run_of_the_same_curriculum_is_refused() {
    let (_dir, file, ck) = tiny_dir();
    std::fs::create_dir_all(ck.join("tiny")).unwrap();
    // Another process holds the folder's lock (flock(1) takes the same flock(2) lock a
    // run takes).
    let guard = ck.join("tiny/.run.pid");
    std::fs::write(&guard, "4242\n").unwrap();
    let mut holder = std::process::Command::new("flock")
        .arg("--no-fork")
        .arg(&guard)
        .args(["sleep", "120"])
        .spawn()
        .expect("flock(1) from util-linux");
    let held = || {
        !std::process::Command::new("flock")
            .args(["-n", "-s"])
            .arg(&guard)
            .arg("true")
            .status()
            .unwrap()
            .success()
    };
    let t0 = std::time::Instant::now();
    while !held() {
        assert!(t0.elapsed().as_secs() < 30, "flock never took the lock");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let (code, out) = run(&file, &ck, &["--only", "one_claw"]);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("another `curriculum run`") && out.contains("4242"),
        "{out}"
    );
    assert!(!ck.join("tiny/one_claw").exists(), "nothing trained");
    holder.kill().unwrap();
    holder.wait().unwrap();
    // A pid file that names a live process but holds no lock (left by a killed run, or
    // forged) keeps no run out.
    std::fs::write(&guard, format!("{}\n", std::process::id())).unwrap();
    let (code, out) = run(&file, &ck, &["--only", "one_claw"]);
    assert_eq!(code, 0, "{out}");
    assert!(!guard.exists(), "the lock is released at the end");
}

#[test]
fn only_is_repeatable_and_runs_a_selected_chain_in_order() {
    let (_dir, file, ck) = tiny_dir();
    // The first two stages, the second after the first, and nothing else.
    let (code, out) = run(
        &file,
        &ck,
        &["--only", "one_claw", "--only", "random_height"],
    );
    assert_eq!(code, 0, "{out}");
    assert!(ck.join("tiny/one_claw/final.safetensors").exists(), "{out}");
    assert!(
        ck.join("tiny/random_height/final.safetensors").exists(),
        "{out}"
    );
    assert!(!ck.join("tiny/add_right").exists(), "not selected: {out}");
    assert!(
        !ck.join("tiny/loader_grafts").exists(),
        "not selected: {out}"
    );
    // Selecting a stage whose unselected parent is out of date is a clear error.
    let (code, out) = run(&file, &ck, &["--only", "two_claws", "--only", "one_claw"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("add_right"), "{out}");
    // Now the graft and the stage after it, together.
    let (code, out) = run(&file, &ck, &["--only", "add_right", "--only", "two_claws"]);
    assert_eq!(code, 0, "{out}");
    assert!(
        ck.join("tiny/two_claws/final.safetensors").exists(),
        "{out}"
    );
}
