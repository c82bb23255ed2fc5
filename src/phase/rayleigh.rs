//! The Rayleigh phase function `p(mu) = 3 / (16 pi) (1 + mu^2)` per steradian
//! (scattering by particles much smaller than the wavelength, unpolarised
//! light; Chandrasekhar 1960, "Radiative Transfer", sec. 17).
//!
//! The wavelength dependence of Rayleigh scattering (sigma_s ~ lambda^-4)
//! belongs in the medium's `sigma_s`, not here.
//!
//! Sampling inverts the CDF `F(mu) = (mu^3 + 3 mu + 4) / 8`: with
//! `z = 4 u - 2`, Cardano's formula gives `A = cbrt(|z| + sqrt(z^2 + 1))`,
//! `mu = sign(z) (A - 1/A)` (the cbrt form of REFERENCE.md sec. 3). That `mu`
//! is accurate to a few ulps **absolute**, which is not enough at the poles:
//! `1 - |mu| = 1 - (A - 1/A)` cancels as u -> 0 or 1 (at u = 1 - 2^-24,
//! `1 - mu ~ 8e-8` and the error ~ 1e-7), and with it `sin(theta)`. So the
//! pole-side quantity `x = 1 - |mu|` is refined by two Newton steps on the
//! tail equation `x (6 - 3 x + x^2) = 8 min(u, 1 - u)` (the CDF written about
//! the nearer pole, a polynomial with positive derivative
//! `3 (2 - 2 x + x^2) >= 3` on [0, 1]): from Cardano's start (absolute error
//! `e0 <~ 5e-7`) the first step leaves `e0^2 / 2 ~ 1e-13`, the second the
//! rounding of the residual, a few ulps of `x`. Then `1 -+ mu` are `x` and
//! `2 - x`, both accurate relative to themselves. The cancellation left at
//! mu = 0 (x = 1) is harmless: there only the absolute error of `mu` matters.
//! Mean cosine 0, `E[mu^2] = 2/5`.

use super::{Cosine, CosineSample};

/// 3 / (16 pi).
const NORM: f32 = 3.0 / (16.0 * std::f32::consts::PI);

/// The Rayleigh phase function (no parameters).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rayleigh;

impl Rayleigh {
    /// Value per steradian: 3 / (16 pi) (1 + mu^2).
    #[inline]
    pub fn eval_mu(&self, mu: f32) -> f32 {
        NORM * (1.0 + mu * mu)
    }

    /// Value per steradian at a scattering cosine.
    #[inline]
    pub fn eval_cosine(&self, c: &Cosine) -> f32 {
        self.eval_mu(c.mu)
    }

    /// Inverse-CDF sample of the cosine (Cardano, cbrt form, refined at the
    /// poles: see the module docs).
    #[inline]
    pub fn sample_cosine(&self, u: f32) -> CosineSample {
        self.sample_cosine_split(u, 1.0 - u)
    }

    /// [`Self::sample_cosine`] with `1 - u` given separately.
    #[inline]
    pub fn sample_cosine_split(&self, u: f32, one_minus_u: f32) -> CosineSample {
        // Probability beyond the sample on the side of the nearer pole, times 8.
        let forward = u >= 0.5;
        let w = 8.0 * if forward { one_minus_u } else { u };
        // Cardano: |z| = |4 u - 2| = 2 - w / 2.
        let z = 2.0 - 0.5 * w;
        let a = (z + (z * z + 1.0).sqrt()).cbrt();
        let mut x = (1.0 - (a - 1.0 / a)).clamp(0.0, 1.0);
        for _ in 0..2 {
            let residual = x * (6.0 + x * (x - 3.0)) - w;
            x = (x - residual / (3.0 * (2.0 + x * (x - 2.0)))).clamp(0.0, 1.0);
        }
        let (one_minus, one_plus) = if forward { (x, 2.0 - x) } else { (2.0 - x, x) };
        let mut c = CosineSample::from_one_minus_plus(one_minus, one_plus, 0.0);
        c.value = self.eval_mu(c.mu);
        c
    }

    /// CDF of `mu`, `(mu^3 + 3 mu + 4) / 8`: the inverse of
    /// [`Self::sample_cosine`].
    #[inline]
    pub fn cdf(&self, mu: f32) -> f32 {
        ((mu * (mu * mu + 3.0) + 4.0) * 0.125).clamp(0.0, 1.0)
    }

    /// Mean cosine: 0 (the lobe is symmetric).
    pub fn mean_cosine(&self) -> f32 {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_solves_the_cubic() {
        let p = Rayleigh;
        for i in 0..=100 {
            let u = (i as f32 / 100.0).min(super::super::ONE_MINUS_EPSILON);
            let c = p.sample_cosine(u);
            // F(mu) must give back u; F' <= 3/4 so the mu error is not amplified.
            assert!((p.cdf(c.mu) - u).abs() < 2e-6, "u {u} mu {}", c.mu);
            assert!((c.mu * c.mu + c.sin_theta * c.sin_theta - 1.0).abs() < 1e-6);
        }
        assert_eq!(p.sample_cosine(0.5).mu, 0.0);
        assert!((p.sample_cosine(0.0).mu + 1.0).abs() < 1e-6);
    }

    #[test]
    fn value_at_poles_and_equator() {
        let p = Rayleigh;
        assert!((p.eval_mu(1.0) - 3.0 / (8.0 * std::f32::consts::PI)).abs() < 1e-7);
        assert!((p.eval_mu(0.0) - 3.0 / (16.0 * std::f32::consts::PI)).abs() < 1e-7);
        assert_eq!(p.eval_mu(-0.3), p.eval_mu(0.3));
    }
}
