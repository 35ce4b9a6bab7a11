//! Saving the poses and gestures made in the Body panel into a body file: the file as it was opened with
//! its poses and gestures replaced, checked whole, the previous file kept as `X.ron.bak` (one level), written
//! to a temporary file and renamed into place (a kill leaves the old file or the new one, never a torn one),
//! and never over a file that changed on disk since it was opened.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{BodyConfig, BodyError, GestureStep, Pose};

/// A body file opened for the Body panel: where it is and what it held when it was opened (or last saved).
#[derive(Debug, Clone)]
pub struct BodyFile {
    pub path: PathBuf,
    opened: Vec<u8>,
}

/// Why a save did not happen.
#[derive(Debug, thiserror::Error)]
pub enum SaveError {
    #[error(
        "{} changed on disk since it was opened: not written over; save as another file, or open it again",
        .0.display()
    )]
    Changed(PathBuf),
    #[error("{} is there already: save as another name", .0.display())]
    Exists(PathBuf),
    #[error("{} is read-only: not written over; save as another file", .0.display())]
    ReadOnly(PathBuf),
    #[error("type the new file's name (a path ending in .ron)")]
    NoName,
    #[error("the body with these poses and gestures is not valid: {0}")]
    Invalid(#[source] BodyError),
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        error: std::io::Error,
    },
    #[error(transparent)]
    Output(#[from] crate::files::OutputError),
}

impl BodyFile {
    /// Opens a body file: its body, and what it holds now (to see later whether it changed).
    pub fn open(path: &Path) -> Result<(Self, BodyConfig), BodyError> {
        let body = BodyConfig::load(path)?;
        let opened = crate::files::read_bytes(path).map_err(|source| BodyError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Ok((
            Self {
                path: path.to_path_buf(),
                opened,
            },
            body,
        ))
    }

    /// The backup of the file before the last save.
    pub fn backup_path(&self) -> PathBuf {
        let mut name = self.path.as_os_str().to_owned();
        name.push(".bak");
        PathBuf::from(name)
    }

    /// Saves the file as it was opened with `poses` and `gestures` in place of its own; the previous file
    /// becomes `X.ron.bak`. Refused when the file changed on disk since it was opened.
    pub fn save(
        &mut self,
        poses: &BTreeMap<String, Pose>,
        gestures: &BTreeMap<String, Vec<GestureStep>>,
    ) -> Result<(), SaveError> {
        let io = |error| SaveError::Io {
            path: self.path.clone(),
            error,
        };
        let now = crate::files::read_bytes(&self.path).map_err(io)?;
        if now != self.opened {
            return Err(SaveError::Changed(self.path.clone()));
        }
        let meta = std::fs::metadata(&self.path).map_err(io)?;
        if meta.permissions().readonly() {
            return Err(SaveError::ReadOnly(self.path.clone()));
        }
        let text = String::from_utf8_lossy(&now);
        let body = BodyConfig::from_ron(&text).map_err(SaveError::Invalid)?;
        let bytes = with_motions(body, poses, gestures)?;
        // the file's own output opened (a link, a folder refused) before the backup is written
        let mut out = crate::files::create(&self.path, &[], true)?;
        write_whole(&self.backup_path(), &now, true)?;
        std::fs::set_permissions(self.backup_path(), meta.permissions()).map_err(|error| {
            SaveError::Io {
                path: self.backup_path(),
                error,
            }
        })?;
        out.write_all(&bytes).map_err(|error| SaveError::Io {
            path: self.path.clone(),
            error,
        })?;
        out.commit()?;
        // the file keeps who may read it (a temporary file is made private)
        std::fs::set_permissions(&self.path, meta.permissions()).map_err(|error| {
            SaveError::Io {
                path: self.path.clone(),
                error,
            }
        })?;
        self.opened = bytes;
        Ok(())
    }

    /// Saves `base` (a body file's contents, or a built-in body) with `poses` and `gestures` as a new file,
    /// which is then the file opened. Never over an existing file.
    pub fn save_as(
        path: &Path,
        base: &BodyConfig,
        poses: &BTreeMap<String, Pose>,
        gestures: &BTreeMap<String, Vec<GestureStep>>,
    ) -> Result<Self, SaveError> {
        if path.as_os_str().is_empty() || path.file_name().is_none() {
            return Err(SaveError::NoName);
        }
        if path.exists() || path.is_symlink() {
            return Err(SaveError::Exists(path.to_path_buf()));
        }
        let bytes = with_motions(base.clone(), poses, gestures)?;
        write_whole(path, &bytes, false)?;
        Ok(Self {
            path: path.to_path_buf(),
            opened: bytes,
        })
    }
}

/// The body with its poses and gestures replaced, checked, as RON.
fn with_motions(
    mut body: BodyConfig,
    poses: &BTreeMap<String, Pose>,
    gestures: &BTreeMap<String, Vec<GestureStep>>,
) -> Result<Vec<u8>, SaveError> {
    body.poses.clone_from(poses);
    body.gestures.clone_from(gestures);
    body.validate().map_err(SaveError::Invalid)?;
    let text = body.to_ron().map_err(SaveError::Invalid)?;
    Ok(text.into_bytes())
}

/// Writes a file whole: a temporary file beside it, synced, renamed over it.
fn write_whole(path: &Path, bytes: &[u8], force: bool) -> Result<(), SaveError> {
    let mut out = crate::files::create(path, &[], force)?;
    out.write_all(bytes).map_err(|error| SaveError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    out.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch() -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("body.ron");
        std::fs::write(&path, super::super::KASPAR_1C_RON).unwrap();
        (dir, path)
    }

    #[test]
    fn a_save_keeps_the_previous_file_as_bak_and_reloads_with_the_new_gesture() {
        let (_dir, path) = scratch();
        let (mut file, body) = BodyFile::open(&path).unwrap();
        let mut gestures = body.gestures.clone();
        gestures.insert(
            "bow".into(),
            vec![GestureStep {
                pose: "nod_down".into(),
                move_s: Some(1.5),
                hold_s: 0.2,
            }],
        );
        file.save(&body.poses, &gestures).unwrap();
        let again = BodyConfig::load(&path).unwrap();
        assert_eq!(again.gestures["bow"][0].move_s, Some(1.5));
        assert_eq!(
            std::fs::read_to_string(file.backup_path()).unwrap(),
            super::super::KASPAR_1C_RON
        );
        // a second save: the .bak is the first save's file (one level)
        let first = std::fs::read(&path).unwrap();
        gestures.remove("bow");
        file.save(&body.poses, &gestures).unwrap();
        assert_eq!(std::fs::read(file.backup_path()).unwrap(), first);
        assert!(
            !BodyConfig::load(&path)
                .unwrap()
                .gestures
                .contains_key("bow")
        );
    }

    #[test]
    fn a_file_changed_on_disk_since_it_was_opened_is_not_written_over() {
        let (_dir, path) = scratch();
        let (mut file, body) = BodyFile::open(&path).unwrap();
        let theirs = super::super::KASPAR_1C_RON.replace("hold_s: 0.3", "hold_s: 0.4");
        std::fs::write(&path, &theirs).unwrap();
        let e = file.save(&body.poses, &body.gestures).unwrap_err();
        assert!(matches!(e, SaveError::Changed(_)), "{e}");
        assert!(e.to_string().contains("save as"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), theirs);
        assert!(!file.backup_path().exists());
        // saved as another file instead
        let other = path.with_file_name("mine.ron");
        let mine = BodyFile::save_as(&other, &body, &body.poses, &body.gestures).unwrap();
        assert_eq!(mine.path, other);
        assert!(BodyFile::save_as(&other, &body, &body.poses, &body.gestures).is_err());
    }

    #[test]
    fn a_read_only_body_file_is_not_written_over_and_a_saved_one_keeps_its_mode() {
        use std::os::unix::fs::PermissionsExt;
        let (_dir, path) = scratch();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let (mut file, body) = BodyFile::open(&path).unwrap();
        file.save(&body.poses, &body.gestures).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o644);
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o444)).unwrap();
        let before = std::fs::read(&path).unwrap();
        let e = file.save(&body.poses, &BTreeMap::new()).unwrap_err();
        assert!(matches!(e, SaveError::ReadOnly(_)), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), before);
    }

    #[test]
    fn a_save_refused_writes_no_backup_and_save_as_wants_a_name() {
        let (dir, path) = scratch();
        let (mut file, body) = BodyFile::open(&path).unwrap();
        // the file replaced by a link to the same text: refused, and no .bak written
        let real = dir.path().join("real.ron");
        std::fs::rename(&path, &real).unwrap();
        std::os::unix::fs::symlink(&real, &path).unwrap();
        assert!(file.save(&body.poses, &body.gestures).is_err());
        assert!(!file.backup_path().exists());
        let e = BodyFile::save_as(Path::new(""), &body, &body.poses, &body.gestures).unwrap_err();
        assert!(matches!(e, SaveError::NoName), "{e}");
        let e = BodyFile::save_as(dir.path(), &body, &body.poses, &body.gestures).unwrap_err();
        assert!(matches!(e, SaveError::Exists(_)), "{e}");
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .filter(|n| n.to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }

    #[test]
    fn a_pose_past_a_limit_is_not_saved() {
        let (_dir, path) = scratch();
        let (mut file, body) = BodyFile::open(&path).unwrap();
        let mut poses = body.poses.clone();
        poses.insert("bad".into(), Pose::from([("ARM_R_1".to_string(), 1e3)]));
        let e = file.save(&poses, &body.gestures).unwrap_err();
        assert!(matches!(e, SaveError::Invalid(_)), "{e}");
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            super::super::KASPAR_1C_RON
        );
    }
}
