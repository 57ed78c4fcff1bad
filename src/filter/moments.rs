//! Weighted first and second moments of a particle cloud, accumulated in one
//! pass and merged in a fixed order (so results do not depend on threading).
//!
//! Positions and headings are accumulated relative to a reference pose (the
//! previous estimate moved by Eq. 1), which keeps the second moments free of
//! cancellation. The heading mean is the *circular* mean
//! atan2(Σ wᵢ sin θᵢ, Σ wᵢ cos θᵢ); the heading variance uses the wrapped
//! offsets wrap(θᵢ − θ_ref), re-centred on the circular mean — exact as long as
//! the cloud spans well under ±π around the reference, which holds for any
//! cloud a tracking filter produces (a cloud spread over the whole circle has
//! no meaningful covariance anyway).

use super::linalg::Mat3;
use crate::model::{Pose, wrap_angle};

/// Running weighted sums. `w*` are Σ wᵢ·(…), offsets relative to a reference pose.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Moments {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub t: f64,
    pub s: f64,
    pub c: f64,
    pub xx: f64,
    pub yy: f64,
    pub tt: f64,
    pub xy: f64,
    pub xt: f64,
    pub yt: f64,
}

impl Moments {
    /// Add one particle: weight `w`, offsets (dx, dy, dθ) from the reference,
    /// and sin θ, cos θ.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn add(&mut self, w: f64, dx: f64, dy: f64, dt: f64, s: f64, c: f64) {
        let wx = w * dx;
        let wy = w * dy;
        let wt = w * dt;
        self.w += w;
        self.x += wx;
        self.y += wy;
        self.t += wt;
        self.s += w * s;
        self.c += w * c;
        self.xx += wx * dx;
        self.yy += wy * dy;
        self.tt += wt * dt;
        self.xy += wx * dy;
        self.xt += wx * dt;
        self.yt += wy * dt;
    }

    /// `self += k · o`.
    pub fn merge_scaled(&mut self, o: &Moments, k: f64) {
        self.w += k * o.w;
        self.x += k * o.x;
        self.y += k * o.y;
        self.t += k * o.t;
        self.s += k * o.s;
        self.c += k * o.c;
        self.xx += k * o.xx;
        self.yy += k * o.yy;
        self.tt += k * o.tt;
        self.xy += k * o.xy;
        self.xt += k * o.xt;
        self.yt += k * o.yt;
    }

    /// Weighted mean (circular for θ) and covariance, given the reference the
    /// offsets were taken from. `None` when the total weight is not positive
    /// and finite.
    pub fn finish(&self, r: Pose) -> Option<(Pose, Mat3)> {
        if !(self.w > 0.0 && self.w.is_finite()) {
            return None;
        }
        let iw = 1.0 / self.w;
        let mx = self.x * iw;
        let my = self.y * iw;
        let mt_lin = self.t * iw;
        let theta = if self.s == 0.0 && self.c == 0.0 {
            wrap_angle(r.theta + mt_lin)
        } else {
            libm::atan2(self.s, self.c)
        };
        // Circular mean as an offset from the reference.
        let m = wrap_angle(theta - r.theta);
        let cxx = (self.xx * iw - mx * mx).max(0.0);
        let cyy = (self.yy * iw - my * my).max(0.0);
        // E[(dθ − m)²] = E[dθ²] − 2 m E[dθ] + m²
        let ctt = (self.tt * iw - 2.0 * m * mt_lin + m * m).max(0.0);
        let cxy = self.xy * iw - mx * my;
        let cxt = self.xt * iw - mx * mt_lin;
        let cyt = self.yt * iw - my * mt_lin;
        let mean = Pose::new(r.x + mx, r.y + my, theta);
        let cov = [[cxx, cxy, cxt], [cxy, cyy, cyt], [cxt, cyt, ctt]];
        if mean.x.is_finite() && mean.y.is_finite() && cov.iter().flatten().all(|v| v.is_finite()) {
            Some((mean, cov))
        } else {
            None
        }
    }
}

/// Lanes of [`Moments`] accumulated side by side (particle i of a group into lane
/// i mod [`LANES`]), so the per-particle sums form independent chains that fill one
/// AVX-512 register each (two AVX2 registers); [`Lanes::reduce`] adds the lanes in a
/// fixed order, so results do not depend on the hardware.
pub(crate) const LANES: usize = 8;

/// One value per lane.
pub(crate) type G = [f64; LANES];

#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Lanes {
    pub w: G,
    pub x: G,
    pub y: G,
    pub t: G,
    pub s: G,
    pub c: G,
    pub xx: G,
    pub yy: G,
    pub tt: G,
    pub xy: G,
    pub xt: G,
    pub yt: G,
}

impl Lanes {
    /// As [`Moments::add`] for a whole group: particle l of the group into lane l.
    #[inline(always)]
    pub fn add_group(&mut self, w: &G, dx: &G, dy: &G, dt: &G, s: &G, c: &G) {
        for l in 0..LANES {
            let wx = w[l] * dx[l];
            let wy = w[l] * dy[l];
            let wt = w[l] * dt[l];
            self.w[l] += w[l];
            self.x[l] += wx;
            self.y[l] += wy;
            self.t[l] += wt;
            self.s[l] += w[l] * s[l];
            self.c[l] += w[l] * c[l];
            self.xx[l] += wx * dx[l];
            self.yy[l] += wy * dy[l];
            self.tt[l] += wt * dt[l];
            self.xy[l] += wx * dy[l];
            self.xt[l] += wx * dt[l];
            self.yt[l] += wy * dt[l];
        }
    }

    /// The lanes summed in a fixed tree order.
    #[inline(always)]
    pub fn reduce(&self) -> Moments {
        Moments {
            w: reduce(&self.w),
            x: reduce(&self.x),
            y: reduce(&self.y),
            t: reduce(&self.t),
            s: reduce(&self.s),
            c: reduce(&self.c),
            xx: reduce(&self.xx),
            yy: reduce(&self.yy),
            tt: reduce(&self.tt),
            xy: reduce(&self.xy),
            xt: reduce(&self.xt),
            yt: reduce(&self.yt),
        }
    }
}

/// Σ of the lanes in a fixed order: ((0+1)+(2+3)) + ((4+5)+(6+7)).
#[inline(always)]
pub(crate) fn reduce(a: &G) -> f64 {
    ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
}
