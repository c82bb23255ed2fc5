//! Shadow walks through null interfaces (integrator/transport.rs): the walk
//! that gathers every crossing in one traversal against the exact
//! transmittance and against the walk that casts one closest-hit query per
//! interface, with point and area lights, opaque blockers, and more
//! crossings than the gathered list holds.
//!
//! Scene: `N` null-bounded homogeneous unit boxes in a row along +x (box `k`
//! spans `x` in `[2k, 2k + 1]`, `sigma_t = 0.4 (k + 1)`), a point light and a
//! lamp quad beyond them; the transmittance along +x from inside box 0 is
//! `exp(-sum sigma_k d_k)`.

mod common;

use voltrace::integrator::Counters;
use voltrace::integrator::transport::{
    GATHERED_CROSSINGS, ShadowEnd, walk_one_by_one, walk_transmittance,
};
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::sampling::Sampler;
use voltrace::scene::{Overrides, Scene};

fn sigma(k: usize) -> f32 {
    0.4 * (k + 1) as f32
}

/// `n` boxes, a point light at `x = 2n + 1` and a lamp quad facing -x at
/// `x = 2n + 2`; `blocker` adds an opaque quad at `x = 2n + 0.5`.
fn scene(n: usize, blocker: bool) -> Scene {
    let mut s = String::from(
        "[render]\nwidth = 4\nheight = 4\nspp = 1\n[camera]\nfrom = [0.0, 0.0, 9.0]\nat = [0.0, 0.0, 0.0]\n\
         [materials.lamp]\ntype = \"emissive\"\nradiance = 1.0\n[materials.wall]\ntype = \"diffuse\"\nalbedo = 0.5\n",
    );
    for k in 0..n {
        let half = sigma(k) / 2.0;
        s += &format!(
            "[media.m{k}]\ntype = \"homogeneous\"\nsigma_a = {half}\nsigma_s = {half}\n\
             [[meshes]]\nshape = {{ type = \"box\", min = [{}, -0.5, -0.5], max = [{}, 0.5, 0.5] }}\n\
             material = \"null\"\ninterior = \"m{k}\"\n",
            2 * k,
            2 * k + 1
        );
    }
    let x = 2 * n;
    s += &format!(
        "[[lights]]\ntype = \"point\"\nposition = [{}, 0.0, 0.0]\nintensity = 1.0\n\
         [[meshes]]\nshape = {{ type = \"quad\", corner = [{}, -1.0, -1.0], u = [0.0, 0.0, 2.0], v = [0.0, 2.0, 0.0] }}\n\
         material = \"lamp\"\n",
        x + 1,
        x + 2
    );
    if blocker {
        s += &format!(
            "[[meshes]]\nshape = {{ type = \"quad\", corner = [{x}.5, -1.0, -1.0], u = [0.0, 2.0, 0.0], v = [0.0, 0.0, 2.0] }}\n\
             material = \"wall\"\n"
        );
    }
    common::scene_from_str(&s, &Overrides::default())
}

/// Closed-form segment transmittance of a homogeneous medium.
fn closed_form(scene: &Scene) -> impl FnMut(u32, &Ray, f32, &mut Counters) -> Rgb + '_ {
    move |m, _ray, t_end, _| common::homogeneous_transmittance(scene, m, t_end)
}

fn medium_of(scene: &Scene, name: &str) -> Option<u32> {
    scene
        .medium_names
        .iter()
        .position(|n| n == name)
        .map(|i| i as u32)
}

/// The lamp's first triangle.
fn lamp_prim(scene: &Scene) -> u32 {
    let mesh = scene
        .surfaces
        .iter()
        .position(|s| s.light.is_some())
        .unwrap();
    scene.geometry.mesh_prims(mesh as u32).start
}

fn walks(scene: &Scene, origin: Vec3, d: Vec3, end: ShadowEnd) -> (Rgb, u64, Rgb, u64) {
    let start = medium_of(scene, "m0");
    let mut c1 = Counters::new(scene.media.len());
    let gathered = walk_transmittance(scene, origin, d, end, start, &mut c1, closed_form(scene));
    let mut c2 = Counters::new(scene.media.len());
    let mut seg = closed_form(scene);
    let one_by_one = walk_one_by_one(scene, origin, d, end, start, &mut c2, &mut seg);
    (gathered, c1.rays, one_by_one, c2.rays)
}

fn close(a: f32, b: f64, rel: f64) -> bool {
    ((a as f64) - b).abs() <= rel * b
}

/// The relative rounding error allowed for a transmittance through `n`
/// boxes: each of the `2n` crossings is an f32 distance off by at most a few
/// ulps of the largest coordinate `X = 2n + 2` (rounded `t`, the one-by-one
/// walk's offset origins), and each segment's length is a difference of two
/// of them, so the optical depth is off by at most `8 eps X sum(sigma)`;
/// each segment's `exp` and the product add `2 eps` per segment.
fn tolerance(n: usize) -> f64 {
    let eps = f32::EPSILON as f64;
    let sum_sigma: f64 = (0..n).map(|k| sigma(k) as f64).sum();
    8.0 * eps * (2 * n + 2) as f64 * sum_sigma + 4.0 * eps * (2 * n) as f64
}

#[test]
fn gathered_walk_is_exact_in_one_traversal_and_falls_back_past_the_buffer() {
    let origin = Vec3::new(0.25, 0.1, -0.05);
    for n in [1, 3, 7, 10] {
        let scene = scene(n, false);
        // 0.75 in box 0, the whole of each further box.
        let depth: f64 = 0.75 * sigma(0) as f64 + (1..n).map(|k| sigma(k) as f64).sum::<f64>();
        let exact = (-depth).exp();
        let crossings = 2 * n - 1;
        for end in [
            ShadowEnd::Distance((2 * n + 1) as f32 - origin.x),
            ShadowEnd::Surface(lamp_prim(&scene)),
        ] {
            let (g, g_rays, o, o_rays) = walks(&scene, origin, Vec3::X, end);
            let tol = tolerance(n);
            assert!(
                close(g.x, exact, tol),
                "n {n} {end:?}: {} against {exact}",
                g.x
            );
            assert!(
                close(o.x, exact, tol),
                "n {n} {end:?}: {} against {exact}",
                o.x
            );
            assert_eq!(
                o_rays as usize,
                crossings + 1,
                "one query per interface, plus one"
            );
            if crossings <= GATHERED_CROSSINGS {
                assert_eq!(g_rays, 1, "n {n}: one traversal");
            } else {
                // The gathered list overflowed: one traversal, then the walk
                // one query at a time.
                assert_eq!(g_rays, o_rays + 1, "n {n}");
            }
        }
    }
}

#[test]
fn gathered_and_one_by_one_walks_agree_on_random_rays() {
    let scene = scene(4, false);
    let mut rng = Sampler::from_seed(5);
    let lamp = lamp_prim(&scene);
    let mut compared = 0;
    for i in 0..4000 {
        // From inside box 0 towards a random point of the lamp, or towards
        // the point light, or in a random direction far away (rays that
        // leave through the sides, graze faces or cross several boxes).
        let o = Vec3::new(rng.next_f32(), rng.next_f32() - 0.5, rng.next_f32() - 0.5);
        let (d, end) = match i % 3 {
            0 => {
                let p = Vec3::new(10.0, 2.0 * rng.next_f32() - 1.0, 2.0 * rng.next_f32() - 1.0);
                ((p - o).normalize(), ShadowEnd::Surface(lamp))
            }
            1 => {
                let p = Vec3::new(9.0, 0.0, 0.0);
                ((p - o).normalize(), ShadowEnd::Distance((p - o).length()))
            }
            _ => {
                let d = Vec3::new(
                    1.0,
                    0.2 * (rng.next_f32() - 0.5),
                    0.2 * (rng.next_f32() - 0.5),
                );
                (d.normalize(), ShadowEnd::Distance(f32::INFINITY))
            }
        };
        let (g, _, o1, _) = walks(&scene, o, d, end);
        assert!(
            close(g.x, o1.x as f64, 2.0 * tolerance(4)),
            "ray {i} from {o:?} along {d:?} ({end:?}): gathered {} one by one {}",
            g.x,
            o1.x
        );
        compared += 1;
    }
    assert_eq!(compared, 4000);
}

#[test]
fn an_opaque_surface_on_the_way_blocks_and_one_beyond_does_not() {
    let scene = scene(3, true);
    let origin = Vec3::new(0.25, 0.1, -0.05);
    // The blocker is at x = 6.5, between the boxes and both lights.
    for end in [
        ShadowEnd::Distance(7.0 - 0.25),
        ShadowEnd::Surface(lamp_prim(&scene)),
    ] {
        let (g, g_rays, o, _) = walks(&scene, origin, Vec3::X, end);
        assert_eq!((g, o), (Rgb::ZERO, Rgb::ZERO), "{end:?}");
        assert_eq!(g_rays, 1);
    }
    // A point light before the blocker is not blocked.
    let (g, _, o, _) = walks(&scene, origin, Vec3::X, ShadowEnd::Distance(6.0 - 0.25));
    assert!(
        g.x > 0.0 && close(g.x, o.x as f64, 2.0 * tolerance(3)),
        "{} {}",
        g.x,
        o.x
    );
}

#[test]
fn the_comparison_rejects_a_walk_that_misses_a_box() {
    // The harness of the tests above must see a medium left out: the
    // transmittance without the last box differs from the exact one.
    let scene = scene(3, false);
    let origin = Vec3::new(0.25, 0.1, -0.05);
    let start = medium_of(&scene, "m0");
    let last = medium_of(&scene, "m2").unwrap();
    let mut c = Counters::new(scene.media.len());
    let mut exact_seg = closed_form(&scene);
    let wrong = walk_transmittance(
        &scene,
        origin,
        Vec3::X,
        ShadowEnd::Distance(6.75),
        start,
        &mut c,
        |m, ray: &Ray, t, c: &mut Counters| {
            if m == last {
                Rgb::ONE
            } else {
                exact_seg(m, ray, t, c)
            }
        },
    );
    let exact = (-(0.75 * sigma(0) + sigma(1) + sigma(2)) as f64).exp();
    assert!(!close(wrong.x, exact, 2.0 * tolerance(3)));
}
