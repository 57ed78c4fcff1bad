//! The block kernel's two group loops ([`super::chunk`]) written with AVX2
//! intrinsics, for CPUs without AVX-512.
//!
//! Left to the compiler, the portable loops spend about half their instructions on
//! the stack on AVX2: an 8-lane group is two 256-bit registers per value, and the
//! `[f64; 8]` temporaries go through memory. Written out, the loops work on a
//! [`V`]: the registers of two consecutive groups (lanes 0–3 and 4–7 of each),
//! which go through every operation side by side, so that the long dependency
//! chains of the arc's and of `exp`'s series interleave four ways. The
//! temporaries stay in registers; only the lane-wise sums spill.
//!
//! Every operation is the portable code's IEEE operation in the same order (no
//! FMA, the same association, `max`/`min`/compare semantics that match the
//! scalar `if`s, NaN included), and each lane adds its particles in the same
//! order, so the results are bit-identical to the portable kernel's; `chunk`'s
//! test `kernel_versions_agree_bit_for_bit` checks it.
//!
//! Measured on a Zen 3 (AMD EPYC, AVX2) host: 1.28× the compiler's version for the
//! whole filter step; `llvm-mca -mcpu=znver3` puts both loops near their latency
//! bound (the Horner series, which must keep its order to keep the bits).

use super::chunk::{Chunk, Likelihood, Propagated, StepInputs, TAYLOR_MAX, Weighted, arc, poly};
use super::moments::{G, LANES, Lanes};
use crate::model::Pose;
use std::arch::x86_64::*;
use std::f64::consts::{PI, TAU};

/// `N` registers of four lanes: `N = 2` is one group of [`LANES`] particles
/// (lanes 0–3 and 4–7), `N = 4` two consecutive groups.
#[derive(Clone, Copy)]
struct V<const N: usize>([__m256d; N]);

/// One group.
type V8 = V<2>;

/// `V` from an AVX intrinsic applied register by register.
macro_rules! each {
    ($f:ident($($a:expr),*)) => {
        V(std::array::from_fn(|j| $f($($a.0[j]),*)))
    };
}

#[target_feature(enable = "avx2")]
#[inline]
fn add<const N: usize>(a: V<N>, b: V<N>) -> V<N> {
    each!(_mm256_add_pd(a, b))
}

#[target_feature(enable = "avx2")]
#[inline]
fn sub<const N: usize>(a: V<N>, b: V<N>) -> V<N> {
    each!(_mm256_sub_pd(a, b))
}

#[target_feature(enable = "avx2")]
#[inline]
fn mul<const N: usize>(a: V<N>, b: V<N>) -> V<N> {
    each!(_mm256_mul_pd(a, b))
}

/// Where `mask`, `b`; elsewhere `a`.
#[target_feature(enable = "avx2")]
#[inline]
fn blend<const N: usize>(a: V<N>, b: V<N>, mask: V<N>) -> V<N> {
    each!(_mm256_blendv_pd(a, b, mask))
}

/// `a > b ? a : b` per lane (the scalar `if`, NaN included).
#[target_feature(enable = "avx2")]
#[inline]
fn max<const N: usize>(a: V<N>, b: V<N>) -> V<N> {
    each!(_mm256_max_pd(a, b))
}

/// `a < b ? a : b` per lane.
#[target_feature(enable = "avx2")]
#[inline]
fn min<const N: usize>(a: V<N>, b: V<N>) -> V<N> {
    each!(_mm256_min_pd(a, b))
}

#[target_feature(enable = "avx2")]
#[inline]
fn gt<const N: usize>(a: V<N>, b: V<N>) -> V<N> {
    V(std::array::from_fn(|j| {
        _mm256_cmp_pd::<_CMP_GT_OQ>(a.0[j], b.0[j])
    }))
}

#[target_feature(enable = "avx2")]
#[inline]
fn le<const N: usize>(a: V<N>, b: V<N>) -> V<N> {
    V(std::array::from_fn(|j| {
        _mm256_cmp_pd::<_CMP_LE_OQ>(a.0[j], b.0[j])
    }))
}

#[target_feature(enable = "avx2")]
#[inline]
fn splat<const N: usize>(v: f64) -> V<N> {
    V([_mm256_set1_pd(v); N])
}

/// Group `k` (registers 2k and 2k + 1) of `v`.
#[target_feature(enable = "avx2")]
#[inline]
fn group<const N: usize>(v: V<N>, k: usize) -> V8 {
    V([v.0[2 * k], v.0[2 * k + 1]])
}

/// The lanes of one group as an array.
#[target_feature(enable = "avx2")]
fn to_group(v: V8) -> G {
    let mut g = [0.0; LANES];
    // SAFETY: g holds eight f64.
    unsafe {
        store_at(&mut g, 0, v);
    }
    g
}

#[target_feature(enable = "avx2")]
fn from_group(g: &G) -> V8 {
    // SAFETY: g holds eight f64.
    unsafe { load_at(g, 0) }
}

/// `v[i..i + 4N]` without a bounds check (the group loops check once per block).
///
/// # Safety
/// `i + 4N <= v.len()`.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn load_at<const N: usize>(v: &[f64], i: usize) -> V<N> {
    debug_assert!(i + 4 * N <= v.len());
    // SAFETY: in bounds by the caller's contract; loadu has no alignment requirement.
    V(std::array::from_fn(|j| unsafe {
        _mm256_loadu_pd(v.as_ptr().add(i + 4 * j))
    }))
}

/// Store to `v[i..i + 4N]` without a bounds check.
///
/// # Safety
/// `i + 4N <= v.len()`.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn store_at<const N: usize>(v: &mut [f64], i: usize, x: V<N>) {
    debug_assert!(i + 4 * N <= v.len());
    for j in 0..N {
        // SAFETY: in bounds by the caller's contract; storeu has no alignment requirement.
        unsafe { _mm256_storeu_pd(v.as_mut_ptr().add(i + 4 * j), x.0[j]) }
    }
}

/// Panics unless every column of `ch` and each noise slice hold `full` values
/// (a whole number of groups), which makes the group loops' unchecked accesses
/// below `full` sound.
fn check_columns(ch: &Chunk, noise: &[&[f64]], full: usize) {
    let cols = [&ch.x, &ch.y, &ch.th, &ch.s, &ch.c, &ch.la, &ch.e];
    assert!(full.is_multiple_of(LANES));
    assert!(cols.iter().all(|v| v.len() >= full) && noise.iter().all(|v| v.len() >= full));
}

/// The twelve moment sums of [`super::moments::Moments`], lane by lane.
#[derive(Clone, Copy)]
struct Acc([V8; 12]);

/// As [`Lanes::add_group`], for each of the `N / 2` groups in turn (so each
/// lane adds its particles in the portable kernel's order).
#[target_feature(enable = "avx2")]
#[inline]
fn accumulate<const N: usize>(
    acc: &mut Acc,
    w: V<N>,
    dx: V<N>,
    dy: V<N>,
    dt: V<N>,
    s: V<N>,
    c: V<N>,
) {
    let (wx, wy, wt) = (mul(w, dx), mul(w, dy), mul(w, dt));
    let terms = [
        w,
        wx,
        wy,
        wt,
        mul(w, s),
        mul(w, c),
        mul(wx, dx),
        mul(wy, dy),
        mul(wt, dt),
        mul(wx, dy),
        mul(wx, dt),
        mul(wy, dt),
    ];
    for k in 0..N / 2 {
        for (sum, term) in acc.0.iter_mut().zip(terms) {
            *sum = add(*sum, group(term, k));
        }
    }
}

/// The sums as the portable kernel's lanes.
#[target_feature(enable = "avx2")]
fn lanes(acc: &Acc) -> Lanes {
    let [w, x, y, t, s, c, xx, yy, tt, xy, xt, yt] = acc.0.map(|v| to_group(v));
    Lanes {
        w,
        x,
        y,
        t,
        s,
        c,
        xx,
        yy,
        tt,
        xy,
        xt,
        yt,
    }
}

/// [`super::chunk::wrap_small`]: `a − 2π` where a > π, `a + 2π` where a ≤ −π.
#[target_feature(enable = "avx2")]
#[inline]
fn wrap_small<const N: usize>(a: V<N>) -> V<N> {
    let over = gt(a, splat(PI));
    let under = le(a, splat(-PI));
    let r = blend(a, add(a, splat(TAU)), under);
    blend(r, sub(a, splat(TAU)), over)
}

/// One level of the nested series of [`super::chunk::arc_small`]: 1 − (a²·k)·inner.
#[target_feature(enable = "avx2")]
#[inline]
fn one_minus<const N: usize>(a2: V<N>, k: f64, inner: V<N>) -> V<N> {
    sub(splat(1.0), mul(mul(a2, splat(k)), inner))
}

/// [`super::chunk::arc_small`]: (x, y, θ, sin θ, cos θ) after the step.
#[target_feature(enable = "avx2")]
#[inline]
fn arc_small<const N: usize>(p: [V<N>; 5], ds: V<N>, a: V<N>) -> [V<N>; 5] {
    let [x, y, th, s, c] = p;
    let a2 = mul(a, a);
    let inner = sub(splat(1.0), mul(a2, splat(poly::I156)));
    let inner = one_minus(a2, poly::I110, inner);
    let inner = one_minus(a2, poly::I72, inner);
    let inner = one_minus(a2, poly::I42, inner);
    let inner = one_minus(a2, poly::I20, inner);
    let sinc = one_minus(a2, poly::I6, inner);
    let inner = sub(splat(1.0), mul(a2, splat(poly::I132)));
    let inner = one_minus(a2, poly::I90, inner);
    let inner = one_minus(a2, poly::I56, inner);
    let inner = one_minus(a2, poly::I30, inner);
    let inner = one_minus(a2, poly::I12, inner);
    let cosc = mul(mul(splat(0.5), a), inner);
    let sin_a = mul(a, sinc);
    let cos_a = sub(splat(1.0), mul(a, cosc));
    let x1 = add(x, mul(ds, sub(mul(c, sinc), mul(s, cosc))));
    let y1 = add(y, mul(ds, add(mul(s, sinc), mul(c, cosc))));
    let s1 = add(mul(s, cos_a), mul(c, sin_a));
    let c1 = sub(mul(c, cos_a), mul(s, sin_a));
    [x1, y1, wrap_small(add(th, a)), s1, c1]
}

/// [`super::chunk`]'s `log_weight`: (aᵢ, squared distance to z).
#[target_feature(enable = "avx2")]
#[inline]
fn log_weight<const N: usize>(
    x: V<N>,
    y: V<N>,
    th: V<N>,
    la: V<N>,
    lik: &Likelihood,
    log_norm: f64,
) -> (V<N>, V<N>) {
    let q = lik.q;
    let dx = sub(splat(lik.z.x), x);
    let dy = sub(splat(lik.z.y), y);
    let dt = wrap_small(sub(splat(lik.z.theta), th));
    let sq = |k: f64, u: V<N>, v: V<N>| mul(mul(splat(k), u), v);
    let diag = add(add(sq(q[0], dx, dx), sq(q[3], dy, dy)), sq(q[5], dt, dt));
    let off = add(add(sq(q[1], dx, dy), sq(q[2], dx, dt)), sq(q[4], dy, dt));
    let d2 = add(diag, mul(splat(2.0), off));
    let a = sub(sub(la, splat(log_norm)), mul(splat(0.5), d2));
    let nan = V(std::array::from_fn(|j| {
        _mm256_cmp_pd::<_CMP_UNORD_Q>(a.0[j], a.0[j])
    }));
    let a = blend(a, splat(f64::NEG_INFINITY), nan);
    (a, add(mul(dx, dx), mul(dy, dy)))
}

/// [`super::normal::exp_nonpos`].
#[target_feature(enable = "avx2")]
#[inline]
fn exp_nonpos<const N: usize>(x: V<N>) -> V<N> {
    use super::normal::exp_consts as k;
    let in_range = gt(x, splat(-708.0));
    let xc = blend(splat(-708.0), x, in_range);
    let t = add(mul(xc, splat(k::LOG2E)), splat(k::MAGIC));
    let kf = sub(t, splat(k::MAGIC));
    let r = sub(
        sub(xc, mul(kf, splat(k::LN2_HI))),
        mul(kf, splat(k::LN2_LO)),
    );
    let mut p = splat(k::TAYLOR[0]);
    for &c in &k::TAYLOR[1..] {
        p = add(mul(p, r), splat(c));
    }
    let scale = V(std::array::from_fn(|j| {
        let bits = _mm256_add_epi64(_mm256_castpd_si256(t.0[j]), _mm256_set1_epi64x(1023));
        _mm256_castsi256_pd(_mm256_slli_epi64::<52>(bits))
    }));
    each!(_mm256_and_pd((mul(p, scale)), in_range))
}

/// Constants of pass 1.
struct Consts {
    u0: f64,
    u1: f64,
    sigma: f64,
    half_r_dt: f64,
    rot_dt: f64,
    k: f64,
    r: Pose,
    log_norm: f64,
}

/// Pass 1 on the `N / 2` groups from particle `i`.
///
/// # Safety
/// `i + 4N ≤` the length of `nl`, `nr` and every column of `ch`.
#[target_feature(enable = "avx2")]
#[inline]
#[allow(clippy::too_many_arguments)]
unsafe fn propagate_at<const N: usize>(
    ch: &mut Chunk,
    nl: &[f64],
    nr: &[f64],
    c: &Consts,
    lik: Option<&Likelihood>,
    i: usize,
    acc: &mut Acc,
    extremes: &mut [V8; 2],
) {
    // SAFETY (every `load_at`/`store_at` below): in bounds by the contract.
    unsafe {
        let wl = add(splat(c.u0), mul(splat(c.sigma), load_at::<N>(nl, i)));
        let wr = add(splat(c.u1), mul(splat(c.sigma), load_at(nr, i)));
        let ds = mul(splat(c.half_r_dt), add(wl, wr));
        let a = mul(splat(c.rot_dt), sub(wr, wl));
        let p = [
            load_at(&ch.x, i),
            load_at(&ch.y, i),
            load_at(&ch.th, i),
            load_at(&ch.s, i),
            load_at(&ch.c, i),
        ];
        let mut o = arc_small(p, ds, a);
        let abs_a: V<N> = each!(_mm256_andnot_pd((splat::<N>(-0.0)), a));
        let big = gt(abs_a, splat(TAYLOR_MAX));
        let any_big = big.0.iter().fold(0, |m, &b| m | _mm256_movemask_pd(b));
        if any_big != 0 {
            o = exact_where_big(p, o, ds, a);
        }
        store_at(&mut ch.x, i, o[0]);
        store_at(&mut ch.y, i, o[1]);
        store_at(&mut ch.th, i, o[2]);
        store_at(&mut ch.s, i, o[3]);
        store_at(&mut ch.c, i, o[4]);
        let w = mul(load_at(&ch.e, i), splat(c.k));
        let dx = sub(o[0], splat(c.r.x));
        let dy = sub(o[1], splat(c.r.y));
        let dt = wrap_small(sub(o[2], splat(c.r.theta)));
        accumulate(acc, w, dx, dy, dt, o[3], o[4]);
        if let Some(lik) = lik {
            let (v, d2) = log_weight(o[0], o[1], o[2], load_at(&ch.la, i), lik, c.log_norm);
            store_at(&mut ch.la, i, v);
            let [max_a, min_d2] = extremes;
            for k in 0..N / 2 {
                *max_a = max(group(v, k), *max_a);
                *min_d2 = min(group(d2, k), *min_d2);
            }
        }
    }
}

/// Pass 1 of the block kernel over its first `full` particles (a multiple of
/// [`LANES`]): propagate (Eq. 1), the prediction moments, and the log weights.
/// Two groups at a time, so their dependency chains overlap.
#[target_feature(enable = "avx2")]
pub(crate) fn propagate_groups(ch: &mut Chunk, inputs: &StepInputs, full: usize) -> Propagated {
    let StepInputs {
        nl,
        nr,
        m,
        lik,
        r,
        log_norm,
    } = *inputs;
    let c = Consts {
        u0: m.u[0],
        u1: m.u[1],
        sigma: m.sigma,
        half_r_dt: m.half_r_dt,
        rot_dt: m.rot_dt,
        k: ch.k,
        r,
        log_norm,
    };
    let mut acc = Acc([splat(0.0); 12]);
    let mut extremes = [splat(f64::NEG_INFINITY), splat(f64::INFINITY)];
    check_columns(ch, &[nl, nr], full);
    let pairs = full - full % (2 * LANES);
    for i in (0..pairs).step_by(2 * LANES) {
        // SAFETY: i + 16 ≤ full ≤ every length (`check_columns`).
        unsafe { propagate_at::<4>(ch, nl, nr, &c, lik, i, &mut acc, &mut extremes) };
    }
    if pairs < full {
        // SAFETY: pairs + 8 = full ≤ every length.
        unsafe { propagate_at::<2>(ch, nl, nr, &c, lik, pairs, &mut acc, &mut extremes) };
    }
    Propagated {
        prior: lanes(&acc),
        max_a: to_group(extremes[0]),
        min_d2: to_group(extremes[1]),
    }
}

/// The lanes of `o` whose |a| is beyond the series, redone with the exact arc (rare).
#[cold]
#[target_feature(enable = "avx2")]
fn exact_where_big<const N: usize>(p: [V<N>; 5], o: [V<N>; 5], ds: V<N>, a: V<N>) -> [V<N>; 5] {
    let mut o = o;
    for k in 0..N / 2 {
        let lanes_of = |v: V<N>| to_group(group(v, k));
        let (p, mut q) = (p.map(lanes_of), o.map(lanes_of));
        let (ds, a) = (lanes_of(ds), lanes_of(a));
        for l in 0..LANES {
            if a[l].abs() > TAYLOR_MAX {
                let e = arc(p[0][l], p[1][l], p[2][l], p[3][l], p[4][l], ds[l], a[l]);
                (q[0][l], q[1][l], q[2][l], q[3][l], q[4][l]) = e;
            }
        }
        for (v, g) in o.iter_mut().zip(q) {
            let g = from_group(&g);
            v.0[2 * k] = g.0[0];
            v.0[2 * k + 1] = g.0[1];
        }
    }
    o
}

/// Pass 2 on the `N / 2` groups from particle `i`.
///
/// # Safety
/// `i + 4N ≤` the length of every column of `ch`.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn weight_at<const N: usize>(
    ch: &mut Chunk,
    max_a: f64,
    r: Pose,
    i: usize,
    acc: &mut Acc,
    sums: &mut [V8; 2],
) {
    // SAFETY (every `load_at`/`store_at` below): in bounds by the contract.
    unsafe {
        let e = exp_nonpos(sub(load_at::<N>(&ch.la, i), splat(max_a)));
        let e2 = mul(e, e);
        let [se, se2] = sums;
        for k in 0..N / 2 {
            *se = add(*se, group(e, k));
            *se2 = add(*se2, group(e2, k));
        }
        store_at(&mut ch.e, i, e);
        let dx = sub(load_at(&ch.x, i), splat(r.x));
        let dy = sub(load_at(&ch.y, i), splat(r.y));
        let dt = wrap_small(sub(load_at(&ch.th, i), splat(r.theta)));
        let (s, c) = (load_at(&ch.s, i), load_at(&ch.c, i));
        accumulate(acc, e, dx, dy, dt, s, c);
    }
}

/// Pass 2 over the first `full` particles: eᵢ = exp(aᵢ − max) and the posterior
/// moments, two groups at a time.
#[target_feature(enable = "avx2")]
pub(crate) fn weight_groups(ch: &mut Chunk, max_a: f64, r: Pose, full: usize) -> Weighted {
    let mut acc = Acc([splat(0.0); 12]);
    let mut sums = [splat(0.0); 2];
    check_columns(ch, &[], full);
    let pairs = full - full % (2 * LANES);
    for i in (0..pairs).step_by(2 * LANES) {
        // SAFETY: i + 16 ≤ full ≤ every length (`check_columns`).
        unsafe { weight_at::<4>(ch, max_a, r, i, &mut acc, &mut sums) };
    }
    if pairs < full {
        // SAFETY: pairs + 8 = full ≤ every length.
        unsafe { weight_at::<2>(ch, max_a, r, pairs, &mut acc, &mut sums) };
    }
    Weighted {
        post: lanes(&acc),
        sum_e: to_group(sums[0]),
        sum_e2: to_group(sums[1]),
    }
}
