//! Reliability: crafted checkpoints, hostile names and paths, `--force`, and
//! messages that name the right thing. Every probe exits 2 with a clear message, and no
//! file is destroyed.
mod common;
use curriculum::checkpoint::{Checkpoint, Metadata};
use curriculum::hand::{Hand, ObsOptions};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_curriculum"))
}

fn run(c: Command, secs: u64) -> (Option<i32>, String) {
    common::run_deadline(c, secs)
}

fn gripper_ck(hidden: Vec<usize>) -> Checkpoint {
    let hand = Hand::by_name("gripper").unwrap();
    let fingers = vec!["claw_left".to_string(), "claw_right".to_string()];
    let layout = hand.layout(&fingers, &ObsOptions::default(), 3).unwrap();
    let mut meta = Metadata::new(layout, hidden, "gripper", fingers);
    meta.task = Some(
        serde_json::json!({"object": "sphere", "start_height": 0.15, "goal_height": 0.26, "steps": 20}),
    );
    Checkpoint::random(meta, &["q"], 3)
}

fn write_raw(ck: &Checkpoint, p: &Path) {
    std::fs::write(p, ck.to_bytes().unwrap()).unwrap();
}

fn expect_2(c: Command, wants: &[&str]) -> String {
    let (code, t) = run(c, 60);
    assert_eq!(code, Some(2), "{t}");
    for w in wants {
        assert!(t.contains(w), "expected `{w}` in:\n{t}");
    }
    t
}

#[test]
fn non_finite_weights_are_refused_naming_the_tensor() {
    let dir = tempfile::tempdir().unwrap();
    for bad in [f32::NAN, f32::INFINITY] {
        let mut ck = gripper_ck(vec![8]);
        ck.tensors.get_mut("q.1.weight").unwrap().data[3] = bad;
        let p = dir.path().join("bad.safetensors");
        write_raw(&ck, &p);
        let mut c = bin();
        c.args(["eval", p.to_str().unwrap(), "--episodes", "1"]);
        expect_2(c, &["q.1.weight", "non-finite"]);
        let mut c = bin();
        c.args(["export", p.to_str().unwrap()])
            .arg(dir.path().join("o.safetensors"));
        expect_2(c, &["q.1.weight"]);
        assert!(!dir.path().join("o.safetensors").exists());
        let mut c = bin();
        c.args([
            "graft",
            "--from",
            p.to_str().unwrap(),
            "--add",
            "claw_right",
        ]);
        expect_2(c, &["q.1.weight"]);
    }
}

#[test]
fn crafted_sizes_are_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    // A zero-width hidden layer.
    let mut ck = gripper_ck(vec![8]);
    ck.meta.hidden = vec![0];
    for (k, t) in ck.tensors.iter_mut() {
        if k == "q.0.weight" {
            t.shape = vec![0, t.shape[1]];
            t.data.clear();
        } else if k == "q.0.bias" {
            t.shape = vec![0];
            t.data.clear();
        } else if k == "q.1.weight" {
            t.shape = vec![t.shape[0], 0];
            t.data.clear();
        }
    }
    let p = dir.path().join("zero.safetensors");
    write_raw(&ck, &p);
    let mut c = bin();
    c.args(["inspect", p.to_str().unwrap()]);
    expect_2(c, &["hidden sizes [0]"]);
    // A batch of 1.1e16 in the stored agent config: eval's acting agent keeps no memory.
    let mut ck = gripper_ck(vec![8]);
    ck.meta.agent = Some(serde_json::json!({"batch": 11000000000000000u64, "hidden": [8]}));
    let p = dir.path().join("batch.safetensors");
    ck.save(&p, false).unwrap();
    let mut c = bin();
    c.args(["eval", p.to_str().unwrap(), "--episodes", "1"]);
    let (code, t) = run(c, 60);
    assert_eq!(code, Some(0), "{t}");
    // Widening past any sane width, from the CLI.
    let ok = dir.path().join("ok.safetensors");
    gripper_ck(vec![8]).save(&ok, false).unwrap();
    for w in ["0=1000000000000", "0=18446744073709551615"] {
        let mut c = bin();
        c.args(["graft", "--from", ok.to_str().unwrap(), "--widen", w]);
        expect_2(c, &["too wide"]);
    }
    // A 40 GB file from another tool (sparse here) is refused from its header.
    let big = dir.path().join("foreign.safetensors");
    let f = std::fs::File::create(&big).unwrap();
    if f.set_len(40 << 30).is_ok() {
        let mut c = bin();
        c.args(["inspect", big.to_str().unwrap()]);
        expect_2(c, &["foreign.safetensors"]);
    }
}

#[test]
fn eval_refuses_zero_episodes_out_of_range_heights_and_foreign_hand_names() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ok.safetensors");
    gripper_ck(vec![8]).save(&p, false).unwrap();
    let mut c = bin();
    c.args(["eval", p.to_str().unwrap(), "--episodes", "0"]);
    expect_2(c, &["--episodes"]);
    let mut c = bin();
    c.args(["eval", p.to_str().unwrap(), "--start-height=1e30"]);
    expect_2(c, &["start_height"]);
    let mut c = bin();
    c.args(["eval", p.to_str().unwrap(), "--start-height=0.6"]);
    expect_2(c, &["arm's height range"]);
    let mut ck = gripper_ck(vec![8]);
    ck.meta.hand = "../../..".into();
    let q = dir.path().join("hand.safetensors");
    ck.save(&q, false).unwrap();
    let mut c = bin();
    c.args(["eval", q.to_str().unwrap(), "--episodes", "1"]);
    expect_2(c, &["unknown hand", "plain name"]);
}

#[test]
fn force_never_replaces_devices_or_the_input() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.safetensors");
    let mut ck = gripper_ck(vec![8]);
    ck = Checkpoint {
        tensors: {
            let mut t = ck.tensors.clone();
            for (k, v) in ck.tensors.iter() {
                t.insert(k.replacen("q.", "target.", 1), v.clone());
            }
            t
        },
        meta: ck.meta,
    };
    ck.save(&p, false).unwrap();
    let before = std::fs::read(&p).unwrap();
    let mut c = bin();
    c.args([
        "graft",
        "--from",
        p.to_str().unwrap(),
        "--add",
        "claw_right",
    ]);
    c.args(["--out", "/dev/null", "--force"]);
    // claw_right is already there: graft fails before writing; widen instead.
    let _ = run(c, 60);
    let mut c = bin();
    c.args(["graft", "--from", p.to_str().unwrap(), "--widen", "0=16"]);
    c.args(["--out", "/dev/null", "--force"]);
    expect_2(c, &["not a regular file"]);
    let mut c = bin();
    c.args(["export", p.to_str().unwrap(), "/dev/null", "--force"]);
    expect_2(c, &["not a regular file"]);
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    let folder = dir.path().join("folder.safetensors");
    std::fs::create_dir(&folder).unwrap();
    let mut c = bin();
    c.args([
        "export",
        p.to_str().unwrap(),
        folder.to_str().unwrap(),
        "--force",
    ]);
    expect_2(c, &["not a regular file"]);
    assert!(folder.is_dir());
    let mut c = bin();
    c.args([
        "export",
        p.to_str().unwrap(),
        p.to_str().unwrap(),
        "--force",
    ]);
    expect_2(c, &["never overwrites its input"]);
    assert_eq!(std::fs::read(&p).unwrap(), before, "the input is untouched");
}

const TINY: &str = r#"name: tiny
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

fn validate(name: &str, text: &[u8]) -> (Option<i32>, String) {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join(format!("{name}.yaml"));
    std::fs::write(&f, text).unwrap();
    let mut c = bin();
    c.arg("validate").arg(&f);
    run(c, 30)
}

#[test]
fn stage_names_are_plain_and_not_reserved() {
    let long = "a".repeat(300);
    for (label, name) in [
        ("empty", "\"\""),
        ("lock", "curriculum.lock"),
        ("nul", "\"a\\0b\""),
        ("long", long.as_str()),
        ("seed", "seed-3"),
        ("space", "\"two words\""),
    ] {
        let yaml = TINY.replace("  two:\n", &format!("  {name}:\n"));
        let (code, t) = validate(label, yaml.as_bytes());
        assert_eq!(code, Some(2), "{label}: {t}");
        assert!(
            t.contains(&format!("{label}.yaml:")),
            "{label}: a line: {t}"
        );
        assert!(t.contains("stage"), "{label}: {t}");
    }
}

#[test]
fn hand_and_preshape_and_nesting_errors_are_located() {
    let (code, t) = validate(
        "hand",
        TINY.replace("hand: gripper", "hand: robot").as_bytes(),
    );
    assert_eq!(code, Some(2), "{t}");
    assert!(t.contains("hand.yaml:2:") && t.contains("robot"), "{t}");
    let yaml = TINY.replace("steps: 20}", "steps: 20, preshape: {elbow: 0.3}}");
    let (code, t) = validate("preshape", yaml.as_bytes());
    assert_eq!(code, Some(2), "{t}");
    assert!(
        t.contains("task.preshape.elbow") && t.contains("no joint"),
        "{t}"
    );
    // Binary junk: not UTF-8, located.
    let mut junk = TINY.as_bytes().to_vec();
    junk.extend_from_slice(b"\n\xff\xfe\x00junk");
    let (code, t) = validate("junk", &junk);
    assert_eq!(code, Some(2), "{t}");
    assert!(t.contains("junk.yaml:14") && t.contains("UTF-8"), "{t}");
    // 1 MB of nesting is refused at once, not scanned for minutes.
    let deep = format!("name: {}\n", "[".repeat(500_000));
    let t0 = Instant::now();
    let (code, t) = validate("deep", deep.as_bytes());
    assert_eq!(code, Some(2), "{t}");
    assert!(t.contains("nested"), "{t}");
    assert!(t0.elapsed() < Duration::from_secs(20));
    let big = format!("{TINY}#{}\n", "x".repeat(2 << 20));
    let (code, t) = validate("big", big.as_bytes());
    assert_eq!(code, Some(2), "{t}");
    assert!(t.contains("too large"), "{t}");
}

#[test]
fn dependency_and_graft_errors_blame_the_right_key() {
    let yaml = TINY.replace(
        "    from: one\n",
        "    after: [two]\n    fingers: [claw_left]\n",
    );
    let (code, t) = validate("after", yaml.as_bytes());
    assert_eq!(code, Some(2), "{t}");
    assert!(t.contains("key `after`"), "{t}");
    // A cycle closed by an `after:` edge is blamed on `after`.
    let yaml = TINY.replace(
        "    fingers: [claw_left]\n    train: {episodes: 2}\n  two:",
        "    fingers: [claw_left]\n    after: [two]\n    train: {episodes: 2}\n  two:",
    );
    let (code, t) = validate("after_cycle", yaml.as_bytes());
    assert_eq!(code, Some(2), "{t}");
    assert!(t.contains("cycle") && t.contains("key `after`"), "{t}");
    let yaml = TINY.replace(
        "    from: one\n    train: {episodes: 2}\n",
        "    graft: {from: one, remove: [claw_right]}\n",
    );
    let (code, t) = validate("remove", yaml.as_bytes());
    assert_eq!(code, Some(2), "{t}");
    assert!(t.contains("graft.remove"), "{t}");
}

#[test]
fn run_cleans_stale_temp_files_and_survives_bad_lock_and_pid_files() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("tiny.yaml");
    std::fs::write(&f, TINY).unwrap();
    let ck = dir.path().join("ck");
    let stage = ck.join("tiny/one");
    std::fs::create_dir_all(&stage).unwrap();
    let stale = stage.join(".latest.safetensors.tmp-999999999");
    std::fs::write(&stale, b"partial").unwrap();
    // A .run.pid naming a live but unrelated process (PID 1, another start time).
    std::fs::write(ck.join("tiny/.run.pid"), "1 1\n").unwrap();
    let mut c = bin();
    c.arg("run").arg(&f).arg("--checkpoints").arg(&ck);
    let (code, t) = run(c, 120);
    assert_eq!(code, Some(0), "{t}");
    assert!(!stale.exists(), "the dead PID's temp file is removed");
    // A lock file that is not UTF-8 names its path.
    std::fs::write(ck.join("tiny/curriculum.lock"), b"\xff\xfe").unwrap();
    let mut c = bin();
    c.arg("run").arg(&f).arg("--checkpoints").arg(&ck);
    let (code, t) = run(c, 60);
    assert_ne!(code, Some(0));
    assert!(t.contains("curriculum.lock"), "{t}");
    // --checkpoints naming a file.
    let file: PathBuf = dir.path().join("plain");
    std::fs::write(&file, b"x").unwrap();
    let mut c = bin();
    c.arg("run").arg(&f).arg("--checkpoints").arg(&file);
    expect_2(c, &["plain"]);
}

#[test]
fn a_missing_weight_is_blamed_on_itself() {
    let dir = tempfile::tempdir().unwrap();
    let mut ck = gripper_ck(vec![8]);
    let b = ck.tensors["q.0.bias"].clone();
    ck.tensors.insert("target.0.bias".into(), b);
    let p = dir.path().join("m.safetensors");
    write_raw(&ck, &p);
    let mut c = bin();
    c.args(["inspect", p.to_str().unwrap()]);
    let t = expect_2(c, &["target.0.weight", "missing"]);
    assert!(!t.contains("`target.0.bias` is missing"), "{t}");
}

#[test]
fn eval_names_what_does_not_fit_when_the_task_changes_the_layout() {
    let dir = tempfile::tempdir().unwrap();
    let mut ck = gripper_ck(vec![8]);
    // The stored task asks for 2 ops per actuator; the network has 3.
    ck.meta.task = Some(
        serde_json::json!({"object": "sphere", "start_height": 0.15, "goal_height": 0.26, "steps": 20, "ops": 2}),
    );
    let p = dir.path().join("ops.safetensors");
    ck.save(&p, false).unwrap();
    let mut c = bin();
    c.args(["eval", p.to_str().unwrap(), "--episodes", "1"]);
    let t = expect_2(
        c,
        &[
            "does not fit",
            "ops per actuator: checkpoint has 3, needed 2",
        ],
    );
    assert!(!t.contains("ops or touch_only changed"), "{t}");
}

/// A full disk: on a small tmpfs filled to different levels, runs fail part way through
/// writing (exit 1 or 2, never a panic), and every file left under its final name is
/// whole: curve.svg ends its SVG, stage.yaml and the lock parse, checkpoints load.
/// Needs root to mount a tmpfs; skipped with a message elsewhere.
#[test]
fn a_full_disk_never_leaves_a_half_written_file() {
    let base = tempfile::tempdir().unwrap();
    let mnt = base.path().join("small");
    std::fs::create_dir(&mnt).unwrap();
    let ok = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=4m", "tmpfs"])
        .arg(&mnt)
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("SKIPPED: cannot mount a tmpfs here (needs root)");
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _guard = Unmount(mnt.clone());
    let file = base.path().join("tiny.yaml");
    std::fs::write(
        &file,
        TINY.replace(
            "episodes: 2}",
            "episodes: 3, eval: {every: 1, episodes: 1}}",
        ),
    )
    .unwrap();
    let mut failures = 0;
    for headroom_kb in (0..400).step_by(25) {
        let _ = std::fs::remove_dir_all(mnt.join("ck"));
        let _ = std::fs::remove_file(mnt.join("filler"));
        let free = {
            let out = Command::new("df")
                .args(["-B1", "--output=avail"])
                .arg(&mnt)
                .output()
                .unwrap();
            String::from_utf8_lossy(&out.stdout)
                .lines()
                .nth(1)
                .unwrap()
                .trim()
                .parse::<u64>()
                .unwrap()
        };
        let fill = free.saturating_sub(headroom_kb * 1024);
        std::fs::write(mnt.join("filler"), vec![0u8; fill as usize]).ok();
        let mut c = bin();
        c.arg("run")
            .arg(&file)
            .arg("--checkpoints")
            .arg(mnt.join("ck"));
        let (code, t) = run(c, 60);
        assert!(matches!(code, Some(0) | Some(1) | Some(2) | Some(3)), "{t}");
        assert!(!t.contains("panicked"), "{t}");
        failures += (code != Some(0)) as usize;
        for entry in walk(&mnt.join("ck")) {
            let name = entry.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue; // temp files (removed on the next run when their PID is dead)
            }
            let bytes = std::fs::read(&entry).unwrap();
            if name.ends_with(".svg") {
                assert!(
                    String::from_utf8_lossy(&bytes)
                        .trim_end()
                        .ends_with("</svg>"),
                    "{name} half written"
                );
            } else if name == "curriculum.lock" {
                serde_json::from_slice::<serde_json::Value>(&bytes)
                    .unwrap_or_else(|e| panic!("lock: {e}"));
            } else if name == "stage.yaml" {
                serde_yaml::from_slice::<serde_yaml::Value>(&bytes)
                    .unwrap_or_else(|e| panic!("stage.yaml: {e}"));
            } else if name.ends_with(".safetensors") {
                Checkpoint::load(&entry).unwrap_or_else(|e| panic!("{name}: {e}"));
            }
        }
    }
    assert!(failures > 0, "some fill level must make the run fail");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}
