//! Reliability of the program's own state: one run per folder even when two start at the
//! same instant, a resume that refuses a `metrics.csv` which disagrees with its
//! checkpoint, damaged sweep state named with its path, and the exit codes of
//! docs/architecture.md's table, each produced by a real run.
mod common;
use common::{cli, run_deadline};
use std::path::Path;
use std::process::{Command, Stdio};

const TINY: &str = r#"name: tiny
hand: gripper
seed: 1
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  one:
    fingers: [claw_left]
    train: {episodes: 60, checkpoint_every: 10, eval: {every: 20, episodes: 2}}
"#;

fn setup(text: &str) -> (tempfile::TempDir, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("tiny.yaml");
    std::fs::write(&file, text).unwrap();
    let ck = dir.path().join("ck");
    (
        dir,
        file.to_str().unwrap().to_string(),
        ck.to_str().unwrap().to_string(),
    )
}

fn rows(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(String::from)
        .collect()
}

#[test]
fn two_runs_started_at_the_same_instant_train_once() {
    for attempt in 0..5 {
        let (_d, f, ck) = setup(TINY);
        let start = || {
            Command::new(env!("CARGO_BIN_EXE_curriculum"))
                .args(["run", &f, "--checkpoints", &ck])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (start(), start());
        let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
        let mut codes = [a.status.code(), b.status.code()];
        codes.sort();
        let out = format!(
            "{}{}{}{}",
            String::from_utf8_lossy(&a.stdout),
            String::from_utf8_lossy(&a.stderr),
            String::from_utf8_lossy(&b.stdout),
            String::from_utf8_lossy(&b.stderr)
        );
        assert_eq!(codes, [Some(0), Some(2)], "attempt {attempt}: {out}");
        assert!(out.contains("another `curriculum run`"), "{out}");
        let metrics = Path::new(&ck).join("tiny/one/metrics.csv");
        let r = rows(&metrics);
        assert_eq!(r.len(), 60, "attempt {attempt}: each episode once");
    }
}

/// A run of TINY stopped by a Ctrl-C at its evaluation after 40 episodes: `latest` at
/// episode 30, metrics.csv with episodes 0-29.
fn interrupted() -> (tempfile::TempDir, String, String, std::path::PathBuf) {
    let (d, f, ck) = setup(TINY);
    let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
    c.args(["run", &f, "--checkpoints", &ck])
        .env("CURRICULUM_FAULT", "interrupt_eval:one:40");
    let (code, out) = run_deadline(c, 300);
    assert_eq!(code, Some(130), "{out}");
    let metrics = Path::new(&ck).join("tiny/one/metrics.csv");
    assert_eq!(rows(&metrics).len(), 30, "{out}");
    (d, f, ck, metrics)
}

#[test]
fn a_resume_refuses_a_metrics_csv_that_disagrees_with_its_checkpoint() {
    let header = |p: &Path| {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_string()
    };
    /// The file's new bytes from its header and rows.
    type Tamper = fn(&str, &[String]) -> Vec<u8>;
    let tamper: [(&str, Tamper, &str); 4] = [
        (
            "rows deleted",
            |h, r| format!("{h}\n{}\n", [&r[..5], &r[16..]].concat().join("\n")).into_bytes(),
            "(the first: episodes 5-15)",
        ),
        (
            "a row duplicated",
            |h, r| {
                let mut v = r.to_vec();
                v.insert(7, r[3].clone());
                format!("{h}\n{}\n", v.join("\n")).into_bytes()
            },
            "appears twice",
        ),
        (
            "a forged row",
            |h, r| {
                let mut v = r.to_vec();
                v[4] = "4,0,not a number".into();
                format!("{h}\n{}\n", v.join("\n")).into_bytes()
            },
            "is not a metrics row",
        ),
        (
            "not UTF-8",
            |h, r| {
                let mut b = format!("{h}\n{}\n", r.join("\n")).into_bytes();
                b.extend_from_slice(b"\xff\xfe\n");
                b
            },
            "UTF-8",
        ),
    ];
    for (what, f, want) in tamper {
        let (_d, file, ck, metrics) = interrupted();
        let (h, r) = (header(&metrics), rows(&metrics));
        std::fs::write(&metrics, f(&h, &r)).unwrap();
        let (code, out) = cli(&["run", &file, "--checkpoints", &ck]);
        assert_eq!(code, 2, "{what}: {out}");
        assert!(
            out.contains("metrics.csv") && out.contains(want),
            "{what}: names the file and what is wrong: {out}"
        );
    }
    // Untouched, the same resume goes through to the end.
    let (_d, file, ck, metrics) = interrupted();
    let (code, out) = cli(&["run", &file, "--checkpoints", &ck]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("resuming from latest.safetensors at episode 30"),
        "{out}"
    );
    let eps: std::collections::BTreeSet<u64> = rows(&metrics)
        .iter()
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(eps, (0..60).collect(), "every episode once");
}

const SWEEP_BASE: &str = r#"name: tinysweep
hand: gripper
seed: 3
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  tuned:
    fingers: [claw_left]
    train: {episodes: 3}
"#;

const SWEEP: &str = "name: s\nbase: base.yaml\nstage: tuned\nmethod: random\ntrials: 2\nseed: 1\n\
objective: final\nspace:\n  agent.lr: {uniform: [0.001, 0.01]}\n";

#[test]
fn damaged_sweep_state_is_named_with_its_path() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("base.yaml"), SWEEP_BASE).unwrap();
    let sweep = dir.path().join("s.yaml");
    std::fs::write(&sweep, SWEEP).unwrap();
    let (s, ck) = (
        sweep.to_str().unwrap().to_string(),
        dir.path().join("ck").to_str().unwrap().to_string(),
    );
    let sdir = dir.path().join("ck/tinysweep/sweeps/s");
    // A folder where trials.csv goes: the sweep fails, names it, and claims no file.
    std::fs::create_dir_all(sdir.join("trials.csv/x")).unwrap();
    let (code, out) = cli(&["sweep", &s, "--checkpoints", &ck]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("trials.csv"), "{out}");
    assert!(!out.contains("files:"), "claims no file: {out}");
    std::fs::remove_dir_all(sdir.join("trials.csv")).unwrap();
    let (code, out) = cli(&["sweep", &s, "--checkpoints", &ck]);
    assert_eq!(code, 0, "{out}");
    let props = sdir.join("proposals.json");
    let good = std::fs::read_to_string(&props).unwrap();
    // Random bytes, a folder, and a value no stage can take.
    std::fs::write(&props, b"\x00\xff\x13garbage").unwrap();
    let (code, out) = cli(&["sweep", &s, "--checkpoints", &ck]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("proposals.json"), "{out}");
    std::fs::remove_file(&props).unwrap();
    std::fs::create_dir_all(&props).unwrap();
    let (code, out) = cli(&["sweep", &s, "--checkpoints", &ck]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("proposals.json"), "{out}");
    std::fs::remove_dir_all(&props).unwrap();
    let v: serde_json::Value = serde_json::from_str(&good).unwrap();
    let mut bad = v.clone();
    bad["trials"][1]["values"][0] = serde_json::json!(-1.0);
    std::fs::write(&props, serde_json::to_string(&bad).unwrap()).unwrap();
    let (code, out) = cli(&["sweep", &s, "--checkpoints", &ck]);
    assert_eq!(code, 2, "{out}");
    let derived_line = out
        .match_indices("base.yaml:")
        .any(|(i, m)| out[i + m.len()..].starts_with(|c: char| c.is_ascii_digit()));
    assert!(
        out.contains("proposals.json") && out.contains("trial-1") && !derived_line,
        "names the proposal, not a line of a derived file: {out}"
    );
}

#[test]
fn exit_codes_follow_the_table() {
    let (d, f, ck) = setup(TINY);
    // 0: done.
    let (code, out) = cli(&["validate", &f]);
    assert_eq!(code, 0, "{out}");
    // 2: bad input (a bad file; a damaged lock; a job of a seed list without its index).
    let bad = d.path().join("bad.yaml");
    std::fs::write(&bad, TINY.replace("episodes: 60", "episodes: many")).unwrap();
    let (code, out) = cli(&["run", bad.to_str().unwrap(), "--checkpoints", &ck]);
    assert_eq!(code, 2, "{out}");
    std::fs::create_dir_all(Path::new(&ck).join("tiny")).unwrap();
    std::fs::write(Path::new(&ck).join("tiny/curriculum.lock"), b"{not json").unwrap();
    let (code, out) = cli(&["run", &f, "--checkpoints", &ck]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("curriculum.lock"), "{out}");
    std::fs::remove_file(Path::new(&ck).join("tiny/curriculum.lock")).unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
    c.args([
        "job",
        &f,
        "--stage",
        "one",
        "--checkpoints",
        &ck,
        "--seeds",
        "1-2",
    ])
    .env_remove("SLURM_ARRAY_TASK_ID")
    .env_remove("CURRICULUM_TASK_INDEX");
    let (code, out) = run_deadline(c, 60);
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("task index"), "{out}");
    // 1: a stage run failed.
    let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
    c.args(["run", &f, "--checkpoints", &ck])
        .env("CURRICULUM_FAULT", "panic:one:3");
    let (code, out) = run_deadline(c, 120);
    assert_eq!(code, Some(1), "{out}");
    // 130: interrupted (a Ctrl-C as the evaluation after 20 episodes starts).
    let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
    c.args(["run", &f, "--checkpoints", &ck])
        .env("CURRICULUM_FAULT", "interrupt_eval:one:20");
    let (code, out) = run_deadline(c, 120);
    assert_eq!(code, Some(130), "{out}");
    // 3: a target not met.
    let unmet = d.path().join("unmet.yaml");
    std::fs::write(
        &unmet,
        TINY.replace(
            "train: {episodes: 60,",
            "train: {episodes: 3, until: {success_rate: 1.0, window: 100},",
        ),
    )
    .unwrap();
    let (code, out) = cli(&["run", unmet.to_str().unwrap(), "--checkpoints", &ck]);
    assert_eq!(code, 3, "{out}");
}
