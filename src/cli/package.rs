//! What the package installs beside the program, made from the command line's own definition so that it can
//! never disagree with `--help`: a manual page per command and the shells' completions. A hidden command,
//! run by `tools/package-deb.sh` on the program it has just built.

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::{CommandFactory, Parser};
use clap_complete::Shell;

/// The command's first word.
pub const COMMAND: &str = "package-files";

#[derive(Parser)]
#[command(name = "package-files", bin_name = "kaspar-teach package-files")]
pub struct PackageFilesArgs {
    /// The folder to write `man/` and `completions/` into.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// The defaults that depend on where the program runs, as an installed program has them, in the words a
/// manual page can use for every user.
const INSTALLED_DEFAULTS: [(&str, &str); 2] = [
    (
        "sessions",
        "$XDG_DATA_HOME/kaspar-teach/sessions (~/.local/share/kaspar-teach/sessions)",
    ),
    (
        "boxes",
        "$XDG_CONFIG_HOME/kaspar-teach/boxes.ron (~/.config/kaspar-teach/boxes.ron)",
    ),
];

/// Runs `kaspar-teach package-files ...` from the program's whole command line.
pub fn run_from(args: impl IntoIterator<Item = std::ffi::OsString>) -> anyhow::Result<()> {
    run(&PackageFilesArgs::parse_from(args.into_iter().skip(1)))
}

fn run(args: &PackageFilesArgs) -> anyhow::Result<()> {
    let mut cmd = installed(super::Cli::command()).disable_help_subcommand(true);
    cmd.build();
    let mut files = Vec::new();
    manual_pages(&cmd, &mut files)?;
    for shell in [Shell::Bash, Shell::Zsh, Shell::Fish] {
        let mut script = Vec::new();
        clap_complete::generate(shell, &mut cmd.clone(), "kaspar-teach", &mut script);
        if shell == Shell::Bash {
            script = mend_bash(&String::from_utf8(script)?).into_bytes();
        }
        let name = clap_complete::Generator::file_name(&shell, "kaspar-teach");
        files.push((format!("completions/{name}"), script));
    }
    let written = kaspar_teach::files::create_all(&args.out, &files, &[], true)
        .with_context(|| format!("cannot write into {}", args.out.display()))?;
    for path in written {
        writeln!(super::out::stdout(), "{}", path.display())?;
    }
    Ok(())
}

/// A manual page for the command and each of its subcommands, named by their whole command line
/// (`kaspar-teach-study-init.1`), as clap_mangen names them.
fn manual_pages(cmd: &clap::Command, files: &mut Vec<(String, Vec<u8>)>) -> anyhow::Result<()> {
    for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
        manual_pages(sub, files)?;
    }
    let man = clap_mangen::Man::new(cmd.clone());
    let mut page = Vec::new();
    man.render(&mut page)?;
    files.push((format!("man/{}", man.get_filename()), page));
    Ok(())
}

/// clap_complete 4.6 names a subcommand's case in the bash script after the program's name with its `-`
/// taken for a separator (`kaspar__subcmd__teach__subcmd__headless`), where the word loop sets
/// `kaspar__teach__subcmd__headless`: no subcommand's flags would complete. The case labels are renamed.
fn mend_bash(script: &str) -> String {
    script.replace("kaspar__subcmd__teach", "kaspar__teach")
}

/// The command with its run-dependent defaults as an installed program's, in every subcommand.
fn installed(mut cmd: clap::Command) -> clap::Command {
    for (arg, text) in INSTALLED_DEFAULTS {
        if cmd.get_arguments().any(|a| a.get_id() == arg) {
            cmd = cmd.mut_arg(arg, |a| a.default_value(text));
        }
    }
    let names: Vec<String> = cmd
        .get_subcommands()
        .map(|s| s.get_name().to_string())
        .collect();
    for name in names {
        cmd = cmd.mut_subcommand(name, installed);
    }
    cmd
}
