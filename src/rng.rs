//! Seeded, value-stable random streams: one per consumer.
//!
//! Every random draw in slipwatch comes from a [`Stream`] derived from the
//! scenario seed and a consumer name ("faults", "camera", "filter", …), so
//! adding draws to one consumer never shifts another's, and a scenario + seed
//! gives bit-identical outputs. `Xoshiro256PlusPlus` is value-stable across
//! rand versions; `rand_distr` is pinned for the same reason.

use rand::SeedableRng;
pub use rand::rngs::Xoshiro256PlusPlus as Stream;

/// FNV-1a of a name: stable across platforms and Rust versions.
fn fnv1a(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// SplitMix64 finaliser.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The stream of consumer `name` under scenario seed `seed`.
pub fn stream(seed: u64, name: &str) -> Stream {
    Stream::seed_from_u64(mix(seed ^ mix(fnv1a(name))))
}

/// A u64 seed for consumer `name` (for stages that build their own streams).
pub fn derive(seed: u64, name: &str) -> u64 {
    mix(seed ^ mix(fnv1a(name)) ^ 0xa5a5_a5a5_a5a5_a5a5)
}

/// Seed of run `index` of a sweep rooted at `seed`.
pub fn run_seed(seed: u64, index: u64) -> u64 {
    mix(seed.wrapping_add(mix(index.wrapping_add(0x5eed))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn streams_are_stable_and_independent() {
        let a: u64 = stream(42, "camera").random();
        let b: u64 = stream(42, "camera").random();
        let c: u64 = stream(42, "filter").random();
        let d: u64 = stream(43, "camera").random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
