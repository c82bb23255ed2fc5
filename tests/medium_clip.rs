//! The clip of a world ray to a heterogeneous medium's placed cube
//! (`Heterogeneous::segment`) against an independent `f64` reference, on rays
//! that graze a face of a rotated, non-uniformly scaled box (1e-4 rad under
//! it), near and far from the world
//! origin and in a scene scaled by 1e-3 (issue 9, item 8).
//!
//! The reference intersects the ray with the faces' world planes (normal from
//! the cross product of the local-to-world columns, no inverse), in `f64`.
//! The bound on each end is derived, not tuned: the implementation rounds an
//! `f64` end to the nearest `f32`, at most `2^-24 |t|` away, and the two
//! `f64` computations differ by a few units of `2^-53` of the slab's
//! conditioning `(|o_a| + 1) / |d_a|` (local units; `d_a` is tiny on a grazing
//! slab); the test allows `2^-40` of it (2^13 units), still far below the
//! `f32` rounding on these rays, so any `f32` stage in the transform or the
//! clip (errors ~1e-7 |o| / |d_a|) fails it.

use glam::{Affine3A, DVec3, Quat};
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::medium::{
    ConstantDensity, Density, Heterogeneous, MajorantKind, MediumParams, Placement,
};
use voltrace::sampling::Sampler;

/// Rotated, non-uniformly scaled boxes, near the origin and far from it.
fn placements() -> Vec<(&'static str, Affine3A)> {
    let rot = Quat::from_rotation_y(0.6) * Quat::from_rotation_x(-0.3);
    vec![
        (
            "near",
            Affine3A::from_scale_rotation_translation(
                Vec3::new(2.0, 0.5, 1.5),
                rot,
                Vec3::new(1.0, -2.0, 0.5),
            ),
        ),
        (
            "far",
            Affine3A::from_scale_rotation_translation(
                Vec3::new(2.0, 0.5, 1.5),
                rot,
                Vec3::new(1.0e3, -2.0e3, 5.0e2),
            ),
        ),
        (
            // the "near" box in a scene scaled by 1e-3
            "tiny",
            Affine3A::from_scale_rotation_translation(
                Vec3::new(2e-3, 5e-4, 1.5e-3),
                rot,
                Vec3::new(1e-3, -2e-3, 5e-4),
            ),
        ),
    ]
}

fn l2w64(m: &Affine3A) -> ([DVec3; 3], DVec3) {
    (
        [
            m.matrix3.x_axis.as_dvec3(),
            m.matrix3.y_axis.as_dvec3(),
            m.matrix3.z_axis.as_dvec3(),
        ],
        m.translation.as_dvec3(),
    )
}

/// Reference clip of `o + t d`, `t` in `[0, inf)`, to the placed cube: per
/// axis, the two parallel face planes in world space.
fn reference_clip(m: &Affine3A, o: DVec3, d: DVec3) -> Option<(f64, f64, usize, usize)> {
    let (cols, tr) = l2w64(m);
    let (mut near, mut far) = (0.0f64, f64::INFINITY);
    let (mut near_axis, mut far_axis) = (usize::MAX, usize::MAX);
    for a in 0..3 {
        let n = cols[(a + 1) % 3].cross(cols[(a + 2) % 3]);
        let nd = n.dot(d);
        let t0 = n.dot(tr - o) / nd;
        let t1 = n.dot(tr + cols[a] - o) / nd;
        let (lo, hi) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
        if lo > near {
            near = lo;
            near_axis = a;
        }
        if hi < far {
            far = hi;
            far_axis = a;
        }
    }
    (near < far).then_some((near, far, near_axis, far_axis))
}

/// Conditioning `(|o_a| + 1) / |d_a|` of axis `a`'s slab, in local units.
fn conditioning(m: &Affine3A, o: DVec3, d: DVec3, a: usize) -> f64 {
    let (cols, tr) = l2w64(m);
    let w2l = glam::DMat3::from_cols(cols[0], cols[1], cols[2]).inverse();
    let ol = w2l * (o - tr);
    let dl = w2l * d;
    (ol[a].abs() + 1.0) / dl[a].abs()
}

/// Largest error an end may have: half an f32 ulp plus 2^-40 of the slab's conditioning.
fn allowed(t: f64, cond: f64) -> f64 {
    t.abs() * 2f64.powi(-24) * (1.0 + 1e-9) + cond * 2f64.powi(-40)
}

/// Rays entering through every face at `angle` under it, from `dist` before
/// the entry point: `(ray, entry face axis)`.
fn grazing_rays(m: &Affine3A, angle: f64, dist: f64, s: &mut Sampler) -> Vec<(Ray, usize)> {
    let (cols, tr) = l2w64(m);
    let mut rays = Vec::new();
    for a in 0..3 {
        for side in [0.0, 1.0] {
            let (b, c) = ((a + 1) % 3, (a + 2) % 3);
            let mut local = DVec3::ZERO;
            local[a] = side;
            local[b] = 0.2 + 0.6 * s.next_f64();
            local[c] = 0.2 + 0.6 * s.next_f64();
            let entry = tr + cols[0] * local.x + cols[1] * local.y + cols[2] * local.z;
            // A direction in the face plane, and the inward normal.
            let phi = std::f64::consts::TAU * s.next_f64();
            let along = (cols[b] * phi.cos() / cols[b].length()
                + cols[c] * phi.sin() / cols[c].length())
            .normalize();
            let mut normal = cols[b].cross(cols[c]).normalize();
            if normal.dot(cols[a]) * (0.5 - side) < 0.0 {
                normal = -normal;
            }
            let d = (along * angle.cos() + normal * angle.sin()).normalize();
            let o = entry - d * dist;
            rays.push((Ray::new(o.as_vec3(), d.as_vec3().normalize()), a));
        }
    }
    rays
}

#[test]
fn grazing_clip_matches_an_f64_reference() {
    let mut s = Sampler::from_seed(91);
    let mut checked = 0;
    for (name, m) in placements() {
        let scale = m.matrix3.x_axis.length() as f64;
        let h = Heterogeneous::new(
            Density::Constant(ConstantDensity(2.0)),
            1.0,
            MediumParams::new(Rgb::splat(0.5), Rgb::splat(0.5)),
            Placement::from_local_to_world(m),
            MajorantKind::default(),
        );
        for angle in [1e-4, 1e-3] {
            for dist in [0.5 * scale, 30.0 * scale] {
                for (ray, face) in grazing_rays(&m, angle, dist, &mut s) {
                    let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3());
                    let Some((ra, rb, na, fa)) = reference_clip(&m, o, d) else {
                        panic!("{name}: reference misses {ray:?}");
                    };
                    assert_eq!(na, face, "{name}: the ray must enter through its face");
                    let (_, ta, tb) = h
                        .segment(&ray, 0.0, f32::INFINITY)
                        .unwrap_or_else(|| panic!("{name}: segment misses {ray:?}"));
                    let (ea, eb) = ((ta as f64 - ra).abs(), (tb as f64 - rb).abs());
                    let (ba, bb) = (
                        allowed(ra, conditioning(&m, o, d, na)),
                        allowed(rb, conditioning(&m, o, d, fa)),
                    );
                    assert!(
                        ea <= ba && eb <= bb,
                        "{name} angle {angle} dist {dist}: [{ta}, {tb}] vs [{ra}, {rb}]: \
                         errors {ea:.3e} {eb:.3e} > allowed {ba:.3e} {bb:.3e}"
                    );
                    // The optical depth of the constant field follows the clip.
                    let (tau, _) = h.optical_depth_counted(&ray, 0.0, f32::INFINITY);
                    let want = 2.0 * (rb - ra);
                    let tol = 2.0 * (ba + bb) + 4.0 * f32::EPSILON as f64 * want;
                    assert!(
                        (tau.x as f64 - want).abs() <= tol,
                        "{name} angle {angle}: tau {} vs {want}",
                        tau.x
                    );
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 3 * 2 * 2 * 6);
}

#[test]
fn the_bound_rejects_an_f32_clip() {
    // The same comparison fails for a clip done in f32 (the previous
    // implementation): the harness can see the error it is meant to catch.
    let mut s = Sampler::from_seed(92);
    let (_, m) = placements().remove(0);
    let w2l = m.inverse();
    let mut failures = 0;
    let mut n = 0;
    for (ray, _) in grazing_rays(&m, 1e-4, 1.0, &mut s) {
        let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3());
        let (ra, _, na, _) = reference_clip(&m, o, d).unwrap();
        let lo = w2l.transform_point3(ray.o);
        let ld = w2l.transform_vector3(ray.d);
        let mut near = 0.0f32;
        for a in 0..3 {
            let inv = 1.0 / ld[a];
            let (x, y) = ((0.0 - lo[a]) * inv, (1.0 - lo[a]) * inv);
            near = near.max(x.min(y));
        }
        n += 1;
        if (near as f64 - ra).abs() > allowed(ra, conditioning(&m, o, d, na)) {
            failures += 1;
        }
    }
    assert!(failures * 2 > n, "{failures} of {n} f32 clips caught");
}
