//! The curriculum file as text: where a stage's key is (for messages), serde_yaml's
//! errors as located [`SpecError`]s, the nesting bound checked before parsing, and the
//! merge rule.
//!
//! serde_yaml 0.9 gives a location only with its errors, not with parsed values, so a
//! semantic error's line is found by scanning the text for the stage and its key.
//!
//! Merge rule: a train stage's `agent:` and `task:` are the file's `defaults` with the
//! stage's own values laid over them **key by key, recursively through maps**; a list or
//! a scalar in the stage replaces the default's whole value (`hidden: [64]` replaces
//! `[1024, 1024]`; `epsilon: {start: 0.2}` keeps the default `end`, `decay`, ...).
//! Stages do not inherit `agent`/`task` from their parent stage, only weights.
use super::types::{SpecError, MAX_DEPTH};

pub(super) struct Ctx<'a> {
    pub file: String,
    pub text: &'a str,
}

impl Ctx<'_> {
    pub fn err(
        &self,
        stage: Option<&str>,
        key: Option<&str>,
        message: impl Into<String>,
    ) -> SpecError {
        let line = stage
            .and_then(|s| self.find_line(s, key))
            .map(|l| l.to_string());
        SpecError {
            file: self.file.clone(),
            line,
            stage: stage.map(String::from),
            key: key.map(String::from),
            message: message.into(),
        }
    }

    /// Line of `stage:` under `stages:`, or of the first segment of `key` after it.
    pub fn find_line(&self, stage: &str, key: Option<&str>) -> Option<usize> {
        let lines: Vec<&str> = self.text.lines().collect();
        let start = lines
            .iter()
            .position(|l| l.trim_start().starts_with("stages:"))?;
        let pat = format!("{stage}:");
        let s = (start + 1..lines.len())
            .find(|&i| lines[i].trim_start().starts_with(&pat) && lines[i].starts_with(' '))?;
        let indent = lines[s].len() - lines[s].trim_start().len();
        let mut best = s;
        if let Some(key) = key {
            let mut from = s;
            for seg in key.split('.') {
                let seg = seg.split('[').next().unwrap_or(seg);
                let pat = format!("{seg}:");
                let found = (from..lines.len())
                    .take_while(|&i| {
                        i == s
                            || lines[i].trim().is_empty()
                            || lines[i].len() - lines[i].trim_start().len() > indent
                    })
                    .find(|&i| {
                        let t = lines[i].trim_start().trim_start_matches("- ");
                        t.starts_with(&pat)
                            || t.contains(&format!(" {pat}"))
                            || t.contains(&format!("{{{pat}"))
                            || t.contains(&format!(", {pat}"))
                    });
                match found {
                    Some(i) => {
                        best = i;
                        from = i;
                    }
                    None => break,
                }
            }
        }
        Some(best + 1)
    }
}

pub(super) fn yaml_error(file: &str, e: &serde_yaml::Error) -> SpecError {
    let line = e.location().map(|l| format!("{}:{}", l.line(), l.column()));
    // serde_yaml prefixes the path, e.g. "stages.x.agent: unknown field `lr2`, ...".
    let msg = e.to_string();
    let msg = match msg.rsplit_once(" at line ") {
        Some((m, _)) => m.to_string(),
        None => msg,
    };
    let (key, message) = match msg.split_once(": ") {
        Some((k, m)) if !k.contains(' ') => (Some(k.to_string()), m.to_string()),
        _ => (None, msg),
    };
    let (stage, key) = match key.as_deref().and_then(|k| k.strip_prefix("stages.")) {
        Some(rest) => match rest.split_once('.') {
            Some((s, k)) => (Some(s.to_string()), Some(k.to_string())),
            None => (Some(rest.to_string()), None),
        },
        None => (None, key),
    };
    SpecError {
        file: file.to_string(),
        line,
        stage,
        key,
        message,
    }
}

/// Deep-merge `over` onto `base`: maps merge key by key, anything else replaces.
pub fn merge(base: &mut serde_yaml::Value, over: &serde_yaml::Value) {
    match (base, over) {
        (serde_yaml::Value::Mapping(b), serde_yaml::Value::Mapping(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(bv) => merge(bv, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

pub(super) fn merged<T: serde::de::DeserializeOwned>(
    base: &Option<serde_yaml::Value>,
    over: &Option<serde_yaml::Value>,
) -> Result<T, serde_yaml::Error> {
    let mut v = base
        .clone()
        .unwrap_or(serde_yaml::Value::Mapping(Default::default()));
    if let Some(o) = over {
        merge(&mut v, o);
    }
    if v.is_null() {
        v = serde_yaml::Value::Mapping(Default::default());
    }
    serde_yaml::from_value(v)
}

/// The deepest nesting of flow brackets, and the line where it first exceeds `MAX_DEPTH`.
pub(super) fn too_deep(text: &str) -> Option<usize> {
    let (mut depth, mut line) = (0usize, 1usize);
    let mut indent_levels: Vec<usize> = Vec::new();
    let mut at_line_start = true;
    let mut col = 0usize;
    let mut in_comment = false;
    let mut prev = ' ';
    for c in text.chars() {
        let before = std::mem::replace(&mut prev, c);
        match c {
            '\n' => {
                line += 1;
                at_line_start = true;
                in_comment = false;
                col = 0;
                continue;
            }
            _ if in_comment => continue,
            '#' if before.is_whitespace() => {
                in_comment = true;
                continue;
            }
            ' ' | '-' if at_line_start => {
                col += 1;
                continue;
            }
            _ => {}
        }
        if at_line_start {
            at_line_start = false;
            // Block nesting: the number of distinct indentation levels open.
            while indent_levels.last().is_some_and(|&l| l >= col) {
                indent_levels.pop();
            }
            indent_levels.push(col);
            if indent_levels.len() + depth > MAX_DEPTH {
                return Some(line);
            }
        }
        match c {
            '[' | '{' => {
                depth += 1;
                if depth + indent_levels.len() > MAX_DEPTH {
                    return Some(line);
                }
            }
            ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    None
}
