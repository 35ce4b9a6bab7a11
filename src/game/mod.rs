//! The game protocol as a state machine (the paper's sections 2 and 4): inputs in (the learner's decision,
//! feedback, "the robot finished", operator commands), effects out (point, say, play, wait for feedback, learn).
//! It holds no learner, no clock and no hardware: it asks for a decision and is told when an action is done.

pub mod children;
mod flow;
mod io;
pub mod rules;

pub use io::*;

use crate::config::{Config, ProtocolConfig, SpeechConfig, Utterance};
pub use rules::{Feedback, Outcome, ProblemTracker};

/// What to do when the current spoken or played action finishes.
#[derive(Debug, Clone, PartialEq)]
enum AfterAct {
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
        then: AfterAct,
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

    /// What Kaspar is doing, for the timeline and the window.
    pub fn phase(&self) -> Phase {
        match self.state {
            State::Idle => Phase::Idle,
            State::Busy { .. } => Phase::Speaking,
            State::Deciding => Phase::Deciding,
            State::Pointing { .. } => Phase::Pointing,
            State::Asking { .. } => Phase::Asking,
            State::AwaitingFeedback { .. } => Phase::AwaitingFeedback,
            State::Paused => Phase::Paused,
            State::AwaitingSwap => Phase::AwaitingSwap,
            State::TeachingPointing { .. } => Phase::TeachingPointing,
            State::Stopped { .. } => Phase::Stopped,
            State::Finished => Phase::Finished,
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
                        self.say("greeting", text, AfterAct::BeginRound, out);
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
                        AfterAct::TeachPointing(next)
                    } else {
                        AfterAct::Decide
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
                            }));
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
        assert_eq!(play.game.phase(), Phase::Paused);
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
        assert_eq!(play.game.phase(), Phase::Stopped);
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
        assert_eq!(play.game.phase(), Phase::AwaitingSwap);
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
            assert_eq!(play.game.phase(), Phase::TeachingPointing);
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
