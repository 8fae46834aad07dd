//! Seeds as a dimension: `seeds:` / `--seeds` run every stage once per seed
//! under `seed-<n>/`, `--jobs` seeds at a time; seeds differ, a seed reproduces exactly;
//! `report` gives IQM and bootstrap CIs and a band plot; `compare` gives a verdict.
mod common;
use common::cli;
use curriculum::pipeline::lock::Lock;
use std::path::Path;

const FILE: &str = r#"name: seeded
hand: gripper
seeds: [1, 2, 3]
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  one:
    fingers: [claw_left]
    train: {episodes: 6, checkpoint_every: 3, eval: {every: 3, episodes: 2}, until: {success_rate: 0.9, window: 5}}
  two:
    from: one
    train: {episodes: 3}
"#;

fn metrics(ck: &Path, seed: &str, stage: &str) -> String {
    std::fs::read_to_string(ck.join(format!("seeded/{seed}/{stage}/metrics.csv"))).unwrap()
}

#[test]
fn seeds_run_in_their_own_folders_differ_and_reproduce() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("seeded.yaml");
    std::fs::write(&file, FILE).unwrap();
    let (f, ck) = (file.to_str().unwrap(), dir.path().join("ck"));
    let c = ck.to_str().unwrap();
    let (code, out) = cli(&["run", f, "--checkpoints", c, "--jobs", "2"]);
    assert_eq!(code, 3, "the `until` is out of reach on this budget: {out}");
    for s in ["seed-1", "seed-2", "seed-3"] {
        let lock = Lock::load(&ck.join(format!("seeded/{s}/curriculum.lock"))).unwrap();
        assert!(lock.stages.contains_key("one"), "{s}: {out}");
    }
    assert!(out.contains("seed-2/one"), "{out}");
    assert_ne!(metrics(&ck, "seed-1", "one"), metrics(&ck, "seed-2", "one"));
    // `--seeds 2` elsewhere reproduces seed 2 exactly.
    let ck2 = dir.path().join("again");
    let (_, out2) = cli(&[
        "run",
        f,
        "--checkpoints",
        ck2.to_str().unwrap(),
        "--seeds",
        "2",
    ]);
    assert_eq!(
        metrics(&ck, "seed-2", "one"),
        metrics(&ck2, "seed-2", "one"),
        "{out2}"
    );
    // A rerun trains nothing; dry-run lists every seed's stages.
    let (_, out) = cli(&["run", f, "--checkpoints", c, "--keep-going", "--dry-run"]);
    assert!(
        out.contains("seed-3/one") && out.contains("up to date"),
        "{out}"
    );
    assert!(
        out.contains("seed-3/two") && out.contains("would run"),
        "{out}"
    );
    let (code, out) = cli(&["run", f, "--checkpoints", c, "--keep-going", "--jobs", "2"]);
    assert_eq!(code, 0, "{out}");

    // dag and inspect show every seed.
    let (_, dag) = cli(&["dag", f, "--checkpoints", c]);
    assert!(dag.contains("0/3 done, 3 until not met"), "{dag}");
    let (code, ins) = cli(&["inspect", ck.join("seeded").to_str().unwrap()]);
    assert_eq!(code, 0, "{ins}");
    assert!(ins.contains("seed-1") && ins.contains("seed-3"), "{ins}");
    // report: IQM and CIs over the 3 seeds, and a band plot per stage.
    let (code, rep) = cli(&["report", f, "--checkpoints", c]);
    assert_eq!(code, 0, "{rep}");
    assert!(rep.contains("| one | 3/3 |"), "{rep}");
    // `two` has no target: no episodes to target; its greedy success is its closing
    // evaluation's (it has no `eval`).
    assert!(
        rep.contains("| two | 3/3 | no target | - | - | 0.00 [0.00, 0.00] |"),
        "{rep}"
    );
    assert!(rep.contains("IQM") && rep.contains("95% CI"), "{rep}");
    assert!(ck.join("seeded/report/one.svg").exists());
    let (code, js) = cli(&["report", f, "--checkpoints", c, "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&js).unwrap();
    assert_eq!(v[0]["seeds"].as_array().unwrap().len(), 3);
    // Censoring: no seed reached the target, so every seed counts at the budget (6).
    assert_eq!(v[0]["episodes_iqm"]["value"], 6.0, "{js}");

    // compare: a verdict with a CI, and an overlaid plot.
    let a = format!("{f}:one");
    let b = format!("{f}:two");
    let plot = dir.path().join("cmp.svg");
    let (code, cmp) = cli(&[
        "compare",
        &a,
        &b,
        "--checkpoints",
        c,
        "--metric",
        "final",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{cmp}");
    assert!(cmp.contains("of seed pairs (95% CI"), "{cmp}");
    assert!(plot.exists());
    let (code, bad) = cli(&["compare", &a, "nofile", "--checkpoints", c]);
    assert_eq!(code, 2, "{bad}");

    // A lock entry whose stage folder is gone is not a result; one from an earlier
    // version of the file is shown with a note.
    std::fs::remove_dir_all(ck.join("seeded/seed-3/two")).unwrap();
    let (code, rep) = cli(&["report", f, "--checkpoints", c]);
    assert_eq!(code, 0, "{rep}");
    assert!(rep.contains("| two | 2/2 | no target |"), "{rep}");
    assert!(!rep.contains("earlier version"), "{rep}");
    std::fs::write(
        &file,
        FILE.replace("train: {episodes: 3}", "train: {episodes: 4}"),
    )
    .unwrap();
    let (code, rep) = cli(&["report", f, "--checkpoints", c]);
    assert_eq!(code, 0, "{rep}");
    assert!(
        rep.contains("seed-1/two: a result of an earlier version"),
        "{rep}"
    );
}

#[test]
fn bad_seed_lists_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("seeded.yaml");
    for (yaml, want) in [
        (FILE.replace("seeds: [1, 2, 3]", "seeds: [1, 1]"), "twice"),
        (FILE.replace("seeds: [1, 2, 3]", "seeds: []"), "seeds"),
        (
            FILE.replace("seeds: [1, 2, 3]", "seed: 4\nseeds: [1, 2]"),
            "not both",
        ),
    ] {
        std::fs::write(&file, yaml).unwrap();
        let (code, out) = cli(&["validate", file.to_str().unwrap()]);
        assert_eq!(code, 2, "{out}");
        assert!(out.contains(want) && out.contains("seeds"), "{out}");
    }
    std::fs::write(&file, FILE).unwrap();
    for s in ["5-1", "x", "1,1", ""] {
        let (code, out) = cli(&["run", file.to_str().unwrap(), "--seeds", s, "--dry-run"]);
        assert_eq!(code, 2, "--seeds {s}: {out}");
    }
}

/// Stages that finish at the same moment (independent branches, `--jobs 4`) all land in
/// the lock, which stays valid JSON: entries are recorded under one mutex and each write
/// is atomic (temp file + rename).
#[test]
fn the_lock_stays_consistent_when_jobs_finish_together() {
    let mut yaml = String::from(
        "name: many\nhand: gripper\nseed: 5\ndefaults:\n  agent: {hidden: [8], batch: 4, learning_starts: 5, replay: {capacity: 500}}\n  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 10}\nstages:\n",
    );
    for i in 0..6 {
        yaml.push_str(&format!(
            "  b{i}:\n    fingers: [claw_left]\n    train: {{episodes: 2, threads: 1, envs: 1}}\n"
        ));
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("many.yaml");
    std::fs::write(&file, yaml).unwrap();
    let ck = dir.path().join("ck");
    for _ in 0..3 {
        let (code, out) = cli(&[
            "run",
            file.to_str().unwrap(),
            "--checkpoints",
            ck.to_str().unwrap(),
            "--jobs",
            "4",
            "--force",
            "b0",
            "--force",
            "b1",
            "--force",
            "b2",
            "--force",
            "b3",
        ]);
        assert_eq!(code, 0, "{out}");
        let lock = Lock::load(&ck.join("many/curriculum.lock")).unwrap();
        assert_eq!(lock.stages.len(), 6, "every stage is recorded");
        for (name, e) in &lock.stages {
            assert_eq!(
                e.checkpoint_hash.as_deref(),
                Some(
                    curriculum::checkpoint::file_hash(
                        &ck.join(format!("many/{name}/final.safetensors"))
                    )
                    .unwrap()
                    .as_str()
                ),
                "{name}"
            );
        }
    }
}

const BRANCHES: &str = r#"name: branches
hand: gripper
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  root:
    fingers: [claw_left]
    train: {episodes: 2, threads: 1, envs: 1}
  long:
    from: root
    train: {episodes: 400, threads: 1, envs: 1, checkpoint_every: 400}
  short:
    from: root
    train: {episodes: 3, threads: 1, envs: 1}
"#;

#[test]
fn a_seeds_branches_run_side_by_side_and_seeds_share_the_jobs() {
    // `--seeds` with `--jobs 2`: the two branches of one seed run at once. Seen in the
    // lock while the run goes on: `short` done while `long` is still `incomplete` (in
    // order, `long` would either be done or not started when `short` ends).
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("branches.yaml");
    std::fs::write(&file, BRANCHES).unwrap();
    let ck = dir.path().join("ck");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_curriculum"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--checkpoints",
            ck.to_str().unwrap(),
        ])
        .args(["--seeds", "1", "--jobs", "2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let lock_path = ck.join("branches/seed-1/curriculum.lock");
    let mut side_by_side = false;
    let status = loop {
        if let Ok(Some(st)) = child.try_wait() {
            break st;
        }
        if let Ok(l) = Lock::load(&lock_path) {
            let outcome = |s: &str| l.stages.get(s).map(|e| e.outcome.name().to_string());
            if outcome("short").as_deref() == Some("done")
                && outcome("long").as_deref() == Some("incomplete")
            {
                side_by_side = true;
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    assert!(status.success(), "{status}");
    assert!(side_by_side, "`short` never finished while `long` ran");
    // Two seeds on two slots: every stage of both seeds finishes (no seed waits forever
    // for a slot the other holds).
    let (code, out) = cli(&[
        "run",
        file.to_str().unwrap(),
        "--checkpoints",
        ck.to_str().unwrap(),
        "--seeds",
        "1,2",
        "--jobs",
        "2",
    ]);
    assert_eq!(code, 0, "{out}");
    for s in ["seed-1", "seed-2"] {
        let l = Lock::load(&ck.join(format!("branches/{s}/curriculum.lock"))).unwrap();
        for st in ["root", "long", "short"] {
            assert_eq!(l.stages[st].outcome.name(), "done", "{s}/{st}: {out}");
        }
    }
}
