//! Hyperparameter sweeps over one stage of a curriculum: a search space over the stage's
//! `agent.*`, `task.*` and `train.*` key paths, grid / random / Bayesian (Gaussian
//! process + expected improvement) samplers behind one trait, and a source of stage runs
//! for the pipeline's scheduler: the tuned stage's ancestors once, then each trial's
//! runs. No loop of its own trains anything. See docs/sweeps.md.
pub mod bayes;
pub mod output;
pub mod proposals;
pub mod sampler;
pub mod source;
pub mod space;
pub mod spec;

pub use source::SweepSource;
pub use spec::Sweep;

/// A sweep file rather than a curriculum: a top-level `space:` and no `stages:`.
pub fn is_sweep_file(path: &std::path::Path) -> bool {
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    let Ok(serde_yaml::Value::Mapping(m)) = serde_yaml::from_str::<serde_yaml::Value>(&text) else {
        return false;
    };
    m.contains_key("space") && !m.contains_key("stages")
}
