//! Generic numerical IK (baseline for benchmarks).
