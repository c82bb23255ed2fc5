//! Shadow-ray transmittance for null-scattering MIS: the transmittance
//! estimate of a segment together with the (relative) pdfs with which the
//! light strategy and the unidirectional strategy produce its tentative
//! collisions.
//!
//! Miller, Georgiev, Jarosz 2019, "A null-scattering path integral
//! formulation of light transport" (ACM TOG 38(4)), sections 5 and 7; pbrt-v4's
//! VolPathIntegrator carries the same quantities as `r_l` and `r_u`.
//!
//! In the null-scattering formulation a light path through a heterogeneous
//! medium is a sequence of tentative collisions sampled from the majorant.
//! Next-event estimation generates them by *ratio tracking* (every one is
//! null; its "pdf" is that of the tentative collisions alone,
//! `prod sigma_maj e^{-tau_maj}`, the same for every channel), the
//! unidirectional strategy by *delta tracking* (each one null with
//! probability `sigma_n,k / sigma_maj` for hero `k`). So, up to the factor
//! they share, the light strategy's pdf is `l_k = 1` and the unidirectional
//! one's `u_k = prod (sigma_n,k / sigma_maj)^+`, while the transmittance
//! estimate is `T_c = prod (1 - sigma_t,c / sigma_maj)` (unclamped, unbiased
//! even under a low majorant). Both strategies must walk the *same*
//! tentative-collision process for the weights to partition: each free-flight
//! estimator has its paired estimate here.
//!
//! | free flight | paired shadow estimate | `l_k` | `u_k / l_k` |
//! |---|---|---|---|
//! | homogeneous closed form | closed form `T_c = e^{-sigma_t,c d}` | `T_k` | 1 |
//! | `delta` (grey or hero) | ratio tracking, max-channel majorant | 1 | `prod (1 - sigma_t,k / sigma_maj)^+` |
//! | `decomposition` | residual ratio tracking with the minimum control | `e^{-k_t,k tau_min}` | `prod (1 - sigma_r,k / sigma_rmaj)^+` |
//!
//! In a homogeneous segment (majorant = extinction, no null collisions) the
//! closed form stands for ratio tracking's 0/1 estimate averaged over its
//! tentative collisions, and both strategies' pdfs carry the same `T_k`
//! (pbrt-v4's spectral majorant does the same); likewise the control part of
//! decomposition tracking. The estimates are products over the segments of
//! a shadow ray ([`crate::integrator::transport`]).

use super::tracking::{Event, track, track_cells};
use super::weight::{LazyControl, RunningWeight};
use super::{FreeFlightEstimator, MediumStats, closed_form};
use crate::math::{Ray, Rgb};
use crate::medium::heterogeneous::{Heterogeneous, LocalRay};
use crate::medium::{DensityField, Medium};
use crate::sampling::Sampler;
use crate::with_density;

/// A transmittance estimate with the two strategies' relative pdfs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedTransmittance {
    /// The transmittance estimate per channel (unbiased).
    pub tr: Rgb,
    /// The light strategy's pdf per hero channel, up to a factor shared
    /// with [`Self::uni`].
    pub light: Rgb,
    /// The unidirectional strategy's pdf per hero channel, same factor.
    pub uni: Rgb,
}

impl TrackedTransmittance {
    /// Nothing in the way.
    pub const CLEAR: TrackedTransmittance = TrackedTransmittance {
        tr: Rgb::ONE,
        light: Rgb::ONE,
        uni: Rgb::ONE,
    };

    /// The product of two consecutive segments.
    #[inline]
    pub fn then(self, o: TrackedTransmittance) -> TrackedTransmittance {
        TrackedTransmittance {
            tr: self.tr * o.tr,
            light: self.light * o.light,
            uni: self.uni * o.uni,
        }
    }
}

/// The transmittance of `[t_min, t_max]` of the unit-direction world ray
/// with the pdfs of the strategy paired with free-flight estimator `ff` (see
/// the module docs; spectral tracking is not supported and uses the delta
/// pairing, which the scene builder rejects for chromatic heterogeneous
/// media). Counts into `stats`.
#[allow(clippy::too_many_arguments)]
pub fn transmittance(
    ff: FreeFlightEstimator,
    medium: &Medium,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> TrackedTransmittance {
    stats.transmittance_estimates += 1;
    // The query rules of [`super::transmittance`] ([`super::query`]).
    let (ray, t_min, t_max) = match super::query::Query::new(ray, t_min, t_max) {
        super::query::Query::Segment {
            ray, t_min, t_max, ..
        } => (ray, t_min, t_max),
        super::query::Query::Empty => return TrackedTransmittance::CLEAR,
        super::query::Query::Invalid => {
            return TrackedTransmittance {
                tr: Rgb::ZERO,
                light: Rgb::ONE,
                uni: Rgb::ZERO,
            };
        }
    };
    let ray = &ray;
    match medium {
        Medium::Homogeneous(h) => {
            let t = closed_form::transmittance(h, t_min, t_max);
            TrackedTransmittance {
                tr: t,
                light: t,
                uni: t,
            }
        }
        Medium::Heterogeneous(h) => {
            let Some((lr, ta, tb)) = h.segment(ray, t_min, t_max) else {
                return TrackedTransmittance::CLEAR;
            };
            match ff {
                FreeFlightEstimator::DecompositionTracking => {
                    with_density!(h.density(), d => residual_min(h, d, &lr, ta, tb, sampler, stats))
                }
                _ => with_density!(h.density(), d => ratio(h, d, &lr, ta, tb, sampler, stats)),
            }
        }
    }
}

/// Ratio tracking with the max-channel majorant, and the delta-tracking pdf
/// ratio of its tentative collisions.
#[allow(clippy::too_many_arguments)]
pub fn ratio<D: DensityField>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> TrackedTransmittance {
    let k_t = het.k_t();
    let k_max = het.k_t_max();
    let grid = het.majorant();
    let (mut lookups, mut viol) = (0u64, 0u64);
    // The estimate in f64 with the stopping rule of [`super::weight`] (stop
    // at 0, roulette below 2^-126), as [`super::ratio`]: in a dense medium
    // an f32 product sticks at the smallest subnormal and walks the whole
    // segment. The roulette leaves the strategies' pdfs (`u`) alone: it is a
    // factor of the estimate with mean 1.
    let mut w = RunningWeight::new(k_t);
    let mut u = Rgb::ONE;
    let stopped = track(
        grid,
        lr,
        ta,
        tb,
        |c| grid.max[c] * k_max,
        sampler,
        |c, s| {
            if !w.survives(s) {
                return Some(());
            }
            let rho = field.density(c.p);
            lookups += 1;
            let f = Rgb::ONE - k_t * (rho / c.sigma_maj);
            if f.min_element() < 0.0 {
                viol += 1;
            }
            u *= f.max(Rgb::ZERO);
            if w.apply(rho as f64 / c.sigma_maj as f64) {
                Some(())
            } else {
                None
            }
        },
    );
    stats.density_lookups += lookups;
    stats.majorant_violations += viol;
    TrackedTransmittance {
        tr: if stopped.is_some() {
            Rgb::ZERO
        } else {
            w.value()
        },
        light: Rgb::ONE,
        uni: u,
    }
}

/// Residual ratio tracking with the cells' minimum as control, and the
/// decomposition-tracking pdf ratio of its residual tentative collisions.
///
/// The control transmittance is folded into the running estimate as the walk
/// passes it, as in [`super::residual`] (whenever a unit of control optical
/// depth has accumulated, and whenever the unfolded weight is below the
/// roulette threshold), so the walk stops (exactly 0, or by the unbiased
/// roulette of [`super::weight`]) once the estimate is negligible, instead of
/// walking the whole residual depth of a dense medium whose control has long
/// underflowed. The strategies' pdfs (`light`, `uni`) carry the control of
/// the whole segment, computed once from its integral; they are needed only
/// where the estimate is not 0.
#[allow(clippy::too_many_arguments)]
pub fn residual_min<D: DensityField>(
    het: &Heterogeneous,
    field: &D,
    lr: &LocalRay,
    ta: f32,
    tb: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> TrackedTransmittance {
    let k_t = het.k_t();
    let k_max = het.k_t_max();
    let grid = het.majorant();
    let (mut lookups, mut viol) = (0u64, 0u64);
    // The estimate of the control times the residual so far, in f64 with the
    // stopping rule of [`super::weight`], the control folded lazily.
    let mut w = RunningWeight::new(k_t);
    let mut u = Rgb::ONE;
    let mut control_fold = LazyControl::new(ta, k_max);
    let stopped = track_cells(
        grid,
        lr,
        ta,
        tb,
        |c| (grid.max[c] - grid.min[c]).max(0.0) * k_max,
        sampler,
        |e, s| {
            let (t, cell) = match e {
                Event::Collision(c) => (c.t, c.cell),
                Event::CellExit { t, cell } => (t, cell),
            };
            if !control_fold.advance(&mut w, grid.min[cell], t, s) {
                return Some(());
            }
            let Event::Collision(c) = e else {
                return None;
            };
            let rho = field.density(c.p);
            lookups += 1;
            let f = Rgb::ONE - k_t * ((rho - grid.min[c.cell]) / c.sigma_maj);
            if f.min_element() < 0.0 {
                viol += 1;
            }
            u *= f.max(Rgb::ZERO);
            if w.apply((rho - grid.min[c.cell]) as f64 / c.sigma_maj as f64) {
                Some(())
            } else {
                None
            }
        },
    );
    control_fold.finish(&mut w);
    stats.density_lookups += lookups;
    stats.majorant_violations += viol;
    let tau_min = grid.integrate(&grid.min, lr.o, lr.d, ta, tb);
    let control = Rgb::new(
        (-(k_t.x as f64) * tau_min).exp() as f32,
        (-(k_t.y as f64) * tau_min).exp() as f32,
        (-(k_t.z as f64) * tau_min).exp() as f32,
    );
    TrackedTransmittance {
        tr: if stopped.is_some() {
            Rgb::ZERO
        } else {
            w.value()
        },
        light: control,
        uni: u * control,
    }
}
