//! `compare`: two stages over seeds, the probability of improvement and the IQM
//! difference with percentile and BCa intervals and a permutation test, and the verdict
//! the seeds allow.
use super::seeds::{Estimate, SeedResult, StageReport, RESAMPLES, SEED};
use super::stats;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Which number `compare` looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Episodes to target (censored at the budget): lower is better.
    Episodes,
    /// Episodes to target plus every episode of the stages the stage's weights descend
    /// from (its lineage): what the whole curriculum up to it cost. Lower is better.
    Total,
    /// Best greedy evaluation: higher is better.
    Greedy,
    /// The training success rate at the end: higher is better.
    Final,
}

impl Metric {
    pub fn parse(s: &str) -> Result<Metric, String> {
        match s {
            "episodes" => Ok(Metric::Episodes),
            "total" => Ok(Metric::Total),
            "greedy" => Ok(Metric::Greedy),
            "final" => Ok(Metric::Final),
            _ => Err(format!(
                "--metric {s}: one of episodes, total, greedy, final"
            )),
        }
    }
    fn lower_is_better(&self) -> bool {
        matches!(self, Metric::Episodes | Metric::Total)
    }
    /// Counts episodes to a target, so needs an `until`.
    fn needs_target(&self) -> bool {
        matches!(self, Metric::Episodes | Metric::Total)
    }
    fn values(&self, seeds: &[SeedResult]) -> Vec<f64> {
        seeds
            .iter()
            .filter(|r| r.outcome.as_deref() != Some("incomplete"))
            .filter_map(|r| match self {
                Metric::Episodes => Some(stats::censored(r.reached_at, r.budget)),
                Metric::Total => r
                    .lineage_episodes
                    .map(|l| l as f64 + stats::censored(r.reached_at, r.budget)),
                Metric::Greedy => r.greedy_success,
                Metric::Final => r.final_success_rate,
            })
            .collect()
    }
    fn name(&self) -> &'static str {
        match self {
            Metric::Episodes => "episodes",
            Metric::Total => "total",
            Metric::Greedy => "greedy",
            Metric::Final => "final",
        }
    }
    fn noun(&self) -> &'static str {
        match self {
            Metric::Episodes => "needs fewer episodes to reach its target than",
            Metric::Total => {
                "needs fewer episodes in all (its own to its target and every stage it descends from) than"
            }
            Metric::Greedy => "has a higher best greedy success than",
            Metric::Final => "ends with a higher training success rate than",
        }
    }
}

/// Fewest finished seeds on each side for any verdict: with fewer, neither interval
/// nor test says anything about the spread (rliable's guidance implies at least 3).
pub const MIN_SEEDS_FOR_VERDICT: usize = 3;

/// Fewest finished seeds on each side for "credibly": a five-seed "credibly better"
/// (P = 0.98 [0.88, 1.00]) came out 0.42 [0.04, 0.82] on five other seeds. From
/// MIN_SEEDS_FOR_VERDICT up to this, agreeing tests give "suggestive".
pub const MIN_SEEDS_FOR_CREDIBLE: usize = 10;

/// Two-sided level of the permutation test, matching the 95% intervals.
pub const ALPHA: f64 = 0.05;

/// How strong `compare`'s verdict is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Strength {
    /// Fewer than MIN_SEEDS_FOR_VERDICT finished seeds on a side.
    NoVerdict,
    /// The BCa interval and the permutation test do not both find a difference.
    NotDistinguishable,
    /// Both find it, with fewer than MIN_SEEDS_FOR_CREDIBLE seeds on a side.
    Suggestive,
    /// Both find it, with at least MIN_SEEDS_FOR_CREDIBLE seeds on each side.
    Credible,
}

/// A statistic of two samples with its intervals and its permutation test.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Tested {
    pub value: f64,
    /// 95% bias-corrected and accelerated bootstrap interval.
    pub bca: (f64, f64),
    /// 95% percentile bootstrap interval (from the same resamples).
    pub percentile: (f64, f64),
    pub permutation: stats::Permutation,
}

impl Tested {
    fn of(x: &[f64], y: &[f64], stat: impl Fn(&[f64], &[f64]) -> f64 + Copy, seed: u64) -> Tested {
        let boot = stats::bootstrap_dist2(x, y, stat, RESAMPLES, seed);
        Tested {
            value: if x.is_empty() || y.is_empty() {
                f64::NAN
            } else {
                stat(x, y)
            },
            bca: stats::bca_ci2(x, y, stat, &boot, 0.95),
            percentile: (stats::quantile(&boot, 0.025), stats::quantile(&boot, 0.975)),
            permutation: stats::permutation_test(x, y, stat, stats::PERMUTATIONS, seed + 7),
        }
    }

    fn show(&self, digits: usize) -> String {
        let f = |v: f64| {
            if v.is_nan() {
                "-".to_string()
            } else {
                format!("{v:.digits$}")
            }
        };
        let p = &self.permutation;
        format!(
            "{}, 95% CI: BCa [{}, {}], percentile [{}, {}]; permutation test p = {} (two-sided, {})",
            f(self.value),
            f(self.bca.0),
            f(self.bca.1),
            f(self.percentile.0),
            f(self.percentile.1),
            if p.p_two_sided.is_nan() {
                "-".to_string()
            } else {
                format!("{:.3}", p.p_two_sided)
            },
            if p.exact {
                format!("exact over {} splits", p.permutations)
            } else {
                format!("{} random splits", p.permutations)
            }
        )
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub metric: String,
    pub a_values: Vec<f64>,
    pub b_values: Vec<f64>,
    /// P(A better) with its 95% percentile-bootstrap CI.
    pub prob_improvement: Estimate,
    /// IQM(A) - IQM(B) with its 95% percentile-bootstrap CI.
    pub iqm_difference: Estimate,
    /// P(A better) with its BCa interval and permutation test.
    pub prob_improvement_tests: Tested,
    /// IQM(A) - IQM(B) with its BCa interval and permutation test.
    pub iqm_difference_tests: Tested,
    pub strength: Strength,
    /// `better` or `worse` (A against B) when the tests agree on a difference.
    pub direction: Option<String>,
    pub verdict: String,
    /// Seed folders found, curves left out, what the verdict could not be.
    pub notes: Vec<String>,
}

/// Why `compare` refuses (each is something the user can fix: exit 2).
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error("{label}: no run of this stage under {} (run it first, or give --checkpoints the folder it ran in)", root.display())]
    NeverRun { label: String, root: PathBuf },
    #[error("--metric {metric}: {label} has no `until`, so its episodes are its budget, not episodes to a target; compare --metric greedy or final, or give the stage an `until`")]
    NoTarget { label: String, metric: &'static str },
}

/// Compare stage A with stage B over their seeds on `metric`.
///
/// The verdict rests on P(A better) and needs two methods to agree: its 95% BCa
/// interval excludes 50% and its permutation test gives p < ALPHA (two-sided), on the
/// same side. Then it is "credibly" better (or worse) with at least
/// MIN_SEEDS_FOR_CREDIBLE finished seeds on each side, "suggestive" with fewer; below
/// MIN_SEEDS_FOR_VERDICT on a side the numbers are shown with no verdict. Refused: a
/// side that never ran, and `--metric episodes` on a stage with no `until`.
pub fn compare(
    a_label: &str,
    a: &StageReport,
    b_label: &str,
    b: &StageReport,
    metric: Metric,
    root: &Path,
) -> Result<Comparison, CompareError> {
    for (label, r) in [(a_label, a), (b_label, b)] {
        if r.seeds.is_empty() {
            return Err(CompareError::NeverRun {
                label: label.to_string(),
                root: root.to_path_buf(),
            });
        }
        if metric.needs_target() && r.seeds.iter().any(|s| !s.has_target) {
            return Err(CompareError::NoTarget {
                label: label.to_string(),
                metric: metric.name(),
            });
        }
    }
    let (x, y) = (metric.values(&a.seeds), metric.values(&b.seeds));
    let lower = metric.lower_is_better();
    let pi = move |u: &[f64], v: &[f64]| stats::prob_improvement(u, v, lower);
    let diff = |u: &[f64], v: &[f64]| stats::iqm(u) - stats::iqm(v);
    let p = Tested::of(&x, &y, pi, SEED);
    let d = Tested::of(&x, &y, diff, SEED + 1);
    let mut notes: Vec<String> = Vec::new();
    for (l, r) in [(a_label, a), (b_label, b)] {
        for n in r.seed_source.iter().chain(&r.notes) {
            let n = format!("{l}: {n}");
            if !notes.contains(&n) {
                notes.push(n);
            }
        }
    }
    if metric == Metric::Total {
        for (l, r) in [(a_label, a), (b_label, b)] {
            let chain = if r.lineage.is_empty() {
                "no parent stage: its own episodes only".to_string()
            } else {
                let mut c = r.lineage.clone();
                c.reverse();
                format!("counting {} before it", c.join(" -> "))
            };
            notes.push(format!("{l}: {chain}"));
            let missing: Vec<String> = r
                .seeds
                .iter()
                .filter(|s| s.outcome.as_deref() != Some("incomplete"))
                .filter(|s| s.lineage_episodes.is_none())
                .map(|s| s.seed.to_string())
                .collect();
            if !missing.is_empty() {
                notes.push(format!(
                    "{l}: seeds {} left out: a stage they descend from has no finished run in their folder",
                    missing.join(", ")
                ));
            }
        }
    }
    let n = x.len().min(y.len());
    let bca_says = if p.bca.0 > 0.5 {
        Some("better")
    } else if p.bca.1 < 0.5 {
        Some("worse")
    } else {
        None
    };
    let perm = &p.permutation;
    let perm_says = if perm.p_two_sided < ALPHA {
        if p.value > 0.5 {
            Some("better")
        } else if p.value < 0.5 {
            Some("worse")
        } else {
            None
        }
    } else {
        None
    };
    // The smallest p an exact test can give with these sizes (no ties): 2 / C(n+m, n).
    if perm.exact && 2.0 / perm.permutations as f64 >= ALPHA && n >= MIN_SEEDS_FOR_VERDICT {
        notes.push(format!(
            "with {} and {} seeds the permutation test cannot reach p < {ALPHA} (its smallest p is {:.3}): run more seeds",
            x.len(),
            y.len(),
            2.0 / perm.permutations as f64
        ));
    }
    let (strength, direction) = if n < MIN_SEEDS_FOR_VERDICT {
        (Strength::NoVerdict, None)
    } else if bca_says.is_some() && bca_says == perm_says {
        let s = if n >= MIN_SEEDS_FOR_CREDIBLE {
            Strength::Credible
        } else {
            Strength::Suggestive
        };
        (s, bca_says)
    } else {
        if bca_says != perm_says {
            notes.push(format!(
                "the BCa interval {} 50% but the permutation test's p = {:.3} {} {ALPHA}: the methods disagree",
                if bca_says.is_some() { "excludes" } else { "includes" },
                perm.p_two_sided,
                if perm_says.is_some() { "is below" } else { "is not below" },
            ));
        }
        (Strength::NotDistinguishable, None)
    };
    let pct = |v: f64| {
        if v.is_nan() {
            "-".to_string()
        } else {
            format!("{:.0}", 100.0 * v)
        }
    };
    let verdict = if x.is_empty() || y.is_empty() {
        format!("no finished seeds to compare ({} vs {})", x.len(), y.len())
    } else {
        let tail = match (strength, direction) {
            (Strength::NoVerdict, _) => format!(
                "no verdict: fewer than {MIN_SEEDS_FOR_VERDICT} finished seeds on a side; the numbers above are not a finding (run more seeds with --seeds)"
            ),
            (Strength::Credible, Some(d)) => format!("credibly {d}"),
            (Strength::Suggestive, Some(d)) => format!(
                "suggestive: {d} (both methods agree, but with fewer than {MIN_SEEDS_FOR_CREDIBLE} seeds a side such a result has not replicated; run {MIN_SEEDS_FOR_CREDIBLE} to call it credible)"
            ),
            _ => "not distinguishable".to_string(),
        };
        format!(
            "{a_label} {} {b_label} in {}% of seed pairs (95% CI {}-{}%, BCa; permutation p = {:.3}; {} seeds vs {}): {tail}",
            metric.noun(),
            pct(p.value),
            pct(p.bca.0),
            pct(p.bca.1),
            perm.p_two_sided,
            x.len(),
            y.len()
        )
    };
    Ok(Comparison {
        a: a_label.to_string(),
        b: b_label.to_string(),
        metric: format!("{metric:?}").to_lowercase(),
        a_values: x,
        b_values: y,
        prob_improvement: Estimate {
            value: p.value,
            lo: p.percentile.0,
            hi: p.percentile.1,
        },
        iqm_difference: Estimate {
            value: d.value,
            lo: d.percentile.0,
            hi: d.percentile.1,
        },
        prob_improvement_tests: p,
        iqm_difference_tests: d,
        strength,
        direction: direction.map(str::to_string),
        verdict,
        notes,
    })
}

pub fn render_comparison(c: &Comparison) -> String {
    let mut s = format!(
        "{} vs {} ({}):\n  {}: {:?}\n  {}: {:?}\n  P({} better) = {}\n  IQM difference ({} - {}) = {}\n",
        c.a,
        c.b,
        c.metric,
        c.a,
        c.a_values,
        c.b,
        c.b_values,
        c.a,
        c.prob_improvement_tests.show(2),
        c.a,
        c.b,
        c.iqm_difference_tests.show(2),
    );
    for n in &c.notes {
        s.push_str(&format!("  note: {n}\n"));
    }
    s.push_str(&c.verdict);
    s.push('\n');
    s
}
