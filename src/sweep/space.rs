//! The search space: one distribution per key path of the tuned stage.
//!
//! Samplers work in the unit cube `[0, 1]^d`, one coordinate per parameter; `decode`
//! turns a point into the values written into the stage. Keeping the samplers in the
//! cube lets the Gaussian process see every parameter on the same scale (a log-uniform
//! learning rate is uniform in its coordinate).
use serde::Serialize;

/// How one parameter is drawn, as written in the sweep file.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Dist {
    /// A real number uniform in `[lo, hi]`.
    Uniform([f64; 2]),
    /// A positive real number whose logarithm is uniform: `lo * (hi/lo)^u`.
    LogUniform([f64; 2]),
    /// A whole number uniform in `lo..=hi`.
    IntUniform([i64; 2]),
    /// One of the listed YAML values (numbers, lists, strings, maps).
    Choice(Vec<serde_yaml::Value>),
    /// The values a grid search enumerates (random and bayes treat it as a choice).
    Grid(Vec<serde_yaml::Value>),
}

/// Numbers beyond this are taken for a typo, not a setting.
pub const ABSURD: f64 = 1e12;
/// The most values one `choice`/`grid` may list.
pub const MAX_VALUES: usize = 1000;

impl Dist {
    /// Read `{uniform: [lo, hi]}`, `{log_uniform: ..}`, `{int_uniform: ..}`,
    /// `{choice: [..]}` or `{grid: [..]}`.
    pub fn from_value(v: &serde_yaml::Value) -> Result<Dist, String> {
        const KINDS: &str = "uniform, log_uniform, int_uniform, choice or grid";
        let m = match v {
            serde_yaml::Value::Mapping(m) if m.len() == 1 => m,
            _ => {
                return Err(format!(
                    "give one distribution as a one-key map: {{KIND: ...}} with KIND {KINDS}"
                ))
            }
        };
        let (k, x) = m.iter().next().expect("one entry");
        let kind = k.as_str().unwrap_or_default();
        let pair = |what: &str| -> Result<[f64; 2], String> {
            serde_yaml::from_value::<[f64; 2]>(x.clone())
                .map_err(|e| format!("{kind}: give [low, high] {what} ({e})"))
        };
        match kind {
            "uniform" => Ok(Dist::Uniform(pair("numbers")?)),
            "log_uniform" => Ok(Dist::LogUniform(pair("numbers")?)),
            "int_uniform" => serde_yaml::from_value::<[i64; 2]>(x.clone())
                .map(Dist::IntUniform)
                .map_err(|e| format!("int_uniform: give [low, high] whole numbers ({e})")),
            "choice" | "grid" => {
                let list = serde_yaml::from_value::<Vec<serde_yaml::Value>>(x.clone())
                    .map_err(|e| format!("{kind}: give a list of values ({e})"))?;
                Ok(if kind == "grid" {
                    Dist::Grid(list)
                } else {
                    Dist::Choice(list)
                })
            }
            other => Err(format!("unknown distribution `{other}`: use {KINDS}")),
        }
    }

    /// Why the distribution cannot be drawn from, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        let finite = |x: f64| x.is_finite() && x.abs() < ABSURD;
        match self {
            Dist::Uniform([lo, hi]) | Dist::LogUniform([lo, hi]) => {
                if !finite(*lo) || !finite(*hi) {
                    return Err(format!(
                        "bounds [{lo}, {hi}] must be finite numbers below {ABSURD:e} in size"
                    ));
                }
                if lo >= hi {
                    return Err(format!("empty range: low {lo} is not below high {hi}"));
                }
                if matches!(self, Dist::LogUniform(_)) && *lo <= 0.0 {
                    return Err(format!(
                        "log_uniform needs positive bounds (got low {lo}); use uniform"
                    ));
                }
                Ok(())
            }
            Dist::IntUniform([lo, hi]) => {
                if lo > hi {
                    return Err(format!("empty range: low {lo} is above high {hi}"));
                }
                if (*lo as f64).abs() >= ABSURD || (*hi as f64).abs() >= ABSURD {
                    return Err(format!("bounds [{lo}, {hi}] are absurdly large"));
                }
                Ok(())
            }
            Dist::Choice(v) | Dist::Grid(v) => {
                if v.is_empty() {
                    return Err("lists no values".into());
                }
                if v.len() > MAX_VALUES {
                    return Err(format!("lists {} values (at most {MAX_VALUES})", v.len()));
                }
                for x in v {
                    if let Some(f) = x.as_f64() {
                        if !finite(f) {
                            return Err(format!(
                                "value {f} is not a finite number below {ABSURD:e} in size"
                            ));
                        }
                    }
                }
                Ok(())
            }
        }
    }

    /// Values to try when validating: both ends and the middle, or every listed value.
    pub fn probes(&self) -> Vec<serde_yaml::Value> {
        match self {
            Dist::Choice(v) | Dist::Grid(v) => v.clone(),
            _ => [0.0, 0.5, 1.0].iter().map(|&u| self.decode(u)).collect(),
        }
    }

    /// The number of distinct values, for the discrete kinds.
    pub fn levels(&self) -> Option<usize> {
        match self {
            Dist::Choice(v) | Dist::Grid(v) => Some(v.len()),
            Dist::IntUniform([lo, hi]) => Some((hi - lo + 1) as usize),
            _ => None,
        }
    }

    /// The value at coordinate `u` in `[0, 1]` (clamped).
    pub fn decode(&self, u: f64) -> serde_yaml::Value {
        let u = if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            0.5
        };
        let index = |n: usize| ((u * n as f64).floor() as usize).min(n - 1);
        match self {
            Dist::Uniform([lo, hi]) => (lo + u * (hi - lo)).into(),
            // exp(ln lo + u (ln hi - ln lo)), clamped against rounding at the ends.
            Dist::LogUniform([lo, hi]) => (lo.ln() + u * (hi.ln() - lo.ln()))
                .exp()
                .clamp(*lo, *hi)
                .into(),
            Dist::IntUniform([lo, hi]) => {
                let n = (hi - lo + 1) as usize;
                (lo + index(n) as i64).into()
            }
            Dist::Choice(v) | Dist::Grid(v) => v[index(v.len())].clone(),
        }
    }

    /// The centre of level `i`'s cell in the cube (for grids).
    pub fn level_coordinate(i: usize, n: usize) -> f64 {
        (i as f64 + 0.5) / n as f64
    }

    /// Where a value lies on the parameter's axis, for plots: the number itself, or a
    /// choice's index.
    pub fn axis_value(&self, u: f64) -> f64 {
        match self {
            Dist::Choice(v) | Dist::Grid(v) => {
                let n = v.len();
                ((u.clamp(0.0, 1.0) * n as f64).floor() as usize).min(n - 1) as f64
            }
            _ => self.decode(u).as_f64().unwrap_or(f64::NAN),
        }
    }

    pub fn is_log(&self) -> bool {
        matches!(self, Dist::LogUniform(_))
    }
}

/// One parameter: a key path of the tuned stage (`agent.lr`) and its distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub path: String,
    pub dist: Dist,
}

/// The parameters, in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Space {
    pub params: Vec<Param>,
}

impl Space {
    /// Values of the parameters as `agent.lr=0.0003 agent.epsilon.over_episodes=250`.
    pub fn show(&self, values: &[serde_yaml::Value]) -> String {
        self.params
            .iter()
            .zip(values)
            .map(|(p, v)| format!("{}={}", p.path, show_value(v)))
            .collect::<Vec<_>>()
            .join(" ")
    }

    pub fn dims(&self) -> usize {
        self.params.len()
    }

    /// The values of a point, in parameter order.
    pub fn decode(&self, point: &[f64]) -> Vec<serde_yaml::Value> {
        self.params
            .iter()
            .zip(point)
            .map(|(p, &u)| p.dist.decode(u))
            .collect()
    }

    /// The number of grid points: the product of every parameter's level count; None if
    /// a parameter is continuous or the product overflows.
    pub fn grid_size(&self) -> Option<usize> {
        self.params
            .iter()
            .try_fold(1usize, |acc, p| acc.checked_mul(p.dist.levels()?))
    }

    /// Grid point `k` in row-major order (the last parameter changes fastest); None past
    /// the end.
    pub fn grid_point(&self, k: usize) -> Option<Vec<f64>> {
        if k >= self.grid_size()? {
            return None;
        }
        let mut rest = k;
        let mut out = vec![0.0; self.dims()];
        for (i, p) in self.params.iter().enumerate().rev() {
            let n = p.dist.levels().expect("discrete");
            out[i] = Dist::level_coordinate(rest % n, n);
            rest /= n;
        }
        Some(out)
    }
}

/// A YAML value on one line, for tables and CSV (`[128, 128]`, `0.0003`).
pub fn show_value(v: &serde_yaml::Value) -> String {
    match v {
        serde_yaml::Value::Number(n) => match n.as_f64() {
            Some(f) if n.is_f64() => format_number(f),
            _ => n.to_string(),
        },
        serde_yaml::Value::String(s) => s.clone(),
        serde_yaml::Value::Bool(b) => b.to_string(),
        serde_yaml::Value::Null => "null".into(),
        serde_yaml::Value::Sequence(s) => {
            format!(
                "[{}]",
                s.iter().map(show_value).collect::<Vec<_>>().join(", ")
            )
        }
        other => serde_json::to_string(other).unwrap_or_default(),
    }
}

/// Four significant digits, in the shorter of plain and scientific form.
pub fn format_number(f: f64) -> String {
    if f == 0.0 || !f.is_finite() {
        return f.to_string();
    }
    let mag = f.abs().log10().floor() as i32;
    if (-3..5).contains(&mag) {
        let decimals = (3 - mag).max(0) as usize;
        let s = format!("{f:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{f:.3e}")
    }
}
