//! Scenario regression tests (`slipwatch test`), Monte-Carlo sweeps (`slipwatch sweep`)
//! and their parameter grids (`[sweep.grid]`).

pub mod calibration;
pub mod expect;
pub mod grid;
pub mod grid_plot;
pub mod monte_carlo;
pub mod regress;
pub mod shard_env;
pub mod stats;
pub mod zones;

pub use monte_carlo::{Shard, SweepOptions, fnv_hex, merge_command, sweep_command};
pub use regress::test_command;
