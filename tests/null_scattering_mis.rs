//! Null-scattering MIS between next-event estimation (ratio-tracked shadow
//! rays) and unidirectional paths that reach emitters through null
//! collisions (Miller, Georgiev, Jarosz 2019), issue 12.
//!
//! - pointwise: on flights and shadow rays sampled in a medium of constant
//!   density under a loose majorant (so that a path's null-collision pdfs
//!   follow from its number of null collisions), the free flights' pdf and
//!   light ratios and the shadow estimates' strategy pdfs equal their
//!   definitions, and the next-event and unidirectional weights of the same
//!   path sum to 1, grey and chromatic, delta and decomposition tracking;
//!   the same check rejects a unidirectional weight without the null
//!   probabilities (the direction-only balance heuristic);
//! - rendered: single scattering agrees with the ray marcher and multiple
//!   scattering with direction-only MIS, for a thin heterogeneous medium
//!   under a loose global majorant in front of an area light (and the
//!   environment), homogeneous and chromatic media;
//! - the scene builder rejects the combinations it cannot weight.

#[path = "freeflight_support/mod.rs"]
mod support;

use support::*;
use voltrace::estimator::nsmis::{self, TrackedTransmittance};
use voltrace::estimator::{
    FreeFlight, FreeFlightEstimator, MediumStats, PathChannels, sample_free_flight_nsmis,
};
use voltrace::integrator::nsmis::{LightRatio, nee_weight, unidirectional_weight};
use voltrace::integrator::volpath::PathThroughput;
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::medium::{
    ConstantDensity, Density, Heterogeneous, MajorantKind, Medium, MediumParams, Placement,
};
use voltrace::sampling::Sampler;
use voltrace::scene::Overrides;
use voltrace::stats::z_test;

/// Constant density 1.2 in the unit cube, extinction `k_t` per unit
/// density, majorant 2.5 times too high.
fn constant_medium(k_t: Rgb) -> Heterogeneous {
    Heterogeneous::new(
        Density::Constant(ConstantDensity(1.2)),
        1.0,
        MediumParams::new(k_t * 0.3, k_t * 0.7),
        Placement::from_bounds(Vec3::ZERO, Vec3::ONE),
        MajorantKind::Grid { resolution: 4 },
    )
    .with_majorant_scaled(2.5)
}

fn ray() -> Ray {
    Ray::new(
        Vec3::new(-0.5, 0.4, 0.45),
        Vec3::new(1.0, 0.15, 0.1).normalize(),
    )
}

/// Per-channel null probability of one tentative collision for `est`'s
/// process in `h` (delta: `1 - sigma_t / sigma_maj`; decomposition: `1 -
/// sigma_r / sigma_rmaj`), the same in every cell of a constant medium.
fn null_probability(est: FreeFlightEstimator, h: &Heterogeneous) -> Rgb {
    let g = h.majorant();
    let rho = 1.2f32;
    match est {
        FreeFlightEstimator::DecompositionTracking => {
            let sigma = (g.max[0] - g.min[0]) * h.k_t_max();
            Rgb::ONE - h.k_t() * ((rho - g.min[0]) / sigma)
        }
        _ => Rgb::ONE - h.k_t() * (rho / (g.max[0] * h.k_t_max())),
    }
}

/// The part of the path pdf that the shadow estimate treats in closed form:
/// `e^{-k_t,k tau_min}` for decomposition tracking, 1 for delta tracking.
fn control(est: FreeFlightEstimator, h: &Heterogeneous, len: f32) -> Rgb {
    match est {
        FreeFlightEstimator::DecompositionTracking => {
            let tau = h.majorant().min[0] as f64 * len as f64;
            let k = h.k_t();
            Rgb::new(
                (-(k.x as f64) * tau).exp() as f32,
                (-(k.y as f64) * tau).exp() as f32,
                (-(k.z as f64) * tau).exp() as f32,
            )
        }
        _ => Rgb::ONE,
    }
}

fn close(a: Rgb, b: Rgb, rel: f32) -> bool {
    (a - b).abs().max_element() <= rel * a.abs().max(b.abs()).max_element().max(1e-30)
}

/// Largest `|w_nee + w_uni - 1|` over sampled escapes; `wrong` drops the
/// null probabilities from the unidirectional weight.
fn worst_weight_sum(wrong: bool) -> f64 {
    let mut worst = 0.0f64;
    let mut s = Sampler::from_seed(31);
    let states = [Rgb::ONE, Rgb::new(2.2, 0.6, 0.2), Rgb::new(0.05, 0.45, 2.5)];
    for k_t in [Rgb::splat(1.5), Rgb::new(0.6, 1.5, 3.0)] {
        let h = constant_medium(k_t);
        let medium = Medium::Heterogeneous(h.clone());
        let (_, ta, tb) = h.segment(&ray(), 0.0, 5.0).unwrap();
        let len = tb - ta;
        for est in [
            FreeFlightEstimator::DeltaTracking,
            FreeFlightEstimator::DecompositionTracking,
        ] {
            let pn = null_probability(est, &h);
            let c = control(est, &h, len);
            // The shadow estimate's strategy pdfs match their definitions
            // for its own number of tentative collisions.
            for _ in 0..50 {
                let mut stats = MediumStats::default();
                let t = nsmis::transmittance(est, &medium, &ray(), 0.0, 5.0, &mut s, &mut stats);
                let m = stats.density_lookups as i32;
                let want_uni = c * pn.max(Rgb::ZERO).powf(m as f32);
                assert!(
                    close(t.uni, want_uni, 1e-4),
                    "{est:?} uni {} vs {want_uni}",
                    t.uni
                );
                assert!(close(t.light, c, 1e-5), "{est:?} light {} vs {c}", t.light);
                assert!(close(t.tr, c * pn.powf(m as f32), 1e-4));
            }
            for (j, r) in states.iter().enumerate() {
                if k_t.x == k_t.y && j > 0 {
                    continue;
                }
                for i in 0..400 {
                    let u = s.next_f32() * 3.0;
                    let hero = if u < r.x {
                        0
                    } else if u < r.x + r.y {
                        1
                    } else {
                        2
                    };
                    let mut stats = MediumStats::default();
                    let (ff, light_ratio) = sample_free_flight_nsmis(
                        est,
                        &medium,
                        &ray(),
                        0.0,
                        5.0,
                        PathChannels::new(hero),
                        &mut s,
                        &mut stats,
                    );
                    let FreeFlight::Escaped { weight, pdf_ratio } = ff else {
                        continue;
                    };
                    let n = stats.null_collisions as i32;
                    // Definitions: unidirectional pdf of hero k relative to
                    // the hero's, and the light strategy's.
                    let uni_k = c * pn.powf(n as f32);
                    let q = uni_k[hero];
                    assert!(
                        close(pdf_ratio, uni_k / q, 1e-3),
                        "{est:?} ratio {pdf_ratio} vs {}",
                        uni_k / q
                    );
                    assert!(close(weight, pdf_ratio, 1e-5));
                    assert!(
                        close(light_ratio, c / q, 1e-3),
                        "{est:?} light {light_ratio} vs {}",
                        c / q
                    );
                    // The same path seen by both strategies.
                    let p_light = 0.2 + 3.0 * s.next_f32();
                    let p_scatter = 0.05 + 2.0 * s.next_f32();
                    let tracked = TrackedTransmittance {
                        tr: uni_k,
                        light: c,
                        uni: uni_k,
                    };
                    let w_nee = nee_weight(*r, p_light, p_scatter, false, &tracked);
                    let mut path = PathThroughput {
                        beta: Rgb::ONE,
                        r: *r,
                    };
                    let mut r_l = LightRatio::at_vertex(path.r, p_scatter);
                    assert!(path.add_flight_with_light(weight, pdf_ratio, light_ratio, &mut r_l));
                    let w_uni = if wrong {
                        // Direction pdfs only, as if no null probability.
                        p_scatter / (p_scatter + p_light)
                    } else {
                        unidirectional_weight(path.r, r_l.0, p_light)
                    };
                    let e = (w_nee as f64 + w_uni as f64 - 1.0).abs();
                    if e > worst {
                        worst = e;
                    }
                    let _ = i;
                }
            }
        }
    }
    worst
}

#[test]
fn nee_and_unidirectional_weights_sum_to_one_pointwise() {
    let worst = worst_weight_sum(false);
    eprintln!("worst |w_nee + w_uni - 1| = {worst:.2e}");
    assert!(worst < 1e-4, "{worst}");
}

#[test]
fn the_weight_check_rejects_direction_only_unidirectional_weights() {
    let worst = worst_weight_sum(true);
    eprintln!("direction-only: worst |w_nee + w_uni - 1| = {worst:.2e}");
    assert!(worst > 1e-2, "{worst}");
}

const PHASE: &str = "{ type = \"hg\", g = 0.3 }";

/// A thin grid under a loose (global) majorant.
fn thin_grid(sigma_s: &str) -> String {
    grid(0.6, "0.1", sigma_s, PHASE, "{ type = \"global\" }")
}

#[test]
fn single_scattering_matches_raymarch() {
    let mut worst = 0.0f64;
    for (name, medium, ffs) in [
        (
            "thin grid",
            thin_grid("0.5"),
            &["delta", "decomposition"][..],
        ),
        // Optical depth about 3 under a majorant about 1.7 times the mean:
        // the null probabilities are far from 1 and decide the weights.
        (
            "loose grid",
            grid(
                2.5,
                "0.1",
                "0.9",
                "{ type = \"isotropic\" }",
                "{ type = \"global\" }",
            ),
            &["delta", "decomposition"][..],
        ),
        (
            "thin homogeneous",
            homogeneous("0.05", "0.3", PHASE),
            &["delta"][..],
        ),
        (
            "chromatic thin grid",
            thin_grid("[0.2, 0.5, 1.1]"),
            &["delta", "decomposition"][..],
        ),
    ] {
        for light in ["area", "area+environment", "environment"] {
            let text = box_scene(&medium, light, 384, "");
            let (_, reference) = common::render_str(&text, &raymarch());
            for ff in ffs {
                let fl = floor(&reference.image);
                let (z, out) = agrees_with(
                    &format!("{name} {light} {ff}"),
                    &text,
                    &mc(ff, "transmittance", "null-scattering", true),
                    &reference.image,
                    fl,
                );
                worst = worst.max(z.worst_z.abs());
                assert!(z.passed, "{name} {light} {ff}: {z:?}");
                let zi = image_z(&out.image, &reference.image, fl);
                eprintln!(
                    "  whole image z = {zi:.2} (threshold {:.2})",
                    image_z_threshold(IMAGE_TESTS)
                );
                assert!(
                    zi.abs() <= image_z_threshold(IMAGE_TESTS),
                    "{name} {light} {ff}: image z {zi}"
                );
            }
        }
    }
    eprintln!("single scattering, worst |z| = {worst:.2}");
}

#[test]
fn multiple_scattering_matches_direction_only_mis() {
    for (name, medium, ff, distance) in [
        ("thin grid", thin_grid("0.5"), "delta", "transmittance"),
        (
            "thin grid decomposition",
            thin_grid("0.5"),
            "decomposition",
            "transmittance",
        ),
        ("thin grid equiangular", thin_grid("0.5"), "delta", "mis"),
        (
            "chromatic grid",
            thin_grid("[0.4, 1.0, 2.2]"),
            "delta",
            "transmittance",
        ),
        (
            "chromatic homogeneous",
            homogeneous("0.1", "[0.5, 1.0, 2.0]", PHASE),
            "delta",
            "mis",
        ),
    ] {
        let text = box_scene(
            &medium,
            "area+environment",
            512,
            "max_depth = \"unlimited\"\nrr_depth = 3",
        );
        let (_, reference) =
            common::render_str(&text, &mc("delta", "transmittance", "direction", false));
        let mut ov = mc(ff, distance, "null-scattering", false);
        ov.seed = Some(57);
        let (_, test) = common::render_str(&text, &ov);
        let z = z_test(&test.image, &reference.image, ALPHA, 0.0);
        report(&format!("multiple {name}"), &z);
        assert!(z.passed, "{name}: {z:?}");
        let zi = image_z(&test.image, &reference.image, 0.0);
        eprintln!(
            "  whole image z = {zi:.2} (threshold {:.2})",
            image_z_threshold(5)
        );
        assert!(zi.abs() <= image_z_threshold(5), "{name}: image z {zi}");
    }
}

/// Whole-image comparisons in [`single_scattering_matches_raymarch`].
const IMAGE_TESTS: usize = 21;

/// The builder's error for scene `text` with `ov`, which it must refuse.
fn rejected(text: &str, ov: &Overrides) -> String {
    voltrace::scene::build::from_str(
        text,
        &common::scenes_dir(),
        std::path::Path::new("t.toml"),
        ov,
    )
    .map(|_| ())
    .expect_err("must be rejected")
    .to_string()
}

#[test]
fn the_builder_rejects_combinations_it_cannot_weight() {
    // Each side is named where it was given: a flag as the flag (no file
    // line), a file's key with its line (hostile round 19 F01: two flags read
    // `t.toml: render.nee_mis ... (line 1)` of a file holding neither).
    for (ff, distance, needle) in [
        ("spectral", "transmittance", "spectral tracking"),
        ("delta", "equiangular", "equiangular"),
    ] {
        let other_flag = if ff == "spectral" {
            "--free-flight spectral"
        } else {
            "--distance-sampling equiangular"
        };
        let other_key = if ff == "spectral" {
            "free_flight = \"spectral\""
        } else {
            "distance_sampling = \"equiangular\""
        };
        // (nee_mis in the file, the other in the file, expected pieces)
        for (nee_in_file, other_in_file) in
            [(false, false), (true, false), (false, true), (true, true)]
        {
            let mut extra = String::new();
            if nee_in_file {
                extra.push_str("nee_mis = \"null-scattering\"\n");
            }
            if other_in_file {
                extra.push_str(&format!(
                    "free_flight = \"{ff}\"\ndistance_sampling = \"{distance}\"\n"
                ));
            }
            let text = box_scene(&thin_grid("[0.2, 0.5, 1.1]"), "area", 4, &extra);
            let ov = Overrides {
                free_flight: (!other_in_file).then(|| ff.into()),
                distance_sampling: (!other_in_file).then(|| distance.into()),
                nee_mis: (!nee_in_file).then(|| "null-scattering".into()),
                ..Default::default()
            };
            let e = rejected(&text, &ov);
            let case =
                format!("nee in file {nee_in_file}, {ff}/{distance} in file {other_in_file}: {e}");
            assert!(e.contains(needle), "{case}");
            if nee_in_file {
                assert!(
                    e.contains("t.toml") && e.contains("render.nee_mis"),
                    "{case}"
                );
                let line = text.lines().position(|l| l.starts_with("nee_mis")).unwrap() + 1;
                assert!(e.contains(&format!("(line {line})")), "{case}");
            } else {
                assert!(
                    e.starts_with("--nee-mis null-scattering:") && !e.contains("line"),
                    "{case}"
                );
            }
            if other_in_file {
                assert!(e.contains(other_key) && !e.contains(other_flag), "{case}");
            } else {
                assert!(e.contains(other_flag), "{case}");
            }
        }
    }
    // Grey media take both.
    let grey = box_scene(&thin_grid("0.5"), "area", 4, "");
    let ov = mc("spectral", "equiangular", "null-scattering", false);
    common::scene_from_str(&grey, &ov);
    // Unknown names given as flags (overrides) are errors naming the flag.
    for (key, ov) in [
        (
            "--nee-mis",
            Overrides {
                nee_mis: Some("power".into()),
                ..Default::default()
            },
        ),
        (
            "--distance-sampling",
            Overrides {
                distance_sampling: Some("angular".into()),
                ..Default::default()
            },
        ),
    ] {
        let e = rejected(&grey, &ov);
        assert!(e.contains(key), "{e}");
    }
}
