//! Shared light transport: shadow rays through media and null interfaces,
//! and next-event estimation with multiple importance sampling.

use super::Counters;
use super::segment::MediumSegment;
use crate::estimator::nsmis::TrackedTransmittance;
use crate::estimator::{self, TransmittanceEstimator};
use crate::geometry::{Crossing, Crossings, RayStart, SurfaceHit, SurfaceStart};
use crate::light::Light;
use crate::math::{Ray, Rgb, Vec2, Vec3, max_component};
use crate::medium::Medium;
use crate::sampling::Sampler;
use crate::sampling::warp::power_heuristic;
use crate::scene::Scene;

/// Where a shadow ray ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShadowEnd {
    /// At this distance from the origin, or never (infinite: directional and
    /// environment lights).
    Distance(f32),
    /// At point light `at`, `dist` from the origin. An opaque triangle whose
    /// plane holds `at` (to within the rounding of the coordinates,
    /// [`crate::geometry::Geometry::plane_holds`]: a lamp placed on a table)
    /// does not occlude it: the segment meets that plane only at its end,
    /// where the hit's rounding put it before or after the end at random
    /// (hostile round 13b: a point light on a floor left 1 in 12 of the wall
    /// pixels it lit black, the wall 2.2% dark, and in fog the marcher 32%).
    Point {
        /// Distance from the origin to the light, along the ray.
        dist: f32,
        /// The light's position.
        at: Vec3,
    },
    /// At a point sampled on scene triangle `prim` (an area light): the ray
    /// stops just short of that triangle's plane
    /// ([`crate::geometry::Geometry::t_short_of`]), so the light's own surface
    /// never occludes it, with no fixed shortening.
    Surface(u32),
}

/// The medium segments of a shadow walk ([`walk_segments`]): the
/// transmittance of each, and what to do with the running product before the
/// walk casts a further ray past a null interface. A closure
/// `segment(m, ray, t_end, counters)` is one (with no roulette).
pub trait ShadowSegments {
    /// The transmittance of the segment `[0, t_end]` of `ray` in medium `m`.
    fn segment(&mut self, m: u32, ray: &Ray, t_end: f32, counters: &mut Counters) -> Rgb;

    /// The transmittance to go on with, given the product `tr` so far, just
    /// past a null interface: before the next medium segment is estimated
    /// (the gathered walk of [`walk_segments`]), or before the scene is
    /// traversed again ([`walk_one_by_one`]). `tr` itself, or an unbiased
    /// Russian roulette on it ([`shadow_roulette`]), whose zero ends the walk
    /// without that work.
    #[inline]
    fn before_crossing(&mut self, tr: Rgb) -> Rgb {
        tr
    }

    /// An extinction `sigma > 0` with `segment(m, ray, t) <= e^{-sigma t}` in
    /// every channel, if the walk may play [`Self::before_crossing`] on that
    /// bound before its first traversal ([`DEEP_START_BOUND`]); `None` (the
    /// default) for no such roulette.
    #[inline]
    fn certain_extinction(&self, m: u32) -> Option<f32> {
        let _ = m;
        None
    }
}

impl<F: FnMut(u32, &Ray, f32, &mut Counters) -> Rgb> ShadowSegments for F {
    #[inline]
    fn segment(&mut self, m: u32, ray: &Ray, t_end: f32, counters: &mut Counters) -> Rgb {
        self(m, ray, t_end, counters)
    }
}

/// Below this running transmittance (its largest channel in magnitude), a Monte Carlo
/// shadow ray plays Russian roulette past each null interface, before a
/// further medium segment or traversal ([`shadow_roulette`]).
pub const SHADOW_ROULETTE_BELOW: f32 = 0.05;

/// Unbiased Russian roulette on a shadow ray's running transmittance `tr`
/// with the uniform number `u`: if `m = max |tr| < SHADOW_ROULETTE_BELOW`
/// (magnitudes: an unbiased estimate may be negative), the
/// walk survives with probability `q = m / SHADOW_ROULETTE_BELOW` and goes
/// on with `tr / q` (largest magnitude `SHADOW_ROULETTE_BELOW`), else it ends
/// with zero; `E[result] = q tr / q = tr`. Above the threshold `tr` is
/// returned and `u` is not needed (the caller draws it only below).
///
/// In a thick medium the segment to the boundary has `tr = e^{-50 d}`,
/// typically far below 1e-3, and whatever follows (a further medium's
/// estimate, or in [`walk_one_by_one`] the traversal from the boundary to
/// the light) would be paid for nothing in almost every case
/// (docs/BENCHMARKS.md, lever 1). Russian roulette is Arvo and Kirk's (1990, "Particle Transport
/// and Image Synthesis"), here on the running transmittance, with a survival
/// probability in proportion to it, so that survivors all carry the
/// threshold.
#[inline]
pub fn shadow_roulette(tr: Rgb, u: f32) -> Rgb {
    let m = max_component(tr.abs());
    if m.is_nan() || m >= SHADOW_ROULETTE_BELOW || m <= 0.0 {
        return tr;
    }
    let q = m / SHADOW_ROULETTE_BELOW;
    if u < q { tr / q } else { Rgb::ZERO }
}

/// Whether a running transmittance estimate is exactly zero in every
/// channel, the one case in which a shadow walk may stop early. Unbiased
/// estimators may be negative (unbiased ray marching, MEDIA.md); stopping
/// on `max <= 0` set those to zero and biased the mean upwards (a thin wall
/// of optical depth 0.5 across a 50-unit shadow ray read +50%, of depth 2
/// ten times too bright: hostile round 4). NaN is not zero.
#[inline]
fn is_zero(tr: Rgb) -> bool {
    tr == Rgb::ZERO
}

/// Walks from `origin` along unit `d` to `end`, starting in medium `medium`,
/// crossing null interfaces (switching medium at each) and stopping at any
/// other surface (which gives zero). `segment(m, ray, t_end, counters)` gives
/// the transmittance of each medium segment `[0, t_end]` of `ray` in medium
/// `m`; the product is returned. Shared by the Monte Carlo shadow rays
/// (through [`walk_segments`], with a roulette) and the ray marcher's
/// deterministic ones.
pub fn walk_transmittance(
    scene: &Scene,
    origin: impl Into<RayStart>,
    d: Vec3,
    end: ShadowEnd,
    medium: Option<u32>,
    counters: &mut Counters,
    segment: impl FnMut(u32, &Ray, f32, &mut Counters) -> Rgb,
) -> Rgb {
    walk_segments(scene, origin, d, end, medium, counters, segment)
}

/// [`walk_transmittance`] with the segments given by a [`ShadowSegments`],
/// which may also play a roulette before going on past a null interface.
///
/// One traversal gathers every triangle between the origin and the end
/// ([`Geometry::crossings`](crate::geometry::Geometry::crossings)), stopping
/// at the first opaque one (zero); the medium segments between the sorted
/// crossings are then estimated in order. A shadow ray from a medium inside a
/// null boundary to a lamp outside it costs one traversal instead of one per
/// interface plus one, and no hit record, ray offset or light-plane distance
/// per interface (issue 11). A walk crossing more than
/// [`GATHERED_CROSSINGS`] triangles goes back to one closest-hit query per
/// interface from the origin ([`walk_one_by_one`]; nothing has been drawn
/// from the sampler by then, but for the deep-start roulette).
///
/// A ray that starts deep in a certainly attenuating medium (a homogeneous
/// one, for the Monte Carlo segments) first asks whether its first interface
/// lies within a bounded distance; if not, its transmittance is below
/// [`DEEP_START_BOUND`] and a roulette decides, before the traversal,
/// whether the walk is made at all (unbiased; see the constant).
pub fn walk_segments(
    scene: &Scene,
    origin: impl Into<RayStart>,
    d: Vec3,
    end: ShadowEnd,
    medium: Option<u32>,
    counters: &mut Counters,
    mut segments: impl ShadowSegments,
) -> Rgb {
    let start = origin.into();
    let ray = Ray::new(start.o, d);
    let t_end = match end {
        ShadowEnd::Distance(dist) | ShadowEnd::Point { dist, .. } => dist,
        ShadowEnd::Surface(prim) => match scene.geometry.t_short_of(&ray, prim) {
            Some(t) => t,
            // The light's plane is not ahead: nothing is left between.
            None => return Rgb::ONE,
        },
    };
    let mut weight = 1.0;
    if let Some(m) = medium
        && let Some(sigma) = segments.certain_extinction(m)
    {
        let s = DEEP_START_BOUND.ln() / -sigma;
        if s < 0.5 * t_end {
            counters.rays += 1;
            if scene.geometry.intersect_hit(&ray, 0.0, s).is_none() {
                // The first interface is beyond `s`: the transmittance is at
                // most DEEP_START_BOUND. Roulette before the traversal.
                let kept = segments.before_crossing(Rgb::splat(DEEP_START_BOUND));
                if is_zero(kept) {
                    return Rgb::ZERO;
                }
                weight = kept.x / DEEP_START_BOUND;
            }
        }
    }
    let tr = match walk_gathered(
        scene,
        ray,
        start.surface,
        (t_end, end),
        medium,
        counters,
        &mut segments,
    ) {
        Some(tr) => tr,
        None => walk_one_by_one(scene, start, d, end, medium, counters, &mut segments),
    };
    tr * weight
}

/// The bound on a shadow ray's transmittance below which [`walk_segments`]
/// plays its roulette before the traversal, for rays that start deep in a
/// medium whose segments are certainly attenuated
/// ([`ShadowSegments::certain_extinction`] `sigma`): if a closest-hit query
/// over the first `s = ln(1 / DEEP_START_BOUND) / sigma` of the ray finds
/// nothing, the first segment is longer than `s` and the transmittance at
/// most `e^{-sigma s}` = this bound, so [`ShadowSegments::before_crossing`]
/// of the bound (survival `q = bound / SHADOW_ROULETTE_BELOW` = 5% with the
/// renderer's roulette) decides whether the whole walk is made, and
/// survivors carry `1 / q`. Unbiased for any `q` fixed before the walk's
/// outcome (`E = q tr / q`), and survivors' estimates stay at most
/// `SHADOW_ROULETTE_BELOW`, as the roulette past an interface keeps them.
/// In the thick peer medium (`sigma_t` 50, mean free path 0.02) most
/// shadow rays start more than `s = 0.12` from the boundary, and the bounded
/// query mostly ends at once (at the tree's root, or in the flat layout of
/// few-triangle scenes at its plane cull; issue 11). The query is made only
/// when `s` is under half the way to the light, where it can save a
/// traversal of the rest.
pub const DEEP_START_BOUND: f32 = SHADOW_ROULETTE_BELOW * SHADOW_ROULETTE_BELOW;

/// The crossings one shadow traversal gathers ([`walk_segments`]): enough for
/// a ray through several closed boundaries (two per boundary), on the stack.
pub const GATHERED_CROSSINGS: usize = 16;

/// [`walk_segments`] from the crossings of one traversal; `None` if they are
/// more than [`GATHERED_CROSSINGS`].
///
/// The crossings are sorted by `t` (then triangle index, so ties are broken
/// the same way every time), and the medium after each is chosen by the
/// side it is crossed from ([`Scene::medium_after_prim`]), so two triangles
/// crossed at one point (a shared edge) leave the same medium. Segment `i`
/// is estimated on a ray from `origin + t_i d`, the first from the surface
/// point the ray left (`surface`, [`MediumSegment`]); the roulette is played
/// before each segment in a medium after the first.
#[inline(always)]
fn walk_gathered<S: ShadowSegments>(
    scene: &Scene,
    ray: Ray,
    surface: Option<SurfaceStart>,
    (t_end, end): (f32, ShadowEnd),
    mut medium: Option<u32>,
    counters: &mut Counters,
    segments: &mut S,
) -> Option<Rgb> {
    let d = ray.d;
    let mut buf = [Crossing::default(); GATHERED_CROSSINGS];
    counters.rays += 1;
    let lamp_surface = |prim: u32| match end {
        ShadowEnd::Point { at, .. } => scene.geometry.plane_holds(prim, at),
        _ => false,
    };
    let n = match scene
        .geometry
        .crossings(&ray, 0.0, t_end, &mut buf, |prim| {
            scene.is_opaque(prim) && !lamp_surface(prim)
        }) {
        Crossings::Found(n) => n,
        Crossings::Blocked => return Some(Rgb::ZERO),
        Crossings::Overflow => return None,
    };
    // The opaque surfaces a point light lies on, passed over above, are
    // not interfaces either.
    let n = if matches!(end, ShadowEnd::Point { .. }) {
        let mut kept = 0;
        for i in 0..n {
            if !scene.is_opaque(buf[i].prim) {
                buf[kept] = buf[i];
                kept += 1;
            }
        }
        kept
    } else {
        n
    };
    let crossings = &mut buf[..n];
    crossings.sort_unstable_by(|a, b| a.t.total_cmp(&b.t).then(a.prim.cmp(&b.prim)));
    let mut tr = Rgb::ONE;
    let mut start = 0.0f32;
    for i in 0..=n {
        let stop = crossings.get(i).map_or(t_end, |c| c.t);
        if let Some(m) = medium {
            let (seg_ray, length) = match surface {
                Some(_) if i == 0 => {
                    let seg = MediumSegment::new(&ray, surface, stop, || {
                        end_plane(scene, crossings.first().map(|c| c.prim), end, d)
                    });
                    (seg.ray, seg.t_end)
                }
                _ if i == 0 => (ray, stop),
                _ => (Ray::new(ray.at(start), d), stop - start),
            };
            tr *= segments.segment(m, &seg_ray, length, counters);
            if is_zero(tr) {
                return Some(Rgb::ZERO);
            }
        }
        let Some(c) = crossings.get(i) else {
            break;
        };
        // A second triangle of the same mesh crossed at the same point (a
        // ray through a shared edge or vertex, whose faces' `t` may round
        // apart) is one crossing of that surface, not a contradiction of its
        // declarations.
        let repeat = i > 0 && {
            let p = &crossings[i - 1];
            scene
                .geometry
                .one_passage(ray.o, d, (p.prim, p.t), (c.prim, c.t))
        };
        let mut ignored = 0;
        let mismatches = if repeat {
            &mut ignored
        } else {
            &mut counters.medium_mismatches
        };
        medium = scene.medium_after_prim(c.prim, d, medium, mismatches);
        start = c.t;
        if medium.is_some() {
            tr = segments.before_crossing(tr);
            if is_zero(tr) {
                return Some(Rgb::ZERO);
            }
        }
    }
    Some(tr)
}

/// The unit normal of the plane a shadow ray's segment ends on, for
/// [`MediumSegment::new`]: the next interface's (triangle `next`, if the
/// segment ends on one), else the walk's end: the light triangle's for an
/// area light, the ray's direction for a point at a finite distance, `None`
/// for an infinite ray.
#[inline]
fn end_plane(scene: &Scene, next: Option<u32>, end: ShadowEnd, d: Vec3) -> Option<Vec3> {
    match (next, end) {
        (Some(prim), _) | (None, ShadowEnd::Surface(prim)) => Some(scene.geometry.normal(prim)),
        (None, ShadowEnd::Distance(dist)) if dist.is_finite() => Some(d),
        (None, ShadowEnd::Point { .. }) => Some(d),
        (None, ShadowEnd::Distance(_)) => None,
    }
}

/// [`walk_segments`] by one closest-hit query per interface, each from the
/// previous hit's spawn origin, with the roulette before each traversal
/// past a null interface: the walk for rays crossing more triangles than
/// [`walk_gathered`] holds (public as the tests' second way to the same
/// transmittance).
pub fn walk_one_by_one<S: ShadowSegments>(
    scene: &Scene,
    origin: impl Into<RayStart>,
    d: Vec3,
    end: ShadowEnd,
    mut medium: Option<u32>,
    counters: &mut Counters,
    segments: &mut S,
) -> Rgb {
    let mut start = origin.into();
    let target = match end {
        ShadowEnd::Distance(dist) => dist.is_finite().then(|| start.o + d * dist),
        ShadowEnd::Point { at, .. } => Some(at),
        ShadowEnd::Surface(_) => None,
    };
    let mut tr = Rgb::ONE;
    // A bound on interface crossings guards against pathological geometry.
    for i in 0..256 {
        let o = start.o;
        let ray = Ray::new(o, d);
        let surface_end = matches!(end, ShadowEnd::Surface(_));
        let remaining = match end {
            ShadowEnd::Distance(dist) | ShadowEnd::Point { dist, .. } if i == 0 => dist,
            ShadowEnd::Distance(_) | ShadowEnd::Point { .. } => match target {
                Some(t) => {
                    let r = (t - o).dot(d);
                    if r <= 0.0 {
                        return tr;
                    }
                    r
                }
                None => f32::INFINITY,
            },
            ShadowEnd::Surface(prim) => match scene.geometry.t_short_of(&ray, prim) {
                Some(t) => t,
                // The light's plane is not ahead: nothing is left between.
                None => return tr,
            },
        };
        if i > 0 && !surface_end {
            tr = segments.before_crossing(tr);
            if is_zero(tr) {
                return Rgb::ZERO;
            }
        }
        counters.rays += 1;
        let hit = scene.geometry.intersect_hit(&ray, 0.0, remaining);
        let seg_end = hit.map_or(remaining, |h| h.t);
        if let Some(m) = medium {
            let seg = MediumSegment::new(&ray, start.surface, seg_end, || {
                end_plane(scene, hit.map(|h| h.prim), end, d)
            });
            tr *= segments.segment(m, &seg.ray, seg.t_end, counters);
            if is_zero(tr) {
                return Rgb::ZERO;
            }
        }
        let Some(h) = hit else {
            return tr;
        };
        if scene.is_opaque(h.prim) {
            return match end {
                // The surface the lamp lies on, met at the lamp.
                ShadowEnd::Point { at, .. } if scene.geometry.plane_holds(h.prim, at) => tr,
                _ => Rgb::ZERO,
            };
        }
        // The roulette before the traversal past this null interface.
        // Towards a lamp it is played here, before the next origin and the
        // f64 plane crossing of the next segment are computed (no random
        // number is drawn between here and there, so the same walk): most
        // shadow rays out of a dense medium end here, and computing the
        // crossing first made almost half of those calls for nothing (thick
        // peer scene: 97,895 crossings for 53,658 traversals). A walk whose
        // next origin is already past the light's plane (a lamp on a null
        // boundary) now plays the roulette too; unbiased either way.
        if surface_end && i + 1 < 256 {
            tr = segments.before_crossing(tr);
            if is_zero(tr) {
                return Rgb::ZERO;
            }
        }
        let h = scene.geometry.surface_hit(h, &ray);
        medium = scene.medium_after(&h, d, medium, &mut counters.medium_mismatches);
        start = scene.spawn(&h, d, medium);
    }
    tr
}

/// Transmittance from `origin` along unit `d` to `end`, starting in medium
/// `medium`, through media and null interfaces (see
/// [`walk_transmittance`]). Each medium segment is estimated with
/// `estimator` (homogeneous media always use the closed form); with
/// `use_media = false` media are ignored (the `path` integrator). Past each
/// null interface, before a further medium segment (or traversal), the
/// running product plays [`shadow_roulette`] (unbiased), so a ray already
/// nearly extinguished by a medium rarely pays for more.
#[allow(clippy::too_many_arguments)]
pub fn shadow_transmittance(
    scene: &Scene,
    origin: impl Into<RayStart>,
    d: Vec3,
    end: ShadowEnd,
    medium: Option<u32>,
    estimator: TransmittanceEstimator,
    use_media: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    walk_segments(
        scene,
        origin,
        d,
        end,
        medium,
        counters,
        MonteCarloSegments {
            scene,
            estimator,
            use_media,
            sampler,
        },
    )
}

/// The segments of a Monte Carlo shadow ray ([`shadow_transmittance`]).
struct MonteCarloSegments<'a> {
    scene: &'a Scene,
    estimator: TransmittanceEstimator,
    use_media: bool,
    sampler: &'a mut Sampler,
}

impl ShadowSegments for MonteCarloSegments<'_> {
    fn segment(&mut self, m: u32, ray: &Ray, t_end: f32, counters: &mut Counters) -> Rgb {
        if !self.use_media {
            return Rgb::ONE;
        }
        let m = m as usize;
        estimator::transmittance(
            self.estimator,
            &self.scene.media[m],
            ray,
            0.0,
            t_end,
            self.sampler,
            &mut counters.media[m],
        )
    }

    #[inline]
    fn before_crossing(&mut self, tr: Rgb) -> Rgb {
        if max_component(tr.abs()) < SHADOW_ROULETTE_BELOW {
            shadow_roulette(tr, self.sampler.next_f32())
        } else {
            tr
        }
    }

    /// Homogeneous media: the closed form, `e^{-sigma_t t}` per channel, so
    /// the smallest channel of `sigma_t` bounds every one.
    #[inline]
    fn certain_extinction(&self, m: u32) -> Option<f32> {
        if !self.use_media {
            return None;
        }
        match &self.scene.media[m as usize] {
            Medium::Homogeneous(h) => {
                let sigma = h.sigma_t().min_element();
                (sigma > 0.0 && sigma.is_finite()).then_some(sigma)
            }
            Medium::Heterogeneous(_) => None,
        }
    }
}

/// One next-event estimate from a scattering vertex at `p`.
///
/// Picks a light uniformly, samples it, evaluates the scattering function with
/// `eval(d) -> (f, pdf)` (BSDF times cosine or phase function, and the density
/// with which the vertex's own sampling would pick `d`), and returns
/// `f * Tr * L / pdf_light`, MIS-weighted against the vertex's sampling for
/// area and environment lights. `surface` is the hit at a surface vertex
/// (its point is `p`; the shadow ray leaves from
/// [`Scene::spawn`] of it), `None` in a medium.
///
/// **Chromatic media.** `Tr` is the scene's transmittance estimator run per
/// channel (unbiased for every channel; no hero is involved). The caller
/// multiplies the result by the path's `beta`, which is already divided by
/// the average of the channels' path pdfs (path-level spectral MIS,
/// [`super::volpath`]). The MIS weight is the power heuristic on direction
/// pdfs only: `w = pdf_light^2 / (pdf_light^2 + pdf_scatter^2)` with
/// `pdf_light` = light selection probability times the light's solid-angle
/// density at `d`, and `pdf_scatter` = the phase function's or BSDF's density
/// of `d`; [`emission_weight`] gives the continuation the complementary
/// weight with the same two pdfs. Neither depends on the channel, so they are
/// the hero channel's and every other channel's alike; the transmittance to
/// the light stays out of both, because each strategy estimates it unbiasedly
/// on its own (here `Tr`, there the continuation's free flights), which keeps
/// `w_light + w_scatter = 1` for every direction.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn direct_light(
    scene: &Scene,
    p: Vec3,
    surface: Option<&SurfaceHit>,
    medium: Option<u32>,
    use_media: bool,
    eval: impl Fn(Vec3) -> (Rgb, f32),
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    let n = scene.lights.len();
    if n == 0 {
        return Rgb::ZERO;
    }
    let u_light = sampler.next_f32();
    let u_prim = sampler.next_f32();
    let u = sampler.next_2d();
    let idx = ((u_light * n as f32) as usize).min(n - 1);
    let select_pdf = 1.0 / n as f32;
    let light = &scene.lights[idx];
    let Some(ls) = light.sample(&scene.geometry, p, u_prim, u) else {
        return Rgb::ZERO;
    };
    if ls.pdf <= 0.0 || max_component(ls.radiance) <= 0.0 {
        return Rgb::ZERO;
    }
    let (f, scatter_pdf) = eval(ls.d);
    if max_component(f) <= 0.0 {
        return Rgb::ZERO;
    }
    let (origin, end) = shadow_start(scene, p, surface, medium, &ls);
    let tr = shadow_transmittance(
        scene,
        origin,
        ls.d,
        end,
        medium,
        scene.settings.transmittance,
        use_media,
        sampler,
        counters,
    );
    if is_zero(tr) {
        return Rgb::ZERO;
    }
    let light_pdf = select_pdf * ls.pdf;
    let weight = if ls.is_delta {
        1.0
    } else {
        power_heuristic(light_pdf, scatter_pdf)
    };
    f * tr * ls.radiance * (weight / light_pdf)
}

/// MIS weight for emission found by the vertex's own sampling (BSDF or phase
/// function, density `scatter_pdf`) on light `light`, seen from `p_prev`;
/// `q`, `ng` describe the point hit on an area light. The power heuristic
/// `scatter_pdf^2 / (scatter_pdf^2 + pdf_light^2)`, the complement of
/// [`direct_light`]'s weight (direction pdfs only, the same for every channel).
pub fn emission_weight(
    scene: &Scene,
    light: &Light,
    p_prev: Vec3,
    q: Vec3,
    ng: Vec3,
    scatter_pdf: f32,
) -> f32 {
    let light_pdf = light.pdf(p_prev, q, ng) / scene.lights.len() as f32;
    power_heuristic(scatter_pdf, light_pdf)
}

/// A light chosen for one next-event estimate, with the random numbers that
/// place the point on it: drawn first, so that equiangular sampling can aim
/// at the same point its connection then reaches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightPick {
    /// Index into `Scene::lights`.
    pub index: usize,
    /// Probability of choosing it (uniform over lights).
    pub select_pdf: f32,
    /// Random number choosing the triangle of an area light.
    pub u_prim: f32,
    /// Random numbers of the point (or direction) on it.
    pub u: Vec2,
}

impl LightPick {
    /// The point of a point or area light this pick connects to (see
    /// [`Light::sample_point`]); `None` for directional and environment lights.
    pub fn point(&self, scene: &Scene) -> Option<Vec3> {
        scene.lights[self.index].sample_point(&scene.geometry, self.u_prim, self.u)
    }
}

/// Chooses a light uniformly and draws its point's numbers, in the order
/// [`direct_light`] draws them; `None` in a scene without lights.
pub fn pick_light(scene: &Scene, sampler: &mut Sampler) -> Option<LightPick> {
    let n = scene.lights.len();
    if n == 0 {
        return None;
    }
    let u_light = sampler.next_f32();
    let u_prim = sampler.next_f32();
    let u = sampler.next_2d();
    Some(LightPick {
        index: ((u_light * n as f32) as usize).min(n - 1),
        select_pdf: 1.0 / n as f32,
        u_prim,
        u,
    })
}

/// How the shadow ray of a next-event estimate estimates transmittance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadowEstimate {
    /// The scene's transmittance estimator (direction-only MIS).
    Scene,
    /// The estimate paired with the scene's free-flight estimator, with the
    /// strategies' pdfs (null-scattering MIS, [`crate::estimator::nsmis`]).
    NullScattering,
}

/// One next-event estimate before its MIS weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeeSample {
    /// `f * Tr * L / pdf_light` per channel (no MIS weight applied).
    pub value: Rgb,
    /// Light selection probability times the solid-angle density of the
    /// direction (1 for point and directional lights).
    pub light_pdf: f32,
    /// The vertex's own (phase function or BSDF) density of the direction.
    pub scatter_pdf: f32,
    /// A point or directional light: no other strategy reaches it.
    pub is_delta: bool,
    /// The shadow ray's strategy pdfs ([`ShadowEstimate::NullScattering`];
    /// all 1 otherwise).
    pub tracked: TrackedTransmittance,
}

impl NeeSample {
    /// The direction-only MIS weight of [`direct_light`]: the power heuristic
    /// of `light_pdf` against `scatter_pdf`, 1 for delta lights.
    pub fn direction_weight(&self) -> f32 {
        if self.is_delta {
            1.0
        } else {
            power_heuristic(self.light_pdf, self.scatter_pdf)
        }
    }
}

/// The shadow ray's origin and end toward a light sample `ls` from a vertex
/// at `p`: `surface` is the hit at a surface vertex (the ray leaves from
/// [`Scene::spawn`] of it), `None` in a medium; an area light's ray
/// ends short of the sampled triangle's plane ([`ShadowEnd::Surface`]).
/// Shared by [`direct_light`] and [`sample_nee`].
#[inline(always)]
fn shadow_start(
    scene: &Scene,
    p: Vec3,
    surface: Option<&SurfaceHit>,
    medium: Option<u32>,
    ls: &crate::light::LightSample,
) -> (RayStart, ShadowEnd) {
    let start = match surface {
        Some(h) => scene.spawn(h, ls.d, medium),
        None => RayStart::from(p),
    };
    let end = match (ls.prim, ls.point) {
        (Some(prim), _) => ShadowEnd::Surface(prim),
        (None, Some(at)) => ShadowEnd::Point {
            dist: ls.dist - (start.o - p).dot(ls.d),
            at,
        },
        (None, None) if ls.dist.is_finite() => {
            ShadowEnd::Distance(ls.dist - (start.o - p).dot(ls.d))
        }
        (None, None) => ShadowEnd::Distance(f32::INFINITY),
    };
    (start, end)
}

/// One next-event estimate from a vertex at `p` toward the light `pick`
/// (see [`direct_light`] for `surface`, `eval` and the chromatic rules), without
/// its MIS weight; `None` when it contributes nothing (occluded, behind the
/// light, zero scattering, zero transmittance).
#[allow(clippy::too_many_arguments)]
pub fn sample_nee(
    scene: &Scene,
    p: Vec3,
    surface: Option<&SurfaceHit>,
    medium: Option<u32>,
    use_media: bool,
    pick: &LightPick,
    eval: impl Fn(Vec3) -> (Rgb, f32),
    shadow: ShadowEstimate,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Option<NeeSample> {
    let light = &scene.lights[pick.index];
    let ls = light.sample(&scene.geometry, p, pick.u_prim, pick.u)?;
    if ls.pdf <= 0.0 || max_component(ls.radiance) <= 0.0 {
        return None;
    }
    let (f, scatter_pdf) = eval(ls.d);
    if max_component(f) <= 0.0 {
        return None;
    }
    let (origin, end) = shadow_start(scene, p, surface, medium, &ls);
    let tracked = match shadow {
        ShadowEstimate::Scene => TrackedTransmittance {
            tr: shadow_transmittance(
                scene,
                origin,
                ls.d,
                end,
                medium,
                scene.settings.transmittance,
                use_media,
                sampler,
                counters,
            ),
            light: Rgb::ONE,
            uni: Rgb::ONE,
        },
        ShadowEstimate::NullScattering => tracked_shadow(
            scene, origin, ls.d, end, medium, use_media, sampler, counters,
        ),
    };
    if max_component(tracked.tr.abs()) <= 0.0 {
        return None;
    }
    let light_pdf = pick.select_pdf * ls.pdf;
    Some(NeeSample {
        value: f * tracked.tr * ls.radiance / light_pdf,
        light_pdf,
        scatter_pdf,
        is_delta: ls.is_delta,
        tracked,
    })
}

/// [`shadow_transmittance`] with the null-scattering strategies' pdfs: each
/// medium segment is estimated by the estimator paired with the scene's
/// free-flight estimator ([`crate::estimator::nsmis`]) and the products are
/// returned.
#[allow(clippy::too_many_arguments)]
pub fn tracked_shadow(
    scene: &Scene,
    origin: impl Into<RayStart>,
    d: Vec3,
    end: ShadowEnd,
    medium: Option<u32>,
    use_media: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> TrackedTransmittance {
    let mut acc = TrackedTransmittance::CLEAR;
    let tr = walk_transmittance(
        scene,
        origin,
        d,
        end,
        medium,
        counters,
        |m, ray, t_end, counters| {
            if !use_media {
                return Rgb::ONE;
            }
            let m = m as usize;
            let seg = crate::estimator::nsmis::transmittance(
                scene.settings.free_flight,
                &scene.media[m],
                ray,
                0.0,
                t_end,
                sampler,
                &mut counters.media[m],
            );
            acc = acc.then(seg);
            seg.tr
        },
    );
    TrackedTransmittance { tr, ..acc }
}
