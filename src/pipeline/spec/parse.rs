//! Reading a curriculum file: a bounded read, the YAML, the checks of every key, then
//! every stage resolved in dependency order into a [`Curriculum`]. Nothing is written.
//! Errors name the file, line and column (serde_yaml's location, or the stage's line for
//! semantic checks), the stage and the key.
use super::check;
use super::resolve::Resolver;
use super::text::{too_deep, yaml_error, Ctx};
use super::types::{Curriculum, FileSpec, SpecError, MAX_DEPTH, MAX_FILE_BYTES};
use crate::pipeline::run_id::RunId;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The same file with agent/task sections kept as raw YAML for the key-by-key merge.
#[derive(Debug, Deserialize)]
pub(super) struct RawFile {
    #[serde(default)]
    pub defaults: RawSections,
    pub stages: BTreeMap<String, RawSections>,
}

#[derive(Debug, Default, Deserialize)]
pub(super) struct RawSections {
    #[serde(default)]
    pub agent: Option<serde_yaml::Value>,
    #[serde(default)]
    pub task: Option<serde_yaml::Value>,
}

/// Read, parse and validate a curriculum file. Nothing is written.
pub fn load(path: &Path) -> Result<Curriculum, SpecError> {
    load_with_seed(path, None)
}

/// As `load`, with the curriculum seed overridden (`run --seed`).
pub fn load_with_seed(path: &Path, seed: Option<u64>) -> Result<Curriculum, SpecError> {
    let file = path.display().to_string();
    let fail = |line: Option<String>, message: String| SpecError {
        file: file.clone(),
        line,
        stage: None,
        key: None,
        message,
    };
    // Bounded before reading: a curriculum is a few KB.
    let len = std::fs::metadata(path)
        .map_err(|e| fail(None, format!("cannot read: {e}")))?
        .len();
    if len > MAX_FILE_BYTES {
        return Err(fail(
            None,
            format!("{len} bytes is too large for a curriculum file (at most {MAX_FILE_BYTES})"),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| fail(None, format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        fail(
            Some(line.to_string()),
            format!("not UTF-8 text (invalid byte at offset {at}); is this a curriculum file?"),
        )
    })?;
    parse_with_seed(&text, &file, seed)
}

/// Parse and validate curriculum text; `file` is used in messages.
pub fn parse(text: &str, file: &str) -> Result<Curriculum, SpecError> {
    parse_with_seed(text, file, None)
}

fn parse_with_seed(
    text: &str,
    file: &str,
    seed_override: Option<u64>,
) -> Result<Curriculum, SpecError> {
    let ctx = Ctx {
        file: file.to_string(),
        text,
    };
    bounded(&ctx)?;
    let (mut spec, raw) = read_yaml(&ctx)?;
    if let Some(s) = seed_override {
        spec.seed = s;
    }
    let hand = check::file_keys(&ctx, &spec)?;
    for (name, s) in spec.stages.iter() {
        check::stage_keys(&ctx, &spec, name, s)?;
    }
    let order = check::dependency_order(&ctx, &spec)?;
    let stages = Resolver::new(&ctx, &spec, &raw, &hand).resolve_all(&order)?;
    let order = order
        .iter()
        .map(|n| stages.iter().position(|s| &s.name == n).expect("resolved"))
        .collect();
    Ok(Curriculum {
        name: spec.name,
        path: PathBuf::from(file),
        hand,
        seed: spec.seed,
        seeds: spec.seeds.clone().unwrap_or_default(),
        run: RunId::default(),
        stages,
        order,
        executor: spec.executor,
    })
}

/// The size and nesting bounds, checked before the YAML parser sees the text.
fn bounded(ctx: &Ctx) -> Result<(), SpecError> {
    if ctx.text.len() as u64 > MAX_FILE_BYTES {
        return Err(ctx.err(
            None,
            None,
            format!("too large for a curriculum (at most {MAX_FILE_BYTES} bytes)"),
        ));
    }
    if let Some(line) = too_deep(ctx.text) {
        return Err(SpecError {
            file: ctx.file.clone(),
            line: Some(line.to_string()),
            stage: None,
            key: None,
            message: format!("nested more than {MAX_DEPTH} levels deep; a curriculum needs a few"),
        });
    }
    Ok(())
}

/// The file's typed view, and its `agent`/`task` sections as raw YAML for the merge.
/// The text is scanned once into a YAML value and both views come from it; only on an
/// error is the text parsed again, for serde_yaml's line and column.
fn read_yaml(ctx: &Ctx) -> Result<(FileSpec, RawFile), SpecError> {
    let (text, file) = (ctx.text, ctx.file.as_str());
    let value: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| yaml_error(file, &e))?;
    let spec: FileSpec = match FileSpec::deserialize(value.clone()) {
        Ok(s) => s,
        Err(_) => serde_yaml::from_str::<FileSpec>(text).map_err(|e| yaml_error(file, &e))?,
    };
    let raw: RawFile = match RawFile::deserialize(value) {
        Ok(r) => r,
        Err(_) => serde_yaml::from_str(text).map_err(|e| yaml_error(file, &e))?,
    };
    Ok((spec, raw))
}

impl Curriculum {
    /// This curriculum for one seed of a multi-seed run (stage seeds derive from it; the
    /// stages live under `seed-<n>/`).
    pub fn for_seed(&self, seed: u64) -> Result<Curriculum, SpecError> {
        let mut c = load_with_seed(&self.path, Some(seed))?;
        c.seeds = self.seeds.clone();
        c.run = RunId::seed(seed);
        Ok(c)
    }
}
