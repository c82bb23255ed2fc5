//! The Russian roulette on shadow transmittance (integrator/transport.rs,
//! `shadow_roulette`): unbiased in both shadow walks, and in the walk that
//! casts one query per interface it saves the traversals past a null
//! interface that a nearly extinguished shadow ray would make.
//!
//! Scene: two null-bounded homogeneous boxes on the x axis, a point light
//! beyond them. A shadow ray from inside the thick box A (`sigma_t` 8) to
//! the light leaves A with `T_A = e^{-8 d_A}` (below the roulette threshold),
//! plays the roulette, and survivors cross box B (`sigma_t` 1) and reach the
//! light: the exact transmittance is `e^{-8 d_A - d_B}`.

mod common;

use voltrace::estimator::TransmittanceEstimator;
use voltrace::integrator::Counters;
use voltrace::integrator::transport::{
    DEEP_START_BOUND, SHADOW_ROULETTE_BELOW, ShadowEnd, ShadowSegments, shadow_roulette,
    shadow_transmittance, walk_one_by_one, walk_segments,
};
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::sampling::Sampler;
use voltrace::scene::{Overrides, Scene};

const SCENE: &str = r#"
[render]
width = 4
height = 4
spp = 1
[camera]
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
[media.a]
type = "homogeneous"
sigma_a = 4.0
sigma_s = 4.0
[media.b]
type = "homogeneous"
sigma_a = 0.5
sigma_s = 0.5
[[meshes]]
shape = { type = "box", min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }
material = "null"
interior = "a"
[[meshes]]
shape = { type = "box", min = [1.0, -0.5, -0.5], max = [2.0, 0.5, 0.5] }
material = "null"
interior = "b"
[[lights]]
type = "point"
position = [3.0, 0.0, 0.0]
intensity = 1.0
"#;

/// Origin inside box A, 0.4 from its +x face; the light 3.1 away.
const ORIGIN: Vec3 = Vec3::new(0.1, 0.0, 0.0);
const DIST: f32 = 2.9;

fn truth() -> f64 {
    (-8.0f64 * 0.4 - 1.0).exp()
}

/// Mean and standard error of `n` estimates of the shadow transmittance, and
/// the rays cast per estimate.
fn estimate(
    scene: &Scene,
    n: usize,
    mut one: impl FnMut(&mut Sampler, &mut Counters) -> Rgb,
) -> (f64, f64, f64) {
    let mut sampler = Sampler::from_seed(7);
    let mut counters = Counters::new(scene.media.len());
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let tr = one(&mut sampler, &mut counters);
        assert_eq!(tr.x, tr.y);
        let x = tr.x as f64;
        sum += x;
        sum2 += x * x;
    }
    let mean = sum / n as f64;
    let var = (sum2 / n as f64 - mean * mean).max(0.0) * n as f64 / (n - 1) as f64;
    (
        mean,
        (var / n as f64).sqrt(),
        counters.rays as f64 / n as f64,
    )
}

fn scene() -> Scene {
    common::scene_from_str(SCENE, &Overrides::default())
}

/// `|mean - truth| <= 4 stderr`.
fn agrees((mean, se, _): (f64, f64, f64)) -> bool {
    se > 0.0 && (mean - truth()).abs() <= 4.0 * se
}

#[test]
fn roulette_is_unbiased_in_the_gathered_walk() {
    // The walk gathers all four crossings in one traversal, then plays the
    // roulette before box B's segment (the running product e^{-3.2} is
    // below the threshold there).
    let scene = scene();
    let a = scene.medium_names.iter().position(|n| n == "a").unwrap() as u32;
    assert!(truth() < 0.05 && (-3.2f64).exp() < SHADOW_ROULETTE_BELOW as f64);
    let r = estimate(&scene, 200_000, |s, c| {
        shadow_transmittance(
            &scene,
            ORIGIN,
            Vec3::X,
            ShadowEnd::Distance(DIST),
            Some(a),
            TransmittanceEstimator::RatioTracking,
            true,
            s,
            c,
        )
    });
    assert!(agrees(r), "mean {} +- {} against {}", r.0, r.1, truth());
    // Two per estimate: the deep-start query over the first
    // ln(1 / DEEP_START_BOUND) / 8 = 0.75 finds A's face 0.4 away (so no
    // roulette there), then one traversal gathers all four crossings.
    assert_eq!(r.2, 2.0, "rays per estimate");
}

/// Closed-form segments with the renderer's roulette, for the walk that
/// casts one query per interface (`walk_one_by_one`, which the renderer
/// uses past `GATHERED_CROSSINGS` crossings).
struct Honest<'a> {
    scene: &'a Scene,
    sampler: &'a mut Sampler,
}

impl ShadowSegments for Honest<'_> {
    fn segment(&mut self, m: u32, _: &Ray, t_end: f32, _: &mut Counters) -> Rgb {
        common::homogeneous_transmittance(self.scene, m, t_end)
    }
    fn before_crossing(&mut self, tr: Rgb) -> Rgb {
        if tr.x < SHADOW_ROULETTE_BELOW {
            shadow_roulette(tr, self.sampler.next_f32())
        } else {
            tr
        }
    }
}

#[test]
fn roulette_is_unbiased_and_saves_traversals_one_query_at_a_time() {
    let scene = scene();
    let a = scene.medium_names.iter().position(|n| n == "a").unwrap() as u32;
    let r = estimate(&scene, 200_000, |s, c| {
        walk_one_by_one(
            &scene,
            ORIGIN,
            Vec3::X,
            ShadowEnd::Distance(DIST),
            Some(a),
            c,
            &mut Honest {
                scene: &scene,
                sampler: s,
            },
        )
    });
    assert!(agrees(r), "mean {} +- {} against {}", r.0, r.1, truth());
    // Without the roulette every estimate casts 4 rays (to A's face, to B,
    // through B, to the light). With it, the survivors of A (probability
    // s_A = e^{-3.2} / 0.05 = 0.82) cast the next two, leave B with
    // 0.05 e^{-1} and survive again with s_B = e^{-1} for the last one:
    // 1 + s_A (2 + s_B) = 2.93 rays on average (standard error about 0.003
    // here; the bound is 6 of them).
    let s_a = (-3.2f64).exp() / SHADOW_ROULETTE_BELOW as f64;
    let expect = 1.0 + s_a * (2.0 + (-1.0f64).exp());
    assert!(
        (r.2 - expect).abs() < 0.02,
        "{} rays per estimate, expected {expect}",
        r.2
    );
}

/// A roulette that forgets to divide by the survival probability.
struct Forgetful<'a> {
    scene: &'a Scene,
    sampler: &'a mut Sampler,
}

impl ShadowSegments for Forgetful<'_> {
    fn segment(&mut self, m: u32, _: &Ray, t_end: f32, _: &mut Counters) -> Rgb {
        common::homogeneous_transmittance(self.scene, m, t_end)
    }
    fn before_crossing(&mut self, tr: Rgb) -> Rgb {
        let q = tr.x / SHADOW_ROULETTE_BELOW;
        if tr.x < SHADOW_ROULETTE_BELOW && self.sampler.next_f32() >= q {
            Rgb::ZERO
        } else {
            tr
        }
    }
    fn certain_extinction(&self, m: u32) -> Option<f32> {
        match &self.scene.media[m as usize] {
            voltrace::medium::Medium::Homogeneous(h) => Some(h.sigma_t().min_element()),
            _ => None,
        }
    }
}

#[test]
fn the_check_rejects_a_biased_roulette() {
    let scene = scene();
    let a = scene.medium_names.iter().position(|n| n == "a").unwrap() as u32;
    let r = estimate(&scene, 200_000, |s, c| {
        walk_segments(
            &scene,
            ORIGIN,
            Vec3::X,
            ShadowEnd::Distance(DIST),
            Some(a),
            c,
            Forgetful {
                scene: &scene,
                sampler: s,
            },
        )
    });
    assert!(
        !agrees(r),
        "a biased roulette passed: {} +- {} against {}",
        r.0,
        r.1,
        truth()
    );
}

#[test]
fn roulette_expectation_is_exact() {
    // E over u of shadow_roulette(tr, u) is tr: midpoint quadrature in u.
    let n = 1 << 16;
    for tr in [
        Rgb::new(0.04, 0.01, 0.0),
        Rgb::splat(1e-6),
        Rgb::splat(0.3),
        Rgb::ZERO,
    ] {
        let mut sum = [0.0f64; 3];
        for i in 0..n {
            let r = shadow_roulette(tr, (i as f32 + 0.5) / n as f32);
            for (k, s) in sum.iter_mut().enumerate() {
                *s += r[k] as f64;
            }
        }
        for k in 0..3 {
            let mean = sum[k] / n as f64;
            let want = tr[k] as f64;
            // Survival count within one of q n: error at most threshold / n
            // (plus the f32 rounding of tr / q).
            let tol = SHADOW_ROULETTE_BELOW as f64 / n as f64 + 1e-6 * want;
            assert!((mean - want).abs() <= tol, "{tr:?}: {mean} vs {want}");
        }
        // Survivors carry at most the threshold; above it nothing changes.
        if tr.x >= SHADOW_ROULETTE_BELOW {
            assert_eq!(shadow_roulette(tr, 0.999), tr);
        }
    }
}

/// One thick box (`sigma_t` 50) and a point light: shadow rays that start
/// deep inside play the roulette before their traversal (`DEEP_START_BOUND`).
const THICK: &str = r#"
[render]
width = 4
height = 4
spp = 1
[camera]
from = [0.0, 0.0, 5.0]
at = [0.0, 0.0, 0.0]
[media.thick]
type = "homogeneous"
sigma_a = 25.0
sigma_s = 25.0
[[meshes]]
shape = { type = "box", min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }
material = "null"
interior = "thick"
[[lights]]
type = "point"
position = [3.0, 0.0, 0.0]
intensity = 1.0
"#;

/// Mean, standard error and rays per estimate of shadow rays along +x from
/// `x0` inside the thick box to the light, with the renderer's segments or
/// the forgetful roulette.
fn thick_estimate(x0: f32, forgetful: bool) -> (f64, f64, f64) {
    let scene = common::scene_from_str(THICK, &Overrides::default());
    let m = Some(0);
    let origin = Vec3::new(x0, 0.1, -0.05);
    let end = ShadowEnd::Distance(3.0 - x0);
    estimate(&scene, 200_000, |s, c| {
        if forgetful {
            walk_segments(
                &scene,
                origin,
                Vec3::X,
                end,
                m,
                c,
                Forgetful {
                    scene: &scene,
                    sampler: s,
                },
            )
        } else {
            shadow_transmittance(
                &scene,
                origin,
                Vec3::X,
                end,
                m,
                TransmittanceEstimator::RatioTracking,
                true,
                s,
                c,
            )
        }
    })
}

#[test]
fn deep_start_roulette_is_unbiased_and_skips_the_traversal() {
    // 0.4 to the face: Tr = e^{-20}, far below DEEP_START_BOUND; the query
    // over the first s = ln(1 / DEEP_START_BOUND) / 50 = 0.12 finds nothing,
    // and the walk survives with q = DEEP_START_BOUND / SHADOW_ROULETTE_BELOW.
    let truth = (-20.0f64).exp();
    let s = (1.0 / DEEP_START_BOUND as f64).ln() / 50.0;
    assert!(s < 0.4 && s > 0.1);
    let (mean, se, rays) = thick_estimate(0.1, false);
    assert!(
        se > 0.0 && (mean - truth).abs() <= 4.0 * se,
        "mean {mean} +- {se} against {truth}"
    );
    // One bounded query each, and the traversal for the survivors:
    // 1 + q rays on average (binomial standard error sqrt(q (1 - q) / n)).
    let q = (DEEP_START_BOUND / SHADOW_ROULETTE_BELOW) as f64;
    let rays_se = (q * (1.0 - q) / 200_000.0).sqrt();
    assert!(
        (rays - (1.0 + q)).abs() <= 4.0 * rays_se,
        "{rays} rays per estimate, expected {}",
        1.0 + q
    );
    // Survivors carry at most SHADOW_ROULETTE_BELOW (here Tr / q).
    assert!(truth / q <= SHADOW_ROULETTE_BELOW as f64);
}

#[test]
fn deep_start_roulette_needs_the_first_interface_beyond_its_bound() {
    // 0.05 to the face, inside s: the query finds the face, no roulette, and
    // the exact transmittance e^{-2.5} every time, in two traversals.
    let (mean, se, rays) = thick_estimate(0.45, false);
    let truth = (-2.5f64).exp();
    assert!(
        (mean - truth).abs() <= 1e-5 * truth && se < 1e-9,
        "{mean} +- {se}"
    );
    assert_eq!(rays, 2.0);
}

#[test]
fn the_check_rejects_a_deep_start_roulette_that_forgets_to_divide() {
    let truth = (-20.0f64).exp();
    let (mean, se, _) = thick_estimate(0.1, true);
    assert!(
        !(se > 0.0 && (mean - truth).abs() <= 4.0 * se),
        "a biased deep-start roulette passed: {mean} +- {se} against {truth}"
    );
}
