//! The BVH against brute force, rays leaving surfaces, watertightness, OBJ
//! loading and the closed-mesh check.
//!
//! The oracle is `Accel::intersect_brute_force`, which runs the same
//! watertight triangle test over every triangle, so the BVH must agree with
//! it exactly: same hit/miss, bitwise-equal `t`, and the same triangle unless
//! two triangles tie at that `t` (a shared edge or vertex). On failure the
//! mismatching rays are written under `CARGO_TARGET_TMPDIR`.

use std::fmt::Write as _;
use std::path::PathBuf;

use voltrace::geometry::shapes::{box_mesh, icosphere, quad, uv_sphere};
use voltrace::geometry::{
    Accel, Crossing, Crossings, FLAT_MAX, Geometry, Hit, Layout, Mesh, Transform,
    barycentric_point, load_obj, offset_ray_origin, write_obj,
};
use voltrace::math::{Ray, Vec3};
use voltrace::sampling::Sampler;
use voltrace::sampling::warp::uniform_sphere;

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bvh");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn soup(rng: &mut Sampler, n: usize, lo: Vec3, hi: Vec3, size: f32) -> Mesh {
    let mut m = Mesh {
        name: "soup".into(),
        ..Mesh::default()
    };
    for i in 0..n {
        let c = lo + (hi - lo) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        for _ in 0..3 {
            let d = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5;
            m.positions.push(c + d * size);
        }
        let b = 3 * i as u32;
        m.indices.push([b, b + 1, b + 2]);
    }
    m
}

/// A scene of ~6000 triangles: spheres, boxes (one rotated), a quad floor and
/// a random soup, with a few exactly degenerate triangles.
fn scene(rng: &mut Sampler) -> Vec<Mesh> {
    let mut s = soup(rng, 2000, Vec3::splat(-3.0), Vec3::splat(3.0), 0.6);
    // Degenerate: a repeated vertex and a collinear triple.
    s.positions.extend([Vec3::ZERO, Vec3::X, Vec3::X * 2.0]);
    let n = s.positions.len() as u32;
    s.indices.push([n - 3, n - 2, n - 1]);
    s.indices.push([n - 3, n - 3, n - 2]);
    let rot = Transform {
        translate: Vec3::new(1.0, -0.5, 0.25),
        rotate_deg: Vec3::new(30.0, -45.0, 10.0),
        scale: Vec3::new(1.5, 0.5, 1.0),
    };
    vec![
        uv_sphere(Vec3::new(-1.0, 0.5, 0.0), 1.2, 32, 48),
        icosphere(Vec3::new(1.5, 1.5, -1.0), 0.7, 3),
        box_mesh(Vec3::new(-2.0, -2.0, -2.0), Vec3::new(-1.0, -1.0, -0.5)),
        box_mesh(Vec3::splat(-0.5), Vec3::splat(0.5)).transformed(&rot),
        quad(Vec3::new(-4.0, -3.0, -4.0), Vec3::Z * 8.0, Vec3::X * 8.0),
        s,
    ]
}

fn random_point(rng: &mut Sampler, lo: Vec3, hi: Vec3) -> Vec3 {
    lo + (hi - lo) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32())
}

/// A point on triangle `prim` from barycentrics (b1, b2) drawn uniformly.
fn point_on(g: &Geometry, prim: u32, rng: &mut Sampler) -> Vec3 {
    let [a, b, c] = g.triangle(prim);
    let (mut u, mut v) = (rng.next_f32(), rng.next_f32());
    if u + v > 1.0 {
        (u, v) = (1.0 - u, 1.0 - v);
    }
    (1.0 - u - v) * a + u * b + v * c
}

/// Compares one query; `Some(description)` on disagreement.
fn compare(accel: &Accel, tris: &[[Vec3; 3]], ray: &Ray, t_min: f32, t_max: f32) -> Option<String> {
    let got = accel.intersect(ray, t_min, t_max);
    let want = Accel::intersect_brute_force(tris, ray, t_min, t_max);
    let occluded = accel.occluded(ray, t_min, t_max);
    let agree = match (got, want) {
        (None, None) => true,
        (Some(g), Some(w)) => {
            g.t.to_bits() == w.t.to_bits()
                && (g.prim == w.prim || {
                    // A tie: the BVH's triangle must be hit at the same t.
                    let own = Accel::intersect_brute_force(
                        &tris[g.prim as usize..=g.prim as usize],
                        ray,
                        t_min,
                        t_max,
                    );
                    own.is_some_and(|h| h.t.to_bits() == g.t.to_bits())
                })
        }
        _ => false,
    };
    let occ_ok = occluded == want.is_some();
    // Every crossing in range, gathered in one traversal: the same set of
    // (t, triangle) as the triangle test on each triangle alone.
    let mut buf = vec![Crossing::default(); tris.len() + 1];
    let found = accel.crossings(ray, t_min, t_max, &mut buf, |_| false);
    let mut gathered: Vec<(u32, u32)> = match found {
        Crossings::Found(n) => buf[..n].iter().map(|c| (c.prim, c.t.to_bits())).collect(),
        _ => Vec::new(),
    };
    gathered.sort_unstable();
    let each: Vec<(u32, u32)> = (0..tris.len())
        .filter_map(|i| {
            Accel::intersect_brute_force(&tris[i..=i], ray, t_min, t_max)
                .map(|h| (i as u32, h.t.to_bits()))
        })
        .collect();
    let crossings_ok = matches!(found, Crossings::Found(_)) && gathered == each;
    (!agree || !occ_ok || !crossings_ok).then(|| {
        format!(
            "ray o={:?} d={:?} t_min={t_min:e} t_max={t_max:e}: bvh={got:?} brute={want:?} occluded={occluded} crossings={} of {}",
            ray.o.to_array(),
            ray.d.to_array(),
            gathered.len(),
            each.len()
        )
    })
}

fn report(name: &str, failures: &[String]) {
    if failures.is_empty() {
        return;
    }
    let path = tmp(&format!("{name}.txt"));
    let mut s = String::new();
    for f in failures {
        let _ = writeln!(s, "{f}");
    }
    std::fs::write(&path, s).unwrap();
    panic!(
        "{name}: {} disagreements with brute force, listed in {}; first: {}",
        failures.len(),
        path.display(),
        failures[0]
    );
}

/// Random rays of three kinds against the scene; returns the disagreements.
fn run_random_rays(
    accel: &Accel,
    tris: &[[Vec3; 3]],
    g: &Geometry,
    seed: u64,
    n: usize,
) -> Vec<String> {
    let mut rng = Sampler::from_seed(seed);
    let (lo, hi) = g.bounds().unwrap();
    let (lo, hi) = (lo - 1.0, hi + 1.0);
    let mut failures = Vec::new();
    for i in 0..n {
        let o = random_point(&mut rng, lo, hi);
        let (d, t_max) = match i % 3 {
            // Uniform directions, unbounded.
            0 => (uniform_sphere(rng.next_2d()), f32::INFINITY),
            // Aimed at a triangle point, bounded at a random distance.
            1 => {
                let prim = rng.next_u32() % g.triangle_count();
                let p = point_on(g, prim, &mut rng);
                let d = (p - o).normalize();
                (d, (p - o).length() * 2.0 * rng.next_f32())
            }
            // Aimed exactly at a vertex (shared edges/vertices, ties).
            _ => {
                let prim = rng.next_u32() % g.triangle_count();
                let v = g.triangle(prim)[(rng.next_u32() % 3) as usize];
                ((v - o).normalize(), f32::INFINITY)
            }
        };
        let t_min = if i % 7 == 0 {
            0.5 * rng.next_f32()
        } else {
            0.0
        };
        if let Some(f) = compare(accel, tris, &Ray::new(o, d), t_min, t_max) {
            failures.push(f);
        }
    }
    failures
}

#[test]
fn closest_hit_and_occlusion_match_brute_force() {
    let mut rng = Sampler::from_seed(11);
    let g = Geometry::new(&scene(&mut rng)).unwrap();
    assert!(g.triangle_count() > 6000);
    let accel = Accel::new(g.triangles());
    let failures = run_random_rays(&accel, g.triangles(), &g, 12, 6000);
    report("closest_hit_and_occlusion", &failures);
    // Geometry::intersect agrees with its own accelerator.
    let ray = Ray::new(Vec3::new(-1.0, 0.5, 5.0), -Vec3::Z);
    let h = g.intersect(&ray, 0.0, f32::INFINITY).unwrap();
    let a = accel.intersect(&ray, 0.0, f32::INFINITY).unwrap();
    assert_eq!((h.t, h.prim), (a.t, a.prim));
}

/// The next f32 after the positive, finite `x` toward `+inf` (`sign` 1) or
/// toward zero (`sign` -1).
fn next_float(x: f32, sign: f32) -> f32 {
    assert!(x > 0.0 && x.is_finite());
    f32::from_bits((x.to_bits() as i64 + sign as i64) as u32)
}

/// The flat layout against brute force where ties are not excused: both
/// report the first triangle in list order among equal `t`, so the whole
/// hit (distance, triangle, barycentrics) must be bitwise equal.
fn flat_matches_exactly(
    accel: &Accel,
    tris: &[[Vec3; 3]],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
) -> bool {
    let got = accel.intersect(ray, t_min, t_max);
    let want = Accel::intersect_brute_force(tris, ray, t_min, t_max);
    let bits = |h: Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim, h.b1.to_bits(), h.b2.to_bits()));
    bits(got) == bits(want)
}

#[test]
fn flat_layout_matches_brute_force_on_the_large_scene() {
    // The flat layout on ~6000 triangles (far above FLAT_MAX, so every
    // kind of triangle of the harness scene goes through the eight-wide
    // test), and exact agreement with brute force, ties included.
    let mut rng = Sampler::from_seed(11);
    let g = Geometry::new(&scene(&mut rng)).unwrap();
    let accel = Accel::with_layout(g.triangles(), Layout::Flat);
    assert_eq!(accel.layout(), Layout::Flat);
    let failures = run_random_rays(&accel, g.triangles(), &g, 13, 3000);
    report("flat_layout_large_scene", &failures);
    let mut rng = Sampler::from_seed(14);
    let (lo, hi) = g.bounds().unwrap();
    for _ in 0..2000 {
        let o = random_point(&mut rng, lo, hi);
        let prim = rng.next_u32() % g.triangle_count();
        let v = g.triangle(prim)[(rng.next_u32() % 3) as usize];
        let ray = Ray::new(o, (v - o).normalize());
        assert!(
            flat_matches_exactly(&accel, g.triangles(), &ray, 0.0, f32::INFINITY),
            "{ray:?}"
        );
    }
}

/// A medium box over a floor with `extra` soup triangles, at `scale` and
/// moved to `offset` (both applied to the unit-size scene).
fn box_scene(rng: &mut Sampler, extra: usize, scale: f32, offset: Vec3) -> Geometry {
    let mut meshes = vec![
        box_mesh(Vec3::splat(-0.5), Vec3::splat(0.5)),
        quad(Vec3::new(-3.0, -0.5, -3.0), Vec3::Z * 6.0, Vec3::X * 6.0),
    ];
    if extra > 0 {
        meshes.push(soup(rng, extra, Vec3::splat(-1.0), Vec3::splat(1.0), 0.7));
    }
    let t = Transform {
        translate: offset,
        rotate_deg: Vec3::new(10.0, 20.0, -5.0),
        scale: Vec3::splat(scale),
    };
    let meshes: Vec<Mesh> = meshes.iter().map(|m| m.transformed(&t)).collect();
    Geometry::new(&meshes).unwrap()
}

#[test]
fn small_scenes_match_brute_force_in_both_layouts() {
    // Triangle counts around the pack width and FLAT_MAX (partly filled
    // last packs), at scales 1e-4..1e4 and far from the origin; `Accel::new`
    // must choose the flat layout up to FLAT_MAX triangles.
    let mut rng = Sampler::from_seed(31);
    let mut cases = 0;
    for extra in [0, 1, 2, 9, 30, 50, FLAT_MAX - 14, FLAT_MAX - 13] {
        for (scale, offset) in [
            (1.0, Vec3::ZERO),
            (1e-4, Vec3::new(3e-4, -1e-4, 2e-4)),
            (1e4, Vec3::new(-2e4, 5e3, 1e4)),
            (1.0, Vec3::new(4000.0, -3000.0, 1000.0)),
        ] {
            let g = box_scene(&mut rng, extra, scale, offset);
            let auto = Accel::new(g.triangles());
            let expect = if g.triangle_count() as usize <= FLAT_MAX {
                Layout::Flat
            } else {
                Layout::Tree
            };
            assert_eq!(auto.layout(), expect, "{} triangles", g.triangle_count());
            for layout in [Layout::Tree, Layout::Flat] {
                let accel = Accel::with_layout(g.triangles(), layout);
                let failures = run_random_rays(&accel, g.triangles(), &g, 32 + extra as u64, 600);
                report(
                    &format!("small_scene_{extra}_{scale}_{layout:?}"),
                    &failures,
                );
                cases += 600;
            }
        }
    }
    assert!(cases > 30_000);
}

#[test]
fn flat_plane_cull_keeps_hits_at_the_ends_of_the_range() {
    // The eight-wide plane cull leaves out triangles certainly behind the
    // origin or beyond t_max; a hit at t must survive t_max = next_up(t) and
    // go at t_max = t, and origins just off a face must still see it, at
    // every scale.
    let mut rng = Sampler::from_seed(41);
    let mut hits = 0;
    for (scale, offset) in [
        (1.0, Vec3::ZERO),
        (1e-4, Vec3::new(3e-4, -1e-4, 2e-4)),
        (1e4, Vec3::new(-2e4, 5e3, 1e4)),
        (1.0, Vec3::new(4000.0, -3000.0, 1000.0)),
    ] {
        let g = box_scene(&mut rng, 0, scale, offset);
        let accel = Accel::new(g.triangles());
        assert_eq!(accel.layout(), Layout::Flat);
        let tris = g.triangles();
        let (lo, hi) = g.bounds().unwrap();
        let centre = g.triangles()[..12]
            .iter()
            .flatten()
            .fold(Vec3::ZERO, |a, &v| a + v)
            / 36.0;
        for i in 0..4000 {
            // From inside the box, or from just off a face.
            let o = if i % 2 == 0 {
                centre + (random_point(&mut rng, Vec3::splat(-0.45), Vec3::splat(0.45))) * scale
            } else {
                let prim = rng.next_u32() % 12;
                let p = point_on(&g, prim, &mut rng);
                let off = (hi - lo).length() * 10f32.powf(-7.0 * rng.next_f32() - 1.0);
                p + g.normal(prim) * off * if rng.next_f32() < 0.5 { 1.0 } else { -1.0 }
            };
            let ray = Ray::new(o, uniform_sphere(rng.next_2d()));
            let Some(h) = Accel::intersect_brute_force(tris, &ray, 0.0, f32::INFINITY) else {
                continue;
            };
            hits += 1;
            for t_max in [
                next_float(h.t, 1.0),
                h.t,
                next_float(h.t, -1.0),
                h.t * 1.001,
                h.t * 0.999,
            ] {
                assert!(
                    flat_matches_exactly(&accel, tris, &ray, 0.0, t_max),
                    "scale {scale}: {ray:?} t_max {t_max:e} (hit at {:e})",
                    h.t
                );
                let mut buf = [Crossing::default(); 16];
                let got = accel.crossings(&ray, 0.0, t_max, &mut buf, |_| false);
                let want = (0..tris.len())
                    .filter(|&k| {
                        Accel::intersect_brute_force(&tris[k..=k], &ray, 0.0, t_max).is_some()
                    })
                    .count();
                assert_eq!(got, Crossings::Found(want), "{ray:?} t_max {t_max:e}");
            }
        }
    }
    assert!(hits > 12_000, "{hits}");
}

#[test]
fn crossings_stop_at_a_blocker_and_at_a_full_buffer() {
    // Five parallel quads at z = 1..5, a ray along +z through all of them.
    let quads: Vec<Mesh> = (1..=5)
        .map(|k| {
            quad(
                Vec3::new(-1.0, -1.0, k as f32),
                Vec3::X * 2.0,
                Vec3::Y * 2.0,
            )
        })
        .collect();
    let g = Geometry::new(&quads).unwrap();
    let accel = Accel::new(g.triangles());
    let ray = Ray::new(Vec3::new(0.3, 0.2, 0.0), Vec3::Z);
    let mut buf = [Crossing::default(); 8];
    let Crossings::Found(n) = accel.crossings(&ray, 0.0, f32::INFINITY, &mut buf, |_| false) else {
        panic!("expected all five crossings")
    };
    let mut ts: Vec<f32> = buf[..n].iter().map(|c| c.t).collect();
    ts.sort_by(f32::total_cmp);
    assert_eq!(ts, [1.0, 2.0, 3.0, 4.0, 5.0]);
    // Bounded: only those strictly inside (1.5, 4).
    let Crossings::Found(n) = accel.crossings(&ray, 1.5, 4.0, &mut buf, |_| false) else {
        panic!()
    };
    assert_eq!(n, 2);
    // A blocker anywhere on the way ends the query.
    let quad3 = g.mesh_prims(2);
    let blocked = accel.crossings(&ray, 0.0, f32::INFINITY, &mut buf, |p| quad3.contains(&p));
    assert_eq!(blocked, Crossings::Blocked);
    // ... but not one beyond t_max.
    let before = accel.crossings(&ray, 0.0, 2.5, &mut buf, |p| quad3.contains(&p));
    assert_eq!(before, Crossings::Found(2));
    // Four slots for five crossings.
    let full = accel.crossings(&ray, 0.0, f32::INFINITY, &mut buf[..4], |_| false);
    assert_eq!(full, Crossings::Overflow);
}

#[test]
fn harness_detects_a_wrong_accelerator() {
    // A BVH missing 5% of the triangles must be caught by the same harness.
    let mut rng = Sampler::from_seed(11);
    let g = Geometry::new(&scene(&mut rng)).unwrap();
    let partial: Vec<[Vec3; 3]> = g
        .triangles()
        .iter()
        .enumerate()
        .map(|(i, t)| if i % 20 == 0 { [Vec3::ZERO; 3] } else { *t })
        .collect();
    let wrong = Accel::new(&partial);
    let failures = run_random_rays(&wrong, g.triangles(), &g, 12, 1500);
    assert!(failures.len() > 10, "only {} mismatches", failures.len());
    // And a flat layout missing one triangle of a box scene.
    let g = box_scene(&mut rng, 0, 1.0, Vec3::ZERO);
    let mut partial = g.triangles().to_vec();
    partial[5] = [Vec3::ZERO; 3];
    let wrong = Accel::new(&partial);
    assert_eq!(wrong.layout(), Layout::Flat);
    let failures = run_random_rays(&wrong, g.triangles(), &g, 12, 600);
    assert!(failures.len() > 10, "only {} mismatches", failures.len());
}

#[test]
fn rays_leaving_surfaces() {
    // t_min semantics: hits need t_min < t < t_max. A ray started exactly on
    // a triangle may re-hit it at |t| ~ 1e-7; with t_min = 1e-4 (or an offset
    // origin and t_min = 0) it must not, and the BVH must agree with brute
    // force in both set-ups. The point is computed as `SurfaceHit::p` is,
    // with its error bound.
    let mut rng = Sampler::from_seed(21);
    let g = Geometry::new(&scene(&mut rng)).unwrap();
    let accel = Accel::new(g.triangles());
    let tris = g.triangles();
    let mut failures = Vec::new();
    let mut self_hits = 0;
    for i in 0..4000 {
        let prim = rng.next_u32() % g.triangle_count();
        if g.triangle_area(prim) == 0.0 {
            continue;
        }
        let (mut u, mut v) = (rng.next_f32(), rng.next_f32());
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        let (p, p_error) = barycentric_point(g.triangle(prim), u, v);
        let ng = g.normal(prim);
        let d = uniform_sphere(rng.next_2d());
        let (ray, t_min) = if i % 2 == 0 {
            (Ray::new(p, d), 1e-4)
        } else {
            (
                Ray::new(
                    offset_ray_origin(p, p_error, ng, d, f32::INFINITY, Vec3::ZERO),
                    d,
                ),
                0.0,
            )
        };
        if let Some(f) = compare(&accel, tris, &ray, t_min, f32::INFINITY) {
            failures.push(f);
        }
        if let Some(h) = accel.intersect(&ray, t_min, f32::INFINITY)
            && h.prim == prim
        {
            self_hits += 1;
        }
    }
    report("rays_leaving_surfaces", &failures);
    assert_eq!(self_hits, 0, "rays re-hit the triangle they left");
}

#[test]
fn closed_meshes_do_not_leak() {
    // Rays from the centre aimed exactly at every vertex and edge midpoint
    // of closed spheres must hit them (watertight triangle test).
    let c = Vec3::new(0.3, -0.2, 0.1);
    for m in [uv_sphere(c, 1.0, 24, 37), icosphere(c, 2.0, 3)] {
        let g = Geometry::new(std::slice::from_ref(&m)).unwrap();
        let mut targets: Vec<Vec3> = m.positions.clone();
        for t in &m.indices {
            for k in 0..3 {
                let (p, q) = (
                    m.positions[t[k] as usize],
                    m.positions[t[(k + 1) % 3] as usize],
                );
                targets.push(0.5 * (p + q));
            }
        }
        for (j, target) in targets.iter().enumerate() {
            // Slightly off-centre origins too.
            let o = c + Vec3::new(1e-3, -2e-3, 5e-4) * (j % 3) as f32;
            let ray = Ray::new(o, (*target - o).normalize());
            let h = g.intersect(&ray, 0.0, f32::INFINITY);
            assert!(h.is_some(), "{} leaks toward {target:?}", m.name);
            let h = h.unwrap();
            // Leaving the inside: back side of an outward mesh.
            assert!(h.ng.dot(ray.d) > 0.0);
            assert!(g.occluded(&ray, 0.0, f32::INFINITY));
        }
    }
}

#[test]
fn empty_and_tiny_scenes() {
    let g = Geometry::new(&[]).unwrap();
    let ray = Ray::new(Vec3::ZERO, Vec3::Z);
    assert!(g.intersect(&ray, 0.0, f32::INFINITY).is_none());
    assert!(!g.occluded(&ray, 0.0, f32::INFINITY));
    // One triangle; a scene of only degenerate triangles.
    let q = quad(Vec3::new(-1.0, -1.0, 2.0), Vec3::X * 2.0, Vec3::Y * 2.0);
    let g = Geometry::new(&[q]).unwrap();
    assert!((g.intersect(&ray, 0.0, f32::INFINITY).unwrap().t - 2.0).abs() < 1e-6);
    let deg = Mesh {
        positions: vec![Vec3::ZERO, Vec3::Z, Vec3::Z * 2.0],
        normals: None,
        indices: vec![[0, 1, 2]],
        name: "line".into(),
    };
    let g = Geometry::new(&[deg]).unwrap();
    assert!(
        g.intersect(&Ray::new(Vec3::X, -Vec3::X), 0.0, f32::INFINITY)
            .is_none()
    );
}

#[test]
fn is_closed_accepts_closed_and_rejects_open() {
    box_mesh(Vec3::ZERO, Vec3::ONE).is_closed().unwrap();
    uv_sphere(Vec3::ZERO, 1.0, 16, 24).is_closed().unwrap();
    let mut b = box_mesh(Vec3::ZERO, Vec3::ONE);
    b.indices.remove(5);
    let e = b.is_closed().unwrap_err();
    assert!(e.contains("3 boundary edges"), "{e}");
    assert!(e.contains("e.g. the edge"), "{e}");
    // A duplicated triangle makes three edges non-manifold.
    let mut b = box_mesh(Vec3::ZERO, Vec3::ONE);
    b.indices.push(b.indices[0]);
    let e = b.is_closed().unwrap_err();
    assert!(e.contains("3 non-manifold"), "{e}");
}

const TWO_OBJECTS: &str = "\
# a quad with normals and a triangle without
o floor
v 0 0 0
v 1 0 0
v 1 0 1
v 0 0 1
vn 0 1 0
f 1//1 4//1 3//1 2//1
o tri
v 0 1 0
v 1 1 0
v 0 2 0
f 5 6 7
";

#[test]
fn obj_several_objects_normals_and_quads() {
    let path = tmp("two.obj");
    std::fs::write(&path, TWO_OBJECTS).unwrap();
    let meshes = load_obj(&path).unwrap();
    assert_eq!(meshes.len(), 2);
    assert_eq!(meshes[0].name, "floor");
    assert_eq!(meshes[0].indices.len(), 2, "quad triangulated");
    assert!((meshes[0].area() - 1.0).abs() < 1e-6);
    let ns = meshes[0].normals.as_ref().expect("floor has normals");
    assert!(ns.iter().all(|&n| n == Vec3::Y));
    // Wound 1 4 3 2: geometric normal +y.
    let [a, b, c] = meshes[0].triangle(0);
    assert!((b - a).cross(c - a).normalize().dot(Vec3::Y) > 0.99);
    assert_eq!(meshes[1].name, "tri");
    assert!(meshes[1].normals.is_none());
    assert_eq!(
        meshes[1].triangle(0),
        [Vec3::Y, Vec3::new(1.0, 1.0, 0.0), Vec3::Y * 2.0]
    );
    let g = Geometry::new(&meshes).unwrap();
    assert_eq!(g.mesh_prims(1), 2..3);
}

#[test]
fn obj_round_trip_and_closed() {
    let s = uv_sphere(Vec3::new(1.0, 2.0, 3.0), 0.75, 9, 14);
    let path = tmp("sphere.obj");
    write_obj(&path, &s).unwrap();
    let back = load_obj(&path).unwrap();
    assert_eq!(back.len(), 1);
    let m = &back[0];
    assert_eq!(m.indices.len(), s.indices.len());
    for i in 0..s.triangle_count() {
        assert_eq!(m.triangle(i), s.triangle(i), "bitwise positions");
    }
    assert!(m.normals.is_some());
    m.is_closed().unwrap();
    let b = box_mesh(Vec3::ZERO, Vec3::ONE);
    write_obj(&path, &b).unwrap();
    let back = load_obj(&path).unwrap();
    assert!(back[0].normals.is_none());
    back[0].is_closed().unwrap();
}

#[test]
fn obj_errors_are_clear() {
    let missing = tmp("does_not_exist.obj");
    let e = load_obj(&missing).unwrap_err();
    assert!(
        e.contains("does_not_exist.obj") && e.contains("cannot read"),
        "{e}"
    );

    // tobj says what is wrong, not where: the line is found by
    // `first_bad_line` and given as `file:line:`.
    let cases = [
        (
            "bad_number.obj",
            "v 0 0 zero\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
            "bad_number.obj:1: invalid OBJ",
        ),
        (
            "bad_index.obj",
            "# a triangle\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n",
            "bad_index.obj:6: invalid OBJ file: face vertex index out of bounds: vertex index 9",
        ),
        (
            "bad_relative.obj",
            "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n",
            "bad_relative.obj:3: invalid OBJ",
        ),
        (
            "continued.obj",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 \\\n 2 4\n",
            "continued.obj:4: invalid OBJ",
        ),
        (
            "no_faces.obj",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
            "no triangles",
        ),
        ("empty.obj", "", "no triangles"),
    ];
    for (name, text, what) in cases {
        let path = tmp(name);
        std::fs::write(&path, text).unwrap();
        let e = load_obj(&path).unwrap_err();
        assert!(e.contains(name) && e.contains(what), "{name}: {e}");
    }
}

/// Opaque triangles coplanar with pass-through ones (a box's faces lying on a
/// floor and a wall, hostile round 6): with the triangles marked
/// (`Accel::set_pass_through`), a closest hit on one of those planes is the
/// opaque triangle's in both layouts, as the brute-force oracle with the same
/// marks says (the flat layout bit for bit; the tree up to ties of one kind).
/// The box comes first in the list, so the unmarked rule (first triangle
/// among equal `t`) picks the box's face; the harness must see that.
#[test]
fn opaque_triangles_outrank_coplanar_pass_through_ones() {
    let lo = Vec3::new(-0.5, 0.1, -0.5);
    let hi = Vec3::new(0.5, 1.1, 0.5);
    let mut meshes = vec![
        box_mesh(lo, hi),
        // The floor under the box's bottom face, larger than it.
        quad(Vec3::new(-2.0, lo.y, -2.0), Vec3::Z * 4.0, Vec3::X * 4.0),
        // A wall on the box's +x face, larger than it.
        quad(Vec3::new(hi.x, -1.0, -1.0), Vec3::Y * 3.0, Vec3::Z * 2.0),
    ];
    let flat_count: usize = meshes.iter().map(|m| m.triangle_count()).sum();
    assert!(flat_count <= FLAT_MAX);
    let passes = |prim: u32| prim < 12;
    for with_tree in [false, true] {
        if with_tree {
            meshes.push(uv_sphere(Vec3::new(5.0, 5.0, 5.0), 0.5, 8, 8));
        }
        let g = Geometry::new(&meshes).unwrap();
        let tris = g.triangles();
        let layout = if with_tree {
            Layout::Tree
        } else {
            Layout::Flat
        };
        let mut accel = Accel::with_layout(tris, layout);
        accel.set_pass_through(passes);
        let on_covered_plane = |h: &Hit| {
            let n = g.normal(h.prim);
            (n.y.abs() > 0.5 && h.prim < 12 && {
                let p = barycentric_point(g.triangle(h.prim), h.b1, h.b2).0;
                (p.y - lo.y).abs() < 1e-5
            }) || (n.x.abs() > 0.5 && h.prim < 12 && {
                let p = barycentric_point(g.triangle(h.prim), h.b1, h.b2).0;
                (p.x - hi.x).abs() < 1e-5
            })
        };
        let mut rng = Sampler::from_seed(11);
        let (mut old_rule_wrong, mut failures) = (0, Vec::new());
        for i in 0..4000 {
            // Half from inside the box in any direction, half from outside
            // toward a point of the bottom or +x face.
            let ray = if i % 2 == 0 {
                let o = random_point(&mut rng, lo + 0.01, hi - 0.01);
                Ray::new(o, uniform_sphere(rng.next_2d()))
            } else {
                let target = if i % 4 == 1 {
                    Vec3::new(rng.next_f32() - 0.5, lo.y, rng.next_f32() - 0.5)
                } else {
                    Vec3::new(hi.x, 0.1 + rng.next_f32(), rng.next_f32() - 0.5)
                };
                let o = target + 3.0 * uniform_sphere(rng.next_2d());
                Ray::new(o, (target - o).normalize())
            };
            let want = Accel::intersect_brute_force_passing(tris, &ray, 0.0, f32::INFINITY, passes);
            let got = accel.intersect(&ray, 0.0, f32::INFINITY);
            let unmarked = Accel::intersect_brute_force(tris, &ray, 0.0, f32::INFINITY);
            // The old rule (no marks) would fail the check below here.
            if unmarked.is_some_and(|h| on_covered_plane(&h)) {
                old_rule_wrong += 1;
            }
            let ok = match (got, want) {
                (None, None) => true,
                (Some(a), Some(b)) => {
                    let bits = |h: Hit| (h.t.to_bits(), h.prim, h.b1.to_bits(), h.b2.to_bits());
                    (if with_tree {
                        a.t.to_bits() == b.t.to_bits() && passes(a.prim) == passes(b.prim)
                    } else {
                        bits(a) == bits(b)
                    }) && !on_covered_plane(&b)
                }
                _ => false,
            };
            if !ok {
                failures.push(format!(
                    "o={:?} d={:?}: got {got:?}, want {want:?}",
                    ray.o, ray.d
                ));
            }
        }
        assert!(
            failures.is_empty(),
            "{layout:?}: {} of 4000 rays disagree; first: {}",
            failures.len(),
            failures[0]
        );
        // The unmarked oracle (the old rule) lands on the box's face on
        // many of these rays: the check above would reject it.
        assert!(old_rule_wrong > 500, "{old_rule_wrong} rays");
    }
}
