//! Closed-form estimators for homogeneous media (zero variance for
//! transmittance; exact distance sampling for free flights). Chosen for every
//! homogeneous segment whatever estimator the scene or CLI names.
//!
//! Chromatic media sample the distance with the path's hero channel's
//! exponential and return every channel's pdf ratio to it, one segment of the
//! path-level spectral MIS (Miller, Georgiev, Jarosz 2019, "A null-scattering
//! path integral formulation of light transport", section 6; the integrator
//! divides by the average path pdf once; REFERENCE hard case 7). Ratios are
//! formed with exponent differences so that no `exp(-87)` underflow can give
//! 0/0 (hard case 5).

use super::FreeFlight;
use crate::math::Rgb;
use crate::medium::{Homogeneous, tau_of};
use crate::sampling::Sampler;

/// Transmittance `exp(-sigma_t (t_max - t_min))` per channel. `t_max` may be
/// infinite: 1 for a zero coefficient, 0 otherwise. Zero variance, no lookups.
///
/// A grey medium (one `sigma_t` in every channel) takes one `exp`, the same
/// value each channel would get.
pub fn transmittance(h: &Homogeneous, t_min: f32, t_max: f32) -> Rgb {
    let len = (t_max - t_min).max(0.0);
    let s = h.sigma_t();
    if s.x == s.y && s.y == s.z {
        return Rgb::splat((-tau_of(s.x, len)).exp());
    }
    Rgb::new(
        (-tau_of(s.x, len)).exp(),
        (-tau_of(s.y, len)).exp(),
        (-tau_of(s.z, len)).exp(),
    )
}

/// Sample a free flight with hero channel `hero` (0..3; ignored by grey
/// media) from a uniform `u_dist` in [0, 1).
///
/// `t = t_min - ln(1 - u) / sigma_t,hero`. Grey: weight and pdf ratio are
/// exactly 1. Chromatic: with `s = t - t_min`, `weight_c = pdf_ratio_c =
/// sigma_t,c e^{-sigma_t,c s} / (sigma_t,h e^{-sigma_t,h s})` at a collision
/// and `T_c(d) / T_h(d)` on escape (`d = t_max - t_min`): the closed form is
/// analog for every channel, so its weight is its pdf ratio (see
/// [`FreeFlight`]).
pub fn free_flight_u(
    h: &Homogeneous,
    t_min: f32,
    t_max: f32,
    hero: usize,
    u_dist: f32,
) -> FreeFlight {
    let s = h.sigma_t();
    let grey = s.x == s.y && s.y == s.z;
    let sh = if grey { s.x } else { s[hero] };
    let t = if sh > 0.0 {
        t_min - (1.0 - u_dist).ln() / sh
    } else {
        f32::INFINITY
    };
    if t < t_max {
        let ratio = if grey {
            Rgb::ONE
        } else {
            collision_ratio(s, hero, (t - t_min) as f64)
        };
        FreeFlight::Collision {
            t,
            weight: ratio,
            pdf_ratio: ratio,
            sigma_a: h.sigma_a,
            sigma_s: h.sigma_s,
        }
    } else {
        let ratio = if grey {
            Rgb::ONE
        } else {
            escape_ratio(s, hero, (t_max - t_min).max(0.0))
        };
        FreeFlight::Escaped {
            weight: ratio,
            pdf_ratio: ratio,
        }
    }
}

/// Free flight with numbers from `sampler` (see [`free_flight_u`]).
pub fn free_flight(
    h: &Homogeneous,
    t_min: f32,
    t_max: f32,
    hero: usize,
    sampler: &mut Sampler,
) -> FreeFlight {
    free_flight_u(h, t_min, t_max, hero, sampler.next_f32())
}

/// Largest exponent a ratio may carry. A sampled outcome has
/// `(sigma_h - sigma_k) s <= sigma_h s = -ln(1 - u) < 17` (24-bit `u`), so
/// this clamp only guards against the probability-zero outcomes of a
/// denormal hero coefficient (an infinite flight that "escapes").
const MAX_EXPONENT: f64 = 60.0;

/// Largest ratio returned (a hero coefficient many orders below another
/// channel's): keeps `f32` finite; the MIS weight `ratio / mean(r ratio)` is
/// bounded by `3 / r` whatever the ratio.
const MAX_RATIO: f64 = 1e30;

/// `sigma_k e^{-sigma_k s} / (sigma_h e^{-sigma_h s})` per channel k, in `f64`.
fn collision_ratio(s: Rgb, hero: usize, dist: f64) -> Rgb {
    let sh = s[hero] as f64;
    let r = |k: usize| {
        let sk = s[k] as f64;
        if k == hero {
            1.0
        } else if sk == 0.0 {
            0.0
        } else {
            let e = (-(sk - sh) * dist).min(MAX_EXPONENT);
            (sk / sh * e.exp()).min(MAX_RATIO) as f32
        }
    };
    Rgb::new(r(0), r(1), r(2))
}

/// `T_k(d) / T_h(d)` = `e^{-(sigma_k - sigma_h) d}` per channel k, with
/// `0 * inf = 0` for equal coefficients on an infinite segment.
fn escape_ratio(s: Rgb, hero: usize, d: f32) -> Rgb {
    let sh = s[hero] as f64;
    let r = |k: usize| {
        let diff = s[k] as f64 - sh;
        if k == hero || diff == 0.0 {
            1.0
        } else {
            (-diff * d as f64).min(MAX_EXPONENT).exp().min(MAX_RATIO) as f32
        }
    };
    Rgb::new(r(0), r(1), r(2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::medium::MediumParams;

    #[test]
    fn infinite_segments_and_zero_density() {
        let zero = Homogeneous::new(MediumParams::new(Rgb::ZERO, Rgb::ZERO));
        assert_eq!(transmittance(&zero, 0.0, f32::INFINITY), Rgb::ONE);
        assert_eq!(
            free_flight_u(&zero, 0.0, f32::INFINITY, 1, 0.0),
            FreeFlight::CLEAR
        );
        let fog = Homogeneous::new(MediumParams::new(Rgb::splat(0.1), Rgb::splat(0.2)));
        assert_eq!(transmittance(&fog, 0.0, f32::INFINITY), Rgb::ZERO);
        assert!(matches!(
            free_flight_u(&fog, 0.0, f32::INFINITY, 0, 0.999),
            FreeFlight::Collision { .. }
        ));
    }

    #[test]
    fn chromatic_ratios_never_nan_at_large_depth() {
        let h = Homogeneous::new(MediumParams::new(Rgb::ZERO, Rgb::new(0.0, 1.0, 300.0)));
        for u in [0.0, 0.2, 0.5, 0.9, 0.999_999] {
            for hero in 0..3 {
                for t_max in [1e3, f32::INFINITY, 1e-3] {
                    match free_flight_u(&h, 0.0, t_max, hero, u) {
                        FreeFlight::Collision {
                            weight, pdf_ratio, ..
                        }
                        | FreeFlight::Escaped { weight, pdf_ratio } => {
                            assert!(
                                weight.is_finite() && weight.min_element() >= 0.0,
                                "{weight:?}"
                            );
                            assert_eq!(weight, pdf_ratio);
                            // The hero's own ratio is 1: the MIS denominator
                            // mean(r ratio) is never 0 while r_hero > 0.
                            assert_eq!(pdf_ratio[hero], 1.0);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn ratios_are_the_channel_pdfs_over_the_hero_pdf() {
        let s = Rgb::new(0.5, 2.0, 7.0);
        let h = Homogeneous::new(MediumParams::new(Rgb::ZERO, s));
        let (t_max, u) = (0.8f32, 0.4f32);
        for hero in 0..3 {
            let t = -(1.0 - u).ln() / s[hero];
            let pdf = |k: usize| {
                if t < t_max {
                    (s[k] as f64) * (-(s[k] as f64) * t as f64).exp()
                } else {
                    (-(s[k] as f64) * t_max as f64).exp()
                }
            };
            let ff = free_flight_u(&h, 0.0, t_max, hero, u);
            let ratio = match ff {
                FreeFlight::Collision { pdf_ratio, .. } | FreeFlight::Escaped { pdf_ratio, .. } => {
                    pdf_ratio
                }
            };
            for k in 0..3 {
                let want = pdf(k) / pdf(hero);
                assert!(
                    (ratio[k] as f64 - want).abs() <= 1e-5 * want,
                    "hero {hero} k {k}: {} vs {want}",
                    ratio[k]
                );
            }
        }
    }
}
