//! `compare`'s verdict: "credibly" only when the BCa interval and the permutation test
//! agree and each side has at least MIN_SEEDS_FOR_CREDIBLE finished seeds, "suggestive"
//! with fewer, no verdict under MIN_SEEDS_FOR_VERDICT; and the refusals (a side that
//! never ran, `--metric episodes` on a stage with no `until`). The seeds' results are
//! given as data: the rule is about numbers, not about how they were trained.
use curriculum::report::{
    compare, CompareError, Metric, SeedResult, StageReport, Strength, MIN_SEEDS_FOR_CREDIBLE,
    MIN_SEEDS_FOR_VERDICT,
};
use std::path::Path;

/// A stage whose seeds (1, 2, ...) reached their target after `episodes` episodes.
fn stage(name: &str, episodes: &[u64]) -> StageReport {
    let seeds = episodes
        .iter()
        .enumerate()
        .map(|(i, &e)| SeedResult {
            seed: i as u64 + 1,
            outcome: Some("done".into()),
            reached_at: Some(e),
            episodes: e,
            budget: 2000,
            has_target: true,
            greedy_success: Some(1.0),
            final_success_rate: Some(0.95),
            seconds: 1.0,
            steps: 100,
            lineage_episodes: None,
            curve: Vec::new(),
            curve_excluded: None,
        })
        .collect();
    StageReport::of(name, seeds, None)
}

fn cmp(a: &[u64], b: &[u64]) -> curriculum::report::Comparison {
    compare(
        "A",
        &stage("a", a),
        "B",
        &stage("b", b),
        Metric::Episodes,
        Path::new("ck"),
    )
    .unwrap()
}

#[test]
fn the_constants_are_the_documented_ones() {
    assert_eq!((MIN_SEEDS_FOR_VERDICT, MIN_SEEDS_FOR_CREDIBLE), (3, 10));
}

#[test]
fn one_seed_a_side_gives_numbers_but_no_verdict() {
    let c = cmp(&[100], &[200]);
    assert_eq!(c.strength, Strength::NoVerdict);
    assert_eq!(c.direction, None);
    assert!(!c.verdict.contains("credibly"), "{}", c.verdict);
    assert!(
        c.verdict.contains("no verdict") && c.verdict.contains("fewer than 3"),
        "{}",
        c.verdict
    );
    // The numbers are still there.
    assert_eq!(c.prob_improvement.value, 1.0);
    let text = curriculum::report::render_comparison(&c);
    assert!(text.contains("P(A better) = 1.00"), "{text}");
}

#[test]
fn five_seeds_that_both_tests_call_better_are_only_suggestive() {
    // E11 vs E8 on seeds 1-5 (docs/results.md): P = 0.98, exact permutation p = 0.016,
    // BCa lower end about 0.8. Five seeds a side: "suggestive", never "credibly".
    let e8 = [250, 350, 400, 250, 200];
    let e11 = [100, 150, 100, 200, 50];
    let c = cmp(&e11, &e8);
    assert_eq!(c.prob_improvement.value, 0.98);
    let t = &c.prob_improvement_tests;
    assert!(t.permutation.exact && t.permutation.permutations == 252);
    assert!((t.permutation.p_two_sided - 2.0 * 2.0 / 252.0).abs() < 1e-15);
    assert!(t.bca.0 > 0.5 && t.bca.0 < t.percentile.0, "{t:?}");
    assert_eq!(c.strength, Strength::Suggestive);
    assert_eq!(c.direction.as_deref(), Some("better"));
    assert!(c.verdict.contains("suggestive: better"), "{}", c.verdict);
    assert!(!c.verdict.contains("credibly"), "{}", c.verdict);
    // Five other seeds, run on an earlier version of the hand model: P = 0.42, not
    // distinguishable. So five seeds can point either way.
    let c = cmp(&[200, 100, 300, 250, 100], &[150, 150, 150, 250, 100]);
    assert_eq!(c.strength, Strength::NotDistinguishable, "{}", c.verdict);
}

#[test]
fn ten_seeds_that_both_tests_call_better_or_worse_are_credible() {
    let fast: Vec<u64> = (0..10).map(|i| 100 + 10 * i).collect();
    let slow: Vec<u64> = (0..10).map(|i| 180 + 10 * i).collect();
    let c = cmp(&fast, &slow);
    assert_eq!(c.strength, Strength::Credible, "{}", c.verdict);
    assert!(c.verdict.ends_with("credibly better"), "{}", c.verdict);
    // C(20, 10) = 184,756 splits: still exact.
    assert!(c.prob_improvement_tests.permutation.exact);
    let c = cmp(&slow, &fast);
    assert_eq!(c.direction.as_deref(), Some("worse"));
    assert!(c.verdict.ends_with("credibly worse"), "{}", c.verdict);
    // E11 vs E8 on seeds 1-10 (docs/results.md): 98 of 100 seed pairs and two ties.
    let e8 = [250, 350, 400, 250, 200, 250, 400, 300, 300, 350];
    let e11 = [100, 150, 100, 200, 50, 100, 150, 150, 200, 50];
    let c = cmp(&e11, &e8);
    assert!((c.prob_improvement.value - 0.99).abs() < 1e-12);
    assert_eq!(c.strength, Strength::Credible, "{}", c.verdict);
    assert!(c.verdict.ends_with("credibly better"), "{}", c.verdict);
}

#[test]
fn three_seeds_cannot_reach_significance_and_say_so() {
    // Fully separated, but 2 / C(6, 3) = 0.1: the permutation test cannot agree.
    let c = cmp(&[100, 110, 120], &[500, 510, 520]);
    assert_eq!(c.strength, Strength::NotDistinguishable, "{}", c.verdict);
    assert!(
        c.notes.iter().any(|n| n.contains("cannot reach p < 0.05")),
        "{:?}",
        c.notes
    );
}

#[test]
fn never_run_and_episodes_without_until_are_refused() {
    let empty = StageReport::of("b", Vec::new(), None);
    let e = compare(
        "A",
        &stage("a", &[1, 2, 3]),
        "B",
        &empty,
        Metric::Greedy,
        Path::new("ck"),
    )
    .unwrap_err();
    assert!(matches!(e, CompareError::NeverRun { .. }));
    assert!(
        e.to_string().contains("B: no run of this stage under ck"),
        "{e}"
    );
    let mut no_until = stage("b", &[5, 5, 5]);
    for s in &mut no_until.seeds {
        s.has_target = false;
    }
    let e = compare(
        "A",
        &stage("a", &[1, 2, 3]),
        "B",
        &no_until,
        Metric::Episodes,
        Path::new("ck"),
    )
    .unwrap_err();
    assert!(matches!(e, CompareError::NoTarget { .. }));
    assert!(e.to_string().contains("has no `until`"), "{e}");
    // The same stages compare on another metric.
    assert!(compare(
        "A",
        &stage("a", &[1, 2, 3]),
        "B",
        &no_until,
        Metric::Greedy,
        Path::new("ck")
    )
    .is_ok());
}
