//! Where the program's output lines go, shared by every thread of a run: stdout, with
//! the progress bars (drawn on stderr when stdout is a terminal) lifted while a line is
//! written. Commands create one and hand it down; library code writes its progress and
//! status lines through it and never prints on its own.
//!
//! A reader that goes away (`curriculum dag x.yaml | head`) is an error, [`Closed`], not
//! a signal or a panic: a command that only prints ends quietly on it, and a training run
//! stops its stages with an error, each resumable from its last checkpoint.
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// stdout's reader went away.
#[derive(Debug, thiserror::Error)]
#[error("stdout was closed (its reader went away)")]
pub struct Closed;

#[derive(Clone)]
pub struct Console {
    inner: Arc<Inner>,
}

struct Inner {
    multi: MultiProgress,
    /// Progress bars are drawn, and lines go above them.
    bars: bool,
    closed: AtomicBool,
    /// Lines are dropped.
    quiet: AtomicBool,
}

impl Default for Console {
    fn default() -> Self {
        Console::new()
    }
}

impl Console {
    /// Bars on stderr when stdout is a terminal; plain lines on stdout otherwise.
    pub fn new() -> Console {
        let bars = std::io::stdout().is_terminal();
        Console::with_bars(bars)
    }

    /// Plain lines on stdout and no bars (a dry run, a listing).
    pub fn plain() -> Console {
        Console::with_bars(false)
    }

    /// No output at all (a benchmark's inner run).
    pub fn plain_quiet() -> Console {
        let c = Console::with_bars(false);
        c.inner.quiet.store(true, Ordering::SeqCst);
        c
    }

    fn with_bars(bars: bool) -> Console {
        let target = if bars {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        Console {
            inner: Arc::new(Inner {
                multi: MultiProgress::with_draw_target(target),
                bars,
                closed: AtomicBool::new(false),
                quiet: AtomicBool::new(false),
            }),
        }
    }

    /// Progress shows on bars; without them, long loops print a line now and then.
    pub fn has_bars(&self) -> bool {
        self.inner.bars
    }

    /// One line.
    pub fn line(&self, s: impl AsRef<str>) -> Result<(), Closed> {
        let s = s.as_ref();
        self.write(|out| writeln!(out, "{s}"))
    }

    /// Text as it is (a table, a report), with no newline added.
    pub fn text(&self, s: impl AsRef<str>) -> Result<(), Closed> {
        let s = s.as_ref();
        self.write(|out| out.write_all(s.as_bytes()).and_then(|_| out.flush()))
    }

    fn write(
        &self,
        f: impl FnOnce(&mut std::io::StdoutLock) -> std::io::Result<()>,
    ) -> Result<(), Closed> {
        if self.inner.quiet.load(Ordering::Relaxed) {
            return Ok(());
        }
        let r = if self.inner.bars {
            self.inner
                .multi
                .suspend(|| f(&mut std::io::stdout().lock()))
        } else {
            f(&mut std::io::stdout().lock())
        };
        r.map_err(|_| self.close())
    }

    fn close(&self) -> Closed {
        self.inner.closed.store(true, Ordering::SeqCst);
        Closed
    }

    /// A write failed since this console was made: stdout has no reader.
    pub fn is_closed(&self) -> bool {
        self.inner.closed.load(Ordering::SeqCst)
    }

    /// A progress bar of `len` steps, drawn with the others (hidden without bars).
    pub fn bar(&self, len: u64, template: &str, prefix: String) -> ProgressBar {
        let b = self.inner.multi.add(ProgressBar::new(len));
        b.set_style(
            ProgressStyle::with_template(template)
                .expect("template")
                .progress_chars("=> "),
        );
        b.set_prefix(prefix);
        b
    }
}
