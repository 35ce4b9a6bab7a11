//! A session ties the game, the learner, the recorder and Kaspar's parts together: the one place where an
//! effect of the game meets the learner or the hardware, and where every input, decision, effect and operator
//! action becomes an event of the timeline. Time comes in as an argument; the session owns no clock.

pub mod driver;
pub mod parts;

use std::collections::VecDeque;
use std::time::Duration;

use crate::config::Config;
use crate::game::{Decision, Effect, Feedback, Game, Input, TrialOutcome};
use crate::learner::Learner;
use crate::rng::{SessionRng, Stream, stream};
use crate::timeline::{
    Act, DecisionRecord, EventKind, OperatorAction, ProblemRecord, Recorder, TrialRecord,
};
pub use parts::{Body, PartError, Voice};

/// What a driver, a simulated child or the window asks of a session.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// An input for the game (feedback, completions, pause, ...).
    Game(Input),
    /// The next guess will be this toy instead of the learner's choice.
    Override(usize),
    /// The true toys at the locations (for the current round), when known.
    SetPlacement(Vec<usize>),
    Note(String),
    Bookmark(String),
    /// Stop the robot at once and pause the game.
    Stop,
}

/// What a session tells its driver after each command.
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// Feed this input back after this delay (an action's duration).
    After {
        delay: Duration,
        input: Input,
    },
    /// Kaspar waits for the children's press on this guess.
    AwaitingFeedback {
        location: usize,
        guess: usize,
    },
    AwaitingSwap,
    AwaitingPointTeaching {
        location: usize,
    },
    Finished {
        reason: String,
    },
}

/// The recorder failed: the session cannot go on without losing data.
#[derive(Debug, thiserror::Error)]
#[error("recording the session failed: {0}")]
pub struct RecordError(#[from] pub std::io::Error);

/// One session.
pub struct Session {
    config: Config,
    game: Game,
    learner: Learner,
    choice_rng: SessionRng,
    recorder: Box<dyn Recorder + Send>,
    body: Box<dyn Body>,
    voice: Box<dyn Voice>,
    placement: Option<Vec<usize>>,
    pending_override: Option<usize>,
    finished: bool,
}

impl Session {
    /// A session of `config` whose learner draws from the choice stream of `seed`.
    pub fn new(
        config: Config,
        seed: u64,
        trial_limit: Option<u32>,
        recorder: Box<dyn Recorder + Send>,
        body: Box<dyn Body>,
        voice: Box<dyn Voice>,
    ) -> Self {
        let game = Game::new(&config).with_trial_limit(trial_limit);
        let learner = Learner::new(config.learner, config.locations, config.toys.len());
        Self {
            config,
            game,
            learner,
            choice_rng: stream(seed, 0, Stream::Choice),
            recorder,
            body,
            voice,
            placement: None,
            pending_override: None,
            finished: false,
        }
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    pub fn game(&self) -> &Game {
        &self.game
    }

    pub fn is_finished(&self) -> bool {
        self.finished
    }

    fn toy(&self, i: usize) -> String {
        self.config.toys.get(i).cloned().unwrap_or_default()
    }

    fn record(&mut self, now: Duration, kind: EventKind) -> Result<(), RecordError> {
        self.recorder.record(now, kind)?;
        Ok(())
    }

    /// Starts the game.
    pub fn start(&mut self, now: Duration) -> Result<Vec<Notice>, RecordError> {
        self.record(now, EventKind::Started)?;
        let mut notices = Vec::new();
        self.feed(now, Input::Start, &mut notices)?;
        Ok(notices)
    }

    /// Applies one command.
    pub fn command(&mut self, now: Duration, command: Command) -> Result<Vec<Notice>, RecordError> {
        let mut notices = Vec::new();
        match command {
            Command::Game(input) => {
                match &input {
                    Input::Feedback { value, source } if self.game.is_awaiting_feedback() => {
                        self.record(
                            now,
                            EventKind::Feedback {
                                value: *value,
                                source: *source,
                                accepted: true,
                                reason: String::new(),
                            },
                        )?;
                    }
                    Input::Pause => self.record(now, EventKind::Operator(OperatorAction::Pause))?,
                    Input::Resume => {
                        self.record(now, EventKind::Operator(OperatorAction::Resume))?
                    }
                    Input::ToysSwapped => {
                        self.record(now, EventKind::Operator(OperatorAction::ToysSwapped))?
                    }
                    Input::End { .. } => {
                        self.record(now, EventKind::Operator(OperatorAction::End))?
                    }
                    Input::ActionDone { id } => self.record(now, EventKind::ActDone { id: *id })?,
                    _ => {}
                }
                self.feed(now, input, &mut notices)?;
            }
            Command::Override(toy) => {
                if toy < self.config.toys.len() {
                    self.pending_override = Some(toy);
                    let toy = self.toy(toy);
                    self.record(now, EventKind::Operator(OperatorAction::Override { toy }))?;
                }
            }
            Command::SetPlacement(toys) => {
                let names = toys.iter().map(|&t| self.toy(t)).collect();
                self.placement = Some(toys);
                self.record(
                    now,
                    EventKind::Placement {
                        round: self.game.round() + 1,
                        toys: names,
                    },
                )?;
            }
            Command::Note(text) => self.record(now, EventKind::Note { text })?,
            Command::Bookmark(label) => self.record(now, EventKind::Bookmark { label })?,
            Command::Stop => {
                self.record(now, EventKind::Operator(OperatorAction::Stop))?;
                if let Err(e) = self.body.stop() {
                    self.warn(now, &e)?;
                }
                self.feed(now, Input::Pause, &mut notices)?;
            }
        }
        Ok(notices)
    }

    fn warn(&mut self, now: Duration, e: &PartError) -> Result<(), RecordError> {
        tracing::warn!("{e}");
        self.record(
            now,
            EventKind::Warning {
                part: e.part.clone(),
                message: e.message.clone(),
            },
        )
    }

    /// Runs an input through the game and carries out every effect, answering decisions at once.
    fn feed(
        &mut self,
        now: Duration,
        input: Input,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let mut inputs = VecDeque::from([input]);
        while let Some(input) = inputs.pop_front() {
            for effect in self.game.handle(input) {
                if let Some(next) = self.effect(now, effect, notices)? {
                    inputs.push_back(next);
                }
            }
        }
        Ok(())
    }

    fn effect(
        &mut self,
        now: Duration,
        effect: Effect,
        notices: &mut Vec<Notice>,
    ) -> Result<Option<Input>, RecordError> {
        match effect {
            Effect::Decide {
                location,
                trial,
                excluded,
            } => return self.decide(now, location, trial, excluded).map(Some),
            Effect::Point { id, location } => {
                self.record(
                    now,
                    EventKind::Act(Act::Point {
                        id,
                        location: location as u32 + 1,
                    }),
                )?;
                let delay = match self.body.point(location) {
                    Ok(d) => d,
                    Err(e) => {
                        self.warn(now, &e)?;
                        Duration::ZERO
                    }
                };
                notices.push(Notice::After {
                    delay,
                    input: Input::ActionDone { id },
                });
            }
            Effect::Say { id, sentence } => {
                let result = self.voice.say(&sentence);
                self.record(now, EventKind::Act(Act::Say { id, sentence }))?;
                let delay = match result {
                    Ok(d) => d,
                    Err(e) => {
                        self.warn(now, &e)?;
                        Duration::ZERO
                    }
                };
                notices.push(Notice::After {
                    delay,
                    input: Input::ActionDone { id },
                });
            }
            Effect::PlaySound { id, key } => {
                let result = self.voice.play(&key);
                self.record(now, EventKind::Act(Act::Sound { id, key }))?;
                let delay = match result {
                    Ok(d) => d,
                    Err(e) => {
                        self.warn(now, &e)?;
                        Duration::ZERO
                    }
                };
                notices.push(Notice::After {
                    delay,
                    input: Input::ActionDone { id },
                });
            }
            Effect::AwaitFeedback { location, guess } => {
                let name = self.toy(guess);
                self.record(
                    now,
                    EventKind::AwaitFeedback {
                        location: location as u32 + 1,
                        guess: name,
                    },
                )?;
                notices.push(Notice::AwaitingFeedback { location, guess });
            }
            Effect::Beep => {
                if let Err(e) = self.voice.beep() {
                    self.warn(now, &e)?;
                }
                self.record(now, EventKind::Act(Act::Beep))?;
            }
            Effect::Learn(outcome) => self.learn(now, outcome)?,
            Effect::FeedbackIgnored {
                value,
                source,
                reason,
            } => self.record(
                now,
                EventKind::Feedback {
                    value,
                    source,
                    accepted: false,
                    reason,
                },
            )?,
            Effect::ProblemStarted {
                round,
                problem,
                location,
            } => self.record(
                now,
                EventKind::ProblemStarted {
                    round: round + 1,
                    problem,
                    location: location as u32 + 1,
                },
            )?,
            Effect::ProblemEnded {
                round,
                problem,
                location,
                trials,
                solved,
                toy,
            } => {
                let toy = toy.map(|t| self.toy(t));
                self.record(
                    now,
                    EventKind::ProblemEnded(ProblemRecord {
                        round: round + 1,
                        problem,
                        location: location as u32 + 1,
                        trials,
                        solved,
                        toy,
                    }),
                )?
            }
            Effect::RoundStarted { round } => {
                self.record(now, EventKind::RoundStarted { round: round + 1 })?
            }
            Effect::AwaitSwap => {
                // the old placement no longer holds until the new one is entered
                self.placement = None;
                self.record(now, EventKind::AwaitSwap)?;
                notices.push(Notice::AwaitingSwap);
            }
            Effect::AwaitPointTeaching { location } => {
                self.record(
                    now,
                    EventKind::AwaitPointTeaching {
                        location: location as u32 + 1,
                    },
                )?;
                notices.push(Notice::AwaitingPointTeaching { location });
            }
            Effect::Paused => self.record(now, EventKind::Paused)?,
            Effect::Resumed => self.record(now, EventKind::Resumed)?,
            Effect::Finished { reason } => {
                self.finished = true;
                self.record(
                    now,
                    EventKind::Ended {
                        reason: reason.clone(),
                    },
                )?;
                notices.push(Notice::Finished { reason });
            }
        }
        Ok(None)
    }

    fn decide(
        &mut self,
        now: Duration,
        location: usize,
        trial: u32,
        excluded: u64,
    ) -> Result<Input, RecordError> {
        let allowed = self.learner.all_actions() & !excluded;
        let p = self.learner.policy(location, allowed);
        let choice = self.learner.choose(location, allowed, &mut self.choice_rng);
        let (toy, overridden) = match self.pending_override.take() {
            Some(t) => (t, t != choice.action),
            None => (choice.action, false),
        };
        let decision = Decision {
            toy,
            proposed: choice.action,
            overridden,
            entropy_bits: choice.entropy_bits,
            p_guess: p.get(toy).copied().unwrap_or(0.0),
        };
        let speech = &self.config.speech;
        let phrase_key = if speech.express_uncertainty {
            speech.levels[speech.level_index(choice.entropy_bits)]
                .key
                .clone()
        } else {
            String::new()
        };
        let record = DecisionRecord {
            round: self.game.round() + 1,
            problem: self.game.problem(),
            location: location as u32 + 1,
            trial,
            q: self.learner.q_row(location).to_vec(),
            p,
            entropy_bits: choice.entropy_bits,
            phrase_key,
            proposed: self.toy(choice.action),
            guess: self.toy(toy),
            overridden,
            excluded: (0..self.config.toys.len())
                .filter(|t| excluded & (1 << t) != 0)
                .map(|t| self.toy(t))
                .collect(),
        };
        self.record(now, EventKind::Decision(record))?;
        Ok(Input::Decided(decision))
    }

    fn learn(&mut self, now: Duration, o: TrialOutcome) -> Result<(), RecordError> {
        let TrialOutcome {
            round,
            problem,
            location,
            trial,
            decision,
            feedback,
            source,
            phrase_key: _,
            phrase,
            outcome,
            next_location,
        } = o;
        self.learner
            .update(location, decision.toy, feedback.reward(), next_location);
        let true_toy = self
            .placement
            .as_ref()
            .and_then(|p| p.get(location))
            .map(|&t| self.toy(t));
        let record = TrialRecord {
            round: round + 1,
            problem,
            location: location as u32 + 1,
            trial,
            true_toy,
            guess: self.toy(decision.toy),
            overridden: decision.overridden,
            feedback: feedback.sign(),
            source,
            entropy_bits: decision.entropy_bits,
            p_guess: decision.p_guess,
            phrase,
            q_after: self.learner.q_row(location).to_vec(),
            outcome: format!("{outcome:?}"),
        };
        self.record(now, EventKind::Trial(record))
    }
}

/// The children's answer to a guess, with their configured mistakes: one uniform draw per answer.
#[inline]
pub fn children_answer<R: rand::Rng + ?Sized>(
    guess_is_right: bool,
    false_positive: f64,
    false_negative: f64,
    rng: &mut R,
) -> Feedback {
    let u = crate::rng::uniform_f64(rng);
    match (guess_is_right, u) {
        (true, u) if u < false_negative => Feedback::Red,
        (true, _) => Feedback::Green,
        (false, u) if u < false_positive => Feedback::Green,
        (false, _) => Feedback::Red,
    }
}
