//! The deterministic ray marcher (`raymarch`): the ground truth for single
//! scattering.
//!
//! No random numbers are used. Each pixel is the mean of an `n x n` grid of
//! sub-pixel rays through the cell centres (`raymarch.subpixels`). Along a
//! camera ray, each medium segment is cut into equal steps no longer than
//! `raymarch.step`, and the in-scattered and emitted radiance
//! `T(t) (sigma_s(t) L_s(t) + sigma_a(t) L_e)` is integrated with the chosen
//! rule; the camera transmittance `T` is advanced with `exp(-sigma_t h)` per
//! step (never the lecture's `1 - sigma_t h`, which goes negative):
//!
//! - `left`: integrand and extinction at the start of each step (first order);
//! - `midpoint`: integrand at the step's middle, with `T` advanced by half a
//!   step to get there (second order);
//! - `trapezoid`: mean of the integrand at both ends, `T` advanced with the
//!   mean extinction (second order).
//!
//! `L_s(t)` is the direct light at `t`: a sum over lights of phase function x
//! transmittance toward the light x light radiance. Point and directional
//! lights are exact; area lights are integrated with a fixed rule (each
//! triangle cut into `k^2` similar sub-triangles, evaluated at their
//! centroids); the constant environment with a spherical Fibonacci set of
//! directions. Transmittance toward lights is either exact (the medium's
//! deterministic optical depth: closed forms, or Simpson's rule per voxel for
//! trilinear grids) or marched with the same step and rule. Opaque surfaces
//! hit by the camera ray are lit directly the same way and attenuated;
//! emitters and the environment seen directly are attenuated.
//!
//! This computes exactly the single-scattering quantity of
//! [`super::volpath`] with `max_depth = 1`.

use super::transport::{ShadowEnd, walk_transmittance};
use super::{Counters, QuadratureRule};
use crate::geometry::SurfaceHit;
use crate::light::Light;
use crate::material::Material;
use crate::math::{DVec3, Ray, Rgb, Vec3, max_component};
use crate::medium::Medium;
use crate::scene::Scene;
use std::f32::consts::PI;

/// Radiance along a camera ray, deterministically.
pub fn radiance(scene: &Scene, mut ray: Ray, counters: &mut Counters) -> Rgb {
    let rm = scene.settings.raymarch;
    let mut l = Rgb::ZERO;
    let mut tr = Rgb::ONE;
    let mut medium = scene.camera_medium;
    counters.paths += 1;
    for _ in 0..256 {
        counters.rays += 1;
        let hit = scene.geometry.intersect(&ray, 0.0, f32::INFINITY);
        let t_end = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
        if let Some(mid) = medium {
            let m = &scene.media[mid as usize];
            if let Some((t0, t1)) = extent(m, &ray, t_end) {
                l += march_camera_segment(scene, m, medium, &ray, t0, t1, &mut tr, counters);
            }
            if max_component(tr) < rm.cutoff_transmittance {
                return l;
            }
        }
        let Some(h) = hit else {
            if let Some(env) = scene.environment()
                && let Light::Environment { radiance } = scene.lights[env]
            {
                l += tr * radiance;
            }
            return l;
        };
        let surface = &scene.surfaces[h.mesh as usize];
        l += tr * surface.material.emitted(h.ng, ray.d);
        if surface.material == Material::Null {
            medium = scene.medium_after(&h, ray.d, medium);
            ray = Ray::new(h.spawn_origin(ray.d), ray.d);
            continue;
        }
        let material = surface.material;
        let d_in = ray.d;
        let side = if d_in.dot(h.ng) < 0.0 { h.ng } else { -h.ng };
        let ns = h.ns;
        l += tr
            * direct_light(
                scene,
                h.p,
                Some(&h),
                medium,
                |d| {
                    if d.dot(side) <= 0.0 {
                        Rgb::ZERO
                    } else {
                        material.eval(d_in, d, ns).0
                    }
                },
                counters,
            );
        return l;
    }
    l
}

/// The part of `[0, t_end]` where medium `m` can be non-zero along `ray`.
fn extent(m: &Medium, ray: &Ray, t_end: f32) -> Option<(f32, f32)> {
    match m.bounds() {
        None => Some((0.0, t_end)),
        Some((lo, hi)) => {
            let inv = ray.d.recip();
            let a = (lo - ray.o) * inv;
            let b = (hi - ray.o) * inv;
            let tmin = a.min(b);
            let tmax = a.max(b);
            let t0 = tmin.x.max(tmin.y).max(tmin.z).max(0.0);
            let t1 = tmax.x.min(tmax.y).min(tmax.z).min(t_end);
            // NaN from 0 * inf (a ray in a slab face) fails both tests: skip it.
            if t0 < t1 { Some((t0, t1)) } else { None }
        }
    }
}

/// Integrates in-scattering and emission over `[t0, t1]` of a camera ray in
/// medium `m`, updating the camera transmittance `tr`.
#[allow(clippy::too_many_arguments)]
fn march_camera_segment(
    scene: &Scene,
    m: &Medium,
    medium: Option<u32>,
    ray: &Ray,
    t0: f32,
    t1: f32,
    tr: &mut Rgb,
    counters: &mut Counters,
) -> Rgb {
    let rm = scene.settings.raymarch;
    let phase = m.phase();
    let d_in = ray.d;
    let source = |t: f32, counters: &mut Counters| -> (Rgb, Rgb) {
        let p = ray.at(t);
        let (sigma_a, sigma_s) = m.sigma_a_s(p);
        let mut s = Rgb::ZERO;
        if max_component(sigma_s) > 0.0 {
            s += sigma_s
                * direct_light(
                    scene,
                    p,
                    None,
                    medium,
                    |d| Rgb::splat(phase.eval(d_in, d)),
                    counters,
                );
        }
        if m.has_emission() {
            s += sigma_a * m.emission();
        }
        (s, sigma_a + sigma_s)
    };
    // Radiance and optical depth are accumulated in f64, and the camera
    // transmittance is always exp(-accumulated depth): no drift from
    // multiplying hundreds of f32 factors.
    let tr0 = tr.as_dvec3();
    let mut tau = DVec3::ZERO;
    let mut l = DVec3::ZERO;
    let transmit = |tau: DVec3| tr0 * DVec3::new((-tau.x).exp(), (-tau.y).exp(), (-tau.z).exp());
    let unbounded = !t1.is_finite();
    let length = t1 - t0;
    let (n, h) = if unbounded {
        (u64::MAX, rm.step)
    } else {
        let n = ((length / rm.step).ceil() as u64).max(1);
        (n, length / n as f32)
    };
    let mut cached: Option<(Rgb, Rgb)> = None;
    let mut i = 0u64;
    while i < n {
        let a = t0 + (i as f64 * h as f64) as f32;
        let b = if unbounded || i + 1 < n {
            t0 + ((i + 1) as f64 * h as f64) as f32
        } else {
            t1
        };
        let hh = (b - a) as f64;
        match rm.rule {
            QuadratureRule::Left => {
                let (s, st) = source(a, counters);
                l += transmit(tau) * s.as_dvec3() * hh;
                tau += st.as_dvec3() * hh;
            }
            QuadratureRule::Midpoint => {
                let (s, st) = source(0.5 * (a + b), counters);
                let st = st.as_dvec3();
                l += transmit(tau + st * (0.5 * hh)) * s.as_dvec3() * hh;
                tau += st * hh;
            }
            QuadratureRule::Trapezoid => {
                let (sa, sta) = match cached {
                    Some(c) => c,
                    None => source(a, counters),
                };
                let (sb, stb) = source(b, counters);
                let tau_b = tau + (sta.as_dvec3() + stb.as_dvec3()) * (0.5 * hh);
                l += (transmit(tau) * sa.as_dvec3() + transmit(tau_b) * sb.as_dvec3()) * (0.5 * hh);
                tau = tau_b;
                cached = Some((sb, stb));
            }
        }
        i += 1;
        if unbounded && max_component(transmit(tau).as_vec3()) < rm.cutoff_transmittance {
            break;
        }
    }
    *tr = transmit(tau).as_vec3();
    l.as_vec3()
}

#[inline]
fn exp_neg(x: Rgb) -> Rgb {
    Rgb::new((-x.x).exp(), (-x.y).exp(), (-x.z).exp())
}

/// Deterministic direct light at `p`: sum over lights of
/// `f(d) * T(p -> light) * L`, where `f` is the phase function or the BSDF
/// times cosine. `surface` is the hit at a surface point `p` (shadow rays
/// leave from its [`SurfaceHit::spawn_origin`]), `None` in a medium.
fn direct_light(
    scene: &Scene,
    p: Vec3,
    surface: Option<&SurfaceHit>,
    medium: Option<u32>,
    f: impl Fn(Vec3) -> Rgb,
    counters: &mut Counters,
) -> Rgb {
    let rm = scene.settings.raymarch;
    let mut sum = Rgb::ZERO;
    let origin_for = |d: Vec3| match surface {
        Some(h) => h.spawn_origin(d),
        None => p,
    };
    for light in &scene.lights {
        match light {
            Light::Point {
                position,
                intensity,
            } => {
                let to = *position - p;
                let dist = to.length();
                if dist == 0.0 {
                    continue;
                }
                let d = to / dist;
                let fv = f(d);
                if max_component(fv) <= 0.0 {
                    continue;
                }
                let o = origin_for(d);
                let end = ShadowEnd::Distance((*position - o).dot(d));
                let t = transmittance(scene, o, d, end, medium, counters);
                sum += fv * t * *intensity / (dist * dist);
            }
            Light::Directional {
                direction,
                irradiance,
            } => {
                let d = -*direction;
                let fv = f(d);
                if max_component(fv) <= 0.0 {
                    continue;
                }
                let end = ShadowEnd::Distance(f32::INFINITY);
                let t = transmittance(scene, origin_for(d), d, end, medium, counters);
                sum += fv * t * *irradiance;
            }
            Light::Environment { radiance } => {
                let n = rm.environment_directions;
                let w = 4.0 * PI / n as f32;
                for i in 0..n {
                    let d = fibonacci_sphere(i, n);
                    let fv = f(d);
                    if max_component(fv) <= 0.0 {
                        continue;
                    }
                    let end = ShadowEnd::Distance(f32::INFINITY);
                    let t = transmittance(scene, origin_for(d), d, end, medium, counters);
                    sum += fv * t * *radiance * w;
                }
            }
            Light::Area(a) => {
                let k = rm.light_points;
                let prims = scene.geometry.mesh_prims(a.mesh);
                for prim in prims {
                    let [v0, v1, v2] = scene.geometry.triangle(prim);
                    let ng_l = (v1 - v0).cross(v2 - v0);
                    let area = 0.5 * ng_l.length();
                    if area == 0.0 {
                        continue;
                    }
                    let ng_l = ng_l.normalize();
                    let da = area / (k * k) as f32;
                    for q in subtriangle_centroids(v0, v1, v2, k) {
                        let to = q - p;
                        let dist2 = to.length_squared();
                        if dist2 == 0.0 {
                            continue;
                        }
                        let dist = dist2.sqrt();
                        let d = to / dist;
                        let facing = ng_l.dot(d) < 0.0;
                        if !(a.two_sided || facing) {
                            continue;
                        }
                        let fv = f(d);
                        if max_component(fv) <= 0.0 {
                            continue;
                        }
                        let o = origin_for(d);
                        let end = ShadowEnd::Surface(prim);
                        let t = transmittance(scene, o, d, end, medium, counters);
                        sum += fv * t * a.radiance * (ng_l.dot(d).abs() * da / dist2);
                    }
                }
            }
        }
    }
    sum
}

/// Centroids of the `k^2` similar sub-triangles of a triangle (each of area
/// `area / k^2`).
fn subtriangle_centroids(v0: Vec3, v1: Vec3, v2: Vec3, k: u32) -> impl Iterator<Item = Vec3> {
    let kf = k as f32;
    let e1 = (v1 - v0) / kf;
    let e2 = (v2 - v0) / kf;
    (0..k).flat_map(move |i| {
        (0..k - i).flat_map(move |j| {
            let base = v0 + e1 * i as f32 + e2 * j as f32;
            let up = base + (e1 + e2) / 3.0;
            let down = if i + j + 1 < k {
                Some(base + (e1 + e2) * (2.0 / 3.0))
            } else {
                None
            };
            std::iter::once(up).chain(down)
        })
    })
}

/// Point `i` of the spherical Fibonacci set of `n` directions (equal areas
/// in z, golden-angle azimuths).
pub fn fibonacci_sphere(i: u32, n: u32) -> Vec3 {
    let golden = PI * (3.0 - 5.0f32.sqrt());
    let z = 1.0 - (2.0 * i as f32 + 1.0) / n as f32;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = golden * i as f32;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Deterministic transmittance through media and null interfaces; zero if an
/// opaque surface blocks the way.
fn transmittance(
    scene: &Scene,
    origin: Vec3,
    d: Vec3,
    end: ShadowEnd,
    medium: Option<u32>,
    counters: &mut Counters,
) -> Rgb {
    let rm = scene.settings.raymarch;
    walk_transmittance(
        scene,
        origin,
        d,
        end,
        medium,
        counters,
        |m, ray, t_end, _| {
            let m = &scene.media[m as usize];
            match extent(m, ray, t_end) {
                Some((t0, t1)) => exp_neg(if rm.exact_light_transmittance || m.is_homogeneous() {
                    m.optical_depth(ray, t0, t1)
                } else {
                    marched_optical_depth(m, ray, t0, t1, rm.step, rm.rule)
                }),
                None => Rgb::ONE,
            }
        },
    )
}

/// Optical depth over `[t0, t1]` by the quadrature rule with steps no longer
/// than `step`. An unbounded segment in a homogeneous medium is handled by the
/// caller (closed form).
fn marched_optical_depth(
    m: &Medium,
    ray: &Ray,
    t0: f32,
    t1: f32,
    step: f32,
    rule: QuadratureRule,
) -> Rgb {
    if !t1.is_finite() {
        return m.optical_depth(ray, t0, t1);
    }
    let n = (((t1 - t0) / step).ceil() as u64).max(1);
    let h = (t1 - t0) / n as f32;
    let sigma_t = |t: f32| {
        let (a, s) = m.sigma_a_s(ray.at(t));
        a + s
    };
    let mut tau = Rgb::ZERO;
    for i in 0..n {
        let a = t0 + i as f32 * h;
        tau += match rule {
            QuadratureRule::Left => sigma_t(a) * h,
            QuadratureRule::Midpoint => sigma_t(a + 0.5 * h) * h,
            QuadratureRule::Trapezoid => (sigma_t(a) + sigma_t(a + h)) * (0.5 * h),
        };
    }
    tau
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subtriangles_cover_the_triangle_with_k_squared_points() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        for k in 1..6 {
            let pts: Vec<Vec3> = subtriangle_centroids(a, b, c, k).collect();
            assert_eq!(pts.len() as u32, k * k);
            let mean = pts.iter().copied().sum::<Vec3>() / pts.len() as f32;
            assert!((mean - Vec3::new(1.0 / 3.0, 1.0 / 3.0, 0.0)).length() < 1e-5);
            assert!(
                pts.iter()
                    .all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x + p.y <= 1.0)
            );
        }
    }

    #[test]
    fn fibonacci_directions_are_unit_and_balanced() {
        let n = 200;
        let mut s = Vec3::ZERO;
        for i in 0..n {
            let d = fibonacci_sphere(i, n);
            assert!((d.length() - 1.0).abs() < 1e-5);
            s += d;
        }
        assert!(s.length() / (n as f32) < 1e-2);
    }
}
