//! A suite of broken curricula: each gives its clear error, exit code 2, and touches no file.
use std::process::Command;

const GOOD: &str = r#"name: tiny
hand: gripper
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 1000}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  one:
    fingers: [claw_left]
    train: {episodes: 2}
  two:
    from: one
    train: {episodes: 2}
"#;

fn check(name: &str, yaml: &str, wants: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(format!("{name}.yaml"));
    std::fs::write(&file, yaml).unwrap();
    let ck = dir.path().join("ck");
    for cmd in ["validate", "run", "dag"] {
        let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
        c.arg(cmd).arg(&file);
        if cmd != "validate" {
            c.arg("--checkpoints").arg(&ck);
        }
        let o = c.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{name} ({cmd}): {err}{}",
            String::from_utf8_lossy(&o.stdout)
        );
        assert!(
            err.contains(&format!("{name}.yaml")),
            "{name}: the file is named: {err}"
        );
        for w in wants {
            assert!(err.contains(w), "{name} ({cmd}): expected `{w}` in:\n{err}");
        }
    }
    assert!(!ck.exists(), "{name}: nothing is written");
}

#[test]
fn the_good_file_validates() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("good.yaml");
    std::fs::write(&file, GOOD).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_curriculum"))
        .arg("validate")
        .arg(&file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn unknown_keys_name_file_line_stage_and_key() {
    check(
        "unknown_key",
        &GOOD.replace(
            "train: {episodes: 2}\n  two:",
            "train: {episodes: 2, epsiodes: 3}\n  two:",
        ),
        &["stage `one`", "epsiodes", ":9:"],
    );
    check(
        "unknown_agent_key",
        &GOOD.replace("batch: 8", "batch: 8, lrate: 0.1"),
        &["lrate", ":4:"],
    );
    check("unknown_top_key", &format!("{GOOD}extra: 1\n"), &["extra"]);
}

#[test]
fn wrong_types_are_located() {
    check(
        "bad_type",
        &GOOD.replace(
            "train: {episodes: 2}\n  two:",
            "train: {episodes: many}\n  two:",
        ),
        &["stage `one`", "episodes", ":9:"],
    );
    check(
        "bad_hidden",
        &GOOD.replace("hidden: [16]", "hidden: sixteen"),
        &["hidden"],
    );
    check(
        "malformed",
        &GOOD.replace("stages:", "stages: [oops"),
        &[":6:"],
    );
}

#[test]
fn graph_errors() {
    check(
        "missing_parent",
        &GOOD.replace("from: one", "from: zero"),
        &["stage `two`", "from", "unknown stage `zero`"],
    );
    let cyc = GOOD.replace(
        "    fingers: [claw_left]\n",
        "    from: two\n    fingers: [claw_left]\n",
    );
    check("cycle", &cyc, &["cycle", "one -> two -> one"]);
    check(
        "bad_after",
        &GOOD.replace("from: one", "from: one\n    after: [nowhere]"),
        &["after", "nowhere"],
    );
}

#[test]
fn unknown_names() {
    check(
        "unknown_hand",
        &GOOD.replace("hand: gripper", "hand: octopus"),
        &["octopus", "hand"],
    );
    check(
        "unknown_finger",
        &GOOD.replace("fingers: [claw_left]", "fingers: [claw_middle]"),
        &["stage `one`", "fingers", "claw_middle"],
    );
    check(
        "unknown_object",
        &GOOD.replace("object: sphere", "object: banana"),
        &["object"],
    );
    check(
        "unknown_reward",
        &GOOD.replace("steps: 20}", "steps: 20, reward: gold}"),
        &["reward"],
    );
}

#[test]
fn finger_changes_the_loader_cannot_resolve() {
    // mpl: ring's graft neighbour is middle, which is neither in the parent nor the stage.
    let y = r#"name: t
hand: mpl
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 1000}}
stages:
  two:
    fingers: [thumb, index]
    train: {episodes: 2}
  ring:
    from: two
    fingers: [thumb, index, ring]
    train: {episodes: 2}
"#;
    check(
        "finger_mismatch",
        y,
        &["stage `ring`", "fingers", "middle", "neighbour"],
    );
    let g = y.replace(
        "  ring:\n    from: two\n    fingers: [thumb, index, ring]\n    train: {episodes: 2}\n",
        "  g:\n    graft: {from: two, add: [pinky]}\n",
    );
    check("graft_mismatch", &g, &["stage `g`", "graft", "ring"]);
    let w = y.replace(
        "  ring:\n    from: two\n    fingers: [thumb, index, ring]\n    train: {episodes: 2}\n",
        "  g:\n    graft: {from: two, add: [middle], widen: {3: 64}}\n",
    );
    check(
        "widen_missing_layer",
        &w,
        &["stage `g`", "widen", "layer 3"],
    );
}

#[test]
fn impossible_values() {
    check(
        "window_zero",
        &GOOD.replace(
            "train: {episodes: 2}\n  two:",
            "train: {episodes: 2, until: {success_rate: 0.9, window: 0}}\n  two:",
        ),
        &["train.until.window", "at least 1"],
    );
    check(
        "rate_above_one",
        &GOOD.replace(
            "train: {episodes: 2}\n  two:",
            "train: {episodes: 2, until: {success_rate: 1.5}}\n  two:",
        ),
        &["success_rate", "1.5"],
    );
    check(
        "empty_range",
        &GOOD.replace("start_height: 0.15", "start_height: [0.2, 0.1]"),
        &["start_height", "empty range"],
    );
    check(
        "alpha_negative",
        &GOOD.replace("capacity: 1000}", "capacity: 1000, alpha: -1}"),
        &["alpha"],
    );
    check(
        "batch_over_capacity",
        &GOOD.replace("capacity: 1000", "capacity: 4"),
        &["batch"],
    );
    check(
        "eps_list_length",
        &GOOD.replace(
            "batch: 8,",
            "batch: 8, epsilon: {per_actuator: [1.0, 0.2, 0.5]},",
        ),
        &["per_actuator"],
    );
    check(
        "graft_with_train",
        &GOOD.replace(
            "    from: one\n    train: {episodes: 2}",
            "    graft: {from: one, add: [claw_right]}\n    train: {episodes: 2}",
        ),
        &["graft"],
    );
}
