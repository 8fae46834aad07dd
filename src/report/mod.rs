//! `curriculum report` and `curriculum compare`: results across seeds.
//!
//! For each stage and seed the lock gives the episodes until `until` first held
//! (`reached_at`; a seed that never reached it counts at its budget), the best greedy
//! evaluation, wall time and steps; metrics.csv gives the learning curve. Statistics are
//! rliable's: IQM and median with 95% percentile-bootstrap CIs (2000 resamples, seeded),
//! and the probability of improvement between two stages.
pub mod stats;

use crate::checkpoint::WriteError;
pub use crate::metrics::PlotError;
use crate::pipeline::lock::{Lock, Outcome};
use crate::pipeline::runner::curriculum_dir;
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
}

/// The seeds of a curriculum: its `seeds:` list or `--seeds`, else its one seed.
pub fn seed_curricula(cur: &Curriculum, seeds: &[u64]) -> anyhow::Result<Vec<Curriculum>> {
    let list = if seeds.is_empty() {
        cur.seeds.clone()
    } else {
        seeds.to_vec()
    };
    if list.is_empty() {
        return Ok(vec![cur.clone()]);
    }
    list.iter()
        .map(|&s| cur.for_seed(s).map_err(crate::commands::bad_input))
        .collect()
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
        let current = crate::pipeline::runner::fingerprints(c)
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
    let curve = crate::metrics::read_csv(&dir.join(stage).join("metrics.csv"))
        .map(|rows| rows.iter().map(|r| r.success_rate).collect())
        .unwrap_or_default();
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
    }))
}

pub fn stage_report(curs: &[Curriculum], root: &Path, stage: &str) -> anyhow::Result<StageReport> {
    let mut seeds = Vec::new();
    for c in curs {
        if let Some(r) = seed_result(c, root, stage)? {
            seeds.push(r);
        }
    }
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
    Ok(StageReport {
        stage: stage.to_string(),
        finished: done.len(),
        reached: done.iter().filter(|r| r.reached_at.is_some()).count(),
        episodes_median: Estimate::of(&eps, stats::median, SEED),
        episodes_iqm: Estimate::of(&eps, stats::iqm, SEED + 1),
        greedy_mean: Estimate::of(&greedy, stats::mean, SEED + 2),
        greedy_iqm: Estimate::of(&greedy, stats::iqm, SEED + 3),
        seconds_mean: stats::mean(&secs),
        steps_per_second: steps as f64 / secs.iter().sum::<f64>().max(1e-9),
        seeds,
    })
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
                Some(x) => format!(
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
                ),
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

/// `report`: every train stage of the curriculum over its seeds; writes
/// `<dir>/report/<stage>.svg`. Returns the reports and the folder of the plots.
pub fn report(
    cur: &Curriculum,
    root: &Path,
    seeds: &[u64],
) -> anyhow::Result<(Vec<StageReport>, PathBuf)> {
    let curs = seed_curricula(cur, seeds)?;
    let out = root.join(&cur.name).join("report");
    let mut reports = Vec::new();
    for st in &cur.stages {
        if !matches!(st.kind, StageKind::Train { .. }) {
            continue;
        }
        let r = stage_report(&curs, root, &st.name)?;
        if r.seeds.is_empty() {
            continue;
        }
        let band = curve_band(&r.seeds, 5);
        if !band.is_empty() {
            plot_bands(
                &[(format!("{} ({} seeds)", st.name, r.seeds.len()), band)],
                &format!(
                    "{} / {}: training success, IQM over seeds with 95% CI",
                    cur.name, st.name
                ),
                &out.join(format!("{}.svg", st.name)),
            )?;
        }
        reports.push(r);
    }
    Ok((reports, out))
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

#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub metric: String,
    pub a_values: Vec<f64>,
    pub b_values: Vec<f64>,
    pub prob_improvement: Estimate,
    pub iqm_difference: Estimate,
    pub verdict: String,
}

pub fn compare(
    a_label: &str,
    a: &[SeedResult],
    b_label: &str,
    b: &[SeedResult],
    metric: Metric,
) -> Comparison {
    let (x, y) = (metric.values(a), metric.values(b));
    let lower = metric.lower_is_better();
    let p = stats::prob_improvement(&x, &y, lower);
    let (plo, phi) = stats::bootstrap_ci2(
        &x,
        &y,
        |u, v| stats::prob_improvement(u, v, lower),
        RESAMPLES,
        0.95,
        SEED,
    );
    let d = stats::iqm(&x) - stats::iqm(&y);
    let (dlo, dhi) = stats::bootstrap_ci2(
        &x,
        &y,
        |u, v| stats::iqm(u) - stats::iqm(v),
        RESAMPLES,
        0.95,
        SEED + 1,
    );
    let verdict = if x.is_empty() || y.is_empty() {
        format!("no finished seeds to compare ({} vs {})", x.len(), y.len())
    } else {
        let strength = if plo > 0.5 {
            "credibly"
        } else if phi < 0.5 {
            "credibly not"
        } else {
            "not distinguishably"
        };
        format!(
            "{a_label} {} {b_label} in {:.0}% of seed pairs (95% CI {:.0}-{:.0}%; {} seeds vs {}): {strength} better",
            metric.noun(),
            100.0 * p,
            100.0 * plo,
            100.0 * phi,
            x.len(),
            y.len()
        )
    };
    Comparison {
        a: a_label.to_string(),
        b: b_label.to_string(),
        metric: format!("{metric:?}").to_lowercase(),
        a_values: x,
        b_values: y,
        prob_improvement: Estimate {
            value: p,
            lo: plo,
            hi: phi,
        },
        iqm_difference: Estimate {
            value: d,
            lo: dlo,
            hi: dhi,
        },
        verdict,
    }
}

pub fn render_comparison(c: &Comparison) -> String {
    format!(
        "{} vs {} ({}):\n  {}: {:?}\n  {}: {:?}\n  P({} better) = {}\n  IQM difference ({} - {}) = {}\n{}\n",
        c.a,
        c.b,
        c.metric,
        c.a,
        c.a_values,
        c.b,
        c.b_values,
        c.a,
        c.prob_improvement.show(2),
        c.a,
        c.b,
        c.iqm_difference.show(2),
        c.verdict
    )
}
