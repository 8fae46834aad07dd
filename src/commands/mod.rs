//! The command layer: one thin file per command, each parsing its flags, making one
//! library call and mapping the result to an exit code. Nothing below imports it.
mod args;
mod bench;
mod env;
mod eval;
mod graft;
mod inspect;
mod job;
mod record;
mod render;
mod report;
mod run;
mod show;
mod status;
mod sweep;

use crate::cli::{Cli, Command, EnvCommand};
use crate::console::Console;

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
