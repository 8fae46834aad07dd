//! `curriculum`: parse -> run the command -> exit code.
use clap::Parser;

fn main() {
    let cli = curriculum::cli::Cli::parse();
    let code = match curriculum::commands::run(cli) {
        Ok(code) => code,
        // A reader that went away (`curriculum dag x.yaml | head`) ends the command
        // quietly, as Unix tools do.
        Err(e) if e.downcast_ref::<curriculum::console::Closed>().is_some() => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            curriculum::error::code_of(&e)
        }
    };
    std::process::exit(code);
}
