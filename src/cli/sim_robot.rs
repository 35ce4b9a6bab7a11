//! `sim-robot`: a simulated Kaspar on pseudo-terminals, linked at a path, until killed.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use clap::builder::TypedValueParser as _;

use super::args::invalid;

#[derive(Args)]
pub struct SimRobotArgs {
    /// The body file to simulate (or the name of a shipped one, as for `headless --body`: kaspar-1c,
    /// kaspar-3).
    #[arg(long, value_name = "FILE", value_parser = clap::builder::PathBufValueParser::new().map(super::args::shipped_body))]
    pub body: PathBuf,
    /// Where to link the first bus's pseudo-terminal (further buses: PATH-<bus name>).
    #[arg(long, value_name = "PATH")]
    pub link: PathBuf,
    /// Appends what the servos are told (goals with their speeds, torque, answered pings) to this file,
    /// one line each, in the order it arrived.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
}

pub fn run(args: SimRobotArgs) -> anyhow::Result<()> {
    let SimRobotArgs { body, link, log } = args;
    let mut log_file = match &log {
        Some(path) => Some(
            kaspar_teach::files::append_log(path, &[&body, &link])
                .with_context(|| format!("--log {}", path.display()))
                .map_err(invalid)?,
        ),
        None => None,
    };
    let body = kaspar_teach::robot::BodyConfig::load(&body).map_err(invalid)?;
    let sim = kaspar_teach::robot::sim::SimKaspar::start(&body, Some(&link))?;
    // killed with Ctrl-C or SIGTERM, it leaves no dangling link behind
    for l in sim.links() {
        kaspar_teach::exit::remove_on_exit(l);
    }
    let mut out = super::out::stdout();
    writeln!(out, "serving {}", link.display())?;
    for (i, p) in sim.ports.iter().enumerate().skip(1) {
        writeln!(out, "serving {} ({})", p.display(), body.buses[i].name)?;
    }
    out.flush()?;
    drop(out);
    let mut written = 0;
    loop {
        match log_file.as_mut() {
            Some(file) => {
                std::thread::sleep(Duration::from_millis(20));
                let events = sim.log().events;
                let mut text = String::new();
                for e in &events[written..] {
                    text.push_str(&format!("{e:?}\n"));
                }
                written = events.len();
                file.write_all(text.as_bytes())?;
            }
            None => std::thread::park(),
        }
    }
}
