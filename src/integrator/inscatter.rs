//! Direct light scattered along a ray segment in a medium: where the
//! next-event estimates of medium vertices are taken (`distance_sampling`).
//!
//! The light scattered once toward the ray origin from a segment `[0, t_e)`
//! of a ray in a medium is `I = int_0^{t_e} T(0, t) sigma_s(t) L_d(x(t)) dt`,
//! with `L_d(x)` the next-event integrand at `x` (phase function, shadow
//! transmittance, light). voltrace estimates it with one of three distance
//! strategies, for single scattering (camera rays) and for the next-event
//! estimate of every medium vertex alike (every segment of a path):
//!
//! - **`transmittance`** (the default): at the free-flight collision, whose
//!   density is the free-flight pdf. In heterogeneous media this is the only
//!   choice whose pdf is unknown (delta tracking samples `sigma_t T` without
//!   knowing `T`), which is why it cannot enter an MIS there.
//! - **`equiangular`**: a light and a point `y` on it are chosen first (as
//!   next-event estimation chooses them), then `t` by equiangular sampling
//!   toward `y` over the segment (Kulla and Fajardo 2012,
//!   [`crate::estimator::equiangular`]), and the estimate `T(0, t) sigma_s(t)
//!   L_d(x(t) -> y) / (p_light p_eq(t))` is taken there. Directional and
//!   environment lights have no point: for them the transmittance strategy
//!   is kept with weight 1.
//! - **`mis`**: both, one sample each, combined by the **balance heuristic**
//!   on the distance pdfs (the light pick's probability is common to both
//!   strategies and cancels).
//!
//! **Homogeneous media.** The transmittance strategy is the path's own
//! free-flight collision, and both pdfs are in closed form: `p_eq(t)` and the
//! collision density. On a chromatic medium the free flight is one hero
//! channel's exponential under path-level spectral MIS, so the partner of
//! equiangular sampling is the mixture over heroes with the path's pdf
//! ratios `r` (before the flight): `p_tr(t) = mean_k r_k sigma_t,k
//! e^{-sigma_t,k t}` ([`collision_pdf`], in `f64` so that no channel's
//! `e^{-87}` underflows to a 0/0). The equiangular estimate is then
//! `beta T_c(0, t) sigma_s,c L_d,c / (p_eq + p_tr)` and the collision's
//! next-event estimate gets the weight `p_tr / (p_eq + p_tr)`
//! ([`transmittance_weight`]): together the balance heuristic over the
//! equiangular technique and the three hero techniques. `T` and `p_tr` use
//! `exp` of (negative) exponents directly; nothing cancels, since both pdfs
//! are sub-densities on the segment (no normalisation by `1 - e^{-tau}`,
//! which would need `expm1` for thin media).
//!
//! **Heterogeneous media.** The transmittance strategy becomes majorant
//! sampling, `p_maj(t) = sigma_maj e^{-tau_maj}` in closed form
//! ([`crate::estimator::majorant_distance`]), and the transmittance
//! `T(0, t)` is *estimated* by the scene's transmittance estimator (ratio
//! tracking by default) with fresh random numbers, so the estimate
//! `T_hat(0, t) sigma_s(t) L_d / p(t)` is unbiased: conditioned on `t`,
//! `E[T_hat] = T` and `L_d` is estimated independently. The path's
//! delta-tracked collision then makes no next-event estimate (it still
//! scatters the path and collects emission) for lights with a point. With
//! `mis`, one majorant sample and one equiangular sample are taken, weighted
//! by the balance heuristic `p_s / (p_maj + p_eq)`. Lights without a point
//! (directional, environment) take their next-event estimate at the path's
//! delta-tracked collision with weight 1, as under `transmittance`: majorant
//! sampling served them badly (its estimate `T_hat / e^{-tau_maj}` is
//! heavy-tailed where the majorant is loose or the medium chromatic), and
//! until 2026-12-24 it drew its distance with one `f32` number, which never
//! reached past a majorant optical depth of 16.6 (hostile round 6).
//!
//! Why it is unbiased: for every light pick and point `y`, and every `t`,
//! the distance weights of the strategies that can produce `(y, t)` sum to 1
//! (tested pointwise) and each strategy's estimate is its integrand over its
//! pdf; the light-vs-phase direction MIS at `x(t)` is unchanged (the
//! continuation of the path's real collision keeps the complementary weight,
//! which does not depend on where the next-event estimate was taken).
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "negated comparisons are NaN-safe: `!(a < b)` also rejects NaN"
)]

use super::Counters;
use super::nsmis::nee_weight;
use super::segment::MediumSegment;
use super::transport::{LightPick, NeeSample, ShadowEstimate, pick_light, sample_nee};
use crate::estimator::equiangular::Equiangular;
use crate::estimator::{self, majorant_distance};
use crate::math::{Ray, Rgb, Vec3};
use crate::medium::{Heterogeneous, Homogeneous, Medium};
use crate::sampling::Sampler;
use crate::scene::Scene;

/// Where next-event estimates of medium vertices are taken (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DistanceSampling {
    /// At the free-flight collision.
    #[default]
    Transmittance,
    /// At an equiangular-sampled distance toward a light point.
    Equiangular,
    /// Both, by the balance heuristic.
    Mis,
}

impl DistanceSampling {
    /// Every value, for CLI help.
    pub const NAMES: [&'static str; 3] = ["transmittance", "equiangular", "mis"];

    /// Parses "transmittance", "equiangular" or "mis".
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "transmittance" => Some(DistanceSampling::Transmittance),
            "equiangular" => Some(DistanceSampling::Equiangular),
            "mis" => Some(DistanceSampling::Mis),
            _ => None,
        }
    }

    /// The name accepted by [`Self::from_name`].
    pub fn name(&self) -> &'static str {
        match self {
            DistanceSampling::Transmittance => "transmittance",
            DistanceSampling::Equiangular => "equiangular",
            DistanceSampling::Mis => "mis",
        }
    }
}

/// How the direction of each next-event estimate is weighted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DirectionWeight {
    /// Power heuristic on the direction pdfs ([`NeeSample::direction_weight`]).
    Direction,
    /// Null-scattering MIS with these path pdf ratios at the point
    /// ([`nee_weight`]).
    NullScattering(Rgb),
}

impl DirectionWeight {
    fn shadow(&self) -> ShadowEstimate {
        match self {
            DirectionWeight::Direction => ShadowEstimate::Scene,
            DirectionWeight::NullScattering(_) => ShadowEstimate::NullScattering,
        }
    }

    /// The weight of `nee`.
    pub fn of(&self, nee: &NeeSample) -> f32 {
        match self {
            DirectionWeight::Direction => nee.direction_weight(),
            DirectionWeight::NullScattering(r) => nee_weight(
                *r,
                nee.light_pdf,
                nee.scatter_pdf,
                nee.is_delta,
                &nee.tracked,
            ),
        }
    }
}

/// `mean_k r_k sigma_t,k e^{-sigma_t,k t}` of a homogeneous medium: the
/// collision density at distance `t` of the path-level mixture over hero
/// channels with pdf ratios `r` (grey: `sigma_t e^{-sigma_t t}`).
pub fn collision_pdf(h: &Homogeneous, r: Rgb, t: f32) -> f64 {
    let s = h.sigma_t();
    let t = t as f64;
    let p = |k: usize| {
        let sk = s[k] as f64;
        if sk == 0.0 {
            0.0
        } else {
            r[k] as f64 * sk * (-sk * t).exp()
        }
    };
    (p(0) + p(1) + p(2)) / 3.0
}

/// The path's pdf ratios after a homogeneous flight collided at `t`, as the
/// free flight would have left them: `r_k p_k(t) / mean_j r_j p_j(t)`.
fn ratios_at(h: &Homogeneous, r: Rgb, t: f32) -> Rgb {
    let s = h.sigma_t();
    if s.x == s.y && s.y == s.z {
        return r;
    }
    let t = t as f64;
    // Relative to the smallest exponent, so that nothing underflows.
    let e_min = (s.min_element() as f64) * t;
    let q = |k: usize| {
        let sk = s[k] as f64;
        r[k] as f64 * sk * (-(sk * t - e_min)).exp()
    };
    let v = [q(0), q(1), q(2)];
    let m = (v[0] + v[1] + v[2]) / 3.0;
    if m > 0.0 && m.is_finite() {
        Rgb::new((v[0] / m) as f32, (v[1] / m) as f32, (v[2] / m) as f32)
    } else {
        r
    }
}

/// The distance weight of the transmittance strategy's next-event estimate
/// at the homogeneous free-flight collision `t` of `ray`'s segment `[0,
/// t_end)`, for the light `pick` and the path's pdf ratios `r` before the
/// flight (module docs): 1 for lights without points and under
/// `transmittance`; 0 under `equiangular`; `p_tr / (p_tr + p_eq)` under
/// `mis`.
#[allow(clippy::too_many_arguments)]
pub fn transmittance_weight(
    scene: &Scene,
    mode: DistanceSampling,
    h: &Homogeneous,
    ray: &Ray,
    t_end: f32,
    t: f32,
    r: Rgb,
    pick: &LightPick,
) -> f32 {
    let Some(y) = pick.point(scene) else {
        return 1.0;
    };
    match mode {
        DistanceSampling::Transmittance => 1.0,
        DistanceSampling::Equiangular => {
            if Equiangular::new(ray, y, 0.0, t_end).is_some() {
                0.0
            } else {
                1.0
            }
        }
        DistanceSampling::Mis => {
            let Some(eq) = Equiangular::new(ray, y, 0.0, t_end) else {
                return 1.0;
            };
            let p_tr = collision_pdf(h, r, t);
            let p_eq = eq.pdf(t) as f64;
            if p_tr + p_eq > 0.0 {
                (p_tr / (p_tr + p_eq)) as f32
            } else {
                1.0
            }
        }
    }
}

/// The distance weight of a majorant-sampled distance `t` on `[ta, tb)` in a
/// heterogeneous medium (see [`transmittance_weight`]), over its pdf: the
/// factor `w / p_maj(t)` that multiplies the integrand, 0 when not used.
#[allow(clippy::too_many_arguments)]
pub fn majorant_factor(
    scene: &Scene,
    mode: DistanceSampling,
    het: &Heterogeneous,
    ray: &Ray,
    ta: f32,
    tb: f32,
    t: f32,
    pick: &LightPick,
) -> f64 {
    let lr = het.local_ray(ray);
    let p_maj = majorant_distance::pdf(het, &lr, ta, tb, t) as f64;
    if !(p_maj > 0.0) {
        return 0.0;
    }
    let eq = pick
        .point(scene)
        .and_then(|y| Equiangular::new(ray, y, ta, tb));
    match (mode, eq) {
        // Lights without a point take their estimate at the path's
        // collision (module docs).
        (_, None) | (DistanceSampling::Equiangular, Some(_)) => 0.0,
        (DistanceSampling::Transmittance, Some(_)) => 1.0 / p_maj,
        (DistanceSampling::Mis, Some(eq)) => 1.0 / (p_maj + eq.pdf(t) as f64),
    }
}

/// The equiangular strategy's factor `w / p_eq(t)` in a heterogeneous
/// medium: `1 / p_eq` under `equiangular`, `1 / (p_eq + p_maj)` under `mis`.
#[allow(clippy::too_many_arguments)]
pub fn equiangular_factor_heterogeneous(
    mode: DistanceSampling,
    het: &Heterogeneous,
    ray: &Ray,
    ta: f32,
    tb: f32,
    t: f32,
    eq: &Equiangular,
) -> f64 {
    let p_eq = eq.pdf(t) as f64;
    match mode {
        DistanceSampling::Mis => {
            let lr = het.local_ray(ray);
            1.0 / (p_eq + majorant_distance::pdf(het, &lr, ta, tb, t) as f64)
        }
        _ => 1.0 / p_eq,
    }
}

/// The equiangular strategy's factor in a homogeneous medium: `1 / p_eq`
/// under `equiangular`, `1 / (p_eq + p_tr)` under `mis` (path pdf ratios `r`
/// before the flight).
pub fn equiangular_factor_homogeneous(
    mode: DistanceSampling,
    h: &Homogeneous,
    r: Rgb,
    t: f32,
    eq: &Equiangular,
) -> f64 {
    let p_eq = eq.pdf(t) as f64;
    match mode {
        DistanceSampling::Mis => 1.0 / (p_eq + collision_pdf(h, r, t)),
        _ => 1.0 / p_eq,
    }
}

/// The next-event estimate at a medium point `x` toward `pick`, phase
/// function of medium `mid` with incoming direction `d_in`, direction
/// weight applied.
#[allow(clippy::too_many_arguments)]
fn nee_at(
    scene: &Scene,
    x: Vec3,
    mid: u32,
    d_in: Vec3,
    pick: &LightPick,
    weight: DirectionWeight,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    let phase = scene.media[mid as usize].phase();
    let Some(nee) = sample_nee(
        scene,
        x,
        None,
        Some(mid),
        true,
        pick,
        |d| {
            let (v, pdf) = phase.eval_pdf(d_in, d);
            (Rgb::splat(v), pdf)
        },
        weight.shadow(),
        sampler,
        counters,
    ) else {
        return Rgb::ZERO;
    };
    nee.value * weight.of(&nee)
}

/// The estimate of the direct light scattered along the medium segment
/// `seg` (`[0, t_end)` of its ray, [`MediumSegment`]) in medium `mid` by the equiangular strategy (and, in heterogeneous
/// media, the majorant strategy), not multiplied by the path's `beta`. `r`
/// are the path's pdf ratios before the segment's flight; `null_scattering`
/// selects null-scattering MIS for the direction weights. Returns 0 under
/// [`DistanceSampling::Transmittance`].
#[allow(clippy::too_many_arguments)]
pub fn segment(
    scene: &Scene,
    seg: &MediumSegment,
    mid: u32,
    r: Rgb,
    mode: DistanceSampling,
    null_scattering: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    if mode == DistanceSampling::Transmittance {
        return Rgb::ZERO;
    }
    match &scene.media[mid as usize] {
        Medium::Homogeneous(h) => homogeneous(
            scene,
            seg,
            mid,
            h,
            r,
            mode,
            null_scattering,
            sampler,
            counters,
        ),
        Medium::Heterogeneous(het) => heterogeneous(
            scene,
            seg,
            mid,
            het,
            r,
            mode,
            null_scattering,
            sampler,
            counters,
        ),
    }
}

#[allow(clippy::too_many_arguments)]
fn homogeneous(
    scene: &Scene,
    seg: &MediumSegment,
    mid: u32,
    h: &Homogeneous,
    r: Rgb,
    mode: DistanceSampling,
    null_scattering: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    let (ray, t_end) = (&seg.ray, seg.t_end);
    let Some(pick) = pick_light(scene, sampler) else {
        return Rgb::ZERO;
    };
    let u = sampler.next_f32();
    let Some(y) = pick.point(scene) else {
        return Rgb::ZERO;
    };
    let Some(eq) = Equiangular::new(ray, y, 0.0, t_end) else {
        return Rgb::ZERO;
    };
    let t = eq.sample(u);
    let factor = equiangular_factor_homogeneous(mode, h, r, t, &eq);
    if !(factor > 0.0 && factor.is_finite()) {
        return Rgb::ZERO;
    }
    let weight = if null_scattering {
        DirectionWeight::NullScattering(ratios_at(h, r, t))
    } else {
        DirectionWeight::Direction
    };
    let l_d = nee_at(
        scene,
        seg.point(&scene.geometry, t),
        mid,
        ray.d,
        &pick,
        weight,
        sampler,
        counters,
    );
    if l_d == Rgb::ZERO {
        return Rgb::ZERO;
    }
    // T_c(0, t) sigma_s,c, in f64.
    let st = h.sigma_t();
    let ts = |k: usize| {
        let e = (-(st[k] as f64) * t as f64).exp();
        (e * h.sigma_s[k] as f64 * factor) as f32
    };
    Rgb::new(ts(0), ts(1), ts(2)) * l_d
}

#[allow(clippy::too_many_arguments)]
fn heterogeneous(
    scene: &Scene,
    seg: &MediumSegment,
    mid: u32,
    het: &Heterogeneous,
    r: Rgb,
    mode: DistanceSampling,
    null_scattering: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    let (ray, t_end) = (&seg.ray, seg.t_end);
    let Some((lr, ta, tb)) = het.segment(ray, 0.0, t_end) else {
        return Rgb::ZERO;
    };
    // Grey media only under null-scattering MIS (the builder rejects
    // chromatic heterogeneous media with it): a grey flight leaves the path's
    // pdf ratios unchanged, so they are `r` at every point of the segment.
    let weight = if null_scattering {
        DirectionWeight::NullScattering(r)
    } else {
        DirectionWeight::Direction
    };
    let mut total = Rgb::ZERO;
    // The equiangular sample.
    if let Some(pick) = pick_light(scene, sampler) {
        let u = sampler.next_f32();
        if let Some(eq) = pick
            .point(scene)
            .and_then(|y| Equiangular::new(ray, y, ta, tb))
        {
            let t = eq.sample(u);
            let factor = equiangular_factor_heterogeneous(mode, het, ray, ta, tb, t, &eq);
            if factor > 0.0 && factor.is_finite() {
                total += inscattered(
                    scene, seg, ta, t, mid, &pick, weight, factor, sampler, counters,
                );
            }
        }
    }
    // The majorant sample: the partner of equiangular sampling under `mis`.
    if mode == DistanceSampling::Mis
        && let Some(t) = majorant_distance::sample(het, &lr, ta, tb, sampler)
        && let Some(pick) = pick_light(scene, sampler)
    {
        let factor = majorant_factor(scene, mode, het, ray, ta, tb, t, &pick);
        if factor > 0.0 && factor.is_finite() {
            total += inscattered(
                scene, seg, ta, t, mid, &pick, weight, factor, sampler, counters,
            );
        }
    }
    total
}

/// `T_hat(ta, t) sigma_s(x(t)) L_d(x(t)) * factor` in a heterogeneous
/// medium, the transmittance by the scene's estimator along `seg.ray`; `x(t)`
/// is [`MediumSegment::point`].
#[allow(clippy::too_many_arguments)]
fn inscattered(
    scene: &Scene,
    seg: &MediumSegment,
    ta: f32,
    t: f32,
    mid: u32,
    pick: &LightPick,
    weight: DirectionWeight,
    factor: f64,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    let m = &scene.media[mid as usize];
    let ray = &seg.ray;
    let x = seg.point(&scene.geometry, t);
    let stats = &mut counters.media[mid as usize];
    let (_, sigma_s) = m.sigma_a_s(x);
    stats.density_lookups += 1;
    if sigma_s == Rgb::ZERO {
        return Rgb::ZERO;
    }
    let tr = estimator::transmittance(scene.settings.transmittance, m, ray, ta, t, sampler, stats);
    if tr == Rgb::ZERO {
        return Rgb::ZERO;
    }
    let l_d = nee_at(scene, x, mid, ray.d, pick, weight, sampler, counters);
    tr * sigma_s * l_d * factor as f32
}
