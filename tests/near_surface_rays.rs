//! Rays that start close to a surface must hit it, whatever the size and
//! placement of the geometry, and rays leaving a surface must not hit it again
//! (issue 9, item 1).
//!
//! The geometry is the built-in 12-triangle box of edge `s` for `s` in
//! {1e-3, 1e-1, 1, 1e2, 1e4}, centred at the origin, at `3 s` and at `1000 s`
//! (a point far from the origin, where the f32 spacing of the coordinates is
//! about `6e-5 s`), and rotated. Ray origins are put at the distance
//! `h = d s` from a face, `d` in {1e-7, 1e-5, 1e-3, 1e-1}, outside the box
//! (direction toward the face) and inside it (toward the face from within, as
//! after a scattering event in a medium), at every whole angle 0..89 degrees
//! from the face normal and eight azimuths. Origins are built in f64 and
//! rounded to f32; the distance that is tested is the rounded origin's own
//! distance from the face plane, computed in f64. Where `h` is below the f32
//! spacing of the coordinates the rounded origin lands on the face (distance
//! zero) or on its far side: such origins are not rays "starting close to the
//! surface", so they are skipped, and counted and printed. Every other ray
//! must hit the face it was aimed at, at the expected distance.

mod common;

use glam::DVec3;
use voltrace::geometry::shapes::box_mesh;
use voltrace::geometry::{Geometry, Mesh, Transform};
use voltrace::light::{AreaLight, Light};
use voltrace::math::{Ray, Vec3};
use voltrace::sampling::Sampler;

const SIZES: [f32; 5] = [1e-3, 1e-1, 1.0, 1e2, 1e4];
const DISTANCES: [f64; 4] = [1e-7, 1e-5, 1e-3, 1e-1];
const AZIMUTHS: u32 = 8;

/// One placement of the box: its mesh and a label.
fn placements(s: f32) -> Vec<(String, Mesh)> {
    let cube = |c: Vec3| box_mesh(c - 0.5 * s, c + 0.5 * s);
    let rotated = box_mesh(Vec3::splat(-0.5 * s), Vec3::splat(0.5 * s)).transformed(&Transform {
        translate: Vec3::new(3.0, -2.0, 1.0) * s,
        rotate_deg: Vec3::new(30.0, -45.0, 10.0),
        scale: Vec3::ONE,
    });
    vec![
        ("centre 0".into(), cube(Vec3::ZERO)),
        ("centre 3s".into(), cube(Vec3::new(3.0, 3.0, -3.0) * s)),
        (
            "centre 1000s".into(),
            cube(Vec3::new(1000.0, -1000.0, 1000.0) * s),
        ),
        ("rotated at 3s".into(), rotated),
    ]
}

/// A face of a box mesh: its two triangles (f64) and unit outward normal.
struct Face {
    tris: [[DVec3; 3]; 2],
    n: DVec3,
    /// Tangent frame of the face.
    t1: DVec3,
    t2: DVec3,
}

/// The six faces of a mesh made by `box_mesh` (triangles `2k`, `2k + 1` are
/// the quad `a b c d` of face `k`, as `[a, b, c]` and `[a, c, d]`).
fn faces(m: &Mesh) -> Vec<Face> {
    (0..6)
        .map(|k| {
            let [a, b, c] = m.triangle(2 * k).map(|v| v.as_dvec3());
            let second = m.triangle(2 * k + 1).map(|v| v.as_dvec3());
            let n = (b - a).cross(c - a).normalize();
            let t1 = (b - a).normalize();
            Face {
                tris: [[a, b, c], second],
                n,
                t1,
                t2: n.cross(t1),
            }
        })
        .collect()
}

/// Signed distance of `p` from the plane of triangle `tri` (positive on the
/// side its normal points to), in f64. The two triangles of a rotated face
/// are not exactly coplanar once their vertices are rounded to f32: each ray
/// is measured against the triangle it is aimed at.
fn plane_distance(tri: &[DVec3; 3], p: Vec3) -> f64 {
    let [a, b, c] = *tri;
    (b - a).cross(c - a).normalize().dot(p.as_dvec3() - a)
}

/// A point of triangle `tri` at least 5% (in barycentric terms) away from
/// its edges, from two uniform numbers.
fn triangle_point(tri: &[DVec3; 3], u: f64, v: f64) -> DVec3 {
    let (u, v) = if u + v > 1.0 {
        (1.0 - u, 1.0 - v)
    } else {
        (u, v)
    };
    let (b1, b2) = (0.05 + 0.85 * u, 0.05 + 0.85 * v);
    tri[0] * (1.0 - b1 - b2) + tri[1] * b1 + tri[2] * b2
}

/// Unit direction at `theta_deg` from `n`, azimuth `phi` in the frame `t1, t2`.
fn direction(n: DVec3, t1: DVec3, t2: DVec3, theta_deg: f64, phi: f64) -> DVec3 {
    let (st, ct) = theta_deg.to_radians().sin_cos();
    (n * ct + (t1 * phi.cos() + t2 * phi.sin()) * st).normalize()
}

#[derive(Debug, Default)]
struct Tally {
    /// Rays traced.
    rays: u64,
    /// Rays that found no hit, or a hit on another face, or at a distance
    /// off by more than 1e-3 of the expected one.
    misses: u64,
    /// Origins whose f32 rounding put them on the face or beyond it, per
    /// entry of `DISTANCES`.
    rounded_onto_face: [u64; 4],
    /// Rays traced per entry of `DISTANCES`.
    traced: [u64; 4],
    /// Inside origins that did not fit inside the box (lateral offset too
    /// large for the angle): not traced.
    not_inside: u64,
    /// Smallest distance from the face actually tested, relative to `s`.
    smallest_relative_distance: f64,
    first_miss: Option<String>,
}

/// Traces every near-surface ray of one placement and counts the misses.
fn near_face_rays(g: &Geometry, m: &Mesh, s: f32, label: &str, rng: &mut Sampler, t: &mut Tally) {
    let faces = faces(m);
    for (k, f) in faces.iter().enumerate() {
        for (di, &d_rel) in DISTANCES.iter().enumerate() {
            let h = d_rel * s as f64;
            for theta in 0..90 {
                for j in 0..AZIMUTHS {
                    let phi = std::f64::consts::TAU * (j as f64 + rng.next_f32() as f64)
                        / AZIMUTHS as f64;
                    for inside in [false, true] {
                        // Toward the face: from outside along -n, from inside along +n.
                        let n = if inside { f.n } else { -f.n };
                        let dir = direction(n, f.t1, f.t2, theta as f64, phi);
                        let tri = &f.tris[(rng.next_u32() % 2) as usize];
                        let q = triangle_point(tri, rng.next_f32() as f64, rng.next_f32() as f64);
                        let o64 = q - dir * (h / dir.dot(n));
                        let o = o64.as_vec3();
                        let dist = plane_distance(tri, o);
                        let depth = if inside { -dist } else { dist };
                        if depth <= 0.0 {
                            t.rounded_onto_face[di] += 1;
                            continue;
                        }
                        if inside
                            && faces
                                .iter()
                                .enumerate()
                                .any(|(i, g)| i != k && plane_distance(&g.tris[0], o) >= 0.0)
                        {
                            t.not_inside += 1;
                            continue;
                        }
                        t.smallest_relative_distance =
                            t.smallest_relative_distance.min(depth / s as f64);
                        let d = dir.as_vec3();
                        let expected = depth / d.as_dvec3().dot(n);
                        t.rays += 1;
                        t.traced[di] += 1;
                        let hit = g.intersect(&Ray::new(o, d), 0.0, f32::INFINITY);
                        let ok = hit.is_some_and(|h| {
                            h.ng.as_dvec3().dot(f.n) > 0.999
                                && (h.t as f64 - expected).abs() <= 1e-3 * expected
                        });
                        if !ok {
                            t.misses += 1;
                            if t.first_miss.is_none() {
                                t.first_miss = Some(format!(
                                    "s {s:e} {label} face {k} {} h {h:e} (actual {depth:e}) \
                                     theta {theta}: o {o:?} d {d:?}, expected t {expected:e}, got {hit:?}",
                                    if inside { "inside" } else { "outside" },
                                ));
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn rays_starting_near_a_face_hit_it_at_every_scale_and_angle() {
    let mut rng = Sampler::from_seed(91);
    let mut t = Tally {
        smallest_relative_distance: f64::INFINITY,
        ..Default::default()
    };
    for s in SIZES {
        for (label, m) in placements(s) {
            let g = Geometry::new(std::slice::from_ref(&m)).unwrap();
            near_face_rays(&g, &m, s, &label, &mut rng, &mut t);
        }
    }
    eprintln!(
        "near-face rays: {} traced, {} misses; {} inside origins did not fit in the box; \
         smallest distance tested {:e} s",
        t.rays, t.misses, t.not_inside, t.smallest_relative_distance
    );
    for (i, d) in DISTANCES.iter().enumerate() {
        eprintln!(
            "  h = {d:e} s: {} traced, {} skipped (origin rounded onto or through the face)",
            t.traced[i], t.rounded_onto_face[i]
        );
    }
    assert_eq!(
        t.misses,
        0,
        "first miss: {}",
        t.first_miss.unwrap_or_default()
    );
    // The test must exercise what it claims: rounding only takes origins
    // away at the two smallest distances, and some are traced at each.
    assert_eq!(t.rounded_onto_face[2..], [0, 0]);
    assert!(t.traced.iter().all(|&n| n > 10_000), "{:?}", t.traced);
    assert!(t.smallest_relative_distance < 1e-6);
}

/// The box of the issue: 2000 units wide (a slab of medium), a ray 1.7e-3
/// inside its top face leaving at 46 degrees from the normal.
#[test]
fn the_issues_slab_is_hit_from_just_inside_its_face() {
    let m = box_mesh(
        Vec3::new(-1000.0, -1.0, -1000.0),
        Vec3::new(1000.0, 0.0, 1000.0),
    );
    let g = Geometry::new(&[m]).unwrap();
    let mut misses = 0;
    let mut rays = 0;
    for theta in [44.0f64, 46.0, 60.0, 80.0, 89.0] {
        for j in 0..16 {
            let phi = std::f64::consts::TAU * j as f64 / 16.0;
            let (st, ct) = theta.to_radians().sin_cos();
            let d = DVec3::new(st * phi.cos(), ct, st * phi.sin()).as_vec3();
            let o = Vec3::new(12.5 * j as f32, -1.7e-3, -30.0);
            rays += 1;
            let hit = g.intersect(&Ray::new(o, d), 0.0, f32::INFINITY);
            if !hit.is_some_and(|h| h.ng == Vec3::Y) {
                misses += 1;
            }
        }
    }
    eprintln!("issue slab: {misses} misses of {rays}");
    assert_eq!(misses, 0);
}

#[derive(Debug, Default)]
struct LeaveTally {
    rays: u64,
    /// Rays that hit the face they left.
    self_hits: u64,
    /// Rays into the box that found no other face.
    misses: u64,
    /// Spawned origins more than 4 ulps (of the triangle's largest
    /// coordinate) off the face's plane, more than 8 times that along the
    /// ray, or more than 3 ulps beside the line through the hit point along
    /// the ray (7 within 7.2 degrees of the plane, where the move along the
    /// ray is capped and the rest is made along the normal).
    large_offsets: u64,
    first: Option<String>,
}

/// Rays leaving points of every face (found by a ray from outside), spawned
/// with `Geometry::spawn_origin`, at every whole angle 0..89 degrees from
/// the normal on both sides: outward they must hit nothing (the box is
/// convex), inward they must hit another face.
fn rays_leaving_faces(
    g: &Geometry,
    m: &Mesh,
    s: f32,
    label: &str,
    rng: &mut Sampler,
    t: &mut LeaveTally,
) {
    for (k, f) in faces(m).iter().enumerate() {
        for _ in 0..12 {
            let tri = &f.tris[(rng.next_u32() % 2) as usize];
            let q = triangle_point(tri, rng.next_f32() as f64, rng.next_f32() as f64);
            let from = (q + f.n * (0.7 * s as f64) + f.t1 * (0.2 * s as f64)).as_vec3();
            let d = (q.as_vec3() - from).normalize();
            let Some(h) = g.intersect(&Ray::new(from, d), 0.0, f32::INFINITY) else {
                panic!("s {s:e} {label} face {k}: the ray from outside missed");
            };
            assert!(h.ng.as_dvec3().dot(f.n) > 0.999, "{label} face {k}: {h:?}");
            let coord = g
                .triangle(h.prim)
                .iter()
                .fold(h.p.abs().max_element(), |a, v| a.max(v.abs().max_element()));
            for theta in 0..90 {
                for j in 0..4 {
                    let phi = std::f64::consts::TAU * (j as f64 + rng.next_f32() as f64) / 4.0;
                    for outward in [true, false] {
                        let n = if outward { f.n } else { -f.n };
                        let dir = direction(n, f.t1, f.t2, theta as f64, phi).as_vec3();
                        let o = g.spawn_origin(&h, dir);
                        t.rays += 1;
                        let off = (o - h.p).as_dvec3();
                        let ulp = f32::EPSILON as f64 * coord as f64;
                        let d64 = dir.as_dvec3();
                        let along = off.dot(d64);
                        let beside = (off - d64 * along).length();
                        let grazing = f.n.dot(d64).abs() < 0.125;
                        if off.dot(f.n).abs() > 4.0 * ulp
                            || along.abs() > 32.0 * ulp
                            || beside > if grazing { 7.0 } else { 3.0 } * ulp
                        {
                            t.large_offsets += 1;
                        }
                        let next = g.intersect(&Ray::new(o, dir), 0.0, f32::INFINITY);
                        let same_face = next.is_some_and(|n| n.ng.as_dvec3().dot(f.n) > 0.999);
                        let bad = if outward {
                            next.is_some()
                        } else {
                            next.is_none() || same_face
                        };
                        if same_face {
                            t.self_hits += 1;
                        } else if bad {
                            t.misses += 1;
                        }
                        if (bad || t.large_offsets > 0) && t.first.is_none() {
                            t.first = Some(format!(
                                "s {s:e} {label} face {k} theta {theta} {}: p {:?} err {:?} -> o {o:?}, \
                                 d {dir:?}: {next:?}",
                                if outward { "outward" } else { "inward" },
                                h.p,
                                h.p_error
                            ));
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn rays_leaving_a_face_never_hit_it_again() {
    let mut rng = Sampler::from_seed(92);
    let mut t = LeaveTally::default();
    for s in SIZES {
        for (label, m) in placements(s) {
            let g = Geometry::new(std::slice::from_ref(&m)).unwrap();
            rays_leaving_faces(&g, &m, s, &label, &mut rng, &mut t);
        }
    }
    eprintln!(
        "rays leaving faces: {} traced, {} self-hits, {} misses, {} offsets over 4 ulps",
        t.rays, t.self_hits, t.misses, t.large_offsets
    );
    assert_eq!(
        (t.self_hits, t.misses, t.large_offsets),
        (0, 0, 0),
        "first: {}",
        t.first.unwrap_or_default()
    );
}

/// Shadow rays toward points sampled on an area light stop just short of
/// the light's plane (`Geometry::t_short_of`): the light's own triangles must
/// never occlude them, at any size, placement and grazing angle (down to a
/// cosine of 1e-3 at the light), and a blocker in front of it by 1e-5 of the
/// light's size plus its distance from the origin (about 100 f32 spacings of
/// its coordinates at least) must still be found. A fixed relative shortening (the former
/// `1 - 1e-4`) fails both ways: the error of the plane crossing grows with the
/// coordinates over the distance and with `1 / cos`.
#[test]
fn shadow_rays_stop_short_of_the_light_and_only_of_it() {
    let mut rng = Sampler::from_seed(93);
    let (mut rays, mut self_occluded, mut blockers_missed) = (0u64, 0u64, 0u64);
    let mut first = None;
    for s in SIZES {
        for (label, m) in placements(s) {
            // The light: the top face of the placed box, as a quad of its own
            // (its two triangles), facing along the face's normal.
            let f = &faces(&m)[3];
            let light_mesh = Mesh {
                positions: f.tris[0]
                    .iter()
                    .chain([&f.tris[1][2]])
                    .map(|v| v.as_vec3())
                    .collect(),
                normals: None,
                indices: vec![[0, 1, 2], [0, 2, 3]],
                name: "lamp".into(),
            };
            // A blocker: the same quad, a thousand times larger (a grazing
            // ray crosses its plane far from the light), moved toward the
            // reference points.
            let centre = (f.tris[0][0] + f.tris[0][2]) * 0.5;
            let gap = 1e-5 * (s as f64 + centre.length());
            let blocker = Mesh {
                positions: light_mesh
                    .positions
                    .iter()
                    .map(|&v| (centre + (v.as_dvec3() - centre) * 1000.0 + f.n * gap).as_vec3())
                    .collect(),
                ..light_mesh.clone()
            };
            for with_blocker in [false, true] {
                let meshes = if with_blocker {
                    vec![light_mesh.clone(), blocker.clone()]
                } else {
                    vec![light_mesh.clone()]
                };
                let g = Geometry::new(&meshes).unwrap();
                let light = Light::Area(AreaLight::new(&g, 0, Vec3::ONE, false).unwrap());
                for i in 0..400 {
                    // Reference points at distances 0.1 s .. 10 s, at angles
                    // from the normal whose cosines go down to 1e-3, and
                    // beyond the blocker (ten gaps from the light's plane).
                    let cos = 10f64.powf(-3.0 * (i % 20) as f64 / 19.0);
                    let dist = (s as f64 * 10f64.powf(2.0 * rng.next_f32() as f64 - 1.0))
                        .max(10.0 * gap / cos);
                    let phi = std::f64::consts::TAU * rng.next_f32() as f64;
                    let dir = direction(f.n, f.t1, f.t2, cos.acos().to_degrees(), phi);
                    let p = (centre + dir * dist).as_vec3();
                    let Some(ls) = light.sample(&g, p, rng.next_f32(), rng.next_2d()) else {
                        continue;
                    };
                    let ray = Ray::new(p, ls.d);
                    let prim = ls.prim.expect("area light samples name their triangle");
                    let Some(t_max) = g.t_short_of(&ray, prim) else {
                        continue;
                    };
                    rays += 1;
                    let occluded = g.occluded(&ray, 0.0, t_max);
                    if occluded != with_blocker {
                        if with_blocker {
                            blockers_missed += 1;
                        } else {
                            self_occluded += 1;
                        }
                        first.get_or_insert(format!(
                            "s {s:e} {label} blocker {with_blocker} cos {cos:e}: p {p:?} d {:?} dist {} t_max {t_max}",
                            ls.d, ls.dist
                        ));
                    }
                }
            }
        }
    }
    eprintln!(
        "shadow rays: {rays}, {self_occluded} occluded by the light itself, {blockers_missed} blockers missed"
    );
    assert_eq!(
        (self_occluded, blockers_missed),
        (0, 0),
        "first: {}",
        first.unwrap_or_default()
    );
}

/// The slab of the issue as a null boundary: 2000 units wide, 1 thick
/// (top face y = 0).
const SLAB: &str = r#"
[[meshes]]
shape = { type = "box", min = [-1000.0, -1.0, -1000.0], max = [1000.0, 0.0, 1000.0] }
material = "null"
interior = "slab"
"#;

/// A camera 1e-3 above the slab's top face looks through it at 60 degrees
/// from the normal: the scene must build (the camera is outside the slab),
/// and a pure absorber of `sigma_a = 0.5` in front of an emitter of radiance
/// 1 reads `exp(-tau)`, `tau = 0.5 / cos 60 = 1`, within 4 standard errors
/// of the mean over all samples (each sample is 0 or 1).
#[test]
fn a_camera_just_above_the_large_slab_sees_exp_minus_tau_through_it() {
    let text = format!(
        r#"
[render]
width = 4
height = 4
spp = 4096
[camera]
type = "orthographic"
from = [0.0, 1e-3, 0.0]
at = [0.8660254, -0.499, 0.0]
width = 1e-3
[media.slab]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 0.0
[materials.glow]
type = "emissive"
radiance = 1.0
[[meshes]]
shape = {{ type = "quad", corner = [-50.0, -3.0, -50.0], u = [0.0, 0.0, 100.0], v = [100.0, 0.0, 0.0] }}
material = "glow"
{SLAB}"#
    );
    let scene = voltrace::scene::build::from_str(
        &text,
        &common::scenes_dir(),
        std::path::Path::new("<slab>"),
        &voltrace::scene::Overrides::default(),
    )
    .unwrap_or_else(|e| panic!("a camera 1e-3 above the slab was refused: {e}"));
    // The look-at point makes the view 60 degrees from the normal to within
    // 1e-3 degrees; the exact cosine of the camera's forward direction is used.
    let cos = -scene.camera.forward.y as f64;
    let truth = (-0.5 / cos).exp();
    let out = common::render(&scene);
    let n = out.image.samples.iter().map(|&s| s as f64).sum::<f64>();
    let mean =
        out.image.mean.iter().map(|p| p[0] as f64).sum::<f64>() / out.image.mean.len() as f64;
    let stderr = (truth * (1.0 - truth) / n).sqrt();
    let z = (mean - truth) / stderr;
    eprintln!("slab transmittance: {mean:.5} vs exp(-tau) {truth:.5}: z = {z:.2}");
    assert!(
        z.abs() <= 4.0,
        "transmittance {mean} vs {truth}: z = {z:.2}"
    );
}

/// A camera 1e-3 inside the slab, below its top face, looking out at 60
/// degrees from the normal at an environment of radiance 1: the camera rays
/// start in the medium close to a face and must find it, so the image reads
/// `exp(-sigma_a h / cos 60)`, `h = 1e-3`, not the zero of a ray that misses
/// the face and runs on through the medium (which has no bounds) forever.
#[test]
fn a_camera_just_inside_the_large_slab_sees_out_of_it() {
    let text = format!(
        r#"
[render]
width = 4
height = 4
spp = 1024
[camera]
type = "orthographic"
from = [0.0, -1e-3, 0.0]
at = [0.8660254, 0.499, 0.0]
width = 1e-4
medium = "slab"
[media.slab]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 0.0
[[lights]]
type = "environment"
radiance = 1.0
{SLAB}"#
    );
    let (scene, out) = common::render_str(&text, &voltrace::scene::Overrides::default());
    let cos = scene.camera.forward.y as f64;
    // Each camera ray starts at its own depth (the image plane is tilted):
    // the truth is the mean over pixels of exp(-sigma_a depth / cos).
    let mut truth = 0.0;
    for y in 0..4 {
        for x in 0..4 {
            let o = scene
                .camera
                .ray(voltrace::math::Vec2::new(x as f32 + 0.5, y as f32 + 0.5))
                .o;
            truth += (-0.5 * -(o.y as f64) / cos).exp() / 16.0;
        }
    }
    let n = out.image.samples.iter().map(|&s| s as f64).sum::<f64>();
    let mean = out.image.mean.iter().map(|p| p[0] as f64).sum::<f64>() / 16.0;
    let stderr = (truth * (1.0 - truth) / n).sqrt();
    let z = (mean - truth) / stderr;
    eprintln!("camera inside the slab: {mean:.6} vs {truth:.6}: z = {z:.2}");
    assert!(z.abs() <= 4.0, "{mean} vs {truth}: z = {z:.2}");
}

/// Single scattering from the slab (optical thickness 10, albedo 0.8,
/// isotropic) under a directional light at 60 degrees from the normal, seen
/// at 30 degrees: the finite-slab form of Seeliger's law,
/// `L = E w p mu_i / (mu_i + mu_o) (1 - exp(-tau (1/mu_i + 1/mu_o)))`
/// (REFERENCE.md sec. 6), checked per pixel by a Sidak-corrected z-test. A
/// shadow ray from a scattering point within the old error bound (~1.7e-3)
/// of the top face misses it at this angle and finds no end to the medium;
/// at a mean free path of 0.1 that is ~6% of the light.
#[test]
fn single_scattering_from_the_large_slab_obeys_seeliger() {
    let (ti, tv) = (60f64.to_radians(), 30f64.to_radians());
    let light = [ti.sin(), -ti.cos(), 0.0];
    // The camera looks along -eye from 10 units away, in the plane x = 0.
    let eye = [0.0, 10.0 * tv.cos(), 10.0 * tv.sin()];
    let text = format!(
        r#"
[render]
width = 4
height = 4
spp = 8192
max_depth = 1
[camera]
type = "orthographic"
from = [{}, {}, {}]
at = [0.0, 0.0, 0.0]
width = 0.5
[media.slab]
type = "homogeneous"
sigma_a = 2.0
sigma_s = 8.0
phase = {{ type = "isotropic" }}
[[lights]]
type = "directional"
direction = [{}, {}, {}]
irradiance = 1.5
{SLAB}"#,
        eye[0], eye[1], eye[2], light[0], light[1], light[2]
    );
    let (_, out) = common::render_str(&text, &voltrace::scene::Overrides::default());
    let (mu_i, mu_o) = (ti.cos(), tv.cos());
    let truth = 1.5 * 0.8 / (4.0 * std::f64::consts::PI) * mu_i / (mu_i + mu_o)
        * (1.0 - (-10.0 * (1.0 / mu_i + 1.0 / mu_o)).exp());
    let flat = |v: f64| voltrace::film::Image {
        mean: vec![[v as f32; 3]; 16],
        variance: vec![[0.0; 3]; 16],
        ..out.image.clone()
    };
    let z = voltrace::stats::z_test(&out.image, &flat(truth), 0.01, 0.0);
    let mean = out.image.mean.iter().map(|p| p[0] as f64).sum::<f64>() / 16.0;
    eprintln!(
        "slab single scattering: mean {mean:.5} vs {truth:.5} ({:+.2}%), worst |z| {:.2} (threshold {:.2})",
        100.0 * (mean / truth - 1.0),
        z.worst_z.abs(),
        z.threshold
    );
    assert!(z.passed, "{z:?}");
    // The same harness rejects a 3% error.
    assert!(!voltrace::stats::z_test(&out.image, &flat(1.03 * truth), 0.01, 0.0).passed);
}
