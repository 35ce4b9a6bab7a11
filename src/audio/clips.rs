//! The clips: the default voice built into the program (a data table) and a decoded clip.

use super::*;

/// The default voice, generated at development time by tools/make-voice.sh and built into the program.
pub(super) const BUILTIN: &[(&str, &[u8])] = &[
    ("no_idea", include_bytes!("../../assets/sounds/no_idea.ogg")),
    (
        "not_sure",
        include_bytes!("../../assets/sounds/not_sure.ogg"),
    ),
    (
        "think_i_know",
        include_bytes!("../../assets/sounds/think_i_know.ogg"),
    ),
    (
        "question_monkey",
        include_bytes!("../../assets/sounds/question_monkey.ogg"),
    ),
    (
        "question_tiger",
        include_bytes!("../../assets/sounds/question_tiger.ogg"),
    ),
    (
        "question_cat",
        include_bytes!("../../assets/sounds/question_cat.ogg"),
    ),
    (
        "question_elephant",
        include_bytes!("../../assets/sounds/question_elephant.ogg"),
    ),
    (
        "question_pig",
        include_bytes!("../../assets/sounds/question_pig.ogg"),
    ),
    (
        "question_dog",
        include_bytes!("../../assets/sounds/question_dog.ogg"),
    ),
    (
        "greeting",
        include_bytes!("../../assets/sounds/greeting.ogg"),
    ),
    ("solved", include_bytes!("../../assets/sounds/solved.ogg")),
    (
        "green_reaction",
        include_bytes!("../../assets/sounds/green_reaction.ogg"),
    ),
    (
        "red_reaction",
        include_bytes!("../../assets/sounds/red_reaction.ogg"),
    ),
    (
        "swap_request",
        include_bytes!("../../assets/sounds/swap_request.ogg"),
    ),
    ("give_up", include_bytes!("../../assets/sounds/give_up.ogg")),
    (
        "farewell",
        include_bytes!("../../assets/sounds/farewell.ogg"),
    ),
    (
        "teach_pointing",
        include_bytes!("../../assets/sounds/teach_pointing.ogg"),
    ),
    (
        "pointing_logged",
        include_bytes!("../../assets/sounds/pointing_logged.ogg"),
    ),
    (
        "sound_monkey",
        include_bytes!("../../assets/sounds/sound_monkey.ogg"),
    ),
    (
        "sound_tiger",
        include_bytes!("../../assets/sounds/sound_tiger.ogg"),
    ),
    (
        "sound_cat",
        include_bytes!("../../assets/sounds/sound_cat.ogg"),
    ),
    (
        "sound_elephant",
        include_bytes!("../../assets/sounds/sound_elephant.ogg"),
    ),
    (
        "sound_pig",
        include_bytes!("../../assets/sounds/sound_pig.ogg"),
    ),
    (
        "sound_dog",
        include_bytes!("../../assets/sounds/sound_dog.ogg"),
    ),
];

/// The keys of the built-in voice.
pub fn builtin_keys() -> impl Iterator<Item = &'static str> {
    BUILTIN.iter().map(|(k, _)| *k)
}

/// One decoded clip.
#[derive(Debug, Clone)]
pub struct Clip {
    pub key: String,
    /// Where it came from: a file path, or `builtin:<key>.ogg`.
    pub source: String,
    /// Mono samples at [`RATE`].
    pub samples: Arc<[f32]>,
    /// Loudness per [`ENVELOPE_HZ`] frame, 0 (closed) to 1 (the clip's loud parts).
    pub envelope: Arc<[f32]>,
}

impl Clip {
    pub fn duration(&self) -> Duration {
        samples_duration(self.samples.len())
    }
}

pub(super) fn samples_duration(n: usize) -> Duration {
    crate::bounds::seconds(n as f64 / RATE as f64)
}
