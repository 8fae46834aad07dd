//! `curriculum report` and `curriculum compare`: results across seeds.
//!
//! For each stage and seed the lock gives the episodes until `until` first held
//! (`reached_at`; a seed that never reached it counts at its budget), the best greedy
//! evaluation, wall time and steps; metrics.csv gives the learning curve. Statistics are
//! rliable's: IQM and median with 95% percentile-bootstrap CIs (2000 resamples, seeded),
//! and the probability of improvement between two stages.
//!
//! A seed whose metrics.csv is missing or does not agree with its lock (a damaged or
//! edited file) keeps its lock results, which its checkpoint's hash vouches for, but its
//! curve is left out: the table, the JSON (`curve_excluded`) and the plot's title say
//! which seed and why. `compare`'s verdict needs two tests to agree and enough seeds:
//! see [`compare`].
pub mod stats;

use crate::checkpoint::WriteError;
pub use crate::metrics::PlotError;
use crate::pipeline::lock::{Lock, Outcome};
use crate::pipeline::paths::curriculum_dir;
use crate::pipeline::spec::{Curriculum, StageKind};
use serde::Serialize;
use std::path::{Path, PathBuf};

pub const RESAMPLES: usize = 2000;
const SEED: u64 = 20211206;

/// One stage run (stage x seed) as the report sees it.
#[derive(Debug, Clone, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    pub outcome: Option<String>,
    /// Episodes until `until` held; None if it never did.
    pub reached_at: Option<u64>,
    pub episodes: u64,
    pub budget: u64,
    /// The stage has an `until`.
    pub has_target: bool,
    pub greedy_success: Option<f64>,
    pub final_success_rate: Option<f64>,
    pub seconds: f64,
    pub steps: u64,
    /// The moving success rate after each episode (metrics.csv order).
    #[serde(skip)]
    pub curve: Vec<f64>,
    /// Why this seed's curve is left out of the plots (its metrics.csv is missing or
    /// does not agree with the lock), naming the file; None when it is drawn.
    pub curve_excluded: Option<String>,
}

/// A statistic with its 95% CI.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Estimate {
    pub value: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Estimate {
    fn of(xs: &[f64], stat: fn(&[f64]) -> f64, seed: u64) -> Estimate {
        let (lo, hi) = stats::bootstrap_ci(xs, stat, RESAMPLES, 0.95, seed);
        Estimate {
            value: stat(xs),
            lo,
            hi,
        }
    }
    fn show(&self, digits: usize) -> String {
        if self.value.is_nan() {
            return "-".into();
        }
        format!(
            "{:.d$} [{:.d$}, {:.d$}]",
            self.value,
            self.lo,
            self.hi,
            d = digits
        )
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct StageReport {
    pub stage: String,
    pub seeds: Vec<SeedResult>,
    /// Seeds whose run finished (any outcome).
    pub finished: usize,
    /// Seeds that reached the target.
    pub reached: usize,
    pub episodes_median: Estimate,
    pub episodes_iqm: Estimate,
    pub greedy_mean: Estimate,
    pub greedy_iqm: Estimate,
    pub seconds_mean: f64,
    pub steps_per_second: f64,
    /// Where the seeds came from when it is not simply what was asked for: seed folders
    /// found without `--seeds`, or seed folders next to the run that was reported.
    pub seed_source: Option<String>,
    /// Seeds left out of the curve, and why.
    pub notes: Vec<String>,
}

/// The seeds of a curriculum: its `seeds:` list or `--seeds`, else its one seed.
pub fn seed_curricula(cur: &Curriculum, seeds: &[u64]) -> anyhow::Result<Vec<Curriculum>> {
    let list = if seeds.is_empty() { &cur.seeds } else { seeds };
    crate::pipeline::source::runs(cur, list)
}

/// What one seed's run of `stage` left.
pub fn seed_result(c: &Curriculum, root: &Path, stage: &str) -> anyhow::Result<Option<SeedResult>> {
    let dir = curriculum_dir(c, root);
    let lock = Lock::load(&dir.join("curriculum.lock"))?;
    let Some(e) = lock.stages.get(stage) else {
        return Ok(None);
    };
    // A finished entry counts only while its checkpoint is the one the lock recorded: a
    // lock copied or kept from another run can name stages whose folders are gone or
    // were retrained, and their numbers are not this folder's results.
    if e.outcome != Outcome::Incomplete {
        let fin = dir.join(stage).join("final.safetensors");
        if !fin.exists() || crate::checkpoint::file_hash(&fin).ok() != e.checkpoint_hash {
            return Ok(None);
        }
        let current = crate::pipeline::plan::fingerprints(c)
            .into_iter()
            .find(|(name, ..)| name == stage)
            .map(|(.., fingerprint)| fingerprint);
        if current.as_deref() != Some(e.fingerprint.as_str()) {
            eprintln!(
                "note: {}: a result of an earlier version of {} (its fingerprint changed; `run` would train it again)",
                dir.join(stage).display(),
                c.path.display()
            );
        }
    }
    let st = c.stage(stage).expect("stage of this curriculum");
    let (budget, has_target) = match &st.kind {
        StageKind::Train { train, .. } => (train.episodes, train.until.is_some()),
        StageKind::Graft(_) => (0, false),
    };
    // The curve, from a metrics file that agrees with the lock: one row for each of the
    // episodes a finished run recorded (a running one may be ahead of its lock).
    let (curve, curve_excluded) = match &st.kind {
        StageKind::Graft(_) => (Vec::new(), None),
        StageKind::Train { .. } => {
            let expect = (e.outcome != Outcome::Incomplete).then_some(e.episodes);
            match crate::metrics::read_checked(&dir.join(stage).join("metrics.csv"), expect) {
                Ok(rows) => (rows.iter().map(|r| r.success_rate).collect(), None),
                Err(err) => (Vec::new(), Some(err.to_string())),
            }
        }
    };
    Ok(Some(SeedResult {
        seed: c.seed,
        outcome: Some(e.outcome.name().to_string()),
        reached_at: e.reached_at.filter(|_| e.outcome != Outcome::Incomplete),
        episodes: e.episodes,
        budget,
        has_target,
        greedy_success: e.greedy_success,
        final_success_rate: e.success_rate,
        seconds: e.seconds,
        steps: e.steps,
        curve,
        curve_excluded,
    }))
}

/// `seed-<n>/` folders holding a lock under the curriculum's folder, by seed.
pub fn seed_folders(cur: &Curriculum, root: &Path) -> Vec<u64> {
    let mut seeds: Vec<u64> = std::fs::read_dir(root.join(&cur.name))
        .map(|rd| {
            rd.flatten()
                .filter(|e| e.path().join("curriculum.lock").is_file())
                .filter_map(|e| {
                    e.file_name()
                        .to_str()?
                        .strip_prefix("seed-")?
                        .parse::<u64>()
                        .ok()
                })
                .collect()
        })
        .unwrap_or_default();
    seeds.sort();
    seeds
}

/// The curricula to report on, and a note when they are not simply the ones asked for.
/// A curriculum with no `seeds:` list, asked for without `--seeds`, whose own folder
/// holds no run, stands for the `seed-<n>/` folders a `--seeds` run left there (as
/// `inspect DIR` walks them). When its folder holds a run as well, that run is
/// reported and the note says which seed folders are there and which flag shows them.
fn with_seed_folders(
    curs: &[Curriculum],
    root: &Path,
) -> anyhow::Result<(Vec<Curriculum>, Option<String>)> {
    let [c] = curs else {
        return Ok((curs.to_vec(), None));
    };
    if c.run.dir().is_some() || !c.seeds.is_empty() {
        return Ok((curs.to_vec(), None));
    }
    let found = seed_folders(c, root);
    if found.is_empty() {
        return Ok((curs.to_vec(), None));
    }
    let dir = root.join(&c.name);
    let list = found
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(",");
    if dir.join("curriculum.lock").is_file() {
        return Ok((
            curs.to_vec(),
            Some(format!(
                "{} also holds seed folders (seeds {list}); pass --seeds {list} to report those instead",
                dir.display()
            )),
        ));
    }
    let seeded = seed_curricula(c, &found)?;
    Ok((
        seeded,
        Some(format!(
            "no --seeds given: reporting the seed folders found in {} (seeds {list})",
            dir.display()
        )),
    ))
}

/// Every seed's result for `stage` (see [`seed_result`]; seed folders are found as
/// `with_seed_folders` says), with the statistics over them.
pub fn stage_report(curs: &[Curriculum], root: &Path, stage: &str) -> anyhow::Result<StageReport> {
    let (curs, found) = with_seed_folders(curs, root)?;
    stage_report_over(&curs, root, stage, found)
}

/// [`stage_report`] over exactly `curs`, with `seed_source` as the note on where they
/// came from.
fn stage_report_over(
    curs: &[Curriculum],
    root: &Path,
    stage: &str,
    seed_source: Option<String>,
) -> anyhow::Result<StageReport> {
    let mut seeds = Vec::new();
    for c in curs {
        if let Some(r) = seed_result(c, root, stage)? {
            seeds.push(r);
        }
    }
    Ok(StageReport::of(stage, seeds, seed_source))
}

impl StageReport {
    /// The statistics over `seeds` (the finished ones) of `stage`.
    pub fn of(stage: &str, seeds: Vec<SeedResult>, seed_source: Option<String>) -> StageReport {
        let done: Vec<&SeedResult> = seeds
            .iter()
            .filter(|r| r.outcome.as_deref() != Some("incomplete"))
            .collect();
        let eps: Vec<f64> = done
            .iter()
            .map(|r| stats::censored(r.reached_at, r.budget))
            .collect();
        let greedy: Vec<f64> = done.iter().filter_map(|r| r.greedy_success).collect();
        let secs: Vec<f64> = done.iter().map(|r| r.seconds).collect();
        let steps: u64 = done.iter().map(|r| r.steps).sum();
        StageReport {
            stage: stage.to_string(),
            finished: done.len(),
            reached: done.iter().filter(|r| r.reached_at.is_some()).count(),
            episodes_median: Estimate::of(&eps, stats::median, SEED),
            episodes_iqm: Estimate::of(&eps, stats::iqm, SEED + 1),
            greedy_mean: Estimate::of(&greedy, stats::mean, SEED + 2),
            greedy_iqm: Estimate::of(&greedy, stats::iqm, SEED + 3),
            seconds_mean: stats::mean(&secs),
            steps_per_second: steps as f64 / secs.iter().sum::<f64>().max(1e-9),
            seed_source,
            notes: seeds
                .iter()
                .filter_map(|r| {
                    r.curve_excluded.as_ref().map(|why| {
                        format!(
                            "seed {}: curve left out ({why}); its lock results still count",
                            r.seed
                        )
                    })
                })
                .collect(),
            seeds,
        }
    }
}

/// `seed 3, seed 5` for the seeds whose curves are left out, if any.
fn excluded_seeds(seeds: &[SeedResult]) -> Option<String> {
    let v: Vec<String> = seeds
        .iter()
        .filter(|r| r.curve_excluded.is_some())
        .map(|r| format!("seed {}", r.seed))
        .collect();
    (!v.is_empty()).then(|| v.join(", "))
}

/// The Markdown table of a report.
pub fn markdown(cur: &Curriculum, reports: &[StageReport]) -> String {
    let mut s = format!(
        "## {} ({} seed(s))\n\n| stage | seeds done | reached target | episodes to target: median [95% CI] | IQM [95% CI] | best greedy success: mean [95% CI] | IQM | wall time (mean) | agent steps/s |\n|---|---|---|---|---|---|---|---|---|\n",
        cur.name,
        reports.iter().map(|r| r.seeds.len()).max().unwrap_or(0)
    );
    for r in reports {
        // A stage with no target (a measured one, or a graft) has no episodes to target;
        // a stage no seed finished has no time.
        let targeted = r.seeds.iter().any(|x| x.has_target);
        let timed = r.finished > 0;
        let or_dash = |shown: bool, v: String| if shown { v } else { "-".to_string() };
        s.push_str(&format!(
            "| {} | {}/{} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.stage,
            r.finished,
            r.seeds.len(),
            if targeted {
                format!("{}/{}", r.reached, r.finished)
            } else {
                "no target".into()
            },
            or_dash(targeted, r.episodes_median.show(0)),
            or_dash(targeted, r.episodes_iqm.show(0)),
            r.greedy_mean.show(2),
            r.greedy_iqm.show(2),
            or_dash(timed, format!("{:.0} s", r.seconds_mean)),
            or_dash(timed, format!("{:.0}", r.steps_per_second)),
        ));
    }
    s.push_str("\nA seed that never reached the target counts at its budget. CIs: percentile bootstrap over seeds, 2000 resamples.\n");
    let mut notes: Vec<String> = Vec::new();
    for r in reports {
        if let Some(src) = &r.seed_source {
            let n = format!("note: {src}");
            if !notes.contains(&n) {
                notes.push(n);
            }
        }
    }
    for r in reports {
        notes.extend(r.notes.iter().map(|n| format!("note: {}: {n}", r.stage)));
    }
    if !notes.is_empty() {
        s.push_str(&format!("\n{}\n", notes.join("\n")));
    }
    s
}

/// Per-seed rows: episodes to target, best greedy success and wall time of every stage.
pub fn per_seed_table(reports: &[StageReport]) -> String {
    let mut seeds: Vec<u64> = reports
        .iter()
        .flat_map(|r| r.seeds.iter().map(|s| s.seed))
        .collect();
    seeds.sort();
    seeds.dedup();
    let mut s = String::from("| stage |");
    for sd in &seeds {
        s.push_str(&format!(" seed {sd} |"));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(seeds.len()));
    s.push('\n');
    for r in reports {
        s.push_str(&format!("| {} |", r.stage));
        for sd in &seeds {
            let cell = match r.seeds.iter().find(|x| x.seed == *sd) {
                None => "-".to_string(),
                Some(x) if x.outcome.as_deref() == Some("incomplete") => {
                    "incomplete (running or interrupted)".to_string()
                }
                Some(x) => {
                    format!(
                        "{}{}, {}, {:.0} s",
                        match (x.has_target, x.reached_at) {
                            (_, Some(e)) => format!("{e} ep"),
                            (true, None) => format!("not reached in {} ep", x.episodes),
                            (false, None) => format!("{} ep (no target)", x.episodes),
                        },
                        if x.outcome.as_deref() == Some("incomplete") {
                            " (incomplete)"
                        } else {
                            ""
                        },
                        x.greedy_success
                            .map(|g| format!("greedy {:.0}%", 100.0 * g))
                            .unwrap_or_else(|| "no eval".into()),
                        x.seconds
                    ) + if x.curve_excluded.is_some() {
                        ", curve excluded (see note)"
                    } else {
                        ""
                    }
                }
            };
            s.push_str(&format!(" {cell} |"));
        }
        s.push('\n');
    }
    s
}

/// One point of an IQM curve: (episode, IQM, CI low, CI high).
pub type BandPoint = (f64, f64, f64, f64);

/// The IQM of the seeds' success-rate curves with a 95% bootstrap band; a seed whose
/// stage stopped early holds its last value.
pub fn curve_band(seeds: &[SeedResult], stride: usize) -> Vec<BandPoint> {
    let n = seeds.iter().map(|s| s.curve.len()).max().unwrap_or(0);
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        let xs: Vec<f64> = seeds
            .iter()
            .filter(|s| !s.curve.is_empty())
            .map(|s| s.curve[i.min(s.curve.len() - 1)])
            .collect();
        let (lo, hi) = stats::bootstrap_ci(&xs, stats::iqm, 500, 0.95, SEED + i as u64);
        out.push(((i + 1) as f64, stats::iqm(&xs), lo, hi));
        i += stride.max(1);
    }
    out
}

/// Draw IQM curves with CI bands, one per (label, band), to an SVG (written atomically;
/// its folder is created).
pub fn plot_bands(
    bands: &[(String, Vec<BandPoint>)],
    title: &str,
    path: &Path,
) -> Result<(), PlotError> {
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| WriteError::Io {
            path: path.to_path_buf(),
            message: format!("cannot create its folder: {e}"),
        })?;
    }
    crate::metrics::write_svg(path, (900, 480), |root| draw_bands(bands, title, root))
}

fn draw_bands(
    bands: &[(String, Vec<BandPoint>)],
    title: &str,
    root: &crate::metrics::SvgArea,
) -> crate::metrics::DrawResult {
    use plotters::prelude::*;
    root.fill(&WHITE)?;
    let x1 = bands
        .iter()
        .flat_map(|(_, b)| b.iter().map(|p| p.0))
        .fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..x1, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("episode")
        .y_desc("success rate (IQM over seeds)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .draw()?;
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
    ];
    for (k, (label, band)) in bands.iter().enumerate() {
        let c = colors[k % colors.len()];
        let mut poly: Vec<(f64, f64)> = band.iter().map(|p| (p.0, p.3)).collect();
        poly.extend(band.iter().rev().map(|p| (p.0, p.2)));
        chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))?;
        chart
            .draw_series(LineSeries::new(
                band.iter().map(|p| (p.0, p.1)),
                c.stroke_width(2),
            ))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()?;
    Ok(())
}

/// `report`: every train stage of the curriculum over its seeds that has a result.
/// Returns the reports and the folder their plots go to (see [`write_plots`]).
pub fn report(
    cur: &Curriculum,
    root: &Path,
    seeds: &[u64],
) -> anyhow::Result<(Vec<StageReport>, PathBuf)> {
    // The seed folders are looked for once, for every stage.
    let (curs, found) = with_seed_folders(&seed_curricula(cur, seeds)?, root)?;
    let out = root.join(&cur.name).join("report");
    let mut reports = Vec::new();
    for st in &cur.stages {
        if !matches!(st.kind, StageKind::Train { .. }) {
            continue;
        }
        let r = stage_report_over(&curs, root, &st.name, found.clone())?;
        if r.seeds.is_empty() {
            continue;
        }
        reports.push(r);
    }
    Ok((reports, out))
}

/// `<dir>/<stage>.svg` for each report with a curve: the IQM over seeds with its band.
/// The title names the seeds whose curves are left out. An error names the file.
pub fn write_plots(cur: &Curriculum, reports: &[StageReport], dir: &Path) -> Result<(), PlotError> {
    for r in reports {
        let band = curve_band(&r.seeds, 5);
        if band.is_empty() {
            continue;
        }
        let drawn = r.seeds.iter().filter(|s| !s.curve.is_empty()).count();
        let label = if drawn == r.seeds.len() {
            format!("{} ({} seeds)", r.stage, drawn)
        } else {
            format!("{} ({drawn} of {} seeds)", r.stage, r.seeds.len())
        };
        let mut title = format!(
            "{} / {}: training success, IQM over seeds with 95% CI",
            cur.name, r.stage
        );
        if let Some(x) = excluded_seeds(&r.seeds) {
            title.push_str(&format!(" ({x} excluded: metrics.csv)"));
        }
        plot_bands(
            &[(label, band)],
            &title,
            &dir.join(format!("{}.svg", r.stage)),
        )?;
    }
    Ok(())
}

/// Which number `compare` looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Episodes to target (censored at the budget): lower is better.
    Episodes,
    /// Best greedy evaluation: higher is better.
    Greedy,
    /// The training success rate at the end: higher is better.
    Final,
}

impl Metric {
    pub fn parse(s: &str) -> Result<Metric, String> {
        match s {
            "episodes" => Ok(Metric::Episodes),
            "greedy" => Ok(Metric::Greedy),
            "final" => Ok(Metric::Final),
            _ => Err(format!("--metric {s}: one of episodes, greedy, final")),
        }
    }
    fn lower_is_better(&self) -> bool {
        *self == Metric::Episodes
    }
    fn values(&self, seeds: &[SeedResult]) -> Vec<f64> {
        seeds
            .iter()
            .filter(|r| r.outcome.as_deref() != Some("incomplete"))
            .filter_map(|r| match self {
                Metric::Episodes => Some(stats::censored(r.reached_at, r.budget)),
                Metric::Greedy => r.greedy_success,
                Metric::Final => r.final_success_rate,
            })
            .collect()
    }
    fn noun(&self) -> &'static str {
        match self {
            Metric::Episodes => "needs fewer episodes to reach its target than",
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
    #[error("--metric episodes: {label} has no `until`, so its episodes are its budget, not episodes to a target; compare --metric greedy or final, or give the stage an `until`")]
    NoTarget { label: String },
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
        if metric == Metric::Episodes && r.seeds.iter().any(|s| !s.has_target) {
            return Err(CompareError::NoTarget {
                label: label.to_string(),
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

/// `compare --plot`: both stages' IQM curves with their bands; the title names the
/// seeds whose curves are left out.
pub fn plot_comparison(
    c: &Comparison,
    a: &StageReport,
    b: &StageReport,
    path: &Path,
) -> Result<(), PlotError> {
    let mut title = format!("{} vs {} (IQM, 95% CI)", c.a, c.b);
    let left_out: Vec<String> = [(&c.a, a), (&c.b, b)]
        .iter()
        .filter_map(|(l, r)| excluded_seeds(&r.seeds).map(|x| format!("{l} {x}")))
        .collect();
    if !left_out.is_empty() {
        title.push_str(&format!("; excluded: {}", left_out.join(", ")));
    }
    plot_bands(
        &[
            (c.a.clone(), curve_band(&a.seeds, 5)),
            (c.b.clone(), curve_band(&b.seeds, 5)),
        ],
        &title,
        path,
    )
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
