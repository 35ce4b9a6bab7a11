//! Runs a session without a window: a queue of timed inputs, a clock that either waits for real (scaled by a
//! speed factor) or jumps (`--fast`), and agents that answer Kaspar the way children and a scripted operator
//! would. Fast runs are discrete-event simulations: their timestamps are the ones a paced run would have had.

use std::sync::mpsc::Receiver;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::bounds;
use crate::config::Config;
use crate::game::children::answer as children_answer;
use crate::game::{Feedback, FeedbackSource, Input};
use crate::rng::{SessionRng, Stream, choose_distinct, stream, uniform_f64};
use crate::session::{Command, Notice, RecordError, Session};

pub use super::clock::{
    Clock, HEALTH_EVERY, RETRY_EVERY, RealClock, SPEED, VirtualClock, clock_seed, real_stopwatch,
};

/// Someone who answers Kaspar: simulated children, a script.
pub trait Agent {
    /// Commands to give before the game starts.
    fn begin(&mut self) -> Vec<Command>;
    /// Answers to what the session says, each after a delay.
    fn on_notice(&mut self, notice: &Notice) -> Vec<(Duration, Command)>;
    /// What the agent meant to do and could not, said when the run ends (a script's trials left over).
    fn left_over(&self) -> Option<String> {
        None
    }
}

/// Runs the session until it finishes or the agent and the session have nothing left to do.
pub fn run(
    session: &mut Session,
    clock: &mut dyn Clock,
    agent: &mut dyn Agent,
) -> Result<(), RecordError> {
    run_with_inputs(session, clock, agent, None)
}

/// As [`run`], also taking commands from `inputs` as they come (presses from another module, a stop): while
/// nothing is queued the run waits for them in real time, and it ends when the session finishes or every
/// sender of `inputs` is gone.
pub fn run_with_inputs(
    session: &mut Session,
    clock: &mut dyn Clock,
    agent: &mut dyn Agent,
    inputs: Option<&Receiver<Command>>,
) -> Result<(), RecordError> {
    super::runner::Runner::new(clock, agent, inputs, &mut super::runner::Headless).run(session)
}

/// Nobody simulated: every press comes from a real source (another module of an IrisTK system).
pub struct NoChildren;

impl Agent for NoChildren {
    fn begin(&mut self) -> Vec<Command> {
        Vec::new()
    }

    fn on_notice(&mut self, _notice: &Notice) -> Vec<(Duration, Command)> {
        Vec::new()
    }
}

/// Children who place the toys at random and press the right button, but for their configured mistakes.
pub struct SimulatedChildren {
    config: Config,
    placement: Vec<usize>,
    placement_rng: SessionRng,
    answer_rng: SessionRng,
    pacing_rng: SessionRng,
}

impl SimulatedChildren {
    /// Group `group` of `seed`: the same streams the Monte Carlo uses for that group.
    pub fn new(config: &Config, seed: u64, group: u64) -> Self {
        let mut placement_rng = stream(seed, group, Stream::Placement);
        let placement = choose_distinct(&mut placement_rng, config.toys.len(), config.locations);
        Self {
            config: config.clone(),
            placement,
            placement_rng,
            answer_rng: stream(seed, group, Stream::Children),
            pacing_rng: stream(seed, group, Stream::Pacing),
        }
    }

    pub fn placement(&self) -> &[usize] {
        &self.placement
    }

    fn think_time(&mut self) -> Duration {
        let (lo, hi) = self.config.children.think_time_s;
        bounds::seconds(lo + (hi - lo) * uniform_f64(&mut self.pacing_rng))
    }
}

impl Agent for SimulatedChildren {
    fn begin(&mut self) -> Vec<Command> {
        vec![Command::SetPlacement(self.placement.clone())]
    }

    fn on_notice(&mut self, notice: &Notice) -> Vec<(Duration, Command)> {
        match notice {
            Notice::AwaitingFeedback { location, guess } => {
                let right = self.placement.get(*location) == Some(guess);
                let c = &self.config.children;
                let value = children_answer(
                    right,
                    c.false_positive,
                    c.false_negative,
                    &mut self.answer_rng,
                );
                let delay = self.think_time();
                vec![(
                    delay,
                    Command::Game(Input::Feedback {
                        value,
                        source: FeedbackSource::Simulated,
                    }),
                )]
            }
            Notice::AwaitingSwap => {
                // the children move the same toys to other places
                let order = choose_distinct(
                    &mut self.placement_rng,
                    self.placement.len(),
                    self.placement.len(),
                );
                self.placement = order.iter().map(|&i| self.placement[i]).collect();
                let delay = self.think_time().saturating_mul(3);
                vec![
                    (delay, Command::SetPlacement(self.placement.clone())),
                    (delay, Command::Game(Input::ToysSwapped)),
                ]
            }
            Notice::AwaitingPointTeaching { .. } => {
                // one child moves the arm (nobody moves a simulated arm), another presses green
                let delay = self.think_time().saturating_mul(2);
                vec![(
                    delay,
                    Command::Game(Input::Feedback {
                        value: Feedback::Green,
                        source: FeedbackSource::Simulated,
                    }),
                )]
            }
            Notice::After { .. }
            | Notice::Finished { .. }
            | Notice::PartLost { .. }
            | Notice::AwaitingGo { .. } => Vec::new(),
        }
    }
}

/// A scripted feedback: a fixed button, or the truth about the guess.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ScriptFeedback {
    Green,
    Red,
    /// The child answers truthfully: green when the guess is the toy at the location.
    Truth,
}

/// One scripted trial.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptTrial {
    /// The operator overrides the guess with this toy; `None` lets the learner choose.
    #[serde(default)]
    pub guess: Option<String>,
    pub feedback: ScriptFeedback,
}

/// A `headless --script` file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Script {
    /// The true toy at each location, in order.
    pub toys: Vec<String>,
    pub trials: Vec<ScriptTrial>,
}

/// What is wrong with a script.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    /// A syntax error, with its line and column.
    #[error("{0}")]
    Syntax(ron::error::SpannedError),
    #[error("the script places {placed} toys but the game has {locations} locations")]
    Placement { placed: usize, locations: usize },
    #[error("the script names an unknown toy {0:?}")]
    UnknownToy(String),
    /// One toy at two locations: the game's problems at the later ones could never be solved.
    #[error("the script places {0:?} at two locations: each location holds a toy of its own")]
    SameToyTwice(String),
}

impl Script {
    pub fn from_ron(text: &str) -> Result<Self, ScriptError> {
        ron::from_str(text).map_err(ScriptError::Syntax)
    }

    /// Checks the script against the configuration; returns the placement as toy indices.
    pub fn placement(&self, config: &Config) -> Result<Vec<usize>, ScriptError> {
        if self.toys.len() != config.locations {
            return Err(ScriptError::Placement {
                placed: self.toys.len(),
                locations: config.locations,
            });
        }
        let idx = |name: &str| {
            config
                .toy_index(name)
                .ok_or_else(|| ScriptError::UnknownToy(name.to_string()))
        };
        for t in &self.trials {
            if let Some(g) = &t.guess {
                idx(g)?;
            }
        }
        let placement: Vec<usize> = self.toys.iter().map(|t| idx(t)).collect::<Result<_, _>>()?;
        for (i, t) in placement.iter().enumerate() {
            if placement[..i].contains(t) {
                return Err(ScriptError::SameToyTwice(self.toys[i].clone()));
            }
        }
        Ok(placement)
    }
}

/// Plays a script: overrides and presses in order, then lets the session end.
pub struct ScriptAgent {
    config: Config,
    placement: Vec<usize>,
    trials: Vec<ScriptTrial>,
    next: usize,
    think: Duration,
}

impl ScriptAgent {
    pub fn new(config: &Config, script: &Script) -> Result<Self, ScriptError> {
        Ok(Self {
            placement: script.placement(config)?,
            config: config.clone(),
            trials: script.trials.clone(),
            next: 0,
            think: bounds::seconds(config.children.think_time_s.0),
        })
    }

    fn override_for(&self, i: usize) -> Option<(Duration, Command)> {
        let guess = self.trials.get(i)?.guess.as_ref()?;
        let toy = self.config.toy_index(guess)?;
        Some((self.think, Command::Override(toy)))
    }
}

impl Agent for ScriptAgent {
    fn left_over(&self) -> Option<String> {
        let left = self.trials.len().saturating_sub(self.next);
        (left > 0).then(|| {
            format!(
                "{left} of the script's {} trials were not played: the game ended after trial {} (every \
                 problem solved or given up after protocol.max_trials_per_problem = {} trials)",
                self.trials.len(),
                self.next,
                self.config.protocol.max_trials_per_problem
            )
        })
    }

    fn begin(&mut self) -> Vec<Command> {
        let mut out = vec![Command::SetPlacement(self.placement.clone())];
        out.extend(self.override_for(0).map(|(_, cmd)| cmd));
        out
    }

    fn on_notice(&mut self, notice: &Notice) -> Vec<(Duration, Command)> {
        let Notice::AwaitingFeedback { location, guess } = notice else {
            return Vec::new();
        };
        let Some(trial) = self.trials.get(self.next) else {
            return Vec::new();
        };
        let value = match trial.feedback {
            ScriptFeedback::Green => Feedback::Green,
            ScriptFeedback::Red => Feedback::Red,
            ScriptFeedback::Truth if self.placement.get(*location) == Some(guess) => {
                Feedback::Green
            }
            ScriptFeedback::Truth => Feedback::Red,
        };
        self.next += 1;
        let mut out = vec![(
            self.think,
            Command::Game(Input::Feedback {
                value,
                source: FeedbackSource::Script,
            }),
        )];
        out.extend(self.override_for(self.next));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Simulated children with the longest think times the configuration takes wait without overflow.
    #[test]
    fn think_times_at_the_bounds_are_finite() {
        let mut config = Config::default();
        config.children.think_time_s = (600.0, 600.0);
        let mut children = SimulatedChildren::new(&config, 1, 0);
        assert_eq!(children.think_time(), Duration::from_mins(10));
        let swap = children.on_notice(&Notice::AwaitingSwap);
        assert_eq!(swap[0].0, Duration::from_mins(30));
    }

    #[test]
    fn script_errors_say_what_is_wrong() {
        let config = Config::default();
        assert!(matches!(
            Script::from_ron("(toys: 3)"),
            Err(ScriptError::Syntax(_))
        ));
        let script = |toys: &str| Script::from_ron(&format!("(toys: {toys}, trials: [])")).unwrap();
        assert!(matches!(
            script(r#"["cat", "dog"]"#).placement(&config),
            Err(ScriptError::Placement {
                placed: 2,
                locations: 3
            })
        ));
        assert!(matches!(
            ScriptAgent::new(&config, &script(r#"["cat", "dog", "unicorn"]"#)),
            Err(ScriptError::UnknownToy(t)) if t == "unicorn"
        ));
        assert_eq!(
            script(r#"["cat", "dog", "pig"]"#)
                .placement(&config)
                .unwrap()
                .len(),
            3
        );
    }
}
