//! `curriculum`: parse -> plan -> run -> exit code.
use clap::Parser;
use curriculum::cli::Cli;

fn main() {
    let cli = Cli::parse();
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
