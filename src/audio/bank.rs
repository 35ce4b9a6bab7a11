//! The clip bank: every phrase's clip, from a voice folder or the built-in voice, decoded once.

use super::*;

/// Every clip of a voice: a researcher's folder first, the built-in voice for what it lacks.
#[derive(Debug, Clone, Default)]
pub struct ClipBank {
    pub(super) clips: HashMap<String, Clip>,
    pub folder: Option<PathBuf>,
}

/// The file of `key` in `folder`, if there is one.
pub(super) fn file_in(folder: &Path, key: &str) -> Option<PathBuf> {
    EXTENSIONS
        .iter()
        .map(|ext| folder.join(format!("{key}.{ext}")))
        .find(|p| p.is_file())
}

/// Why a phrase has no usable clip.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ClipError {
    /// The clip's file could not be read (the reason, as the system gave it).
    #[error("cannot read {path}: {message}")]
    Read { path: String, message: String },
    #[error("cannot play {path}: {source}")]
    Decode { path: String, source: DecodeError },
    #[error("no clip {key}.ogg (or .wav, .flac, .mp3) in {} nor in the built-in voice", folder.display())]
    NotInFolder { key: String, folder: PathBuf },
    #[error("no clip {0} in the built-in voice")]
    NotBuiltIn(String),
}

impl ClipBank {
    /// Loads a clip for each phrase. Returns one message per phrase without a usable clip: a broken file
    /// (named, with the decoder's reason) or no file at all; those phrases are timed from their text.
    pub fn load(phrases: &[Utterance], folder: Option<&Path>) -> (Self, Vec<PartError>) {
        let mut bank = Self {
            clips: HashMap::new(),
            folder: folder.map(Path::to_path_buf),
        };
        let mut problems = Vec::new();
        for u in phrases {
            if bank.clips.contains_key(&u.key) {
                continue;
            }
            match bank.find(&u.key) {
                Ok(clip) => {
                    bank.clips.insert(u.key.clone(), clip);
                }
                Err(message) => problems.push(bank.problem(u, &message)),
            }
        }
        (bank, problems)
    }

    /// The message for a phrase without a usable clip.
    pub(super) fn problem(&self, u: &Utterance, message: &dyn std::fmt::Display) -> PartError {
        PartError::new(
            Part::Audio,
            format!(
                "{message}, for the phrase {:?} ({}): its text is shown instead",
                u.text, u.key
            ),
        )
    }

    pub(super) fn find(&self, key: &str) -> Result<Clip, ClipError> {
        if let Some(path) = self.folder.as_deref().and_then(|f| file_in(f, key)) {
            let source = path.display().to_string();
            let bytes = std::fs::read(&path).map_err(|e| ClipError::Read {
                path: source.clone(),
                message: e.to_string(),
            })?;
            let samples = decode(bytes).map_err(|e| ClipError::Decode {
                path: source.clone(),
                source: e,
            })?;
            return Ok(Self::clip(key, source, samples));
        }
        if let Some(decoded) = builtin_decoded().get(key) {
            return decoded.clone();
        }
        Err(match &self.folder {
            Some(f) => ClipError::NotInFolder {
                key: key.to_string(),
                folder: f.clone(),
            },
            None => ClipError::NotBuiltIn(key.to_string()),
        })
    }

    pub(super) fn clip(key: &str, source: String, samples: Vec<f32>) -> Clip {
        Clip {
            key: key.to_string(),
            source,
            envelope: envelope(&samples).into(),
            samples: samples.into(),
        }
    }

    pub fn get(&self, key: &str) -> Option<&Clip> {
        self.clips.get(key)
    }

    pub fn len(&self) -> usize {
        self.clips.len()
    }

    pub fn is_empty(&self) -> bool {
        self.clips.is_empty()
    }
}

/// The built-in voice, decoded once per process (every session of a run shares it).
pub(super) fn builtin_decoded() -> &'static HashMap<&'static str, Result<Clip, ClipError>> {
    static DECODED: std::sync::OnceLock<HashMap<&'static str, Result<Clip, ClipError>>> =
        std::sync::OnceLock::new();
    DECODED.get_or_init(|| {
        BUILTIN
            .iter()
            .map(|(key, bytes)| {
                let clip = decode(bytes.to_vec())
                    .map(|samples| ClipBank::clip(key, format!("builtin:{key}.ogg"), samples))
                    .map_err(|e| ClipError::Decode {
                        path: format!("builtin:{key}.ogg"),
                        source: e,
                    });
                (*key, clip)
            })
            .collect()
    })
}
