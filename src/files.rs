//! The one output guard: every file the program writes (outside the recording's own append-only writer and
//! its side files, which create theirs new and 0600) goes through [`create`], [`create_all`] or [`check`]. An
//! existing file is replaced only when asked (`--force`); an input is never an output (compared by canonical
//! path, so a link or `./` does not hide it); a side file's name (`X.notes.ron`, `X.answers.ron`) is never
//! taken by another output; a link is never followed out of the folder asked for (a destination that is a
//! link is refused); the output is written to a temporary file beside it, created 0600 whatever the umask
//! (folders 0700), and renamed into place only once it is complete, so an interrupted or failed write
//! leaves the old file as it was. [`check`] does all of it before any work, so a run never finds out at its
//! end that its output cannot be written.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{0} exists: add --force to replace it")]
    Exists(PathBuf),
    /// A recording's path that exists: a recording is never written over, so --force is no way out.
    #[error(
        "{0} exists: a recording is never written over, not even with --force; give another --out"
    )]
    RecordingExists(PathBuf),
    #[error("{0} is one of the inputs: write the output elsewhere")]
    IsInput(PathBuf),
    #[error("{0} is not a regular file: write the output to a file")]
    NotAFile(PathBuf),
    #[error("{0} is a link: write the output to the file itself, or elsewhere")]
    IsLink(PathBuf),
    #[error("{0} is a recorded session: no output is ever written over one, not even with --force")]
    IsRecording(PathBuf),
    #[error("{0} is the name of a recording's side file ({1}): write the output elsewhere")]
    SideFileName(PathBuf, &'static str),
    /// A new recording whose side file's name is taken (an earlier session's media, video or notes there).
    #[error(
        "{0} is there already, a side file of an earlier session of that name: move it away, or give another --out"
    )]
    StaleSideFile(PathBuf),
    /// A new recording whose name is not UTF-8 text, which its side files (the video among them) cannot follow.
    #[error(
        "{0}: a recording's name must be UTF-8 text (its video and side files are named after it); rename it"
    )]
    NotUtf8(PathBuf),
    #[error("{0} is not a folder: write the output elsewhere")]
    NotAFolder(PathBuf),
    #[error("cannot write {}: {}", path.display(), io_reason(error))]
    Io { path: PathBuf, error: io::Error },
}

impl OutputError {
    /// Whether the output was refused (an input, an existing file, a side file's name, a link, not a file): a
    /// usage error, as a bad flag is, rather than a failure of the disk.
    pub fn is_refusal(&self) -> bool {
        !matches!(self, OutputError::Io { .. })
    }
}

/// An output being written: a temporary file until [`Output::commit`] renames it into place. Dropped without
/// a commit, it removes the temporary file and leaves the destination untouched.
pub struct Output {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<File>,
}

/// The endings of a recording's side files (its review notes, its questionnaire answers, its media, its video): names no other
/// output may take (the records layer's readers skip them as side files).
pub const SIDE_FILE_SUFFIXES: [&str; 4] =
    [".notes.ron", ".answers.ron", ".media.ron", ".video.mkv"];

/// The side files a recording at `path` would have (`X.notes.ron`, `X.answers.ron`, `X.media.ron`,
/// `X.video.mkv`).
pub fn side_files_of(path: &Path) -> Vec<PathBuf> {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    SIDE_FILE_SUFFIXES
        .iter()
        .map(|s| path.with_file_name(format!("{stem}{s}")))
        .collect()
}

/// Whether a new recording at `path` is free of an earlier one's side files, and named in UTF-8 text.
pub fn check_new_recording(path: &Path) -> Result<(), OutputError> {
    if path.to_str().is_none() {
        return Err(OutputError::NotUtf8(path.to_path_buf()));
    }
    if let Some(file) = file_in_the_way(path) {
        return Err(OutputError::NotAFolder(file));
    }
    match side_files_of(path)
        .into_iter()
        .find(|s| s.symlink_metadata().is_ok())
    {
        Some(stale) => Err(OutputError::StaleSideFile(stale)),
        None => Ok(()),
    }
}

/// Where a path is, for comparing outputs with inputs: its canonical path when it exists, else its folder's
/// canonical path and its name (an input that is still to be written, such as the recording).
fn whereabouts(path: &Path) -> Option<PathBuf> {
    if let Ok(real) = std::fs::canonicalize(path) {
        return Some(real);
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    Some(std::fs::canonicalize(dir).ok()?.join(path.file_name()?))
}

/// Whether a file is a recorded session: its first line is a timeline's header.
fn is_recording(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 256];
    let n = File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    String::from_utf8_lossy(&head[..n]).contains("format:\"kaspar-teach timeline\"")
}

fn is_input(path: &Path, inputs: &[&Path]) -> bool {
    let Some(at) = whereabouts(path) else {
        return false;
    };
    inputs
        .iter()
        .any(|i| whereabouts(i).is_some_and(|c| c == at))
}

/// Checks that `path` may be written (see the module) and opens its temporary file.
pub fn create(path: &Path, inputs: &[&Path], force: bool) -> Result<Output, OutputError> {
    if let Some(file) = file_in_the_way(path) {
        return Err(OutputError::NotAFolder(file));
    }
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    if let Some(suffix) = SIDE_FILE_SUFFIXES.iter().find(|s| name.ends_with(*s)) {
        return Err(OutputError::SideFileName(path.to_path_buf(), suffix));
    }
    create_unchecked_name(path, inputs, force)
}

/// A side file written whole (a recording's media side file, `X.media.ron`): every check of [`create`]
/// but the side file's name, which is its own.
pub fn create_side_file(path: &Path, force: bool) -> Result<Output, OutputError> {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    if !SIDE_FILE_SUFFIXES.iter().any(|s| name.ends_with(*s)) {
        return Err(OutputError::NotAFile(path.to_path_buf()));
    }
    create_unchecked_name(path, &[], force)
}

fn create_unchecked_name(
    path: &Path,
    inputs: &[&Path],
    force: bool,
) -> Result<Output, OutputError> {
    use std::os::unix::fs::OpenOptionsExt;
    let io = |error| OutputError::Io {
        path: path.to_path_buf(),
        error,
    };
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    // an input (an existing one, or one still to be written, as the recording), also behind a link
    if is_input(path, inputs) {
        return Err(OutputError::IsInput(path.to_path_buf()));
    }
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(OutputError::IsLink(path.to_path_buf()));
    }
    if let Ok(meta) = std::fs::metadata(path) {
        if !meta.is_file() {
            return Err(OutputError::NotAFile(path.to_path_buf()));
        }
        if is_recording(path) {
            return Err(OutputError::IsRecording(path.to_path_buf()));
        }
        if !force {
            return Err(OutputError::Exists(path.to_path_buf()));
        }
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&tmp)
        .map_err(io)?;
    Ok(Output {
        path: path.to_path_buf(),
        tmp,
        file: Some(file),
    })
}

/// Opens a log to append to (created 0600 if new), through the same checks as [`create`] but for the file
/// existing already, which a log is appended to: never an input, a side file's name, a link or a
/// non-regular file.
pub fn append_log(path: &Path, inputs: &[&Path]) -> Result<File, OutputError> {
    use std::os::unix::fs::OpenOptionsExt;
    match create(path, inputs, true) {
        Ok(probe) => drop(probe),
        Err(e) => return Err(e),
    }
    OpenOptions::new()
        .create(true)
        .append(true)
        .mode(0o600)
        .open(path)
        .map_err(|error| OutputError::Io {
            path: path.to_path_buf(),
            error,
        })
}

/// Checks before any work that `path` may be written as [`create`] would (its temporary file is made and
/// removed again), so that a long run does not find out only at its end.
pub fn check(path: &Path, inputs: &[&Path], force: bool) -> Result<(), OutputError> {
    create(path, inputs, force).map(drop)
}

/// Checks before any work that a folder for outputs could be made (or is there) and written into, without
/// making it: its nearest existing folder must be a folder in which a file can be created.
pub fn check_dir(dir: &Path) -> Result<(), OutputError> {
    let fail = |error| OutputError::Io {
        path: dir.to_path_buf(),
        error,
    };
    if std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(OutputError::IsLink(dir.to_path_buf()));
    }
    let mut at = dir;
    loop {
        match std::fs::metadata(at) {
            Ok(m) if m.is_dir() => break,
            Ok(_) => {
                return Err(fail(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("{} is not a folder", at.display()),
                )));
            }
            Err(_) => {
                if let Some(p) = at.parent().filter(|p| !p.as_os_str().is_empty()) {
                    at = p;
                } else {
                    at = Path::new(".");
                    break;
                }
            }
        }
    }
    let probe = at.join(format!(".kaspar-teach-probe.{}", std::process::id()));
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(fail)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Creates a folder for outputs (and the folders above it) readable by its owner only (0700); a folder that
/// exists is used as it is.
pub fn create_dir(dir: &Path) -> Result<(), OutputError> {
    use std::os::unix::fs::DirBuilderExt;
    if std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(OutputError::IsLink(dir.to_path_buf()));
    }
    if std::fs::metadata(dir).is_ok_and(|m| !m.is_dir()) {
        return Err(OutputError::NotAFolder(dir.to_path_buf()));
    }
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .map_err(|error| match file_in_the_way(&dir.join("x")) {
            // a file where a folder of the path should be: the path given is wrong, not the disk
            Some(file) => OutputError::NotAFolder(file),
            None => OutputError::Io {
                path: dir.to_path_buf(),
                error,
            },
        })
}

/// The file that stands where a folder of `path`'s should be (`notes.txt/out.csv`), if one does.
fn file_in_the_way(path: &Path) -> Option<PathBuf> {
    path.parent()?
        .ancestors()
        .filter(|a| !a.as_os_str().is_empty())
        .find(|a| std::fs::metadata(a).is_ok_and(|m| !m.is_dir()))
        .map(Path::to_path_buf)
}

/// Writes a set of files into `dir` (created 0700 if needed, with the folders the names hold): every file is
/// checked and opened before the first is written, so a refused one leaves the folder as it was; then each
/// is written and renamed into place. Returns the paths written.
pub fn create_all(
    dir: &Path,
    files: &[(String, Vec<u8>)],
    inputs: &[&Path],
    force: bool,
) -> Result<Vec<PathBuf>, OutputError> {
    // the folders this call makes, deepest last, so that a failure takes them away again
    let mut made: Vec<PathBuf> = Vec::new();
    let written = write_set(dir, files, inputs, force, &mut made);
    if written.is_err() {
        for folder in made.iter().rev() {
            // only what is still empty: a folder that holds anything is never removed
            let _ = std::fs::remove_dir(folder);
        }
    }
    written
}

fn write_set(
    dir: &Path,
    files: &[(String, Vec<u8>)],
    inputs: &[&Path],
    force: bool,
    made: &mut Vec<PathBuf>,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut outputs = Vec::with_capacity(files.len());
    // the folders first, then every file checked, before anything is written
    for (name, _) in files {
        let path = dir.join(name);
        if let Some(parent) = path.parent() {
            let missing: Vec<PathBuf> = parent
                .ancestors()
                .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
                .map(Path::to_path_buf)
                .collect();
            create_dir(parent)?;
            made.extend(missing.into_iter().rev());
        }
    }
    for (name, _) in files {
        outputs.push(create(&dir.join(name), inputs, force)?);
    }
    for ((_, bytes), out) in files.iter().zip(outputs.iter_mut()) {
        out.write_all(bytes).map_err(|error| OutputError::Io {
            path: out.path.clone(),
            error,
        })?;
    }
    for out in outputs {
        out.commit()?;
    }
    Ok(files.iter().map(|(name, _)| dir.join(name)).collect())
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
        self.file.as_mut().map_or(Ok(()), std::io::Write::flush)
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

/// Reads a small file's bytes as [`read_text`] does (a regular file, at most [`MAX_TEXT_BYTES`]), without
/// asking it to be UTF-8 as a whole: for readers that go line by line and keep what they can.
pub fn read_bytes(path: &Path) -> io::Result<Vec<u8>> {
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
    let bytes = std::fs::read(path)?;
    Ok(match bytes.strip_prefix("\u{feff}".as_bytes()) {
        Some(rest) => rest.to_vec(),
        None => bytes,
    })
}

/// Reads a small text file an operator gave: a regular file (not a device, a pipe or a folder), at most
/// [`MAX_TEXT_BYTES`], UTF-8, with a byte-order mark (as some Windows editors write) dropped.
pub fn read_text(path: &Path) -> io::Result<String> {
    String::from_utf8(read_bytes(path)?).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))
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

/// An I/O error said so that the researcher knows what to do: a full disk, a used-up quota and a file-size
/// limit named as such (with the system's own words after them), anything else as the system says it.
pub fn io_reason(e: &std::io::Error) -> String {
    use std::io::ErrorKind;
    match e.kind() {
        ErrorKind::StorageFull => format!("the disk is full ({e}): free some space"),
        ErrorKind::QuotaExceeded => format!("the disk quota is used up ({e})"),
        ErrorKind::FileTooLarge => format!(
            "the file reached the largest size this program may write ({e}: a file-size limit, \
             `ulimit -f`, is set for it)"
        ),
        _ => e.to_string(),
    }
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
