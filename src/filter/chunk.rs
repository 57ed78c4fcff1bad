//! A fixed-size block of particles in structure-of-arrays layout, and the
//! per-block kernels of Algorithm 1: propagate with Eq. 1 (the transition is the
//! importance distribution, Eq. 11), weight by the camera likelihood in log
//! space, and accumulate moments.
//!
//! Each block draws its noise from its own RNG stream, derived from
//! (filter seed, step, block index), and the blocks' partial sums are merged in
//! block order, so the filter's output does not depend on how many threads
//! process the blocks.

use super::moments::{G, LANES, Lanes, Moments, reduce};
use super::normal;
use crate::model::{Pose, wrap_angle};
use crate::rng::{Stream, mix};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::{PI, TAU};

/// Particles per block. Fixed: it defines the RNG streams, so changing it
/// changes results (but thread count never does).
pub(crate) const CHUNK: usize = 1024;

/// Stream tags, so the different draws of one step never share a stream.
pub(crate) const TAG_PRIOR: u64 = 0x0070_7269_6f72;
pub(crate) const TAG_PROPAGATE: u64 = 0x7072_6f70;
pub(crate) const TAG_RECOVER: u64 = 0x0072_6563_6f76;
pub(crate) const TAG_RESAMPLE: u64 = 0x7265_7361_6d70;
pub(crate) const TAG_RELOCK: u64 = 0x0072_656c_6f63;

/// The RNG stream of block `chunk` at step `step` for purpose `tag`.
pub(crate) fn sub_stream(base: u64, step: u64, chunk: u64, tag: u64) -> Stream {
    Stream::seed_from_u64(mix(mix(mix(base ^ tag) ^ step) ^ chunk))
}

/// Wheel-speed input and the Eq. 1 constants for one step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Motion {
    /// Encoder (or commanded) wheel speeds [left, right], rad/s.
    pub u: [f64; 2],
    /// σ of the Gaussian noise added to each wheel speed, rad/s.
    pub sigma: f64,
    /// R/2 · dt: forward distance per unit of (φ̇_L + φ̇_R).
    pub half_r_dt: f64,
    /// R/(2L) · dt: heading change per unit of (φ̇_R − φ̇_L).
    pub rot_dt: f64,
}

/// The camera likelihood p(z | x) = N(z; x, R) (identity measurement model).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Likelihood {
    pub z: Pose,
    /// R⁻¹ entries (0,0) (0,1) (0,2) (1,1) (1,2) (2,2).
    pub q: [f64; 6],
}

/// Per-block results of one step, merged in block order by the filter.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChunkOut {
    /// Moments of the propagated particles under the previous weights w_{t−1}.
    pub prior: Moments,
    /// Moments under eᵢ = exp(aᵢ − max_a) (unnormalised posterior weights).
    pub post: Moments,
    /// max over the block of aᵢ = log w_{t−1}ⁱ + log p(z|xᵢ) (−∞ if none finite).
    pub max_a: f64,
    /// Σ eᵢ and Σ eᵢ².
    pub sum_e: f64,
    pub sum_e2: f64,
    /// Smallest squared position distance from a particle to z.
    pub min_d2: f64,
}

impl Default for ChunkOut {
    fn default() -> Self {
        Self {
            prior: Moments::default(),
            post: Moments::default(),
            max_a: f64::NEG_INFINITY,
            sum_e: 0.0,
            sum_e2: 0.0,
            min_d2: f64::INFINITY,
        }
    }
}

/// A block of particles.
#[derive(Clone, Debug)]
pub(crate) struct Chunk {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub th: Vec<f64>,
    /// sin θ and cos θ, carried along so Eq. 1 needs no trigonometry per particle.
    pub s: Vec<f64>,
    pub c: Vec<f64>,
    /// log weight, up to the filter-wide normaliser `log_norm`.
    pub la: Vec<f64>,
    /// eᵢ: the weight is wᵢ = eᵢ · k (normalised over the whole filter).
    pub e: Vec<f64>,
    pub k: f64,
}

impl Chunk {
    pub fn new(len: usize) -> Self {
        Self {
            x: vec![0.0; len],
            y: vec![0.0; len],
            th: vec![0.0; len],
            s: vec![0.0; len],
            c: vec![1.0; len],
            la: vec![0.0; len],
            e: vec![1.0; len],
            k: 0.0,
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Draw every particle from N(mean, diag(σ²)) and give all weight 1/n_total.
    pub fn sample_gaussian(
        &mut self,
        rng: &mut Stream,
        mean: Pose,
        sigma: [f64; 3],
        n_total: usize,
    ) {
        let l = [
            [sigma[0], 0.0, 0.0],
            [0.0, sigma[1], 0.0],
            [0.0, 0.0, sigma[2]],
        ];
        self.sample_correlated(rng, mean, &l, n_total);
    }

    /// Draw every particle from N(mean, L Lᵀ) (`l` lower triangular) and give
    /// all weight 1/n_total.
    pub fn sample_correlated(
        &mut self,
        rng: &mut Stream,
        mean: Pose,
        l: &[[f64; 3]; 3],
        n_total: usize,
    ) {
        for i in 0..self.len() {
            let nx: f64 = StandardNormal.sample(rng);
            let ny: f64 = StandardNormal.sample(rng);
            let nt: f64 = StandardNormal.sample(rng);
            self.x[i] = mean.x + l[0][0] * nx;
            self.y[i] = mean.y + (l[1][0] * nx + l[1][1] * ny);
            let th = wrap_angle(mean.theta + (l[2][0] * nx + l[2][1] * ny + l[2][2] * nt));
            self.th[i] = th;
            let (s, c) = libm::sincos(th);
            self.s[i] = s;
            self.c[i] = c;
        }
        self.set_uniform(n_total);
    }

    /// Weights 1/n_total (log weight 0 with normaliser ln n_total).
    pub fn set_uniform(&mut self, n_total: usize) {
        self.la.fill(0.0);
        self.e.fill(1.0);
        self.k = 1.0 / n_total as f64;
    }

    /// Moments of the block under its current weights, relative to `r`.
    pub fn moments(&self, r: Pose) -> Moments {
        let mut m = Moments::default();
        for i in 0..self.len() {
            let th = self.th[i];
            m.add(
                self.e[i] * self.k,
                self.x[i] - r.x,
                self.y[i] - r.y,
                wrap_small(th - r.theta),
                self.s[i],
                self.c[i],
            );
        }
        m
    }

    /// One step of Algorithm 1 on this block: propagate every particle with
    /// Eq. 1 driven by noisy wheel speeds, then (with a measurement) compute the
    /// new log weights aᵢ = (la_i − log_norm) + log p(z | xᵢ).
    pub fn step(
        &mut self,
        rng: &mut Stream,
        m: &Motion,
        lik: Option<&Likelihood>,
        r: Pose,
        log_norm: f64,
    ) -> ChunkOut {
        // Wheel noise: 2 standard normals per particle (ziggurat, one draw per pair),
        // on the stack: the same 16 KiB for every block a thread runs, so it stays
        // in L1 instead of adding 16 B per particle to the working set.
        let n = self.len();
        let mut nl = [0.0; CHUNK];
        let mut nr = [0.0; CHUNK];
        let (nl, nr) = (&mut nl[..n], &mut nr[..n]);
        normal::fill_pairs(rng, nl, nr);
        let inputs = StepInputs {
            nl,
            nr,
            m,
            lik,
            r,
            log_norm,
        };
        kernel(self, &inputs)
    }

    /// Move particle `i` along Eq. 1 by `ds`, `a`.
    #[inline(always)]
    fn advance(&mut self, i: usize, ds: f64, a: f64) {
        let (x, y, th, s, c) = arc(
            self.x[i], self.y[i], self.th[i], self.s[i], self.c[i], ds, a,
        );
        self.x[i] = x;
        self.y[i] = y;
        self.th[i] = th;
        self.s[i] = s;
        self.c[i] = c;
    }

    /// Add particle `i` with weight `w` to `acc`, offsets from `r`.
    #[inline(always)]
    fn add_to(&self, acc: &mut Moments, i: usize, w: f64, r: Pose) {
        acc.add(
            w,
            self.x[i] - r.x,
            self.y[i] - r.y,
            wrap_small(self.th[i] - r.theta),
            self.s[i],
            self.c[i],
        );
    }
}

/// [`kernel_body`] for the widest vector unit the CPU has: AVX-512 (the
/// portable group loops, which the compiler vectorises well with 32 registers),
/// AVX2 (the intrinsics loops of [`super::avx2`]), or the portable loops for the
/// baseline. Every version performs the same IEEE operations in the same order
/// (no FMA contraction, fixed lane count), so the results are bit-identical
/// whichever runs.
fn kernel(ch: &mut Chunk, inputs: &StepInputs) -> ChunkOut {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { kernel_avx512(ch, inputs) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { kernel_avx2(ch, inputs) };
        }
    }
    kernel_body(ch, inputs, Portable)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn kernel_avx512(ch: &mut Chunk, inputs: &StepInputs) -> ChunkOut {
    kernel_body(ch, inputs, Portable)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kernel_avx2(ch: &mut Chunk, inputs: &StepInputs) -> ChunkOut {
    kernel_body(ch, inputs, Avx2)
}

/// Sums of the first pass over a block's whole groups: prediction moments,
/// per-lane max aᵢ and min squared distance to z.
pub(crate) struct Propagated {
    pub prior: Lanes,
    pub max_a: G,
    pub min_d2: G,
}

/// Sums of the second pass: posterior moments, Σ eᵢ and Σ eᵢ² per lane.
pub(crate) struct Weighted {
    pub post: Lanes,
    pub sum_e: G,
    pub sum_e2: G,
}

/// A block step's inputs besides the block: the wheel noise, the motion, the
/// measurement, the moments' reference pose and the log-weight normaliser.
#[derive(Clone, Copy)]
pub(crate) struct StepInputs<'a> {
    pub nl: &'a [f64],
    pub nr: &'a [f64],
    pub m: &'a Motion,
    pub lik: Option<&'a Likelihood>,
    pub r: Pose,
    pub log_norm: f64,
}

/// The two group loops of [`kernel_body`] over a block's first `full`
/// particles (a multiple of [`LANES`]); every implementation gives the same bits.
trait GroupPasses: Copy {
    /// Propagate (Eq. 1, exact arc), the prediction moments, and (with `lik`)
    /// the log weights (importance distribution = transition, so the update is
    /// the likelihood, Eq. 11).
    fn propagate(self, ch: &mut Chunk, inputs: &StepInputs, full: usize) -> Propagated;

    /// eᵢ = exp(aᵢ − max) ∈ (0, 1] and the posterior moments.
    fn weight(self, ch: &mut Chunk, max_a: f64, r: Pose, full: usize) -> Weighted;
}

/// The group loops in portable Rust (vectorised by the compiler).
#[derive(Clone, Copy)]
struct Portable;

/// The group loops in AVX2 intrinsics ([`super::avx2`]). Only made by
/// [`kernel_avx2`], which runs only on a CPU with AVX2.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Avx2;

#[cfg(target_arch = "x86_64")]
impl GroupPasses for Avx2 {
    #[inline(always)]
    fn propagate(self, ch: &mut Chunk, inputs: &StepInputs, full: usize) -> Propagated {
        // SAFETY: an `Avx2` exists only inside `kernel_avx2`, called after detecting AVX2.
        unsafe { super::avx2::propagate_groups(ch, inputs, full) }
    }

    #[inline(always)]
    fn weight(self, ch: &mut Chunk, max_a: f64, r: Pose, full: usize) -> Weighted {
        // SAFETY: as above.
        unsafe { super::avx2::weight_groups(ch, max_a, r, full) }
    }
}

impl GroupPasses for Portable {
    #[inline(always)]
    fn propagate(self, ch: &mut Chunk, inputs: &StepInputs, full: usize) -> Propagated {
        let StepInputs {
            nl,
            nr,
            m,
            lik,
            r,
            log_norm,
        } = *inputs;
        let k = ch.k;
        let mut prior = Lanes::default();
        let mut max_a = [f64::NEG_INFINITY; LANES];
        let mut min_d2 = [f64::INFINITY; LANES];
        for g in (0..full).step_by(LANES) {
            let (nl, nr) = (group(nl, g), group(nr, g));
            let mut ds = [0.0; LANES];
            let mut a = [0.0; LANES];
            for l in 0..LANES {
                let wl = m.u[0] + m.sigma * nl[l];
                let wr = m.u[1] + m.sigma * nr[l];
                ds[l] = m.half_r_dt * (wl + wr);
                a[l] = m.rot_dt * (wr - wl);
            }
            let (x, y, th) = (group(&ch.x, g), group(&ch.y, g), group(&ch.th, g));
            let (s, c) = (group(&ch.s, g), group(&ch.c, g));
            let mut o = [[0.0; LANES]; 5];
            let mut big = false;
            for l in 0..LANES {
                let p = arc_small(x[l], y[l], th[l], s[l], c[l], ds[l], a[l]);
                (o[0][l], o[1][l], o[2][l], o[3][l], o[4][l]) = p;
                big |= a[l].abs() > TAYLOR_MAX;
            }
            if big {
                // A sharp turn (rare): the exact arc for the lanes beyond the series.
                for l in 0..LANES {
                    if a[l].abs() > TAYLOR_MAX {
                        let p = arc(x[l], y[l], th[l], s[l], c[l], ds[l], a[l]);
                        (o[0][l], o[1][l], o[2][l], o[3][l], o[4][l]) = p;
                    }
                }
            }
            ch.x[g..g + LANES].copy_from_slice(&o[0]);
            ch.y[g..g + LANES].copy_from_slice(&o[1]);
            ch.th[g..g + LANES].copy_from_slice(&o[2]);
            ch.s[g..g + LANES].copy_from_slice(&o[3]);
            ch.c[g..g + LANES].copy_from_slice(&o[4]);
            let e = group(&ch.e, g);
            let mut w = [0.0; LANES];
            let mut dx = [0.0; LANES];
            let mut dy = [0.0; LANES];
            let mut dt = [0.0; LANES];
            for l in 0..LANES {
                w[l] = e[l] * k;
                dx[l] = o[0][l] - r.x;
                dy[l] = o[1][l] - r.y;
                dt[l] = wrap_small(o[2][l] - r.theta);
            }
            prior.add_group(&w, &dx, &dy, &dt, &o[3], &o[4]);
            if let Some(lik) = lik {
                let mut la = group(&ch.la, g);
                for l in 0..LANES {
                    let (v, d2) = log_weight(o[0][l], o[1][l], o[2][l], la[l], lik, log_norm);
                    la[l] = v;
                    max_a[l] = if v > max_a[l] { v } else { max_a[l] };
                    min_d2[l] = if d2 < min_d2[l] { d2 } else { min_d2[l] };
                }
                ch.la[g..g + LANES].copy_from_slice(&la);
            }
        }
        Propagated {
            prior,
            max_a,
            min_d2,
        }
    }

    #[inline(always)]
    fn weight(self, ch: &mut Chunk, max_a: f64, r: Pose, full: usize) -> Weighted {
        let mut se = [0.0; LANES];
        let mut se2 = [0.0; LANES];
        let mut post = Lanes::default();
        for g in (0..full).step_by(LANES) {
            let la = group(&ch.la, g);
            let mut e = [0.0; LANES];
            let (x, y, th) = (group(&ch.x, g), group(&ch.y, g), group(&ch.th, g));
            let mut dx = [0.0; LANES];
            let mut dy = [0.0; LANES];
            let mut dt = [0.0; LANES];
            for l in 0..LANES {
                e[l] = normal::exp_nonpos(la[l] - max_a);
                se[l] += e[l];
                se2[l] += e[l] * e[l];
                dx[l] = x[l] - r.x;
                dy[l] = y[l] - r.y;
                dt[l] = wrap_small(th[l] - r.theta);
            }
            ch.e[g..g + LANES].copy_from_slice(&e);
            post.add_group(&e, &dx, &dy, &dt, &group(&ch.s, g), &group(&ch.c, g));
        }
        Weighted {
            post,
            sum_e: se,
            sum_e2: se2,
        }
    }
}

/// The block step after the noise is drawn. Two passes over groups of [`LANES`]
/// particles with lane-wise sums (independent dependency chains, one vector
/// register per sum): propagate + prediction moments + log weights; then
/// weights + posterior moments (the exp needs the block's max log weight).
/// The `n mod LANES` trailing particles go through the scalar path.
#[inline(always)]
fn kernel_body(ch: &mut Chunk, inputs: &StepInputs, passes: impl GroupPasses) -> ChunkOut {
    let StepInputs {
        nl,
        nr,
        m,
        lik,
        r,
        log_norm,
    } = *inputs;
    let n = ch.len();
    let full = n - n % LANES;
    let mut out = ChunkOut::default();
    let k = ch.k;

    let p = passes.propagate(ch, inputs, full);
    let mut prior = p.prior.reduce();
    let mut max_tail = f64::NEG_INFINITY;
    let mut min_tail = f64::INFINITY;
    let mut tail = Moments::default();
    for i in full..n {
        let wl = m.u[0] + m.sigma * nl[i];
        let wr = m.u[1] + m.sigma * nr[i];
        ch.advance(i, m.half_r_dt * (wl + wr), m.rot_dt * (wr - wl));
        ch.add_to(&mut tail, i, ch.e[i] * k, r);
        if let Some(lik) = lik {
            let (v, d2) = log_weight(ch.x[i], ch.y[i], ch.th[i], ch.la[i], lik, log_norm);
            ch.la[i] = v;
            max_tail = if v > max_tail { v } else { max_tail };
            min_tail = if d2 < min_tail { d2 } else { min_tail };
        }
    }
    prior.merge_scaled(&tail, 1.0);
    out.prior = prior;

    if lik.is_none() {
        return out;
    }
    let max_a = p.max_a.into_iter().fold(max_tail, f64::max);
    out.max_a = max_a;
    out.min_d2 = p.min_d2.into_iter().fold(min_tail, f64::min);
    if max_a == f64::NEG_INFINITY {
        ch.e.fill(0.0);
        return out;
    }

    let wgt = passes.weight(ch, max_a, r, full);
    let mut post = wgt.post.reduce();
    let mut se = reduce(&wgt.sum_e);
    let mut se2 = reduce(&wgt.sum_e2);
    let mut tail = Moments::default();
    for i in full..n {
        let e = normal::exp_nonpos(ch.la[i] - max_a);
        ch.e[i] = e;
        se += e;
        se2 += e * e;
        ch.add_to(&mut tail, i, e, r);
    }
    post.merge_scaled(&tail, 1.0);
    out.sum_e = se;
    out.sum_e2 = se2;
    out.post = post;
    out
}

/// The [`LANES`] values of `v` from `g` on.
#[inline(always)]
fn group(v: &[f64], g: usize) -> G {
    v[g..g + LANES].try_into().expect("a whole group")
}

/// aᵢ = la − log_norm − ½ d² (−∞ for NaN) and the squared distance from the particle to z.
#[inline(always)]
fn log_weight(x: f64, y: f64, th: f64, la: f64, lik: &Likelihood, log_norm: f64) -> (f64, f64) {
    let q = lik.q;
    let z = lik.z;
    let dx = z.x - x;
    let dy = z.y - y;
    let dt = wrap_small(z.theta - th);
    let d2 = q[0] * dx * dx
        + q[3] * dy * dy
        + q[5] * dt * dt
        + 2.0 * (q[1] * dx * dy + q[2] * dx * dt + q[4] * dy * dt);
    let a = la - log_norm - 0.5 * d2;
    let a = if a.is_nan() { f64::NEG_INFINITY } else { a };
    (a, dx * dx + dy * dy)
}

/// Wrap a difference of two wrapped angles (so in (−2π, 2π)) to (−π, π].
#[inline(always)]
pub(crate) fn wrap_small(a: f64) -> f64 {
    if a > PI {
        a - TAU
    } else if a <= -PI {
        a + TAU
    } else {
        a
    }
}

/// 1/k for the nested Taylor series of [`arc_small`].
pub(crate) mod poly {
    pub const I6: f64 = 1.0 / 6.0;
    pub const I20: f64 = 1.0 / 20.0;
    pub const I42: f64 = 1.0 / 42.0;
    pub const I72: f64 = 1.0 / 72.0;
    pub const I110: f64 = 1.0 / 110.0;
    pub const I156: f64 = 1.0 / 156.0;
    pub const I12: f64 = 1.0 / 12.0;
    pub const I30: f64 = 1.0 / 30.0;
    pub const I56: f64 = 1.0 / 56.0;
    pub const I90: f64 = 1.0 / 90.0;
    pub const I132: f64 = 1.0 / 132.0;
}

/// Eq. 1 integrated exactly over one step with constant wheel speeds — the
/// same circular arc as [`crate::model::arc`], written in terms of the
/// travelled distance `ds` = v·dt and the heading change `a` = ω·dt:
///
/// Δx = ds·(cos θ·sin a/a − sin θ·(1 − cos a)/a),
/// Δy = ds·(sin θ·sin a/a + cos θ·(1 − cos a)/a),
///
/// with sin θ, cos θ carried per particle and rotated by `a`. For |a| ≤ 0.5 rad
/// (every realistic step) sin a/a and (1 − cos a)/a are Taylor series accurate
/// to ~1e-15 and have no 0/0 at a = 0; beyond that, `libm::sincos`.
#[inline(always)]
pub(crate) fn arc(
    x: f64,
    y: f64,
    th: f64,
    s: f64,
    c: f64,
    ds: f64,
    a: f64,
) -> (f64, f64, f64, f64, f64) {
    if a.abs() <= TAYLOR_MAX {
        return arc_small(x, y, th, s, c, ds, a);
    }
    let (sin_a, cos_a) = libm::sincos(a);
    let sinc = sin_a / a;
    let cosc = (1.0 - cos_a) / a;
    let x1 = x + ds * (c * sinc - s * cosc);
    let y1 = y + ds * (s * sinc + c * cosc);
    let s1 = s * cos_a + c * sin_a;
    let c1 = c * cos_a - s * sin_a;
    let t = th + a;
    let th1 = if a.abs() <= PI {
        wrap_small(t)
    } else {
        wrap_angle(t)
    };
    (x1, y1, th1, s1, c1)
}

/// Largest |a| for which [`arc_small`] (Taylor series) is used.
pub(crate) const TAYLOR_MAX: f64 = 0.5;

/// [`arc`] for |a| ≤ [`TAYLOR_MAX`]: branch-free (no per-particle branch in the group loop).
#[inline(always)]
pub(crate) fn arc_small(
    x: f64,
    y: f64,
    th: f64,
    s: f64,
    c: f64,
    ds: f64,
    a: f64,
) -> (f64, f64, f64, f64, f64) {
    use poly::*;
    let a2 = a * a;
    let sinc = 1.0
        - a2 * I6
            * (1.0
                - a2 * I20
                    * (1.0 - a2 * I42 * (1.0 - a2 * I72 * (1.0 - a2 * I110 * (1.0 - a2 * I156)))));
    let cosc = 0.5
        * a
        * (1.0
            - a2 * I12
                * (1.0 - a2 * I30 * (1.0 - a2 * I56 * (1.0 - a2 * I90 * (1.0 - a2 * I132)))));
    let sin_a = a * sinc;
    let cos_a = 1.0 - a * cosc;
    let x1 = x + ds * (c * sinc - s * cosc);
    let y1 = y + ds * (s * sinc + c * cosc);
    let s1 = s * cos_a + c * sin_a;
    let c1 = c * cos_a - s * sin_a;
    (x1, y1, wrap_small(th + a), s1, c1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::DiffDrive;

    /// A block with a spread cloud, non-uniform weights, a sharp-turn lane and a
    /// trailing partial group.
    fn test_block(len: usize) -> (Chunk, Vec<f64>, Vec<f64>) {
        let mut ch = Chunk::new(len);
        let (mut nl, mut nr) = (vec![0.0; len], vec![0.0; len]);
        let mut rng = Stream::seed_from_u64(9);
        ch.sample_gaussian(
            &mut rng,
            Pose::new(1.0, 2.0, 3.0),
            [0.01, 0.02, 0.3],
            3 * len,
        );
        for i in 0..len {
            ch.la[i] = -((i % 17) as f64) * 0.3;
            ch.e[i] = libm::exp(ch.la[i]);
            nl[i] = ((i * 7919) % 101) as f64 / 25.0 - 2.0;
            nr[i] = ((i * 104_729) % 103) as f64 / 25.0 - 2.0;
        }
        nl[5] = -400.0; // |a| > TAYLOR_MAX: the exact-arc path
        ch.k = 0.1;
        (ch, nl, nr)
    }

    /// Every compiled version of the block kernel gives the same bits.
    #[test]
    fn kernel_versions_agree_bit_for_bit() {
        let m = Motion {
            u: [8.0, 10.0],
            sigma: 0.5,
            half_r_dt: 0.0025,
            rot_dt: 0.05 / 0.3 * 0.1,
        };
        let lik = Likelihood {
            z: Pose::new(1.01, 2.0, 3.05),
            q: [4e4, 100.0, 0.0, 3e4, 0.0, 250.0],
        };
        let r = Pose::new(1.0, 2.0, 3.1);
        for len in [CHUNK, 8 * 5 + 3] {
            for lik in [Some(&lik), None] {
                let (mut a, nl, nr) = test_block(len);
                let inputs = StepInputs {
                    nl: &nl,
                    nr: &nr,
                    m: &m,
                    lik,
                    r,
                    log_norm: 0.7,
                };
                let want = kernel_body(&mut a, &inputs, Portable);
                let bits = |c: &Chunk, o: &ChunkOut| {
                    let mut v: Vec<u64> = [&c.x, &c.y, &c.th, &c.s, &c.c, &c.la, &c.e]
                        .iter()
                        .flat_map(|v| v.iter().map(|x| x.to_bits()))
                        .collect();
                    v.extend(
                        [
                            o.max_a, o.min_d2, o.sum_e, o.sum_e2, o.prior.xx, o.prior.s, o.post.yt,
                        ]
                        .map(f64::to_bits),
                    );
                    v
                };
                assert!(want.prior.w > 0.0 && (lik.is_none() || want.sum_e > 0.0));
                let mut b = test_block(len).0;
                let got = kernel(&mut b, &inputs);
                assert_eq!(
                    bits(&a, &want),
                    bits(&b, &got),
                    "dispatched kernel, len {len}"
                );
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2") {
                    let mut b = test_block(len).0;
                    // SAFETY: AVX2 checked just above.
                    let got = unsafe { kernel_avx2(&mut b, &inputs) };
                    assert_eq!(bits(&a, &want), bits(&b, &got), "AVX2 kernel, len {len}");
                }
            }
        }
    }

    #[test]
    fn arc_matches_model_propagate() {
        let dd = DiffDrive::new(0.05, 0.15);
        for &(th, wl, wr) in &[
            (0.3, 10.0, 10.0),
            (-2.9, 6.0, 9.0),
            (3.1, -4.0, 8.0),
            (1.0, 0.0, 0.0),
            (-1.0, 12.0, -12.0),
            (0.5, 30.0, -30.0),
            (2.0, 1e-9, 2e-9),
        ] {
            let p = Pose::new(1.0, -2.0, th);
            let want = dd.propagate(p, [wl, wr], 0.1);
            let ds = 0.05 / 2.0 * 0.1 * (wl + wr);
            let a = 0.05 / 0.3 * 0.1 * (wr - wl);
            let (x, y, t, s, c) = arc(p.x, p.y, p.theta, th.sin(), th.cos(), ds, a);
            assert!(
                (x - want.x).abs() < 1e-13 && (y - want.y).abs() < 1e-13,
                "{x} {y} {want:?}"
            );
            assert!(wrap_angle(t - want.theta).abs() < 1e-13);
            assert!((s - t.sin()).abs() < 1e-13 && (c - t.cos()).abs() < 1e-13);
        }
    }
}
