//! Small dense 3×3 helpers for covariances (symmetric, positive semi-definite).

/// A 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// Diagonal matrix of squared standard deviations.
pub fn diag_sq(s: [f64; 3]) -> Mat3 {
    [
        [s[0] * s[0], 0.0, 0.0],
        [0.0, s[1] * s[1], 0.0],
        [0.0, 0.0, s[2] * s[2]],
    ]
}

/// Element-wise sum.
pub fn add(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][j] + b[i][j];
        }
    }
    r
}

/// (A + Aᵀ)/2.
pub fn symmetrize(a: &Mat3) -> Mat3 {
    let mut r = *a;
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = 0.5 * (a[i][j] + a[j][i]);
        }
    }
    r
}

/// Determinant.
pub fn det(a: &Mat3) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

/// Inverse of a symmetric positive-definite matrix; `None` when it is not
/// (non-finite entries, or a non-positive leading minor).
pub fn inverse_spd(a: &Mat3) -> Option<Mat3> {
    let m1 = a[0][0];
    let m2 = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let d = det(a);
    if !(m1 > 0.0 && m2 > 0.0 && d > 0.0 && d.is_finite()) {
        return None;
    }
    let inv_d = 1.0 / d;
    let mut r = [[0.0; 3]; 3];
    r[0][0] = (a[1][1] * a[2][2] - a[1][2] * a[2][1]) * inv_d;
    r[0][1] = (a[0][2] * a[2][1] - a[0][1] * a[2][2]) * inv_d;
    r[0][2] = (a[0][1] * a[1][2] - a[0][2] * a[1][1]) * inv_d;
    r[1][0] = (a[1][2] * a[2][0] - a[1][0] * a[2][2]) * inv_d;
    r[1][1] = (a[0][0] * a[2][2] - a[0][2] * a[2][0]) * inv_d;
    r[1][2] = (a[0][2] * a[1][0] - a[0][0] * a[1][2]) * inv_d;
    r[2][0] = (a[1][0] * a[2][1] - a[1][1] * a[2][0]) * inv_d;
    r[2][1] = (a[0][1] * a[2][0] - a[0][0] * a[2][1]) * inv_d;
    r[2][2] = (a[0][0] * a[1][1] - a[0][1] * a[1][0]) * inv_d;
    if r.iter().flatten().all(|v| v.is_finite()) {
        Some(symmetrize(&r))
    } else {
        None
    }
}

/// Lower-triangular Cholesky factor L (A = L Lᵀ) of a symmetric positive-definite
/// matrix; `None` when it is not.
#[allow(clippy::needless_range_loop)]
pub fn cholesky(a: &Mat3) -> Option<Mat3> {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// Quadratic form vᵀ A v.
pub fn quad(a: &Mat3, v: &[f64; 3]) -> f64 {
    let mut s = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            s += v[i] * a[i][j] * v[j];
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn inverse_round_trips() {
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let inv = inverse_spd(&a).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..3).map(|k| a[i][k] * inv[k][j]).sum();
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        assert!(inverse_spd(&[[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_none());
        assert!(inverse_spd(&[[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_none());
        let l = cholesky(&a).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..3).map(|k| l[i][k] * l[j][k]).sum();
                assert!((v - a[i][j]).abs() < 1e-12);
            }
        }
        assert!(cholesky(&[[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_none());
    }
}
