//! CLI tests of `graft` and `inspect` on checkpoints made in the test.
use curriculum::checkpoint::{Checkpoint, Metadata};
use curriculum::hand::{Hand, ObsOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_curriculum"))
}

fn make(dir: &Path, hand: &str, fingers: &[&str]) -> PathBuf {
    let h = Hand::by_name(hand).unwrap();
    let fingers: Vec<String> = fingers.iter().map(|s| s.to_string()).collect();
    let layout = h.layout(&fingers, &ObsOptions::default(), 3).unwrap();
    let mut meta = Metadata::new(layout, vec![16, 8], hand, fingers);
    meta.stage = Some("two_finger".into());
    meta.episodes = 10;
    let ck = Checkpoint::random(meta, &["q", "target", "adam.m", "adam.v"], 1);
    let p = dir.join("final.safetensors");
    ck.save(&p, false).unwrap();
    p
}

fn run(cmd: &mut Command) -> (i32, String, String) {
    let o = cmd.output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn graft_adds_the_middle_finger_and_inspect_shows_where_it_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let src = make(dir.path(), "mpl", &["thumb", "index"]);
    let before = std::fs::read(&src).unwrap();
    let (code, out, err) = run(bin()
        .args(["graft", "--from"])
        .arg(&src)
        .args(["--add", "middle_finger"]));
    assert_eq!(code, 0, "{out}{err}");
    let dst = dir.path().join("final+middle.safetensors");
    assert!(dst.exists(), "{out}");
    assert!(
        out.contains("joint:middle_MCP")
            && out.contains("joint:index_MCP")
            && out.contains("15 -> 21 inputs"),
        "{out}"
    );
    assert_eq!(
        std::fs::read(&src).unwrap(),
        before,
        "the input is never touched"
    );
    let ck = Checkpoint::load(&dst).unwrap();
    assert_eq!(ck.meta.layout.n_outputs(), 24);
    assert_eq!(
        ck.meta.parent_hash.as_deref(),
        Some(curriculum::checkpoint::file_hash(&src).unwrap().as_str())
    );

    let (code, out, _) = run(bin().arg("inspect").arg(&dst));
    assert_eq!(code, 0);
    for want in [
        "lineage",
        "add",
        "middle",
        "<- joint:index_MCP (graft #1)",
        "A_middle_MCP:+",
        "q.0.weight",
        "[16, 21]",
        "target and Adam state stored",
    ] {
        assert!(out.contains(want), "inspect lacks `{want}`:\n{out}");
    }
    let (code, out, _) = run(bin().arg("inspect").arg(&dst).arg("--json"));
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["metadata"]["lineage"][0]["finger"], "middle");
    assert_eq!(v["tensors"]["q.0.weight"], serde_json::json!([16, 21]));

    let (code, out, _) = run(bin().arg("inspect").arg(&src).arg("--diff").arg(&dst));
    assert_eq!(code, 0);
    assert!(out.contains("inputs added    joint:middle_MCP"), "{out}");
    assert!(
        out.contains("0.000e0"),
        "shared weights are unchanged by copy-graft: {out}"
    );

    // Widen and split in one go, with an explicit --out.
    let w = dir.path().join("wide.safetensors");
    let (code, out, err) = run(bin()
        .args(["graft", "--from"])
        .arg(&dst)
        .args(["--widen", "0=24", "--init", "split", "--out"])
        .arg(&w));
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(Checkpoint::load(&w).unwrap().meta.hidden, vec![24, 8]);
}

#[test]
fn bad_graft_requests_fail_cleanly_and_change_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let src = make(dir.path(), "mpl", &["thumb", "index"]);
    std::fs::write(dir.path().join("final+middle.safetensors"), b"existing").unwrap();
    std::fs::write(
        dir.path().join("trunc.safetensors"),
        &std::fs::read(&src).unwrap()[..200],
    )
    .unwrap();
    let before = snapshot(dir.path());
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--add".into(), "sixth_finger".into()], "sixth_finger"),
        (vec!["--add".into(), "index".into()], "already"),
        (vec!["--add".into(), "ring".into()], "neighbour"),
        (vec!["--add".into(), "middle".into()], "exists"),
        (
            vec![
                "--add".into(),
                "middle".into(),
                "--init".into(),
                "clone".into(),
            ],
            "init",
        ),
        (vec!["--widen".into(), "zero=5".into()], "LAYER=SIZE"),
        (
            vec![
                "--add".into(),
                "middle".into(),
                "--out".into(),
                src.display().to_string(),
                "--force".into(),
            ],
            "never overwrites",
        ),
    ];
    for (args, want) in cases {
        let (code, out, err) = run(bin().args(["graft", "--from"]).arg(&src).args(&args));
        assert_eq!(code, 2, "{args:?}: {out}{err}");
        assert!(err.contains(want), "{args:?}: expected `{want}` in: {err}");
    }
    let (code, _, err) = run(bin()
        .args(["graft", "--from"])
        .arg(dir.path().join("trunc.safetensors"))
        .args(["--add", "middle"]));
    assert_eq!(code, 2);
    assert!(
        err.contains("trunc.safetensors") && err.contains("truncated"),
        "{err}"
    );
    // A checkpoint of another hand with a finger that hand lacks.
    let other = tempfile::tempdir().unwrap();
    let g = make(other.path(), "gripper", &["claw_left", "claw_right"]);
    let (code, _, err) = run(bin()
        .args(["graft", "--from"])
        .arg(&g)
        .args(["--add", "middle"]));
    assert_eq!(code, 2);
    assert!(err.contains("middle") && err.contains("gripper"), "{err}");
    assert_eq!(snapshot(dir.path()), before, "no file changed");
    let (code, _, err) = run(bin()
        .arg("inspect")
        .arg(dir.path().join("trunc.safetensors")));
    assert_eq!(code, 2, "{err}");
}

#[test]
fn eval_overrides_are_checked_and_shown() {
    let dir = tempfile::tempdir().unwrap();
    let src = make(dir.path(), "mpl", &["thumb", "index"]);
    for (args, want) in [
        (
            vec!["--reward", "touchy"],
            "--reward: unknown reward `touchy`",
        ),
        (vec!["--mode", "both"], "--mode: unknown mode `both`"),
        (vec!["--epsilon", "1.5"], "--epsilon 1.5: must be in [0, 1]"),
        (
            vec!["--object", "sphere:0.03xbig"],
            "--object `sphere:0.03xbig`: a size is metres",
        ),
        (vec!["--object", "sphere:-0.03"], "task.object.size"),
        (vec!["--object", "ellipsoid:0.03"], "task.object"),
    ] {
        let (code, out, err) = run(bin().arg("eval").arg(&src).args(&args));
        assert_eq!(code, 2, "{args:?}: {out}{err}");
        assert!(err.contains(want), "{args:?}: expected `{want}` in: {err}");
    }
    // A random net, two short episodes: the report says how it acted.
    let (code, out, err) = run(bin().arg("eval").arg(&src).args([
        "--episodes",
        "2",
        "--steps",
        "5",
        "--mode",
        "simultaneous",
        "--epsilon",
        "0.05",
        "--reward",
        "all_distal_touch",
        "--json",
    ]));
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["mode"], "simultaneous");
    assert_eq!(v["epsilon"], 0.05);
    assert_eq!(v["task"]["reward"], "all_distal_touch");
    assert_eq!(v["episodes"], 2);
    // A sized object override reaches the task, and the report counts it by its label.
    let (code, out, err) = run(bin().arg("eval").arg(&src).args([
        "--episodes",
        "2",
        "--steps",
        "5",
        "--object",
        "cube,sphere:0.032",
        "--json",
    ]));
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let objects = v["task"]["object"].to_string();
    assert!(objects.contains("0.032"), "{objects}");
    let per = v["per_object"].as_object().unwrap();
    assert!(
        per.keys().all(|k| k == "cube" || k == "sphere[0.032]"),
        "{per:?}"
    );
}
