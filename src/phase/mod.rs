//! Phase functions: the angular distribution of single scattering in a medium.
//!
//! ## Conventions
//!
//! - Both directions are directions of **propagation** (see the crate docs):
//!   `d_in` is the direction travelled before the scattering event, `d_out` the
//!   one after. The scattering cosine is `mu = dot(d_in, d_out)`; `mu = 1` is
//!   straight on. `dot(wo, wi)` of pbrt-style vectors would be `-mu`.
//! - Every value and pdf is **per steradian** and integrates to 1 over the
//!   sphere. All models are rotationally symmetric about `d_in`, so they are
//!   functions of `mu` only ([`PhaseFunction::eval_mu`]) and reciprocal
//!   (`p(a, b) = p(b, a)`).
//! - `g` is the mean cosine; `g > 0` scatters forward, `g < 0` backward.
//! - Sampling is exact inverse-CDF sampling: `u.x` gives `mu = F^-1(u.x)` where
//!   `F` is the cumulative distribution of `mu` (so `mu` grows with `u.x`, from
//!   -1 at `u.x = 0` to 1 at `u.x = 1`), `u.y` gives the azimuth
//!   `phi = 2 pi u.y` in the frame [`Frame::from_z`]`(d_in)`. For the four
//!   single models the sampled pdf equals the value, so the sampling weight is 1;
//!   [`PhaseFunction::invert`] maps a direction back to `u`.
//! - Precision: sampling never subtracts nearly equal numbers (for any g and
//!   u, both ends included), and a [`CosineSample`] carries `1 - mu` and
//!   `1 + mu` accurate relative to themselves. Evaluation from two directions
//!   reads `1 -+ mu = |d_in -+ d_out|^2 / 2` ([`Cosine::between`]), not
//!   `1 - dot`, so sharp lobes (g = 0.9999) are evaluated to a few ulps of
//!   `1 - mu`. Bounds and tests: docs/PHASE.md, tests/phase_precision.rs.
//! - Parameters outside their open interval (`|g| >= 1`, `|k| >= 1`, NaN) are
//!   **rejected** by the constructors with a [`ParamError`] (and by the scene
//!   loader with a `KeyError`, like Mitsuba 3); values inside are kept exactly as
//!   given, never clamped. `|g| = 1` would be a delta distribution, not a density.
//!
//! The models live one per file: [`Isotropic`], [`Rayleigh`],
//! [`HenyeyGreenstein`], [`Schlick`] and [`Mixture`] (of [`Lobe`]s). [`chi2`]
//! holds the generic chi-square goodness-of-fit harness used by the tests, and
//! [`plot`] the polar plot tool. Formulas: docs/PHASE.md.

pub mod chi2;
pub mod hg;
pub mod isotropic;
pub mod mixture;
pub mod plot;
pub mod rayleigh;
pub mod schlick;

pub use hg::HenyeyGreenstein;
pub use isotropic::Isotropic;
pub use mixture::{Lobe, Mixture};
pub use rayleigh::Rayleigh;
pub use schlick::Schlick;

use crate::math::{Frame, Vec2, Vec3};
use std::f32::consts::PI;

/// 1 / (4 pi), the isotropic phase function, per steradian.
pub const INV_4PI: f32 = 0.25 * std::f32::consts::FRAC_1_PI;

/// The largest `f32` below 1, the upper end of the uniform numbers `u`.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON * 0.5;

/// Result of sampling a phase function.
#[derive(Clone, Copy, Debug)]
pub struct PhaseSample {
    /// Scattered direction of propagation (unit).
    pub d_out: Vec3,
    /// Phase function value p(d_in, d_out), per steradian.
    pub value: f32,
    /// Density of `d_out`, per steradian (the whole mixture's for mixtures).
    pub pdf: f32,
}

/// The scattering cosine `mu` of a pair of directions together with `1 - mu`
/// and `1 + mu`, each accurate to a few ulps **relative to itself**.
///
/// Near a sharp lobe the quantity that sets the value is `1 - mu` (forward
/// peak) or `1 + mu` (backward peak), and it can be far below the spacing of
/// `f32` near 1 (6e-8): at g = 0.9999 the lobe is `1 - mu ~ 1e-8` wide. An
/// `f32` dot product knows `mu` only to about 6e-8 absolute, so `1 - dot` would
/// be wrong by up to several times itself. [`Cosine::between`] forms
/// `1 - mu = |d_in - d_out|^2 / 2` and `1 + mu = |d_in + d_out|^2 / 2` instead:
/// each component difference of two nearby `f32` vectors is computed with one
/// rounding (exactly, by Sterbenz's lemma, when the components are within a
/// factor 2), so the sum of squares is accurate to about `4 u` relative
/// (u = 2^-24). For vectors of norms `1 + e1`, `1 + e2` (not quite unit) it is
/// `(1 + e1)(1 + e2)(1 - mu) + (e1 - e2)^2 / 2`: a relative error `e1 + e2`
/// and an absolute floor `(e1 - e2)^2 / 2 ~ 1e-14`, where `1 - dot` has an
/// absolute error `e1 + e2 ~ 1e-7`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cosine {
    /// `mu`, in [-1, 1].
    pub mu: f32,
    /// `1 - mu`, in [0, 2].
    pub one_minus_mu: f32,
    /// `1 + mu`, in [0, 2].
    pub one_plus_mu: f32,
}

impl Cosine {
    /// The cosine of two propagation directions (unit vectors), with
    /// `1 -+ mu = |d_in -+ d_out|^2 / 2` (see the type's docs). Symmetric in
    /// its arguments and unchanged by negating both, bit for bit.
    #[inline]
    pub fn between(d_in: Vec3, d_out: Vec3) -> Self {
        Self {
            mu: d_in.dot(d_out).clamp(-1.0, 1.0),
            one_minus_mu: (0.5 * (d_in - d_out).length_squared()).min(2.0),
            one_plus_mu: (0.5 * (d_in + d_out).length_squared()).min(2.0),
        }
    }

    /// The cosine `mu` (clamped to [-1, 1]) with `1 -+ mu` computed from it
    /// (each exact for `|mu| >= 1/2`, one rounding otherwise): no better than
    /// `mu` itself near the poles.
    #[inline]
    pub fn from_mu(mu: f32) -> Self {
        let mu = mu.clamp(-1.0, 1.0);
        Self {
            mu,
            one_minus_mu: 1.0 - mu,
            one_plus_mu: 1.0 + mu,
        }
    }
}

/// A sampled scattering cosine: `mu`, `1 - mu` and `1 + mu` (each computed
/// without cancellation by the model, so accurate relative to itself),
/// `sin(theta) = sqrt((1 - mu)(1 + mu))` and the phase value at `mu`, per
/// steradian.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CosineSample {
    /// Scattering cosine, in [-1, 1].
    pub mu: f32,
    /// `1 - mu`, in [0, 2], accurate relative to itself.
    pub one_minus_mu: f32,
    /// `1 + mu`, in [0, 2], accurate relative to itself.
    pub one_plus_mu: f32,
    /// Sine of the scattering angle, in [0, 1].
    pub sin_theta: f32,
    /// Phase function value at `mu`, per steradian (equals the pdf).
    pub value: f32,
}

impl CosineSample {
    /// A cosine sample from `1 - mu` and `1 + mu`, both computed without
    /// cancellation by the model: `mu` and `sin^2 theta = (1 - mu)(1 + mu)` are
    /// taken from the smaller one.
    #[inline]
    pub(crate) fn from_one_minus_plus(one_minus: f32, one_plus: f32, value: f32) -> Self {
        let one_minus = one_minus.clamp(0.0, 2.0);
        let one_plus = one_plus.clamp(0.0, 2.0);
        // With mu = 1 - a, sin^2 = a (2 - a), so mu^2 + sin^2 = 1 up to the last
        // rounding, whatever the rounding of the model's a + b.
        let (mu, sin2) = if one_minus < one_plus {
            (1.0 - one_minus, one_minus * (2.0 - one_minus))
        } else {
            (one_plus - 1.0, one_plus * (2.0 - one_plus))
        };
        Self {
            mu: mu.clamp(-1.0, 1.0),
            one_minus_mu: one_minus,
            one_plus_mu: one_plus,
            sin_theta: sin2.clamp(0.0, 1.0).sqrt(),
            value,
        }
    }

    /// The sampled cosine as a [`Cosine`] (to evaluate other lobes at it).
    #[inline]
    pub fn cosine(&self) -> Cosine {
        Cosine {
            mu: self.mu,
            one_minus_mu: self.one_minus_mu,
            one_plus_mu: self.one_plus_mu,
        }
    }
}

/// An invalid phase-function parameter: `name = value: problem`, or
/// `components[i].name = value: problem` inside a mixture.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// Index of the mixture component at fault, if any.
    pub component: Option<usize>,
    /// Parameter name as in the scene description (`g`, `k`, `weight`,
    /// `components`).
    pub name: &'static str,
    /// The offending value as given (empty when no single value applies).
    pub value: String,
    /// What is wrong, e.g. `must be in (-1, 1)`.
    pub problem: String,
}

impl ParamError {
    /// The key path relative to the phase function: `g` or
    /// `components[1].weight`.
    pub fn key(&self) -> String {
        match self.component {
            Some(i) => format!("components[{i}].{}", self.name),
            None => self.name.to_string(),
        }
    }
}

impl std::fmt::Display for ParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.value.is_empty() {
            write!(f, "{}: {}", self.key(), self.problem)
        } else {
            write!(f, "{} = {}: {}", self.key(), self.value, self.problem)
        }
    }
}

impl std::error::Error for ParamError {}

/// An anisotropy parameter `x` in (-1, 1) as the lobes keep it: `x` in f32
/// and `1 - x`, `1 + x` each rounded to f32 from the f64 value, so that both
/// are exact to f32's relative precision however close `x` is to +-1 (hostile
/// round 17 F01: `g = 0.9999999` was rounded to the f32 0.99999988, whose `1 -
/// g` is 19% larger, and the image read 19% high; `0.99999999` rounds to 1 in
/// f32 and was refused as outside (-1, 1)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct OpenUnit {
    /// The value, rounded to f32 (may be +-1 for values within 3e-8 of it).
    pub x: f32,
    /// `1 - x`, rounded once from the exact value.
    pub one_minus: f32,
    /// `1 + x`, rounded once from the exact value.
    pub one_plus: f32,
}

impl OpenUnit {
    /// `1 - x` and `1 + x` given in f64 (e.g. formed without cancellation).
    pub fn from_parts(x: f64, one_minus: f64, one_plus: f64) -> Self {
        Self {
            x: x as f32,
            one_minus: one_minus as f32,
            one_plus: one_plus as f32,
        }
    }
}

/// Checks that an anisotropy parameter lies in the open interval (-1, 1)
/// (in f64: the value as given) and keeps it as an [`OpenUnit`].
pub(crate) fn check_open_unit_f64(name: &'static str, value: f64) -> Result<OpenUnit, ParamError> {
    if value.is_finite() && value.abs() < 1.0 {
        Ok(OpenUnit::from_parts(value, 1.0 - value, 1.0 + value))
    } else {
        Err(ParamError {
            component: None,
            name,
            value: value.to_string(),
            problem: "must be in (-1, 1)".into(),
        })
    }
}

/// The direction with scattering cosine `c.mu` and azimuth `2 pi u_phi` about
/// `d_in`, in the frame [`Frame::from_z`]`(d_in)`.
///
/// Built as `d_in + (perp - d_in (1 - mu))` when `1 - mu <= 1 + mu` (and as
/// `-d_in + (perp + d_in (1 + mu))` otherwise), `perp = sin(theta) (cos(phi) s
/// + sin(phi) t)`: the small offset from `+-d_in` is formed from the sample's
/// own `1 -+ mu` and `sin(theta)` to a few ulps of itself, and the one final
/// addition rounds each component by at most `u |d_out_i|` (u = 2^-24), the
/// best an `f32` vector can do. Then `|d_in - d_out|^2 / 2` (what
/// [`Cosine::between`] returns) reproduces the sampled `1 - mu` to a relative
/// `2 u / |d_in - d_out|` plus a few ulps: 8e-4 at `1 - mu = 1e-8`, the width
/// of the g = 0.9999 lobe, 8e-5 at `1 - mu = 1e-6`. (Writing
/// `s x + t y + d_in mu` instead rounds `mu` itself and triples the bound.)
#[inline]
pub fn direction_from_cosine(d_in: Vec3, c: &CosineSample, u_phi: f32) -> Vec3 {
    let (sin_phi, cos_phi) = (2.0 * PI * u_phi).sin_cos();
    let frame = Frame::from_z(d_in);
    let perp = frame.s * (c.sin_theta * cos_phi) + frame.t * (c.sin_theta * sin_phi);
    if c.one_minus_mu <= c.one_plus_mu {
        frame.n + (perp - frame.n * c.one_minus_mu)
    } else {
        -frame.n + (perp + frame.n * c.one_plus_mu)
    }
}

/// The scattering cosine and the azimuth fraction `phi / (2 pi)` in [0, 1) of
/// `d_out` about `d_in` (the inverse of [`direction_from_cosine`]). The azimuth
/// is 0 where it is undefined (`d_out = +-d_in`).
#[inline]
pub fn cosine_and_azimuth(d_in: Vec3, d_out: Vec3) -> (f32, f32) {
    let local = Frame::from_z(d_in).to_local(d_out);
    let mu = local.z.clamp(-1.0, 1.0);
    let mut phi = local.y.atan2(local.x) * (0.5 * std::f32::consts::FRAC_1_PI);
    if phi < 0.0 {
        phi += 1.0;
    }
    // phi + 1 may round up to 1 for tiny negative angles; NaN (zero vector) -> 0.
    let phi = if phi.is_nan() {
        0.0
    } else {
        phi.clamp(0.0, ONE_MINUS_EPSILON)
    };
    (mu, phi)
}

/// Closed set of phase functions.
#[derive(Clone, Debug, PartialEq)]
pub enum PhaseFunction {
    /// 1 / (4 pi).
    Isotropic(Isotropic),
    /// 3 / (16 pi) (1 + mu^2).
    Rayleigh(Rayleigh),
    /// Henyey-Greenstein with mean cosine g in (-1, 1).
    HenyeyGreenstein(HenyeyGreenstein),
    /// Schlick's approximation in the physical form, k in (-1, 1), k > 0 forward.
    Schlick(Schlick),
    /// A convex combination of the single models.
    Mixture(Mixture),
}

impl Default for PhaseFunction {
    /// Isotropic.
    fn default() -> Self {
        Self::isotropic()
    }
}

impl From<Lobe> for PhaseFunction {
    fn from(lobe: Lobe) -> Self {
        match lobe {
            Lobe::Isotropic(p) => Self::Isotropic(p),
            Lobe::Rayleigh(p) => Self::Rayleigh(p),
            Lobe::HenyeyGreenstein(p) => Self::HenyeyGreenstein(p),
            Lobe::Schlick(p) => Self::Schlick(p),
        }
    }
}

impl PhaseFunction {
    /// The isotropic phase function 1 / (4 pi).
    pub fn isotropic() -> Self {
        Self::Isotropic(Isotropic)
    }

    /// The Rayleigh phase function 3 / (16 pi) (1 + mu^2).
    pub fn rayleigh() -> Self {
        Self::Rayleigh(Rayleigh)
    }

    /// Henyey-Greenstein with mean cosine `g`; rejects `|g| >= 1` and NaN.
    pub fn henyey_greenstein(g: impl Into<f64>) -> Result<Self, ParamError> {
        HenyeyGreenstein::new(g).map(Self::HenyeyGreenstein)
    }

    /// Schlick with parameter `k` (physical form, k > 0 forward); rejects
    /// `|k| >= 1` and NaN.
    pub fn schlick(k: impl Into<f64>) -> Result<Self, ParamError> {
        Schlick::new(k).map(Self::Schlick)
    }

    /// Schlick fitted to a Henyey-Greenstein `g` with `k = 1.5 g - 0.5 g^3`
    /// (see [`Schlick::from_g`]; the mean cosine is not exactly `g`).
    pub fn schlick_from_g(g: impl Into<f64>) -> Result<Self, ParamError> {
        Schlick::from_g(g).map(Self::Schlick)
    }

    /// A mixture of `(weight, lobe)` pairs (see [`Mixture::new`]).
    pub fn mixture(components: &[(f32, Lobe)]) -> Result<Self, ParamError> {
        Mixture::new(components).map(Self::Mixture)
    }

    /// Value per steradian for a scattering cosine `mu` in [-1, 1] (with
    /// `1 -+ mu` formed from `mu`: see [`Self::eval_cosine`] for sharp lobes).
    #[inline]
    pub fn eval_mu(&self, mu: f32) -> f32 {
        self.eval_cosine(&Cosine::from_mu(mu))
    }

    /// Value per steradian at a scattering cosine given with its `1 -+ mu`
    /// (the peaked models read `1 - mu` for a forward lobe and `1 + mu` for a
    /// backward one, so their value is as accurate as those).
    #[inline]
    pub fn eval_cosine(&self, c: &Cosine) -> f32 {
        match self {
            Self::Isotropic(p) => p.eval_cosine(c),
            Self::Rayleigh(p) => p.eval_cosine(c),
            Self::HenyeyGreenstein(p) => p.eval_cosine(c),
            Self::Schlick(p) => p.eval_cosine(c),
            Self::Mixture(p) => p.eval_cosine(c),
        }
    }

    /// Samples a scattering cosine from one uniform number `u` in [0, 1) by the
    /// inverse CDF (mixtures: the component is chosen with `u`, which is then
    /// rescaled and reused).
    #[inline]
    pub fn sample_mu(&self, u: f32) -> f32 {
        self.sample_cosine(u).mu
    }

    /// Like [`Self::sample_mu`] but also returns `1 -+ mu`, `sin(theta)` and
    /// the value (for mixtures the whole mixture's value).
    #[inline]
    pub fn sample_cosine(&self, u: f32) -> CosineSample {
        match self {
            Self::Isotropic(p) => p.sample_cosine(u),
            Self::Rayleigh(p) => p.sample_cosine(u),
            Self::HenyeyGreenstein(p) => p.sample_cosine(u),
            Self::Schlick(p) => p.sample_cosine(u),
            Self::Mixture(p) => p.sample_cosine(u),
        }
    }

    /// Value per steradian for propagation directions `d_in` (before) and
    /// `d_out` (after); `mu = dot(d_in, d_out)`, with `1 -+ mu` formed as
    /// `|d_in -+ d_out|^2 / 2` ([`Cosine::between`]), so that a sharp lobe
    /// (g = 0.9999: `1 - mu ~ 1e-8`, below the `f32` spacing of `mu` near 1)
    /// is evaluated to a few ulps of `1 - mu` rather than of `mu`.
    #[inline]
    pub fn eval(&self, d_in: Vec3, d_out: Vec3) -> f32 {
        match self {
            Self::Isotropic(_) => INV_4PI,
            _ => self.eval_cosine(&Cosine::between(d_in, d_out)),
        }
    }

    /// Sampling density of `d_out` given `d_in`, per steradian. Every model is
    /// sampled exactly, so this equals [`Self::eval`] (for mixtures it is the
    /// whole mixture's density, not a component's).
    #[inline]
    pub fn pdf(&self, d_in: Vec3, d_out: Vec3) -> f32 {
        self.eval(d_in, d_out)
    }

    /// Value and pdf together (computed once).
    #[inline]
    pub fn eval_pdf(&self, d_in: Vec3, d_out: Vec3) -> (f32, f32) {
        let p = self.eval(d_in, d_out);
        (p, p)
    }

    /// Samples `d_out` given `d_in` from two uniform numbers in [0, 1): `u.x`
    /// for the cosine (and the mixture component), `u.y` for the azimuth.
    #[inline]
    pub fn sample(&self, d_in: Vec3, u: Vec2) -> PhaseSample {
        let c = self.sample_cosine(u.x);
        PhaseSample {
            d_out: direction_from_cosine(d_in, &c, u.y),
            value: c.value,
            pdf: c.value,
        }
    }

    /// The uniform numbers `u` that [`Self::sample`] maps to `d_out` (up to
    /// round-off), or `None` where no single inverse exists (mixtures). The
    /// azimuth part is 0 where it is undefined (`d_out = +-d_in`).
    pub fn invert(&self, d_in: Vec3, d_out: Vec3) -> Option<Vec2> {
        let (mu, u_phi) = cosine_and_azimuth(d_in, d_out);
        let u_mu = match self {
            Self::Isotropic(p) => p.cdf(mu),
            Self::Rayleigh(p) => p.cdf(mu),
            Self::HenyeyGreenstein(p) => p.cdf(mu),
            Self::Schlick(p) => p.cdf(mu),
            Self::Mixture(_) => return None,
        };
        Some(Vec2::new(u_mu, u_phi))
    }

    /// The mean cosine `g = E[mu]` (exact, from the closed forms).
    pub fn mean_cosine(&self) -> f32 {
        match self {
            Self::Isotropic(p) => p.mean_cosine(),
            Self::Rayleigh(p) => p.mean_cosine(),
            Self::HenyeyGreenstein(p) => p.mean_cosine(),
            Self::Schlick(p) => p.mean_cosine(),
            Self::Mixture(p) => p.mean_cosine(),
        }
    }
}
