//! The command line's edge: logging, the exit paths, the exit status. The commands are in `cli/`.

mod cli;

use clap::Parser;

use cli::{Cli, Invalid};

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        // colour only for a person at a terminal: a log file or a pipe gets plain text
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    // Ctrl-C, SIGTERM and a panic stop the robot and end the recording before the process goes
    kaspar_teach::exit::install();
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let ran = if args.get(1).is_some_and(|a| a == cli::package::COMMAND) {
        cli::package::run_from(args)
    } else {
        cli::run(Cli::parse_from(args))
    };
    match ran {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // a file or a value the user gave is wrong, or an output the guard refused: like a usage error, exit
        // status 2
        Err(e)
            if e.downcast_ref::<Invalid>().is_some()
                || e.chain().any(|c| {
                    c.downcast_ref::<kaspar_teach::files::OutputError>()
                        .is_some_and(kaspar_teach::files::OutputError::is_refusal)
                        || c.downcast_ref::<kaspar_teach::run::claim::ClaimError>()
                            .is_some_and(kaspar_teach::run::claim::ClaimError::is_refusal)
                }) =>
        {
            eprintln!("kaspar-teach: {e:#}");
            std::process::ExitCode::from(2)
        }
        // the reader went away (`stats ... | head -1`): nothing more to say, as other tools do
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("kaspar-teach: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
