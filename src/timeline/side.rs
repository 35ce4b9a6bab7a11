//! Side files beside a recording (`X.notes.ron`, `X.answers.ron`): one RON line per entry, appended with one
//! write and flushed, readable by the owner only; read back tolerantly (a line that cannot be read is a
//! warning, no file yet is no entries). The recording itself is never opened for writing.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

/// `sessions/X.ron` with `suffix` gives `sessions/X<suffix>`.
pub fn path_for(session: &Path, suffix: &str) -> PathBuf {
    let stem = session
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    session.with_file_name(format!("{stem}{suffix}"))
}

/// A side file's entries, and the warnings for its lines that could not be read.
pub type Entries<T> = (Vec<T>, Vec<String>);

/// The entries of a side file and the warnings for its unreadable lines; `Ok(None)` when there is no file.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<Option<Entries<T>>, SideFileError> {
    // like every text a user's folder holds: a regular file, bounded, a byte-order mark dropped
    // line by line: one line that is not UTF-8 (a stray byte, a cut write) costs that line, with a warning
    let bytes = match crate::files::read_bytes(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io("reading", path)(e)),
    };
    let (mut entries, mut warnings) = (Vec::new(), Vec::new());
    for (i, line) in bytes.split(|b| *b == b'\n').enumerate() {
        let Ok(line) = std::str::from_utf8(line) else {
            warnings.push(format!(
                "{} line {}: not UTF-8 text, skipped",
                path.display(),
                i + 1
            ));
            continue;
        };
        if line.trim().is_empty() {
            continue;
        }
        match ron::from_str::<T>(line) {
            Ok(x) => entries.push(x),
            Err(e) => warnings.push(format!(
                "{} line {}: {}",
                path.display(),
                i + 1,
                crate::files::excerpt(&e.to_string(), 300)
            )),
        }
    }
    Ok(Some((entries, warnings)))
}

/// Why a side file could not be read or added to.
#[derive(Debug, thiserror::Error)]
pub enum SideFileError {
    /// Reading, opening or writing the side file failed (`what` is the verb).
    #[error("{what} {}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("an entry could not be written as RON")]
    Encode(#[from] ron::Error),
}

fn io(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> SideFileError {
    let path = path.to_path_buf();
    move |source| SideFileError::Io { what, path, source }
}

/// Appends one entry as a line (the file created 0600 if new), flushed to disk.
pub fn append<T: Serialize>(path: &Path, entry: &T) -> Result<(), SideFileError> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut line = ron::to_string(entry)?;
    line.push('\n');
    super::writer::create_parent(path).map_err(io("creating the folder of", path))?;
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .mode(0o600)
        .open(path)
        .map_err(io("opening", path))?;
    file.write_all(line.as_bytes())
        .and_then(|()| file.sync_data())
        .map_err(io("writing", path))
}

#[cfg(test)]
mod tests {
    /// A line that is not UTF-8 costs that line alone, with a warning naming it; the others are read.
    #[test]
    fn a_line_that_is_not_utf8_costs_that_line_alone() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.notes.ron");
        std::fs::write(&path, b"(1)\n(\xff\xfe)\n(3)\n").unwrap();
        let (entries, warnings) = super::read::<(u32,)>(&path).unwrap().unwrap();
        assert_eq!(entries, [(1,), (3,)]);
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("line 2: not UTF-8"), "{warnings:?}");
    }
}
