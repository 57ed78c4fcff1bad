//! Systematic resampling (Arulampalam et al. 2002, Algorithm 2; the paper's
//! "Alg. 2 in [1]"): one uniform draw u₀ ∈ [0, 1), then the N points
//! (u₀ + j)/N, j = 0…N−1, each picks the particle whose cumulative-weight
//! interval [cᵢ₋₁, cᵢ) contains it. O(N), low variance, and particle i is
//! copied ⌊N wᵢ⌋ or ⌈N wᵢ⌉ times.
//!
//! Parallel and thread-count independent: the output is split into the same
//! fixed blocks as the particles; each output block finds its first point by
//! binary search over the per-block weight prefix sums, then walks forward.
//! The cumulative weight at any particle is always computed the same way
//! (block prefix + running sum from the block's start), so which thread does
//! the walk cannot change the choice.

use super::chunk::Chunk;
use rayon::prelude::*;

/// Resample `src` into `dst` (same block layout, total `n` particles).
/// `prefix[c]` is the total normalised weight of blocks before `c`
/// (`prefix.len() == src.len()`); weight of particle i of block c is
/// `src[c].e[i] * src[c].k`. Afterwards every weight in `dst` is 1/n.
pub(crate) fn systematic(src: &[Chunk], dst: &mut [Chunk], prefix: &[f64], u0: f64, n: usize) {
    let block = src.first().map_or(0, |c| c.len());
    let work = |(o, out): (usize, &mut Chunk)| {
        let start = o * block;
        let inv_n = 1.0 / n as f64;
        let first = (u0 + start as f64) * inv_n;
        // Last block whose prefix ≤ first point.
        let mut c = prefix.partition_point(|&p| p <= first).saturating_sub(1);
        let mut i = 0usize;
        let mut cum = prefix[c] + src[c].e[0] * src[c].k;
        for j in 0..out.len() {
            let t = (u0 + (start + j) as f64) * inv_n;
            while cum <= t {
                i += 1;
                if i == src[c].len() {
                    if c + 1 == src.len() {
                        // Rounding at the very end of the CDF: keep the last particle.
                        i -= 1;
                        break;
                    }
                    c += 1;
                    i = 0;
                    cum = prefix[c] + src[c].e[0] * src[c].k;
                } else {
                    cum += src[c].e[i] * src[c].k;
                }
            }
            let from = &src[c];
            out.x[j] = from.x[i];
            out.y[j] = from.y[i];
            out.th[j] = from.th[i];
            out.s[j] = from.s[i];
            out.c[j] = from.c[i];
        }
        out.set_uniform(n);
    };
    if dst.len() > 1 {
        dst.par_iter_mut().enumerate().for_each(work);
    } else {
        dst.iter_mut().enumerate().for_each(work);
    }
}

#[cfg(test)]
mod tests {
    use super::super::chunk::{CHUNK, Chunk};
    use super::*;

    /// Systematic resampling copies particle i ⌊N wᵢ⌋ or ⌈N wᵢ⌉ times, never
    /// picks a zero-weight particle, and works across block boundaries.
    #[test]
    fn counts_are_floor_or_ceil_of_n_w() {
        let n = 2 * CHUNK + 300;
        let mut src: Vec<Chunk> = (0..n.div_ceil(CHUNK))
            .map(|c| Chunk::new(CHUNK.min(n - c * CHUNK)))
            .collect();
        // Particle id in x; weights: a ramp with zeros every 7th particle.
        let mut raw = Vec::new();
        for (ci, ch) in src.iter_mut().enumerate() {
            for i in 0..ch.len() {
                let id = ci * CHUNK + i;
                ch.x[i] = id as f64;
                ch.e[i] = if id.is_multiple_of(7) {
                    0.0
                } else {
                    (id % 13) as f64 + 0.5
                };
                raw.push(ch.e[i]);
            }
        }
        let total: f64 = raw.iter().sum();
        for ch in src.iter_mut() {
            ch.k = 1.0 / total;
        }
        let mut prefix = Vec::new();
        let mut acc = 0.0;
        for ch in &src {
            prefix.push(acc);
            acc += ch.k * ch.e.iter().sum::<f64>();
        }
        for u0 in [0.0, 0.37, 0.999_999] {
            let mut dst = src.clone();
            systematic(&src, &mut dst, &prefix, u0, n);
            let mut counts = vec![0usize; n];
            for ch in &dst {
                for &x in &ch.x {
                    counts[x as usize] += 1;
                }
                assert!((ch.k - 1.0 / n as f64).abs() < 1e-18);
            }
            assert_eq!(counts.iter().sum::<usize>(), n);
            for (id, &c) in counts.iter().enumerate() {
                let nw = raw[id] / total * n as f64;
                assert!(
                    c as f64 >= nw.floor() - 1e-9 && c as f64 <= nw.ceil() + 1e-9,
                    "particle {id}: {c} copies for N·w = {nw}"
                );
                if raw[id] == 0.0 {
                    assert_eq!(c, 0);
                }
            }
        }
    }
}
