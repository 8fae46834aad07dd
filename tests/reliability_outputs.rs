//! Every output file is written whole or not at all. On a small tmpfs filled to several
//! levels, each kind of output (render's GIF, PNG contact sheet, APNG and MP4, the
//! `render --model` PNG, `eval --record`'s GIFs, `compare --plot` and `report` SVGs,
//! a sweep's trials.csv, best.yaml and sweep.svg) either appears whole or fails with
//! exit 2 and a message naming the file, and then nothing is under its name and no temp
//! file is left. A plot whose path is a folder, a device (/dev/full) or in a read-only
//! folder is refused the same way. (`report` and `compare` print their tables and JSON
//! to stdout: they write no other file.)
//!
//! Needs root to mount a tmpfs; skipped with a message elsewhere.
mod common;
use common::cli;
use std::path::{Path, PathBuf};
use std::process::Command;

const CKPT: &str = "checkpoints/examples/mpl_e8_simultaneous.safetensors";

/// A tmpfs of `size` mounted under a temp folder, unmounted on drop.
struct Tmpfs {
    path: PathBuf,
    _base: tempfile::TempDir,
}

impl Tmpfs {
    fn mount(size: &str) -> Option<Tmpfs> {
        let base = tempfile::tempdir().unwrap();
        let path = base.path().join("small");
        std::fs::create_dir(&path).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&path)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("SKIPPED: cannot mount a tmpfs here (needs root)");
            return None;
        }
        Some(Tmpfs { path, _base: base })
    }

    /// Fill it but for `headroom` bytes (`None`: empty it).
    fn fill(&self, headroom: Option<u64>) {
        let filler = self.path.join("filler");
        let _ = std::fs::remove_file(&filler);
        let Some(room) = headroom else {
            return;
        };
        let out = Command::new("df")
            .args(["-B1", "--output=avail"])
            .arg(&self.path)
            .output()
            .unwrap();
        let free: u64 = String::from_utf8_lossy(&out.stdout)
            .lines()
            .nth(1)
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        let _ = std::fs::write(&filler, vec![0u8; free.saturating_sub(room) as usize]);
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.path).status();
    }
}

/// Fill levels: no room at all, a few KB, tens of KB, and an empty filesystem.
const LEVELS: [Option<u64>; 5] = [Some(0), Some(4 << 10), Some(24 << 10), Some(96 << 10), None];

/// Temp files (`.NAME.tmp-PID`) left anywhere under `dir`.
fn temp_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() && !p.is_symlink() {
                out.extend(temp_files(&p));
            } else if e.file_name().to_string_lossy().contains(".tmp-") {
                out.push(p);
            }
        }
    }
    out
}

/// Run `args` at each fill level; a failure must be exit 2 naming `named` with nothing
/// at `out`, a success must leave `out` whole (`whole` says so). Both must happen.
fn at_every_level(
    fs: &Tmpfs,
    what: &str,
    args: &[&str],
    out: &Path,
    named: &str,
    before: &dyn Fn(),
    whole: &dyn Fn(&Path) -> bool,
) {
    let (mut failed, mut written) = (0, 0);
    for level in LEVELS {
        before();
        let _ = std::fs::remove_file(out);
        fs.fill(level);
        let (code, text) = cli(args);
        assert!(!text.contains("panicked"), "{what} at {level:?}: {text}");
        if code == 0 {
            assert!(
                whole(out),
                "{what} at {level:?}: {} is not whole\n{text}",
                out.display()
            );
            written += 1;
        } else {
            assert_eq!(code, 2, "{what} at {level:?}: {text}");
            assert!(
                text.contains(named),
                "{what} at {level:?}: the message names {named}: {text}"
            );
            assert!(
                !out.exists(),
                "{what} at {level:?}: a partial {} is left",
                out.display()
            );
            assert!(
                !text.contains("\nwrote ") && !text.starts_with("wrote "),
                "{what}: claims a file it did not write: {text}"
            );
            failed += 1;
        }
        let left = temp_files(&fs.path);
        assert!(
            left.is_empty(),
            "{what} at {level:?}: temp files left: {left:?}"
        );
    }
    assert!(failed > 0, "{what}: some fill level must make it fail");
    assert!(written > 0, "{what}: an empty filesystem must let it write");
}

fn gif_whole(p: &Path) -> bool {
    let Ok(f) = std::fs::File::open(p) else {
        return false;
    };
    let Ok(mut dec) = gif::DecodeOptions::new().read_info(f) else {
        return false;
    };
    let mut frames = 0;
    loop {
        match dec.read_next_frame() {
            Ok(Some(_)) => frames += 1,
            Ok(None) => return frames > 0,
            Err(_) => return false,
        }
    }
}

fn png_whole(p: &Path) -> bool {
    let Ok(f) = std::fs::File::open(p) else {
        return false;
    };
    let Ok(mut r) = png::Decoder::new(f).read_info() else {
        return false;
    };
    let mut buf = vec![0; r.output_buffer_size()];
    let mut frames = 0;
    while r.next_frame(&mut buf).is_ok() {
        frames += 1;
        if !r.info().is_animated() {
            break;
        }
    }
    frames > 0 && r.finish().is_ok()
}

fn mp4_whole(p: &Path) -> bool {
    Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=nb_read_frames", "-of", "csv=p=0"])
        .arg(p)
        .output()
        .is_ok_and(|o| {
            o.status.success()
                && String::from_utf8_lossy(&o.stdout)
                    .trim()
                    .parse::<u32>()
                    .is_ok_and(|n| n > 0)
        })
}

fn svg_whole(p: &Path) -> bool {
    std::fs::read_to_string(p).is_ok_and(|s| s.trim_end().ends_with("</svg>"))
}

#[test]
fn rendered_files_on_a_full_disk_are_whole_or_absent() {
    let Some(fs) = Tmpfs::mount("2m") else {
        return;
    };
    let ck = Path::new(env!("CARGO_MANIFEST_DIR")).join(CKPT);
    let ck = ck.to_str().unwrap();
    let have_ffmpeg = Command::new("ffmpeg").arg("-version").output().is_ok()
        && Command::new("ffprobe").arg("-version").output().is_ok();
    let nothing = || {};
    for (ext, whole) in [
        ("gif", &gif_whole as &dyn Fn(&Path) -> bool),
        ("png", &png_whole),
        ("apng", &png_whole),
        ("mp4", &mp4_whole),
    ] {
        if ext == "mp4" && !have_ffmpeg {
            eprintln!("ffmpeg/ffprobe not installed: the .mp4 case is skipped");
            continue;
        }
        let out = fs.path.join(format!("x.{ext}"));
        let o = out.to_str().unwrap();
        let args = [
            "render", ck, "--out", o, "--steps", "12", "--every", "1", "--size", "160x120",
        ];
        at_every_level(&fs, ext, &args, &out, o, &nothing, whole);
    }
    // render --model: one PNG of three views.
    let out = fs.path.join("hand.png");
    let o = out.to_str().unwrap();
    let args = [
        "render", "--model", "gripper", "--out", o, "--size", "160x120",
    ];
    at_every_level(&fs, "--model", &args, &out, o, &nothing, &png_whole);
    // eval --record: one GIF per episode, 480x360.
    let rec = fs.path.join("rec");
    let gif = rec.join("episode_1.gif");
    let r = rec.to_str().unwrap();
    let args = ["eval", ck, "--episodes", "1", "--steps", "6", "--record", r];
    at_every_level(&fs, "--record", &args, &gif, r, &nothing, &gif_whole);
}

const SEEDED: &str = r#"name: seeded
hand: gripper
seeds: [1, 2, 3]
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 500},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  one:
    fingers: [claw_left]
    train: {episodes: 12, until: {success_rate: 0.9, window: 5}}
"#;

const TINY: &str = r#"name: tinysweep
hand: gripper
seed: 3
defaults:
  agent: {hidden: [16], batch: 8, learning_starts: 10, replay: {capacity: 500},
          epsilon: {over_episodes: 5}}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 20}
stages:
  tuned:
    fingers: [claw_left]
    train: {episodes: 4, until: {success_rate: 0.9, window: 2}}
"#;

const SWEEP: &str = "name: lr\nbase: tiny.yaml\nstage: tuned\nmethod: random\ntrials: 3\nseed: 4\n\
                     objective: episodes\nspace:\n  agent.lr: {log_uniform: [0.0001, 0.01]}\n";

#[test]
fn plots_and_sweep_tables_on_a_full_disk_are_whole_or_absent() {
    let Some(fs) = Tmpfs::mount("2m") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("seeded.yaml");
    std::fs::write(&file, SEEDED).unwrap();
    let (f, ck) = (file.to_str().unwrap(), dir.path().join("ck"));
    let (code, text) = cli(&["run", f, "--checkpoints", ck.to_str().unwrap()]);
    assert!(code == 0 || code == 3, "{text}");

    // compare --plot, the checkpoints elsewhere.
    let out = fs.path.join("cmp.svg");
    let o = out.to_str().unwrap();
    let (a, c) = (format!("{f}:one"), ck.to_str().unwrap().to_string());
    let args = [
        "compare",
        &a,
        &a,
        "--metric",
        "final",
        "--checkpoints",
        &c,
        "--plot",
        o,
    ];
    at_every_level(&fs, "compare --plot", &args, &out, o, &|| {}, &svg_whole);

    // report: its plots go next to the checkpoints, so those are copied onto the tmpfs.
    let small_ck = fs.path.join("ck");
    let status = Command::new("cp")
        .arg("-a")
        .arg(&ck)
        .arg(&small_ck)
        .status()
        .unwrap();
    assert!(status.success());
    let report_dir = small_ck.join("seeded/report");
    let out = report_dir.join("one.svg");
    let (sc, o) = (small_ck.to_str().unwrap(), out.to_str().unwrap());
    let args = ["report", f, "--checkpoints", sc];
    let clear = || {
        let _ = std::fs::remove_dir_all(&report_dir);
    };
    at_every_level(&fs, "report", &args, &out, o, &clear, &svg_whole);
    let args = ["report", f, "--checkpoints", sc, "--json"];
    at_every_level(&fs, "report --json", &args, &out, o, &clear, &svg_whole);
    let _ = std::fs::remove_dir_all(&small_ck);

    // A sweep's tables and plot, written where a full disk meets them.
    use curriculum::sweep::{output, proposals::Proposals, Sweep};
    std::fs::write(dir.path().join("tiny.yaml"), TINY).unwrap();
    let sfile = dir.path().join("lr.yaml");
    std::fs::write(&sfile, SWEEP).unwrap();
    let (code, text) = cli(&["sweep", sfile.to_str().unwrap(), "--checkpoints", &c]);
    assert_eq!(code, 0, "{text}");
    let sw = Sweep::load(&sfile).unwrap();
    let results = output::collect(&sw, &ck, &Proposals::load(&sw, &ck).unwrap()).unwrap();
    let names = ["trials.csv", "best.yaml", "sweep.svg"];
    let reference: Vec<Vec<u8>> = names
        .iter()
        .map(|n| std::fs::read(sw.dir(&ck).join(n)).unwrap())
        .collect();
    let sdir = sw.dir(&fs.path);
    let (mut failed, mut written) = (0, 0);
    for level in LEVELS {
        let _ = std::fs::remove_dir_all(fs.path.join("tinysweep"));
        fs.fill(level);
        match output::write_all(&sw, &fs.path, &results) {
            Ok(()) => written += 1,
            Err(e) => {
                let m = e.to_string();
                assert!(
                    m.contains(sdir.to_str().unwrap()) && names.iter().any(|n| m.contains(n)),
                    "the message names the file: {m}"
                );
                failed += 1;
            }
        }
        // Each file is there whole (as written with room to spare) or not at all.
        for (n, want) in names.iter().zip(&reference) {
            if let Ok(got) = std::fs::read(sdir.join(n)) {
                assert_eq!(&got, want, "{n} at {level:?} is not whole");
            }
        }
        assert!(temp_files(&fs.path).is_empty(), "temp files at {level:?}");
    }
    assert!(
        failed > 0 && written > 0,
        "{failed} failed, {written} written"
    );
}

#[test]
fn a_plot_that_cannot_be_written_is_exit_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("seeded.yaml");
    std::fs::write(&file, SEEDED.replace("seeds: [1, 2, 3]", "seeds: [1]")).unwrap();
    let (f, ck) = (file.to_str().unwrap(), dir.path().join("ck"));
    let c = ck.to_str().unwrap();
    let (code, text) = cli(&["run", f, "--checkpoints", c]);
    assert!(code == 0 || code == 3, "{text}");
    let a = format!("{f}:one");
    let compare = |plot: &Path| {
        cli(&[
            "compare",
            &a,
            &a,
            "--metric",
            "final",
            "--checkpoints",
            c,
            "--plot",
            plot.to_str().unwrap(),
        ])
    };
    // A folder in its place: refused, the folder untouched.
    let folder = dir.path().join("plot.svg");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("keep"), b"x").unwrap();
    let (code, text) = compare(&folder);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains(folder.to_str().unwrap()) && text.contains("not a regular file"),
        "{text}"
    );
    assert!(folder.join("keep").exists());
    // A device: never replaced.
    let (code, text) = compare(Path::new("/dev/full"));
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("/dev/full"), "{text}");
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/full")
        .unwrap()
        .file_type()
        .is_char_device());
    // report's plot folder taken by a file: named.
    let report_dir = ck.join("seeded/report");
    std::fs::create_dir_all(&report_dir).unwrap();
    std::fs::create_dir(report_dir.join("one.svg")).unwrap();
    let (code, text) = cli(&["report", f, "--checkpoints", c]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("report/one.svg"), "{text}");
    // A read-only folder (a read-only mount: root writes through permission bits).
    let Some(fs) = Tmpfs::mount("1m") else {
        return;
    };
    let ro = Command::new("mount")
        .args(["-o", "remount,ro"])
        .arg(&fs.path)
        .status()
        .unwrap();
    assert!(ro.success());
    let out = fs.path.join("plot.svg");
    let (code, text) = compare(&out);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains(out.to_str().unwrap()) && text.contains("Read-only"),
        "{text}"
    );
    // render's outputs the same way: a folder, and a name that leads to a device.
    let ck = Path::new(env!("CARGO_MANIFEST_DIR")).join(CKPT);
    let gif_folder = dir.path().join("folder.gif");
    std::fs::create_dir(&gif_folder).unwrap();
    let device = dir.path().join("device.gif");
    std::os::unix::fs::symlink("/dev/full", &device).unwrap();
    for out in [&gif_folder, &device] {
        let (code, text) = cli(&[
            "render",
            ck.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--steps",
            "2",
        ]);
        assert_eq!(code, 2, "{text}");
        assert!(
            text.contains(out.to_str().unwrap()) && text.contains("not a regular file"),
            "{text}"
        );
    }
    assert!(gif_folder.is_dir() && device.is_symlink());
    assert!(std::fs::metadata("/dev/full")
        .unwrap()
        .file_type()
        .is_char_device());
}
