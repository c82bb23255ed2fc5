//! REFERENCE.md section 7 hard cases for the estimators: sigma_t = 0, sigma_t =
//! 1e6, a majorant 1000x the density, optical depth above 87, rays grazing the
//! grid / starting inside it / with negative-zero direction components,
//! infinite segments, steps below one ulp, and majorants that are too low
//! (detected and counted, never silent).

#[path = "estimator_support/mod.rs"]
mod support;

use support::*;
use voltrace::estimator::{
    FreeFlight, FreeFlightEstimator, MediumStats, PathChannels, ResidualControl,
    TransmittanceEstimator, sample_free_flight, transmittance,
};
use voltrace::math::{Ray, Rgb, Vec3};
use voltrace::medium::{
    ConstantDensity, Density, Heterogeneous, Homogeneous, MajorantKind, Medium, MediumParams,
    Placement,
};
use voltrace::sampling::Sampler;

fn all_estimators() -> Vec<TransmittanceEstimator> {
    vec![
        TransmittanceEstimator::ClosedForm,
        TransmittanceEstimator::DeltaTracking,
        TransmittanceEstimator::RatioTracking,
        TransmittanceEstimator::ResidualRatioTracking {
            control: ResidualControl::Mean,
        },
        TransmittanceEstimator::ResidualRatioTracking {
            control: ResidualControl::Min,
        },
        TransmittanceEstimator::RayMarching { step: 0.05 },
        TransmittanceEstimator::UnbiasedRayMarching,
    ]
}

fn constant(value: f32, k_t: Rgb, placement: Placement) -> Heterogeneous {
    Heterogeneous::new(
        Density::Constant(ConstantDensity(value)),
        1.0,
        MediumParams::new(k_t * 0.5, k_t * 0.5),
        placement,
        MajorantKind::default(),
    )
}

fn x_ray() -> Ray {
    Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X)
}

#[test]
fn zero_extinction_gives_one_and_escapes_even_on_infinite_segments() {
    let media = [
        Medium::Homogeneous(Homogeneous::new(MediumParams::new(Rgb::ZERO, Rgb::ZERO))),
        Medium::Heterogeneous(constant(0.0, Rgb::ONE, unit_box())),
        Medium::Heterogeneous(constant(3.0, Rgb::ZERO, unit_box())),
    ];
    let mut s = Sampler::from_seed(1);
    for m in &media {
        for est in all_estimators() {
            let mut stats = MediumStats::default();
            for t_max in [2.0, f32::INFINITY] {
                assert_eq!(
                    transmittance(est, m, &x_ray(), 0.0, t_max, &mut s, &mut stats),
                    Rgb::ONE,
                    "{est:?}"
                );
            }
            assert_eq!(stats.tentative_collisions, 0);
            if matches!(
                est,
                TransmittanceEstimator::DeltaTracking
                    | TransmittanceEstimator::RatioTracking
                    | TransmittanceEstimator::ResidualRatioTracking { .. }
            ) {
                // A zero majorant skips every cell without a lookup.
                assert_eq!(stats.density_lookups, 0, "{est:?}");
            }
        }
        for est in FreeFlightEstimator::ALL {
            let ff = sample_free_flight(
                est,
                m,
                &x_ray(),
                0.0,
                f32::INFINITY,
                PathChannels::new(0),
                &mut s,
                &mut MediumStats::default(),
            );
            assert_eq!(ff, FreeFlight::CLEAR);
        }
    }
}

#[test]
fn infinite_segment_through_a_bounded_medium() {
    let case = &cases()[0]; // constant 1.5, t1 = inf
    assert!(case.t1.is_infinite());
    let want = (-1.5f32).exp();
    assert!((case.truth().x - want).abs() < 1e-6);
    let mut s = Sampler::from_seed(2);
    let mut stats = MediumStats::default();
    let t = transmittance(
        TransmittanceEstimator::UnbiasedRayMarching,
        &case.medium,
        &case.ray,
        0.0,
        f32::INFINITY,
        &mut s,
        &mut stats,
    );
    assert!((t.x - want).abs() < 1e-5);
    // A homogeneous medium with sigma_t > 0 on an infinite segment: T = 0, flights always collide.
    let fog = Medium::Homogeneous(Homogeneous::new(MediumParams::new(
        Rgb::splat(0.1),
        Rgb::new(0.1, 0.2, 0.3),
    )));
    assert_eq!(
        transmittance(
            TransmittanceEstimator::RatioTracking,
            &fog,
            &x_ray(),
            0.0,
            f32::INFINITY,
            &mut s,
            &mut stats
        ),
        Rgb::ZERO
    );
    for _ in 0..1000 {
        let ff = sample_free_flight(
            FreeFlightEstimator::SpectralTracking,
            &fog,
            &x_ray(),
            0.0,
            f32::INFINITY,
            PathChannels::new(1),
            &mut s,
            &mut stats,
        );
        match ff {
            FreeFlight::Collision { t, weight, .. } => assert!(t.is_finite() && weight.is_finite()),
            FreeFlight::Escaped { .. } => panic!("escaped an infinite fog"),
        }
    }
}

#[test]
fn huge_density_stops_early_and_underflows_without_nan() {
    let m = Medium::Heterogeneous(constant(1e6, Rgb::ONE, unit_box()));
    let mut s = Sampler::from_seed(3);
    for est in all_estimators() {
        let mut stats = MediumStats::default();
        for _ in 0..100 {
            let t = transmittance(est, &m, &x_ray(), 0.0, 3.0, &mut s, &mut stats);
            assert_eq!(t, Rgb::ZERO, "{est:?}");
        }
        if est == TransmittanceEstimator::DeltaTracking {
            // The majorant is the density (plus a 1e-6 rounding margin): the
            // first tentative collision is real and ends the walk.
            assert!(
                stats.density_lookups <= 200,
                "{est:?}: {} lookups for 100 estimates",
                stats.density_lookups
            );
        }
        if est == TransmittanceEstimator::RatioTracking {
            // Each tentative collision multiplies the weight by ~1e-6: it
            // underflows to exactly 0 after a few lookups.
            assert!(
                stats.density_lookups <= 1000,
                "{est:?}: {} lookups for 100 estimates",
                stats.density_lookups
            );
        }
    }
    let mut stats = MediumStats::default();
    for _ in 0..100 {
        match sample_free_flight(
            FreeFlightEstimator::DeltaTracking,
            &m,
            &x_ray(),
            0.0,
            3.0,
            PathChannels::new(2),
            &mut s,
            &mut stats,
        ) {
            FreeFlight::Collision { t, weight, .. } => {
                assert!((1.0..1.0 + 1e-4).contains(&t) && weight == Rgb::ONE)
            }
            FreeFlight::Escaped { .. } => panic!("escaped a density of 1e6"),
        }
    }
    assert!(stats.density_lookups <= 200);
    // A peaked field with an inexact majorant: ratio tracking's weight underflows to 0.
    let blob = Medium::Heterogeneous(Heterogeneous::new(
        blob(),
        2e5,
        MediumParams::new(Rgb::ZERO, Rgb::ONE),
        unit_box(),
        MajorantKind::default(),
    ));
    let ray = Ray::new(Vec3::new(-1.0, 0.45, 0.5), Vec3::X);
    for est in [
        TransmittanceEstimator::RatioTracking,
        TransmittanceEstimator::UnbiasedRayMarching,
        TransmittanceEstimator::ResidualRatioTracking {
            control: ResidualControl::Mean,
        },
    ] {
        for _ in 0..5 {
            let t = transmittance(
                est,
                &blob,
                &ray,
                0.0,
                3.0,
                &mut s,
                &mut MediumStats::default(),
            );
            assert!(
                t.is_finite() && t.abs().max_element() < 1e-30,
                "{est:?}: {t}"
            );
        }
    }
}

#[test]
fn optical_depth_above_87_gives_no_nan() {
    let media = [
        Medium::Homogeneous(Homogeneous::new(MediumParams::new(
            Rgb::splat(50.0),
            Rgb::splat(50.0),
        ))),
        Medium::Homogeneous(Homogeneous::new(MediumParams::new(
            Rgb::ZERO,
            Rgb::new(90.0, 100.0, 200.0),
        ))),
        Medium::Heterogeneous(constant(100.0, Rgb::ONE, unit_box())),
        Medium::Heterogeneous(constant(100.0, Rgb::new(0.9, 1.0, 2.0), unit_box())),
        Medium::Heterogeneous(Heterogeneous::new(
            blob(),
            60.0,
            MediumParams::new(Rgb::ZERO, Rgb::ONE),
            unit_box(),
            MajorantKind::default(),
        )),
    ];
    let mut s = Sampler::from_seed(4);
    for m in &media {
        let tau = m.optical_depth(&x_ray(), 0.0, 3.0);
        assert!(tau.min_element() > 87.0, "{tau}");
        for est in all_estimators() {
            for _ in 0..20 {
                let t = transmittance(
                    est,
                    m,
                    &x_ray(),
                    0.0,
                    3.0,
                    &mut s,
                    &mut MediumStats::default(),
                );
                assert!(
                    t.is_finite() && t.abs().max_element() < 1e-30,
                    "{est:?}: {t}"
                );
            }
        }
        for est in FreeFlightEstimator::ALL {
            for _ in 0..200 {
                match sample_free_flight(
                    est,
                    m,
                    &x_ray(),
                    0.0,
                    3.0,
                    PathChannels::new(0),
                    &mut s,
                    &mut MediumStats::default(),
                ) {
                    FreeFlight::Collision {
                        weight, pdf_ratio, ..
                    }
                    | FreeFlight::Escaped { weight, pdf_ratio } => {
                        assert!(
                            weight.is_finite() && weight.min_element() >= 0.0,
                            "{weight}"
                        );
                        assert!(
                            pdf_ratio.is_finite() && pdf_ratio.min_element() >= 0.0,
                            "{pdf_ratio}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn loose_majorant_is_correct_and_its_cost_shows() {
    let n = 2000;
    let h = constant(1.0, Rgb::ONE, unit_box());
    let tight = Medium::Heterogeneous(h.clone());
    let loose = Medium::Heterogeneous(h.with_majorant_scaled(1000.0));
    let truth = (-1.0f64).exp();
    let mut s = Sampler::from_seed(5);
    for est in [
        TransmittanceEstimator::RatioTracking,
        TransmittanceEstimator::DeltaTracking,
    ] {
        let mut m = Moments::default();
        let mut stats = MediumStats::default();
        for _ in 0..n {
            m.push(transmittance(est, &loose, &x_ray(), 0.0, 3.0, &mut s, &mut stats).x as f64);
        }
        assert!(agrees(&m, truth), "{est:?}: {} vs {truth}", m.mean());
        if est == TransmittanceEstimator::RatioTracking {
            // Ratio tracking never stops early here: its tentative collisions are
            // Poisson with mean tau_maj = 1000 * 1.0 (about 1.0000010 with the rounding margin).
            let per = stats.density_lookups as f64 / n as f64;
            assert!(
                (per - 1000.0).abs() < 4.0 * (1000.0 / n as f64).sqrt() + 0.01,
                "{per} lookups per estimate"
            );
        }
    }
    let mut ff = MediumStats::default();
    let mut ff_tight = MediumStats::default();
    for _ in 0..n {
        sample_free_flight(
            FreeFlightEstimator::DeltaTracking,
            &loose,
            &x_ray(),
            0.0,
            3.0,
            PathChannels::new(1),
            &mut s,
            &mut ff,
        );
        sample_free_flight(
            FreeFlightEstimator::DeltaTracking,
            &tight,
            &x_ray(),
            0.0,
            3.0,
            PathChannels::new(2),
            &mut s,
            &mut ff_tight,
        );
    }
    assert!(ff.null_fraction() > 0.99, "{}", ff.null_fraction());
    assert!(ff_tight.null_fraction() < 1e-3);
    assert!(ff.density_lookups > 500 * ff_tight.density_lookups.max(1) / 2);
    assert!(
        ff.summary("loose", n as u64)
            .contains("% of tentative collisions null")
    );
}

#[test]
fn too_low_majorant_is_detected_and_counted() {
    let case = &cases()[2]; // blob
    let Medium::Heterogeneous(h) = &case.medium else {
        unreachable!()
    };
    let low = Medium::Heterogeneous(h.clone().with_majorant_scaled(0.5));
    let truth = case.truth().x as f64;
    let n = 20_000;
    let mut s = Sampler::from_seed(6);
    let (mut ratio, mut delta) = (Moments::default(), Moments::default());
    let (mut rs, mut ds) = (MediumStats::default(), MediumStats::default());
    for _ in 0..n {
        ratio.push(
            transmittance(
                TransmittanceEstimator::RatioTracking,
                &low,
                &case.ray,
                case.t0,
                case.t1,
                &mut s,
                &mut rs,
            )
            .x as f64,
        );
        delta.push(
            transmittance(
                TransmittanceEstimator::DeltaTracking,
                &low,
                &case.ray,
                case.t0,
                case.t1,
                &mut s,
                &mut ds,
            )
            .x as f64,
        );
    }
    assert!(rs.majorant_violations > 0 && ds.majorant_violations > 0);
    assert!(ds.summary("blob", n as u64).contains("WARNING"));
    // Ratio tracking stays unbiased with a low majorant (weights leave [0, 1]) ...
    assert!(agrees(&ratio, truth), "{} vs {truth}", ratio.mean());
    // ... delta tracking does not: the counter is what tells the user.
    assert!(
        delta.mean() - truth > 4.0 * delta.stderr(),
        "{} vs {truth}",
        delta.mean()
    );
    let mut fs = MediumStats::default();
    let chroma = &cases()[4];
    let Medium::Heterogeneous(hc) = &chroma.medium else {
        unreachable!()
    };
    let low_c = Medium::Heterogeneous(hc.clone().with_majorant_scaled(0.5));
    for _ in 0..1000 {
        sample_free_flight(
            FreeFlightEstimator::SpectralTracking,
            &low_c,
            &chroma.ray,
            0.0,
            3.0,
            PathChannels::new(0),
            &mut s,
            &mut fs,
        );
    }
    assert!(fs.majorant_violations > 0);
}

#[test]
fn grazing_rays_negative_zero_and_inside_starts() {
    let grid = het(smooth_grid(), Rgb::ONE, unit_box());
    let rays = [
        Ray::new(Vec3::new(-0.5, 0.0, 0.3), Vec3::X), // in the face y = 0
        Ray::new(Vec3::new(-0.5, 1.0, 1.0), Vec3::X), // along an edge
        Ray::new(
            Vec3::new(-0.5, -0.5, 0.5),
            Vec3::new(1.0, 1.0, 0.0).normalize(),
        ), // through the edge x=0,y=0 only
        Ray::new(
            Vec3::new(0.0, 0.3, 0.7),
            Vec3::new(1.0, 0.2, 0.1).normalize(),
        ), // starting on the face
        Ray::new(
            Vec3::new(0.5, 0.5, 0.5),
            Vec3::new(-0.3, 0.9, 0.2).normalize(),
        ), // starting inside
    ];
    let mut s = Sampler::from_seed(7);
    for ray in rays {
        let truth = (-grid.optical_depth(&ray, 0.0, 4.0).x as f64).exp();
        for est in all_estimators() {
            let mut m = Moments::default();
            for _ in 0..2000 {
                let t = transmittance(
                    est,
                    &grid,
                    &ray,
                    0.0,
                    4.0,
                    &mut s,
                    &mut MediumStats::default(),
                )
                .x as f64;
                assert!(t.is_finite());
                m.push(t);
            }
            if est.is_unbiased() {
                assert!(
                    agrees(&m, truth),
                    "{est:?} {ray:?}: {} vs {truth}",
                    m.mean()
                );
            }
        }
    }
    // Negative zero components give bitwise the same estimates as positive zeros.
    let a = Ray::new(Vec3::new(-0.5, 0.4, 0.6), Vec3::new(1.0, 0.0, 0.0));
    let b = Ray::new(Vec3::new(-0.5, 0.4, 0.6), Vec3::new(1.0, -0.0, -0.0));
    for est in all_estimators() {
        let (mut sa, mut sb) = (Sampler::from_seed(8), Sampler::from_seed(8));
        for _ in 0..200 {
            let ta = transmittance(
                est,
                &grid,
                &a,
                0.0,
                4.0,
                &mut sa,
                &mut MediumStats::default(),
            );
            let tb = transmittance(
                est,
                &grid,
                &b,
                0.0,
                4.0,
                &mut sb,
                &mut MediumStats::default(),
            );
            assert_eq!(ta, tb, "{est:?}");
        }
    }
    // A ray that misses the box (parallel, just outside a face) sees nothing.
    let miss = Ray::new(Vec3::new(-0.5, -1e-3, 0.5), Vec3::X);
    assert_eq!(grid.optical_depth(&miss, 0.0, 4.0), Rgb::ZERO);
}

#[test]
fn steps_below_one_ulp_still_terminate() {
    // Far from the origin an ulp of t is ~1e-3; the majorant step is 1e-9.
    let far = Placement::from_bounds(Vec3::new(1e4, 0.0, 0.0), Vec3::new(1e4 + 1.0, 1.0, 1.0));
    let h = constant(1e9, Rgb::ONE, far).with_majorant_scaled(2.0);
    let m = Medium::Heterogeneous(h);
    let ray = Ray::new(Vec3::new(0.0, 0.5, 0.5), Vec3::X);
    let mut s = Sampler::from_seed(9);
    for est in [
        TransmittanceEstimator::RatioTracking,
        TransmittanceEstimator::DeltaTracking,
    ] {
        let mut stats = MediumStats::default();
        let t = transmittance(est, &m, &ray, 0.0, 2e4, &mut s, &mut stats);
        assert!(t.max_element() < 1e-30, "{t}");
        assert!(
            stats.density_lookups < 100_000,
            "{est:?}: {}",
            stats.density_lookups
        );
    }
    match sample_free_flight(
        FreeFlightEstimator::DeltaTracking,
        &m,
        &ray,
        0.0,
        2e4,
        PathChannels::new(1),
        &mut s,
        &mut MediumStats::default(),
    ) {
        FreeFlight::Collision { t, .. } => assert!((1e4..1e4 + 1.0).contains(&t)),
        FreeFlight::Escaped { .. } => panic!("escaped"),
    }
}
