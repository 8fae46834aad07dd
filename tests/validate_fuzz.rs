//! Fuzz-style: `validate` on many generated curricula (random keys, extreme numbers,
//! broken structure) never panics, never hangs, and exits 0 or 2.
use rand::{Rng, SeedableRng};
use std::time::{Duration, Instant};

const BASE: &str = r#"name: fuzz
hand: gripper
seed: 1
defaults:
  agent: {hidden: [16], batch: 8, lr: 0.001, gamma: 0.99, learning_starts: 10, replay: {kind: prioritized, capacity: 1000, alpha: 0.6, beta0: 0.5}, target_update: 50, epsilon: {start: 1.0, end: 0.05, over_episodes: 10}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20, touch_shaping: 0.0, placement_radius: 0.0}
stages:
  one:
    fingers: [claw_left]
    train: {episodes: 2, checkpoint_every: 1, eval: {every: 1, episodes: 1}, until: {success_rate: 0.5, window: 10}}
  two:
    from: one
    task: {shaking: {amplitude: 0.1, period: 5, above: 0.1, hold_steps: 5}}
    train: {episodes: 2}
  three:
    graft: {from: two, add: [claw_right], init: zero, widen: {0: 32}}
"#;

const EXTREMES: &[&str] = &[
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e39",
    ".nan",
    ".inf",
    "-.inf",
    "18446744073709551615",
    "4611686018427387904",
    "1000000000000",
    "0.5",
    "\"\"",
    "[]",
    "{}",
    "null",
    "true",
    "[1e30]",
    "[0, 0]",
    "[1, 0]",
    "x",
    "\"../../..\"",
    "[.nan, 1]",
    "{stage: one}",
];

fn mutate(rng: &mut impl Rng) -> String {
    let mut text = BASE.to_string();
    for _ in 0..rng.gen_range(1..4) {
        // Replace one number or word value after a `key: ` with an extreme.
        let spots: Vec<usize> = text.match_indices(": ").map(|(i, _)| i + 2).collect();
        let at = spots[rng.gen_range(0..spots.len())];
        let end = text[at..]
            .find([',', '}', '\n'])
            .map(|e| at + e)
            .unwrap_or(text.len());
        let v = EXTREMES[rng.gen_range(0..EXTREMES.len())];
        text.replace_range(at..end, v);
    }
    if rng.gen_bool(0.2) {
        // An unknown key somewhere.
        let spots: Vec<usize> = text.match_indices('{').map(|(i, _)| i + 1).collect();
        let at = spots[rng.gen_range(0..spots.len())];
        text.insert_str(at, "bogus_key: 1, ");
    }
    if rng.gen_bool(0.1) {
        // Cut the file short.
        let cut = rng.gen_range(0..text.len());
        text.truncate(cut);
    }
    text
}

#[test]
fn validate_survives_generated_curricula() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let t0 = Instant::now();
    let mut accepted = 0;
    for i in 0..400 {
        let text = mutate(&mut rng);
        let r = std::panic::catch_unwind(|| curriculum::pipeline::spec::parse(&text, "fuzz.yaml"));
        match r {
            Err(_) => panic!("validate panicked on case {i}:\n{text}"),
            Ok(Ok(_)) => accepted += 1,
            Ok(Err(e)) => assert!(e.to_string().contains("fuzz.yaml"), "{e}"),
        }
    }
    assert!(
        t0.elapsed() < Duration::from_secs(120),
        "took {:?}",
        t0.elapsed()
    );
    assert!(accepted > 0 && accepted < 400, "{accepted} of 400 accepted");
    // A sample through the binary: the exit code is 0 or 2, never a crash.
    let dir = tempfile::tempdir().unwrap();
    for i in 0..25 {
        let text = mutate(&mut rng);
        let f = dir.path().join(format!("f{i}.yaml"));
        std::fs::write(&f, &text).unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_curriculum"))
            .arg("validate")
            .arg(&f)
            .output()
            .unwrap();
        let code = o.status.code();
        assert!(
            code == Some(0) || code == Some(2),
            "exit {code:?} on:\n{text}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
