//! Fast standard normals for the particle noise: a 256-layer ziggurat
//! (Marsaglia & Tsang 2000) that takes **two** normals from each 64-bit draw of
//! the block's value-stable stream (Xoshiro256++), and a value-stable `exp` for
//! the weights.
//!
//! Each 32-bit half gives 8 bits of layer, a sign and a 23-bit magnitude, so a
//! sample is quantised to 2⁻²³ of its layer's width (≈ 5·10⁻⁷ σ at most) — far
//! below anything a particle filter can resolve — and the wheel noise of a
//! particle costs one draw instead of two. The ≈ 0.7 % of candidates that fall
//! outside their layer's rectangle take the exact wedge or tail test with
//! further draws from the same stream (so the result is exactly the ziggurat's
//! N(0, 1), up to that quantisation). The tables are built once with `libm`, so
//! they are identical on every platform.
//!
//! [`exp_nonpos`] is a Cody–Waite reduction plus a degree-13 Taylor polynomial
//! (|error| < 2 ulp on [−708, 0]) written with plain IEEE arithmetic: the
//! loop has no table look-ups, and unlike the platform's `exp` its values are the
//! same on every machine.

use crate::rng::Stream;
use rand::Rng;
use std::sync::OnceLock;

/// Start of the tail (x₁ of the 256-layer normal ziggurat).
const R: f64 = 3.654_152_885_361_009;

struct Tables {
    /// Layer right edges x₀ (pseudo-width of the base strip) > x₁ = R > … > x₂₅₆ = 0.
    x: [f64; 257],
    /// f(xᵢ) = exp(−xᵢ²/2).
    f: [f64; 257],
}

fn tables() -> &'static Tables {
    static T: OnceLock<Tables> = OnceLock::new();
    T.get_or_init(|| {
        let pdf = |x: f64| libm::exp(-0.5 * x * x);
        // Area of each layer: the rectangle under f(R) plus the tail beyond R.
        let v = R * pdf(R)
            + (0.5 * std::f64::consts::PI).sqrt() * libm::erfc(R / std::f64::consts::SQRT_2);
        let mut x = [0.0; 257];
        x[0] = v / pdf(R);
        x[1] = R;
        for i in 1..256 {
            let t = pdf(x[i]) + v / x[i];
            x[i + 1] = if t >= 1.0 {
                0.0
            } else {
                libm::sqrt(-2.0 * libm::log(t))
            };
        }
        x[256] = 0.0;
        let f = x.map(pdf);
        Tables { x, f }
    })
}

/// A uniform in (0, 1) from 53 bits of `rng`.
#[inline]
fn open01(rng: &mut Stream) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// Fills `a` and `b` with independent standard normals from `rng` (one 64-bit
/// draw per pair, plus rare extra draws).
pub(crate) fn fill_pairs(rng: &mut Stream, a: &mut [f64], b: &mut [f64]) {
    let t = tables();
    for (na, nb) in a.iter_mut().zip(b.iter_mut()) {
        let bits = rng.next_u64();
        *na = from_bits(t, bits as u32, rng);
        *nb = from_bits(t, (bits >> 32) as u32, rng);
    }
}

/// One normal from 32 random bits; the fast path is one multiply and one compare.
#[inline(always)]
fn from_bits(t: &Tables, bits: u32, rng: &mut Stream) -> f64 {
    let i = (bits & 0xff) as usize;
    // Signed 24-bit magnitude (sign included) → u ∈ (−1, 1), symmetric, never 0.
    let m = (bits as i32) >> 8;
    let u = (m as f64 + 0.5) * (1.0 / (1u32 << 23) as f64);
    let x = u * t.x[i];
    if x.abs() < t.x[i + 1] {
        x
    } else {
        slow(t, i, u, x, rng)
    }
}

/// The ziggurat's exact edge cases: the tail (layer 0) and the wedges.
#[cold]
fn slow(t: &Tables, i: usize, u: f64, x: f64, rng: &mut Stream) -> f64 {
    if i == 0 {
        // Marsaglia's tail method beyond R.
        loop {
            let xt = libm::log(open01(rng)) / R;
            let y = libm::log(open01(rng));
            if -2.0 * y >= xt * xt {
                return if u < 0.0 { xt - R } else { R - xt };
            }
        }
    }
    if t.f[i + 1] + (t.f[i] - t.f[i + 1]) * open01(rng) < exp_nonpos(-0.5 * x * x) {
        return x;
    }
    // Rejected: a fresh sample (the ziggurat restarts with new bits).
    let bits = rng.next_u64();
    from_bits(t, bits as u32, rng)
}

/// The constants of [`exp_nonpos`] (shared with its vector versions).
pub(crate) mod exp_consts {
    pub const LOG2E: f64 = std::f64::consts::LOG2_E;
    /// ln 2 split so k·LN2_HI is exact for |k| < 2¹¹ (fdlibm).
    pub const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    pub const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    /// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
    pub const MAGIC: f64 = 6_755_399_441_055_744.0;
    /// Taylor coefficients 1/13!, 1/12!, …, 1/1!, 1/0! (Horner order) on
    /// |r| ≤ ln2/2 (remainder < 5e-18).
    pub const TAYLOR: [f64; 14] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
}

/// e^x for x ≤ 0 (0 below −708, including −∞); value-stable across platforms.
#[inline(always)]
pub(crate) fn exp_nonpos(x: f64) -> f64 {
    use exp_consts::*;
    let xc = if x > -708.0 { x } else { -708.0 };
    let t = xc * LOG2E + MAGIC;
    let kf = t - MAGIC;
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    let mut p = TAYLOR[0];
    for &c in &TAYLOR[1..] {
        p = p * r + c;
    }
    // t's bits are MAGIC's + k, and MAGIC's low 12 bits are 0: so this is 2^k.
    let scale = f64::from_bits(t.to_bits().wrapping_add(1023) << 52);
    if x > -708.0 { p * scale } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn exp_matches_the_platform_to_two_ulp() {
        let mut worst: f64 = 0.0;
        let mut x: f64 = -707.9;
        while x <= 0.0 {
            let want = x.exp();
            let got = exp_nonpos(x);
            worst = worst.max(((got - want) / want).abs());
            x += 0.001_37;
        }
        assert!(worst < 4.5e-16, "relative error {worst}");
        assert_eq!(exp_nonpos(0.0), 1.0);
        assert_eq!(exp_nonpos(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp_nonpos(-1e300), 0.0);
    }

    #[test]
    fn tables_close_the_ziggurat() {
        let t = tables();
        // Strictly decreasing to 0, and x₂₅₅ small (the layers cover the peak).
        assert!(t.x.windows(2).all(|w| w[0] > w[1]), "{:?}", &t.x[250..]);
        assert!(t.x[255] > 0.0 && t.x[255] < 0.3, "{}", t.x[255]);
        assert!((t.x[0] - 3.910_757_959_537_09).abs() < 1e-9);
    }

    /// Moments, tail mass and the CDF at a few points of 2·10⁶ samples.
    #[test]
    fn samples_are_standard_normal() {
        let mut rng = Stream::seed_from_u64(5);
        let n = 1_000_000;
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        fill_pairs(&mut rng, &mut a, &mut b);
        let all: Vec<f64> = a.iter().chain(&b).copied().collect();
        let m = all.len() as f64;
        let mean = all.iter().sum::<f64>() / m;
        let var = all.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / m;
        let kurt = all.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / m / (var * var);
        assert!(mean.abs() < 3e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 4e-3, "var {var}");
        assert!((kurt - 3.0).abs() < 0.03, "kurtosis {kurt}");
        // Φ at −3, −1, 0, 0.5, 2 and 3.7 (in the tail beyond R).
        for (z, phi) in [
            (-3.0, 0.001_349_898),
            (-1.0, 0.158_655_254),
            (0.0, 0.5),
            (0.5, 0.691_462_461),
            (2.0, 0.977_249_868),
            (3.7, 0.999_892_200),
        ] {
            let p = all.iter().filter(|&&v| v < z).count() as f64 / m;
            let se = (phi * (1.0 - phi) / m).sqrt();
            assert!((p - phi).abs() < 5.0 * se + 1e-6, "Φ({z}): {p} vs {phi}");
        }
        // a and b are uncorrelated.
        let r = a.iter().zip(&b).map(|(x, y)| x * y).sum::<f64>() / n as f64;
        assert!(r.abs() < 5e-3, "correlation {r}");
    }
}
