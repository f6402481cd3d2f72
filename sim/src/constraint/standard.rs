//! Standard constraints (filled in by the compiler issue).
