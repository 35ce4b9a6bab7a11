//! What goes into the game and what comes out: inputs (a decision, a press, an action done, the operator's
//! commands) and effects (point, say, play, wait for a press, learn), with the decision and a trial's outcome.

use serde::{Deserialize, Serialize};

use crate::config::Utterance;
use crate::game::{Feedback, Outcome};

/// Where a press came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeedbackSource {
    ButtonBox,
    Keyboard,
    Window,
    Simulated,
    Script,
    /// A `sense.button` event from another module of an IrisTK system.
    Broker,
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

/// What Kaspar is doing, as the window and the review show it ("Kaspar is awaiting feedback"). The game's own
/// states, and the few a review of a recording adds: before the start, just started, reacting to a press.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    #[default]
    NotStarted,
    Started,
    Idle,
    Speaking,
    Deciding,
    Pointing,
    Asking,
    AwaitingFeedback,
    Reacting,
    Paused,
    AwaitingSwap,
    TeachingPointing,
    Stopped,
    Finished,
}

impl Phase {
    /// The words for it.
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::NotStarted => "not started",
            Phase::Started => "started",
            Phase::Idle => "idle",
            Phase::Speaking => "speaking",
            Phase::Deciding => "deciding",
            Phase::Pointing => "pointing",
            Phase::Asking => "asking",
            Phase::AwaitingFeedback => "awaiting feedback",
            Phase::Reacting => "reacting",
            Phase::Paused => "paused",
            Phase::AwaitingSwap => "awaiting swap",
            Phase::TeachingPointing => "teaching pointing",
            Phase::Stopped => "stopped",
            Phase::Finished => "finished",
        }
    }
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
