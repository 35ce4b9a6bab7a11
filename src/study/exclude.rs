//! Recording an exclusion in study.ron: under the study's lock (so that two exclusions at once both land),
//! from the file as it is on disk, written whole or not at all, keeping the researcher's comments and the
//! file's permissions (the new entry is inserted into the file's own text when that text can be found and
//! gives exactly the plan expected; otherwise the plan is written anew and the old file kept as
//! `study.ron.bak`).

use std::path::Path;

use super::{Exclusion, STUDY_FILE, Study, StudyDir, StudyError};

/// The lock file of a study folder, which is never replaced (study.ron is, by a rename).
pub const LOCK_FILE: &str = ".study.lock";

/// The study's lock, held while its plan is read and written again, or a group is claimed.
#[derive(Debug)]
pub struct StudyLock(#[allow(dead_code, reason = "held for its lock")] std::fs::File);

impl StudyDir {
    /// Takes the study's lock (waiting for another holder: each holds it for milliseconds).
    pub fn lock(&self) -> Result<StudyLock, StudyError> {
        use std::os::unix::fs::OpenOptionsExt;
        let path = self.0.join(LOCK_FILE);
        let io = |source| StudyError::Io {
            path: path.clone(),
            source,
        };
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .mode(0o600)
            .open(&path)
            .map_err(io)?;
        file.lock().map_err(io)?;
        Ok(StudyLock(file))
    }
}

/// `text` with the exclusion's line inserted as the first entry of its `excluded: [` list, when the text
/// has exactly one such list.
fn inserted(text: &str, x: &Exclusion) -> Option<String> {
    let key = "excluded:";
    let at = text.find(key)?;
    if text[at + key.len()..].contains(key) {
        return None;
    }
    let open = at + key.len() + text[at + key.len()..].find('[')?;
    if !text[at + key.len()..open].trim().is_empty() {
        return None;
    }
    let entry = ron::ser::to_string_pretty(x, ron::ser::PrettyConfig::new().depth_limit(0)).ok()?;
    Some(format!(
        "{}\n    {entry},{}",
        &text[..=open],
        &text[open + 1..]
    ))
}

impl Study {
    /// Records that `session` is left out of the study in `dir`, and why. The plan is read again under the
    /// study's lock (another exclusion may have landed since it was loaded) and `self` becomes what was
    /// written.
    pub fn exclude(&mut self, dir: &Path, session: &str, why: &str) -> Result<(), StudyError> {
        let path = dir.join(STUDY_FILE);
        let invalid = |message: String| StudyError::Invalid {
            path: path.clone(),
            message,
        };
        let why = why.trim();
        if why.is_empty() {
            return Err(invalid("an exclusion needs a reason (--why)".into()));
        }
        if let Some(c) = why.chars().find(|c| c.is_control()) {
            return Err(invalid(match c {
                '\n' | '\r' => "--why: the reason is one line".into(),
                '\t' => "--why: the reason holds a TAB: write it with spaces".into(),
                c => format!(
                    "--why: the reason holds a control character (U+{:04X}, {}): write it as plain text",
                    u32::from(c),
                    if c == '\u{1b}' {
                        "ESC, a terminal's colour or key code"
                    } else {
                        "not a letter"
                    }
                ),
            }));
        }
        let _lock = StudyDir(dir.to_path_buf()).lock()?;
        let meta = std::fs::symlink_metadata(&path).map_err(|source| StudyError::Read {
            path: path.clone(),
            source,
        })?;
        if meta.permissions().readonly() {
            return Err(invalid(
                "the file is read-only: make it writable to record an exclusion".into(),
            ));
        }
        let mut plan = Study::load(dir)?;
        if let Some(x) = plan.exclusion(session) {
            return Err(invalid(format!(
                "session {session} is already excluded ({})",
                x.why
            )));
        }
        let entry = Exclusion {
            session: session.into(),
            why: why.into(),
        };
        let old = crate::files::read_text(&path).map_err(|source| StudyError::Read {
            path: path.clone(),
            source,
        })?;
        plan.excluded.insert(0, entry.clone());
        let text = match inserted(&old, &entry) {
            Some(t) if ron::from_str::<Study>(&t).is_ok_and(|s| s == plan) => t,
            _ => {
                // the plan written anew: the file as it was is kept beside it
                let bak = dir.join(format!("{STUDY_FILE}.bak"));
                write(&bak, &old, &[&path])?;
                plan.to_ron().map_err(|e| invalid(e.to_string()))?
            }
        };
        write(&path, &text, &[])?;
        // the permissions it had (the researcher's, e.g. readable by the group)
        std::fs::set_permissions(&path, meta.permissions()).map_err(|source| StudyError::Io {
            path: path.clone(),
            source,
        })?;
        *self = plan;
        Ok(())
    }
}

fn write(path: &Path, text: &str, inputs: &[&Path]) -> Result<(), StudyError> {
    let mut out = crate::files::create(path, inputs, true)?;
    std::io::Write::write_all(&mut out, text.as_bytes()).map_err(|source| StudyError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    out.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exclusion_keeps_the_files_comments_and_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let plan = super::super::tests::plan();
        plan.save(d, false).unwrap();
        let path = d.join(STUDY_FILE);
        let text = std::fs::read_to_string(&path).unwrap();
        let commented = text.replacen("(\n", "(\n  // ethics approval 2026-41\n", 1);
        std::fs::write(&path, &commented).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();
        let mut s = Study::load(d).unwrap();
        s.exclude(d, "a", "fire alarm").unwrap();
        s.exclude(d, "b", "the camera failed").unwrap();
        let after = std::fs::read_to_string(&path).unwrap();
        assert!(after.contains("// ethics approval 2026-41"), "{after}");
        let back = Study::load(d).unwrap();
        assert_eq!(back.excluded.len(), 2);
        assert_eq!(back, s);
        assert_eq!(
            std::fs::metadata(&path).unwrap().permissions().mode() & 0o777,
            0o640
        );
        assert!(!d.join("study.ron.bak").exists());
        // a file whose list cannot be found is written anew, the old one kept
        std::fs::write(&path, commented.replace("excluded: [\n  ],\n", "")).unwrap();
        let mut s = Study::load(d).unwrap();
        s.exclude(d, "c", "a fire drill").unwrap();
        assert_eq!(Study::load(d).unwrap().excluded.len(), 1);
        assert!(
            std::fs::read_to_string(d.join("study.ron.bak"))
                .unwrap()
                .contains("ethics")
        );
        // read-only: refused, nothing written
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o440)).unwrap();
        let before = std::fs::read(&path).unwrap();
        assert!(s.exclude(d, "d", "x").is_err());
        assert_eq!(std::fs::read(&path).unwrap(), before);
    }

    /// Two exclusions at once both land: each reads the plan again under the study's lock.
    #[test]
    fn exclusions_made_at_once_are_all_kept() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().to_path_buf();
        super::super::tests::plan().save(&d, false).unwrap();
        let threads: Vec<_> = (0..8)
            .map(|i| {
                let d = d.clone();
                std::thread::spawn(move || {
                    let mut s = Study::load(&d).unwrap();
                    s.exclude(&d, &format!("s{i}"), "x").unwrap();
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert_eq!(Study::load(&d).unwrap().excluded.len(), 8);
    }
}
