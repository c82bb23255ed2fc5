//! What the public estimators ([`super::transmittance`],
//! [`super::sample_free_flight`]) do with the ray and segment they are given,
//! before any medium is looked at. Integrators always pass unit directions,
//! finite origins and `t_min < t_max`; the rules below make every other input
//! defined, without NaN and with bounded work:
//!
//! | input | result |
//! |---|---|
//! | NaN or infinite component in the origin or the direction; zero direction; NaN `t_min` or `t_max`; infinite `t_min` | *invalid*: transmittance 0, free flight `Escaped { weight: 0 }` (nothing gets through; no density lookups) |
//! | `t_min >= t_max` (an empty segment; `t_max` may be `-inf`) | transmittance 1, free flight `Escaped { weight: 1 }` |
//! | a direction whose squared length is not within 2^-20 of 1 | the segment is the points `o + t d`, `t` in `[t_min, t_max]`, whatever `|d|`: the estimators run on `d / |d|` with `t` scaled by `|d|`, and a collision's `t` is given back in the caller's parameter |
//! | `t_max = +inf` | allowed: a heterogeneous medium clips it to its finite box; a homogeneous one gives the closed form (0 unless `sigma_t = 0`) |
//!
//! Directions within 2^-20 of unit squared length are taken as unit (a
//! relative distance error below 5e-7, a few `f32` ulps, as left by
//! normalising in `f32`).

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use super::FreeFlight;
use crate::math::{Ray, Vec3};

/// Squared lengths within this of 1 are unit.
const UNIT_TOLERANCE: f32 = 1.0 / 1_048_576.0;

/// A checked query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Query {
    /// Estimate over `[t_min, t_max]` of the unit-direction `ray`; `scale` is
    /// the caller's `|d|` (world distance per unit of the caller's `t`; 1 for
    /// unit directions).
    Segment {
        /// The ray with a unit direction.
        ray: Ray,
        /// Start, world distance along `ray`.
        t_min: f32,
        /// End (may be infinite).
        t_max: f32,
        /// `|d|` of the caller's direction.
        scale: f32,
    },
    /// Nothing to estimate: transmittance 1.
    Empty,
    /// Undefined input: transmittance 0.
    Invalid,
}

impl Query {
    /// Check `ray` and `[t_min, t_max]` (see the module docs).
    #[inline]
    pub fn new(ray: &Ray, t_min: f32, t_max: f32) -> Query {
        if !(ray.o.is_finite() && ray.d.is_finite() && t_min.is_finite()) || t_max.is_nan() {
            return Query::Invalid;
        }
        let len2 = ray.d.length_squared();
        if (len2 - 1.0).abs() <= UNIT_TOLERANCE {
            return if t_min < t_max {
                Query::Segment {
                    ray: *ray,
                    t_min,
                    t_max,
                    scale: 1.0,
                }
            } else {
                Query::Empty
            };
        }
        // Rescale in f64 (|d|^2 may overflow or underflow in f32).
        let d = ray.d.as_dvec3();
        let len = d.length();
        if !(len > 0.0) {
            return Query::Invalid;
        }
        if !(t_min < t_max) {
            return Query::Empty;
        }
        let (a, b) = (t_min as f64 * len, t_max as f64 * len);
        let (a, b, scale) = (a as f32, b as f32, len as f32);
        let unit: Vec3 = (d / len).as_vec3();
        if !(a.is_finite() && scale.is_finite() && scale > 0.0 && unit.is_finite()) {
            return Query::Invalid;
        }
        if !(a < b) {
            // A segment shorter than an f32 ulp of the rescaled distances.
            return Query::Empty;
        }
        Query::Segment {
            ray: Ray::new(ray.o, unit),
            t_min: a,
            t_max: b,
            scale,
        }
    }
}

/// A free flight sampled on the unit ray of a query with `scale` = `|d|`, in
/// the caller's parameter over `[t_min, t_max]` (unchanged for unit directions).
#[inline]
pub fn to_caller(ff: FreeFlight, scale: f32, t_min: f32, t_max: f32) -> FreeFlight {
    match ff {
        FreeFlight::Collision {
            t,
            weight,
            pdf_ratio,
            sigma_a,
            sigma_s,
        } if scale != 1.0 => FreeFlight::Collision {
            t: caller_t(t, scale, t_min, t_max),
            weight,
            pdf_ratio,
            sigma_a,
            sigma_s,
        },
        ff => ff,
    }
}

/// The caller's parameter of the world distance `t` along the unit ray of a
/// query with `scale` = `|d|`, kept in `[t_min, t_max)` of the caller.
#[inline]
pub fn caller_t(t: f32, scale: f32, t_min: f32, t_max: f32) -> f32 {
    if scale == 1.0 {
        return t;
    }
    let p = (t as f64 / scale as f64) as f32;
    let below_max = if p < t_max {
        p
    } else {
        // the largest f32 below t_max (t_max > t_min is finite or +inf here)
        f32::from_bits(if t_max > 0.0 {
            t_max.to_bits() - 1
        } else if t_max == 0.0 {
            (-f32::from_bits(1)).to_bits()
        } else {
            t_max.to_bits() + 1
        })
    };
    below_max.max(t_min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(o: Vec3, d: Vec3) -> Ray {
        Ray::new(o, d)
    }

    #[test]
    fn classifies_inputs() {
        let o = Vec3::new(0.1, 0.2, 0.3);
        let nan = f32::NAN;
        let inf = f32::INFINITY;
        for (ray, a, b) in [
            (r(Vec3::new(nan, 0.0, 0.0), Vec3::X), 0.0, 1.0),
            (r(Vec3::new(inf, 0.0, 0.0), Vec3::X), 0.0, 1.0),
            (r(o, Vec3::new(nan, 0.0, 0.0)), 0.0, 1.0),
            (r(o, Vec3::new(0.0, -inf, 0.0)), 0.0, 1.0),
            (r(o, Vec3::ZERO), 0.0, 1.0),
            (r(o, Vec3::new(0.0, -0.0, 0.0)), 0.0, 1.0),
            (r(o, Vec3::X), nan, 1.0),
            (r(o, Vec3::X), 0.0, nan),
            (r(o, Vec3::X), -inf, 1.0),
            (r(o, Vec3::X), inf, inf),
        ] {
            assert_eq!(Query::new(&ray, a, b), Query::Invalid, "{ray:?} {a} {b}");
        }
        for (a, b) in [(1.0, 1.0), (2.0, 1.0), (0.0, -inf)] {
            assert_eq!(Query::new(&r(o, Vec3::X), a, b), Query::Empty);
            assert_eq!(Query::new(&r(o, Vec3::X * 3.0), a, b), Query::Empty);
        }
        assert_eq!(
            Query::new(&r(o, Vec3::Y), -1.0, inf),
            Query::Segment {
                ray: r(o, Vec3::Y),
                t_min: -1.0,
                t_max: inf,
                scale: 1.0
            }
        );
        let Query::Segment {
            ray,
            t_min,
            t_max,
            scale,
        } = Query::new(&r(o, Vec3::new(0.0, 3.0, 4.0)), 1.0, 2.0)
        else {
            panic!()
        };
        assert_eq!(
            (ray.d, t_min, t_max, scale),
            (Vec3::new(0.0, 0.6, 0.8), 5.0, 10.0, 5.0)
        );
    }

    #[test]
    fn tiny_and_huge_directions_are_rescaled() {
        for (len, a, b) in [(1e-30f32, 1e-30f32, 2e-30f32), (1e30, 1e30, 2e30)] {
            let Query::Segment {
                ray, t_min, t_max, ..
            } = Query::new(&r(Vec3::ZERO, Vec3::Z * len), 1.0, 2.0)
            else {
                panic!("{len}")
            };
            assert_eq!(ray.d, Vec3::Z);
            assert!((t_min / a - 1.0).abs() < 1e-6 && (t_max / b - 1.0).abs() < 1e-6);
        }
        // |d| 1e30 times t 1e10 overflows f32: invalid, not infinite.
        assert_eq!(
            Query::new(&r(Vec3::ZERO, Vec3::Z * 1e30), 1e10, 2e10),
            Query::Invalid
        );
    }

    #[test]
    fn caller_t_stays_in_the_segment() {
        assert_eq!(caller_t(7.5, 5.0, 1.0, 2.0), 1.5);
        assert!(caller_t(10.0, 5.0, 1.0, 2.0) < 2.0);
        assert_eq!(caller_t(0.3, 1.0, 0.0, 1.0), 0.3);
        assert!(caller_t(-0.0, 3.0, -1.0, 0.0) < 0.0);
    }
}
