//! The interactive viewer (feature `viewer`): build models with the mouse,
//! grab particles with mouse springs, watch the energy live (reference §5,
//! "User Interaction").
//!
//! The app state and all UI code ([`ViewerApp`]) depend on `egui` alone;
//! [`run_window`] is a thin eframe (glow) wrapper around it, so the
//! headless interaction tests (egui_kittest, `tests/viewer_*.rs`) drive
//! exactly the code the window runs.
//!
//! * [`model`]: the scene being edited; every edit rebuilds the
//!   [`ParticleSystem`](crate::ParticleSystem) from it, carrying the live
//!   state over.
//! * [`runner`]: the live simulation — fixed `dt` decoupled from the frame
//!   rate with a cap on steps per frame, the mouse spring, the energy
//!   history, a blow-up pausing with the runtime's error.
//! * [`tools`]: mouse gestures (the table of what each tool does);
//!   [`draw`] paints the scene; [`panel`] lays out a frame.
//! * [`camera`]: the flat x–y view (pan, zoom) and the orbit camera.
//! * [`history`]: undo and redo.
//! * [`guard`]: blow-up detection (energy and extent jumps) with a state
//!   from before the jump; [`format`]: numbers as the viewer shows them.
//! * [`grab`]: the mouse spring's constants, from the grabbed particle's
//!   mass and neighbourhood.
//!
//! ```no_run
//! # #[cfg(feature = "viewer")] {
//! // A window on a scene file (what `phasespace view SCENE` does).
//! phasespace::viewer::run_window(Some("examples/scenes/cloth.ron".into())).unwrap();
//! # }
//! ```

pub mod app;
pub mod camera;
pub mod draw;
pub mod error;
pub mod format;
mod gl_flat;
pub mod grab;
pub mod guard;
pub mod history;
pub mod model;
pub mod panel;
pub mod runner;
mod timing;
pub mod tools;
mod window;

pub use app::{ToolSettings, ViewerApp};
pub use camera::Camera;
pub use error::ViewerError;
pub use model::Model;
pub use runner::Runner;
pub use tools::Tool;
pub use window::run_window;
