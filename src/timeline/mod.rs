//! Recorded sessions: the versioned event schema, the append-only writer that loses nothing when the program
//! dies, the tolerant reader, the statistics and the exports.

pub mod answers;
pub mod describe;
pub mod eaf;
pub mod export;
pub mod media;
pub mod notes;
mod reader;
pub mod schema;
pub mod side;
pub mod stats;
mod writer;

pub use reader::*;
pub use schema::*;
pub use writer::*;

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use std::time::Duration;

    #[test]
    fn read_errors_say_what_is_wrong_and_with_which_file() {
        let dir = tempfile::tempdir().unwrap();
        let put = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let empty = put("empty.ron", "");
        assert!(matches!(read_timeline(&empty), Err(ReadError::Empty { path }) if path == empty));
        let config = put("config.ron", "(toys: [\"cat\"])\n");
        assert!(matches!(
            read_timeline(&config),
            Err(ReadError::BadHeader { .. })
        ));
        assert!(matches!(
            read_timeline(dir.path()),
            Err(ReadError::NotAFile { .. })
        ));
        let e = read_timeline(dir.path()).unwrap_err();
        // the cause comes with it on one line
        assert!(
            crate::files::chain(&e)
                .starts_with(&format!("{} is not a timeline: ", dir.path().display()))
        );
    }
    use crate::config::Config;

    fn header() -> Header {
        Header {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            session_id: "test".into(),
            started_wall: "2026-01-01T00:00:00Z".into(),
            seed: 1,
            software: "test".into(),
            meta: SessionMeta::default(),
            config: Config::default(),
            study: None,
        }
    }

    /// Version 3 writes the study a session ran under; a version-2 header (no `study`) reads as outside a
    /// study, and a version-3 one gives the study back as written.
    #[test]
    fn a_version_2_header_reads_without_a_study_and_version_3_keeps_it() {
        let dir = tempfile::tempdir().unwrap();
        let mut h = header();
        h.study = Some(StudyInfo {
            name: "s".into(),
            arm: "silent".into(),
            settings: crate::config::Settings {
                say_uncertainty: Some(false),
                ..Default::default()
            },
            deviations: vec![crate::config::Deviation {
                setting: "alpha".into(),
                arm: "0.6".into(),
                used: "0.3".into(),
            }],
        });
        let v3 = dir.path().join("v3.ron");
        drop(TimelineWriter::create(&v3, &h).unwrap());
        assert_eq!(read_timeline(&v3).unwrap().header.study, h.study);
        let text = std::fs::read_to_string(&v3).unwrap();
        let at = text.find(",study:").unwrap();
        let v2 = format!("{})\n", &text[..at]).replace("version:3", "version:2");
        assert!(!v2.contains("study"), "{v2}");
        let path = dir.path().join("v2.ron");
        std::fs::write(&path, v2).unwrap();
        let rec = read_timeline(&path).unwrap();
        assert_eq!(rec.header.version, 2);
        assert_eq!(rec.header.study, None);
    }

    /// Times that go backwards and clips that end before they begin are read, with a warning each.
    #[test]
    fn impossible_times_are_read_with_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.ron");
        {
            let mut w = TimelineWriter::create(&path, &header()).unwrap();
            w.record(Duration::from_millis(5), EventKind::Started)
                .unwrap();
            w.record(Duration::from_millis(2), EventKind::Started)
                .unwrap();
            w.record(Duration::from_millis(1), EventKind::Started)
                .unwrap();
            w.record(
                Duration::from_millis(6),
                EventKind::Clip {
                    id: 1,
                    key: "no_idea".into(),
                    file: String::new(),
                    begin_us: 9,
                    end_us: 3,
                },
            )
            .unwrap();
        }
        let rec = read_timeline(&path).unwrap();
        assert_eq!(rec.events.len(), 4);
        assert_eq!(rec.warnings.len(), 2, "{:?}", rec.warnings);
        assert!(rec.warnings[0].contains("line 3: time goes backwards"));
        assert!(rec.warnings[1].contains("ends (3 us) before it begins (9 us)"));
    }

    /// Recordings hold data about children: owner-only, whatever the umask.
    #[test]
    fn a_recording_and_the_folder_made_for_it_are_private() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sessions/g1/s.ron");
        let old = set_umask(0);
        let made = TimelineWriter::create(&path, &header());
        set_umask(old);
        made.unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&path), 0o600);
        assert_eq!(mode(&dir.path().join("sessions/g1")), 0o700);
        assert_eq!(mode(&dir.path().join("sessions")), 0o700);
    }

    /// Sets the process's umask (the test above wants the loosest one, for a moment), returning the old one.
    fn set_umask(mask: u32) -> u32 {
        nix::sys::stat::umask(nix::sys::stat::Mode::from_bits_truncate(mask)).bits()
    }

    #[test]
    fn round_trip_and_torn_last_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.ron");
        {
            let mut w = TimelineWriter::create(&path, &header()).unwrap();
            w.record(Duration::from_millis(1), EventKind::Started)
                .unwrap();
            w.record(
                Duration::from_millis(2),
                EventKind::Note {
                    text: "a \"quoted\"\nnote".into(),
                },
            )
            .unwrap();
            assert!(
                TimelineWriter::create(&path, &header()).is_err(),
                "never overwrites"
            );
        }
        let r = read_timeline(&path).unwrap();
        assert_eq!(r.events.len(), 2);
        assert!(r.warnings.is_empty());
        assert_eq!(r.header, header());
        assert_eq!(
            r.events[1].kind,
            EventKind::Note {
                text: "a \"quoted\"\nnote".into()
            }
        );

        // cut the file in the middle of the last line
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 7]).unwrap();
        let r = read_timeline(&path).unwrap();
        assert_eq!(r.events.len(), 1);
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("incomplete"), "{:?}", r.warnings);
        assert!(!r.is_complete());
    }

    #[test]
    fn damaged_middle_line_is_skipped_with_its_number() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.ron");
        {
            let mut w = TimelineWriter::create(&path, &header()).unwrap();
            w.record(Duration::ZERO, EventKind::Started).unwrap();
        }
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("garbage(\n");
        text.push_str(
            &ron::to_string(&Event {
                t_us: 5,
                kind: EventKind::Paused,
            })
            .unwrap(),
        );
        text.push('\n');
        std::fs::write(&path, text).unwrap();
        let r = read_timeline(&path).unwrap();
        assert_eq!(r.events.len(), 2);
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].starts_with("line 3"), "{:?}", r.warnings);
    }

    #[test]
    fn foreign_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.ron");
        std::fs::write(&path, "(a: 1)\n").unwrap();
        assert!(read_timeline(&path).is_err());
        std::fs::write(&path, "").unwrap();
        assert!(read_timeline(&path).is_err());
    }
}
