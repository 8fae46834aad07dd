//! Reliability: a failing stage ends the run with an error and leaves the
//! others resumable; inputs that used to pass `validate` and then panic, abort or hang
//! inside a stage are refused up front with exit 2, naming the file and key.
use curriculum::pipeline::lock::{Lock, Outcome};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const TWO_BRANCHES: &str = r#"name: branches
hand: gripper
seed: 1
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 2000},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  left:
    fingers: [claw_left]
    train: {episodes: 400, checkpoint_every: 2}
  right:
    fingers: [claw_right]
    train: {episodes: 6, checkpoint_every: 2}
"#;

/// Run the binary with a deadline: a hang fails the test instead of hanging the suite.
fn run_with_deadline(args: &[&str], envs: &[(&str, &str)], secs: u64) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_curriculum"));
    c.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    for (k, v) in envs {
        c.env(k, v);
    }
    let mut child = c.spawn().unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if t0.elapsed() > Duration::from_secs(secs) {
            child.kill().ok();
            let o = child.wait_with_output().unwrap();
            panic!(
                "`curriculum {}` hung for {secs} s:\n{}{}",
                args.join(" "),
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn a_panicking_stage_ends_the_run_with_an_error_and_the_other_stays_resumable() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("branches.yaml");
    std::fs::write(&file, TWO_BRANCHES).unwrap();
    let ck = dir.path().join("ck");
    let f = file.to_str().unwrap();
    let c = ck.to_str().unwrap();
    let o = run_with_deadline(
        &["run", f, "--checkpoints", c, "--jobs", "2"],
        &[("CURRICULUM_FAULT", "panic:right:3")],
        120,
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "exit 1 for a failed stage:\n{t}");
    assert!(t.contains("stage `right` failed"), "names the stage:\n{t}");
    assert!(
        t.contains("injected fault"),
        "gives the panic's message:\n{t}"
    );
    // The other branch was stopped, not lost: incomplete, with a checkpoint to resume.
    let lock = Lock::load(&ck.join("branches/curriculum.lock")).unwrap();
    let left = &lock.stages["left"];
    assert_eq!(left.outcome, Outcome::Incomplete, "{t}");
    assert!(ck.join("branches/left/latest.safetensors").exists(), "{t}");
    assert!(
        !ck.join("branches/.run.pid").exists(),
        "the run guard is released"
    );
    // The plan says so, and says it honestly once latest.safetensors is gone.
    let plan = || {
        let o = run_with_deadline(&["run", f, "--checkpoints", c, "--dry-run"], &[], 60);
        text(&o)
    };
    let t = plan();
    assert!(
        t.contains("left") && t.contains("incomplete: resumes from latest.safetensors"),
        "{t}"
    );
    let latest = ck.join("branches/left/latest.safetensors");
    let aside = ck.join("latest.aside");
    std::fs::rename(&latest, &aside).unwrap();
    let t = plan();
    assert!(
        t.contains("incomplete, but latest.safetensors is missing: starts afresh"),
        "{t}"
    );
    std::fs::rename(&aside, &latest).unwrap();
    // Without the fault, the next run resumes `left` and finishes both.
    let yaml = TWO_BRANCHES.replace("episodes: 400", "episodes: 8");
    std::fs::write(&file, yaml).unwrap();
    let o = run_with_deadline(&["run", f, "--checkpoints", c, "--jobs", "2"], &[], 300);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
}

/// Each of these passed `validate` and then panicked inside a stage (or aborted the
/// process allocating memory). Now `validate` and `run` refuse them with exit 2.
#[test]
fn inputs_that_used_to_crash_a_stage_are_refused_by_validate() {
    let base = TWO_BRANCHES.replace("episodes: 400", "episodes: 4");
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "huge_capacity",
            base.replace("capacity: 2000", "capacity: 4611686018427387904"),
            "replay.capacity",
        ),
        (
            "terabyte_capacity",
            base.replace("capacity: 2000", "capacity: 1000000000000"),
            "replay.capacity",
        ),
        (
            "huge_hidden",
            base.replace("hidden: [16]", "hidden: [1000000000000]"),
            "hidden",
        ),
        (
            "wide_hidden",
            base.replace("hidden: [16]", "hidden: [60000, 60000]"),
            "hidden",
        ),
        (
            "nan_shaking",
            base.replace(
                "steps: 20}",
                "steps: 20, shaking: {amplitude: .nan, period: 5, above: 0.1, hold_steps: 5}}",
            ),
            "shaking.amplitude",
        ),
        (
            "f32_overflow_shaping",
            base.replace("steps: 20}", "steps: 20, touch_shaping: 1.0e39}"),
            "touch_shaping",
        ),
        (
            "giant_object",
            base.replace(
                "object: sphere,",
                "object: {shape: sphere, size: [1.0e30]},",
            ),
            "object.size",
        ),
        (
            "height_out_of_range",
            base.replace("start_height: 0.15", "start_height: 1.0e30"),
            "start_height",
        ),
    ];
    for (name, yaml, key) in cases {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join(format!("{name}.yaml"));
        std::fs::write(&file, &yaml).unwrap();
        let ck = dir.path().join("ck");
        for cmd in ["validate", "run"] {
            let mut args = vec![cmd, file.to_str().unwrap()];
            if cmd == "run" {
                args.extend(["--checkpoints", ck.to_str().unwrap()]);
            }
            let o = run_with_deadline(&args, &[], 60);
            let t = text(&o);
            assert_eq!(o.status.code(), Some(2), "{name} ({cmd}):\n{t}");
            assert!(
                t.contains(&format!("{name}.yaml")),
                "{name}: names the file:\n{t}"
            );
            assert!(t.contains(key), "{name}: names `{key}`:\n{t}");
        }
        assert!(!Path::new(&ck).exists(), "{name}: nothing written");
    }
}

#[test]
fn a_reader_that_goes_away_ends_a_printing_command_quietly() {
    // `run --dry-run` over 400 seeds prints ~200 kB, more than a pipe holds, into a pipe
    // whose reader is closed: `curriculum ... | head` must not panic.
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_curriculum"))
        .args([
            "run",
            "curricula/mpl_two_to_three.yaml",
            "--dry-run",
            "--seeds",
            "1-400",
        ])
        .arg("--checkpoints")
        .arg(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "hung on a closed pipe"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    use std::os::unix::process::ExitStatusExt;
    assert!(
        o.status.success() || o.status.signal() == Some(13),
        "{:?}: {err}",
        o.status
    );
}
