//! Integration tests of the `solidtex` binary, one module per topic. The binary is the one cargo
//! built for this test run (`CARGO_BIN_EXE_solidtex`), run from the repository root.

mod absurd_input;
mod check_sliver;
mod docs;
mod errors;
mod failed_check_hints;
mod help;
mod info_check;
mod pattern_ranges;
mod pipelines;
mod preview;
mod ranges;
mod regression;
mod scale_checks;
mod side_outputs;
mod streams_paths;
mod study;
mod support;
mod texture;
mod threemf;
mod warnings;
