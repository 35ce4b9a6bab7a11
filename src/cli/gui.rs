//! `gui`: the operator console window (the default command).

use clap::builder::TypedValueParser as _;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, Parser};

use kaspar_teach::config::Config;
use kaspar_teach::timeline::SessionMeta;

use super::args::{
    AudioArgs, IristkArgs, MediaArgs, RobotArgs, check_body, check_speed, invalid, parse_usb_ids,
};

#[derive(Args)]
pub struct GuiArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Seed of the learner (default: from the clock, and recorded).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Speed factor of the session's clock (1 = live).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Print the console's frame times when the window closes.
    #[arg(long)]
    pub frame_report: bool,
    /// A key map in the original Kaspar format (`sequence,key[,key]` lines) for Wizard-of-Oz keys.
    #[arg(long, value_name = "FILE")]
    pub keymap: Option<PathBuf>,
    /// The children's button box by USB ids, learned before (see --boxes), e.g. 16c0:05df.
    #[arg(long = "box", value_name = "VID:PID")]
    pub button_box: Option<String>,
    /// A physical stop learned before (a foot switch, a big button, a key of a keyboard-like box), by USB
    /// ids, e.g. 0c45:7403.
    #[arg(long, value_name = "VID:PID")]
    pub stop_switch: Option<String>,
    /// Start a session at once, with the start form's defaults.
    #[arg(long)]
    pub start: bool,
    /// Where learned boxes and stop switches are kept: `boxes.ron` here when run from a source tree, in the
    /// user's config folder when installed.
    #[arg(long, value_name = "FILE", default_value_os_t = kaspar_teach::places::Places::of_this_program().boxes)]
    pub boxes: PathBuf,
    /// The folder recordings go into: `sessions/` here when run from a source tree, the user's data folder
    /// when installed (a study's sessions go into its own folder).
    #[arg(long = "sessions", value_name = "DIR", default_value_os_t = kaspar_teach::places::Places::of_this_program().sessions)]
    pub sessions: PathBuf,
    /// Debounce of the box's buttons, milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 30, allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(0 as i64..=1000 as i64).map(|v| v as u64))]
    pub debounce_ms: u64,
    #[command(flatten)]
    pub audio: AudioArgs,
    #[command(flatten)]
    pub iristk: IristkArgs,
    #[command(flatten)]
    pub media: MediaArgs,
    /// The children's questionnaire (default: the paper's items).
    #[arg(long, value_name = "FILE")]
    pub questionnaire: Option<PathBuf>,
    /// Open this study (see `study init`) in the Study panel: its next group fills the start form, its
    /// sessions go into DIR/sessions/.
    #[arg(long, value_name = "DIR")]
    pub study: Option<PathBuf>,
}

impl Default for GuiArgs {
    /// The flags' own defaults, as `kaspar-teach gui` with nothing more has them.
    fn default() -> Self {
        #[derive(Parser)]
        struct Only {
            #[command(flatten)]
            gui: GuiArgs,
        }
        Only::parse_from(["gui"]).gui
    }
}

pub fn run(
    config: Config,
    config_path: Option<&std::path::Path>,
    args: GuiArgs,
) -> anyhow::Result<()> {
    let GuiArgs {
        robot,
        seed,
        speed,
        frame_report,
        keymap,
        button_box,
        stop_switch,
        start,
        boxes,
        sessions,
        debounce_ms,
        audio,
        iristk,
        media,
        questionnaire,
        study,
    } = args;
    if let Some(dir) = &study {
        super::study::load(dir)?;
    }
    let inputs: Vec<std::path::PathBuf> =
        [config_path, robot.body.as_deref(), questionnaire.as_deref()]
            .into_iter()
            .flatten()
            .chain(keymap.as_deref())
            .chain(Some(boxes.as_path()))
            .map(std::path::Path::to_path_buf)
            .collect();
    let questionnaire = super::records::load_questionnaire(questionnaire.as_deref())?;
    let audio = audio.options(kaspar_teach::audio::AudioChoice::Device, inputs)?;
    let iristk = iristk.options()?;
    check_speed(speed)?;
    super::args::check_sessions_dir(&sessions)?;
    let media = media.options(false)?;
    check_body(&robot, &config)?;
    let keymap = match keymap {
        Some(path) => {
            let (map, warnings) =
                kaspar_teach::buttons::keymap::KeyMap::load(&path).map_err(invalid)?;
            for w in warnings {
                eprintln!("warning: {}: {w}", path.display());
            }
            Some(map)
        }
        None => None,
    };
    // a learned device by its USB ids: the children's box, or the stop
    let learned =
        |ids: &str, stop: bool| -> anyhow::Result<kaspar_teach::run::live::ButtonBoxOptions> {
            let (vid, pid) = parse_usb_ids(if stop { "--stop-switch" } else { "--box" }, ids)?;
            let registry = kaspar_teach::buttons::BoxRegistry::load(&boxes)?;
            let found = if stop {
                registry.find_stop(vid, pid)
            } else {
                registry.find(vid, pid)
            };
            let learned = found.ok_or_else(|| {
                anyhow::anyhow!(
                    "{} {ids} is not in {}: learn it first in the window's Button box section{}",
                    if stop { "the stop switch" } else { "box" },
                    boxes.display(),
                    if stop { " (Learn as stop)" } else { "" }
                )
            })?;
            Ok(kaspar_teach::run::live::ButtonBoxOptions {
                vendor_id: vid,
                product_id: pid,
                mapping: learned.mapping.clone(),
                debounce: Duration::from_millis(debounce_ms),
            })
        };
    let button_box = button_box.map(|ids| learned(&ids, false)).transpose()?;
    let stop_switch = stop_switch.map(|ids| learned(&ids, true)).transpose()?;
    kaspar_teach::ui::run(
        kaspar_teach::run::live::LiveOptions {
            config,
            seed,
            meta: SessionMeta::default(),
            robot: robot.options(),
            out: None,
            sessions_dir: sessions,
            speed,
            placement: None,
            supervision: Default::default(),
            button_box,
            audio,
            stop_switch,
            iristk,
            study: None,
            media,
        },
        frame_report,
        keymap,
        boxes,
        start,
        questionnaire,
        study,
    )?;
    Ok(())
}
