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

/// Lanes of [`Moments`] accumulated side by side (particle i into lane i mod
/// [`LANES`]), so the per-particle sums form independent chains; [`Lanes::reduce`] adds the
/// lanes in a fixed order, so results do not depend on the hardware.
pub(crate) const LANES: usize = 4;

/// One value per lane.
pub(crate) type G = [f64; LANES];

#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Lanes {
    pub w: [f64; LANES],
    pub x: [f64; LANES],
    pub y: [f64; LANES],
    pub t: [f64; LANES],
    pub s: [f64; LANES],
    pub c: [f64; LANES],
    pub xx: [f64; LANES],
    pub yy: [f64; LANES],
    pub tt: [f64; LANES],
    pub xy: [f64; LANES],
    pub xt: [f64; LANES],
    pub yt: [f64; LANES],
}

impl Lanes {
    /// As [`Moments::add`], into lane `l`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn add(&mut self, l: usize, w: f64, dx: f64, dy: f64, dt: f64, s: f64, c: f64) {
        let wx = w * dx;
        let wy = w * dy;
        let wt = w * dt;
        self.w[l] += w;
        self.x[l] += wx;
        self.y[l] += wy;
        self.t[l] += wt;
        self.s[l] += w * s;
        self.c[l] += w * c;
        self.xx[l] += wx * dx;
        self.yy[l] += wy * dy;
        self.tt[l] += wt * dt;
        self.xy[l] += wx * dy;
        self.xt[l] += wx * dt;
        self.yt[l] += wy * dt;
    }

    /// As [`Self::add`] for a whole group: particle l of the group into lane l.
    #[inline(always)]
    pub fn add4(&mut self, w: G, dx: G, dy: G, dt: G, s: G, c: G) {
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

    /// The lanes summed in order 0, 1, 2, 3.
    pub fn reduce(&self) -> Moments {
        let r = |a: &[f64; LANES]| ((a[0] + a[1]) + a[2]) + a[3];
        Moments {
            w: r(&self.w),
            x: r(&self.x),
            y: r(&self.y),
            t: r(&self.t),
            s: r(&self.s),
            c: r(&self.c),
            xx: r(&self.xx),
            yy: r(&self.yy),
            tt: r(&self.tt),
            xy: r(&self.xy),
            xt: r(&self.xt),
            yt: r(&self.yt),
        }
    }
}
