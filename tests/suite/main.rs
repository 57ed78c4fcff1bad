//! The integration tests, built as one test crate (`cargo test --release --test suite`):
//! one link of the library, rapier, plotters and mcap instead of one per file. Each former
//! `tests/NAME.rs` is the module `NAME` here, so `cargo test --release --test suite NAME::`
//! runs one file's tests and `NAME::TEST` one test. Shared helpers are in `common`; where a
//! new test goes is in tests/README.md.

mod common;

mod camera;
mod camera_timing;
mod check;
mod control;
mod defaults;
mod detect;
mod diagnose;
mod dynamics;
mod external_detector;
mod filter;
mod folders;
mod fuzz;
mod learn;
mod maps;
mod mcap;
mod nav2_masks;
mod outputs;
mod path_quality;
mod plan;
mod plan_clearance;
mod plan_large;
mod replan;
mod replay;
mod run;
mod scenarios;
mod session;
mod shard_auto;
mod sim;
mod slipmap;
mod sweep;
