//! Equiangular distance sampling and its MIS with transmittance (or
//! majorant) distance sampling (issue 12).
//!
//! - the sampled distances follow the equiangular density (Kolmogorov-Smirnov
//!   test of the exact CDF, Sidak-corrected over geometries), and the harness
//!   rejects a density with a 10% wrong distance to the light;
//! - the distance-MIS weights of the two strategies, evaluated with both pdfs
//!   at points sampled by either strategy, sum to 1, and the same check
//!   rejects a weight formed with the wrong hero posterior;
//! - single scattering agrees with the ray marcher (per-pixel z-tests,
//!   Sidak), homogeneous and heterogeneous, point and area lights, every
//!   distance-sampling mode; multiple scattering agrees with transmittance
//!   sampling;
//! - near a point light in fog, equiangular sampling has a lower variance
//!   than transmittance sampling (measured, with its standard error).

#[path = "estimator_support/mod.rs"]
mod estimator_support;
#[path = "freeflight_support/mod.rs"]
mod support;

use estimator_support::{Moments, ks_critical, ks_uniform, sidak, write_diagnostics};
use support::*;
use voltrace::estimator::equiangular::Equiangular;
use voltrace::estimator::majorant_distance;
use voltrace::integrator::inscatter::{
    DistanceSampling, equiangular_factor_heterogeneous, equiangular_factor_homogeneous,
    majorant_factor, transmittance_weight,
};
use voltrace::integrator::transport::LightPick;
use voltrace::integrator::{Counters, volpath};
use voltrace::math::{Ray, Rgb, Vec2, Vec3};
use voltrace::medium::{Homogeneous, Medium, MediumParams};
use voltrace::sampling::Sampler;
use voltrace::scene::Overrides;
use voltrace::stats::z_test;

/// `(ray, light point, t0, t1)` geometries: near, far, behind the origin,
/// infinite, a light almost on the line.
fn geometries() -> Vec<(Ray, Vec3, f32, f32)> {
    let o = Vec3::new(0.1, -0.2, 0.3);
    let d = Vec3::new(1.0, 0.2, -0.1).normalize();
    let r = Ray::new(o, d);
    vec![
        (r, o + d * 0.8 + Vec3::new(0.0, 0.05, 0.0), 0.0, 2.0),
        (r, o + d * 5.0 + Vec3::new(0.0, 2.0, 1.0), 0.0, 1.5),
        (r, o - d * 1.0 + Vec3::new(0.3, 0.0, 0.0), 0.2, 3.0),
        (
            r,
            o + d * 0.5 + Vec3::new(0.0, 0.0, 0.3),
            0.0,
            f32::INFINITY,
        ),
        (r, o + d * 1.2 + Vec3::new(0.0, 1e-3, 0.0), 0.0, 2.5),
    ]
}

/// PIT values `cdf(t)` of `n` samples; the CDF's distance to the light is
/// scaled by `wrong` (1 = right) by moving the light away from the line.
fn pit(ray: &Ray, y: Vec3, t0: f32, t1: f32, n: usize, seed: u64, wrong: f32) -> Vec<f64> {
    let eq = Equiangular::new(ray, y, t0, t1).unwrap();
    let foot = ray.at((y - ray.o).dot(ray.d));
    let y_cdf = foot + (y - foot) * wrong;
    let cdf = Equiangular::new(ray, y_cdf, t0, t1).unwrap();
    let mut s = Sampler::from_seed(seed);
    (0..n)
        .map(|_| cdf.cdf(eq.sample(s.next_f32()) as f64))
        .collect()
}

#[test]
fn equiangular_distances_follow_the_exact_cdf() {
    let n = 20_000;
    let g = geometries();
    let crit = ks_critical(sidak(ALPHA, g.len()), n);
    let mut report = String::new();
    for (i, (ray, y, t0, t1)) in g.iter().enumerate() {
        let d = ks_uniform(pit(ray, *y, *t0, *t1, n, 10 + i as u64, 1.0));
        report.push_str(&format!("geometry {i}: D = {d:.5} (critical {crit:.5})\n"));
        assert!(d <= crit, "geometry {i}: D = {d} > {crit}");
    }
    write_diagnostics("equiangular_ks", &report);
    eprint!("{report}");
}

#[test]
fn the_ks_harness_rejects_a_wrong_light_distance() {
    let n = 20_000;
    let (ray, y, t0, t1) = geometries()[0];
    let crit = ks_critical(ALPHA, n);
    let d = ks_uniform(pit(&ray, y, t0, t1, n, 3, 1.1));
    eprintln!("wrong distance: D = {d:.4} (critical {crit:.4})");
    assert!(d > crit);
}

/// The scene of [`weights_sum_to_one_pointwise`]: a point light, a quad
/// lamp, a directional light.
fn weight_scene() -> voltrace::scene::Scene {
    let text = format!(
        "{}\n[[lights]]\ntype = \"directional\"\ndirection = [0.0, -1.0, 0.0]\nirradiance = 1.0\n",
        box_scene(
            &homogeneous("0.3", "1.2", "{ type = \"isotropic\" }"),
            "area",
            4,
            ""
        )
    ) + "\n[[lights]]\ntype = \"point\"\nposition = [0.1, 0.2, 0.3]\nintensity = 1.0\n";
    common::scene_from_str(&text, &Overrides::default())
}

fn picks(scene: &voltrace::scene::Scene, s: &mut Sampler) -> LightPick {
    let n = scene.lights.len();
    LightPick {
        index: ((s.next_f32() * n as f32) as usize).min(n - 1),
        select_pdf: 1.0 / n as f32,
        u_prim: s.next_f32(),
        u: Vec2::new(s.next_f32(), s.next_f32()),
    }
}

/// Largest `|w_eq + w_tr - 1|` over points sampled by both strategies, in
/// homogeneous media (grey and chromatic, three path states) and a
/// heterogeneous one. `skew` replaces the path state used by the
/// transmittance weight (a deliberately wrong weight) when given.
fn worst_weight_sum(skew: Option<Rgb>) -> f64 {
    let scene = weight_scene();
    let mut s = Sampler::from_seed(77);
    let mut worst = 0.0f64;
    let media = [
        Homogeneous::new(MediumParams::new(Rgb::splat(0.3), Rgb::splat(1.2))),
        Homogeneous::new(MediumParams::new(Rgb::splat(0.1), Rgb::new(0.5, 2.0, 9.0))),
    ];
    let states = [Rgb::ONE, Rgb::new(2.4, 0.5, 0.1), Rgb::new(0.05, 0.15, 2.8)];
    for i in 0..4000 {
        let o = Vec3::new(s.next_f32() - 0.5, s.next_f32() - 0.5, 2.0);
        let target = Vec3::new(s.next_f32() - 0.5, s.next_f32() - 0.5, -0.5);
        let ray = Ray::new(o, (target - o).normalize());
        let t_end = if i % 5 == 0 {
            f32::INFINITY
        } else {
            0.5 + 4.0 * s.next_f32()
        };
        let pick = picks(&scene, &mut s);
        let h = &media[i % 2];
        let r = states[i % 3];
        let Some(y) = pick.point(&scene) else {
            // Lights without a point: the transmittance strategy alone.
            let w =
                transmittance_weight(&scene, DistanceSampling::Mis, h, &ray, t_end, 1.0, r, &pick);
            worst = worst.max((w as f64 - 1.0).abs());
            continue;
        };
        let Some(eq) = Equiangular::new(&ray, y, 0.0, t_end) else {
            continue;
        };
        // A point from each strategy: equiangular, and the hero's collision.
        let hero = (s.next_f32() * 3.0) as usize % 3;
        let t_tr = -(1.0 - s.next_f32()).ln() / h.sigma_t()[hero];
        for t in [eq.sample(s.next_f32()), t_tr] {
            if t.is_nan() || t >= t_end {
                continue;
            }
            for mode in [DistanceSampling::Mis, DistanceSampling::Equiangular] {
                let w_eq = eq.pdf(t) as f64 * equiangular_factor_homogeneous(mode, h, r, t, &eq);
                let w_tr =
                    transmittance_weight(&scene, mode, h, &ray, t_end, t, skew.unwrap_or(r), &pick);
                worst = worst.max((w_eq + w_tr as f64 - 1.0).abs());
            }
        }
    }
    // Heterogeneous: majorant and equiangular strategies.
    let het_scene = common::scene_from_str(
        &box_scene(
            &grid(
                1.5,
                "0.2",
                "0.8",
                "{ type = \"isotropic\" }",
                "{ type = \"grid\", resolution = 4 }",
            ),
            "point",
            4,
            "",
        ),
        &Overrides::default(),
    );
    let Medium::Heterogeneous(het) = &het_scene.media[0] else {
        panic!("grid expected")
    };
    for _ in 0..2000 {
        let o = Vec3::new(s.next_f32() - 0.5, s.next_f32() - 0.5, 2.0);
        let target = Vec3::new(0.6 * (s.next_f32() - 0.5), 0.6 * (s.next_f32() - 0.5), -2.0);
        let ray = Ray::new(o, (target - o).normalize());
        let Some((lr, ta, tb)) = het.segment(&ray, 0.0, f32::INFINITY) else {
            continue;
        };
        let pick = picks(&het_scene, &mut s);
        let Some(eq) = pick
            .point(&het_scene)
            .and_then(|y| Equiangular::new(&ray, y, ta, tb))
        else {
            continue;
        };
        let t_m = majorant_distance::sample(het, &lr, ta, tb, &mut s);
        for t in [Some(eq.sample(s.next_f32())), t_m].into_iter().flatten() {
            for mode in [DistanceSampling::Mis, DistanceSampling::Equiangular] {
                let p_maj = majorant_distance::pdf(het, &lr, ta, tb, t) as f64;
                let w_m = p_maj * majorant_factor(&het_scene, mode, het, &ray, ta, tb, t, &pick);
                let w_eq = eq.pdf(t) as f64
                    * equiangular_factor_heterogeneous(mode, het, &ray, ta, tb, t, &eq);
                worst = worst.max((w_m + w_eq - 1.0).abs());
            }
        }
    }
    worst
}

#[test]
fn distance_mis_weights_sum_to_one_pointwise() {
    let worst = worst_weight_sum(None);
    eprintln!("worst |w_eq + w_tr - 1| = {worst:.2e}");
    assert!(worst < 1e-5, "{worst}");
}

/// The transmittance weight formed with a uniform hero posterior while the
/// path's is skewed (the pdf of the wrong mixture): the sum leaves 1.
#[test]
fn the_weight_check_rejects_a_weight_with_the_wrong_path_state() {
    let worst = worst_weight_sum(Some(Rgb::ONE));
    eprintln!("wrong state: worst |w_eq + w_tr - 1| = {worst:.2e}");
    assert!(worst > 1e-2, "{worst}");
}

const PHASE: &str = "{ type = \"hg\", g = 0.4 }";

fn single_scattering_cases() -> Vec<(String, String, &'static str)> {
    let mut v = Vec::new();
    for light in ["point", "area", "point+environment"] {
        v.push((
            format!("homogeneous {light}"),
            homogeneous("0.3", "1.2", PHASE),
            light,
        ));
    }
    v.push((
        "chromatic homogeneous point".into(),
        homogeneous("0.2", "[0.4, 1.2, 3.0]", PHASE),
        "point",
    ));
    for light in ["point", "area"] {
        v.push((
            format!("grid {light}"),
            grid(
                1.5,
                "0.2",
                "0.8",
                PHASE,
                "{ type = \"grid\", resolution = 8 }",
            ),
            light,
        ));
    }
    // Lights without a point (hostile round 6): their in-scatter was taken
    // at one majorant-sampled distance drawn with one f32 number, which
    // never reached past a majorant optical depth of 16.6; the densest
    // channel (20) sets the majorant here, so the thin ones lost most of
    // their in-scatter (and with `mis` were heavy-tailed). They now take
    // their estimate at the path's collision.
    v.push((
        "chromatic dense grid directional".into(),
        grid(
            1.5,
            "0.2",
            "[0.3, 0.8, 20.0]",
            PHASE,
            "{ type = \"grid\", resolution = 8 }",
        ),
        "directional",
    ));
    v.push((
        "grid global majorant directional".into(),
        grid(1.5, "0.2", "0.8", PHASE, "{ type = \"global\" }"),
        "directional",
    ));
    v.push((
        "chromatic grid point".into(),
        grid(
            1.5,
            "0.2",
            "[0.3, 0.8, 1.6]",
            PHASE,
            "{ type = \"grid\", resolution = 8 }",
        ),
        "point",
    ));
    v
}

#[test]
fn single_scattering_matches_raymarch_for_every_distance_sampling() {
    let mut worst = 0.0f64;
    for (name, medium, light) in single_scattering_cases() {
        let text = box_scene(&medium, light, 256, "");
        let (_, reference) = common::render_str(&text, &raymarch());
        let fl = floor(&reference.image);
        for mode in ["equiangular", "mis"] {
            let (z, _) = agrees_with(
                &format!("{name} {mode}"),
                &text,
                &mc("delta", mode, "direction", true),
                &reference.image,
                fl,
            );
            worst = worst.max(z.worst_z.abs());
            assert!(z.passed, "{name} {mode}: {z:?}");
        }
    }
    eprintln!("single scattering, worst |z| = {worst:.2}");
}

/// A wrong medium (sigma_s 10% high) under equiangular sampling is seen by
/// the same comparison.
#[test]
fn the_agreement_harness_rejects_a_wrong_medium_under_equiangular_sampling() {
    let text = box_scene(&homogeneous("0.3", "1.2", PHASE), "point", 1024, "");
    let (_, reference) = common::render_str(&text, &raymarch());
    let wrong = text.replace("sigma_s = 1.2", "sigma_s = 1.32");
    let (z, _) = agrees_with(
        "wrong medium",
        &wrong,
        &mc("delta", "equiangular", "direction", true),
        &reference.image,
        floor(&reference.image),
    );
    assert!(!z.passed, "{z:?}");
}

/// Multiple scattering (unlimited depth) with equiangular and MIS distance
/// sampling against transmittance sampling, per pixel and over the whole
/// image.
///
/// This test was ignored for a while as a suspected bias: its whole-image
/// z-scores had a consistent sign over seeds 91-95 (up to 3.7). Two harness
/// faults explained it, not the estimator: `image_z` summed the three
/// channels' variances as if independent, while in this grey scene they are
/// the same number (z inflated by sqrt(3)); and every seed was compared with
/// the same reference, whose own deviation is common to all of them (a
/// transmittance-vs-transmittance run with another seed read up to 4.4 on
/// the old statistic). At 8192 spp, 16x these samples, equiangular and MIS
/// read within 1.5 corrected standard errors of three independent
/// references (docs/FREEFLIGHT.md).
#[test]
fn multiple_scattering_matches_transmittance_sampling() {
    for (name, medium, light) in [
        (
            "homogeneous",
            homogeneous("0.1", "1.5", PHASE),
            "point+environment",
        ),
        (
            "grid",
            grid(
                2.0,
                "0.1",
                "0.9",
                PHASE,
                "{ type = \"grid\", resolution = 8 }",
            ),
            "area+environment",
        ),
    ] {
        let text = box_scene(
            &medium,
            light,
            512,
            "max_depth = \"unlimited\"\nrr_depth = 3",
        );
        let (_, reference) =
            common::render_str(&text, &mc("delta", "transmittance", "direction", false));
        for mode in ["equiangular", "mis"] {
            let mut ov = mc("delta", mode, "direction", false);
            ov.seed = Some(91);
            let (_, test) = common::render_str(&text, &ov);
            let z = z_test(&test.image, &reference.image, ALPHA, 0.0);
            report(&format!("multiple {name} {mode}"), &z);
            assert!(z.passed, "{name} {mode}: {z:?}");
            // The whole image: sensitive to a small bias spread over it.
            let zi = image_z(&test.image, &reference.image, 0.0);
            eprintln!(
                "  whole image z = {zi:.2} (threshold {:.2})",
                image_z_threshold(4)
            );
            assert!(
                zi.abs() <= image_z_threshold(4),
                "{name} {mode}: image z {zi}"
            );
        }
    }
}

/// The whole-image statistic of [`multiple_scattering_matches_transmittance_sampling`]
/// rejects a deliberately wrong input: the same comparison with the test
/// scene's sigma_s raised from 1.5 to 1.7 (albedo 0.9375 -> 0.944, a few
/// percent in the image).
#[test]
fn the_whole_image_statistic_rejects_a_slightly_wrong_albedo() {
    let scene = |sigma_s: &str| {
        box_scene(
            &homogeneous("0.1", sigma_s, PHASE),
            "point+environment",
            512,
            "max_depth = \"unlimited\"\nrr_depth = 3",
        )
    };
    let (_, reference) = common::render_str(
        &scene("1.5"),
        &mc("delta", "transmittance", "direction", false),
    );
    let mut ov = mc("delta", "mis", "direction", false);
    ov.seed = Some(91);
    let (_, test) = common::render_str(&scene("1.7"), &ov);
    let zi = image_z(&test.image, &reference.image, 0.0);
    eprintln!(
        "wrong albedo: whole image z = {zi:.2} (threshold {:.2})",
        image_z_threshold(4)
    );
    assert!(zi.abs() > image_z_threshold(4), "image z {zi}");
}

/// One pixel's samples of single scattering in a point-lit homogeneous fog,
/// along a camera ray passing at `h` from the light.
fn near_light_samples(mode: &str, h: f32, n: u32) -> Moments {
    let scene_text = format!(
        r#"
[render]
width = 1
height = 1
spp = 1
max_depth = 1
distance_sampling = "{mode}"
[camera]
from = [0.0, 0.0, 4.0]
at = [0.0, 0.0, 0.0]
fov = 10.0
medium = "fog"
[media.fog]
type = "homogeneous"
sigma_a = 0.05
sigma_s = 0.6
phase = {{ type = "hg", g = 0.3 }}
[[lights]]
type = "point"
position = [0.0, {h}, 0.0]
intensity = 1.0
"#
    );
    let scene = common::scene_from_str(&scene_text, &Overrides::default());
    let ray = Ray::new(Vec3::new(0.0, 0.0, 4.0), Vec3::new(0.0, 0.0, -1.0));
    let mut counters = Counters::new(scene.media.len());
    let mut m = Moments::default();
    for i in 0..n {
        let mut s = Sampler::for_sample(1234, 0, i as u64);
        let l = volpath::radiance(&scene, ray, true, &mut s, &mut counters);
        m.push(l.x as f64);
    }
    m
}

/// Variance of one sample near a point light: transmittance sampling against
/// equiangular sampling and MIS. The ratio is reported; the direction of the
/// inequality is asserted only when the difference exceeds 6 of its
/// standard errors.
#[test]
fn equiangular_sampling_has_lower_variance_near_the_light() {
    let n = 40_000;
    let mut lines = String::new();
    for h in [0.05f32, 0.2] {
        let tr = near_light_samples("transmittance", h, n);
        let eq = near_light_samples("equiangular", h, n);
        let mis = near_light_samples("mis", h, n);
        // Same integral.
        for (name, m) in [("equiangular", &eq), ("mis", &mis)] {
            let z = (m.mean() - tr.mean()) / (m.stderr().powi(2) + tr.stderr().powi(2)).sqrt();
            assert!(z.abs() < 4.0, "h {h} {name}: means differ by {z:.2} stderr");
        }
        for (name, m) in [("equiangular", &eq), ("mis", &mis)] {
            let se = (tr.var_stderr().powi(2) + m.var_stderr().powi(2)).sqrt();
            let z = (tr.var() - m.var()) / se;
            let line = format!(
                "h = {h}: var(transmittance) / var({name}) = {:.3} (var {:.4e} +- {:.1e} vs {:.4e} +- {:.1e}; difference {z:.1} standard errors); mean {:.5}\n",
                tr.var() / m.var(),
                tr.var(),
                tr.var_stderr(),
                m.var(),
                m.var_stderr(),
                tr.mean(),
            );
            lines.push_str(&line);
            if z.abs() > 6.0 {
                assert!(tr.var() > m.var(), "{line}");
            }
        }
    }
    write_diagnostics("equiangular_variance", &lines);
    eprint!("{lines}");
}

/// A chromatic heterogeneous white furnace under a constant environment
/// (albedo 1, unlimited depth: every pixel is 1 in every channel) with
/// `equiangular` and `mis` distance sampling. Before hostile round 6 both
/// read R = 0.893 +- 0.007 (z = -16): the environment's in-scatter was
/// taken at one majorant-sampled distance that never reached past a
/// majorant optical depth of 16.6.
#[test]
fn a_chromatic_heterogeneous_furnace_is_white_under_every_distance_sampling() {
    let text = r#"
[render]
width = 4
height = 4
spp = 1024
max_depth = "unlimited"
seed = 8
[camera]
from = [0.0, 0.0, 4.0]
at = [0.0, 0.0, 0.0]
fov = 10.0
[media.m]
type = "heterogeneous"
density = { type = "noise", base = 0.3, amplitude = 1.0, frequency = 2.0, octaves = 2, seed = 3 }
density_scale = 3.0
bounds = { min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }
sigma_t = [0.5, 2.0, 6.0]
albedo = 1.0
phase = { type = "hg", g = 0.6 }
[[meshes]]
shape = { type = "box", min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }
material = "null"
interior = "m"
[[lights]]
type = "environment"
radiance = 1.0
"#;
    for mode in ["equiangular", "mis"] {
        let ov = Overrides {
            distance_sampling: Some(mode.into()),
            ..Default::default()
        };
        let (_, out) = common::render_str(text, &ov);
        for c in 0..3 {
            let (mean, se) = common::image_mean_and_se(&out.image, c);
            assert!(
                se > 0.0 && (mean - 1.0).abs() <= 4.0 * se,
                "{mode}, channel {c}: {mean} +- {se}, truth 1"
            );
        }
    }
}
