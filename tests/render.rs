//! Offscreen rendering: a real checkpoint's first frame shows the object where
//! the camera math puts it, GIFs decode with the frames the episode should have, the
//! hand-model sheet has three views, and bad output paths or sizes exit 2 without a panic.
//! Needs OSMesa (`apt-get install -y libosmesa6-dev`, as README.md and .ci/run do).
use curriculum::env::Env;
use curriculum::mujoco::{gl_available, Camera, Renderer, RgbImage};
use curriculum::render::CameraPreset;
use std::path::{Path, PathBuf};
use std::process::Command;

const CKPT: &str = "checkpoints/examples/mpl_e8_simultaneous.safetensors";

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_curriculum"))
}

fn run(args: &[&str]) -> (Option<i32>, String) {
    let o = bin().args(args).output().unwrap();
    (
        o.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

fn ckpt() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(CKPT)
}

/// The shipped checkpoint's first 10 steps, every 2nd rendered (6 frames) at 160x120, to
/// `out`, with `extra` arguments.
fn render_short(out: &Path, extra: &[&str]) -> (Option<i32>, String) {
    let (ck, out) = (ckpt(), out.to_str().unwrap().to_string());
    let mut args = vec![
        "render",
        ck.to_str().unwrap(),
        "--out",
        &out,
        "--steps",
        "10",
        "--every",
        "2",
        "--size",
        "160x120",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

/// The object's colour in models/mpl_hand.xml is rgba 0.2 0.5 0.9: lit or shaded, blue
/// clearly dominates red, and green sits between them.
fn object_coloured(p: [u8; 3]) -> bool {
    let [r, g, b] = p.map(|v| v as i32);
    b > 40 && b > r + 30 && b > g + 10 && g > r
}

/// Where the free camera puts world point `p` in a `w x h` image (MuJoCo's default
/// vertical field of view, 45 degrees).
fn project(cam: &Camera, p: [f64; 3], w: u32, h: u32) -> (f64, f64) {
    let (az, el) = (cam.azimuth.to_radians(), cam.elevation.to_radians());
    let fwd = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
    let right = [az.sin(), -az.cos(), 0.0];
    let up = [
        right[1] * fwd[2] - right[2] * fwd[1],
        right[2] * fwd[0] - right[0] * fwd[2],
        right[0] * fwd[1] - right[1] * fwd[0],
    ];
    let eye: Vec<f64> = (0..3)
        .map(|i| cam.lookat[i] - cam.distance * fwd[i])
        .collect();
    let v: Vec<f64> = (0..3).map(|i| p[i] - eye[i]).collect();
    let dot = |a: &[f64; 3]| a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
    let f = (h as f64 / 2.0) / (22.5f64).to_radians().tan();
    let z = dot(&fwd);
    (
        w as f64 / 2.0 + f * dot(&right) / z,
        h as f64 / 2.0 - f * dot(&up) / z,
    )
}

#[test]
fn first_frame_of_a_checkpoint_shows_the_object_where_it_is() {
    assert!(
        gl_available(),
        "built without OSMesa: install libosmesa6-dev"
    );
    let p = curriculum::pipeline::eval::prepare(&ckpt(), None, |_| {}, None, 7, 1).unwrap();
    let mut env = p.envs.into_iter().next().unwrap();
    let mut obs = vec![0f32; env.layout().n_inputs()];
    env.reset(&mut obs).unwrap();
    let (w, h) = (240, 180);
    let mut r = Renderer::new(env.data().model(), w, h).unwrap();
    let object = env.object_pos();
    let cam = CameraPreset::Front.camera(object);
    let img: RgbImage = r.render(env.data_mut(), &cam, &[]).unwrap();
    assert_eq!(img.data.len(), (w * h * 3) as usize);
    let first = img.pixel(0, 0);
    assert!(
        img.data.chunks(3).any(|c| c != first),
        "the image is uniform"
    );
    // The object's centre, projected: object-coloured there and around it (the cube's
    // faces span ~20 pixels at this size), and the top-left corner (the sky) is not.
    let (x, y) = project(&cam, object, w, h);
    let (x, y) = (x.round() as u32, y.round() as u32);
    assert!(x < w && y < h, "object projects outside the image: {x},{y}");
    for (dx, dy) in [(0i32, 0i32), (-3, 0), (3, 0), (0, -3), (0, 3)] {
        let c = img.pixel((x as i32 + dx) as u32, (y as i32 + dy) as u32);
        assert!(
            object_coloured(c),
            "pixel {dx},{dy} from the object's centre ({x},{y}) is {c:?}"
        );
    }
    assert!(!object_coloured(first));
    // Image rows run top to bottom: the table (below the horizon) is in the bottom row,
    // the black background above the horizon in the top row.
    let row_mean = |yy: u32| (0..w).map(|xx| img.pixel(xx, yy)[0] as u32).sum::<u32>() / w;
    assert!(row_mean(h - 1) > row_mean(0) + 20, "image is upside down?");
    // The object is more object-coloured pixels than a tiny speck.
    let n = img
        .data
        .chunks(3)
        .filter(|c| object_coloured([c[0], c[1], c[2]]))
        .count();
    assert!(n > 100, "{n} object-coloured pixels");
}

#[test]
fn gif_of_a_short_episode_has_the_expected_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ep.gif");
    // 10 steps, every 2nd rendered: steps 0, 2, 4, 6, 8, 10 = 6 frames (the untrained-on-
    // this-hand policy does not lift the cube within 10 steps).
    let (code, text) = render_short(&out, &["--camera", "side"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("6 frames"), "{text}");
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(std::fs::File::open(&out).unwrap()).unwrap();
    assert_eq!((dec.width(), dec.height()), (160, 120));
    let mut frames = 0;
    let mut distinct = std::collections::HashSet::new();
    while let Some(f) = dec.read_next_frame().unwrap() {
        frames += 1;
        distinct.insert(f.buffer.to_vec());
    }
    assert_eq!(frames, 6);
    assert!(distinct.len() > 1, "every frame is the same");
}

/// An .apng holds every frame, animated: 10 steps, every 2nd = 6 frames, each decoding to
/// the size asked for; the last one (the episode's end) is held for at least 1 s.
#[test]
fn apng_of_a_short_episode_has_the_expected_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ep.apng");
    let (code, text) = render_short(&out, &["--fps", "25"]);
    assert_eq!(code, Some(0), "{text}");
    let dec = png::Decoder::new(std::fs::File::open(&out).unwrap());
    let mut r = dec.read_info().unwrap();
    let info = r.info();
    assert_eq!((info.width, info.height), (160, 120));
    assert_eq!(info.animation_control.map(|a| a.num_frames), Some(6));
    let mut buf = vec![0; r.output_buffer_size()];
    let mut delays = Vec::new();
    let mut distinct = std::collections::HashSet::new();
    for _ in 0..6 {
        r.next_frame(&mut buf).unwrap();
        let fc = r.info().frame_control.unwrap();
        delays.push((fc.delay_num, fc.delay_den));
        distinct.insert(buf.clone());
    }
    assert_eq!(delays[0], (40, 1000), "25 fps = 40 ms a frame");
    assert_eq!(delays[5], (1000, 1000), "the last frame is held");
    assert!(distinct.len() > 1, "every frame is the same");
}

/// eval's task and acting flags apply to render too: `--shaking`, `--goal-height`,
/// `--epsilon` (ε = 1 acts at random, so its frames differ from the greedy ones), and a bad
/// ε is refused with exit 2.
#[test]
fn render_takes_evals_shaking_goal_and_epsilon_flags() {
    let dir = tempfile::tempdir().unwrap();
    let (greedy, random) = (dir.path().join("g.gif"), dir.path().join("r.gif"));
    let (code, text) = render_short(&greedy, &[]);
    assert_eq!(code, Some(0), "{text}");
    let flags = [
        "--epsilon",
        "1",
        "--shaking",
        "0.15",
        "--goal-height",
        "0.3",
    ];
    let (code, text) = render_short(&random, &flags);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("rendering 1 ε=1 episode(s)"), "{text}");
    assert_ne!(
        std::fs::read(&greedy).unwrap(),
        std::fs::read(&random).unwrap(),
        "ε = 1 rendered the greedy episode"
    );
    let (code, text) = render_short(&dir.path().join("x.gif"), &["--epsilon", "2"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("--epsilon 2: must be in [0, 1]"), "{text}");
}

/// MP4 through ffmpeg (CI installs it): the file ffprobe reads back has the frames, size
/// and rate asked for. Where ffmpeg is missing, `.mp4` must be refused with exit 2 and a
/// message naming ffmpeg instead.
#[test]
fn mp4_has_the_frames_size_and_rate_asked_for_or_a_clear_error_without_ffmpeg() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ep.mp4");
    let have_ffmpeg = Command::new("ffmpeg").arg("-version").output().is_ok();
    let (code, text) = render_short(&out, &["--fps", "12"]);
    if !have_ffmpeg {
        eprintln!("ffmpeg is not installed: checking the refusal only (apt-get install -y ffmpeg)");
        assert_eq!(code, Some(2), "{text}");
        assert!(text.contains("ffmpeg"), "{text}");
        assert!(!out.exists(), "no partial file is left");
        return;
    }
    assert_eq!(code, Some(0), "{text}");
    let probe = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=codec_type,width,height,r_frame_rate,nb_read_frames",
            "-of",
            "default=noprint_wrappers=1",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let info = String::from_utf8_lossy(&probe.stdout).to_string();
    assert!(
        probe.status.success(),
        "{info}{}",
        String::from_utf8_lossy(&probe.stderr)
    );
    for want in [
        "codec_type=video",
        "width=160",
        "height=120",
        "r_frame_rate=12/1",
        "nb_read_frames=6",
    ] {
        assert!(info.contains(want), "ffprobe says {info}, wanted {want}");
    }
}

#[test]
fn png_contact_sheet_and_hand_views_decode() {
    let dir = tempfile::tempdir().unwrap();
    let sheet = dir.path().join("sheet.png");
    let (code, text) = run(&[
        "render",
        ckpt().to_str().unwrap(),
        "--out",
        sheet.to_str().unwrap(),
        "--steps",
        "6",
        "--every",
        "1",
        "--size",
        "64x48",
    ]);
    assert_eq!(code, Some(0), "{text}");
    // 7 frames at half size (32x24) in a grid of 4 columns, 2 rows, 4-pixel gaps.
    let info = png_size(&sheet);
    assert_eq!(info, (4 * 32 + 3 * 4, 2 * 24 + 4));

    let views = dir.path().join("hand.png");
    let (code, text) = run(&[
        "render",
        "--model",
        "gripper",
        "--out",
        views.to_str().unwrap(),
        "--size",
        "100x80",
    ]);
    assert_eq!(code, Some(0), "{text}");
    assert_eq!(png_size(&views), (3 * 100 + 2 * 4, 80));
}

fn png_size(p: &Path) -> (u32, u32) {
    let dec = png::Decoder::new(std::fs::File::open(p).unwrap());
    let r = dec.read_info().unwrap();
    (r.info().width, r.info().height)
}

#[test]
fn bad_outputs_and_sizes_exit_2_without_a_panic() {
    let ck = ckpt();
    let ck = ck.to_str().unwrap();
    for (args, want) in [
        (
            vec!["render", ck, "--out", "/nonexistent/dir/x.gif"],
            "/nonexistent/dir/x.gif",
        ),
        (
            vec!["render", ck, "--out", "/nonexistent/dir/x.png"],
            "cannot create",
        ),
        (
            vec![
                "render",
                "--model",
                "mpl",
                "--out",
                "/nonexistent/dir/x.png",
            ],
            "cannot create",
        ),
        (vec!["render", ck, "--out", "x.avi"], "unknown extension"),
        (
            vec!["render", ck, "--out", "x.gif", "--size", "480"],
            "--size `480`",
        ),
        (vec!["render", ck, "--out", "x.gif", "--size", "0x9"], "WxH"),
        (
            vec!["render", ck, "--out", "x.gif", "--camera", "below"],
            "--camera",
        ),
        (
            vec!["render", ck, "--out", "x.gif", "--every", "0"],
            "--every",
        ),
        (vec!["render", "--model", "mpl", "--out", "x.gif"], ".png"),
        (
            vec!["render", "/nonexistent.safetensors", "--out", "/tmp/x.gif"],
            "nonexistent",
        ),
    ] {
        let (code, text) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {text}");
        assert!(text.contains(want), "{args:?}: {text}");
        assert!(!text.contains("panicked"), "{args:?}: {text}");
    }
    assert!(!Path::new("x.gif").exists() && !Path::new("x.avi").exists());
}

#[test]
fn eval_record_writes_one_gif_per_episode() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let (code, text) = run(&[
        "eval",
        ckpt().to_str().unwrap(),
        "--episodes",
        "2",
        "--steps",
        "4",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{text}");
    for i in 1..=2 {
        let p = rec.join(format!("episode_{i}.gif"));
        let dec = gif::DecodeOptions::new()
            .read_info(std::fs::File::open(&p).unwrap())
            .unwrap();
        assert_eq!((dec.width(), dec.height()), (480, 360), "{}", p.display());
    }
    assert!(!rec.join("episode_3.gif").exists());
}

/// `--steps`, `--every`, `--episodes` and `--size` multiply work: a render that would
/// take days (or fill a disk) is refused at once, exit 2, naming the flags, with nothing
/// written; the limits are `render::MAX_STEPS` and `render::MAX_FRAMES`.
#[test]
fn render_work_is_bounded() {
    use curriculum::render::{MAX_FRAMES, MAX_STEPS};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.gif");
    let (ck, o) = (ckpt(), out.to_str().unwrap().to_string());
    let render_with = |extra: &[&str]| {
        let mut args = vec!["render", ck.to_str().unwrap(), "--out", &o];
        args.extend_from_slice(extra);
        run(&args)
    };
    let (code, text) = render_with(&["--steps", "100000000"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains(&format!("at most {MAX_STEPS}")) && text.contains("--steps"),
        "{text}"
    );
    assert!(!out.exists());
    // Within the steps but too many frames: every step of 30,000 at 640x480.
    let (code, text) = render_with(&["--steps", "30000", "--every", "1", "--size", "640x480"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains(&format!("{MAX_FRAMES} at 640x480")) && text.contains("--every"),
        "{text}"
    );
    // Episodes multiply too: 100 of 2,000 steps is past MAX_STEPS.
    let (code, text) = render_with(&["--steps", "2000", "--episodes", "100"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("100 episode(s) of 2000 steps"), "{text}");
    assert!(!out.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "no temp file left"
    );
    // Refused before anything is rendered (nothing here assumes a speed: each of these
    // would run for hours if it were not).
    assert!(!text.contains("rendered "), "{text}");
}
