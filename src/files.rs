//! Writing an output without clobbering anything: an existing file is replaced only when asked (`--force`),
//! an input is never an output (compared by canonical path, so a link or `./` does not hide it), and the
//! output is written to a temporary file beside it and renamed into place only once it is complete, so an
//! interrupted or failed write leaves the old file as it was.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{0} exists: add --force to replace it")]
    Exists(PathBuf),
    #[error("{0} is one of the inputs: write the output elsewhere")]
    IsInput(PathBuf),
    #[error("{0} is not a regular file: write the output to a file")]
    NotAFile(PathBuf),
    #[error("cannot write {path}: {error}")]
    Io { path: PathBuf, error: io::Error },
}

/// An output being written: a temporary file until [`Output::commit`] renames it into place. Dropped without
/// a commit, it removes the temporary file and leaves the destination untouched.
pub struct Output {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<File>,
}

/// Checks that `path` may be written (see the module) and opens its temporary file.
pub fn create(path: &Path, inputs: &[&Path], force: bool) -> Result<Output, OutputError> {
    let io = |error| OutputError::Io {
        path: path.to_path_buf(),
        error,
    };
    if let Ok(meta) = std::fs::metadata(path) {
        if !meta.is_file() {
            return Err(OutputError::NotAFile(path.to_path_buf()));
        }
        let real = std::fs::canonicalize(path).map_err(io)?;
        if inputs
            .iter()
            .any(|i| std::fs::canonicalize(i).is_ok_and(|c| c == real))
        {
            return Err(OutputError::IsInput(path.to_path_buf()));
        }
        if !force {
            return Err(OutputError::Exists(path.to_path_buf()));
        }
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(io)?;
    Ok(Output {
        path: path.to_path_buf(),
        tmp,
        file: Some(file),
    })
}

impl Output {
    /// Makes the complete output the destination: flushed, synced, renamed over it.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let io = |error| OutputError::Io {
            path: self.path.clone(),
            error,
        };
        if let Some(mut f) = self.file.take() {
            f.flush().map_err(io)?;
            f.sync_all().map_err(io)?;
        }
        std::fs::rename(&self.tmp, &self.path).map_err(io)
    }
}

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.file.as_mut() {
            Some(f) => f.write(buf),
            None => Err(io::Error::other("the output was committed")),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.as_mut().map_or(Ok(()), |f| f.flush())
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The largest configuration-like file read (a config, a body, a script, a key map, `boxes.ron`).
pub const MAX_TEXT_BYTES: u64 = 8 << 20;

/// Reads a small text file an operator gave: a regular file (not a device, a pipe or a folder), at most
/// [`MAX_TEXT_BYTES`], UTF-8, with a byte-order mark (as some Windows editors write) dropped.
pub fn read_text(path: &Path) -> io::Result<String> {
    check_regular(path)?;
    let meta = std::fs::metadata(path)?;
    if meta.len() > MAX_TEXT_BYTES {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "it is {} bytes; a file of this kind is at most {MAX_TEXT_BYTES}",
                meta.len()
            ),
        ));
    }
    let text = std::fs::read_to_string(path)?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// Refuses what is not a regular file (`/dev/zero` would never end, a FIFO would block).
pub fn check_regular(path: &Path) -> io::Result<()> {
    let meta = std::fs::metadata(path)?;
    if meta.is_file() {
        Ok(())
    } else if meta.is_dir() {
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "it is a folder",
        ))
    } else {
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "it is not a regular file (a device or a pipe)",
        ))
    }
}

/// Checks early that a file can be created at `path` (its folder exists and is a folder), so an output
/// written at the end of a session (a WAV) does not fail only then.
pub fn check_can_create(path: &Path) -> io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} is not a folder", dir.display()),
            ));
        }
        Err(e) => {
            return Err(io::Error::new(
                e.kind(),
                format!("the folder {} for {}: {e}", dir.display(), path.display()),
            ));
        }
    }
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} is not a regular file", path.display()),
        ));
    }
    Ok(())
}

/// An error and its causes on one line, "what: why: why" (as the command line prints them).
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out
}

/// At most `max` characters of a message quoting outside input, so a huge line is never echoed whole.
pub fn excerpt(text: &str, max: usize) -> String {
    match text.char_indices().nth(max) {
        Some((i, _)) => format!("{}... ({} bytes in all)", &text[..i], text.len()),
        None => text.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_output_never_clobbers_an_input_or_an_existing_file_unasked() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.ron");
        std::fs::write(&input, "keep").unwrap();
        let e = create(&input, &[&input], true).err().unwrap();
        assert!(matches!(e, OutputError::IsInput(_)), "{e}");
        // a link to the input is the input
        let link = dir.path().join("link.ron");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        assert!(matches!(
            create(&link, &[&input], true).err().unwrap(),
            OutputError::IsInput(_)
        ));
        let other = dir.path().join("out.csv");
        std::fs::write(&other, "old").unwrap();
        assert!(matches!(
            create(&other, &[&input], false).err().unwrap(),
            OutputError::Exists(_)
        ));
        assert!(matches!(
            create(dir.path(), &[], true).err().unwrap(),
            OutputError::NotAFile(_)
        ));
        // a failed write (dropped before the commit) leaves the old file
        let mut out = create(&other, &[&input], true).unwrap();
        out.write_all(b"half").unwrap();
        drop(out);
        assert_eq!(std::fs::read_to_string(&other).unwrap(), "old");
        let mut out = create(&other, &[&input], true).unwrap();
        out.write_all(b"new").unwrap();
        out.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&other).unwrap(), "new");
        assert_eq!(std::fs::read_to_string(&input).unwrap(), "keep");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            3,
            "no temporary file left"
        );
    }

    #[test]
    fn text_inputs_are_regular_bounded_and_lose_their_byte_order_mark() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.ron");
        std::fs::write(&p, "\u{feff}(a: 1)").unwrap();
        assert_eq!(read_text(&p).unwrap(), "(a: 1)");
        assert!(read_text(Path::new("/dev/zero")).is_err());
        assert!(read_text(dir.path()).is_err());
        let big = dir.path().join("big");
        let f = File::create(&big).unwrap();
        f.set_len(MAX_TEXT_BYTES + 1).unwrap();
        assert!(read_text(&big).unwrap_err().to_string().contains("at most"));
        assert_eq!(excerpt("abcdef", 3), "abc... (6 bytes in all)");
        assert_eq!(excerpt("ab", 3), "ab");
    }
}
