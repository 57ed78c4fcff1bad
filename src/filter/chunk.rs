//! A fixed-size block of particles in structure-of-arrays layout, and the
//! per-block kernels of Algorithm 1: propagate with Eq. 1 (the transition is the
//! importance distribution, Eq. 11), weight by the camera likelihood in log
//! space, and accumulate moments.
//!
//! Each block draws its noise from its own RNG stream, derived from
//! (filter seed, step, block index), and the blocks' partial sums are merged in
//! block order, so the filter's output does not depend on how many threads
//! process the blocks.

use super::moments::Moments;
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
    /// Scratch for the wheel noise of one step (2 per particle).
    noise: Vec<f64>,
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
            noise: vec![0.0; 2 * len],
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
        for i in 0..self.len() {
            let nx: f64 = StandardNormal.sample(rng);
            let ny: f64 = StandardNormal.sample(rng);
            let nt: f64 = StandardNormal.sample(rng);
            self.x[i] = mean.x + sigma[0] * nx;
            self.y[i] = mean.y + sigma[1] * ny;
            let th = wrap_angle(mean.theta + sigma[2] * nt);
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
        let n = self.len();
        let mut out = ChunkOut::default();

        // Wheel noise: 2 standard normals per particle (ziggurat).
        for v in self.noise.iter_mut() {
            *v = StandardNormal.sample(rng);
        }

        // Propagate (Eq. 1, exact arc) and accumulate the prediction moments.
        let k = self.k;
        for i in 0..n {
            let wl = m.u[0] + m.sigma * self.noise[2 * i];
            let wr = m.u[1] + m.sigma * self.noise[2 * i + 1];
            let ds = m.half_r_dt * (wl + wr);
            let a = m.rot_dt * (wr - wl);
            let (x, y, th, s, c) = arc(
                self.x[i], self.y[i], self.th[i], self.s[i], self.c[i], ds, a,
            );
            self.x[i] = x;
            self.y[i] = y;
            self.th[i] = th;
            self.s[i] = s;
            self.c[i] = c;
            out.prior.add(
                self.e[i] * k,
                x - r.x,
                y - r.y,
                wrap_small(th - r.theta),
                s,
                c,
            );
        }

        let Some(lik) = lik else {
            return out;
        };

        // Log weights (importance distribution = transition, so the weight
        // update is the likelihood, Eq. 11).
        let q = lik.q;
        let z = lik.z;
        let mut max_a = f64::NEG_INFINITY;
        let mut min_d2 = f64::INFINITY;
        for i in 0..n {
            let dx = z.x - self.x[i];
            let dy = z.y - self.y[i];
            let dt = wrap_small(z.theta - self.th[i]);
            let d2 = q[0] * dx * dx
                + q[3] * dy * dy
                + q[5] * dt * dt
                + 2.0 * (q[1] * dx * dy + q[2] * dx * dt + q[4] * dy * dt);
            let mut a = self.la[i] - log_norm - 0.5 * d2;
            if a.is_nan() {
                a = f64::NEG_INFINITY;
            }
            self.la[i] = a;
            max_a = max_a.max(a);
            min_d2 = min_d2.min(dx * dx + dy * dy);
        }
        out.max_a = max_a;
        out.min_d2 = min_d2;
        if max_a == f64::NEG_INFINITY {
            self.e.fill(0.0);
            return out;
        }

        // eᵢ = exp(aᵢ − max) ∈ (0, 1] and the posterior moments.
        let mut se = 0.0;
        let mut se2 = 0.0;
        for i in 0..n {
            let e = (self.la[i] - max_a).exp();
            self.e[i] = e;
            se += e;
            se2 += e * e;
            out.post.add(
                e,
                self.x[i] - r.x,
                self.y[i] - r.y,
                wrap_small(self.th[i] - r.theta),
                self.s[i],
                self.c[i],
            );
        }
        out.sum_e = se;
        out.sum_e2 = se2;
        out
    }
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

const I6: f64 = 1.0 / 6.0;
const I20: f64 = 1.0 / 20.0;
const I42: f64 = 1.0 / 42.0;
const I72: f64 = 1.0 / 72.0;
const I110: f64 = 1.0 / 110.0;
const I156: f64 = 1.0 / 156.0;
const I12: f64 = 1.0 / 12.0;
const I30: f64 = 1.0 / 30.0;
const I56: f64 = 1.0 / 56.0;
const I90: f64 = 1.0 / 90.0;
const I132: f64 = 1.0 / 132.0;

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
    let (sinc, cosc, sin_a, cos_a);
    if a.abs() <= 0.5 {
        let a2 = a * a;
        sinc = 1.0
            - a2 * I6
                * (1.0
                    - a2 * I20
                        * (1.0
                            - a2 * I42 * (1.0 - a2 * I72 * (1.0 - a2 * I110 * (1.0 - a2 * I156)))));
        cosc = 0.5
            * a
            * (1.0
                - a2 * I12
                    * (1.0 - a2 * I30 * (1.0 - a2 * I56 * (1.0 - a2 * I90 * (1.0 - a2 * I132)))));
        sin_a = a * sinc;
        cos_a = 1.0 - a * cosc;
    } else {
        let (sa, ca) = libm::sincos(a);
        sin_a = sa;
        cos_a = ca;
        sinc = sa / a;
        cosc = (1.0 - ca) / a;
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::DiffDrive;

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
