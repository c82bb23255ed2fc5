//! The isotropic phase function `p(mu) = 1 / (4 pi)` per steradian.
//!
//! Sampling: `mu = 2 u - 1` (the inverse of the CDF `F(mu) = (1 + mu) / 2`),
//! with `1 - mu = 2 (1 - u)` and `1 + mu = 2 u` kept separately so that
//! `sin(theta)` has no cancellation at the poles.

use super::{Cosine, CosineSample, INV_4PI};

/// The isotropic phase function: every direction equally likely.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Isotropic;

impl Isotropic {
    /// Value per steradian: 1 / (4 pi) for every `mu`.
    #[inline]
    pub fn eval_mu(&self, _mu: f32) -> f32 {
        INV_4PI
    }

    /// Value per steradian: 1 / (4 pi) for every cosine.
    #[inline]
    pub fn eval_cosine(&self, _c: &Cosine) -> f32 {
        INV_4PI
    }

    /// Inverse-CDF sample of the cosine: `mu = 2 u - 1`.
    #[inline]
    pub fn sample_cosine(&self, u: f32) -> CosineSample {
        self.sample_cosine_split(u, 1.0 - u)
    }

    /// [`Self::sample_cosine`] with `1 - u` given separately.
    #[inline]
    pub fn sample_cosine_split(&self, u: f32, one_minus_u: f32) -> CosineSample {
        CosineSample::from_one_minus_plus(2.0 * one_minus_u, 2.0 * u, INV_4PI)
    }

    /// CDF of `mu`, `(1 + mu) / 2`: the inverse of [`Self::sample_cosine`].
    #[inline]
    pub fn cdf(&self, mu: f32) -> f32 {
        (0.5 * (1.0 + mu)).clamp(0.0, 1.0)
    }

    /// Mean cosine: 0.
    pub fn mean_cosine(&self) -> f32 {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_is_linear_in_u_and_inverts() {
        let p = Isotropic;
        for &u in &[0.0f32, 0.25, 0.5, 0.75, super::super::ONE_MINUS_EPSILON] {
            let c = p.sample_cosine(u);
            assert!((c.mu - (2.0 * u - 1.0)).abs() <= 1e-7, "u {u}");
            assert!((c.mu * c.mu + c.sin_theta * c.sin_theta - 1.0).abs() < 1e-6);
            assert!((p.cdf(c.mu) - u).abs() <= 1e-7);
            assert_eq!(c.value, INV_4PI);
        }
        assert_eq!(p.sample_cosine(0.0).mu, -1.0);
        assert_eq!(p.sample_cosine(0.0).sin_theta, 0.0);
    }
}
