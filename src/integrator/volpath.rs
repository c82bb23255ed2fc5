//! The Monte Carlo volume path tracer (`volpath`).
//!
//! A path starts at the camera in the camera's medium. In a medium, the
//! scene's free-flight estimator samples the next real collision before the
//! next surface (homogeneous media: the closed form, whatever is chosen); at a
//! real collision the medium's emission is collected with weight
//! `sigma_a / sigma_t`, the throughput is scaled by the albedo
//! `sigma_s / sigma_t`, and the path scatters. Null collisions happen inside
//! the estimators and never roulette.
//!
//! At every scattering vertex (medium or diffuse surface) one next-event
//! estimate is made, its shadow ray's transmittance estimated with the
//! scene's transmittance estimator through every medium it crosses (switching
//! medium at each null interface). Area and environment lights are combined
//! with phase-function / BSDF sampling by multiple importance sampling (power
//! heuristic, Veach 1997); point and directional lights are sampled only.
//!
//! **Depth.** `max_depth` counts real scattering events, surface or medium.
//! A path with `D` scattering events is complete: its last vertex gets its
//! next-event estimate and its sampled continuation still collects emission,
//! but scatters no more. `max_depth = 0` renders emission and the
//! environment seen directly (attenuated). **Single scattering** is
//! `max_depth = 1`: emission seen directly plus light that scattered exactly
//! once (in a medium or on a surface), which is exactly what the ray marcher
//! computes.
//!
//! # Chromatic media: path-level spectral MIS
//!
//! The estimator is the one-sample balance-heuristic MIS over the three RGB
//! channels' *whole-path* sampling techniques (Miller, Georgiev, Jarosz 2019,
//! "A null-scattering path integral formulation of light transport", ACM TOG
//! 38(4), sections 4 and 6; pbrt-v4's VolPathIntegrator carries the same
//! quantities as its "rescaled path probabilities" `r_u`).
//!
//! - **What is sampled.** A path draws one *hero* channel `h`, uniformly, at
//!   its first chromatic free flight ([`PathChannels::hero_from`]). Every
//!   chromatic free flight of the path is then sampled with channel `h`'s
//!   technique: in a homogeneous medium the exponential of `sigma_t,h`; in a
//!   heterogeneous one ("delta") the max-channel majorant's tentative
//!   collisions, each real with probability `sigma_t,h / sigma_maj` and null
//!   otherwise. Directions (phase function, BSDF, light sampling) and
//!   Russian roulette do not depend on the channel.
//! - **The path pdfs.** Let `p_k(x)` be the pdf with which the technique of
//!   hero `k` would have sampled the same path `x` (the product of its
//!   per-flight pdfs, times the channel-independent direction pdfs), and
//!   `f_c(x)` channel c's path contribution. The estimate of channel c is
//!   `F_c = f_c(x) / mean_k p_k(x)`: unbiased, since the path's pdf, averaged
//!   over the uniformly drawn hero, is exactly `mean_k p_k(x)`.
//! - **How it is carried.** Each free flight returns `weight_c = f_c / q` and
//!   `pdf_ratio_k = p_k / q` for its own segment ([`FreeFlight`]).
//!   [`PathThroughput`] keeps `beta = f / mean_k p_k` and `r_k = p_k /
//!   mean_j p_j` of the path so far (so `mean(r) = 1`; `r_k / 3` is the
//!   posterior probability that channel k is the hero, given the path), and
//!   a flight updates them with `d = mean_k(r_k pdf_ratio_k)`:
//!   `beta *= weight / d`, `r *= pdf_ratio / d`. This equals carrying
//!   `beta' = f / p_h` and `r'_k = p_k / p_h` (pbrt-v4's form) and dividing
//!   by `mean(r')` at each contribution, with the division folded in at
//!   every step so that no product over a long path overflows. Every
//!   contribution (emission, environment, next-event estimate) is
//!   `beta * (its own factor)`.
//! - **The bound.** `mean_k p_k >= p_c / 3`, so `F_c <= 3 f_c / p_c`: every
//!   channel's weight over a whole path is at most three times the weight of
//!   the estimator that samples the whole path with that channel's own
//!   technique (for which each free flight is analog, weight 1, so
//!   `f_c / p_c` is the product of the albedos and the direction weights).
//!   A per-segment average, in contrast, lets a factor up to 3 per segment
//!   multiply along the path (issue 9, item 4).
//! - **NEE.** The shadow ray's transmittance is an unbiased per-channel
//!   estimate (the scene's transmittance estimator), and the next-event
//!   contribution is multiplied by the same `beta` (already divided by the
//!   path-level average) at its vertex. The light-vs-phase (or BSDF) MIS
//!   weights are the power heuristic on the *direction* pdfs only: the light
//!   sample's `pdf_light` (selection times solid-angle density) and the
//!   phase function's or BSDF's `pdf_phase` at the same direction, and the
//!   same pair (`pdf_phase` of the sampled direction, `pdf_light` of the
//!   point it reaches) for emission found by the continuation. Both are the
//!   same for every channel, hence equal to the hero's; the distance pdfs do
//!   not enter: each strategy estimates the transmittance to the light
//!   unbiasedly by itself (the shadow ray by its estimator, the continuation
//!   by its free flights), so the two weights sum to 1 for every direction.
//! - **Spectral tracking** ("spectral", heterogeneous media) does not depend
//!   on the hero: its flights have `pdf_ratio = 1`, its weights multiply
//!   `beta` and leave `r` unchanged, and its collision probabilities use the
//!   path's `beta` as history (Kutz et al. 2017). It keeps every flight
//!   unbiased but has no whole-path bound (see [`crate::estimator::spectral`]).
//! - **Grey media** return `weight = pdf_ratio = 1` exactly and draw no hero;
//!   [`PathThroughput::add_flight`] then multiplies by 1 and nothing else.
//!
//! # Russian roulette and termination
//!
//! After real scattering events only, once `rr_depth` events have happened,
//! the path survives with probability `q = min(1, max_c beta_c)` and is
//! rescaled by `1 / q` (unbiased). From depth `D = max(rr_depth,
//! ROULETTE_SCHEDULE_DEPTH)` on, `q` is further capped by the schedule
//! `s(n) = ((n - 1) / n)^2` at the `n`-th event, `n > D`: a path that never
//! loses throughput (albedo-1 walls and media, a closed box) survives to
//! depth `n` with probability `(D / n)^2`, so its expected number of events
//! is at most `2 D + 1` (`D` sure events, then `sum_{n >= D} (D / n)^2 <= D +
//! 1`), and its weight grows only polynomially, `(n / D)^2`, so any path
//! that leaks energy geometrically keeps a finite variance (a constant cap
//! `q <= c < 1` would make the variance infinite once the leak is slower than
//! `c`). Paths whose throughput falls (the common case) reach `q < s(n)`
//! through `max(beta)` alone and never feel the schedule. A path that still
//! reaches [`MAX_PATH_DEPTH`] events stops there (a hard safety cap: biased,
//! probability at most `(D / MAX_PATH_DEPTH)^2`, about `2.4e-7` per path for
//! `D = 32`), counted in [`Counters::depth_capped_paths`] and reported in
//! the render summary.

use super::Counters;
use super::flight::hit_and_free_flight;
use super::inscatter::{self, DirectionWeight, DistanceSampling};
use super::nsmis::{LightRatio, NeeMis, unidirectional_weight};
use super::segment::MediumSegment;
use super::transport::{ShadowEstimate, direct_light, emission_weight, pick_light, sample_nee};
use crate::estimator::{self, FreeFlight, PathChannels};
use crate::geometry::SurfaceStart;
use crate::math::{Ray, Rgb, max_component};
use crate::medium::Medium;
use crate::sampling::Sampler;
use crate::scene::Scene;

/// Consecutive null-interface crossings after which a path is abandoned as
/// stuck (counted in [`Counters::stuck_paths`]).
pub const MAX_NULL_CROSSINGS: u32 = 1024;

/// Depth from which Russian roulette's survival probability is also capped by
/// the schedule `((n - 1) / n)^2` (see the module docs): the schedule starts
/// at `max(rr_depth, ROULETTE_SCHEDULE_DEPTH)` scattering events.
pub const ROULETTE_SCHEDULE_DEPTH: u32 = 32;

/// Hard safety cap on scattering events per path, whatever `max_depth` says
/// (see the module docs); paths cut here are counted in
/// [`Counters::depth_capped_paths`].
pub const MAX_PATH_DEPTH: u32 = 1 << 16;

/// `a / b` per channel with `0 / 0 = 0`.
#[inline]
pub fn safe_ratio(a: Rgb, b: Rgb) -> Rgb {
    Rgb::new(
        if b.x > 0.0 { a.x / b.x } else { 0.0 },
        if b.y > 0.0 { a.y / b.y } else { 0.0 },
        if b.z > 0.0 { a.z / b.z } else { 0.0 },
    )
}

/// The throughput of a path under path-level spectral MIS (module docs):
/// `beta_c = f_c / mean_k p_k` and `r_k = p_k / mean_j p_j` over the path so
/// far, `mean(r) = 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathThroughput {
    /// Contribution over the average path pdf, per channel: what every
    /// radiance estimate along the path is multiplied by.
    pub beta: Rgb,
    /// Each channel's path pdf over their average (mean 1; 1 on every channel
    /// until a chromatic free flight).
    pub r: Rgb,
}

impl PathThroughput {
    /// A path that has not left the camera.
    pub const START: PathThroughput = PathThroughput {
        beta: Rgb::ONE,
        r: Rgb::ONE,
    };

    /// [`Self::add_flight`] that also folds the flight's light ratio into
    /// the light strategy's ratios `r_l` (null-scattering MIS,
    /// [`super::nsmis`]) over the same `d`.
    #[inline]
    pub fn add_flight_with_light(
        &mut self,
        weight: Rgb,
        pdf_ratio: Rgb,
        light_ratio: Rgb,
        r_l: &mut LightRatio,
    ) -> bool {
        // The `d` of `add_flight` (which takes 1 for pdf ratios of 1).
        let d = if pdf_ratio == Rgb::ONE {
            1.0
        } else {
            let q = self.r * pdf_ratio;
            (q.x + q.y + q.z) * (1.0 / 3.0)
        };
        let alive = self.add_flight(weight, pdf_ratio);
        if alive {
            r_l.add_flight(light_ratio, d);
        }
        alive
    }

    /// Adds a free flight's `weight` and `pdf_ratio` ([`FreeFlight`]);
    /// returns whether the path still carries anything. A flight with
    /// `pdf_ratio = 1` (grey media, spectral tracking) only multiplies `beta`.
    #[inline]
    pub fn add_flight(&mut self, weight: Rgb, pdf_ratio: Rgb) -> bool {
        if pdf_ratio == Rgb::ONE {
            self.beta *= weight;
        } else {
            let q = self.r * pdf_ratio;
            let d = (q.x + q.y + q.z) * (1.0 / 3.0);
            if !(d > 0.0 && d.is_finite()) {
                // Only the hero's own ratio keeps d > 0; it can vanish only
                // by underflow after outcomes of probability ~0.
                self.beta = Rgb::ZERO;
                return false;
            }
            let inv = 1.0 / d;
            self.beta *= weight * inv;
            self.r = q * inv;
        }
        max_component(self.beta) > 0.0
    }
}

/// What [`radiance_observed`] reports at each real scattering vertex, after
/// the vertex's albedo (or nothing, on a surface) and before its next-event
/// estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScatteringVertex {
    /// Scattering events so far, this one included (1 at the first vertex).
    pub depth: u32,
    /// Whether the vertex is in a medium (else on a surface).
    pub in_medium: bool,
    /// The path's throughput and pdf ratios at the vertex.
    pub throughput: PathThroughput,
    /// The hero channel, once a chromatic free flight has drawn it.
    pub hero: Option<usize>,
}

/// The free-flight channel state for medium `m`: draws the path's hero
/// channel at its first chromatic medium (grey media need none and draw
/// nothing).
#[inline]
fn path_channels(
    m: &Medium,
    hero: &mut Option<usize>,
    beta: Rgb,
    sampler: &mut Sampler,
) -> PathChannels {
    let h = if m.is_chromatic() {
        *hero.get_or_insert_with(|| PathChannels::hero_from(sampler.next_f32()))
    } else {
        0
    };
    PathChannels {
        hero: h,
        throughput: beta,
    }
}

/// Receives every contribution to a path's radiance estimate, with the
/// number of real scattering events of the path that made it (0 for
/// emission seen directly, `d` for a next-event estimate at the `d`-th
/// vertex or emission found after `d` events). The sum of the contributions
/// is the value [`radiance`] returns. For variance studies
/// ([`crate::study::breakdown`]); normal renders pass [`NoSink`].
pub trait RadianceSink {
    /// One contribution `l` of a path with `scattering_events` events.
    fn add(&mut self, scattering_events: u32, l: Rgb);
}

/// The sink of normal renders: does nothing, and compiles to nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoSink;

impl RadianceSink for NoSink {
    #[inline(always)]
    fn add(&mut self, _scattering_events: u32, _l: Rgb) {}
}

/// Adds `x` to the estimate and reports it to the sink.
#[inline(always)]
fn contribute<S: RadianceSink>(l: &mut Rgb, sink: &mut S, scattering_events: u32, x: Rgb) {
    *l += x;
    sink.add(scattering_events, x);
}

/// Radiance arriving at the camera along `ray`. `use_media = false` gives the
/// surfaces-only `path` integrator.
pub fn radiance(
    scene: &Scene,
    ray: Ray,
    use_media: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    radiance_split(
        scene,
        ray,
        use_media,
        sampler,
        counters,
        |_| {},
        &mut NoSink,
    )
}

/// [`radiance`], calling `observe` at every real scattering vertex (for tests
/// of the path weights; the no-op closure of [`radiance`] compiles away).
pub fn radiance_observed(
    scene: &Scene,
    ray: Ray,
    use_media: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
    observe: impl FnMut(&ScatteringVertex),
) -> Rgb {
    radiance_split(
        scene,
        ray,
        use_media,
        sampler,
        counters,
        observe,
        &mut NoSink,
    )
}

/// [`radiance_observed`], also handing every contribution to `sink` with
/// its path's number of scattering events ([`RadianceSink`]).
///
/// The path loop is specialised for whether any medium of the scene
/// measures its segments from the surface point a ray left
/// ([`Scene::surface_starts`]): scenes where none does (the depth an origin
/// offset leaves out is below 1e-6 everywhere) run the loop without that
/// state (callgrind, peer fog: 0.8% fewer instructions than the loop with
/// it; docs/BENCHMARKS.md).
pub fn radiance_split<S: RadianceSink>(
    scene: &Scene,
    ray: Ray,
    use_media: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
    observe: impl FnMut(&ScatteringVertex),
    sink: &mut S,
) -> Rgb {
    if use_media && scene.surface_starts.contains(&true) {
        path_loop::<S, true>(scene, ray, use_media, sampler, counters, observe, sink)
    } else {
        path_loop::<S, false>(scene, ray, use_media, sampler, counters, observe, sink)
    }
}

/// Where a ray leaving hit `h` along `d` into `medium` starts, and the
/// surface point its medium segment is measured from (with
/// `SURFACE_STARTS`; see [`Scene::spawn`]).
#[inline(always)]
fn leave<const SURFACE_STARTS: bool>(
    scene: &Scene,
    h: &crate::geometry::SurfaceHit,
    d: crate::math::Vec3,
    medium: Option<u32>,
) -> (Ray, Option<SurfaceStart>) {
    if SURFACE_STARTS {
        let start = scene.spawn(h, d, medium);
        (Ray::new(start.o, d), start.surface)
    } else {
        (Ray::new(scene.geometry.spawn_origin(h, d), d), None)
    }
}

/// The loop of [`radiance_split`].
#[allow(clippy::too_many_lines)]
fn path_loop<S: RadianceSink, const SURFACE_STARTS: bool>(
    scene: &Scene,
    mut ray: Ray,
    use_media: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
    mut observe: impl FnMut(&ScatteringVertex),
    sink: &mut S,
) -> Rgb {
    let settings = &scene.settings;
    let max_depth = settings.max_depth.unwrap_or(u32::MAX);
    let null_scattering = settings.nee_mis == NeeMis::NullScattering;
    let distance = settings.distance_sampling;
    let mut l = Rgb::ZERO;
    let mut path = PathThroughput::START;
    let mut hero: Option<usize> = None;
    let mut depth = 0u32;
    let mut medium = if use_media { scene.camera_medium } else { None };
    // Density of the direction the current ray was sampled with; 0 for camera
    // rays and straight continuations (no MIS on what they find).
    let mut scatter_pdf = 0.0f32;
    // Null-scattering MIS: the light strategy's pdf ratios along the
    // continuation of the last vertex.
    let mut r_l = LightRatio(Rgb::ZERO);
    let mut prev_p = ray.o;
    counters.paths += 1;
    let mut null_crossings = 0u32;
    // The surface point the ray left into a medium, from which its medium
    // segment is measured (`Scene::spawn`, `MediumSegment`).
    let mut left: Option<SurfaceStart> = None;

    loop {
        counters.rays += 1;
        // The closest hit first, unless the segment is in a medium sampled by
        // plain transmittance sampling (then `hit_and_free_flight` below).
        let full_query =
            medium.is_none() || distance != DistanceSampling::Transmittance || null_scattering;
        let mut hit = None;
        if full_query {
            hit = scene.geometry.intersect(&ray, 0.0, f32::INFINITY);
        }
        let t_hit = hit.as_ref().map_or(f32::INFINITY, |h| h.t);

        if let Some(mid) = medium {
            let m = &scene.media[mid as usize];
            // The medium segment to the hit, from the surface the ray left
            // (`hit_and_free_flight` below makes its own from `left`).
            let seg = MediumSegment::new(&ray, left, t_hit, || hit.as_ref().map(|h| h.ng));
            let channels = path_channels(m, &mut hero, path.beta, sampler);
            // Equiangular / MIS distance sampling of the direct light along
            // this segment (module docs of `inscatter`).
            if distance != DistanceSampling::Transmittance && use_media && depth < max_depth {
                let d = inscatter::segment(
                    scene,
                    &seg,
                    mid,
                    path.r,
                    distance,
                    null_scattering,
                    sampler,
                    counters,
                );
                if d != Rgb::ZERO {
                    contribute(&mut l, sink, depth + 1, path.beta * d);
                }
            }
            let r_before = path.r;
            let (flight, light_ratio) = if null_scattering {
                estimator::sample_free_flight_nsmis(
                    settings.free_flight,
                    m,
                    &seg.ray,
                    0.0,
                    seg.t_end,
                    channels,
                    sampler,
                    &mut counters.media[mid as usize],
                )
            } else if full_query {
                (
                    estimator::sample_free_flight(
                        settings.free_flight,
                        m,
                        &seg.ray,
                        0.0,
                        seg.t_end,
                        channels,
                        sampler,
                        &mut counters.media[mid as usize],
                    ),
                    Rgb::ONE,
                )
            } else {
                // The surface and the free flight together: in homogeneous
                // media the ray query stops at the collision distance
                // (flight.rs). Only plain transmittance sampling: the other
                // strategies need the segment's end first.
                let flight;
                (hit, flight) = hit_and_free_flight(
                    scene,
                    settings.free_flight,
                    m,
                    &ray,
                    left,
                    channels,
                    sampler,
                    &mut counters.media[mid as usize],
                );
                (flight, Rgb::ONE)
            };
            match flight {
                FreeFlight::Collision {
                    t,
                    weight,
                    pdf_ratio,
                    sigma_a,
                    sigma_s,
                } => {
                    if !path.add_flight(weight, pdf_ratio) {
                        break;
                    }
                    let sigma_t = sigma_a + sigma_s;
                    if m.has_emission() {
                        contribute(
                            &mut l,
                            sink,
                            depth,
                            path.beta * safe_ratio(sigma_a, sigma_t) * m.emission(),
                        );
                    }
                    if depth >= max_depth {
                        break;
                    }
                    path.beta *= safe_ratio(sigma_s, sigma_t);
                    if max_component(path.beta) <= 0.0 {
                        break;
                    }
                    depth += 1;
                    null_crossings = 0;
                    observe(&ScatteringVertex {
                        depth,
                        in_medium: true,
                        throughput: path,
                        hero,
                    });
                    let mut p = seg.point(&scene.geometry, t);
                    // Before the face the segment ends on, if the query saw
                    // it (the flight-first query looks a rounding's room
                    // past the collision).
                    if let Some(h) = &hit {
                        // `seg` ends at this hit when it was queried first.
                        let end = if full_query {
                            seg.t_end
                        } else {
                            MediumSegment::new(&ray, left, h.t, || Some(h.ng)).t_end
                        };
                        p = scene.geometry.kept_before(h.prim, h.ng, ray.d, end - t, p);
                    }
                    let phase = m.phase();
                    let d_in = ray.d;
                    let eval = |d| {
                        let (v, pdf) = phase.eval_pdf(d_in, d);
                        (Rgb::splat(v), pdf)
                    };
                    let nee = match (distance, m) {
                        (DistanceSampling::Transmittance, _) if !null_scattering => {
                            direct_light(scene, p, None, medium, use_media, eval, sampler, counters)
                        }
                        (DistanceSampling::Transmittance, _) => weighted_nee(
                            scene, p, None, medium, use_media, eval, path.r, sampler, counters,
                        ),
                        (_, m) => match pick_light(scene, sampler) {
                            Some(pick) => {
                                let w = match m {
                                    // Homogeneous: the collision is the
                                    // transmittance strategy's sample of the
                                    // distance MIS.
                                    Medium::Homogeneous(h) => inscatter::transmittance_weight(
                                        scene, distance, h, &seg.ray, seg.t_end, t, r_before, &pick,
                                    ),
                                    // Heterogeneous: lights without a point
                                    // take their estimate here (weight 1);
                                    // the segment estimator took the others'
                                    // (`inscatter::heterogeneous`).
                                    Medium::Heterogeneous(_) => {
                                        if scene.lights[pick.index].has_point() {
                                            0.0
                                        } else {
                                            1.0
                                        }
                                    }
                                };
                                if w > 0.0 {
                                    let dw = if null_scattering {
                                        DirectionWeight::NullScattering(path.r)
                                    } else {
                                        DirectionWeight::Direction
                                    };
                                    sample_nee(
                                        scene,
                                        p,
                                        None,
                                        medium,
                                        use_media,
                                        &pick,
                                        eval,
                                        if null_scattering {
                                            ShadowEstimate::NullScattering
                                        } else {
                                            ShadowEstimate::Scene
                                        },
                                        sampler,
                                        counters,
                                    )
                                    .map_or(Rgb::ZERO, |n| n.value * (dw.of(&n) * w))
                                } else {
                                    Rgb::ZERO
                                }
                            }
                            None => Rgb::ZERO,
                        },
                    };
                    if nee != Rgb::ZERO {
                        contribute(&mut l, sink, depth, path.beta * nee);
                    }
                    let ps = phase.sample(d_in, sampler.next_2d());
                    if ps.pdf.is_nan() || ps.pdf <= 0.0 {
                        break;
                    }
                    path.beta *= ps.value / ps.pdf;
                    scatter_pdf = ps.pdf;
                    if null_scattering {
                        r_l = LightRatio::at_vertex(path.r, ps.pdf);
                    }
                    prev_p = p;
                    ray = Ray::new(p, ps.d_out);
                    left = None;
                    if !continue_path(&mut path.beta, depth, settings.rr_depth, sampler, counters) {
                        break;
                    }
                    continue;
                }
                FreeFlight::Escaped { weight, pdf_ratio } => {
                    if null_scattering && scatter_pdf > 0.0 {
                        if !path.add_flight_with_light(weight, pdf_ratio, light_ratio, &mut r_l) {
                            break;
                        }
                    } else if !path.add_flight(weight, pdf_ratio) {
                        break;
                    }
                }
            }
        }

        let beta = path.beta;
        let Some(h) = hit else {
            if let Some(env) = scene.environment() {
                let light = &scene.lights[env];
                if let crate::light::Light::Environment { radiance } = light {
                    let w = if scatter_pdf > 0.0 {
                        if null_scattering {
                            let light_pdf =
                                light.pdf(prev_p, ray.o, ray.d) / scene.lights.len() as f32;
                            unidirectional_weight(path.r, r_l.0, light_pdf)
                        } else {
                            emission_weight(scene, light, prev_p, ray.o, ray.d, scatter_pdf)
                        }
                    } else {
                        1.0
                    };
                    contribute(&mut l, sink, depth, beta * *radiance * w);
                }
            }
            break;
        };

        let surface = &scene.surfaces[h.mesh as usize];
        let le = surface.material.emitted(h.ng, ray.d);
        if max_component(le) > 0.0 {
            let w = match surface.light {
                Some(li) if scatter_pdf > 0.0 => {
                    let light = &scene.lights[li as usize];
                    if null_scattering {
                        let light_pdf = light.pdf(prev_p, h.p, h.ng) / scene.lights.len() as f32;
                        unidirectional_weight(path.r, r_l.0, light_pdf)
                    } else {
                        emission_weight(scene, light, prev_p, h.p, h.ng, scatter_pdf)
                    }
                }
                _ => 1.0,
            };
            contribute(&mut l, sink, depth, beta * le * w);
        }

        if surface.material == crate::material::Material::Null {
            // Guard against geometry that traps a ray between interfaces
            // (a crossing that does not advance): give the path up.
            null_crossings += 1;
            if null_crossings > MAX_NULL_CROSSINGS {
                counters.stuck_paths += 1;
                break;
            }
            if use_media {
                medium = scene.medium_after(&h, ray.d, medium, &mut counters.medium_mismatches);
            }
            (ray, left) = leave::<SURFACE_STARTS>(scene, &h, ray.d, medium);
            continue;
        }

        if depth >= max_depth {
            break;
        }
        depth += 1;
        null_crossings = 0;
        observe(&ScatteringVertex {
            depth,
            in_medium: false,
            throughput: path,
            hero,
        });
        let material = surface.material;
        let d_in = ray.d;
        let ns = h.ns;
        // Reflection only: directions on the far side of the geometric
        // surface are rejected.
        let side = if d_in.dot(h.ng) < 0.0 { h.ng } else { -h.ng };
        let eval = |d: crate::math::Vec3| {
            if d.dot(side) <= 0.0 {
                return (Rgb::ZERO, 0.0);
            }
            material.eval(d_in, d, ns)
        };
        let nee = if null_scattering {
            weighted_nee(
                scene,
                h.p,
                Some(&h),
                medium,
                use_media,
                eval,
                path.r,
                sampler,
                counters,
            )
        } else {
            direct_light(
                scene,
                h.p,
                Some(&h),
                medium,
                use_media,
                eval,
                sampler,
                counters,
            )
        };
        if nee != Rgb::ZERO {
            contribute(&mut l, sink, depth, beta * nee);
        }
        let Some(bs) = material.sample(d_in, ns, sampler.next_2d()) else {
            break;
        };
        if bs.d_out.dot(side) <= 0.0 {
            break;
        }
        path.beta *= bs.weight;
        scatter_pdf = bs.pdf;
        if null_scattering {
            r_l = LightRatio::at_vertex(path.r, bs.pdf);
        }
        prev_p = h.p;
        (ray, left) = leave::<SURFACE_STARTS>(scene, &h, bs.d_out, medium);
        if !continue_path(&mut path.beta, depth, settings.rr_depth, sampler, counters) {
            break;
        }
    }
    l
}

/// A next-event estimate under null-scattering MIS: light pick, shadow ray
/// with the paired estimator, weight [`super::nsmis::nee_weight`] for the
/// path's pdf ratios `r` at the vertex.
#[allow(clippy::too_many_arguments)]
fn weighted_nee(
    scene: &Scene,
    p: crate::math::Vec3,
    surface: Option<&crate::geometry::SurfaceHit>,
    medium: Option<u32>,
    use_media: bool,
    eval: impl Fn(crate::math::Vec3) -> (Rgb, f32),
    r: Rgb,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    let Some(pick) = pick_light(scene, sampler) else {
        return Rgb::ZERO;
    };
    match sample_nee(
        scene,
        p,
        surface,
        medium,
        use_media,
        &pick,
        eval,
        ShadowEstimate::NullScattering,
        sampler,
        counters,
    ) {
        Some(n) => n.value * DirectionWeight::NullScattering(r).of(&n),
        None => Rgb::ZERO,
    }
}

/// After the `depth`-th scattering event: the hard depth cap, then Russian
/// roulette. Returns whether the path goes on.
#[inline]
fn continue_path(
    beta: &mut Rgb,
    depth: u32,
    rr_depth: u32,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> bool {
    if depth >= MAX_PATH_DEPTH {
        counters.depth_capped_paths += 1;
        return false;
    }
    roulette(beta, depth, rr_depth, sampler)
}

/// The survival probability after `depth` scattering events with throughput
/// `beta` (module docs): `min(1, max(beta))` from `rr_depth` on, capped by
/// `((depth - 1) / depth)^2` beyond `max(rr_depth, ROULETTE_SCHEDULE_DEPTH)`.
#[inline]
pub fn survival_probability(beta: Rgb, depth: u32, rr_depth: u32) -> f32 {
    if depth < rr_depth {
        return 1.0;
    }
    let q = max_component(beta).min(1.0);
    if depth > rr_depth.max(ROULETTE_SCHEDULE_DEPTH) {
        let s = (depth - 1) as f32 / depth as f32;
        q.min(s * s)
    } else {
        q
    }
}

/// Russian roulette after `depth` real scattering events; returns whether the
/// path survives (and rescales `beta` if so).
#[inline]
fn roulette(beta: &mut Rgb, depth: u32, rr_depth: u32, sampler: &mut Sampler) -> bool {
    let q = survival_probability(*beta, depth, rr_depth);
    if q.is_nan() || q <= 0.0 {
        return false;
    }
    if q >= 1.0 {
        return true;
    }
    if sampler.next_f32() >= q {
        return false;
    }
    *beta /= q;
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_flights_only_multiply_beta() {
        let mut p = PathThroughput::START;
        assert!(p.add_flight(Rgb::ONE, Rgb::ONE));
        assert_eq!(p, PathThroughput::START);
        assert!(p.add_flight(Rgb::new(0.5, 2.0, 1.0), Rgb::ONE));
        assert_eq!(p.beta, Rgb::new(0.5, 2.0, 1.0));
        assert_eq!(p.r, Rgb::ONE);
    }

    /// Two flights folded in one at a time give `f / mean_k p_k` of their
    /// product, and `r` the normalised product of the pdf ratios.
    #[test]
    fn flights_fold_into_the_path_level_balance_heuristic() {
        let (w1, r1) = (Rgb::new(1.0, 0.2, 3.0), Rgb::new(1.0, 0.25, 2.0));
        let (w2, r2) = (Rgb::new(0.7, 1.0, 0.1), Rgb::new(0.5, 1.0, 0.05));
        let mut p = PathThroughput::START;
        assert!(p.add_flight(w1, r1));
        assert!(p.add_flight(w2, r2));
        let f = w1 * w2;
        let pdf = r1 * r2;
        let mean = pdf.element_sum() / 3.0;
        assert!((p.beta - f / mean).abs().max_element() < 1e-6);
        assert!((p.r - pdf / mean).abs().max_element() < 1e-6);
        assert!((p.r.element_sum() / 3.0 - 1.0).abs() < 1e-6);
    }

    #[test]
    fn a_vanishing_average_ends_the_path() {
        let mut p = PathThroughput::START;
        assert!(!p.add_flight(Rgb::ONE, Rgb::ZERO));
        assert_eq!(p.beta, Rgb::ZERO);
    }

    #[test]
    fn the_survival_schedule_starts_after_its_depth() {
        let one = Rgb::ONE;
        assert_eq!(survival_probability(one * 3.0, 4, 5), 1.0);
        assert_eq!(survival_probability(Rgb::splat(0.5), 5, 5), 0.5);
        assert_eq!(survival_probability(one, ROULETTE_SCHEDULE_DEPTH, 5), 1.0);
        let n = ROULETTE_SCHEDULE_DEPTH + 1;
        let s = (n - 1) as f32 / n as f32;
        assert_eq!(survival_probability(one, n, 5), s * s);
        // The product over the schedule is (D / n)^2.
        let d = ROULETTE_SCHEDULE_DEPTH;
        let prod: f64 = (d + 1..=4 * d)
            .map(|n| survival_probability(one, n, 5) as f64)
            .product();
        assert!((prod - 1.0 / 16.0).abs() < 1e-5, "{prod}");
        // A large rr_depth moves the schedule with it.
        assert_eq!(survival_probability(one, 100, 100), 1.0);
        assert!(survival_probability(one, 101, 100) < 1.0);
    }
}
