//! The command's standard output, where a write error is a value: a closed
//! pipe ([`StdoutError::Closed`]) ends the command quietly, any other error
//! ([`StdoutError::Failed`], e.g. a full disk) is reported.

use std::fmt;
use std::io::{ErrorKind, Write};

/// Why stdout could not be written.
#[derive(Debug)]
pub enum StdoutError {
    /// The reader went away (`EPIPE`).
    Closed,
    /// Another error, such as `ENOSPC` on `/dev/full`.
    Failed(std::io::Error),
}

impl fmt::Display for StdoutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StdoutError::Closed => write!(f, "stdout: the reader closed the pipe"),
            StdoutError::Failed(e) => write!(f, "stdout: {e}"),
        }
    }
}

impl std::error::Error for StdoutError {}

impl From<std::io::Error> for StdoutError {
    fn from(e: std::io::Error) -> Self {
        if e.kind() == ErrorKind::BrokenPipe {
            StdoutError::Closed
        } else {
            StdoutError::Failed(e)
        }
    }
}

/// Buffered stdout whose writes return errors instead of panicking.
pub struct Stdout {
    out: std::io::BufWriter<std::io::Stdout>,
}

impl Default for Stdout {
    fn default() -> Self {
        Self::new()
    }
}

impl Stdout {
    /// The process's stdout.
    pub fn new() -> Self {
        Self {
            out: std::io::BufWriter::new(std::io::stdout()),
        }
    }

    /// Write `line` and a newline.
    pub fn line(&mut self, line: impl fmt::Display) -> Result<(), StdoutError> {
        writeln!(self.out, "{line}")?;
        Ok(())
    }

    /// Flush what is buffered.
    pub fn flush(&mut self) -> Result<(), StdoutError> {
        self.out.flush()?;
        Ok(())
    }
}
