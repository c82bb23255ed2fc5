//! Schlick's phase function (Blasi, Le Saec & Schlick 1993, "A rendering
//! algorithm for discrete volume density objects", Computer Graphics Forum
//! 12(3)), in the **physical** convention:
//!
//! `p(mu) = (1 - k^2) / (4 pi (1 - k mu)^2)` per steradian, k in (-1, 1),
//! so that `k > 0` scatters forward (the often-quoted `(1 + k cos)` form is for
//! the pbrt-style cosine `-mu`; REFERENCE.md erratum 3).
//!
//! ## Sampling
//!
//! The CDF `F(mu) = (1 - k)(1 + mu) / (2 (1 - k mu))` inverts to
//! `mu = (2 u + k - 1) / (2 k u - k + 1)`. With `E = 1 - k + 2 k u` it factors as
//! `1 - mu = 2 (1 - k)(1 - u) / E` and `1 + mu = 2 (1 + k) u / E`, and the value
//! at the sample is `E^2 / (4 pi (1 - k^2))`. `E` is written as a sum of
//! non-negative terms on both sides of k = 0: `(1 - k) + 2 k u` for k >= 0 and
//! `(1 + k) - 2 k (1 - u)` for k < 0 (the literal `1 - k + 2 k u` cancels as
//! u -> 1 for k < 0, where `E -> 1 + k`). Every intermediate is then a sum or
//! product of non-negative terms: `1 - mu`, `1 + mu` and the value are exact to
//! 7, 6 and 13 roundings (of `u_f32 = 2^-24` each, condition number 1) for every
//! k in (-1, 1) and u in [0, 1), including k = 1e-7 and k -> +-1.
//!
//! Evaluation reads `1 - k mu` as `(1 - k) + k (1 - mu)` (k >= 0) or
//! `(1 + k) - k (1 + mu)` (k < 0) from the [`Cosine`]'s own `1 -+ mu`, so it is
//! as accurate as those near the peak (`|d ln p / d ln(1 -+ mu)| <= 2`).
//!
//! ## Mean cosine
//!
//! `E[mu] = 1/k - (1 - k^2) / (2 k^2) ln((1 + k) / (1 - k))`, which cancels for
//! small k; there the series `sum_n 2 k^(2n+1) / ((2n+1)(2n+3)) = 2k/3 + 2k^3/15
//! + ...` is used.
//!
//! ## Fit to a Henyey-Greenstein g
//!
//! [`Schlick::from_g`] uses `k = 1.5 g - 0.5 g^3`, which is monotone and maps
//! (-1, 1) into (-1, 1). (The other usual fit, `k = 1.55 g - 0.55 g^3`,
//! overshoots to k > 1 for g above about 0.938 and is not offered.) Neither fit
//! preserves the mean cosine; with `k = 1.5 g - 0.5 g^3` the mean cosine is
//!
//! | g    | k      | mean cosine | error  |
//! |------|--------|-------------|--------|
//! | 0.3  | 0.4365 | 0.3031      | +0.003 |
//! | 0.5  | 0.6875 | 0.5138      | +0.014 |
//! | 0.7  | 0.8785 | 0.7334      | +0.033 |
//! | 0.9  | 0.9855 | 0.9418      | +0.042 |
//! | 0.95 | 0.9963 | 0.9804      | +0.030 |
//!
//! (odd in g: negative g gives the negated values).

use super::{Cosine, CosineSample, INV_4PI, OpenUnit, ParamError, check_open_unit_f64};

/// Schlick's phase function with parameter `k` in (-1, 1), physical form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schlick {
    k: f32,
    /// `1 - k`, rounded once from the value as given ([`super::OpenUnit`]).
    a: f32,
    /// `1 + k`, likewise.
    b: f32,
}

/// Mean cosine of Schlick's function with parameter `k`, in f64.
pub fn schlick_mean_cosine(k: f64) -> f64 {
    if k.abs() < 0.1 {
        let k2 = k * k;
        let mut term = k;
        let mut sum = 0.0;
        for n in 0..10 {
            let m = (2 * n + 1) as f64;
            sum += 2.0 * term / (m * (m + 2.0));
            term *= k2;
        }
        sum
    } else {
        1.0 / k - (1.0 - k) * (1.0 + k) / (2.0 * k * k) * ((1.0 + k) / (1.0 - k)).ln()
    }
}

impl Schlick {
    /// Schlick's function with parameter `k` (k > 0 forward). Errors (never
    /// panics, never clamps) unless `k` is finite with `|k| < 1`.
    /// `k` is taken in f64 (an f32 converts exactly): `1 - k` and `1 + k` are
    /// kept to f32's relative precision however close `k` is to +-1.
    pub fn new(k: impl Into<f64>) -> Result<Self, ParamError> {
        check_open_unit_f64("k", k.into()).map(Self::from_unit)
    }

    fn from_unit(u: OpenUnit) -> Self {
        Self {
            k: u.x,
            a: u.one_minus,
            b: u.one_plus,
        }
    }

    /// The fit `k = 1.5 g - 0.5 g^3` to a Henyey-Greenstein lobe of mean cosine
    /// `g` (see the module docs for the mean cosine it really gives). Errors
    /// unless `|g| < 1`. `1 - k = (1 - g)^2 (2 + g) / 2` and `1 + k = (1 +
    /// g)^2 (2 - g) / 2` are formed in f64 without cancellation, so `g` may
    /// lie as close to +-1 as f64 allows (before hostile round 17 `k` was
    /// rounded to f32 and `|g| > 1 - 2e-4` or so refused).
    pub fn from_g(g: impl Into<f64>) -> Result<Self, ParamError> {
        let g: f64 = g.into();
        check_open_unit_f64("g", g)?;
        let k = 1.5 * g - 0.5 * g * g * g;
        Ok(Self::from_unit(OpenUnit::from_parts(
            k,
            0.5 * (1.0 - g) * (1.0 - g) * (2.0 + g),
            0.5 * (1.0 + g) * (1.0 + g) * (2.0 - g),
        )))
    }

    /// The parameter `k`.
    #[inline]
    pub fn k(&self) -> f32 {
        self.k
    }

    /// `1 - k mu`, as a sum of non-negative terms from `1 - mu` (k >= 0) or
    /// `1 + mu` (k < 0).
    #[inline]
    fn s(&self, c: &Cosine) -> f32 {
        let k = self.k;
        if k >= 0.0 {
            self.a + k * c.one_minus_mu
        } else {
            self.b - k * c.one_plus_mu
        }
    }

    /// Value per steradian at scattering cosine `mu`.
    #[inline]
    pub fn eval_mu(&self, mu: f32) -> f32 {
        self.eval_cosine(&Cosine::from_mu(mu))
    }

    /// Value per steradian at a scattering cosine, read from its `1 - mu`
    /// (k >= 0) or `1 + mu` (k < 0).
    #[inline]
    pub fn eval_cosine(&self, c: &Cosine) -> f32 {
        let s = self.s(c);
        INV_4PI * self.a * self.b / (s * s)
    }

    /// Exact inverse-CDF sample of the cosine from `u` in [0, 1).
    #[inline]
    pub fn sample_cosine(&self, u: f32) -> CosineSample {
        self.sample_cosine_split(u, 1.0 - u)
    }

    /// [`Self::sample_cosine`] with `1 - u` given separately (accurate
    /// relative to itself near u = 1, e.g. a mixture's rescaled number).
    #[inline]
    pub fn sample_cosine_split(&self, u: f32, one_minus_u: f32) -> CosineSample {
        let (k, a, b) = (self.k, self.a, self.b);
        let e = if k >= 0.0 {
            a + 2.0 * k * u
        } else {
            b - 2.0 * k * one_minus_u
        };
        let one_minus = 2.0 * a * one_minus_u / e;
        let one_plus = 2.0 * b * u / e;
        let value = INV_4PI * e * e / (a * b);
        CosineSample::from_one_minus_plus(one_minus, one_plus, value)
    }

    /// CDF of `mu`, `(1 - k)(1 + mu) / (2 (1 - k mu))`: the inverse of
    /// [`Self::sample_cosine`].
    #[inline]
    pub fn cdf(&self, mu: f32) -> f32 {
        let c = Cosine::from_mu(mu);
        (self.a * c.one_plus_mu / (2.0 * self.s(&c))).clamp(0.0, 1.0)
    }

    /// Mean cosine `1/k - (1 - k^2)/(2 k^2) ln((1 + k)/(1 - k))` (series for
    /// small k).
    /// Near `|k| = 1` the closed form is taken from the kept `1 -+ k` (the
    /// f32 `k` may be +-1 there, where `(1 - k^2) ln(...)` is 0 x inf).
    pub fn mean_cosine(&self) -> f32 {
        if self.k.abs() < 0.5 {
            return schlick_mean_cosine(self.k as f64) as f32;
        }
        let (a, b) = (self.a as f64, self.b as f64);
        let k = if self.k > 0.0 { 1.0 - a } else { b - 1.0 };
        (1.0 / k - a * b / (2.0 * k * k) * (b / a).ln()) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_k_outside_open_interval() {
        for k in [1.0f32, -1.0, 2.0, f32::NAN, f32::NEG_INFINITY] {
            let e = Schlick::new(k).unwrap_err();
            assert_eq!((e.name, e.problem.as_str()), ("k", "must be in (-1, 1)"));
        }
        assert_eq!(Schlick::new(-0.999_999_9).unwrap().k(), -0.999_999_9);
    }

    #[test]
    fn g_fit_is_odd_monotone_and_bounded() {
        let mut last = -1.0f32;
        for i in -99..=99 {
            let g = i as f32 / 100.0;
            let k = Schlick::from_g(g).unwrap().k();
            assert!(k > last && k.abs() < 1.0, "g {g} k {k}");
            assert_eq!(Schlick::from_g(-g).unwrap().k(), -k);
            last = k;
        }
        assert!((Schlick::from_g(0.9).unwrap().k() - 0.9855).abs() < 1e-6);
        // k rounds to 1 in f32 for g within ~2e-4 of 1, but 1 -+ k are kept
        // from their cancellation-free forms (it was refused before hostile
        // round 17).
        let g = 0.99999f64;
        let s = Schlick::from_g(g).unwrap();
        let exact = 0.5 * (1.0 - g) * (1.0 - g) * (2.0 + g);
        assert!(
            (s.a as f64 / exact - 1.0).abs() < 1e-6,
            "{} vs {exact}",
            s.a
        );
        assert!(Schlick::from_g(1.0).is_err());
        // Its mean cosine, from the kept 1 -+ k (the f32 k is 1: NaN before).
        let m = s.mean_cosine();
        assert!(m.is_finite() && m > 0.99 && m <= 1.0, "{m}");
        let n = Schlick::from_g(-g).unwrap().mean_cosine();
        assert_eq!(n, -m);
    }

    #[test]
    fn mean_cosine_series_joins_closed_form() {
        for &k in &[0.0999f64, 0.1, -0.1, 0.1001] {
            let closed = 1.0 / k - (1.0 - k * k) / (2.0 * k * k) * ((1.0 + k) / (1.0 - k)).ln();
            assert!((schlick_mean_cosine(k) - closed).abs() < 1e-12, "k {k}");
        }
        assert!((schlick_mean_cosine(1e-7) - 2e-7 / 3.0).abs() < 1e-20);
        assert_eq!(schlick_mean_cosine(0.0), 0.0);
        // REFERENCE.md: g = 0.9 through the 1.5 fit gives 0.942.
        assert!((Schlick::from_g(0.9).unwrap().mean_cosine() - 0.9418).abs() < 1e-4);
    }

    #[test]
    fn sampling_inverts_the_cdf_and_matches_formula() {
        for &k in &[1e-7f32, -1e-7, 1e-3, 0.5, -0.5, 0.9, -0.99, 0.999] {
            let p = Schlick::new(k).unwrap();
            for i in 0..=64 {
                let u = i as f32 / 64.0;
                let c = p.sample_cosine(u);
                let (kd, ud) = (k as f64, u as f64);
                let want = (2.0 * ud + kd - 1.0) / (2.0 * kd * ud - kd + 1.0);
                assert!((c.mu as f64 - want).abs() < 1e-6, "k {k} u {u}");
                assert!((c.mu * c.mu + c.sin_theta * c.sin_theta - 1.0).abs() < 1e-6);
                let e = p.eval_mu(c.mu);
                let cond = 2.0 * k.abs() / p.s(&Cosine::from_mu(c.mu));
                assert!((c.value / e - 1.0).abs() < 1e-5 + 4.0 * f32::EPSILON * cond);
                let tol = 1e-6 + 4.0 * f32::EPSILON * 2.0 * std::f32::consts::PI * e;
                assert!((p.cdf(c.mu) - u).abs() < tol, "k {k} u {u}");
            }
        }
    }
}
