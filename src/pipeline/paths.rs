//! Where a stage run lives: the folder layout, the guard that keeps one process per
//! folder, stale temp files, and the links that let a sweep trial's folder see the
//! ancestors it shares.
//!
//! Layout under `<checkpoints>/<curriculum>/`:
//! - a curriculum run with one seed: `<stage>/`;
//! - one seed of several: `seed-<n>/<stage>/`;
//! - a sweep trial: `sweeps/<sweep>/trial-<k>/[seed-<n>/]<stage>/`.
//!
//! Each of these folders holds `curriculum.lock`.
use super::run_id::RunId;
use super::spec::Curriculum;
use std::path::{Path, PathBuf};

/// `<root>/<name>/`, or the run's folder below it.
pub fn curriculum_dir(cur: &Curriculum, root: &Path) -> PathBuf {
    match cur.run.dir() {
        Some(d) => root.join(&cur.name).join(d),
        None => root.join(&cur.name),
    }
}

pub fn stage_dir(cur: &Curriculum, root: &Path, stage: &str) -> PathBuf {
    curriculum_dir(cur, root).join(stage)
}

pub fn lock_path(cur: &Curriculum, root: &Path) -> PathBuf {
    curriculum_dir(cur, root).join("curriculum.lock")
}

/// One process per folder at a time: an exclusive `flock` on `<dir>/<name>` (`.run.pid`,
/// `.sweep.pid`), taken atomically and released by the kernel when the process dies, so
/// neither a race between two starts nor a stale or forged file can let two runs in or
/// keep one out. The file also holds the holder's PID, for the message; it is removed
/// when the guard is dropped.
pub struct RunGuard {
    path: PathBuf,
    _file: std::fs::File,
}

impl RunGuard {
    /// The guard of a curriculum folder (`.run.pid`).
    pub fn acquire(dir: &Path) -> anyhow::Result<RunGuard> {
        RunGuard::acquire_file(&dir.join(".run.pid"), |pid| {
            format!(
                "{}: another `curriculum run` (pid {pid}) is training this curriculum; wait for it or stop it",
                dir.display()
            )
        })
    }

    /// Take the lock on `path`; `busy(pid)` is the exit-2 message when another process
    /// holds it.
    pub fn acquire_file(path: &Path, busy: impl Fn(&str) -> String) -> anyhow::Result<RunGuard> {
        use std::io::Write;
        use std::os::unix::fs::MetadataExt;
        let shown = |e: std::io::Error| anyhow::anyhow!("{}: {e}", path.display());
        // The file may be unlinked by its holder between our open and our lock; then the
        // lock we got is on a file no one else will see, so look again.
        for _ in 0..100 {
            let mut f = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(path)
                .map_err(shown)?;
            if fs2::FileExt::try_lock_exclusive(&f).is_err() {
                let holder = std::fs::read_to_string(path).unwrap_or_default();
                let pid = holder.split_whitespace().next().unwrap_or("?").to_string();
                return Err(crate::error::bad_input(busy(&pid)));
            }
            let same = std::fs::metadata(path)
                .ok()
                .zip(f.metadata().ok())
                .is_some_and(|(a, b)| a.ino() == b.ino() && a.dev() == b.dev());
            if !same {
                continue;
            }
            f.set_len(0).map_err(shown)?;
            writeln!(f, "{}", std::process::id()).map_err(shown)?;
            return Ok(RunGuard {
                path: path.to_path_buf(),
                _file: f,
            });
        }
        Err(anyhow::anyhow!(
            "{}: could not take the lock",
            path.display()
        ))
    }
}

impl Drop for RunGuard {
    fn drop(&mut self) {
        // Unlinked while still locked: a process that opened it meanwhile finds it
        // replaced and looks again (above).
        let _ = std::fs::remove_file(&self.path);
    }
}

/// A process holds the guard of this curriculum folder now.
pub fn run_active(dir: &Path) -> bool {
    let path = dir.join(".run.pid");
    match std::fs::File::open(&path) {
        Ok(f) => match fs2::FileExt::try_lock_shared(&f) {
            Ok(()) => {
                let _ = fs2::FileExt::unlock(&f);
                false
            }
            Err(_) => true,
        },
        Err(_) => false,
    }
}

/// Temp files (`.NAME.tmp-PID`) that a killed process left in `dir` and its stage
/// folders: removed when their PID is not a live process.
pub fn remove_stale_temp_files(dir: &Path) {
    let mut dirs = vec![dir.to_path_buf()];
    if let Ok(rd) = std::fs::read_dir(dir) {
        dirs.extend(rd.flatten().map(|e| e.path()).filter(|p| p.is_dir()));
    }
    for d in dirs {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(pid) = name
                .strip_prefix('.')
                .and_then(|n| n.rsplit_once(".tmp-"))
                .map(|(_, pid)| pid.to_string())
            else {
                continue;
            };
            let dead = pid.parse::<u32>().is_ok_and(|p| {
                p != std::process::id() && !Path::new(&format!("/proc/{p}")).exists()
            });
            if dead {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// Stages a run shares with another run of the same curriculum (a sweep trial's
/// ancestors, trained once in the base run's folder).
#[derive(Debug, Clone, PartialEq)]
pub struct Shared {
    /// The run that trains them.
    pub from: RunId,
    pub stages: Vec<String>,
}

/// Make `cur`'s folder see the shared stages: a relative symlink per stage folder, and
/// their lock entries copied from the other run's lock (refreshed every time, so a
/// rerun there makes the dependants here rerun as "parent checkpoint changed").
pub fn link_shared(cur: &Curriculum, shared: &Shared, root: &Path) -> anyhow::Result<()> {
    use super::lock::Lock;
    let dir = curriculum_dir(cur, root);
    std::fs::create_dir_all(&dir)?;
    // From this run's folder up to `<root>/<curriculum>/`, then down to the other's.
    let ups = cur.run.dir().map(|d| d.split('/').count()).unwrap_or(0);
    let mut rel = PathBuf::new();
    for _ in 0..ups {
        rel.push("..");
    }
    if let Some(d) = shared.from.dir() {
        rel.push(d);
    }
    let from_dir = match shared.from.dir() {
        Some(d) => root.join(&cur.name).join(d),
        None => root.join(&cur.name),
    };
    let other = Lock::load(&from_dir.join("curriculum.lock"))?;
    for a in &shared.stages {
        let link = dir.join(a);
        let target = rel.join(a);
        match std::fs::symlink_metadata(&link) {
            Ok(m) if m.file_type().is_symlink() => {
                if std::fs::read_link(&link)? != target {
                    std::fs::remove_file(&link)?;
                    std::os::unix::fs::symlink(&target, &link)?;
                }
            }
            Ok(_) => anyhow::bail!(
                "{}: a folder where a link to the shared stage `{a}` belongs; move it away",
                link.display()
            ),
            Err(_) => std::os::unix::fs::symlink(&target, &link)?,
        }
    }
    // Under the lock's file lock: this run's own job may be recording its stage.
    Lock::update(&dir.join("curriculum.lock"), |lock| {
        for a in &shared.stages {
            match other.stages.get(a) {
                Some(e) => {
                    lock.stages.insert(a.clone(), e.clone());
                }
                None => {
                    lock.stages.remove(a);
                }
            }
        }
        lock.curriculum = cur.name.clone();
        lock.format_version = crate::checkpoint::FORMAT_VERSION;
    })?;
    Ok(())
}
