//! End-to-end tests of the texture stage, one module per topic.

mod common;
mod continuity;
mod determinism;
mod folds;
mod guard;
mod guard_wall;
mod masks;
mod params;
mod plate;
mod print_ready;
