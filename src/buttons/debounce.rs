//! Reports in, presses out: the debounce that turns the buttons' state over time into presses (contact
//! bounce recorded and ignored), the session command of each press, and the report processor that puts
//! parsing, debounce and the rate limit together for a HID box's reader.

use std::time::Duration;

use super::{BoxMapping, Buttons, parse_report, rate};
use crate::game::{Feedback, FeedbackSource, Input};
use crate::session::Command;

/// What the debouncer makes of a report.
#[derive(Debug, Clone, PartialEq)]
pub enum Press {
    /// A press to pass on as feedback.
    Accepted(Feedback),
    /// A press inside the debounce window of the last one: recorded, not applied.
    Bounce(Feedback),
    /// The stop button went down: never debounced (a second stop only stops again).
    Stop,
}

/// Turns the buttons' state over time into presses: a press is a button going down; one that comes within the
/// debounce window of the previous press of that button is contact bounce (or a nervous double press).
#[derive(Debug, Clone)]
pub struct Debouncer {
    window: Duration,
    last_state: Buttons,
    last_press: [Option<Duration>; 2],
}

impl Debouncer {
    pub fn new(window: Duration) -> Self {
        Self {
            window,
            last_state: Buttons::default(),
            last_press: [None, None],
        }
    }

    /// A new press is awaited (the session asks about a new guess): the next press of either button is a
    /// press of its own, never a bounce of one before the question, however soon it comes.
    pub fn forget_presses(&mut self) {
        self.last_press = [None, None];
    }

    /// The presses in a new state of the buttons at time `now`. Both buttons at once give two presses, green
    /// first; the game takes the first and ignores the other.
    pub fn update(&mut self, now: Duration, state: Buttons) -> Vec<Press> {
        let mut out = Vec::new();
        for (i, (down, was, value)) in [
            (state.green, self.last_state.green, Feedback::Green),
            (state.red, self.last_state.red, Feedback::Red),
        ]
        .into_iter()
        .enumerate()
        {
            if down && !was {
                let bounce =
                    self.last_press[i].is_some_and(|t| now.saturating_sub(t) < self.window);
                out.push(if bounce {
                    Press::Bounce(value)
                } else {
                    Press::Accepted(value)
                });
                self.last_press[i] = Some(now);
            }
        }
        if state.stop && !self.last_state.stop {
            out.push(Press::Stop);
        }
        self.last_state = state;
        out
    }
}

/// The session command for a press from the box.
pub fn press_command(press: &Press) -> Command {
    match press {
        Press::Accepted(value) => Command::Game(Input::Feedback {
            value: *value,
            source: FeedbackSource::ButtonBox,
        }),
        Press::Bounce(value) => Command::PressIgnored {
            value: *value,
            source: FeedbackSource::ButtonBox,
            reason: "within the debounce window of the previous press".into(),
        },
        Press::Stop => Command::Stop,
    }
}

/// Reports in, session commands out: parsing, debounce, the rate limit, and one warning for malformed reports
/// (a box that sends garbage keeps sending it; the timeline needs to hear it once, not a thousand times).
/// Presses beyond [`rate::BURST`] at once or [`rate::PER_SECOND`] a second (a stuck or chattering box) are
/// dropped, and [`ReportProcessor::tick`] says how many once a second; the stop has an allowance of its own.
#[derive(Debug, Clone)]
pub struct ReportProcessor {
    mapping: BoxMapping,
    debouncer: Debouncer,
    warned: bool,
    presses: rate::RateLimit,
    stops: rate::RateLimit,
}

/// The part's name in the timeline.
const BOX_PART: crate::session::Part = crate::session::Part::ButtonBox;

impl ReportProcessor {
    pub fn new(mapping: BoxMapping, debounce: Duration) -> Self {
        Self {
            mapping,
            debouncer: Debouncer::new(debounce),
            warned: false,
            presses: rate::RateLimit::default(),
            stops: rate::RateLimit::default(),
        }
    }

    /// One input report at time `now` (from any monotonic clock).
    pub fn on_report(&mut self, now: Duration, report: &[u8]) -> Vec<Command> {
        match parse_report(&self.mapping, report) {
            Ok(buttons) => self
                .debouncer
                .update(now, buttons)
                .iter()
                .filter(|p| match p {
                    Press::Stop => self.stops.admit(now),
                    Press::Accepted(_) | Press::Bounce(_) => self.presses.admit(now),
                })
                .map(press_command)
                .collect(),
            Err(e) => {
                tracing::warn!("button box: {e}");
                if std::mem::replace(&mut self.warned, true) {
                    Vec::new()
                } else {
                    vec![Command::PartWarning {
                        part: BOX_PART,
                        message: format!("report ignored: {e}"),
                    }]
                }
            }
        }
    }

    /// The warnings due at `now` for what the rate limit dropped: at most one a second for the presses and
    /// one for the stops, each with its count. The reader calls it after every read, report or not.
    pub fn tick(&mut self, now: Duration) -> Vec<Command> {
        [
            (
                "presses",
                self.presses.summary(now),
                self.presses.per_second(),
            ),
            ("stops", self.stops.summary(now), self.stops.per_second()),
        ]
        .into_iter()
        .filter_map(|(what, n, per)| {
            n.map(|n| Command::PartWarning {
                part: BOX_PART,
                message: rate::dropped_message(n, what, "the button box", per),
            })
        })
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::buttons::{learn_mapping, learn_stop_switch};

    /// A box with report id 1, green on byte 1 bit 0, red on byte 1 bit 1 (active high).
    fn mapping() -> BoxMapping {
        learn_mapping(Some(&[1, 0, 0]), &[1, 0b01, 0], &[1, 0b10, 0]).unwrap()
    }

    /// A chattering box (green down and up every 2 ms for 3 s): the burst and 5 presses a second reach the
    /// session, and one warning a second says how many were dropped; a chattering stop switch likewise.
    #[test]
    fn a_chattering_box_is_held_to_a_few_presses_a_second() {
        let ms = Duration::from_millis;
        let stop = learn_stop_switch(&[2, 0], &[2, 1]).unwrap();
        for (mapping, down, up) in [
            (mapping(), [1u8, 1, 0], [1u8, 0, 0]),
            (stop, [2, 1, 0], [2, 0, 0]),
        ] {
            let mut p = ReportProcessor::new(mapping, ms(30));
            let (mut passed, mut warnings) = (0, Vec::new());
            let mut take = |commands: Vec<Command>| {
                for c in commands {
                    match c {
                        Command::PartWarning { part, message } => {
                            assert_eq!(part.to_string(), "button box");
                            warnings.push(message);
                        }
                        _ => passed += 1,
                    }
                }
            };
            for i in 0..1500u64 {
                let t = ms(i * 2);
                take(p.on_report(t, &down));
                take(p.on_report(t + ms(1), &up));
                take(p.tick(t + ms(1)));
            }
            take(p.tick(ms(5000)));
            assert!((24..=26).contains(&passed), "{passed}");
            assert_eq!(warnings.len(), 3, "{warnings:?}");
            assert!(
                warnings.iter().all(|w| w.contains(
                    "from the button box dropped in the last second: more than 5 a second"
                )),
                "{warnings:?}"
            );
            let told: u64 = warnings
                .iter()
                .map(|w| w.split(' ').next().unwrap().parse::<u64>().unwrap())
                .sum();
            assert_eq!(told + passed, 1500, "every press is passed or counted");
        }
    }
}
