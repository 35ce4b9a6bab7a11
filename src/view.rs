//! The console's view model: the snapshot the window draws (the live session's and the review's alike), built
//! from a session's state and the events it recorded. The window only reads it.

use parking_lot::Mutex;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use crate::config::Config;
use crate::game::{Feedback, FeedbackSource, Phase};
use crate::session::Session;
use crate::stop::StopState;
use crate::timeline::{Event, EventKind, Supervision};

/// How many presses a snapshot carries.
pub const PRESSES_KEPT: usize = 50;

/// One press as the window lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct PressEntry {
    pub t_s: f64,
    pub value: Feedback,
    pub source: FeedbackSource,
    pub accepted: bool,
    pub note: String,
}

pub use crate::session::Part;

/// What the window knows of Kaspar's body: its gestures, each with the joints it moves (a key map names
/// them; the window disables those that would move a joint free for a child's hand), and whether a stop
/// holds the rest pose rather than switching torque off.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BodyView {
    pub gestures: Vec<GestureView>,
    pub holds_rest: bool,
    /// The body itself, for the Body panel (its joints, poses and gestures as the session plays them), when
    /// the session drives servos.
    pub config: Option<Arc<crate::robot::BodyConfig>>,
    /// Each joint's present position as last read back (None: not read, or not readable).
    pub present: Vec<Option<f64>>,
}

/// A gesture and the joints its steps move.
#[derive(Debug, Clone, PartialEq)]
pub struct GestureView {
    pub name: String,
    pub joints: Vec<String>,
}

impl BodyView {
    pub fn of(body: &crate::robot::BodyConfig) -> Self {
        let gestures = body
            .gestures
            .iter()
            .map(|(name, steps)| {
                let joints: std::collections::BTreeSet<String> = steps
                    .iter()
                    .filter_map(|st| body.poses.get(&st.pose))
                    .flat_map(|p| p.keys().cloned())
                    .collect();
                GestureView {
                    name: name.clone(),
                    joints: joints.into_iter().collect(),
                }
            })
            .collect();
        Self {
            gestures,
            holds_rest: body.stop == crate::robot::StopMode::HoldRest,
            config: None,
            present: Vec::new(),
        }
    }

    /// The gestures' names.
    pub fn gesture_names(&self) -> impl Iterator<Item = &str> {
        self.gestures.iter().map(|g| g.name.as_str())
    }
}

/// A stop the robot is in: its cause, and whether a person released it (nothing moves until Resume).
#[derive(Debug, Clone, PartialEq)]
pub struct StopView {
    pub cause: String,
    pub released: bool,
}

/// The state of a part for the status line.
#[derive(Debug, Clone, PartialEq)]
pub struct PartState {
    pub part: Part,
    pub ok: bool,
    pub detail: String,
}

/// Everything the window shows, as of the last change.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    pub toys: Vec<String>,
    pub locations: usize,
    pub timeline: String,
    /// Q values by location (rows) and toy.
    pub q: Vec<Vec<f64>>,
    pub location: usize,
    pub last_update: Option<(usize, usize)>,
    /// The choice probabilities and entropy at the current location.
    pub p: Vec<f64>,
    pub entropy_bits: f64,
    pub max_entropy_bits: f64,
    /// What Kaspar says before a guess: the phrase levels, the one that will be said, and whether the arm
    /// says it at all.
    pub speech: SpeechView,
    pub next: Option<NextView>,
    pub state: Phase,
    pub paused: bool,
    pub finished: bool,
    pub round: u32,
    pub problem: u32,
    pub trial: u32,
    pub total_trials: u32,
    /// The newest presses (at most [`PRESSES_KEPT`]), and how many there were in all.
    pub presses: Vec<PressEntry>,
    pub presses_total: usize,
    /// Entropy before each trial so far.
    pub entropy_history: Vec<f64>,
    pub deviations: Vec<String>,
    pub warnings: Vec<String>,
    pub parts: Vec<PartState>,
    pub can_undo: bool,
    pub supervision: Supervision,
    pub pending_override: Option<usize>,
    pub placement: Option<Vec<usize>>,
    /// Seconds left of a supervised countdown.
    pub countdown_s: Option<f64>,
    pub error: Option<String>,
    /// The robot is stopped (latched), or released and not yet resumed.
    pub stopped: Option<StopView>,
    /// Joints free for a child's hand (teaching a pointing pose): the window disables what would move them.
    pub held_by_hand: Vec<String>,
    pub body: BodyView,
}

impl Snapshot {
    /// An empty view of a session of `cfg` recorded in `timeline`.
    pub fn for_config(cfg: &Config, timeline: &str) -> Self {
        Snapshot {
            toys: cfg.toys.clone(),
            locations: cfg.locations,
            timeline: timeline.to_string(),
            max_entropy_bits: (cfg.toys.len() as f64).log2(),
            speech: SpeechView {
                levels: cfg
                    .speech
                    .levels
                    .iter()
                    .map(|l| (l.min_entropy_bits, l.text.clone()))
                    .collect(),
                level_index: 0,
                says_uncertainty: cfg.speech.express_uncertainty,
                question: cfg.speech.question.clone(),
            },
            ..Snapshot::default()
        }
    }
}

/// What Kaspar says before each guess.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpeechView {
    /// The phrase levels: (threshold, text), most uncertain first.
    pub levels: Vec<(f64, String)>,
    /// The level the current entropy falls in.
    pub level_index: usize,
    /// Whether the phrase is said (an arm may keep Kaspar silent about it: the question alone).
    pub says_uncertainty: bool,
    /// The question, `{toy}` standing for the toy's name.
    pub question: String,
}

impl SpeechView {
    /// What Kaspar will say before its next guess, the toy's name when it is known.
    pub fn will_say(&self, toy: Option<&str>) -> String {
        let question = self.question.replace("{toy}", toy.unwrap_or("..."));
        match self.levels.get(self.level_index) {
            Some((_, phrase)) if self.says_uncertainty => format!("{phrase} {question}"),
            _ => question,
        }
    }
}

/// The guess about to be made, or being made.
#[derive(Debug, Clone, PartialEq)]
pub struct NextView {
    pub location: usize,
    pub toy: usize,
    pub proposed: usize,
    pub overridden: bool,
    pub sentence: String,
    pub awaiting_go: bool,
}

/// Keeps the newest 20 lines.
fn push_bounded(lines: &mut Vec<String>, line: String) {
    if lines.len() == 20 {
        lines.remove(0);
    }
    lines.push(line);
}

/// Adds one recorded event to what a view accumulates: the presses, the entropy of each trial, deviations and
/// warnings (shared by the live console and the review of a recording).
pub fn accumulate(base: &mut Snapshot, e: &Event) {
    let t_s = e.t_us as f64 / 1e6;
    match &e.kind {
        EventKind::Feedback {
            value,
            source,
            accepted,
            reason,
        } => {
            if base.presses.len() == PRESSES_KEPT {
                base.presses.remove(0);
            }
            base.presses_total += 1;
            base.presses.push(PressEntry {
                t_s,
                value: *value,
                source: *source,
                accepted: *accepted,
                note: reason.clone(),
            });
        }
        EventKind::Trial(t) => base.entropy_history.push(t.entropy_bits),
        EventKind::Undone { .. } => {
            base.entropy_history.pop();
            if let Some(p) = base.presses.iter_mut().rev().find(|p| p.accepted) {
                p.note = "undone".into();
            }
        }
        EventKind::Deviation { what } => {
            if what.starts_with("probable incorrect")
                && let Some(p) = base.presses.iter_mut().rev().find(|p| p.accepted)
            {
                p.note.clone_from(what);
            }
            push_bounded(&mut base.deviations, format!("{t_s:.1}s {what}"));
        }
        EventKind::Warning { part, message } => {
            base.warnings.push(format!("{t_s:.1}s {part}: {message}"));
        }
        _ => {}
    }
}

/// What the snapshot accumulates from the events (presses, entropies, deviations).
pub struct ViewState {
    base: Snapshot,
    seen: usize,
}

impl ViewState {
    /// The view of a session of `cfg` recorded at `path`, before any event.
    pub fn new(cfg: &Config, path: &Path) -> Self {
        Self {
            base: Snapshot::for_config(cfg, &path.display().to_string()),
            seen: 0,
        }
    }

    /// What the view shows of the body the session drives.
    pub fn with_body(mut self, body: BodyView) -> Self {
        self.base.body = body;
        self
    }

    /// The view as of now: the session's state, and the events recorded since the last call added in.
    pub fn snapshot(
        &mut self,
        session: &Session,
        mirror: &Arc<Mutex<Vec<Event>>>,
        countdown: Option<(Duration, u64)>,
        now: Duration,
        error: &Option<String>,
    ) -> Snapshot {
        let events = mirror.lock();
        for e in &events[self.seen..] {
            accumulate(&mut self.base, e);
        }
        self.seen = events.len();
        drop(events);
        let cfg = session.config();
        let learner = session.learner();
        let game = session.game();
        let location = game.location().min(cfg.locations.saturating_sub(1));
        let p = learner.policy(location, 0);
        let entropy = learner.entropy_bits(location, 0);
        let next = session
            .next_guess()
            .filter(|_| !session.is_finished())
            .map(|n| NextView {
                location: n.location,
                toy: n.decision.toy,
                proposed: n.decision.proposed,
                overridden: n.decision.overridden,
                sentence: crate::config::sentence_text(&n.sentence),
                awaiting_go: n.awaiting_go,
            });
        let body_status = session.body_status();
        if let Some((config, present)) = session.body_editing() {
            // rebuilt only when the panel put poses or gestures into the body
            if !self
                .base
                .body
                .config
                .as_ref()
                .is_some_and(|c| Arc::ptr_eq(c, &config))
            {
                self.base.body = BodyView {
                    config: Some(config.clone()),
                    ..BodyView::of(&config)
                };
            }
            self.base.body.present = present;
        }
        Snapshot {
            q: (0..cfg.locations)
                .map(|s| learner.q_row(s).to_vec())
                .collect(),
            location,
            last_update: session.last_update(),
            p,
            entropy_bits: entropy,
            speech: SpeechView {
                level_index: cfg.speech.level_index(entropy),
                ..self.base.speech.clone()
            },
            next,
            state: game.phase(),
            paused: game.is_paused(),
            finished: session.is_finished(),
            round: game.round() + 1,
            problem: game.problem(),
            trial: game.current_trial(),
            total_trials: game.total_trials(),
            parts: vec![
                PartState {
                    part: Part::Robot,
                    ok: !session.is_body_lost() && !session.any_bus_lost(),
                    detail: body_status,
                },
                {
                    let health = session.voice_status();
                    PartState {
                        part: Part::Audio,
                        ok: health.ok,
                        detail: health.detail,
                    }
                },
                PartState {
                    part: Part::ButtonBox,
                    ok: false,
                    detail: String::new(),
                },
            ],
            can_undo: session.can_undo(),
            supervision: session.supervision(),
            pending_override: session.pending_override(),
            placement: session.placement().map(<[usize]>::to_vec),
            countdown_s: countdown.map(|(at, _)| at.saturating_sub(now).as_secs_f64()),
            error: error.clone(),
            stopped: match session.stop_state() {
                StopState::Running => None,
                state => Some(StopView {
                    cause: session
                        .latch()
                        .cause()
                        .map_or_else(|| "stopped".to_string(), |c| c.describe()),
                    released: state == StopState::Released,
                }),
            },
            held_by_hand: session.held_by_hand(),
            ..self.base.clone()
        }
    }
}
