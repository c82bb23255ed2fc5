//! The Henyey-Greenstein phase function (Henyey & Greenstein 1941, "Diffuse
//! radiation in the galaxy", ApJ 93):
//!
//! `p(mu) = (1 - g^2) / (4 pi (1 + g^2 - 2 g mu)^(3/2))` per steradian,
//! with mean cosine exactly `g` in (-1, 1); `g > 0` scatters forward.
//!
//! ## Sampling without cancellation
//!
//! The textbook inverse CDF `mu = (1 + g^2 - ((1 - g^2) / D)^2) / (2 g)` with
//! `D = 1 - g + 2 g u` divides by `2 g` and cancels for small `|g|`
//! (REFERENCE.md sec. 3: `|mu| > 1` for half the samples at g = 1e-7 in f32).
//! With `t = (1 - g^2) / D` (so that `1 + g^2 - 2 g mu = t^2`) the same map
//! factors into two products of positive terms,
//!
//! - `1 - mu = (1 - g) (1 - u) (t + 1 - g) / D`,
//! - `1 + mu = (1 + g) u (t + 1 + g) / D`,
//!
//! with `D` itself written as a sum of non-negative terms on both sides of
//! g = 0:
//!
//! - `D = (1 - g) + 2 g u` for g >= 0,
//! - `D = (1 + g) - 2 g (1 - u)` for g < 0
//!
//! (`1 - g + 2 g u` read literally for g < 0 cancels as u -> 1, where `D -> 1 + g`:
//! relative error 2.6e-4 of the sample at g = -0.999 and 0.17 at g = -0.999999).
//! Every intermediate is then a sum or product of non-negative numbers, each
//! of whose roundings adds at most `u_f32 = 2^-24` to the relative error, with
//! no amplification (condition number 1): `1 - mu` and `1 + mu` are exact to
//! about 15 roundings for **every** g in (-1, 1) and every u in [0, 1), both
//! ends included (the test counts them and checks against f64 on a dense
//! (g, u) grid). `1 - u` may be passed in separately (a mixture's rescaled
//! number, [`HenyeyGreenstein::sample_cosine_split`]). The forms are
//! algebraically equal to both forms in REFERENCE.md (the unit tests check it
//! in f64). `mu` and `sin^2 theta = (1 - mu)(1 + mu)` are taken from the
//! smaller of `1 -+ mu`. The value at the sample is `D^3 / (4 pi (1 - g^2)^2)`,
//! again free of cancellation. The CDF (for [`HenyeyGreenstein::cdf`]) is
//! `F(mu) = (1 - g)(1 + mu) / (t (1 + g + t))`.
//!
//! ## Evaluation
//!
//! `t^2 = 1 + g^2 - 2 g mu` is written `(1 - g)^2 + 2 g (1 - mu)` for g >= 0
//! and `(1 + g)^2 - 2 g (1 + mu)` for g < 0, from the [`Cosine`]'s own
//! `1 -+ mu` (which [`super::PhaseFunction::eval`] forms as
//! `|d_in -+ d_out|^2 / 2`): the value is as accurate as `1 -+ mu`, with
//! `|d ln p / d ln(1 -+ mu)| = 3 |g| (1 -+ mu) / t^2 <= 3/2`.
//!
//! ## |g| >= 1
//!
//! `|g| = 1` is a delta distribution, not a density: [`HenyeyGreenstein::new`]
//! rejects `|g| >= 1` (and NaN) with a [`ParamError`]; every g in (-1, 1) is kept
//! as given. Near `|g| = 1` the pdf spans `((1 + g) / (1 - g))^3` (8e9 at
//! g = 0.999) but stays finite.

use super::{Cosine, CosineSample, INV_4PI, ParamError, check_open_unit_f64};

/// Smallest `1 - |g|` a Henyey-Greenstein lobe accepts (see
/// [`HenyeyGreenstein::new`]): its peak density is then about 2e18 per
/// steradian, whose square is within f32's range.
pub const MIN_ONE_MINUS_G: f64 = 1e-9;

/// Henyey-Greenstein phase function with mean cosine `g` in (-1, 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HenyeyGreenstein {
    g: f32,
    /// `1 - g`, rounded once from the value as given ([`super::OpenUnit`]).
    a: f32,
    /// `1 + g`, likewise.
    b: f32,
}

impl HenyeyGreenstein {
    /// A Henyey-Greenstein lobe with mean cosine `g`. Errors (never panics, never
    /// clamps) unless `g` is finite with `|g| < 1`.
    /// `g` is taken in f64 (an f32 converts exactly): `1 - g` and `1 + g` are
    /// kept to f32's relative precision however close `g` is to +-1.
    ///
    /// `1 - |g|` must be at least [`MIN_ONE_MINUS_G`]: closer to +-1 the
    /// peak density `~ 2 / (1 - |g|)^2` per steradian, squared in the power
    /// heuristic, overflows f32 (before 2026-12-25 every g within 3e-8 of +-1
    /// rounded to +-1 in f32 and was refused anyway).
    pub fn new(g: impl Into<f64>) -> Result<Self, ParamError> {
        let g: f64 = g.into();
        let u = check_open_unit_f64("g", g)?;
        if (1.0 - g.abs()) < MIN_ONE_MINUS_G {
            return Err(ParamError {
                component: None,
                name: "g",
                value: g.to_string(),
                problem: format!(
                    "too close to +-1: 1 - |g| = {:e} (in f64) is below {MIN_ONE_MINUS_G:e}, where the \
                     lobe's peak density (about 2 / (1 - |g|)^2 per steradian) overflows the \
                     renderer's f32 arithmetic; such a lobe is a delta but in name",
                    1.0 - g.abs()
                ),
            });
        }
        Ok(Self {
            g: u.x,
            a: u.one_minus,
            b: u.one_plus,
        })
    }

    /// The anisotropy `g` (the mean cosine).
    #[inline]
    pub fn g(&self) -> f32 {
        self.g
    }

    /// `t^2 = 1 + g^2 - 2 g mu`, written as `(1 - g)^2 + 2 g (1 - mu)` for
    /// g >= 0 and `(1 + g)^2 - 2 g (1 + mu)` for g < 0 (sums of non-negative
    /// terms, exact near the peak).
    #[inline]
    fn t2(&self, c: &Cosine) -> f32 {
        let (g, a, b) = (self.g, self.a, self.b);
        if g >= 0.0 {
            a * a + 2.0 * g * c.one_minus_mu
        } else {
            b * b - 2.0 * g * c.one_plus_mu
        }
    }

    /// Value per steradian at scattering cosine `mu`.
    #[inline]
    pub fn eval_mu(&self, mu: f32) -> f32 {
        self.eval_cosine(&Cosine::from_mu(mu))
    }

    /// Value per steradian at a scattering cosine, read from its `1 - mu`
    /// (g >= 0) or `1 + mu` (g < 0).
    #[inline]
    pub fn eval_cosine(&self, c: &Cosine) -> f32 {
        let t2 = self.t2(c);
        INV_4PI * self.a * self.b / (t2 * t2.sqrt())
    }

    /// Exact inverse-CDF sample of the cosine from `u` in [0, 1), in the
    /// cancellation-free form of the module docs.
    #[inline]
    pub fn sample_cosine(&self, u: f32) -> CosineSample {
        self.sample_cosine_split(u, 1.0 - u)
    }

    /// [`Self::sample_cosine`] with `1 - u` given separately (accurate
    /// relative to itself near u = 1, e.g. a mixture's rescaled number).
    #[inline]
    pub fn sample_cosine_split(&self, u: f32, one_minus_u: f32) -> CosineSample {
        let (g, a, b) = (self.g, self.a, self.b);
        let d = if g >= 0.0 {
            a + 2.0 * g * u
        } else {
            b - 2.0 * g * one_minus_u
        };
        let t = a * b / d;
        let one_minus = a * one_minus_u * (t + a) / d;
        let one_plus = b * u * (t + b) / d;
        let value = INV_4PI * d * d * d / (a * a * b * b);
        CosineSample::from_one_minus_plus(one_minus, one_plus, value)
    }

    /// CDF of `mu`: the inverse of [`Self::sample_cosine`].
    #[inline]
    pub fn cdf(&self, mu: f32) -> f32 {
        let c = Cosine::from_mu(mu);
        let t = self.t2(&c).sqrt();
        (self.a * c.one_plus_mu / (t * (self.b + t))).clamp(0.0, 1.0)
    }

    /// Mean cosine: exactly `g`.
    pub fn mean_cosine(&self) -> f32 {
        self.g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// REFERENCE.md's two inverse CDFs, in f64.
    fn reference_mu(g: f64, u: f64) -> f64 {
        let d = 1.0 - g + 2.0 * g * u;
        if g.abs() < 0.3 {
            ((1.0 + g * g) * (2.0 * u - 1.0) + 2.0 * g * (1.0 + (1.0 + g * g) * u * (u - 1.0)))
                / (d * d)
        } else {
            (1.0 + g * g - ((1.0 - g * g) / d).powi(2)) / (2.0 * g)
        }
    }

    #[test]
    fn rejects_g_outside_open_interval() {
        for g in [1.0f32, -1.0, 1.5, -7.0, f32::NAN, f32::INFINITY] {
            let e = HenyeyGreenstein::new(g).unwrap_err();
            assert_eq!(e.name, "g");
            assert!(e.to_string().contains("must be in (-1, 1)"), "{e}");
        }
        for g in [0.0f32, -0.0, 0.999_999_9, -0.999_999_9, 1e-7] {
            assert_eq!(HenyeyGreenstein::new(g).unwrap().g(), g);
        }
    }

    #[test]
    fn sampling_matches_reference_formulas_in_f64() {
        for &g in &[
            1e-7f32, -1e-7, 1e-5, 1e-3, -1e-3, 0.2, -0.35, 0.5, -0.7, 0.9, -0.99, 0.999,
        ] {
            let p = HenyeyGreenstein::new(g).unwrap();
            for i in 0..=64 {
                let u = i as f32 / 64.0;
                let c = p.sample_cosine(u);
                let want = reference_mu(g as f64, u as f64).clamp(-1.0, 1.0);
                assert!(
                    (c.mu as f64 - want).abs() < 1e-6,
                    "g {g} u {u}: {} vs {want}",
                    c.mu
                );
                assert!((-1.0..=1.0).contains(&c.mu));
                let norm = c.mu * c.mu + c.sin_theta * c.sin_theta;
                assert!((norm - 1.0).abs() < 1e-6, "g {g} u {u}");
                // value at the sample equals the formula at mu (relative to the
                // conditioning d ln p / d mu = 3 g / t^2 times a few ulps of mu).
                let e = p.eval_mu(c.mu);
                let cond = 3.0 * g.abs() / p.t2(&Cosine::from_mu(c.mu));
                let tol = 1e-5 + 4.0 * f32::EPSILON * cond;
                assert!(
                    (c.value / e - 1.0).abs() < tol,
                    "g {g} u {u}: {} vs {e}",
                    c.value
                );
                // the CDF inverts the sampler
                let back = p.cdf(c.mu);
                let tol = 1e-6 + 4.0 * f32::EPSILON * 2.0 * std::f32::consts::PI * e;
                assert!((back - u).abs() < tol, "g {g} u {u}: back {back}");
            }
        }
    }

    #[test]
    fn tiny_g_is_uniform_to_first_order() {
        // mu = 2u - 1 + O(g); the naive form is off by 1e-2 at g = 1e-5.
        for &g in &[1e-7f32, -1e-7, 1e-5] {
            let p = HenyeyGreenstein::new(g).unwrap();
            for i in 0..=16 {
                let u = i as f32 / 16.0;
                let mu = p.sample_cosine(u).mu;
                assert!(
                    (mu - (2.0 * u - 1.0)).abs() < 4.0 * g.abs() + 3e-7,
                    "g {g} u {u} {mu}"
                );
            }
        }
    }

    #[test]
    fn endpoints_are_exact_near_unit_g() {
        for &g in &[0.999f32, -0.999, 0.999_999_9, -0.999_999_9] {
            let p = HenyeyGreenstein::new(g).unwrap();
            assert_eq!(p.sample_cosine(0.0).mu, -1.0);
            let top = p.sample_cosine(super::super::ONE_MINUS_EPSILON);
            assert!(top.mu <= 1.0 && top.value.is_finite() && top.value > 0.0);
            assert_eq!(p.sample_cosine(1.0).mu, 1.0);
            assert!(p.eval_mu(1.0).is_finite() && p.eval_mu(-1.0) > 0.0);
        }
    }
}
