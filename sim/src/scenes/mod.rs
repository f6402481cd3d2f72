//! Reference scenes, shared by tests, benchmarks and reports.
//!
//! Each scene is specified exactly in `shared/scenes/README.md`; the ones
//! with a closed form carry it beside their builder, so that every consumer
//! compares against the same independent reference.

pub mod cloth;
pub mod oscillator;
pub mod stiff;
