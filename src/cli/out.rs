//! Standard output as the commands write to it: a failed write says that it was standard output and why (a
//! full disk behind `> file`, `> /dev/full`), instead of the system's bare words, and keeps its kind (a
//! reader gone away is still a broken pipe, which ends the program quietly).

use std::io::{self, Write};

/// The program's standard output, locked, whose errors name it.
pub struct Stdout(io::StdoutLock<'static>);

/// Standard output for one command's writing.
pub fn stdout() -> Stdout {
    Stdout(io::stdout().lock())
}

fn named(e: io::Error) -> io::Error {
    if e.kind() == io::ErrorKind::BrokenPipe {
        return e;
    }
    io::Error::new(
        e.kind(),
        format!(
            "writing to standard output: {}",
            kaspar_teach::files::io_reason(&e)
        ),
    )
}

impl Write for Stdout {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.write(buf).map_err(named)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.0.flush().map_err(named)
    }
}
