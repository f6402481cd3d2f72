//! The viewer's errors: the runtime's typed errors, plus the two things
//! only the viewer can get wrong (an integrator name, a scene file).

use super::format as number;
use crate::sim::SimError;
use std::fmt;
use std::path::PathBuf;

/// What the viewer refuses, and why.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewerError {
    /// The runtime refused a value or a step.
    Sim(SimError),
    /// An integrator name that [`crate::integrate::by_name`] does not know.
    UnknownIntegrator {
        /// The offending name.
        name: String,
    },
    /// A scene is invalid, or its file could not be read or parsed (the
    /// scene module's error: file, line, column, what was expected).
    Scene {
        /// The scene module's message.
        message: String,
    },
    /// A scene file could not be written.
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong (with line and column for a parse error).
        message: String,
    },
    /// The live simulation blew up: its state turned non-finite, or its
    /// energy or extent jumped past the viewer's bound
    /// ([`guard`](super::guard)); the runner went back to `restored_t`.
    BlowUp {
        /// When it was detected (s).
        time: f64,
        /// What happened, with the measured value and the bound.
        cause: String,
        /// The time of the state the runner restored (s).
        restored_t: f64,
    },
    /// The window could not be opened (no display, no OpenGL).
    Window {
        /// eframe's message.
        message: String,
    },
}

impl fmt::Display for ViewerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ViewerError::Sim(e) => e.fmt(f),
            ViewerError::UnknownIntegrator { name } => write!(
                f,
                "unknown integrator `{name}` (known: {})",
                crate::integrate::NAMES.join(", ")
            ),
            ViewerError::Scene { message } => f.write_str(message),
            ViewerError::File { path, message } => write!(f, "{}: {message}", path.display()),
            ViewerError::BlowUp {
                time,
                cause,
                restored_t,
            } => write!(
                f,
                "blow-up at t = {}: {cause}; back to t = {}",
                number::quantity(*time, "s"),
                number::quantity(*restored_t, "s")
            ),
            ViewerError::Window { message } => {
                write!(f, "cannot open the viewer window: {message}")
            }
        }
    }
}

impl std::error::Error for ViewerError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ViewerError::Sim(e) => Some(e),
            _ => None,
        }
    }
}

impl From<SimError> for ViewerError {
    fn from(e: SimError) -> Self {
        ViewerError::Sim(e)
    }
}
