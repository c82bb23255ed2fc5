//! Null-scattering MIS between next-event estimation and unidirectional
//! paths that reach emitters through null collisions.
//!
//! Miller, Georgiev, Jarosz 2019, "A null-scattering path integral
//! formulation of light transport" (ACM TOG 38(4)), section 7; pbrt-v4's
//! VolPathIntegrator keeps the same "rescaled path probabilities" as `r_u`
//! (unidirectional) and `r_l` (light sampling).
//!
//! **The two strategies.** From a scattering vertex `x` a light is reached
//! either by *next-event estimation* (a direction from the light's
//! solid-angle density `p_light`, the transmittance by ratio tracking: every
//! tentative collision null) or by the *unidirectional* continuation (a
//! direction from the phase function or BSDF, density `p_scatter`, then delta
//! tracking that happens to choose "null" at every tentative collision). In
//! the null-scattering path space both produce the same kind of path, a
//! direction and a sequence of null vertices; their pdfs differ by the
//! direction density and by the null probabilities the unidirectional
//! strategy pays: for hero channel `k`, with `N_k = prod_i (1 -
//! sigma_t,k(x_i) / sigma_maj)^+` over the null vertices and `T_k` the
//! closed-form transmittance of homogeneous segments (and of the control part
//! of decomposition tracking, see [`crate::estimator::nsmis`]),
//!
//! - `p_light,k = P_k p_light T_k`, `p_uni,k = P_k p_scatter T_k N_k`,
//!
//! where `P_k` is the pdf of the path up to `x` (common factors of the
//! tentative collisions left out). The estimator is the balance heuristic
//! over both strategies and the three hero channels (one-sample over the
//! hero, one sample of each strategy): a path's contribution `f_c` is
//! divided by `mean_k(p_light,k + p_uni,k)`. With `beta_c = f_c / mean_k
//! p_uni,k` as the path tracer carries it ([`super::volpath`]) and `r_k` the
//! path's pdf ratios at `x` (mean 1):
//!
//! - **next-event estimate** ([`nee_weight`]): `value_c * w_l` with
//!   `w_l = mean_k(r_k l_k p_light) / mean_k(r_k (l_k p_light + u_k
//!   p_scatter))`, `l_k = T_k`, `u_k = T_k N_k` from the shadow ray's own
//!   tentative collisions, and `value_c = f T_c L / p_light` (the ratio
//!   tracking estimate `T_c = T_c N_c`, unclamped);
//! - **emission found by the continuation** ([`unidirectional_weight`]):
//!   `beta_c L_e w_u` with `w_u = mean(r) / (mean(r) + mean(r_l))`, where
//!   `r_l` starts at `r / p_scatter` at the vertex, is multiplied by each
//!   free flight's light ratio (`p_light / q` of the segment, e.g. `prod 1 /
//!   (1 - sigma_t,h / sigma_maj)` for hero delta tracking) over the same `d`
//!   as `r` ([`LightRatio::add_flight`]), and by `p_light` of the point
//!   reached.
//!
//! Evaluated on the same path the two weights sum to 1 (tested pointwise,
//! `tests/null_scattering_mis.rs`): the heuristic is the balance heuristic,
//! not the power heuristic of the direction-only MIS (pbrt-v4 uses the
//! balance heuristic too). When a medium is thin or its majorant loose, the
//! null probabilities are near 1 and the continuation takes a large share of
//! lights seen through the medium; through a homogeneous medium (`N = 1`) the
//! weights reduce to the balance heuristic on the direction pdfs.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use crate::estimator::nsmis::TrackedTransmittance;
use crate::math::Rgb;

/// How next-event estimation is weighted against emission found by the
/// path's own sampling.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NeeMis {
    /// The power heuristic on the direction pdfs only; each strategy
    /// estimates the transmittance by itself (the scene's transmittance
    /// estimator for shadow rays).
    #[default]
    Direction,
    /// Null-scattering MIS (module docs): the balance heuristic over the
    /// full null-scattering path pdfs; shadow rays use the estimate paired
    /// with the free-flight estimator (ratio tracking for delta tracking,
    /// residual ratio tracking with the minimum control for decomposition
    /// tracking, the closed form in homogeneous media), whatever
    /// `transmittance` says.
    NullScattering,
}

impl NeeMis {
    /// Every value, for CLI help.
    pub const NAMES: [&'static str; 2] = ["direction", "null-scattering"];

    /// Parses "direction" or "null-scattering".
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "direction" => Some(NeeMis::Direction),
            "null-scattering" => Some(NeeMis::NullScattering),
            _ => None,
        }
    }

    /// The name accepted by [`Self::from_name`].
    pub fn name(&self) -> &'static str {
        match self {
            NeeMis::Direction => "direction",
            NeeMis::NullScattering => "null-scattering",
        }
    }
}

/// Mean of the three channels.
#[inline]
fn mean(v: Rgb) -> f32 {
    (v.x + v.y + v.z) * (1.0 / 3.0)
}

/// The next-event estimate's weight (module docs) for a path with pdf
/// ratios `r` at the vertex, a light sample of density `light_pdf`, the
/// vertex's density `scatter_pdf` of the same direction, and the shadow
/// ray's strategy pdfs `tracked`. 1 for delta lights.
pub fn nee_weight(
    r: Rgb,
    light_pdf: f32,
    scatter_pdf: f32,
    is_delta: bool,
    tracked: &TrackedTransmittance,
) -> f32 {
    if is_delta {
        return 1.0;
    }
    let num = mean(r * tracked.light) * light_pdf;
    let den = num + mean(r * tracked.uni) * scatter_pdf;
    if den > 0.0 && den.is_finite() {
        num / den
    } else if num > 0.0 {
        // Overflow of both terms: the larger one decides.
        1.0
    } else {
        0.0
    }
}

/// The weight of emission reached by the continuation of a vertex (module
/// docs): `r` the path's pdf ratios now (mean 1), `r_l` the light
/// strategy's ratios accumulated since the vertex ([`LightRatio`]), and
/// `light_pdf` the light's selection times solid-angle density of the
/// point reached, seen from the vertex.
pub fn unidirectional_weight(r: Rgb, r_l: Rgb, light_pdf: f32) -> f32 {
    if !(light_pdf > 0.0) {
        return 1.0;
    }
    let u = mean(r);
    let l = mean(r_l) * light_pdf;
    if !(l.is_finite()) {
        return 0.0;
    }
    let den = u + l;
    if den > 0.0 { u / den } else { 0.0 }
}

/// The light strategy's pdf ratios along the continuation of the last
/// vertex: `r / p_scatter` at the vertex, times each free flight's light
/// ratio over the flight's `d` (the same `d` as the path's `r`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightRatio(pub Rgb);

impl LightRatio {
    /// At a vertex with pdf ratios `r` whose continuation was sampled with
    /// density `scatter_pdf` > 0.
    #[inline]
    pub fn at_vertex(r: Rgb, scatter_pdf: f32) -> Self {
        LightRatio(r / scatter_pdf)
    }

    /// Folds in a flight's `light_ratio`, `d` being the mean of the path's
    /// `r` (before the flight) times the flight's pdf ratio.
    #[inline]
    pub fn add_flight(&mut self, light_ratio: Rgb, d: f32) {
        self.0 = (self.0 * (light_ratio / d)).min(Rgb::splat(f32::MAX));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_of_the_two_strategies_sum_to_one_in_grey_media() {
        // One direction, null vertices with sigma_n / sigma_maj = 0.9, 0.6.
        let (p_light, p_scatter) = (0.7f32, 0.2f32);
        let n = 0.9f32 * 0.6;
        let tracked = TrackedTransmittance {
            tr: Rgb::splat(n),
            light: Rgb::ONE,
            uni: Rgb::splat(n),
        };
        let w_l = nee_weight(Rgb::ONE, p_light, p_scatter, false, &tracked);
        let mut r_l = LightRatio::at_vertex(Rgb::ONE, p_scatter);
        r_l.add_flight(Rgb::splat(1.0 / n), 1.0);
        let w_u = unidirectional_weight(Rgb::ONE, r_l.0, p_light);
        assert!((w_l + w_u - 1.0).abs() < 1e-6, "{w_l} + {w_u}");
    }

    #[test]
    fn names_round_trip() {
        for n in NeeMis::NAMES {
            assert_eq!(NeeMis::from_name(n).unwrap().name(), n);
        }
        assert!(NeeMis::from_name("power").is_none());
    }
}
