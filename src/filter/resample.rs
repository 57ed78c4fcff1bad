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

use super::chunk::{CHUNK, Chunk};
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

/// Copies of an index written per source particle without a loop (most get 0…3).
const K: usize = 4;

/// Fill `out`, which holds the output points `start..start + out.len()`.
///
/// Walks the source particles from the one holding the first point. Point j
/// goes to the particle whose cumulative-weight interval [cᵢ₋₁, cᵢ) holds
/// tⱼ = (u₀ + j)/N, so particle i ends at `end(cᵢ)` = #{j : tⱼ < cᵢ} =
/// ⌈N cᵢ − u₀⌉, a monotone function of cᵢ (a zero weight gets no copy).
///
/// Per source block, two loops: the first writes each output point's source
/// index — [`K`] unconditional copies from the particle's first point on (the
/// next particle overwrites the surplus), so the common case has no
/// data-dependent branch and one store; the second copies the five state arrays
/// through those indices.
fn fill(src: &[Chunk], out: &mut Chunk, prefix: &[f64], u0: f64, n: usize, start: usize) {
    let len = out.len();
    assert!(
        len <= CHUNK,
        "an output block holds at most CHUNK particles"
    );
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
    // Source index (within its block) of every output point, with room for the
    // K unconditional writes past the end.
    let mut index = [0u16; CHUNK + K];
    // Ends never decrease, so j (the next point to fill) ≤ every later end.
    let mut j = 0usize;
    while j < len {
        let from = &src[c];
        let (m, k) = (from.len(), from.k);
        let weights = &from.e[..m];
        let last_block = c == last;
        let first_point = j;
        let mut cum = prefix[c];
        for (i, &e_i) in weights.iter().enumerate() {
            cum += e_i * k;
            let e = if last_block && i + 1 == m {
                len
            } else {
                end(cum)
            };
            // i < CHUNK ≤ u16::MAX + 1 (checked by `copy_through`'s block sizes).
            let i = i as u16;
            if e - j <= K {
                index[j..j + K].copy_from_slice(&[i; K]);
            } else {
                index[j..e].fill(i);
            }
            j = e;
            if j == len {
                break;
            }
        }
        copy_through(from, out, &index[first_point..j], first_point);
        c += 1;
    }
}

/// `out[first + q] = from[index[q]]` for the five state arrays.
fn copy_through(from: &Chunk, out: &mut Chunk, index: &[u16], first: usize) {
    let m = from.len();
    let (fx, fy, ft, fs, fc) = (
        &from.x[..m],
        &from.y[..m],
        &from.th[..m],
        &from.s[..m],
        &from.c[..m],
    );
    let span = first..first + index.len();
    let (ox, oy, ot, os, oc) = (
        &mut out.x[span.clone()],
        &mut out.y[span.clone()],
        &mut out.th[span.clone()],
        &mut out.s[span.clone()],
        &mut out.c[span],
    );
    for (q, &i) in index.iter().enumerate() {
        let i = usize::from(i);
        assert!(i < m, "a source index inside its block");
        ox[q] = fx[i];
        oy[q] = fy[i];
        ot[q] = ft[i];
        os[q] = fs[i];
        oc[q] = fc[i];
    }
}

#[cfg(test)]
mod tests {
    use super::super::chunk::{CHUNK, Chunk};
    use super::*;

    /// Systematic resampling copies particle i ⌊N wᵢ⌋ or ⌈N wᵢ⌉ times, never
    /// picks a zero-weight particle, and works across block boundaries: for a
    /// ramp of weights (0–3 copies each), and for a peaked cloud where a few
    /// particles take hundreds of copies, one of them across an output block's end.
    #[test]
    fn counts_are_floor_or_ceil_of_n_w() {
        let ramp = |id: usize| (id % 13) as f64 + 0.5;
        let peaked = |id: usize| match id {
            500 => 4000.0,
            1020 => 900.0,
            2100 => 2500.0,
            _ => ((id % 5) as f64) * 0.5,
        };
        let patterns: [&dyn Fn(usize) -> f64; 2] = [&ramp, &peaked];
        for pattern in patterns {
            check_counts(pattern);
        }
    }

    fn check_counts(weight: &dyn Fn(usize) -> f64) {
        let n = 2 * CHUNK + 300;
        let mut src: Vec<Chunk> = (0..n.div_ceil(CHUNK))
            .map(|c| Chunk::new(CHUNK.min(n - c * CHUNK)))
            .collect();
        // Particle id in every state array; zero weight on every 7th particle.
        let state = |id: usize| {
            let v = id as f64;
            [v, -v, v * 1e-3, v + 0.5, v + 0.25]
        };
        let mut raw = Vec::new();
        for (ci, ch) in src.iter_mut().enumerate() {
            for i in 0..ch.len() {
                let id = ci * CHUNK + i;
                [ch.x[i], ch.y[i], ch.th[i], ch.s[i], ch.c[i]] = state(id);
                ch.e[i] = if id.is_multiple_of(7) {
                    0.0
                } else {
                    weight(id)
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
                for i in 0..ch.len() {
                    let id = ch.x[i] as usize;
                    counts[id] += 1;
                    assert_eq!([ch.x[i], ch.y[i], ch.th[i], ch.s[i], ch.c[i]], state(id));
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
