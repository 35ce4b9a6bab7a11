//! What kaspar-teach says on an IrisTK broker and what it takes from it: the recorded events turned into
//! IrisTK's `monitor.*` and `action.*` events (names and fields are a contract, listed in the guide's IrisTK chapter), and
//! the accepted `sense.button` and `action.kaspar.*` events turned into session commands.

use serde_json::{Map, Value, json};

use crate::config::Config;
use crate::game::{Feedback, FeedbackSource, Input};
use crate::session::Command;
use crate::timeline::{Act, EventKind, OperatorAction};

/// What the session's events become on the broker.
#[derive(Debug, Clone)]
pub struct Publisher {
    config: Config,
    session_id: String,
    group_id: String,
    condition: String,
}

/// One event to publish: its name and its parameters.
pub type Outgoing = (String, Map<String, Value>);

use super::params_of as params;

impl Publisher {
    pub fn new(config: Config, session_id: &str, group_id: &str, condition: &str) -> Self {
        Self {
            config,
            session_id: session_id.to_string(),
            group_id: group_id.to_string(),
            condition: condition.to_string(),
        }
    }

    /// The publisher of the session recorded at `timeline` (its file's stem is the session's id).
    pub fn for_timeline(
        config: &Config,
        timeline: &std::path::Path,
        meta: &crate::timeline::SessionMeta,
    ) -> Self {
        let id = timeline
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self::new(config.clone(), &id, &meta.group_id, &meta.condition)
    }

    /// `monitor.session.started`, also sent again to a broker that comes back.
    pub fn started(&self) -> Outgoing {
        (
            "monitor.session.started".into(),
            params(json!({
                "session_id": self.session_id,
                "group_id": self.group_id,
                "condition": self.condition,
            })),
        )
    }

    /// The toys' names with a value each, in the configured order.
    fn by_toy(&self, values: &[f64]) -> Value {
        let mut m = Map::new();
        for (toy, v) in self.config.toys.iter().zip(values) {
            m.insert(toy.clone(), json!(v));
        }
        Value::Object(m)
    }

    /// What a recorded event is on the broker (most events are nothing there).
    pub fn publish(&self, kind: &EventKind) -> Vec<Outgoing> {
        let one = |name: &str, v: Value| vec![(name.to_string(), params(v))];
        match kind {
            EventKind::Started => vec![self.started()],
            EventKind::Decision(d) => {
                let sentence = self.config.speech.guess_sentence(d.entropy_bits, &d.guess);
                one(
                    "monitor.kaspar.decision",
                    json!({
                        "round": d.round,
                        "problem": d.problem,
                        "trial": d.trial,
                        "location": d.location,
                        "guess": d.guess,
                        "entropy_bits": d.entropy_bits,
                        "level": d.phrase_key,
                        "text": crate::config::sentence_text(&sentence),
                        "probabilities": self.by_toy(&d.p),
                        "q": self.by_toy(&d.q),
                    }),
                )
            }
            EventKind::Act(Act::Say { sentence, .. }) => one(
                "action.speech",
                json!({ "text": crate::config::sentence_text(sentence) }),
            ),
            EventKind::Act(Act::Gesture { name }) => one("action.gesture", json!({ "name": name })),
            EventKind::AwaitFeedback { location, guess } => one(
                "monitor.kaspar.awaiting",
                json!({ "location": location, "guess": guess }),
            ),
            EventKind::Trial(t) => one(
                "monitor.kaspar.trial",
                json!({
                    "round": t.round,
                    "problem": t.problem,
                    "trial": t.trial,
                    "location": t.location,
                    "guess": t.guess,
                    "feedback": t.feedback.sign(),
                    "source": source_name(t.source),
                    "q": self.by_toy(&t.q_after),
                }),
            ),
            EventKind::ProblemEnded(p) => one(
                "monitor.kaspar.problem",
                json!({
                    "round": p.round,
                    "problem": p.problem,
                    "location": p.location,
                    "solved": p.solved,
                    "trials": p.trials,
                }),
            ),
            EventKind::Stopped { cause } => {
                one("monitor.kaspar.stopped", json!({ "cause": cause }))
            }
            EventKind::Refused { what, reason } => one(
                "monitor.kaspar.refused",
                json!({ "what": what, "reason": reason }),
            ),
            EventKind::Operator(OperatorAction::ReleaseStop) => {
                one("monitor.kaspar.released", json!({}))
            }
            EventKind::Ended { reason, .. } => {
                one("monitor.session.ended", json!({ "reason": reason }))
            }
            _ => Vec::new(),
        }
    }
}

/// A press's source as published (`button box`, `keyboard`, `window`, `simulated`, `script`, `iristk`).
pub fn source_name(source: FeedbackSource) -> &'static str {
    match source {
        FeedbackSource::ButtonBox => "button box",
        FeedbackSource::Keyboard => "keyboard",
        FeedbackSource::Window => "window",
        FeedbackSource::Simulated => "simulated",
        FeedbackSource::Script => "script",
        FeedbackSource::Broker => "iristk",
    }
}

/// The events kaspar-teach subscribes to.
pub const SUBSCRIBES: &str = "sense.button;action.kaspar.stop;action.kaspar.pause;\
     action.kaspar.resume;action.kaspar.gesture;action.kaspar.pose";

/// Which allowance of the link an accepted event draws on: presses, stops and the other commands are each
/// held to a few a second, apart from one another, so that a flood of one kind never holds back another.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Taken {
    Press,
    Stop,
    Command,
}

/// Whether kaspar-teach takes events of this name, and as what (`None`: ignored, its body not even read).
pub fn taken(name: &str) -> Option<Taken> {
    match name {
        "sense.button" => Some(Taken::Press),
        "action.kaspar.stop" => Some(Taken::Stop),
        "action.kaspar.pause"
        | "action.kaspar.resume"
        | "action.kaspar.gesture"
        | "action.kaspar.pose" => Some(Taken::Command),
        _ => None,
    }
}

/// What an accepted event asks.
#[derive(Debug, Clone, PartialEq)]
pub enum Asked {
    /// A press of the green or the red button (debounced by the client like the box's).
    Press(Feedback),
    /// The latched stop, as the STOP button.
    Stop,
    Command(Command),
}

/// What is wrong with an event kaspar-teach takes.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AskError {
    #[error("sense.button without \"button\": \"green\" or \"red\" (it has {0})")]
    NoButton(String),
    #[error("{0} without \"name\": the gesture or pose to play")]
    NoName(String),
}

/// A command from the broker, named by the module that sent it.
fn remote(body: &Map<String, Value>, command: Command) -> Asked {
    let sender = body
        .get("event_sender")
        .and_then(Value::as_str)
        .map_or_else(|| "?".into(), |s| crate::files::excerpt(s, 40));
    Asked::Command(Command::Remote {
        source: format!("IrisTK module {sender}"),
        command: Box::new(command),
    })
}

/// What an event from the broker asks, if it is one kaspar-teach takes (`None` for any other).
pub fn asked(name: &str, body: &Map<String, Value>) -> Result<Option<Asked>, AskError> {
    Ok(Some(match name {
        "sense.button" => match body.get("button").and_then(Value::as_str) {
            Some(b) if b.eq_ignore_ascii_case("green") => Asked::Press(Feedback::Green),
            Some(b) if b.eq_ignore_ascii_case("red") => Asked::Press(Feedback::Red),
            other => {
                let had = match other {
                    Some(b) => format!("{:?}", crate::files::excerpt(b, 40)),
                    None => crate::files::excerpt(
                        &body
                            .get("button")
                            .map_or("nothing".into(), std::string::ToString::to_string),
                        40,
                    ),
                };
                return Err(AskError::NoButton(had));
            }
        },
        "action.kaspar.stop" => Asked::Stop,
        "action.kaspar.pause" => remote(body, Command::Game(Input::Pause)),
        "action.kaspar.resume" => remote(body, Command::Game(Input::Resume)),
        "action.kaspar.gesture" | "action.kaspar.pose" => {
            let Some(what) = body.get("name").and_then(Value::as_str) else {
                return Err(AskError::NoName(name.to_string()));
            };
            let what = crate::files::excerpt(what, 80);
            remote(
                body,
                if name.ends_with("gesture") {
                    Command::Gesture(what)
                } else {
                    Command::Pose(what)
                },
            )
        }
        _ => return Ok(None),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timeline::{DecisionRecord, ProblemRecord};

    fn publisher() -> Publisher {
        Publisher::new(Config::default(), "S1", "G07", "TD")
    }

    #[test]
    fn a_decision_names_its_toys_and_the_sentence() {
        let p = publisher();
        let toys = p.config.toys.clone();
        let d = DecisionRecord {
            round: 1,
            problem: 2,
            location: 0,
            trial: 3,
            q: vec![0.5; toys.len()],
            p: vec![1.0 / toys.len() as f64; toys.len()],
            entropy_bits: 1.58,
            phrase_key: "no_idea".into(),
            proposed: toys[1].clone(),
            guess: toys[1].clone(),
            overridden: false,
            excluded: vec![],
        };
        let out = p.publish(&EventKind::Decision(d));
        let [(name, m)] = out.as_slice() else {
            panic!("{out:?}")
        };
        assert_eq!(name, "monitor.kaspar.decision");
        assert_eq!(m["trial"], 3);
        assert_eq!(m["guess"], toys[1].as_str());
        assert_eq!(m["probabilities"].as_object().unwrap().len(), toys.len());
        assert_eq!(m["q"][toys[0].as_str()], 0.5);
        assert!(
            m["text"].as_str().unwrap().contains(toys[1].as_str()),
            "{m:?}"
        );
        let ended = p.publish(&EventKind::Ended {
            reason: "normal".into(),
            detail: String::new(),
        });
        assert_eq!(ended[0].0, "monitor.session.ended");
        assert_eq!(ended[0].1["reason"], "normal");
        let problem = p.publish(&EventKind::ProblemEnded(ProblemRecord {
            round: 1,
            problem: 1,
            location: 2,
            trials: 4,
            solved: true,
            toy: None,
        }));
        assert_eq!(problem[0].1["solved"], true);
        assert!(p.publish(&EventKind::Paused).is_empty());
        let refused = p.publish(&EventKind::Refused {
            what: "resume from IrisTK module games".into(),
            reason: "after a stop only the console restarts Kaspar".into(),
        });
        assert_eq!(refused[0].0, "monitor.kaspar.refused");
        assert_eq!(refused[0].1["what"], "resume from IrisTK module games");
    }

    #[test]
    fn buttons_and_actions_are_asked_the_rest_ignored() {
        let body = |v: Value| params(v);
        assert_eq!(
            asked("sense.button", &body(json!({"button": "green"}))),
            Ok(Some(Asked::Press(Feedback::Green)))
        );
        assert_eq!(
            asked("sense.button", &body(json!({"button": "RED"}))),
            Ok(Some(Asked::Press(Feedback::Red)))
        );
        assert!(asked("sense.button", &body(json!({"button": "blue"}))).is_err());
        assert!(asked("sense.button", &body(json!({"button": 3}))).is_err());
        assert!(asked("sense.button", &body(json!({}))).is_err());
        assert_eq!(
            asked("action.kaspar.stop", &Map::new()),
            Ok(Some(Asked::Stop))
        );
        let remote = |c: Command| {
            Ok(Some(Asked::Command(Command::Remote {
                source: "IrisTK module games".into(),
                command: Box::new(c),
            })))
        };
        let from = |v: Value| body(v);
        assert_eq!(
            asked(
                "action.kaspar.pause",
                &from(json!({"event_sender": "games"}))
            ),
            remote(Command::Game(Input::Pause))
        );
        assert_eq!(
            asked(
                "action.kaspar.resume",
                &from(json!({"event_sender": "games"}))
            ),
            remote(Command::Game(Input::Resume))
        );
        assert_eq!(
            asked(
                "action.kaspar.gesture",
                &from(json!({"event_sender": "games", "name": "wave"}))
            ),
            remote(Command::Gesture("wave".into()))
        );
        assert_eq!(
            asked(
                "action.kaspar.pose",
                &from(json!({"event_sender": "games", "name": "happy"}))
            ),
            remote(Command::Pose("happy".into()))
        );
        assert!(asked("action.kaspar.gesture", &from(json!({}))).is_err());
        assert_eq!(asked("sense.speech", &Map::new()), Ok(None));
    }

    /// Every event subscribed to is taken, and as what `asked` makes of it; nothing else is.
    #[test]
    fn what_is_subscribed_is_what_is_taken() {
        let body = params(json!({"button": "green", "name": "wave", "event_sender": "m"}));
        for name in SUBSCRIBES.split(';') {
            let kind = taken(name);
            let asked = asked(name, &body).unwrap();
            match kind {
                Some(Taken::Press) => assert!(matches!(asked, Some(Asked::Press(_)))),
                Some(Taken::Stop) => assert_eq!(asked, Some(Asked::Stop)),
                Some(Taken::Command) => assert!(matches!(asked, Some(Asked::Command(_)))),
                None => panic!("{name} is subscribed to and not taken"),
            }
        }
        for name in [
            "sense.speech",
            "action.kaspar",
            "action.kaspar.stop.now",
            "",
        ] {
            assert_eq!(taken(name), None, "{name}");
            assert_eq!(asked(name, &body), Ok(None), "{name}");
        }
    }
}
