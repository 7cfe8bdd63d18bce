//! Validation paths and reports.
