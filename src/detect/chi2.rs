//! The χ² distribution: survival function and upper-tail quantile, used to set
//! NIS bounds from a false-alarm probability.
//!
//! P(X > x) for X ~ χ²(k) is the regularised upper incomplete gamma function
//! Q(k/2, x/2), computed by its power series (x < a + 1) or Lentz's continued
//! fraction (otherwise, accurate deep into the tail), with ln Γ from a Lanczos
//! approximation (Numerical Recipes §6.1–6.2). The quantile solves
//! ln Q(k/2, x/2) = ln α by bisection on a bracket grown from the
//! Wilson–Hilferty approximation — slow-ish (≈100 Q evaluations) but simple and
//! robust; it is called once per detector.

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error ~1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// ln of the regularised lower (`upper = false`) or upper incomplete gamma
/// function, P(a, x) or Q(a, x), for a > 0, x ≥ 0.
fn ln_gamma_reg(a: f64, x: f64, upper: bool) -> f64 {
    if x <= 0.0 {
        return if upper { 0.0 } else { f64::NEG_INFINITY };
    }
    let ln_pre = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        // Series: P = e^{−x} x^a / Γ(a+1) · Σ xⁿ / ((a+1)…(a+n)).
        let mut ap = a;
        let mut del = 1.0 / a;
        let mut sum = del;
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        let ln_p = ln_pre + sum.ln();
        if upper { (-ln_p.exp()).ln_1p() } else { ln_p }
    } else {
        // Continued fraction for Q (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        let ln_q = ln_pre + h.ln();
        if upper { ln_q } else { (-ln_q.exp()).ln_1p() }
    }
}

/// P(X ≤ x) for X ~ χ²(k).
pub fn chi2_cdf(k: f64, x: f64) -> f64 {
    ln_gamma_reg(0.5 * k, 0.5 * x.max(0.0), false).exp()
}

/// P(X > x) for X ~ χ²(k) (accurate for tiny tails).
pub fn chi2_sf(k: f64, x: f64) -> f64 {
    ln_gamma_reg(0.5 * k, 0.5 * x.max(0.0), true).exp()
}

/// The x with P(X > x) = `alpha` for X ~ χ²(k): the bound a χ²(k) statistic
/// exceeds with probability `alpha`. Requires k > 0 and 0 < alpha < 1.
pub fn chi2_upper_quantile(k: f64, alpha: f64) -> f64 {
    assert!(
        k > 0.0 && alpha > 0.0 && alpha < 1.0,
        "chi2_upper_quantile({k}, {alpha})"
    );
    let target = alpha.ln();
    let f = |x: f64| ln_gamma_reg(0.5 * k, 0.5 * x, true) - target; // decreasing in x
    // Wilson–Hilferty start: (X/k)^{1/3} ≈ N(1 − 2/(9k), 2/(9k)).
    let z = normal_upper_quantile(alpha);
    let h = 2.0 / (9.0 * k);
    let wh = k * (1.0 - h + z * h.sqrt()).max(0.01).powi(3);
    let (mut lo, mut hi) = (0.5 * wh, 2.0 * wh + 1.0);
    while f(lo) < 0.0 {
        lo *= 0.5;
        if lo < 1e-300 {
            return 0.0;
        }
    }
    while f(hi) > 0.0 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Upper standard-normal quantile (Acklam's rational approximation, ~1e-9),
/// only used as a starting point.
fn normal_upper_quantile(alpha: f64) -> f64 {
    let p = 1.0 - alpha;
    let a = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    let b = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    let c = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    let d = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        let q = (-2.0 * q.ln()).sqrt();
        (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    };
    if alpha < 0.02425 {
        -tail(alpha)
    } else if alpha > 1.0 - 0.02425 {
        tail(p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_known_values() {
        assert!((ln_gamma(1.0)).abs() < 1e-14);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
        assert!((ln_gamma(10.0) - 362_880f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(1.5) - (0.5 * std::f64::consts::PI.sqrt()).ln()).abs() < 1e-14);
    }

    #[test]
    fn closed_forms_for_even_dof() {
        // χ²(2): Q = e^{−x/2};  χ²(4): Q = e^{−x/2}(1 + x/2).
        for x in [0.01, 0.5, 2.0, 7.0, 30.0, 200.0, 1400.0] {
            let q2 = (-x / 2.0f64).exp();
            assert!((chi2_sf(2.0, x) / q2 - 1.0).abs() < 1e-12, "x={x}");
            let q4 = (-x / 2.0f64).exp() * (1.0 + x / 2.0);
            assert!((chi2_sf(4.0, x) / q4 - 1.0).abs() < 1e-12, "x={x}");
            assert!((chi2_cdf(2.0, x) + chi2_sf(2.0, x) - 1.0).abs() < 1e-14);
        }
        // χ²(1): Q = erfc(√(x/2)); at x = 3.841458820694124, Q = 0.05.
        assert!((chi2_sf(1.0, 3.841_458_820_694_124) - 0.05).abs() < 1e-13);
    }

    #[test]
    #[allow(clippy::excessive_precision)]
    fn quantiles_match_reference_tables() {
        // Reference values from mpmath (30 digits).
        let cases = [
            (1.0, 0.05, 3.841_458_820_694_124),
            (3.0, 0.05, 7.814_727_903_251_178),
            (3.0, 1e-3, 16.266_236_196_238_129),
            (3.0, 1e-6, 30.664_849_706_154_268),
            (6.0, 1e-6, 38.258_336_377_145_848),
            (9.0, 1e-6, 44.810_937_870_620_259),
            (15.0, 1e-6, 56.493_442_499_699_596),
            (30.0, 0.05, 43.772_971_825_742_184),
            (1.0, 1e-6, 23.928_126_976_879_469),
            (3.0, 0.5, 2.365_973_884_375_338),
            (3.0, 0.99, 0.114_831_801_899_117_1),
            (100.0, 0.01, 135.806_723_171_026_77),
        ];
        for (k, a, want) in cases {
            let got = chi2_upper_quantile(k, a);
            assert!(
                (got / want - 1.0).abs() < 1e-11,
                "χ²({k}) upper {a}: {got} vs {want}"
            );
        }
        // χ²(2) exactly: x = −2 ln α.
        for a in [0.3, 1e-6, 1e-12, 1e-100] {
            let got = chi2_upper_quantile(2.0, a);
            assert!((got / (-2.0 * f64::ln(a)) - 1.0).abs() < 1e-11);
        }
    }
}
