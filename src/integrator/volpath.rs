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
//! Russian roulette is applied after real scattering events only, once
//! `rr_depth` events have happened, with survival probability
//! `min(1, max(beta))`.

use super::Counters;
use super::transport::{direct_light, emission_weight};
use crate::estimator::{self, FreeFlight};
use crate::math::{Ray, Rgb, max_component};
use crate::sampling::Sampler;
use crate::scene::Scene;

/// Consecutive null-interface crossings after which a path is abandoned as
/// stuck (counted in [`Counters::stuck_paths`]).
pub const MAX_NULL_CROSSINGS: u32 = 1024;

/// `a / b` per channel with `0 / 0 = 0`.
#[inline]
pub fn safe_ratio(a: Rgb, b: Rgb) -> Rgb {
    Rgb::new(
        if b.x > 0.0 { a.x / b.x } else { 0.0 },
        if b.y > 0.0 { a.y / b.y } else { 0.0 },
        if b.z > 0.0 { a.z / b.z } else { 0.0 },
    )
}

/// Radiance arriving at the camera along `ray`. `use_media = false` gives the
/// surfaces-only `path` integrator.
pub fn radiance(
    scene: &Scene,
    mut ray: Ray,
    use_media: bool,
    sampler: &mut Sampler,
    counters: &mut Counters,
) -> Rgb {
    let settings = &scene.settings;
    let max_depth = settings.max_depth.unwrap_or(u32::MAX);
    let mut l = Rgb::ZERO;
    let mut beta = Rgb::ONE;
    let mut depth = 0u32;
    let mut medium = if use_media { scene.camera_medium } else { None };
    // Density of the direction the current ray was sampled with; 0 for camera
    // rays and straight continuations (no MIS on what they find).
    let mut scatter_pdf = 0.0f32;
    let mut prev_p = ray.o;
    counters.paths += 1;
    let mut null_crossings = 0u32;

    loop {
        counters.rays += 1;
        let hit = scene.geometry.intersect(&ray, 0.0, f32::INFINITY);
        let t_hit = hit.as_ref().map_or(f32::INFINITY, |h| h.t);

        if let Some(mid) = medium {
            let m = &scene.media[mid as usize];
            match estimator::sample_free_flight(
                settings.free_flight,
                m,
                &ray,
                0.0,
                t_hit,
                sampler,
                &mut counters.media[mid as usize],
            ) {
                FreeFlight::Collision {
                    t,
                    weight,
                    sigma_a,
                    sigma_s,
                } => {
                    beta *= weight;
                    let sigma_t = sigma_a + sigma_s;
                    if m.has_emission() {
                        l += beta * safe_ratio(sigma_a, sigma_t) * m.emission();
                    }
                    if depth >= max_depth {
                        break;
                    }
                    beta *= safe_ratio(sigma_s, sigma_t);
                    if max_component(beta) <= 0.0 {
                        break;
                    }
                    depth += 1;
                    null_crossings = 0;
                    let p = ray.at(t);
                    let phase = m.phase();
                    let d_in = ray.d;
                    l += beta
                        * direct_light(
                            scene,
                            p,
                            None,
                            medium,
                            use_media,
                            |d| {
                                let (v, pdf) = phase.eval_pdf(d_in, d);
                                (Rgb::splat(v), pdf)
                            },
                            sampler,
                            counters,
                        );
                    let ps = phase.sample(d_in, sampler.next_2d());
                    if ps.pdf.is_nan() || ps.pdf <= 0.0 {
                        break;
                    }
                    beta *= ps.value / ps.pdf;
                    scatter_pdf = ps.pdf;
                    prev_p = p;
                    ray = Ray::new(p, ps.d_out);
                    if !roulette(&mut beta, depth, settings.rr_depth, sampler) {
                        break;
                    }
                    continue;
                }
                FreeFlight::Escaped { weight } => {
                    beta *= weight;
                    if max_component(beta) <= 0.0 {
                        break;
                    }
                }
            }
        }

        let Some(h) = hit else {
            if let Some(env) = scene.environment() {
                let light = &scene.lights[env];
                if let crate::light::Light::Environment { radiance } = light {
                    let w = if scatter_pdf > 0.0 {
                        emission_weight(scene, light, prev_p, ray.o, ray.d, scatter_pdf)
                    } else {
                        1.0
                    };
                    l += beta * *radiance * w;
                }
            }
            break;
        };

        let surface = &scene.surfaces[h.mesh as usize];
        let le = surface.material.emitted(h.ng, ray.d);
        if max_component(le) > 0.0 {
            let w = match surface.light {
                Some(li) if scatter_pdf > 0.0 => emission_weight(
                    scene,
                    &scene.lights[li as usize],
                    prev_p,
                    h.p,
                    h.ng,
                    scatter_pdf,
                ),
                _ => 1.0,
            };
            l += beta * le * w;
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
                medium = scene.medium_after(&h, ray.d, medium);
            }
            ray = Ray::new(h.spawn_origin(ray.d), ray.d);
            continue;
        }

        if depth >= max_depth {
            break;
        }
        depth += 1;
        null_crossings = 0;
        let material = surface.material;
        let d_in = ray.d;
        let ns = h.ns;
        // Reflection only: directions on the far side of the geometric
        // surface are rejected.
        let side = if d_in.dot(h.ng) < 0.0 { h.ng } else { -h.ng };
        l += beta
            * direct_light(
                scene,
                h.p,
                Some(&h),
                medium,
                use_media,
                |d| {
                    if d.dot(side) <= 0.0 {
                        return (Rgb::ZERO, 0.0);
                    }
                    material.eval(d_in, d, ns)
                },
                sampler,
                counters,
            );
        let Some(bs) = material.sample(d_in, ns, sampler.next_2d()) else {
            break;
        };
        if bs.d_out.dot(side) <= 0.0 {
            break;
        }
        beta *= bs.weight;
        scatter_pdf = bs.pdf;
        prev_p = h.p;
        ray = Ray::new(h.spawn_origin(bs.d_out), bs.d_out);
        if !roulette(&mut beta, depth, settings.rr_depth, sampler) {
            break;
        }
    }
    l
}

/// Russian roulette after `depth` real scattering events; returns whether the
/// path survives (and rescales `beta` if so).
#[inline]
fn roulette(beta: &mut Rgb, depth: u32, rr_depth: u32, sampler: &mut Sampler) -> bool {
    if depth < rr_depth {
        return true;
    }
    let q = max_component(*beta).min(1.0);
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
