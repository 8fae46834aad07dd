//! `curriculum`: parse -> plan -> run -> exit code.
use clap::Parser;
use curriculum::cli::{Cli, Command};

extern "C" {
    fn signal(signum: std::ffi::c_int, handler: usize) -> usize;
}

/// Commands that only read and print end quietly when their reader goes away
/// (`curriculum dag x.yaml | head`), as Unix tools do: the default SIGPIPE action. Rust
/// ignores SIGPIPE, so `println!` would panic on the closed pipe instead. Training
/// commands keep that: a closed pipe there becomes an error through the runner, which
/// leaves the stage resumable.
fn end_quietly_on_closed_pipe(cmd: &Command) -> bool {
    match cmd {
        Command::Run(a) => a.dry_run,
        Command::Job(_) | Command::SweepTrial(_) | Command::Sweep(_) => false,
        _ => true,
    }
}

fn main() {
    let cli = Cli::parse();
    if end_quietly_on_closed_pipe(&cli.command) {
        const SIGPIPE: std::ffi::c_int = 13;
        const SIG_DFL: usize = 0;
        // SAFETY: restores a signal's default disposition before any thread exists.
        unsafe {
            signal(SIGPIPE, SIG_DFL);
        }
    }
    let code = match curriculum::commands::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            e.downcast_ref::<curriculum::commands::Exit>()
                .map(|x| x.code)
                .unwrap_or(1)
        }
    };
    std::process::exit(code);
}
