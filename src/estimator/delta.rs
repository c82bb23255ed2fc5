//! Delta (Woodcock) tracking in heterogeneous media: grey, and with a hero
//! channel in chromatic media.
//!
//! Woodcock, Murphy, Hemmings, Longworth 1965, "Techniques used in the GEM code
//! for Monte Carlo neutronics calculations"; survey: Novak, Georgiev, Hanika,
//! Jarosz 2018, "Monte Carlo methods for volumetric light transport
//! simulation", section 5.
//!
//! - **Estimates:** a free-flight distance with density `sigma_t(t) T(t)`
//!   (weight exactly 1), and, as a transmittance estimator, the 0/1
//!   track-length estimate `1{no real collision before t_max}` of `T`.
//! - **Bias:** none if `sigma_maj >= sigma_t` everywhere (violations are counted).
//! - **Cost:** about `tau_maj` tentative collisions when nothing is hit
//!   (one density lookup each), fewer when it stops at the first real
//!   collision; variance `T (1 - T)` as a transmittance estimator.

use super::tracking::track;
use super::{FreeFlight, MediumStats};
use crate::math::Rgb;
use crate::medium::DensityField;
use crate::medium::heterogeneous::{Heterogeneous, LocalRay};
use crate::sampling::Sampler;

/// Delta-tracking free flight over `[ta, tb]` of the local ray (grey medium:
/// uses channel 0's coefficient).
pub fn free_flight_grey<D: DensityField>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> FreeFlight {
    grey::<D, false>(het, field, lr, ta, tb, sampler, stats).0
}

/// [`free_flight_grey`] with the light ratio of an escape (1 on a
/// collision) for null-scattering MIS ([`super::nsmis`]): the product of
/// `sigma_maj / (sigma_maj - sigma_t)` over the null collisions, the ratio of
/// ratio tracking's pdf of the same tentative collisions to this flight's.
pub fn free_flight_grey_nsmis<D: DensityField>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> (FreeFlight, Rgb) {
    let (ff, light) = grey::<D, true>(het, field, lr, ta, tb, sampler, stats);
    (ff, Rgb::splat(light))
}

#[inline(always)]
fn grey<D: DensityField, const LIGHT: bool>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> (FreeFlight, f32) {
    let mut light = 1.0f32;
    let k = het.k_t().x;
    let grid = het.majorant();
    let (mut lookups, mut nulls, mut viol) = (0u64, 0u64, 0u64);
    let hit = track(
        grid,
        lr,
        ta,
        tb,
        |c| grid.max[c] * k,
        sampler,
        |c, s| {
            let rho = field.density(c.p);
            lookups += 1;
            let sigma_t = rho * k;
            if sigma_t > c.sigma_maj {
                viol += 1;
            }
            if s.next_f32() * c.sigma_maj < sigma_t {
                Some((c.t, rho))
            } else {
                nulls += 1;
                if LIGHT {
                    let p_null = (1.0 - sigma_t / c.sigma_maj).clamp(0.0, 1.0);
                    light = (light / p_null).min(RESCALE_ABOVE);
                }
                None
            }
        },
    );
    stats.add_tracking_walk(lookups, nulls, viol);
    match hit {
        Some((t, rho)) => {
            stats.real_collisions += 1;
            (
                FreeFlight::Collision {
                    t,
                    weight: Rgb::ONE,
                    pdf_ratio: Rgb::ONE,
                    sigma_a: het.k_a() * rho,
                    sigma_s: het.k_s() * rho,
                },
                1.0,
            )
        }
        None => (FreeFlight::CLEAR, light),
    }
}

/// Joint rescaling threshold: `weight` and `pdf_ratio` share a scale (see
/// [`FreeFlight`]), so both are divided by the largest ratio when it would
/// leave `f32` range after many improbable hero-null events.
const RESCALE_ABOVE: f32 = 1e30;

/// Hero-channel delta-tracking free flight over `[ta, tb]` of the local ray in
/// a chromatic medium (see the module docs). `hero` in 0..3.
#[allow(clippy::too_many_arguments)]
pub fn free_flight_hero<D: DensityField>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    hero: usize,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> FreeFlight {
    hero_flight::<D, false>(het, field, lr, ta, tb, hero, sampler, stats).0
}

/// [`free_flight_hero`] with the light ratio of an escape (1 on a
/// collision) for null-scattering MIS: ratio tracking's pdf of the same
/// tentative collisions (channel-independent under the shared max-channel
/// majorant) over the hero's, `prod 1 / (1 - p_real,h)` over the nulls,
/// rescaled jointly with the weight and the pdf ratio.
#[allow(clippy::too_many_arguments)]
pub fn free_flight_hero_nsmis<D: DensityField>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    hero: usize,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> (FreeFlight, Rgb) {
    hero_flight::<D, true>(het, field, lr, ta, tb, hero, sampler, stats)
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn hero_flight<D: DensityField, const LIGHT: bool>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    hero: usize,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> (FreeFlight, Rgb) {
    let mut light = 1.0f32;
    let k_t = het.k_t();
    let k_max = het.k_t_max();
    let grid = het.majorant();
    let (mut lookups, mut nulls, mut viol) = (0u64, 0u64, 0u64);
    let mut weight = Rgb::ONE;
    let mut ratio = Rgb::ONE;
    let hit = track(
        grid,
        lr,
        ta,
        tb,
        |c| grid.max[c] * k_max,
        sampler,
        |c, s| {
            let rho = field.density(c.p);
            lookups += 1;
            let inv_maj = 1.0 / c.sigma_maj;
            let f_real = k_t * (rho * inv_maj);
            if f_real.max_element() > 1.0 {
                viol += 1;
            }
            let p_real = f_real.clamp(Rgb::ZERO, Rgb::ONE);
            let ph = p_real[hero];
            if s.next_f32() < ph {
                weight *= f_real / ph;
                ratio *= p_real / ph;
                Some((c.t, rho))
            } else {
                nulls += 1;
                let p_null = Rgb::ONE - p_real;
                let pn = p_null[hero];
                weight *= (Rgb::ONE - f_real) / pn;
                ratio *= p_null / pn;
                if LIGHT {
                    light /= pn;
                }
                let m = ratio.max_element().max(if LIGHT { light } else { 0.0 });
                if m > RESCALE_ABOVE {
                    let k = 1.0 / m;
                    weight *= k;
                    ratio *= k;
                    light *= k;
                }
                None
            }
        },
    );
    stats.add_tracking_walk(lookups, nulls, viol);
    match hit {
        Some((t, rho)) => {
            stats.real_collisions += 1;
            (
                FreeFlight::Collision {
                    t,
                    weight,
                    pdf_ratio: ratio,
                    sigma_a: het.k_a() * rho,
                    sigma_s: het.k_s() * rho,
                },
                Rgb::ONE,
            )
        }
        None => (
            FreeFlight::Escaped {
                weight,
                pdf_ratio: ratio,
            },
            Rgb::splat(light),
        ),
    }
}
