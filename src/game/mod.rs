//! The game protocol as a state machine (the paper's sections 2 and 4): inputs in (the learner's decision,
//! feedback, "the robot finished", operator commands), effects out (point, say, play, wait for feedback, learn).
//! It holds no learner, no clock and no hardware: it asks for a decision and is told when an action is done.

pub mod children;
pub mod rules;

use serde::{Deserialize, Serialize};

use crate::config::{Config, ProtocolConfig, SpeechConfig, Utterance};
pub use rules::{Feedback, Outcome, ProblemTracker};

/// Where a press came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeedbackSource {
    ButtonBox,
    Keyboard,
    Window,
    Simulated,
    Script,
}

/// The learner's (or the researcher's) choice for one trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// The toy Kaspar will name.
    pub toy: usize,
    /// The toy the learner proposed (differs from `toy` when overridden).
    pub proposed: usize,
    pub overridden: bool,
    /// Entropy of the choice distribution before the guess (bits).
    pub entropy_bits: f64,
    /// Probability the learner gave to `toy`.
    pub p_guess: f64,
}

/// What the game is told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Input {
    Start,
    /// The answer to [`Effect::Decide`].
    Decided(Decision),
    /// A blocking action ([`Effect::Point`], [`Effect::Say`], [`Effect::PlaySound`]) has finished.
    ActionDone {
        id: u64,
    },
    Feedback {
        value: Feedback,
        source: FeedbackSource,
    },
    Pause,
    /// Ends a pause; after a released stop, takes up the trial under way again (its guess is asked again).
    Resume,
    /// The robot was stopped: everything under way is dropped and remembered, nothing goes on until
    /// [`Input::Resume`] (which the session sends only after the stop was released).
    Stop,
    /// The toys have been swapped (steps 5-6).
    ToysSwapped,
    /// The pointing pose of a location has been stored (step 2).
    PointTaught {
        location: usize,
    },
    /// End the game now (operator), with a reason.
    End {
        reason: String,
    },
}

/// A trial as the game knows it when its feedback arrives: the session adds the learner's side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// 0-based round (a swap starts a new round).
    pub round: u32,
    /// 1-based problem number over the session.
    pub problem: u32,
    pub location: usize,
    /// 1-based trial number within the problem.
    pub trial: u32,
    pub decision: Decision,
    pub feedback: Feedback,
    pub source: FeedbackSource,
    /// The phrase key of the uncertainty level that was said (empty when uncertainty is not expressed).
    pub phrase_key: String,
    pub phrase: String,
    pub outcome: Outcome,
    /// The location of the next trial (for gamma > 0), `None` when the game ends.
    pub next_location: Option<usize>,
}

/// What the game asks for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Effect {
    /// Ask the learner for a choice at this location; answer with [`Input::Decided`]. `excluded` is a mask of
    /// toys the deduction option rules out.
    Decide {
        location: usize,
        trial: u32,
        excluded: u64,
    },
    /// Point at a location; answer with `ActionDone { id }`.
    Point {
        id: u64,
        location: usize,
    },
    /// Say a sentence; answer with `ActionDone { id }`.
    Say {
        id: u64,
        sentence: Vec<Utterance>,
    },
    /// Play a sound clip; answer with `ActionDone { id }`.
    PlaySound {
        id: u64,
        key: String,
    },
    /// Kaspar waits for the children's press.
    AwaitFeedback {
        location: usize,
        guess: usize,
    },
    /// A press was accepted: confirm it with the beep.
    Beep,
    /// Kaspar's body reacts at once (not waited for): the configured gesture for green or red.
    Gesture {
        name: String,
    },
    /// Apply the trial's reward to the learner and record the trial.
    Learn(TrialOutcome),
    /// A press that arrived when no guess was waiting: recorded, never applied.
    FeedbackIgnored {
        value: Feedback,
        source: FeedbackSource,
        reason: String,
    },
    ProblemStarted {
        round: u32,
        problem: u32,
        location: usize,
    },
    ProblemEnded {
        round: u32,
        problem: u32,
        location: usize,
        trials: u32,
        solved: bool,
        toy: Option<usize>,
    },
    RoundStarted {
        round: u32,
    },
    /// Kaspar waits for the toys to be swapped; answer with [`Input::ToysSwapped`].
    AwaitSwap,
    /// Kaspar waits for its pointing pose for a location; answer with [`Input::PointTaught`].
    AwaitPointTeaching {
        location: usize,
    },
    Paused,
    Resumed,
    /// The game is stopped (latched) in this state.
    Stopped,
    Finished {
        reason: String,
    },
}

/// What to do when the current spoken or played action finishes.
#[derive(Debug, Clone, PartialEq)]
enum Then {
    BeginRound,
    TeachPointing(usize),
    Decide,
    PlaySolvedSound(usize),
    Advance,
    AwaitSwap,
    Finished(String),
}

#[derive(Debug, Clone, PartialEq)]
enum State {
    Idle,
    Busy {
        id: u64,
        then: Then,
    },
    Deciding,
    Pointing {
        id: u64,
        decision: Decision,
    },
    Asking {
        id: u64,
        decision: Decision,
        phrase_key: String,
        phrase: String,
    },
    AwaitingFeedback {
        decision: Decision,
        phrase_key: String,
        phrase: String,
    },
    Paused,
    AwaitingSwap,
    TeachingPointing {
        location: usize,
    },
    /// Stopped by the robot's stop, with what was under way.
    Stopped {
        interrupted: Box<State>,
    },
    Finished,
}

/// The game of one session.
#[derive(Debug, Clone, PartialEq)]
pub struct Game {
    toys: Vec<String>,
    locations: usize,
    protocol: ProtocolConfig,
    speech: SpeechConfig,
    state: State,
    round: u32,
    problem: u32,
    location: usize,
    tracker: ProblemTracker,
    confirmed: Vec<Option<usize>>,
    paused: bool,
    next_id: u64,
    total_trials: u32,
    trial_limit: Option<u32>,
}

impl Game {
    pub fn new(config: &Config) -> Self {
        Self {
            toys: config.toys.clone(),
            locations: config.locations,
            protocol: config.protocol.clone(),
            speech: config.speech.clone(),
            state: State::Idle,
            round: 0,
            problem: 0,
            location: 0,
            tracker: ProblemTracker::new(),
            confirmed: vec![None; config.locations],
            paused: false,
            next_id: 1,
            total_trials: 0,
            trial_limit: None,
        }
    }

    /// End the game (with the farewell) once this many trials have been played in all.
    pub fn with_trial_limit(mut self, limit: Option<u32>) -> Self {
        self.trial_limit = limit;
        self
    }

    pub fn round(&self) -> u32 {
        self.round
    }

    /// The 1-based number of the current problem (0 before the first).
    pub fn problem(&self) -> u32 {
        self.problem
    }

    pub fn location(&self) -> usize {
        self.location
    }

    /// The 1-based number of the trial under way (or next) in the current problem.
    pub fn current_trial(&self) -> u32 {
        self.tracker.trials() + 1
    }

    pub fn total_trials(&self) -> u32 {
        self.total_trials
    }

    pub fn is_finished(&self) -> bool {
        self.state == State::Finished
    }

    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Stopped by the robot's stop (and not resumed since).
    pub fn is_stopped(&self) -> bool {
        matches!(self.state, State::Stopped { .. })
    }

    /// The location whose pointing pose is being taught (step 2), if any.
    pub fn teaching_location(&self) -> Option<usize> {
        match self.state {
            State::TeachingPointing { location } => Some(location),
            _ => None,
        }
    }

    pub fn is_awaiting_feedback(&self) -> bool {
        matches!(self.state, State::AwaitingFeedback { .. })
    }

    /// The decision waiting for feedback, if any.
    pub fn pending_decision(&self) -> Option<Decision> {
        match &self.state {
            State::Pointing { decision, .. }
            | State::Asking { decision, .. }
            | State::AwaitingFeedback { decision, .. } => Some(*decision),
            _ => None,
        }
    }

    /// A short name of the current state, for the timeline and the window.
    pub fn state_name(&self) -> &'static str {
        match self.state {
            State::Idle => "idle",
            State::Busy { .. } => "speaking",
            State::Deciding => "deciding",
            State::Pointing { .. } => "pointing",
            State::Asking { .. } => "asking",
            State::AwaitingFeedback { .. } => "awaiting feedback",
            State::Paused => "paused",
            State::AwaitingSwap => "awaiting swap",
            State::TeachingPointing { .. } => "teaching pointing",
            State::Stopped { .. } => "stopped",
            State::Finished => "finished",
        }
    }

    /// Keeps action ids increasing across a restored snapshot (undo), so a late `ActionDone` of an action
    /// started after the snapshot can never match one started after the restore.
    pub fn restore_from(&mut self, snapshot: Game) {
        let next_id = self.next_id;
        *self = snapshot;
        self.next_id = self.next_id.max(next_id);
    }

    /// Feeds one input; returns the effects in the order they must happen.
    pub fn handle(&mut self, input: Input) -> Vec<Effect> {
        let mut out = Vec::new();
        self.step(input, &mut out);
        out
    }

    fn step(&mut self, input: Input, out: &mut Vec<Effect>) {
        if self.state == State::Finished {
            if let Input::Feedback { value, source } = input {
                out.push(Effect::FeedbackIgnored {
                    value,
                    source,
                    reason: "the game has finished".into(),
                });
            }
            return;
        }
        if let State::Stopped { .. } = self.state {
            self.stopped_step(input, out);
            return;
        }
        match input {
            Input::Stop => {
                let interrupted = Box::new(std::mem::replace(&mut self.state, State::Idle));
                self.state = State::Stopped { interrupted };
                self.paused = true;
                out.push(Effect::Stopped);
            }
            Input::Start => {
                if self.state == State::Idle {
                    if self.protocol.greet {
                        let text = self.speech.greeting.clone();
                        self.say("greeting", text, Then::BeginRound, out);
                    } else {
                        self.begin_round(out);
                    }
                }
            }
            Input::Decided(decision) => {
                if self.state == State::Deciding {
                    let id = self.take_id();
                    self.state = State::Pointing { id, decision };
                    out.push(Effect::Point {
                        id,
                        location: self.location,
                    });
                }
            }
            Input::ActionDone { id } => self.action_done(id, out),
            Input::Feedback { value, source } => self.feedback(value, source, out),
            Input::Pause => {
                if !self.paused {
                    self.paused = true;
                    out.push(Effect::Paused);
                }
            }
            Input::Resume => {
                if self.paused {
                    self.paused = false;
                    out.push(Effect::Resumed);
                    if self.state == State::Paused {
                        self.decide(out);
                    }
                }
            }
            Input::ToysSwapped => {
                if self.state == State::AwaitingSwap {
                    self.round += 1;
                    self.begin_round(out);
                }
            }
            Input::PointTaught { location } => {
                if self.state == (State::TeachingPointing { location }) {
                    let next = location + 1;
                    let then = if next < self.locations {
                        Then::TeachPointing(next)
                    } else {
                        Then::Decide
                    };
                    if next >= self.locations {
                        self.location = 0;
                        self.begin_problem_effects(out);
                    }
                    let text = self.speech.pointing_logged.clone();
                    self.say("pointing_logged", text, then, out);
                }
            }
            Input::End { reason } => self.finish(reason, out),
        }
    }

    /// While stopped only a resume or the end does anything; a press is ignored as "stopped".
    fn stopped_step(&mut self, input: Input, out: &mut Vec<Effect>) {
        match input {
            Input::Feedback { value, source } => out.push(Effect::FeedbackIgnored {
                value,
                source,
                reason: "stopped".into(),
            }),
            Input::Resume => {
                let State::Stopped { interrupted } =
                    std::mem::replace(&mut self.state, State::Idle)
                else {
                    return;
                };
                self.paused = false;
                out.push(Effect::Resumed);
                self.take_up(*interrupted, out);
            }
            // the end of a stopped game says no farewell: the voice is silent while stopped
            Input::End { reason } => {
                self.state = State::Finished;
                out.push(Effect::Finished { reason });
            }
            _ => {}
        }
    }

    /// Goes on with what a stop interrupted: a guess is pointed at and asked again, a cut sentence is not
    /// repeated (what was to follow it comes), a wait is announced again.
    fn take_up(&mut self, interrupted: State, out: &mut Vec<Effect>) {
        match interrupted {
            State::Pointing { decision, .. }
            | State::Asking { decision, .. }
            | State::AwaitingFeedback { decision, .. } => {
                let id = self.take_id();
                self.state = State::Pointing { id, decision };
                out.push(Effect::Point {
                    id,
                    location: self.location,
                });
            }
            State::Busy { then, .. } => self.then(then, out),
            State::Deciding | State::Paused => self.decide(out),
            State::AwaitingSwap => {
                self.state = State::AwaitingSwap;
                out.push(Effect::AwaitSwap);
            }
            State::TeachingPointing { location } => {
                self.state = State::TeachingPointing { location };
                out.push(Effect::AwaitPointTeaching { location });
            }
            other @ (State::Idle | State::Finished | State::Stopped { .. }) => self.state = other,
        }
    }

    fn take_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    fn say(&mut self, key: &str, text: String, then: Then, out: &mut Vec<Effect>) {
        if text.is_empty() {
            self.then(then, out);
            return;
        }
        let id = self.take_id();
        self.state = State::Busy { id, then };
        out.push(Effect::Say {
            id,
            sentence: vec![Utterance::new(key, text)],
        });
    }

    fn then(&mut self, then: Then, out: &mut Vec<Effect>) {
        match then {
            Then::BeginRound => self.begin_round(out),
            Then::TeachPointing(location) => {
                self.state = State::TeachingPointing { location };
                out.push(Effect::AwaitPointTeaching { location });
            }
            Then::Decide => self.decide(out),
            Then::PlaySolvedSound(toy) => {
                let id = self.take_id();
                self.state = State::Busy {
                    id,
                    then: Then::Advance,
                };
                out.push(Effect::PlaySound {
                    id,
                    key: format!("sound_{}", self.toys[toy]),
                });
            }
            Then::Advance => self.advance(out),
            Then::AwaitSwap => {
                self.state = State::AwaitingSwap;
                out.push(Effect::AwaitSwap);
            }
            Then::Finished(reason) => {
                self.state = State::Finished;
                out.push(Effect::Finished { reason });
            }
        }
    }

    fn begin_round(&mut self, out: &mut Vec<Effect>) {
        self.confirmed.iter_mut().for_each(|c| *c = None);
        self.location = 0;
        out.push(Effect::RoundStarted { round: self.round });
        if self.protocol.teach_pointing && self.round == 0 {
            let text = self.speech.teach_pointing.clone();
            self.say("teach_pointing", text, Then::TeachPointing(0), out);
        } else {
            self.begin_problem_effects(out);
            self.decide(out);
        }
    }

    fn begin_problem_effects(&mut self, out: &mut Vec<Effect>) {
        self.problem += 1;
        self.tracker = ProblemTracker::new();
        out.push(Effect::ProblemStarted {
            round: self.round,
            problem: self.problem,
            location: self.location,
        });
    }

    fn trial_limit_reached(&self) -> bool {
        self.trial_limit
            .is_some_and(|limit| self.total_trials >= limit)
    }

    fn decide(&mut self, out: &mut Vec<Effect>) {
        if self.trial_limit_reached() {
            self.finish("the scripted trials ran out".into(), out);
            return;
        }
        if self.paused {
            self.state = State::Paused;
            return;
        }
        let excluded = if self.protocol.deduction {
            self.confirmed
                .iter()
                .enumerate()
                .filter(|(loc, _)| *loc != self.location)
                .filter_map(|(_, toy)| *toy)
                .fold(0u64, |m, t| m | (1 << t))
        } else {
            0
        };
        self.state = State::Deciding;
        out.push(Effect::Decide {
            location: self.location,
            trial: self.tracker.trials() + 1,
            excluded,
        });
    }

    fn action_done(&mut self, done: u64, out: &mut Vec<Effect>) {
        match std::mem::replace(&mut self.state, State::Idle) {
            State::Busy { id, then } if id == done => self.then(then, out),
            State::Pointing { id, decision } if id == done => {
                let sentence = self
                    .speech
                    .guess_sentence(decision.entropy_bits, &self.toys[decision.toy]);
                let (phrase_key, phrase) = if self.speech.express_uncertainty && sentence.len() > 1
                {
                    (sentence[0].key.clone(), sentence[0].text.clone())
                } else {
                    (String::new(), String::new())
                };
                let id = self.take_id();
                self.state = State::Asking {
                    id,
                    decision,
                    phrase_key,
                    phrase,
                };
                out.push(Effect::Say { id, sentence });
            }
            State::Asking {
                id,
                decision,
                phrase_key,
                phrase,
            } if id == done => {
                self.state = State::AwaitingFeedback {
                    decision,
                    phrase_key,
                    phrase,
                };
                out.push(Effect::AwaitFeedback {
                    location: self.location,
                    guess: decision.toy,
                });
            }
            other => self.state = other, // a stale or unknown completion changes nothing
        }
    }

    fn next_problem_location(&self) -> Option<usize> {
        if self.location + 1 < self.locations {
            Some(self.location + 1)
        } else if self.round < self.protocol.swap_rounds {
            Some(0)
        } else {
            None
        }
    }

    fn feedback(&mut self, value: Feedback, source: FeedbackSource, out: &mut Vec<Effect>) {
        if !self.is_awaiting_feedback() {
            out.push(Effect::FeedbackIgnored {
                value,
                source,
                reason: format!("no guess is waiting for feedback ({})", self.state_name()),
            });
            return;
        }
        let State::AwaitingFeedback {
            decision,
            phrase_key,
            phrase,
        } = std::mem::replace(&mut self.state, State::Idle)
        else {
            return;
        };
        out.push(Effect::Beep);
        let gesture = match value {
            Feedback::Green => &self.protocol.green_gesture,
            Feedback::Red => &self.protocol.red_gesture,
        };
        if !gesture.is_empty() {
            out.push(Effect::Gesture {
                name: gesture.clone(),
            });
        }
        let outcome = self.tracker.record(
            decision.toy,
            value,
            self.protocol.confirmation_trial,
            self.protocol.max_trials_per_problem,
        );
        self.total_trials += 1;
        let next_location = match outcome {
            Outcome::Continue => Some(self.location),
            _ => self.next_problem_location(),
        };
        out.push(Effect::Learn(TrialOutcome {
            round: self.round,
            problem: self.problem,
            location: self.location,
            trial: self.tracker.trials(),
            decision,
            feedback: value,
            source,
            phrase_key,
            phrase,
            outcome,
            next_location,
        }));
        match outcome {
            Outcome::Solved => {
                self.confirmed[self.location] = Some(decision.toy);
                out.push(self.problem_ended(true, Some(decision.toy)));
                let text = self.speech.solved.clone();
                self.say("solved", text, Then::PlaySolvedSound(decision.toy), out);
            }
            Outcome::GaveUp => {
                out.push(self.problem_ended(false, None));
                let text = self.speech.give_up.clone();
                self.say("give_up", text, Then::Advance, out);
            }
            Outcome::Continue => {
                let (key, text) = match value {
                    Feedback::Green => ("green_reaction", self.speech.green_reaction.clone()),
                    Feedback::Red => ("red_reaction", self.speech.red_reaction.clone()),
                };
                self.say(key, text, Then::Decide, out);
            }
        }
    }

    fn problem_ended(&self, solved: bool, toy: Option<usize>) -> Effect {
        Effect::ProblemEnded {
            round: self.round,
            problem: self.problem,
            location: self.location,
            trials: self.tracker.trials(),
            solved,
            toy,
        }
    }

    fn advance(&mut self, out: &mut Vec<Effect>) {
        if self.trial_limit_reached() {
            self.finish("the scripted trials ran out".into(), out);
        } else if self.location + 1 < self.locations {
            self.location += 1;
            self.begin_problem_effects(out);
            self.decide(out);
        } else if self.round < self.protocol.swap_rounds {
            let text = self.speech.swap_request.clone();
            self.say("swap_request", text, Then::AwaitSwap, out);
        } else {
            self.finish("every toy has been named".into(), out);
        }
    }

    fn finish(&mut self, reason: String, out: &mut Vec<Effect>) {
        if self.protocol.greet {
            let text = self.speech.farewell.clone();
            self.say("farewell", text, Then::Finished(reason), out);
        } else {
            self.state = State::Finished;
            out.push(Effect::Finished { reason });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plays the game with a fixed guesser and answerer, finishing every action at once.
    struct Play {
        game: Game,
        log: Vec<Effect>,
    }

    impl Play {
        fn new(config: &Config) -> Self {
            Self {
                game: Game::new(config),
                log: Vec::new(),
            }
        }

        /// Feeds an input and answers decisions and completions until the game waits for something else.
        fn feed(&mut self, input: Input, guess: &mut dyn FnMut(usize, u32) -> usize) {
            let mut queue = vec![input];
            while let Some(input) = queue.pop() {
                for e in self.game.handle(input) {
                    match &e {
                        Effect::Decide {
                            location, trial, ..
                        } => {
                            let toy = guess(*location, *trial);
                            queue.push(Input::Decided(Decision {
                                toy,
                                proposed: toy,
                                overridden: false,
                                entropy_bits: 2.5,
                                p_guess: 0.2,
                            }))
                        }
                        Effect::Point { id, .. }
                        | Effect::Say { id, .. }
                        | Effect::PlaySound { id, .. } => queue.push(Input::ActionDone { id: *id }),
                        _ => {}
                    }
                    self.log.push(e);
                }
            }
        }

        fn press(&mut self, f: Feedback, guess: &mut dyn FnMut(usize, u32) -> usize) {
            self.feed(
                Input::Feedback {
                    value: f,
                    source: FeedbackSource::Window,
                },
                guess,
            );
        }

        fn count(&self, pred: impl Fn(&Effect) -> bool) -> usize {
            self.log.iter().filter(|e| pred(e)).count()
        }
    }

    fn truthful(play: &mut Play, truth: &[usize], guess: &mut dyn FnMut(usize, u32) -> usize) {
        for _ in 0..200 {
            let Some(d) = play.game.pending_decision() else {
                return;
            };
            let f = if truth[play.game.location()] == d.toy {
                Feedback::Green
            } else {
                Feedback::Red
            };
            play.press(f, guess);
        }
    }

    #[test]
    fn the_study_game_points_says_and_waits_in_order() {
        let cfg = Config::default();
        let mut play = Play::new(&cfg);
        // guess toy = trial - 1: wrong, wrong, right at trial 3, confirmed at trial 4
        let mut guess = |_loc: usize, trial: u32| (trial as usize - 1).min(2);
        play.feed(Input::Start, &mut guess);
        assert!(play.game.is_awaiting_feedback());
        let kinds: Vec<&str> = play
            .log
            .iter()
            .map(|e| match e {
                Effect::Say { .. } => "say",
                Effect::Decide { .. } => "decide",
                Effect::Point { .. } => "point",
                Effect::AwaitFeedback { .. } => "await",
                Effect::RoundStarted { .. } => "round",
                Effect::ProblemStarted { .. } => "problem",
                _ => "other",
            })
            .collect();
        assert_eq!(
            kinds,
            ["say", "round", "problem", "decide", "point", "say", "await"]
        );
        truthful(&mut play, &[2, 2, 2], &mut guess);
        assert!(play.game.is_finished());
        let ended: Vec<(u32, bool)> = play
            .log
            .iter()
            .filter_map(|e| match e {
                Effect::ProblemEnded { trials, solved, .. } => Some((*trials, *solved)),
                _ => None,
            })
            .collect();
        assert_eq!(ended, vec![(4, true), (4, true), (4, true)]);
        // every accepted press beeps; a solved problem plays the toy's sound
        assert_eq!(play.count(|e| matches!(e, Effect::Beep)), 12);
        assert_eq!(
            play.count(|e| matches!(e, Effect::PlaySound { key, .. } if key == "sound_cat")),
            3
        );
        assert!(matches!(play.log.last(), Some(Effect::Finished { .. })));
    }

    #[test]
    fn feedback_with_no_guess_waiting_is_ignored() {
        let cfg = Config::default();
        let mut play = Play::new(&cfg);
        let mut guess = |_: usize, _: u32| 0;
        play.press(Feedback::Green, &mut guess); // before the start
        assert!(matches!(play.log[0], Effect::FeedbackIgnored { .. }));
        // during the greeting: hold the completion back
        let effects = play.game.handle(Input::Start);
        let Effect::Say { id, .. } = effects[0] else {
            panic!("greeting first")
        };
        let ignored = play.game.handle(Input::Feedback {
            value: Feedback::Red,
            source: FeedbackSource::ButtonBox,
        });
        assert!(matches!(ignored[0], Effect::FeedbackIgnored { .. }));
        assert!(!ignored.iter().any(|e| matches!(e, Effect::Learn(_))));
        play.feed(Input::ActionDone { id }, &mut guess);
        assert!(play.game.is_awaiting_feedback());
        // a stale completion changes nothing
        assert!(play.game.handle(Input::ActionDone { id }).is_empty());
        assert!(play.game.is_awaiting_feedback());
    }

    #[test]
    fn the_cap_ends_a_problem_unsolved() {
        let mut cfg = Config::default();
        cfg.protocol.max_trials_per_problem = 3;
        let mut play = Play::new(&cfg);
        let mut guess = |_: usize, _: u32| 0;
        play.feed(Input::Start, &mut guess);
        for _ in 0..3 {
            play.press(Feedback::Red, &mut guess);
        }
        assert!(play.log.iter().any(|e| matches!(
            e,
            Effect::ProblemEnded {
                solved: false,
                trials: 3,
                location: 0,
                ..
            }
        )));
        assert_eq!(play.game.location(), 1);
        assert!(play.game.is_awaiting_feedback());
    }

    #[test]
    fn pause_holds_the_next_decision_until_resume() {
        let cfg = Config::default();
        let mut play = Play::new(&cfg);
        let mut guess = |_: usize, _: u32| 0;
        play.feed(Input::Start, &mut guess);
        play.feed(Input::Pause, &mut guess);
        let decisions = play.count(|e| matches!(e, Effect::Decide { .. }));
        play.press(Feedback::Red, &mut guess); // the waiting trial still takes its press
        assert_eq!(
            play.count(|e| matches!(e, Effect::Decide { .. })),
            decisions
        );
        assert_eq!(play.game.state_name(), "paused");
        play.feed(Input::Resume, &mut guess);
        assert_eq!(
            play.count(|e| matches!(e, Effect::Decide { .. })),
            decisions + 1
        );
        assert!(play.game.is_awaiting_feedback());
    }

    /// A stop while a guess waits drops it; presses while stopped are ignored as "stopped"; the resume asks
    /// the same guess again (pointing first), and nothing else (no stale completion) moves the game meanwhile.
    #[test]
    fn a_stop_latches_until_resume_and_the_guess_is_asked_again() {
        let cfg = Config::default();
        let mut play = Play::new(&cfg);
        let mut guess = |_: usize, _: u32| 2;
        play.feed(Input::Start, &mut guess);
        assert!(play.game.is_awaiting_feedback());
        let waiting = play.game.pending_decision().unwrap();
        let effects = play.game.handle(Input::Stop);
        assert_eq!(effects, vec![Effect::Stopped]);
        assert!(play.game.is_stopped() && play.game.is_paused());
        assert_eq!(play.game.state_name(), "stopped");
        for input in [
            Input::Feedback {
                value: Feedback::Green,
                source: FeedbackSource::ButtonBox,
            },
            Input::ActionDone { id: 1 },
            Input::Pause,
            Input::ToysSwapped,
            Input::Stop,
        ] {
            let effects = play.game.handle(input.clone());
            assert!(
                effects.iter().all(
                    |e| matches!(e, Effect::FeedbackIgnored { reason, .. } if reason == "stopped")
                ),
                "{input:?} gave {effects:?}"
            );
            assert!(play.game.is_stopped());
        }
        let effects = play.game.handle(Input::Resume);
        assert_eq!(effects[0], Effect::Resumed);
        let Effect::Point { id, location } = effects[1] else {
            panic!("{effects:?}");
        };
        assert_eq!(location, 0);
        assert_eq!(play.game.pending_decision(), Some(waiting));
        play.feed(Input::ActionDone { id }, &mut guess);
        assert!(play.game.is_awaiting_feedback());
        assert_eq!(play.game.pending_decision(), Some(waiting));
    }

    #[test]
    fn the_end_of_a_stopped_game_says_no_farewell() {
        let cfg = Config::default();
        let mut play = Play::new(&cfg);
        play.feed(Input::Start, &mut |_, _| 0);
        play.game.handle(Input::Stop);
        let effects = play.game.handle(Input::End {
            reason: "the window closed".into(),
        });
        assert_eq!(
            effects,
            vec![Effect::Finished {
                reason: "the window closed".into()
            }]
        );
    }

    #[test]
    fn swap_rounds_relearn_after_the_toys_move() {
        let mut cfg = Config::default();
        cfg.protocol.swap_rounds = 1;
        let mut play = Play::new(&cfg);
        let mut guess = |loc: usize, _: u32| loc;
        play.feed(Input::Start, &mut guess);
        truthful(&mut play, &[0, 1, 2], &mut guess);
        assert_eq!(play.game.state_name(), "awaiting swap");
        assert!(play.log.iter().any(|e| matches!(e, Effect::AwaitSwap)));
        play.feed(Input::ToysSwapped, &mut guess);
        assert_eq!(play.game.round(), 1);
        truthful(&mut play, &[0, 1, 2], &mut guess);
        assert!(play.game.is_finished());
        assert_eq!(
            play.count(|e| matches!(e, Effect::ProblemEnded { solved: true, .. })),
            6
        );
    }

    #[test]
    fn teaching_pointing_comes_first_when_configured() {
        let mut cfg = Config::default();
        cfg.protocol.teach_pointing = true;
        let mut play = Play::new(&cfg);
        let mut guess = |_: usize, _: u32| 0;
        play.feed(Input::Start, &mut guess);
        for loc in 0..3 {
            assert_eq!(play.game.state_name(), "teaching pointing");
            play.feed(Input::PointTaught { location: loc }, &mut guess);
        }
        assert_eq!(
            play.count(|e| matches!(e, Effect::AwaitPointTeaching { .. })),
            3
        );
        assert!(play.game.is_awaiting_feedback());
    }

    #[test]
    fn deduction_excludes_toys_confirmed_elsewhere() {
        let mut cfg = Config::default();
        cfg.protocol.deduction = true;
        let mut play = Play::new(&cfg);
        let mut guess = |loc: usize, _: u32| loc + 3;
        play.feed(Input::Start, &mut guess);
        truthful(&mut play, &[3, 4, 5], &mut guess);
        let excluded: Vec<u64> = play
            .log
            .iter()
            .filter_map(|e| match e {
                Effect::Decide {
                    location: 2,
                    excluded,
                    ..
                } => Some(*excluded),
                _ => None,
            })
            .collect();
        assert_eq!(excluded[0], (1 << 3) | (1 << 4));
    }

    #[test]
    fn a_trial_limit_ends_with_the_farewell() {
        let cfg = Config::default();
        let mut play = Play {
            game: Game::new(&cfg).with_trial_limit(Some(2)),
            log: Vec::new(),
        };
        let mut guess = |_: usize, _: u32| 0;
        play.feed(Input::Start, &mut guess);
        play.press(Feedback::Red, &mut guess);
        play.press(Feedback::Red, &mut guess);
        assert!(play.game.is_finished());
        assert_eq!(play.game.total_trials(), 2);
        assert!(
            play.log.iter().any(
                |e| matches!(e, Effect::Say { sentence, .. } if sentence[0].key == "farewell")
            )
        );
    }
}
