//! Systematic resampling (Arulampalam et al. 2002, Algorithm 2; the paper's
//! "Alg. 2 in [1]"): one uniform draw u₀ ∈ [0, 1), then the N points
//! (u₀ + j)/N, j = 0…N−1, each picks the particle whose cumulative-weight
//! interval [cᵢ₋₁, cᵢ) contains it. O(N), low variance, and particle i is
//! copied ⌊N wᵢ⌋ or ⌈N wᵢ⌉ times.
//!
//! Parallel and thread-count independent: the output is split into the same
//! fixed blocks as the particles; each output block finds its first point by
//! binary search over the per-block weight prefix sums, then walks forward over
//! the source particles, each ending at ⌈N cᵢ − u₀⌉ (branch-free copies).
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
        fill(src, out, prefix, u0, n, o * block);
        out.set_uniform(n);
    };
    if dst.len() > 1 {
        dst.par_iter_mut().enumerate().for_each(work);
    } else {
        dst.iter_mut().enumerate().for_each(work);
    }
}

/// Copies written per source particle without a loop (most get 0…3 copies).
const K: usize = 4;

/// Fill `out`, which holds the output points `start..start + out.len()`.
///
/// Walks the source particles from the one holding the first point. Point j
/// goes to the particle whose cumulative-weight interval [cᵢ₋₁, cᵢ) holds
/// tⱼ = (u₀ + j)/N, so particle i ends at `end(cᵢ)` = #{j : tⱼ < cᵢ} =
/// ⌈N cᵢ − u₀⌉, a monotone function of cᵢ (a zero weight gets no copy). Each
/// particle's copies are written as [`K`] unconditional copies from its first
/// point on (the next particle overwrites the surplus), so the common case has
/// no data-dependent branch.
fn fill(src: &[Chunk], out: &mut Chunk, prefix: &[f64], u0: f64, n: usize, start: usize) {
    let len = out.len();
    let nf = n as f64;
    let (lo, hi) = (start as i64, (start + len) as i64);
    // Output points below cumulative weight `cum`, relative to `start`, in [0, len];
    // ⌈t⌉ by truncation and a step up (no SSE4.1 `roundsd` on baseline x86-64).
    let end = |cum: f64| -> usize {
        let t = nf * cum - u0;
        let f = t as i64;
        let e = f + i64::from((f as f64) < t);
        (e.clamp(lo, hi) - lo) as usize
    };
    let first = (u0 + start as f64) / nf;
    // Last block whose prefix ≤ first point.
    let mut c = prefix.partition_point(|&p| p <= first).saturating_sub(1);
    let last = src.len() - 1;
    // Ends never decrease, so j (the next point to fill) ≤ every later end.
    let mut j = 0usize;
    while j < len {
        let from = &src[c];
        let k = from.k;
        let m = from.len();
        let mut cum = prefix[c];
        for i in 0..m {
            cum += from.e[i] * k;
            let e = if c == last && i + 1 == m {
                len
            } else {
                end(cum)
            };
            let (x, y, th, s, cs) = (from.x[i], from.y[i], from.th[i], from.s[i], from.c[i]);
            // Also for 0 copies (e = j): the writes are overwritten, and a
            // branch on the copy count would mispredict about every other particle.
            if j + K <= len && e - j <= K {
                out.x[j..j + K].fill(x);
                out.y[j..j + K].fill(y);
                out.th[j..j + K].fill(th);
                out.s[j..j + K].fill(s);
                out.c[j..j + K].fill(cs);
            } else {
                out.x[j..e].fill(x);
                out.y[j..e].fill(y);
                out.th[j..e].fill(th);
                out.s[j..e].fill(s);
                out.c[j..e].fill(cs);
            }
            j = e;
            if j == len {
                return;
            }
        }
        c += 1;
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
