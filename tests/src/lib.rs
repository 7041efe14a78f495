//! padtrack's mutation harness: the crafted hostile inputs of issue 14
//! ([`crafted`]) and the seeded mutants of every input format
//! ([`mutation`], docs/testing.md), fed to the parsers by the
//! `padtrack-mutant` child under memory and CPU limits. The end-to-end
//! tests of the binary live in crates/padtrack/tests.

pub mod crafted;
pub mod mutation;
