//! Free-flight and transmittance estimators.
//!
//! An integrator asks "sample a free flight along this segment"
//! ([`sample_free_flight`]) or "estimate the transmittance of this segment"
//! ([`transmittance`]), naming the estimator chosen for the scene (or by CLI
//! flag); the medium's concrete type and density field are resolved once per
//! call and a loop specialised for them runs ([`tracking::track`]: delta,
//! spectral, ratio and residual ratio tracking are callbacks over one
//! collision loop). Grey media (equal `sigma_t` on all channels) run scalar
//! loops; chromatic ones carry per-channel weights over one walk with the
//! max-channel majorant. Nothing allocates per call.
//!
//! Inputs are checked first ([`query`]): a NaN or infinite origin or
//! direction, a zero direction, a NaN `t` or an infinite `t_min` give
//! transmittance 0 (free flights escape with weight 0), without lookups; an
//! empty segment (`t_min >= t_max`) gives 1; a non-unit direction is rescaled
//! so `t` stays the caller's parameter. Nothing returns NaN.
//!
//! Chromatic free flights are one segment of a path-level spectral MIS (Miller,
//! Georgiev, Jarosz 2019; see [`crate::integrator::volpath`]): they are
//! sampled with the path's hero channel ([`PathChannels`]) and return, per
//! channel, the segment's weight and the ratio of each channel's sampling pdf
//! to the hero's ([`FreeFlight`]), so that the integrator divides by the
//! average of the channels' *path* pdfs once, never by a per-segment average.
//!
//! Homogeneous media always use the closed form ([`closed_form`]), whatever
//! estimator is named: it has zero variance for transmittance and samples
//! distances exactly.
//!
//! | estimator | module | estimates | bias | lookups per estimate |
//! |---|---|---|---|---|
//! | closed form | [`closed_form`] / [`crate::medium::Medium::optical_depth`] | `T` | none (homogeneous); quadrature error on heterogeneous (exact for grids, ramps, blobs) | 0 / 3 per grid interpolation cell |
//! | delta tracking | [`delta`] | free flight (chromatic: the hero channel's real/null probabilities); `T` as 0/1 | none | <= ~`tau_maj` (max channel), stops at first real collision |
//! | spectral tracking | [`spectral`] | chromatic free flight; chromatic `T` as weighted 0/1 | none | <= ~`tau_maj` (max channel) |
//! | ratio tracking | [`ratio`] | `T` | none | ~`tau_maj`; <= ~`88 tau_maj / tau` when dense ([`weight`]) |
//! | residual ratio tracking | [`residual`] | `T` | none, even with wrong bounds | ~`tau_residual`; <= ~`89 tau_r / tau` when dense |
//! | ray marching | [`march`] | `T` | `O(dt^2)` | `ceil(L / step)` |
//! | unbiased ray marching | [`unbiased_march`] | `T` | none | `2 N(tau_maj)` on average |
//! | decomposition tracking | [`decomposition`] | free flight: closed-form control (cell minimum) + delta-tracked residual (chromatic: hero channel) | none | <= ~`tau_residual`, stops at the first collision of either part |
//! | equiangular sampling | [`equiangular`] | distances with density `~ 1 / |x(t) - y|^2` toward a light point `y` | none (a pdf, for MIS) | 0 |
//! | majorant distance sampling | [`majorant_distance`] | distances with density `sigma_maj T_maj`, pdf in closed form | none (a pdf, for MIS) | 0 |
//! | null-scattering shadow estimates | [`nsmis`] | `T` with the light and unidirectional strategies' pdfs, paired with each free flight | none | as ratio / residual ratio tracking |

pub mod channels;
pub mod closed_form;
pub mod decomposition;
pub mod delta;
pub mod equiangular;
pub mod majorant_distance;
pub mod march;
pub mod nsmis;
pub mod query;
pub mod ratio;
pub mod residual;
pub mod spectral;
pub mod stats;
pub mod tracking;
pub mod unbiased_march;
pub mod weight;

pub use crate::medium::majorant::MajorantKind;
pub use residual::ResidualControl;
pub use stats::MediumStats;

use crate::math::{Ray, Rgb};
use crate::medium::{Heterogeneous, Medium};
use crate::sampling::Sampler;
use crate::with_density;
use channels::Channels;

/// Free-flight estimators for heterogeneous media (homogeneous media always
/// use the closed form).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FreeFlightEstimator {
    /// Delta (Woodcock) tracking. On a chromatic medium, hero-channel delta
    /// tracking ([`delta::free_flight_hero`]): the max-channel majorant, the
    /// hero channel's real/null probabilities, and every channel's pdf ratio
    /// returned for the path-level spectral MIS.
    #[default]
    DeltaTracking,
    /// Spectral tracking (Kutz et al. 2017) with max-based, history-aware
    /// probabilities ([`spectral::free_flight`], the history being the path
    /// throughput); on a grey medium the delta-tracking loop.
    SpectralTracking,
    /// Decomposition tracking (Kutz et al. 2017, section 5;
    /// [`decomposition`]): the cell minimum as a homogeneous control sampled
    /// in closed form, the residual delta-tracked against `max - min`; the
    /// hero channel's on a chromatic medium. Its collisions report the
    /// coefficients of the part they hit (control or residual), not of the
    /// whole medium at the point.
    DecompositionTracking,
}

impl FreeFlightEstimator {
    /// The estimators whose collisions report the whole medium's
    /// coefficients at the collision point (delta and spectral tracking);
    /// [`Self::EVERY`] adds decomposition tracking.
    pub const ALL: [FreeFlightEstimator; 2] = [
        FreeFlightEstimator::DeltaTracking,
        FreeFlightEstimator::SpectralTracking,
    ];

    /// Every estimator, for studies and CLI help.
    pub const EVERY: [FreeFlightEstimator; 3] = [
        FreeFlightEstimator::DeltaTracking,
        FreeFlightEstimator::SpectralTracking,
        FreeFlightEstimator::DecompositionTracking,
    ];

    /// Parse a name: "delta", "spectral" or "decomposition".
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "delta" => Some(FreeFlightEstimator::DeltaTracking),
            "spectral" => Some(FreeFlightEstimator::SpectralTracking),
            "decomposition" => Some(FreeFlightEstimator::DecompositionTracking),
            _ => None,
        }
    }

    /// The name accepted by [`Self::from_name`].
    pub fn name(&self) -> &'static str {
        match self {
            FreeFlightEstimator::DeltaTracking => "delta",
            FreeFlightEstimator::SpectralTracking => "spectral",
            FreeFlightEstimator::DecompositionTracking => "decomposition",
        }
    }
}

/// Transmittance estimators (homogeneous media always use the closed form).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum TransmittanceEstimator {
    /// `exp(-optical_depth)`: exact for homogeneous media; on heterogeneous
    /// ones the deterministic quadrature of [`Medium::optical_depth`].
    ClosedForm,
    /// The 0/1 track-length estimate of delta tracking (spectral weights on
    /// chromatic media).
    DeltaTracking,
    /// Ratio tracking (Cramer 1978; Novak et al. 2014).
    #[default]
    RatioTracking,
    /// Residual ratio tracking (Novak et al. 2014) with a per-cell control.
    ResidualRatioTracking {
        /// Control per majorant cell.
        control: ResidualControl,
    },
    /// Fixed-step midpoint ray marching (biased).
    RayMarching {
        /// Largest step, scene units, > 0.
        step: f32,
    },
    /// Unbiased ray marching (Kettunen et al. 2021).
    UnbiasedRayMarching,
}

impl TransmittanceEstimator {
    /// Every estimator name, for CLI help.
    pub const NAMES: [&'static str; 6] = [
        "closed-form",
        "delta",
        "ratio",
        "residual-ratio",
        "ray-march",
        "unbiased-ray-march",
    ];

    /// Parse a name; `step` is used by "ray-march" and `control` by "residual-ratio".
    pub fn from_name(name: &str, step: f32, control: ResidualControl) -> Option<Self> {
        Some(match name {
            "closed-form" => TransmittanceEstimator::ClosedForm,
            "delta" => TransmittanceEstimator::DeltaTracking,
            "ratio" => TransmittanceEstimator::RatioTracking,
            "residual-ratio" => TransmittanceEstimator::ResidualRatioTracking { control },
            "ray-march" => TransmittanceEstimator::RayMarching { step },
            "unbiased-ray-march" => TransmittanceEstimator::UnbiasedRayMarching,
            _ => return None,
        })
    }

    /// The name accepted by [`Self::from_name`].
    pub fn name(&self) -> &'static str {
        match self {
            TransmittanceEstimator::ClosedForm => "closed-form",
            TransmittanceEstimator::DeltaTracking => "delta",
            TransmittanceEstimator::RatioTracking => "ratio",
            TransmittanceEstimator::ResidualRatioTracking { .. } => "residual-ratio",
            TransmittanceEstimator::RayMarching { .. } => "ray-march",
            TransmittanceEstimator::UnbiasedRayMarching => "unbiased-ray-march",
        }
    }

    /// Whether the estimator is unbiased (all but ray marching; the closed form
    /// is exact up to quadrature error).
    pub fn is_unbiased(&self) -> bool {
        !matches!(self, TransmittanceEstimator::RayMarching { .. })
    }
}

/// The path's channel state that a chromatic free flight depends on. Grey
/// media ignore it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathChannels {
    /// The hero channel (0, 1 or 2), drawn once per path: hero-channel
    /// techniques (homogeneous closed form, heterogeneous delta tracking)
    /// sample with its pdf.
    pub hero: usize,
    /// The path throughput so far, any positive scale (the history of
    /// history-aware spectral tracking; hero-channel techniques ignore it).
    pub throughput: Rgb,
}

impl PathChannels {
    /// A path that has not scattered yet, with hero channel `hero`.
    pub fn new(hero: usize) -> Self {
        Self {
            hero,
            throughput: Rgb::ONE,
        }
    }

    /// The hero channel from a uniform number `u` in [0, 1): `floor(3 u)`.
    #[inline]
    pub fn hero_from(u: f32) -> usize {
        ((u * 3.0) as usize).min(2)
    }
}

/// The outcome of a free-flight sample, as one segment of a path-level
/// spectral MIS (see [`crate::integrator::volpath`]).
///
/// `weight_c = f_c / q` and `pdf_ratio_k = p_k / q`, where `f_c` is the
/// segment's integrand for channel c (`T_c(t_min, t) sigma_t,c(t)` at a
/// collision, `T_c(t_min, t_max)` on escape, written in null-collision form for
/// tracking estimators), `p_k` is the pdf with which the technique channel k
/// would use as hero samples this outcome, and `q > 0` is one scale common to
/// all channels (the hero's pdf, rescaled jointly only if a ratio would
/// overflow). Hero-channel techniques have `weight == pdf_ratio` whenever the
/// majorant holds (they are analog for every channel); a technique that does
/// not depend on the hero (spectral tracking, any grey medium) has
/// `pdf_ratio = 1`. Grey delta tracking and the grey closed form return
/// `weight = pdf_ratio = 1` exactly.
///
/// The property tested: if the hero is drawn with probability `r_h / 3` for
/// any weights `r` with mean 1 (the path's posterior over hero channels), then
/// `w_c = weight_c / mean_k(r_k pdf_ratio_k)` satisfies, for each channel c,
/// `E[1{collision} w_c g(t)] = int_{t_min}^{t_max} T_c(t_min, t) sigma_t,c(t) g(t) dt`
/// and `E[1{escape} w_c] = T_c(t_min, t_max)`. With `r = 1` that is the
/// per-segment balance heuristic; the integrator carries `r` along the path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FreeFlight {
    /// A real collision at distance `t`. `sigma_a` and `sigma_s` are the
    /// coefficients at the collision point (1/scene-units; for decomposition
    /// tracking those of the part collided with), so the integrator forms the
    /// albedo `sigma_s / sigma_t` per channel (guard 0/0 -> 0) and the
    /// emission `sigma_a / sigma_t * L_e` from their ratios only.
    Collision {
        /// Distance along the ray, in `[t_min, t_max)`.
        t: f32,
        /// Per-channel weight `f_c / q`.
        weight: Rgb,
        /// Per-channel pdf ratio `p_k / q`.
        pdf_ratio: Rgb,
        /// Absorption at the collision.
        sigma_a: Rgb,
        /// Scattering at the collision.
        sigma_s: Rgb,
    },
    /// No collision before `t_max`.
    Escaped {
        /// Per-channel weight `f_c / q`.
        weight: Rgb,
        /// Per-channel pdf ratio `p_k / q`.
        pdf_ratio: Rgb,
    },
}

impl FreeFlight {
    /// An escape with weight and pdf ratio 1 (nothing in the way).
    pub const CLEAR: FreeFlight = FreeFlight::Escaped {
        weight: Rgb::ONE,
        pdf_ratio: Rgb::ONE,
    };
}

/// Sample a free flight along `[t_min, t_max]` of the unit-direction world ray
/// (`t_max` may be infinite). Homogeneous media: closed form (chromatic: the
/// hero channel's exponential). Heterogeneous: delta tracking (grey; chromatic
/// with the hero channel's probabilities) or spectral tracking (chromatic,
/// history-aware; see [`FreeFlightEstimator`]). `path` is ignored by grey
/// media. Counts into `stats`. Invalid rays (NaN, infinite, zero direction)
/// escape with weight 0, empty segments with weight 1; a non-unit direction
/// is rescaled and the collision's `t` given back in the caller's parameter
/// ([`query`]).
#[allow(clippy::too_many_arguments)]
pub fn sample_free_flight(
    est: FreeFlightEstimator,
    medium: &Medium,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    path: PathChannels,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> FreeFlight {
    stats.free_flights += 1;
    let caller = (t_min, t_max);
    let (ray, t_min, t_max, scale) = match query::Query::new(ray, t_min, t_max) {
        query::Query::Segment {
            ray,
            t_min,
            t_max,
            scale,
        } => (ray, t_min, t_max, scale),
        query::Query::Empty => return FreeFlight::CLEAR,
        query::Query::Invalid => {
            return FreeFlight::Escaped {
                weight: Rgb::ZERO,
                pdf_ratio: Rgb::ONE,
            };
        }
    };
    let ray = &ray;
    let ff = match medium {
        Medium::Homogeneous(h) => closed_form::free_flight(h, t_min, t_max, path.hero, sampler),
        Medium::Heterogeneous(h) => {
            free_flight_heterogeneous(est, h, ray, t_min, t_max, path, sampler, stats)
        }
    };
    query::to_caller(ff, scale, caller.0, caller.1)
}

#[allow(clippy::too_many_arguments)]
fn free_flight_heterogeneous(
    est: FreeFlightEstimator,
    h: &Heterogeneous,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    path: PathChannels,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> FreeFlight {
    let Some((lr, ta, tb)) = h.segment(ray, t_min, t_max) else {
        return FreeFlight::CLEAR;
    };
    if !h.is_chromatic() {
        if est == FreeFlightEstimator::DecompositionTracking {
            return with_density!(h.density(), d => decomposition::free_flight_grey(h, d, &lr, ta, tb, sampler, stats));
        }
        return with_density!(h.density(), d => delta::free_flight_grey(h, d, &lr, ta, tb, sampler, stats));
    }
    match est {
        FreeFlightEstimator::DeltaTracking => {
            with_density!(h.density(), d => delta::free_flight_hero(h, d, &lr, ta, tb, path.hero, sampler, stats))
        }
        FreeFlightEstimator::SpectralTracking => {
            with_density!(h.density(), d => spectral::free_flight(h, d, &lr, ta, tb, path.throughput, sampler, stats))
        }
        FreeFlightEstimator::DecompositionTracking => {
            with_density!(h.density(), d => decomposition::free_flight_hero(h, d, &lr, ta, tb, path.hero, sampler, stats))
        }
    }
}

/// [`sample_free_flight`] for null-scattering MIS: also the flight's *light
/// ratio* on escape, `p_light / q` per channel, where `p_light` is the pdf
/// with which the paired shadow-ray estimator ([`nsmis`]) produces the same
/// tentative collisions and `q` the scale shared with the flight's weight and
/// pdf ratio (1 on a collision; homogeneous media: the escape's pdf ratio).
/// Spectral tracking is not supported (the scene builder rejects it on
/// chromatic heterogeneous media; on grey ones it is the delta loop). The
/// query rules of [`sample_free_flight`] ([`query`]) apply, the light ratio
/// of an empty or invalid segment being 1.
#[allow(clippy::too_many_arguments)]
pub fn sample_free_flight_nsmis(
    est: FreeFlightEstimator,
    medium: &Medium,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    path: PathChannels,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> (FreeFlight, Rgb) {
    stats.free_flights += 1;
    let caller = (t_min, t_max);
    let (ray, t_min, t_max, scale) = match query::Query::new(ray, t_min, t_max) {
        query::Query::Segment {
            ray,
            t_min,
            t_max,
            scale,
        } => (ray, t_min, t_max, scale),
        query::Query::Empty => return (FreeFlight::CLEAR, Rgb::ONE),
        query::Query::Invalid => {
            let invalid = FreeFlight::Escaped {
                weight: Rgb::ZERO,
                pdf_ratio: Rgb::ONE,
            };
            return (invalid, Rgb::ONE);
        }
    };
    let (ff, light_ratio) =
        free_flight_nsmis_unit(est, medium, &ray, t_min, t_max, path, sampler, stats);
    (query::to_caller(ff, scale, caller.0, caller.1), light_ratio)
}

/// [`sample_free_flight_nsmis`] on a checked unit-direction segment.
#[allow(clippy::too_many_arguments)]
fn free_flight_nsmis_unit(
    est: FreeFlightEstimator,
    medium: &Medium,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    path: PathChannels,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> (FreeFlight, Rgb) {
    match medium {
        Medium::Homogeneous(h) => {
            let ff = closed_form::free_flight(h, t_min, t_max, path.hero, sampler);
            match ff {
                FreeFlight::Escaped { pdf_ratio, .. } => (ff, pdf_ratio),
                FreeFlight::Collision { .. } => (ff, Rgb::ONE),
            }
        }
        Medium::Heterogeneous(h) => {
            let Some((lr, ta, tb)) = h.segment(ray, t_min, t_max) else {
                return (FreeFlight::CLEAR, Rgb::ONE);
            };
            let decomposed = est == FreeFlightEstimator::DecompositionTracking;
            match (h.is_chromatic(), decomposed) {
                (false, false) => {
                    with_density!(h.density(), d => delta::free_flight_grey_nsmis(h, d, &lr, ta, tb, sampler, stats))
                }
                (false, true) => {
                    with_density!(h.density(), d => decomposition::free_flight_grey_nsmis(h, d, &lr, ta, tb, sampler, stats))
                }
                (true, false) => {
                    with_density!(h.density(), d => delta::free_flight_hero_nsmis(h, d, &lr, ta, tb, path.hero, sampler, stats))
                }
                (true, true) => {
                    with_density!(h.density(), d => decomposition::free_flight_hero_nsmis(h, d, &lr, ta, tb, path.hero, sampler, stats))
                }
            }
        }
    }
}

/// Estimate the transmittance of `[t_min, t_max]` of the unit-direction world
/// ray (`t_max` may be infinite). Homogeneous media: closed form whatever `est`
/// says. Counts into `stats`. Invalid rays (NaN, infinite, zero direction)
/// give 0, empty segments 1; a non-unit direction is rescaled ([`query`]).
pub fn transmittance(
    est: TransmittanceEstimator,
    medium: &Medium,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> Rgb {
    stats.transmittance_estimates += 1;
    let (ray, t_min, t_max) = match query::Query::new(ray, t_min, t_max) {
        query::Query::Segment {
            ray, t_min, t_max, ..
        } => (ray, t_min, t_max),
        query::Query::Empty => return Rgb::ONE,
        query::Query::Invalid => return Rgb::ZERO,
    };
    let ray = &ray;
    match medium {
        Medium::Homogeneous(h) => closed_form::transmittance(h, t_min, t_max),
        Medium::Heterogeneous(h) => {
            if h.is_chromatic() {
                transmittance_heterogeneous(est, h, h.k_t(), ray, t_min, t_max, sampler, stats)
            } else {
                transmittance_heterogeneous(est, h, h.k_t().x, ray, t_min, t_max, sampler, stats)
                    .to_rgb()
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn transmittance_heterogeneous<C: Channels>(
    est: TransmittanceEstimator,
    h: &Heterogeneous,
    k_t: C,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    sampler: &mut Sampler,
    stats: &mut MediumStats,
) -> C {
    let Some((lr, ta, tb)) = h.segment(ray, t_min, t_max) else {
        return C::splat(1.0);
    };
    match est {
        TransmittanceEstimator::ClosedForm => {
            let (tau, n) = h.density().optical_depth(lr.o, lr.d, ta, tb);
            stats.density_lookups += n;
            k_t.map(|k| (-(k as f64) * tau).exp() as f32)
        }
        TransmittanceEstimator::DeltaTracking => {
            // Chromatic: spectral tracking, whose weights estimate every
            // channel's transmittance (pdf ratio 1: no hero involved).
            let ff = if h.is_chromatic() {
                with_density!(h.density(), d => spectral::free_flight(h, d, &lr, ta, tb, Rgb::ONE, sampler, stats))
            } else {
                with_density!(h.density(), d => delta::free_flight_grey(h, d, &lr, ta, tb, sampler, stats))
            };
            match ff {
                FreeFlight::Collision { .. } => C::splat(0.0),
                // Grey: weight is exactly 1; chromatic: the spectral weights.
                FreeFlight::Escaped { weight, .. } => C::from_rgb(weight),
            }
        }
        TransmittanceEstimator::RatioTracking => {
            with_density!(h.density(), d => ratio::transmittance(h, d, k_t, &lr, ta, tb, sampler, stats))
        }
        TransmittanceEstimator::ResidualRatioTracking { control } => {
            with_density!(h.density(), d => residual::transmittance(h, d, k_t, control, &lr, ta, tb, sampler, stats))
        }
        TransmittanceEstimator::RayMarching { step } => {
            with_density!(h.density(), d => march::transmittance(d, k_t, &lr, ta, tb, step, stats))
        }
        TransmittanceEstimator::UnbiasedRayMarching => {
            with_density!(h.density(), d => unbiased_march::transmittance(h, d, k_t, &lr, ta, tb, sampler, stats))
        }
    }
}
