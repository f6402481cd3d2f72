//! Shared scenes with closed forms (used by tests, benches and reports).
