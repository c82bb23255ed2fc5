//! Decomposition tracking: free flights in heterogeneous media split into a
//! homogeneous control part sampled in closed form and a residual part
//! tracked against its own majorant.
//!
//! Kutz, Habel, Li, Novak 2017, "Spectral and decomposition tracking for
//! rendering heterogeneous volumes" (ACM TOG 36(4)), section 5.
//!
//! - **The decomposition.** In each majorant cell the extinction is written
//!   `sigma_t = sigma_c + sigma_r` with the control `sigma_c = k_t rho_min`
//!   (the cell's lower density bound, [`crate::medium::MajorantGrid::min`],
//!   constant over the cell) and the residual `sigma_r = k_t (rho - rho_min)
//!   >= 0`, bounded by the residual majorant `k_t,max (rho_max - rho_min)`.
//!   A collision of the medium is a collision of either part, so the first
//!   collision is the earlier of the two parts' first collisions: the
//!   control's is sampled in closed form (one exponential per cell, no
//!   density lookup), the residual's by delta tracking of `sigma_r` against
//!   its majorant (one lookup per tentative collision). See
//!   [`super::tracking::track_decomposed`].
//! - **The two kinds of real collision.** Each part is a medium of its own,
//!   with its own absorption and scattering: a control collision absorbs or
//!   scatters with the control's albedo `sigma_s,c / sigma_t,c`, a residual
//!   one with the residual's `sigma_s,r / sigma_t,r`, and the pdf of "a real
//!   collision at `t`" is `(sigma_c + sigma_r) T = sigma_t T`, so the
//!   estimator is analog (weight 1 in grey media). The collision reports the
//!   coefficients *of the part it hit* (`sigma_a,s` of the control,
//!   `k_{a,s} rho_min`, or of the residual, `k_{a,s} (rho - rho_min)`), whose
//!   ratios the integrator uses. voltrace's heterogeneous media have one
//!   albedo per channel (coefficients per unit density), so the two parts'
//!   albedos coincide; what matters is that a control collision needs no
//!   lookup to know it.
//! - **Chromatic media** use the path's hero channel (path-level spectral
//!   MIS, [`crate::integrator::volpath`]): the control with the hero's
//!   `k_t,h rho_min`, residual tentative collisions real with the hero's
//!   probability `sigma_r,h / sigma_rmaj`. The returned pdf ratio of channel
//!   k is the product of `(1 - p_r,k) / (1 - p_r,h)` over residual null
//!   collisions, `p_r,k / p_r,h` at a residual collision, and the control's
//!   `e^{-(k_t,k - k_t,h) tau_min}` (times `k_t,k / k_t,h` at a control
//!   collision), formed with exponent differences (REFERENCE hard case 5);
//!   the weight is the same with unclamped probabilities (equal to the ratio
//!   while the majorant holds).
//! - **Bias:** none if `rho_min <= rho <= rho_max` in every cell (a density
//!   above the residual majorant is counted as a violation).
//! - **Cost:** about `tau_residual = int sigma_rmaj dt` lookups at most, and
//!   fewer when the control collides first: in a dense medium whose density
//!   stays near the cell minimum most flights end at a control collision
//!   after few or no lookups. With a zero minimum (empty corners, a global
//!   majorant over a field with holes) it is delta tracking.
//! - **Null-scattering MIS.** The `_nsmis` variants also return the light
//!   ratio of an escape (`p_light / q`, see
//!   [`super::nsmis`]): the paired shadow-ray estimator is residual ratio
//!   tracking with the same (minimum) control, whose "pdf" of the same
//!   residual tentative collisions is channel-independent up to the control
//!   transmittance `e^{-k_t,k tau_min}`.

use super::tracking::{Decomposed, track_decomposed};
use super::{FreeFlight, MediumStats};
use crate::math::Rgb;
use crate::medium::DensityField;
use crate::medium::heterogeneous::{Heterogeneous, LocalRay};
use crate::sampling::Sampler;

/// Joint rescaling threshold of weight, pdf ratio and light ratio (they
/// share a scale), as in [`super::delta`].
const RESCALE_ABOVE: f32 = 1e30;

/// Largest exponent of a control ratio (a sampled outcome has
/// `k_t,h tau_min` of order 17 at most; this guards improbable ones).
const MAX_EXPONENT: f64 = 60.0;

/// Grey decomposition-tracking free flight over `[ta, tb]` of the local ray
/// (weight and pdf ratio exactly 1).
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

/// [`free_flight_grey`] with the light ratio of an escape (1 on a collision):
/// the product of `1 / (1 - sigma_r / sigma_rmaj)` over the residual null
/// collisions.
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
    let k = het.k_t().x;
    let grid = het.majorant();
    let (mut lookups, mut nulls, mut viol) = (0u64, 0u64, 0u64);
    let mut light = 1.0f32;
    let end = track_decomposed(
        grid,
        lr,
        ta,
        tb,
        &grid.min,
        k,
        |c| (grid.max[c] - grid.min[c]).max(0.0) * k,
        sampler,
        |c, s| {
            let rho = field.density(c.p);
            lookups += 1;
            let resid = (rho - grid.min[c.cell]) * k;
            if resid > c.sigma_maj {
                viol += 1;
            }
            if s.next_f32() * c.sigma_maj < resid {
                Some((c.t, rho - grid.min[c.cell]))
            } else {
                nulls += 1;
                if LIGHT {
                    let p_null = (1.0 - resid / c.sigma_maj).clamp(0.0, 1.0);
                    light = (light / p_null).min(RESCALE_ABOVE);
                }
                None
            }
        },
    );
    stats.density_lookups += lookups;
    stats.null_collisions += nulls;
    stats.majorant_violations += viol;
    stats.tentative_collisions += lookups;
    match end {
        Decomposed::Control { t, cell, .. } => {
            stats.tentative_collisions += 1;
            stats.real_collisions += 1;
            (collision(het, t, grid.min[cell], Rgb::ONE, Rgb::ONE), 1.0)
        }
        Decomposed::Residual { r: (t, resid), .. } => {
            stats.real_collisions += 1;
            (collision(het, t, resid, Rgb::ONE, Rgb::ONE), 1.0)
        }
        Decomposed::Escaped { .. } => (FreeFlight::CLEAR, light),
    }
}

/// A real collision at `t` with the part of density `rho_part` (the cell
/// minimum for the control, `rho - rho_min` for the residual).
#[inline]
fn collision(het: &Heterogeneous, t: f32, rho_part: f32, weight: Rgb, ratio: Rgb) -> FreeFlight {
    FreeFlight::Collision {
        t,
        weight,
        pdf_ratio: ratio,
        sigma_a: het.k_a() * rho_part,
        sigma_s: het.k_s() * rho_part,
    }
}

/// Hero-channel decomposition-tracking free flight in a chromatic medium
/// (see the module docs). `hero` in 0..3.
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
/// collision): `e^{-(k_t,k - k_t,h) tau_min}` over the product of the hero's
/// residual null probabilities.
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
    let k_t = het.k_t();
    let k_max = het.k_t_max();
    let k_h = k_t[hero];
    let grid = het.majorant();
    let (mut lookups, mut nulls, mut viol) = (0u64, 0u64, 0u64);
    let mut weight = Rgb::ONE;
    let mut ratio = Rgb::ONE;
    let mut light = 1.0f32;
    let end = track_decomposed(
        grid,
        lr,
        ta,
        tb,
        &grid.min,
        k_h,
        |c| (grid.max[c] - grid.min[c]).max(0.0) * k_max,
        sampler,
        |c, s| {
            let rho = field.density(c.p);
            lookups += 1;
            let resid = rho - grid.min[c.cell];
            let f_real = k_t * (resid / c.sigma_maj);
            if f_real.max_element() > 1.0 {
                viol += 1;
            }
            let p_real = f_real.clamp(Rgb::ZERO, Rgb::ONE);
            let ph = p_real[hero];
            if s.next_f32() < ph {
                weight *= f_real / ph;
                ratio *= p_real / ph;
                Some((c.t, resid))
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
    stats.density_lookups += lookups;
    stats.null_collisions += nulls;
    stats.majorant_violations += viol;
    stats.tentative_collisions += lookups;
    // The control part's ratio e^{-(k_k - k_h) tau_min} per channel.
    let control_ratio = |tau_min: f64| {
        let r = |k: usize| {
            if k == hero {
                1.0
            } else {
                let e = (-(k_t[k] as f64 - k_h as f64) * tau_min).min(MAX_EXPONENT);
                e.exp().min(1e30) as f32
            }
        };
        Rgb::new(r(0), r(1), r(2))
    };
    match end {
        Decomposed::Control {
            t,
            cell,
            control_depth,
        } => {
            stats.tentative_collisions += 1;
            stats.real_collisions += 1;
            let c = control_ratio(control_depth) * (k_t / k_h);
            (
                collision(het, t, grid.min[cell], weight * c, ratio * c),
                Rgb::ONE,
            )
        }
        Decomposed::Residual {
            r: (t, resid),
            control_depth,
        } => {
            stats.real_collisions += 1;
            let c = control_ratio(control_depth);
            (collision(het, t, resid, weight * c, ratio * c), Rgb::ONE)
        }
        Decomposed::Escaped { control_depth } => {
            let c = control_ratio(control_depth);
            (
                FreeFlight::Escaped {
                    weight: weight * c,
                    pdf_ratio: ratio * c,
                },
                c * light,
            )
        }
    }
}
