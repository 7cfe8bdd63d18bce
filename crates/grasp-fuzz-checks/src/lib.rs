//! Bodies of the cargo-fuzz targets in `fuzz/`, shared with the stable smoke test
//! (`tests/rust/fuzz_smoke.rs`) so that CI runs every target's checks on its seed corpus.
//! Not published and not part of the wheel.

#![warn(missing_docs)]
