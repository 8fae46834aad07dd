//! Writing frames: animated GIF (`gif`), animated PNG and a PNG contact sheet (`png`), MP4
//! through ffmpeg.
//! The output file is created when the sink is opened, so an unwritable path fails
//! before anything is rendered.
use super::RenderError;
use crate::mujoco::RgbImage;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// What `--out`'s extension asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Gif,
    /// A contact sheet: a grid of frames spread evenly over the recording.
    Png,
    /// An animated PNG (APNG): every frame, lossless.
    Apng,
    Mp4,
}

impl Format {
    pub fn from_path(path: &Path) -> Result<Format, RenderError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "gif" => Ok(Format::Gif),
            "png" => Ok(Format::Png),
            "apng" => Ok(Format::Apng),
            "mp4" => Ok(Format::Mp4),
            _ => Err(RenderError::Output {
                path: path.to_path_buf(),
                message: "unknown extension: use .gif (animation), .apng (lossless animation), .png (contact sheet) or .mp4 (needs ffmpeg)".into(),
            }),
        }
    }
}

/// Most frames an .apng holds: APNG states its frame count before the first frame, so
/// the frames wait in memory (~0.5 MB each at 480x360) until the file is finished.
pub const APNG_MAX_FRAMES: usize = 1000;

/// Largest number of tiles on a contact sheet.
pub const SHEET_TILES: usize = 12;
const SHEET_COLUMNS: usize = 4;

fn create(path: &Path) -> Result<File, RenderError> {
    File::create(path).map_err(|e| RenderError::Output {
        path: path.to_path_buf(),
        message: format!("cannot create it: {e}"),
    })
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Where frames go, one at a time.
pub enum Sink {
    Gif {
        path: PathBuf,
        encoder: gif::Encoder<BufWriter<File>>,
        delay: u16,
    },
    Png {
        path: PathBuf,
        file: Option<File>,
        /// Every frame, at half size (a sheet shows at most SHEET_TILES of them).
        frames: Vec<RgbImage>,
    },
    Apng {
        path: PathBuf,
        file: Option<File>,
        /// Every frame, and whether it is held (an episode's last).
        frames: Vec<(RgbImage, bool)>,
        /// Frame delay in ms.
        delay: u16,
    },
    Mp4 {
        path: PathBuf,
        child: Child,
    },
}

impl Sink {
    /// Open `path` for frames of `width x height` at `fps`.
    pub fn open(path: &Path, width: u32, height: u32, fps: f64) -> Result<Sink, RenderError> {
        let path_buf = path.to_path_buf();
        Ok(match Format::from_path(path)? {
            Format::Gif => {
                let file = create(path)?;
                let mut encoder =
                    gif::Encoder::new(BufWriter::new(file), width as u16, height as u16, &[])
                        .map_err(|e| io_err(path, e))?;
                encoder
                    .set_repeat(gif::Repeat::Infinite)
                    .map_err(|e| io_err(path, e))?;
                Sink::Gif {
                    path: path_buf,
                    encoder,
                    // GIF delays are in 1/100 s.
                    delay: (100.0 / fps).round().clamp(1.0, 65535.0) as u16,
                }
            }
            Format::Png => Sink::Png {
                path: path_buf,
                file: Some(create(path)?),
                frames: Vec::new(),
            },
            Format::Apng => Sink::Apng {
                path: path_buf,
                file: Some(create(path)?),
                frames: Vec::new(),
                delay: (1000.0 / fps).round().clamp(1.0, 65535.0) as u16,
            },
            Format::Mp4 => {
                // Create the file first: an unwritable path is reported as such, not as an
                // ffmpeg failure.
                drop(create(path)?);
                let child = Command::new("ffmpeg")
                    .args([
                        "-y",
                        "-loglevel",
                        "error",
                        "-f",
                        "rawvideo",
                        "-pix_fmt",
                        "rgb24",
                    ])
                    .args(["-s", &format!("{width}x{height}")])
                    .args(["-r", &format!("{fps}")])
                    .args(["-i", "-", "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p"])
                    // yuv420p needs even sides.
                    .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
                    .arg(path)
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .spawn()
                    .map_err(|e| {
                        let _ = std::fs::remove_file(path);
                        if e.kind() == std::io::ErrorKind::NotFound {
                            RenderError::NoFfmpeg
                        } else {
                            io_err(path, format!("cannot start ffmpeg: {e}"))
                        }
                    })?;
                Sink::Mp4 {
                    path: path_buf,
                    child,
                }
            }
        })
    }

    /// Add a frame; `hold` shows it longer (the last frame of an episode, in a GIF).
    pub fn push(&mut self, img: &RgbImage, hold: bool) -> Result<(), RenderError> {
        match self {
            Sink::Gif {
                path,
                encoder,
                delay,
            } => {
                let mut frame =
                    gif::Frame::from_rgb_speed(img.width as u16, img.height as u16, &img.data, 10);
                frame.delay = if hold { (*delay).max(100) } else { *delay };
                encoder.write_frame(&frame).map_err(|e| io_err(path, e))
            }
            Sink::Png { frames, .. } => {
                frames.push(half_size(img));
                Ok(())
            }
            Sink::Apng { path, frames, .. } => {
                if frames.len() >= APNG_MAX_FRAMES {
                    return Err(io_err(
                        path,
                        format!("an .apng holds at most {APNG_MAX_FRAMES} frames: render fewer (a larger --every, fewer --episodes) or use .gif or .mp4"),
                    ));
                }
                frames.push((img.clone(), hold));
                Ok(())
            }
            Sink::Mp4 { path, child } => child
                .stdin
                .as_mut()
                .expect("piped")
                .write_all(&img.data)
                .map_err(|e| io_err(path, format!("writing to ffmpeg: {e}"))),
        }
    }

    /// Finish the file.
    pub fn finish(self) -> Result<(), RenderError> {
        match self {
            Sink::Gif { path, encoder, .. } => {
                let mut w = encoder.into_inner().map_err(|e| io_err(&path, e))?;
                w.flush().map_err(|e| io_err(&path, e))
            }
            Sink::Png { path, file, frames } => {
                let sheet = contact_sheet(&frames, SHEET_TILES, SHEET_COLUMNS);
                write_png(file.expect("opened"), &path, &sheet)
            }
            Sink::Apng {
                path,
                file,
                frames,
                delay,
            } => write_apng(file.expect("opened"), &path, &frames, delay),
            Sink::Mp4 { path, mut child } => {
                drop(child.stdin.take());
                let status = child.wait().map_err(|e| io_err(&path, e))?;
                if !status.success() {
                    return Err(io_err(&path, format!("ffmpeg failed ({status})")));
                }
                Ok(())
            }
        }
    }
}

/// Write `frames` as an animated PNG, `delay` ms each (a held frame at least 1 s), looping.
fn write_apng(
    file: File,
    path: &Path,
    frames: &[(RgbImage, bool)],
    delay: u16,
) -> Result<(), RenderError> {
    let Some((first, _)) = frames.first() else {
        return Err(io_err(path, "no frames to write"));
    };
    let mut enc = png::Encoder::new(BufWriter::new(file), first.width, first.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_animated(frames.len() as u32, 0)
        .map_err(|e| io_err(path, e))?;
    let mut w = enc.write_header().map_err(|e| io_err(path, e))?;
    for (img, hold) in frames {
        let ms = if *hold { delay.max(1000) } else { delay };
        w.set_frame_delay(ms, 1000).map_err(|e| io_err(path, e))?;
        w.write_image_data(&img.data).map_err(|e| io_err(path, e))?;
    }
    w.finish().map_err(|e| io_err(path, e))
}

/// Write one image as a PNG file.
pub fn save_png(path: &Path, img: &RgbImage) -> Result<(), RenderError> {
    write_png(create(path)?, path, img)
}

fn write_png(file: File, path: &Path, img: &RgbImage) -> Result<(), RenderError> {
    let mut enc = png::Encoder::new(BufWriter::new(file), img.width, img.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| io_err(path, e))?;
    w.write_image_data(&img.data).map_err(|e| io_err(path, e))?;
    w.finish().map_err(|e| io_err(path, e))
}

/// Half the size (2x2 box filter); images narrower than 2 pixels are returned as they are.
pub fn half_size(img: &RgbImage) -> RgbImage {
    if img.width < 2 || img.height < 2 {
        return img.clone();
    }
    let (w, h) = (img.width / 2, img.height / 2);
    let mut out = RgbImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let mut c = [0u32; 3];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let p = img.pixel(2 * x + dx, 2 * y + dy);
                for k in 0..3 {
                    c[k] += p[k] as u32;
                }
            }
            out.put(x, y, c.map(|v| (v / 4) as u8));
        }
    }
    out
}

/// Images side by side in one row, separated by `gap` pixels of `background`.
pub fn side_by_side(images: &[RgbImage], gap: u32, background: [u8; 3]) -> RgbImage {
    let w =
        images.iter().map(|i| i.width).sum::<u32>() + gap * images.len().saturating_sub(1) as u32;
    let h = images.iter().map(|i| i.height).max().unwrap_or(0);
    let mut out = RgbImage::new(w, h);
    out.data
        .chunks_exact_mut(3)
        .for_each(|p| p.copy_from_slice(&background));
    let mut x0 = 0;
    for img in images {
        blit(&mut out, img, x0, 0);
        x0 += img.width + gap;
    }
    out
}

fn blit(dst: &mut RgbImage, src: &RgbImage, x0: u32, y0: u32) {
    let row = src.width as usize * 3;
    for y in 0..src.height.min(dst.height.saturating_sub(y0)) {
        let d = ((y0 + y) as usize * dst.width as usize + x0 as usize) * 3;
        let s = y as usize * row;
        let n = row.min((dst.width.saturating_sub(x0)) as usize * 3);
        dst.data[d..d + n].copy_from_slice(&src.data[s..s + n]);
    }
}

/// Up to `tiles` frames spread evenly from the first to the last, in a grid of `columns`.
pub fn contact_sheet(frames: &[RgbImage], tiles: usize, columns: usize) -> RgbImage {
    let Some(first) = frames.first() else {
        return RgbImage::new(1, 1);
    };
    let n = frames.len().min(tiles.max(1));
    let picks: Vec<usize> = if n == 1 {
        vec![0]
    } else {
        (0..n).map(|i| i * (frames.len() - 1) / (n - 1)).collect()
    };
    let cols = columns.clamp(1, n) as u32;
    let rows = (n as u32).div_ceil(cols);
    let gap = 4;
    let (tw, th) = (first.width, first.height);
    let mut out = RgbImage::new(cols * tw + (cols - 1) * gap, rows * th + (rows - 1) * gap);
    out.data.iter_mut().for_each(|b| *b = 255);
    for (k, &i) in picks.iter().enumerate() {
        let (c, r) = (k as u32 % cols, k as u32 / cols);
        blit(&mut out, &frames[i], c * (tw + gap), r * (th + gap));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solid(w: u32, h: u32, v: u8) -> RgbImage {
        RgbImage {
            width: w,
            height: h,
            data: vec![v; (w * h * 3) as usize],
        }
    }

    #[test]
    fn contact_sheet_spreads_tiles_from_first_to_last() {
        let frames: Vec<RgbImage> = (0..10).map(|v| solid(2, 2, v * 10)).collect();
        let s = contact_sheet(&frames, 4, 2);
        // 2x2 tiles of 2x2 pixels with a 4-pixel gap.
        assert_eq!((s.width, s.height), (8, 8));
        assert_eq!(s.pixel(0, 0), [0; 3]); // frame 0
        assert_eq!(s.pixel(6, 0), [30; 3]); // frame 3
        assert_eq!(s.pixel(0, 6), [60; 3]); // frame 6
        assert_eq!(s.pixel(6, 6), [90; 3]); // frame 9 (the last)
        assert_eq!(s.pixel(3, 0), [255; 3]); // gap
    }

    #[test]
    fn half_size_averages() {
        let mut img = solid(2, 2, 0);
        img.put(0, 0, [200, 100, 40]);
        assert_eq!(half_size(&img).data, vec![50, 25, 10]);
    }

    #[test]
    fn extension_picks_the_format() {
        assert_eq!(
            Format::from_path(Path::new("a/b.GIF")).unwrap(),
            Format::Gif
        );
        assert_eq!(Format::from_path(Path::new("x.png")).unwrap(), Format::Png);
        assert!(Format::from_path(Path::new("x.avi")).is_err());
        assert!(Format::from_path(Path::new("x")).is_err());
    }
}
