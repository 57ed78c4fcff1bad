//! Scenario regression tests (`slipwatch test`) and Monte-Carlo sweeps (`slipwatch sweep`).

pub mod expect;
pub mod monte_carlo;
pub mod regress;
pub mod stats;
pub mod zones;

pub use monte_carlo::{Shard, SweepOptions, merge_command, sweep_command};
pub use regress::test_command;
