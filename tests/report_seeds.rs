//! `report` and `compare` over seeds, when the seeds are not what they seem: a seed
//! whose metrics.csv is damaged or edited is named with its file and left out of the
//! curve (its lock results still count), in the table, the JSON and the plot's title;
//! seed folders are found without `--seeds`; `compare` refuses a stage that never ran
//! and `--metric episodes` on a stage with no `until`, as `report` and `sweep` do.
mod common;
use common::cli;
use std::path::Path;

const FILE: &str = r#"name: probe
hand: gripper
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 500},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  one:
    fingers: [claw_left]
    train: {episodes: 8}
  other:
    fingers: [claw_left]
    train: {episodes: 8, until: {success_rate: 0.9, window: 5}}
"#;

/// The probe curriculum run with `--seeds 1-3` (so the file itself names no seeds).
fn seeded_run() -> (tempfile::TempDir, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("probe.yaml");
    std::fs::write(&file, FILE).unwrap();
    let (f, c) = (
        file.to_str().unwrap().to_string(),
        dir.path().join("ck").to_str().unwrap().to_string(),
    );
    let (code, out) = cli(&["run", &f, "--checkpoints", &c, "--seeds", "1-3"]);
    assert!(code == 0 || code == 3, "{out}");
    (dir, f, c)
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn seed_folders_are_found_without_seeds_and_a_plain_run_says_which_flag_shows_them() {
    let (_dir, f, c) = seeded_run();
    let (code, rep) = cli(&["report", &f, "--checkpoints", &c]);
    assert_eq!(code, 0, "{rep}");
    assert!(rep.contains("| one | 3/3 |"), "{rep}");
    assert!(
        rep.contains("no --seeds given: reporting the seed folders found in")
            && rep.contains("(seeds 1,2,3)"),
        "{rep}"
    );
    let (code, js) = cli(&["report", &f, "--checkpoints", &c, "--json"]);
    assert_eq!(code, 0, "{js}");
    let v = json(&js);
    let seeds: Vec<u64> = v[0]["seeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, vec![1, 2, 3]);
    // compare finds them the same way.
    let a = format!("{f}:one");
    let (code, cmp) = cli(&[
        "compare",
        &a,
        &a,
        "--metric",
        "final",
        "--checkpoints",
        &c,
        "--json",
    ]);
    assert_eq!(code, 0, "{cmp}");
    assert_eq!(json(&cmp)["a_values"].as_array().unwrap().len(), 3);
    // With a run without seeds there too, that run is reported, and the note says
    // which seed folders are there and which flag reports them.
    let (code, out) = cli(&["run", &f, "--checkpoints", &c]);
    assert!(code == 0 || code == 3, "{out}");
    let (code, rep) = cli(&["report", &f, "--checkpoints", &c]);
    assert_eq!(code, 0, "{rep}");
    assert!(rep.contains("| one | 1/1 |"), "{rep}");
    assert!(rep.contains("pass --seeds 1,2,3"), "{rep}");
    let (code, rep) = cli(&["report", &f, "--checkpoints", &c, "--seeds", "1,2,3"]);
    assert_eq!(code, 0, "{rep}");
    assert!(
        rep.contains("| one | 3/3 |") && !rep.contains("note:"),
        "{rep}"
    );
}

#[test]
fn a_broken_seed_is_named_and_left_out_of_the_curve_everywhere() {
    let (dir, f, c) = seeded_run();
    let metrics = Path::new(&c).join("probe/seed-2/one/metrics.csv");
    let good = std::fs::read(&metrics).unwrap();
    let m = metrics.to_str().unwrap();
    let a = format!("{f}:one");
    let plot = dir.path().join("cmp.svg");
    let svg = Path::new(&c).join("probe/report/one.svg");
    let rows = || String::from_utf8(good.clone()).unwrap();
    for (how, damaged, why) in [
        (
            "random bytes",
            vec![0xffu8, 0x00, 0x13, 0x37, 0xfe, 0x80],
            "not UTF-8",
        ),
        (
            "rows deleted",
            rows()
                .lines()
                .enumerate()
                .filter(|(i, _)| !(3..=5).contains(i))
                .map(|(_, l)| format!("{l}\n"))
                .collect::<String>()
                .into_bytes(),
            "3 of the 8 episodes the run recorded have no row (the first: episodes 2-4)",
        ),
        (
            "a row twice",
            format!("{}{}\n", rows(), rows().lines().nth(4).unwrap()).into_bytes(),
            "episode 3 appears twice",
        ),
        (
            "a forged row",
            format!(
                "{}{}\n",
                rows(),
                rows().lines().nth(1).unwrap().replacen('0', "40", 1)
            )
            .into_bytes(),
            "episode 40 is past the 8 episodes the run recorded",
        ),
        ("gone", Vec::new(), "cannot read it"),
    ] {
        if how == "gone" {
            std::fs::remove_file(&metrics).unwrap();
        } else {
            std::fs::write(&metrics, &damaged).unwrap();
        }
        // The table: a note naming the seed, the file and what is wrong.
        let (code, rep) = cli(&["report", &f, "--checkpoints", &c]);
        assert_eq!(code, 0, "{how}: {rep}");
        assert!(
            rep.contains(&format!("note: one: seed 2: curve left out ({m}: ")) && rep.contains(why),
            "{how}: {rep}"
        );
        assert!(
            rep.contains("| one | 3/3 |"),
            "{how}: the lock results count: {rep}"
        );
        assert!(rep.contains("curve excluded"), "{how}: {rep}");
        let title = std::fs::read_to_string(&svg).unwrap();
        assert!(title.contains("seed 2 excluded"), "{how}: the plot's title");
        assert!(
            title.contains("one (2 of 3 seeds)"),
            "{how}: the plot's legend"
        );
        // The JSON.
        let (code, js) = cli(&["report", &f, "--checkpoints", &c, "--json"]);
        assert_eq!(code, 0, "{how}: {js}");
        let v = json(&js);
        let s = &v[0]["seeds"];
        assert_eq!(s.as_array().unwrap().len(), 3, "{how}");
        assert!(s[0]["curve_excluded"].is_null() && s[2]["curve_excluded"].is_null());
        let ex = s[1]["curve_excluded"].as_str().unwrap();
        assert!(ex.contains(m) && ex.contains(why), "{how}: {ex}");
        // compare: a note, and the plot's title.
        let _ = std::fs::remove_file(&plot);
        let (code, cmp) = cli(&[
            "compare",
            &a,
            &a,
            "--metric",
            "final",
            "--checkpoints",
            &c,
            "--plot",
            plot.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{how}: {cmp}");
        assert!(
            cmp.contains("seed 2: curve left out") && cmp.contains(why),
            "{how}: {cmp}"
        );
        let t = std::fs::read_to_string(&plot).unwrap();
        assert!(
            t.contains("excluded: probe:one seed 2"),
            "{how}: the compare plot's title"
        );
    }
    // Restored, nothing is excluded.
    std::fs::write(&metrics, &good).unwrap();
    let (_, rep) = cli(&["report", &f, "--checkpoints", &c]);
    assert!(
        !rep.contains("curve left out") && !rep.contains("curve excluded"),
        "{rep}"
    );
    assert!(!std::fs::read_to_string(&svg).unwrap().contains("excluded"));
}

#[test]
fn compare_refuses_a_stage_that_never_ran_and_episodes_without_until() {
    let (dir, f, c) = seeded_run();
    let (one, other) = (format!("{f}:one"), format!("{f}:other"));
    // `one` has no `until`: its "episodes" are its budget.
    let (code, t) = cli(&["compare", &one, &other, "--checkpoints", &c]);
    assert_eq!(code, 2, "{t}");
    assert!(t.contains("probe:one has no `until`"), "{t}");
    let (code, t) = cli(&[
        "compare",
        &other,
        &one,
        "--checkpoints",
        &c,
        "--metric",
        "episodes",
    ]);
    assert_eq!(code, 2, "{t}");
    // `other` has one, and compares with itself on episodes.
    let (code, t) = cli(&["compare", &other, &other, "--checkpoints", &c]);
    assert_eq!(code, 0, "{t}");
    // A curriculum that never ran: exit 2, as `report` gives.
    let empty = dir.path().join("empty");
    let e = empty.to_str().unwrap();
    let (code, t) = cli(&[
        "compare",
        &one,
        &other,
        "--checkpoints",
        e,
        "--metric",
        "final",
    ]);
    assert_eq!(code, 2, "{t}");
    assert!(
        t.contains("probe:one: no run of this stage under") && t.contains(e),
        "{t}"
    );
    let (code, t) = cli(&["report", &f, "--checkpoints", e]);
    assert_eq!(code, 2, "{t}");
    // With fewer than 3 seeds a side: the numbers, but no verdict.
    let (code, t) = cli(&[
        "compare",
        &other,
        &other,
        "--checkpoints",
        &c,
        "--seeds",
        "1,2",
    ]);
    assert_eq!(code, 0, "{t}");
    assert!(
        t.contains("P(probe:other better) = 0.50") && t.contains("no verdict"),
        "{t}"
    );
    assert!(!t.contains("credibly"), "{t}");
}

#[test]
fn total_counts_every_episode_of_the_stages_a_stage_descends_from() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("chain.yaml");
    let text = FILE.replace("name: probe", "name: chain").replace(
        "  other:\n",
        "  child:\n    from: one\n    train: {episodes: 8, until: {success_rate: 0.9, window: 5}}\n  grown:\n    graft: {from: child, add: [claw_right]}\n  grandchild:\n    from: grown\n    train: {episodes: 6, until: {success_rate: 0.9, window: 5}}\n  other:\n",
    );
    std::fs::write(&file, text).unwrap();
    let (f, c) = (
        file.to_str().unwrap().to_string(),
        dir.path().join("ck").to_str().unwrap().to_string(),
    );
    let (code, out) = cli(&[
        "run",
        &f,
        "--checkpoints",
        &c,
        "--seeds",
        "1-3",
        "--keep-going",
    ]);
    assert!(code == 0 || code == 3, "{out}");
    let values = |side: &str, metric: &str| -> (Vec<f64>, serde_json::Value) {
        let s = format!("{f}:{side}");
        let o = format!("{f}:other");
        let (code, js) = cli(&[
            "compare",
            &s,
            &o,
            "--metric",
            metric,
            "--checkpoints",
            &c,
            "--json",
        ]);
        assert_eq!(code, 0, "{js}");
        let v = json(&js);
        let a = v["a_values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        (a, v)
    };
    // Its own episodes to target, plus the 8 `one` ran (and the graft's none, and the
    // child's own count for the grandchild).
    let (own, _) = values("child", "episodes");
    let (total, v) = values("child", "total");
    assert_eq!(total, own.iter().map(|e| e + 8.0).collect::<Vec<_>>());
    let notes = v["notes"].to_string();
    assert!(
        notes.contains("chain:child: counting one before it"),
        "{notes}"
    );
    assert!(v["verdict"].as_str().unwrap().contains("in all"), "{v}");
    let (g_own, _) = values("grandchild", "episodes");
    let (g_total, v) = values("grandchild", "total");
    let want: Vec<f64> = g_own.iter().zip(&total).map(|(g, t)| g + t).collect();
    assert_eq!(g_total, want);
    assert!(
        v["notes"]
            .to_string()
            .contains("counting one -> child -> grown before it"),
        "{v}"
    );
    // A stage with no parent counts only itself; one with no `until` is refused.
    assert_eq!(values("other", "total").0, values("other", "episodes").0);
    let (code, t) = cli(&[
        "compare",
        &format!("{f}:one"),
        &format!("{f}:other"),
        "--metric",
        "total",
        "--checkpoints",
        &c,
    ]);
    assert_eq!(code, 2, "{t}");
    assert!(
        t.contains("--metric total: chain:one has no `until`"),
        "{t}"
    );
}
