//! Errors of scene files: where (file, line, column) and what was expected.
//!
//! Syntax and type errors come from the RON parser with their position;
//! errors of meaning (a negative mass, an index out of range, an unknown
//! constraint name) are found while building the system and placed on the
//! offending field by [`locate`](super::locate).

use std::fmt;
use std::path::PathBuf;

/// A position in a scene file, both 1-based (columns count characters).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Position {
    /// Line number, from 1.
    pub line: usize,
    /// Column number, from 1.
    pub column: usize,
}

impl Position {
    /// The position of byte `offset` in `src` (an offset past the end is
    /// the end; one inside a multi-byte character is that character).
    pub fn of_offset(src: &str, offset: usize) -> Self {
        let mut offset = offset.min(src.len());
        while !src.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &src[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before[line_start..].chars().count() + 1;
        Self { line, column }
    }
}

/// What is wrong with a scene file.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneErrorKind {
    /// The file could not be read.
    Io(String),
    /// Not valid RON, or a value of the wrong type or shape (from the parser).
    Syntax,
    /// A value that parses but is out of its domain or refers to nothing.
    Invalid,
}

/// An error in a scene file, naming the file, line, column, the problem and
/// what was expected there.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    /// The file (or a label such as `<string>`).
    pub file: PathBuf,
    /// Where; `None` only for I/O errors.
    pub position: Option<Position>,
    /// The kind of problem.
    pub kind: SceneErrorKind,
    /// What is wrong, e.g. "particle index 7 is out of range".
    pub message: String,
    /// What was expected there, e.g. "an index below 4 (the scene has 4 particles)".
    pub expected: Option<String>,
}

impl SceneError {
    /// An error at `position` of `file`.
    pub fn at(
        file: impl Into<PathBuf>,
        position: Position,
        kind: SceneErrorKind,
        message: impl Into<String>,
        expected: Option<String>,
    ) -> Self {
        Self {
            file: file.into(),
            position: Some(position),
            kind,
            message: message.into(),
            expected,
        }
    }

    /// The line of the error (0 when unknown).
    pub fn line(&self) -> usize {
        self.position.map_or(0, |p| p.line)
    }

    /// The column of the error (0 when unknown).
    pub fn column(&self) -> usize {
        self.position.map_or(0, |p| p.column)
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(p) = self.position {
            write!(f, ":{}:{}", p.line, p.column)?;
        }
        if let SceneErrorKind::Io(e) = &self.kind {
            write!(f, ": cannot read the scene file: {e}")?;
        }
        write!(f, ": {}", self.message)?;
        if let Some(e) = &self.expected {
            write!(f, " (expected {e})")?;
        }
        Ok(())
    }
}

impl std::error::Error for SceneError {}
