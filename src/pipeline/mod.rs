//! The curriculum pipeline: spec (YAML), DAG, runner, lock file.

/// `curriculum inspect DIR`: one row per stage (filled in by the runner's lock file).
pub fn inspect_dir(dir: &std::path::Path, _json: bool) -> anyhow::Result<i32> {
    anyhow::bail!("{}: inspecting a curriculum folder needs its curriculum.lock (not written yet)", dir.display())
}
