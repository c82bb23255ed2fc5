//! Equiangular distance sampling toward a point.
//!
//! Kulla and Fajardo 2012, "Importance Sampling Techniques for Path Tracing
//! in Participating Media" (Computer Graphics Forum 31(4), EGSR), section 4.
//! Light arriving at a point `x(t) = o + t d` of a ray from a point `y` (a
//! point light, or a point sampled on an area light) falls off as
//! `1 / |x(t) - y|^2 = 1 / (h^2 + (t - delta)^2)`, where `delta = (y - o) . d`
//! is the foot of the perpendicular from `y` and `h` the distance of `y` from
//! the ray's line. Sampling `t` with a density proportional to that factor
//! over `[t0, t1]` is uniform in the angle `theta = atan((t - delta) / h)`
//! under which the ray is seen from `y`:
//!
//! - `pdf(t) = h / ((theta_b - theta_a) (h^2 + (t - delta)^2))`,
//! - `t = delta + h tan(theta_a + u (theta_b - theta_a))`,
//! - `cdf(t) = (atan((t - delta) / h) - theta_a) / (theta_b - theta_a)`,
//!
//! with `theta_a,b = atan((t0,1 - delta) / h)`. The integrand's `1 / r^2`
//! cancels against the pdf, leaving `(theta_b - theta_a) / h` times bounded
//! factors: this is what removes the singularity near the light that
//! transmittance-proportional sampling leaves in the estimate.
//!
//! Numerics (all in `f64`): `h` is the length of the rejection of `y - o`
//! from `d` (not `sqrt(|y - o|^2 - delta^2)`, which cancels near the line);
//! the angle span is `atan2(h (b - a), h^2 + a b)` with `a, b = t0,1 - delta`
//! (the difference of two arctangents without subtracting two angles near
//! `+-pi/2`, which loses all digits for a short segment far from the light),
//! `atan2(h, a)` for an infinite segment; the CDF likewise. `h = 0` (the
//! point on the ray's line) has no density: [`Equiangular::new`] returns
//! `None`, and the integrator falls back to its other strategy.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use crate::math::{Ray, Vec3};

/// The equiangular density of one ray segment toward one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Equiangular {
    t0: f64,
    t1: f64,
    delta: f64,
    h: f64,
    theta_a: f64,
    span: f64,
}

impl Equiangular {
    /// The density over `[t0, t1]` (`t1` may be infinite, `t1 > t0 >= 0`
    /// not required to be positive) of the unit-direction `ray` toward the
    /// point `y`; `None` when `y` lies on the ray's line or the segment is
    /// empty.
    pub fn new(ray: &Ray, y: Vec3, t0: f32, t1: f32) -> Option<Self> {
        if !(t1 > t0) || !t0.is_finite() {
            return None;
        }
        let o = ray.o.as_dvec3();
        let d = ray.d.as_dvec3();
        let v = y.as_dvec3() - o;
        let delta = v.dot(d);
        let h = (v - d * delta).length();
        if !(h > 0.0 && h.is_finite()) {
            return None;
        }
        let (t0, t1) = (t0 as f64, t1 as f64);
        let a = t0 - delta;
        let span = if t1.is_finite() {
            let b = t1 - delta;
            (h * (b - a)).atan2(h * h + a * b)
        } else {
            h.atan2(a)
        };
        if !(span > 0.0) {
            return None;
        }
        Some(Self {
            t0,
            t1,
            delta,
            h,
            theta_a: a.atan2(h),
            span,
        })
    }

    /// The segment's start.
    pub fn t0(&self) -> f32 {
        self.t0 as f32
    }

    /// The distance for a uniform `u` in [0, 1), clamped into `[t0, t1)`.
    pub fn sample(&self, u: f32) -> f32 {
        let theta = self.theta_a + u as f64 * self.span;
        let t = (self.delta + self.h * theta.tan()).clamp(self.t0, self.t1);
        let t = t as f32;
        // Keep the sample inside the half-open segment after rounding.
        if t as f64 >= self.t1 {
            let b = self.t1 as f32;
            if b > 0.0 {
                f32::from_bits(b.to_bits() - 1).max(self.t0 as f32)
            } else {
                self.t0 as f32
            }
        } else {
            t
        }
    }

    /// The density at `t` (1/scene-units); 0 outside `[t0, t1]`.
    pub fn pdf(&self, t: f32) -> f32 {
        let t = t as f64;
        if !(t >= self.t0 && t <= self.t1) {
            return 0.0;
        }
        let s = t - self.delta;
        (self.h / (self.span * (self.h * self.h + s * s))) as f32
    }

    /// The probability of `[t0, t]`.
    pub fn cdf(&self, t: f64) -> f64 {
        if !(t > self.t0) {
            return 0.0;
        }
        if t >= self.t1 {
            return 1.0;
        }
        let a = self.t0 - self.delta;
        let s = t - self.delta;
        let angle = (self.h * (t - self.t0)).atan2(self.h * self.h + a * s);
        (angle / self.span).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eq(y: Vec3, t0: f32, t1: f32) -> Equiangular {
        Equiangular::new(&Ray::new(Vec3::ZERO, Vec3::X), y, t0, t1).unwrap()
    }

    #[test]
    fn the_pdf_integrates_to_one_and_matches_the_cdf() {
        for (y, t0, t1) in [
            (Vec3::new(1.0, 0.3, 0.0), 0.0, 3.0),
            (Vec3::new(-2.0, 0.01, 0.5), 0.5, 1.5),
            (Vec3::new(40.0, 1e-3, 0.0), 0.0, 0.25),
            (Vec3::new(0.5, 0.2, 0.0), 0.0, f32::INFINITY),
        ] {
            let e = eq(y, t0, t1);
            // Integrate the pdf over [t0, min(t1, t0 + 200)] by the midpoint rule.
            let end = (t1 as f64).min(t0 as f64 + 200.0);
            let n = 200_000;
            let dt = (end - t0 as f64) / n as f64;
            let sum: f64 = (0..n)
                .map(|i| e.pdf((t0 as f64 + (i as f64 + 0.5) * dt) as f32) as f64 * dt)
                .sum();
            let want = e.cdf(end);
            assert!((sum - want).abs() < 2e-4, "{y} {t0} {t1}: {sum} vs {want}");
            assert_eq!(e.cdf(t0 as f64), 0.0);
            if t1.is_finite() {
                assert!((e.cdf(t1 as f64) - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn samples_invert_the_cdf_and_stay_inside() {
        let e = eq(Vec3::new(1.0, 0.05, 0.0), 0.0, 2.0);
        for i in 0..1000 {
            let u = i as f32 / 1000.0;
            let t = e.sample(u);
            assert!((0.0..2.0).contains(&t), "{t}");
            assert!((e.cdf(t as f64) - u as f64).abs() < 1e-5, "{u} {t}");
        }
        // u just below 1 on an infinite segment stays finite.
        let inf = eq(Vec3::new(1.0, 0.05, 0.0), 0.0, f32::INFINITY);
        assert!(inf.sample(1.0 - f32::EPSILON).is_finite());
    }

    #[test]
    fn a_point_on_the_line_or_an_empty_segment_has_no_density() {
        let r = Ray::new(Vec3::ZERO, Vec3::X);
        assert!(Equiangular::new(&r, Vec3::new(2.0, 0.0, 0.0), 0.0, 1.0).is_none());
        assert!(Equiangular::new(&r, Vec3::new(2.0, 1.0, 0.0), 1.0, 1.0).is_none());
    }

    /// A short segment far from the light: the span is computed without
    /// subtracting two angles near -pi/2.
    #[test]
    fn the_span_keeps_its_digits_far_from_the_light() {
        let e = eq(Vec3::new(1e4, 1.0, 0.0), 0.0, 1e-2);
        // pdf nearly uniform: 1 / length.
        let p = e.pdf(5e-3) as f64;
        assert!((p * 1e-2 - 1.0).abs() < 1e-4, "{p}");
    }
}
