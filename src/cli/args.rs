//! What several commands share: the learner's, the robot's and the audio's flags, the seed from the clock,
//! the check of a body file, and the error that exits with status 2.

use clap::builder::TypedValueParser as _;
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use kaspar_teach::config::{Config, Preset};

use super::choices::{AudioArg, PresetArg, RobotArg};
use kaspar_teach::run::headless::RobotOptions;

#[derive(Args, Clone, Default)]
pub struct LearnerArgs {
    /// Learner preset (study: alpha 0.6, beta 8); --alpha/--beta/--gamma override it.
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
    /// Learning rate.
    #[arg(long, allow_negative_numbers = true)]
    pub alpha: Option<f64>,
    /// Inverse temperature of the softmax.
    #[arg(long, allow_negative_numbers = true)]
    pub beta: Option<f64>,
    /// Discount factor.
    #[arg(long, allow_negative_numbers = true)]
    pub gamma: Option<f64>,
    /// Probability that the children press green after a wrong guess.
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub false_positive: Option<f64>,
    /// Probability that the children press red after a right guess.
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub false_negative: Option<f64>,
    /// Exclude names already confirmed at other locations.
    #[arg(long)]
    pub deduction: bool,
}

impl LearnerArgs {
    pub fn apply(&self, cfg: &mut Config) -> anyhow::Result<()> {
        if let Some(p) = self.preset {
            cfg.learner = Preset::from(p).params();
        }
        if let Some(a) = self.alpha {
            cfg.learner.alpha = a;
        }
        if let Some(b) = self.beta {
            cfg.learner.beta = b;
        }
        if let Some(g) = self.gamma {
            cfg.learner.gamma = g;
        }
        if let Some(p) = self.false_positive {
            cfg.children.false_positive = p;
        }
        if let Some(p) = self.false_negative {
            cfg.children.false_negative = p;
        }
        if self.deduction {
            cfg.protocol.deduction = true;
        }
        // a value out of its range is the user's, as a bad file is: exit status 2
        cfg.validate().map_err(invalid)
    }
}

/// Joining an IrisTK system.
#[derive(Args, Clone, Default)]
pub struct IristkArgs {
    /// Join an IrisTK system through its broker at HOST:PORT (IrisTK's default port is 1932): publish what
    /// Kaspar decides and does, take presses and commands from the other modules.
    #[arg(long, value_name = "HOST:PORT")]
    pub iristk: Option<String>,
    /// The IrisTK system's ticket (only modules with the same ticket hear each other).
    #[arg(long, value_name = "T", default_value = "kaspar")]
    pub iristk_ticket: String,
}

impl IristkArgs {
    /// The broker's options, checked: HOST:PORT with a port number, a ticket that is one word.
    pub fn options(&self) -> anyhow::Result<Option<kaspar_teach::iristk::IristkOptions>> {
        let Some(address) = &self.iristk else {
            return Ok(None);
        };
        let port = address
            .rsplit_once(':')
            .map(|(host, port)| (host, port.parse::<u16>()));
        if !matches!(port, Some((host, Ok(p))) if !host.is_empty() && p > 0) {
            return Err(invalid(anyhow::anyhow!(
                "--iristk takes HOST:PORT, e.g. localhost:1932, not {address:?}"
            )));
        }
        let ticket = self.iristk_ticket.trim();
        if ticket.is_empty() || ticket.contains(char::is_whitespace) {
            return Err(invalid(anyhow::anyhow!(
                "--iristk-ticket takes one word, not {:?}",
                self.iristk_ticket
            )));
        }
        Ok(Some(kaspar_teach::iristk::IristkOptions::new(
            address, ticket,
        )))
    }
}

#[derive(Args, Clone, Default)]
pub struct RobotArgs {
    /// What to drive: the built-in simulated Kaspar, a real bus, or nothing.
    #[arg(long, value_enum, default_value_t = RobotArg::Sim)]
    pub robot: RobotArg,
    /// The body file, or the name of a shipped one (kaspar-1c, kaspar-3: robots/ in /usr/share/kaspar-teach/
    /// installed, in assets/ in the source tree). Default: the built-in Kaspar 1C, the same as kaspar-1c.
    #[arg(long, value_name = "FILE", value_parser = clap::builder::PathBufValueParser::new().map(shipped_body))]
    pub body: Option<PathBuf>,
    /// The serial port of the first bus.
    #[arg(long, value_name = "PATH")]
    pub port: Option<String>,
    /// The baud rate of the first bus (1200 to 4500000; 0 would mean "hang up" on a real port).
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(1200 as i64..=4_500_000 as i64).map(|v| v as u32))]
    pub baud: Option<u32>,
}

impl RobotArgs {
    pub fn options(&self) -> RobotOptions {
        RobotOptions {
            choice: self.robot.into(),
            body: self.body.clone(),
            port: self.port.clone(),
            baud: self.baud,
        }
    }
}

#[derive(Args, Clone)]
pub struct AudioArgs {
    /// Where Kaspar's voice goes: the sound card, nowhere (clip timing kept), or no clips at all (text timing).
    #[arg(long, value_enum)]
    pub audio: Option<AudioArg>,
    /// A folder of recorded clips named after the phrase keys (see `phrases`); they replace the built-in ones.
    #[arg(long, value_name = "DIR")]
    pub voice: Option<PathBuf>,
    /// Record what Kaspar plays and write it to this WAV file at the end (instead of the sound card).
    #[arg(long, value_name = "FILE")]
    pub wav: Option<PathBuf>,
    /// Replace an existing --wav file (never the recording or another input).
    #[arg(long)]
    pub force: bool,
}

impl AudioArgs {
    /// The voice's options; `inputs` are the files the `--wav` file may never be written over (the
    /// configuration, the body, a script, the recording), checked here before anything starts.
    pub fn options(
        &self,
        default: kaspar_teach::audio::AudioChoice,
        inputs: Vec<PathBuf>,
    ) -> anyhow::Result<kaspar_teach::audio::AudioOptions> {
        if let Some(dir) = &self.voice
            && !dir.is_dir()
        {
            bail!("--voice {}: no such folder", dir.display());
        }
        Ok(kaspar_teach::audio::AudioOptions {
            output: self.audio.map_or(default, Into::into),
            voice: self.voice.clone(),
            wav: self.wav.clone(),
            force: self.force,
            inputs,
        })
        .and_then(|o| {
            if let Some(wav) = &o.wav {
                let inputs: Vec<&std::path::Path> = o.inputs.iter().map(PathBuf::as_path).collect();
                kaspar_teach::files::check(wav, &inputs, o.force)
                    .with_context(|| "--wav".to_string())
                    .map_err(invalid)?;
            }
            Ok(o)
        })
    }
}

/// The Monte Carlo (`simulate`, `sweep`, `power`) plays the study's game: one round of three problems. A
/// configuration with swap rounds is refused rather than played otherwise than `headless` plays it, so the
/// two never disagree for a seed.
pub fn check_monte_carlo(config: &Config) -> anyhow::Result<()> {
    if config.protocol.swap_rounds > 0 {
        return Err(invalid(anyhow::anyhow!(
            "protocol.swap_rounds is {}: the Monte Carlo plays one round (the study's game) and would not \
             play the swaps that headless plays; set swap_rounds: 0 to simulate, or run headless sessions",
            config.protocol.swap_rounds
        )));
    }
    Ok(())
}

/// A file or a value the user gave that is wrong (a bad configuration, body, script or key map): the
/// program exits with status 2, as for a usage error.
#[derive(Debug)]
pub struct Invalid(anyhow::Error);

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for Invalid {}

pub fn invalid(e: impl Into<anyhow::Error>) -> anyhow::Error {
    anyhow::Error::new(Invalid(e.into()))
}

/// The body file given, checked against the game before anything starts.
pub fn check_body(robot: &RobotArgs, config: &Config) -> anyhow::Result<()> {
    if let Some(path) = &robot.body {
        let body = kaspar_teach::robot::BodyConfig::load(path).map_err(invalid)?;
        body.check_against(config)
            .with_context(|| format!("in body {}", path.display()))
            .map_err(invalid)?;
    }
    Ok(())
}

/// The most groups one `simulate` runs: 1.4 billion trials, under a minute on a laptop.
pub const MAX_GROUPS: u64 = 100_000_000;

/// "16c0:05df" to (0x16c0, 0x05df).
pub fn parse_usb_ids(flag: &str, text: &str) -> anyhow::Result<(u16, u16)> {
    let (v, p) = text.split_once(':').ok_or_else(|| {
        anyhow::anyhow!("{flag} takes VID:PID in hex, e.g. 16c0:05df, not {text:?}")
    })?;
    let hex = |s: &str| u16::from_str_radix(s.trim().trim_start_matches("0x"), 16);
    Ok((
        hex(v).map_err(|e| anyhow::anyhow!("vendor id {v}: {e}"))?,
        hex(p).map_err(|e| anyhow::anyhow!("product id {p}: {e}"))?,
    ))
}

/// The seed when none was given: from the clock (and recorded), one rule for every command.
pub fn clock_seed() -> u64 {
    kaspar_teach::run::driver::clock_seed()
}

/// A speed factor within `run::driver::SPEED`, or the usage error.
pub fn check_speed(speed: f64) -> anyhow::Result<()> {
    kaspar_teach::run::driver::SPEED
        .check("--speed", speed)
        .map(|_| ())
        .map_err(|e| invalid(anyhow::anyhow!(e)))
}

/// A body file as given, or, when no such file is here and the name has no folder in it, the shipped body
/// of that name (`kaspar-3` or `kaspar-3.ron`: `robots/kaspar-3.ron` of the shipped files).
pub fn shipped_body(given: PathBuf) -> PathBuf {
    let Some(name) = given
        .to_str()
        .filter(|n| !n.contains('/') && !given.exists())
    else {
        return given;
    };
    let places = kaspar_teach::places::Places::of_this_program();
    [name.to_string(), format!("{name}.ron")]
        .into_iter()
        .find_map(|n| places.shipped(&std::path::Path::new("robots").join(n)))
        .unwrap_or(given)
}

/// `--sessions DIR`: a folder, or one that can be made; not a file (the recording would fail only once the
/// session began).
pub fn check_sessions_dir(dir: &std::path::Path) -> anyhow::Result<()> {
    let refuse = |why: &str| {
        Err(invalid(anyhow::anyhow!(
            "--sessions {}: {why} (recordings go into a folder of their own)",
            dir.display()
        )))
    };
    match (std::fs::symlink_metadata(dir), std::fs::metadata(dir)) {
        (Ok(_), Err(_)) => refuse("a link to nothing"),
        (_, Ok(m)) if !m.is_dir() => refuse("not a folder"),
        _ => Ok(()),
    }
}

/// Runs `work` on a thread of its own while a progress bar on the terminal (none when stderr is not one)
/// is brought up to date by `update` every 50 ms; the bar is cleared at the end.
pub fn with_bar<T: Send>(
    total: u64,
    template: &str,
    update: impl Fn(&indicatif::ProgressBar),
    work: impl FnOnce() -> T + Send,
) -> anyhow::Result<T> {
    use std::io::IsTerminal;
    let bar = indicatif::ProgressBar::new(total);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let result = std::thread::scope(|scope| {
        scope.spawn(move || {
            // the receiver lives until this scope ends, so the send cannot fail
            let _ = done_tx.send(work());
        });
        loop {
            match done_rx.recv_timeout(std::time::Duration::from_millis(50)) {
                Ok(result) => return Ok(result),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => update(&bar),
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(anyhow::anyhow!("a simulation thread failed"));
                }
            }
        }
    });
    bar.finish_and_clear();
    result
}

/// Recording the room beside the session (`gui` and `headless`).
#[derive(Args, Clone)]
pub struct MediaArgs {
    /// Record the room beside the session as X.video.mkv: a camera (/dev/videoN), `test` (a generated picture
    /// with the session's clock drawn in it) or `none`. Paced runs only.
    #[arg(long, value_name = "DEVICE|test|none", default_value = "none")]
    pub camera: String,
    /// The room's sound: an ALSA device, `test` (a tone) or `none` (default: `test` with the test camera,
    /// else none).
    #[arg(long, value_name = "DEVICE|test|none")]
    pub microphone: Option<String>,
}

impl MediaArgs {
    /// `--camera` and `--microphone` as recording options (none without a camera).
    pub fn options(
        &self,
        fast: bool,
    ) -> anyhow::Result<Option<kaspar_teach::media::record::RecordOptions>> {
        use kaspar_teach::media::record::{RecordOptions, Source};
        let source = |flag: &str, v: &str| -> anyhow::Result<Option<Source>> {
            match v.trim() {
                "none" => Ok(None),
                "test" => Ok(Some(Source::Test)),
                "" => Err(invalid(anyhow::anyhow!(
                    "{flag} takes a device, test or none"
                ))),
                dev => Ok(Some(Source::Device(dev.to_string()))),
            }
        };
        let microphone = self.microphone.as_deref();
        let Some(camera) = source("--camera", &self.camera)? else {
            if microphone.is_some_and(|m| m.trim() != "none") {
                return Err(invalid(anyhow::anyhow!(
                    "--microphone records beside a camera's picture: give --camera too"
                )));
            }
            return Ok(None);
        };
        if fast {
            return Err(invalid(anyhow::anyhow!(
                "--camera records the room in real time: leave out --fast (a paced run, --speed X, is fine)"
            )));
        }
        let microphone = match microphone {
            Some(m) => source("--microphone", m)?,
            None if camera == Source::Test => Some(Source::Test),
            None => None,
        };
        Ok(Some(RecordOptions {
            camera,
            microphone,
            ..RecordOptions::default()
        }))
    }
}
