//! A recording's media side file (`X.media.ron` beside `X.ron`): the video or sound of the session (a
//! camcorder's file aligned to it, or the session's own recording), where it is and how its time maps onto
//! the session's: session time `t` is media time `t + offset_s`. Read tolerantly (none yet is no media);
//! what is wrong in it is said, never guessed.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The side file's suffix.
pub const SUFFIX: &str = ".media.ron";
/// The suffix of the room's video recorded beside a session.
pub const VIDEO_SUFFIX: &str = ".video.mkv";

/// The most an offset can be: a day (a camera started the day before is a wrong file, not an offset).
pub const MAX_OFFSET_S: f64 = 86_400.0;

/// How a session's media lines up with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MediaLink {
    /// The media file: relative to the recording's folder, or absolute.
    pub file: String,
    /// Media time minus session time, in seconds: the session's start is at `offset_s` in the media.
    pub offset_s: f64,
    /// How sure the alignment is (0 to 1; 1 for one set by hand or recorded).
    pub confidence: f64,
    /// `audio` (found from Kaspar's own sound), `manual` (given by hand) or `recorded`.
    pub method: String,
}

/// Why a media side file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum MediaError {
    #[error("reading {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("in {}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
}

impl MediaLink {
    /// `sessions/X.ron` gives `sessions/X.media.ron`.
    pub fn path_for(session: &Path) -> PathBuf {
        super::side::path_for(session, SUFFIX)
    }

    /// The media side file of the recording at `session`; `Ok(None)` when there is none.
    pub fn load(session: &Path) -> Result<Option<Self>, MediaError> {
        let path = Self::path_for(session);
        let text = match crate::files::read_text(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(MediaError::Read { path, source }),
        };
        let invalid = |message: String| MediaError::Invalid {
            path: path.clone(),
            message,
        };
        let link: MediaLink = ron::from_str(&text)
            .map_err(|e| invalid(crate::files::excerpt(&e.to_string(), 300)))?;
        if link.file.trim().is_empty() {
            return Err(invalid("names no media file".into()));
        }
        if !link.offset_s.is_finite() || link.offset_s.abs() > MAX_OFFSET_S {
            return Err(invalid(format!(
                "offset_s {} is not an offset of at most a day",
                link.offset_s
            )));
        }
        if !(0.0..=1.0).contains(&link.confidence) {
            return Err(invalid(format!(
                "confidence {} is not between 0 and 1",
                link.confidence
            )));
        }
        Ok(Some(link))
    }

    /// Where the media file is, for a recording at `session`.
    pub fn media_path(&self, session: &Path) -> PathBuf {
        let p = Path::new(&self.file);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            session
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new("."))
                .join(p)
        }
    }

    /// The MIME type of the media file, from its name (what ELAN's media descriptor wants).
    pub fn mime_type(&self) -> &'static str {
        mime_type(Path::new(&self.file))
    }
}

/// The MIME type of a media file, from its name (what ELAN's media descriptor wants).
pub fn mime_type(file: &Path) -> &'static str {
    let ext = file
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "mkv" => "video/x-matroska",
        "webm" => "video/webm",
        "mp4" | "m4v" => "video/mp4",
        "mov" => "video/quicktime",
        "avi" => "video/x-msvideo",
        "ogv" => "video/ogg",
        "wav" => "audio/x-wav",
        "ogg" | "oga" => "audio/ogg",
        "opus" => "audio/opus",
        "mp3" => "audio/mpeg",
        "flac" => "audio/flac",
        _ => "unknown",
    }
}

/// A session's video and how its time maps onto the session's: session time (µs) =
/// `session_us_at_media_zero` + `speed` x media time.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoMap {
    pub path: PathBuf,
    /// The session's time at the media's zero, µs (negative when the media started after the session).
    pub session_us_at_media_zero: f64,
    pub speed: f64,
    /// Where the mapping comes from: `recorded` (the session's own video) or the side file's method.
    pub method: String,
}

impl VideoMap {
    /// The media time shown at session time `t_us`, `None` before the media's start.
    pub fn media_at(&self, t_us: u64) -> Option<std::time::Duration> {
        let media_us = (t_us as f64 - self.session_us_at_media_zero) / self.speed;
        (media_us.is_finite() && media_us >= 0.0)
            .then(|| std::time::Duration::from_secs_f64(media_us / 1e6))
    }

    /// The session time (µs) of media time `media`, `None` before the session's start.
    pub fn session_at(&self, media: std::time::Duration) -> Option<u64> {
        let t = self.session_us_at_media_zero + media.as_secs_f64() * 1e6 * self.speed;
        (t.is_finite() && t >= 0.0).then_some(t as u64)
    }

    /// The video of the recording at `session` with `events`: the media side file when there is one (a
    /// camera's file aligned to it, or set by hand), else the room's video the session recorded
    /// (`MediaStarted`). `Ok(None)`: neither; an unreadable side file is an error.
    pub fn of(session: &Path, events: &[super::Event]) -> Result<Option<Self>, MediaError> {
        if let Some(link) = MediaLink::load(session)? {
            return Ok(Some(Self {
                path: link.media_path(session),
                session_us_at_media_zero: -link.offset_s * 1e6,
                speed: 1.0,
                method: link.method,
            }));
        }
        Ok(events.iter().find_map(|e| match &e.kind {
            super::EventKind::MediaStarted {
                file,
                session_us_at_media_zero,
                speed,
            } if *speed > 0.0 && speed.is_finite() && !file.is_empty() => Some(Self {
                path: MediaLink {
                    file: file.clone(),
                    offset_s: 0.0,
                    confidence: 1.0,
                    method: String::new(),
                }
                .media_path(session),
                session_us_at_media_zero: *session_us_at_media_zero as f64,
                speed: *speed,
                method: "recorded".into(),
            }),
            _ => None,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_media_side_file_reads_and_what_is_wrong_in_it_is_said() {
        let dir = tempfile::tempdir().unwrap();
        let session = dir.path().join("s.ron");
        assert!(MediaLink::load(&session).unwrap().is_none());
        let side = MediaLink::path_for(&session);
        std::fs::write(
            &side,
            r#"(file: "cam/s.mkv", offset_s: 3.217, confidence: 0.93, method: "audio")"#,
        )
        .unwrap();
        let link = MediaLink::load(&session).unwrap().unwrap();
        assert_eq!(link.offset_s, 3.217);
        assert_eq!(link.media_path(&session), dir.path().join("cam/s.mkv"));
        assert_eq!(link.mime_type(), "video/x-matroska");
        for (text, says) in [
            (
                r#"(file: "", offset_s: 1.0, confidence: 1.0, method: "manual")"#,
                "no media",
            ),
            (
                r#"(file: "a.mkv", offset_s: 1e9, confidence: 1.0, method: "manual")"#,
                "offset_s",
            ),
            (
                r#"(file: "a.mkv", offset_s: 1.0, confidence: 2.0, method: "manual")"#,
                "confidence",
            ),
            (r#"(file: "a.mkv", offset: 1.0)"#, "offset"),
        ] {
            std::fs::write(&side, text).unwrap();
            let e = MediaLink::load(&session).unwrap_err();
            assert!(e.to_string().contains("s.media.ron"), "{e}");
            assert!(crate::files::chain(&e).contains(says), "{says}: {e}");
        }
    }

    #[test]
    fn a_video_maps_session_time_onto_media_time_from_the_side_file_or_the_recorded_start() {
        let dir = tempfile::tempdir().unwrap();
        let session = dir.path().join("s.ron");
        let started = super::super::Event {
            t_us: 5_000_000,
            kind: super::super::EventKind::MediaStarted {
                file: "s.video.mkv".into(),
                session_us_at_media_zero: 4_000_000,
                speed: 2.0,
            },
        };
        assert!(VideoMap::of(&session, &[]).unwrap().is_none());
        let m = VideoMap::of(&session, std::slice::from_ref(&started))
            .unwrap()
            .unwrap();
        assert_eq!(m.path, dir.path().join("s.video.mkv"));
        assert_eq!(m.method, "recorded");
        // session 10 s is 3 s into a media paced at twice live
        assert_eq!(
            m.media_at(10_000_000),
            Some(std::time::Duration::from_secs(3))
        );
        assert_eq!(m.media_at(3_000_000), None);
        assert_eq!(
            m.session_at(std::time::Duration::from_secs(3)),
            Some(10_000_000)
        );
        // a side file wins: the session starts 3.217 s into the camera's file
        std::fs::write(
            MediaLink::path_for(&session),
            r#"(file: "cam.mkv", offset_s: 3.217, confidence: 0.9, method: "audio")"#,
        )
        .unwrap();
        let m = VideoMap::of(&session, &[started]).unwrap().unwrap();
        assert_eq!(m.path, dir.path().join("cam.mkv"));
        assert_eq!(m.method, "audio");
        let at = m.media_at(1_000_000).unwrap().as_secs_f64();
        assert!((at - 4.217).abs() < 1e-9, "{at}");
        assert_eq!(
            m.session_at(std::time::Duration::from_secs_f64(3.217)),
            Some(0)
        );
        assert_eq!(m.session_at(std::time::Duration::from_secs(1)), None);
    }
}
