//! The command layer: one thin file per command, each parsing its flags, making one
//! library call and mapping the result to an exit code. Nothing below imports it.
mod bench;
mod env;
mod eval;
mod graft;
mod inspect;
mod job;
mod render;
mod report;
mod run;
mod show;
mod status;
mod sweep;

use crate::cli::{Cli, Command, EnvCommand};
use crate::console::Console;
use crate::error::bad_input;
use std::path::Path;

pub fn run(cli: Cli) -> anyhow::Result<i32> {
    let out = Console::new();
    match cli.command {
        Command::Env {
            command: EnvCommand::Check { target },
        } => env::check(&target, &out),
        Command::Run(a) => run::run(&a, &out),
        Command::Job(a) => job::job(&a, &out),
        Command::SweepTrial(a) => job::sweep_trial(&a, &out),
        Command::Status {
            file,
            seeds,
            checkpoints,
        } => status::status(&file, seeds.as_deref(), &checkpoints, &out),
        Command::Validate { file } => show::validate(&file, &out),
        Command::Dag {
            file,
            dot,
            mermaid,
            checkpoints,
        } => show::dag(&file, &checkpoints, dot, mermaid, &out),
        Command::Eval(a) => eval::eval(&a, &out),
        Command::Sweep(a) => sweep::sweep(&a, &out),
        Command::Render(a) => render::render(&a, &out),
        Command::Graft(a) => graft::graft(&a, &out),
        Command::Export {
            from,
            out: to,
            force,
        } => graft::export(&from, &to, force, &out),
        Command::Inspect(a) => inspect::inspect(&a, &out),
        Command::Report {
            file,
            seeds,
            checkpoints,
            json,
        } => report::report(&file, seeds.as_deref(), &checkpoints, json, &out),
        Command::Compare {
            a,
            b,
            metric,
            seeds,
            checkpoints,
            plot,
            json,
        } => report::compare(
            &report::Sides { a: &a, b: &b },
            &metric,
            seeds.as_deref(),
            &checkpoints,
            plot.as_deref(),
            json,
            &out,
        ),
        Command::Bench(a) => bench::bench(&a, &out),
    }
}

/// A `--seeds` flag (`1-5`, `1,4,9`), if given; a bad list is exit 2.
fn seeds_flag(spec: Option<&str>) -> anyhow::Result<Option<Vec<u64>>> {
    spec.map(crate::pipeline::spec::parse_seeds)
        .transpose()
        .map_err(bad_input)
}

/// A curriculum file, validated (exit 2 with file:line otherwise).
fn load_curriculum(
    file: &Path,
    seed: Option<u64>,
) -> anyhow::Result<crate::pipeline::spec::Curriculum> {
    crate::pipeline::spec::load_with_seed(file, seed).map_err(bad_input)
}

/// A flag's value as one of a serde enum's snake_case names; the error names the flag,
/// the value and the choices.
fn parse_choice<T: serde::de::DeserializeOwned>(
    flag: &str,
    what: &str,
    value: &str,
    choices: &str,
) -> anyhow::Result<T> {
    serde_yaml::from_str(value.trim())
        .map_err(|_| bad_input(format!("{flag}: unknown {what} `{value}` ({choices})")))
}

/// Both paths name the same existing file.
fn same_file(x: &Path, y: &Path) -> bool {
    match (x.canonicalize(), y.canonicalize()) {
        (Ok(p), Ok(q)) => p == q,
        _ => false,
    }
}

/// The command line as given, quoted where needed: what a user runs again to resume.
fn command_line() -> String {
    std::env::args()
        .skip(1)
        .map(|x| if x.contains(' ') { format!("'{x}'") } else { x })
        .collect::<Vec<_>>()
        .join(" ")
}
