//! Stages keep their best policy: periodic greedy evaluation recorded in
//! metrics.csv, `best.safetensors`, `until: {greedy_success}`, and children that start
//! from the parent's best unless `from: {stage, checkpoint: final}` says otherwise.
mod common;
use curriculum::checkpoint::{file_hash, Checkpoint};
use curriculum::pipeline::lock::{Lock, Outcome};
use std::path::Path;
use std::process::Command;

const FILE: &str = r#"name: besttest
hand: gripper
seed: 1
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  one:
    fingers: [claw_left]
    train: {episodes: 7, checkpoint_every: 4, eval: {every: 3, episodes: 2}}
  two:
    from: one
    train: {episodes: 2}
  three:
    from: {stage: one, checkpoint: final}
    train: {episodes: 2}
"#;

fn run(file: &Path, ck: &Path) -> (i32, String) {
    common::cli(&[
        "run",
        file.to_str().unwrap(),
        "--checkpoints",
        ck.to_str().unwrap(),
    ])
}

/// Write `yaml` as besttest.yaml in a fresh folder and run it there: (the folder, the
/// file, the checkpoints root, exit code, output).
fn run_fresh(
    yaml: &str,
) -> (
    tempfile::TempDir,
    std::path::PathBuf,
    std::path::PathBuf,
    i32,
    String,
) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("besttest.yaml");
    std::fs::write(&file, yaml).unwrap();
    let ck = dir.path().join("ck");
    let (code, out) = run(&file, &ck);
    (dir, file, ck, code, out)
}

#[test]
fn evaluations_best_checkpoint_and_children_from_best_or_final() {
    let (_dir, file, ck, code, out) = run_fresh(FILE);
    assert_eq!(code, 0, "{out}");
    let one = ck.join("besttest/one");
    // Evaluations after episodes 3 and 6 (every 3) and at the end (7), on the row of the
    // last episode before each.
    let rows = curriculum::metrics::read_csv(&one.join("metrics.csv")).unwrap();
    assert_eq!(rows.len(), 7);
    let evals: Vec<(u64, f64)> = rows
        .iter()
        .filter_map(|r| r.greedy_success.map(|g| (r.metrics.episode, g)))
        .collect();
    let mut at: Vec<u64> = evals.iter().map(|e| e.0).collect();
    at.sort();
    assert_eq!(at.len(), 3, "three evaluations: {evals:?}");
    assert_eq!(*at.last().unwrap(), 6, "the end is evaluated: {evals:?}");
    let best = Checkpoint::load(&one.join("best.safetensors")).unwrap();
    let max = evals.iter().map(|e| e.1).fold(f64::MIN, f64::max);
    assert_eq!(best.meta.greedy_success, Some(max));
    let lock = Lock::load(&ck.join("besttest/curriculum.lock")).unwrap();
    let e1 = &lock.stages["one"];
    assert_eq!(e1.greedy_success, Some(max));
    assert_eq!(
        e1.best_checkpoint_hash.as_deref(),
        Some(file_hash(&one.join("best.safetensors")).unwrap().as_str())
    );
    // `two` started from best, `three` from final; the lock says which and its hash.
    let two = &lock.stages["two"];
    assert_eq!(two.parent_checkpoint.as_deref(), Some("best"));
    assert_eq!(
        two.parent_checkpoint_hash,
        Some(file_hash(&one.join("best.safetensors")).unwrap())
    );
    let three = &lock.stages["three"];
    assert_eq!(three.parent_checkpoint.as_deref(), Some("final"));
    assert_eq!(
        three.parent_checkpoint_hash,
        Some(file_hash(&one.join("final.safetensors")).unwrap())
    );
    // dag shows the choice.
    let o = Command::new(env!("CARGO_BIN_EXE_curriculum"))
        .arg("dag")
        .arg(&file)
        .arg("--checkpoints")
        .arg(&ck)
        .output()
        .unwrap();
    let dag = String::from_utf8_lossy(&o.stdout);
    assert!(dag.contains("from one/best"), "{dag}");
    assert!(dag.contains("from one/final"), "{dag}");
    // The fingerprint covers the choice: switching `three` to best reruns only `three`.
    std::fs::write(&file, FILE.replace("checkpoint: final", "checkpoint: best")).unwrap();
    let (code, out) = run(&file, &ck);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("three                    would run: changed"),
        "{out}"
    );
    assert!(out.contains("two                      up to date"), "{out}");
    let lock = Lock::load(&ck.join("besttest/curriculum.lock")).unwrap();
    assert_eq!(
        lock.stages["three"].parent_checkpoint.as_deref(),
        Some("best")
    );
}

#[test]
fn until_greedy_success_stops_at_the_first_evaluation_that_reaches_it() {
    // A goal below the resting object: every episode succeeds at once, so the first
    // evaluation (after 4 episodes) is 100% and the stage stops there.
    let yaml = FILE
        .replace("goal_height: 0.26", "goal_height: 0.01")
        .replace(
            "train: {episodes: 7, checkpoint_every: 4, eval: {every: 3, episodes: 2}}",
            "train: {episodes: 50, eval: {every: 4, episodes: 3}, until: {greedy_success: 0.9}}",
        );
    let (_dir, _file, ck, code, out) = run_fresh(&yaml);
    assert_eq!(code, 0, "{out}");
    let lock = Lock::load(&ck.join("besttest/curriculum.lock")).unwrap();
    let e = &lock.stages["one"];
    assert_eq!(e.outcome, Outcome::Done);
    assert_eq!(e.episodes, 4, "{out}");
    assert_eq!(e.reached_at, Some(4));
    assert_eq!(e.greedy_success, Some(1.0));
}

#[test]
fn a_stage_without_eval_is_evaluated_greedily_once_when_it_ends() {
    // Every stage has a greedy success at the end, for the lock and `report`.
    // A goal below the resting object: every greedy episode succeeds.
    let yaml = FILE.replace("goal_height: 0.26", "goal_height: 0.01");
    let (_dir, _file, ck, code, out) = run_fresh(&yaml);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("two: greedy evaluation at the end (2 episodes): 100.0%"),
        "{out}"
    );
    let lock = Lock::load(&ck.join("besttest/curriculum.lock")).unwrap();
    let e = &lock.stages["two"];
    assert_eq!((e.greedy_success, e.best_episode), (Some(1.0), Some(2)));
    assert_eq!(e.best_checkpoint_hash, None);
    let two = ck.join("besttest/two");
    assert!(
        !two.join("best.safetensors").exists(),
        "no best network without `eval`"
    );
    let fin = Checkpoint::load(&two.join("final.safetensors")).unwrap();
    assert_eq!(fin.meta.greedy_success, Some(1.0));
}

#[test]
fn bad_best_policy_keys_are_refused() {
    let cases = [
        (
            FILE.replace(
                "eval: {every: 3, episodes: 2}",
                "until: {greedy_success: 0.9}",
            ),
            "train.until.greedy_success",
        ),
        (
            FILE.replace(", eval: {every: 3, episodes: 2}", "")
                .replace("checkpoint: final", "checkpoint: best"),
            "keeps no best checkpoint",
        ),
        (
            FILE.replace("eval: {every: 3, episodes: 2}", "eval: {every: 0}"),
            "train.eval",
        ),
        (
            FILE.replace("eval: {every: 3, episodes: 2}", "until: {window: 10}"),
            "train.until",
        ),
        (
            FILE.replace(
                "eval: {every: 3, episodes: 2}",
                "eval: {every: 3, episodes: 2, placement_radius: .nan}",
            ),
            "train.eval.placement_radius",
        ),
    ];
    for (yaml, want) in cases {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("bad.yaml");
        std::fs::write(&file, &yaml).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_curriculum"))
            .arg("validate")
            .arg(&file)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{want}: {err}");
        assert!(
            err.contains(want) && err.contains("bad.yaml"),
            "{want}: {err}"
        );
    }
}
