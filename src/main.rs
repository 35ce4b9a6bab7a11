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
    // a command asked for JSON gets its error as JSON too, on standard error's last line
    let json = args.iter().skip(1).any(|a| a == "--json");
    let ran = if args.get(1).is_some_and(|a| a == cli::package::COMMAND) {
        cli::package::run_from(args)
    } else {
        match Cli::try_parse_from(&args) {
            Ok(parsed) => cli::run(parsed),
            // a wrong flag or value: clap's own words, as JSON when asked
            Err(e) if json && e.use_stderr() => {
                let text = e.render().to_string();
                return fail(Failure::Usage, text.trim(), true);
            }
            // --help and --version print and exit 0; a wrong flag exits 2 with clap's words
            Err(e) => e.exit(),
        }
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
            fail(Failure::Usage, &format!("{e:#}"), json)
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
        Err(e) => fail(Failure::Running, &format!("{e:#}"), json),
    }
}

/// The two kinds of failure, each with its exit status (the guide's table of exit statuses).
#[derive(Clone, Copy)]
enum Failure {
    /// 2: what the user gave is wrong (a file, a value, a flag) or an output was refused.
    Usage,
    /// 1: something failed while running (a disk, a device, a write).
    Running,
}

impl Failure {
    fn code(self) -> u8 {
        match self {
            Failure::Usage => 2,
            Failure::Running => 1,
        }
    }

    fn meaning(self) -> &'static str {
        match self {
            Failure::Usage => {
                "what was given is wrong (a file, a value, a flag) or an output was refused"
            }
            Failure::Running => "something failed while running (a disk, a device, a write)",
        }
    }
}

/// Says the failure on standard error (one JSON object on one line when `json`) and gives its exit status.
fn fail(failure: Failure, message: &str, json: bool) -> std::process::ExitCode {
    if json {
        let value = serde_json::json!({
            "error": message,
            "exit_code": failure.code(),
            "meaning": failure.meaning(),
        });
        eprintln!("{value}");
    } else {
        eprintln!("kaspar-teach: {message}");
    }
    std::process::ExitCode::from(failure.code())
}
