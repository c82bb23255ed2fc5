//! Mixtures `p(mu) = sum_i w_i p_i(mu)` of the single models, with non-negative
//! weights normalised to sum 1 at construction. They cover Schlick's own
//! combination `r p_k + (1 - r) p_k'` (Blasi et al. 1993) and the double
//! Henyey-Greenstein lobe (Kattawar 1975, "A three-parameter analytic phase
//! function for multiple scattering calculations", JQSRT 15).
//!
//! ## Sampling
//!
//! One uniform number `u` picks component `i` with probability `w_i` (the first
//! `i` of positive weight with `u < c_(i+1)`, where `c_i` is the cumulative
//! weight), and is rescaled to `v = (u - c_i) / w_i` in [0, 1) for the
//! component's own inverse CDF. `1 - v` is passed along as
//! `(c_(i+1) - u) / w_i`, not as `1 - v`: `v` is rounded to the `f32` spacing
//! near 1 (6e-8), which would be a 15% error of `1 - v = 2^-24 / 0.3` at
//! u = 1 - 2^-24 in a component of weight 0.3, and `1 - v` is what sets
//! `1 - mu` at a forward peak. (`c_(i+1) - u` is exact by Sterbenz's lemma
//! when u is within a factor 2 of `c_(i+1)`.) Zero-weight components are never
//! chosen, so the rescaling never divides by 0 (no 0/0 at weight 0 or 1 with
//! `u = 0`). The reported pdf
//! is the **whole mixture's** density at the sampled direction, which is the
//! value: the sampling weight is 1. A mixture has no single inverse map back to
//! `u`, so [`super::PhaseFunction::invert`] gives `None`.
//!
//! Components are [`Lobe`]s, so a mixture cannot nest another mixture. The
//! components live in one `Vec` allocated at construction; evaluation and
//! sampling never allocate.

use super::{
    Cosine, CosineSample, HenyeyGreenstein, Isotropic, ONE_MINUS_EPSILON, ParamError,
    PhaseFunction, Rayleigh, Schlick,
};

/// A single (non-mixture) phase function: the component type of a [`Mixture`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lobe {
    /// 1 / (4 pi).
    Isotropic(Isotropic),
    /// 3 / (16 pi) (1 + mu^2).
    Rayleigh(Rayleigh),
    /// Henyey-Greenstein.
    HenyeyGreenstein(HenyeyGreenstein),
    /// Schlick (physical form).
    Schlick(Schlick),
}

impl Lobe {
    /// Value per steradian at scattering cosine `mu`.
    #[inline]
    pub fn eval_mu(&self, mu: f32) -> f32 {
        match self {
            Lobe::Isotropic(p) => p.eval_mu(mu),
            Lobe::Rayleigh(p) => p.eval_mu(mu),
            Lobe::HenyeyGreenstein(p) => p.eval_mu(mu),
            Lobe::Schlick(p) => p.eval_mu(mu),
        }
    }

    /// Value per steradian at a scattering cosine given with its `1 -+ mu`.
    #[inline]
    pub fn eval_cosine(&self, c: &Cosine) -> f32 {
        match self {
            Lobe::Isotropic(p) => p.eval_cosine(c),
            Lobe::Rayleigh(p) => p.eval_cosine(c),
            Lobe::HenyeyGreenstein(p) => p.eval_cosine(c),
            Lobe::Schlick(p) => p.eval_cosine(c),
        }
    }

    /// Exact inverse-CDF sample of the cosine from `u` in [0, 1).
    #[inline]
    pub fn sample_cosine(&self, u: f32) -> CosineSample {
        self.sample_cosine_split(u, 1.0 - u)
    }

    /// [`Self::sample_cosine`] with `1 - u` given separately (accurate
    /// relative to itself near u = 1).
    #[inline]
    pub fn sample_cosine_split(&self, u: f32, one_minus_u: f32) -> CosineSample {
        match self {
            Lobe::Isotropic(p) => p.sample_cosine_split(u, one_minus_u),
            Lobe::Rayleigh(p) => p.sample_cosine_split(u, one_minus_u),
            Lobe::HenyeyGreenstein(p) => p.sample_cosine_split(u, one_minus_u),
            Lobe::Schlick(p) => p.sample_cosine_split(u, one_minus_u),
        }
    }

    /// Mean cosine.
    pub fn mean_cosine(&self) -> f32 {
        match self {
            Lobe::Isotropic(p) => p.mean_cosine(),
            Lobe::Rayleigh(p) => p.mean_cosine(),
            Lobe::HenyeyGreenstein(p) => p.mean_cosine(),
            Lobe::Schlick(p) => p.mean_cosine(),
        }
    }
}

impl TryFrom<PhaseFunction> for Lobe {
    type Error = ParamError;

    /// Any single model; a mixture is refused (mixtures do not nest).
    fn try_from(p: PhaseFunction) -> Result<Self, ParamError> {
        match p {
            PhaseFunction::Isotropic(p) => Ok(Lobe::Isotropic(p)),
            PhaseFunction::Rayleigh(p) => Ok(Lobe::Rayleigh(p)),
            PhaseFunction::HenyeyGreenstein(p) => Ok(Lobe::HenyeyGreenstein(p)),
            PhaseFunction::Schlick(p) => Ok(Lobe::Schlick(p)),
            PhaseFunction::Mixture(_) => Err(ParamError {
                component: None,
                name: "type",
                value: "mix".into(),
                problem: "mixtures cannot be nested".into(),
            }),
        }
    }
}

/// One weighted component, with the cumulative weights of those before it
/// and up to it (`cdf_hi` is exactly 1 for the last positive weight).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Component {
    weight: f32,
    cdf_lo: f32,
    cdf_hi: f32,
    lobe: Lobe,
}

/// A convex combination of [`Lobe`]s.
#[derive(Clone, Debug, PartialEq)]
pub struct Mixture {
    components: Vec<Component>,
}

impl Mixture {
    /// A mixture of `(weight, lobe)` pairs. Weights must be finite and >= 0 with
    /// at least one positive; they are normalised to sum 1. Errors name the
    /// component (`components[1].weight = -1: must be >= 0`).
    pub fn new(components: &[(f32, Lobe)]) -> Result<Self, ParamError> {
        let mut total = 0.0f64;
        for (i, &(w, _)) in components.iter().enumerate() {
            if !(w.is_finite() && w >= 0.0) {
                return Err(ParamError {
                    component: Some(i),
                    name: "weight",
                    value: w.to_string(),
                    problem: "must be >= 0".into(),
                });
            }
            total += w as f64;
        }
        if !(total > 0.0 && total.is_finite()) {
            return Err(ParamError {
                component: None,
                name: "components",
                value: String::new(),
                problem: "a mixture needs at least one component with a positive weight (weights are f32: \
                          below about 1e-38 they count as 0)"
                    .into(),
            });
        }
        let mut cum = 0.0f64;
        let components = components
            .iter()
            .map(|&(w, lobe)| {
                let cdf_lo = (cum / total) as f32;
                cum += w as f64;
                Component {
                    weight: (w as f64 / total) as f32,
                    cdf_lo,
                    cdf_hi: (cum / total) as f32,
                    lobe,
                }
            })
            .collect();
        Ok(Self { components })
    }

    /// The normalised `(weight, lobe)` pairs.
    pub fn components(&self) -> impl Iterator<Item = (f32, &Lobe)> {
        self.components.iter().map(|c| (c.weight, &c.lobe))
    }

    /// Value (= pdf) per steradian at scattering cosine `mu`.
    #[inline]
    pub fn eval_mu(&self, mu: f32) -> f32 {
        self.eval_cosine(&Cosine::from_mu(mu))
    }

    /// Value (= pdf) per steradian at a scattering cosine given with its
    /// `1 -+ mu`.
    #[inline]
    pub fn eval_cosine(&self, c: &Cosine) -> f32 {
        self.components
            .iter()
            .map(|comp| comp.weight * comp.lobe.eval_cosine(c))
            .sum()
    }

    /// The component chosen by `u`, the rescaled `v` in [0, 1) and `1 - v`
    /// (accurate relative to itself: see the module docs).
    #[inline]
    fn choose(&self, u: f32) -> (usize, f32, f32) {
        let mut chosen = None;
        for (i, c) in self.components.iter().enumerate() {
            if c.weight > 0.0 {
                chosen = Some(i);
                if u < c.cdf_hi {
                    let width = c.cdf_hi - c.cdf_lo;
                    let v = ((u - c.cdf_lo) / width).clamp(0.0, ONE_MINUS_EPSILON);
                    let one_minus_v = ((c.cdf_hi - u) / width).clamp(1.0 - ONE_MINUS_EPSILON, 1.0);
                    return (i, v, one_minus_v);
                }
            }
        }
        // u beyond the last cumulative weight (u >= 1): last positive one.
        (
            chosen.unwrap_or(0),
            ONE_MINUS_EPSILON,
            1.0 - ONE_MINUS_EPSILON,
        )
    }

    /// Samples a cosine: component by `u`, then its inverse CDF at the rescaled
    /// `u`. The value is the whole mixture's at the sampled cosine.
    #[inline]
    pub fn sample_cosine(&self, u: f32) -> CosineSample {
        let (i, v, one_minus_v) = self.choose(u);
        let mut c = self.components[i].lobe.sample_cosine_split(v, one_minus_v);
        let cosine = c.cosine();
        let mut value = 0.0;
        for (j, comp) in self.components.iter().enumerate() {
            // The chosen lobe's own value is exact at its sample; use it.
            let p = if j == i {
                c.value
            } else {
                comp.lobe.eval_cosine(&cosine)
            };
            value += comp.weight * p;
        }
        c.value = value;
        c
    }

    /// Mean cosine: the weighted sum of the components' mean cosines.
    pub fn mean_cosine(&self) -> f32 {
        self.components
            .iter()
            .map(|c| c.weight * c.lobe.mean_cosine())
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hg(g: f32) -> Lobe {
        Lobe::HenyeyGreenstein(HenyeyGreenstein::new(g).unwrap())
    }

    #[test]
    fn rejects_bad_weights_naming_the_component() {
        let e = Mixture::new(&[(0.5, hg(0.3)), (-1.0, hg(0.1))]).unwrap_err();
        assert_eq!(e.to_string(), "components[1].weight = -1: must be >= 0");
        assert!(Mixture::new(&[(f32::NAN, hg(0.3))]).is_err());
        assert!(Mixture::new(&[(0.0, hg(0.3)), (0.0, hg(0.1))]).is_err());
        assert!(Mixture::new(&[]).is_err());
    }

    #[test]
    fn weights_are_normalised() {
        let m = Mixture::new(&[(3.0, hg(0.5)), (1.0, Lobe::Rayleigh(Rayleigh))]).unwrap();
        let w: Vec<f32> = m.components().map(|(w, _)| w).collect();
        assert_eq!(w, vec![0.75, 0.25]);
        assert!((m.mean_cosine() - 0.375).abs() < 1e-7);
    }

    #[test]
    fn zero_and_unit_weights_are_guarded() {
        // weight 0 first, weight 1 second: u = 0 must pick the second, no 0/0.
        let m = Mixture::new(&[(0.0, hg(-0.9)), (1.0, hg(0.9)), (0.0, hg(0.2))]).unwrap();
        for u in [0.0f32, 0.5, ONE_MINUS_EPSILON, 1.0] {
            let (i, v, _) = m.choose(u);
            assert_eq!(i, 1, "u {u}");
            assert!((0.0..1.0).contains(&v));
            let c = m.sample_cosine(u);
            assert!(c.mu.is_finite() && c.value.is_finite() && c.value > 0.0);
        }
        let single = HenyeyGreenstein::new(0.9).unwrap();
        assert_eq!(m.sample_cosine(0.3).mu, single.sample_cosine(0.3).mu);
    }

    #[test]
    fn choice_frequencies_follow_weights() {
        let m = Mixture::new(&[(0.2, hg(0.1)), (0.0, hg(0.2)), (0.8, hg(0.3))]).unwrap();
        let n = 10_000;
        let mut counts = [0usize; 3];
        for i in 0..n {
            let (c, v, _) = m.choose((i as f32 + 0.5) / n as f32);
            assert!((0.0..1.0).contains(&v));
            counts[c] += 1;
        }
        assert_eq!(counts, [2000, 0, 8000]);
    }

    #[test]
    fn nested_mixture_is_refused() {
        let m = PhaseFunction::mixture(&[(1.0, hg(0.1))]).unwrap();
        assert!(Lobe::try_from(m).is_err());
        assert_eq!(
            Lobe::try_from(PhaseFunction::rayleigh()).unwrap(),
            Lobe::Rayleigh(Rayleigh)
        );
    }
}
